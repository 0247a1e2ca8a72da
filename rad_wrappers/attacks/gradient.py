"""Gradient attacks: PGD (Madry et al. 2018) and FGSM (Goodfellow et al. 2015).

The gradients come from torch; each step ``z ← Π(z + α·dir(∇))`` (``dir`` = sign for L∞,
``g/‖g‖₂`` for L2) and the projection ``Π`` onto the threat set are Rust core calls.
"""

from __future__ import annotations

from typing import Any

import numpy as np
import torch

from rad_wrappers.attacks import objectives as obj
from rad_wrappers.attacks.base import Attack, Threat
from rad_wrappers.error import InvalidArgumentError
from rad_wrappers.neighbourhood import NeighbourhoodSampler
from rad_wrappers.validation import check_choice, check_int, check_radius, check_real
from rad_wrappers.victims import Victim

__all__ = ["PGD", "FGSM"]

_OBJECTIVES = ("auto", "action", "critic")


def ascend(
    victim: Victim,
    threat: Threat,
    centre: np.ndarray,
    start: np.ndarray,
    steps: int,
    step_size: list[float],
    loss_fn: Any,
    noise: Any = None,
    hit_fn: Any = None,
) -> np.ndarray:
    """Signed-gradient ascent of ``loss_fn(z) -> [N]`` from ``start``; returns the best iterate of each row.

    ``noise(t)`` is the SGLD noise scale of step ``t`` (MAD); ``hit_fn(z) -> bool [N]`` ranks
    iterates that reach a target above those that do not (targeted PGD).
    """
    z = np.ascontiguousarray(start, dtype=np.float64)
    best = z.copy()
    best_loss = np.full(z.shape[0], -np.inf)
    best_hit = np.zeros(z.shape[0], dtype=bool)

    def keep(z: np.ndarray, loss: np.ndarray, hit: np.ndarray) -> None:
        better = (hit & ~best_hit) | ((hit == best_hit) & (loss > best_loss))
        best[better] = z[better]
        best_loss[better] = loss[better]
        best_hit[better] = hit[better]

    shape = (z.shape[0],) + victim.obs_shape
    for t in range(steps + 1):
        zt = victim.tensor(z.reshape(shape)).requires_grad_(True)
        loss = loss_fn(zt)
        hit = hit_fn(zt).cpu().numpy() if hit_fn is not None else np.zeros(z.shape[0], dtype=bool)
        keep(z, loss.detach().cpu().numpy().astype(np.float64), hit)
        if t == steps:
            break
        (grad,) = torch.autograd.grad(loss.sum(), zt)
        g = np.ascontiguousarray(grad.detach().cpu().numpy().reshape(z.shape[0], -1), dtype=np.float64)
        sigma = 0.0 if noise is None else float(noise(t))
        z = threat.kernel.step(centre, z, g, step_size, sigma)
    return best


class PGD(Attack):
    """Projected gradient descent inside the threat set (Madry et al. 2018).

    Untargeted, it maximises the cross-entropy of the victim's scores against its clean greedy
    action (discrete victims; Q-values act as logits), or, for continuous victims, either the
    mean squared deviation of the action mean from the clean one (``objective="action"``) or
    minus the critic (``objective="critic"``, the SA-PPO critic attack: ``V(z)`` for PPO/A2C,
    ``Q(s, π(z))`` for SAC/TD3). Targeted, it minimises the cross-entropy to the target action
    (discrete) or the squared distance of the action mean to it (continuous). Each row returns
    its best iterate (start included); ``last_info["success"]`` says whether the returned
    observation makes the victim take the target (discrete) or act within ``target_tol`` of it
    in every dimension (continuous).

    Args:
        eps: the radius in the victim's policy space ([0, 1] units for uint8).
        steps: gradient steps (default 10).
        step_size: step length ``α`` in eps units (scalar or per feature); default ``2.5·eps/steps``.
        random_start: start from a uniform draw in the ball (else from the clean observation).
        norm: ``"linf"`` or ``"l2"``.
        objective: ``"auto"`` (= ``"action"``), ``"action"`` or ``"critic"``.
        target_tol: the largest per-dimension gap to a continuous target that counts as reached.
        seed: the seed of the random start; ``None`` draws one.

    Example:
        >>> import numpy as np, torch
        >>> from gymnasium import spaces
        >>> from rad_wrappers.attacks import PGD
        >>> from rad_wrappers.victims import TorchVictim
        >>> torch.manual_seed(0) and None
        >>> victim = TorchVictim(torch.nn.Linear(4, 3), spaces.Box(-1.0, 1.0, (4,), np.float32), spaces.Discrete(3))
        >>> obs = np.zeros((8, 4), dtype=np.float32)
        >>> z = PGD(eps=0.05, seed=0).perturb(victim, obs)
        >>> bool(np.abs(z - obs).max() <= 0.05)
        True
    """

    targeted_capable = True

    def __init__(
        self,
        eps: float | np.ndarray,
        steps: int = 10,
        step_size: float | np.ndarray | None = None,
        random_start: bool = True,
        norm: str = "linf",
        objective: str = "auto",
        target_tol: float = 0.05,
        seed: int | None = None,
    ) -> None:
        super().__init__(eps, norm, seed)
        self.steps = check_int(steps, "steps", 1, meaning="gradient steps")
        self.step_size = 2.5 * self.eps / self.steps if step_size is None else check_radius(step_size, "step_size")
        if not isinstance(random_start, bool):
            raise InvalidArgumentError(f"`random_start` must be a bool, got {random_start!r}", "random_start")
        self.random_start = random_start
        objective = check_choice(objective, "objective", _OBJECTIVES)
        self.objective = "action" if objective == "auto" else objective
        self.target_tol = check_real(target_tol, "target_tol", 0.0, meaning="the largest per-dimension gap to a target that counts as reached")
        self._start: NeighbourhoodSampler | None = None

    def _on_new_threat(self, threat: Threat) -> None:
        self._start = threat.sampler(self.eps, 1, "uniform", tag=1) if self.random_start else None

    def _objective(self, victim: Victim, z: torch.Tensor, clean: obj.Clean, target: torch.Tensor | None) -> torch.Tensor:
        if target is not None:
            return -obj.target_closeness(victim, z, target)
        if self.objective == "critic":
            return obj.critic_drop(victim, z, clean)
        return obj.action_deviation(victim, z, clean)

    def _attack(self, victim: Victim, threat: Threat, centre: np.ndarray, raw: np.ndarray, target: torch.Tensor | None) -> np.ndarray:
        clean = obj.Clean.of(victim, victim.tensor(centre.reshape((-1,) + victim.obs_shape)))
        start = self._start.sample(centre)[:, 0] if self._start is not None else centre
        if target is None:
            loss_fn = lambda z: self._objective(victim, z, clean, None)  # noqa: E731
            hit_fn = None
        else:
            loss_fn = lambda z: obj.target_closeness(victim, z, target)  # noqa: E731
            hit_fn = lambda z: self._hit(victim, z, target)  # noqa: E731
        return ascend(victim, threat, centre, start, self.steps, threat.scaled(self.step_size, "step_size"), loss_fn, hit_fn=hit_fn)

    def _hit(self, victim: Victim, z: torch.Tensor, target: torch.Tensor) -> torch.Tensor:
        with torch.no_grad():
            a = victim.actions_of_scores(victim.scores(z))
        if victim.discrete:
            return a == target
        return (a - target).abs().amax(dim=-1) <= self.target_tol

    def _params(self) -> dict[str, Any]:
        step = float(self.step_size) if np.size(self.step_size) == 1 else "<per feature>"
        return {**super()._params(), "steps": self.steps, "step_size": step, "random_start": self.random_start, "objective": self.objective}


