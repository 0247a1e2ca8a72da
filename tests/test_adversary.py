"""Adversary environments: both env checkers, the threat set the victim sees, fixed neighbourhood offsets,
PA-AD's director, seeding, per-episode mixture draws, replay through PolicyAttack, SB3 training, bad input."""

from __future__ import annotations

import warnings
from typing import Any

import gymnasium as gym
import numpy as np
import pytest
import torch
from gymnasium import spaces
from gymnasium.utils.env_checker import check_env as gym_check_env
from stable_baselines3 import DQN, PPO
from stable_baselines3.common.env_checker import check_env as sb3_check_env
from stable_baselines3.common.running_mean_std import RunningMeanStd

from rad_wrappers import error
from rad_wrappers.adversary import ADVERSARY_ID, AdversaryEnv, write_description
from rad_wrappers.attacks import PGD, AdversaryMap, PolicyAttack
from rad_wrappers.victims import RandomVictim, TorchVictim, Victim, from_sb3

torch.set_num_threads(1)

KINDS = ["neighbourhood", "continuous", "director"]
IMAGE_SHAPE = (1, 36, 36)  # channel-first and 36×36: the smallest image SB3's checker takes without advice


class ImageEnv(gym.Env[np.ndarray, Any]):
    """uint8 frames: a random image each step; the reward is the mean of the third of the image the action names."""

    metadata = {"render_modes": []}

    def __init__(self, horizon: int = 12) -> None:
        self.observation_space = spaces.Box(0, 255, IMAGE_SHAPE, np.uint8)
        self.action_space = spaces.Discrete(3)
        self.horizon = horizon
        self._t = 0

    def _frame(self) -> np.ndarray:
        return self.np_random.integers(0, 256, size=IMAGE_SHAPE, dtype=np.uint8)

    def reset(self, *, seed: int | None = None, options: dict[str, Any] | None = None) -> tuple[np.ndarray, dict[str, Any]]:
        super().reset(seed=seed)
        self._t = 0
        self._last = self._frame()
        return self._last, {}

    def step(self, action: int) -> tuple[np.ndarray, float, bool, bool, dict[str, Any]]:
        reward = float(self._last[:, 12 * int(action) : 12 * int(action) + 12].mean() / 255.0)
        self._t += 1
        self._last = self._frame()
        return self._last, reward, False, self._t >= self.horizon, {}


def image_victim() -> TorchVictim:
    torch.manual_seed(2)
    net = torch.nn.Sequential(torch.nn.Flatten(), torch.nn.Linear(int(np.prod(IMAGE_SHAPE)), 3))
    return TorchVictim(lambda x: net(x / 255.0), spaces.Box(0, 255, IMAGE_SHAPE, np.uint8), spaces.Discrete(3), kind="q")


_VICTIMS: dict[str, Victim] = {}


def victim_for(name: str) -> Victim:
    """Small untrained SB3 victims (built once): "cartpole" PPO (logits), "cartpole-dqn" (q), "hopper" PPO
    (gaussian), "hopper-norm" (the same under VecNormalize statistics), "image" (a linear Q net on uint8 frames)."""
    if name not in _VICTIMS:
        if name == "image":
            _VICTIMS[name] = image_victim()
        elif name == "highway":
            _VICTIMS[name] = from_sb3(DQN("MlpPolicy", base_env(name), seed=0, device="cpu", buffer_size=100))
        elif name == "cartpole-dqn":
            _VICTIMS[name] = from_sb3(DQN("MlpPolicy", gym.make("CartPole-v1"), seed=0, device="cpu", buffer_size=100))
        else:
            env = gym.make("CartPole-v1" if name == "cartpole" else "Hopper-v5")
            model = PPO("MlpPolicy", env, seed=0, device="cpu", n_steps=64, batch_size=32)
            norm = None
            if name == "hopper-norm":
                rms = RunningMeanStd(shape=(11,))
                rms.mean, rms.var = np.linspace(-0.5, 0.5, 11), np.linspace(0.2, 3.0, 11)
                norm = {"obs_rms": rms, "clip_obs": 10.0, "epsilon": 1e-8}
            _VICTIMS[name] = from_sb3(model, vec_normalize=norm)
    return _VICTIMS[name]


def base_env(name: str) -> gym.Env[Any, Any]:
    if name == "image":
        return gym.wrappers.TimeLimit(ImageEnv(), 50)
    if name == "highway":
        from rad_wrappers.evaluate import make_env

        return make_env("highway-fast-v0")
    return gym.make("CartPole-v1" if name.startswith("cartpole") else "Hopper-v5")


