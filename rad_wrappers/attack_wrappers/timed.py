"""``TimedAttack``: the strategically-timed attack of Lin et al. (2017).

The adversary attacks only where the victim cares most about its choice. The preference of
the victim at ``s`` is

- discrete victims: ``c(s) = max_a π(a|s) − min_a π(a|s)`` with ``π = victim.distribution``
  (``softmax(Q/T)`` for Q victims, ``T = victim.temperature``; the policy for logits victims);
  the target is the least-preferred action ``argmin_a π(a|s)``;
- Gaussian victims (``kind="gaussian"``): the log-density gap per action dimension between the
  mode and the least-preferred action of the action box,
  ``c(s) = (log π(μ|s) − log π(a⁻|s)) / D = mean_j ½((a⁻_j − μ_j)/σ_j)²``, where ``a⁻`` takes in
  each dimension the bound farther from the mean. It is large where the policy is confident
  (small σ) relative to how far the box lets the action be pushed; the target is ``a⁻``;
- deterministic actors (``kind="deterministic"``, SAC/TD3) and victims with no usable
  distribution: the critic's gap ``c(s) = Q(s, μ(s)) − min_k Q(s, a_k)`` over a fixed set of
  candidate actions (the box's corners when there are at most ``candidates`` of them, else
  ``candidates`` seeded uniform draws in the box); the target is the minimising candidate.

A step is attacked when ``c(s) ≥ beta`` (threshold mode) or, in budget mode, when ``c(s)`` ranks
in the top ``fraction`` of the preferences of the last ``window`` steps, itself included (ties
broken at random, seeded; the Rust ``TopFractionKernel``). For a fixed policy the preferences of
successive steps are comparable, so the long-run attacked share is ``fraction``.
"""

from __future__ import annotations

import itertools
from typing import Any

import gymnasium as gym
import numpy as np
import torch
from gymnasium.core import ActType, ObsType
from torch import distributions as D

from rad_wrappers import _core
from rad_wrappers.attack_wrappers.base import episode_seed
from rad_wrappers.attack_wrappers.observation import AttackWrapper
from rad_wrappers.error import InvalidArgumentError, SpaceNotSupportedError
from rad_wrappers.neighbourhood import resolve_seed
from rad_wrappers.validation import check_fraction, check_int, check_real

__all__ = ["TimedAttack", "preference", "candidate_actions"]


def candidate_actions(action_space: gym.spaces.Box, count: int, seed: int) -> np.ndarray:
    """``[K, D]`` candidate actions: the box's corners if there are at most ``count``, else seeded draws."""
    low = np.asarray(action_space.low, dtype=np.float64)
    high = np.asarray(action_space.high, dtype=np.float64)
    if not (np.all(np.isfinite(low)) and np.all(np.isfinite(high))):
        raise SpaceNotSupportedError(
            f"the action space {action_space} is unbounded: the critic preference needs finite action bounds", "victim"
        )
    d = low.shape[0]
    if 2**d <= count:
        return np.array([[high[j] if bit else low[j] for j, bit in enumerate(bits)] for bits in itertools.product((0, 1), repeat=d)])
    return np.asarray(_core.forced_box_sequences(low.tolist(), high.tolist(), 1, count, seed, 0))[:, 0, :]


def _gaussian_parts(dist: D.Distribution) -> tuple[torch.Tensor, torch.Tensor] | None:
    base = dist.base_dist if isinstance(dist, D.Independent) else dist
    if isinstance(base, D.Normal):
        return base.loc, base.scale
    return None


def preference(victim: Any, obs: np.ndarray, candidates: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray]:
    """``(c [N], least-preferred action [N] or [N, D])`` of raw observations ``obs [N, ...]``.

    Args:
        victim: the victim.
        obs: a raw observation batch.
        candidates: ``[K, D]`` candidate actions for the critic preference (continuous victims
            without a Gaussian distribution).
    """
    batch = np.ascontiguousarray(victim.check_obs(obs))  # torch takes no negative strides
    z = victim.tensor(np.ascontiguousarray(victim.to_policy_space(batch)))
    with torch.no_grad():
        if victim.discrete:
            probs = victim.distribution(z).probs
            c = probs.max(dim=-1).values - probs.min(dim=-1).values
            return c.cpu().numpy().astype(np.float64), probs.argmin(dim=-1).cpu().numpy().astype(np.int64)
        parts = None
        if victim.kind == "gaussian":
            parts = _gaussian_parts(victim.distribution(z))
        if parts is not None:
            mean, std = parts
            low = torch.as_tensor(victim.action_space.low, dtype=mean.dtype, device=mean.device)
            high = torch.as_tensor(victim.action_space.high, dtype=mean.dtype, device=mean.device)
            least = torch.where((mean - low).abs() >= (high - mean).abs(), low, high)
            c = (0.5 * ((least - mean) / std) ** 2).mean(dim=-1)
            return c.cpu().numpy().astype(np.float64), least.cpu().numpy().astype(victim.action_space.dtype)
        if candidates is None:
            raise InvalidArgumentError("`candidates` are needed for the critic preference of a continuous victim", "candidates")
        n, k = z.shape[0], candidates.shape[0]
        cand = torch.as_tensor(candidates, dtype=torch.float32, device=z.device)
        zz = z.repeat_interleave(k, dim=0)
        q_cand = victim.value(zz, cand.repeat(n, 1)).reshape(n, k)
        own = victim.actions_of_scores(victim.scores(z))
        q_own = victim.value(z, own).reshape(n)
        c = q_own - q_cand.min(dim=1).values
        least = cand[q_cand.argmin(dim=1)]
        return c.cpu().numpy().astype(np.float64), least.cpu().numpy().astype(victim.action_space.dtype)