class FGSM(PGD):
    """The fast gradient sign method: one step of length ``eps`` on :class:`PGD`'s objective.

    ``z = Π(s + eps·sign(∇L(s)))`` for L∞, ``Π(s + eps·∇L/‖∇L‖₂)`` for L2 (untargeted or
    targeted). The action deviation of a continuous victim has zero gradient at ``s`` (it is its
    minimum), so there FGSM takes the R+FGSM form of Tramèr et al. (2018): a random sign step
    ``s' = s + (eps/2)·sign(ξ)``, then ``z = Π(s' + (eps/2)·dir(∇L(s')))``.

    Args:
        eps: the radius in the victim's policy space ([0, 1] units for uint8).
        norm: ``"linf"`` or ``"l2"``.
        seed: the seed of the R+FGSM random step (plain FGSM draws nothing).
        objective: as for :class:`PGD`.
        target_tol: as for :class:`PGD`.
        random_start: ``None`` (R+FGSM exactly where the gradient at ``s`` vanishes), ``True`` or ``False``.
    """

    def __init__(
        self,
        eps: float | np.ndarray,
        norm: str = "linf",
        seed: int | None = None,
        objective: str = "auto",
        target_tol: float = 0.05,
        random_start: bool | None = None,
    ) -> None:
        super().__init__(eps, steps=1, step_size=eps, random_start=False, norm=norm, objective=objective, target_tol=target_tol, seed=seed)
        if random_start is not None and not isinstance(random_start, bool):
            raise InvalidArgumentError(f"`random_start` must be None or a bool, got {random_start!r}", "random_start")
        self.fgsm_random_start = random_start

    def _on_new_threat(self, threat: Threat) -> None:
        self._start = threat.sampler(self.eps / 2.0, 1, "sign", tag=1)

    def _attack(self, victim: Victim, threat: Threat, centre: np.ndarray, raw: np.ndarray, target: torch.Tensor | None) -> np.ndarray:
        shape = (-1,) + victim.obs_shape
        clean = obj.Clean.of(victim, victim.tensor(centre.reshape(shape)))
        rand = self.fgsm_random_start
        if rand is None:
            rand = target is None and not victim.discrete and self.objective == "action"
        assert self._start is not None
        start = threat.project(centre, self._start.sample(centre)[:, 0]) if rand else centre
        zt = victim.tensor(start.reshape(shape)).requires_grad_(True)
        loss = self._objective(victim, zt, clean, None) if target is None else obj.target_closeness(victim, zt, target)
        (grad,) = torch.autograd.grad(loss.sum(), zt)
        g = np.ascontiguousarray(grad.cpu().numpy().reshape(centre.shape[0], -1), dtype=np.float64)
        step = self.step_size / 2.0 if rand else self.step_size
        # The step itself, not the better of start and step: FGSM as published.
        return threat.kernel.step(centre, start, g, threat.scaled(step, "step_size"), 0.0)

    def _params(self) -> dict[str, Any]:
        return {**super()._params(), "steps": 1, "random_start": self.fgsm_random_start}
