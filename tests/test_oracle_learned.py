"""LearnedRewardModel and for_env: fitting known rewards, real envs, images, seeding, errors, persistence."""

from __future__ import annotations

import os

import gymnasium as gym
import numpy as np
import pytest
import torch
from gymnasium import spaces

from rad_wrappers.error import DtypeError, InvalidArgumentError, RadError, ShapeError, SpaceNotSupportedError
from rad_wrappers.oracles import LearnedRewardModel, RewardOracle, for_env

OBS4 = spaces.Box(-1.0, 1.0, shape=(4,), dtype=np.float32)


@pytest.fixture(autouse=True, scope="module")
def _one_thread():
    before = torch.get_num_threads()
    torch.set_num_threads(1)
    yield
    torch.set_num_threads(before)


def _closed_form(s: np.ndarray, a: np.ndarray, action_space: spaces.Space) -> np.ndarray:
    """A reward known in closed form: quadratic in the observation, with an action-dependent term."""
    base = s[:, 0] * s[:, 1] + 0.5 * s[:, 3] ** 2
    if isinstance(action_space, spaces.Discrete):
        return base + (a - 1) * s[:, 2] + 0.3 * a
    if isinstance(action_space, spaces.MultiDiscrete):
        return base + (a[:, 0] - 0.5) * s[:, 2] - 0.5 * (a[:, 1] == 2)
    return base + a[:, 0] * s[:, 2] - 0.5 * a[:, 1] ** 2


def _sample_actions(space: spaces.Space, n: int) -> np.ndarray:
    return np.array([space.sample() for _ in range(n)])


