"""``python -m rad_wrappers.bench``: the benchmark ratios of docs/benchmarks.md."""

from __future__ import annotations

import argparse
import datetime
import os
import platform

from rad_wrappers.bench import highway_simulation, highway_twin, regret_source, sampler, simulation_oracle, step, training


def _machine() -> str:
    cpu = platform.processor() or platform.machine()
    try:
        with open("/proc/cpuinfo") as f:
            cpu = next(line.split(":", 1)[1].strip() for line in f if line.startswith("model name"))
    except (OSError, StopIteration):
        pass
    return f"{cpu}, {os.cpu_count()} cores"


def main(argv: list[str] | None = None) -> None:
    """Prints the tables as markdown."""
    parser = argparse.ArgumentParser(prog="python -m rad_wrappers.bench", description=__doc__)
    parser.add_argument("--only", choices=["sampler", "step", "regret-source", "highway-twin", "simulation-oracles", "training"], help="run one table only")
    parser.add_argument("--steps", type=int, default=2000, help="env steps per step-time measurement")
    args = parser.parse_args(argv)
    print(f"machine: {_machine()}; date: {datetime.date.today().isoformat()}\n")
    if args.only in (None, "sampler"):
        print("## NeighbourhoodSampler vs numpy Generator (L∞ uniform, eps = 3/255)\n")
        print("| N | K | D | dtype | numpy µs | rad µs | speed-up | numpy µs, reused buffer | rad µs, reused buffer | speed-up |")
        print("|---|---|---|---|---|---|---|---|---|---|")
        for r in sampler.run():
            buf = (f"{r['numpy_buf_us']:.1f} | {r['rad_buf_us']:.1f} | {r['speedup_buf']:.1f}×" if "speedup_buf" in r else "— | — | —")
            print(f"| {r['N']} | {r['K']} | {r['D']} | {r['dtype']} | {r['numpy_us']:.1f} | {r['rad_us']:.1f} | {r['speedup']:.1f}× | {buf} |")
        print()
    if args.only in (None, "step"):
        print("## CCERReward step time over the bare env (analytic oracle, K = 10)\n")
        print("| env | steps × rounds | bare µs/step | CCERReward µs/step | added |")
        print("|---|---|---|---|---|")
        for r in step.run(args.steps):
            print(f"| {r['env']} | {r['steps']} × {r['rounds']} | {r['bare_us']:.1f} | {r['ccer_us']:.1f} | {100 * r['added']:+.1f} % |")
        print()
    if args.only in (None, "regret-source"):
        print("## Regret with R(z, a) from the env or from the oracle (Hopper-v5, random actions, eps = 3/255, K = 10)\n")
        print("| env | R(z, a) from | steps | regret mean | std | max | share of zero regrets |")
        print("|---|---|---|---|---|---|---|")
        for r in regret_source.run():
            print(f"| {r['env']} | {r['source']} | {r['steps']} | {r['mean']:.4f} | {r['std']:.4f} | {r['max']:.3f} | {100 * r['zero']:.1f} % |")
        print()
    if args.only in (None, "highway-twin"):
        print("## The Rust twin of highway-env against highway-env (steps/s through gym.make, resets included)\n")
        print(highway_twin.table(highway_twin.run()))
        print()
    if args.only in (None, "simulation-oracles"):
        costs = [simulation_oracle.cost(env_id) for env_id in simulation_oracle.COST_ENVS]
        c = costs[0]
        print(f"## Simulation oracles: added step time against the analytic oracles (K = 10, eps = 3/255)\n")
        print(f"{c['steps']} random-action steps x {c['rounds']} rounds (fastest round), mujoco.rollout on {c['nthread']} threads:\n")
        print("| env | bare µs/step | CCERReward analytic µs/step | CCERReward simulation µs/step | of which mujoco.rollout µs/step | analytic / bare | simulation / bare | physics floor: (bare + rollout) / bare | added time, simulation / analytic |")
        print("|---|---:|---:|---:|---:|---:|---:|---:|---:|")
        for c in costs:
            print(
                f"| {c['env']} | {c['bare_us']:.1f} | {c['analytic_us']:.1f} | {c['simulation_us']:.1f} | {c['physics_us']:.1f} | {c['analytic_over_bare']:.2f}× "
                f"| {c['simulation_over_bare']:.2f}× | {c['physics_floor_over_bare']:.2f}× | {c['simulation_added_over_analytic_added']:.1f}× |"
            )
        print("\nhighway on the Rust twin (HighwaySimulationReward against HighwayReward):\n")
        print(highway_simulation.cost_table(highway_simulation.cost()))
        print()

    if args.only == "training":
        print("## Training throughput on Hopper-v5 (n_steps = 2048, [256, 256], seed 0, one thread)\n")
        print("| variant | steps | steps/s | vs PPO |")
        print("|---|---|---|---|")
        for r in training.run():
            print(f"| {r['variant']} | {r['steps']} | {r['rate']:.0f} | {r['ratio']:.2f} |")
        print()


if __name__ == "__main__":
    main()
