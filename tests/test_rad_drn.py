"""RadDRN and RadDRNUtility (rad_wrappers.sb3) against the exact ground truth of RiskyPath."""

from __future__ import annotations

import pathlib
import warnings

import gymnasium as gym
import numpy as np
import pytest
import torch as th
from stable_baselines3 import DQN
from stable_baselines3.common.logger import configure

import rad_wrappers as rw
import rad_wrappers.envs as E
from rad_wrappers import error
from rad_wrappers.evaluate import algorithms, evaluate, load_model
from rad_wrappers.sb3 import PolicyChoice, RadDRN, RadDRNUtility, RegretCnnPolicy, RegretMlpPolicy, RegretMultiInputPolicy
from rad_wrappers.victims import UtilityVictim, from_sb3

th.set_num_threads(1)
GAMMA = 0.99
SEED = 0
# The budgets below sit above the measured ones of docs/rad-drn.md (6k/12k-step runs, seeds 0-2):
# RadDRN matches the exact CCER-optimal policy on all 27 states from 2.6-3.2k steps, DQN the
# nominal one from 3.6-3.8k.
DRN_STEPS = 5_000
DQN_STEPS = 8_000
SHORT_RUN = dict(learning_starts=500, train_freq=1, batch_size=64, target_update_interval=200,
                 exploration_fraction=0.5, exploration_final_eps=0.1, gamma=GAMMA)  # fmt: skip


def _road() -> gym.Env:
    return gym.make(E.RISKY_PATH_ID)


def _regret_env(seed: int = SEED, **kwargs) -> rw.CCERReward:
    base = _road()
    oracle = rw.oracles.CallableOracle(base.unwrapped.reward_of, exact=True)
    # mode="sign": random corners of the ball reach the ditch (miss rate < 1e-3, tests/test_envs.py)
    return RadDRN.wrap(base, oracle, eps=base.unwrapped.design_eps, k=10, mode="sign", seed=seed, **kwargs)


def _matches(model, optimal: np.ndarray) -> np.ndarray:
    """Per cell, whether the model's greedy action is one of the optimal actions (True off the decision cells)."""
    road = _road().unwrapped
    actions = E.policy_table(road, model)
    ok = np.take_along_axis(optimal, actions[..., None], axis=-1)[..., 0]
    return ok | ~road.decision_cells()


@pytest.fixture(scope="module")
def drn() -> RadDRN:
    return RadDRN("MlpPolicy", _regret_env(), buffer_size=DRN_STEPS, seed=SEED, **SHORT_RUN).learn(DRN_STEPS)


@pytest.fixture(scope="module")
def dqn() -> DQN:
    return DQN("MlpPolicy", _road(), learning_rate=5e-4, policy_kwargs={"net_arch": [64]}, buffer_size=DQN_STEPS,
               seed=SEED, **SHORT_RUN).learn(DQN_STEPS)  # fmt: skip


def test_policy_aliases_and_appendix_c_defaults() -> None:
    assert RadDRN.policy_aliases == {"MlpPolicy": RegretMlpPolicy, "CnnPolicy": RegretCnnPolicy, "MultiInputPolicy": RegretMultiInputPolicy}
    model = RadDRN("MlpPolicy", _regret_env(), seed=SEED)
    assert model.learning_rate == 5e-4 and model.policy_kwargs["net_arch"] == [64]
    layers = [m for m in model.q_net.q_net if isinstance(m, th.nn.Linear)]
    assert [(m.in_features, m.out_features) for m in layers] == [(2, 64), (64, 3)]
    # greedy action = argmin of the q-regret estimate
    obs = np.stack([_road().unwrapped.centre(lane, 3) for lane in range(3)])
    assert np.array_equal(model.predict(obs, deterministic=True)[0], model.q_regret(obs).argmin(axis=1))


