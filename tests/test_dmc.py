"""dm-control suite envs (through shimmy) under every piece of the toolkit, on the real simulator.

The env factory's ``dmc`` family, the analytic oracle ``DmcReward`` (exact against dm-control's own
reward on the observation the step returns), ``for_env``'s choice, ``CCERReward`` on the raw Dict env
and on the flattened one, the attack wrappers, exact snapshots, ``rad train``/``rad eval`` and the
``dmc`` bench suite.
"""

from __future__ import annotations

from typing import Any

import gymnasium as gym
import numpy as np
import pytest
import shimmy  # noqa: F401  (registers the dm_control/ ids)
import torch

import rad_wrappers as rw
from rad_wrappers import _core
from rad_wrappers.attack_wrappers import CriticalPoint, ObservationAttack, TimedAttack
from rad_wrappers.attacks import PGD
from rad_wrappers.error import OracleError, ShapeError
from rad_wrappers.harness import default_t_adv, env_family, make_env
from rad_wrappers.oracles import DmcReward, DmcSimulationReward, LearnedRewardModel, MujocoLocomotionReward, for_env
from rad_wrappers.schedules import Every
from rad_wrappers.snapshots import family_of, restore, snapshot
from rad_wrappers.victims import TorchVictim

torch.set_num_threads(1)

SUITE = ("walker-walk", "cheetah-run", "hopper-hop", "cartpole-swingup")
# Every task the oracle serves that the suite's four do not already cover, by the state they judge.
OTHER_TASKS = ("walker-stand", "walker-run", "hopper-stand", "cartpole-balance", "cartpole-balance_sparse", "cartpole-two_poles")


def dmc_id(task: str) -> str:
    return f"dm_control/{task}-v0"


def flat(env: Any, obs: dict) -> np.ndarray:
    return np.asarray(gym.spaces.flatten(env.unwrapped.observation_space, obs))


def random_states(env: Any, n: int, seed: int) -> tuple[np.ndarray, np.ndarray, np.ndarray, dict[str, np.ndarray]]:
    """``n`` states set directly into the physics (so standing, fast and slow ones all occur):
    ``(flattened observations, actions, dm-control's rewards, the physics quantities)``."""
    u = env.unwrapped
    physics, task = u._env.physics, u._env.task
    rng = np.random.default_rng(seed)
    env.reset(seed=seed)
    q0, v0 = physics.model.qpos0.copy(), physics.data.qvel.copy()  # about the upright pose
    rows, actions, rewards, speed, height = [], [], [], [], []
    for _ in range(n):
        with physics.reset_context():
            physics.data.qpos[:] = q0 + rng.normal(0.0, 0.3, q0.shape)
            physics.data.qvel[:] = v0 + rng.normal(0.0, 3.0, v0.shape)
            if physics.model.nsensor:  # walker, cheetah, hopper: forward speeds about their targets
                physics.named.data.qvel["rootx"] += rng.uniform(-2.0, 12.0)
        action = rng.uniform(-1.2, 1.2, physics.model.nu)  # past the bounds too: dm-control reads the control as set
        physics.set_control(action)
        rows.append(flat(env, task.get_observation(physics)))
        actions.append(action)
        rewards.append(task.get_reward(physics))
        if physics.model.nsensor:
            speed.append(physics.named.data.sensordata["torso_subtreelinvel"][0])
        if hasattr(physics, "height"):
            height.append(physics.height())
    return np.stack(rows), np.stack(actions), np.asarray(rewards, dtype=np.float64), {"speed": np.asarray(speed), "height": np.asarray(height)}


# -- the env factory -----------------------------------------------------------------------------


def test_family_and_factory_flatten_the_dict_for_the_policy() -> None:
    assert env_family("dm_control/walker-walk-v0") == "dmc" and default_t_adv("dm_control/walker-walk-v0") == 1
    env: Any = make_env("dm_control/walker-walk-v0", seed=0)
    raw = env.unwrapped.observation_space
    assert isinstance(raw, gym.spaces.Dict) and list(raw.spaces) == ["height", "orientations", "velocity"]
    assert isinstance(env, gym.wrappers.FlattenObservation)
    assert env.observation_space == gym.spaces.Box(-np.inf, np.inf, (24,), np.float64)
    obs, _ = env.reset(seed=3)
    u: Any = env.unwrapped
    dict_obs = u._env.task.get_observation(u._env.physics)
    np.testing.assert_array_equal(obs, np.concatenate([np.atleast_1d(dict_obs[k]) for k in ("height", "orientations", "velocity")]))
    # The same seed gives the same episode start; the suite's time limit ends episodes as truncations.
    again, _ = make_env("dm_control/walker-walk-v0").reset(seed=3)
    np.testing.assert_array_equal(obs, again)
    train: Any = make_env("dm_control/cartpole-swingup-v0", purpose="train")
    assert type(train).__name__ == "Monitor" and isinstance(train.env, gym.wrappers.FlattenObservation)


