"""HighwayReward against hand computation and against the real highway-env rewards."""

from __future__ import annotations

import gymnasium as gym
import highway_env  # noqa: F401  (registers the envs)
import numpy as np
import pytest

from rad_wrappers.error import InvalidArgumentError, OracleError, ShapeError
from rad_wrappers.oracles import HighwayReward, measure_fidelity
from rad_wrappers.oracles.highway import _exit_zones

LANE_LEFT, IDLE, LANE_RIGHT, FASTER, SLOWER = range(5)


@pytest.fixture(autouse=True)
def _stock_idm_vehicles():
    """IntersectionEnv sets IDMVehicle's class attributes on reset; restore them so results do not depend on test order."""
    from highway_env.vehicle.behavior import IDMVehicle

    names = ("DISTANCE_WANTED", "COMFORT_ACC_MAX", "COMFORT_ACC_MIN")
    saved = {n: getattr(IDMVehicle, n) for n in names}
    yield
    for n, v in saved.items():
        setattr(IDMVehicle, n, v)


@pytest.fixture(scope="module")
def highway() -> gym.Env:
    env = gym.make("highway-fast-v0")
    env.reset(seed=0)
    return env


def _row(x: float, y: float, vx: float, vy: float = 0.0) -> list[float]:
    """A present vehicle row of highway-fast's normalised [presence, x, y, vx, vy]."""
    return [1.0, x / 200.0, y / 12.0, vx / 80.0, vy / 80.0]


def _obs(ego: list[float], *others: list[float]) -> np.ndarray:
    rows = [ego, *others] + [[0.0] * 5] * (4 - len(others))
    return np.asarray(rows, dtype=np.float32)


def _expected(cfg: dict, collision: float, lane: float, speed: float) -> float:
    """HighwayEnv._reward by hand, normalised."""
    r = cfg["collision_reward"] * collision + cfg["right_lane_reward"] * lane + cfg["high_speed_reward"] * speed
    lo, hi = cfg["collision_reward"], cfg["high_speed_reward"] + cfg["right_lane_reward"]
    return (r - lo) / (hi - lo)


def test_speed_term_by_hand(highway: gym.Env) -> None:
    oracle = HighwayReward(highway)
    obs = np.stack([_obs(_row(100, 4, 25))] * 3)
    t = oracle.terms(obs, np.array([IDLE, FASTER, SLOWER]))
    # IDLE holds the target 25 m/s: (25 - 20) / (30 - 20).
    assert t["high_speed"][0] == pytest.approx(0.5)
    # FASTER targets 30 m/s; 5 frames of dt = 0.2 s with TAU_ACC = 0.6 s close all but (2/3)^5 of the gap.
    assert t["high_speed"][1] == pytest.approx((30 - 5 * (2 / 3) ** 5 - 20) / 10)
    # SLOWER targets 20 m/s.
    assert t["high_speed"][2] == pytest.approx((20 + 5 * (2 / 3) ** 5 - 20) / 10)
    # Forward speed: at heading 0.2 rad the speed (26 m/s, relaxing toward 25) scores times cos(heading).
    v, h = 26.0, 0.2
    tilted = _obs(_row(100, 4, v * np.cos(h), v * np.sin(h)))
    forward = (25 + (v - 25) * (2 / 3) ** 5) * np.cos(h)
    assert oracle.terms(tilted[None], np.array([IDLE]))["high_speed"][0] == pytest.approx((forward - 20) / 10)


def test_lane_term_by_hand(highway: gym.Env) -> None:
    oracle = HighwayReward(highway)
    cfg = highway.unwrapped.config
    assert cfg["lanes_count"] == 3
    obs = np.stack([_obs(_row(100, y, 25)) for y in (0, 4, 8, 8, 0)])
    acts = np.array([IDLE, IDLE, IDLE, LANE_RIGHT, LANE_LEFT])
    lane = oracle.terms(obs, acts)["right_lane"]
    # lane / (lanes - 1); the action's target lane, clamped to the road.
    np.testing.assert_allclose(lane, [0.0, 0.5, 1.0, 1.0, 0.0])
    r = oracle(obs, acts)
    np.testing.assert_allclose(r, [_expected(cfg, 0, lv, 0.5) for lv in lane])


def test_collision_by_overlap(highway: gym.Env) -> None:
    oracle = HighwayReward(highway)
    cfg = highway.unwrapped.config
    ego = _row(100, 4, 25)
    cases = {
        "4 m ahead, same lane": (_row(4, 0, 0), 1.0),
        "4 m ahead, next lane": (_row(4, 4, 0), 0.0),
        "6 m ahead, same speed": (_row(6, 0, 0), 0.0),
        "1.5 m beside, overlapping": (_row(0, 1.5, 0), 1.0),
        "15 m ahead, standing (closing at 25 m/s)": (_row(15, 0, -25), 1.0),
        "15 m ahead, 5 m/s slower": (_row(15, 0, -5), 0.0),
    }
    obs = np.stack([_obs(ego, other) for other, _ in cases.values()])
    got = oracle.terms(obs, np.full(len(cases), IDLE))["collision"]
    np.testing.assert_array_equal(got, [c for _, c in cases.values()], err_msg=str(list(cases)))
    # A padding row (presence 0) at the ego's own position is no vehicle.
    pad = _obs(ego, [0.0, 0.0, 0.0, 0.0, 0.0])
    assert oracle.terms(pad[None], np.array([IDLE]))["collision"][0] == 0.0
    # The collision reward enters the normalised sum.
    r = oracle(obs[:1], np.array([IDLE]))
    assert r[0] == pytest.approx(_expected(cfg, 1.0, 0.5, 0.5))


