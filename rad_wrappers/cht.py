"""``rad cht``: RAD-CHT, agent and adversary levels trained in turn, then the cross-play matrix.

    rad cht --env rad/RiskyPath-v0 --agent rad-drn --levels 3 --out runs/cht-risky

Level 0 is a random agent and a random adversary; for ``k = 1..L`` the level-``k`` agent learns
the level-``k`` CCER against adversaries ``0..k−1`` (Poisson(``k − 1``) weights, one drawn per
episode), then the level-``k`` adversary learns to damage agents ``0..k−1`` with the same weights
(:class:`rad_wrappers.sb3.cht.CHT`). Every piece is saved as soon as it is trained; running the
same command again with the same ``--out`` resumes at the first unfinished piece. At the end the
cross-play table (every agent level against every adversary level, mean ± std env return) is
printed and written as ``crossplay.csv``, ``crossplay.md`` and ``crossplay.png``. See docs/cht.md.
"""

from __future__ import annotations

import argparse
import json
import sys

import gymnasium as gym

from rad_wrappers.error import RadError

__all__ = ["main"]

#: ``err.arg`` → the command-line option named in the message.
_OPTIONS = {
    "env": "--env", "env_id": "--env", "agent": "--agent", "levels": "--levels", "out": "--out", "eps": "--eps",
    "kind": "--kind", "agent_timesteps": "--agent-timesteps", "agent-timesteps": "--agent-timesteps",
    "adversary_timesteps": "--adversary-timesteps", "adversary-timesteps": "--adversary-timesteps",
    "episodes": "--episodes", "seed": "--seed", "set": "--set", "adversary-set": "--adversary-set", "algo": "--agent",
}  # fmt: skip


def _parser() -> argparse.ArgumentParser:
    from rad_wrappers.evaluate import _eps
    from rad_wrappers.sb3.cht import AGENTS, KINDS

    p = argparse.ArgumentParser(prog="rad cht", description=__doc__.split("\n\n")[0])
    p.add_argument("--env", required=True, help="a gymnasium env id (rad/..., classic control, highway-env, MuJoCo)")
    p.add_argument("--agent", required=True, choices=AGENTS, help="the agent of every level")
    p.add_argument("--levels", type=int, required=True, help="L >= 1: train agent and adversary levels 1..L")
    p.add_argument("--out", required=True, help="run directory; the same --out again resumes")
    p.add_argument("--eps", type=_eps, default=None, help="perturbation radius (default: the env's design_eps, else the recipe's ccer.eps)")
    p.add_argument("--kind", choices=KINDS, default=None, help="adversary kind (default: neighbourhood for rad-drn, continuous for rad-ppo)")
    p.add_argument("--agent-timesteps", type=int, default=50_000, help="training steps of each agent level")
    p.add_argument("--adversary-timesteps", type=int, default=None, help="training steps of each adversary level (default: the recipe's)")
    p.add_argument("--episodes", type=int, default=10, help="seeded episodes per cross-play cell")
    p.add_argument("--seed", type=int, default=0, help="the run's seed (each piece derives its own)")
    p.add_argument("--set", action="append", default=[], metavar="KEY=VALUE", help="override an agent recipe entry, e.g. kwargs.n_steps=512")
    p.add_argument("--adversary-set", action="append", default=[], metavar="KEY=VALUE",
                   help="override an adversary recipe entry, e.g. kwargs.learning_rate=1e-3")  # fmt: skip
    p.add_argument("--threads", type=int, default=1, help="torch CPU threads (1: bit-reproducible resumes; the default)")
    p.add_argument("--no-progress", action="store_true", help="no progress bars")
    return p


def main(argv: list[str] | None = None) -> None:
    """Entry point of ``rad cht``."""
    parser = _parser()
    args = parser.parse_args(argv)
    if args.threads < 1:
        parser.error(f"argument --threads: must be >= 1, got {args.threads}")
    import torch

    torch.set_num_threads(args.threads)
    from rad_wrappers.sb3.cht import CHT

    try:
        cht = CHT(
            args.env, agent=args.agent, levels=args.levels, out=args.out, eps=args.eps, adversary_kind=args.kind,
            agent_timesteps=args.agent_timesteps, adversary_timesteps=args.adversary_timesteps, episodes=args.episodes,
            seed=args.seed, agent_overrides=args.set, adversary_overrides=args.adversary_set, progress=not args.no_progress,
        )  # fmt: skip
        if cht.adversary_recipe_source == "fallback":
            print(f"note: the recipe for {args.env} has no adversary-{cht.config.kind} section; using CHT's own defaults", file=sys.stderr)
        summary = cht.run()
    except RadError as err:
        option = _OPTIONS.get(err.arg or "")
        parser.error(f"argument {option}: {err}" if option else str(err))
    except KeyboardInterrupt:
        print(f"\ninterrupted: finished levels are saved in {args.out}; run the same command again to resume", file=sys.stderr)
        raise SystemExit(130) from None
    except gym.error.Error as e:
        parser.error(f"argument --env: {args.env}: {e}")
    print(open(summary["files"]["md"], encoding="utf-8").read(), end="")
    print(json.dumps({"final_agent": summary["final_agent"], "files": summary["files"], "trained": summary["trained"]}, indent=2))


if __name__ == "__main__":
    main()
