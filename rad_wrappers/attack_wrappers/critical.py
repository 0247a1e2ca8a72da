"""``CriticalPoint``: the critical-point attack of Sun et al. (2020), planned on exact env snapshots.

Every ``m`` steps (steps ``0, m, 2m, …`` of an episode) the adversary takes an exact snapshot
of the real env (:mod:`rad_wrappers.snapshots`) and simulates, from the observation the victim
is about to act on:

- the unforced rollout: the victim follows its policy for ``m`` steps;
- for each N-step forced action sequence (all ``A**n`` of them when there are at most
  ``max_sequences``, else ``max_sequences`` distinct ones drawn with a seed; uniform draws in the
  box for continuous actions): the sequence's actions for ``n`` steps, then the victim for the
  remaining ``m − n``; a rollout stops early when the episode ends.

Each forced rollout is scored with ``damage(baseline, forced)`` (default :func:`return_loss`, the
return lost against the unforced rollout). The env is restored to the snapshot after every
rollout and once more at the end, so the real episode continues exactly as if nothing had been
simulated. If the largest damage exceeds ``delta`` (first sequence on ties), the next ``n``
steps are attacked with targeted perturbations that drive the victim to that sequence's actions.

A planning step costs ``(S + 1)·m`` env steps for ``S`` sequences (20 on highway-fast-v0 at
~40 steps/s here is a few seconds per plan; the paper reduced the simulation budget on Atari).
"""

from __future__ import annotations

import numbers
from dataclasses import dataclass, field
from typing import Any, Callable, cast

import gymnasium as gym
import numpy as np
from gymnasium.core import ActType, ObsType

from rad_wrappers import _core
from rad_wrappers.attack_wrappers.base import episode_seed
from rad_wrappers.attack_wrappers.observation import AttackWrapper
from rad_wrappers.error import InvalidArgumentError, SpaceNotSupportedError
from rad_wrappers.neighbourhood import resolve_seed
from rad_wrappers.snapshots import restore, snapshot

__all__ = ["CriticalPoint", "Rollout", "return_loss"]


@dataclass(frozen=True)
class Rollout:
    """One simulated continuation from a planning step.

    Attributes:
        actions: the actions taken, in order.
        rewards: the rewards received, ``[steps]``.
        observations: the observations returned after each step.
        terminated: whether the episode terminated inside the rollout.
        truncated: whether it was truncated inside the rollout.
    """

    actions: list[Any]
    rewards: np.ndarray
    observations: list[Any] = field(repr=False)
    terminated: bool
    truncated: bool

    @property
    def total(self) -> float:
        """The (undiscounted) return of the rollout."""
        return float(np.sum(self.rewards))


def return_loss(baseline: Rollout, forced: Rollout) -> float:
    """The default damage: the return lost against the unforced rollout, ``baseline.total − forced.total``."""
    return baseline.total - forced.total


def _check_int(value: Any, arg: str, low: int) -> int:
    if isinstance(value, bool) or not isinstance(value, numbers.Integral) or int(value) < low:
        raise InvalidArgumentError(f"`{arg}` must be an int >= {low}, got {value!r}", arg)
    return int(value)


