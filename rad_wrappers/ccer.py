"""The CCER regret signal as Gymnasium wrappers (section 4.1 of the paper).

At each step the agent acted on observation ``z_t`` with action ``a_t``; the
wrapper scores ``K`` neighbours ``s ∈ N(z_t)`` with a reward oracle and computes
the contradictory regret

    ``ccer_regret = R(z_t, a_t) − min_{s ∈ N(z_t)} R(s, a_t)``

where ``R(z_t, a_t)`` is the env's own reward (or the oracle's). ``z_t`` itself
belongs to ``N(z_t)``, so the minimum runs over the K samples and ``z_t`` and the
regret is never negative, even where the oracle's errors would say otherwise.
"""

from __future__ import annotations

from typing import Any, SupportsFloat

import gymnasium as gym
import numpy as np
from gymnasium import spaces
from gymnasium.core import ActType, ObsType
from gymnasium.vector import VectorEnv, VectorWrapper
from gymnasium.vector.utils import iterate
from gymnasium.vector.vector_env import ArrayType, AutoresetMode

from rad_wrappers import _core
from rad_wrappers.error import InvalidArgumentError, OracleError, UnknownChoiceError
from rad_wrappers.neighbourhood import NeighbourhoodSampler, resolve_seed
from rad_wrappers.oracles.base import KernelOracle, RewardOracle
from rad_wrappers.validation import check_choice, check_real

__all__ = [
    "CCERReward",
    "VectorCCERReward",
    "RegretSignal",
    "CCER_REGRET",
    "NEIGHBOUR_REWARD_MIN",
    "OBSERVED_REWARD",
    "ENV_REWARD",
]

#: ``info`` key (and :meth:`RegretSignal.compute` key) of the per-step regret ``R(z_t, a_t) − min_{N(z_t)} R(·, a_t)``.
CCER_REGRET = "ccer_regret"
#: ``info`` / :meth:`RegretSignal.compute` key of the smallest reward over ``N(z_t)`` (``z_t`` included).
NEIGHBOUR_REWARD_MIN = "neighbour_reward_min"
#: :meth:`RegretSignal.compute` key of ``R(z_t, a_t)``, the reward the minimum is subtracted from.
OBSERVED_REWARD = "observed_reward"
#: ``info`` key of the env's own reward (whatever the wrapper returns as its reward).
ENV_REWARD = "env_reward"

_OUTPUTS = ("regret", "utility")
_SOURCES = ("auto", "env", "oracle")


def _episode_seed(seed: int, reset_seed: int) -> int:
    """The sampler seed for an episode started by ``reset(seed=reset_seed)``."""
    return int(np.random.SeedSequence([seed, reset_seed]).generate_state(1, np.uint64)[0])


