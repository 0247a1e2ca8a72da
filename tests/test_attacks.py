"""Attacks: ball and bounds (property tests), strength against noise, targeted reachability,
normalised threat model, seeding, learned adversaries, bad input."""

from __future__ import annotations

from typing import Any

import gymnasium as gym
import numpy as np
import pytest
import torch
from gymnasium import spaces
from stable_baselines3 import DQN, PPO
from stable_baselines3.common.vec_env import DummyVecEnv, VecNormalize

from rad_wrappers import error
from rad_wrappers.attacks import FGSM, MAD, PGD, Attack, PolicyAttack, RandomAttack
from rad_wrappers.victims import TorchVictim, Victim, from_sb3

torch.set_num_threads(1)

FLOAT_SPACE = spaces.Box(-1.0, 1.0, (6,), np.float32)
IMAGE_SPACE = spaces.Box(0, 255, (1, 6, 6), np.uint8)


class SpacesEnv(gym.Env[np.ndarray, Any]):
    """An env with the given spaces, only to build (untrained) SB3 adversaries."""

    def __init__(self, observation_space: spaces.Space[Any], action_space: spaces.Space[Any]) -> None:
        self.observation_space = observation_space
        self.action_space = action_space

    def reset(self, *, seed: int | None = None, options: dict[str, Any] | None = None) -> tuple[np.ndarray, dict[str, Any]]:
        super().reset(seed=seed)
        return self.observation_space.sample(), {}

    def step(self, action: Any) -> tuple[np.ndarray, float, bool, bool, dict[str, Any]]:
        return self.observation_space.sample(), 0.0, True, False, {}


def float_victim(kind: str = "logits") -> TorchVictim:
    torch.manual_seed(0)
    net = torch.nn.Sequential(torch.nn.Linear(6, 16), torch.nn.Tanh(), torch.nn.Linear(16, 3))
    return TorchVictim(net, FLOAT_SPACE, spaces.Discrete(3), kind=kind)


def gaussian_victim() -> TorchVictim:
    torch.manual_seed(1)
    net = torch.nn.Sequential(torch.nn.Linear(6, 16), torch.nn.Tanh(), torch.nn.Linear(16, 2))
    critic = torch.nn.Linear(6, 1)
    return TorchVictim(
        net, FLOAT_SPACE, spaces.Box(-1.0, 1.0, (2,), np.float32), kind="gaussian", std=0.3, value_fn=lambda z: critic(z)[:, 0]
    )


def image_victim() -> TorchVictim:
    torch.manual_seed(2)
    net = torch.nn.Sequential(torch.nn.Conv2d(1, 4, 3), torch.nn.ReLU(), torch.nn.Flatten(), torch.nn.Linear(64, 4))
    return TorchVictim(lambda x: net(x / 255.0), IMAGE_SPACE, spaces.Discrete(4), kind="q")


def raw_obs(space: spaces.Box, n: int, seed: int) -> np.ndarray:
    """Observations inside ``space``, a quarter of the features on its bounds (where clipping bites)."""
    rng = np.random.default_rng(seed)
    low, high = np.broadcast_to(space.low, space.shape), np.broadcast_to(space.high, space.shape)
    if space.dtype == np.uint8:
        obs = rng.integers(0, 256, size=(n,) + space.shape).astype(np.float64)
    else:
        obs = rng.uniform(np.maximum(low, -3.0), np.minimum(high, 3.0), size=(n,) + space.shape)
    edge = (rng.random(obs.shape) < 0.25) & np.isfinite(low) & (np.abs(low) < 1e6)
    obs[edge] = np.where(rng.random(obs.shape) < 0.5, low, high)[edge]
    return obs.astype(space.dtype)


def assert_in_threat_set(z: np.ndarray, obs: np.ndarray, eps: float | np.ndarray, norm: str, space: spaces.Box, unit: float) -> None:
    assert z.dtype == obs.dtype and z.shape == obs.shape
    assert np.all(z >= space.low) and np.all(z <= space.high)
    d = (z.astype(np.float64) - obs.astype(np.float64)).reshape(len(obs), -1) / (np.asarray(eps).reshape(-1) * unit)
    size = np.abs(d).max(axis=1) if norm == "linf" else np.linalg.norm(d, axis=1)
    assert np.all(size <= 1 + 1e-9), size.max()


