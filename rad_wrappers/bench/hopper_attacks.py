"""``python -m rad_wrappers.bench.hopper_attacks``: what the attacks do to a vanilla PPO on Hopper-v5.

Trains SB3's PPO (its default hyperparameters, observations and rewards under ``VecNormalize``,
as SA-PPO's Hopper agents are) for ``--total-timesteps`` steps, or loads the model cached in
``--out``, then evaluates it with :func:`rad_wrappers.evaluate.evaluate` (the protocol of
``rad eval``) under each attack and eps, and prints a markdown table: attack, eps, mean ± std
return, attacked steps, success rate (the share of attacked steps whose action changed).

eps is measured in the normalised observation space the policy sees (SA-PPO's Hopper eps is 0.075).
Everything is seeded: the training (``--seed``), episode ``i`` of every evaluation (``--seed + i``)
and the attacks' draws. The figures of docs/results.md come from this script.
"""

from __future__ import annotations

import argparse
import dataclasses
import datetime
import json
import os
import time
from dataclasses import dataclass, field
from typing import Any

from rad_wrappers._io import atomic_write, atomic_write_json
from rad_wrappers.bench.__main__ import _machine

ENV_ID = "Hopper-v5"


@dataclass
class Args:
    """The script's options (one per field; ``--total-timesteps`` for ``total_timesteps``)."""

    out: str = "runs/hopper_attacks"
    """folder of the cached model (ppo.zip, vecnormalize.pkl) and of the per-run result files"""
    total_timesteps: int = 200_000
    """PPO training steps (appendix C: 200k frames suffice on MuJoCo)"""
    seed: int = 0
    """seed of the training and of the evaluation episodes"""
    episodes: int = 10
    """evaluation episodes per (attack, eps)"""
    attacks: list[str] = field(default_factory=lambda: ["none", "random", "fgsm", "pgd", "mad", "timed", "critical"])
    """attacks to run (names of ``rad eval --attack``)"""
    eps: list[float] = field(default_factory=lambda: [0.025, 0.05, 0.075, 0.15, 0.3])
    """radii, in the normalised observation space"""
    objectives: list[str] = field(default_factory=lambda: ["action", "critic"])
    """PGD objectives: the action mean's deviation, or SA-PPO's critic attack (minimise V)"""
    t_adv: int = 1
    """attack every t_adv steps (shifted by one between episodes); 1: every step, as SA-PPO evaluates MuJoCo"""
    budget: float = 0.25
    """timed attack: share of steps attacked"""
    m: int = 10
    """critical point: planning horizon"""
    n: int = 2
    """critical point: forced steps"""
    max_sequences: int = 16
    """critical point: forced action sequences drawn per plan (Box actions are sampled)"""
    retrain: bool = False
    """train even if a cached model exists"""


def parse_args(argv: list[str] | None = None) -> Args:
    """:class:`Args` from the command line; the help of each option is its field's docstring."""
    import ast
    import inspect

    docs: dict[str, str] = {}
    source = inspect.getsource(Args)
    body = ast.parse(source).body[0]
    assert isinstance(body, ast.ClassDef)
    for node, nxt in zip(body.body, body.body[1:]):
        if isinstance(node, ast.AnnAssign) and isinstance(node.target, ast.Name) and isinstance(nxt, ast.Expr):
            docs[node.target.id] = str(getattr(nxt.value, "value", ""))
    parser = argparse.ArgumentParser(prog="python -m rad_wrappers.bench.hopper_attacks", description=__doc__.splitlines()[0])
    for f in dataclasses.fields(Args):
        flag = "--" + f.name.replace("_", "-")
        default: Any = f.default if f.default is not dataclasses.MISSING else f.default_factory()  # type: ignore[misc,operator]
        if isinstance(default, bool):
            parser.add_argument(flag, action="store_true", help=docs.get(f.name))
        elif isinstance(default, list):
            kind = type(default[0])
            parser.add_argument(flag, type=kind, nargs="+", default=default, help=f"{docs.get(f.name)} (default: {default})")
        else:
            parser.add_argument(flag, type=type(default), default=default, help=f"{docs.get(f.name)} (default: {default})")
    return Args(**vars(parser.parse_args(argv)))


