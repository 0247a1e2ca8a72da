"""DmcSimulationReward against dm-control itself: exact on true observations, any pose, batched = per row, bad input."""

from __future__ import annotations

import copy
import pickle
import subprocess
import sys
from typing import Any

import gymnasium as gym
import numpy as np
import pytest
import shimmy  # noqa: F401  (registers the dm_control/ ids)

import rad_wrappers as rw
from rad_wrappers.error import InvalidArgumentError, OracleError, ShapeError
from rad_wrappers.harness import make_env
from rad_wrappers.oracles import DmcReward, DmcSimulationReward

TASKS = list(DmcSimulationReward.supported_tasks)


def dmc_id(task: str) -> str:
    return f"dm_control/{task}-v0"


def rollout(env: Any, steps: int, seed: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Random actions from a seeded reset: ``(observation acted on, action, reward paid)`` per step."""
    rng = np.random.default_rng(seed)
    obs, _ = env.reset(seed=seed)
    seen, taken, paid = [], [], []
    for _ in range(steps):
        action = rng.uniform(-1.0, 1.0, env.action_space.shape)
        seen.append(obs)
        taken.append(action)
        obs, reward, terminated, truncated, _ = env.step(action)
        paid.append(float(reward))
        if terminated or truncated:
            obs, _ = env.reset()
    return np.stack(seen), np.stack(taken), np.asarray(paid)


@pytest.mark.parametrize("task", TASKS)
def test_reproduces_the_reward_of_every_step_on_the_true_observation(task: str) -> None:
    env = make_env(dmc_id(task), seed=0)
    oracle = DmcSimulationReward(env, nthread=0)
    obs, act, paid = rollout(env, 150, seed=len(task))
    simulated = oracle(obs, act)
    np.testing.assert_allclose(simulated, paid, rtol=0, atol=1e-8)
    if paid.std() > 1e-3:  # the analytic oracle judges the state acted on, one step behind
        assert np.abs(DmcReward(env)(obs, act) - paid).max() > 1e-4
    assert oracle.exact and oracle.task == task


def _pose(physics: Any, rng: np.random.Generator) -> None:
    """Any pose: unlimited hinges anywhere on the circle, limited ones anywhere in their range."""
    model = physics.model
    q = physics.data.qpos
    for j in range(model.njnt):
        adr = model.jnt_qposadr[j]
        if model.jnt_type[j] == 3:  # hinge
            lo, hi = model.jnt_range[j] if model.jnt_limited[j] else (-np.pi, np.pi)
            q[adr] = rng.uniform(lo, hi)
        elif model.jnt_type[j] == 2 and model.jnt_axis[j][2] == 1:  # the z slide: from lying to jumping
            q[adr] = rng.uniform(-0.3, 0.6)
    physics.data.qvel[:] = rng.normal(0.0, 2.0, model.nv)


@pytest.mark.parametrize("task", ["walker-walk", "cartpole-three_poles", "hopper-hop", "cheetah-run"])
def test_any_pose_round_trips_and_steps_as_dm_control_does(task: str) -> None:
    env = make_env(dmc_id(task), seed=0)
    env.reset(seed=0)
    inner = env.unwrapped._env  # type: ignore[attr-defined]
    physics = inner.physics
    space = env.unwrapped.observation_space
    oracle = DmcSimulationReward(env, nthread=0)
    rng = np.random.default_rng(1)
    rows, actions, rewards, states = [], [], [], []
    for _ in range(60):
        with physics.reset_context():
            _pose(physics, rng)
        rows.append(gym.spaces.flatten(space, inner.task.get_observation(physics)))
        states.append(physics.data.qpos.copy())
        actions.append(rng.uniform(-1, 1, physics.model.nu))
        rewards.append(inner.step(actions[-1]).reward)
    obs, act = np.stack(rows), np.stack(actions)
    qpos, qvel = oracle.states(obs)
    truth = np.stack(states)
    omitted = {"walker": [1], "hopper": [0], "cheetah": [0]}.get(task.split("-")[0], [])  # rootx: set to 0
    keep = [i for i in range(truth.shape[1]) if i not in omitted]
    assert np.all(qpos[:, omitted] == 0.0)
    turn = np.angle(np.exp(1j * (qpos[:, keep] - truth[:, keep])))  # equal modulo 2π
    np.testing.assert_allclose(turn, 0.0, atol=1e-9)
    mask = [i for i, key in enumerate(_keys(space)) if key != "touch"]
    np.testing.assert_allclose(oracle.observations(qpos, qvel)[:, mask], obs[:, mask], atol=1e-12)
    np.testing.assert_allclose(oracle(obs, act), rewards, rtol=0, atol=1e-8)


def _keys(space: gym.spaces.Dict) -> list[str]:
    return [key for key, sub in space.spaces.items() for _ in range(gym.spaces.flatdim(sub))]


def _neighbours(task: str, n: int) -> tuple[DmcSimulationReward, np.ndarray, np.ndarray]:
    env = make_env(dmc_id(task), seed=0)
    obs, act, _ = rollout(env, n, seed=2)
    rng = np.random.default_rng(3)
    return DmcSimulationReward(env), obs + rng.uniform(-0.05, 0.05, obs.shape), act


@pytest.mark.parametrize("task", ["walker-walk", "cartpole-swingup"])
def test_batched_path_equals_a_per_row_loop_on_any_thread_count(task: str) -> None:
    oracle, obs, act = _neighbours(task, 24)
    batch = oracle(obs, act)
    loop = np.array([oracle(obs[i : i + 1], act[i : i + 1])[0] for i in range(len(obs))])
    np.testing.assert_array_equal(batch, loop)
    env = make_env(dmc_id(task))
    for nthread in (0, 1, 3):
        np.testing.assert_array_equal(DmcSimulationReward(env, nthread=nthread)(obs, act), batch)
    assert len(set(np.round(batch, 12))) > 1


def test_identical_across_processes_and_pickles() -> None:
    oracle, obs, act = _neighbours("walker-walk", 8)
    here = oracle(obs, act)
    np.testing.assert_array_equal(pickle.loads(pickle.dumps(oracle))(obs, act), here)
    np.testing.assert_array_equal(copy.deepcopy(oracle)(obs, act), here)
    code = (
        "import sys, pickle\n"
        "from rad_wrappers.harness import make_env\n"
        "from rad_wrappers.oracles import DmcSimulationReward\n"
        "obs, act = pickle.load(sys.stdin.buffer)\n"
        "sys.stdout.buffer.write(pickle.dumps(DmcSimulationReward(make_env('dm_control/walker-walk-v0'), nthread=2)(obs, act)))\n"
    )
    out = subprocess.run([sys.executable, "-c", code], input=pickle.dumps((obs, act)), capture_output=True, check=True)
    np.testing.assert_array_equal(pickle.loads(out.stdout), here)


def test_leaves_the_live_env_alone_and_works_under_ccer_on_the_raw_dict_env() -> None:
    env = gym.make(dmc_id("walker-walk"))
    env.reset(seed=4)
    data = env.unwrapped._env.physics.data  # type: ignore[attr-defined]
    before = (data.qpos.copy(), data.qvel.copy(), data.time, data.qacc_warmstart.copy())
    oracle = DmcSimulationReward(env)
    _, obs, act = _neighbours("walker-walk", 10)
    oracle(obs, act)
    for x, y in zip(before, (data.qpos, data.qvel, data.time, data.qacc_warmstart)):
        np.testing.assert_array_equal(x, y)
    wrapped = rw.CCERReward(env, oracle=oracle, eps=0.05, k=10, seed=0)
    assert wrapped.signal.reward_source == "env"  # exact: R(z, a) is the env's reward
    wrapped.reset(seed=4)
    rng = np.random.default_rng(0)
    regrets = []
    for _ in range(30):
        _, regret, _, _, info = wrapped.step(rng.uniform(-1, 1, 6))
        assert regret == info["ccer_regret"] >= 0.0
        regrets.append(regret)
    assert max(regrets) > 0.0


def test_refuses_what_it_cannot_simulate() -> None:
    with pytest.raises(OracleError, match="dm-control suite env"):
        DmcSimulationReward(gym.make("Hopper-v5"))
    with pytest.raises(OracleError, match="finger"):
        DmcSimulationReward(make_env("dm_control/finger-spin-v0"))
    with pytest.raises(OracleError, match="action space"):
        DmcSimulationReward(gym.wrappers.RescaleAction(gym.make(dmc_id("cheetah-run")), np.float64(-2.0), np.float64(2.0)))
    with pytest.raises(InvalidArgumentError, match="nthread"):
        DmcSimulationReward(make_env(dmc_id("cheetah-run")), nthread=-1)
    oracle = DmcSimulationReward(make_env(dmc_id("cheetah-run")))
    with pytest.raises(ShapeError, match="observations"):
        oracle(np.zeros((2, 16)), np.zeros((2, 6)))  # cheetah observes 17 values
    with pytest.raises(ShapeError, match="actions"):
        oracle(np.zeros((2, 17)), np.zeros((2, 5)))
    with pytest.raises(OracleError, match="one action per observation"):
        oracle(np.zeros((2, 17)), np.zeros((3, 6)))
    with pytest.raises(InvalidArgumentError, match="NaN"):
        oracle(np.full((2, 17), np.nan), np.zeros((2, 6)))
    bent = make_env(dmc_id("walker-walk"))
    bent.unwrapped._env.physics.model.jnt_axis[4] = [1.0, 0.0, 0.0]  # type: ignore[attr-defined]  # a knee turning about x
    with pytest.raises((OracleError, InvalidArgumentError), match="planar"):  # the reward kernel refuses it first
        DmcSimulationReward(bent)
    assert not DmcSimulationReward.supports(gym.make("CartPole-v1"))


def test_bench_script_measures_dm_control_at_a_tiny_budget() -> None:
    from rad_wrappers.bench import simulation_oracle as bench

    rows = bench.fidelity(["dm_control/cheetah-run-v0"], steps=60, fit_steps=200, policy_steps=0)
    assert [r["oracle"] for r in rows] == ["analytic", "simulation", "learned"]
    by = {r["oracle"]: r for r in rows}
    assert by["simulation"]["max_err"] < 1e-9 < by["analytic"]["max_err"]
    assert "| dm_control/cheetah-run-v0 | random | simulation |" in bench.fidelity_table(rows, qvel_clip=False)
    c = bench.cost("dm_control/cheetah-run-v0", steps=20, rounds=1, nthread=0)
    assert c["simulation_us"] > c["bare_us"] > 0
    assert 0 < c["physics_us"] < c["simulation_us"] - c["bare_us"] and c["rows"] == 10  # exact: R(z, a) is the env's