class RegretSignal:
    """The per-step CCER computation shared by :class:`CCERReward` and :class:`VectorCCERReward`.

    There is one route: :meth:`compute` on a batch (:meth:`compute_one` is :meth:`compute` on a
    batch of one). One Rust call draws the neighbourhoods of the whole batch, one oracle call
    scores all ``N·K`` neighbours, one Rust call (``_core.ccer_regret``) reduces them; an analytic
    oracle with a Rust kernel (a :class:`~rad_wrappers.oracles.base.KernelOracle`) does all three
    in one Rust call (``_core.ccer_step``), with the same numbers. Either way the Rust core's
    reduction owns the rule that ``z_t ∈ N(z_t)``: its own reward joins the minimum, so the
    regret is never negative. Either way the real transitions then reach ``oracle.update``
    (when ``update_oracle``).

    Args:
        observation_space: the space of one observation.
        oracle: the reward oracle ``R(s, a)``.
        eps, k, norm, mode, seed: as for :class:`~rad_wrappers.NeighbourhoodSampler`.
        reward_source: ``"env"`` (``R(z_t, a_t)`` is the env's reward), ``"oracle"``, or ``"auto"``
            (the env's for an exact oracle, the oracle's otherwise).
        update_oracle: feed the real transitions to ``oracle.update`` (learned oracles fit on them).
        fused: let analytic oracles with a Rust kernel run sampling, scoring and the reduction
            in one Rust call (same numbers as the general path, less overhead).
    """

    oracle: RewardOracle
    sampler: NeighbourhoodSampler
    base_seed: int
    reward_source: str
    update_oracle: bool
    _fused: _core.LocomotionRewardKernel | _core.HighwayRewardKernel | None

    def __init__(
        self,
        observation_space: gym.Space[Any],
        oracle: RewardOracle,
        eps: float | np.ndarray,
        k: int,
        norm: str,
        mode: str,
        seed: int | None,
        reward_source: str,
        update_oracle: bool,
        fused: bool = True,
    ) -> None:
        if not callable(oracle):
            raise OracleError(
                f"`oracle` must be a RewardOracle or a callable (obs, actions) -> rewards, got {type(oracle).__name__}; "
                "pass rad_wrappers.oracles.for_env(env) or 'auto'",
                "oracle",
            )
        if not isinstance(oracle, RewardOracle):
            from rad_wrappers.oracles.callable import CallableOracle

            oracle = CallableOracle(oracle)
        reward_source = check_choice(reward_source, "reward_source", _SOURCES)
        self.oracle = oracle
        if reward_source == "auto":
            reward_source = "env" if getattr(oracle, "exact", False) else "oracle"
        self.sampler = NeighbourhoodSampler(observation_space, eps, k=k, norm=norm, mode=mode, seed=seed)
        self.base_seed = self.sampler.seed
        self.reward_source = reward_source
        self.update_oracle = bool(update_oracle)
        # Analytic oracles with a Rust kernel take the fused path: one call per step (Box spaces only:
        # the uint8 parts of a mixed Dict/Tuple are rounded to whole levels outside the kernel).
        plain = self.sampler.pixel_columns is None
        self._fused = oracle.kernel if isinstance(oracle, KernelOracle) and fused and plain else None

    def __getstate__(self) -> dict[str, Any]:
        """Pickles without the fused kernel (the oracle's extension object): it is the oracle's again on load."""
        state = dict(self.__dict__)
        state["_fused"] = state["_fused"] is not None
        return state

    def __setstate__(self, state: dict[str, Any]) -> None:
        fused = bool(state.pop("_fused"))
        self.__dict__.update(state)
        self._fused = self.oracle.kernel if fused else None  # type: ignore[attr-defined]

    def compute_one(self, observation: Any, action: Any, env_reward: float) -> tuple[float, float]:
        """``(ccer_regret, neighbour_reward_min)`` of one transition (a single env's step): :meth:`compute` on a batch of one."""
        batch = [observation] if isinstance(observation, (dict, tuple)) else np.asarray(observation)[None]
        out = self.compute(batch, np.asarray(action)[None], np.asarray([env_reward], dtype=np.float64))
        return float(out[CCER_REGRET][0]), float(out[NEIGHBOUR_REWARD_MIN][0])

    def reseed(self, reset_seed: int) -> None:
        """Restart the neighbourhood streams for an episode begun with ``reset(seed=reset_seed)``."""
        self.sampler.reseed(_episode_seed(self.base_seed, reset_seed))

    def _oracle_view(self, flat: np.ndarray) -> np.ndarray:
        """Flattened rows ``[M, D]`` in the shape oracles take: the env's own for Box spaces (a flattened Dict/Tuple's is ``(D,)``)."""
        return flat.reshape((flat.shape[0],) + self.sampler.obs_shape)

    def _flat(self, observations: Any, n: int) -> np.ndarray:
        """The ``N`` observations as checked, C-ordered flattened rows ``[N, D]`` of the sampler's dtype."""
        flat, _ = self.sampler.flat_batch(observations)
        return flat if flat.shape[0] == n else flat.reshape(n, -1)

    def _reduce(self, flat: np.ndarray, actions: np.ndarray, env_rewards: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """``(regret, neighbour minimum, R(z, a))`` of the rows: sample, score, reduce (``z`` joins the minimum in the core)."""
        if self._fused is not None:
            acts = np.asarray(actions, dtype=np.float64).reshape(flat.shape[0], -1)
            env_r = env_rewards if self.reward_source == "env" else None
            return _core.ccer_step(self.sampler.kernel, self._fused, flat, acts, env_r)
        n, k = flat.shape[0], self.sampler.k
        neighbours = self.sampler.sample_flat(flat).reshape(n * k, -1)
        nb_rewards = self.oracle(self._oracle_view(neighbours), np.repeat(actions, k, axis=0)).reshape(n, k)
        observed = self.oracle(self._oracle_view(flat), actions) if self.reward_source == "oracle" else env_rewards
        regret, nb_min = _core.ccer_regret(np.asarray(observed, dtype=np.float64), np.asarray(nb_rewards, dtype=np.float64))
        return regret, nb_min, observed

    def compute(
        self, observations: Any, actions: np.ndarray, env_rewards: np.ndarray, valid: np.ndarray | None = None
    ) -> dict[str, np.ndarray]:
        """Regret of a batch of ``N`` transitions.

        Args:
            observations: the ``N`` observations the agent acted on (a batch, or a list of dicts/tuples).
            actions: the ``N`` actions taken.
            env_rewards: the ``N`` rewards the env paid.
            valid: which rows are real transitions (an autoreset step is not); only those reach ``oracle.update``.

        Returns:
            :data:`CCER_REGRET`, :data:`NEIGHBOUR_REWARD_MIN` and :data:`OBSERVED_REWARD` (``R(z_t, a_t)``), each ``[N]``.
        """
        actions = np.asarray(actions)
        n = len(actions)
        flat = self._flat(observations, n)
        env_rewards = np.ascontiguousarray(env_rewards, dtype=np.float64).reshape(n)
        regret, nb_min, observed = self._reduce(flat, actions, env_rewards)
        if self.update_oracle:
            rows = slice(None) if valid is None else np.asarray(valid, dtype=bool)
            if valid is None or rows.any():  # type: ignore[union-attr]
                self.oracle.update(self._oracle_view(flat)[rows], actions[rows], env_rewards[rows])
        return {CCER_REGRET: regret, NEIGHBOUR_REWARD_MIN: nb_min, OBSERVED_REWARD: observed}


def check_output(output: str, beta: float) -> None:
    """Checks a regret wrapper's ``output`` (``"regret"`` or ``"utility"``) and its caution weight ``beta``."""
    check_choice(output, "output", _OUTPUTS)
    check_real(beta, "beta", meaning="the caution weight")


def _check_action(space: gym.Space[Any], action: Any) -> None:
    """An :class:`InvalidArgumentError` naming ``action`` for an action the env could only reject with an assertion.

    A Discrete action must be one whole number in the space's range; a Box action must have the space's
    number of entries (its dtype and bounds are the env's business: many envs take float64 actions, or clip)."""
    if isinstance(space, spaces.Discrete):
        try:
            arr = np.asarray(action)
            ok = arr.size == 1 and arr.dtype.kind in "iuf" and float(arr.reshape(())) == int(arr.reshape(()))
            ok = ok and int(space.start) <= int(arr.reshape(())) < int(space.start) + int(space.n)
        except (TypeError, ValueError, OverflowError):
            ok = False
        if not ok:
            raise InvalidArgumentError(
                f"`action` {action!r} is not in the env's action space {space}: pass one int in "
                f"[{int(space.start)}, {int(space.start) + int(space.n) - 1}]",
                "action",
            )
    elif isinstance(space, spaces.Box) and np.size(action) != int(np.prod(space.shape)):
        raise InvalidArgumentError(
            f"`action` has {np.size(action)} entries but the env's action space {space} takes {int(np.prod(space.shape))}: "
            "pass an action of that shape",
            "action",
        )


def bind_scene_oracle(oracle: RewardOracle, env: Any) -> None:
    """Binds a ``scene_dependent`` oracle to ``env``, the env a regret wrapper wraps (its scenes are that env's, all members)."""
    if getattr(oracle, "scene_dependent", False):
        oracle.bind(env)  # type: ignore[attr-defined]


def scene_before_step(oracle: RewardOracle, env: Any, observations: Any) -> bool:
    """For a ``scene_dependent`` oracle (:attr:`RewardOracle.scene_dependent`): binds it to ``env`` if it is
    unbound and lets it take the scene before the step (``observations``: the batch acted on, one per
    member). Whether the oracle is one (call ``oracle.after_step()`` then)."""
    if not getattr(oracle, "scene_dependent", False):
        return False
    if getattr(oracle, "env", None) is None:
        oracle.bind(env)  # type: ignore[attr-defined]
    oracle.before_step(observations)
    return True


def _resolve_oracle(oracle: Any, env: Any) -> Any:
    if isinstance(oracle, str):
        if oracle != "auto":
            raise UnknownChoiceError(f"unknown oracle {oracle!r}: pass a RewardOracle, a callable, or 'auto'", "oracle")
        from rad_wrappers.oracles.selection import for_env

        return for_env(env)
    return oracle


class SignalAccessors:
    """The accessors of anything that holds a :class:`RegretSignal` as ``signal``: the wrappers here,
    :class:`~rad_wrappers.sb3.VecCCERReward` and :class:`~rad_wrappers.torchrl.CCERTransform`."""

    signal: RegretSignal

    @property
    def oracle(self) -> RewardOracle:
        """The reward oracle."""
        return self.signal.oracle

    @property
    def sampler(self) -> NeighbourhoodSampler:
        """The neighbourhood sampler (row ``i`` of a batch: member ``i``'s stream)."""
        return self.signal.sampler

    @property
    def update_oracle(self) -> bool:
        """Whether real transitions are fed to the oracle (freeze it for evaluation with ``False``)."""
        return self.signal.update_oracle

    @update_oracle.setter
    def update_oracle(self, value: bool) -> None:
        self.signal.update_oracle = bool(value)


class _RegretOutput(SignalAccessors):
    """What :class:`CCERReward` and :class:`VectorCCERReward` share: the signal, the output, the accessors."""

    signal: RegretSignal
    output: str
    beta: float

    def _init_regret(
        self, env: Any, observation_space: gym.Space[Any], oracle: Any, eps: Any, k: int, norm: str, output: str,
        beta: float, seed: int, mode: str, reward_source: str, update_oracle: bool,
    ) -> None:  # fmt: skip
        check_output(output, beta)
        self.output = output
        self.beta = float(beta)
        self.signal = RegretSignal(observation_space, _resolve_oracle(oracle, env), eps, k, norm, mode, seed, reward_source, update_oracle)
        bind_scene_oracle(self.signal.oracle, env)


class CCERReward(_RegretOutput, gym.Wrapper[ObsType, ActType, ObsType, ActType], gym.utils.RecordConstructorArgs):
    """Adds the CCER regret to each step: as the reward, or subtracted from it.

    ``info`` always carries ``env_reward`` (the env's own reward), ``ccer_regret`` and
    ``neighbour_reward_min`` (the smallest reward over ``N(z_t)``), so nothing of the
    env's signal is lost whichever ``output`` is chosen.

    Args:
        env: the env.
        oracle: the reward oracle scoring neighbour states: a
            :class:`~rad_wrappers.oracles.RewardOracle`, a callable ``(obs, actions) -> rewards``,
            or ``"auto"`` for :func:`rad_wrappers.oracles.for_env`.
        eps: neighbourhood radius (scalar or per feature; [0, 1] units for uint8 images).
        k: neighbours sampled per step (the paper uses 10).
        norm: ``"linf"`` (the paper's) or ``"l2"``.
        output: ``"regret"`` returns the regret as the reward (what RAD-DRN minimises);
            ``"utility"`` returns ``reward − beta·regret``.
        beta: the caution weight of ``"utility"``.
        seed: seed of the neighbourhood streams; ``reset(seed=s)`` restarts them from
            (seed, s), so a seeded reset replays the same regrets.
        mode: ``"uniform"`` or ``"sign"`` sampling (see the sampler).
        reward_source: where ``R(z_t, a_t)`` comes from: the ``"env"``, the ``"oracle"``, or
            ``"auto"`` (default): the env's reward when ``oracle.exact``, the oracle's otherwise.
            With an approximate oracle, ``env reward − min oracle(neighbours)`` mixes the oracle's
            own error (on Hopper-v5 ~0.08 mean, against a mean regret of 0.029 at eps = 3/255,
            docs/benchmarks.md) into the regret; the oracle's own ``R(z_t, a_t)`` cancels it.
        update_oracle: feed each real transition to ``oracle.update``; set to ``False`` to
            freeze a learned oracle for evaluation.

    Example:
        >>> import gymnasium as gym
        >>> import numpy as np
        >>> import rad_wrappers as rw
        >>> env = gym.make("CartPole-v1")
        >>> oracle = rw.oracles.CallableOracle(lambda obs, act: 1.0 - np.abs(obs[:, 2]))
        >>> env = rw.CCERReward(env, oracle, eps=0.05, k=10, seed=0)
        >>> obs, _ = env.reset(seed=0)
        >>> obs, regret, *_, info = env.step(0)
        >>> bool(regret == info["ccer_regret"] >= 0), info["env_reward"]
        (True, 1.0)
    """

    def __init__(
        self,
        env: gym.Env[ObsType, ActType],
        oracle: Any,
        eps: float | np.ndarray,
        k: int = 10,
        norm: str = "linf",
        output: str = "regret",
        beta: float = 1.0,
        seed: int | None = None,
        mode: str = "uniform",
        reward_source: str = "auto",
        update_oracle: bool = True,
    ) -> None:
        seed = resolve_seed(seed)
        gym.utils.RecordConstructorArgs.__init__(
            self, oracle=oracle, eps=eps, k=k, norm=norm, output=output, beta=beta, seed=seed,
            mode=mode, reward_source=reward_source, update_oracle=update_oracle,
        )  # fmt: skip
        gym.Wrapper.__init__(self, env)
        self._init_regret(env, env.observation_space, oracle, eps, k, norm, output, beta, seed, mode, reward_source, update_oracle)
        self._last_obs: Any = None

    def reset(self, *, seed: int | None = None, options: dict[str, Any] | None = None) -> tuple[ObsType, dict[str, Any]]:
        """Resets the env; a seeded reset also restarts the neighbourhood streams."""
        obs, info = self.env.reset(seed=seed, options=options)
        if seed is not None:
            self.signal.reseed(seed)
        self._last_obs = obs
        return obs, info

    def step(self, action: ActType) -> tuple[ObsType, SupportsFloat, bool, bool, dict[str, Any]]:
        """Steps the env and returns the regret (or the utility) as the reward."""
        if self._last_obs is None:
            raise gym.error.ResetNeeded("call reset() before step() on a CCERReward env")
        _check_action(self.env.action_space, action)
        scene = scene_before_step(self.signal.oracle, self.env, None if self.sampler.flattened else np.asarray(self._last_obs)[None])
        try:
            obs, reward, terminated, truncated, info = self.env.step(action)
            reward = float(reward)
            regret, nb_min = self.signal.compute_one(self._last_obs, action, reward)
        finally:
            if scene:
                self.signal.oracle.after_step()
        info = dict(info)
        info[ENV_REWARD] = reward
        info[CCER_REGRET] = regret
        info[NEIGHBOUR_REWARD_MIN] = nb_min
        self._last_obs = obs
        new_reward = regret if self.output == "regret" else reward - self.beta * regret
        return obs, new_reward, terminated, truncated, info


class VectorCCERReward(_RegretOutput, VectorWrapper, gym.utils.RecordConstructorArgs):
    """:class:`CCERReward` for a Gymnasium ``VectorEnv``: all members in one Rust call per step.

    Member ``i`` draws its neighbours from a random stream of its own. With the default
    next-step autoreset, the step that resets a finished member carries no transition,
    so its regret is 0. ``infos`` carries ``env_reward``, ``ccer_regret`` and
    ``neighbour_reward_min`` as arrays over the members.

    Args:
        env: the vector env.
        oracle, eps, k, norm, output, beta, seed, mode, reward_source, update_oracle:
            as for :class:`CCERReward`; the oracle must take batches (all built-in ones do).

    Example:
        >>> import gymnasium as gym
        >>> import numpy as np
        >>> import rad_wrappers as rw
        >>> envs = gym.make_vec("CartPole-v1", num_envs=3, vectorization_mode="sync")
        >>> oracle = rw.oracles.CallableOracle(lambda obs, act: 1.0 - np.abs(obs[:, 2]))
        >>> envs = rw.VectorCCERReward(envs, oracle, eps=0.05, seed=0)
        >>> obs, _ = envs.reset(seed=0)
        >>> obs, regret, *_, infos = envs.step(np.zeros(3, dtype=np.int64))
        >>> regret.shape, bool(np.all(regret >= 0))
        ((3,), True)
        >>> envs.close()
    """

    def __init__(
        self,
        env: VectorEnv[ObsType, ActType, ArrayType],
        oracle: Any,
        eps: float | np.ndarray,
        k: int = 10,
        norm: str = "linf",
        output: str = "regret",
        beta: float = 1.0,
        seed: int | None = None,
        mode: str = "uniform",
        reward_source: str = "auto",
        update_oracle: bool = True,
    ) -> None:
        seed = resolve_seed(seed)
        gym.utils.RecordConstructorArgs.__init__(
            self, oracle=oracle, eps=eps, k=k, norm=norm, output=output, beta=beta, seed=seed,
            mode=mode, reward_source=reward_source, update_oracle=update_oracle,
        )  # fmt: skip
        VectorWrapper.__init__(self, env)
        self._init_regret(env, env.single_observation_space, oracle, eps, k, norm, output, beta, seed, mode, reward_source, update_oracle)
        self._autoreset_mode = env.metadata.get("autoreset_mode", AutoresetMode.NEXT_STEP)
        self._last_obs: Any = None
        self._resetting = np.zeros(self.num_envs, dtype=bool)

    def reset(self, *, seed: int | list[int] | None = None, options: dict[str, Any] | None = None) -> tuple[ObsType, dict[str, Any]]:
        """Resets the members; a seeded reset also restarts the neighbourhood streams."""
        obs, info = self.env.reset(seed=seed, options=options)  # type: ignore[arg-type]  # gymnasium's VectorEnv.reset annotates int | None; the vector envs take a list of seeds too
        if seed is not None:
            first = seed if isinstance(seed, int) else int(seed[0] if seed[0] is not None else 0)
            self.signal.reseed(first)
        self._last_obs = obs
        self._resetting[:] = False
        return obs, info

    def step(self, actions: ActType) -> tuple[ObsType, np.ndarray, ArrayType, ArrayType, dict[str, Any]]:
        """Steps all members; one neighbourhood draw and one oracle call for the batch."""
        if self._last_obs is None:
            raise gym.error.ResetNeeded("call reset() before step() on a VectorCCERReward env")
        scene = scene_before_step(self.signal.oracle, self.env, None if self.sampler.flattened else self._last_obs)
        try:
            obs, rewards, terminated, truncated, infos = self.env.step(actions)
            rewards = np.asarray(rewards, dtype=np.float64)
            last = self._last_obs
            if self.sampler.flattened:  # Dict/Tuple members: one observation each
                last = list(iterate(self.observation_space, last))
            out = self.signal.compute(last, np.asarray(actions), rewards, valid=~self._resetting)
        finally:
            if scene:
                self.signal.oracle.after_step()
        regret = np.where(self._resetting, 0.0, out[CCER_REGRET])
        nb_min = np.where(self._resetting, rewards, out[NEIGHBOUR_REWARD_MIN])
        infos = dict(infos)
        infos[ENV_REWARD] = rewards
        infos[CCER_REGRET] = regret
        infos[NEIGHBOUR_REWARD_MIN] = nb_min
        self._last_obs = obs
        if self._autoreset_mode == AutoresetMode.NEXT_STEP:
            self._resetting = np.logical_or(terminated, truncated)
        new = regret if self.output == "regret" else rewards - self.beta * regret
        return obs, new, terminated, truncated, infos
