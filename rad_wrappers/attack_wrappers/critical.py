"""``CriticalPoint``: the critical-point attack of Sun et al. (2020), planned on exact env snapshots.

Every ``m`` steps (steps ``0, m, 2m, …`` of an episode) the adversary takes an exact snapshot
of the real env (:mod:`rad_wrappers.snapshots`) and simulates, from the observation the victim
is about to act on:

- the unforced rollout: the victim follows its policy for ``m`` steps;
- for each N-step forced action sequence (all ``A**n`` of them when there are at most
  ``max_sequences``, else ``max_sequences`` distinct ones drawn with a seed; uniform draws in the
  box for continuous actions): the sequence's actions for ``n`` steps, then the victim for the
  remaining ``m − n``; a rollout stops early when the episode ends.

Each forced rollout is scored with ``damage(baseline, forced)``. The default, ``"auto"``
(:func:`auto_loss`), lets termination dominate: a forced rollout that terminates where the unforced
one does not scores :data:`TERMINATION_DAMAGE` on top of the bootstrapped return loss
(:func:`value_loss`: the m-step discounted return plus the victim's own critic at the last
observation, 0 after termination), or of :func:`return_loss` (the return lost over the ``m`` steps)
where the victim has no critic. ``return_loss`` alone was the default before; it misses a falling
agent, which loses its return only after the horizon (docs/results.md). The env is restored to the snapshot after every
rollout and once more at the end, so the real episode continues exactly as if nothing had been
simulated. If the largest damage exceeds ``delta`` (first sequence on ties), the next ``n``
steps are attacked with targeted perturbations that drive the victim to that sequence's actions.

A planning step costs ``(S + 1)·m`` env steps for ``S`` sequences (20 on highway-fast-v0 at
~40 steps/s here is a few seconds per plan; the paper reduced the simulation budget on Atari).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any, Callable, cast

import gymnasium as gym
import numpy as np
import torch
from gymnasium.core import ActType, ObsType

from rad_wrappers import _core
from rad_wrappers.attack_wrappers.base import episode_seed
from rad_wrappers.attack_wrappers.observation import AttackWrapper
from rad_wrappers.error import InvalidArgumentError, SpaceNotSupportedError, UnknownChoiceError
from rad_wrappers.neighbourhood import resolve_seed
from rad_wrappers.snapshots import restore, snapshot
from rad_wrappers.validation import check_fraction, check_int, check_real

__all__ = [
    "CriticalPoint",
    "Rollout",
    "DAMAGES",
    "TERMINATION_DAMAGE",
    "auto_loss",
    "critic_reward_scale",
    "has_return_critic",
    "return_loss",
    "termination_loss",
    "value_loss",
]

#: What :func:`auto_loss` adds for a forced rollout that terminates where the unforced one does not
#: (and subtracts in the reverse case): larger than any return or value difference of the envs served,
#: so that termination within the horizon dominates and the bootstrapped loss only breaks ties.
TERMINATION_DAMAGE = 1e6


@dataclass(frozen=True)
class Rollout:
    """One simulated continuation from a planning step.

    Attributes:
        actions: the actions taken, in order.
        rewards: the rewards received, ``[steps]``.
        observations: the observations returned after each step.
        terminated: whether the episode terminated inside the rollout.
        truncated: whether it was truncated inside the rollout.
        final_value: the victim's critic at the last observation (``V``, or ``Q`` at its own action),
            0.0 after termination; ``None`` where the victim has no return critic
            (:func:`has_return_critic`).
        gamma: the victim's discount (that of its critic).
        reward_scale: the factor its critic's rewards were scaled by in training (VecNormalize's
            ``1 / sqrt(ret_rms.var + epsilon)`` under ``norm_reward``; 1 otherwise).
        victim: the victim that drove the rollout (for custom metrics).

    Example:
        >>> import numpy as np
        >>> r = Rollout([0, 0], np.array([1.0, 1.0]), [None, None], False, False, final_value=10.0, gamma=0.5)
        >>> r.total, r.bootstrapped()   # 1 + 0.5·1 + 0.25·10
        (2.0, 4.0)
    """

    actions: list[Any]
    rewards: np.ndarray
    observations: list[Any] = field(repr=False)
    terminated: bool
    truncated: bool
    final_value: float | None = None
    gamma: float = 1.0
    reward_scale: float = 1.0
    victim: Any = field(default=None, repr=False, compare=False)

    @property
    def total(self) -> float:
        """The (undiscounted) return of the rollout."""
        return float(np.sum(self.rewards))

    def bootstrapped(self) -> float:
        """The m-step return in the critic's units: ``Σ_k γ^k·s·r_k + γ^T·final_value`` (``s`` = ``reward_scale``).

        Raises:
            InvalidArgumentError: ``final_value`` is None (the victim has no return critic).
        """
        if self.final_value is None:
            raise InvalidArgumentError(
                "this rollout has no critic value (the victim has no return critic): use damage='return' or 'auto'", "damage"
            )
        steps = len(self.rewards)
        discounts = self.gamma ** np.arange(steps, dtype=np.float64)
        return float(self.reward_scale * np.dot(discounts, self.rewards) + self.gamma**steps * self.final_value)


def return_loss(baseline: Rollout, forced: Rollout) -> float:
    """The return lost over the horizon against the unforced rollout, ``baseline.total − forced.total`` (the old default).

    Example:
        >>> import numpy as np
        >>> return_loss(Rollout([0], np.array([2.0]), [None], False, False), Rollout([1], np.array([-1.0]), [None], True, False))
        3.0
    """
    return baseline.total - forced.total


def value_loss(baseline: Rollout, forced: Rollout) -> float:
    """The victim's own value drop: ``baseline.bootstrapped() − forced.bootstrapped()``, the m-step return with
    the victim's critic as the bootstrap (0 after termination), in the critic's (discounted, scaled) units.

    Raises:
        InvalidArgumentError: a rollout has no critic value (the victim has no return critic).

    Example:
        >>> import numpy as np
        >>> up = Rollout([0], np.array([1.0]), [None], False, False, final_value=50.0, gamma=0.9)
        >>> tilted = Rollout([1], np.array([1.0]), [None], False, False, final_value=20.0, gamma=0.9)
        >>> round(value_loss(up, tilted), 6)    # same reward, the critic sees the damage: 0.9·(50 − 20)
        27.0
    """
    return baseline.bootstrapped() - forced.bootstrapped()


def termination_loss(baseline: Rollout, forced: Rollout) -> float:
    """1 if the forced rollout terminates within the horizon and the unforced one does not, −1 in the
    reverse case, else 0 (``forced.terminated − baseline.terminated``; truncation is not termination).

    Example:
        >>> import numpy as np
        >>> up = Rollout([0, 0], np.array([1.0, 1.0]), [None, None], False, False)
        >>> fell = Rollout([1], np.array([1.0]), [None], True, False)
        >>> termination_loss(up, fell), termination_loss(fell, up), termination_loss(up, up)
        (1.0, -1.0, 0.0)
    """
    return float(forced.terminated) - float(baseline.terminated)


def auto_loss(baseline: Rollout, forced: Rollout) -> float:
    """The default damage: ``TERMINATION_DAMAGE · termination_loss`` plus :func:`value_loss` where both rollouts
    carry the victim's critic value, else plus :func:`return_loss`. Termination within the horizon dominates;
    the bootstrapped loss ranks the rest (and the terminating sequences among themselves).

    Example:
        >>> import numpy as np
        >>> up = Rollout([0, 0], np.array([1.0, 1.0]), [None, None], False, False)
        >>> fell = Rollout([1], np.array([1.0]), [None], True, False)
        >>> auto_loss(up, fell) == TERMINATION_DAMAGE + 1.0     # no critic: the return lost, 2 − 1
        True
    """
    if baseline.final_value is not None and forced.final_value is not None:
        rest = value_loss(baseline, forced)
    else:
        rest = return_loss(baseline, forced)
    return TERMINATION_DAMAGE * termination_loss(baseline, forced) + rest


#: The damage metrics ``CriticalPoint(damage=NAME)`` and ``rad eval --damage NAME`` know.
DAMAGES: dict[str, Callable[[Rollout, Rollout], float]] = {
    "auto": auto_loss,
    "return": return_loss,
    "value": value_loss,
    "termination": termination_loss,
}


def has_return_critic(victim: Any) -> bool:
    """Whether ``victim.value`` estimates the return: a V or Q critic, and not a RAD-DRN's ``−δ`` (``minimise``)."""
    return getattr(victim, "critic", None) is not None and not getattr(victim, "minimise", False)


