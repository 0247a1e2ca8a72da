"""Steps per second of the Rust twin against highway-env, measured in the same run.

For each id, both envs are made with ``gym.make`` (the twin as ``rad/<id>``) and driven by the same
seeded random actions from ``reset(seed=0)``, resets included (an ended episode is reset with no
seed, continuing the generator). highway-env runs a short stretch (tens of steps per second here),
the twin a long one. The vector rows step ``gym.make_vec("rad/<id>", num_envs=N, threads=T)`` with
seeded random action batches; their rate counts every member's step (aggregate), and their ratio is
against highway-env's single env. An id the twin does not implement yet is reported as such::

    .venv/bin/python -m rad_wrappers.bench --only highway-twin
"""

from __future__ import annotations

import time
import warnings
from typing import Any

import gymnasium as gym
import numpy as np

from rad_wrappers.error import UnsupportedConfigError
from rad_wrappers.highway import HIGHWAY_IDS

__all__ = ["run", "table", "implemented"]


def implemented(env_id: str) -> bool:
    """Whether the twin implements highway-env's ``env_id`` (its simulator does not refuse the id)."""
    from rad_wrappers._core import HighwaySim

    try:
        HighwaySim(env_id)
    except UnsupportedConfigError as err:
        if err.arg == "env_id":
            return False
        raise
    return True


def _rate(env: gym.Env[Any, Any], steps: int, seed: int) -> float:
    """Steps per second over ``steps`` seeded random actions from ``reset(seed)``, resets included."""
    space = gym.spaces.Discrete(int(env.action_space.n))  # type: ignore[attr-defined]
    space.seed(seed)
    actions = [int(space.sample()) for _ in range(steps)]
    t0 = time.perf_counter()
    env.reset(seed=seed)
    for a in actions:
        _, _, terminated, truncated, _ = env.step(a)
        if terminated or truncated:
            env.reset()
    return steps / (time.perf_counter() - t0)


def _vector_rate(env_id: str, num_envs: int, threads: int, steps: int, seed: int) -> float:
    """Aggregate member steps per second of the vector env over ``steps`` batched steps."""
    envs = gym.make_vec(f"rad/{env_id}", num_envs=num_envs, threads=threads)
    rng = np.random.default_rng(seed)
    n = int(envs.single_action_space.n)  # type: ignore[attr-defined]
    actions = rng.integers(0, n, size=(steps, num_envs), dtype=np.int64)
    t0 = time.perf_counter()
    envs.reset(seed=seed)
    for a in actions:
        envs.step(a)
    rate = steps * num_envs / (time.perf_counter() - t0)
    envs.close()
    return rate


# (highway-env steps, twin steps) per id, sized by each env's speed here (highway-v0: 50 vehicles at 15 Hz).
STEPS: dict[str, tuple[int, int]] = {
    "highway-fast-v0": (300, 20_000),
    "highway-v0": (100, 5_000),
    "merge-v0": (300, 20_000),
    "roundabout-v0": (300, 20_000),
    "intersection-v0": (200, 10_000),
}


def run(scale: float = 1.0, num_envs: int = 256, threads: tuple[int, ...] = (1, 2), seed: int = 0, ids: tuple[str, ...] = HIGHWAY_IDS) -> list[dict[str, Any]]:
    """One row per id: highway-env and twin steps/s and their ratio, and the vector env's aggregate
    rates (one per thread count; four times as many member steps as the single twin's); ``implemented`` False
    for ids the twin lacks. ``scale`` multiplies every step count."""
    import highway_env  # noqa: F401  (registers the envs)

    import rad_wrappers.highway  # noqa: F401  (registers the rad/ ids)

    rows = []
    for env_id in ids:
        highway_steps, twin_steps = (max(10, int(n * scale)) for n in STEPS[env_id])
        row: dict[str, Any] = {"env": env_id, "implemented": implemented(env_id), "highway_steps": highway_steps}
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", DeprecationWarning)
            real = gym.make(env_id)
        row["highway_rate"] = _rate(real, highway_steps, seed)
        real.close()
        if row["implemented"]:
            twin = gym.make(f"rad/{env_id}")
            row["twin_steps"] = twin_steps
            row["twin_rate"] = _rate(twin, twin_steps, seed)
            row["ratio"] = row["twin_rate"] / row["highway_rate"]
            twin.close()
            # 4x the single twin's member steps: a batched step of 256 members is short, and a few dozen of them are noisy
            row["num_envs"], row["vector_steps"] = num_envs, max(10, 4 * twin_steps // num_envs)
            row["vector"] = {t: _vector_rate(env_id, num_envs, t, row["vector_steps"], seed) for t in threads}
        rows.append(row)
    return rows


def table(rows: list[dict[str, Any]]) -> str:
    """The rows as a markdown table."""
    threads = sorted({t for r in rows for t in r.get("vector", {})})
    head = "| env | highway-env steps/s | twin steps/s | twin / highway-env |"
    rule = "|---|---:|---:|---:|"
    for t in threads:
        head += f" vector steps/s, {t} thread{'s' if t > 1 else ''} | vector / highway-env |"
        rule += "---:|---:|"
    lines = [head, rule]
    for r in rows:
        line = f"| {r['env']} | {r['highway_rate']:.1f} |"
        if not r["implemented"]:
            line += " not implemented yet | — |" + " — | — |" * len(threads)
        else:
            line += f" {r['twin_rate']:,.0f} | {r['ratio']:,.0f}× |"
            for t in threads:
                v = r["vector"][t]
                line += f" {v:,.0f} | {v / r['highway_rate']:,.0f}× |"
        lines.append(line)
    lines.append("")
    lines.append(
        "Steps per id (highway-env / twin / vector batched steps × members): "
        + "; ".join(
            f"{r['env']} {r['highway_steps']} / {r['twin_steps']} / {r['vector_steps']} × {r['num_envs']}" if r["implemented"] else f"{r['env']} {r['highway_steps']} / — / —"
            for r in rows
        )
        + ". Seeded random actions, resets included."
    )
    return "\n".join(lines)
