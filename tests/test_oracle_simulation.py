"""MujocoSimulationReward against the real v5 envs: exact on true observations, batched = per-sample, bad input."""

from __future__ import annotations

import copy
import pickle
import subprocess
import sys
from typing import Any

import gymnasium as gym
import mujoco
import numpy as np
import pytest
from gymnasium.wrappers import RescaleAction

import rad_wrappers as rw
from rad_wrappers.error import InvalidArgumentError, OracleError, ShapeError
from rad_wrappers.oracles.simulation import MujocoSimulationReward

ENVS = list(MujocoSimulationReward.supported_envs)
STEPS = 120


def _rollout(env: Any, steps: int = STEPS, seed: int = 0) -> dict[str, Any]:
    """A seeded random-action rollout: the observation each action was taken in, the env's answers."""
    rng = np.random.default_rng(seed)
    low, high = env.action_space.low, env.action_space.high
    obs, _ = env.reset(seed=seed)
    rec: dict[str, list[Any]] = {k: [] for k in ("obs", "act", "reward", "terminated", "first", "info")}
    first = True
    for _ in range(steps):
        action = rng.uniform(low, high)  # float64: the env's own control cost is then float64 too
        next_obs, reward, terminated, truncated, info = env.step(action)
        for k, v in zip(rec, (obs, action, reward, terminated, first, info)):
            rec[k].append(v)
        obs, first = next_obs, False
        if terminated or truncated:
            obs, _ = env.reset()
            first = True
    out: dict[str, Any] = {k: np.asarray(v) for k, v in rec.items() if k != "info"}
    out["info"] = rec["info"]
    return out


def _unclipped(oracle: MujocoSimulationReward, obs: np.ndarray) -> np.ndarray:
    """Rows whose observed velocities are inside Hopper's / Walker2d's ±10 clip (all rows elsewhere)."""
    if oracle.env_id not in ("Hopper-v5", "Walker2d-v5"):
        return np.ones(len(obs), dtype=bool)
    _, qvel = oracle.states(obs)
    return np.asarray(np.abs(qvel).max(axis=1) < 10.0)


# --- exact on the env's true observation ------------------------------------------------------


@pytest.mark.parametrize("env_id", ENVS)
def test_reproduces_the_env_reward_and_termination(env_id: str) -> None:
    env = gym.make(env_id)
    oracle = MujocoSimulationReward(env)
    r = _rollout(env)
    sim = oracle.simulate(r["obs"], r["act"])
    ok = _unclipped(oracle, r["obs"])
    assert ok.sum() >= 20  # Walker2d under random actions exceeds ±10 on most steps
    np.testing.assert_array_equal(sim.terminated[ok], r["terminated"][ok])
    assert r["terminated"].any() or env_id in ("HalfCheetah-v5", "Swimmer-v5")
    np.testing.assert_allclose(sim.rewards, oracle(r["obs"], r["act"]), rtol=0, atol=0)
    # Every term the env reports, under its info names; they sum to the reward.
    for name, values in sim.terms.items():
        env_values = np.array([float(i[name]) for i in r["info"]])
        # Humanoid's PGS solver starts from a warm start the observation does not carry: ~1e-6.
        tol = 1e-5 if env_id == "Humanoid-v5" else 1e-9
        if name == "reward_forward" and env_id in ("Ant-v5", "Humanoid-v5"):
            tol = 0.1
        np.testing.assert_allclose(values[ok], env_values[ok], rtol=0, atol=tol, err_msg=name)
    np.testing.assert_allclose(sum(sim.terms.values()), sim.rewards, rtol=0, atol=1e-12)
    if env_id in ("Ant-v5", "Humanoid-v5"):
        # The forward term uses the previous step's left-over kinematics (docstring): exact on the
        # first step of an episode, close elsewhere.
        first = r["first"]
        np.testing.assert_allclose(sim.rewards[first], r["reward"][first], rtol=0, atol=1e-5 if env_id == "Humanoid-v5" else 1e-9)
        assert np.abs(sim.rewards - r["reward"]).mean() < 0.02
    else:
        np.testing.assert_allclose(sim.rewards[ok], r["reward"][ok], rtol=0, atol=1e-9)
    assert oracle.exact == (env_id in ("HalfCheetah-v5", "Swimmer-v5", "InvertedPendulum-v5"))


