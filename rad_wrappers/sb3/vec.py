"""The CCER regret for every member of an SB3 ``VecEnv`` at once: :class:`VecCCERReward`."""

from __future__ import annotations

import inspect
import pickle
from collections.abc import Sequence
from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium import spaces
from stable_baselines3.common.vec_env import VecEnv, VecEnvWrapper
from stable_baselines3.common.vec_env.base_vec_env import VecEnvObs, VecEnvStepReturn

from rad_wrappers._io import atomic_write
from rad_wrappers.ccer import (
    CCER_REGRET,
    ENV_REWARD,
    NEIGHBOUR_REWARD_MIN,
    RegretSignal,
    SignalAccessors,
    _episode_seed,
    bind_scene_oracle,
    scene_before_step,
)
from rad_wrappers.error import InvalidArgumentError, OracleError, ShapeError, UnknownChoiceError
from rad_wrappers.neighbourhood import NeighbourhoodSampler, resolve_seed
from rad_wrappers.validation import check_choice, check_real

__all__ = ["VecCCERReward", "member_seeds"]

_OUTPUTS = ("regret", "utility")


def member_seeds(seed: int | Sequence[int] | None, num_envs: int) -> list[int]:
    """The wrapper seed of each member: ``seed + i`` (mod 2**64) for an int (SB3's ``VecEnv.seed``
    convention), the list itself for a list of ``num_envs`` seeds, fresh entropy for ``None``."""
    if seed is None or isinstance(seed, (int, np.integer)) and not isinstance(seed, bool):
        base = resolve_seed(None if seed is None else int(seed))
        return [(base + i) % (1 << 64) for i in range(num_envs)]
    if isinstance(seed, (str, bytes)) or not isinstance(seed, Sequence):
        raise InvalidArgumentError(f"`seed` must be an int, one int per member, or None, got {seed!r}", "seed")
    if len(seed) != num_envs:
        raise InvalidArgumentError(f"`seed` has {len(seed)} entries for {num_envs} members: pass one seed per member", "seed")
    return [resolve_seed(s, "seed") for s in seed]


def _member_env(venv: VecEnv) -> tuple[Any, bool]:
    """A gymnasium env like the members, for :func:`rad_wrappers.oracles.for_env` (``oracle="auto"``),
    and whether it was made here (a ``SubprocVecEnv``'s members live in other processes)."""
    envs = getattr(venv.unwrapped, "envs", None)
    if envs:  # DummyVecEnv: the member itself
        return envs[0], False
    spec = venv.get_attr("spec", indices=[0])[0]
    if spec is None:
        raise OracleError(
            "oracle='auto' needs the members' env id, but they have no spec (not made by gym.make): "
            "pass oracle=rad_wrappers.oracles.for_env(env) built on one member",
            "oracle",
        )
    return gym.make(spec), True


def _member_obs(space: spaces.Space[Any], obs: Any, i: int) -> Any:
    """Member ``i``'s observation of a batched Dict/Tuple observation (SB3 stacks each part)."""
    if isinstance(space, spaces.Dict):
        return {key: _member_obs(sub, obs[key], i) for key, sub in space.spaces.items()}
    if isinstance(space, spaces.Tuple):
        return tuple(_member_obs(sub, part, i) for sub, part in zip(space.spaces, obs))
    return np.asarray(obs)[i]


