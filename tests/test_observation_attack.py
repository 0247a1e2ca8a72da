"""ObservationAttack: attacks exactly the scheduled steps, reports them, and never touches the env's state."""

from __future__ import annotations

from typing import Any

import gymnasium as gym
import numpy as np
import pytest
import torch
from stable_baselines3 import PPO
from stable_baselines3.common.evaluation import evaluate_policy
from stable_baselines3.common.monitor import Monitor
from stable_baselines3.common.vec_env import DummyVecEnv

from rad_wrappers.attack_wrappers import ObservationAttack, VectorObservationAttack
from rad_wrappers.attacks import FGSM, PGD, RandomAttack
from rad_wrappers.error import InvalidArgumentError, SpaceNotSupportedError
from rad_wrappers.schedules import Every, Never
from rad_wrappers.victims import TorchVictim, from_sb3

torch.set_num_threads(1)
EPS = 0.05


def cartpole_victim(seed: int = 0) -> TorchVictim:
    torch.manual_seed(seed)
    env = gym.make("CartPole-v1")
    return TorchVictim(torch.nn.Linear(4, 2), env.observation_space, env.action_space, kind="logits")


@pytest.mark.parametrize("t_adv", [1, 2, 5])
@pytest.mark.parametrize("norm", ["linf", "l2"])
def test_attacks_exactly_the_scheduled_steps_and_leaves_the_env_alone(t_adv: int, norm: str) -> None:
    victim = cartpole_victim()
    env = ObservationAttack(gym.make("CartPole-v1"), victim, FGSM(eps=EPS, norm=norm), schedule=Every(t_adv), seed=0)
    twin = gym.make("CartPole-v1")
    for episode in range(t_adv):
        obs, info = env.reset(seed=10 + episode)
        clean, _ = twin.reset(seed=10 + episode)
        t, attacked_steps = 0, []
        while True:
            a = info["attack"]
            np.testing.assert_array_equal(info["clean_obs"], clean)
            if a["attacked"]:
                attacked_steps.append(t)
                assert 0.0 < a["norm"] <= EPS + 1e-6
                assert not np.array_equal(obs, clean)
                diff = obs.astype(np.float64) - clean
                assert a["norm"] == pytest.approx(np.abs(diff).max() if norm == "linf" else np.linalg.norm(diff), rel=1e-6)
            else:
                assert a["norm"] == 0.0 and not a["action_changed"]
                np.testing.assert_array_equal(obs, clean)
            assert a["action_changed"] == bool(victim.act(obs[None])[0] != victim.act(clean[None])[0])
            action = int(victim.act(obs[None])[0])  # the agent acts on what it sees
            obs, reward, terminated, truncated, info = env.step(action)
            clean, twin_reward, twin_term, twin_trunc, _ = twin.step(action)
            assert (reward, terminated, truncated) == (twin_reward, twin_term, twin_trunc)
            np.testing.assert_array_equal(env.unwrapped.state, twin.unwrapped.state)
            t += 1
            if terminated or truncated or t >= 60:
                if terminated or truncated:
                    assert not info["attack"]["attacked"]  # a terminal observation starts no step
                break
        assert env.episode == episode
        assert attacked_steps == [s for s in range(t) if s % t_adv == episode % t_adv]


def test_steps_attacked_across_t_adv_episodes_cover_every_step_once() -> None:
    env = ObservationAttack(gym.make("CartPole-v1", max_episode_steps=20), cartpole_victim(), RandomAttack(eps=EPS), Every(2), seed=0)
    counts = np.zeros(20, dtype=int)
    for episode in range(2):
        obs, info = env.reset(seed=1)
        for t in range(20):
            counts[t] += info["attack"]["attacked"]
            obs, _, terminated, truncated, info = env.step(t % 2)
            if terminated or truncated:
                break
    assert counts[: t + 1].tolist() == [1] * (t + 1)


