"""``rad bench`` (rad_wrappers.suite): a smoke bench end to end, caching and resume, workers and Ray, errors."""

from __future__ import annotations

import json
import pathlib
import re
import shutil
import sys

import numpy as np
import pytest
import torch

from rad_wrappers.error import InvalidArgumentError, RadError, UnknownChoiceError
from rad_wrappers.suite import METHODS, BenchArgs, run_bench
from rad_wrappers.suite.budgets import BUDGETS
from rad_wrappers.suite.cells import Cell
from rad_wrappers.suite.plan import EnvInfo, build_plan, env_info

torch.set_num_threads(1)

#: The reduced set of the worker and Ray runs: the conservatism trick pulls in its DQN and RAD-DRN.
SUBSET = {"methods": ("ppo", "rad-drn-util"), "attacks": ("none", "wc", "pgd")}


@pytest.fixture(scope="module")
def smoke(tmp_path_factory: pytest.TempPathFactory) -> dict:
    """One serial smoke bench on CartPole-v1 with every method and attack (~20 s)."""
    out = tmp_path_factory.mktemp("bench") / "serial"
    summary = run_bench(BenchArgs(suite="classic", budget="smoke", out=str(out), progress=False))
    return {"out": out, "summary": summary, "returns": json.loads((out / "classic" / "returns.json").read_text())}


def _key(r: dict) -> tuple:
    return (r["env"], r["eval_env"], r["method"], r["attack"], r["param"], r["repeat"], r["seed"], r["episode"])


def _by_key(rows: list[dict]) -> dict[tuple, dict]:
    return {_key(r): r for r in rows}


def _parse_table(text: str, section: str) -> tuple[list[str], dict[str, list[str]]]:
    """The header and the rows (method → cells) of the first table after ``## section``."""
    lines = text.splitlines()
    start = lines.index(f"## {section}")
    table = []
    for line in lines[start + 1 :]:
        if line.startswith("|"):
            table.append(line)
        elif table:
            break
    cells = [[c.strip() for c in line.strip("|").split("|")] for line in table]
    assert set("".join(cells[1])) <= set("-"), "the second line is the rule"
    return cells[0], {row[0]: row[1:] for row in cells[2:]}


def test_smoke_bench_writes_every_artifact_and_the_table_parses(smoke: dict) -> None:
    out, summary = smoke["out"], smoke["summary"]
    folder = out / "classic"
    for name in ("table.md", "returns.csv", "returns.json", "iqm.csv", "iqm.md", "success.md", "summary.json",
                 "plots/CartPole-v1_timed.png", "plots/CartPole-v1_critical.png"):  # fmt: skip
        assert (folder / name).is_file() and (folder / name).stat().st_size > 0, name
    assert (folder / "plots/CartPole-v1_timed.png").read_bytes()[:4] == b"\x89PNG"
    assert set(summary["files"]) >= {"table", "returns_csv", "returns_json", "iqm_csv", "iqm_md", "success", "plots", "summary"}
    assert len(summary["ran"]) == summary["cells"] and summary["reused"] == []
    # 6 methods; 2 seeds x 1 repeat per eval; attacks none, wc, pgd, timed x 2, critical x 2.
    rows = smoke["returns"]
    assert {r["method"] for r in rows} == set(METHODS)
    assert len(rows) == len(METHODS) * 7 * 2
    assert {r["seed"] for r in rows} == {1000, 1001}
    header, table = _parse_table((folder / "table.md").read_text(), "CartPole-v1")
    assert header[0] == "method" and header[1] == "unperturbed" and header[2] == "WC"
    assert header[3].startswith("PGD") and header[4].startswith("timed (25 %") and header[5].startswith("critical")
    assert list(table) == list(METHODS)
    pgd_eps = next(r["param"] for r in rows if r["attack"] == "pgd")
    crit_eps = min(r["param"] for r in rows if r["attack"] == "critical")
    columns = [("none", None), ("wc", None), ("pgd", pgd_eps), ("timed", 0.25), ("critical", crit_eps)]
    for method, cells in table.items():
        for (attack, param), text in zip(columns, cells):
            values = np.array([r["return"] for r in rows if r["method"] == method and r["attack"] == attack and r["param"] == param])
            mean, std = (float(x) for x in re.fullmatch(r"\**([-\d.]+) ± ([-\d.]+)\**", text).groups())
            assert mean == pytest.approx(values.mean(), abs=0.006) and std == pytest.approx(values.std(), abs=0.006)
    # The bold cell of each attacked column is its best mean.
    for j, (attack, _) in enumerate(columns):
        means = {m: float(re.sub(r"\*", "", cells[j]).split(" ± ")[0]) for m, cells in table.items()}
        bold = [m for m, cells in table.items() if cells[j].startswith("**")]
        assert (bold == []) if attack == "none" else (means[bold[0]] == max(means.values()))
    # returns.csv holds the same episodes as returns.json.
    csv_lines = (folder / "returns.csv").read_text().splitlines()
    assert csv_lines[0].split(",")[:8] == ["env", "eval_env", "method", "attack", "param", "repeat", "seed", "episode"]
    assert len(csv_lines) == len(rows) + 1
    iqm = (folder / "iqm.csv").read_text().splitlines()
    assert len(iqm) == 1 + len(METHODS) * 7
    success = (folder / "success.md").read_text()
    assert "| CartPole-v1 | CartPole-v1 | dqn | pgd |" in success
    assert any(line.startswith("CartPole-v1") for line in summary["verdict"])


