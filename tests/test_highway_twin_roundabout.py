"""The Rust twin of roundabout-v0 (highway-env's ``RoundaboutEnv``) against highway-env, bit for bit.

The comparisons run in child processes through ``python -m rad_wrappers.highway.compare``, with
numpy's AVX-512 kernels off (``compare.EXACT_ENV``) so that numpy's transcendental functions are
libm's, as Rust's are. Roundabout exercises what the highway envs do not: circular and sine
lanes, planned routes (``plan_route_to``, ``next_lane`` following them, MOBIL's route branch) and
the absolute, range-normalised observation.
"""

from __future__ import annotations

import json
import warnings

from rad_wrappers.highway.compare import run_subprocess
from rad_wrappers.highway.state import normalize


def compare(*args: str) -> str:
    """Runs the compare CLI on roundabout-v0 and returns its summary; fails on a mismatch."""
    proc = run_subprocess(["--env", "roundabout-v0", *args], timeout=300)
    assert proc.returncode == 0, proc.stdout + proc.stderr
    assert "-> OK" in proc.stdout and "mismatched_episodes=0" in proc.stdout, proc.stdout
    return proc.stdout


def steps_of(out: str) -> int:
    return int(out.split("steps=")[1].split()[0])


def test_default_config_equals_roundabout_env() -> None:
    from highway_env.envs.roundabout_env import RoundaboutEnv

    from rad_wrappers._core import HighwaySim

    assert normalize(HighwaySim.default_config("roundabout-v0")) == normalize(RoundaboutEnv.default_config())
    sim = HighwaySim("roundabout-v0")
    assert sim.observation_shape == (5, 5) and sim.n_actions == 5


def test_reset_scenes_are_highway_envs() -> None:
    # the ego on the south entry with its route to the north exit, the four IDM vehicles (two
    # normal() draws each, the destination choice, the route, randomize_behavior's uniform) and
    # the generator state after the draws
    out = compare("--tier", "reset", "--episodes", "200", "--seed", "7000")
    assert "episodes=200" in out


def test_episodes_are_highway_envs_bit_for_bit() -> None:
    # observation, reward, termination, info and every vehicle's state (routes included) on every
    # step; the mixed policy alternates uniform and crash-heavy episodes
    out = compare("--tier", "exact", "--episodes", "12", "--policy", "mixed", "--seed", "300")
    assert "episodes=12" in out and steps_of(out) > 12 * 4


def test_mid_episode_copies_continue_bit_for_bit() -> None:
    compare("--tier", "exact", "--episodes", "4", "--from-state", "--seed", "40")


def test_config_variants_are_highway_envs() -> None:
    # a fixed (negative-indexed) destination for the incoming vehicle, other reward weights without
    # normalisation, five target speeds, and the route-dependent features (cos_d, sin_d) with lane
    # offsets in ego-relative coordinates
    config = {
        "incoming_vehicle_destination": -1,
        "normalize_reward": False,
        "on_road_reward": 0.5,
        "lane_change_reward": -0.2,
        "action": {"type": "DiscreteMetaAction", "target_speeds": [0, 4, 8, 12, 16]},
        "observation": {
            "type": "Kinematics",
            "vehicles_count": 6,
            "features": ["presence", "x", "y", "vx", "vy", "cos_h", "sin_h", "cos_d", "sin_d", "long_off", "lat_off", "ang_off"],
        },
    }
    compare("--tier", "exact", "--episodes", "3", "--policy", "mixed", "--seed", "11", "--config", json.dumps(config))


def test_roundabout_scene_layout() -> None:
    from rad_wrappers._core import HighwaySim

    sim = HighwaySim("roundabout-v0", {"incoming_vehicle_destination": 0})
    sim.reset(seed=0)
    st = sim.get_state()
    classes = [v["class"] for v in st["vehicles"]]
    assert classes == ["MDPVehicle"] + ["IDMVehicle"] * 4 and st["controlled"] == [0]
    ego = st["vehicles"][0]
    assert ego["lane_index"] == ["ser", "ses", 0] and ego["speed"] == 8.0 and ego["speed_index"] == 1
    assert [r[:2] for r in ego["route"]] == [["ser", "ses"], ["ses", "se"], ["se", "ex"], ["ex", "ee"], ["ee", "nx"], ["nx", "nxs"]]
    incoming = st["vehicles"][1]
    assert incoming["lane_index"] == ["we", "sx", 1] and incoming["route"][-1] == ["exs", "exr", None]
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        _, reward, terminated, truncated, info = sim.step(3)  # FASTER: speed index 2 of [0, 8, 16]
    assert set(info["rewards"]) == {"collision_reward", "high_speed_reward", "lane_change_reward", "on_road_reward"}
    assert info["rewards"]["high_speed_reward"] == 1.0 and info["rewards"]["lane_change_reward"] == 0.0
    # lmap(0.2, [-1, 0.2], [0, 1])
    assert reward == 1.0 and not terminated and not truncated