def train(args: Args) -> tuple[Any, Any, dict[str, Any]]:
    """``(model, vec_normalize, training record)``: the cached model in ``args.out``, or a new one trained and cached."""
    import gymnasium as gym
    import torch
    from stable_baselines3 import PPO
    from stable_baselines3.common.monitor import Monitor
    from stable_baselines3.common.vec_env import DummyVecEnv, VecNormalize

    torch.set_num_threads(1)
    os.makedirs(args.out, exist_ok=True)
    model_path = os.path.join(args.out, "ppo.zip")
    norm_path = os.path.join(args.out, "vecnormalize.pkl")
    record_path = os.path.join(args.out, "training.json")
    if not args.retrain and os.path.exists(model_path) and os.path.exists(norm_path) and os.path.exists(record_path):
        with open(record_path) as f:
            record = json.load(f)
        if record.get("total_timesteps") == args.total_timesteps and record.get("seed") == args.seed:
            from rad_wrappers.evaluate import load_model, load_vec_normalize

            return load_model(model_path, "ppo"), load_vec_normalize(norm_path), record
    venv = VecNormalize(DummyVecEnv([lambda: Monitor(gym.make(ENV_ID))]), norm_obs=True, norm_reward=True)
    venv.seed(args.seed)
    model = PPO("MlpPolicy", venv, seed=args.seed, device="cpu", verbose=0)
    start = time.perf_counter()
    model.learn(args.total_timesteps)
    seconds = time.perf_counter() - start
    venv.training = False
    atomic_write(model_path, model.save, suffix=".zip")
    atomic_write(norm_path, venv.save)
    record = {
        "env": ENV_ID,
        "algo": "ppo",
        "total_timesteps": args.total_timesteps,
        "seed": args.seed,
        "train_seconds": round(seconds, 1),
        "steps_per_second": round(args.total_timesteps / seconds, 1),
        "hyperparameters": "SB3 PPO defaults (MlpPolicy [64, 64]), VecNormalize(norm_obs, norm_reward)",
        "date": datetime.date.today().isoformat(),
        "machine": _machine(),
    }
    atomic_write_json(record_path, record)
    return model, venv, record


def run(args: Args) -> tuple[list[dict[str, Any]], dict[str, Any]]:
    """Trains or loads the agent and evaluates it under every (attack, eps); returns the table rows and the training record."""
    from rad_wrappers.evaluate import evaluate

    model, vec_normalize, record = train(args)
    options: dict[str, dict[str, Any]] = {
        "timed": {"budget": args.budget},
        "critical": {"m": args.m, "n": args.n, "max_sequences": args.max_sequences},
    }
    rows = []
    for attack in args.attacks:
        objectives = args.objectives if attack == "pgd" else [None]
        for eps in [0.0] if attack == "none" else args.eps:
            for objective in objectives:
                start = time.perf_counter()
                result = evaluate(
                    model,
                    ENV_ID,
                    attack=attack,
                    eps=eps,
                    episodes=args.episodes,
                    seed=args.seed,
                    t_adv=args.t_adv,
                    vec_normalize=vec_normalize,
                    attack_kwargs=None if objective is None else {"objective": objective},
                    out=os.path.join(args.out, "eval", "" if objective is None else objective),
                    **options.get(attack, {}),
                )
                name = attack if objective is None else f"{attack} ({objective})"
                rows.append({"attack": name, "eps": eps, "seconds": time.perf_counter() - start, **result.summary})
                print(table(rows[-1:]).splitlines()[-1], flush=True)
    return rows, record


def table(rows: list[dict[str, Any]]) -> str:
    """The rows as a markdown table."""
    lines = [
        "| attack | eps | return (mean ± std) | episode length | attacked steps | success rate | action deviation | seconds |",
        "|---|---|---|---|---|---|---|---|",
    ]
    for r in rows:
        rate = "—" if r["success_rate"] is None else f"{100 * r['success_rate']:.1f} %"
        eps = "—" if r["attack"] == "none" else f"{r['eps']:g}"
        dev = "—" if not r["attacks"] or r["action_deviation"] is None else f"{r['action_deviation']:.3f}"
        lines.append(
            f"| {r['attack']} | {eps} | {r['return_mean']:.1f} ± {r['return_std']:.1f} | {r['length_mean']:.0f} | {r['attacks']} "
            f"| {rate} | {dev} | {r['seconds']:.0f} |"
        )
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> None:
    """Prints the training record and the table."""
    args = parse_args(argv)
    rows, record = run(args)
    print(f"machine: {_machine()}; date: {datetime.date.today().isoformat()}")
    print(
        f"agent: PPO on {ENV_ID}, {record['total_timesteps']} steps, seed {record['seed']} "
        f"(trained {record['date']} in {record['train_seconds']} s, {record['steps_per_second']} steps/s); "
        f"{args.episodes} episodes per row, seeds {args.seed}..{args.seed + args.episodes - 1}, t_adv = {args.t_adv}\n"
    )
    print(table(rows))


if __name__ == "__main__":
    main()
