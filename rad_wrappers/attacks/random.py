"""Uniform noise in the threat set: the baseline every gradient attack must beat."""

from __future__ import annotations

from typing import Any

import numpy as np
import torch

from rad_wrappers.attacks.base import Attack, Threat
from rad_wrappers.neighbourhood import NeighbourhoodSampler
from rad_wrappers.validation import check_choice, check_radius
from rad_wrappers.victims import Victim

__all__ = ["RandomAttack"]


class RandomAttack(Attack):
    """A uniform draw in ``N(s) = {‖z − s‖_p ≤ eps} ∩ bounds`` (policy space), one per observation.

    Draws come from :class:`~rad_wrappers.NeighbourhoodSampler` (``k=1``), so row ``i`` of a
    batch has a random stream of its own. ``last_info["loss"]`` is the untargeted action
    deviation (cross-entropy against the clean greedy action, or the squared deviation of the
    action mean), comparable with :class:`PGD`'s.

    Args:
        eps: the radius in the victim's policy space ([0, 1] units for uint8).
        norm: ``"linf"`` or ``"l2"``.
        seed: the seed; ``None`` draws one.
        mode: ``"uniform"`` in the ball, or ``"sign"`` (random corners of the L∞ box / the L2 sphere).

    Example:
        >>> import numpy as np, torch
        >>> from gymnasium import spaces
        >>> from rad_wrappers.attacks import RandomAttack
        >>> from rad_wrappers.victims import TorchVictim
        >>> victim = TorchVictim(torch.nn.Linear(3, 2), spaces.Box(-1.0, 1.0, (3,), np.float32), spaces.Discrete(2))
        >>> obs = np.zeros((5, 3), dtype=np.float32)
        >>> z = RandomAttack(eps=0.1, seed=0).perturb(victim, obs)
        >>> bool(np.abs(z - obs).max() <= 0.1)
        True
    """

    def __init__(self, eps: float | np.ndarray, norm: str = "linf", seed: int | None = None, mode: str = "uniform") -> None:
        super().__init__(eps, norm, seed)
        self.mode = check_choice(mode, "mode", ("uniform", "sign"))
        self._sampler: NeighbourhoodSampler | None = None

    def _on_new_threat(self, threat: Threat) -> None:
        self._sampler = threat.sampler(check_radius(self.eps, "eps"), 1, self.mode, tag=1)

    def _attack(self, victim: Victim, threat: Threat, centre: np.ndarray, raw: np.ndarray, target: torch.Tensor | None) -> np.ndarray:
        assert self._sampler is not None
        return self._sampler.sample(centre)[:, 0]

    def _params(self) -> dict[str, Any]:
        return {**super()._params(), "mode": self.mode}
