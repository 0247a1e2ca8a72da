"""Issue 10, the command line: no option is silently ignored, bad input fails before the work starts
with status 2 naming the option, and every message tells the truth (rad eval, train, attack-train, cht, bench)."""

from __future__ import annotations

import json
import os
import pathlib
import shutil
import signal
import subprocess
import sys
import time
from typing import Any

import pytest

from rad_wrappers import cli
from rad_wrappers.error import InvalidArgumentError, RadError, SpaceNotSupportedError

ENV = "CartPole-v1"
RAD = pathlib.Path(sys.executable).with_name("rad")


def _fails(capsys: pytest.CaptureFixture[str], argv: list[str]) -> str:
    """Runs ``rad argv`` in-process; asserts the argparse exit (status 2); returns stderr."""
    with pytest.raises(SystemExit) as exit_:
        cli.main(argv)
    assert exit_.value.code == 2
    return capsys.readouterr().err


@pytest.fixture(scope="module")
def model(tmp_path_factory: pytest.TempPathFactory) -> str:
    """An (untrained) CartPole PPO saved as a zip: what rad eval and rad attack-train load."""
    from stable_baselines3 import PPO

    path = tmp_path_factory.mktemp("model") / "ppo.zip"
    PPO("MlpPolicy", ENV, n_steps=64, batch_size=32, seed=0, device="cpu").save(path)
    return str(path)


@pytest.fixture(scope="module")
def run_dir(tmp_path_factory: pytest.TempPathFactory) -> pathlib.Path:
    """A finished ``rad train --algo ppo --env CartPole-v1 --timesteps 256`` run (one rollout of 8 x 32 steps)."""
    out = tmp_path_factory.mktemp("run") / "ppo"
    assert cli.main(["train", "--algo", "ppo", "--env", ENV, "--timesteps", "256", "--out", str(out), "--no-progress"]) == 0
    return out


def _snapshot(folder: pathlib.Path) -> dict[str, int]:
    return {str(p.relative_to(folder)): p.stat().st_mtime_ns for p in folder.rglob("*") if p.is_file()}


# -- rad eval: options of another attack ------------------------------------------------


@pytest.mark.parametrize(
    ("extra", "option", "owner"),
    [
        (["--attack", "pgd", "--m", "3"], "--m", "critical"),
        (["--beta", "0.5"], "--beta", "timed"),
        (["--attack", "none", "--eps", "0.1"], "--eps", "every --attack but none"),
        (["--attack", "none", "--norm", "l2"], "--norm", "every --attack but none"),
        (["--attack", "timed", "--t-adv", "2"], "--t-adv", "policy"),
        (["--attack", "critical", "--budget", "0.2"], "--budget", "timed"),
        (["--attack", "pgd", "--adversary", "adv.zip"], "--adversary", "policy"),
        (["--attack", "fgsm", "--adversary-mode", "continuous"], "--adversary-mode", "policy"),
        (["--attack", "fgsm", "--steps", "3"], "--steps", "pgd"),
        (["--attack", "random", "--damage", "return"], "--damage", "critical"),
        (["--attack", "mad", "--objective", "action"], "--objective", "fgsm"),
        (["--attack", "timed", "--max-sequences", "8"], "--max-sequences", "critical"),
    ],
)
def test_rad_eval_refuses_an_option_the_attack_does_not_use(
    model: str, extra: list[str], option: str, owner: str, capsys: pytest.CaptureFixture[str]
) -> None:
    err = _fails(capsys, ["eval", "--model", model, "--algo", "ppo", "--env", ENV, "--episodes", "1", "--no-progress", *extra])
    assert f"argument {option}: applies to" in err and owner in err, err
    assert "return:" not in capsys.readouterr().out  # nothing was evaluated


def test_rad_eval_still_takes_the_options_of_its_attack(model: str, capsys: pytest.CaptureFixture[str]) -> None:
    base = ["eval", "--model", model, "--algo", "ppo", "--env", ENV, "--episodes", "1", "--no-progress"]
    assert cli.main([*base, "--attack", "pgd", "--eps", "0.05", "--norm", "l2", "--steps", "2", "--t-adv", "2"]) == 0
    assert "pgd eps=0.05 l2 t_adv=2" in capsys.readouterr().out