def test_seeded_resets_replay_the_same_perturbations() -> None:
    def episode(env: ObservationAttack, reset_seed: int | None) -> tuple[list[np.ndarray], list[np.ndarray]]:
        obs, info = env.reset(seed=reset_seed)
        seen, deltas = [obs], [obs.astype(np.float64) - info["clean_obs"]]
        for _ in range(5):
            obs, *_, info = env.step(0)
            seen.append(obs)
            deltas.append(obs.astype(np.float64) - info["clean_obs"])
        return seen, deltas

    def wrapper(seed: int) -> ObservationAttack:
        return ObservationAttack(gym.make("CartPole-v1"), cartpole_victim(), RandomAttack(eps=EPS), seed=seed)

    first, deltas = episode(wrapper(3), 4)
    for a, b in zip(first, episode(wrapper(3), 4)[0]):
        np.testing.assert_array_equal(a, b)
    # Controls: another wrapper seed draws other perturbations of the same clean episode ...
    assert not np.allclose(deltas, episode(wrapper(2), 4)[1])
    # ... and so does another reset seed of the same wrapper.
    assert not np.allclose(deltas, episode(wrapper(3), 5)[1])
    # A seeded reset restarts the attack's stream: after other episodes, seed 4 replays episode 4 ...
    env = wrapper(3)
    episode(env, 4)
    episode(env, 9)
    for a, b in zip(first, episode(env, 4)[0]):
        np.testing.assert_array_equal(a, b)
    # ... and an unseeded reset continues it.
    assert not np.allclose(deltas, episode(env, None)[1])


def test_vector_form_attacks_each_members_scheduled_steps_in_one_call() -> None:
    victim = cartpole_victim()
    envs = gym.make_vec("CartPole-v1", num_envs=3, vectorization_mode="sync")
    envs = VectorObservationAttack(envs, victim, PGD(eps=EPS, steps=3), schedule=Every(2), seed=0)
    obs, infos = envs.reset(seed=0)
    # Members start episodes 0, 1, 2 at step 0: Every(2) attacks members 0 and 2.
    assert infos["attack"]["attacked"].tolist() == [True, False, True]
    # Independent bookkeeping of each member's (step, episode), following next-step autoreset.
    steps, episodes, next_episode = np.zeros(3, int), np.arange(3), 3
    pending = np.zeros(3, dtype=bool)
    for _ in range(80):
        attacked = infos["attack"]["attacked"]
        assert attacked.tolist() == ((steps % 2 == episodes % 2) & ~pending).tolist()
        assert np.all(infos["attack"]["norm"][attacked] <= EPS + 1e-6) and np.all(infos["attack"]["norm"][~attacked] == 0.0)
        np.testing.assert_array_equal(obs[~attacked], infos["clean_obs"][~attacked])
        obs, _, terminated, truncated, infos = envs.step(victim.act(obs))
        for i in range(3):
            if pending[i]:
                steps[i], episodes[i], next_episode = 0, next_episode, next_episode + 1
            else:
                steps[i] += 1
        pending = np.logical_or(terminated, truncated) & (steps > 0)
    assert next_episode > 3 and envs.next_episode == next_episode
    envs.close()


def _linear_sb3_controller(w: np.ndarray) -> PPO:
    """An SB3 PPO whose policy is the linear CartPole controller ``a = 1 iff w·s > 0``: no hidden
    layers (``net_arch=[]``), the logits ``(−w·s, w·s)``."""
    model = PPO("MlpPolicy", "CartPole-v1", n_steps=64, seed=0, device="cpu", policy_kwargs={"net_arch": []})
    with torch.no_grad():
        model.policy.action_net.weight.copy_(torch.as_tensor(np.stack([-w, w]), dtype=torch.float32))
        model.policy.action_net.bias.zero_()
    return model


