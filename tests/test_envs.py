"""RiskyPathEnv and its exact dynamic-programming ground truth (rad_wrappers.envs)."""

from __future__ import annotations

import warnings

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env as gym_check_env
from stable_baselines3.common.env_checker import check_env

import rad_wrappers as rw
import rad_wrappers.envs as E
from rad_wrappers import error
from rad_wrappers.envs import KEEP_LANE, LANE_DOWN, LANE_UP, RiskyPathEnv

GAMMA = 0.99
TINY = ("...", "...", "FFF", "XXX")  # the default road, 3 columns long


def _exact(env: gym.Env) -> rw.oracles.CallableOracle:
    return rw.oracles.CallableOracle(env.unwrapped.reward_of, exact=True)


def test_gym_make_and_check_env() -> None:
    env = gym.make(E.RISKY_PATH_ID)
    assert isinstance(env.unwrapped, RiskyPathEnv)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        check_env(env.unwrapped)
        gym_check_env(gym.make(E.RISKY_PATH_ID).unwrapped, skip_render_check=True)


def test_dynamics_by_hand() -> None:
    env = RiskyPathEnv(road=TINY, start="entrance")
    obs, info = env.reset(seed=0)
    assert info["column"] == 0 and info["lane"] in (0, 1, 2)
    assert np.array_equal(obs, env.centre(info["lane"], 0))
    env.reset(seed=0)
    env._cell = (0, 0)  # top lane: steering up hits the barrier
    _, reward, terminated, _, info = env.step(LANE_UP)
    assert (info["lane"], info["column"], reward, terminated) == (0, 1, 0.5 - 2.0, False)
    _, reward, terminated, _, info = env.step(LANE_DOWN)  # last column: the end
    assert (info["lane"], info["column"], reward, terminated) == (1, 2, 0.5, True)
    env._cell = (2, 0)
    _, reward, terminated, _, info = env.step(LANE_DOWN)  # into the ditch
    assert (info["lane"], reward, terminated) == (3, -5.0, True)
    starts = {gym.make(E.RISKY_PATH_ID).reset(seed=s)[1]["lane"] for s in range(20)}
    assert starts == {0, 1, 2}  # "anywhere" starts on every safe lane, never in the ditch


def test_reward_of_is_the_env_reward_and_covers_the_whole_space() -> None:
    env = RiskyPathEnv()
    rng = np.random.default_rng(0)
    obs, _ = env.reset(seed=0)
    for _ in range(200):
        a = int(rng.integers(3))
        expected = env.reward_of(obs[None], np.array([a]))[0]
        obs, reward, terminated, truncated, _ = env.step(a)
        assert reward == expected
        if terminated or truncated:
            obs, _ = env.reset()
    # Any point of the Box (its bounds included) lies in one cell and has a reward.
    space = env.observation_space
    points = np.concatenate([rng.uniform(space.low, space.high, size=(500, 2)), space.low[None], space.high[None]])
    lanes, cols = env.cells_of(points)
    assert lanes.min() >= 0 and lanes.max() < env.lanes and cols.min() >= 0 and cols.max() < env.columns
    assert np.array_equal(env.cells_of(space.low[None]), (np.array([0]), np.array([0])))
    assert np.array_equal(env.cells_of(space.high[None]), (np.array([env.lanes - 1]), np.array([env.columns - 1])))
    assert np.isfinite(env.reward_of(points, rng.integers(3, size=len(points)))).all()


