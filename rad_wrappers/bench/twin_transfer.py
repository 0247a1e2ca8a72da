"""A model trained on the Rust twin scores the same on highway-env, episode by episode, and the reverse.

    python -m rad_wrappers.bench.twin_transfer --timesteps 10000 --episodes 50 --out runs/twin-transfer

For each direction (``twin->highway-env``: DQN trained on ``rad/highway-fast-v0``; ``highway-env->twin``:
DQN trained on ``highway-fast-v0``, skipped with ``--no-reverse``), the model is trained with ``rad
train``'s recipe (reused when ``--out`` holds it), then evaluated with ``rad eval``'s protocol (episode
``i`` seeded ``1000 + i``, no attack, deterministic actions) on both ids. highway-env runs in a
subprocess with numpy's AVX-512 kernels disabled (the exact tier, see docs/highway-twin.md), so the
two ids must agree on every episode's return and length, bit for bit. Prints one line per direction
and exits non-zero on any difference.
"""

from __future__ import annotations

import argparse
import json
import os
import pathlib
import subprocess
import sys
import time
from typing import Any

from rad_wrappers.evaluate import evaluate, load_model
from rad_wrappers.highway.compare import EXACT_ENV
from rad_wrappers.train import TrainConfig, load_recipe, train

#: The exact tier's environment (numpy's AVX-512 dispatch off, OpenBLAS on its Haswell kernels): see
#: :data:`rad_wrappers.highway.compare.EXACT_ENV`.
EXACT_NUMPY_ENV = dict(EXACT_ENV)
TWIN_ID, HIGHWAY_ID = "rad/highway-fast-v0", "highway-fast-v0"


def trained(env_id: str, timesteps: int, seed: int, out: pathlib.Path) -> pathlib.Path:
    """The DQN ``rad train`` trains on ``env_id`` (its recipe, ``seed``), reused when already in ``out``."""
    run = out / f"{env_id.replace('/', '_')}-dqn-{timesteps}-s{seed}"
    final = run / "final.zip"
    if not final.is_file():
        cfg = TrainConfig("dqn", env_id, timesteps, seed, str(run), load_recipe(env_id, "dqn"), checkpoint_freq=max(1000, timesteps // 10))
        train(cfg, resume=(run / "config.json").is_file(), progress=False)
    return final


def episodes_here(model_path: str, env_id: str, episodes: int, seed: int) -> list[tuple[float, int]]:
    """``(return, length)`` of each of ``episodes`` seeded episodes of the DQN at ``model_path`` on ``env_id``."""
    res = evaluate(load_model(model_path, "dqn"), env_id, episodes=episodes, seed=seed, algo="dqn")
    return [(float(r["return"]), int(r["length"])) for r in res.rows]


def episodes_exact(model_path: str, env_id: str, episodes: int, seed: int) -> list[tuple[float, int]]:
    """:func:`episodes_here` in a fresh interpreter with numpy's AVX-512 kernels disabled (set before numpy loads)."""
    code = (
        "import json, sys; from rad_wrappers.bench.twin_transfer import episodes_here; "
        f"print(json.dumps(episodes_here({model_path!r}, {env_id!r}, {episodes}, {seed})))"
    )
    env = {**os.environ, **EXACT_NUMPY_ENV, "OMP_NUM_THREADS": "1"}
    done = subprocess.run([sys.executable, "-c", code], env=env, capture_output=True, text=True, check=False)
    if done.returncode != 0:
        raise RuntimeError(f"the exact-tier evaluation on {env_id} failed:\n{done.stderr[-4000:]}")
    return [(float(r), int(n)) for r, n in json.loads(done.stdout.strip().splitlines()[-1])]


def compare(model_path: str, episodes: int, seed: int = 1000) -> dict[str, Any]:
    """Evaluates the model on both ids in the exact tier; returns both episode lists and the mismatches."""
    twin = episodes_exact(model_path, TWIN_ID, episodes, seed)
    real = episodes_exact(model_path, HIGHWAY_ID, episodes, seed)
    mismatches = [i for i, (a, b) in enumerate(zip(twin, real)) if a != b]
    mean = lambda xs: sum(r for r, _ in xs) / len(xs)  # noqa: E731
    return {"twin": twin, "highway_env": real, "mismatches": mismatches, "twin_mean": mean(twin), "highway_env_mean": mean(real)}


def main(argv: list[str] | None = None) -> int:
    """Trains (or reuses) the models, compares their episodes on both ids; 1 when any episode differs."""
    p = argparse.ArgumentParser(prog="python -m rad_wrappers.bench.twin_transfer", description=__doc__.splitlines()[0])
    p.add_argument("--timesteps", type=int, default=10_000, help="training steps per model (the paper's 10k-frame budget)")
    p.add_argument("--episodes", type=int, default=50)
    p.add_argument("--seed", type=int, default=0, help="training seed")
    p.add_argument("--out", default="runs/twin-transfer")
    p.add_argument("--no-reverse", action="store_true", help="skip the model trained on highway-env (slow: highway-env trains at ~50 steps/s)")
    args = p.parse_args(argv)
    out, failed = pathlib.Path(args.out), False
    directions = [("twin -> highway-env", TWIN_ID)] + ([] if args.no_reverse else [("highway-env -> twin", HIGHWAY_ID)])
    for name, train_id in directions:
        t0 = time.time()
        path = trained(train_id, args.timesteps, args.seed, out)
        t1 = time.time()
        r = compare(str(path), args.episodes)
        failed |= bool(r["mismatches"])
        print(f"{name}: trained on {train_id} ({args.timesteps} steps, {t1 - t0:.0f} s); {args.episodes} episodes, "
              f"mean return twin {r['twin_mean']:.4f}, highway-env {r['highway_env_mean']:.4f}; "
              f"{args.episodes - len(r['mismatches'])}/{args.episodes} episodes equal (return and length); "
              f"evaluation {time.time() - t1:.0f} s", flush=True)  # fmt: skip
        if r["mismatches"]:
            i = r["mismatches"][0]
            print(f"  first difference: episode {i}: twin {r['twin'][i]}, highway-env {r['highway_env'][i]}")
    return 1 if failed else 0


if __name__ == "__main__":
    sys.exit(main())
