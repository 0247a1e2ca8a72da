"""``rad eval`` and :func:`rad_wrappers.evaluate.evaluate`: the paper's protocol on a real SB3 agent.

A PPO agent is trained here on CartPole-v1 (seeded, ~20k steps). eps = 0.2 (raw CartPole units)
was chosen by measurement (docs/results.md, "CartPole"): uniform noise of that size leaves the
agent's return intact while PGD and MAD (default SGLD noise) cut it to a small fraction.
"""

from __future__ import annotations

import csv
import json
import os
import re
from pathlib import Path

import pytest
import torch
from stable_baselines3 import PPO
from stable_baselines3.common.env_util import make_vec_env

from rad_wrappers import cli
from rad_wrappers.error import InvalidArgumentError, SpaceNotSupportedError, UnknownChoiceError
from rad_wrappers.evaluate import COLUMNS, algorithms, default_t_adv, evaluate

torch.set_num_threads(1)

ENV = "CartPole-v1"
EPS = 0.2


@pytest.fixture(scope="module")
def agent() -> PPO:
    """PPO on CartPole, 20k steps, seeded (about 15 s on one idle core)."""
    venv = make_vec_env(ENV, n_envs=4, seed=0)
    model = PPO("MlpPolicy", venv, n_steps=64, batch_size=128, n_epochs=10, learning_rate=1e-3, seed=0, device="cpu")
    return model.learn(20_000)


@pytest.fixture(scope="module")
def saved_agent(agent: PPO, tmp_path_factory: pytest.TempPathFactory) -> str:
    path = str(tmp_path_factory.mktemp("model") / "ppo_cartpole.zip")
    agent.save(path)
    return path


def test_gradient_attacks_take_most_of_the_return_where_random_noise_does_not(agent: PPO) -> None:
    clean = evaluate(agent, ENV, attack="none", episodes=5, seed=0)
    assert clean.summary["return_mean"] >= 300, "the test agent did not learn CartPole"
    assert clean.summary["attacks"] == 0 and clean.summary["success_rate"] is None

    runs = {name: evaluate(agent, ENV, attack=name, eps=EPS, episodes=5, seed=0) for name in ("random", "pgd", "mad")}
    base = clean.summary["return_mean"]
    assert runs["random"].summary["return_mean"] >= 0.7 * base
    assert runs["pgd"].summary["return_mean"] <= 0.5 * base
    assert runs["mad"].summary["return_mean"] <= 0.5 * base
    # t_adv defaults to 1 on CartPole: every step is attacked, and PGD flips far more actions than noise.
    for result in runs.values():
        assert result.config["t_adv"] == 1
        assert result.summary["attacks"] == result.summary["steps"]
        assert 0.0 < result.summary["norm_max"] <= EPS + 1e-6
    assert runs["pgd"].summary["success_rate"] > runs["random"].summary["success_rate"] + 0.1


def _cli(capsys: pytest.CaptureFixture[str], *args: str) -> tuple[int, str, str]:
    code = cli.main(["eval", *args])
    out, err = capsys.readouterr()
    return code, out, err


def _summary_numbers(out: str) -> dict[str, float]:
    ret = re.search(r"return: (-?[\d.]+) ± ([\d.]+)", out)
    attacks = re.search(r"attacks: (\d+) of (\d+) steps", out)
    rate = re.search(r"success rate: ([\d.]+) %", out)
    assert ret and attacks and rate, out
    return {
        "return_mean": float(ret.group(1)),
        "return_std": float(ret.group(2)),
        "attacks": int(attacks.group(1)),
        "steps": int(attacks.group(2)),
        "success_rate": float(rate.group(1)) / 100,
    }


