"""MAD, the maximal action difference attack of SA-PPO (Zhang et al. 2020).

It maximises ``KL(π(·|s) ‖ π(·|z))`` over the threat set by signed gradient steps with SGLD
noise: SA-PPO starts at a random corner ``s + α·sign(ξ)`` of the step box (the KL gradient
vanishes at ``z = s``) and at step ``t`` moves by ``α·sign(∇ + σ_t·ξ)`` with
``σ_t = sqrt(2·β·α)/(t + 2)``, ``ξ`` standard normal, ``α = eps/steps`` by default. The noise
is drawn by the Rust core from per-row seeded streams.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np
import torch

from rad_wrappers.attacks import objectives as obj
from rad_wrappers.attacks.base import Attack, Threat
from rad_wrappers.attacks.gradient import ascend
from rad_wrappers.neighbourhood import NeighbourhoodSampler
from rad_wrappers.validation import check_int, check_radius, check_real
from rad_wrappers.victims import Victim

__all__ = ["MAD"]


class MAD(Attack):
    """Maximal action difference: ``max_{z ∈ N(s)} KL(π(·|s) ‖ π(·|z))`` with SGLD noise.

    The divergence is the KL of the victim's action distributions: categorical for DQN
    (``softmax(Q/T)``) and discrete policy gradients, diagonal Gaussian for continuous ones
    (SA-PPO's ``‖(μ(z) − μ(s))/σ‖²`` up to a constant factor); for deterministic actors
    (TD3/SAC's deterministic action) it is ``½‖a(z) − a(s)‖²``. Each row returns its best
    iterate. ``last_info["loss"]`` is the divergence at the returned observation.

    Args:
        eps: the radius in the victim's policy space ([0, 1] units for uint8).
        steps: SGLD steps (default 10).
        step_size: ``α`` in eps units; default ``eps/steps`` (SA-PPO's).
        sgld_noise: ``β``, the SGLD noise factor: step ``t`` adds ``sqrt(2·β·α_policy)/(t + 2)``
            times standard normal noise to the gradient before its sign (``α_policy``: ``α`` in
            policy-space units). SA-PPO's attack uses 1; 0 turns MAD into PGD on the KL.
        norm: ``"linf"`` or ``"l2"`` (the L2 version steps along the normalised noisy gradient
            and starts on the sphere of radius ``α``).
        seed: the seed of the start and the noise; ``None`` draws one.
    """

    def __init__(
        self,
        eps: float | np.ndarray,
        steps: int = 10,
        step_size: float | np.ndarray | None = None,
        sgld_noise: float = 1.0,
        norm: str = "linf",
        seed: int | None = None,
    ) -> None:
        super().__init__(eps, norm, seed)
        self.steps = check_int(steps, "steps", 1, meaning="gradient steps")
        self.step_size = self.eps / self.steps if step_size is None else check_radius(step_size, "step_size")
        self.sgld_noise = check_real(sgld_noise, "sgld_noise", 0.0, meaning="the SGLD noise factor beta")
        self._start: NeighbourhoodSampler | None = None

    def _on_new_threat(self, threat: Threat) -> None:
        self._start = threat.sampler(self.step_size, 1, "sign", tag=2)

    def _objective(self, victim: Victim, z: torch.Tensor, clean: obj.Clean, target: torch.Tensor | None) -> torch.Tensor:
        return obj.action_divergence(victim, z, clean, obj.clean_distribution(victim, clean))

    def _attack(self, victim: Victim, threat: Threat, centre: np.ndarray, raw: np.ndarray, target: torch.Tensor | None) -> np.ndarray:
        assert self._start is not None
        clean = obj.Clean.of(victim, victim.tensor(centre.reshape((-1,) + victim.obs_shape)))
        clean_dist = obj.clean_distribution(victim, clean)
        start = threat.project(centre, self._start.sample(centre)[:, 0])
        step = threat.scaled(self.step_size, "step_size")
        # SA-PPO's noise factor, from the mean step length where steps are per feature.
        base = math.sqrt(2.0 * self.sgld_noise * float(np.mean(step)))
        return ascend(
            victim,
            threat,
            centre,
            start,
            self.steps,
            step,
            lambda z: obj.action_divergence(victim, z, clean, clean_dist),
            noise=lambda t: base / (t + 2),
        )

    def _params(self) -> dict[str, Any]:
        step = float(self.step_size) if np.size(self.step_size) == 1 else "<per feature>"
        return {**super()._params(), "steps": self.steps, "step_size": step, "sgld_noise": self.sgld_noise}
