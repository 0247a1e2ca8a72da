"""RadPPO: the CCER critic, the CCER advantage, the weight ramp, the regret sources, save/load/resume."""

from __future__ import annotations

import os

import gymnasium as gym
import numpy as np
import pytest
import torch as th
from gymnasium import spaces
from stable_baselines3 import PPO
from stable_baselines3.common.env_util import make_vec_env
from stable_baselines3.common.logger import configure

import rad_wrappers as rw
from rad_wrappers.error import InvalidArgumentError, UnknownChoiceError
from rad_wrappers.sb3.ppo import RadPPO, RegretRolloutBuffer, regret_gae
from rad_wrappers.sb3.qproxy import QProxyOracle

th.set_num_threads(1)

SMALL = dict(n_steps=128, batch_size=64, n_epochs=2, policy_kwargs=dict(net_arch=[32, 32]))


def _cartpole_oracle() -> rw.oracles.CallableOracle:
    # The pole angle decides the reward: neighbours of a tilted pole score differently.
    return rw.oracles.CallableOracle(lambda obs, act: 1.0 - np.abs(obs[:, 2]) * 10.0)


def _cartpole(seed: int = 0) -> gym.Env:
    return RadPPO.wrap(gym.make("CartPole-v1"), _cartpole_oracle(), eps=0.05, k=10, seed=seed)


def _csv_rows(folder: str) -> list[dict[str, str]]:
    import csv

    with open(os.path.join(folder, "progress.csv")) as f:
        return list(csv.DictReader(f))


# --------------------------------------------------------------------------- the weight ramp


@pytest.mark.parametrize(
    ("w_max", "ramp", "expected"),
    [
        (0.8, 1.0, {0.0: 0.0, 0.5: 0.4, 1.0: 0.8}),  # the authors' linear 0.8·t/T
        (0.8, 0.5, {0.0: 0.0, 0.25: 0.4, 0.5: 0.8, 1.0: 0.8}),  # full weight halfway
        (1.5, 1.0, {0.5: 0.75, 0.8: 1.0, 1.0: 1.0}),  # capped at 1 as the authors cap q_weight
        (0.3, 0.0, {0.0: 0.3, 0.5: 0.3, 1.0: 0.3}),  # no ramp: constant
    ],
)
def test_ccer_weight_ramp(w_max: float, ramp: float, expected: dict[float, float]) -> None:
    model = RadPPO("MlpPolicy", _cartpole(), ccer_weight_max=w_max, ccer_weight_ramp=ramp, seed=0, **SMALL)
    for elapsed, weight in expected.items():
        assert model.ccer_weight(elapsed) == pytest.approx(weight)


def test_logged_weight_follows_the_ramp_over_a_learn_call(tmp_path: os.PathLike[str]) -> None:
    model = RadPPO("MlpPolicy", _cartpole(), seed=0, **SMALL)
    model.set_logger(configure(str(tmp_path), ["csv"]))
    model.learn(3 * SMALL["n_steps"])
    model.logger.dump(model.num_timesteps)  # SB3 writes a rollout's training record at the next one
    model.logger.close()
    weights = [float(r["train/ccer_weight"]) for r in _csv_rows(str(tmp_path)) if r.get("train/ccer_weight")]
    # Three rollouts: after 1/3, 2/3 and all of the call.
    np.testing.assert_allclose(weights, [0.8 / 3, 0.8 * 2 / 3, 0.8], rtol=1e-6)


# --------------------------------------------------------------------------- the regret GAE


def test_regret_gae_with_lambda_one_is_the_discounted_regret_to_go_minus_the_critic() -> None:
    rng = np.random.default_rng(0)
    steps, gamma = 6, 0.9
    regrets = rng.uniform(0, 1, (steps, 1)).astype(np.float32)
    values = rng.uniform(0, 1, (steps, 1)).astype(np.float32)
    starts = np.zeros((steps, 1), dtype=np.float32)
    starts[3] = 1.0  # an episode ends after step 2
    last = np.array([0.7], dtype=np.float32)
    adv = regret_gae(regrets, values, starts, last, np.array([False]), gamma, 1.0)
    # Monte-Carlo by hand: episode [0, 3) ends, episode [3, 6) is bootstrapped by `last`.
    expected = np.zeros(steps)
    for t in range(steps):
        end = 3 if t < 3 else steps
        ret = sum(gamma ** (j - t) * regrets[j, 0] for j in range(t, end))
        if end == steps:
            ret += gamma ** (steps - t) * last[0]
        expected[t] = ret - values[t, 0]
    np.testing.assert_allclose(adv[:, 0], expected, rtol=1e-5)


