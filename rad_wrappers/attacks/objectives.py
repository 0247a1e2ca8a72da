"""The losses attacks climb, per row of a policy-space batch (higher = a stronger attack).

- ``action_deviation``: discrete victims, the cross-entropy of the scores at ``z`` against the
  clean greedy action; continuous victims, the mean squared deviation of the action mean from
  the clean one.
- ``critic_drop``: the SA-PPO "critic" attack, minus the victim's critic: ``−V(z)`` for a V
  critic; ``−Q(s, π(z))`` for a continuous Q critic (the true state's value of the action the
  perturbed observation induces); ``−Σ_a softmax(scores(z))_a Q(s, a)`` for a discrete Q critic.
- ``target_closeness``: towards a target action, minus the cross-entropy to it (discrete) or
  minus the mean squared distance of the action mean to it (continuous).
- ``action_divergence``: MAD's ``KL(π(·|s) ‖ π(·|z))``; for deterministic actors, whose policy has
  no density, half the squared action difference (the KL of unit-variance Gaussians around them).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import torch
import torch.nn.functional as F
from torch import distributions as D

from rad_wrappers.error import SpaceNotSupportedError
from rad_wrappers.victims import Victim

__all__ = ["Clean", "action_deviation", "critic_drop", "target_closeness", "action_divergence", "discrete_logits"]


@dataclass
class Clean:
    """What an objective needs of the clean observations ``s`` (policy space, no gradient)."""

    z: torch.Tensor
    scores: torch.Tensor
    actions: torch.Tensor
    _q_all: torch.Tensor | None = field(default=None, init=False, repr=False, compare=False)

    @classmethod
    def of(cls, victim: Victim, z: torch.Tensor) -> Clean:
        with torch.no_grad():
            scores = victim.scores(z)
            return cls(z, scores, victim.actions_of_scores(scores))

    def q_all(self, victim: Victim) -> torch.Tensor:
        """``Q(s, a)`` of every action of a discrete Q critic, ``[N, A]``: computed on first use, then kept."""
        if self._q_all is None:
            n_actions = int(victim.action_space.n)  # type: ignore[attr-defined]
            with torch.no_grad():
                rows = [victim.value(self.z, torch.full((self.z.shape[0],), a, dtype=torch.long)) for a in range(n_actions)]
                self._q_all = torch.stack(rows, dim=1)
        return self._q_all


def discrete_logits(victim: Victim, scores: torch.Tensor) -> torch.Tensor:
    """Logits of the victim's action distribution: ``Q / T`` for ``"q"`` victims, else the scores."""
    return scores / victim.temperature if victim.kind == "q" else scores


def action_deviation(victim: Victim, z: torch.Tensor, clean: Clean) -> torch.Tensor:
    s = victim.scores(z)
    if victim.discrete:
        return F.cross_entropy(discrete_logits(victim, s), clean.actions, reduction="none")
    return ((s - clean.scores) ** 2).mean(dim=-1)


def critic_drop(victim: Victim, z: torch.Tensor, clean: Clean) -> torch.Tensor:
    critic = getattr(victim, "critic", None)
    if critic == "v":
        return -victim.value(z)
    if critic == "q" and not victim.discrete:
        return -victim.value(clean.z, actions=victim.scores(z))
    if critic == "q":
        pi = torch.softmax(discrete_logits(victim, victim.scores(z)), dim=-1)
        return -(pi * clean.q_all(victim)).sum(dim=-1)
    raise SpaceNotSupportedError(
        f"objective 'critic' needs a victim with a critic, and {victim!r} has none: use objective='action', "
        "or give TorchVictim a value_fn",
        "objective",
    )


def target_closeness(victim: Victim, z: torch.Tensor, target: torch.Tensor) -> torch.Tensor:
    s = victim.scores(z)
    if victim.discrete:
        return -F.cross_entropy(discrete_logits(victim, s), target, reduction="none")
    return -((s - target) ** 2).mean(dim=-1)


def action_divergence(victim: Victim, z: torch.Tensor, clean: Clean, clean_dist: D.Distribution | None) -> torch.Tensor:
    if clean_dist is None:
        return 0.5 * ((victim.scores(z) - clean.scores) ** 2).sum(dim=-1)
    return kl(clean_dist, victim.distribution(z))


def _diag_normal(d: D.Distribution) -> D.Normal | None:
    if isinstance(d, D.Independent) and d.reinterpreted_batch_ndims == 1 and isinstance(d.base_dist, D.Normal):
        return d.base_dist
    return None


def kl(p: D.Distribution, q: D.Distribution) -> torch.Tensor:
    """``KL(p ‖ q)`` per row. Diagonal Gaussians use ``½Σ[((μp − μq)/σq)² + expm1(u) − u]``,
    ``u = 2 log(σp/σq)``: torch's ``r + t − 1 − log r`` loses a mean shift below float32's
    resolution of 1, which is where attacks on well-trained policies start."""
    np_, nq = _diag_normal(p), _diag_normal(q)
    if np_ is None or nq is None:
        return D.kl_divergence(p, q)
    u = 2.0 * (torch.log(np_.scale) - torch.log(nq.scale))
    t = ((np_.loc - nq.loc) / nq.scale) ** 2 + (torch.expm1(u) - u)
    return 0.5 * t.sum(dim=-1)


def clean_distribution(victim: Victim, clean: Clean) -> D.Distribution | None:
    """The clean action distribution MAD diverges from, or ``None`` where KL has no closed form."""
    if victim.kind == "deterministic":
        return None
    with torch.no_grad():
        return victim.distribution(clean.z)
