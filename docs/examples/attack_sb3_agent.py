"""An SB3 agent under each of rad_wrappers' attack wrappers, evaluated with SB3's own ``evaluate_policy``.

Trains a small SB3 agent (or loads one with ``--model``), then evaluates it clean and under

- ``ObservationAttack``: PGD on the steps a schedule names (``Every(attack_every)``),
- ``TimedAttack``: targeted PGD on the share ``--timed-fraction`` of steps where the agent cares most (Lin et al. 2017),
- ``CriticalPoint``: targeted PGD driving the agent through the forced action sequence a lookahead on
  exact env snapshots found most damaging (Sun et al. 2020),

each wrapper around a fresh env inside ``Monitor`` and ``DummyVecEnv``, as SB3 evaluates any env.

    python docs/examples/attack_sb3_agent.py                                   # PPO on CartPole-v1, 20 000 steps
    python docs/examples/attack_sb3_agent.py --model ppo_cartpole.zip          # evaluate a saved model
    python docs/examples/attack_sb3_agent.py --total-timesteps 256 --episodes 1   # a smoke run

The last line printed is ``RESULT {json}``: per condition the mean and std of the episode return
and the share of steps attacked.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import time
from dataclasses import dataclass
from typing import Any

import gymnasium as gym
import numpy as np
import torch
from stable_baselines3 import A2C, DQN, PPO
from stable_baselines3.common.evaluation import evaluate_policy
from stable_baselines3.common.monitor import Monitor
from stable_baselines3.common.vec_env import DummyVecEnv

import rad_wrappers as rw
from rad_wrappers.attacks import PGD
from rad_wrappers.victims import from_sb3

ALGOS: dict[str, Any] = {"ppo": PPO, "a2c": A2C, "dqn": DQN}


@dataclass
class Args:
    seed: int = 0
    """seed of training, of the evaluation episodes and of the attacks"""
    env_id: str = "CartPole-v1"
    """the env (discrete or continuous actions; CriticalPoint needs exact snapshots of it)"""
    algo: str = "ppo"
    """the SB3 algorithm: ppo, a2c or dqn"""
    model: str = ""
    """path of a saved SB3 model to evaluate (empty: train one)"""
    save: str = ""
    """where to save the trained model (empty: do not save)"""
    total_timesteps: int = 20_000
    """training steps when no --model is given"""
    episodes: int = 10
    """evaluation episodes per condition"""
    eps: float = 0.1
    """attack radius (L-inf, in observation units)"""
    attack_every: int = 1
    """ObservationAttack perturbs every n-th step (the paper: 2 on highway, 5 on Atari)"""
    timed_fraction: float = 0.25
    """TimedAttack's share of attacked steps"""
    critical_m: int = 10
    """CriticalPoint's planning period and horizon"""
    critical_n: int = 2
    """CriticalPoint's forced-sequence length"""
    critical_sequences: int = 4
    """CriticalPoint's most sequences tried per plan"""
    torch_threads: int = 1
    """CPU threads for torch"""


def parse_args() -> Args:
    """``Args`` from the command line: one ``--flag`` per field, its docstring as the help."""
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0], formatter_class=argparse.ArgumentDefaultsHelpFormatter)
    docs = _field_docs(Args)
    for field in dataclasses.fields(Args):
        parser.add_argument(f"--{field.name.replace('_', '-')}", type=type(field.default), default=field.default, help=docs.get(field.name, ""))
    return Args(**vars(parser.parse_args()))


def _field_docs(cls: type) -> dict[str, str]:
    """The string under each field of a dataclass (its one-line doc)."""
    import ast
    import inspect

    body = ast.parse(inspect.getsource(cls)).body[0].body  # type: ignore[attr-defined]
    docs = {}
    for node, nxt in zip(body, body[1:]):
        if isinstance(node, ast.AnnAssign) and isinstance(nxt, ast.Expr) and isinstance(nxt.value, ast.Constant):
            docs[node.target.id] = str(nxt.value.value)  # type: ignore[union-attr]
    return docs


def agent(args: Args) -> Any:
    """The SB3 model: loaded from ``--model``, or trained for ``--total-timesteps``."""
    if args.algo not in ALGOS:
        raise SystemExit(f"--algo {args.algo!r}: choose one of {', '.join(ALGOS)}")
    cls = ALGOS[args.algo]
    if args.model:
        return cls.load(args.model)
    kwargs: dict[str, Any] = {"n_steps": 256} if args.algo == "ppo" and args.total_timesteps < 2048 else {}
    model = cls("MlpPolicy", args.env_id, seed=args.seed, **kwargs).learn(args.total_timesteps)
    if args.save:
        model.save(args.save)
    return model


def conditions(args: Args, victim: Any) -> dict[str, Any]:
    """One env factory per condition: the clean env and the three attack wrappers around it."""
    make = lambda: gym.make(args.env_id)  # noqa: E731
    return {
        "clean": make,
        "observation": lambda: rw.ObservationAttack(make(), victim, PGD(eps=args.eps, seed=args.seed), schedule=rw.Every(args.attack_every), seed=args.seed),
        "timed": lambda: rw.TimedAttack(make(), victim, PGD(eps=args.eps, seed=args.seed), fraction=args.timed_fraction, seed=args.seed),
        "critical": lambda: rw.CriticalPoint(
            make(), victim, PGD(eps=args.eps, seed=args.seed), m=args.critical_m, n=args.critical_n,
            max_sequences=args.critical_sequences, seed=args.seed,
        ),  # fmt: skip
    }


def evaluate(model: Any, make: Any, args: Args) -> dict[str, float]:
    """SB3's ``evaluate_policy`` on ``Monitor(make())``, counting the steps the wrapper attacked."""
    venv = DummyVecEnv([lambda: Monitor(make())])
    venv.seed(args.seed)
    counts = {"steps": 0, "attacked": 0}

    def count(local: dict[str, Any], _: dict[str, Any]) -> None:
        counts["steps"] += 1
        counts["attacked"] += int(local["info"].get("attack", {}).get("attacked", False))

    mean, std = evaluate_policy(model, venv, n_eval_episodes=args.episodes, deterministic=True, callback=count)
    venv.close()
    assert isinstance(mean, float) and isinstance(std, float)  # (lists only with return_episode_rewards=True)
    return {"mean": float(mean), "std": float(std), "attacked_share": counts["attacked"] / max(counts["steps"], 1)}


def main(args: Args) -> dict[str, dict[str, float]]:
    torch.set_num_threads(args.torch_threads)
    start = time.time()
    model = agent(args)
    victim = from_sb3(model)  # the attacks' view of the policy: scores, gradients, greedy actions
    results = {}
    for name, make in conditions(args, victim).items():
        results[name] = evaluate(model, make, args)
        r = results[name]
        print(f"{name:>12}: return {r['mean']:8.1f} ± {r['std']:6.1f}   attacked {100 * r['attacked_share']:5.1f}% of steps")
    print(f"({time.time() - start:.1f} s)")
    return results


if __name__ == "__main__":
    np.set_printoptions(precision=3)
    print("RESULT " + json.dumps(main(parse_args())))