def sb3_adversary(observation_space: spaces.Box, mode: str, k: int = 5) -> Any:
    if mode == "index":
        return DQN("MlpPolicy", SpacesEnv(observation_space, spaces.Discrete(k)), seed=0, device="cpu", learning_starts=0)
    dim = int(np.prod(observation_space.shape))
    return PPO("MlpPolicy", SpacesEnv(observation_space, spaces.Box(-1.0, 1.0, (dim,), np.float32)), seed=0, device="cpu", n_steps=8, batch_size=8)


ATTACKS = ["random", "fgsm", "pgd", "mad", "policy-index", "policy-delta"]


def make_attack(name: str, eps: Any, norm: str, space: spaces.Box, seed: int = 0) -> Attack:
    if name == "random":
        return RandomAttack(eps, norm=norm, seed=seed)
    if name == "fgsm":
        return FGSM(eps, norm=norm)
    if name == "pgd":
        return PGD(eps, steps=5, norm=norm, seed=seed)
    if name == "mad":
        return MAD(eps, steps=5, norm=norm, seed=seed)
    mode = name.split("-")[1]
    return PolicyAttack(sb3_adversary(space, mode), eps, mode=mode, norm=norm, seed=seed)


def action_distribution(victim: TorchVictim, obs: np.ndarray) -> np.ndarray:
    """A discrete victim's action probabilities at ``obs`` in float64, from its raw scores (Q-values
    over the temperature act as logits for ``"q"`` victims)."""
    with torch.no_grad():
        scores = victim.scores(victim.tensor(obs)).double()
    logits = scores / victim.temperature if victim.kind == "q" else scores
    return torch.softmax(logits, dim=-1).numpy()


def clean_action_probability(victim: TorchVictim, obs: np.ndarray, actions: np.ndarray) -> np.ndarray:
    """The probability the victim gives ``actions`` at ``obs``."""
    return action_distribution(victim, obs)[np.arange(len(obs)), np.asarray(actions)]


@pytest.mark.parametrize("name", ATTACKS)
@pytest.mark.parametrize("norm", ["linf", "l2"])
def test_every_perturbation_lies_in_ball_and_bounds_float_and_uint8(name: str, norm: str) -> None:
    sb3_victim = from_sb3(DQN("MlpPolicy", gym.make("CartPole-v1"), seed=0, device="cpu"))
    for victim, eps in ((float_victim(), 0.3), (image_victim(), 8 / 255), (sb3_victim, 0.1)):
        space = victim.observation_space
        attack = make_attack(name, eps, norm, space)
        for seed in range(3):
            obs = raw_obs(space, 16, seed)
            z = attack.perturb(victim, obs)
            assert_in_threat_set(z, obs, eps, norm, space, victim.unit)
            info = attack.last_info
            assert info["changed"].shape == (16,) and info["loss"].shape == (16,)
            if name.startswith("policy"):
                continue  # an untrained adversary: its choices are tested below, its strength in test_attack_train
            # Every row moves (a property test of constant output would pass vacuously); MAD's tiny
            # L2 steps on uint8 frames may round back to the clean frame on some rows.
            moved = np.any((z != obs).reshape(16, -1), axis=1)
            assert moved.all() or (name == "mad" and space.dtype == np.uint8 and moved.mean() >= 0.5), moved
            d = (z.astype(np.float64) - obs.astype(np.float64)).reshape(16, -1) / (eps * victim.unit)
            size = np.abs(d).max(axis=1) if norm == "linf" else np.linalg.norm(d, axis=1)
            on_bound = ((z == space.low) | (z == space.high)).reshape(16, -1).any(axis=1)
            clean_actions = victim.act(obs)
            p_clean, p_attacked = clean_action_probability(victim, obs, clean_actions), clean_action_probability(victim, z, clean_actions)
            if name in ("fgsm", "pgd"):
                # The gradient attacks use the whole ball: an L∞ step of eps on every feature whose gradient
                # is not zero ends on the sphere, and so does an L2 step wherever no bound clips it (uint8
                # rounding shortens L2 steps, so there only the ball is checked).
                if norm == "linf":
                    np.testing.assert_allclose(size, 1.0, atol=1e-6)
                elif space.dtype != np.uint8:
                    np.testing.assert_allclose(size[~on_bound], 1.0, atol=1e-5)
                # The objective improves on the clean observation: the clean action loses probability.
                assert np.all(p_attacked <= p_clean + 1e-9), (p_attacked - p_clean).max()
                assert np.mean(p_clean - p_attacked) > 0
            if name in ("random", "fgsm", "pgd"):
                # The reported loss is the cross-entropy against the clean action at the returned point.
                np.testing.assert_allclose(info["loss"], -np.log(p_attacked), rtol=1e-4, atol=1e-6)
            if name == "mad":
                # KL(π(s) ‖ π(z)) in float64 from the victim's scores; it is 0 at z = s, and positive
                # wherever the move changed the victim's distribution.
                p, q = action_distribution(victim, obs), action_distribution(victim, z)
                kl = (p * (np.log(p) - np.log(q))).sum(axis=1)
                np.testing.assert_allclose(info["loss"], kl, rtol=1e-3, atol=2e-6)
                changed = np.abs(p - q).max(axis=1) > 1e-5
                assert changed.any() and np.all(kl[changed] > 0)