def _mtimes(out: pathlib.Path) -> dict[str, int]:
    return {str(p.relative_to(out)): p.stat().st_mtime_ns for p in (out / "cells" / "train").rglob("*") if p.is_file()}


def test_killed_and_resumed_bench_trains_nothing_twice(smoke: dict, tmp_path: pathlib.Path) -> None:
    out = tmp_path / "resumed"
    shutil.copytree(smoke["out"], out)
    before = _mtimes(out)
    # Killed after the train stage: no adversary or eval cell is left, and one eval was half-written (no done.json).
    shutil.rmtree(out / "cells" / "adversary")
    evals = sorted((out / "cells" / "eval").iterdir())
    for cell in evals[1:]:
        shutil.rmtree(cell)
    (evals[0] / "done.json").unlink()
    summary = run_bench(BenchArgs(suite="classic", budget="smoke", out=str(out), progress=False))
    assert summary["ran"] and not any(c.startswith("train/") for c in summary["ran"])
    assert all(c.startswith("train/") for c in summary["reused"])
    assert _mtimes(out) == before, "no file of a train cell was touched"
    rows = json.loads((out / "classic" / "returns.json").read_text())
    assert rows == smoke["returns"], "retrained adversaries and rerun evaluations give the same numbers"
    # A train cell killed after its last checkpoint: it resumes from it instead of training again.
    cell = next(p for p in (out / "cells" / "train").iterdir() if p.name.startswith("CartPole-v1-dqn-"))
    checkpoints = {p.name: p.stat().st_mtime_ns for p in (cell / "checkpoints").iterdir()}
    (cell / "done.json").unlink()
    (cell / "final.zip").unlink()
    again = run_bench(BenchArgs(suite="classic", budget="smoke", out=str(out), progress=False))
    assert again["ran"] == ["train/" + cell.name]
    assert {p.name: p.stat().st_mtime_ns for p in (cell / "checkpoints").iterdir()} == checkpoints
    done = json.loads((cell / "done.json").read_text())
    assert done["summary"]["timesteps"] == done["spec"]["timesteps"]


def test_a_call_with_other_envs_adds_to_the_suites_reports(smoke: dict, tmp_path: pathlib.Path) -> None:
    out = tmp_path / "merged"
    shutil.copytree(smoke["out"], out)
    # A second call on another env: its cells join the suite's reports, the first call's stay.
    more = run_bench(BenchArgs(suite="classic", envs=("rad/RiskyPath-v0",), methods=("dqn",), attacks=("none",), budget="smoke",
                               out=str(out), progress=False))  # fmt: skip
    assert more["ran"] and all("RiskyPath" in c for c in more["ran"])
    rows = json.loads((out / "classic" / "returns.json").read_text())
    risky = [r for r in rows if r["env"] == "rad/RiskyPath-v0"]
    assert risky and {r["method"] for r in risky} == {"dqn"} and {r["attack"] for r in risky} == {"none"}
    assert _by_key([r for r in rows if r["env"] == "CartPole-v1"]) == _by_key(smoke["returns"]), "the first call's episodes are all kept"
    table = (out / "classic" / "table.md").read_text()
    assert "RiskyPath" in table and "CartPole-v1" in table
    # A call with another seed plans other cells: those are not pooled with seed 0's.
    index = json.loads((out / "classic" / "index.json").read_text())
    planned = {(r["env"], r["eval_env"], r["method"], r["attack"], r["param"], r["repeat"]) for r in rows}
    assert {e["seed"] for e in index.values()} == {0} and len(index) == len(planned), "one entry per eval cell of both calls"
    cid = next(c for c, e in index.items() if e["labels"]["env"] == "rad/RiskyPath-v0")
    index[cid]["seed"] = 1  # as if an earlier call with --seed 1 had planned it
    (out / "classic" / "index.json").write_text(json.dumps(index))
    again = run_bench(BenchArgs(suite="classic", envs=("CartPole-v1",), methods=("ppo",), attacks=("none",), budget="smoke",
                                out=str(out), progress=False))  # fmt: skip
    assert not again["ran"], "every cell of this call was finished by the first"
    rows = json.loads((out / "classic" / "returns.json").read_text())
    assert not [r for r in rows if r["env"] == "rad/RiskyPath-v0"], "a cell of another seed is not pooled"
    assert _by_key([r for r in rows if r["env"] == "CartPole-v1"]) == _by_key(smoke["returns"])


