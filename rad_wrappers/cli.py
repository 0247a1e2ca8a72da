"""The ``rad`` command.

Subcommands:
    rad demo    random-policy episodes under CCERReward with per-episode regret statistics
    rad bench   the benchmark tables of docs/benchmarks.md
    rad eval    evaluate a trained agent under an attack (docs/eval.md)
    rad train   train DQN, PPO, RAD-DRN, RAD-DRN-util or RAD-PPO from a recipe (docs/train.md)
    rad attack-train  train a learned adversary against a frozen victim (docs/adversary.md)
    rad cht     RAD-CHT: alternate agent and adversary levels, then the cross-play matrix (docs/cht.md)
"""

from __future__ import annotations

import argparse
import sys


def main(argv: list[str] | None = None) -> int:
    """Entry point of ``rad``; returns the exit status."""
    argv = list(sys.argv[1:] if argv is None else argv)
    commands = {
        "demo": "rad_wrappers.demo",
        "bench": "rad_wrappers.bench.__main__",
        "eval": "rad_wrappers.evaluate",
        "train": "rad_wrappers.train",
        "attack-train": "rad_wrappers.attack_train",
        "cht": "rad_wrappers.cht",
    }
    parser = argparse.ArgumentParser(prog="rad", description="Regret-based defense for Gymnasium agents.")
    parser.add_argument("command", choices=sorted(commands), help="what to run; `rad COMMAND --help` for its options")
    if not argv or argv[0] in ("-h", "--help"):
        parser.print_help()
        return 0 if argv else 2
    args, rest = parser.parse_known_args(argv[:1])
    import importlib

    module = importlib.import_module(commands[args.command])
    module.main(argv[1:])
    return 0


if __name__ == "__main__":
    sys.exit(main())
