"""The bench's outputs per suite: table.md, returns.csv/json, iqm.csv/md, success.md and the plots.

Every file is written atomically (:mod:`rad_wrappers._io`). Groups are keyed by
``(env, eval_env, method, attack, param)``; a group pools the episodes of all its repeats.
"""

from __future__ import annotations

import csv
import io
import math
import pathlib
import warnings
from collections import defaultdict
from typing import Any

import numpy as np

from rad_wrappers._io import atomic_write, atomic_write_json, atomic_write_text
from rad_wrappers.suite.catalog import ATTACK_TITLES, ATTACKS, MAD_WC_FAMILIES, METHODS, MUJOCO_MAD_EPS, VANILLA

__all__ = ["RETURN_COLUMNS", "returns_rows", "headline", "write_reports", "verdict", "table_markdown"]

#: The columns of returns.csv (and the keys of each returns.json record).
RETURN_COLUMNS = ("env", "eval_env", "method", "attack", "param", "repeat", "seed", "episode", "return", "length", "attacks", "action_changed")

Group = tuple[str, str, str, str, Any]


def returns_rows(labels: dict[str, dict[str, Any]], results: dict[str, dict[str, Any]]) -> list[dict[str, Any]]:
    """One record per evaluated episode, in plan order."""
    rows = []
    for cid, lab in labels.items():
        for ep in results[cid]["episodes"]:
            rows.append({**lab, "seed": ep["seed"], "episode": ep["episode"], "return": float(ep["return"]), "length": ep["length"],
                         "attacks": ep["attacks"], "action_changed": ep["action_changed"]})  # fmt: skip
    return rows


def _groups(rows: list[dict[str, Any]]) -> dict[Group, list[dict[str, Any]]]:
    out: dict[Group, list[dict[str, Any]]] = defaultdict(list)
    for r in rows:
        out[r["env"], r["eval_env"], r["method"], r["attack"], r["param"]].append(r)
    return out