def _subset_of(rows: list[dict]) -> list[dict]:
    return [r for r in rows if r["method"] in SUBSET["methods"] and r["attack"] in SUBSET["attacks"]]


def test_two_workers_give_the_serial_numbers(smoke: dict, tmp_path: pathlib.Path) -> None:
    summary = run_bench(BenchArgs(suite="classic", budget="smoke", out=str(tmp_path), workers=2, progress=False, **SUBSET))
    # dqn + rad-drn (the trick's inputs) + ppo + rad-drn-util trained, 2 adversaries, 2 methods x 3 attacks evaluated.
    assert sum(c.startswith("train/") for c in summary["ran"]) == 4
    rows = json.loads((tmp_path / "classic" / "returns.json").read_text())
    assert len(rows) == 2 * 3 * 2
    assert _by_key(rows) == _by_key(_subset_of(smoke["returns"]))


def test_ray_gives_the_serial_numbers(smoke: dict, tmp_path: pathlib.Path) -> None:
    ray = pytest.importorskip("ray")
    ray.init(num_cpus=2, include_dashboard=False, log_to_driver=False)
    try:
        run_bench(BenchArgs(suite="classic", budget="smoke", out=str(tmp_path), ray="local", progress=False, **SUBSET))
    finally:
        ray.shutdown()
    rows = json.loads((tmp_path / "classic" / "returns.json").read_text())
    assert _by_key(rows) == _by_key(_subset_of(smoke["returns"]))


@pytest.mark.parametrize(
    ("kwargs", "arg", "kind"),
    [
        ({"suite": "nope"}, "suite", UnknownChoiceError),
        ({"methods": ("dqn", "sac")}, "methods", UnknownChoiceError),
        ({"methods": ()}, "methods", InvalidArgumentError),
        ({"attacks": ("fgsm",)}, "attacks", UnknownChoiceError),
        ({"budget": "huge"}, "budget", UnknownChoiceError),
        ({"workers": 0}, "workers", InvalidArgumentError),
        ({"workers": "2"}, "workers", InvalidArgumentError),
        ({"seed": -1}, "seed", InvalidArgumentError),
        ({"envs": ()}, "envs", InvalidArgumentError),
        ({"envs": ("NoSuchEnv-v9",)}, "envs", InvalidArgumentError),
        ({"ray": ""}, "ray", InvalidArgumentError),
    ],
)
def test_bad_arguments_raise_typed_errors_naming_the_field(kwargs: dict, arg: str, kind: type, tmp_path: pathlib.Path) -> None:
    with pytest.raises(kind) as err:
        run_bench(BenchArgs(**{"budget": "smoke", "out": str(tmp_path), "progress": False, **kwargs}))
    assert isinstance(err.value, RadError) and err.value.arg == arg
    assert not (tmp_path / "cells").exists(), "nothing ran"


def test_unknown_choice_message_lists_the_choices(tmp_path: pathlib.Path) -> None:
    with pytest.raises(UnknownChoiceError, match="rad-cht"):
        run_bench(BenchArgs(methods=("nope",), out=str(tmp_path), progress=False))