class VecCCERReward(SignalAccessors, VecEnvWrapper):
    """:class:`~rad_wrappers.CCERReward` for all members of an SB3 ``VecEnv`` in the main process.

    One wrapper over a ``DummyVecEnv`` or ``SubprocVecEnv`` instead of a ``CCERReward`` in every
    member process: the oracle is one object (a learned oracle fits on every member's
    transitions). Each member keeps a neighbourhood stream of its own, drawn exactly as a
    ``CCERReward`` on that member would draw it: member ``i`` is
    ``CCERReward(env_i, oracle, eps, k, ..., seed=member_seeds(seed, N)[i])``, number for number,
    including SB3's seeding (``venv.seed(s)`` then ``reset()`` reseeds member ``i`` from ``s + i``,
    as its ``reset(seed=s + i)`` would) and SB3's auto-reset (the regret of the last step of an
    episode is that of the observation its action was taken on; the next step's is the reset
    observation's; ``terminal_observation`` is untouched).

    Rust calls per step: one :class:`~rad_wrappers.ccer.RegretSignal` serves all members, its
    sampler's row ``i`` given member ``i``'s stream
    (:meth:`~rad_wrappers.NeighbourhoodSampler.reseed_rows`), so each step is one
    ``RegretSignal.compute`` on the batch: an analytic oracle with a Rust kernel (MuJoCo
    locomotion, highway) makes **one** fused sample-score-reduce call (``_core.ccer_step``) for
    all ``N`` members; any other oracle one sampling call, one oracle call on all ``N·K``
    neighbours (and one on the ``N`` observations where ``R(z, a)`` is the oracle's) and one
    reduction. No call crosses a process.

    Each step writes into member ``i``'s ``infos[i]`` the keys of ``CCERReward``:
    ``env_reward``, ``ccer_regret`` and ``neighbour_reward_min`` (floats), and returns the regret
    (``output="regret"``) or ``reward − beta·regret`` (``"utility"``) as the rewards. Put it right
    over the member envs, under ``VecNormalize`` (the oracle scores raw observations).

    Save and load it as ``VecNormalize``: :meth:`save` (atomic) / :meth:`load` (or ``pickle`` and
    :meth:`set_venv`) keep the configuration, the oracle and each member's seed; each member's
    stream restarts from its current seed (its episode seed after a seeded reset), as after
    that reset.

    Args:
        venv: the SB3 vec env.
        oracle: a :class:`~rad_wrappers.oracles.RewardOracle`, a callable ``(obs, actions) -> rewards``
            on batches, or ``"auto"`` (:func:`rad_wrappers.oracles.for_env` on a member).
        eps, k, norm, output, beta, mode, reward_source, update_oracle: as for :class:`~rad_wrappers.CCERReward`.
        seed: an int (member ``i`` gets ``seed + i``), one seed per member, or ``None`` (fresh entropy).

    Example:
        >>> import numpy as np
        >>> from stable_baselines3.common.env_util import make_vec_env
        >>> import rad_wrappers as rw
        >>> from rad_wrappers.sb3 import VecCCERReward
        >>> oracle = rw.oracles.CallableOracle(lambda obs, act: 1.0 - np.abs(obs[:, 2]))
        >>> venv = VecCCERReward(make_vec_env("CartPole-v1", n_envs=2, seed=0), oracle, eps=0.05, seed=0)
        >>> obs = venv.reset()
        >>> obs, regret, dones, infos = venv.step(np.zeros(2, dtype=np.int64))
        >>> regret.shape, bool(np.all(regret >= 0)), sorted(k for k in infos[0] if k.startswith(("ccer", "env_r", "neigh")))
        ((2,), True, ['ccer_regret', 'env_reward', 'neighbour_reward_min'])
        >>> venv.close()
    """

    signal: RegretSignal
    output: str
    beta: float

    def __init__(
        self,
        venv: VecEnv,
        oracle: Any,
        eps: float | np.ndarray,
        k: int = 10,
        norm: str = "linf",
        output: str = "regret",
        beta: float = 1.0,
        seed: int | Sequence[int] | None = None,
        mode: str = "uniform",
        reward_source: str = "auto",
        update_oracle: bool = True,
    ) -> None:
        if not isinstance(venv, VecEnv):
            raise InvalidArgumentError(
                f"`venv` must be a stable-baselines3 VecEnv (DummyVecEnv, SubprocVecEnv), got {type(venv).__name__}; "
                "for a gymnasium VectorEnv use rad_wrappers.VectorCCERReward",
                "venv",
            )
        self.output = check_choice(output, "output", _OUTPUTS)
        self.beta = check_real(beta, "beta", meaning="the caution weight")
        seeds = member_seeds(seed, venv.num_envs)
        if isinstance(oracle, str):
            if oracle != "auto":
                raise UnknownChoiceError(f"unknown oracle {oracle!r}: pass a RewardOracle, a callable, or 'auto'", "oracle")
            from rad_wrappers.oracles.selection import for_env

            member, made = _member_env(venv)
            oracle = for_env(member)
            if made:
                member.close()
        super().__init__(venv)
        # One signal for all members: row i of its sampler draws member i's stream (row 0 of seed s_i,
        # what a CCERReward seeded s_i draws), so a step is one compute on the batch.
        self.signal = RegretSignal(venv.observation_space, oracle, eps, k, norm, mode, seeds[0], reward_source, update_oracle)
        self.signal.sampler.reseed_rows(list(range(venv.num_envs)), seeds)
        bind_scene_oracle(self.signal.oracle, venv)
        self._scene = False
        self.seed_per_member = seeds
        self._pending_seeds: list[int | None] | None = None
        self._last_obs: Any = None
        self._actions: np.ndarray | None = None

    # ------------------------------------------------------------------------------------- seeding
    def seed(self, seed: int | None = None) -> Sequence[int | None]:
        """Seeds the members (SB3: member ``i`` gets ``seed + i`` at the next reset) and, at that
        reset, restarts member ``i``'s neighbourhood stream from its reset seed."""
        seeds = self.venv.seed(seed)
        self._pending_seeds = list(seeds)
        return seeds

    def _reset_seeds_to_apply(self) -> list[int | None]:
        """The seeds the coming ``reset`` passes to the members: the last :meth:`seed`'s, or those
        set on the base vec env directly (``venv.unwrapped.seed(s)``)."""
        if self._pending_seeds is not None:
            seeds = self._pending_seeds
        else:
            seeds = list(getattr(self.venv.unwrapped, "_seeds", [None] * self.num_envs))
        self._pending_seeds = None
        return seeds

    # ----------------------------------------------------------------------------------- stepping
    def reset(self) -> VecEnvObs:
        """Resets the members; a member reset with a seed restarts its stream, as ``CCERReward.reset(seed=...)`` does."""
        seeds = self._reset_seeds_to_apply()
        obs = self.venv.reset()
        # As CCERReward.reset(seed=s) does (RegretSignal.reseed), per member: stream 0 of its episode seed.
        reseeded = [(i, _episode_seed(self.seed_per_member[i], int(s))) for i, s in enumerate(seeds) if s is not None]
        if reseeded:
            self.signal.sampler.reseed_rows([i for i, _ in reseeded], [e for _, e in reseeded])
        self._last_obs = obs
        return obs

    def step_async(self, actions: np.ndarray) -> None:
        """Checks the ``N`` actions (before the members see them) and sends them."""
        self._actions = self._checked_actions(np.array(actions, copy=True))
        self._scene = scene_before_step(self.signal.oracle, self.venv, None if self.signal.sampler.flattened else self._last_obs)
        self.venv.step_async(actions)

    def step_wait(self) -> VecEnvStepReturn:
        if self._last_obs is None or self._actions is None:
            raise gym.error.ResetNeeded("call reset() before step() on a VecCCERReward env")
        try:
            obs, rewards, dones, infos = self.venv.step_wait()
            dtype = np.asarray(rewards).dtype if np.asarray(rewards).dtype.kind == "f" else np.dtype(np.float64)
            env_rewards = np.asarray(rewards, dtype=np.float64).reshape(self.num_envs)
            regret, nb_min = self._regrets(self._last_obs, self._actions, env_rewards)
        finally:
            if self._scene:
                self.signal.oracle.after_step()
                self._scene = False
        for i, info in enumerate(infos):
            info[ENV_REWARD] = float(env_rewards[i])
            info[CCER_REGRET] = float(regret[i])
            info[NEIGHBOUR_REWARD_MIN] = float(nb_min[i])
        self._last_obs = obs
        self._actions = None
        new = regret if self.output == "regret" else env_rewards - self.beta * regret
        return obs, new.astype(dtype), dones, infos

    def _checked_actions(self, actions: np.ndarray) -> np.ndarray:
        """The ``N`` actions, checked as :class:`~rad_wrappers.CCERReward` checks one."""
        n, space = self.num_envs, self.action_space
        if isinstance(space, spaces.Discrete):
            flat = actions.reshape(-1) if actions.size == n else actions
            ok = flat.shape == (n,) and flat.dtype.kind in "iuf" and bool(np.all(flat == np.round(flat)))
            ok = ok and bool(np.all((flat >= space.start) & (flat < space.start + space.n)))
            if not ok:
                raise InvalidArgumentError(
                    f"`actions` {actions!r} are not {n} actions of {space}: pass one int in "
                    f"[{int(space.start)}, {int(space.start) + int(space.n) - 1}] per member",
                    "actions",
                )
            return flat
        if isinstance(space, spaces.Box):
            if actions.size != n * int(np.prod(space.shape)):
                raise ShapeError(
                    f"`actions` has shape {actions.shape} but {n} members of {space} take [{n}, *{space.shape}]", "actions"
                )
            return actions.reshape((n, *space.shape))
        if len(actions) != n:
            raise ShapeError(f"`actions` has {len(actions)} rows for {n} members: pass one action per member", "actions")
        return actions

    def _regrets(self, last: Any, actions: np.ndarray, env_rewards: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """``(regret, neighbour minimum)`` of the ``N`` members' transitions, each from the member's own
        stream: one ``RegretSignal.compute`` on the batch (one fused Rust call, or one sampling call,
        one oracle call and one reduction), which also feeds ``oracle.update``."""
        n = self.num_envs
        batch = [_member_obs(self.observation_space, last, i) for i in range(n)] if self.signal.sampler.flattened else last
        out = self.signal.compute(batch, actions, env_rewards)
        return out[CCER_REGRET], out[NEIGHBOUR_REWARD_MIN]

    # ------------------------------------------------------------------------------ save and load
    def __getstate__(self) -> dict[str, Any]:
        """The configuration, oracle and member seeds, without the vec env (which need not pickle).
        The signal pickles itself (its sampler keeps each member's row seed)."""
        state = self.__dict__.copy()
        for key in ("venv", "class_attributes", "_last_obs", "_actions", "_pending_seeds", "_scene"):
            state.pop(key, None)
        return state

    def __setstate__(self, state: dict[str, Any]) -> None:
        """Restores a pickled wrapper; call :meth:`set_venv` before using it."""
        self.__dict__.update(state)
        self.venv = None  # type: ignore[assignment]
        self._last_obs = None
        self._actions = None
        self._pending_seeds = None
        self._scene = False

    def set_venv(self, venv: VecEnv) -> None:
        """Wraps ``venv`` (after unpickling or :meth:`load`): it must have the saved number of members and spaces."""
        if self.venv is not None:
            raise InvalidArgumentError("this VecCCERReward already wraps a vec env: build a new one, or load a saved one", "venv")
        if venv.num_envs != self.num_envs:
            raise InvalidArgumentError(
                f"`venv` has {venv.num_envs} members but the wrapper was saved with {self.num_envs}: pass a vec env "
                f"of {self.num_envs}, or build a new VecCCERReward",
                "venv",
            )
        if venv.observation_space != self.observation_space:
            raise InvalidArgumentError(
                f"`venv` observes {venv.observation_space} but the wrapper was saved for {self.observation_space}", "venv"
            )
        self.venv = venv
        self.class_attributes = dict(inspect.getmembers(self.__class__))
        self.render_mode = venv.render_mode
        bind_scene_oracle(self.signal.oracle, venv)

    def save(self, path: str) -> None:
        """Pickles the wrapper (configuration, oracle, member seeds) to ``path``, as ``VecNormalize.save``;
        atomically (a temporary file renamed over ``path``), so a reader never sees half a file."""
        data = pickle.dumps(self)

        def write(tmp: str) -> None:
            with open(tmp, "wb") as f:
                f.write(data)

        atomic_write(path, write)

    @staticmethod
    def load(path: str, venv: VecEnv) -> VecCCERReward:
        """A wrapper :meth:`save` wrote, over ``venv``."""
        with open(path, "rb") as f:
            wrapper = pickle.load(f)
        if not isinstance(wrapper, VecCCERReward):
            raise InvalidArgumentError(f"`path` {path!r} holds a {type(wrapper).__name__}, not a VecCCERReward", "path")
        wrapper.set_venv(venv)
        return wrapper