def checker_warnings(env: gym.Env[Any, Any]) -> set[str]:
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        gym_check_env(env, skip_render_check=True)
        sb3_check_env(env, warn=True, skip_render_check=True)
    return {str(w.message) for w in caught if issubclass(w.category, UserWarning)}


def rollout(env: AdversaryEnv, seed: int, steps: int, action_seed: int = 0) -> list[tuple[Any, ...]]:
    """(obs, reward, victim index, victim action, victim obs) per step under seeded random adversary actions."""
    env.action_space.seed(action_seed)
    obs, info = env.reset(seed=seed)
    out: list[tuple[Any, ...]] = [(obs.copy(), info["victim_index"])]
    for _ in range(steps):
        obs, reward, terminated, truncated, info = env.step(env.action_space.sample())
        out.append((obs.copy(), reward, info["victim_index"], np.asarray(info["victim_action"]).copy(), info["victim_obs"].copy()))
        if terminated or truncated:
            obs, info = env.reset()
            out.append((obs.copy(), info["victim_index"]))
    return out


def same(a: list[tuple[Any, ...]], b: list[tuple[Any, ...]]) -> bool:
    return len(a) == len(b) and all(len(x) == len(y) and all(np.array_equal(u, v) for u, v in zip(x, y)) for x, y in zip(a, b))


# -- checkers -----------------------------------------------------------------------------


@pytest.mark.parametrize("kind", KINDS)
@pytest.mark.parametrize("name", ["cartpole", "hopper", "image", pytest.param("highway", marks=pytest.mark.slow)])
def test_each_kind_passes_both_checkers_with_no_warnings_of_its_own(name: str, kind: str) -> None:
    victim = victim_for(name)
    env = AdversaryEnv(base_env(name), victim, kind, eps=0.05 if name != "image" else 8 / 255, k=6, seed=0)
    dim = int(np.prod(env.observation_space.shape or ()))
    width = {"cartpole": 2, "hopper": 3, "image": 3, "highway": 5}[name]
    assert env.action_space == (spaces.Discrete(6) if kind == "neighbourhood" else spaces.Box(-1, 1, (dim if kind == "continuous" else width,), np.float32))
    ours = checker_warnings(env)
    # The task's own warnings (CartPole's and Hopper's unbounded observation spaces) are not ours.
    theirs = checker_warnings(base_env(name))
    assert ours <= theirs, ours - theirs
    env.close()


@pytest.mark.slow
@pytest.mark.parametrize("kind", KINDS)
def test_atari_frames_work_with_every_kind(kind: str) -> None:
    pytest.importorskip("ale_py")
    space = spaces.Box(0, 255, (4, 84, 84), np.uint8)  # rad_wrappers.evaluate's Atari stack, which the env id gets
    torch.manual_seed(0)
    net = torch.nn.Sequential(torch.nn.Conv2d(4, 4, 8, stride=8), torch.nn.Flatten(), torch.nn.Linear(400, 6))
    victim = TorchVictim(lambda x: net(x / 255.0), space, spaces.Discrete(6), kind="q")
    env = AdversaryEnv("ALE/Pong-v5", victim, kind, eps=3 / 255, k=5, seed=0)
    assert env.observation_space == space
    assert checker_warnings(env) == set()
    env.action_space.seed(0)
    obs, _ = env.reset(seed=0)
    for _ in range(10):
        clean = obs
        obs, *_, info = env.step(env.action_space.sample())
        assert in_threat_set(victim, clean, info["victim_obs"], 3 / 255, "linf") and np.any(info["victim_obs"] != clean)
    env.close()


# -- the threat set -----------------------------------------------------------------------


def in_threat_set(victim: Victim, clean: np.ndarray, z: np.ndarray, eps: float, norm: str) -> bool:
    space = victim.observation_space
    if z.dtype != clean.dtype or z.shape != clean.shape or np.any(z < space.low) or np.any(z > space.high):
        return False
    d = (victim.to_policy_space(z) - victim.to_policy_space(clean)).reshape(-1) / (eps * victim.unit)
    return bool((np.abs(d).max() if norm == "linf" else np.linalg.norm(d)) <= 1 + 1e-9)


