"""HighwaySimulationReward: one policy step of the scene an observation describes, on the Rust twin."""

from __future__ import annotations

import copy
import pickle
import subprocess
import sys
import warnings
from typing import Any

import gymnasium as gym
import numpy as np
import pytest
from stable_baselines3.common.vec_env import DummyVecEnv, SubprocVecEnv

import rad_wrappers as rw
from rad_wrappers.error import OracleError, ShapeError
from rad_wrappers.highway import TwinVectorEnv
from rad_wrappers.oracles import HighwayReward, HighwaySimulationReward, for_env
from rad_wrappers.sb3 import VecCCERReward
from rad_wrappers.sb3.vec import member_seeds

TWINS = ("rad/highway-fast-v0", "rad/merge-v0", "rad/roundabout-v0", "rad/intersection-v0")


def _highway_env(env_id: str) -> gym.Env:
    import highway_env  # noqa: F401  (registers the ids)

    with warnings.catch_warnings():
        warnings.simplefilter("ignore", DeprecationWarning)
        return gym.make(env_id)


def _neighbours(obs: np.ndarray, k: int, seed: int, eps: float = 3 / 255) -> np.ndarray:
    rng = np.random.default_rng(seed)
    return (obs[None] + rng.uniform(-eps, eps, (k, *obs.shape))).astype(np.float32)


@pytest.mark.parametrize("env_id", TWINS)
def test_on_the_true_observation_the_twin_pays_its_own_reward_and_termination(env_id: str) -> None:
    env = gym.make(env_id)
    oracle = HighwaySimulationReward(env)
    assert oracle.exact and oracle.scene_dependent
    obs, _ = env.reset(seed=3)
    rng = np.random.default_rng(0)
    ends = 0
    for _ in range(150):
        a = int(rng.integers(env.action_space.n))
        rewards, terminated = oracle.step(obs[None], [a])
        obs, reward, term, trunc, _ = env.step(a)
        assert rewards[0] == reward and bool(terminated[0]) == term
        if term or trunc:
            ends += int(term)
            obs, _ = env.reset()
    assert ends > 0  # crashes (and, on intersection, arrivals) were reproduced, not only cruising


@pytest.mark.parametrize("env_id", ("highway-fast-v0", "intersection-v0"))
def test_on_highway_env_itself_the_reward_is_the_envs(env_id: str) -> None:
    # intersection-v0 clears and spawns vehicles after the observation it returns: the observation
    # acted on is the reference its rows are matched against (as CCERReward passes it).
    env = _highway_env(env_id)
    oracle = HighwaySimulationReward(env)
    obs, _ = env.reset(seed=1)
    rng = np.random.default_rng(1)
    for _ in range(40):
        a = int(rng.integers(5 if env_id == "highway-fast-v0" else 3))
        oracle.before_step(obs[None])
        rewards, terminated = oracle.step(obs[None], [a])
        oracle.after_step()
        obs, reward, term, trunc, _ = env.step(a)
        assert rewards[0] == pytest.approx(reward, abs=1e-9) and bool(terminated[0]) == term
        if term or trunc:
            obs, _ = env.reset()


def test_a_neighbour_that_puts_the_next_car_on_the_ego_pays_the_crash() -> None:
    env = gym.make("rad/highway-fast-v0")
    obs, _ = env.reset(seed=0)
    oracle = HighwaySimulationReward(env)
    scene = oracle.scenes()[0]
    np.testing.assert_array_equal(scene.observation, obs)
    moved = obs.copy()
    moved[1, 1:3] = 0.0  # row 1's relative x and y: the nearest car where the ego is
    (r_true, r_moved), (t_true, t_moved) = oracle.step(np.stack([obs, moved]), [1, 1])
    assert not t_true and t_moved
    # highway-fast's collision reward is -1 on a [-1, 0.5] scale mapped to [0, 1]: at least 2/3 lost
    assert r_true - r_moved > 0.6
    # the live env is untouched by the simulation
    np.testing.assert_array_equal(env.unwrapped.observe(), obs)