def test_ray_missing_names_the_package_and_the_extra(monkeypatch: pytest.MonkeyPatch, tmp_path: pathlib.Path) -> None:
    monkeypatch.setitem(sys.modules, "ray", None)  # `import ray` raises ImportError
    with pytest.raises(InvalidArgumentError, match=r"`ray`.*pip install 'rad-wrappers\[ray\]'") as err:
        run_bench(BenchArgs(suite="classic", budget="smoke", ray="local", out=str(tmp_path), progress=False))
    assert err.value.arg == "ray"


def test_a_cell_key_covers_its_whole_configuration() -> None:
    spec = {"env": "CartPole-v1", "algo": "dqn", "seed": 0, "timesteps": 100, "recipe": {"kwargs": {"learning_rate": 1e-3}}}
    base = Cell("train", "CartPole-v1-dqn-s0", spec)
    changed = Cell("train", "CartPole-v1-dqn-s0", {**spec, "recipe": {"kwargs": {"learning_rate": 5e-4}}})
    assert base.id != changed.id and base.id.startswith("train/CartPole-v1-dqn-s0-")
    assert base.id == Cell("train", "CartPole-v1-dqn-s0", json.loads(json.dumps(spec))).id
    assert Cell("eval", "e", {}, {"victim": base.id}).id != Cell("eval", "e", {}, {"victim": changed.id}).id


def test_a_vanilla_cell_key_ignores_the_regret_entries_it_does_not_read(monkeypatch: pytest.MonkeyPatch) -> None:
    import rad_wrappers.train as train

    hopper = EnvInfo("Hopper-v5", "mujoco", False, 5 / 255)
    real = train.load_recipe

    def train_ids(prefer: str) -> dict[str, Cell]:
        def load(env: str, algo: str, path: str | None = None, overrides: list[str] | None = None) -> dict:
            return {**real(env, algo, path, overrides), "oracle": {"prefer": prefer}}

        monkeypatch.setattr(train, "load_recipe", load)
        plan = build_plan([hopper], ("ppo", "rad-ppo"), ("none",), BUDGETS["smoke"], 0, "mujoco")
        return {c.spec["method"]: c for c in plan.cells if c.kind == "train"}

    analytic, simulation = train_ids("analytic"), train_ids("simulation")
    assert analytic["ppo"].id == simulation["ppo"].id, "PPO reads neither ccer nor oracle: the same model"
    assert analytic["rad-ppo"].id != simulation["rad-ppo"].id
    assert "oracle" not in analytic["ppo"].spec["recipe"] and "ccer" not in analytic["ppo"].spec["recipe"]
    assert simulation["rad-ppo"].spec["recipe"]["oracle"] == {"prefer": "simulation"}


def test_a_regret_cell_records_the_oracle_preference_its_recipe_leaves_to_for_env() -> None:
    # agents/highway.yaml names no oracle: training takes for_env's default, and the cell says so, so a cell
    # trained when that default was another (the analytic HighwayReward, before issue 12) is not reused.
    from rad_wrappers.harness import make_env
    from rad_wrappers.oracles import for_env
    from rad_wrappers.oracles.selection import DEFAULT_PREFER

    twin = EnvInfo("rad/highway-fast-v0", "highway", True, 3 / 255)
    plan = build_plan([twin], ("dqn", "rad-drn", "rad-cht"), ("none",), BUDGETS["smoke"], 0, "highway")
    train = {c.spec["method"]: c for c in plan.cells if c.kind == "train"}
    assert train["rad-drn"].spec["recipe"]["oracle"] == {"prefer": DEFAULT_PREFER} == {"prefer": "simulation"}
    assert train["rad-cht"].spec["cht"]["agent_recipe"]["oracle"] == {"prefer": DEFAULT_PREFER}
    assert "oracle" not in train["dqn"].spec["recipe"]
    env = make_env(twin.env)
    assert type(for_env(env, **train["rad-drn"].spec["recipe"]["oracle"])) is type(for_env(env))  # what training picks
    # A recipe that names its oracle keeps it (agents/mujoco.yaml: the analytic one on HalfCheetah).
    cheetah = EnvInfo("HalfCheetah-v5", "mujoco", False, 5 / 255)
    plan = build_plan([cheetah], ("rad-ppo",), ("none",), BUDGETS["smoke"], 0, "mujoco")
    assert next(c for c in plan.cells if c.kind == "train").spec["recipe"]["oracle"] == {"prefer": "analytic"}


