"""VecCCERReward on real SB3 vec envs: member for member the numbers of a CCERReward in each member."""

from __future__ import annotations

import pickle
from collections.abc import Callable
from typing import Any

import gymnasium as gym
import numpy as np
import pytest
import torch as th
from stable_baselines3 import PPO
from stable_baselines3.common.vec_env import DummyVecEnv, SubprocVecEnv, VecEnv, VecMonitor

import rad_wrappers as rw
from rad_wrappers.error import InvalidArgumentError, ShapeError, UnknownChoiceError
from rad_wrappers.sb3 import RadPPO, VecCCERReward
from rad_wrappers.sb3.vec import member_seeds

N = 3
KEYS = (rw.ENV_REWARD, rw.CCER_REGRET, rw.NEIGHBOUR_REWARD_MIN)


def pole_reward(obs: np.ndarray, actions: np.ndarray) -> np.ndarray:
    """A smooth stand-in reward of CartPole observations (module level: SubprocVecEnv pickles it)."""
    obs = np.asarray(obs, dtype=np.float64).reshape(len(actions), -1)
    return 1.0 - np.abs(obs[:, 2]) - 0.1 * np.abs(obs[:, 0]) + 0.01 * np.asarray(actions, dtype=np.float64)


def _hopper() -> gym.Env:
    return gym.make("Hopper-v5", max_episode_steps=25)


def _pole() -> gym.Env:
    return gym.make("CartPole-v1")


class SplitPole(gym.ObservationWrapper):
    """CartPole with a Dict observation: the cart's two numbers and the pole's two."""

    def __init__(self, env: gym.Env) -> None:
        super().__init__(env)
        box = gym.spaces.Box(-np.inf, np.inf, (2,), np.float32)
        self.observation_space = gym.spaces.Dict({"cart": box, "pole": box})

    def observation(self, observation: np.ndarray) -> dict[str, np.ndarray]:
        return {"cart": observation[:2], "pole": observation[2:]}


def _dict_pole() -> gym.Env:
    return SplitPole(gym.make("CartPole-v1"))


CASES: dict[str, tuple[Callable[[], gym.Env], Any]] = {
    "hopper": (_hopper, "analytic"),  # the fused Rust path (MujocoLocomotionReward)
    "cartpole": (_pole, pole_reward),  # the general path (a callable, one call for N·K neighbours)
    "dict": (_dict_pole, pole_reward),  # SB3's stacked Dict observations, split per member (the oracle sees them flattened)
}


def _reference(make: Callable[[], gym.Env], oracle: Any, seeds: list[int], **kwargs: Any) -> VecEnv:
    """What VecCCERReward replaces: a CCERReward inside every member."""
    def member(s: int) -> Callable[[], gym.Env]:
        return lambda: rw.CCERReward(make(), oracle, eps=3 / 255, k=10, seed=s, **kwargs)

    return DummyVecEnv([member(s) for s in seeds])


def _run(venv: VecEnv, actions: np.ndarray) -> list[Any]:
    """Seeded reset, half the steps, a reseed mid-way, the other half (auto-resets happen throughout)."""
    out = []
    venv.seed(7)
    venv.reset()
    for t, a in enumerate(actions):
        if t == len(actions) // 2:
            venv.seed(100)
            venv.reset()
        out.append(venv.step(a))
    venv.close()
    return out


