"""The Rust highway twin against highway-env: exact, default and reset tiers on CI-sized subsets,
mid-episode copies, state round trips, snapshots and config errors.

The full counts run in one command each (docs/highway-twin.md), e.g.
``python -m rad_wrappers.highway.compare --env highway-fast-v0 --episodes 200 --tier exact``.
"""

from __future__ import annotations

import copy

import numpy as np
import pytest

pytest.importorskip("highway_env")

from rad_wrappers._core import HighwaySim, HighwayVecSim  # noqa: E402
from rad_wrappers.error import InvalidArgumentError, UnsupportedConfigError  # noqa: E402
from rad_wrappers.highway import compare as cmp  # noqa: E402
from rad_wrappers.highway.state import export_state, load_state, states_equal  # noqa: E402

IDS = ("highway-fast-v0", "highway-v0")


def _cli(*args: str, timeout: float = 240) -> str:
    res = cmp.run_subprocess(list(args), timeout=timeout)
    assert res.returncode == 0, res.stdout + res.stderr
    assert "-> OK" in res.stdout, res.stdout
    return res.stdout


def test_exact_tier_highway_fast_random_and_crash_mixes() -> None:
    out = _cli("--env", "highway-fast-v0", "--episodes", "8", "--tier", "exact", "--policy", "mixed")
    assert "episodes=8" in out and "mismatched_episodes=0" in out


def test_exact_tier_highway_v0_short_episodes() -> None:
    out = _cli("--env", "highway-v0", "--episodes", "2", "--tier", "exact", "--policy", "crash", "--max-steps", "8")
    assert "episodes=2" in out and "mismatched_episodes=0" in out


def test_exact_tier_from_mid_episode_copies() -> None:
    out = _cli("--env", "highway-fast-v0", "--episodes", "4", "--tier", "exact", "--from-state", "--seed", "100")
    assert "mismatched_episodes=0" in out


def test_reset_tier_initial_scenes_bitwise() -> None:
    out = _cli("--env", "highway-fast-v0", "--episodes", "300", "--tier", "reset", "--seed", "1000")
    assert "episodes=300" in out
    out = _cli("--env", "highway-v0", "--episodes", "60", "--tier", "reset", "--seed", "5000")
    assert "episodes=60" in out


def test_cli_refuses_exact_without_the_numpy_setting_and_reports_failures() -> None:
    import os
    import subprocess
    import sys

    env = {k: v for k, v in os.environ.items() if k != "NPY_DISABLE_CPU_FEATURES"}
    env["RAD_HIGHWAY_COMPARE_CHILD"] = "1"
    res = subprocess.run(
        [sys.executable, "-m", "rad_wrappers.highway.compare", "--tier", "exact", "--episodes", "1"],
        env=env,
        capture_output=True,
        text=True,
        timeout=120,
        check=False,
    )
    assert res.returncode == 2 and "NPY_DISABLE_CPU_FEATURES" in res.stderr
    bad = cmp.Report("highway-fast-v0", "exact", episodes=3, steps=10, mismatched_episodes=1, first_divergence="x")
    assert not bad.ok and "FAIL" in bad.summary() and "first divergence: x" in bad.summary()
    assert not cmp.Report("highway-fast-v0", "default", episodes=100, same_outcome=98).ok
    assert cmp.Report("highway-fast-v0", "default", episodes=100, same_outcome=99, max_obs_diff=1e-7).ok


def test_default_tier_in_process() -> None:
    rep = cmp.compare("highway-fast-v0", episodes=3, tier="default", seed=20, policy="random")
    assert rep.episodes == 3 and rep.steps > 0
    assert rep.max_obs_diff <= 1e-6
    assert rep.same_outcome == 3, rep.details


def test_plain_state_reproduces_highway_env_bit_for_bit() -> None:
    """The issue's claim: exporting the plain state and rebuilding a highway-env env from it
    continues highway-fast-v0 bit for bit (both in this process, so numpy's kernels agree)."""
    import gymnasium as gym

    a = gym.make("highway-fast-v0")
    b = gym.make("highway-fast-v0")
    a.reset(seed=3)
    b.reset(seed=99)
    rng = np.random.default_rng(0)
    for _ in range(4):
        a.step(int(rng.integers(5)))
    load_state(b, export_state(a))
    assert states_equal(export_state(a), export_state(b))
    for _ in range(8):
        act = int(rng.choice(5, p=[0.2, 0.05, 0.2, 0.5, 0.05]))
        o1, r1, t1, u1, i1 = a.step(act)
        o2, r2, t2, u2, i2 = b.step(act)
        assert np.array_equal(o1, o2) and r1 == r2 and (t1, u1) == (t2, u2)
        assert states_equal(export_state(a), export_state(b))
        if t1 or u1:
            break


def _play(sim: HighwaySim, actions: list[int]) -> list[tuple[bytes, float, bool, bool]]:
    out = []
    for a in actions:
        o, r, t, u, _ = sim.step(a)
        out.append((o.tobytes(), r, t, u))
        if t or u:
            break
    return out


@pytest.mark.parametrize("env_id", IDS)
def test_state_round_trip_continues_identically(env_id: str) -> None:
    a = HighwaySim(env_id)
    a.reset(7)
    _play(a, [3, 1, 0])
    state = a.get_state()
    b = HighwaySim(env_id)
    b.reset(123)
    b.set_state(copy.deepcopy(state))
    assert states_equal(b.get_state(), state)
    acts = [3, 2, 3, 0, 4, 1, 3, 3]
    assert _play(a, acts) == _play(b, acts)


