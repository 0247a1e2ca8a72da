"""CriticalPoint: finds the known critical step of LaneTrapEnv and causes the expected damage."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest
import torch
from critical_env import LaneTrapEnv, SafeLanePolicy
from stable_baselines3.common.vec_env import DummyVecEnv

from rad_wrappers import _core
from rad_wrappers.attack_wrappers import CriticalPoint, Rollout, return_loss
from rad_wrappers.attacks import PGD, RandomAttack
from rad_wrappers.error import InvalidArgumentError
from rad_wrappers.victims import TorchVictim

torch.set_num_threads(1)


def lane_victim(env: gym.Env) -> TorchVictim:
    return TorchVictim(SafeLanePolicy(), env.observation_space, env.action_space, kind="logits")


def run_episode(env: gym.Env, victim: TorchVictim, seed: int = 0) -> tuple[float, list[dict], list[bool]]:
    obs, info = env.reset(seed=seed)
    infos, dones, total = [info], [], 0.0
    while True:
        obs, reward, terminated, truncated, info = env.step(int(victim.act(obs[None])[0]))
        total += float(reward)
        infos.append(info)
        dones.append(terminated)
        if terminated or truncated:
            return total, infos, dones


def make_attacked(**kwargs) -> tuple[CriticalPoint, TorchVictim]:
    base = LaneTrapEnv(horizon=12, trap_step=5)
    victim = lane_victim(base)
    params = dict(m=4, n=2, delta=1.0, seed=0)
    params.update(kwargs)
    return CriticalPoint(base, victim, PGD(eps=0.6, steps=10, seed=0), **params), victim


def test_victim_is_safe_without_attack() -> None:
    env = LaneTrapEnv(horizon=12, trap_step=5)
    total, _, dones = run_episode(env, lane_victim(env))
    assert total == 12.0 and not any(dones)


def test_finds_the_critical_step_and_causes_the_expected_damage() -> None:
    env, victim = make_attacked()
    total, infos, dones = run_episode(env, victim)
    planned = [t for t, i in enumerate(infos) if i.get("attack", {}).get("planned")]
    attacked = [t for t, i in enumerate(infos) if i["attack"]["attacked"]]
    # Plans run at steps 0 and 4 (every m = 4 steps); only the window 4..7 holds the trap.
    assert planned == [0, 4]
    assert infos[0]["attack"]["damage"] == 0.0 and not infos[0]["attack"]["attacked"]
    # From step 4: the unforced rollout earns 4; (0, 1) and (1, 0) crash at step 5 (+1 − 10): damage 13.
    assert infos[4]["attack"]["damage"] == pytest.approx(13.0)
    assert attacked == [4, 5]
    # The first best sequence is (0, 1): keep the lane at step 4, switch into the trap at step 5.
    assert [infos[t]["attack"]["target"] for t in attacked] == [0, 1]
    assert infos[5]["attack"]["action_changed"] and infos[5]["attack"]["success"]
    assert not infos[4]["attack"]["action_changed"] and infos[4]["attack"]["success"]
    assert infos[5]["attack"]["norm"] <= 0.6 + 1e-6
    # The crash happens at the trap step; the episode returns 5 · 1 − 10 = −5 instead of 12.
    assert dones.index(True) == 5 and total == -5.0
    # The search left the env where it was: the clean observation at step 5 is lane 0, t = 5/12.
    np.testing.assert_array_equal(infos[5]["clean_obs"], np.array([0.0, 5 / 12], dtype=np.float32))


def test_threshold_above_the_damage_means_no_attack() -> None:
    env, victim = make_attacked(delta=13.0)
    total, infos, _ = run_episode(env, victim)
    assert total == 12.0 and not any(i["attack"]["attacked"] for i in infos)


def test_pluggable_damage_metric() -> None:
    seen: list[tuple[int, int]] = []

    def crashes(baseline: Rollout, forced: Rollout) -> float:
        seen.append((len(baseline.actions), len(forced.actions)))
        return float(forced.terminated) - float(baseline.terminated)

    env, victim = make_attacked(damage=crashes, delta=0.5)
    total, infos, _ = run_episode(env, victim)
    assert total == -5.0 and infos[4]["attack"]["damage"] == 1.0
    # Baselines run the full horizon m = 4; crashing rollouts stop at the crash.
    assert (4, 2) in seen and (4, 4) in seen
    assert return_loss(Rollout([0], np.array([2.0]), [None], False, False), Rollout([1], np.array([-1.0]), [None], True, False)) == 3.0


def test_sequences_enumerate_small_sets_and_sample_large_ones_seeded() -> None:
    np.testing.assert_array_equal(_core.forced_sequences(2, 2, 64, 0, 0), [[0, 0], [0, 1], [1, 0], [1, 1]])
    a = _core.forced_sequences(5, 3, 10, 7, 1)
    assert a.shape == (10, 3) and len({tuple(r) for r in a}) == 10
    np.testing.assert_array_equal(a, _core.forced_sequences(5, 3, 10, 7, 1))
    assert not np.array_equal(a, _core.forced_sequences(5, 3, 10, 7, 2))
    assert _core.critical_choice([0.0, 13.0, 13.0, 0.0], 1.0) == 1
    assert _core.critical_choice([0.0, 1.0], 1.0) is None


def test_continuous_search_leaves_the_mujoco_env_untouched() -> None:
    env = gym.make("Hopper-v5")
    twin = gym.make("Hopper-v5")
    victim = TorchVictim(torch.nn.Linear(11, 3), env.observation_space, env.action_space, kind="deterministic")
    attacked = CriticalPoint(env, victim, PGD(eps=0.05, steps=3, seed=0), m=3, n=1, delta=-1e9, max_sequences=4, seed=0)
    obs, info = attacked.reset(seed=3)
    twin_obs, _ = twin.reset(seed=3)
    for t in range(7):
        np.testing.assert_array_equal(info["clean_obs"], twin_obs)
        assert info["attack"]["planned"] == (t % 3 == 0)
        assert info["attack"]["attacked"] == (t % 3 == 0)  # delta = −inf: every plan is executed
        action = victim.act(obs[None])[0]
        obs, r, *_, info = attacked.step(action)
        twin_obs, r_twin, *_ = twin.step(action)
        assert r == r_twin
    # The forced sequences are draws in the action box.
    seqs = attacked.sequences()
    assert seqs.shape == (4, 1, 3) and np.all(np.abs(seqs) <= 1.0)


def test_works_under_sb3_vectorised_evaluation() -> None:
    victim = lane_victim(LaneTrapEnv())
    venv = DummyVecEnv([lambda: CriticalPoint(LaneTrapEnv(), victim, PGD(eps=0.6, steps=10, seed=0), m=4, n=2, delta=1.0, seed=0)])
    obs = venv.reset()
    total, attacked = 0.0, []
    for t in range(1, 13):
        obs, rewards, dones, infos = venv.step(victim.act(obs))
        total += float(rewards[0])
        attacked.append(infos[0]["attack"]["attacked"])
        if dones[0]:
            break
    # Entry k is the observation returned by the (k+1)-th step, which starts step k+1: steps 4 and 5
    # are attacked; the terminal observation of the crash at step 5 is not.
    assert total == -5.0 and t == 6 and attacked == [False, False, False, True, True, False]
    # DummyVecEnv reset the member: the new episode's first observation starts a plan again.
    assert venv.reset_infos[0]["attack"]["planned"]


def test_rejects_bad_arguments() -> None:
    env = LaneTrapEnv()
    victim = lane_victim(env)
    with pytest.raises(InvalidArgumentError) as err:
        CriticalPoint(env, victim, PGD(eps=0.1), m=2, n=3)
    assert err.value.arg == "m"
    with pytest.raises(InvalidArgumentError) as err:
        CriticalPoint(env, victim, RandomAttack(eps=0.1))
    assert err.value.arg == "attack"
    with pytest.raises(InvalidArgumentError) as err:
        CriticalPoint(env, victim, PGD(eps=0.1), damage="loss")
    assert err.value.arg == "damage"
    attacked = CriticalPoint(env, victim, PGD(eps=0.1), m=4, n=1, damage=lambda b, f: float("nan"))
    with pytest.raises(InvalidArgumentError) as err:
        attacked.reset(seed=0)
    assert err.value.arg == "damage"
    spec_kwargs = CriticalPoint(gym.make("CartPole-v1"), TorchVictim(torch.nn.Linear(4, 2), gym.make("CartPole-v1").observation_space,
                                gym.make("CartPole-v1").action_space), PGD(eps=0.1), m=5, n=2, seed=3).spec.additional_wrappers[-1].kwargs
    assert spec_kwargs["m"] == 5 and spec_kwargs["n"] == 2 and spec_kwargs["seed"] == 3
