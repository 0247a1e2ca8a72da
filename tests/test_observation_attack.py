"""ObservationAttack: attacks exactly the scheduled steps, reports them, and never touches the env's state."""

from __future__ import annotations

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
    def run() -> list[np.ndarray]:
        env = ObservationAttack(gym.make("CartPole-v1"), cartpole_victim(), RandomAttack(eps=EPS), seed=3)
        obs, _ = env.reset(seed=4)
        out = [obs]
        for _ in range(5):
            out.append(env.step(0)[0])
        return out

    for a, b in zip(run(), run()):
        np.testing.assert_array_equal(a, b)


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


def test_works_under_sb3_vectorised_evaluation() -> None:
    model = PPO("MlpPolicy", "CartPole-v1", n_steps=64, seed=0, device="cpu")
    victim = from_sb3(model)
    venv = DummyVecEnv([lambda: Monitor(ObservationAttack(gym.make("CartPole-v1"), victim, FGSM(eps=EPS), Every(2), seed=0))])
    attacked: list[bool] = []

    def record(locals_: dict, globals_: dict) -> None:
        attacked.append(locals_["info"]["attack"]["attacked"])

    mean, _ = evaluate_policy(model, venv, n_eval_episodes=2, callback=record)
    assert mean > 0 and any(attacked) and not all(attacked)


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
