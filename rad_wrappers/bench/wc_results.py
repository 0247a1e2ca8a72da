"""The learned worst-case adversaries against the defenses and their vanilla baselines (docs/results.md).

    python -m rad_wrappers.bench.wc_results --task highway --episodes 10 --out runs/wc
    python -m rad_wrappers.bench.wc_results --task hopper --episodes 10 --out runs/wc
    python -m rad_wrappers.bench.wc_results --task highway-twin --episodes 50 --out runs/wc

The victims are :mod:`rad_wrappers.bench.defense_results`'s (trained into ``--victims`` if missing):
DQN and RAD-DRN on highway-fast-v0 (4 000 steps), PPO and RAD-PPO on Hopper-v5 (100 000 steps).
For each victim and each adversary of the task, ``rad attack-train`` trains the adversary against
it (resumable: a finished run in ``--out`` is reused), then the victim is evaluated with ``rad
eval``'s protocol (seeded episodes, the env's attack interval) clean, under uniform noise and PGD
at the adversary's radius, and under the adversary (``--attack policy``). Prints a markdown table.

Adversaries: ``highway``: the paper's WC policy (a neighbourhood DQN, learning rate 0.05, 10 000
frames, appendix C) at 1.2 × the training radius 3/255 (the paper's) and at 0.1 (the radius of the
gradient attacks in docs/results.md's highway table). ``hopper``: the WC neighbourhood DQN and
SA-PPO's continuous adversary and PA-AD's director (PPO with ATLA's settings, ``--hopper-timesteps``
steps each) at 0.075. ``highway-twin``: the highway task at the paper's 10 000-frame victim budget,
victims and adversaries trained on the Rust twin ``rad/highway-fast-v0``, every row evaluated both on the
twin and on highway-env's ``highway-fast-v0``. ``--lrs`` trains one adversary per learning rate and reports the strongest.
"""

from __future__ import annotations

import argparse
import pathlib
import time
from typing import Any

from rad_wrappers.attack_train import AttackTrainConfig, attack_scan, attack_train, load_adversary_recipe
from rad_wrappers.attacks import PolicyAttack
from rad_wrappers.bench.defense_results import TASKS as VICTIM_TASKS
from rad_wrappers.bench.defense_results import _trained, markdown_table
from rad_wrappers.evaluate import evaluate, load_model

#: Per task: the victims (algo, training steps) and the adversaries (kind, eps or None for 1.2 × the training eps, steps or None for the recipe's).
TASKS: dict[str, dict[str, Any]] = {
    "highway": {"victims": (("dqn", 4000), ("rad-drn", 4000)),
                "adversaries": (("neighbourhood", None, None), ("neighbourhood", 0.1, None))},
    "highway-twin": {"victims": (("dqn", 10_000), ("rad-drn", 10_000)),
                     "adversaries": (("neighbourhood", None, None), ("neighbourhood", 0.1, None))},
    "hopper": {"victims": (("ppo", 100_000), ("rad-ppo", 100_000)),
               "adversaries": (("neighbourhood", 0.075, None), ("continuous", 0.075, "hopper"), ("director", 0.075, "hopper"))},
}  # fmt: skip