def test_tiny_road_by_hand() -> None:
    env = RiskyPathEnv(road=TINY)
    # R per lane (any column): the entered cell's reward, -2 more when the barrier clips the move.
    rewards = {0: [-1.5, 0.5, 0.5], 1: [0.5, 0.5, 1.0], 2: [0.5, 1.0, -5.0], 3: [1.0, -5.0, -7.0]}
    for lane, row in rewards.items():
        assert E.reward_table(env)[lane, 0].tolist() == row
    eps = 0.75  # the ball of a cell covers the lanes either side (clipped at the road's edges)
    regret = E.regret_table(env, eps)
    assert regret[0, 0].tolist() == [0.0, 0.0, 0.0]  # min over lanes 0-1 = own reward
    assert regret[1, 0].tolist() == [0.5 + 1.5, 0.0, 1.0 + 5.0]  # lane 0 bumps; lane 2 dives
    assert regret[2, 0].tolist() == [0.0, 1.0 + 5.0, -5.0 + 7.0]  # the ditch's point drives up to 1.0
    gamma = 0.5
    delta = E.ccer_q(env, eps, gamma)
    assert delta[2, 1].tolist() == regret[2, 1].tolist()  # last decision: δ = regret
    assert delta[2, 0].tolist() == [0.0 + gamma * 0.0, 6.0 + gamma * 0.0, 2.0]  # diving ends the episode
    q = E.nominal_q(env, gamma)
    assert q[2, 1].tolist() == [0.5, 1.0, -5.0]
    assert q[2, 0].tolist() == [0.5 + gamma * 1.0, 1.0 + gamma * 1.0, -5.0]
    assert q[0, 0].tolist() == [-1.5 + gamma * 0.5, 0.5 + gamma * 0.5, 0.5 + gamma * 1.0]
    # top lane: no regret anywhere, so ties go to the nominal value (down at column 0, keep at 1)
    assert E.ccer_optimal_actions(env, eps, gamma)[0, 1].tolist() == [True, True, True]
    assert E.ccer_optimal_policy(env, eps, gamma)[:3, :2].tolist() == [
        [LANE_DOWN, KEEP_LANE], [KEEP_LANE, KEEP_LANE], [LANE_UP, LANE_UP]
    ]
    # the nominal policy joins the fast lane from lane 1 (down) and keeps it: regret 6, then γ·6
    nominal = E.nominal_optimal_policy(env, gamma)
    assert nominal[1, 0] == LANE_DOWN and nominal[2, 1] == KEEP_LANE
    assert E.policy_ccer(env, nominal, eps, gamma)[1, 0] == pytest.approx(6.0 + gamma * 6.0)
    # last column and ditch: no decisions, zeros
    assert not delta[:, 2].any() and not delta[3].any() and not env.decision_cells()[3].any()


def test_a_ball_inside_its_cell_has_no_regret() -> None:
    env = RiskyPathEnv()
    assert not E.regret_table(env, 0.4).any()
    assert not E.ccer_q(env, 0.4, GAMMA).any()
    assert E.regret_table(env, env.design_eps).max() == pytest.approx(6.0)


def test_ccer_optimal_and_nominal_differ_in_the_documented_way() -> None:
    env = RiskyPathEnv()
    eps = env.design_eps
    nominal = E.nominal_optimal_policy(env, GAMMA)
    safe = E.ccer_optimal_policy(env, eps, GAMMA)
    acting = slice(0, env.columns - 1)
    assert (nominal[2, acting] == KEEP_LANE).all()  # nominal: stay in the fast lane beside the ditch
    assert (nominal[1, acting] == LANE_DOWN).all()  # ... and join it from the road
    assert (safe[2, acting] == LANE_UP).all()  # CCER: leave the fast lane
    assert (safe[1, acting] == KEEP_LANE).all()  # ... and keep to the road
    assert E.ccer_optimal_actions(env, eps, GAMMA)[2, acting].sum(axis=-1).tolist() == [1] * 9  # uniquely


def test_policy_evaluation_orders_the_two_policies() -> None:
    env = RiskyPathEnv()
    eps = env.design_eps
    nominal = E.nominal_optimal_policy(env, GAMMA)
    safe = E.ccer_optimal_policy(env, eps, GAMMA)
    ccer_safe, ccer_nominal = E.policy_ccer(env, safe, eps, GAMMA), E.policy_ccer(env, nominal, eps, GAMMA)
    assert (ccer_safe <= ccer_nominal + 1e-12).all()
    assert E.at_start(env, ccer_safe) < E.at_start(env, ccer_nominal)
    value_safe, value_nominal = E.policy_value(env, safe, GAMMA), E.policy_value(env, nominal, GAMMA)
    assert (value_nominal >= value_safe - 1e-12).all() and E.at_start(env, value_nominal) > E.at_start(env, value_safe)
    # Bellman consistency: evaluating the greedy policy of a q table gives its best value.
    acting = env.decision_cells()
    assert np.allclose(ccer_safe[acting], E.ccer_q(env, eps, GAMMA).min(axis=-1)[acting])
    assert np.allclose(value_nominal[acting], E.nominal_q(env, GAMMA).max(axis=-1)[acting])


