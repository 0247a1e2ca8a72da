"""The defenses against their vanilla baselines, unperturbed and under attack (docs/results.md).

    python -m rad_wrappers.bench.defense_results --task highway --timesteps 4000 --episodes 10 --out runs/defense
    python -m rad_wrappers.bench.defense_results --task hopper --timesteps 100000 --episodes 5 --out runs/defense
    python -m rad_wrappers.bench.defense_results --task highway-twin --timesteps 10000 --episodes 50 --out runs/defense

``highway``: DQN against RAD-DRN and RAD-DRN with the conservatism trick (``rad-drn-util``, a
chooser over the two trained models, 500 episodes by the recipe) on highway-fast-v0 (attacks every
t_adv = 2 steps, the paper's protocol). ``highway-twin``: the same models trained on the Rust twin
``rad/highway-fast-v0`` and evaluated both on the twin and on highway-env's ``highway-fast-v0``
(one row per evaluation env). ``hopper``: PPO against RAD-PPO on Hopper-v5 (every step). Each model is trained with
``rad train``'s recipes (resumable: a finished run in ``--out`` is reused), then evaluated with
``rad eval``'s protocol (seeded episodes, the attack interval shifted by one between episodes).
Prints a markdown table.
"""

from __future__ import annotations

import argparse
import pathlib
import time
from typing import Any

from rad_wrappers.evaluate import evaluate, load_model
from rad_wrappers.train import TrainConfig, load_recipe, train

TASKS: dict[str, dict[str, Any]] = {
    "highway": {"env": "highway-fast-v0", "algos": ("dqn", "rad-drn", "rad-drn-util"), "t_adv": 2,
                "attacks": ("none", "random", "fgsm", "pgd", "mad"), "eps": (0.05, 0.1)},
    "highway-twin": {"env": "rad/highway-fast-v0", "algos": ("dqn", "rad-drn", "rad-drn-util"), "t_adv": 2,
                     "attacks": ("none", "random", "fgsm", "pgd", "mad"), "eps": (0.05, 0.1),
                     "eval_envs": ("rad/highway-fast-v0", "highway-fast-v0")},
    "hopper": {"env": "Hopper-v5", "algos": ("ppo", "rad-ppo"), "t_adv": 1,
               "attacks": ("none", "random", "pgd", "mad"), "eps": (0.025, 0.075)},
}  # fmt: skip


def _trained(task: dict[str, Any], algo: str, timesteps: int, seed: int, out: pathlib.Path) -> pathlib.Path:
    run = out / f"{task['env'].replace('/', '_')}-{algo}-{timesteps}-s{seed}"
    final = run / "final.zip"
    if not final.is_file():
        bases: dict[str, str] = {}
        if algo == "rad-drn-util":
            # The conservatism trick chooses between the task's DQN and RAD-DRN (trained first, same budget).
            bases = {"value_model": str(_trained(task, "dqn", timesteps, seed, out)), "regret_model": str(_trained(task, "rad-drn", timesteps, seed, out))}
        cfg = TrainConfig(algo, task["env"], timesteps, seed, str(run), load_recipe(task["env"], algo), checkpoint_freq=max(1000, timesteps // 10), **bases)
        train(cfg, resume=(run / "config.json").is_file(), progress=False)
    return final


def run(task_name: str, timesteps: int, episodes: int, seed: int, out: str, algos: tuple[str, ...] | None = None) -> list[dict[str, Any]]:
    """Trains (or reuses) the task's models (``algos``, default all of the task's) and evaluates them; one row per evaluation."""
    task = TASKS[task_name]
    rows = []
    for algo in algos or task["algos"]:
        path = _trained(task, algo, timesteps, seed, pathlib.Path(out))
        model = load_model(str(path), algo)
        for env_id in task.get("eval_envs", (task["env"],)):
            for attack in task["attacks"]:
                for eps in task["eps"] if attack != "none" else (0.0,):
                    t = time.time()
                    res = evaluate(model, env_id, attack=attack, eps=eps, episodes=episodes, seed=1000 + seed, t_adv=task["t_adv"], algo=algo)
                    s = res.summary
                    rows.append({"algo": algo, "env": env_id, "attack": attack, "eps": eps, "seconds": time.time() - t, **s})
                    print(f"{algo:8s} {env_id:20s} {attack:7s} eps={eps:.4f}  return {s['return_mean']:8.2f} ± {s['return_std']:7.2f}  ({rows[-1]['seconds']:.0f} s)", flush=True)
    return rows


def markdown_table(rows: list[dict[str, Any]], key: str, header: str | None = None, eps_format: str = "g") -> str:
    """The evaluation rows as the markdown table of docs/results.md: one row each, named by ``row[key]``
    (and by its ``env`` when the rows span several evaluation envs)."""
    by_env = len({r.get("env") for r in rows}) > 1
    env_head, env_rule = ("env | ", "---|") if by_env else ("", "")
    lines = [f"| {header or key} | {env_head}attack | eps | return (mean ± std) | attacked steps | success rate |", f"|---|{env_rule}---|---|---|---|---|"]
    for r in rows:
        rate = "—" if r["success_rate"] is None else f"{100 * r['success_rate']:.1f} %"
        eps = "—" if r["attack"] == "none" else format(r["eps"], eps_format)
        env = f"{r['env']} | " if by_env else ""
        lines.append(f"| {r[key]} | {env}{r['attack']} | {eps} | {r['return_mean']:.2f} ± {r['return_std']:.2f} | {r['attacks']} | {rate} |")
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> None:
    """Prints the table of one task."""
    p = argparse.ArgumentParser(prog="python -m rad_wrappers.bench.defense_results", description=__doc__.splitlines()[0])
    p.add_argument("--task", choices=sorted(TASKS), required=True)
    p.add_argument("--timesteps", type=int, required=True, help="training steps per model")
    p.add_argument("--episodes", type=int, default=10, help="evaluation episodes per attack")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--out", default="runs/defense", help="where the trained models are kept")
    p.add_argument("--algos", nargs="+", default=None, help="a subset of the task's models (highway: dqn rad-drn rad-drn-util; hopper: ppo rad-ppo)")
    args = p.parse_args(argv)
    t0 = time.time()
    if args.algos is not None:
        unknown = sorted(set(args.algos) - set(TASKS[args.task]["algos"]))
        if unknown:
            p.error(f"--algos {' '.join(unknown)}: the {args.task} task has {' '.join(TASKS[args.task]['algos'])}")
    rows = run(args.task, args.timesteps, args.episodes, args.seed, args.out, tuple(args.algos) if args.algos else None)
    task = TASKS[args.task]
    print(f"\n{task['env']}, {args.timesteps} training steps per model (seed {args.seed}), {args.episodes} episodes per row, "
          f"attacks every {task['t_adv']} step(s), L∞; {time.time() - t0:.0f} s in all\n")  # fmt: skip
    print(markdown_table(rows, "algo", header="model"))


if __name__ == "__main__":
    main()