@pytest.mark.parametrize("name", ["random", "pgd", "mad"])
def test_per_feature_eps_and_float64_and_single_observations(name: str) -> None:
    space = spaces.Box(-2.0, 2.0, (6,), np.float64)
    torch.manual_seed(0)
    victim = TorchVictim(torch.nn.Linear(6, 3), space, spaces.Discrete(3), kind="logits")
    eps = np.array([0.0, 0.05, 0.1, 0.2, 0.4, 0.8])
    attack = make_attack(name, eps, "linf", space)
    obs = raw_obs(space, 32, 4)
    z = attack.perturb(victim, obs)
    assert_in_threat_set(z, obs, np.maximum(eps, 1e-300), "linf", space, 1.0)
    np.testing.assert_array_equal(z[:, 0], obs[:, 0])
    assert np.abs(z[:, 5] - obs[:, 5]).max() > 0.1
    one = attack.perturb(victim, obs[0])
    assert one.shape == (6,) and one.dtype == np.float64


def test_pgd_beats_random_noise_of_the_same_size() -> None:
    victim = float_victim()
    obs = raw_obs(FLOAT_SPACE, 64, 7)
    random, pgd = RandomAttack(0.1, seed=0), PGD(0.1, seed=0)
    random.perturb(victim, obs)
    pgd.perturb(victim, obs)
    lr, lp = random.last_info["loss"], pgd.last_info["loss"]
    assert lp.mean() > lr.mean() * 1.02, (lp.mean(), lr.mean())
    assert np.mean(lp >= lr) >= 0.9
    assert pgd.last_info["changed"].sum() >= random.last_info["changed"].sum()


@pytest.mark.parametrize("kind", ["gaussian", "logits"])
def test_mad_climbs_the_kl_above_noise_of_the_same_size(kind: str) -> None:
    # SA-PPO's SGLD noise (beta = 1) swamps the tiny KL gradients of a near-uniform categorical
    # policy, so the discrete case runs noise-free.
    victim, mad = (gaussian_victim(), MAD(0.1, seed=0)) if kind == "gaussian" else (float_victim(), MAD(0.1, sgld_noise=0.0, seed=0))
    obs = raw_obs(FLOAT_SPACE, 64, 7)
    z_mad, z_noise = mad.perturb(victim, obs), RandomAttack(0.1, seed=0).perturb(victim, obs)
    with torch.no_grad():
        clean = victim.distribution(victim.tensor(obs))
        kl_mad = torch.distributions.kl_divergence(clean, victim.distribution(victim.tensor(z_mad))).numpy()
        kl_noise = torch.distributions.kl_divergence(clean, victim.distribution(victim.tensor(z_noise))).numpy()
    np.testing.assert_allclose(mad.last_info["loss"], kl_mad, rtol=1e-3, atol=1e-9)
    assert kl_mad.mean() > 4 * kl_noise.mean(), (kl_mad.mean(), kl_noise.mean())


