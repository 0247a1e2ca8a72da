"""``CCERTransform``: the CCER regret signal as a torchrl ``Transform`` (section 4.1 of the paper).

The transform does for a torchrl env what :class:`~rad_wrappers.CCERReward` does for a gymnasium
one, through the same :class:`~rad_wrappers.ccer.RegretSignal`: at every step it scores ``K``
neighbours of the observation the agent acted on and writes, under ``"next"``,

- ``ccer_regret``: ``R(z_t, a_t) − min_{s∈N(z_t)} R(s, a_t)`` (never negative: ``z_t`` joins the minimum);
- ``neighbour_reward_min``: that minimum;
- ``env_reward``: the env's own reward, when ``output`` replaces ``reward``.

A batched env (``ParallelEnv``, ``SerialEnv``, a vectorised ``GymEnv``) is one batch: its members'
neighbourhoods are drawn, scored and reduced in one Rust call per step, member ``i`` from a random
stream of its own (as :class:`~rad_wrappers.VectorCCERReward` draws them).
"""

from __future__ import annotations

import math
from typing import Any

import gymnasium as gym
import numpy as np
import torch
from tensordict import TensorDictBase
from torchrl.data import Composite, Unbounded
from torchrl.envs.transforms import Transform

from rad_wrappers.ccer import CCER_REGRET, ENV_REWARD, NEIGHBOUR_REWARD_MIN, RegretSignal, SignalAccessors, check_output
from rad_wrappers.error import InvalidArgumentError, OracleError
from rad_wrappers.neighbourhood import resolve_seed
from rad_wrappers.torchrl._specs import actions_as_env_takes, box_from_spec, gym_env_of, leaf_spec

__all__ = ["CCERTransform"]