@pytest.mark.parametrize(
    ("kwargs", "arg"),
    [({"attack": "pgd", "m": 3}, "m"), ({"attack": "critical", "budget": 0.2}, "budget"), ({"attack": "none", "beta": 0.5}, "beta"),
     ({"attack": "pgd", "adversary_mode": "continuous"}, "mode"), ({"attack": "fgsm", "adversary_algo": "dqn"}, "adversary_algo")],
)  # fmt: skip
def test_the_protocol_refuses_fields_of_another_attack(kwargs: dict[str, Any], arg: str) -> None:
    from rad_wrappers.harness.protocol import EvalProtocol

    with pytest.raises(InvalidArgumentError, match="applies to the") as err:
        EvalProtocol(ENV, **kwargs)
    assert err.value.arg == arg


# -- --out naming a file: refused before the work ------------------------------------------


def test_rad_eval_out_naming_a_file_fails_before_the_episodes(model: str, tmp_path: pathlib.Path, capsys: pytest.CaptureFixture[str]) -> None:
    file = tmp_path / "results.json"
    file.write_text("keep me")
    for out in (file, file / "sub"):
        err = _fails(capsys, ["eval", "--model", model, "--algo", "ppo", "--env", ENV, "--episodes", "1", "--no-progress", "--out", str(out)])
        assert "argument --out:" in err and str(file) in err, err
    assert file.read_text() == "keep me"
    from stable_baselines3 import PPO

    from rad_wrappers.evaluate import evaluate

    agent = PPO.load(model, device="cpu")
    start = time.perf_counter()
    with pytest.raises(InvalidArgumentError, match="is a file") as exc:
        evaluate(agent, ENV, attack="pgd", episodes=50, out=str(file))
    assert exc.value.arg == "out" and time.perf_counter() - start < 5  # refused before 50 episodes of PGD


def test_rad_eval_results_are_still_written_atomically(model: str, tmp_path: pathlib.Path, capsys: pytest.CaptureFixture[str]) -> None:
    out = tmp_path / "new" / "folder"
    assert cli.main(["eval", "--model", model, "--algo", "ppo", "--env", ENV, "--episodes", "1", "--no-progress", "--out", str(out)]) == 0
    assert sorted(p.suffix for p in out.iterdir()) == [".csv", ".json"]  # no temporary file left beside them


def test_every_command_refuses_an_out_that_is_a_file(model: str, tmp_path: pathlib.Path, capsys: pytest.CaptureFixture[str]) -> None:
    file = tmp_path / "a-file"
    file.write_text("x")
    err = _fails(capsys, ["train", "--algo", "ppo", "--env", ENV, "--timesteps", "64", "--out", str(file), "--no-progress"])
    assert "argument --out:" in err and "is a file" in err
    err = _fails(capsys, ["attack-train", "--victim", model, "--victim-algo", "ppo", "--env", ENV, "--eps", "0.1", "--timesteps", "64",
                          "--out", str(file / "adv"), "--no-progress"])  # fmt: skip
    assert "argument --out:" in err and "cannot be created" in err
    err = _fails(capsys, ["cht", "--env", ENV, "--agent", "rad-drn", "--levels", "1", "--out", str(file), "--no-progress"])
    assert "argument --out:" in err
    err = _fails(capsys, ["bench", "--suite", "classic", "--budget", "smoke", "--out", str(file), "--no-progress"])
    assert "argument --out:" in err
    from rad_wrappers.suite import BenchArgs, run_bench

    with pytest.raises(InvalidArgumentError) as exc:
        run_bench(BenchArgs(suite="classic", budget="smoke", out=str(file), progress=False))
    assert exc.value.arg == "out" and file.read_text() == "x"


# -- rad train --resume -------------------------------------------------------------------


def test_resume_of_a_missing_or_empty_folder_says_there_is_nothing_to_resume(tmp_path: pathlib.Path, capsys: pytest.CaptureFixture[str]) -> None:
    (tmp_path / "empty").mkdir()
    for folder in (tmp_path / "missing", tmp_path / "empty"):
        err = _fails(capsys, ["train", "--algo", "ppo", "--env", ENV, "--timesteps", "64", "--out", str(folder), "--resume", "--no-progress"])
        assert "argument --resume:" in err and "nothing to resume" in err and "drop --resume" in err, err
    assert not (tmp_path / "missing").exists() and not any((tmp_path / "empty").iterdir())