def test_real_observation_is_denormalised(highway: gym.Env) -> None:
    obs, _ = highway.reset(seed=3)
    ego = highway.unwrapped.vehicle
    t = HighwayReward(highway).terms(obs[None], np.array([IDLE]))
    assert t["right_lane"][0] == pytest.approx(ego.target_lane_index[2] / 2)
    assert t["collision"][0] == 0.0
    speed = np.clip((ego.speed * np.cos(ego.heading) - 20) / 10, 0, 1)
    assert t["high_speed"][0] == pytest.approx(speed, abs=0.15)


def test_intersection_exit_lanes_match_the_road() -> None:
    env = gym.make("intersection-v0")
    env.reset(seed=0)
    net = env.unwrapped.road.network
    lanes = [net.graph[f][t][0] for f in net.graph for t in net.graph[f] if "il" in f and "o" in t]
    assert len(lanes) == 4
    zones = {(round(z[0], 6), round(z[1], 6), round(z[2], 6), round(z[3], 6)) for z in _exit_zones()}
    road = {(round(lane.start[0], 6), round(lane.start[1], 6), round(lane.direction[0], 6), round(lane.direction[1], 6)) for lane in lanes}
    assert zones == road


# Thresholds sit below what was measured with these step counts and seed 0
# (correlation / mean abs error): highway-fast 0.880 / 0.021, merge 0.976 / 0.020,
# roundabout 0.478 / 0.073, intersection 0.743 / 0.201. The rollouts replay exactly
# in any process (measure_fidelity draws its actions through RandomActions).
@pytest.mark.parametrize(
    ("env_id", "steps", "min_corr", "max_mae"),
    [
        ("highway-fast-v0", 300, 0.85, 0.03),
        ("merge-v0", 300, 0.85, 0.045),
        ("roundabout-v0", 300, 0.3, 0.1),
        ("intersection-v0", 150, 0.6, 0.25),
    ],
)
def test_fidelity_on_rollouts(env_id: str, steps: int, min_corr: float, max_mae: float) -> None:
    env = gym.make(env_id)
    f = measure_fidelity(env, HighwayReward(env), steps=steps, seed=0)
    assert f.correlation >= min_corr, f
    assert f.mean_abs_error <= max_mae, f


@pytest.mark.parametrize("env_id", ["highway-v0", "highway-fast-v0", "merge-v0", "roundabout-v0", "intersection-v0"])
def test_supports_the_four_envs(env_id: str) -> None:
    assert HighwayReward.supports(gym.make(env_id))


def test_unservable_envs_raise_oracle_error() -> None:
    grid = gym.make("highway-fast-v0", config={"observation": {"type": "OccupancyGrid"}})
    continuous = gym.make("highway-fast-v0", config={"action": {"type": "ContinuousAction"}})
    for env, needle in [(grid, "Kinematics"), (continuous, "DiscreteMetaAction"), (gym.make("CartPole-v1"), "highway-env"), (gym.make("parking-v0"), "HighwayEnv")]:
        assert not HighwayReward.supports(env)
        with pytest.raises(OracleError, match=needle) as e:
            HighwayReward(env)
        assert e.value.arg == "env"
        assert isinstance(e.value, ValueError)


def test_bad_batches_raise_typed_errors(highway: gym.Env) -> None:
    oracle = HighwayReward(highway)
    obs = np.stack([_obs(_row(100, 4, 25))] * 2)
    with pytest.raises(ShapeError, match="observations"):
        oracle(np.zeros((2, 4, 5)), np.array([IDLE, IDLE]))
    with pytest.raises(ShapeError, match="actions"):
        oracle(obs, np.zeros((2, 3)))
    with pytest.raises(OracleError, match="one action per observation"):
        oracle(obs, np.array([IDLE]))
    for bad in (np.array([IDLE, 7]), np.array([1.5, 1.0]), np.array([-1, 0])):
        with pytest.raises(InvalidArgumentError, match="action") as e:
            oracle(obs, bad)
        assert e.value.arg == "actions"
    nan = obs.copy()
    nan[1, 0, 3] = np.nan
    with pytest.raises(InvalidArgumentError, match="non-finite") as e:
        oracle(nan, np.array([IDLE, IDLE]))
    assert e.value.arg == "obs"
    # Flattened observations are accepted too, and give the same rewards.
    np.testing.assert_array_equal(oracle(obs.reshape(2, -1), [IDLE, FASTER]), oracle(obs, [IDLE, FASTER]))
