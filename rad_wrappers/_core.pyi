"""Stubs of the Rust extension ``rad_wrappers._core`` (hand-written; checked by ``mypy.stubtest``)."""

import numpy as np
import numpy.typing as npt

__version__: str

class NeighbourhoodKernel:
    """Batched neighbourhood sampler over flattened observations.

    Row ``i`` of every batch draws from random stream ``i`` of ``seed``.

    Args:
        eps: one radius, or one per feature, in [0, 1] units for uint8 observations.
        low: lower bounds per feature in raw units (``-inf`` where unbounded).
        high: upper bounds per feature in raw units (``inf`` where unbounded).
        k: samples per observation (>= 1).
        norm: ``"linf"`` or ``"l2"``.
        mode: ``"uniform"`` (in the ball) or ``"sign"`` (random L∞ corners / L2 sphere).
        include_centre: make sample 0 of each row the observation itself.
        seed: the seed of every stream.
    """

    def __init__(
        self,
        eps: list[float],
        low: list[float],
        high: list[float],
        k: int,
        norm: str,
        mode: str,
        include_centre: bool,
        seed: int,
    ) -> None: ...
    def sample(self, obs: npt.NDArray[np.float32] | npt.NDArray[np.float64] | npt.NDArray[np.uint8]) -> npt.NDArray[np.generic]:
        """``[N, K, D]`` samples of the ``[N, D]`` observations, same dtype."""
    def reseed(self, seed: int) -> None:
        """Restarts every stream from ``seed``."""
    @property
    def k(self) -> int:
        """Samples per observation."""

def ccer_regret(
    reward: npt.NDArray[np.float64], neighbour_rewards: npt.NDArray[np.float64]
) -> tuple[npt.NDArray[np.float64], npt.NDArray[np.float64]]:
    """``(regret [N], neighbour_min [N])`` with ``regret = reward - min_k neighbour_rewards[:, k]``."""

# --- MuJoCo locomotion oracle -------------------------------------------------

# --- highway-env oracle -------------------------------------------------------