@pytest.mark.parametrize("norm", ["linf", "l2"])
@pytest.mark.parametrize("kind", KINDS)
@pytest.mark.parametrize("name", ["cartpole-dqn", "hopper-norm", "image"])
def test_every_observation_the_victim_sees_lies_in_the_ball_and_the_bounds(name: str, kind: str, norm: str) -> None:
    victim = victim_for(name)
    # An L2 ball of 8/255 over 1296 pixels moves each by under half a level, which rounding toward the
    # clean pixel undoes; 2.0 (510 levels in L2) moves them by about 14.
    eps = (8 / 255 if norm == "linf" else 2.0) if name == "image" else 0.3
    env = AdversaryEnv(base_env(name), victim, kind, eps=eps, norm=norm, k=5, seed=1)
    env.action_space.seed(0)
    obs, _ = env.reset(seed=0)
    moved = 0
    for _ in range(25):
        action = env.action_space.sample()
        clean = obs
        obs, _, terminated, truncated, info = env.step(action)
        z = info["victim_obs"]
        assert in_threat_set(victim, clean, z, eps, norm)
        # The reported norm is the size of the move the victim saw, in its policy space.
        d = (victim.to_policy_space(z) - victim.to_policy_space(clean)).reshape(-1) / victim.unit
        assert info["perturbation_norm"] == pytest.approx(np.abs(d).max() if norm == "linf" else np.linalg.norm(d), abs=1e-6)
        # The victim plays frozen on what it observes.
        np.testing.assert_array_equal(info["victim_action"], victim.act(z)[0])
        moved += int(np.any(z != clean))
        if terminated or truncated:
            obs, _ = env.reset()
    # Random adversary actions move the observation on nearly every step (measured: 23 to 25 of 25;
    # a director may pick the clean observation), so a constant output cannot pass.
    assert moved >= 20, moved


@pytest.mark.parametrize("sample_mode", ["sign", "uniform"])
def test_a_neighbourhood_index_means_the_same_offset_at_every_step(sample_mode: str) -> None:
    victim = victim_for("cartpole")
    env = AdversaryEnv("CartPole-v1", victim, "neighbourhood", eps=0.01, k=4, sample_mode=sample_mode, include_centre=True, seed=3)
    offsets = env.maps[0].offsets(victim)
    assert offsets.shape == (4, 4) and np.all(offsets[0] == 0)
    if sample_mode == "sign":
        np.testing.assert_allclose(np.abs(offsets[1:]), 0.01)
    else:
        assert np.abs(offsets).max() <= 0.01 and len({tuple(o) for o in offsets[1:]}) == 3
    for seed in (0, 1):
        obs, _ = env.reset(seed=seed)
        for t in range(12):
            i = t % 4
            clean = obs
            obs, *_, info = env.step(i)
            # CartPole's states here are far inside its bounds: z − s is offset i, up to float32 rounding toward s.
            np.testing.assert_allclose(info["victim_obs"].astype(np.float64) - clean, offsets[i], atol=1e-6)
    # Reseeding the map (as the attack wrappers do every episode) leaves the offsets, and a new env with the
    # same offset_seed draws the same ones: they belong to the map, not to the episode.
    env.maps[0].reseed(123)
    np.testing.assert_array_equal(env.maps[0].offsets(victim), offsets)
    again = AdversaryEnv("CartPole-v1", victim, "neighbourhood", eps=0.01, k=4, sample_mode=sample_mode, include_centre=True, seed=99,
                         offset_seed=env.offset_seed)  # fmt: skip
    np.testing.assert_array_equal(again.maps[0].offsets(victim), offsets)


def test_director_moves_the_victim_the_way_it_asks() -> None:
    space = spaces.Box(-5.0, 5.0, (4,), np.float32)
    torch.manual_seed(0)
    lin = torch.nn.Linear(4, 2)
    gaussian = TorchVictim(lin, space, spaces.Box(-1.0, 1.0, (2,), np.float32), kind="gaussian")
    obs = np.full((3, 4), 0.5, np.float32)
    d = np.array([[1.0, 0.0], [0.0, -1.0], [0.5, 0.5]])
    z = AdversaryMap(0.1, "director").apply(gaussian, obs, d)
    # Linear mean μ = Wz + b and one L∞ step: d·(μ(z) − μ(s)) = eps·‖Wᵀd‖₁ exactly.
    w = lin.weight.detach().numpy().astype(np.float64)
    gain = np.einsum("nd,nd->n", (z - obs).astype(np.float64) @ w.T, d)
    np.testing.assert_allclose(gain, 0.1 * np.abs(d @ w).sum(axis=1), rtol=1e-5)
    # Discrete: pushing the probability of one action up raises it, of the other lowers it.
    logits = TorchVictim(torch.nn.Linear(4, 3), space, spaces.Discrete(3), kind="logits")
    for steps in (1, 3):
        up = AdversaryMap(0.2, "director", director_steps=steps).apply(logits, obs, np.tile([1.0, 0.0, 0.0], (3, 1)))
        down = AdversaryMap(0.2, "director", director_steps=steps).apply(logits, obs, np.tile([-1.0, 0.0, 0.0], (3, 1)))
        with torch.no_grad():
            p = [torch.softmax(logits.scores(logits.tensor(x)), -1)[:, 0].numpy() for x in (obs, up, down)]
        assert np.all(p[1] > p[0]) and np.all(p[2] < p[0])