# -- the oracle ----------------------------------------------------------------------------------


@pytest.mark.parametrize("task", SUITE + OTHER_TASKS)
def test_oracle_equals_dm_control_reward_on_the_state_it_judges(task: str) -> None:
    env = gym.make(dmc_id(task))
    oracle = DmcReward(env)
    obs, actions, rewards, physics = random_states(env, 300, seed=1)
    np.testing.assert_allclose(oracle(obs, actions), rewards, rtol=0, atol=1e-12)
    assert rewards.std() > 0.01, "the states must exercise the reward"
    q = oracle.quantities(obs)
    if physics["speed"].size:  # the centre-of-mass velocity from planar kinematics is the env's sensor
        np.testing.assert_allclose(q["speed"], physics["speed"], rtol=0, atol=1e-10)
    if task.startswith("hopper"):  # torso-over-foot height by forward kinematics
        np.testing.assert_allclose(q["height"], physics["height"], rtol=0, atol=1e-12)
        assert 0.05 < np.mean(rewards > 0) < 0.95


@pytest.mark.parametrize("task", SUITE)
def test_oracle_reproduces_the_reward_of_each_step_it_returns(task: str) -> None:
    env = make_env(dmc_id(task), seed=0)
    oracle = for_env(env, prefer="analytic")
    assert isinstance(oracle, DmcReward) and oracle.task == task and not oracle.exact
    obs, _ = env.reset(seed=0)
    seen: list[Any] = []
    taken: list[Any] = []
    paid: list[float] = []
    before: list[Any] = []
    for _ in range(200):
        action = env.action_space.sample()
        before.append(obs)
        obs, reward, terminated, truncated, _ = env.step(action)
        seen.append(obs)
        taken.append(action)
        paid.append(float(reward))
        assert not (terminated or truncated)
    np.testing.assert_allclose(oracle(np.stack(seen), np.stack(taken)), np.asarray(paid, dtype=np.float64), rtol=0, atol=1e-12)
    if np.std(paid) > 0:  # asked for the state acted on, it is one step behind (docs/oracles-dmc.md)
        lag = np.abs(oracle(np.stack(before), np.stack(taken)) - paid).max()
        assert lag > 1e-9


def test_for_env_picks_the_simulation_or_analytic_oracle_or_the_learned_model() -> None:
    raw = gym.make("dm_control/cheetah-run-v0")
    assert isinstance(for_env(raw), DmcSimulationReward) and DmcSimulationReward.supports(raw)
    assert isinstance(for_env(raw, prefer="analytic"), DmcReward) and DmcReward.supports(raw)
    assert not MujocoLocomotionReward.supports(raw)
    other = make_env("dm_control/finger-spin-v0")
    chosen = for_env(other, seed=0)
    assert isinstance(chosen, LearnedRewardModel) and not DmcReward.supports(other) and not DmcSimulationReward.supports(other)
    assert not DmcReward.supports(gym.make("Hopper-v5")) and not DmcReward.supports(gym.make("CartPole-v1"))
    with pytest.raises(OracleError, match="finger"):
        DmcReward(other)
    rescaled = gym.wrappers.RescaleAction(gym.make("dm_control/cheetah-run-v0"), np.float64(-2.0), np.float64(2.0))
    with pytest.raises(OracleError, match="action space"):
        DmcReward(rescaled)
    with pytest.raises(ShapeError, match="obs"):
        DmcReward(raw)(np.zeros((2, 16)), np.zeros((2, 6)))  # cheetah observes 17 values


def test_kernel_pickles_and_refuses_bad_layouts() -> None:
    import pickle

    oracle = DmcReward(gym.make("dm_control/hopper-hop-v0"))
    copy = pickle.loads(pickle.dumps(oracle))
    x = np.random.default_rng(0).normal(size=(8, oracle.obs_dim))
    a = np.zeros((8, oracle.action_dim))
    np.testing.assert_array_equal(copy(x, a), oracle(x, a))
    with pytest.raises(rw.error.InvalidArgumentError, match="velocity"):
        _core.DmcRewardKernel("cartpole-swingup", fields=[("position", 0, 3)], action_dim=1)
    with pytest.raises(rw.error.UnknownChoiceError):
        _core.DmcRewardKernel("walker-fly", fields=[], action_dim=1)


# -- CCER --------------------------------------------------------------------------------------


