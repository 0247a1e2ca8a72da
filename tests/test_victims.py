"""Victims: from_sb3 picks the right adapter, actions match SB3, normalisation round trip, critics, bad input."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest
import torch
from gymnasium import spaces
from stable_baselines3 import A2C, DQN, PPO, SAC, TD3
from stable_baselines3.common.vec_env import DummyVecEnv, VecNormalize

from rad_wrappers import error
from rad_wrappers.victims import TorchVictim, from_sb3

torch.set_num_threads(1)


def _obs(space: spaces.Box, n: int, seed: int = 0) -> np.ndarray:
    """``n`` observations inside ``space`` (unbounded features drawn in [-3, 3])."""
    rng = np.random.default_rng(seed)
    low = np.maximum(space.low, -3.0)
    high = np.minimum(space.high, 3.0)
    return rng.uniform(low, high, size=(n,) + space.shape).astype(space.dtype)


CASES = [
    (DQN, "CartPole-v1", "q", "q"),
    (PPO, "CartPole-v1", "logits", "v"),
    (A2C, "CartPole-v1", "logits", "v"),
    (PPO, "Pendulum-v1", "gaussian", "v"),
    (A2C, "Pendulum-v1", "gaussian", "v"),
    (SAC, "Pendulum-v1", "deterministic", "q"),
    (TD3, "Pendulum-v1", "deterministic", "q"),
]


@pytest.mark.parametrize("algo, env_id, kind, critic", CASES, ids=[f"{c[0].__name__}-{c[1]}" for c in CASES])
def test_from_sb3_picks_the_kind_and_acts_like_sb3(algo: type, env_id: str, kind: str, critic: str) -> None:
    env = gym.make(env_id)
    model = algo("MlpPolicy", env, seed=0, device="cpu")
    victim = from_sb3(model)
    assert victim.kind == kind and victim.critic == critic
    assert victim.discrete == isinstance(env.action_space, spaces.Discrete)
    obs = _obs(env.observation_space, 16)
    expected, _ = model.predict(obs, deterministic=True)
    np.testing.assert_allclose(victim.act(obs), expected, atol=1e-6)
    z = victim.tensor(victim.to_policy_space(obs))
    scores = victim.scores(z)
    assert scores.shape == (16, 2 if victim.discrete else 1) and scores.requires_grad
    assert victim.value(z).shape == (16,)
    if kind == "deterministic" and algo is TD3:
        with pytest.raises(error.SpaceNotSupportedError):
            victim.distribution(z)
    else:
        dist = victim.distribution(z)
        assert dist.batch_shape == (16,)
        sample = dist.sample()
        if kind == "deterministic":  # SAC: the squashed Gaussian stays inside the action bounds
            assert torch.all(sample.abs() <= 2.0) and sample.shape == (16, 1)


def test_dqn_value_gathers_and_maxes_and_temperature_softens() -> None:
    victim = from_sb3(DQN("MlpPolicy", gym.make("CartPole-v1"), seed=0, device="cpu"))
    z = victim.tensor(_obs(victim.observation_space, 8))
    q = victim.scores(z)
    a = torch.tensor([0, 1] * 4)
    torch.testing.assert_close(victim.value(z, a), q.gather(1, a[:, None])[:, 0])
    torch.testing.assert_close(victim.value(z), q.max(dim=1).values)
    victim.temperature = 0.5
    torch.testing.assert_close(victim.distribution(z).probs, torch.softmax(q / 0.5, dim=1))


def test_q_critics_take_env_unit_actions() -> None:
    env = gym.make("Pendulum-v1")
    model = TD3("MlpPolicy", env, seed=0, device="cpu")
    victim = from_sb3(model)
    z = victim.tensor(_obs(env.observation_space, 5))
    a = torch.full((5, 1), 2.0)  # the upper bound: scaled to 1 for the critic
    q1, q2 = model.policy.critic(z, torch.ones(5, 1))
    torch.testing.assert_close(victim.value(z, a), torch.minimum(q1, q2)[:, 0])
    with pytest.raises(error.ShapeError):
        victim.value(z, torch.ones(5, 2))
    ppo = from_sb3(PPO("MlpPolicy", env, seed=0, device="cpu"))
    with pytest.raises(error.InvalidArgumentError):
        ppo.value(z, a)


def _vec_normalize(seed: int = 0) -> VecNormalize:
    venv = VecNormalize(DummyVecEnv([lambda: gym.make("Pendulum-v1")]), clip_obs=1.0)
    venv.seed(seed)
    venv.reset()
    rng = np.random.default_rng(seed)
    for _ in range(40):
        venv.step(rng.uniform(-2, 2, size=(1, 1)).astype(np.float32))
    venv.training = False
    return venv


def test_vec_normalize_round_trip_is_identity_up_to_clipping() -> None:
    venv = _vec_normalize()
    victim = from_sb3(PPO("MlpPolicy", gym.make("Pendulum-v1"), seed=0, device="cpu"), vec_normalize=venv)
    assert victim.normalised and victim.unit == 1.0
    obs = _obs(victim.observation_space, 200, seed=1)
    z = victim.to_policy_space(obs)
    np.testing.assert_allclose(z, venv.normalize_obs(obs), atol=1e-6)
    back = victim.from_policy_space(z)
    inside = np.abs(z) < 1.0
    assert inside.any() and (~inside).any(), "the case must hold clipped and unclipped features"
    np.testing.assert_allclose(back[inside], obs[inside], rtol=1e-6, atol=1e-6)
    # Clipped features come back at the clip boundary's preimage.
    np.testing.assert_allclose(victim.to_policy_space(back)[~inside], np.sign(z[~inside]) * 1.0)
    np.testing.assert_allclose(victim.policy_low, venv.normalize_obs(victim.observation_space.low[None])[0], atol=1e-6)
    np.testing.assert_allclose(victim.policy_high, venv.normalize_obs(victim.observation_space.high[None])[0], atol=1e-6)
    # The same map from the raw statistics, and none when norm_obs is off.
    by_stats = from_sb3(victim.model, vec_normalize=(venv.obs_rms, venv.clip_obs, venv.epsilon))
    np.testing.assert_allclose(by_stats.to_policy_space(obs), z)
    venv.norm_obs = False
    assert not from_sb3(victim.model, vec_normalize=venv).normalised


def test_torch_victim_kinds_and_uint8_unit() -> None:
    torch.manual_seed(0)
    box = spaces.Box(-1.0, 1.0, (3,), np.float32)
    mean_net = torch.nn.Linear(3, 2)
    act_space = spaces.Box(-1.0, 1.0, (2,), np.float32)
    g = TorchVictim(mean_net, box, act_space, kind="gaussian", std=0.5, value_fn=lambda z: z.sum(dim=1))
    z = g.tensor(np.zeros((4, 3)))
    dist = g.distribution(z)
    torch.testing.assert_close(dist.base_dist.scale, torch.full((4, 2), 0.5))
    assert g.critic == "v" and g.value(z).shape == (4,)
    assert np.all(np.abs(g.act(np.full((4, 3), 1.0, np.float32))) <= 1.0)
    img = spaces.Box(0, 255, (1, 4, 4), np.uint8)
    q = TorchVictim(lambda x: torch.nn.functional.linear(x.flatten(1) / 255.0, torch.ones(3, 16)), img, spaces.Discrete(3), kind="q")
    assert q.unit == 255.0 and q.critic is None
    np.testing.assert_array_equal(q.policy_high, np.full((1, 4, 4), 255.0))
    with pytest.raises(error.SpaceNotSupportedError):
        q.value(q.tensor(np.zeros((1, 1, 4, 4))))


def test_attacks_do_not_leave_gradients_on_the_model() -> None:
    from rad_wrappers.attacks import PGD

    model = PPO("MlpPolicy", gym.make("CartPole-v1"), seed=0, device="cpu")
    victim = from_sb3(model)
    PGD(eps=0.1, seed=0).perturb(victim, _obs(victim.observation_space, 4))
    assert all(p.grad is None for p in model.policy.parameters())


def test_bad_input_raises_typed_errors() -> None:
    box = spaces.Box(-1.0, 1.0, (3,), np.float32)
    net = torch.nn.Linear(3, 2)
    with pytest.raises(error.UnknownChoiceError):
        TorchVictim(net, box, spaces.Discrete(2), kind="softmax")
    with pytest.raises(error.InvalidArgumentError, match="Discrete"):
        TorchVictim(net, box, spaces.Discrete(2), kind="gaussian")
    with pytest.raises(error.SpaceNotSupportedError):
        TorchVictim(net, spaces.Dict({"a": box}), spaces.Discrete(2))
    with pytest.raises(error.SpaceNotSupportedError):
        TorchVictim(net, spaces.Box(0, 9, (3,), np.int64), spaces.Discrete(2))
    with pytest.raises(error.SpaceNotSupportedError):
        TorchVictim(net, box, spaces.MultiDiscrete([2, 2]), kind="logits")
    with pytest.raises(error.InvalidArgumentError):
        TorchVictim(net, box, spaces.Box(-1, 1, (2,)), kind="gaussian", std=0.0)
    v = TorchVictim(net, box, spaces.Discrete(2))
    with pytest.raises(error.ShapeError):
        v.act(np.zeros((2, 4), np.float32))
    with pytest.raises(error.DtypeError):
        v.act(np.array([["a", "b", "c"]]))
    with pytest.raises(error.SpaceNotSupportedError):
        from_sb3(object())
    model = PPO("MlpPolicy", gym.make("Pendulum-v1"), seed=0, device="cpu")
    with pytest.raises(error.InvalidArgumentError):
        from_sb3(model, vec_normalize=[1, 2])
    venv = _vec_normalize()
    venv.obs_rms.mean = np.zeros(5)
    with pytest.raises(error.ShapeError):
        from_sb3(model, vec_normalize=venv)


def test_rad_drn_victim_acts_by_argmin_and_wrappers_share_victims() -> None:
    import copy

    from rad_wrappers.sb3 import RadDRN

    env = RadDRN.wrap(gym.make("CartPole-v1"), lambda o, a: np.ones(len(o)), 0.05, seed=0)
    model = RadDRN("MlpPolicy", env, learning_starts=10, seed=0)
    model.learn(50)
    victim = from_sb3(model)
    env.observation_space.seed(0)
    obs = np.stack([env.observation_space.sample() for _ in range(8)]).astype(np.float32)
    np.testing.assert_array_equal(victim.act(obs), model.predict(obs, deterministic=True)[0])
    assert copy.deepcopy(victim) is victim