def test_clipped_velocities_are_where_walker2d_differs() -> None:
    # Walker2d's observation clips qvel to ±10; a step simulated from the clipped state is a different step.
    env = gym.make("Walker2d-v5")
    oracle = MujocoSimulationReward(env)
    r = _rollout(env, steps=300)
    ok = _unclipped(oracle, r["obs"])
    err = np.abs(oracle(r["obs"], r["act"]) - r["reward"])
    assert (~ok).any() and err[ok].max() < 1e-9 and err[~ok].max() > 1e-6


@pytest.mark.parametrize(
    ("env_id", "kwargs"),
    [
        ("Hopper-v5", {"exclude_current_positions_from_observation": False, "ctrl_cost_weight": 0.5, "healthy_z_range": (1.0, 2.0)}),
        ("Ant-v5", {"exclude_current_positions_from_observation": False, "include_cfrc_ext_in_observation": False, "main_body": "torso", "contact_cost_weight": 1e-2}),
        ("Walker2d-v5", {"terminate_when_unhealthy": False, "frame_skip": 2, "healthy_reward": 3.0, "healthy_z_range": (0.8, 1.24)}),
    ],
)
def test_non_default_constructor_arguments_are_honoured(env_id: str, kwargs: dict[str, Any]) -> None:
    env = gym.make(env_id, **kwargs)
    oracle = MujocoSimulationReward(env, nthread=0)
    r = _rollout(env, steps=60)
    sim = oracle.simulate(r["obs"], r["act"])
    ok = _unclipped(oracle, r["obs"]) & (r["first"] | (env_id != "Ant-v5"))
    np.testing.assert_allclose(sim.rewards[ok], r["reward"][ok], rtol=0, atol=1e-9)
    np.testing.assert_array_equal(sim.terminated[ok], r["terminated"][ok])
    if env_id == "Walker2d-v5":
        assert not sim.terminated.any() and (sim.terms["reward_survive"] == 0).any()


# --- batched, threaded, seeded ------------------------------------------------------------------


def _neighbours(env_id: str, n: int = 24, seed: int = 1) -> tuple[MujocoSimulationReward, np.ndarray, np.ndarray]:
    env = gym.make(env_id)
    r = _rollout(env, steps=n, seed=seed)
    rng = np.random.default_rng(seed)
    obs = r["obs"] + rng.uniform(-3 / 255, 3 / 255, size=r["obs"].shape)  # states the env never visited
    return MujocoSimulationReward(env, nthread=2), obs, r["act"]


@pytest.mark.parametrize("env_id", ["Hopper-v5", "Ant-v5"])
def test_batched_path_equals_a_per_sample_loop(env_id: str) -> None:
    oracle, obs, act = _neighbours(env_id)
    batched = oracle(obs, act)
    one_by_one = np.array([oracle(obs[i : i + 1], act[i : i + 1])[0] for i in range(len(obs))])
    np.testing.assert_array_equal(batched, one_by_one)
    np.testing.assert_array_equal(MujocoSimulationReward(gym.make(env_id), nthread=0)(obs, act), batched)
    if env_id == "Hopper-v5":
        # Against a plain mj_step loop on a fresh MjData, as the env steps.
        model = gym.make(env_id).unwrapped.model  # type: ignore[attr-defined]
        qpos, qvel = oracle.states(obs)
        expected = []
        for i in range(len(obs)):
            d = mujoco.MjData(model)
            d.qpos[:], d.qvel[:], d.ctrl[:] = qpos[i], qvel[i], act[i]
            mujoco.mj_step(model, d, nstep=4)
            z, angle = d.qpos[1:3]
            state = np.concatenate([d.qpos, d.qvel])[2:]
            healthy = 0.7 < z and -0.2 < angle < 0.2 and bool(np.all(np.abs(state) < 100))
            expected.append(d.qpos[0] / 0.008 + float(healthy) - 1e-3 * np.sum(act[i] ** 2))
        np.testing.assert_allclose(batched, expected, rtol=0, atol=1e-12)


def test_identical_across_processes_and_pickles() -> None:
    oracle, obs, act = _neighbours("Humanoid-v5", n=8)
    here = oracle(obs, act)
    np.testing.assert_array_equal(pickle.loads(pickle.dumps(oracle))(obs, act), here)
    np.testing.assert_array_equal(copy.deepcopy(oracle)(obs, act), here)
    code = (
        "import sys, pickle, numpy as np, gymnasium as gym\n"
        "from rad_wrappers.oracles.simulation import MujocoSimulationReward\n"
        "obs, act = pickle.load(sys.stdin.buffer)\n"
        "sys.stdout.buffer.write(pickle.dumps(MujocoSimulationReward(gym.make('Humanoid-v5'), nthread=2)(obs, act)))\n"
    )
    out = subprocess.run([sys.executable, "-c", code], input=pickle.dumps((obs, act)), capture_output=True, check=True)
    np.testing.assert_array_equal(pickle.loads(out.stdout), here)