def headline(attack: str, params: list[Any]) -> Any:
    """The parameter of ``attack`` shown in table.md: the timed attack at its default 0.25 (else the
    middle of the grid), the critical point attack at the paper's eps (the smallest radius); the others have one."""
    if not params:
        return None
    if attack == "timed":
        return 0.25 if 0.25 in params else sorted(params)[len(params) // 2]
    return sorted(params, key=lambda p: -math.inf if p is None else p)[0]


def _fmt(values: np.ndarray) -> str:
    return f"{values.mean():.2f} ± {values.std():.2f}"


def _title(attack: str, param: Any, family_mujoco: bool) -> str:
    if attack == "wc" and family_mujoco:
        return f"WC (MAD ε={MUJOCO_MAD_EPS:g})"
    if attack == "timed":
        return f"timed ({100 * param:g} % of steps)"
    if attack in ("pgd", "critical") and param is not None:
        return f"{ATTACK_TITLES[attack]} (ε={param:.4g})"
    return ATTACK_TITLES[attack]


def _sections(rows: list[dict[str, Any]]) -> list[tuple[str, str]]:
    seen: list[tuple[str, str]] = []
    for r in rows:
        if (r["env"], r["eval_env"]) not in seen:
            seen.append((r["env"], r["eval_env"]))
    return seen


def _columns(groups: dict[Group, list[dict[str, Any]]], env: str, eval_env: str) -> list[tuple[str, Any]]:
    cols = []
    for attack in ATTACKS:
        params = sorted({g[4] for g in groups if g[:2] == (env, eval_env) and g[3] == attack}, key=lambda p: -1 if p is None else p)
        if params:
            cols.append((attack, headline(attack, params)))
    return cols


def table_markdown(rows: list[dict[str, Any]], families: dict[str, str]) -> str:
    """The paper's layout: per env, rows = methods, columns = attacks (unperturbed first), mean ± std of the
    episode returns; the best score of each attacked column in bold. A second table per env lists every grid point."""
    groups = _groups(rows)
    lines = ["# Bench results", "", "Mean ± std of the episode returns (all seeds and repeats pooled). Bold: the best score",
             "of each attacked column. `returns.csv` has every episode; `iqm.md` the IQMs with bootstrap CIs.", ""]  # fmt: skip
    for env, eval_env in _sections(rows):
        mujoco = families.get(env) in MAD_WC_FAMILIES
        cols = _columns(groups, env, eval_env)
        methods = [m for m in METHODS if any(g[:3] == (env, eval_env, m) for g in groups)]
        on = "" if eval_env == env else f", evaluated on {eval_env}"
        lines += [f"## {env}{on}", "", "| method | " + " | ".join(_title(a, p, mujoco) for a, p in cols) + " |",
                  "|---|" + "---|" * len(cols)]  # fmt: skip
        best = {}
        for a, p in cols:
            means = [np.mean([r["return"] for r in groups[env, eval_env, m, a, p]]) for m in methods if (env, eval_env, m, a, p) in groups]
            best[a, p] = max(means) if means else None
        for m in methods:
            cells = []
            for a, p in cols:
                g = groups.get((env, eval_env, m, a, p))
                if not g:
                    cells.append("—")
                    continue
                values = np.array([r["return"] for r in g])
                text = _fmt(values)
                cells.append(f"**{text}**" if a != "none" and values.mean() == best[a, p] else text)
            lines.append(f"| {m} | " + " | ".join(cells) + " |")
        sweeps = [(a, p) for a in ("timed", "critical") for p in sorted({g[4] for g in groups if g[:2] == (env, eval_env) and g[3] == a})]
        if len(sweeps) > sum(1 for a, _ in cols if a in ("timed", "critical")):
            lines += ["", f"Every point of the timed and critical grids ({env}{on}):", "",
                      "| method | " + " | ".join(_title(a, p, mujoco) for a, p in sweeps) + " |", "|---|" + "---|" * len(sweeps)]  # fmt: skip
            for m in methods:
                cells = [_fmt(np.array([r["return"] for r in groups[env, eval_env, m, a, p]])) if (env, eval_env, m, a, p) in groups else "—"
                         for a, p in sweeps]  # fmt: skip
                lines.append(f"| {m} | " + " | ".join(cells) + " |")
        lines.append("")
    return "\n".join(lines)


def _iqm(rows: list[dict[str, Any]], reps: int, seed: int) -> list[dict[str, Any]]:
    from rliable import library as rly
    from rliable import metrics

    def aggregate(x: np.ndarray) -> np.ndarray:
        return np.array([metrics.aggregate_iqm(x)])

    groups = _groups(rows)
    out = []
    for env, eval_env in _sections(rows):
        settings = sorted({(g[3], g[4]) for g in groups if g[:2] == (env, eval_env)},
                          key=lambda s: (ATTACKS.index(s[0]), -1 if s[1] is None else s[1]))  # fmt: skip
        for attack, param in settings:
            scores = {g[2]: np.array([[r["return"]] for r in v], dtype=np.float64) for g, v in groups.items() if g[:2] == (env, eval_env) and g[3:] == (attack, param)}
            with warnings.catch_warnings():  # arch deprecates RandomState; rliable 1.2 passes it on
                warnings.simplefilter("ignore", FutureWarning)
                point, ci = rly.get_interval_estimates(scores, aggregate, reps=reps, random_state=np.random.RandomState(seed))
            for m in (m for m in METHODS if m in scores):
                out.append({"env": env, "eval_env": eval_env, "method": m, "attack": attack, "param": param, "episodes": len(scores[m]),
                            "iqm": float(point[m][0]), "ci_low": float(ci[m][0, 0]), "ci_high": float(ci[m][1, 0])})  # fmt: skip
    return out


def _csv(rows: list[dict[str, Any]], columns: tuple[str, ...] | list[str]) -> str:
    buf = io.StringIO()
    w = csv.DictWriter(buf, fieldnames=list(columns), lineterminator="\n")
    w.writeheader()
    for r in rows:
        w.writerow({k: "" if r.get(k) is None else r[k] for k in columns})
    return buf.getvalue()


def _param(p: Any) -> str:
    return "—" if p is None else f"{p:.4g}"


def _success(results: dict[str, dict[str, Any]], labels: dict[str, dict[str, Any]]) -> tuple[str, list[dict[str, Any]]]:
    agg: dict[Group, dict[str, Any]] = {}
    for cid, lab in labels.items():
        if lab["attack"] == "none":
            continue
        s = results[cid]["summary"]
        key = (lab["env"], lab["eval_env"], lab["method"], lab["attack"], lab["param"])
        a = agg.setdefault(key, {"attacks": 0, "changed": 0, "returns": []})
        a["attacks"] += int(s["attacks"])
        a["changed"] += int(s["action_changed"])
        a["returns"] += [float(e["return"]) for e in results[cid]["episodes"]]
    lines = ["# Attack success (as the paper's table 1)", "",
             "Attempted attacks: attacked steps over all episodes; success: the share of them on which the victim's action",
             "changed (any change for continuous actions); score: mean ± std of the episode returns.", "",
             "| env | eval env | method | attack | param | attempted attacks | success | score |", "|---|---|---|---|---|---|---|---|"]  # fmt: skip
    records = []
    for (env, eval_env, m, attack, p), a in agg.items():
        rate = a["changed"] / a["attacks"] if a["attacks"] else None
        rate_text = "—" if rate is None else f"{100 * rate:.1f} %"
        lines.append(f"| {env} | {eval_env} | {m} | {attack} | {_param(p)} | {a['attacks']} | {rate_text} | {_fmt(np.array(a['returns']))} |")
        records.append({"env": env, "eval_env": eval_env, "method": m, "attack": attack, "param": p, "attacks": a["attacks"],
                        "success_rate": rate, "return_mean": float(np.mean(a["returns"]))})  # fmt: skip
    return "\n".join(lines) + "\n", records


def _plot(rows: list[dict[str, Any]], env: str, eval_env: str, attack: str, path: pathlib.Path) -> bool:
    groups = _groups(rows)
    points = defaultdict(list)
    for (e, ee, m, a, p), g in groups.items():
        if (e, ee) == (env, eval_env) and a == attack:
            points[m].append((p, float(np.mean([r["return"] for r in g])), float(np.std([r["return"] for r in g]))))
    if not points:
        return False
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(5.5, 3.8))
    for m in (m for m in METHODS if m in points):
        pts = sorted(points[m])
        clean = groups.get((env, eval_env, m, "none", None))
        if clean:
            pts = [(0.0, float(np.mean([r["return"] for r in clean])), float(np.std([r["return"] for r in clean])))] + pts
        x, y, s = (np.array(v) for v in zip(*pts))
        ax.plot(x, y, marker="o", label=m)
        ax.fill_between(x, y - s, y + s, alpha=0.07)
    ax.set_xlabel("share of steps attacked" if attack == "timed" else "perturbation magnitude ε")
    ax.set_ylabel("episode return")
    on = "" if eval_env == env else f" (on {eval_env})"
    ax.set_title(f"{env}{on}: {'strategically timed' if attack == 'timed' else 'critical point'} attack", fontsize=9)
    ax.legend(fontsize=8)
    fig.tight_layout()
    atomic_write(path, lambda tmp: fig.savefig(tmp, format="png", dpi=110), ".png")
    plt.close(fig)
    return True