# -- seeding and mixtures -----------------------------------------------------------------


def test_same_seed_same_episode_and_rebuilds_from_recorded_args() -> None:
    base = gym.make("CartPole-v1")
    mixture = [victim_for("cartpole"), RandomVictim(base.observation_space, base.action_space, seed=0)]
    env = AdversaryEnv("CartPole-v1", mixture, "continuous", eps=0.2, weights=[0.5, 0.5], seed=7)
    first = rollout(env, seed=5, steps=200)
    assert same(first, rollout(env, seed=5, steps=200))
    assert not same(first, rollout(env, seed=6, steps=200))
    # Both victims played, and the random one's draws restart with the episode seed too.
    assert {row[-1] if len(row) == 2 else row[2] for row in first} == {0, 1}
    rebuilt = AdversaryEnv(**env._saved_kwargs)
    assert same(first, rollout(rebuilt, seed=5, steps=200))
    made = gym.make(ADVERSARY_ID, env="CartPole-v1", victim=mixture, kind="continuous", eps=0.2, seed=7)
    assert same(first, rollout(made.unwrapped, seed=5, steps=200))  # type: ignore[arg-type]
    assert same(first, rollout(gym.make(made.spec).unwrapped, seed=5, steps=200))  # type: ignore[arg-type]
    # The first reset without a seed takes the constructor's, so a seeded env is reproducible unseeded.
    a, b = (AdversaryEnv("CartPole-v1", victim_for("cartpole"), "neighbourhood", eps=0.1, seed=4) for _ in range(2))
    np.testing.assert_array_equal(a.reset()[0], b.reset()[0])


def test_mixture_victims_are_drawn_per_episode_with_the_weights() -> None:
    base = gym.make("CartPole-v1")
    victims = [RandomVictim(base.observation_space, base.action_space, seed=i) for i in range(3)]
    weights = np.array([1.0, 2.0, 5.0])
    env = AdversaryEnv(base, victims, "neighbourhood", eps=0.1, weights=weights, seed=0)
    n = 4000
    counts = np.zeros(3)
    env.reset(seed=11)
    for _ in range(n):
        _, info = env.reset()
        counts[info["victim_index"]] += 1
        assert env.victim is victims[info["victim_index"]]

    def chi2(p: np.ndarray) -> float:
        expected = n * p / p.sum()
        return float(((counts - expected) ** 2 / expected).sum())

    critical = 13.816  # chi-square, 2 degrees of freedom, p = 0.001
    assert chi2(weights) < critical
    # The test has power: the counts reject weights that are off (uniform, or the first two swapped).
    assert chi2(np.ones(3)) > critical and chi2(np.array([2.0, 1.0, 5.0])) > critical
    # The victim stays the same within an episode.
    _, info = env.reset(seed=3)
    index = info["victim_index"]
    for _ in range(10):
        *_, terminated, truncated, info = env.step(0)
        assert info["victim_index"] == index
        if terminated or truncated:
            break


# -- replay through PolicyAttack -----------------------------------------------------------


@pytest.mark.parametrize(("name", "kind"), [("cartpole", "neighbourhood"), ("cartpole", "continuous"), ("cartpole", "director"),
                                            ("hopper-norm", "director"), ("image", "neighbourhood")])  # fmt: skip
