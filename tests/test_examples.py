"""The scripts of docs/examples/ run as they are (a subprocess each, at a tiny budget) and print sane numbers.

The three run at once (they are mostly interpreter start-up and imports), each from a scratch
directory, so a script that needs the repository as its working directory, or leaves files, fails.
"""

from __future__ import annotations

import json
import math
import os
import subprocess
import sys
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import pytest

EXAMPLES = Path(__file__).resolve().parent.parent / "docs" / "examples"

RUNS = {
    "rad_drn_highway": ["--total-timesteps", "240", "--num-envs", "2", "--learning-starts", "40", "--eval-episodes", "1"],
    "rad_ppo_hopper_functional": ["--total-timesteps", "256", "--num-steps", "128", "--num-minibatches", "4", "--update-epochs", "2"],
    "attack_sb3_agent": ["--total-timesteps", "256", "--episodes", "1", "--critical-m", "4", "--critical-sequences", "2"],
}


@pytest.fixture(scope="module")
def outputs(tmp_path_factory: pytest.TempPathFactory) -> Iterator[dict[str, Any]]:
    env = dict(os.environ, OMP_NUM_THREADS="1", PYTHONWARNINGS="ignore")
    procs = {}
    for name, flags in RUNS.items():
        cwd = tmp_path_factory.mktemp(name)
        proc = subprocess.Popen(
            [sys.executable, str(EXAMPLES / f"{name}.py"), *flags], cwd=cwd, env=env, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True
        )
        procs[name] = (proc, cwd)
    done: dict[str, Any] = {}

    def result(name: str) -> dict[str, Any]:
        if name not in done:
            proc, cwd = procs[name]
            out, err = proc.communicate(timeout=240)
            assert proc.returncode == 0, f"{name} failed:\n{err[-3000:]}"
            last = out.strip().splitlines()[-1]
            assert last.startswith("RESULT "), f"{name}'s last line is not its result: {last!r}"
            left = [p.name for p in cwd.iterdir() if p.name != "MUJOCO_LOG.TXT"]  # MuJoCo's own warning log is not the script's
            assert left == [], f"{name} left files in its working directory: {left}"
            done[name] = json.loads(last[len("RESULT ") :])
        return done[name]

    yield {"result": result}
    for proc, _ in procs.values():
        if proc.poll() is None:
            proc.kill()


def _finite(values: dict[str, Any], keys: list[str]) -> None:
    for key in keys:
        assert isinstance(values[key], (int, float)) and math.isfinite(values[key]), (key, values[key])


def test_rad_drn_on_the_highway_twin(outputs: dict[str, Any]) -> None:
    out = outputs["result"]("rad_drn_highway")
    _finite(out, ["steps", "td_loss", "mean_return", "mean_regret"])
    assert out["steps"] == 240
    assert out["td_loss"] >= 0 and out["mean_return"] > 0  # highway-fast pays a positive reward per step alive
    assert 0 <= out["mean_regret"] < 1  # rewards lie in [0, 1], so a regret does too


def test_rad_ppo_on_hopper_with_the_functional_regret(outputs: dict[str, Any]) -> None:
    out = outputs["result"]("rad_ppo_hopper_functional")
    _finite(out, ["steps", "mean_return", "pg_loss", "v_loss", "ccer_loss", "mean_regret", "ccer_weight"])
    assert out["steps"] == 256 and out["episodes"] >= 1
    assert out["mean_regret"] > 0  # Hopper's reward moves within 3/255 of any state
    assert out["ccer_weight"] == pytest.approx(0.8)  # the ramp's end at the last iteration


def test_sb3_agent_under_each_attack_wrapper(outputs: dict[str, Any]) -> None:
    out = outputs["result"]("attack_sb3_agent")
    assert set(out) == {"clean", "observation", "timed", "critical"}
    for cond in out.values():
        _finite(cond, ["mean", "std", "attacked_share"])
        assert cond["mean"] > 0
    assert out["clean"]["attacked_share"] == 0
    assert out["observation"]["attacked_share"] > 0.9  # Every(1): every step but the terminal one
    assert 0 < out["timed"]["attacked_share"] < 0.6  # a quarter of the steps, give or take a short episode
    assert 0 <= out["critical"]["attacked_share"] <= 1