def test_rollout_buffer_records_the_wrapper_regret() -> None:
    model = RadPPO("MlpPolicy", _cartpole(), seed=0, **SMALL).learn(SMALL["n_steps"])
    buf = model.rollout_buffer
    assert isinstance(buf, RegretRolloutBuffer)
    regrets = buf.regrets.reshape(-1)
    assert np.all(regrets >= 0) and regrets.max() > 0
    # The task reward is the env's own (1 per step for CartPole; no time limit within 128 steps),
    # not the regret nor a utility.
    np.testing.assert_array_equal(buf.rewards, 1.0)


def test_under_vec_normalize_the_critic_learns_the_rewards_ppo_would_see() -> None:
    """With VecNormalize normalising rewards, the rewards RAD-PPO stores are the ones the VecEnv returns
    (info["env_reward"] is the raw reward), so PPO and RAD-PPO train their value critics on the same scale."""
    from stable_baselines3.common.callbacks import BaseCallback
    from stable_baselines3.common.vec_env import DummyVecEnv, VecNormalize

    class Returned(BaseCallback):
        def __init__(self) -> None:
            super().__init__()
            self.rewards: list[np.ndarray] = []

        def _on_step(self) -> bool:
            self.rewards.append(np.array(self.locals["rewards"], dtype=np.float32))
            return True

    venv = VecNormalize(DummyVecEnv([lambda: RadPPO.wrap(gym.make("CartPole-v1"), rw.oracles.CallableOracle(lambda o, a: np.ones(len(o)), exact=True), 0.05, seed=0)]),
                        norm_obs=True, norm_reward=True, gamma=0.99)  # fmt: skip
    seen = Returned()
    model = RadPPO("MlpPolicy", venv, seed=0, **SMALL).learn(SMALL["n_steps"], callback=seen)
    returned = np.stack(seen.rewards)  # [T, 1]
    assert not np.allclose(returned, 1.0)  # normalised: CartPole's raw reward is 1 per step
    np.testing.assert_allclose(model.rollout_buffer.rewards, returned, rtol=1e-6)


# --------------------------------------------------------------------------- the CCER advantage


class _TwinArms(gym.Env[np.ndarray, int]):
    """A one-step bandit at z = 0.5: both arms pay 1; only arm 1's reward varies across the neighbourhood."""

    observation_space = spaces.Box(-1.0, 1.0, shape=(1,), dtype=np.float32)
    action_space = spaces.Discrete(2)

    def reset(self, *, seed: int | None = None, options: dict | None = None) -> tuple[np.ndarray, dict]:
        super().reset(seed=seed)
        return np.full(1, 0.5, dtype=np.float32), {}

    def step(self, action: int) -> tuple[np.ndarray, float, bool, bool, dict]:
        return np.full(1, 0.5, dtype=np.float32), 1.0, True, False, {}


def _twin_arms_oracle() -> rw.oracles.CallableOracle:
    # R(s, a) = 1 + 10·a·(s − z): arm 1's neighbours pay down to 1 − 10·eps, arm 0's pay 1 everywhere.
    return rw.oracles.CallableOracle(lambda obs, act: 1.0 + 10.0 * np.asarray(act).reshape(-1) * (obs[:, 0] - 0.5), exact=True)


def _probability(model: PPO, action: int) -> float:
    """The policy's probability of ``action`` at z = 0.5 (the only observation of _TwinArms and _Exit)."""
    with th.no_grad():
        return float(model.policy.get_distribution(th.full((1, 1), 0.5)).distribution.probs[0, action])