@pytest.mark.parametrize(
    ("change", "option", "ours", "theirs"),
    [
        (["--seed", "3"], "--seed", "3", "0"),
        (["--algo", "dqn"], "--algo", "dqn", "ppo"),
        (["--env", "Acrobot-v1"], "--env", "Acrobot-v1", "CartPole-v1"),
        (["--set", "kwargs.n_steps=64"], "--set", "64", "32"),
    ],
)
def test_resume_with_other_options_names_the_option_and_both_values(
    run_dir: pathlib.Path, change: list[str], option: str, ours: str, theirs: str, capsys: pytest.CaptureFixture[str]
) -> None:
    before = _snapshot(run_dir)
    argv = {"--algo": "ppo", "--env": ENV, "--timesteps": "512", "--out": str(run_dir)}
    argv.update(dict(zip(change[::2], change[1::2])) if change[0] != "--set" else {})
    flat = [x for kv in argv.items() for x in kv] + (change if change[0] == "--set" else []) + ["--resume", "--no-progress"]
    err = _fails(capsys, ["train", *flat])
    assert f"argument {option}:" in err and ours in err and theirs in err, err
    if option == "--set":
        assert "kwargs.n_steps" in err
    assert _snapshot(run_dir) == before  # the run is untouched


def test_resume_to_a_larger_total_says_so_and_trains_on(run_dir: pathlib.Path, tmp_path: pathlib.Path) -> None:
    out = tmp_path / "ppo"
    shutil.copytree(run_dir, out)
    with pytest.warns(UserWarning, match=r"--timesteps is 512 now \(256 when the run started\)"):
        assert cli.main(["train", "--algo", "ppo", "--env", ENV, "--timesteps", "512", "--out", str(out), "--resume", "--no-progress"]) == 0
    assert json.loads((out / "summary.json").read_text())["timesteps"] == 512
    assert json.loads((out / "config.json").read_text())["timesteps"] == 512


def test_resume_from_a_truncated_checkpoint_names_it(run_dir: pathlib.Path, tmp_path: pathlib.Path, capsys: pytest.CaptureFixture[str]) -> None:
    out = tmp_path / "ppo"
    shutil.copytree(run_dir, out)
    checkpoint = max((out / "checkpoints").glob("step_*.zip"))
    checkpoint.write_bytes(checkpoint.read_bytes()[:100])  # a disk that filled up mid-write (atomic_write prevents it; a copy may not)
    err = _fails(capsys, ["train", "--algo", "ppo", "--env", ENV, "--timesteps", "512", "--out", str(out), "--resume", "--no-progress"])
    assert "argument --resume:" in err and str(checkpoint) in err and "remove it" in err and "Traceback" not in err, err


def test_an_existing_run_without_resume_is_still_refused(run_dir: pathlib.Path, capsys: pytest.CaptureFixture[str]) -> None:
    err = _fails(capsys, ["train", "--algo", "ppo", "--env", ENV, "--timesteps", "256", "--out", str(run_dir), "--no-progress"])
    assert "argument --out:" in err and "--resume" in err


# -- rad train --set ----------------------------------------------------------------------


@pytest.mark.parametrize(
    ("item", "algo", "names"),
    [
        ("nosuchkey=1", "ppo", ["nosuchkey", "kwargs", "n_envs"]),
        ("kwargs.nosuch=3", "ppo", ["nosuch", "learning_rate", "n_steps"]),
        ("kwargs.learning_rate=abc", "ppo", ["kwargs.learning_rate", "a number or lin_<number>"]),
        ("kwargs.n_steps=1.5", "ppo", ["kwargs.n_steps", "an integer"]),
        ("kwargs.buffer_size=big", "dqn", ["kwargs.buffer_size", "an integer"]),
        ("ccer.eps=0.1", "ppo", ["ccer", "rad-drn"]),
        ("ccer.radius=0.1", "rad-drn", ["ccer.radius", "eps, k, norm, mode"]),
        ("n_envs=4", "dqn", ["n_envs", "ppo"]),
        ("beta=0.5", "rad-drn", ["beta", "rad-drn-util"]),
        ("timesteps.small=100", "ppo", ["timesteps", "--timesteps"]),
        ("kwargs.batch_size=1", "ppo", ["batch_size", "--set"]),
    ],
)
def test_a_set_that_would_be_ignored_or_crash_sb3_fails_naming_the_key(
    item: str, algo: str, names: list[str], tmp_path: pathlib.Path, capsys: pytest.CaptureFixture[str]
) -> None:
    err = _fails(capsys, ["train", "--algo", algo, "--env", ENV, "--timesteps", "64", "--out", str(tmp_path / "r"), "--set", item, "--no-progress"])
    assert "argument --set:" in err and all(n in err for n in names), err
    assert "Traceback" not in err and not (tmp_path / "r" / "config.json").exists()