@pytest.mark.parametrize("case,kind", [(c, k) for c in ("hopper", "cartpole") for k in ("dummy", "subproc")] + [("dict", "dummy")])
def test_each_member_gets_the_numbers_of_its_own_ccer_reward(case: str, kind: str) -> None:
    make, oracle = CASES[case]
    if oracle == "analytic":
        oracle = rw.oracles.for_env(make(), prefer="analytic")
    seeds = member_seeds(5, N)
    space = make().action_space
    space.seed(0)
    actions = np.stack([np.stack([space.sample() for _ in range(N)]) for _ in range(60)])
    base = DummyVecEnv([make] * N) if kind == "dummy" else SubprocVecEnv([make] * N, start_method="fork")
    got = _run(VecCCERReward(base, oracle, eps=3 / 255, k=10, seed=5), actions)
    want = _run(_reference(make, oracle, seeds), actions)
    dones = 0
    for (obs, rew, done, infos), (obs_w, rew_w, done_w, infos_w) in zip(got, want):
        for part in obs if isinstance(obs, dict) else [None]:
            np.testing.assert_array_equal(obs if part is None else obs[part], obs_w if part is None else obs_w[part])
        np.testing.assert_array_equal(done, done_w)
        # SB3 keeps the rewards in the base's dtype: float32 in DummyVecEnv, float64 from SubprocVecEnv's workers.
        assert rew.dtype == (np.float32 if kind == "dummy" else np.float64)
        np.testing.assert_array_equal(rew.astype(np.float32), rew_w)
        for info, info_w in zip(infos, infos_w):
            assert [info[key] for key in KEYS[1:]] == [info_w[key] for key in KEYS[1:]]
            # The env's reward as the vec env reports it (DummyVecEnv rounds it to float32).
            assert info[rw.ENV_REWARD] in (info_w[rw.ENV_REWARD], float(np.float32(info_w[rw.ENV_REWARD])))
            if "terminal_observation" in info_w:
                assert str(info["terminal_observation"]) == str(info_w["terminal_observation"])
        dones += int(done.sum())
    regrets = np.array([[info[rw.CCER_REGRET] for info in step[3]] for step in got])
    assert dones >= N  # every member went through SB3's auto-reset at least once
    assert np.all(regrets >= 0) and np.mean(regrets > 0) > 0.5
    assert not np.allclose(regrets[:, 0], regrets[:, 1])  # the members' streams are their own


def test_utility_output_shares_one_oracle_that_learns_from_every_member() -> None:
    class Counting(rw.oracles.CallableOracle):
        def __init__(self) -> None:
            super().__init__(pole_reward)
            self.seen = 0

        def update(self, observations: Any, actions: Any, rewards: np.ndarray) -> None:
            self.seen += len(rewards)

    oracle = Counting()
    venv = VecCCERReward(DummyVecEnv([_pole] * N), oracle, eps=0.05, output="utility", beta=2.0, seed=1)
    venv.reset()
    for _ in range(4):
        _, rew, _, infos = venv.step(np.ones(N, dtype=np.int64))
        want = [info[rw.ENV_REWARD] - 2.0 * info[rw.CCER_REGRET] for info in infos]
        np.testing.assert_array_equal(rew, np.asarray(want, dtype=np.float32))
    assert oracle.seen == 4 * N and venv.oracle is oracle
    venv.update_oracle = False
    venv.step(np.ones(N, dtype=np.int64))
    assert oracle.seen == 4 * N
    venv.close()


def test_save_load_and_training_under_sb3(tmp_path: Any) -> None:
    oracle = rw.oracles.for_env(_hopper())
    venv = VecCCERReward(DummyVecEnv([_hopper] * 2), oracle, eps=3 / 255, k=10, seed=[3, 9], output="utility", beta=0.0)
    # RAD-PPO reads env_reward and ccer_regret from infos: VecCCERReward feeds it as CCERReward members do.
    model = RadPPO("MlpPolicy", VecMonitor(venv), n_steps=32, batch_size=32, n_epochs=1, seed=0)
    model.learn(64)
    model.save(tmp_path / "ppo")
    venv.save(str(tmp_path / "ccer.pkl"))
    loaded = VecCCERReward.load(str(tmp_path / "ccer.pkl"), DummyVecEnv([_hopper] * 2))
    assert loaded.seed_per_member == [3, 9] and loaded.output == "utility" and loaded.signal.sampler.k == 10
    model = RadPPO.load(tmp_path / "ppo", env=VecMonitor(loaded))
    model.learn(32, reset_num_timesteps=False)
    # A fresh wrapper and the loaded one replay the same regrets from the same seeds.
    runs = []
    for wrapper in (loaded, VecCCERReward(DummyVecEnv([_hopper] * 2), oracle, eps=3 / 255, k=10, seed=[3, 9])):
        wrapper.seed(4)
        wrapper.reset()
        runs.append([[i[rw.CCER_REGRET] for i in wrapper.step(np.full((2, 3), 0.3))[3]] for _ in range(5)])
        wrapper.close()
    assert runs[0] == runs[1] and min(map(min, runs[0])) > 0
    clone = pickle.loads(pickle.dumps(venv))
    assert clone.venv is None
    with pytest.raises(InvalidArgumentError) as info:
        clone.set_venv(DummyVecEnv([_hopper] * 3))
    assert info.value.arg == "venv"
    plain = PPO("MlpPolicy", VecCCERReward(DummyVecEnv([_pole] * 2), pole_reward, eps=0.05, seed=0), n_steps=16, batch_size=16, n_epochs=1)
    plain.learn(32)  # SB3's own PPO trains on the regret as its reward
    assert np.isfinite(plain.logger.name_to_value.get("train/loss", 0.0))