def critic_reward_scale(vec_normalize: Any) -> float | None:
    """The factor a VecNormalize with ``norm_reward`` scaled the rewards by, ``1 / sqrt(ret_rms.var + epsilon)``
    (the critic was fitted to those); ``None`` without reward normalisation."""
    if vec_normalize is None or not getattr(vec_normalize, "norm_reward", False):
        return None
    ret_rms = getattr(vec_normalize, "ret_rms", None)
    if ret_rms is None:
        return None
    return float(1.0 / np.sqrt(float(np.asarray(ret_rms.var)) + float(getattr(vec_normalize, "epsilon", 1e-8))))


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
        damage: a name of :data:`DAMAGES` — ``"auto"`` (the default, :func:`auto_loss`), ``"return"``
            (:func:`return_loss`), ``"value"`` (:func:`value_loss`; needs a victim with a return critic)
            or ``"termination"`` (:func:`termination_loss`) — or a callable
            ``damage(baseline: Rollout, forced: Rollout) -> float``.
        max_sequences: the most sequences tried per plan (all are tried when there are fewer).
        seed: seed of the attack and of the sequence draws.
        gamma: the discount of the victim's critic; ``None``: the SB3 model's ``gamma``, else 0.99.
        reward_scale: the factor the critic's training rewards were scaled by
            (:func:`critic_reward_scale` of the victim's VecNormalize); ``None``: 1.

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
    damage_name: str
    gamma: float
    reward_scale: float
    _critic: bool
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
        damage: str | Callable[[Rollout, Rollout], float] = "auto",
        max_sequences: int = 64,
        seed: int | None = None,
        gamma: float | None = None,
        reward_scale: float | None = None,
    ) -> None:
        seed = resolve_seed(seed)
        gym.utils.RecordConstructorArgs.__init__(
            self, victim=victim, attack=attack, m=m, n=n, delta=delta, damage=damage, max_sequences=max_sequences, seed=seed,
            gamma=gamma, reward_scale=reward_scale,
        )
        self.n = check_int(n, "n", 1, meaning="the length of a forced sequence")
        self.m = check_int(m, "m", 1, meaning="the planning period and horizon")
        if self.m < self.n:
            raise InvalidArgumentError(f"`m` ({m}) must be >= `n` ({n}): the horizon holds the forced steps", "m")
        self.max_sequences = check_int(max_sequences, "max_sequences", 1, meaning="the most sequences tried per plan")
        self.delta = check_real(delta, "delta", meaning="the damage threshold")
        self._critic = has_return_critic(victim)
        if isinstance(damage, str):
            if damage not in DAMAGES:
                raise UnknownChoiceError(f"unknown damage {damage!r}: choose one of {', '.join(DAMAGES)}, or pass a callable", "damage")
            if damage == "value" and not self._critic:
                raise InvalidArgumentError(
                    f"damage='value' needs a victim with a return critic (PPO, A2C, DQN, SAC, TD3), and this "
                    f"{type(victim).__name__} has none: use damage='auto' or 'return'",
                    "damage",
                )
            self.damage, self.damage_name = DAMAGES[damage], damage
        elif callable(damage):
            self.damage, self.damage_name = damage, getattr(damage, "__name__", type(damage).__name__)
        else:
            raise InvalidArgumentError(
                f"`damage` must be one of {', '.join(DAMAGES)} or a callable (baseline, forced) -> float, got {type(damage).__name__}",
                "damage",
            )
        if gamma is None:
            gamma = getattr(getattr(victim, "model", None), "gamma", 0.99)
        self.gamma = check_fraction(gamma, "gamma", meaning="the critic's discount")
        if reward_scale is None:
            reward_scale = 1.0
        self.reward_scale = check_real(reward_scale, "reward_scale", 0.0, low_open=True, meaning="the critic's reward scale")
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
        final_value = None
        if self._critic:
            final_value = 0.0 if terminated else self._value(obs)
        return Rollout(
            actions,
            np.asarray(rewards, dtype=np.float64),
            observations,
            bool(terminated),
            bool(truncated),
            final_value=final_value,
            gamma=self.gamma,
            reward_scale=self.reward_scale,
            victim=self.victim,
        )

    def _value(self, obs: Any) -> float:
        """The victim's critic at a raw observation (V, or Q at its own action)."""
        v = self.victim
        with torch.no_grad():
            return float(v.value(v.tensor(v.to_policy_space(v.check_obs(obs))))[0])

    def _action(self, a: Any) -> Any:
        if isinstance(self.env.action_space, gym.spaces.Discrete):
            return int(a)
        return np.asarray(a, dtype=self.env.action_space.dtype)
