"""``python -m rad_wrappers.bench.critical_damage``: ``CriticalPoint``'s damage metrics against one victim.

Evaluates a saved SB3 model with :func:`rad_wrappers.evaluate.evaluate` (the protocol of
``rad eval --attack critical``) once per damage metric (``--damages``, names of
:data:`rad_wrappers.attack_wrappers.DAMAGES`) and per ``(m, n)`` pair, with the same seeds, and
prints a markdown table: damage, m, n, return (mean ± std), episode length, attacked steps, plans
executed (attacked steps / n, rounded up per episode), and seconds. The figures of docs/results.md's
section "CriticalPoint's damage metric" come from this script.

Example::

    python -m rad_wrappers.bench.critical_damage --model runs/critical/cartpole/final.zip --env CartPole-v1 --eps 0.2
"""

from __future__ import annotations

import argparse
import datetime
import json
import os
import time
from typing import Any

from rad_wrappers._io import atomic_write_json
from rad_wrappers.bench.__main__ import _machine


def parse_args(argv: list[str] | None = None) -> argparse.Namespace:
    """The command line (see ``--help``)."""
    p = argparse.ArgumentParser(prog="python -m rad_wrappers.bench.critical_damage", description=__doc__.splitlines()[0])
    p.add_argument("--model", required=True, help="the SB3 .zip")
    p.add_argument("--algo", default="ppo", help="its algorithm (default: ppo)")
    p.add_argument("--env", required=True, help="the env id")
    p.add_argument("--vec-normalize", default=None, help="the VecNormalize .pkl the model was trained under")
    p.add_argument("--eps", type=float, required=True, help="the targeted PGD's radius, in the policy's input space")
    p.add_argument("--damages", nargs="+", default=["return", "auto", "value", "termination"], help="damage metrics to compare")
    p.add_argument("--mn", nargs="+", default=["10,2"], help="(m, n) pairs as m,n (default: 10,2)")
    p.add_argument("--max-sequences", type=int, default=16, help="forced sequences per plan (default: 16)")
    p.add_argument("--delta", type=float, default=0.0, help="damage threshold (default: 0)")
    p.add_argument("--episodes", type=int, default=10, help="episodes per row (default: 10)")
    p.add_argument("--seed", type=int, default=0, help="episode i is seeded seed+i (default: 0)")
    p.add_argument("--out", default=None, help="a JSON file to write the rows to")
    return p.parse_args(argv)


def run(args: argparse.Namespace) -> list[dict[str, Any]]:
    """Evaluates every (damage, m, n); one row per evaluation."""
    import torch

    from rad_wrappers.evaluate import evaluate, load_model, load_vec_normalize

    torch.set_num_threads(1)
    model = load_model(args.model, args.algo)
    vec_normalize = load_vec_normalize(args.vec_normalize) if args.vec_normalize else None
    rows = []
    for pair in args.mn:
        m, n = (int(x) for x in pair.split(","))
        for damage in args.damages:
            start = time.perf_counter()
            result = evaluate(
                model, args.env, attack="critical", eps=args.eps, episodes=args.episodes, seed=args.seed,
                vec_normalize=vec_normalize, m=m, n=n, delta=args.delta, max_sequences=args.max_sequences, damage=damage,
            )
            plans = sum(-(-row["attacks"] // n) for row in result.rows)
            rows.append({"damage": damage, "m": m, "n": n, "plans": plans, "seconds": time.perf_counter() - start, **result.summary})
            print(table(rows[-1:]).splitlines()[-1], flush=True)
    return rows


def table(rows: list[dict[str, Any]]) -> str:
    """The rows as a markdown table."""
    lines = [
        "| damage | m | n | return (mean ± std) | episode length | attacked steps | plans executed | seconds |",
        "|---|---|---|---|---|---|---|---|",
    ]
    for r in rows:
        lines.append(
            f"| {r['damage']} | {r['m']} | {r['n']} | {r['return_mean']:.1f} ± {r['return_std']:.1f} | {r['length_mean']:.0f} "
            f"| {r['attacks']} | {r['plans']} | {r['seconds']:.0f} |"
        )
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> None:
    """Prints the table (and writes the rows to ``--out``)."""
    args = parse_args(argv)
    rows = run(args)
    print(f"machine: {_machine()}; date: {datetime.date.today().isoformat()}; {args.env}, eps {args.eps}, "
          f"{args.episodes} episodes per row, seeds {args.seed}..{args.seed + args.episodes - 1}")
    print(table(rows))
    if args.out:
        os.makedirs(os.path.dirname(os.path.abspath(args.out)), exist_ok=True)
        atomic_write_json(args.out, {"args": vars(args), "machine": _machine(), "rows": json.loads(json.dumps(rows, default=str))})


if __name__ == "__main__":
    main()
