"""Where ``R(z_t, a_t)`` comes from, measured: the env's reward or the (approximate) oracle's.

With the env's reward, an approximate oracle's own error enters the regret; the
share of steps whose regret is clipped to 0 (the oracle scored every neighbour
above the env's reward) shows how much.
"""

from __future__ import annotations

from typing import Any

import gymnasium as gym
import numpy as np

from rad_wrappers.seeding import RandomActions
from rad_wrappers.ccer import CCERReward
from rad_wrappers.oracles.selection import for_env


def run(env_id: str = "Hopper-v5", steps: int = 2000, seed: int = 0) -> list[dict[str, Any]]:
    """One row per reward source: regret mean, std, max and the share of zero regrets."""
    rows = []
    for source in ("env", "oracle"):
        base = gym.make(env_id)
        env = CCERReward(base, for_env(base, prefer="analytic"), eps=3 / 255, k=10, seed=seed, reward_source=source)
        env.reset(seed=seed)
        random_action = RandomActions(env, seed)
        regrets = []
        for _ in range(steps):
            _, r, term, trunc, _ = env.step(random_action())
            regrets.append(r)
            if term or trunc:
                env.reset()
        r = np.asarray(regrets)
        rows.append({"env": env_id, "source": source, "steps": steps, "mean": r.mean(), "std": r.std(), "max": r.max(), "zero": (r == 0).mean()})
        env.close()
    return rows