def test_stochastic_policy_evaluation_matches_monte_carlo_with_the_wrapper() -> None:
    base = RiskyPathEnv()
    eps = base.design_eps
    uniform = np.full((base.lanes, base.columns, 3), 1.0 / 3.0)
    exact = E.at_start(base, E.policy_ccer(base, uniform, eps, GAMMA))
    env = rw.CCERReward(base, _exact(base), eps=eps, k=10, mode="sign", seed=0)
    rng = np.random.default_rng(0)
    returns = []
    env.reset(seed=0)
    for _ in range(1500):
        total, discount, done = 0.0, 1.0, False
        while not done:
            _, regret, terminated, truncated, _ = env.step(int(rng.integers(3)))
            total += discount * regret
            discount *= GAMMA
            done = terminated or truncated
        returns.append(total)
        env.reset()
    mean, se = np.mean(returns), np.std(returns) / np.sqrt(len(returns))
    assert abs(mean - exact) < 4 * se + 0.05, (mean, exact, se)


@pytest.mark.parametrize("mode", ["sign", "uniform"])
def test_sampled_regret_misses_the_minimum_as_often_as_predicted(mode: str) -> None:
    base = RiskyPathEnv()
    eps = base.design_eps
    table, miss = E.regret_table(base, eps), E.miss_probability(base, eps, k=10, mode=mode)
    env = rw.CCERReward(base, _exact(base), eps=eps, k=10, mode=mode, seed=1)
    rng = np.random.default_rng(1)
    _, info = env.reset(seed=1)
    missed, predicted = [], []
    for _ in range(3000):
        a = int(rng.integers(3))
        lane, col = info["lane"], info["column"]
        _, regret, terminated, truncated, info = env.step(a)
        assert regret <= table[lane, col, a] + 1e-9  # samples never beat the exact minimum
        missed.append(regret < table[lane, col, a] - 1e-9)
        predicted.append(miss[lane, col, a])
        if terminated or truncated:
            _, info = env.reset()
    rate, expected = np.mean(missed), np.mean(predicted)
    assert abs(rate - expected) < 4 * np.sqrt(max(expected, 1e-3) / len(missed)) + 1e-3, (rate, expected)
    if mode == "sign":
        assert miss.max() < 1e-3  # random corners find the ditch: the regret is exact ~always
    else:
        assert miss.max() > 0.1  # uniform samples often miss a hazard covering 1/6 of the ball


def test_errors_name_the_argument() -> None:
    with pytest.raises(error.ShapeError, match="road"):
        RiskyPathEnv(road=("...", ".."))
    with pytest.raises(error.InvalidArgumentError, match="tiles"):
        RiskyPathEnv(road=("..", "?."))
    with pytest.raises(error.UnknownChoiceError, match="start"):
        RiskyPathEnv(start="middle")
    with pytest.raises(error.InvalidArgumentError, match="hazard_reward"):
        RiskyPathEnv(hazard_reward=float("nan"))
    env = RiskyPathEnv()
    with pytest.raises(error.InvalidArgumentError, match="eps"):
        E.ccer_q(env, -0.1)
    with pytest.raises(error.InvalidArgumentError, match="gamma"):
        E.ccer_q(env, 0.75, gamma=1.5)
    with pytest.raises(error.ShapeError, match="policy"):
        E.policy_ccer(env, np.zeros((2, 2), dtype=np.int64), 0.75)
    with pytest.raises(error.SpaceNotSupportedError, match="RiskyPathEnv"):
        E.ccer_q(gym.make("CartPole-v1"), 0.1)
    with pytest.raises(error.InvalidArgumentError, match="actions"):
        env.reward_of(np.zeros((1, 2)), np.array([3]))