def test_ccer_on_the_raw_dict_env_and_on_the_flattened_env_agree() -> None:
    raw = rw.CCERReward(gym.make("dm_control/walker-walk-v0"), oracle="auto", eps=0.05, k=10, seed=0)
    flattened = rw.CCERReward(make_env("dm_control/walker-walk-v0"), oracle="auto", eps=0.05, k=10, seed=0)
    assert isinstance(raw.oracle, DmcSimulationReward) and raw.sampler.flattened  # for_env's default, on flattened rows
    raw.reset(seed=5)
    flattened.reset(seed=5)
    rng = np.random.default_rng(0)
    regrets = []
    for _ in range(40):
        action = rng.uniform(-1, 1, 6)
        _, r1, _, _, i1 = raw.step(action)
        _, r2, _, _, i2 = flattened.step(action)
        assert (r1, i1["ccer_regret"], i1["neighbour_reward_min"]) == (r2, i2["ccer_regret"], i2["neighbour_reward_min"])
        regrets.append(i1["ccer_regret"])
    assert min(regrets) >= 0.0 and max(regrets) > 0.0


# -- the attack wrappers ---------------------------------------------------------------------------


def cartpole_victim(env: gym.Env) -> TorchVictim:
    torch.manual_seed(0)
    net = torch.nn.Sequential(torch.nn.Linear(5, 16), torch.nn.Tanh(), torch.nn.Linear(16, 1), torch.nn.Tanh())
    return TorchVictim(net, env.observation_space, env.action_space, kind="gaussian", std=0.3)


def test_observation_attack_perturbs_the_flattened_vector_the_policy_sees() -> None:
    base = make_env("dm_control/cartpole-swingup-v0")
    victim = cartpole_victim(base)
    env = ObservationAttack(base, victim, PGD(eps=0.05, steps=3, seed=0), schedule=Every(2), seed=0)
    twin = make_env("dm_control/cartpole-swingup-v0")
    obs, info = env.reset(seed=0)
    clean, _ = twin.reset(seed=0)
    for t in range(20):
        np.testing.assert_array_equal(info["clean_obs"], clean)
        assert info["attack"]["attacked"] == (t % 2 == 0)
        if info["attack"]["attacked"]:
            assert 0.0 < np.abs(obs - clean).max() <= 0.05 + 1e-9
        else:
            np.testing.assert_array_equal(obs, clean)
        action = victim.act(obs[None])[0]
        obs, reward, *_, info = env.step(action)
        clean, twin_reward, *_ = twin.step(action)
        assert reward == twin_reward  # the attack changes only what the agent sees


def test_timed_and_critical_attacks_run_on_dm_control() -> None:
    base = make_env("dm_control/cartpole-swingup-v0")
    victim = cartpole_victim(base)
    beta = 10.9  # the preference of this victim rises through it in the episode's first steps
    timed = TimedAttack(base, victim, PGD(eps=0.05, steps=2, seed=0), beta=beta, seed=0)
    obs, info = timed.reset(seed=0)
    attacked = []
    for _ in range(15):
        assert info["attack"]["attacked"] == (info["attack"]["preference"] >= beta)
        attacked.append(info["attack"]["attacked"])
        obs, _, _, _, info = timed.step(victim.act(obs[None])[0])
    assert 0 < sum(attacked) < len(attacked)

    critical = CriticalPoint(make_env("dm_control/cartpole-swingup-v0"), victim, PGD(eps=0.05, steps=2, seed=0), m=3, n=1, max_sequences=4, seed=0)
    twin = make_env("dm_control/cartpole-swingup-v0")
    obs, info = critical.reset(seed=1)
    twin.reset(seed=1)
    planned = 0
    for _ in range(9):
        action = victim.act(obs[None])[0]
        obs, reward, _, _, info = critical.step(action)
        _, twin_reward, *_ = twin.step(action)
        planned += bool(info["attack"].get("planned"))
        # Planning rolls snapshots forward and restores them exactly: the real trajectory is untouched.
        assert reward == twin_reward
    assert planned == 3


# -- snapshots -------------------------------------------------------------------------------------