def test_leaves_the_live_env_alone_and_works_under_ccer() -> None:
    env = gym.make("Hopper-v5")
    env.reset(seed=3)
    data = env.unwrapped.data  # type: ignore[attr-defined]
    before = (data.qpos.copy(), data.qvel.copy(), data.time, data.qacc_warmstart.copy())
    oracle = MujocoSimulationReward(env)
    _, obs, act = _neighbours("Hopper-v5", n=10)
    oracle(obs, act)
    after = (data.qpos, data.qvel, data.time, data.qacc_warmstart)
    for x, y in zip(before, after):
        np.testing.assert_array_equal(x, y)
    wrapped = rw.CCERReward(env, oracle=oracle, eps=3 / 255, k=10, seed=0)
    rebuilt = gym.make(wrapped.spec) if wrapped.spec is not None else copy.deepcopy(wrapped)
    results = []
    for e in (wrapped, rebuilt):
        e.reset(seed=0)
        results.append([e.step(np.full(3, 0.3))[4]["ccer_regret"] for _ in range(5)])
    np.testing.assert_array_equal(results[0], results[1])
    assert all(r >= 0 for r in results[0])


# --- the bench script ---------------------------------------------------------------------------


def test_bench_script_runs_at_a_tiny_budget() -> None:
    from rad_wrappers.bench import simulation_oracle as bench

    rows = bench.fidelity(["InvertedPendulum-v5"], steps=60, fit_steps=300, policy_steps=0)
    assert [r["oracle"] for r in rows] == ["simulation", "learned"]
    assert rows[0]["max_err"] == 0.0 and rows[0]["clipped_env"] == 0.0
    assert "| InvertedPendulum-v5 | random | simulation |" in bench.fidelity_table(rows)
    c = bench.cost(steps=20, rounds=1, nthread=0)
    assert c["simulation_us"] > c["bare_us"] > 0 and c["simulation_over_bare"] > 1
    # The physics is part of the simulation step: 0 < rollout time < its added time; Hopper is not exact, so K + 1 rows.
    assert 0 < c["physics_us"] < c["simulation_us"] - c["bare_us"] and c["rows"] == 11
    assert 1 < c["physics_floor_over_bare"] < c["simulation_over_bare"]


# --- refusals -----------------------------------------------------------------------------------


def test_refuses_what_it_cannot_simulate() -> None:
    with pytest.raises(OracleError, match="v5") as err:
        MujocoSimulationReward(gym.make("Hopper-v4"))
    assert err.value.arg == "env"
    with pytest.raises(OracleError, match="serves only"):
        MujocoSimulationReward(gym.make("Pusher-v5"))
    with pytest.raises(OracleError, match="action_space"):
        MujocoSimulationReward(RescaleAction(gym.make("Hopper-v5"), np.float32(-2.0), np.float32(2.0)))
    assert MujocoSimulationReward.supports(gym.make("Swimmer-v5"))
    assert not MujocoSimulationReward.supports(gym.make("CartPole-v1"))
    with pytest.raises(OracleError, match="not a body") as body:
        MujocoSimulationReward(gym.make("Ant-v5", main_body="no_such_body"))
    assert body.value.arg == "main_body"
    with pytest.raises(InvalidArgumentError, match="nthread") as bad:
        MujocoSimulationReward(gym.make("Hopper-v5"), nthread=-1)
    assert bad.value.arg == "nthread"
    oracle = MujocoSimulationReward(gym.make("Hopper-v5"))
    with pytest.raises(ShapeError, match=r"\[M, 11\]"):
        oracle(np.zeros((2, 12)), np.zeros((2, 3)))
    with pytest.raises(ShapeError, match="actions"):
        oracle(np.zeros((2, 11)), np.zeros((2, 4)))
    nan = np.zeros((1, 11))
    nan[0, 3] = np.nan
    with pytest.raises(InvalidArgumentError, match="NaN") as bad_obs:
        oracle(nan, np.zeros((1, 3)))
    assert bad_obs.value.arg == "observations"