def test_twin_state_through_highway_env_and_back() -> None:
    from rad_wrappers.highway.state import to_highway_env

    sim = HighwaySim("highway-fast-v0")
    sim.reset(11)
    _play(sim, [3, 0, 3])

    class _Holder:
        def get_state(self) -> dict:
            return sim.get_state()

    hw = to_highway_env(_Holder())
    assert states_equal(export_state(hw), sim.get_state())
    back = HighwaySim("highway-fast-v0")
    back.set_state(export_state(hw))
    assert states_equal(back.get_state(), sim.get_state())


def test_snapshot_restore_is_deterministic() -> None:
    sim = HighwaySim("highway-fast-v0", {"observation": {"type": "Kinematics", "order": "shuffled"}})
    sim.reset(5)
    _play(sim, [1, 3])
    snap = sim.snapshot()
    acts = [3, 0, 2, 3, 1, 4, 3]
    first = _play(sim, acts)
    sim.restore(snap)
    assert _play(sim, acts) == first
    assert snap.env_id == "highway-fast-v0"
    other = HighwaySim("highway-v0")
    with pytest.raises(InvalidArgumentError):
        other.restore(snap)


def test_seeded_resets_repeat_and_differ() -> None:
    sim = HighwaySim("highway-fast-v0")
    assert not sim.seeded
    o1, _ = sim.reset(2**70 + 3)
    assert sim.seeded
    o2, _ = sim.reset(2**70 + 3)
    o3, _ = sim.reset(4)
    assert np.array_equal(o1, o2) and not np.array_equal(o1, o3)
    assert o1.dtype == np.float32 and o1.shape == sim.observation_shape == (5, 5)


@pytest.mark.parametrize(
    ("env_id", "config", "arg"),
    [
        ("highway-fast-v0", {"not_a_key": 1}, "not_a_key"),
        ("highway-fast-v0", {"observation": {"type": "OccupancyGrid"}}, "observation.type"),
        ("highway-fast-v0", {"observation": {"type": "Kinematics", "grid_size": 3}}, "observation.grid_size"),
        ("highway-fast-v0", {"observation": {"type": "Kinematics", "features": ["x", "nope"]}}, "observation.features"),
        ("highway-v0", {"action": {"type": "ContinuousAction"}}, "action.type"),
        ("highway-v0", {"other_vehicles_type": "highway_env.vehicle.behavior.LinearVehicle"}, "other_vehicles_type"),
        ("highway-v0", {"manual_control": True}, "manual_control"),
        ("parking-v0", None, "env_id"),
    ],
)
def test_unsupported_config_names_the_key(env_id: str, config: dict | None, arg: str) -> None:
    with pytest.raises(UnsupportedConfigError) as e:
        HighwaySim(env_id, config)
    assert e.value.arg == arg


def test_render_keys_accepted_and_defaults_match_highway_env() -> None:
    from highway_env.envs.highway_env import HighwayEnv, HighwayEnvFast

    from rad_wrappers.highway.state import normalize

    assert HighwaySim.default_config("highway-v0") == normalize(HighwayEnv.default_config())
    assert HighwaySim.default_config("highway-fast-v0") == normalize(HighwayEnvFast.default_config())
    sim = HighwaySim("highway-fast-v0", {"screen_width": 300, "show_trajectories": True, "scaling": 3})
    assert sim.config["screen_width"] == 300 and sim.config["offscreen_rendering"] is True


def test_bad_arguments() -> None:
    sim = HighwaySim("highway-fast-v0")
    sim.reset(0)
    with pytest.raises(InvalidArgumentError) as e:
        sim.step(5)
    assert e.value.arg == "action"
    with pytest.raises(InvalidArgumentError):
        sim.reset(-1)
    with pytest.raises(InvalidArgumentError):
        sim.set_state({"env_id": "highway-v0"})
    state = sim.get_state()
    state["vehicles"][0]["lane_index"] = ["0", "9", 0]
    with pytest.raises(InvalidArgumentError):
        sim.set_state(state)


def test_vector_sim_matches_single_sims_and_autoresets() -> None:
    n = 3
    vec = HighwayVecSim("highway-fast-v0", None, n, threads=2)
    singles = [HighwaySim("highway-fast-v0") for _ in range(n)]
    obs, infos = vec.reset([10, 11, 12])
    for i, s in enumerate(singles):
        o, _ = s.reset(10 + i)
        assert np.array_equal(obs[i], o)
    assert list(infos["action"]) == [-1] * n
    done = [False] * n
    rng = np.random.default_rng(1)
    for _ in range(40):
        acts = rng.integers(0, 5, size=n)
        obs, rew, term, trunc, infos = vec.step(acts)
        for i, s in enumerate(singles):
            if done[i]:
                o, _ = s.reset(None)
                assert np.array_equal(obs[i], o) and rew[i] == 0.0 and not term[i] and not trunc[i]
                assert infos["action"][i] == -1
                done[i] = False
                continue
            o, r, t, u, info = s.step(int(acts[i]))
            assert np.array_equal(obs[i], o) and rew[i] == r and term[i] == t and trunc[i] == u
            assert infos["rewards"]["high_speed_reward"][i] == info["rewards"]["high_speed_reward"]
            done[i] = t or u
    assert states_equal(vec.get_state(1), singles[1].get_state())