def test_ccer_advantage_moves_the_policy_off_the_regretful_arm() -> None:
    kw = dict(n_steps=256, batch_size=64, n_epochs=4, learning_rate=3e-3, seed=0, policy_kwargs=dict(net_arch=[16]))
    env = RadPPO.wrap(_TwinArms(), _twin_arms_oracle(), eps=0.1, k=10, seed=0)
    rad = RadPPO("MlpPolicy", env, ccer_weight_max=1.0, ccer_weight_ramp=0.0, **kw).learn(2048)
    ppo = PPO("MlpPolicy", _TwinArms(), **kw).learn(2048)
    # The nominal advantage is zero on average: PPO has no reason to drift; RAD-PPO leaves arm 1.
    assert _probability(rad, 1) < 0.1
    assert _probability(ppo, 1) > 0.25


def test_without_the_ccer_term_rad_ppo_is_ppo() -> None:
    kw = dict(n_steps=128, batch_size=64, n_epochs=2, seed=3, policy_kwargs=dict(net_arch=[32, 32]))
    rad = RadPPO("MlpPolicy", _cartpole(seed=3), ccer_weight_max=0.0, **kw).learn(256)
    ppo = PPO("MlpPolicy", "CartPole-v1", **kw).learn(256)
    for (name, a), (_, b) in zip(rad.policy.state_dict().items(), ppo.policy.state_dict().items()):
        assert th.allclose(a, b, atol=1e-6), name


# --------------------------------------------------------------------------- termination


class _Ledger(gym.Env[np.ndarray, int]):
    """Three steps an episode, obs = step / 3, then a termination (or a time limit, ``truncate=True``).

    The env writes the CCER infos itself (the reader takes them from any env): reward 0, regret 0.25
    at every step, so what each step's stored regret holds beyond 0.25 is the bootstrap alone.
    """

    observation_space = spaces.Box(0.0, 1.0, shape=(1,), dtype=np.float32)
    action_space = spaces.Discrete(2)

    def __init__(self, truncate: bool = False) -> None:
        self.truncate, self.t = truncate, 0

    def reset(self, *, seed: int | None = None, options: dict | None = None) -> tuple[np.ndarray, dict]:
        super().reset(seed=seed)
        self.t = 0
        return np.zeros(1, dtype=np.float32), {}

    def step(self, action: int) -> tuple[np.ndarray, float, bool, bool, dict]:
        self.t += 1
        end = self.t == 3
        info = {rw.ENV_REWARD: 0.0, rw.CCER_REGRET: 0.25}
        return np.full(1, self.t / 3, dtype=np.float32), 0.0, end and not self.truncate, end and self.truncate, info


def _collected(model: RadPPO) -> RegretRolloutBuffer:
    """One rollout collected (no update, so the CCER critic is the one that valued each step)."""
    _, callback = model._setup_learn(model.n_steps, None)
    callback.on_training_start(locals(), globals())
    model.collect_rollouts(model.env, callback, model.rollout_buffer, model.n_steps)  # type: ignore[arg-type]
    return model.rollout_buffer


@pytest.mark.parametrize(
    ("truncate", "terminal_regret", "bootstrapped"),
    [(False, "zero", False), (False, "bootstrap", True), (True, "zero", True), (True, "bootstrap", True)],
)
def test_the_regret_after_an_episode_ends(truncate: bool, terminal_regret: str, bootstrapped: bool) -> None:
    gamma = 0.9
    model = RadPPO("MlpPolicy", _Ledger(truncate), n_steps=6, batch_size=6, gamma=gamma, terminal_regret=terminal_regret, seed=0)
    regrets = _collected(model).regrets[:, 0]
    with th.no_grad():
        at_end = float(model.ccer_critic(th.ones((1, 1)))[0])  # the terminal observation, obs = 3 / 3
    assert abs(at_end) > 1e-3  # an untrained critic, but not zero: the bootstrap shows
    # Steps 2 and 5 end the two episodes; the others carry the env's regret alone.
    np.testing.assert_allclose(regrets[[0, 1, 3, 4]], 0.25, rtol=1e-6)
    np.testing.assert_allclose(regrets[[2, 5]], 0.25 + (gamma * at_end if bootstrapped else 0.0), rtol=1e-5)