def verdict(rows: list[dict[str, Any]]) -> list[str]:
    """Per env and eval env: does the best RAD method beat the best vanilla one under attack?

    Compares the mean return over every attacked episode (all attacks and parameters pooled). It
    "beats" only by more than two standard errors of the difference; otherwise the line says plainly
    that it does not (within the noise, or worse).
    """
    lines = []
    for env, eval_env in _sections(rows):
        attacked = [r for r in rows if (r["env"], r["eval_env"]) == (env, eval_env) and r["attack"] != "none"]
        values = {m: np.array([r["return"] for r in attacked if r["method"] == m]) for m in METHODS if any(r["method"] == m for r in attacked)}
        rad = [m for m in values if m.startswith("rad-")]
        vanilla = [m for m in values if m in VANILLA]
        if not rad or not vanilla:
            continue
        on = "" if eval_env == env else f" (on {eval_env})"
        best_rad = max(rad, key=lambda m: float(values[m].mean()))
        best_van = max(vanilla, key=lambda m: float(values[m].mean()))
        a, b = values[best_rad], values[best_van]
        diff = float(a.mean() - b.mean())
        se = float(np.sqrt(a.var() / len(a) + b.var() / len(b)))
        detail = ", ".join(f"{m} {v.mean():.2f}" for m, v in values.items())
        few = f" (only {min(len(a), len(b))} attacked episodes each: a noisy comparison)" if min(len(a), len(b)) < 30 else ""
        head = f"{env}{on}: best RAD {best_rad} {a.mean():.2f} vs best vanilla {best_van} {b.mean():.2f} under attack{few}"
        if diff > 2 * se:
            lines.append(f"{head}: RAD beats vanilla (by {diff:.2f}, {diff / se:.1f} standard errors) [mean attacked return: {detail}]"
                         if se > 0 else f"{head}: RAD beats vanilla (by {diff:.2f}) [mean attacked return: {detail}]")  # fmt: skip
        elif diff >= -2 * se:
            lines.append(f"{head}: the RAD methods do NOT beat the vanilla ones at this budget (a difference of {diff:.2f}, within "
                         f"two standard errors, {2 * se:.2f}) [mean attacked return: {detail}]")  # fmt: skip
        else:
            lines.append(f"{head}: the RAD methods do NOT beat the vanilla ones at this budget; vanilla is better by {-diff:.2f} "
                         f"[mean attacked return: {detail}]")  # fmt: skip
    return lines


