"""Gymnasium's and stable-baselines3's env checkers pass on CCERReward-wrapped real envs."""

from __future__ import annotations

import warnings

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env as gym_check_env
from stable_baselines3.common.env_checker import check_env as sb3_check_env

import rad_wrappers as rw


def _make(env_id: str) -> gym.Env:
    if env_id.startswith("highway"):
        import highway_env  # noqa: F401
    if env_id.startswith("ALE/"):
        import ale_py

        gym.register_envs(ale_py)
    return gym.make(env_id)


def _wrapped(env_id: str) -> rw.CCERReward:
    base = _make(env_id)
    return rw.CCERReward(base, rw.oracles.for_env(base, seed=0), eps=3 / 255, k=10, seed=0)


ENVS = ["Hopper-v5", "highway-fast-v0", "CartPole-v1", "ALE/Pong-v5"]
EXPECTED_ORACLE = {
    "Hopper-v5": "MujocoSimulationReward",
    "highway-fast-v0": "HighwaySimulationReward",
    "CartPole-v1": "LearnedRewardModel",
    "ALE/Pong-v5": "LearnedRewardModel",
}


def _checker_warnings(env: gym.Env) -> set[str]:
    """Runs both checkers (errors raise); returns the warnings they gave."""
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        gym_check_env(env, skip_render_check=True)
        sb3_check_env(env, warn=True, skip_render_check=True)
    # The checkers warn with UserWarning (other categories, e.g. a ResourceWarning from an earlier
    # test's garbage, are not theirs); that a wrapped env is not its unwrapped self is the point here.
    return {
        str(w.message)
        for w in caught
        if issubclass(w.category, UserWarning) and "different from the unwrapped" not in str(w.message)
    }


@pytest.mark.parametrize("env_id", ENVS)
def test_checkers_pass_on_wrapped_env(env_id: str) -> None:
    env = _wrapped(env_id)
    assert type(env.oracle).__name__ == EXPECTED_ORACLE[env_id]
    wrapped_warnings = _checker_warnings(env)
    env.close()
    bare = _make(env_id)
    bare_warnings = _checker_warnings(bare)
    bare.close()
    # The wrapper adds no warning of its own (the envs' own, e.g. infinite Box bounds, remain).
    assert wrapped_warnings <= bare_warnings, wrapped_warnings - bare_warnings


@pytest.mark.parametrize("env_id", ["Hopper-v5", "CartPole-v1"])
def test_make_from_spec_rebuilds_the_stack(env_id: str) -> None:
    env = _wrapped(env_id)
    rebuilt = gym.make(env.spec)
    assert isinstance(rebuilt, rw.CCERReward)
    assert type(rebuilt.oracle) is type(env.oracle) and rebuilt.sampler.seed == env.sampler.seed
    env.reset(seed=3)
    rebuilt.reset(seed=3)
    env.action_space.seed(1)
    for _ in range(5):
        a = env.action_space.sample()
        r1, r2 = env.step(a)[1], rebuilt.step(a)[1]
        assert r1 == r2
    env.close()
    rebuilt.close()


def test_info_keeps_the_env_signal_on_hopper() -> None:
    env = _wrapped("Hopper-v5")
    env.reset(seed=0)
    env.action_space.seed(0)
    raw = gym.make("Hopper-v5")
    raw.reset(seed=0)
    for _ in range(20):
        a = env.action_space.sample()
        _, regret, term, trunc, info = env.step(a)
        _, r, *_ = raw.step(a)
        assert info["env_reward"] == r
        assert regret == info["ccer_regret"] >= 0
        assert np.isfinite(info["neighbour_reward_min"])
        if term or trunc:
            break
