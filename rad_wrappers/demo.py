"""``make demo``: random-policy episodes on Hopper-v5 and highway-fast-v0 under CCERReward.

Prints, per episode, the env's return and the CCER regret statistics: the
per-step regret ``R(z_t, a_t) − min_{s∈N(z_t)} R(s, a_t)`` with the analytic
reward oracle of each env, K = 10 neighbours at eps = 3/255 (the paper's setting).
"""

from __future__ import annotations

from typing import Any

import gymnasium as gym
import numpy as np

from rad_wrappers.seeding import RandomActions
from rad_wrappers.ccer import CCERReward
from rad_wrappers.cli import parse_eps
from rad_wrappers.oracles.selection import for_env

__all__ = ["DEFAULT_ENVS", "parse_eps", "run_episode", "run_demo", "main"]

DEFAULT_ENVS = ("Hopper-v5", "highway-fast-v0")


def run_episode(env: gym.Env[Any, Any], seed: int) -> dict[str, float]:
    """One random-policy episode; returns its statistics."""
    env.reset(seed=seed)
    random_action = RandomActions(env, seed)
    ret, regrets, minima, steps = 0.0, [], [], 0
    while True:
        _, _, terminated, truncated, info = env.step(random_action())
        ret += info["env_reward"]
        regrets.append(info["ccer_regret"])
        minima.append(info["neighbour_reward_min"])
        steps += 1
        if terminated or truncated:
            break
    r = np.asarray(regrets)
    return {"steps": steps, "return": ret, "regret_mean": float(r.mean()), "regret_max": float(r.max()),
            "regret_sum": float(r.sum()), "neighbour_min_mean": float(np.mean(minima))}  # fmt: skip


def run_demo(envs: list[str] | tuple[str, ...] = DEFAULT_ENVS, episodes: int = 3, eps: float = 3 / 255, k: int = 10, seed: int = 0) -> None:
    """Runs the demo and prints a markdown table per env."""
    from rad_wrappers.harness import make_env  # the registering imports, the evaluation pipeline

    for env_id in envs:
        base = make_env(env_id)
        oracle = for_env(base, seed=seed)
        env = CCERReward(base, oracle, eps=eps, k=k, seed=seed)
        print(f"\n{env_id}: oracle {type(oracle).__name__}, eps = {eps:.4f}, K = {k}, random policy\n")
        print("| episode | steps | return | regret mean | regret max | regret sum | neighbour min mean |")
        print("|---|---|---|---|---|---|---|")
        for ep in range(episodes):
            s = run_episode(env, seed + ep)
            print(f"| {ep} | {s['steps']} | {s['return']:.2f} | {s['regret_mean']:.4f} | {s['regret_max']:.4f} "
                  f"| {s['regret_sum']:.3f} | {s['neighbour_min_mean']:.4f} |")  # fmt: skip
        env.close()


def main(argv: list[str] | None = None) -> None:
    """Entry point of ``python -m rad_wrappers.demo`` / ``rad demo`` (the parser is :func:`rad_wrappers.cli.build_parser` ``("demo")``)."""
    from rad_wrappers.cli import run

    run("demo", argv)


if __name__ == "__main__":
    main()