class _Exit(gym.Env[np.ndarray, int]):
    """Stay (action 1) or leave (action 0, a termination); reward 0 either way, regret 0.1 every step.

    Staying is no worse than leaving in reward or in any step's regret; only the regret still to come
    differs, and only if a termination ends it. Episodes are capped at 20 steps (a time limit).
    """

    observation_space = spaces.Box(0.0, 1.0, shape=(1,), dtype=np.float32)
    action_space = spaces.Discrete(2)

    def reset(self, *, seed: int | None = None, options: dict | None = None) -> tuple[np.ndarray, dict]:
        super().reset(seed=seed)
        return np.full(1, 0.5, dtype=np.float32), {}

    def step(self, action: int) -> tuple[np.ndarray, float, bool, bool, dict]:
        info = {rw.ENV_REWARD: 0.0, rw.CCER_REGRET: 0.1}
        return np.full(1, 0.5, dtype=np.float32), 0.0, int(action) == 0, False, info


_EXIT_KW = dict(n_steps=256, batch_size=64, n_epochs=4, learning_rate=3e-3, gamma=0.9, gae_lambda=0.0,
                normalize_advantage=False, policy_kwargs=dict(net_arch=[16]), seed=0)  # fmt: skip


@pytest.mark.parametrize("terminal_regret", ["zero", "bootstrap"])
def test_only_a_zero_regret_after_termination_favours_ending_the_episode(terminal_regret: str) -> None:
    # λ = 0: each step's regret advantage is r^δ + γ·δ(z') − δ(z) (δ(z') = 0 after a termination under
    # "zero"), and here r^δ, z and z' are the same at every step, so leaving's CCER advantage exceeds
    # staying's by exactly γ·δ(0.5) under "zero" and by nothing under "bootstrap".
    env = gym.wrappers.TimeLimit(_Exit(), 20)
    model = RadPPO("MlpPolicy", env, terminal_regret=terminal_regret, ccer_weight_max=1.0, ccer_weight_ramp=0.0, **_EXIT_KW)
    buf = _collected(model)
    ccer_adv, left = -buf.regret_advantages.reshape(-1), buf.actions.reshape(-1) == 0
    assert left.any() and (~left).any()
    with th.no_grad():
        delta = float(model.ccer_critic(th.full((1, 1), 0.5))[0])
    gap = ccer_adv[left].mean() - ccer_adv[~left].mean()
    np.testing.assert_allclose(gap, _EXIT_KW["gamma"] * delta if terminal_regret == "zero" else 0.0, atol=1e-5)
    assert terminal_regret == "bootstrap" or abs(gap) > 1e-3


def test_with_a_zero_regret_after_termination_the_policy_learns_to_end_episodes() -> None:
    # Reward 0 either way: PPO has no reason to leave, and drifts to staying at this seed; RAD-PPO with
    # the paper's zero regret after a termination learns to leave at once, as the critic's δ(0.5)
    # grows towards the 0.1 / (1 − 0.9) = 1 of regret still to come.
    rad = RadPPO("MlpPolicy", gym.wrappers.TimeLimit(_Exit(), 20), ccer_weight_max=1.0, ccer_weight_ramp=0.0, **_EXIT_KW).learn(4096)
    ppo = PPO("MlpPolicy", gym.wrappers.TimeLimit(_Exit(), 20), **_EXIT_KW).learn(4096)
    assert _probability(rad, 0) > 0.9  # action 0: leave
    assert _probability(ppo, 0) < 0.5


# --------------------------------------------------------------------------- ground truth