def _check_beta(beta: float, victim: Any) -> float:
    """``beta`` checked against the range of the victim's preference: a threshold outside it either
    never attacks (above the top) or always does (below the bottom), which is never what was meant."""
    if victim.discrete:
        return check_real(
            beta, "beta", 0.0, 1.0,
            meaning="a discrete victim's preference max π − min π lies in [0, 1]: beta = 1 attacks only one-hot policies, "
            "beta = 0 every step; use `fraction` to attack a share of steps",
        )  # fmt: skip
    if victim.kind == "gaussian":
        return check_real(beta, "beta", 0.0, meaning="a Gaussian victim's preference (a log-density gap) is >= 0")
    return check_real(beta, "beta", meaning="the critic's gap Q(s, μ(s)) − min_k Q(s, a_k)")


class TimedAttack(AttackWrapper[ObsType, ActType], gym.utils.RecordConstructorArgs):
    """Attacks the steps where the victim's preference ``c(s)`` is high, aiming at its least-preferred action.

    Give exactly one of ``beta`` (attack iff ``c(s) ≥ beta``) and ``fraction`` (budget mode:
    attack the top ``fraction`` of steps by preference). ``info["attack"]`` adds
    ``preference`` (``c(s)``), ``target`` (the least-preferred action, on attacked steps) and
    ``success`` (whether the victim took the target) to the fields of every attack wrapper.
    The module docstring defines ``c(s)`` for discrete, Gaussian and deterministic victims.

    Args:
        env: the env.
        victim: the victim.
        attack: a targeted attack (``PGD``, ``FGSM``).
        beta: the preference threshold (threshold mode), inside the preference's range: [0, 1] for
            discrete victims, >= 0 for Gaussian ones.
        fraction: the share of steps to attack, in [0, 1] (budget mode).
        window: budget mode: how many recent preferences the rank is taken over.
        candidates: candidate actions of the critic preference (deterministic actors).
        seed: seed of the attack, the tie-breaking and the candidate draws.

    Example:
        >>> import gymnasium as gym, torch
        >>> from rad_wrappers.attack_wrappers import TimedAttack
        >>> from rad_wrappers.attacks import PGD
        >>> from rad_wrappers.victims import TorchVictim
        >>> env = gym.make("CartPole-v1")
        >>> victim = TorchVictim(torch.nn.Linear(4, 2), env.observation_space, env.action_space, kind="logits")
        >>> env = TimedAttack(env, victim, PGD(eps=0.1, steps=5), beta=0.0, seed=0)
        >>> obs, info = env.reset(seed=0)
        >>> info["attack"]["attacked"], info["attack"]["preference"] >= 0.0
        (True, True)
    """

    def __init__(
        self,
        env: gym.Env[ObsType, ActType],
        victim: Any,
        attack: Any,
        beta: float | None = None,
        fraction: float | None = None,
        window: int = 10_000,
        candidates: int = 16,
        seed: int | None = None,
    ) -> None:
        seed = resolve_seed(seed)
        gym.utils.RecordConstructorArgs.__init__(
            self, victim=victim, attack=attack, beta=beta, fraction=fraction, window=window, candidates=candidates, seed=seed
        )
        if (beta is None) == (fraction is None):
            raise InvalidArgumentError(
                "give exactly one of `beta` (attack where the preference >= beta) and `fraction` (attack that share of steps)",
                "beta",
            )
        from rad_wrappers.victims import Victim

        if beta is not None and isinstance(victim, Victim):  # (anything else fails in AttackWrapper's checks)
            beta = _check_beta(beta, victim)
        fraction = None if fraction is None else check_fraction(fraction, "fraction", meaning="the share of steps to attack")
        window = check_int(window, "window", 1, meaning="how many recent preferences the rank is taken over")
        candidates = check_int(candidates, "candidates", 1, meaning="candidate actions of the critic preference")
        AttackWrapper.__init__(self, env, victim, attack, seed, targeted=True)
        self.beta = beta
        self.fraction = fraction
        self.window = window
        self._selector = None if self.fraction is None else _core.TopFractionKernel(self.fraction, self.window, episode_seed(seed, 0, 2))
        self._candidates = None
        if not victim.discrete and not (victim.kind == "gaussian"):
            if getattr(victim, "critic", None) != "q":
                raise SpaceNotSupportedError(
                    f"a {victim.kind!r} victim has no action distribution, and its critic is {getattr(victim, 'critic', None)!r}: "
                    "the timed attack needs a Q critic for it (SAC/TD3 victims from from_sb3 have one)",
                    "victim",
                )
            self._candidates = candidate_actions(victim.action_space, int(candidates), episode_seed(seed, 0, 3))

    def _decide(self, obs: np.ndarray) -> tuple[bool, Any, dict[str, Any]]:
        c, least = preference(self.victim, np.asarray(obs)[None], self._candidates)
        if self._selector is not None:
            attacked = bool(self._selector.admit([float(c[0])])[0])
        else:
            attacked = bool(c[0] >= self.beta)
        target = least[0] if attacked else None
        return attacked, target, {"preference": float(c[0])}