def test_load_recipe_refuses_an_unknown_key_with_a_typed_error() -> None:
    from rad_wrappers.train import load_recipe

    with pytest.raises(InvalidArgumentError, match="nosuchkey") as err:
        load_recipe(ENV, "ppo", overrides=["nosuchkey=1"])
    assert err.value.arg == "set"
    recipe = load_recipe(ENV, "ppo", overrides=["kwargs.learning_rate=lin_3e-4", "kwargs.n_steps=64", "n_envs=2"])
    assert recipe["kwargs"]["n_steps"] == 64 and recipe["n_envs"] == 2  # the keys it reads still work


# -- rad train: misleading messages -------------------------------------------------------


def test_a_negative_seed_blames_seed_not_env(tmp_path: pathlib.Path, capsys: pytest.CaptureFixture[str]) -> None:
    err = _fails(capsys, ["train", "--algo", "ppo", "--env", ENV, "--timesteps", "64", "--seed", "-1", "--out", str(tmp_path / "r")])
    assert "argument --seed:" in err and "--env" not in err.splitlines()[-1]
    from rad_wrappers.train import TrainConfig, load_recipe, train

    with pytest.raises(InvalidArgumentError) as exc:
        train(TrainConfig("ppo", ENV, 64, -1, str(tmp_path / "r"), load_recipe(ENV, "ppo")), progress=False)
    assert exc.value.arg == "seed"


def test_a_ppo_total_short_of_a_rollout_warns_with_the_real_count(tmp_path: pathlib.Path) -> None:
    out = tmp_path / "r"
    with pytest.warns(UserWarning, match=r"--timesteps 64 trains 256 steps"):
        assert cli.main(["train", "--algo", "ppo", "--env", ENV, "--timesteps", "64", "--out", str(out), "--no-progress"]) == 0
    assert json.loads((out / "summary.json").read_text())["timesteps"] == 256


def test_the_progress_bar_says_when_ppo_is_updating() -> None:
    from stable_baselines3 import PPO

    from rad_wrappers.train import Progress

    model = PPO("MlpPolicy", ENV, n_steps=64, batch_size=32, n_epochs=3, seed=0, device="cpu")
    bar = Progress(128)
    bar.init_callback(model)
    bar.on_training_start(locals(), globals())
    bar.on_rollout_start()
    assert "collecting" in bar.bar.postfix
    bar.on_rollout_end()
    assert "updating (3 epochs)" in bar.bar.postfix  # SB3 ticks no step during the update: the bar says why
    bar.on_training_end()


def _interrupt(argv: list[str], out: pathlib.Path) -> tuple[int, str]:
    """Starts ``rad train argv``, sends SIGINT once the model is built (config.json written) and training runs."""
    # A test run started as a background job (`cmd &` in a script) inherits SIGINT ignored, and Python then
    # installs no KeyboardInterrupt handler in the child: give the child the default disposition.
    proc = subprocess.Popen([str(RAD), "train", *argv, "--out", str(out), "--no-progress"], stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                            text=True, env={**os.environ, "OMP_NUM_THREADS": "1"},
                            preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL))  # fmt: skip
    try:
        deadline = time.monotonic() + 120
        while not (out / "config.json").is_file():
            assert proc.poll() is None and time.monotonic() < deadline, proc.communicate()
            time.sleep(0.1)
        time.sleep(1.5)
        proc.send_signal(signal.SIGINT)
        _, err = proc.communicate(timeout=120)
        return proc.returncode, err
    finally:
        if proc.poll() is None:  # never leave a 10 M-step training behind a failed test
            proc.kill()
            proc.communicate()


