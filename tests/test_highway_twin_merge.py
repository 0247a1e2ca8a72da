"""The Rust twin of merge-v0 (highway-env's ``MergeEnv``) against highway-env, bit for bit.

The comparisons run in child processes with numpy's AVX-512 kernels off (``compare.EXACT_ENV``), so
that numpy's transcendental functions are libm's, as Rust's are: the compare CLI
(``python -m rad_wrappers.highway.compare --env merge-v0``) for whole episodes, and one child for the
reset tier, mid-episode copies, config variants and a scripted crash into the ramp's obstacle.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
import textwrap
import warnings
from typing import Any

import pytest

from rad_wrappers.highway.compare import EXACT_ENV, run_subprocess
from rad_wrappers.highway.state import normalize


def compare(*args: str) -> str:
    """Runs the compare CLI on merge-v0 and returns its summary; fails on a mismatch."""
    proc = run_subprocess(["--env", "merge-v0", *args], timeout=300)
    assert proc.returncode == 0, proc.stdout + proc.stderr
    assert "-> OK" in proc.stdout and "mismatched_episodes=0" in proc.stdout, proc.stdout
    return proc.stdout


def test_default_config_equals_merge_env() -> None:
    from highway_env.envs.merge_env import MergeEnv

    from rad_wrappers._core import HighwaySim

    assert normalize(HighwaySim.default_config("merge-v0")) == normalize(MergeEnv.default_config())
    sim = HighwaySim("merge-v0")
    assert sim.observation_shape == (5, 5) and sim.n_actions == 5


def test_episodes_are_highway_envs_bit_for_bit() -> None:
    # observation, reward (with the merging-speed penalty and the lane-change cost), termination,
    # info and every vehicle's and object's state on every step; random and crash-heavy actions
    out = compare("--tier", "exact", "--episodes", "30", "--policy", "mixed")
    steps = int(out.split("steps=")[1].split()[0])
    assert steps > 30 * 3


# One child process (numpy's AVX-512 kernels off) for the other comparisons: the reset tier,
# mid-episode copies, config variants and a scripted crash into the obstacle.
CHILD = textwrap.dedent(
    """
    import json, warnings
    warnings.simplefilter("ignore")
    import numpy as np
    import rad_wrappers.highway as H
    from rad_wrappers.highway.compare import compare
    from rad_wrappers.highway.state import export_state, states_equal, to_highway_env

    out = {}
    def run(name, **kw):
        rep = compare("merge-v0", **kw)
        out[name] = {"ok": rep.ok, "episodes": rep.episodes, "steps": rep.steps, "first": rep.first_divergence}

    run("reset", episodes=300, tier="reset", seed=5000)
    run("from_state", episodes=8, tier="exact", seed=200, from_state=True)
    configs = json.loads(CONFIGS)
    for k, cfg in enumerate(configs):
        run(f"config{k}", episodes=2, tier="exact", seed=300 + 10 * k, config=cfg)

    # the ego put on the merging lane drives into the obstacle
    twin = H.TwinEnv("merge-v0")
    twin.reset(seed=3)
    st = twin.get_state()
    ego = st["vehicles"][st["controlled"][0]]
    ego.update(position=[240.0, 8.0], lane_index=["b", "c", 2], target_lane_index=["b", "c", 2])
    twin.set_state(st)
    env = to_highway_env(twin)
    same = [states_equal(export_state(env), twin.get_state())]
    for t in range(10):
        o1, r1, te1, tr1, i1 = env.step(1)
        o2, r2, te2, tr2, i2 = twin.step(1)
        same.append(bool(np.array_equal(o1.view(np.uint32), o2.view(np.uint32))) and (r1, te1, tr1) == (r2, te2, tr2))
        same.append(states_equal(export_state(env), twin.get_state()))
        if te1:
            break
    out["obstacle"] = {
        "same": same,
        "steps": t + 1,
        "crashed": [bool(i1["crashed"]), bool(env.unwrapped.road.objects[0].crashed), twin.get_state()["objects"][0]["crashed"]],
    }
    print("RESULT", json.dumps(out))
    """
)

CONFIGS = [
    # obstacles out of the observation
    {"observation": {"type": "Kinematics", "include_obstacles": False, "vehicles_count": 6}},
    # the obstacle's heading (NaN: RoadObject.to_dict has none) in an absolute, raw observation
    {
        "observation": {
            "type": "Kinematics",
            "features": ["presence", "x", "y", "vx", "vy", "heading", "cos_h", "sin_h"],
            "absolute": True,
            "normalize": False,
        }
    },
    # longitudinal-only actions: action 0 (SLOWER) and 2 (FASTER) count as lane changes, as in highway-env
    {"action": {"type": "DiscreteMetaAction", "lateral": False}, "lane_change_reward": -0.3},
    {"merging_speed_reward": -2, "reward_speed_range": [15, 35], "simulation_frequency": 10},
]


@pytest.fixture(scope="module")
def child() -> dict[str, Any]:
    env = {**os.environ, **EXACT_ENV}
    code = f"CONFIGS = {json.dumps(json.dumps(CONFIGS))}\n" + CHILD
    proc = subprocess.run([sys.executable, "-c", code], env=env, capture_output=True, text=True, timeout=300, check=False)
    assert proc.returncode == 0, proc.stdout + proc.stderr
    line = next(ln for ln in proc.stdout.splitlines() if ln.startswith("RESULT "))
    result: dict[str, Any] = json.loads(line[len("RESULT ") :])
    return result


def test_reset_scenes_are_highway_envs(child: dict[str, Any]) -> None:
    # vehicles (the three draws of each highway vehicle, the merging vehicle, the MDP ego), the
    # obstacle at the end of the merging lane, and the generator state after the draws
    assert child["reset"]["ok"] and child["reset"]["episodes"] == 300, child["reset"]


def test_mid_episode_copies_continue_bit_for_bit(child: dict[str, Any]) -> None:
    assert child["from_state"]["ok"] and child["from_state"]["steps"] > 0, child["from_state"]


def test_config_variants_are_highway_envs(child: dict[str, Any]) -> None:
    for k in range(len(CONFIGS)):
        r = child[f"config{k}"]
        assert r["ok"] and r["steps"] > 2, (CONFIGS[k], r)


def test_obstacle_crash_is_highway_envs(child: dict[str, Any]) -> None:
    # the same impact, crash, observation, reward and state on both sides
    r = child["obstacle"]
    assert all(r["same"]) and r["crashed"] == [True, True, True] and r["steps"] > 1, r


def test_merge_scene_layout() -> None:
    from rad_wrappers._core import HighwaySim

    sim = HighwaySim("merge-v0")
    sim.reset(seed=0)
    st = sim.get_state()
    (obstacle,) = st["objects"]
    assert obstacle["class"] == "Obstacle" and obstacle["lane_index"] == ["b", "c", 2]
    assert obstacle["position"] == pytest.approx([310.0, 8.0], abs=1e-9)
    classes = [v["class"] for v in st["vehicles"]]
    assert classes == ["MDPVehicle"] + ["IDMVehicle"] * 4 and st["controlled"] == [0]
    assert st["vehicles"][-1]["lane_index"] == ["j", "k", 0] and st["vehicles"][-1]["target_speed"] == 30.0
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        _, reward, terminated, truncated, info = sim.step(0)
    assert set(info["rewards"]) == {
        "collision_reward",
        "right_lane_reward",
        "high_speed_reward",
        "lane_change_reward",
        "merging_speed_reward",
    }
    assert info["rewards"]["lane_change_reward"] == 1.0 and not truncated
