"""``rad bench``: the paper's protocol (appendix C) as one command.

    rad bench                                   # the demo suite (the main job, `make demo`)
    rad bench --suite highway --budget small --workers 2 --out runs/bench

Trains every method of the suite, trains a worst-case adversary per victim, evaluates every
(method, attack, parameter, repeat, evaluation env) and writes the tables and plots per suite
into ``OUT/<suite>/``. Finished cells in ``OUT/cells`` are reused (see :mod:`rad_wrappers.suite.cells`).
"""

from __future__ import annotations

import json
import pathlib
import sys
import time
from dataclasses import asdict, dataclass
from typing import Any

from rad_wrappers._io import atomic_write_json, check_output_dir
from rad_wrappers.error import InvalidArgumentError, UnknownChoiceError
from rad_wrappers.suite.budgets import BUDGETS
from rad_wrappers.suite.catalog import ATTACKS, METHODS, SUITE_METHODS, SUITES
from rad_wrappers.suite.execute import execute
from rad_wrappers.suite.plan import build_plan, env_info, methods_for
from rad_wrappers.validation import check_choice, check_int

__all__ = ["BenchArgs", "run_bench", "BUDGET_CHOICES"]

#: ``--budget`` choices (``demo`` is the demo suite's own profile; the demo suite picks it under ``small``).
BUDGET_CHOICES = ("smoke", "small", "paper", "demo")


@dataclass(frozen=True)
class BenchArgs:
    """The arguments of ``rad bench`` (the CLI flags map onto these 1:1).

    Attributes:
        suite: ``classic``, ``highway``, ``mujoco``, ``atari``, ``dmc``, ``all`` or ``demo`` (:data:`~rad_wrappers.suite.catalog.SUITES`).
        envs: env ids instead of the suite's (the suite still names the output folder); ``None``: the suite's.
        methods: a subset of :data:`~rad_wrappers.suite.catalog.METHODS`; ``None``: all (each where its action space allows).
        attacks: a subset of :data:`~rad_wrappers.suite.catalog.ATTACKS`; ``None``: all.
        budget: ``smoke``, ``small``, ``paper`` (or ``demo``); the demo suite at ``small`` uses its ``demo`` profile.
        workers: cells run in this many worker processes (1: serially, here).
        ray: a Ray address to run the cells as Ray tasks (``"local"``: a local ``ray.init()``); wins over ``workers``.
        out: the output folder (``cells/`` and one folder per suite).
        seed: the training seed of every model and adversary.
        progress: the overall progress bar and a line per finished cell.
    """

    suite: str = "demo"
    envs: tuple[str, ...] | None = None
    methods: tuple[str, ...] | None = None
    attacks: tuple[str, ...] | None = None
    budget: str = "small"
    workers: int = 1
    ray: str | None = None
    out: str = "runs/bench"
    seed: int = 0
    progress: bool = True


def _choices(values: Any, allowed: tuple[str, ...], arg: str) -> tuple[str, ...] | None:
    if values is None:
        return None
    if isinstance(values, str):
        values = (values,)
    values = tuple(values)
    bad = [v for v in values if v not in allowed]
    if bad:
        raise UnknownChoiceError(f"unknown --{arg} {', '.join(map(repr, bad))}: choose from {', '.join(allowed)}", arg)
    if not values:
        raise InvalidArgumentError(f"--{arg} is empty: give at least one of {', '.join(allowed)}", arg)
    return values


def _validate(args: BenchArgs) -> BenchArgs:
    check_choice(args.suite, "suite", tuple(SUITES))
    if args.budget not in BUDGET_CHOICES:
        raise UnknownChoiceError(f"unknown budget {args.budget!r}: choose one of smoke, small, paper", "budget")
    check_int(args.workers, "workers", 1, meaning="worker processes")
    check_int(args.seed, "seed", 0, maximum=2**32 - 1, meaning="numpy's seeds are 32-bit")
    if args.ray is not None and (not isinstance(args.ray, str) or not args.ray):
        raise InvalidArgumentError(f"--ray takes a Ray address (host:port, ray://..., auto) or 'local', got {args.ray!r}", "ray")
    if args.ray is not None and args.workers != 1:
        raise InvalidArgumentError(f"--workers {args.workers} would do nothing with --ray (the cells run as Ray tasks): give one of them", "workers")
    check_output_dir(args.out, "out")
    envs = args.envs
    if envs is not None:
        envs = (envs,) if isinstance(envs, str) else tuple(envs)
        if not envs or not all(isinstance(e, str) and e for e in envs):
            raise InvalidArgumentError(f"--envs takes Gymnasium env ids, got {args.envs!r}", "envs")
    methods = _choices(args.methods, METHODS, "methods")
    attacks = _choices(args.attacks, ATTACKS, "attacks")
    if args.ray is not None:
        from rad_wrappers.suite.execute import _import_ray

        _import_ray()
    return BenchArgs(args.suite, envs, methods, attacks, args.budget, int(args.workers), args.ray, args.out, int(args.seed), bool(args.progress))


def _line(result: dict[str, Any]) -> str:
    score = ""
    if result["kind"] == "eval":
        s = result["summary"]
        score = f"  return {s['return_mean']:.2f} ± {s['return_std']:.2f}"
    return f"{result['kind']:9s} {result['name']}  {result['seconds']:.1f} s{score}"


#: The suite's record of every eval cell its calls planned (``OUT/<suite>/index.json``), so that a call
#: with other ``--envs``/``--methods``/``--attacks`` adds to the suite's reports instead of replacing them.
INDEX = "index.json"