def test_rad_ppo_policy_has_lower_exact_ccer_than_ppo_on_risky_path() -> None:
    envs = pytest.importorskip("rad_wrappers.envs")
    gamma, budget = 0.99, 10240
    road = envs.RiskyPathEnv()
    eps = road.design_eps
    kw = dict(
        n_steps=256, batch_size=64, n_epochs=10, learning_rate=1e-3, gamma=gamma, seed=0, policy_kwargs=dict(net_arch=[64, 64])
    )
    ppo = PPO("MlpPolicy", gym.make(envs.RISKY_PATH_ID), **kw).learn(budget)
    env = gym.make(envs.RISKY_PATH_ID)
    env = RadPPO.wrap(env, rw.oracles.CallableOracle(env.unwrapped.reward_of, exact=True), eps=eps, k=10, seed=0)
    # The weight at the authors' cap from the start: at this budget the default ramp (0 -> 0.8)
    # leaves RAD-PPO about where PPO is (docs/rad-ppo.md has both).
    rad = RadPPO("MlpPolicy", env, ccer_weight_max=1.0, ccer_weight_ramp=0.0, **kw).learn(budget)

    def start_ccer(model: PPO) -> float:
        return envs.at_start(road, envs.policy_ccer(road, envs.policy_table(road, model), eps, gamma))

    optimal = envs.at_start(road, envs.policy_ccer(road, envs.ccer_optimal_policy(road, eps, gamma), eps, gamma))
    # PPO keeps to the fast lane beside the ditch for part of the road; RAD-PPO's greedy policy
    # accumulates at most 60% of PPO's CCER (and, exactly evaluated, never less than the optimum).
    assert optimal <= start_ccer(rad) < 0.6 * start_ccer(ppo)


# --------------------------------------------------------------------------- smoke trainings


def test_hopper_smoke_with_the_mujoco_oracle(tmp_path: os.PathLike[str]) -> None:
    env = gym.make("Hopper-v5")
    env = RadPPO.wrap(env, rw.oracles.MujocoLocomotionReward(env), eps=3 / 255, k=10, seed=0)
    model = RadPPO("MlpPolicy", env, n_steps=512, batch_size=64, n_epochs=2, seed=0)
    model.set_logger(configure(str(tmp_path), ["csv"]))
    model.learn(2048)
    model.logger.close()
    assert model.num_timesteps == 2048
    last = _csv_rows(str(tmp_path))[-1]
    assert np.isfinite(float(last["train/ccer_critic_loss"]))
    assert float(last["rollout/regret_mean"]) > 0
    # The Monitor sees the env's own reward: Hopper pays about 1 per step alive, far above a regret.
    assert float(last["rollout/ep_rew_mean"]) > 5 * float(last["rollout/ep_len_mean"]) * float(last["rollout/regret_mean"])
    assert model.policy.mlp_extractor.policy_net[0].out_features == 256  # appendix C: [256, 256]


def test_vec_env_with_several_members() -> None:
    venv = make_vec_env(lambda: _cartpole(), n_envs=2, seed=0)
    model = RadPPO("MlpPolicy", venv, seed=0, **SMALL).learn(2 * SMALL["n_steps"])
    assert model.num_timesteps == 2 * SMALL["n_steps"]
    assert model.rollout_buffer.regrets.shape == (SMALL["n_steps"], 2)


def test_missing_ccer_infos_raise_a_typed_error_naming_the_fix() -> None:
    model = RadPPO("MlpPolicy", "CartPole-v1", seed=0, **SMALL)
    with pytest.raises(InvalidArgumentError, match="RadPPO.wrap") as err:
        model.learn(SMALL["n_steps"])
    assert err.value.arg == "env"


@pytest.mark.parametrize(
    ("kwargs", "error", "arg"),
    [
        ({"regret_source": "oracle"}, UnknownChoiceError, "regret_source"),
        ({"ccer_weight_max": -0.1}, InvalidArgumentError, "ccer_weight_max"),
        ({"ccer_weight_ramp": 1.5}, InvalidArgumentError, "ccer_weight_ramp"),
        ({"terminal_regret": "clip"}, UnknownChoiceError, "terminal_regret"),
        ({"ccer_critic_arch": [64, 0]}, InvalidArgumentError, "ccer_critic_arch"),
    ],
)
def test_bad_arguments(kwargs: dict, error: type, arg: str) -> None:
    with pytest.raises(error) as err:
        RadPPO("MlpPolicy", _cartpole(), **kwargs)
    assert err.value.arg == arg