def test_sigint_before_the_first_checkpoint_says_nothing_was_saved(tmp_path: pathlib.Path) -> None:
    out = tmp_path / "ppo"
    code, err = _interrupt(["--algo", "ppo", "--env", ENV, "--timesteps", "10000000", "--checkpoint-freq", "10000000"], out)
    assert code == 130, err
    assert "no checkpoint was written yet" in err and "nothing was saved" in err and "starts" in err and "step 0" in err, err
    assert not list((out / "checkpoints").glob("step_*.zip")) if (out / "checkpoints").exists() else True


def test_sigint_of_an_off_policy_run_names_the_checkpoint_it_saved(tmp_path: pathlib.Path) -> None:
    out = tmp_path / "dqn"
    code, err = _interrupt(["--algo", "dqn", "--env", ENV, "--timesteps", "10000000", "--checkpoint-freq", "10000000"], out)
    assert code == 130, err
    saved = sorted((out / "checkpoints").glob("step_*.zip"))
    assert len(saved) == 1 and f"saved the model and its replay buffer as {saved[0]}" in err, err


def test_the_interrupt_message_counts_the_steps_a_ppo_checkpoint_lacks(tmp_path: pathlib.Path) -> None:
    from rad_wrappers.train import interrupted_message

    folder = tmp_path / "checkpoints"
    folder.mkdir()
    (folder / "step_256.zip").write_bytes(b"")
    interrupt = KeyboardInterrupt()
    interrupt.checkpoint, interrupt.step, interrupt.checkpoint_freq = None, 300, 256  # type: ignore[attr-defined]
    message = interrupted_message(folder, interrupt)
    assert "step_256.zip (step 256)" in message and "the 44 steps since are not saved" in message and "--resume" in message


# -- rad train: the action space, and options of another algorithm ------------------------


def test_rad_drn_on_a_continuous_env_fails_before_training(tmp_path: pathlib.Path, capsys: pytest.CaptureFixture[str]) -> None:
    out = tmp_path / "r"
    err = _fails(capsys, ["train", "--algo", "rad-drn", "--env", "Pendulum-v1", "--timesteps", "64", "--out", str(out), "--no-progress"])
    assert "argument --algo:" in err and "Box" in err and "rad-ppo" in err and "Traceback" not in err, err
    assert not out.exists()
    from rad_wrappers.train import TrainConfig, load_recipe, train

    with pytest.raises(SpaceNotSupportedError) as exc:
        train(TrainConfig("rad-drn", "Pendulum-v1", 64, 0, str(out), load_recipe("Pendulum-v1", "rad-drn")), progress=False)
    assert exc.value.arg == "algo"


@pytest.mark.parametrize(
    ("argv", "option"),
    [
        (["--algo", "ppo", "--timesteps", "64", "--value-model", "v.zip"], "--value-model"),
        (["--algo", "dqn", "--timesteps", "64", "--regret-model", "r.zip"], "--regret-model"),
        (["--algo", "rad-drn-util", "--timesteps", "64"], "--timesteps"),
        (["--algo", "rad-drn-util", "--checkpoint-freq", "64"], "--checkpoint-freq"),
        (["--algo", "ppo"], "--timesteps"),
        (["--algo", "ppo", "--timesteps", "64", "--checkpoint-freq", "0"], "--checkpoint-freq"),
    ],
)
def test_train_options_another_algorithm_reads_are_refused(
    argv: list[str], option: str, tmp_path: pathlib.Path, capsys: pytest.CaptureFixture[str]
) -> None:
    err = _fails(capsys, ["train", "--env", ENV, "--out", str(tmp_path / "r"), *argv])
    assert f"argument {option}:" in err, err


# -- rad attack-train, rad cht, rad bench ---------------------------------------------------