def test_adversary_env_and_loaded_policy_attack_see_the_same_observations(name: str, kind: str, tmp_path: Any) -> None:
    victim = victim_for(name)
    eps = 8 / 255 if name == "image" else 0.1
    env = AdversaryEnv(base_env(name), victim, kind, eps=eps, k=7, norm="l2", sample_mode="uniform", seed=2)
    if kind == "neighbourhood":
        adversary: Any = DQN("MlpPolicy", env, seed=0, device="cpu", buffer_size=10, exploration_initial_eps=0.0)
    else:
        adversary = PPO("MlpPolicy", env, seed=0, device="cpu", n_steps=16, batch_size=16)
    path = tmp_path / "final.zip"
    adversary.save(path)
    write_description(path, env.describe(), "dqn" if kind == "neighbourhood" else "ppo")
    attack = PolicyAttack.load(path)
    assert (attack.mode, attack.norm, attack.sample_mode, attack.offset_seed) == (kind, "l2", "uniform", env.offset_seed)
    obs, _ = env.reset(seed=0)
    for _ in range(15):
        action, _ = attack.adversary.predict(obs, deterministic=True)
        z_attack = attack.perturb(victim, obs)
        obs_next, *_, info = env.step(action)
        np.testing.assert_array_equal(info["victim_obs"], z_attack)
        obs = obs_next
    # Any action, not only the adversary's: the env's map and the attack's are the same map.
    env.action_space.seed(0)
    for _ in range(5):
        a = env.action_space.sample()
        np.testing.assert_array_equal(env.perturb(obs, a), attack.apply(victim, obs[None], np.asarray(a)[None])[0])


def test_policy_attack_load_refuses_what_it_cannot_rebuild(tmp_path: Any) -> None:
    victim = victim_for("cartpole")
    env = AdversaryEnv("CartPole-v1", victim, "neighbourhood", eps=0.1, k=3, seed=0)
    model = DQN("MlpPolicy", env, seed=0, device="cpu", buffer_size=10)
    (tmp_path / "checkpoints").mkdir()
    path = tmp_path / "checkpoints" / "step_10.zip"
    model.save(path)
    with pytest.raises(error.InvalidArgumentError, match="algo"):
        PolicyAttack.load(path)
    write_description(tmp_path, env.describe(), "dqn")
    assert PolicyAttack.load(path).k == 3  # adversary.json one folder up serves checkpoints/
    with pytest.warns(UserWarning, match="differs from the eps the adversary was trained at"):
        assert float(PolicyAttack.load(path, eps=0.05).eps) == 0.05
    with pytest.raises(error.InvalidArgumentError, match="contradicts"):
        PolicyAttack.load(path, mode="continuous")
    with pytest.raises(error.InvalidArgumentError, match="contradicts"):
        PolicyAttack.load(path, algo="ppo")
    assert PolicyAttack.load(path, "dqn", "index").mode == "neighbourhood"
    with pytest.raises(error.InvalidArgumentError):
        PolicyAttack.load(tmp_path / "missing.zip")
    with pytest.raises(error.InvalidArgumentError):
        write_description(tmp_path, {"eps": 0.1}, "dqn")


# -- training -----------------------------------------------------------------------------


@pytest.mark.slow
@pytest.mark.parametrize(("name", "kind"), [("cartpole", "neighbourhood"), ("hopper", "continuous"), ("cartpole", "director")])
def test_sb3_trains_on_it_unchanged(name: str, kind: str) -> None:
    env = AdversaryEnv(base_env(name), victim_for(name), kind, eps=0.1, seed=0)
    if kind == "neighbourhood":
        model: Any = DQN("MlpPolicy", env, seed=0, device="cpu", learning_starts=50, buffer_size=500, train_freq=4, learning_rate=0.05)
    else:
        model = PPO("MlpPolicy", env, seed=0, device="cpu", n_steps=64, batch_size=32, n_epochs=2, learning_rate=3e-3)
    before = [p.detach().clone() for p in model.policy.parameters()]
    model.learn(200)
    assert model.num_timesteps >= 200
    assert any(not torch.equal(b, p) for b, p in zip(before, model.policy.parameters()))


# -- the random victim and bad input --------------------------------------------------------


def test_random_victim_draws_seeded_uniform_actions_and_has_zero_scores() -> None:
    obs_space = spaces.Box(-1.0, 1.0, (3,), np.float32)
    box = RandomVictim(obs_space, spaces.Box(np.array([-2.0, 0.0], np.float32), np.array([2.0, 1.0], np.float32), dtype=np.float32), seed=1)
    assert box.kind == "gaussian" and box.critic is None
    a = box.act(np.zeros((500, 3), np.float32))
    assert a.shape == (500, 2) and a.dtype == np.float32
    assert np.all(a >= [-2.0, 0.0]) and np.all(a <= [2.0, 1.0]) and a[:, 0].std() > 0.9
    box.reseed(1)
    np.testing.assert_array_equal(box.act(np.zeros((500, 3), np.float32)), a)
    disc = RandomVictim(obs_space, spaces.Discrete(4), seed=0)
    counts = np.bincount(disc.act(np.zeros((4000, 3), np.float32)), minlength=4)
    assert disc.kind == "logits" and np.all(np.abs(counts - 1000) < 150)
    z = torch.zeros((2, 3), requires_grad=True)
    assert torch.equal(disc.scores(z), torch.zeros(2, 4)) and torch.equal(box.scores(z), torch.zeros(2, 2))
    # A gradient attack on it is well defined and useless: the greedy action never changes.
    out = PGD(0.1, seed=0).perturb(disc, np.zeros((5, 3), np.float32))
    assert out.shape == (5, 3) and not disc_changed(disc, out)
    with pytest.raises(error.SpaceNotSupportedError):
        RandomVictim(obs_space, spaces.Box(-np.inf, np.inf, (2,), np.float32))