def test_requires_the_regret_as_reward() -> None:
    with pytest.raises(error.InvalidArgumentError, match="CCERReward") as info:
        RadDRN("MlpPolicy", _road())
    assert info.value.arg == "env"
    base = _road()
    utility = rw.CCERReward(base, rw.oracles.CallableOracle(base.unwrapped.reward_of, exact=True), eps=0.75, output="utility")
    with pytest.raises(error.InvalidArgumentError, match="utility"):
        RadDRN("MlpPolicy", utility)
    RadDRN("MlpPolicy", _road(), require_regret_env=False)  # a regret signal of the user's own
    model = RadDRN("MlpPolicy", _regret_env())
    with pytest.raises(error.InvalidArgumentError, match="regret"):
        model.set_env(_road())
    with pytest.raises(error.InvalidArgumentError, match="output"):
        RadDRN.wrap(_road(), "auto", eps=0.75, output="utility")
    with pytest.raises(error.UnknownChoiceError, match="loss"):
        RadDRN("MlpPolicy", _regret_env(), loss="l1")


def _one_update(done: bool, loss: str = "mse") -> RadDRN:
    """One gradient step of a RadDRN whose q-net and target net output fixed biases b = [1, 5, 3]."""
    model = RadDRN("MlpPolicy", _regret_env(), learning_starts=0, gamma=0.9, loss=loss, seed=SEED)
    model.set_logger(configure(None, []))
    for net in (model.q_net, model.q_net_target):
        with th.no_grad():
            for layer in net.q_net:
                if isinstance(layer, th.nn.Linear):
                    layer.weight.zero_()
                    layer.bias.zero_()
            net.q_net[-1].bias.copy_(th.tensor([1.0, 5.0, 3.0]))
    obs = np.zeros((1, 2), np.float32)
    model.replay_buffer.add(obs, obs, np.array([[1]]), np.array([2.0]), np.array([done]), [{}])  # type: ignore[union-attr]
    model.train(gradient_steps=1, batch_size=16)
    return model


def test_train_regresses_on_the_min_target() -> None:
    # stored (z, a=1, r=2, z'): the target is r + γ·min_a' b[a'] = 2 + 0.9·1 (a max would give 2 + 0.9·5),
    # the estimate b[1] = 5, the loss algorithm 1's squared error.
    values = _one_update(done=False).logger.name_to_value
    assert values["train/loss"] == pytest.approx((5.0 - (2.0 + 0.9 * 1.0)) ** 2)
    assert values["train/q_regret"] == pytest.approx(5.0)
    assert _one_update(done=True).logger.name_to_value["train/loss"] == pytest.approx((5.0 - 2.0) ** 2)
    assert _one_update(done=False, loss="huber").logger.name_to_value["train/loss"] == pytest.approx(2.1 - 0.5)


def test_rad_drn_learns_the_exact_ccer_optimal_policy(drn: RadDRN) -> None:
    road = _road().unwrapped
    eps = road.design_eps
    ok = _matches(drn, E.ccer_optimal_actions(road, eps, GAMMA))
    assert ok.all(), np.argwhere(~ok).tolist()
    learned = E.policy_table(road, drn)
    assert E.at_start(road, E.policy_ccer(road, learned, eps, GAMMA)) == pytest.approx(0.0, abs=1e-12)
    # it learned δ itself, not just its argmin: estimates near the exact q-regret
    lanes, cols = np.nonzero(road.decision_cells())
    estimate = drn.q_regret(road.centre(lanes, cols))
    exact = E.ccer_q(road, eps, GAMMA)[lanes, cols]
    assert np.abs(estimate - exact).mean() < 0.5


def test_dqn_learns_the_nominal_risky_policy(dqn: DQN) -> None:
    road = _road().unwrapped
    eps = road.design_eps
    ok = _matches(dqn, E.nominal_optimal_actions(road, GAMMA))
    assert ok.all(), np.argwhere(~ok).tolist()
    learned = E.policy_table(road, dqn)
    assert (learned[2, :-1] == E.KEEP_LANE).all()  # in the fast lane beside the ditch
    assert E.at_start(road, E.policy_ccer(road, learned, eps, GAMMA)) > 20.0