@pytest.mark.parametrize(
    ("extra", "names"),
    [
        (["--set", "scan.seeds=[0,1]"], ["scan.seeds", "--scan"]),
        (["--set", "timesteps=100", "--timesteps", "64"], ["timesteps", "give one"]),
        (["--kind", "continuous", "--algo", "ppo", "--set", "env.k=5"], ["env.k", "radius_scale, norm"]),
        (["--algo", "dqn", "--set", "n_envs=2"], ["n_envs", "ppo"]),
        (["--set", "algo=ppo"], ["--algo"]),
        (["--set", "kwargs.learning_rate=fast"], ["kwargs.learning_rate", "a number"]),
        (["--set", "kwargs.nosuch=1"], ["nosuch", "learning_rate"]),
        (["--timesteps", "0"], ["--timesteps"]),
        (["--seed", "-2"], ["--seed"]),
    ],
)
def test_attack_train_refuses_what_it_would_ignore(
    model: str, extra: list[str], names: list[str], tmp_path: pathlib.Path, capsys: pytest.CaptureFixture[str]
) -> None:
    err = _fails(capsys, ["attack-train", "--victim", model, "--victim-algo", "ppo", "--env", ENV, "--eps", "0.1",
                          "--out", str(tmp_path / "adv"), "--no-progress", *extra])  # fmt: skip
    assert "argument" in err and all(n in err for n in names), err
    assert not (tmp_path / "adv").exists()


def test_attack_train_resume_of_nothing_is_refused(model: str, tmp_path: pathlib.Path, capsys: pytest.CaptureFixture[str]) -> None:
    err = _fails(capsys, ["attack-train", "--victim", model, "--victim-algo", "ppo", "--env", ENV, "--eps", "0.1", "--timesteps", "64",
                          "--out", str(tmp_path / "adv"), "--resume", "--no-progress"])  # fmt: skip
    assert "argument --resume:" in err and "nothing to resume" in err


@pytest.mark.parametrize(
    ("extra", "option"),
    [(["--adversary-set", "scan.seeds=[0]"], "--adversary-set"), (["--levels", "0"], "--levels"), (["--threads", "0"], "--threads"),
     (["--adversary-set", "timesteps=10", "--adversary-timesteps", "10"], "--adversary-set")],
)  # fmt: skip
def test_cht_refuses_what_it_would_ignore(extra: list[str], option: str, tmp_path: pathlib.Path, capsys: pytest.CaptureFixture[str]) -> None:
    argv = ["cht", "--env", ENV, "--agent", "rad-drn", "--levels", "1", "--out", str(tmp_path / "cht"), "--no-progress", *extra]
    err = _fails(capsys, argv)
    assert f"argument {option}:" in err, err
    assert not (tmp_path / "cht").exists()


def test_bench_refuses_workers_with_ray_and_methods_no_env_can_run(tmp_path: pathlib.Path, capsys: pytest.CaptureFixture[str]) -> None:
    from rad_wrappers.suite import BenchArgs, run_bench

    with pytest.raises(InvalidArgumentError, match="--ray") as exc:
        run_bench(BenchArgs(suite="classic", budget="smoke", workers=2, ray="local", out=str(tmp_path), progress=False))
    assert exc.value.arg == "workers"
    err = _fails(capsys, ["bench", "--envs", "Pendulum-v1", "--methods", "dqn", "--budget", "smoke", "--out", str(tmp_path), "--no-progress"])
    assert "argument --methods:" in err and "dqn" in err and "Pendulum-v1" in err
    assert not (tmp_path / "cells").exists()


# -- the registry ---------------------------------------------------------------------------


def test_algorithms_does_not_hide_an_import_error_of_our_own_modules(monkeypatch: pytest.MonkeyPatch) -> None:
    from rad_wrappers.harness import registry

    monkeypatch.setitem(registry.SPECS, "broken", registry.AlgoSpec("broken", "rad_wrappers.no_such_module", "X", True, False))
    with pytest.raises(ImportError, match="no_such_module"):
        registry.algorithms()
    monkeypatch.delitem(registry.SPECS, "broken")
    assert {"dqn", "ppo", "rad-drn", "rad-ppo", "rad-drn-util"} <= set(registry.algorithms())


def test_errors_of_the_validation_module_reach_the_user_as_typed_errors() -> None:
    from rad_wrappers.harness.protocol import EvalProtocol

    for bad in ({"episodes": 0}, {"seed": -1}, {"t_adv": True}, {"beta": float("nan"), "attack": "timed"}):
        with pytest.raises(RadError) as exc:
            EvalProtocol(ENV, **bad)  # type: ignore[arg-type]
        assert exc.value.arg in bad
