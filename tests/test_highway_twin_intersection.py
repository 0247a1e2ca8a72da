"""The Rust twin of intersection-v0 against highway-env: default config, the exact, default and
reset tiers on CI-sized subsets, copies both ways mid-episode (yielding vehicles included), and the
twin's own state round trip, IDM class constants and config errors.

highway-env's intersection-v0 overwrites ``IDMVehicle`` class constants for the whole process
when it is made, so every highway-env intersection env here lives in a subprocess and this
process's highway-env classes stay as other tests expect them.

The full counts run in one command each (docs/highway-twin.md), e.g.
``python -m rad_wrappers.highway.compare --env intersection-v0 --episodes 200 --tier exact``.
"""

from __future__ import annotations

import os
import subprocess
import sys

import numpy as np
import pytest

pytest.importorskip("highway_env")

from rad_wrappers._core import HighwaySim  # noqa: E402
from rad_wrappers.error import InvalidArgumentError, UnsupportedConfigError  # noqa: E402
from rad_wrappers.highway import compare as cmp  # noqa: E402
from rad_wrappers.highway.state import normalize, states_equal  # noqa: E402

ID = "intersection-v0"


def _cli(*args: str, timeout: float = 240) -> str:
    res = cmp.run_subprocess(["--env", ID, *args], timeout=timeout)
    assert res.returncode == 0, res.stdout + res.stderr
    assert "-> OK" in res.stdout, res.stdout
    return res.stdout


def test_default_config_equals_highway_env() -> None:
    from highway_env.envs.intersection_env import IntersectionEnv

    assert normalize(HighwaySim.default_config(ID)) == normalize(IntersectionEnv.default_config())
    sim = HighwaySim(ID)
    assert sim.observation_shape == (15, 7)
    assert sim.n_actions == 3


def test_exact_tier_random_and_crash_heavy_actions() -> None:
    out = _cli("--episodes", "5", "--tier", "exact", "--policy", "mixed", "--seed", "40")
    assert "episodes=5" in out and "mismatched_episodes=0" in out


def test_exact_tier_from_mid_episode_copies() -> None:
    out = _cli("--episodes", "3", "--tier", "exact", "--from-state", "--seed", "300")
    assert "episodes=3" in out and "mismatched_episodes=0" in out


def test_reset_tier_initial_scenes_bitwise() -> None:
    out = _cli("--episodes", "150", "--tier", "reset", "--seed", "7000")
    assert "episodes=150" in out and "mismatched_episodes=0" in out


def test_default_tier() -> None:
    env = {k: v for k, v in os.environ.items() if k != "NPY_DISABLE_CPU_FEATURES"}
    res = subprocess.run(
        [sys.executable, "-m", "rad_wrappers.highway.compare", "--env", ID, "--episodes", "2", "--tier", "default"],
        env=env,
        capture_output=True,
        text=True,
        timeout=240,
        check=False,
    )
    assert res.returncode == 0 and "-> OK" in res.stdout, res.stdout + res.stderr
    assert "same_termination_and_length=2/2" in res.stdout


_TO_HIGHWAY_ENV = """
import numpy as np, gymnasium as gym, highway_env
from rad_wrappers.highway.env import TwinEnv
from rad_wrappers.highway.state import export_state, states_equal, to_highway_env
hw = gym.make("intersection-v0")
hw.reset(seed=0)
steps = yielding = 0
for ep in range(4):
    twin = TwinEnv("intersection-v0")
    twin.reset(seed=900 + ep)
    rng = np.random.default_rng(ep)
    done = False
    for _ in range(12):  # play on until some vehicle yields
        _, _, te, tr, _ = twin.step(int(rng.integers(3)))
        done = te or tr
        if done or twin.get_state()["regulation"]["yielding"]:
            break
    if done:
        continue
    yielding += bool(twin.get_state()["regulation"]["yielding"])
    env = to_highway_env(twin, hw)
    while True:
        a = int(rng.integers(3))
        o1, r1, t1, u1, _ = env.step(a)
        o2, r2, t2, u2, _ = twin.step(a)
        steps += 1
        assert np.array_equal(o1.view(np.uint32), o2.view(np.uint32)) and r1 == r2 and (t1, u1) == (t2, u2), ep
        assert states_equal(export_state(env), twin.get_state()), ep
        if t1 or u1:
            break
print("OK", steps, yielding)
"""


def test_twin_state_copied_into_highway_env_continues_bit_for_bit() -> None:
    """to_highway_env mid-episode, with yielding vehicles: highway-env then steps as the twin."""
    env = {**os.environ, **cmp.EXACT_ENV}
    res = subprocess.run(
        [sys.executable, "-c", _TO_HIGHWAY_ENV], env=env, capture_output=True, text=True, timeout=240, check=False
    )
    assert res.returncode == 0, res.stdout + res.stderr
    _, steps, yielding = res.stdout.split()[-3:]
    assert int(steps) > 0 and int(yielding) > 0, res.stdout


def test_state_round_trip_and_snapshot_continue_identically() -> None:
    a = HighwaySim(ID)
    a.reset(11)
    rng = np.random.default_rng(3)
    for _ in range(3):
        a.step(int(rng.integers(3)))
    st = a.get_state()
    assert set(st["regulation"]) == {"steps", "yielding"}
    assert st["regulation"]["steps"] == 45 + 3 * 15  # warm-up frames, then 15 per step
    b = HighwaySim(ID)
    b.reset(0)
    b.set_state(st)
    snap = a.snapshot()
    for _ in range(4):
        act = int(rng.integers(3))
        oa, ra, ta, ua, ia = a.step(act)
        ob, rb, tb, ub, ib = b.step(act)
        assert np.array_equal(oa, ob) and ra == rb and (ta, ua) == (tb, ub) and ia == ib
        if ta or ua:
            break
    assert states_equal(a.get_state(), b.get_state())
    a.restore(snap)
    assert states_equal(a.get_state(), st)


def test_idm_class_constants_are_per_env() -> None:
    idm = HighwaySim(ID).get_state()["idm"]
    assert (idm["DISTANCE_WANTED"], idm["COMFORT_ACC_MAX"], idm["COMFORT_ACC_MIN"]) == (7, 6, -3)
    other = HighwaySim("highway-fast-v0").get_state()["idm"]
    assert (other["DISTANCE_WANTED"], other["COMFORT_ACC_MAX"], other["COMFORT_ACC_MIN"]) == (10, 3, -5)


def test_info_keys_and_rewards() -> None:
    sim = HighwaySim(ID)
    _, info = sim.reset(5)
    assert set(info["rewards"]) == {"collision_reward", "high_speed_reward", "arrived_reward", "on_road_reward"}
    _, r, _, _, info = sim.step(1)
    assert info["agents_rewards"] == [r]
    assert info["agents_terminated"] == [bool(info["crashed"] or info["rewards"]["arrived_reward"])]


def test_config_errors_name_the_key() -> None:
    with pytest.raises(UnsupportedConfigError) as e:
        HighwaySim(ID, {"simulation_frequency": 1})
    assert e.value.arg == "simulation_frequency"
    with pytest.raises(UnsupportedConfigError) as e:
        HighwaySim(ID, {"destination": 3})
    assert e.value.arg == "destination"
    with pytest.raises(UnsupportedConfigError) as e:
        HighwaySim(ID, {"lanes_count": 2})
    assert e.value.arg == "lanes_count"
    st = HighwaySim(ID).get_state()
    del st["regulation"]
    with pytest.raises(InvalidArgumentError) as e2:
        HighwaySim(ID).set_state(st)
    assert e2.value.arg == "state.regulation"
