"""``python -m rad_wrappers.bench.highway_simulation``: fidelity and cost of ``HighwaySimulationReward``.

``--fidelity`` (default): for highway-fast-v0, merge-v0, roundabout-v0 and intersection-v0, the
analytic (:class:`~rad_wrappers.oracles.HighwayReward`), simulation
(:class:`~rad_wrappers.oracles.HighwaySimulationReward`) and learned
(:class:`~rad_wrappers.oracles.LearnedRewardModel`) oracles side by side against highway-env's own
reward, on random-action rollouts and on the rollouts of a DQN briefly trained on the twin:
correlation, largest and mean error, and the share of steps whose regret
``R(z, a) − min_s R(s, a)`` (K = 10 neighbours, L∞ radius 3/255) the clip at 0 removes under each.

The rollouts run on highway-env itself; the simulation oracle scores each step (and its
neighbours) just before it is taken, as :class:`~rad_wrappers.CCERReward` does. The learned model
fits on transitions of the twin (the same dynamics, hundreds of times faster).

``--cost``: µs per step on the twin of the bare env, ``CCERReward`` with the analytic oracle and
``CCERReward`` with the simulation oracle (K = 10), over the same seeded actions, in alternating
rounds (the fastest round reported).
"""

from __future__ import annotations

import argparse
import time
import warnings
from typing import Any, Callable

import gymnasium as gym
import numpy as np

from rad_wrappers.bench.simulation_oracle import figures, fidelity_table as _table, fit_learned
from rad_wrappers.bench.step import fastest_us
from rad_wrappers.ccer import CCERReward
from rad_wrappers.neighbourhood import NeighbourhoodSampler
from rad_wrappers.oracles.fidelity import collect_transitions
from rad_wrappers.oracles.highway import HighwayReward
from rad_wrappers.oracles.highway_simulation import HighwaySimulationReward
from rad_wrappers.oracles.learned import LearnedRewardModel
from rad_wrappers.seeding import RandomActions

EPS, K = 3 / 255, 10
ENVS = ("highway-fast-v0", "merge-v0", "roundabout-v0", "intersection-v0")


def _real(env_id: str) -> gym.Env[Any, Any]:
    import highway_env  # noqa: F401  (registers the ids)

    with warnings.catch_warnings():
        warnings.simplefilter("ignore", DeprecationWarning)
        return gym.make(env_id)


def _train_policy(env_id: str, timesteps: int, seed: int) -> Callable[[Any], Any]:
    """A DQN with the recipe's settings (agents/highway.yaml), trained on the twin for ``timesteps`` steps."""
    import torch
    from stable_baselines3 import DQN

    from rad_wrappers.train import load_recipe

    torch.set_num_threads(1)
    recipe = load_recipe(f"rad/{env_id}", "dqn")
    model = DQN(recipe["policy"], gym.make(f"rad/{env_id}"), seed=seed, device="cpu", verbose=0, **recipe["kwargs"])
    model.learn(timesteps)

    def act(obs: Any) -> Any:
        return int(model.predict(obs, deterministic=True)[0])

    return act


def _acting(env: gym.Env[Any, Any], seed: int, policy: Callable[[Any], Any] | None) -> Callable[[Any], Any]:
    if policy is not None:
        return policy
    random_action = RandomActions(env, seed)
    return lambda obs: int(random_action())


def _fit_learned(env_id: str, steps: int, seed: int, policy: Callable[[Any], Any] | None) -> LearnedRewardModel:
    """The learned oracle, fitted on ``steps`` transitions of the twin acted on as the rollout is."""
    twin = gym.make(f"rad/{env_id}")
    return fit_learned(twin, collect_transitions(twin, steps, seed, _acting(twin, seed, policy)), seed)