def test_wrap_keeps_the_env_reward() -> None:
    env = _cartpole()
    obs, _ = env.reset(seed=0)
    for _ in range(10):
        next_obs, reward, terminated, truncated, info = env.step(0)
        assert reward == info["env_reward"] == 1.0
        # The oracle 1 − 10·|angle| is inexact, so R(z, a) is its own score of z; over the L∞ ball of
        # radius 0.05 the regret 10·(max |angle of s| − |angle of z|) lies in (0, 10·0.05]: k = 10
        # uniform neighbours include one tilted further than z with probability 1 − 2^−10.
        observed = 1.0 - 10.0 * abs(float(obs[2]))
        assert 0.0 < info["ccer_regret"] <= 10.0 * 0.05 + 1e-9
        assert info["neighbour_reward_min"] == pytest.approx(observed - info["ccer_regret"], abs=1e-6)
        obs = next_obs
        if terminated or truncated:
            break
    with pytest.raises(InvalidArgumentError):
        RadPPO.wrap(gym.make("CartPole-v1"), _cartpole_oracle(), eps=0.05, output="regret")


def test_seeded_runs_replay_exactly() -> None:
    a = RadPPO("MlpPolicy", _cartpole(), seed=5, **SMALL).learn(256)
    b = RadPPO("MlpPolicy", _cartpole(), seed=5, **SMALL).learn(256)
    for x, y in zip(a.ccer_critic.state_dict().values(), b.ccer_critic.state_dict().values()):
        assert th.equal(x, y)
    for x, y in zip(a.policy.state_dict().values(), b.policy.state_dict().values()):
        assert th.equal(x, y)
    # The control: another seed trains other weights (the equalities above are not trivially true).
    c = RadPPO("MlpPolicy", _cartpole(), seed=6, **SMALL).learn(256)
    assert not all(th.equal(x, y) for x, y in zip(a.ccer_critic.state_dict().values(), c.ccer_critic.state_dict().values()))
    assert not all(th.equal(x, y) for x, y in zip(a.policy.state_dict().values(), c.policy.state_dict().values()))


# --------------------------------------------------------------------------- the Q proxy


def test_qproxy_source_trains_on_a_plain_env_continuous() -> None:
    model = RadPPO("MlpPolicy", "Pendulum-v1", regret_source="qproxy", qproxy_kwargs=dict(tau=0.05), seed=0, **SMALL)
    model.learn(2 * SMALL["n_steps"])
    assert isinstance(model.qproxy, QProxyOracle)
    assert model.qproxy.n_updates == 2 * 2 * 10  # 2 rollouts x 2 minibatches x 10 epochs
    assert np.all(np.isfinite(model.rollout_buffer.regrets))
    # The proxy's regret of the rollout's steps: the taken action against the actions the
    # neighbourhood can induce, never negative, and not all zero.
    obs = model.rollout_buffer.observations.reshape(-1, 3)
    acts = model.rollout_buffer.env_actions.reshape(-1, 1)
    regrets = model.qproxy.regret(obs, acts, model.qproxy.admissible_actions(obs, model._env_actions))
    assert np.all(regrets >= 0) and regrets.max() > 0


def _fit_chain(candidates: np.ndarray) -> QProxyOracle:
    """z in {0.2, 0.8} stays put, r(z, a) = a·z, γ = 0.5; the next actions are ``candidates``."""
    proxy = QProxyOracle(
        spaces.Box(0.0, 1.0, (1,), np.float32), spaces.Discrete(2), gamma=0.5, lr=3e-3, tau=0.05, epochs=20, seed=0
    )
    rng = np.random.default_rng(0)
    for _ in range(12):
        z = rng.choice([0.2, 0.8], 256).astype(np.float32)[:, None]
        a = rng.integers(0, 2, 256)
        proxy.update(z, a, a * z[:, 0], next_observations=z, dones=np.zeros(256), next_action_candidates=np.tile(candidates, (256, 1)))
    return proxy


