"""MujocoLocomotionReward against the real v5 envs: exact terms, rollout fidelity, bad input."""

from __future__ import annotations

from typing import Any

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.envs.mujoco.hopper_v5 import HopperEnv
from gymnasium.wrappers import RescaleAction

from rad_wrappers.error import InvalidArgumentError, OracleError, ShapeError
from rad_wrappers.oracles import MujocoLocomotionReward, measure_fidelity

ENVS = ["Hopper-v5", "Walker2d-v5", "HalfCheetah-v5", "Ant-v5"]

# Measured with seed 0 over 1000 random-action steps (see docs/oracles-mujoco.md):
# correlation 0.906 / 0.917 / 0.619 / 0.964 and mean abs error 0.083 / 0.147 / 0.472 / 0.169.
FIDELITY_FLOOR = {
    "Hopper-v5": (0.85, 0.15),
    "Walker2d-v5": (0.85, 0.25),
    "HalfCheetah-v5": (0.50, 0.60),
    "Ant-v5": (0.90, 0.30),
}


def _make(env_id: str, **kwargs: Any) -> gym.Env:
    return gym.make(env_id, **kwargs)


# --- exact terms -------------------------------------------------------------


def test_hopper_constructed_observation_by_hand() -> None:
    oracle = MujocoLocomotionReward(_make("Hopper-v5"))
    # [z, angle, thigh, leg, foot, vx, vz, vangle, vthigh, vleg, vfoot]
    obs = np.array([[1.25, 0.05, 0.1, -0.1, 0.05, 0.5, 0.0, 0.3, -0.2, 0.1, 0.0]])
    act = np.array([[0.5, -1.0, 0.2]])
    terms = oracle.terms(obs, act)
    assert terms["reward_ctrl"][0] == pytest.approx(-1e-3 * (0.25 + 1.0 + 0.04), abs=1e-15)
    assert terms["reward_survive"][0] == 1.0
    assert terms["reward_forward"][0] == 0.5
    assert oracle(obs, act)[0] == pytest.approx(0.5 + 1.0 - 0.00129, abs=1e-12)
    fallen = obs.copy()
    fallen[0, 0] = 0.7  # the open lower bound of healthy_z_range: unhealthy
    assert oracle(fallen, act)[0] == pytest.approx(0.5 - 0.00129, abs=1e-12)


def test_non_default_weights_are_read_from_the_env() -> None:
    env = _make("Walker2d-v5", forward_reward_weight=2.0, ctrl_cost_weight=0.01, healthy_reward=5.0, healthy_z_range=(0.8, 1.5))
    oracle = MujocoLocomotionReward(env)
    obs = np.zeros((2, 17))
    obs[:, 0] = [1.3, 1.6]  # z: healthy, then above the custom upper bound 1.5
    obs[:, 8] = -0.75  # qvel[0]
    act = np.ones((2, 6))
    np.testing.assert_allclose(oracle(obs, act), [2 * -0.75 + 5 - 0.06, 2 * -0.75 - 0.06], rtol=0, atol=1e-12)


def test_ant_contact_cost_clips_observed_forces() -> None:
    oracle = MujocoLocomotionReward(_make("Ant-v5", contact_force_range=(-0.5, 0.5)))
    obs = np.zeros((1, 105))
    obs[0, 0] = 0.6  # z in [0.2, 1.0]
    obs[0, 27:30] = [3.0, -0.25, -2.0]  # clipped to 0.5, -0.25, -0.5
    terms = oracle.terms(obs, np.zeros((1, 8)))
    assert terms["reward_contact"][0] == pytest.approx(-5e-4 * (0.25 + 0.0625 + 0.25), abs=1e-15)
    assert terms["reward_survive"][0] == 1.0


@pytest.mark.parametrize("env_id", ENVS)
@pytest.mark.parametrize("exclude", [True, False])
def test_terms_match_env_info_on_the_post_step_state(env_id: str, exclude: bool) -> None:
    """ctrl, healthy and contact terms are exact: judged on the state after the step they equal the env's."""
    env = _make(env_id, exclude_current_positions_from_observation=exclude)
    oracle = MujocoLocomotionReward(env)
    assert (oracle.obs_dim,) == env.observation_space.shape
    env.action_space.seed(1)
    env.reset(seed=1)
    unhealthy = 0
    for _ in range(150):
        action = env.action_space.sample().astype(np.float64)  # float64: the env's own cost is then exact too
        next_obs, _, terminated, truncated, info = env.step(action)
        terms = oracle.terms(next_obs[None], action[None])
        assert set(terms) == {k for k in info if k.startswith("reward_")}
        assert terms["reward_ctrl"][0] == pytest.approx(info["reward_ctrl"], rel=1e-12, abs=1e-15)
        if "reward_survive" in terms:
            assert terms["reward_survive"][0] == info["reward_survive"]
            unhealthy += info["reward_survive"] == 0
        if "reward_contact" in terms:
            assert terms["reward_contact"][0] == pytest.approx(info["reward_contact"], rel=1e-12, abs=1e-15)
        if terminated or truncated:
            env.reset()
    if env_id in ("Hopper-v5", "Walker2d-v5"):
        assert unhealthy > 0, "the rollout should reach unhealthy states so the healthy check is exercised"


