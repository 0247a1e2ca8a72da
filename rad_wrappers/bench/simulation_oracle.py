"""``python -m rad_wrappers.bench.simulation_oracle``: cost and fidelity of ``MujocoSimulationReward`` and ``DmcSimulationReward``.

Default (cost): one run per ``--env`` (default Hopper-v5) times the unwrapped step, the step under
``CCERReward`` with the analytic oracle (``for_env(prefer="analytic")``'s, fused Rust path) and under
``CCERReward`` with the simulation oracle (``mujoco.rollout`` on ``--nthread`` threads), K = 10, eps = 3/255, over the same
seeded random actions, timed in alternating rounds (fastest round reported, the least disturbed by
other work on the machine). It also reports the time spent inside ``mujoco.rollout``: the physics floor
of the simulation oracle's cost.

``--env`` takes the v5 MuJoCo ids and the dm-control tasks ``DmcSimulationReward`` serves
(``dm_control/walker-walk-v0``, ...), built as training builds them (``make_env``).

``--fidelity``: for every served env, the analytic (where it exists), simulation and learned oracles
side by side against the env's reward on random-action rollouts and on the rollouts of a briefly
trained SB3 PPO policy: correlation, largest and mean error, and the share of steps whose regret
``R(z, a) − min_s R(s, a)`` the clip at 0 removes under each oracle.
"""

from __future__ import annotations

import argparse
import time
from typing import Any, Callable

import gymnasium as gym
import numpy as np

from rad_wrappers.ccer import CCERReward
from rad_wrappers.bench.step import round_seconds
from rad_wrappers.neighbourhood import NeighbourhoodSampler
from rad_wrappers.oracles.base import RewardOracle
from rad_wrappers.oracles.fidelity import collect_transitions
from rad_wrappers.oracles.learned import LearnedRewardModel
from rad_wrappers.oracles.simulation import MujocoSimulationReward

EPS, K = 3 / 255, 10
#: The envs ``python -m rad_wrappers.bench --only simulation-oracles`` times.
COST_ENVS = ("Hopper-v5", "dm_control/walker-walk-v0", "dm_control/cheetah-run-v0", "dm_control/hopper-hop-v0", "dm_control/cartpole-swingup-v0")


# --------------------------------------------------------------------------- cost


def _make(env_id: str) -> gym.Env[Any, Any]:
    """The env as training builds it (``make_env``: dm-control's flattened, highway's registered)."""
    from rad_wrappers.harness import make_env

    return make_env(env_id)


def _analytic(env: gym.Env[Any, Any]) -> RewardOracle | None:
    """``for_env(prefer="analytic")``'s oracle when it is an analytic one (``None`` for the learned fallback)."""
    from rad_wrappers.oracles import for_env

    oracle = for_env(env, prefer="analytic")
    return None if isinstance(oracle, LearnedRewardModel) else oracle


def _simulation(env: gym.Env[Any, Any], env_id: str, nthread: int = 2) -> RewardOracle:
    from rad_wrappers.oracles import DmcSimulationReward

    cls = DmcSimulationReward if env_id.startswith("dm_control/") else MujocoSimulationReward
    return cls(env, nthread=nthread)


def cost(env_id: str = "Hopper-v5", steps: int = 1000, rounds: int = 9, nthread: int = 2) -> dict[str, Any]:
    """µs per step of the bare env, ``CCERReward`` (analytic) and ``CCERReward`` (simulation), and the ratios.

    ``env_id`` is a v5 MuJoCo env or a served dm-control task (``dm_control/walker-walk-v0``, ...):
    the analytic oracle is ``for_env(prefer="analytic")``'s, the simulation one
    :class:`MujocoSimulationReward` or :class:`DmcSimulationReward` on ``nthread`` threads.
    ``physics_us`` is the part of the simulation step spent inside ``mujoco.rollout`` (in the same
    fastest round), so ``physics_floor_over_bare`` = (bare + physics) / bare is the ratio no glue
    code around that physics can go below.
    """
    bare = _make(env_id)
    analytic_env = _make(env_id)
    analytic = CCERReward(analytic_env, _analytic(analytic_env), eps=EPS, k=K, seed=0)
    sim_env = _make(env_id)
    oracle = _simulation(sim_env, env_id, nthread)
    simulated = CCERReward(sim_env, oracle, eps=EPS, k=K, seed=0)
    physics = _RolloutClock(oracle._physics)  # type: ignore[attr-defined]
    bare.action_space.seed(0)
    actions = [bare.action_space.sample() for _ in range(steps)]
    physics_s: list[float] = []  # the rollout seconds of each simulation round
    envs = {"bare": bare, "analytic": analytic, "simulation": simulated}
    times = round_seconds(envs, actions, rounds, after=lambda name: physics_s.append(physics.take()) if name == "simulation" else None)
    us = {name: min(t) / steps * 1e6 for name, t in times.items()}
    physics_us = physics_s[int(np.argmin(times["simulation"]))] / steps * 1e6
    return {
        "env": env_id,
        "steps": steps,
        "rounds": rounds,
        "nthread": nthread,
        "k": K,
        "rows": K + (0 if getattr(oracle, "exact", False) else 1),
        **{f"{name}_us": v for name, v in us.items()},
        "physics_us": physics_us,
        "analytic_over_bare": us["analytic"] / us["bare"],
        "simulation_over_bare": us["simulation"] / us["bare"],
        "physics_floor_over_bare": (us["bare"] + physics_us) / us["bare"],
        "simulation_added_over_analytic_added": (us["simulation"] - us["bare"]) / max(us["analytic"] - us["bare"], 1e-9),
    }