def fidelity(env_ids: list[str] | None = None, steps: int = 1000, fit_steps: int = 2000, policy_steps: int = 10000, seed: int = 0) -> list[dict[str, Any]]:
    """One row per (env, rollout kind, oracle). ``policy_steps = 0`` skips the trained-policy rollouts."""
    rows = []
    for env_id in env_ids or list(ENVS):
        kinds: list[tuple[str, Callable[[Any], Any] | None]] = [("random", None)]
        if policy_steps > 0:
            t0 = time.perf_counter()
            kinds.append((f"DQN {policy_steps // 1000}k", _train_policy(env_id, policy_steps, seed)))
            print(f"  trained DQN on rad/{env_id} for {policy_steps} steps in {time.perf_counter() - t0:.0f} s", flush=True)
        for kind, policy in kinds:
            t0 = time.perf_counter()
            env = _real(env_id)
            simulation = HighwaySimulationReward(env)
            sampler = NeighbourhoodSampler(env.observation_space, eps=EPS, k=K, seed=seed)

            def before(obs: Any, action: Any) -> dict[str, Any]:
                z = np.asarray(obs, dtype=np.float32)[None]
                nb = sampler.sample(z).reshape(K, *z.shape[1:])
                simulation.before_step(z)
                try:
                    scored = simulation(np.concatenate([z, nb]), np.full(K + 1, int(action)))
                finally:
                    simulation.after_step()
                return {"neighbours": nb, "sim_z": scored[0], "sim_nb_min": scored[1:].min()}

            data = collect_transitions(env, steps, seed, _acting(env, seed, policy), before)
            env_r, n = data["reward"], steps
            nb_flat = data["neighbours"].reshape(n * K, *data["obs"].shape[1:])
            acts = np.asarray(data["act"]).reshape(n)
            oracles: list[tuple[str, Any]] = [("analytic", HighwayReward(env)), ("learned", _fit_learned(env_id, fit_steps, seed + 1, policy))]
            out = {"simulation": figures(env_r, data["sim_z"], data["sim_nb_min"])}
            for name, oracle in oracles:
                pred = oracle(data["obs"], acts)
                nb_min = oracle(nb_flat, np.repeat(acts, K)).reshape(n, K).min(axis=1)
                out[name] = figures(env_r, pred, nb_min)
            for name in ("analytic", "simulation", "learned"):
                rows.append({"env": env_id, "rollout": kind, "oracle": name, "steps": steps, "episodes": int(data["episodes"][0]), **out[name]})
            print(f"  {env_id} {kind}: {time.perf_counter() - t0:.0f} s", flush=True)
            env.close()
    return rows


def fidelity_table(rows: list[dict[str, Any]]) -> str:
    """The rows as a markdown table."""
    return _table(rows, qvel_clip=False)


def cost(env_ids: tuple[str, ...] = ENVS, steps: int = 500, rounds: int = 5) -> list[dict[str, Any]]:
    """µs per twin step: bare, ``CCERReward`` (analytic), ``CCERReward`` (simulation), K = 10, and the ratios."""
    rows = []
    for env_id in env_ids:
        twin_id = f"rad/{env_id}"
        bare = gym.make(twin_id)
        a_env, s_env = gym.make(twin_id), gym.make(twin_id)
        analytic = CCERReward(a_env, HighwayReward(a_env), eps=EPS, k=K, seed=0)
        simulated = CCERReward(s_env, HighwaySimulationReward(s_env), eps=EPS, k=K, seed=0)
        actions = list(np.random.default_rng(0).integers(0, int(bare.action_space.n), steps))  # type: ignore[attr-defined]  # the twin acts on Discrete(n)
        us = fastest_us({"bare": bare, "analytic": analytic, "simulation": simulated}, actions, rounds)
        rows.append(
            {
                "env": twin_id,
                "steps": steps,
                "rounds": rounds,
                **{f"{name}_us": v for name, v in us.items()},
                "analytic_over_bare": us["analytic"] / us["bare"],
                "simulation_over_bare": us["simulation"] / us["bare"],
                "simulation_over_analytic": us["simulation"] / us["analytic"],
            }
        )
    return rows


def cost_table(rows: list[dict[str, Any]]) -> str:
    """The cost rows as a markdown table."""
    lines = [
        "| env | steps × rounds | bare µs/step | CCERReward analytic µs/step | CCERReward simulation µs/step | analytic / bare | simulation / bare | simulation / analytic |",
        "|---|---|---:|---:|---:|---:|---:|---:|",
    ]
    for r in rows:
        lines.append(
            f"| {r['env']} | {r['steps']} × {r['rounds']} | {r['bare_us']:.1f} | {r['analytic_us']:.1f} | {r['simulation_us']:.1f} "
            f"| {r['analytic_over_bare']:.2f}× | {r['simulation_over_bare']:.2f}× | {r['simulation_over_analytic']:.2f}× |"
        )
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> None:
    """Prints the fidelity table, or with ``--cost`` the cost table."""
    parser = argparse.ArgumentParser(prog="python -m rad_wrappers.bench.highway_simulation", description=__doc__)
    parser.add_argument("--cost", action="store_true", help="the cost table instead of the fidelity")
    parser.add_argument("--steps", type=int, default=None, help="scored steps per env and rollout (fidelity, 1000) or timed steps per round (cost, 500)")
    parser.add_argument("--rounds", type=int, default=5, help="cost: timed rounds per variant")
    parser.add_argument("--env", action="append", default=None, help="env id (repeat; default the four)")
    parser.add_argument("--fit-steps", type=int, default=2000, help="fidelity: twin transitions the learned model fits on")
    parser.add_argument("--policy-steps", type=int, default=10000, help="fidelity: DQN training steps on the twin (0 skips)")
    parser.add_argument("--seed", type=int, default=0)
    args = parser.parse_args(argv)
    if args.cost:
        print(cost_table(cost(tuple(args.env or ENVS), args.steps or 500, args.rounds)))
        return
    print(fidelity_table(fidelity(args.env, args.steps or 1000, args.fit_steps, args.policy_steps, args.seed)))


if __name__ == "__main__":
    main()