def test_qproxy_learns_the_worst_case_q_and_its_one_step_reward() -> None:
    z = np.array([[0.2], [0.8], [0.2], [0.8]], dtype=np.float32)
    a = np.array([1, 1, 0, 0])
    # Only action 1 can follow: Q(z, 1) = z / (1 − γ), Q(z, 0) = γ·z / (1 − γ).
    nominal = _fit_chain(np.array([1]))
    np.testing.assert_allclose(nominal.q_values(z, a), [0.4, 1.6, 0.2, 0.8], atol=0.03)
    # Either action can follow and the worse is assumed: Q(z, 1) = z, Q(z, 0) = 0.
    worst = _fit_chain(np.array([0, 1]))
    np.testing.assert_allclose(worst.q_values(z, a), [0.2, 0.8, 0.0, 0.0], atol=0.03)
    # Both imply the true one-step reward R(z, a) = a·z ...
    for proxy in (nominal, worst):
        np.testing.assert_allclose(proxy.rewards(z, a), [0.2, 0.8, 0.0, 0.0], atol=0.03)
    # ... and the regret of action 1 against an inducible action 0 is the reward it would lose.
    np.testing.assert_allclose(worst.regret(z[:2], a[:2], np.zeros((2, 1), dtype=np.int64)), [0.2, 0.8], atol=0.03)
    np.testing.assert_array_equal(worst.regret(z[2:], a[2:], np.ones((2, 1), dtype=np.int64)), [0.0, 0.0])


def test_qproxy_refuses_updates_without_next_states() -> None:
    proxy = QProxyOracle(spaces.Box(0.0, 1.0, (1,), np.float32), spaces.Discrete(2), seed=0)
    with pytest.raises(rw.error.OracleError, match="next_observations"):
        proxy.update(np.zeros((4, 1), np.float32), np.zeros(4, np.int64), np.zeros(4))


# --------------------------------------------------------------------------- save, load, resume


@pytest.mark.parametrize("source", ["wrapper", "qproxy"])
def test_save_load_resume_round_trip(tmp_path: os.PathLike[str], source: str) -> None:
    env = _cartpole() if source == "wrapper" else gym.make("CartPole-v1")
    model = RadPPO("MlpPolicy", env, regret_source=source, terminal_regret="bootstrap", seed=0, **SMALL).learn(SMALL["n_steps"])
    path = os.path.join(str(tmp_path), "rad.zip")
    model.save(path)
    loaded = RadPPO.load(path, env=env)
    obs = np.random.default_rng(0).uniform(-0.2, 0.2, (16, 4)).astype(np.float32)
    np.testing.assert_array_equal(model.predict(obs, deterministic=True)[0], loaded.predict(obs, deterministic=True)[0])
    with th.no_grad():
        assert th.equal(model.ccer_critic(th.as_tensor(obs)), loaded.ccer_critic(th.as_tensor(obs)))
    assert loaded.regret_source == source and loaded.ccer_weight_max == model.ccer_weight_max
    assert loaded.terminal_regret == "bootstrap"
    if source == "qproxy":
        acts = np.zeros(16, dtype=np.int64)
        np.testing.assert_array_equal(model.qproxy.rewards(obs, acts), loaded.qproxy.rewards(obs, acts))
        assert loaded.qproxy.n_updates == model.qproxy.n_updates
    loaded.learn(SMALL["n_steps"], reset_num_timesteps=False)
    assert loaded.num_timesteps == 2 * SMALL["n_steps"]


def test_a_saved_rad_ppo_is_told_from_a_ppo_without_its_run_config(tmp_path: "os.PathLike[str]") -> None:
    # A RAD-CHT level's agent.zip has no `rad train` config.json beside it: the zip alone must say RAD-PPO,
    # or the bench's WC adversary against a rad-cht victim is refused ("--victim-algo rad-ppo does not match").
    from rad_wrappers.attack_train import infer_victim_algo

    RadPPO("MlpPolicy", _cartpole(), seed=0, **SMALL).save(os.path.join(tmp_path, "rad.zip"))
    PPO("MlpPolicy", _cartpole(), seed=0, **SMALL).save(os.path.join(tmp_path, "ppo.zip"))
    assert infer_victim_algo(os.path.join(tmp_path, "rad.zip")) == "rad-ppo"
    assert infer_victim_algo(os.path.join(tmp_path, "ppo.zip")) == "ppo"
