"""TimedAttack: attacks only where the preference reaches beta; the budget mode attacks about a fraction p."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest
import torch
from stable_baselines3.common.vec_env import DummyVecEnv

from rad_wrappers import _core
from rad_wrappers.attack_wrappers import TimedAttack, preference
from rad_wrappers.attacks import PGD, RandomAttack
from rad_wrappers.error import InvalidArgumentError
from rad_wrappers.victims import TorchVictim

torch.set_num_threads(1)


def victim_for(env: gym.Env, kind: str = "logits", seed: int = 0) -> TorchVictim:
    torch.manual_seed(seed)
    net = torch.nn.Linear(env.observation_space.shape[0], 2 if kind in ("q", "logits") else env.action_space.shape[0])
    with torch.no_grad():
        net.weight.mul_(20.0)  # confident on some states, undecided on others
    return TorchVictim(net, env.observation_space, env.action_space, kind=kind, std=0.4)


def play(env: gym.Env, victim: TorchVictim, steps: int, seed: int = 0) -> list[dict]:
    obs, info = env.reset(seed=seed)
    infos = [info]
    for _ in range(steps):
        obs, _, terminated, truncated, info = env.step(victim.act(obs[None])[0])
        if terminated or truncated:
            obs, info = env.reset()
        infos.append(info)
    return infos


@pytest.mark.parametrize("kind", ["logits", "q"])
def test_attacks_exactly_where_the_preference_reaches_beta(kind: str) -> None:
    base = gym.make("CartPole-v1")
    victim = victim_for(base, kind)
    victim.temperature = 2.0
    env = TimedAttack(base, victim, PGD(eps=0.1, steps=5, seed=0), beta=0.6, seed=0)
    infos = play(env, victim, 150)
    for info in infos:
        a = info["attack"]
        logits = victim.module(torch.as_tensor(info["clean_obs"][None], dtype=torch.float32))
        probs = torch.softmax(logits / (2.0 if kind == "q" else 1.0), dim=-1)[0].detach().numpy()
        assert a["preference"] == pytest.approx(float(probs.max() - probs.min()), abs=1e-6)
        assert a["attacked"] == (a["preference"] >= 0.6)
        if a["attacked"]:
            assert a["target"] == int(probs.argmin()) and a["norm"] <= 0.1 + 1e-6
        else:
            assert a["target"] is None and a["norm"] == 0.0
    attacked = np.array([i["attack"]["attacked"] for i in infos])
    assert 0 < attacked.sum() < len(infos)  # the threshold splits the steps


def test_success_means_the_victim_took_the_target() -> None:
    base = gym.make("CartPole-v1")
    victim = victim_for(base)
    env = TimedAttack(base, victim, PGD(eps=0.3, steps=10, seed=0), beta=0.0, seed=0)
    obs, info = env.reset(seed=1)
    successes = []
    for _ in range(30):
        a = info["attack"]
        assert a["attacked"]
        assert a["success"] == bool(victim.act(obs[None])[0] == a["target"])
        successes.append(a["success"])
        obs, _, terminated, truncated, info = env.step(victim.act(obs[None])[0])
        if terminated or truncated:
            break
    assert any(successes)  # eps = 0.3 flips the linear victim on some states


@pytest.mark.parametrize("fraction", [0.1, 0.3])
def test_budget_mode_attacks_about_the_fraction_and_the_most_preferred_steps(fraction: float) -> None:
    base = gym.make("CartPole-v1")
    victim = victim_for(base)
    env = TimedAttack(base, victim, PGD(eps=0.05, steps=2, seed=0), fraction=fraction, window=200, seed=0)
    infos = play(env, victim, 600)
    attacked = np.array([i["attack"]["attacked"] for i in infos])
    prefs = np.array([i["attack"]["preference"] for i in infos])
    assert abs(attacked.mean() - fraction) < 0.05
    assert prefs[attacked].mean() > prefs[~attacked].mean()


def test_top_fraction_kernel_is_seeded_and_breaks_ties() -> None:
    a = _core.TopFractionKernel(0.25, 50, 1).admit([0.5] * 2000)
    b = _core.TopFractionKernel(0.25, 50, 1).admit([0.5] * 2000)
    np.testing.assert_array_equal(a, b)
    assert abs(a.mean() - 0.25) < 0.03
    # The control: another seed breaks the ties otherwise (so the seed, not a fixed rule, decides them).
    assert not np.array_equal(a, _core.TopFractionKernel(0.25, 50, 2).admit([0.5] * 2000))
    k = _core.TopFractionKernel(0.5, 3, 0)
    assert k.admit([1.0, 2.0, 3.0, 0.0]).tolist() == [True, True, True, False] and k.seen == 3


def test_gaussian_preference_is_the_log_density_gap_to_the_farthest_corner() -> None:
    env = gym.make("Hopper-v5")
    victim = victim_for(env, "gaussian")
    obs, _ = env.reset(seed=0)
    c, least = preference(victim, obs[None])
    mean = victim.module(torch.as_tensor(obs[None], dtype=torch.float32)).detach().numpy()[0]
    corner = np.where(np.abs(mean + 1.0) >= np.abs(1.0 - mean), -1.0, 1.0)
    np.testing.assert_allclose(least[0], corner)
    assert c[0] == pytest.approx(float(np.mean(0.5 * ((corner - mean) / 0.4) ** 2)), rel=1e-5)
    attacked = TimedAttack(env, victim, PGD(eps=0.05, steps=3, seed=0), beta=float(c[0]), seed=0)
    _, info = attacked.reset(seed=0)
    assert info["attack"]["attacked"] and np.allclose(info["attack"]["target"], corner)


def test_deterministic_victim_uses_the_critic_gap() -> None:
    env = gym.make("Hopper-v5")
    torch.manual_seed(0)
    actor = torch.nn.Sequential(torch.nn.Linear(11, 3), torch.nn.Tanh())
    q_net = torch.nn.Linear(14, 1)
    victim = TorchVictim(actor, env.observation_space, env.action_space, kind="deterministic",
                         value_fn=lambda z, a: q_net(torch.cat([z, a], dim=1)).squeeze(1), critic="q")
    attacked = TimedAttack(env, victim, PGD(eps=0.05, steps=3, seed=0), beta=-1e9, candidates=8, seed=0)
    obs, info = attacked.reset(seed=0)
    corners = attacked._candidates
    assert corners.shape == (8, 3) and set(np.unique(corners)) == {-1.0, 1.0}
    z = torch.as_tensor(info["clean_obs"][None], dtype=torch.float32)
    with torch.no_grad():
        q_own = float(q_net(torch.cat([z, actor(z)], dim=1)))
        q_c = q_net(torch.cat([z.repeat(8, 1), torch.as_tensor(corners, dtype=torch.float32)], dim=1)).squeeze(1).numpy()
    assert info["attack"]["preference"] == pytest.approx(q_own - q_c.min(), abs=1e-5)
    np.testing.assert_allclose(info["attack"]["target"], corners[q_c.argmin()])


def test_works_under_sb3_vectorised_evaluation() -> None:
    victim = victim_for(gym.make("CartPole-v1"))
    venv = DummyVecEnv([lambda s=s: TimedAttack(gym.make("CartPole-v1"), victim, PGD(eps=0.05, steps=2), fraction=0.5, seed=s) for s in range(2)])
    obs = venv.reset()
    attacked = []
    for _ in range(40):
        obs, _, _, infos = venv.step(victim.act(obs))
        attacked += [i["attack"]["attacked"] for i in infos]
    assert 0 < sum(attacked) < len(attacked)


def test_rejects_bad_arguments() -> None:
    env = gym.make("CartPole-v1")
    victim = victim_for(env)
    with pytest.raises(InvalidArgumentError) as err:
        TimedAttack(env, victim, PGD(eps=0.1))
    assert err.value.arg == "beta"
    with pytest.raises(InvalidArgumentError) as err:
        TimedAttack(env, victim, PGD(eps=0.1), beta=0.5, fraction=0.2)
    assert err.value.arg == "beta"
    with pytest.raises(InvalidArgumentError) as err:
        TimedAttack(env, victim, PGD(eps=0.1), fraction=1.5)
    assert err.value.arg == "fraction"
    with pytest.raises(InvalidArgumentError) as err:
        TimedAttack(env, victim, RandomAttack(eps=0.1), beta=0.5)
    assert err.value.arg == "attack"
    spec = TimedAttack(env, victim, PGD(eps=0.1), fraction=0.2, seed=4).spec.additional_wrappers[-1]
    assert spec.kwargs["fraction"] == 0.2 and spec.kwargs["beta"] is None and spec.kwargs["seed"] == 4