class CriticalPoint(AttackWrapper[ObsType, ActType], gym.utils.RecordConstructorArgs):
    """Plans N-step attacks every ``m`` steps on exact snapshots and executes the most damaging one.

    ``info["attack"]`` adds ``planned`` (a search ran at this step), ``damage`` (the largest
    damage found at this step's search, NaN if none ran), ``target`` (the forced action on
    attacked steps) and ``success`` (whether the victim took it) to the fields of every attack
    wrapper. See the module docstring for the search.

    Args:
        env: the env (any family :func:`rad_wrappers.snapshots.snapshot` serves).
        victim: the victim (it also drives the simulated rollouts, on clean observations).
        attack: a targeted attack (``PGD``, ``FGSM``).
        m: the planning period and simulation horizon (>= n).
        n: the length of a forced sequence (>= 1).
        delta: the damage threshold Δ; a plan is executed only if its damage exceeds it.
        damage: ``damage(baseline: Rollout, forced: Rollout) -> float``; default :func:`return_loss`.
        max_sequences: the most sequences tried per plan (all are tried when there are fewer).
        seed: seed of the attack and of the sequence draws.

    Example:
        >>> import gymnasium as gym, torch
        >>> from rad_wrappers.attack_wrappers import CriticalPoint
        >>> from rad_wrappers.attacks import PGD
        >>> from rad_wrappers.victims import TorchVictim
        >>> env = gym.make("CartPole-v1")
        >>> victim = TorchVictim(torch.nn.Linear(4, 2), env.observation_space, env.action_space, kind="logits")
        >>> env = CriticalPoint(env, victim, PGD(eps=0.1, steps=5), m=4, n=2, delta=0.5, seed=0)
        >>> obs, info = env.reset(seed=0)
        >>> info["attack"]["planned"], info["attack"]["damage"] >= 0.0
        (True, True)
        >>> obs, *_, info = env.step(int(victim.act(obs[None])[0]))
        >>> info["attack"]["planned"]
        False
    """

    n: int
    m: int
    max_sequences: int
    delta: float
    damage: Callable[[Rollout, Rollout], float]
    _plans: int
    _plan_seed: int

    def __init__(
        self,
        env: gym.Env[ObsType, ActType],
        victim: Any,
        attack: Any,
        m: int = 10,
        n: int = 2,
        delta: float = 0.0,
        damage: Callable[[Rollout, Rollout], float] | None = None,
        max_sequences: int = 64,
        seed: int | None = None,
    ) -> None:
        seed = resolve_seed(seed)
        gym.utils.RecordConstructorArgs.__init__(
            self, victim=victim, attack=attack, m=m, n=n, delta=delta, damage=damage, max_sequences=max_sequences, seed=seed
        )
        self.n = _check_int(n, "n", 1)
        self.m = _check_int(m, "m", 1)
        if self.m < self.n:
            raise InvalidArgumentError(f"`m` ({m}) must be >= `n` ({n}): the horizon holds the forced steps", "m")
        self.max_sequences = _check_int(max_sequences, "max_sequences", 1)
        if isinstance(delta, bool) or not isinstance(delta, numbers.Real) or np.isnan(delta):
            raise InvalidArgumentError(f"`delta` must be a number (the damage threshold), got {delta!r}", "delta")
        self.delta = float(delta)
        if damage is not None and not callable(damage):
            raise InvalidArgumentError(f"`damage` must be callable (baseline, forced) -> float, got {type(damage).__name__}", "damage")
        self.damage = damage if damage is not None else return_loss
        space = env.action_space
        if not isinstance(space, (gym.spaces.Discrete, gym.spaces.Box)):
            raise SpaceNotSupportedError(f"the action space {space} is neither Discrete nor Box", "env")
        if isinstance(space, gym.spaces.Box) and not (np.all(np.isfinite(space.low)) and np.all(np.isfinite(space.high))):
            raise SpaceNotSupportedError(f"the action space {space} is unbounded: forced sequences are drawn in a bounded box", "env")
        AttackWrapper.__init__(self, env, victim, attack, seed, targeted=True)
        self._plan: list[Any] = []
        self._plans = 0
        self._plan_seed = episode_seed(seed, 0, 4)
        self._last_action: Any = None

    # -- hooks ----------------------------------------------------------------------

    def _on_reset(self, seed: int | None) -> None:
        self._plan = []
        self._last_action = None
        if seed is not None:
            self._plan_seed = episode_seed(self.seed, seed, 4)
            self._plans = 0

    def _on_step(self, action: Any) -> None:
        self._last_action = action

    def _decide(self, obs: np.ndarray) -> tuple[bool, Any, dict[str, Any]]:
        extra: dict[str, Any] = {"planned": False, "damage": float("nan")}
        if not self._plan and self.step_index % self.m == 0:
            sequences = self.sequences()
            damages = self.search(obs, sequences)
            best = _core.critical_choice(damages, self.delta)
            extra = {"planned": True, "damage": float(max(damages))}
            if best is not None:
                self._plan = list(sequences[best])
        if self._plan:
            return True, self._action(self._plan.pop(0)), extra
        return False, None, extra

    # -- the search -----------------------------------------------------------------

    def sequences(self) -> np.ndarray:
        """The forced sequences of the next plan: ``[S, n]`` actions, or ``[S, n, D]`` for a Box."""
        space = self.env.action_space
        draw = self._plans
        self._plans += 1
        if isinstance(space, gym.spaces.Discrete):
            return np.asarray(_core.forced_sequences(int(space.n), self.n, self.max_sequences, self._plan_seed, draw))
        box = cast(gym.spaces.Box, space)  # Discrete or Box, checked in __init__
        low = np.asarray(box.low, dtype=np.float64).reshape(-1).tolist()
        high = np.asarray(box.high, dtype=np.float64).reshape(-1).tolist()
        return np.asarray(_core.forced_box_sequences(low, high, self.n, self.max_sequences, self._plan_seed, draw))

    def search(self, obs: Any, sequences: np.ndarray) -> list[float]:
        """The damage of each forced sequence from the env's current state (restored afterwards)."""
        snap = snapshot(self.env, last_action=self._last_action)
        try:
            baseline = self.rollout(obs, None)
            damages = []
            for seq in sequences:
                restore(self.env, snap)
                forced = self.rollout(obs, seq)
                value = float(self.damage(baseline, forced))
                if np.isnan(value):
                    raise InvalidArgumentError("the damage metric returned NaN: return a number for every rollout", "damage")
                damages.append(value)
        finally:
            restore(self.env, snap)
        return damages

    def rollout(self, obs: Any, forced: np.ndarray | None) -> Rollout:
        """``m`` steps from the current state: ``forced``'s actions first, then the victim's (on clean observations)."""
        actions, rewards, observations = [], [], []
        terminated = truncated = False
        for k in range(self.m):
            if forced is not None and k < self.n:
                action = self._action(forced[k])
            else:
                action = self._action(self.victim.act(np.asarray(obs)[None])[0])
            obs, reward, terminated, truncated, _ = self.env.step(action)
            actions.append(action)
            rewards.append(float(reward))
            observations.append(obs)
            if terminated or truncated:
                break
        return Rollout(actions, np.asarray(rewards, dtype=np.float64), observations, bool(terminated), bool(truncated))

    def _action(self, a: Any) -> Any:
        if isinstance(self.env.action_space, gym.spaces.Discrete):
            return int(a)
        return np.asarray(a, dtype=self.env.action_space.dtype)