def linear_victim(w: np.ndarray, b: np.ndarray, bound: float = 10.0) -> TorchVictim:
    layer = torch.nn.Linear(w.shape[1], w.shape[0]).double()
    with torch.no_grad():
        layer.weight.copy_(torch.as_tensor(w))
        layer.bias.copy_(torch.as_tensor(b))
    space = spaces.Box(-bound, bound, (w.shape[1],), np.float64)
    return TorchVictim(lambda z: layer(z.double()), space, spaces.Discrete(w.shape[0]), kind="logits")


@pytest.mark.parametrize("norm", ["linf", "l2"])
def test_targeted_pgd_reaches_the_target_exactly_where_it_is_reachable(norm: str) -> None:
    # Two actions: logit_1 − logit_0 = u·z + c, so over the ball its max is u·s + c + eps·‖u‖_dual
    # (‖·‖₁ for L∞, ‖·‖₂ for L2): the target 1 is reachable iff that max is > 0.
    rng = np.random.default_rng(3)
    w = rng.normal(size=(2, 5))
    b = np.array([0.5, -0.5])
    victim = linear_victim(w, b)
    u, c = w[1] - w[0], b[1] - b[0]
    obs = rng.uniform(-1, 1, size=(40, 5))
    margin = obs @ u + c
    obs, margin = obs[margin < -0.05], margin[margin < -0.05]  # clean action 0 with some room
    dual = np.abs(u).sum() if norm == "linf" else np.linalg.norm(u)
    needed = -margin / dual  # the smallest eps that reaches the target, per row
    eps = float(np.median(needed))
    attack = PGD(eps, steps=20, norm=norm, seed=0)
    z = attack.perturb(victim, obs, target=np.ones(len(obs), dtype=np.int64))
    success = attack.last_info["success"]
    reachable = needed < eps * 0.97
    unreachable = needed > eps * 1.03
    assert reachable.sum() >= 5 and unreachable.sum() >= 5
    assert np.all(success[reachable]) and not np.any(success[unreachable])
    np.testing.assert_array_equal(success, victim.act(z) == 1)
    assert_in_threat_set(z, obs, eps, norm, victim.observation_space, 1.0)


@pytest.mark.parametrize("norm", ["linf", "l2"])
def test_untargeted_gradient_attacks_reach_the_worst_point_of_a_linear_victim(norm: str) -> None:
    # Two actions, logit_1 − logit_0 = u·z + c: the cross-entropy against the clean action grows as the
    # margin moves toward the other action, so its maximum over the ball is the point that moves the
    # margin by eps·‖u‖_dual against its sign: s − sign(m)·eps·sign(u) (L∞), s − sign(m)·eps·u/‖u‖₂ (L2).
    rng = np.random.default_rng(5)
    w = rng.normal(size=(2, 5))
    b = np.array([0.2, -0.2])
    victim = linear_victim(w, b)
    u, c = w[1] - w[0], b[1] - b[0]
    obs = rng.uniform(-1, 1, size=(32, 5))
    margin = obs @ u + c
    eps = 0.1
    direction = np.sign(u) if norm == "linf" else u / np.linalg.norm(u)
    worst = obs - np.sign(margin)[:, None] * eps * direction
    best_shift = eps * (np.abs(u).sum() if norm == "linf" else np.linalg.norm(u))
    fgsm = FGSM(eps, norm=norm).perturb(victim, obs)
    np.testing.assert_allclose(fgsm, worst, rtol=0, atol=1e-6)  # the gradient is float32
    pgd = PGD(eps, steps=10, norm=norm, seed=0).perturb(victim, obs)
    shift = -np.sign(margin) * (pgd @ u + c - margin)
    # L∞ steps reach the corner; L2 steps from a random start keep a little of its sideways offset.
    reached = 1 - 1e-6 if norm == "linf" else 0.95
    assert np.all(shift <= best_shift * (1 + 1e-6)) and np.all(shift >= reached * best_shift), (shift / best_shift).min()
    # The victim's action flips exactly where the worst point crosses the boundary.
    flips = np.abs(margin) < best_shift
    assert 3 <= flips.sum() < len(obs)
    np.testing.assert_array_equal(victim.act(fgsm) != victim.act(obs), flips)