def test_oracle_auto_builds_for_envs_oracle_also_across_processes() -> None:
    venv = VecCCERReward(SubprocVecEnv([_hopper] * 2, start_method="fork"), "auto", eps=3 / 255, seed=0)
    assert type(venv.oracle).__name__ == "MujocoSimulationReward"  # for_env's default for the v5 MuJoCo envs
    venv.reset()
    _, _, _, infos = venv.step(np.zeros((2, 3)))
    assert all(info[rw.CCER_REGRET] >= 0 for info in infos)
    venv.close()


def test_bad_arguments_raise_typed_errors() -> None:
    venv = DummyVecEnv([_pole] * 2)
    cases: list[tuple[dict[str, Any], type[Exception], str]] = [
        (dict(venv=_pole()), InvalidArgumentError, "venv"),
        (dict(output="reward"), UnknownChoiceError, "output"),
        (dict(oracle="learned"), UnknownChoiceError, "oracle"),
        (dict(seed=[1, 2, 3]), InvalidArgumentError, "seed"),
        (dict(seed="0"), InvalidArgumentError, "seed"),
        (dict(eps=-1.0), InvalidArgumentError, "eps"),
        (dict(k=0), InvalidArgumentError, "k"),
        (dict(beta=float("nan")), InvalidArgumentError, "beta"),
    ]
    for override, error, arg in cases:
        kwargs: dict[str, Any] = dict(venv=venv, oracle=pole_reward, eps=0.05, seed=0)
        kwargs.update(override)
        with pytest.raises(error) as info:
            VecCCERReward(**kwargs)
        assert getattr(info.value, "arg", None) == arg, override
    wrapped = VecCCERReward(venv, pole_reward, eps=0.05, seed=0)
    with pytest.raises(gym.error.ResetNeeded):
        wrapped.step(np.zeros(2, dtype=np.int64))
    wrapped.reset()
    for bad in (np.array([0, 2]), np.array([0.5, 1.0]), np.zeros(3, dtype=np.int64)):
        with pytest.raises(InvalidArgumentError) as info:
            wrapped.step(bad)
        assert info.value.arg == "actions"
    box = VecCCERReward(DummyVecEnv([_hopper]), "auto", eps=0.01, seed=0)
    box.reset()
    with pytest.raises(ShapeError):
        box.step(np.zeros((1, 2)))
    box.close()
    wrapped.close()