def _rollouts(env: gym.Env, n: int, seed: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """``n`` random-action transitions ``(s_t, a_t, r_t)``, resetting at episode ends."""
    obs_list: list[np.ndarray] = []
    act_list: list[np.ndarray] = []
    rew_list: list[float] = []
    obs, _ = env.reset(seed=seed)
    env.action_space.seed(seed)
    while len(rew_list) < n:
        action = env.action_space.sample()
        nxt, reward, terminated, truncated, _ = env.step(action)
        obs_list.append(obs)
        act_list.append(action)
        rew_list.append(float(reward))
        obs = env.reset()[0] if terminated or truncated else nxt
    return np.array(obs_list), np.array(act_list), np.array(rew_list, dtype=np.float64)


def _fit(model: LearnedRewardModel, obs: np.ndarray, act: np.ndarray, rew: np.ndarray, chunk: int) -> None:
    for i in range(0, len(rew), chunk):
        model.update(obs[i : i + chunk], act[i : i + chunk], rew[i : i + chunk])


# --------------------------------------------------------------------------- learning


@pytest.mark.parametrize(
    "action_space",
    [spaces.Discrete(3), spaces.MultiDiscrete([2, 3]), spaces.Box(-1.0, 1.0, shape=(2,), dtype=np.float32)],
    ids=["discrete", "multidiscrete", "box"],
)
def test_fits_closed_form_reward(action_space):
    rng = np.random.default_rng(1)
    action_space.seed(1)
    model = LearnedRewardModel(OBS4, action_space, gradient_steps=4, seed=0)
    assert not model.is_fitted
    s = rng.uniform(-1, 1, (4000, 4))
    a = _sample_actions(action_space, 4000)
    _fit(model, s, a, _closed_form(s, a, action_space), chunk=16)
    assert model.n_seen == 4000 and model.is_fitted and model.n_updates == 4 * (250 - 15)
    s_test = rng.uniform(-1, 1, (2000, 4))
    a_test = _sample_actions(action_space, 2000)
    r_test = _closed_form(s_test, a_test, action_space)
    pred = model(s_test, a_test)
    assert pred.dtype == np.float64 and pred.shape == (2000,)
    # measured 0.3% (discrete), 0.2% (multidiscrete), 1.1% (box) of the variance
    assert np.mean((pred - r_test) ** 2) < 0.05 * np.var(r_test)


def test_dict_observations_are_flattened():
    space = spaces.Dict({"pos": spaces.Box(-1.0, 1.0, shape=(2,), dtype=np.float32), "mode": spaces.Discrete(3)})
    space.seed(3)
    model = LearnedRewardModel(space, spaces.Discrete(2), gradient_steps=4, seed=0)
    samples = [space.sample() for _ in range(2000)]
    flat = np.stack([spaces.flatten(space, x) for x in samples])
    act = np.random.default_rng(3).integers(0, 2, 2000)
    rew = np.array([x["pos"][0] * (x["mode"] - 1) for x in samples]) + act
    _fit(model, flat[:1500], act[:1500], rew[:1500], chunk=16)
    pred = model(flat[1500:], act[1500:])
    assert np.mean((pred - rew[1500:]) ** 2) < 0.05 * np.var(rew[1500:])
    with pytest.raises(ShapeError, match="flatten"):
        model.rewards(flat[:3, :4], act[:3])


def test_cartpole_constant_reward_is_learned():
    env = gym.make("CartPole-v1")
    obs, act, rew = _rollouts(env, 1500, seed=0)
    assert np.all(rew == 1.0)
    model = for_env(env, seed=0)
    assert isinstance(model, LearnedRewardModel)
    _fit(model, obs[:1000], act[:1000], rew[:1000], chunk=1)
    assert model.n_updates == 1000 - 255
    pred = model(obs[1000:], act[1000:])
    assert np.max(np.abs(pred - 1.0)) < 1e-3


def test_hopper_reward_correlates_with_true_reward():
    env = gym.make("Hopper-v5")
    obs, act, rew = _rollouts(env, 6000, seed=0)
    model = LearnedRewardModel(env.observation_space, env.action_space, seed=0)
    _fit(model, obs[:5000], act[:5000], rew[:5000], chunk=8)
    pred = model(obs[5000:], act[5000:])
    corr = np.corrcoef(pred, rew[5000:])[0, 1]
    # measured 0.974-0.977 over seeds 0-2 (MSE 4.7-5.1% of the variance)
    assert corr > 0.9


# --------------------------------------------------------------------------- images


def test_pong_frame_stack_goes_through_the_cnn():
    import ale_py
    from gymnasium.wrappers import FrameStackObservation

    gym.register_envs(ale_py)
    env = FrameStackObservation(gym.make("ALE/Pong-v5", obs_type="grayscale"), 4)
    model = for_env(env, seed=0, batch_size=16, warmup=32, train_every=8, buffer_size=500)
    assert isinstance(model, LearnedRewardModel) and model.layout.image == "chw"
    obs, act, rew = _rollouts(env, 200, seed=0)
    assert obs.shape == (200, 4, 210, 160) and obs.dtype == np.uint8
    _fit(model, obs, act, rew, chunk=1)
    assert model.n_updates == sum(1 for call in range(32, 201) if call % 8 == 0)  # buffer full enough from call 32
    pred = model(obs[:12], np.arange(12) % 6)
    assert pred.shape == (12,) and np.all(np.isfinite(pred))
    assert len(np.unique(pred)) > 1


@pytest.mark.parametrize(
    "shape, layout",
    [((10, 12), "hw"), ((3, 10, 12), "chw"), ((10, 12, 3), "hwc"), ((2, 10, 12, 3), "shwc"), ((2, 3, 10, 12), "schw")],
)
def test_image_layouts(shape, layout):
    space = spaces.Box(0, 255, shape=shape, dtype=np.uint8)
    model = LearnedRewardModel(space, spaces.Discrete(2), batch_size=8, warmup=8, seed=0)
    assert model.layout.image == layout
    assert (model.layout.height, model.layout.width) == (10, 12)
    frames = np.random.default_rng(0).integers(0, 256, (16,) + shape, dtype=np.uint8)
    model.update(frames, np.zeros(16, dtype=np.int64), np.linspace(0, 1, 16))
    assert model.n_updates == 1
    assert model(frames[:5], np.ones(5, dtype=np.int64)).shape == (5,)


def test_cnn_fits_a_pixel_reward():
    space = spaces.Box(0, 255, shape=(12, 12, 1), dtype=np.uint8)
    rng = np.random.default_rng(2)

    def draw(n):
        return (rng.uniform(size=(n, 12, 12, 1)) * rng.uniform(size=(n, 1, 1, 1)) * 255).astype(np.uint8)

    def reward(x, a):  # brightness of the left half, signed by the action
        return x[:, :, :6].mean(axis=(1, 2, 3)) / 255 * (2 * a - 1)

    model = LearnedRewardModel(space, spaces.Discrete(2), batch_size=64, warmup=64, gradient_steps=2, seed=0)
    for _ in range(150):
        x, a = draw(16), rng.integers(0, 2, 16)
        model.update(x, a, reward(x, a))
    x, a = draw(1000), rng.integers(0, 2, 1000)
    r = reward(x, a)
    # measured 0.2% of the variance
    assert np.mean((model(x, a) - r) ** 2) < 0.05 * np.var(r)


# --------------------------------------------------------------------------- seeding


def _trained(seed: int | None, n: int = 600) -> LearnedRewardModel:
    rng = np.random.default_rng(7)
    model = LearnedRewardModel(OBS4, spaces.Discrete(3), hidden=(32, 32), batch_size=64, warmup=64, seed=seed)
    for _ in range(n // 20):
        s, a = rng.uniform(-1, 1, (20, 4)), rng.integers(0, 3, 20)
        model.update(s, a, _closed_form(s, a, spaces.Discrete(3)))
    return model


def _probe() -> tuple[np.ndarray, np.ndarray]:
    rng = np.random.default_rng(99)
    return rng.uniform(-1, 1, (50, 4)), rng.integers(0, 3, 50)


def test_same_seed_same_predictions_bit_for_bit():
    s, a = _probe()
    first, second = _trained(5), _trained(5)
    assert first.n_updates == second.n_updates > 0
    np.testing.assert_array_equal(first(s, a), second(s, a))
    assert not np.array_equal(first(s, a), _trained(6)(s, a))


def test_different_seed_different_initial_predictions():
    s, a = _probe()
    p0 = LearnedRewardModel(OBS4, spaces.Discrete(3), seed=0)(s, a)
    np.testing.assert_array_equal(p0, LearnedRewardModel(OBS4, spaces.Discrete(3), seed=0)(s, a))
    assert not np.allclose(p0, LearnedRewardModel(OBS4, spaces.Discrete(3), seed=1)(s, a))


def test_seed_none_is_recorded_and_reproducible():
    s, a = _probe()
    drawn = _trained(None)
    assert isinstance(drawn.seed, int)
    np.testing.assert_array_equal(drawn(s, a), _trained(drawn.seed)(s, a))


def test_global_random_state_is_untouched():
    torch_state, np_state = torch.get_rng_state(), np.random.get_state()
    _trained(3)
    assert torch.equal(torch_state, torch.get_rng_state())
    after = np.random.get_state()
    assert np_state[0] == after[0] and np.array_equal(np_state[1], after[1]) and np_state[2:] == after[2:]


# --------------------------------------------------------------------------- updates and buffer


def test_train_every_and_warmup_schedule():
    model = LearnedRewardModel(OBS4, spaces.Discrete(3), batch_size=8, warmup=10, train_every=3, gradient_steps=2, seed=0)
    rng = np.random.default_rng(0)
    for call in range(1, 13):
        model.update(rng.uniform(-1, 1, (2, 4)), rng.integers(0, 3, 2), rng.normal(size=2))
        # buffer reaches warmup (10) at call 5; training on calls 6, 9, 12
        assert model.n_updates == 2 * sum(1 for c in (6, 9, 12) if c <= call)
    assert np.isfinite(model.last_loss)


def test_frozen_model_ignores_updates():
    model = _trained(0)
    seen, updates = model.n_seen, model.n_updates
    s, a = _probe()
    before = model(s, a)
    model.frozen = True
    model.update(s, a, np.full(50, 100.0))
    assert (model.n_seen, model.n_updates) == (seen, updates)
    np.testing.assert_array_equal(before, model(s, a))


def test_ring_buffer_keeps_the_most_recent_transitions():
    model = LearnedRewardModel(OBS4, spaces.Discrete(3), buffer_size=100, warmup=50, batch_size=16, seed=0)
    rng = np.random.default_rng(0)
    rewards = np.arange(250, dtype=np.float64)
    model.update(rng.uniform(-1, 1, (150, 4)), rng.integers(0, 3, 150), rewards[:150])
    model.update(rng.uniform(-1, 1, (100, 4)), rng.integers(0, 3, 100), rewards[150:])
    kept = model.state_dict(include_buffer=True)["buffer"]["rew"].numpy()
    assert model.n_seen == 250
    assert sorted(kept.tolist()) == list(range(150, 250))


# --------------------------------------------------------------------------- bad input


@pytest.mark.parametrize(
    "kwargs, arg",
    [
        ({"lr": 0.0}, "lr"),
        ({"lr": -1e-3}, "lr"),
        ({"lr": float("nan")}, "lr"),
        ({"batch_size": 0}, "batch_size"),
        ({"buffer_size": 0}, "buffer_size"),
        ({"train_every": 0}, "train_every"),
        ({"gradient_steps": 0}, "gradient_steps"),
        ({"warmup": -1}, "warmup"),
        ({"warmup": 200, "buffer_size": 100}, "warmup"),
        ({"hidden": (64, 0)}, "hidden"),
        ({"hidden": 64}, "hidden"),
        ({"batch_size": 2.5}, "batch_size"),
        ({"batch_size": True}, "batch_size"),
        ({"seed": -1}, "seed"),
        ({"device": "no-such-device"}, "device"),
    ],
)
def test_bad_hyperparameters(kwargs, arg):
    with pytest.raises(InvalidArgumentError) as info:
        LearnedRewardModel(OBS4, spaces.Discrete(3), **kwargs)
    assert info.value.arg == arg and f"`{arg}`" in str(info.value)
    assert isinstance(info.value, ValueError)


@pytest.mark.parametrize(
    "obs_space, act_space, arg",
    [
        (spaces.Discrete(5), spaces.Discrete(2), "observation_space"),
        (spaces.MultiBinary(3), spaces.Discrete(2), "observation_space"),
        (spaces.Text(5), spaces.Discrete(2), "observation_space"),
        (spaces.Dict({"s": spaces.Sequence(spaces.Discrete(2))}), spaces.Discrete(2), "observation_space"),
        (OBS4, spaces.MultiBinary(2), "action_space"),
        (OBS4, spaces.Tuple([spaces.Discrete(2)]), "action_space"),
        ("Box(4)", spaces.Discrete(2), "observation_space"),
    ],
)
def test_unsupported_spaces(obs_space, act_space, arg):
    with pytest.raises(SpaceNotSupportedError) as info:
        LearnedRewardModel(obs_space, act_space)
    assert info.value.arg == arg and isinstance(info.value, TypeError)


def test_bad_batches():
    model = LearnedRewardModel(OBS4, spaces.Discrete(3), seed=0)
    s, a = _probe()
    cases = [
        (lambda: model.update(s[0], a[:1], [0.0]), ShapeError, "observations"),  # no batch axis
        (lambda: model.update(s[:, :3], a, np.zeros(50)), ShapeError, "observations"),
        (lambda: model.rewards(s[:, None], a), ShapeError, "observations"),
        (lambda: model.update(s, a[:10], np.zeros(50)), ShapeError, "actions"),
        (lambda: model.update(s, a, np.zeros(49)), ShapeError, "rewards"),
        (lambda: model.update(s, a, np.full(50, np.nan)), InvalidArgumentError, "rewards"),
        (lambda: model.update(np.full((50, 4), np.nan), a, np.zeros(50)), InvalidArgumentError, "observations"),
        (lambda: model.rewards(s, a + 3), InvalidArgumentError, "actions"),
        (lambda: model.rewards(s, a + 0.5), InvalidArgumentError, "actions"),
        (lambda: model.rewards(s.astype(str), a), DtypeError, "observations"),
    ]
    for call, error, arg in cases:
        with pytest.raises(error) as info:
            call()
        assert info.value.arg == arg
    assert model.n_seen == 0


def test_box_action_shape_is_checked():
    model = LearnedRewardModel(OBS4, spaces.Box(-1.0, 1.0, shape=(2,), dtype=np.float32), seed=0)
    s, _ = _probe()
    with pytest.raises(ShapeError, match=r"\(50, \*\(2,\)\)"):
        model.rewards(s, np.zeros((50, 3)))
    with pytest.raises(InvalidArgumentError):
        model.rewards(s, np.full((50, 2), np.inf))


def test_for_env_rejects_non_envs():
    with pytest.raises(InvalidArgumentError) as info:
        for_env(object())
    assert info.value.arg == "env"


def test_for_env_uses_single_spaces_of_a_vector_env():
    envs = gym.make_vec("CartPole-v1", num_envs=2, vectorization_mode="sync")
    model = for_env(envs, seed=0, hidden=(16,))
    assert isinstance(model, RewardOracle) and model.layout.shape == (4,) and model.hidden == (16,)
    obs, _ = envs.reset(seed=0)
    model.update(obs, np.array([0, 1]), np.ones(2))
    assert model.n_seen == 2


# --------------------------------------------------------------------------- persistence


def test_save_load_round_trip(tmp_path):
    s, a = _probe()
    model = _trained(11)
    path = tmp_path / "reward.pt"
    model.save(path, include_buffer=True)
    assert sorted(os.listdir(tmp_path)) == ["reward.pt"]  # no temporary file left behind
    restored = LearnedRewardModel(OBS4, spaces.Discrete(3), hidden=(32, 32), batch_size=64, warmup=64, seed=123)
    assert not np.array_equal(restored(s, a), model(s, a))
    assert restored.load(path) is restored
    np.testing.assert_array_equal(restored(s, a), model(s, a))
    assert (restored.n_seen, restored.n_updates, restored.is_fitted) == (model.n_seen, model.n_updates, True)
    # with the buffer and the minibatch RNG saved, training goes on exactly as the original's
    rng = np.random.default_rng(5)
    for _ in range(3):
        s2, a2 = rng.uniform(-1, 1, (20, 4)), rng.integers(0, 3, 20)
        r2 = _closed_form(s2, a2, spaces.Discrete(3))
        model.update(s2, a2, r2)
        restored.update(s2, a2, r2)
    np.testing.assert_array_equal(restored(s, a), model(s, a))


def test_load_without_buffer_and_into_a_mismatched_model(tmp_path):
    s, a = _probe()
    model = _trained(2)
    model.save(tmp_path / "m.pt")
    state = torch.load(tmp_path / "m.pt", weights_only=True)
    assert state["buffer"] is None
    again = LearnedRewardModel(OBS4, spaces.Discrete(3), hidden=(32, 32), seed=9).load(tmp_path / "m.pt")
    np.testing.assert_array_equal(again(s, a), model(s, a))
    for other in (
        LearnedRewardModel(OBS4, spaces.Discrete(4), hidden=(32, 32)),
        LearnedRewardModel(OBS4, spaces.Discrete(3), hidden=(64, 64)),
        LearnedRewardModel(spaces.Box(-1.0, 1.0, shape=(5,)), spaces.Discrete(3), hidden=(32, 32)),
    ):
        with pytest.raises(ShapeError) as info:
            other.load(tmp_path / "m.pt")
        assert info.value.arg == "state"
    with pytest.raises(RadError):
        again.load_state_dict({"format": 0})


def test_predictions_change_only_when_the_model_trains(tmp_path):
    s, a = _probe()
    model = LearnedRewardModel(OBS4, spaces.Discrete(3), hidden=(32, 32), batch_size=16, warmup=40, train_every=3, seed=4)
    before = model(s, a)
    rng = np.random.default_rng(0)
    for _ in range(3):  # 30 transitions stored, below warmup: no training, same answers
        s2, a2 = rng.uniform(-1, 1, (10, 4)), rng.integers(0, 3, 10)
        model.update(s2, a2, _closed_form(s2, a2, spaces.Discrete(3)))
    np.testing.assert_array_equal(model(s, a), before)
    while model.n_updates == 0:
        s2, a2 = rng.uniform(-1, 1, (10, 4)), rng.integers(0, 3, 10)
        model.update(s2, a2, _closed_form(s2, a2, spaces.Discrete(3)))
    trained = model(s, a)
    assert not np.array_equal(trained, before)
    # One more stored batch between training steps: answers unchanged, and a save taken now reloads them.
    s2, a2 = rng.uniform(-1, 1, (10, 4)), rng.integers(0, 3, 10)
    model.update(s2, a2, _closed_form(s2, a2, spaces.Discrete(3)) + 5.0)
    np.testing.assert_array_equal(model(s, a), trained)
    model.save(tmp_path / "m.pt")
    again = LearnedRewardModel(OBS4, spaces.Discrete(3), hidden=(32, 32), seed=9).load(tmp_path / "m.pt")
    np.testing.assert_array_equal(again(s, a), trained)