def test_plans_of_the_suites() -> None:
    twin = EnvInfo("rad/highway-fast-v0", "highway", True, 3 / 255)
    hopper = EnvInfo("Hopper-v5", "mujoco", False, 5 / 255)
    plan = build_plan([twin], METHODS, ("none", "pgd", "critical"), BUDGETS["smoke"], 0, "highway")
    assert plan.eval_envs[twin.env] == ("rad/highway-fast-v0", "highway-fast-v0")
    assert {e["eval_env"] for e in plan.evals.values()} == {"rad/highway-fast-v0", "highway-fast-v0"}
    # The critical point attack runs on the twin only (catalog.TRANSFER_SKIPS): its planning is minutes per episode in highway-env.
    assert {e["eval_env"] for e in plan.evals.values() if e["attack"] == "critical"} == {"rad/highway-fast-v0"}
    pgd = next(c for c in plan.cells if c.kind == "eval" and c.spec["attack"] == "pgd")
    assert pgd.spec["evaluate"]["eps"] == pytest.approx(3 / 255)
    demo = build_plan([twin], ("dqn",), ("none",), BUDGETS["demo"], 0, "demo")
    assert demo.eval_envs[twin.env] == ("rad/highway-fast-v0",)
    plan = build_plan([hopper], METHODS, ("none", "wc", "pgd"), BUDGETS["paper"], 0, "mujoco")
    assert plan.methods[hopper.env] == ("ppo", "rad-ppo", "rad-cht")
    assert not any(c.kind == "adversary" for c in plan.cells), "MuJoCo's WC column is MAD: no adversary"
    wc = [c for c in plan.cells if c.kind == "eval" and c.spec["attack"] == "wc"]
    assert {c.spec["evaluate"]["attack"] for c in wc} == {"mad"} and wc[0].spec["evaluate"]["eps"] == 0.15
    assert len(wc) == 3 * 10 and {c.spec["evaluate"]["episodes"] for c in wc} == {50}, "paper: 50 seeds x 10 repeats"
    cht = next(c for c in plan.cells if c.kind == "train" and c.spec["method"] == "rad-cht")
    assert cht.spec["cht"]["agent"] == "rad-ppo" and cht.spec["cht"]["levels"] == 3


def test_env_info_takes_an_envs_own_design_radius() -> None:
    risky, twin = env_info("rad/RiskyPath-v0"), env_info("rad/highway-fast-v0")
    assert (risky.family, risky.discrete, risky.eps) == ("classic", True, 0.75)  # RiskyPath's design_eps, in cell units
    assert (twin.family, twin.eps) == ("highway", pytest.approx(3 / 255))
    plan = build_plan([risky], ("dqn", "rad-drn"), ("pgd",), BUDGETS["smoke"], 0, "demo")
    assert {c.spec["evaluate"]["eps"] for c in plan.cells if c.kind == "eval"} == {0.75}
    drn = next(c for c in plan.cells if c.kind == "train" and c.spec["method"] == "rad-drn")
    assert drn.spec["recipe"]["ccer"] == {"eps": 0.75, "k": 10, "norm": "linf", "mode": "sign"}  # agents/classic.yaml's envs entry


def test_workers_exit_when_the_bench_process_is_killed() -> None:
    import os
    import subprocess
    import time

    code = (
        "import concurrent.futures as cf, multiprocessing, os, time\n"
        "from rad_wrappers.suite.execute import _init_worker\n"
        "pool = cf.ProcessPoolExecutor(max_workers=1, mp_context=multiprocessing.get_context('spawn'), initializer=_init_worker)\n"
        "print(pool.submit(os.getpid).result(), flush=True)\n"
        "pool.submit(time.sleep, 600)\n"
        "time.sleep(600)\n"
    )
    parent = subprocess.Popen([sys.executable, "-c", code], stdout=subprocess.PIPE, text=True)
    assert parent.stdout is not None
    worker = int(parent.stdout.readline())

    def alive(pid: int) -> bool:
        try:
            with open(f"/proc/{pid}/stat") as f:
                return f.read().rsplit(")", 1)[1].split()[0] != "Z"  # a zombie has exited
        except FileNotFoundError:
            return False

    assert alive(worker)
    parent.kill()  # SIGKILL: no clean-up runs in the bench process
    parent.wait()
    deadline = time.monotonic() + 20
    while alive(worker) and time.monotonic() < deadline:
        time.sleep(0.2)
    assert not alive(worker), "the worker outlived the bench that spawned it"
    assert os.getpid() != worker