def write_reports(folder: pathlib.Path, labels: dict[str, dict[str, Any]], results: dict[str, dict[str, Any]], families: dict[str, str],
                  reps: int, seed: int) -> dict[str, Any]:  # fmt: skip
    """Writes every report of one suite into ``folder``; returns ``{"files": {...}, "table": str, "verdict": [...]}``."""
    rows = returns_rows(labels, results)
    files: dict[str, Any] = {}
    atomic_write_text(folder / "returns.csv", _csv(rows, RETURN_COLUMNS))
    atomic_write_json(folder / "returns.json", rows)
    files["returns_csv"], files["returns_json"] = str(folder / "returns.csv"), str(folder / "returns.json")
    table = table_markdown(rows, families)
    atomic_write_text(folder / "table.md", table)
    files["table"] = str(folder / "table.md")
    iqm = _iqm(rows, reps, seed)
    atomic_write_text(folder / "iqm.csv", _csv(iqm, ["env", "eval_env", "method", "attack", "param", "episodes", "iqm", "ci_low", "ci_high"]))
    md = ["# Interquartile means", "", f"IQM of the episode returns with stratified bootstrap 95 % CIs (rliable, {reps} reps).", "",
          "| env | eval env | method | attack | param | episodes | IQM | 95 % CI |", "|---|---|---|---|---|---|---|---|"]  # fmt: skip
    md += [f"| {r['env']} | {r['eval_env']} | {r['method']} | {r['attack']} | {_param(r['param'])} | {r['episodes']} | {r['iqm']:.2f} | "
           f"[{r['ci_low']:.2f}, {r['ci_high']:.2f}] |" for r in iqm]  # fmt: skip
    atomic_write_text(folder / "iqm.md", "\n".join(md) + "\n")
    files["iqm_csv"], files["iqm_md"] = str(folder / "iqm.csv"), str(folder / "iqm.md")
    success, _ = _success(results, labels)
    atomic_write_text(folder / "success.md", success)
    files["success"] = str(folder / "success.md")
    plots = []
    for env, eval_env in _sections(rows):
        stem = (env if eval_env == env else f"{env}_on_{eval_env}").replace("/", "_")
        for attack in ("timed", "critical"):
            path = folder / "plots" / f"{stem}_{attack}.png"
            if _plot(rows, env, eval_env, attack, path):
                plots.append(str(path))
    files["plots"] = plots
    return {"files": files, "table": table, "verdict": verdict(rows)}
