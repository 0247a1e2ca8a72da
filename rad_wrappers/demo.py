"""``make demo``: random-policy episodes on Hopper-v5 and highway-fast-v0 under CCERReward.

Prints, per episode, the env's return and the CCER regret statistics: the
per-step regret ``R(z_t, a_t) − min_{s∈N(z_t)} R(s, a_t)`` with the analytic
reward oracle of each env, K = 10 neighbours at eps = 3/255 (the paper's setting).
"""

from __future__ import annotations

import argparse
from fractions import Fraction
from typing import Any

import gymnasium as gym
import numpy as np

from rad_wrappers.seeding import RandomActions
from rad_wrappers.ccer import CCERReward
from rad_wrappers.oracles.selection import for_env

DEFAULT_ENVS = ("Hopper-v5", "highway-fast-v0")


def parse_eps(text: str) -> float:
    """``"3/255"`` or ``"0.01"`` as a float."""
    try:
        return float(Fraction(text))
    except (ValueError, ZeroDivisionError):
        raise argparse.ArgumentTypeError(f"eps must be a number or a fraction like 3/255, got {text!r}") from None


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


def main(argv: list[str] | None = None) -> None:
    """Runs the demo and prints a markdown table per env."""
    parser = argparse.ArgumentParser(prog="python -m rad_wrappers.demo", description=__doc__.splitlines()[0])
    parser.add_argument("--envs", nargs="+", default=list(DEFAULT_ENVS), help="env ids")
    parser.add_argument("--episodes", type=int, default=3, help="episodes per env")
    parser.add_argument("--eps", type=parse_eps, default=3 / 255, help="neighbourhood radius, e.g. 3/255")
    parser.add_argument("--k", type=int, default=10, help="neighbours per step")
    parser.add_argument("--seed", type=int, default=0, help="seed of envs, actions and neighbourhoods")
    args = parser.parse_args(argv)
    for env_id in args.envs:
        if env_id.startswith(("highway", "merge", "roundabout", "intersection")):
            import highway_env  # noqa: F401  (registers the envs)
        base = gym.make(env_id)
        oracle = for_env(base, seed=args.seed)
        env = CCERReward(base, oracle, eps=args.eps, k=args.k, seed=args.seed)
        print(f"\n{env_id}: oracle {type(oracle).__name__}, eps = {args.eps:.4f}, K = {args.k}, random policy\n")
        print("| episode | steps | return | regret mean | regret max | regret sum | neighbour min mean |")
        print("|---|---|---|---|---|---|---|")
        for ep in range(args.episodes):
            s = run_episode(env, args.seed + ep)
            print(f"| {ep} | {s['steps']} | {s['return']:.2f} | {s['regret_mean']:.4f} | {s['regret_max']:.4f} "
                  f"| {s['regret_sum']:.3f} | {s['neighbour_min_mean']:.4f} |")  # fmt: skip
        env.close()


if __name__ == "__main__":
    main()