class _RolloutClock:
    """Sums the seconds a :class:`~rad_wrappers.oracles.simulation.RolloutPhysics` spends in ``rollout`` (wraps it in place)."""

    def __init__(self, physics: Any) -> None:
        self.seconds = 0.0
        inner = physics.rollout

        def timed(*args: Any, **kwargs: Any) -> Any:
            t0 = time.perf_counter()
            try:
                return inner(*args, **kwargs)
            finally:
                self.seconds += time.perf_counter() - t0

        physics.rollout = timed

    def take(self) -> float:
        """The seconds summed since the last call (and a fresh count)."""
        seconds, self.seconds = self.seconds, 0.0
        return seconds


# --------------------------------------------------------------------------- fidelity


def _rollout(env: gym.Env[Any, Any], steps: int, seed: int, policy: Callable[[Any], Any] | None) -> dict[str, np.ndarray]:
    rng = np.random.default_rng(seed)
    space: Any = env.action_space

    def uniform(obs: Any) -> Any:
        return rng.uniform(space.low, space.high).astype(space.dtype)

    return collect_transitions(env, steps, seed, uniform if policy is None else policy)


def fit_learned(env: gym.Env[Any, Any], data: dict[str, np.ndarray], seed: int) -> LearnedRewardModel:
    """A :class:`LearnedRewardModel` (defaults, ``seed``) fitted online, in batches of 8, on ``data``'s transitions."""
    model = LearnedRewardModel(env.observation_space, env.action_space, seed=seed)
    for i in range(0, len(data["reward"]), 8):
        model.update(data["obs"][i : i + 8], data["act"][i : i + 8], data["reward"][i : i + 8])
    return model


def figures(env_r: np.ndarray, pred: np.ndarray, nb_min: np.ndarray) -> dict[str, float]:
    """Agreement of ``pred`` with the env's rewards ``env_r``, and the share of regrets clipped to 0
    given the neighbours' minimum ``nb_min`` (one per step)."""
    err = np.abs(pred - env_r)
    corr = float(np.corrcoef(pred, env_r)[0, 1]) if pred.std() > 0 and env_r.std() > 0 else float("nan")
    return {
        "corr": corr,
        "max_err": float(err.max()),
        "mean_err": float(err.mean()),
        # reward_source="env": R(z, a) is the env's reward; the clip removes env_r − min < 0.
        "clipped_env": float(np.mean(env_r - nb_min < 0)),
        # reward_source="oracle": R(z, a) is the oracle's; the clip removes oracle(z) − min < 0.
        "clipped_oracle": float(np.mean(pred - nb_min < 0)),
    }


def _score(oracle: RewardOracle, env: gym.Env[Any, Any], data: dict[str, np.ndarray], seed: int) -> dict[str, float]:
    """Agreement with the env reward, and the share of regrets clipped to 0 (K = 10, eps = 3/255)."""
    env_r = data["reward"]
    pred = oracle(data["obs"], data["act"])
    sampler = NeighbourhoodSampler(env.observation_space, eps=EPS, k=K, seed=seed)
    nb = sampler.sample(data["obs"].astype(env.observation_space.dtype))
    n = len(env_r)
    nb_r = oracle(nb.reshape(n * K, -1), np.repeat(data["act"], K, axis=0)).reshape(n, K)
    return figures(env_r, pred, nb_r.min(axis=1))


def _train_policy(env_id: str, timesteps: int, seed: int) -> Callable[[Any], Any]:
    import torch
    from stable_baselines3 import PPO

    torch.set_num_threads(1)
    model = PPO("MlpPolicy", _make(env_id), seed=seed, device="cpu", verbose=0)
    model.learn(timesteps)

    def act(obs: Any) -> Any:
        return model.predict(obs, deterministic=True)[0]

    return act