@pytest.mark.parametrize("case", ["hopper", "cartpole"])
def test_each_step_is_one_rust_call_for_all_members(case: str, monkeypatch: pytest.MonkeyPatch) -> None:
    """The whole batch goes through one RegretSignal.compute per step: one fused ccer_step (kernel
    oracles), or one sampling call, one oracle call and one reduction (any other oracle)."""
    from rad_wrappers import _core
    from rad_wrappers.neighbourhood import NeighbourhoodSampler

    calls = {"ccer_step": 0, "sample_flat": 0, "ccer_regret": 0, "oracle": 0}

    def counting(name: str, real: Callable[..., Any]) -> Callable[..., Any]:
        def wrapped(*args: Any, **kwargs: Any) -> Any:
            calls[name] += 1
            return real(*args, **kwargs)

        return wrapped

    monkeypatch.setattr(_core, "ccer_step", counting("ccer_step", _core.ccer_step))
    monkeypatch.setattr(_core, "ccer_regret", counting("ccer_regret", _core.ccer_regret))
    monkeypatch.setattr(NeighbourhoodSampler, "sample_flat", counting("sample_flat", NeighbourhoodSampler.sample_flat))
    make, oracle = CASES[case]
    oracle = rw.oracles.for_env(make(), prefer="analytic") if oracle == "analytic" else counting("oracle", oracle)
    venv = VecCCERReward(DummyVecEnv([make] * N), oracle, eps=3 / 255, k=10, seed=5)
    venv.seed(7)
    venv.reset()
    space = make().action_space
    steps = 12
    for _ in range(steps):
        _, regret, _, infos = venv.step(np.stack([space.sample() for _ in range(N)]))
        assert regret.shape == (N,) and all(info[rw.CCER_REGRET] >= 0 for info in infos)
    venv.close()
    if case == "hopper":
        assert calls == {"ccer_step": steps, "sample_flat": 0, "ccer_regret": 0, "oracle": 0}
    else:  # the oracle scores the N·K neighbours, then the N observations themselves (reward_source="oracle")
        assert calls == {"ccer_step": 0, "sample_flat": steps, "ccer_regret": steps, "oracle": 2 * steps}


def test_rad_drn_recognises_the_wrapper_and_learns_on_its_regret() -> None:
    from rad_wrappers.envs import RISKY_PATH_ID
    from rad_wrappers.sb3 import RadDRN

    def road() -> gym.Env:
        return gym.make(RISKY_PATH_ID)

    probe = road().unwrapped
    oracle = rw.oracles.CallableOracle(probe.reward_of, exact=True)
    eps = probe.design_eps
    venv = VecCCERReward(DummyVecEnv([road] * 2), oracle, eps=eps, k=10, mode="sign", output="regret", seed=0)
    model = RadDRN("MlpPolicy", venv, learning_starts=100, train_freq=1, batch_size=32, buffer_size=1_000, seed=0)
    model.learn(300)  # no require_regret_env=False: RadDRN sees the VecCCERReward in the stack
    assert model.num_timesteps >= 300
    rewards = model.replay_buffer.rewards[: model.replay_buffer.pos]
    assert rewards.shape[0] > 0 and np.all(rewards >= 0) and np.any(rewards > 0)  # it trained on the regrets
    q = model.q_net(th.as_tensor(np.zeros((1, *venv.observation_space.shape), dtype=np.float32)))
    assert bool(th.isfinite(q).all())
    utility = VecCCERReward(DummyVecEnv([road] * 2), oracle, eps=eps, k=10, output="utility", seed=0)
    with pytest.raises(InvalidArgumentError) as info:
        RadDRN("MlpPolicy", utility)  # a utility reward is not the regret
    assert info.value.arg == "env"
    venv.close()
    utility.close()


def test_rows_carry_the_member_and_episode_seeds_through_pickles(tmp_path: Any) -> None:
    from rad_wrappers.ccer import _episode_seed

    venv = VecCCERReward(DummyVecEnv([_pole] * N), pole_reward, eps=0.05, seed=[4, 8, 2**64 - 1])
    assert venv.sampler.row_seeds == {0: 4, 1: 8, 2: 2**64 - 1}
    venv.seed(30)
    venv.reset()
    want = {i: _episode_seed(s, 30 + i) for i, s in enumerate([4, 8, 2**64 - 1])}
    assert venv.sampler.row_seeds == want
    venv.save(str(tmp_path / "ccer.pkl"))
    assert [p.name for p in tmp_path.iterdir()] == ["ccer.pkl"]  # the atomic write leaves no temporary file
    loaded = VecCCERReward.load(str(tmp_path / "ccer.pkl"), DummyVecEnv([_pole] * N))
    assert loaded.sampler.row_seeds == want and loaded.seed_per_member == [4, 8, 2**64 - 1]
    venv.close()
    loaded.close()
