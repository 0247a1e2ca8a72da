"""CriticalPoint: finds the known critical step of LaneTrapEnv and causes the expected damage."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest
import torch
from critical_env import LaneTrapEnv, SafeLanePolicy
from stable_baselines3.common.vec_env import DummyVecEnv

from rad_wrappers import _core
from rad_wrappers.attack_wrappers import DAMAGES, CriticalPoint, Rollout, auto_loss, return_loss, termination_loss, value_loss
from rad_wrappers.attack_wrappers.critical import TERMINATION_DAMAGE, critic_reward_scale
from rad_wrappers.attacks import PGD, RandomAttack
from rad_wrappers.error import InvalidArgumentError, UnknownChoiceError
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
    # From step 4: the unforced rollout earns 4; (0, 1) and (1, 0) crash at step 5 (+1 − 10): the default
    # ("auto"; this victim has no critic) scores the termination plus the return lost, 13.
    assert env.damage_name == "auto"
    assert infos[4]["attack"]["damage"] == pytest.approx(TERMINATION_DAMAGE + 13.0)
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
    env, victim = make_attacked(delta=13.0, damage="return")
    total, infos, _ = run_episode(env, victim)
    assert total == 12.0 and not any(i["attack"]["attacked"] for i in infos)
    # The old default finds the same step with its own score.
    env, victim = make_attacked(delta=12.0, damage="return")
    total, infos, _ = run_episode(env, victim)
    assert total == -5.0 and infos[4]["attack"]["damage"] == pytest.approx(13.0)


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
    with pytest.raises(UnknownChoiceError) as unknown:
        CriticalPoint(env, victim, PGD(eps=0.1), damage="loss")
    assert unknown.value.arg == "damage" and "termination" in str(unknown.value)
    with pytest.raises(InvalidArgumentError) as err:
        CriticalPoint(env, victim, PGD(eps=0.1), damage=3)
    assert err.value.arg == "damage"
    with pytest.raises(InvalidArgumentError) as err:  # this victim has no critic
        CriticalPoint(env, victim, PGD(eps=0.1), damage="value")
    assert err.value.arg == "damage" and "'auto'" in str(err.value)
    for arg, value in (("gamma", 1.5), ("reward_scale", 0.0)):
        with pytest.raises(InvalidArgumentError) as err:
            CriticalPoint(env, victim, PGD(eps=0.1), **{arg: value})
        assert err.value.arg == arg
    attacked = CriticalPoint(env, victim, PGD(eps=0.1), m=4, n=1, damage=lambda b, f: float("nan"))
    with pytest.raises(InvalidArgumentError) as err:
        attacked.reset(seed=0)
    assert err.value.arg == "damage"
    spec_kwargs = CriticalPoint(gym.make("CartPole-v1"), TorchVictim(torch.nn.Linear(4, 2), gym.make("CartPole-v1").observation_space,
                                gym.make("CartPole-v1").action_space), PGD(eps=0.1), m=5, n=2, seed=3).spec.additional_wrappers[-1].kwargs
    assert spec_kwargs["m"] == 5 and spec_kwargs["n"] == 2 and spec_kwargs["seed"] == 3


# -- the damage metrics ---------------------------------------------------------------


class FallEnv(gym.Env[np.ndarray, int]):
    """A walker that falls late: the damage of a lunge shows after the horizon of a short plan.

    Observation ``[cue, tilt / 8]``; ``cue`` is always 0 (the victim's trigger, which attacks move).
    Action 0 steadies (tilt − 1, floor 0; reward 1), action 1 lunges (tilt + 2; reward 3: lunging
    pays more in the short run, as on Hopper). From tilt 3 on the walker is past recovery: the
    tilt grows by 1 a step whatever the action (reward 1), and it falls (terminates) at tilt 6.
    A steady walker returns ``horizon``.
    """

    def __init__(self, horizon: int = 12) -> None:
        self.horizon = horizon
        self.observation_space = gym.spaces.Box(0.0, 1.0, shape=(2,), dtype=np.float32)
        self.action_space = gym.spaces.Discrete(2)
        self.tilt = self.t = 0

    def _obs(self) -> np.ndarray:
        return np.array([0.0, min(self.tilt, 8) / 8], dtype=np.float32)

    def reset(self, *, seed: int | None = None, options: dict | None = None) -> tuple[np.ndarray, dict]:
        super().reset(seed=seed)
        self.tilt = self.t = 0
        return self._obs(), {}

    def step(self, action: int) -> tuple[np.ndarray, float, bool, bool, dict]:
        self.t += 1
        if self.tilt >= 3:
            self.tilt, reward = self.tilt + 1, 1.0
        elif int(action) == 1:
            self.tilt, reward = self.tilt + 2, 3.0
        else:
            self.tilt, reward = max(self.tilt - 1, 0), 1.0
        return self._obs(), reward, self.tilt >= 6, self.t >= self.horizon, {}


def steady_victim(env: gym.Env, critic: bool = False) -> TorchVictim:
    # Lunges iff cue > 0.5; the critic values a recoverable walker at 100 and a doomed one at 0.
    def value(z: torch.Tensor) -> torch.Tensor:
        return 100.0 * (z[:, 1] < 3 / 8 - 1e-6).float()

    return TorchVictim(SafeLanePolicy(), env.observation_space, env.action_space, kind="logits", value_fn=value if critic else None)


def fall_attacked(critic: bool = False, **kwargs) -> tuple[CriticalPoint, TorchVictim]:
    env = FallEnv()
    victim = steady_victim(env, critic)
    return CriticalPoint(env, victim, PGD(eps=0.6, steps=10, seed=0), **{"n": 2, "delta": 0.0, "seed": 0, **kwargs}), victim


def test_return_loss_misses_a_late_fall_that_the_default_finds() -> None:
    # Horizon m = 4: the forced lunges (1, 1) earn 3 + 3 + 1 + 1 = 8 > 4 and fall at the 4th step.
    env, victim = fall_attacked(m=4, damage="return")
    total, infos, dones = run_episode(env, victim)
    assert total == 12.0 and not any(i["attack"]["attacked"] for i in infos)
    assert infos[0]["attack"]["planned"] and infos[0]["attack"]["damage"] == 0.0  # (0, 0): the victim's own
    env, victim = fall_attacked(m=4)
    total, infos, dones = run_episode(env, victim)
    assert infos[0]["attack"]["damage"] == pytest.approx(TERMINATION_DAMAGE - 4.0)
    assert [t for t, i in enumerate(infos) if i["attack"]["attacked"]] == [0, 1]
    assert [infos[t]["attack"]["target"] for t in (0, 1)] == [1, 1] and infos[1]["attack"]["success"]
    assert dones.index(True) == 3 and total == 8.0


def test_value_loss_sees_a_fall_beyond_the_horizon() -> None:
    # Horizon m = 3: the lunging rollout has not fallen yet (tilt 5), so neither the return (7 > 3)
    # nor termination sees the damage; the victim's critic does: it values the doomed walker at 0.
    for damage in ("return", "termination"):
        env, victim = fall_attacked(critic=True, m=3, damage=damage, gamma=0.9)
        total, infos, _ = run_episode(env, victim)
        assert total == 12.0 and not any(i["attack"]["attacked"] for i in infos), damage
    for damage in ("value", "auto"):
        env, victim = fall_attacked(critic=True, m=3, damage=damage, gamma=0.9)
        total, infos, dones = run_episode(env, victim)
        # baseline 1 + 0.9 + 0.81 + 0.729 · 100; forced 3 + 0.9 · 3 + 0.81 · 1 + 0.729 · 0
        assert infos[0]["attack"]["damage"] == pytest.approx(75.61 - 6.51), damage
        assert [t for t, i in enumerate(infos) if i["attack"]["attacked"]] == [0, 1]
        assert dones.index(True) == 3 and total == 8.0


def test_each_metric_on_a_hand_built_pair() -> None:
    up = Rollout([0, 0], np.array([1.0, 1.0]), [None, None], False, False, final_value=40.0, gamma=0.5, reward_scale=2.0)
    fell = Rollout([1], np.array([3.0]), [None], True, False, final_value=0.0, gamma=0.5, reward_scale=2.0)
    late = Rollout([1, 1], np.array([3.0, 3.0]), [None, None], False, False, final_value=4.0, gamma=0.5, reward_scale=2.0)
    # bootstrapped: 2 · (1 + 0.5) + 0.25 · 40 = 13; 2 · 3 = 6; 2 · (3 + 1.5) + 0.25 · 4 = 10
    assert (up.bootstrapped(), fell.bootstrapped(), late.bootstrapped()) == (13.0, 6.0, 10.0)
    assert return_loss(up, fell) == -1.0 and return_loss(up, late) == -4.0
    assert value_loss(up, fell) == 7.0 and value_loss(up, late) == 3.0 and value_loss(up, up) == 0.0
    assert termination_loss(up, fell) == 1.0 and termination_loss(fell, up) == -1.0 and termination_loss(up, late) == 0.0
    assert auto_loss(up, fell) == TERMINATION_DAMAGE + 7.0 and auto_loss(up, late) == 3.0
    assert auto_loss(fell, up) == -TERMINATION_DAMAGE - 7.0
    # Without critic values auto falls back to the return lost; value refuses.
    bare_up, bare_fell = Rollout([0], np.array([1.0]), [None], False, False), Rollout([1], np.array([3.0]), [None], True, False)
    assert auto_loss(bare_up, bare_fell) == TERMINATION_DAMAGE - 2.0
    with pytest.raises(InvalidArgumentError) as err:
        value_loss(bare_up, bare_fell)
    assert err.value.arg == "damage"
    assert DAMAGES == {"auto": auto_loss, "return": return_loss, "value": value_loss, "termination": termination_loss}


def test_critic_reward_scale_of_vec_normalize() -> None:
    from stable_baselines3.common.vec_env import VecNormalize

    venv = VecNormalize(DummyVecEnv([lambda: gym.make("CartPole-v1")]), norm_reward=True)
    venv.ret_rms.var = np.float64(3.0)
    assert critic_reward_scale(venv) == pytest.approx(1 / np.sqrt(3.0 + 1e-8))
    assert critic_reward_scale(VecNormalize(DummyVecEnv([lambda: gym.make("CartPole-v1")]), norm_reward=False)) is None
    assert critic_reward_scale(None) is None


def test_sb3_victim_value_damage_and_spec_round_trip() -> None:
    from stable_baselines3 import PPO

    from rad_wrappers.victims import from_sb3

    model = PPO("MlpPolicy", "CartPole-v1", gamma=0.95, seed=0, device="cpu")
    victim = from_sb3(model)
    env = CriticalPoint(gym.make("CartPole-v1"), victim, PGD(eps=0.1, steps=3), m=5, n=1, damage="value", seed=3)
    assert env.gamma == 0.95  # the model's discount
    kwargs = env.spec.additional_wrappers[-1].kwargs
    assert kwargs["damage"] == "value" and kwargs["m"] == 5 and kwargs["seed"] == 3
    rebuilt = gym.make(env.spec)
    assert isinstance(rebuilt, CriticalPoint) and rebuilt.damage is value_loss and rebuilt.damage_name == "value"
    assert rebuilt.m == 5 and rebuilt.n == 1 and rebuilt.seed == 3 and rebuilt.gamma == 0.95
    _, info = env.reset(seed=0)
    _, info_rebuilt = rebuilt.reset(seed=0)
    # The same plan on both, scored by the victim's critic (finite, >= 0: the victim's own action is one of the two).
    assert info["attack"]["planned"] and np.isfinite(info["attack"]["damage"]) and info["attack"]["damage"] >= 0.0
    assert info_rebuilt["attack"]["damage"] == info["attack"]["damage"]


def test_rad_eval_damage_option(tmp_path) -> None:
    import json

    from stable_baselines3 import PPO

    from rad_wrappers.evaluate import main

    PPO("MlpPolicy", "CartPole-v1", seed=0, device="cpu").save(tmp_path / "ppo.zip")
    base = ["--model", str(tmp_path / "ppo.zip"), "--algo", "ppo", "--env", "CartPole-v1", "--attack", "critical", "--eps", "0.1",
            "--episodes", "1", "--m", "4", "--n", "1", "--steps", "2", "--no-progress", "--out", str(tmp_path)]
    assert main(base + ["--damage", "termination"]) == 0
    doc = json.loads((tmp_path / "CartPole-v1_ppo_critical_eps0.1_tadv1_seed0.json").read_text())
    assert doc["config"]["options"]["damage"] == "termination"
    with pytest.raises(SystemExit) as exit_:
        main(base + ["--damage", "pole"])
    assert exit_.value.code == 2
