"""The twin's full fidelity counts against highway-env, every id and tier (docs/benchmarks.md).

    python -m rad_wrappers.bench.twin_fidelity                 # 200 episodes per run, reset seeds 0..9999
    python -m rad_wrappers.bench.twin_fidelity --episodes 20 --reset-seeds 100 --envs merge-v0

Per id, :mod:`rad_wrappers.highway.compare` runs (each in its own process, so intersection-v0's
class-wide IDM constants touch no other id): the exact tier with random actions, with a crash-heavy
mix, and from states copied mid-episode out of highway-env; the default tier (numpy as it comes);
and the reset tier over seeds ``0 .. reset_seeds - 1``. Prints a markdown table and exits 1 when an
exact or reset run has a mismatch (the default tier's ``|Δobs| ≤ 1e-6`` is reported, not enforced:
near-zero speeds amplify numpy's AVX-512 rounding, see docs/highway-twin.md).
"""

from __future__ import annotations

import argparse
import re
import subprocess
import sys
import time

from rad_wrappers.highway import HIGHWAY_IDS

#: (name, compare arguments); the seeds of the runs do not overlap.
RUNS = (
    ("exact, random actions", ["--tier", "exact", "--policy", "random", "--seed", "0"]),
    ("exact, crash-heavy", ["--tier", "exact", "--policy", "crash", "--seed", "100000"]),
    ("exact, from mid-episode copies", ["--tier", "exact", "--policy", "mixed", "--from-state", "--seed", "200000"]),
    ("default tier", ["--tier", "default", "--policy", "mixed", "--seed", "300000"]),
)
_SUMMARY = re.compile(
    r"episodes=(?P<episodes>\d+) steps=(?P<steps>\d+) mismatched_episodes=(?P<mismatched>\d+) "
    r"same_termination_and_length=(?P<same>\d+)/\d+ max\|dobs\|=(?P<dobs>\S+) time=(?P<time>[\d.]+)s -> (?P<verdict>\w+)"
)


def run_compare(env_id: str, episodes: int, args: list[str]) -> dict[str, str]:
    """One compare CLI run; its parsed summary line (``verdict`` is ``OK`` or ``FAIL``)."""
    cmd = [sys.executable, "-m", "rad_wrappers.highway.compare", "--env", env_id, "--episodes", str(episodes), *args]
    done = subprocess.run(cmd, capture_output=True, text=True, check=False)
    for line in done.stdout.splitlines():
        m = _SUMMARY.search(line)
        if m:
            out = m.groupdict()
            first = [ln for ln in done.stdout.splitlines() if ln.startswith("first divergence")]
            out["first"] = first[0] if first else ""
            return out
    raise RuntimeError(f"compare {env_id} {' '.join(args)} printed no summary:\n{done.stdout[-2000:]}\n{done.stderr[-2000:]}")


def main(argv: list[str] | None = None) -> int:
    """Runs every id's comparisons and prints the table; 1 when an exact or reset run mismatched."""
    p = argparse.ArgumentParser(prog="python -m rad_wrappers.bench.twin_fidelity", description=__doc__.splitlines()[0])
    p.add_argument("--episodes", type=int, default=200, help="episodes per exact / default run")
    p.add_argument("--reset-seeds", type=int, default=10_000, help="reset tier: seeds 0 .. N-1")
    p.add_argument("--envs", nargs="+", default=list(HIGHWAY_IDS), choices=list(HIGHWAY_IDS))
    args = p.parse_args(argv)
    t0, failed = time.time(), False
    print("| env | run | episodes | steps | mismatched episodes | same ending and length | max \\|Δobs\\| | seconds |")
    print("|---|---|---:|---:|---:|---:|---:|---:|")
    for env_id in args.envs:
        runs = [*((name, args.episodes, a) for name, a in RUNS), ("reset tier", args.reset_seeds, ["--tier", "reset", "--seed", "0"])]
        for name, n, cmd_args in runs:
            r = run_compare(env_id, n, cmd_args)
            strict = not name.startswith("default")
            failed |= strict and r["verdict"] != "OK"
            steps = "—" if name == "reset tier" else r["steps"]
            print(f"| {env_id} | {name} | {r['episodes']} | {steps} | {r['mismatched']} | {r['same']} | {r['dobs']} | {float(r['time']):.0f} |", flush=True)
            if r["verdict"] != "OK" and r["first"]:
                print(f"<!-- {env_id} {name}: {r['first']} -->", flush=True)
    print(f"\n{time.time() - t0:.0f} s in all")
    return 1 if failed else 0


if __name__ == "__main__":
    sys.exit(main())
