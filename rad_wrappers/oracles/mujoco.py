"""Work in progress: MujocoLocomotionReward."""

from __future__ import annotations

from typing import Any

import numpy as np

from rad_wrappers.oracles.base import RewardOracle


class MujocoLocomotionReward(RewardOracle):
    """Not yet implemented."""

    def __init__(self, *args: Any, **kwargs: Any) -> None:
        raise NotImplementedError("MujocoLocomotionReward is being written")

    def rewards(self, observations: Any, actions: Any) -> np.ndarray:
        raise NotImplementedError