def _merge_earlier(folder: pathlib.Path, plan: Any, out: pathlib.Path, results: dict[str, dict[str, Any]],
                   families: dict[str, str], budget: str, seed: int) -> tuple[dict[str, dict[str, Any]], dict[str, dict[str, Any]], dict[str, str]]:  # fmt: skip
    """The labels, results and families of this call's eval cells plus the finished ones that earlier calls of the
    same suite, budget and seed planned, and records this call's in ``folder/index.json``.

    An earlier cell whose labels (env, eval env, method, attack, param, repeat) this call also has, under another
    configuration (a changed recipe gives another cell id), is left out: the current configuration's numbers stand.
    Earlier cells of another budget or seed are kept in the index but never pooled into these reports."""
    from rad_wrappers.suite.cells import read_done

    path = folder / INDEX
    try:
        index = json.loads(path.read_text()) if path.is_file() else {}
    except (OSError, ValueError):
        index = {}
    if not isinstance(index, dict):
        index = {}
    for cid, lab in plan.evals.items():
        index[cid] = {"labels": lab, "family": families[lab["env"]], "budget": budget, "seed": seed}
    atomic_write_json(path, index)
    labels = dict(plan.evals)
    merged = {cid: results[cid] for cid in labels}
    taken = {_label_key(lab) for lab in labels.values()}
    fams = dict(families)
    for cid, entry in index.items():
        if cid in labels or not isinstance(entry, dict) or entry.get("budget") != budget or entry.get("seed") != seed:
            continue
        lab = entry.get("labels")
        if not isinstance(lab, dict) or _label_key(lab) in taken:
            continue
        done = read_done(out / "cells" / cid)  # a cell's folder is OUT/cells/<its id>
        if done is None or "episodes" not in done:
            continue
        labels[cid], merged[cid] = lab, done
        taken.add(_label_key(lab))
        fams.setdefault(lab["env"], entry.get("family", "classic"))
    return labels, merged, fams


def _label_key(lab: dict[str, Any]) -> tuple[Any, ...]:
    return (lab.get("env"), lab.get("eval_env"), lab.get("method"), lab.get("attack"), lab.get("param"), lab.get("repeat"))


def run_bench(args: BenchArgs) -> dict[str, Any]:
    """Runs the bench of ``args``; returns the summary (also written to ``OUT/<suite>/summary.json``).

    The summary holds ``"files"`` (every report, per suite), ``"ran"`` (the ids of the cells this call
    ran), ``"reused"`` (those found finished), ``"verdict"`` (does RAD beat vanilla under attack, per env),
    ``"seconds"`` and the arguments.

    Raises:
        RadError: a bad argument (``err.arg`` names the field) or a cell's own error.
    """
    args = _validate(args)
    start = time.perf_counter()
    budget = BUDGETS["demo" if args.suite == "demo" and args.budget == "small" else args.budget]
    env_ids = args.envs or SUITES[args.suite]
    infos = [env_info(e) for e in env_ids]
    for method in args.methods or ():
        if not any(methods_for(info, (method,)) for info in infos):
            raise InvalidArgumentError(
                f"--methods {method} acts in Discrete action spaces only, and none of the envs ({', '.join(env_ids)}) has them: "
                "it would train and evaluate nothing; drop it or add a discrete-action env",
                "methods",
            )
    plan = build_plan(infos, args.methods or SUITE_METHODS.get(args.suite, METHODS), args.attacks or ATTACKS, budget, args.seed, args.suite)
    out = pathlib.Path(args.out)
    payloads = [{**c.payload(out), "dep_ids": list(c.deps.values())} for c in plan.cells]
    from rad_wrappers.suite.cells import read_done

    results: dict[str, dict[str, Any]] = {}
    todo = []
    for p in payloads:
        done = read_done(p["dir"])
        if done is None:
            todo.append(p)
        else:
            results[p["id"]] = done
    reused = sorted(results)
    ran: list[str] = []
    from tqdm import tqdm  # type: ignore[import-untyped]

    bar = tqdm(total=len(payloads), initial=len(results), desc=f"rad bench {args.suite} ({budget.name})", unit="cell", file=sys.stderr,
               disable=not args.progress, dynamic_ncols=True)  # fmt: skip
    if args.progress and results:
        tqdm.write(f"{len(results)} of {len(payloads)} cells already finished in {out / 'cells'}: reused", file=sys.stdout)

    def on_done(payload: dict[str, Any], result: dict[str, Any]) -> None:
        results[payload["id"]] = result
        if result.get("ran", True):
            ran.append(payload["id"])
        bar.update()
        if args.progress:
            tqdm.write(_line(result), file=sys.stdout)

    try:
        execute(todo, on_done, workers=args.workers, ray=args.ray)
    finally:
        bar.close()
    from rad_wrappers.suite.report import write_reports

    folder = out / args.suite
    labels, merged, families = _merge_earlier(folder, plan, out, results, {i.env: i.family for i in infos}, budget.name, args.seed)
    report = write_reports(folder, labels, merged, families, budget.bootstrap_reps, args.seed)
    summary = {
        "args": asdict(args),
        "budget": asdict(budget),
        "cells": len(payloads),
        "ran": ran,
        "reused": reused,
        "seconds": time.perf_counter() - start,
        "verdict": report["verdict"],
        "files": {**report["files"], "summary": str(folder / "summary.json")},
    }
    atomic_write_json(folder / "summary.json", summary)
    if args.progress:
        print(report["table"])
        for line in report["verdict"]:
            print(line)
        f = report["files"]
        print(f"\nwrote {f['table']}, {f['returns_csv']} (+ .json), {f['iqm_md']} (+ .csv), {f['success']}")
        print(f"plots: {folder / 'plots'} ({len(f['plots'])} PNGs); cells: {out / 'cells'}; {len(ran)} cells run, {len(reused)} reused, "
              f"{summary['seconds']:.0f} s")  # fmt: skip
    return summary