def fidelity(
    env_ids: list[str] | None = None, steps: int = 2000, fit_steps: int = 3000, policy_steps: int = 20000, seed: int = 0
) -> list[dict[str, Any]]:
    """One row per (env, rollout kind, oracle): the figures of :func:`_score`.

    The learned model is fitted on ``fit_steps`` transitions of the same kind (random or policy)
    drawn with ``seed + 1`` and scored on the ``steps`` held-out ones of ``seed``.
    ``policy_steps = 0`` skips the trained-policy rollouts.
    """
    rows = []
    for env_id in env_ids or list(MujocoSimulationReward.supported_envs):
        env = _make(env_id)
        kinds: list[tuple[str, Callable[[Any], Any] | None]] = [("random", None)]
        if policy_steps > 0:
            t0 = time.perf_counter()
            kinds.append((f"PPO {policy_steps // 1000}k", _train_policy(env_id, policy_steps, seed)))
            print(f"  trained PPO on {env_id} for {policy_steps} steps in {time.perf_counter() - t0:.0f} s", flush=True)
        for kind, policy in kinds:
            data = _rollout(env, steps, seed, policy)
            oracles: list[tuple[str, RewardOracle]] = []
            analytic = _analytic(env)
            if analytic is not None:
                oracles.append(("analytic", analytic))
            oracles.append(("simulation", _simulation(env, env_id)))
            oracles.append(("learned", fit_learned(env, _rollout(env, fit_steps, seed + 1, policy), seed)))
            clipped = _clipped_share(oracles, data)
            for name, oracle in oracles:
                rows.append({"env": env_id, "rollout": kind, "oracle": name, "steps": steps, "clipped_obs": clipped, **_score(oracle, env, data, seed)})
        env.close()
    return rows


def _clipped_share(oracles: list[tuple[str, RewardOracle]], data: dict[str, np.ndarray]) -> float:
    """Share of steps whose observed velocities sit at Hopper's / Walker2d's ±10 clip (0 elsewhere)."""
    sim = next(o for name, o in oracles if name == "simulation")
    if not isinstance(sim, MujocoSimulationReward) or sim.env_id not in ("Hopper-v5", "Walker2d-v5"):
        return 0.0
    _, qvel = sim.states(data["obs"])
    return float(np.mean(np.abs(qvel).max(axis=1) >= 10.0))


def fidelity_table(rows: list[dict[str, Any]], qvel_clip: bool = True) -> str:
    """The rows as a markdown table (``qvel_clip``: with the column of steps at Hopper's / Walker2d's ±10 clip)."""
    head = "| env | rollout | oracle | correlation | max abs error | mean abs error | regret clipped, R(z,a) = env reward | regret clipped, R(z,a) = oracle |"
    rule = "|---|---|---|---|---|---|---|---|"
    if qvel_clip:
        head, rule = head + " steps with qvel at the ±10 clip |", rule + "---|"
    lines = [head, rule]
    for r in rows:
        corr = "—" if np.isnan(r["corr"]) else f"{r['corr']:.4f}"
        line = (
            f"| {r['env']} | {r['rollout']} | {r['oracle']} | {corr} | {r['max_err']:.2e} | {r['mean_err']:.2e} "
            f"| {r['clipped_env']:.1%} | {r['clipped_oracle']:.1%} |"
        )
        lines.append(line + (f" {r['clipped_obs']:.1%} |" if qvel_clip else ""))
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> None:
    """Prints the cost comparison, or with ``--fidelity`` the fidelity table."""
    parser = argparse.ArgumentParser(prog="python -m rad_wrappers.bench.simulation_oracle", description=__doc__)
    parser.add_argument("--fidelity", action="store_true", help="the fidelity table instead of the cost")
    parser.add_argument("--steps", type=int, default=None, help="timed steps per round (cost, 1000) or scored steps per env (fidelity, 2000)")
    parser.add_argument("--rounds", type=int, default=9, help="cost: timed rounds per variant")
    parser.add_argument("--nthread", type=int, default=2, help="cost: mujoco.rollout threads")
    parser.add_argument("--env", action="append", default=None, help="env id (repeat; fidelity default: every v5 MuJoCo env served; cost default: Hopper-v5)")
    parser.add_argument("--fit-steps", type=int, default=3000, help="fidelity: transitions the learned model fits on")
    parser.add_argument("--policy-steps", type=int, default=20000, help="fidelity: PPO training steps (0 skips)")
    parser.add_argument("--seed", type=int, default=0)
    args = parser.parse_args(argv)
    if args.fidelity:
        rows = fidelity(args.env, args.steps or 2000, args.fit_steps, args.policy_steps, args.seed)
        print(fidelity_table(rows))
        return
    for env_id in args.env or ["Hopper-v5"]:
        _print_cost(cost(env_id, steps=args.steps or 1000, rounds=args.rounds, nthread=args.nthread))


def _print_cost(c: dict[str, Any]) -> None:
    print(f"{c['env']}, K = {c['k']}, eps = 3/255, {c['steps']} random-action steps x {c['rounds']} rounds (fastest round)")
    print(f"  unwrapped step                      {c['bare_us']:8.1f} us")
    print(f"  CCERReward(analytic) step           {c['analytic_us']:8.1f} us  ({c['analytic_over_bare']:.2f}x unwrapped)")
    print(f"  CCERReward(simulation, {c['nthread']} threads) {c['simulation_us']:8.1f} us  ({c['simulation_over_bare']:.2f}x unwrapped)")
    print(f"  of which mujoco.rollout             {c['physics_us']:8.1f} us  ({c['rows']} rows; floor {c['physics_floor_over_bare']:.2f}x unwrapped)")
    print(f"  added time, simulation / analytic   {c['simulation_added_over_analytic_added']:8.1f}x")


if __name__ == "__main__":
    main()