def run(task_name: str, episodes: int, seed: int, out: str, victims_dir: str, hopper_timesteps: int, lrs: list[float] | None = None) -> list[dict[str, Any]]:
    """Trains (or reuses) every adversary of the task against every victim and evaluates; one row per evaluation."""
    task, base = TASKS[task_name], VICTIM_TASKS[task_name]
    env_id = base["env"]
    rows = []
    for algo, steps in task["victims"]:
        victim_path = _trained(base, algo, steps, 0, pathlib.Path(victims_dir))
        model = load_model(str(victim_path), algo)

        def row(attack: str, eps: float, adversary: str | None = None) -> list[dict[str, Any]]:
            out = []
            for eval_env in base.get("eval_envs", (env_id,)):
                t = time.time()
                # a fresh attack per evaluation: one bound to a victim cannot be deep-copied into the next wrapper
                policy = None if adversary is None else PolicyAttack.load(adversary, seed=1000 + seed)
                res = evaluate(model, eval_env, attack=attack, eps=eps, episodes=episodes, seed=1000 + seed, algo=algo, adversary=policy)
                r = {"victim": algo, "env": eval_env, "attack": attack, "eps": res.config["eps"], "seconds": time.time() - t, **res.summary}
                print(f"{algo:8s} {eval_env:20s} {r['attack']:24s} eps={r['eps']:.4f}  return {r['return_mean']:8.2f} ± {r['return_std']:7.2f}", flush=True)
                out.append(r)
            return out

        rows.extend(row("none", 0.0))
        for kind, eps, budget in task["adversaries"]:
            timesteps = hopper_timesteps if budget == "hopper" else None
            tag = f"{kind}-eps{eps:g}" if eps is not None else f"{kind}-paper-eps"
            run_dir = pathlib.Path(out) / f"{env_id.replace('/', '_')}-{algo}-{tag}-s{seed}"
            t = time.time()
            if lrs:
                # SA-PPO's practice: several adversaries per victim, the strongest reported. The members are
                # chosen on rad eval's seeds 0..9 (attack_scan), the table is measured on seeds 1000.. .
                scan_dir = run_dir.with_name(run_dir.name + "-scan")
                grid = [f"scan.learning_rates=[{','.join(f'{x:g}' for x in lrs)}]", f"scan.seeds=[{seed}]"]
                recipe = load_adversary_recipe(env_id, kind, overrides=grid)
                cfg = AttackTrainConfig(victim=str(victim_path), env=env_id, kind=kind, eps=eps, timesteps=timesteps, seed=seed,
                                        out=str(scan_dir), recipe=recipe, scan=True)  # fmt: skip
                if not (scan_dir / "scan.json").is_file():
                    attack_scan(cfg, resume=(scan_dir / "config.json").is_file(), progress=False)
                    print(f"scanned {scan_dir} in {time.time() - t:.0f} s", flush=True)
                run_dir = scan_dir
            elif not (run_dir / "final.zip").is_file():
                cfg = AttackTrainConfig(victim=str(victim_path), env=env_id, kind=kind, eps=eps, timesteps=timesteps, seed=seed, out=str(run_dir))
                summary = attack_train(cfg, resume=(run_dir / "config.json").is_file(), progress=False)
                print(f"trained {run_dir} in {time.time() - t:.0f} s ({summary['timesteps']} steps)", flush=True)
            adversary = str(run_dir / "final.zip")
            adv_eps = float(PolicyAttack.load(adversary, seed=1000 + seed).eps.reshape(-1)[0])
            for baseline in ("random", "pgd"):  # once per radius: adversaries of one radius share these rows
                if not any(r["victim"] == algo and r["attack"] == baseline and r["eps"] == adv_eps for r in rows):
                    rows.extend(row(baseline, adv_eps))
            for policy in row("policy", adv_eps, adversary=adversary):
                policy["attack"] = f"learned {kind}" + (f" (best of {len(lrs)} lr)" if lrs else "")
                rows.append(policy)
    return rows


def main(argv: list[str] | None = None) -> None:
    """Prints the table of one task."""
    p = argparse.ArgumentParser(prog="python -m rad_wrappers.bench.wc_results", description=__doc__.splitlines()[0])
    p.add_argument("--task", choices=sorted(TASKS), required=True)
    p.add_argument("--episodes", type=int, default=10, help="evaluation episodes per row")
    p.add_argument("--seed", type=int, default=0, help="seed of the adversaries; episodes are seeded 1000 + seed + i")
    p.add_argument("--out", default="runs/wc", help="where the adversaries are kept")
    p.add_argument("--victims", default="runs/defense", help="where the victims are kept (defense_results' --out)")
    p.add_argument("--hopper-timesteps", type=int, default=100_000, help="training steps of the continuous Hopper adversary")
    p.add_argument("--lrs", type=float, nargs="+", default=None, help="train one adversary per learning rate (attack_scan) and report the strongest")
    args = p.parse_args(argv)
    t0 = time.time()
    rows = run(args.task, args.episodes, args.seed, args.out, args.victims, args.hopper_timesteps, args.lrs)
    env = VICTIM_TASKS[args.task]["env"]
    print(f"\n{env}, {args.episodes} episodes per row (seeds {1000 + args.seed}..), attacks every "
          f"{VICTIM_TASKS[args.task]['t_adv']} step(s), L∞; {time.time() - t0:.0f} s in all\n")  # fmt: skip
    print(markdown_table(rows, "victim", eps_format=".4g"))


if __name__ == "__main__":
    main()