class CCERTransform(SignalAccessors, Transform):  # type: ignore[misc]
    """Writes the CCER regret of each step into the tensordict; optionally pays it as the reward.

    Args:
        oracle: the reward oracle scoring neighbour states (a :class:`~rad_wrappers.oracles.RewardOracle`
            or a callable ``(obs, actions) -> rewards``), or ``"auto"``: :func:`rad_wrappers.oracles.for_env`
            of the gymnasium env under a ``GymEnv`` (a batched env has none to ask: pass the oracle,
            e.g. ``rw.oracles.for_env(gym.make(env_id))``).
        eps: neighbourhood radius (scalar or per feature).
        k: neighbours sampled per step (the paper uses 10).
        norm: ``"linf"`` (the paper's) or ``"l2"``.
        output: ``None`` (default) leaves ``reward`` alone; ``"regret"`` pays the regret as the reward
            and ``"utility"`` pays ``reward − beta·regret``, both keeping the env's under ``env_reward``.
        beta: the caution weight of ``"utility"``.
        seed: seed of the neighbourhood streams (:meth:`reseed` restarts them as ``CCERReward.reset(seed=s)`` does).
        mode: ``"uniform"`` or ``"sign"`` sampling (see :class:`~rad_wrappers.NeighbourhoodSampler`).
        reward_source: ``"auto"``, ``"env"`` or ``"oracle"``, as for :class:`~rad_wrappers.CCERReward`.
        update_oracle: feed each real transition to ``oracle.update`` (learned oracles fit on them).
        observation_space: the gymnasium space of one observation; ``None`` derives a ``Box`` from the
            env's spec of ``observation_key`` (its bounds when ``Bounded``).
        observation_key, action_key, reward_key: where the transition is read.

    Example:
        >>> import numpy as np
        >>> import rad_wrappers as rw
        >>> from torchrl.envs import GymEnv, TransformedEnv
        >>> from rad_wrappers.torchrl import CCERTransform
        >>> oracle = rw.oracles.CallableOracle(lambda obs, act: 1.0 - np.abs(obs[:, 2]))
        >>> env = TransformedEnv(GymEnv("CartPole-v1"), CCERTransform(oracle, eps=0.05, seed=0))
        >>> _ = env.set_seed(0)
        >>> td = env.rollout(5)
        >>> td["next", "ccer_regret"].shape, bool((td["next", "ccer_regret"] >= 0).all())
        (torch.Size([5, 1]), True)
    """

    def __init__(
        self,
        oracle: Any,
        eps: float | np.ndarray,
        k: int = 10,
        norm: str = "linf",
        output: str | None = None,
        beta: float = 1.0,
        seed: int | None = None,
        mode: str = "uniform",
        reward_source: str = "auto",
        update_oracle: bool = True,
        observation_space: gym.Space[Any] | None = None,
        observation_key: Any = "observation",
        action_key: Any = "action",
        reward_key: Any = "reward",
    ) -> None:
        if output is not None:
            check_output(output, beta)
        if isinstance(oracle, str) and oracle != "auto":
            raise OracleError(f"unknown oracle {oracle!r}: pass a RewardOracle, a callable, or 'auto'", "oracle")
        out_keys = [CCER_REGRET, NEIGHBOUR_REWARD_MIN] + ([ENV_REWARD] if output is not None else [])
        super().__init__(in_keys=[observation_key, action_key, reward_key], out_keys=out_keys)
        self.observation_key, self.action_key, self.reward_key = observation_key, action_key, reward_key
        self.output = output
        self.beta = float(beta)
        self.seed = resolve_seed(seed)
        self._oracle = oracle
        self._args: dict[str, Any] = dict(eps=eps, k=k, norm=norm, mode=mode, reward_source=reward_source, update_oracle=update_oracle)
        self._observation_space = observation_space
        self._signal: RegretSignal | None = None
        self._pending_reseed: int | None = None
        self._action_spec: Any = None
        if observation_space is not None and not isinstance(oracle, str):
            self._build(observation_space, oracle)

    # ---------------------------------------------------------------- the signal

    def _build(self, space: gym.Space[Any], oracle: Any) -> RegretSignal:
        if getattr(oracle, "scene_dependent", False):
            raise OracleError(
                f"{type(oracle).__name__} reads the env's scene as it stands before each step, and a torchrl transform "
                "only sees the step after it: use rad_wrappers.CCERReward under the GymEnv, or an oracle of the "
                "observation alone (rad_wrappers.oracles.for_env(env, prefer='analytic'))",
                "oracle",
            )
        a = self._args
        self._signal = RegretSignal(
            space, oracle, a["eps"], a["k"], a["norm"], a["mode"], self.seed, a["reward_source"], a["update_oracle"]
        )
        if self._pending_reseed is not None:
            self._signal.reseed(self._pending_reseed)
            self._pending_reseed = None
        return self._signal

    @property  # SignalAccessors reads `signal`; here it is built once the env's spec is known
    def signal(self) -> RegretSignal:  # type: ignore[override]
        """The :class:`~rad_wrappers.ccer.RegretSignal` (built once the transform knows its env's observation spec)."""
        if self._signal is not None:
            return self._signal
        parent = self.parent
        if parent is None:
            raise InvalidArgumentError(
                "CCERTransform has no env yet to take its observation space from: put it in a TransformedEnv, "
                "or pass `observation_space=` (and an oracle other than 'auto')",
                "observation_space",
            )
        space = self._observation_space or box_from_spec(leaf_spec(parent, self.observation_key))
        oracle = self._oracle
        if isinstance(oracle, str):
            base = gym_env_of(parent)
            if base is None:
                raise OracleError(
                    f"oracle='auto' asks the gymnasium env under a GymEnv for its oracle, but this env is a "
                    f"{type(getattr(parent, 'base_env', parent)).__name__}: pass the oracle, e.g. "
                    "rad_wrappers.oracles.for_env(gym.make(env_id))",
                    "oracle",
                )
            from rad_wrappers.oracles.selection import for_env

            oracle = for_env(base)
            if oracle.scene_dependent:  # it would need the scene before the step, which a transform never sees
                oracle = for_env(base, prefer="analytic")
        return self._build(space, oracle)

    def reseed(self, reset_seed: int) -> None:
        """Restart the neighbourhood streams as ``CCERReward.reset(seed=reset_seed)`` does
        (``env.set_seed`` seeds the env only: torchrl does not pass seeds to transforms)."""
        if self._signal is None:
            self._pending_reseed = int(reset_seed)
        else:
            self._signal.reseed(int(reset_seed))

    # ---------------------------------------------------------------- the computation

    def _compute(self, observation: torch.Tensor, action: torch.Tensor, reward: torch.Tensor) -> dict[str, torch.Tensor]:
        """The regret keys of a batch of transitions, shaped and typed like ``reward``."""
        signal = self.signal
        obs_shape = signal.sampler.obs_shape
        n = math.prod(reward.shape[:-1])
        obs = observation.detach().cpu().numpy().reshape((n, *obs_shape))
        if self._action_spec is None and self.parent is not None:
            self._action_spec = leaf_spec(self.parent, self.action_key, "action")
        if self._action_spec is not None:
            actions = actions_as_env_takes(action, self._action_spec, n)
        else:  # offline, no env: the actions as the env takes them
            actions = action.detach().cpu().numpy().reshape((n, *action.shape[reward.dim() - 1 :]))
        out = signal.compute(obs, actions, reward.detach().cpu().numpy().reshape(n))
        return {
            key: torch.from_numpy(np.asarray(out[key])).to(device=reward.device, dtype=reward.dtype).reshape(reward.shape)
            for key in (CCER_REGRET, NEIGHBOUR_REWARD_MIN)
        }

    def _write(self, source: TensorDictBase, target: TensorDictBase) -> TensorDictBase:
        reward = target.get(self.reward_key)
        values = self._compute(source.get(self.observation_key), source.get(self.action_key), reward)
        for key, value in values.items():
            target.set(key, value)
        if self.output is not None:
            target.set(ENV_REWARD, reward)
            regret = values[CCER_REGRET]
            target.set(self.reward_key, regret if self.output == "regret" else reward - self.beta * regret)
        return target

    def _step(self, tensordict: TensorDictBase, next_tensordict: TensorDictBase) -> TensorDictBase:
        """One step of the env (all members of a batched env in one call): regret from the observation acted on."""
        return self._write(tensordict, next_tensordict)

    def _reset(self, tensordict: TensorDictBase, tensordict_reset: TensorDictBase) -> TensorDictBase:
        """A reset is no transition: the regret keys are 0 (the spec asks for them at every step)."""
        spec = self.parent.full_reward_spec[self.reward_key]
        for key in self.out_keys:
            tensordict_reset.set(key, spec.zero())
        return tensordict_reset

    def forward(self, tensordict: TensorDictBase) -> TensorDictBase:
        """Offline use (a replay buffer's or a stored rollout's transitions ``[*B]``): fills the regret keys under ``"next"``."""
        self._write(tensordict, tensordict.get("next"))
        return tensordict

    # ---------------------------------------------------------------- specs

    def transform_observation_spec(self, observation_spec: Composite) -> Composite:
        """Registers the regret keys (shaped like the reward) with the observations, as ``RewardSum`` does."""
        reward_spec = self.parent.full_reward_spec[self.reward_key]
        for key in self.out_keys:
            observation_spec[key] = Unbounded(shape=reward_spec.shape, dtype=reward_spec.dtype, device=reward_spec.device)
        return observation_spec