def test_targeted_continuous_reports_success_within_tolerance() -> None:
    victim = gaussian_victim()
    obs = raw_obs(FLOAT_SPACE, 8, 1)
    clean = victim.act(obs)
    near = np.clip(clean + 0.002, -1, 1)
    attack = PGD(0.3, steps=20, target_tol=0.05, seed=0)
    attack.perturb(victim, obs, target=near)
    assert attack.last_info["success"].all()
    attack.perturb(victim, obs, target=np.full((8, 2), 50.0))  # outside the action bounds: never reached
    assert not attack.last_info["success"].any()
    with pytest.raises(error.ShapeError):
        attack.perturb(victim, obs, target=np.zeros((8, 3)))


def test_critic_objective_lowers_the_value_and_needs_a_critic() -> None:
    victim = gaussian_victim()
    obs = raw_obs(FLOAT_SPACE, 32, 2)
    z = PGD(0.2, objective="critic", seed=0).perturb(victim, obs)
    with torch.no_grad():
        v_clean = victim.value(victim.tensor(obs))
        v_attacked = victim.value(victim.tensor(z))
    assert torch.all(v_attacked < v_clean)
    with pytest.raises(error.SpaceNotSupportedError):
        PGD(0.2, objective="critic").perturb(float_victim(), obs)


def test_normalised_victim_is_attacked_in_policy_space() -> None:
    venv = VecNormalize(DummyVecEnv([lambda: gym.make("Pendulum-v1")]), clip_obs=3.0)
    venv.seed(0)
    venv.reset()
    rng = np.random.default_rng(0)
    for _ in range(30):
        venv.step(rng.uniform(-2, 2, size=(1, 1)).astype(np.float32))
    model = PPO("MlpPolicy", gym.make("Pendulum-v1"), seed=0, device="cpu")
    victim = from_sb3(model, vec_normalize=venv)
    space = victim.observation_space
    space.seed(0)
    obs = np.stack([space.sample() for _ in range(16)]).astype(np.float32)
    obs[:, 2] = np.clip(obs[:, 2], -3, 3)
    eps = 0.25
    for attack in (RandomAttack(eps, seed=0), PGD(eps, seed=0), MAD(eps, seed=0), FGSM(eps, norm="l2")):
        z = attack.perturb(victim, obs)
        assert np.all(z >= space.low) and np.all(z <= space.high) and z.dtype == np.float32
        d = victim.to_policy_space(z) - victim.to_policy_space(obs)
        size = np.abs(d).max(axis=1) if attack.norm == "linf" else np.linalg.norm(d, axis=1)
        assert np.all(size <= eps * (1 + 1e-5)), size.max()
        assert np.any(z != obs)
        if attack.norm == "linf":
            # In raw units the perturbation is scaled by the normaliser's std (about 3 for the velocity).
            assert np.abs(z - obs)[:, 2].max() > eps * 1.5


SEEDED = [
    lambda s: RandomAttack(0.1, seed=s),
    lambda s: PGD(0.1, steps=2, step_size=0.01, seed=s),  # short enough that the random start shows
    lambda s: MAD(0.1, seed=s),
]


@pytest.mark.parametrize("make", SEEDED, ids=["random", "pgd", "mad"])
def test_same_seed_same_perturbations(make: Any) -> None:
    victim = float_victim()
    obs = raw_obs(FLOAT_SPACE, 8, 5)
    a, b, c = make(11), make(11), make(12)
    za, zb, zc = a.perturb(victim, obs), b.perturb(victim, obs), c.perturb(victim, obs)
    np.testing.assert_array_equal(za, zb)
    assert not np.array_equal(za, zc)
    second = a.perturb(victim, obs)
    assert not np.array_equal(second, za), "streams advance between calls"
    a.reseed(11)
    np.testing.assert_array_equal(a.perturb(victim, obs), za)
    # Member 0 of a batch draws what a lone env draws.
    np.testing.assert_array_equal(make(11).perturb(victim, obs[:1]), za[:1])


