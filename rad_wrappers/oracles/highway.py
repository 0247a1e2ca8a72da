"""Work in progress: HighwayReward."""

from __future__ import annotations

from typing import Any

import numpy as np

from rad_wrappers.oracles.base import RewardOracle


class HighwayReward(RewardOracle):
    """Not yet implemented."""

    def __init__(self, *args: Any, **kwargs: Any) -> None:
        raise NotImplementedError("HighwayReward is being written")

    def rewards(self, observations: Any, actions: Any) -> np.ndarray:
        raise NotImplementedError