# --- fidelity on rollouts ----------------------------------------------------


@pytest.mark.parametrize("env_id", ENVS)
def test_fidelity_on_random_rollouts(env_id: str) -> None:
    env = _make(env_id)
    fid = measure_fidelity(env, MujocoLocomotionReward(env), steps=1000, seed=0)
    min_corr, max_mae = FIDELITY_FLOOR[env_id]
    assert fid.correlation > min_corr, fid
    assert fid.mean_abs_error < max_mae, fid


def test_forward_term_tracks_the_env_velocity() -> None:
    """The approximate term alone: observed qvel[0] against the displacement over the step (Hopper, dt = 0.008)."""
    env = _make("Hopper-v5")
    oracle = MujocoLocomotionReward(env)
    env.action_space.seed(0)
    obs, _ = env.reset(seed=0)
    pairs = []
    for _ in range(500):
        action = env.action_space.sample()
        next_obs, _, terminated, truncated, info = env.step(action)
        pairs.append((info["reward_forward"], oracle.terms(obs[None], action[None])["reward_forward"][0]))
        obs = env.reset()[0] if terminated or truncated else next_obs
    env_fwd, orc_fwd = np.asarray(pairs).T
    assert np.corrcoef(env_fwd, orc_fwd)[0, 1] > 0.98  # measured 0.995


# --- bad input ---------------------------------------------------------------


def test_wrong_widths_and_values_raise_typed_errors() -> None:
    oracle = MujocoLocomotionReward(_make("Hopper-v5"))
    with pytest.raises(ShapeError) as e:
        oracle(np.zeros((2, 12)), np.zeros((2, 3)))
    assert e.value.arg == "obs" and "[M, 11]" in str(e.value)
    with pytest.raises(ShapeError) as e:
        oracle(np.zeros((2, 11)), np.zeros((2, 4)))
    assert e.value.arg == "actions"
    with pytest.raises(ShapeError) as e:
        oracle.rewards(np.zeros(11), np.zeros(3))
    assert e.value.arg == "observations"
    with pytest.raises(OracleError):
        oracle(np.zeros((2, 11)), np.zeros((3, 3)))
    bad = np.zeros((2, 11))
    bad[1, 5] = np.nan
    with pytest.raises(InvalidArgumentError, match="row 1, feature 5"):
        oracle(bad, np.zeros((2, 3)))


class _MyHopper(HopperEnv):
    pass


@pytest.mark.parametrize(
    ("make", "match"),
    [
        (lambda: gym.make("CartPole-v1"), "serves only"),
        (lambda: gym.make("Humanoid-v5"), "serves only"),
        (lambda: gym.make("Hopper-v4"), r"gym.make\('Hopper-v5'\)"),
        (lambda: _MyHopper(), "subclass"),
        (lambda: RescaleAction(gym.make("Hopper-v5"), np.zeros(3, np.float32), np.ones(3, np.float32)), "action_space"),
        (lambda: gym.make("Ant-v5", include_cfrc_ext_in_observation=False), "include_cfrc_ext_in_observation=True"),
        (lambda: gym.make("Ant-v5", main_body=2), "main_body"),
        (lambda: object(), "gymnasium env"),
    ],
)
@pytest.mark.filterwarnings("ignore::DeprecationWarning")
def test_unsupported_envs_raise_oracle_error(make: object, match: str) -> None:
    env = make()  # type: ignore[operator]
    assert not MujocoLocomotionReward.supports(env)
    with pytest.raises(OracleError, match=match):
        MujocoLocomotionReward(env)


@pytest.mark.parametrize("env_id", ENVS)
def test_supports_the_four_v5_envs(env_id: str) -> None:
    assert MujocoLocomotionReward.supports(_make(env_id))
    assert env_id in MujocoLocomotionReward.supported_envs


def test_ant_without_contact_forces_is_served_when_their_weight_is_zero() -> None:
    env = _make("Ant-v5", include_cfrc_ext_in_observation=False, contact_cost_weight=0.0)
    oracle = MujocoLocomotionReward(env)
    assert oracle.obs_dim == 27
    assert env.observation_space.shape == (27,)
    obs, _ = env.reset(seed=0)
    action = np.zeros((1, 8))
    assert oracle.terms(obs[None], action)["reward_contact"][0] == 0.0
