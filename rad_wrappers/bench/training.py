"""Training throughput on Hopper-v5: PPO against RAD-PPO (wrapper regret and Q-proxy regret).

Each model trains ``steps`` steps with the same settings (``n_steps=2048``, net_arch [256, 256],
seed 0) in this process, one after another; the figure to read is each one's ratio to PPO.
"""

from __future__ import annotations

import time
from typing import Any

import gymnasium as gym
import torch
from stable_baselines3 import PPO

from rad_wrappers.oracles import MujocoLocomotionReward
from rad_wrappers.sb3 import RadPPO

_KW: dict[str, Any] = {"n_steps": 2048, "policy_kwargs": {"net_arch": [256, 256]}, "seed": 0, "device": "cpu"}


def _rate(model: Any, steps: int) -> float:
    t0 = time.perf_counter()
    model.learn(steps)
    return steps / (time.perf_counter() - t0)


def run(steps: int = 8192) -> list[dict[str, Any]]:
    """One row per variant: steps/s and the ratio to PPO."""
    torch.set_num_threads(1)
    env = gym.make("Hopper-v5")
    wrapped = RadPPO.wrap(gym.make("Hopper-v5"), MujocoLocomotionReward(env), eps=3 / 255, k=10, seed=0)
    variants = [
        ("PPO", lambda: PPO("MlpPolicy", gym.make("Hopper-v5"), **_KW)),
        ("RAD-PPO, RadPPO.wrap + MujocoLocomotionReward, K = 10", lambda: RadPPO("MlpPolicy", wrapped, **_KW)),
        ('RAD-PPO, regret_source="qproxy"', lambda: RadPPO("MlpPolicy", gym.make("Hopper-v5"), regret_source="qproxy", **_KW)),
    ]
    rows: list[dict[str, Any]] = []
    for name, make in variants:
        rows.append({"variant": name, "steps": steps, "rate": _rate(make(), steps)})
    base = rows[0]["rate"]
    for r in rows:
        r["ratio"] = r["rate"] / base
    return rows
