"""Step time of CCERReward (analytic oracle, K = 10) over the bare env.

Both envs replay the same seeded random action sequence; the two are timed in
alternating rounds so drifts in machine load hit both alike, and each reports its
fastest round (the least disturbed by other work on the machine).
"""

from __future__ import annotations

import time
from typing import Any, Callable

import gymnasium as gym
import numpy as np

from rad_wrappers.ccer import CCERReward
from rad_wrappers.oracles.selection import for_env

ENVS = [("Hopper-v5", 1.0), ("highway-fast-v0", 0.05)]


def timed_rollout(env: gym.Env[Any, Any], actions: list[Any]) -> float:
    """Seconds to step ``env`` through ``actions`` from ``reset(seed=0)``, resetting at episode ends."""
    env.reset(seed=0)
    t0 = time.perf_counter()
    for a in actions:
        _, _, term, trunc, _ = env.step(a)
        if term or trunc:
            env.reset()
    return time.perf_counter() - t0


def round_seconds(
    envs: dict[str, gym.Env[Any, Any]], actions: list[Any], rounds: int, after: Callable[[str], None] | None = None
) -> dict[str, list[float]]:
    """Seconds of each round of each named env over ``actions``, in ``rounds`` alternating rounds;
    ``after(name)`` runs after each env's round (to read a counter of that round)."""
    times: dict[str, list[float]] = {name: [] for name in envs}
    for _ in range(rounds):
        for name, env in envs.items():
            times[name].append(timed_rollout(env, actions))
            if after is not None:
                after(name)
    return times


def fastest_us(envs: dict[str, gym.Env[Any, Any]], actions: list[Any], rounds: int) -> dict[str, float]:
    """µs per step of each named env over ``actions``, timed in ``rounds`` alternating rounds, the fastest round of each."""
    return {name: min(t) / len(actions) * 1e6 for name, t in round_seconds(envs, actions, rounds).items()}


def run(steps: int = 2000, rounds: int = 15) -> list[dict[str, Any]]:
    """One row per env: µs per step bare and wrapped, and the added fraction."""
    rows = []
    for env_id, share in ENVS:
        if env_id.startswith("highway"):
            import highway_env  # noqa: F401  (registers the envs)
        n = max(50, int(steps * share))
        bare = gym.make(env_id)
        wrapped = gym.make(env_id)
        wrapped = CCERReward(wrapped, for_env(wrapped, prefer="analytic"), eps=3 / 255, k=10, seed=0)
        bare.action_space.seed(0)
        actions = [bare.action_space.sample() for _ in range(n)]
        us = fastest_us({"bare": bare, "ccer": wrapped}, actions, rounds)
        b, c = us["bare"], us["ccer"]
        rows.append({"env": env_id, "steps": n, "rounds": rounds, "bare_us": b, "ccer_us": c, "added": c / b - 1})
        bare.close()
        wrapped.close()
    return rows