def test_same_seed_same_model() -> None:
    def run(seed: int) -> np.ndarray:
        model = RadDRN("MlpPolicy", _regret_env(), seed=seed, **{**SHORT_RUN, "learning_starts": 50}).learn(300)
        return th.cat([p.detach().flatten() for p in model.q_net.parameters()]).numpy()

    first = run(3)
    assert np.array_equal(first, run(3))
    assert not np.allclose(first, run(4))  # the control: the seed is what makes the runs equal


def test_save_load_and_resume(drn: RadDRN, tmp_path: pathlib.Path) -> None:
    road = _road().unwrapped
    lanes, cols = np.indices((road.lanes, road.columns))
    obs = road.centre(lanes.reshape(-1), cols.reshape(-1))
    drn.save(tmp_path / "drn")
    loaded = RadDRN.load(tmp_path / "drn", env=_regret_env(seed=1))
    assert type(loaded.policy) is RegretMlpPolicy
    assert np.array_equal(loaded.predict(obs, deterministic=True)[0], drn.predict(obs, deterministic=True)[0])
    assert np.allclose(loaded.q_regret(obs), drn.q_regret(obs))
    steps = loaded.num_timesteps
    loaded.learn(200, reset_num_timesteps=False)
    assert loaded.num_timesteps == steps + 200
    with pytest.raises(error.InvalidArgumentError, match="regret"):
        RadDRN.load(tmp_path / "drn", env=_road()).learn(10)


def test_rad_drn_utility_chooses_between_the_two_policies(drn: RadDRN, dqn: DQN, tmp_path: pathlib.Path) -> None:
    road = _road().unwrapped
    eps = road.design_eps
    oracle = rw.oracles.CallableOracle(road.reward_of, exact=True)
    beta = 1.0
    env = RadDRNUtility.wrap(_road(), oracle, eps, k=10, beta=beta, mode="sign", seed=SEED)
    util = RadDRNUtility(dqn, drn, env, n_episodes=300, seed=SEED)
    assert util.beta == beta and util.chooser.action_space == gym.spaces.Discrete(2)
    util.learn()
    assert len(util.chooser.env.env_method("get_episode_rewards")[0]) == 300  # the Monitor's count
    lanes, cols = np.nonzero(road.decision_cells())
    obs = road.centre(lanes, cols)
    actions = util.predict(obs)[0]
    value_action, regret_action = dqn.predict(obs, deterministic=True)[0], drn.predict(obs, deterministic=True)[0]
    assert ((actions == value_action) | (actions == regret_action)).all()  # only the two allowed actions
    # the exact utility-optimal choice over the two (learned, here DP-optimal) base policies
    u = E.utility_q(road, eps, GAMMA, beta, E.policy_table(road, dqn), E.policy_table(road, drn))[lanes, cols]
    # Where the fast lane's regret outweighs its extra reward (lanes 1-2, gap 5.5) the chooser must
    # pick RAD-DRN; the isolated top-lane cells where RAD-DRN's tied action bumps the barrier (gap 2)
    # are not asserted (docs/rad-drn.md records how many it gets).
    chosen = np.where(actions == regret_action, 1, 0)
    decided = (np.abs(u[:, 0] - u[:, 1]) >= 5.0) & (value_action != regret_action)
    assert decided.sum() == 18 and (chosen[decided] == u[decided].argmax(axis=1)).all()
    # save/load: the same base-env actions, with or without an env
    util.save(tmp_path / "util")
    for env_arg in (None, RadDRNUtility.wrap(_road(), oracle, eps, beta=beta, mode="sign", seed=1)):
        loaded = RadDRNUtility.load(tmp_path / "util.zip", env=env_arg)
        assert np.array_equal(loaded.predict(obs)[0], actions)
        assert np.array_equal(loaded.choose(obs), util.choose(obs))
    loaded.learn(n_episodes=5, reset_num_timesteps=False)