def test_the_batch_equals_a_loop_and_threads_change_nothing() -> None:
    env = gym.make("rad/roundabout-v0")
    obs, _ = env.reset(seed=2)
    for _ in range(5):
        obs, *_ = env.step(1)
    batch = _neighbours(obs, 24, seed=0)
    acts = np.arange(24) % env.action_space.n
    one = HighwaySimulationReward(env, threads=1)
    r1, t1 = one.step(batch, acts)
    loop = [one.step(batch[i : i + 1], acts[i : i + 1]) for i in range(24)]
    np.testing.assert_array_equal(r1, [r[0] for r, _ in loop])
    np.testing.assert_array_equal(t1, [t[0] for _, t in loop])
    r4, t4 = HighwaySimulationReward(env, threads=4).step(batch, acts)
    np.testing.assert_array_equal(r1, r4)
    np.testing.assert_array_equal(t1, t4)
    assert len(set(r1.tolist())) > 1  # the neighbours' scenes differ


def _regrets(env_id: str, steps: int) -> list[float]:
    env = rw.CCERReward(gym.make(env_id), "auto", eps=3 / 255, k=10, seed=4)
    assert isinstance(env.oracle, HighwaySimulationReward)
    env.reset(seed=5)
    out = []
    for t in range(steps):
        _, regret, term, trunc, info = env.step(t % 5)
        assert info[rw.ENV_REWARD] - info[rw.NEIGHBOUR_REWARD_MIN] == pytest.approx(regret) or regret == 0.0
        out.append(regret)
        if term or trunc:
            env.reset()
    return out


def test_ccer_regrets_are_seeded_and_identical_across_processes() -> None:
    here = _regrets("rad/highway-fast-v0", 30)
    assert here == _regrets("rad/highway-fast-v0", 30)
    assert any(r > 0 for r in here)
    code = (
        "import sys, pickle\n"
        "sys.path.insert(0, 'tests')\n"
        "from test_oracle_highway_simulation import _regrets\n"
        "sys.stdout.buffer.write(pickle.dumps(_regrets('rad/highway-fast-v0', 30)))\n"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, check=True)
    assert pickle.loads(out.stdout) == here


def _twin(env_id: str = "rad/highway-fast-v0") -> Any:
    return lambda: gym.make(env_id)


def test_vector_wrappers_score_each_member_against_its_own_scene() -> None:
    n, seeds = 2, member_seeds(5, 2)
    actions = np.random.default_rng(0).integers(0, 5, (25, n))

    def run(venv: Any) -> np.ndarray:
        venv.seed(7)
        venv.reset()
        return np.array([[[info[rw.CCER_REGRET], info[rw.NEIGHBOUR_REWARD_MIN]] for info in venv.step(a)[3]] for a in actions])

    def reference() -> Any:
        return DummyVecEnv([lambda s=s: rw.CCERReward(gym.make("rad/highway-fast-v0"), "auto", eps=3 / 255, k=10, seed=s) for s in seeds])

    want = run(reference())
    got = run(VecCCERReward(DummyVecEnv([_twin()] * n), "auto", eps=3 / 255, k=10, seed=5))
    # The same scenes give the same numbers, up to the env's reward (in the regret, and in the minimum
    # it joins), which DummyVecEnv hands over rounded to float32; a wrong scene moves them by ~1e-3 or more.
    np.testing.assert_allclose(got, want, rtol=0, atol=1e-6)
    assert not np.array_equal(got[:, 0], got[:, 1]) and (got[..., 0] > 0).any()
    # gymnasium's vector wrapper over the twin's own vector env: each member against its own scene
    vec = TwinVectorEnv(n, "highway-fast-v0")
    oracle = HighwaySimulationReward(vec)
    obs, _ = vec.reset(seed=[1, 2])
    rewards, _ = oracle.step(np.concatenate([obs[0:1], obs[0:1], obs[1:2], obs[1:2]]), [3, 3, 3, 3])
    _, paid, *_ = vec.step(np.array([3, 3]))
    np.testing.assert_array_equal(rewards, np.repeat(paid, 2))
    wrapped = rw.VectorCCERReward(TwinVectorEnv(n, "highway-fast-v0"), "auto", eps=3 / 255, seed=0)
    wrapped.reset(seed=[1, 2])
    *_, infos = wrapped.step(np.array([3, 3]))
    np.testing.assert_array_equal(infos[rw.ENV_REWARD], paid)


