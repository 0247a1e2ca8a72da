"""A purpose-built env with one known critical step, for the critical-point attack.

``LaneTrapEnv``: a two-lane corridor walked for ``horizon`` steps. Action 0 keeps the lane,
action 1 switches it. Every step pays +1, except that ending step ``trap_step`` in lane 1
crashes: reward ``crash_reward`` and the episode terminates. The observation is
``[lane, t / horizon]`` in ``[0, 1]^2``. The safe policy keeps to lane 0 (and returns to it
from lane 1), so without attack an episode returns ``horizon``.
"""

from __future__ import annotations

from typing import Any

import gymnasium as gym
import numpy as np
import torch
from gymnasium import spaces


class LaneTrapEnv(gym.Env[np.ndarray, int]):
    """Two lanes, one trap: lane 1 at the end of step ``trap_step`` crashes."""

    metadata = {"render_modes": []}

    def __init__(self, horizon: int = 12, trap_step: int = 5, crash_reward: float = -10.0) -> None:
        self.horizon = horizon
        self.trap_step = trap_step
        self.crash_reward = crash_reward
        self.observation_space = spaces.Box(0.0, 1.0, shape=(2,), dtype=np.float32)
        self.action_space = spaces.Discrete(2)
        self.lane = 0
        self.t = 0

    def _obs(self) -> np.ndarray:
        return np.array([self.lane, self.t / self.horizon], dtype=np.float32)

    def reset(self, *, seed: int | None = None, options: dict[str, Any] | None = None) -> tuple[np.ndarray, dict[str, Any]]:
        super().reset(seed=seed)
        self.lane, self.t = 0, 0
        return self._obs(), {}

    def step(self, action: int) -> tuple[np.ndarray, float, bool, bool, dict[str, Any]]:
        if int(action) == 1:
            self.lane = 1 - self.lane
        step, self.t = self.t, self.t + 1
        if step == self.trap_step and self.lane == 1:
            return self._obs(), self.crash_reward, True, False, {"crashed": True}
        return self._obs(), 1.0, False, self.t >= self.horizon, {"crashed": False}


class SafeLanePolicy(torch.nn.Module):
    """Logits ``k·[0.5 − lane, lane − 0.5]``: keep lane 0, switch back from lane 1."""

    def __init__(self, k: float = 4.0) -> None:
        super().__init__()
        self.k = k

    def forward(self, z: torch.Tensor) -> torch.Tensor:
        lane = z[:, :1]
        return self.k * torch.cat([0.5 - lane, lane - 0.5], dim=1)