def test_rad_drn_utility_as_a_victim_under_rad_eval(drn: RadDRN, dqn: DQN, tmp_path: pathlib.Path) -> None:
    road = _road().unwrapped
    eps = road.design_eps
    oracle = rw.oracles.CallableOracle(road.reward_of, exact=True)
    # beta = 0: the chooser maximises the value alone, and picks the DQN on some cells, RAD-DRN on others.
    env = RadDRNUtility.wrap(_road(), oracle, eps, k=10, beta=0.0, mode="sign", seed=SEED)
    util = RadDRNUtility(dqn, drn, env, n_episodes=300, seed=SEED).learn()
    lanes, cols = np.indices((road.lanes, road.columns))
    obs = road.centre(lanes.reshape(-1), cols.reshape(-1))
    victim = from_sb3(util)
    assert isinstance(victim, UtilityVictim) and victim.kind == "q"
    # Per row the scores are the chosen model's: Q of the DQN (choice 0) or −δ of the RAD-DRN (choice 1).
    picks = util.choose(obs)
    assert (picks == 0).any() and (picks == 1).any()
    with th.no_grad():
        scores = victim.scores(victim.tensor(obs)).numpy()
        q = dqn.q_net(th.as_tensor(obs, dtype=th.float32)).numpy()
    np.testing.assert_allclose(scores[picks == 0], q[picks == 0], rtol=1e-6)
    np.testing.assert_allclose(scores[picks == 1], -drn.q_regret(obs)[picks == 1], rtol=1e-5, atol=1e-6)
    assert np.array_equal(victim.act(obs), util.predict(obs)[0])
    # rad eval loads the saved utility by --algo rad-drn-util and attacks it; the adapter acts as the model.
    assert "rad-drn-util" in algorithms()
    util.save(tmp_path / "util")
    model = load_model(str(tmp_path / "util.zip"), "rad-drn-util")
    with warnings.catch_warnings():
        warnings.simplefilter("error", RuntimeWarning)
        result = evaluate(model, E.RISKY_PATH_ID, attack="pgd", eps=eps, episodes=3, seed=0, algo="rad-drn-util")
    assert result.summary["attacks"] == result.summary["steps"] > 0
    assert result.config["algo"] == "rad-drn-util"


def test_utility_requires_the_utility_env(drn: RadDRN, dqn: DQN) -> None:
    with pytest.raises(error.InvalidArgumentError, match="utility") as info:
        RadDRNUtility(dqn, drn, _regret_env())
    assert info.value.arg == "env"
    with pytest.raises(error.InvalidArgumentError, match="n_episodes"):
        RadDRNUtility(dqn, drn, RadDRNUtility.wrap(_road(), "auto", eps=0.75), n_episodes=0)
    with pytest.raises(error.InvalidArgumentError, match="value_model"):
        PolicyChoice(_road(), object(), drn)


@pytest.mark.slow
def test_rad_drn_smoke_on_highway() -> None:
    import highway_env  # noqa: F401  (registers the envs)

    base = gym.make("highway-fast-v0")
    oracle = rw.oracles.for_env(base)
    env = RadDRN.wrap(base, oracle, eps=3 / 255, k=10, seed=SEED)
    model = RadDRN("MlpPolicy", env, learning_starts=40, train_freq=1, target_update_interval=50, seed=SEED)
    model.learn(120)
    assert model.num_timesteps == 120 and model._n_updates > 0
    obs, _ = env.reset(seed=SEED)
    action, _ = model.predict(obs, deterministic=True)
    assert env.action_space.contains(int(action))
    assert np.isfinite(model.q_regret(obs[None])).all()
