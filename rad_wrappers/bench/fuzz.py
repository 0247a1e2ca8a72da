"""``python -m rad_wrappers.bench.fuzz --minutes 10``: the Python API's property tests, for a while.

Runs ``tests/test_fuzz_api.py`` (Hypothesis) in rounds of fresh random examples until the time is
up, each round in a subprocess so that an abort (a signal, a failed allocation) is seen and
counted instead of ending the run, and prints the counts: examples tried, typed errors, checked
results, violations (a value outside the ball or the bounds, a wrong shape or dtype, a verdict
on valid/invalid input the API got wrong), untyped errors (a Rust ``PanicException`` among them),
failed rounds and aborts. Exit status 0 when every count of trouble is 0, else 1.

Needs the source checkout (the tests live in ``tests/``, not in the installed package) and
``hypothesis`` (the ``dev`` extra).
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
import time
from collections import defaultdict
from pathlib import Path

DEFAULT_TESTS = Path(__file__).resolve().parents[2] / "tests" / "test_fuzz_api.py"
TROUBLE = ("violations", "untyped_errors")


def run_round(tests: Path, examples: int, timeout: float, seed: int) -> tuple[int, dict[str, dict[str, int]], str]:
    """One pytest run of ``tests`` with ``examples`` random examples per property: ``(returncode, counts, tail of output)``."""
    with tempfile.TemporaryDirectory() as tmp:
        report = os.path.join(tmp, "counts.json")
        env = dict(os.environ, RAD_FUZZ_EXAMPLES=str(examples), RAD_FUZZ_DERANDOMIZE="0", RAD_FUZZ_REPORT=report)
        cmd = [sys.executable, "-m", "pytest", "-q", "-x", "-p", "no:cacheprovider", f"--hypothesis-seed={seed}", str(tests)]
        try:
            proc = subprocess.run(cmd, env=env, capture_output=True, text=True, timeout=timeout)
            code, output = proc.returncode, proc.stdout + proc.stderr
        except subprocess.TimeoutExpired as err:
            code = -9999
            partial = err.stdout.decode(errors="replace") if isinstance(err.stdout, bytes) else (err.stdout or "")
            output = f"round timed out after {timeout:.0f} s\n{partial}"
        counts: dict[str, dict[str, int]] = {}
        if os.path.exists(report):
            with open(report, encoding="utf-8") as f:
                counts = json.load(f)
    return code, counts, "\n".join(str(output).splitlines()[-40:])


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m rad_wrappers.bench.fuzz", description=__doc__.split("\n\n")[0])
    parser.add_argument("--minutes", type=float, default=10.0, help="how long to fuzz (default 10)")
    parser.add_argument("--examples", type=int, default=400, help="examples per property per round (default 400)")
    parser.add_argument("--tests", type=Path, default=DEFAULT_TESTS, help=f"the property-test file (default {DEFAULT_TESTS})")
    parser.add_argument("--seed", type=int, default=None, help="seed of the first round (default: the clock); round i uses seed + i")
    args = parser.parse_args(argv)
    if not args.tests.is_file():
        parser.error(f"--tests {args.tests} does not exist: run from a source checkout or pass the path of test_fuzz_api.py")
    if args.minutes <= 0 or args.examples < 1:
        parser.error("--minutes must be > 0 and --examples >= 1")
    seed = int(time.time()) if args.seed is None else args.seed
    end = time.monotonic() + 60.0 * args.minutes
    totals: dict[str, dict[str, int]] = defaultdict(lambda: defaultdict(int))
    rounds = failed = aborts = 0
    failures: list[str] = []
    start = time.monotonic()
    while time.monotonic() < end:
        left = end - time.monotonic()
        # A round must be allowed to finish: give it the time left plus a margin, at least two minutes.
        code, counts, tail = run_round(args.tests, args.examples, max(left, 60.0) + 60.0, seed + rounds)
        rounds += 1
        for name, c in counts.items():
            for key, value in c.items():
                if "[" not in key:
                    totals[name][key] += int(value)
        if code < 0:  # killed by a signal (an abort), or timed out (-9999)
            aborts += 1
            failures.append(f"round {rounds} (seed {seed + rounds - 1}): the process died (status {code})\n{tail}")
        elif code != 0:
            failed += 1
            failures.append(f"round {rounds} (seed {seed + rounds - 1}): pytest exit status {code}\n{tail}")
        print(f"round {rounds}: exit {code}, {sum(c.get('examples', 0) for c in counts.values())} examples", flush=True)
    elapsed = time.monotonic() - start
    print(f"\nfuzzed {elapsed / 60:.1f} min, {rounds} rounds of {args.examples} examples per property (seeds {seed}..{seed + rounds - 1})\n")
    keys = ("examples", "results", "typed_errors", "violations", "untyped_errors")
    print("| property | " + " | ".join(keys) + " |")
    print("|---" * (len(keys) + 1) + "|")
    for name in sorted(totals):
        print(f"| {name} | " + " | ".join(str(totals[name].get(k, 0)) for k in keys) + " |")
    grand = {k: sum(c.get(k, 0) for c in totals.values()) for k in keys}
    print("| **all** | " + " | ".join(str(grand[k]) for k in keys) + " |")
    outside = grand["violations"]
    print(f"\nexamples tried: {grand['examples']}; failures: {failed} failed rounds, {aborts} aborts, "
          f"{grand['untyped_errors']} untyped errors; values outside the ball or the bounds (or other violations): {outside}")
    if outside == 0 and grand["examples"]:
        print("no value left the ball")
    for f in failures:
        print("\n" + f)
    return 0 if not failures and all(grand[k] == 0 for k in TROUBLE) else 1


if __name__ == "__main__":
    sys.exit(main())