def test_for_env_prefers_it_and_analytic_stays_the_fast_option() -> None:
    assert isinstance(for_env(gym.make("rad/merge-v0")), HighwaySimulationReward)
    assert isinstance(for_env(_highway_env("roundabout-v0")), HighwaySimulationReward)
    assert isinstance(for_env(gym.make("rad/merge-v0"), prefer="analytic"), HighwayReward)
    assert not HighwaySimulationReward.supports(gym.make("CartPole-v1"))


def test_copies_unbind_and_the_wrappers_rebind() -> None:
    env = gym.make("rad/highway-fast-v0")
    obs, _ = env.reset(seed=0)
    oracle = HighwaySimulationReward(env, threads=2)
    for copied in (pickle.loads(pickle.dumps(oracle)), copy.deepcopy(oracle)):
        assert copied.env is None and copied.threads == 2
        with pytest.raises(OracleError, match="bind") as info:
            copied(obs[None], [1])
        assert info.value.arg == "env"
        copied.bind(env)
        np.testing.assert_array_equal(copied(obs[None], [1]), oracle(obs[None], [1]))
    # a CCERReward given an unbound copy binds it to the env it wraps
    wrapped = rw.CCERReward(gym.make("rad/highway-fast-v0"), copy.deepcopy(oracle), eps=3 / 255, seed=0)
    wrapped.reset(seed=0)
    _, _, _, _, info = wrapped.step(1)
    assert wrapped.oracle.env is wrapped.env and info[rw.CCER_REGRET] >= 0


def test_bad_envs_and_inputs_raise_typed_errors() -> None:
    with pytest.raises(OracleError, match="LearnedRewardModel") as info:
        HighwaySimulationReward(gym.make("CartPole-v1"))
    assert info.value.arg == "env"
    with pytest.raises(OracleError, match="shuffled"):
        HighwaySimulationReward(gym.make("rad/highway-fast-v0", config={"observation": {"type": "Kinematics", "order": "shuffled"}}))
    with pytest.raises(OracleError, match="other processes"):
        HighwaySimulationReward(SubprocVecEnv([_twin()] * 2, start_method="fork"))
    env = gym.make("rad/highway-fast-v0")
    obs, _ = env.reset(seed=0)
    oracle = HighwaySimulationReward(env)
    with pytest.raises(ShapeError) as shape:
        oracle(obs[None, :3], [1])
    assert shape.value.arg == "observations"
    with pytest.raises(rw.error.InvalidArgumentError) as bad:
        oracle(np.full((1, *obs.shape), np.nan, dtype=np.float32), [1])
    assert bad.value.arg == "observations"
    with pytest.raises(rw.error.InvalidArgumentError) as act:
        oracle(obs[None], [7])
    assert act.value.arg == "action"
    with pytest.raises(rw.error.InvalidArgumentError) as threads:
        HighwaySimulationReward(env, threads=0)
    assert threads.value.arg == "threads"
    two = HighwaySimulationReward(DummyVecEnv([_twin()] * 2))
    two.env.reset()
    with pytest.raises(ShapeError, match="members"):
        two(np.zeros((3, *obs.shape), dtype=np.float32), [1, 1, 1])


def test_torchrl_transforms_refuse_it_with_the_fix() -> None:
    pytest.importorskip("torchrl")
    from rad_wrappers.torchrl import CCERTransform

    env = gym.make("rad/highway-fast-v0")
    with pytest.raises(OracleError, match="CCERReward") as info:
        CCERTransform(HighwaySimulationReward(env), eps=3 / 255, observation_space=env.observation_space)
    assert info.value.arg == "oracle"
