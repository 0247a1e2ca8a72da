"""A small purpose-built env with injectable spaces and a known reward function.

``LinearRewardEnv``: observations drift in a Box, the reward is ``w·s + c[a]``, an
exact function of observation and action, so the regret of an L∞ neighbourhood of
radius eps is known in closed form: ``min_{s∈N(z)} w·s = w·z − eps·‖w‖₁``.
"""

from __future__ import annotations

from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium import spaces


class LinearRewardEnv(gym.Env[np.ndarray, int]):
    """Observation ``s`` in ``[-1, 1]^d``; action ``a`` in ``{0, 1}`` nudges ``s``; reward ``w·s + c[a]``."""

    metadata = {"render_modes": []}

    def __init__(self, w: Any = (1.0,), c: Any = (0.0, 0.1), dtype: Any = np.float32, horizon: int = 50) -> None:
        self.w = np.asarray(w, dtype=np.float64)
        self.c = np.asarray(c, dtype=np.float64)
        self.observation_space = spaces.Box(-1.0, 1.0, shape=self.w.shape, dtype=dtype)
        self.action_space = spaces.Discrete(len(self.c))
        self.horizon = horizon
        self._s = np.zeros(self.w.shape)
        self._t = 0

    def reward_of(self, obs: np.ndarray, actions: np.ndarray) -> np.ndarray:
        """The exact reward of a batch of observation-action pairs."""
        obs = np.asarray(obs, dtype=np.float64).reshape(len(actions), -1)
        return obs @ self.w + self.c[np.asarray(actions, dtype=np.int64)]

    def reset(self, *, seed: int | None = None, options: dict[str, Any] | None = None) -> tuple[np.ndarray, dict[str, Any]]:
        super().reset(seed=seed)
        self._s = self.np_random.uniform(-0.5, 0.5, size=self.w.shape)
        self._t = 0
        return self._s.astype(self.observation_space.dtype), {}

    def step(self, action: int) -> tuple[np.ndarray, float, bool, bool, dict[str, Any]]:
        reward = float(self._s @ self.w + self.c[int(action)])
        drift = 0.1 if int(action) == 1 else -0.1
        self._s = np.clip(self._s + drift + self.np_random.normal(0, 0.05, size=self._s.shape), -0.9, 0.9)
        self._t += 1
        return self._s.astype(self.observation_space.dtype), reward, False, self._t >= self.horizon, {}


class ForgetfulCopyEnv(gym.Env[np.ndarray, int]):
    """A counter whose deep copy starts over at 0, as a deep-copied MuJoCo or ALE env does."""

    metadata = {"render_modes": []}

    def __init__(self) -> None:
        self.observation_space = spaces.Box(0.0, 1000.0, shape=(1,), dtype=np.float32)
        self.action_space = spaces.Discrete(2)
        self.count = 0

    def __deepcopy__(self, memo: dict[int, Any]) -> "ForgetfulCopyEnv":
        return ForgetfulCopyEnv()

    def reset(self, *, seed: int | None = None, options: dict[str, Any] | None = None) -> tuple[np.ndarray, dict[str, Any]]:
        super().reset(seed=seed)
        self.count = 0
        return np.array([self.count], dtype=np.float32), {}

    def step(self, action: int) -> tuple[np.ndarray, float, bool, bool, dict[str, Any]]:
        self.count += 1 + int(action)
        return np.array([self.count], dtype=np.float32), float(self.count), False, False, {}


class DriftEnv(gym.Env[np.ndarray, np.ndarray]):
    """A point on a line that a proportional controller holds at 0: the worst observation attack is known.

    ``x' = x + a/2`` (``a`` clipped to ``[-1, 1]``), reward ``−|x'|``, 100 steps. The victim
    ``a = −z`` (:func:`drift_controller`) halves ``x`` every step. Seeing ``z = x + δ`` with
    ``|δ| <= eps`` it moves to ``x' = (x − δ)/2``, so the greedy attack ``δ = −eps·sign(x)`` drives
    ``|x|`` to ``eps`` and is optimal (every step's ``|x'|`` is as large as the ball allows, and a
    larger ``|x|`` only helps the next step); uniform noise in the ball keeps ``|x|`` near ``eps/4``.
    """

    metadata = {"render_modes": []}

    def __init__(self, horizon: int = 100) -> None:
        self.observation_space = spaces.Box(-2.0, 2.0, shape=(1,), dtype=np.float32)
        self.action_space = spaces.Box(-1.0, 1.0, shape=(1,), dtype=np.float32)
        self.horizon = horizon
        self._x = 0.0
        self._t = 0

    def reset(self, *, seed: int | None = None, options: dict[str, Any] | None = None) -> tuple[np.ndarray, dict[str, Any]]:
        super().reset(seed=seed)
        self._x = float(self.np_random.uniform(-0.1, 0.1))
        self._t = 0
        return np.array([self._x], dtype=np.float32), {}

    def step(self, action: np.ndarray) -> tuple[np.ndarray, float, bool, bool, dict[str, Any]]:
        a = float(np.clip(np.asarray(action, dtype=np.float64).reshape(-1)[0], -1.0, 1.0))
        self._x = float(np.clip(self._x + 0.5 * a, -2.0, 2.0))
        self._t += 1
        return np.array([self._x], dtype=np.float32), -abs(self._x), False, self._t >= self.horizon, {}


DRIFT_ID = "rad-test/Drift-v0"
if DRIFT_ID not in gym.registry:
    gym.register(DRIFT_ID, entry_point=DriftEnv)


def drift_controller(path: Any) -> Any:
    """Saves (to ``path``) and returns an SB3 PPO whose deterministic policy is ``a = −z`` on :class:`DriftEnv`."""
    import torch
    from stable_baselines3 import PPO

    model = PPO("MlpPolicy", DriftEnv(), n_steps=64, batch_size=64, seed=0, device="cpu", policy_kwargs={"net_arch": []})
    with torch.no_grad():
        model.policy.action_net.weight.fill_(-1.0)
        model.policy.action_net.bias.zero_()
        model.policy.log_std.fill_(-5.0)
    model.save(path)
    return model