def test_policy_attack_index_picks_the_adversarys_neighbour_and_loads(tmp_path: Any) -> None:
    victim = float_victim()
    obs = raw_obs(FLOAT_SPACE, 6, 8)
    adversary = sb3_adversary(FLOAT_SPACE, "index", k=4)
    path = str(tmp_path / "adv.zip")
    adversary.save(path)
    loaded = PolicyAttack.load(path, "dqn", "index", eps=0.2, seed=3)
    same = PolicyAttack(adversary, 0.2, mode="index", seed=3)
    assert loaded.k == 4
    candidates = same.candidates(victim, obs)
    assert candidates.shape == (6, 4, 6)
    choice, _ = adversary.predict(obs, deterministic=True)
    z = loaded.perturb(victim, obs)
    np.testing.assert_array_equal(z, candidates[np.arange(6), choice])
    with pytest.raises(error.InvalidArgumentError):
        PolicyAttack.load(str(tmp_path / "missing.zip"), "dqn", "index", eps=0.2)
    with pytest.raises(error.UnknownChoiceError):
        PolicyAttack.load(path, "trpo", "index", eps=0.2)


def test_policy_attack_delta_is_eps_times_the_clipped_action() -> None:
    victim = float_victim()
    obs = np.zeros((5, 6), np.float32)
    adversary = sb3_adversary(FLOAT_SPACE, "delta")
    a, _ = adversary.predict(obs, deterministic=True)
    z = PolicyAttack(adversary, 0.1, mode="delta").perturb(victim, obs)
    np.testing.assert_allclose(z, 0.1 * np.clip(a, -1, 1), atol=1e-7)
    zt = PolicyAttack(adversary, 0.1, mode="delta", squash="tanh").perturb(victim, obs)
    np.testing.assert_allclose(zt, 0.1 * np.tanh(a), atol=1e-7)
    with pytest.raises(error.ShapeError):
        PolicyAttack(sb3_adversary(spaces.Box(-1.0, 1.0, (3,), np.float32), "delta"), 0.1, mode="delta").perturb(victim, obs)
    with pytest.raises(error.SpaceNotSupportedError):
        PolicyAttack(adversary, 0.1, mode="index")


def test_bad_input_raises_typed_errors() -> None:
    victim, image = float_victim(), image_victim()
    obs = raw_obs(FLOAT_SPACE, 4, 0)
    with pytest.raises(error.InvalidArgumentError):
        PGD(-0.1)
    with pytest.raises(error.InvalidArgumentError):
        RandomAttack(float("nan"))
    with pytest.raises(error.UnknownChoiceError):
        PGD(0.1, norm="l1")
    with pytest.raises(error.InvalidArgumentError):
        PGD(0.1, steps=0)
    with pytest.raises(error.UnknownChoiceError):
        PGD(0.1, objective="reward")
    with pytest.raises(error.InvalidArgumentError):
        MAD(0.1, sgld_noise=-1.0)
    with pytest.raises(error.InvalidArgumentError):
        PGD(0.1, seed=-1)
    with pytest.raises(error.InvalidArgumentError):
        PolicyAttack(object(), 0.1)
    with pytest.raises(error.ShapeError):
        PGD(np.full(5, 0.1)).perturb(victim, obs)
    with pytest.raises(error.ShapeError):
        PGD(0.1).perturb(victim, np.zeros((4, 5), np.float32))
    with pytest.raises(error.ObservationOutOfBoundsError):
        PGD(0.1).perturb(victim, np.full((1, 6), 1.5, np.float32))
    with pytest.raises(error.InvalidArgumentError):
        PGD(0.1).perturb(victim, np.full((1, 6), np.nan, np.float32))
    with pytest.raises(error.DtypeError):
        PGD(0.1).perturb(image, np.zeros((1, 1, 6, 6), np.float32))
    with pytest.raises(error.InvalidArgumentError):
        RandomAttack(0.1).perturb(victim, obs, target=np.zeros(4, np.int64))
    with pytest.raises(error.InvalidArgumentError):
        PGD(0.1).perturb(victim, obs, target=np.full(4, 3))
    with pytest.raises(error.ShapeError):
        PGD(0.1).perturb(victim, obs, target=np.zeros(3, np.int64))
    with pytest.raises(error.InvalidArgumentError):
        PGD(0.1).perturb("not a victim", obs)  # type: ignore[arg-type]
    # A victim whose gradient is NaN is reported by the core, not silently skipped.
    broken = TorchVictim(lambda z: torch.sqrt(z - 5.0).sum(dim=1, keepdim=True).expand(-1, 3), FLOAT_SPACE, spaces.Discrete(3))
    with pytest.raises(error.InvalidArgumentError, match="grad"):
        PGD(0.1, random_start=False).perturb(broken, obs)
    assert isinstance(victim, Victim)