def test_works_under_sb3_vectorised_evaluation() -> None:
    # A victim with known structure: w·s > 0 pushes right. It balances the pole on every episode;
    # FGSM moves each attacked observation by eps against sign(w), so w·z = w·s − sign(w·s)·eps·‖w‖₁,
    # and on every other step that is enough to topple it, while uniform noise of the same size is not.
    w = np.array([0.0, 0.5, 1.0, 1.0])
    eps = 0.2
    model = _linear_sb3_controller(w)
    victim = from_sb3(model)

    def run(attack: Any, schedule: Any, record: Any = None) -> list[float]:
        venv = DummyVecEnv([lambda: Monitor(ObservationAttack(gym.make("CartPole-v1"), victim, attack, schedule, seed=0))])
        venv.seed(0)
        returns, _ = evaluate_policy(model, venv, n_eval_episodes=3, callback=record, return_episode_rewards=True)
        return returns

    steps: list[tuple[np.ndarray, int, np.ndarray, dict, bool]] = []

    def record(locals_: dict, globals_: dict) -> None:
        steps.append((locals_["observations"][0].copy(), int(locals_["actions"][0]), locals_["new_observations"][0].copy(),
                       locals_["info"], bool(locals_["done"])))  # fmt: skip

    clean = run(RandomAttack(eps=eps, seed=0), Never())
    noise = run(RandomAttack(eps=eps, seed=0), Every(2))
    attacked_returns = run(FGSM(eps=eps), Every(2), record)
    assert min(clean) == 500.0 and min(noise) >= 0.9 * 500.0
    assert max(attacked_returns) < 0.5 * min(noise), (attacked_returns, noise)
    attacked = []
    for obs, action, new_obs, info, done in steps:
        assert action == int(obs.astype(np.float64) @ w > 0)  # SB3 acted on the observation the wrapper returned
        if done:
            continue  # new_obs is the next episode's first observation, info the finished step's
        report, clean_obs = info["attack"], info["clean_obs"].astype(np.float64)
        attacked.append(report["attacked"])
        if not report["attacked"]:
            np.testing.assert_array_equal(new_obs, info["clean_obs"])
            continue
        expected = clean_obs - np.sign(clean_obs @ w) * eps * np.sign(w)
        np.testing.assert_allclose(new_obs, expected, rtol=0, atol=1e-6)
        assert report["norm"] == pytest.approx(eps, rel=1e-5)
        assert report["action_changed"] == bool((new_obs.astype(np.float64) @ w > 0) != (clean_obs @ w > 0))
    assert any(attacked) and not all(attacked)


def test_records_constructor_arguments_and_rebuilds_from_spec() -> None:
    victim = cartpole_victim()
    schedule = Every(5)
    env = ObservationAttack(gym.make("CartPole-v1"), victim, RandomAttack(eps=EPS), schedule=schedule, seed=7)
    kwargs = env.spec.additional_wrappers[-1].kwargs
    assert repr(kwargs["schedule"]) == "Every(5)" and isinstance(kwargs["victim"], TorchVictim) and kwargs["seed"] == 7
    rebuilt = gym.make(env.spec)
    assert isinstance(rebuilt, ObservationAttack) and rebuilt.schedule.t_adv == 5 and rebuilt.seed == 7


def test_never_schedule_reports_clean_steps() -> None:
    env = ObservationAttack(gym.make("CartPole-v1"), cartpole_victim(), RandomAttack(eps=EPS), schedule=Never(), seed=0)
    obs, info = env.reset(seed=0)
    assert info["attack"] == {"attacked": False, "norm": 0.0, "action_changed": False}


def test_rejects_bad_arguments() -> None:
    env = gym.make("CartPole-v1")
    victim = cartpole_victim()
    with pytest.raises(InvalidArgumentError) as err:
        ObservationAttack(env, object(), RandomAttack(eps=EPS))
    assert err.value.arg == "victim"
    with pytest.raises(InvalidArgumentError) as err:
        ObservationAttack(env, victim, "pgd")
    assert err.value.arg == "attack"
    with pytest.raises(InvalidArgumentError) as err:
        ObservationAttack(env, victim, RandomAttack(eps=EPS), schedule=2)
    assert err.value.arg == "schedule"
    with pytest.raises(SpaceNotSupportedError) as err:
        ObservationAttack(gym.make("Hopper-v5"), victim, RandomAttack(eps=EPS))
    assert err.value.arg == "victim"
    with pytest.raises(gym.error.ResetNeeded):
        ObservationAttack(env, victim, RandomAttack(eps=EPS)).step(0)