def disc_changed(victim: Victim, z: np.ndarray) -> bool:
    with torch.no_grad():
        return bool(torch.any(victim.scores(victim.tensor(z)).argmax(-1) != 0))


def test_bad_input_raises_typed_errors() -> None:
    victim, hopper = victim_for("cartpole"), victim_for("hopper")
    base = gym.make("CartPole-v1")
    with pytest.raises(error.UnknownChoiceError):
        AdversaryEnv(base, victim, "worst-case", eps=0.1)
    with pytest.raises(error.InvalidArgumentError, match="victim_eps"):
        AdversaryEnv(base, victim, eps=None)
    env = AdversaryEnv(base, victim, victim_eps=0.05)
    assert float(env.eps) == pytest.approx(0.06)  # appendix C: 1.2 × the victim's training eps
    with pytest.raises(error.InvalidArgumentError):
        AdversaryEnv(base, victim, victim_eps=0.05, radius_scale=0.0)
    with pytest.raises(error.InvalidArgumentError):
        AdversaryEnv(base, victim, eps=-0.1)
    with pytest.raises(error.ShapeError):
        AdversaryEnv(base, [victim, victim], eps=0.1, weights=[1.0, 2.0, 3.0])
    with pytest.raises(error.InvalidArgumentError):
        AdversaryEnv(base, [victim, victim], eps=0.1, weights=[1.0, -1.0])
    with pytest.raises(error.InvalidArgumentError):
        AdversaryEnv(base, [victim, victim], eps=0.1, weights=[0.0, 0.0])
    with pytest.raises(error.SpaceNotSupportedError):
        AdversaryEnv(base, hopper, eps=0.1)
    with pytest.raises(error.SpaceNotSupportedError):
        AdversaryEnv(base, [victim, hopper], eps=0.1)
    with pytest.raises(error.InvalidArgumentError):
        AdversaryEnv(base, "not a victim", eps=0.1)  # type: ignore[arg-type]
    with pytest.raises(error.InvalidArgumentError):
        AdversaryEnv(42, victim, eps=0.1)  # type: ignore[arg-type]
    with pytest.raises(error.InvalidArgumentError):
        AdversaryEnv(base, victim, eps=0.1, k=0)
    with pytest.raises(error.InvalidArgumentError):
        AdversaryEnv(base, victim, "director", eps=0.1, director_steps=0)
    with pytest.raises(error.UnknownChoiceError):
        AdversaryEnv(base, victim, eps=0.1, sample_mode="grid")
    with pytest.raises(error.UnknownChoiceError):
        AdversaryEnv(base, victim, eps=0.1, norm="l1")
    env = AdversaryEnv(base, victim, eps=0.1, k=3, seed=0)
    with pytest.raises(gym.error.ResetNeeded):
        env.step(0)
    env.reset(seed=0)
    with pytest.raises(error.ShapeError):
        env.step(3)
    cont = AdversaryEnv(base, victim, "continuous", eps=0.1, seed=0)
    cont.reset(seed=0)
    with pytest.raises(error.ShapeError):
        cont.step(np.zeros(3, np.float32))
    with pytest.raises(error.InvalidArgumentError):
        AdversaryMap(0.1).perturb(victim, base.reset(seed=0)[0])


def test_radius_scale_is_checked_on_every_path() -> None:
    base = gym.make("CartPole-v1")
    victim = RandomVictim(base.observation_space, base.action_space, seed=0)
    for scale in ("x", -1.0, float("inf"), True):
        with pytest.raises(error.InvalidArgumentError) as err:
            AdversaryEnv(base, victim, eps=0.1, radius_scale=scale)
        assert err.value.arg == "radius_scale"
