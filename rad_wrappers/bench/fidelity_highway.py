"""Fidelity of :class:`HighwayReward` against highway-env's own rewards, as a markdown table.

Random actions, seed 0, one env after another::

    .venv/bin/python -m rad_wrappers.bench.fidelity_highway [--scale 1.0]

``--scale`` multiplies every env's step count (the defaults fit a few minutes
on two cores: highway-env runs at 20 to 70 steps per second here).
"""

from __future__ import annotations

import argparse
import time
import warnings
from dataclasses import dataclass

import gymnasium as gym

from rad_wrappers.oracles.fidelity import Fidelity, measure_fidelity
from rad_wrappers.oracles.highway import HighwayReward

# (env id, steps): sized by each env's speed here.
ENVS: tuple[tuple[str, int], ...] = (
    ("highway-fast-v0", 2000),
    ("merge-v0", 2000),
    ("roundabout-v0", 1000),
    ("intersection-v0", 1000),
)


@dataclass
class Args:
    """Command-line arguments."""

    scale: float = 1.0
    """Multiplies every env's step count."""
    seed: int = 0
    """Seeds the envs and their action spaces."""


def run(args: Args) -> list[tuple[Fidelity, float]]:
    """Each env's fidelity and the seconds it took."""
    import highway_env  # noqa: F401  (registers the envs)

    out = []
    for env_id, steps in ENVS:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", DeprecationWarning)
            env = gym.make(env_id)
        start = time.perf_counter()
        f = measure_fidelity(env, HighwayReward(env), steps=max(1, int(steps * args.scale)), seed=args.seed)
        out.append((f, time.perf_counter() - start))
        env.close()
    return out


def table(rows: list[tuple[Fidelity, float]]) -> str:
    """The figures as a markdown table."""
    lines = [
        "| env | steps | episodes | correlation | max abs error | mean abs error | reward std |",
        "|---|---:|---:|---:|---:|---:|---:|",
    ]
    for f, _ in rows:
        lines.append(
            f"| {f.env_id} | {f.steps} | {f.episodes} | {f.correlation:.3f} | {f.max_abs_error:.3f} | {f.mean_abs_error:.4f} | {f.reward_std:.3f} |"
        )
    return "\n".join(lines)


def main() -> None:
    """Prints the fidelity table."""
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--scale", type=float, default=Args.scale, help="multiplies every env's step count")
    p.add_argument("--seed", type=int, default=Args.seed, help="seeds the envs and their action spaces")
    ns = p.parse_args()
    rows = run(Args(scale=ns.scale, seed=ns.seed))
    print(table(rows))
    print()
    print("seconds: " + ", ".join(f"{f.env_id} {s:.0f}" for f, s in rows))


if __name__ == "__main__":
    main()