def test_rad_eval_writes_json_and_csv_that_match_its_summary(saved_agent: str, tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    t_adv, episodes, seed = 3, 4, 7
    args = ["--model", saved_agent, "--algo", "ppo", "--env", ENV, "--attack", "pgd", "--eps", "1/10"]
    args += ["--episodes", str(episodes), "--seed", str(seed), "--t-adv", str(t_adv)]
    code, out, err = _cli(capsys, *args, "--out", str(tmp_path / "a"))
    assert code == 0
    assert f"{episodes}/{episodes}" in err  # the tqdm bar went to stderr
    files = sorted(os.listdir(tmp_path / "a"))
    assert files == [f"CartPole-v1_ppo_pgd_eps0.1_tadv{t_adv}_seed{seed}.csv", f"CartPole-v1_ppo_pgd_eps0.1_tadv{t_adv}_seed{seed}.json"]

    doc = json.loads((tmp_path / "a" / files[1]).read_text())
    with open(tmp_path / "a" / files[0], newline="") as f:
        table = list(csv.DictReader(f))
    assert doc["config"]["eps"] == pytest.approx(0.1) and doc["config"]["t_adv"] == t_adv
    rows, summary = doc["episodes"], doc["summary"]
    assert [r["seed"] for r in rows] == [seed + i for i in range(episodes)]
    assert list(table[0]) == list(COLUMNS) and len(table) == episodes
    for row, line in zip(rows, table):
        assert float(line["return"]) == pytest.approx(row["return"])
        assert int(line["attacks"]) == row["attacks"] and int(line["length"]) == row["length"]
        # Every(t_adv) shifted by one per episode: episode i attacks steps t ≡ i (mod t_adv).
        assert row["attacks"] == sum(1 for t in range(row["length"]) if t % t_adv == row["episode"] % t_adv)

    printed = _summary_numbers(out)
    assert printed["return_mean"] == pytest.approx(summary["return_mean"], abs=0.005)
    assert printed["return_std"] == pytest.approx(summary["return_std"], abs=0.005)
    assert printed["attacks"] == summary["attacks"] == sum(r["attacks"] for r in rows)
    assert printed["steps"] == summary["steps"] == sum(r["length"] for r in rows)
    changed = sum(r["action_changed"] for r in rows)
    assert printed["success_rate"] == pytest.approx(changed / summary["attacks"], abs=5e-5)
    assert sum(float(line["return"]) for line in table) / episodes == pytest.approx(summary["return_mean"])

    # Same seed, same numbers; a different seed starts other episodes.
    code, again, _ = _cli(capsys, *args, "--out", str(tmp_path / "b"), "--no-progress")
    assert code == 0 and again == out.replace(str(tmp_path / "a"), str(tmp_path / "b"))
    doc_b = json.loads((tmp_path / "b" / files[1]).read_text())
    assert doc_b["episodes"] == rows and doc_b["summary"] == summary
    other_args = [a if a != str(seed) else str(seed + 1) for a in args]
    code, _, _ = _cli(capsys, *other_args, "--out", str(tmp_path / "c"), "--no-progress")
    assert code == 0
    doc_c = json.loads((tmp_path / "c" / files[1].replace(f"seed{seed}", f"seed{seed + 1}")).read_text())
    assert [r["seed"] for r in doc_c["episodes"]] == [seed + 1 + i for i in range(episodes)]
    # The control: another seed starts other episodes, so the measurements differ.
    measured = ("return", "length", "attacks", "norm_mean")
    assert [tuple(r[k] for k in measured) for r in doc_c["episodes"]] != [tuple(r[k] for k in measured) for r in rows]


def test_rad_eval_without_attack_and_with_the_strategic_attacks(saved_agent: str, tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    base = ["--model", saved_agent, "--algo", "ppo", "--env", ENV, "--episodes", "2", "--no-progress", "--out", str(tmp_path)]
    code, out, _ = _cli(capsys, *base)
    assert code == 0 and "attacks: 0 of" in out and "n/a (no attacked steps)" in out
    with open(tmp_path / "CartPole-v1_ppo_none_tadv1_seed0.csv", newline="") as f:
        assert all(line["success_rate"] == "" and line["attacks"] == "0" for line in csv.DictReader(f))

    code, out, _ = _cli(capsys, *base, "--attack", "timed", "--eps", "0.2", "--budget", "0.25")
    assert code == 0
    doc = json.loads((tmp_path / "CartPole-v1_ppo_timed_eps0.2_tadv1_seed0.json").read_text())
    share = doc["summary"]["attacks"] / doc["summary"]["steps"]
    assert 0.1 <= share <= 0.4, share
    assert doc["config"]["options"] == {"budget": 0.25}
    # target_reached counts attacked steps on which the victim took the target: at most the attacked steps.
    assert all(0 <= r["target_reached"] <= r["attacks"] for r in doc["episodes"])
    assert doc["summary"]["target_reached"] == sum(r["target_reached"] for r in doc["episodes"]) <= doc["summary"]["attacks"]

    code, out, _ = _cli(capsys, *base, "--attack", "critical", "--eps", "0.2", "--m", "6", "--n", "2", "--delta", "0.5")
    assert code == 0
    doc = json.loads((tmp_path / "CartPole-v1_ppo_critical_eps0.2_tadv1_seed0.json").read_text())
    for row in doc["episodes"]:
        assert row["attacks"] <= 2 * -(-row["length"] // 6)  # at most n forced steps per plan of m steps
        assert 0 <= row["target_reached"] <= row["attacks"]
    assert doc["summary"]["target_reached"] == sum(r["target_reached"] for r in doc["episodes"])
    assert not [name for name in os.listdir(tmp_path) if name.endswith(".tmp")]


@pytest.mark.parametrize(
    ("args", "option"),
    [
        (["--algo", "qlearning"], "--algo"),
        (["--attack", "laser"], "--attack"),
        (["--eps", "three"], "--eps"),
        (["--eps", "-0.1"], "--eps"),
        (["--episodes", "0"], "--episodes"),
        (["--t-adv", "0"], "--t-adv"),
        (["--budget", "2", "--attack", "timed"], "--budget"),
        (["--sgld-noise", "0.1", "--attack", "pgd"], "--sgld-noise"),
        (["--attack", "policy"], "--adversary"),
    ],
)
def test_bad_options_exit_2_and_name_the_option(
    args: list[str], option: str, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    # The options are checked before the model is loaded, so no model file is needed.
    base = {"--model": str(tmp_path / "absent.zip"), "--algo": "ppo", "--env": ENV}
    for flag, value in zip(args[::2], args[1::2]):
        base[flag] = value
    with pytest.raises(SystemExit) as exc:
        cli.main(["eval", *[x for kv in base.items() for x in kv], "--no-progress"])
    assert exc.value.code == 2
    err = capsys.readouterr().err
    assert option in err and "Traceback" not in err


def test_a_missing_model_or_a_model_of_another_env_exits_2(saved_agent: str, tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    for model, env, option in ((str(tmp_path / "nothing.zip"), ENV, "--model"), (saved_agent, "Acrobot-v1", "--env")):
        with pytest.raises(SystemExit) as exc:
            cli.main(["eval", "--model", model, "--algo", "ppo", "--env", env, "--no-progress"])
        assert exc.value.code == 2
        err = capsys.readouterr().err
        assert f"argument {option}" in err and "Traceback" not in err
    with pytest.raises(SystemExit) as exc:
        cli.main(["eval", "--model", saved_agent, "--algo", "dqn", "--env", ENV, "--no-progress"])
    assert exc.value.code == 2 and "--algo" in capsys.readouterr().err


def test_the_api_refuses_bad_arguments_by_name(agent: PPO) -> None:
    with pytest.raises(InvalidArgumentError) as exc:
        evaluate(agent, ENV, episodes=0)
    assert exc.value.arg == "episodes"
    with pytest.raises(UnknownChoiceError) as unknown:
        evaluate(agent, ENV, attack="laser")
    assert unknown.value.arg == "attack"
    with pytest.raises(InvalidArgumentError) as exc:
        evaluate(agent, ENV, attack="pgd", eps=float("nan"))
    assert exc.value.arg == "eps"
    with pytest.raises(SpaceNotSupportedError) as unfit:
        evaluate(agent, "MountainCar-v0", episodes=1)
    assert unfit.value.arg == "env_id"


def test_registry_and_default_interval() -> None:
    assert {"dqn", "ppo", "a2c", "sac", "td3"} <= set(algorithms())
    assert (default_t_adv("highway-fast-v0"), default_t_adv("ALE/Pong-v5"), default_t_adv("Hopper-v5")) == (2, 5, 1)


def test_the_hopper_bench_script_trains_caches_and_prints_its_table(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    from rad_wrappers.bench import hopper_attacks

    args = ["--out", str(tmp_path), "--total-timesteps", "256", "--episodes", "1", "--eps", "0.05", "--attacks", "none", "pgd"]
    hopper_attacks.main(args)
    out = capsys.readouterr().out
    table = [line for line in out.splitlines() if line.startswith("| ") and not line.startswith("| attack")]
    assert [line.split(" | ")[0] for line in table[-3:]] == ["| none", "| pgd (action)", "| pgd (critic)"]
    record = json.loads((tmp_path / "training.json").read_text())
    assert record["total_timesteps"] == 256 and record["seed"] == 0
    stamp = os.stat(tmp_path / "ppo.zip").st_mtime_ns
    hopper_attacks.main(args)  # loads the cached model
    assert os.stat(tmp_path / "ppo.zip").st_mtime_ns == stamp
    again = capsys.readouterr().out.splitlines()[-3:]
    strip = lambda lines: [line.rsplit(" | ", 1)[0] for line in lines]  # noqa: E731  (drop the seconds column)
    assert strip(again) == strip(out.splitlines()[-3:])  # same seeds, same numbers