@pytest.mark.parametrize("task", ["walker-walk", "hopper-hop"])
def test_snapshot_replays_exactly_across_the_time_limit(task: str) -> None:
    env = make_env(dmc_id(task))
    assert family_of(env) == "dm_control"
    env.reset(seed=2)
    rng = np.random.default_rng(2)
    act_dim = int(np.prod(env.action_space.shape or (1,)))
    for _ in range(985):
        env.step(rng.uniform(-1, 1, act_dim))
    snap = snapshot(env)
    actions = rng.uniform(-1, 1, (30, act_dim))

    def replay() -> list[tuple[np.ndarray, float, bool, bool]]:
        out = []
        for a in actions:
            obs, reward, terminated, truncated, _ = env.step(a)
            out.append((obs, float(reward), terminated, truncated))
            if terminated or truncated:
                break
        return out

    first = replay()
    assert first[-1][3] and len(first) == 15  # dm-control's 1000-step limit, reached inside the replay
    env.reset(seed=9)  # another episode in between
    for a in actions[:5]:
        env.step(a)
    for _ in range(2):
        restore(env, snap)
        np.testing.assert_array_equal(snap.integration_state, _integration_state(env))
        again = replay()
        assert len(again) == len(first)
        for (o1, r1, te1, tr1), (o2, r2, te2, tr2) in zip(first, again):
            np.testing.assert_array_equal(o1, o2)
            assert (r1, te1, tr1) == (r2, te2, tr2)


def _integration_state(env: Any) -> np.ndarray:
    import mujoco

    physics = env.unwrapped._env.physics
    spec = mujoco.mjtState.mjSTATE_INTEGRATION
    out = np.empty(mujoco.mj_stateSize(physics.model.ptr, spec))
    mujoco.mj_getState(physics.model.ptr, physics.data.ptr, out, spec)
    return out


# -- rad train, rad eval, rad bench ------------------------------------------------------------------


def test_rad_train_and_eval_on_dm_control(tmp_path) -> None:
    import json

    from rad_wrappers import cli

    out = tmp_path / "run"
    tiny = ["--set", "kwargs.n_steps=64", "--set", "kwargs.batch_size=64", "--set", "kwargs.n_epochs=1"]
    assert cli.main(["train", "--algo", "ppo", "--env", "dm_control/cartpole-swingup-v0", "--timesteps", "64", *tiny,
                     "--no-progress", "--out", str(out)]) in (0, None)  # fmt: skip
    config = json.loads((out / "config.json").read_text())
    assert config["recipe"]["kwargs"]["gamma"] == 0.99 and config["recipe"]["normalize"] is True  # agents/dmc.yaml
    assert (out / "final.zip").is_file() and (out / "vecnormalize.pkl").is_file()
    results = tmp_path / "eval"
    assert cli.main(["eval", "--model", str(out / "final.zip"), "--algo", "ppo", "--env", "dm_control/cartpole-swingup-v0",
                     "--attack", "random", "--episodes", "1", "--no-progress", "--out", str(results)]) in (0, None)  # fmt: skip
    (result,) = [json.loads(p.read_text()) for p in results.glob("*.json")]
    text = json.dumps(result)
    assert "dm_control/cartpole-swingup-v0" in text and "random" in text


def test_dmc_bench_suite_plan() -> None:
    from rad_wrappers.suite.budgets import BUDGETS
    from rad_wrappers.suite.catalog import SUITES, attack_eps
    from rad_wrappers.suite.plan import build_plan, env_info

    assert SUITES["dmc"] == tuple(dmc_id(t) for t in SUITE)
    infos = [env_info(e) for e in SUITES["dmc"]]
    assert all(i.family == "dmc" and not i.discrete and i.eps == attack_eps("dmc") for i in infos)
    plan = build_plan(infos, ("dqn", "ppo", "rad-ppo"), ("none", "pgd"), BUDGETS["smoke"], 0, "dmc")
    assert all(plan.methods[e] == ("ppo", "rad-ppo") for e in SUITES["dmc"])  # continuous actions: no DQN
    trains = [c for c in plan.cells if c.kind == "train"]
    assert len(trains) == 8 and all(c.spec["timesteps"] == 2048 for c in trains)
    assert len([c for c in plan.cells if c.kind == "eval"]) == 16


@pytest.mark.slow
def test_rad_bench_dmc_smoke_runs_the_critical_attack_on_snapshots(tmp_path) -> None:
    import csv

    from rad_wrappers import cli

    out = tmp_path / "bench"
    cli.main(["bench", "--suite", "dmc", "--envs", "dm_control/cartpole-swingup-v0", "--methods", "ppo", "--attacks", "critical",
              "--budget", "smoke", "--out", str(out)])  # fmt: skip
    rows = list(csv.DictReader((out / "dmc" / "returns.csv").open()))
    # The smoke budget: two radii of the critical attack, two seeds each, full 1000-step episodes.
    assert sorted({r["param"] for r in rows}) == sorted({str(1 * 5 / 255), str(4 * 5 / 255)})
    assert len(rows) == 4 and all(r["length"] == "1000" for r in rows)
    assert all(0 < int(r["attacks"]) < 1000 for r in rows)  # planned from exact dm-control snapshots
    assert (out / "dmc" / "table.md").is_file()
