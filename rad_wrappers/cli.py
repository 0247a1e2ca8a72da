"""The ``rad`` command: every subcommand's argument parser lives here, and only here.

Subcommands:
    rad bench   the paper's protocol as one command: train, attack, tables and curves (rad_wrappers.suite)
    rad eval    evaluate a trained agent under an attack (docs/eval.md)
    rad train   train DQN, PPO, RAD-DRN, RAD-DRN-util or RAD-PPO from a recipe (docs/train.md)
    rad attack-train  train a learned adversary against a frozen victim (docs/adversary.md)
    rad cht     RAD-CHT: alternate agent and adversary levels, then the cross-play matrix (docs/cht.md)
    rad demo    random-policy episodes under CCERReward with per-episode regret statistics

:func:`build_parser` ``(command)`` returns a subcommand's parser; :func:`run` ``(command, argv)`` runs
it. The modules' ``main(argv)`` (``python -m rad_wrappers.train ...``) delegate here. The
micro-benchmarks of docs/benchmarks.md stay ``python -m rad_wrappers.bench``.
"""

from __future__ import annotations

import argparse
import json
import math
import pathlib
import sys
from fractions import Fraction
from typing import Any, Callable

__all__ = ["COMMANDS", "build_parser", "run", "main", "parse_eps"]

#: The subcommands, in ``rad --help`` order.
COMMANDS = ("bench", "eval", "train", "attack-train", "cht", "demo")


# -- argument types -------------------------------------------------------------------


def parse_eps(text: str) -> float:
    """``"3/255"`` or ``"0.01"`` as a float."""
    try:
        return float(Fraction(text))
    except (ValueError, ZeroDivisionError):
        raise argparse.ArgumentTypeError(f"eps must be a number or a fraction like 3/255, got {text!r}") from None


def _eps(text: str) -> float:
    value = parse_eps(text)  # raises ArgumentTypeError naming the fraction form
    if not math.isfinite(value) or value < 0:
        raise argparse.ArgumentTypeError(f"eps must be a finite number >= 0 such as 0.05 or 3/255, got {text!r}")
    return value


def _int_at_least(low: int, what: str) -> Callable[[str], int]:
    def parse(text: str) -> int:
        try:
            value = int(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"--{what} must be >= {low} (an integer), got {text!r}") from None
        if value < low:
            raise argparse.ArgumentTypeError(f"--{what} must be >= {low} (an integer), got {value}")
        return value

    return parse


def _number(what: str, low: float | None = None, high: float | None = None) -> Callable[[str], float]:
    def parse(text: str) -> float:
        try:
            value = parse_eps(text)
        except argparse.ArgumentTypeError:
            raise argparse.ArgumentTypeError(f"{what} must be a number, got {text!r}") from None
        if not math.isfinite(value) or (low is not None and value < low) or (high is not None and value > high):
            bounds = f" in [{low}, {high}]" if high is not None else f" >= {low}" if low is not None else ""
            raise argparse.ArgumentTypeError(f"{what} must be a finite number{bounds}, got {text!r}")
        return value

    return parse


def _names(text: str) -> list[str]:
    """One argument of a list option, split at commas (``--envs CartPole-v1,rad/highway-fast-v0``)."""
    return [part.strip() for part in text.split(",") if part.strip()]


def _first_paragraph(module: str) -> str:
    import importlib

    doc = importlib.import_module(module).__doc__ or ""
    return doc.split("\n\n")[0]


def _option(err: Any, options: dict[str, str]) -> str:
    """The message of a RadError, prefixed with the option its ``arg`` names when it names one."""
    arg = getattr(err, "arg", None) or ""
    option = options.get(arg) or (arg if arg.startswith("--") and " " not in arg else None)
    return f"argument {option}: {err}" if option else str(err)


class _Notes:
    """While a command runs, its warnings (a PPO total rounded up to whole rollouts, a resumed run's new
    total) print as ``warning: <message>`` lines on stderr instead of Python's ``file:line: Category`` form.
    Only the format changes: filters and ``warnings.catch_warnings(record=True)`` see them as before."""

    def __enter__(self) -> "_Notes":
        import warnings

        self._format = warnings.formatwarning

        def format(message: Any, category: Any, filename: str, lineno: int, line: Any = None) -> str:
            return f"warning: {message}\n"

        warnings.formatwarning = format
        return self

    def __exit__(self, *exc: Any) -> None:
        import warnings

        warnings.formatwarning = self._format


def _not_for(parser: argparse.ArgumentParser, given: list[tuple[str, bool]], users: str, what: str) -> None:
    """``parser.error`` for the first option in ``given`` that was passed although only ``users`` read it."""
    for flag, passed in given:
        if passed:
            parser.error(f"argument {flag}: applies to {users}, not {what}: drop it")


# -- rad train ------------------------------------------------------------------------

#: ``err.arg`` → the ``rad train`` option named in the message.
_TRAIN_OPTIONS = {
    "algo": "--algo", "env": "--env", "env_id": "--env", "timesteps": "--timesteps", "seed": "--seed", "out": "--out",
    "resume": "--resume", "recipe": "--recipe", "set": "--set", "checkpoint_freq": "--checkpoint-freq",
    "checkpoint-freq": "--checkpoint-freq", "value-model": "--value-model", "regret-model": "--regret-model",
    "value_model": "--value-model", "regret_model": "--regret-model",
}  # fmt: skip


def _train_parser() -> argparse.ArgumentParser:
    from rad_wrappers.train import ALGOS

    p = argparse.ArgumentParser(prog="rad train", description=_first_paragraph("rad_wrappers.train"))
    p.add_argument("--algo", required=True, choices=ALGOS, help="the algorithm")
    p.add_argument("--env", required=True, help="a gymnasium env id (highway-env, MuJoCo, ALE/..., dm_control/..., classic control, rad/...)")
    p.add_argument("--timesteps", type=_int_at_least(1, "timesteps"), default=None,
                   help="total env steps (required; not for rad-drn-util, which trains for the recipe's n_episodes episodes)")  # fmt: skip
    p.add_argument("--seed", type=_int_at_least(0, "seed"), default=0, help="seed of the model, the envs and the neighbourhoods")
    p.add_argument("--out", required=True, help="run directory (config, checkpoints, tensorboard logs, final model)")
    p.add_argument("--resume", action="store_true", help="continue the run in --out (started with the same options) from its newest checkpoint")
    p.add_argument("--recipe", help="a YAML recipe instead of agents/<family>.yaml")
    p.add_argument("--set", action="append", default=[], metavar="KEY=VALUE", help="override a recipe entry, e.g. kwargs.learning_rate=1e-4")
    p.add_argument("--checkpoint-freq", type=_int_at_least(1, "checkpoint-freq"), default=None, help="steps between checkpoints (default: 10000)")
    p.add_argument("--value-model", help="rad-drn-util: the trained DQN (final.zip)")
    p.add_argument("--regret-model", help="rad-drn-util: the trained RAD-DRN (final.zip)")
    p.add_argument("--no-progress", action="store_true", help="no progress bar")
    return p


def _saved(path: pathlib.Path) -> dict[str, Any]:
    """The JSON object in ``path``, or ``{}`` when there is none (the command's own checks say why)."""
    try:
        data = json.loads(path.read_text())
    except (OSError, ValueError):
        return {}
    return data if isinstance(data, dict) else {}


def _train(argv: list[str] | None) -> int:
    import gymnasium as gym

    from rad_wrappers.error import RadError
    from rad_wrappers.train import TrainConfig, interrupted_message, load_recipe, train

    parser = _train_parser()
    args = parser.parse_args(argv)
    if args.algo == "rad-drn-util":
        _not_for(parser, [("--timesteps", args.timesteps is not None)], "every algorithm but rad-drn-util",
                 "--algo rad-drn-util (it trains for the recipe's n_episodes episodes: --set n_episodes=N)")  # fmt: skip
        _not_for(parser, [("--checkpoint-freq", args.checkpoint_freq is not None)], "every algorithm but rad-drn-util",
                 "--algo rad-drn-util (it keeps no checkpoints)")  # fmt: skip
    else:
        if args.timesteps is None:
            parser.error("argument --timesteps: --algo " + args.algo + " needs --timesteps N (total env steps)")
        _not_for(parser, [("--value-model", args.value_model is not None), ("--regret-model", args.regret_model is not None)],
                 "--algo rad-drn-util", f"--algo {args.algo}")  # fmt: skip
    for item in args.set:
        if item.split("=", 1)[0].strip().split(".")[0] == "timesteps":
            parser.error("argument --set: timesteps is the rad bench budget table, which rad train does not read: "
                         "pass --timesteps N (rad-drn-util: --set n_episodes=N)")  # fmt: skip
    freq = args.checkpoint_freq
    if freq is None:  # 10 000, or on --resume the run's own
        freq = _saved(pathlib.Path(args.out) / "config.json").get("checkpoint_freq", 10_000) if args.resume else 10_000
    try:
        with _Notes():
            recipe = load_recipe(args.env, args.algo, args.recipe, args.set)
            cfg = TrainConfig(args.algo, args.env, args.timesteps or 0, args.seed, args.out, recipe, freq, args.value_model, args.regret_model)
            summary = train(cfg, resume=args.resume, progress=not args.no_progress)
    except RadError as err:
        parser.error(_option(err, _TRAIN_OPTIONS))
    except KeyboardInterrupt as interrupt:
        print(f"\ninterrupted: {interrupted_message(pathlib.Path(args.out) / 'checkpoints', interrupt)}", file=sys.stderr)
        raise SystemExit(130) from None
    except gym.error.Error as e:
        parser.error(f"argument --env: {args.env}: {e}")
    print(json.dumps(summary, indent=2))
    return 0


# -- rad eval -------------------------------------------------------------------------

#: ``err.arg`` of a RadError → the ``rad eval`` option to name in the message.
_EVAL_OPTIONS = {
    "model": "--model", "algo": "--algo", "env_id": "--env", "env": "--env", "attack": "--attack", "eps": "--eps",
    "episodes": "--episodes", "seed": "--seed", "t_adv": "--t-adv", "norm": "--norm", "vec_normalize": "--vec-normalize",
    "adversary": "--adversary", "adversary_algo": "--adversary-algo", "mode": "--adversary-mode", "path": "--adversary",
    "beta": "--beta", "fraction": "--budget", "budget": "--budget", "m": "--m", "n": "--n", "delta": "--delta",
    "max_sequences": "--max-sequences", "damage": "--damage", "steps": "--steps", "sgld_noise": "--sgld-noise",
    "victim": "--model", "repeat": "--repeat", "out": "--out",
}  # fmt: skip

#: ``rad eval``'s attack options (their ``args`` names) → the attacks that read them. Any of them given
#: with another ``--attack`` would do nothing, so it is an error naming the option and its attacks.
_ATTACK_OPTIONS = {
    "eps": ("random", "fgsm", "pgd", "mad", "policy", "timed", "critical"),
    "norm": ("random", "fgsm", "pgd", "mad", "policy", "timed", "critical"),
    "t_adv": ("random", "fgsm", "pgd", "mad", "policy"),
    "steps": ("pgd", "mad", "timed", "critical"),
    "sgld_noise": ("mad",),
    "objective": ("fgsm", "pgd"),
    "adversary": ("policy",), "adversary_algo": ("policy",), "adversary_mode": ("policy",),
    "beta": ("timed",), "budget": ("timed",),
    "m": ("critical",), "n": ("critical",), "delta": ("critical",), "max_sequences": ("critical",), "damage": ("critical",),
}  # fmt: skip


def _eval_parser() -> argparse.ArgumentParser:
    from rad_wrappers.evaluate import ATTACKS
    from rad_wrappers.harness import algorithms, canonical

    algos = sorted(algorithms())
    p = argparse.ArgumentParser(
        prog="rad eval",
        description="Evaluate a trained SB3 agent under an observation attack (the paper's testing protocol).",
        epilog="Writes <out>/<env>_<algo>_<attack>_eps<eps>_tadv<t>_seed<seed>.json and .csv. See docs/eval.md.",
    )
    p.add_argument("--model", required=True, help="the .zip written by model.save")
    p.add_argument("--algo", required=True, type=canonical, choices=algos, help="the algorithm that saved it")
    p.add_argument("--env", required=True, dest="env_id", help="Gymnasium env id, e.g. CartPole-v1, Hopper-v5, highway-fast-v0")
    p.add_argument("--attack", default="none", choices=ATTACKS, help="the attack (default: none)")
    p.add_argument("--eps", type=_eps, default=None, help="radius in the policy's input space; fractions like 3/255 work (default: 3/255; policy: the adversary's)")
    p.add_argument("--norm", default=None, choices=("linf", "l2"), help="the ball's norm (default: linf)")
    p.add_argument("--episodes", type=_int_at_least(1, "episodes"), default=50, help="episodes (default: 50)")
    p.add_argument("--seed", type=_int_at_least(0, "seed"), default=0, help="episode i is reset with seed+i; also seeds the attack (default: 0)")
    p.add_argument("--repeat", type=_int_at_least(0, "repeat"), default=0,
                   help="repeat r of the same seeds: the attack's draws from (seed, r), the attacked phase shifted by r (default: 0)")  # fmt: skip
    p.add_argument("--t-adv", type=_int_at_least(1, "t-adv"), default=None,
                   help="random/fgsm/pgd/mad/policy: attack every t-adv steps (default: 2 highway, 5 Atari, else 1)")  # fmt: skip
    p.add_argument("--out", default=None, help="folder for the JSON and CSV results (default: write none)")
    p.add_argument("--vec-normalize", default=None,
                   help="the VecNormalize .pkl the model was trained under (eps is then in normalised units; "
                   "default: the vecnormalize.pkl of the model's rad train run, when it has one)")  # fmt: skip
    p.add_argument("--steps", type=_int_at_least(1, "steps"), default=None, help="pgd/mad/timed/critical: gradient steps (default: 10)")
    p.add_argument("--sgld-noise", type=_number("sgld-noise", low=0.0), default=None, help="mad: SGLD noise β (default: 1)")
    p.add_argument("--objective", choices=("auto", "action", "critic"), default=None, help="pgd/fgsm on continuous actions: what to maximise")
    g = p.add_argument_group("policy attack")
    g.add_argument("--adversary", default=None, help="the adversary's .zip")
    g.add_argument("--adversary-algo", type=canonical, choices=algos, default=None, help="its algorithm (default: its adversary.json's, else dqn)")
    g.add_argument(
        "--adversary-mode",
        choices=("auto", "neighbourhood", "continuous", "director", "index", "delta"),
        default=None,
        help="neighbourhood (alias index): pick a neighbour; continuous (alias delta): a bounded shift; director: PA-AD "
        "(default auto: its adversary.json's, else by its action space)",
    )
    g = p.add_argument_group("timed attack (Lin et al. 2017): give at most one of --beta, --budget")
    g.add_argument("--beta", type=_number("beta"), default=None, help="attack where the victim's preference >= beta")
    g.add_argument("--budget", type=_number("budget", 0.0, 1.0), default=None, help="attack the top share of steps by preference (default: 0.25)")
    g = p.add_argument_group("critical point attack (Sun et al. 2020)")
    g.add_argument("--m", type=_int_at_least(1, "m"), default=None, help="planning horizon (default: 10)")
    g.add_argument("--n", type=_int_at_least(1, "n"), default=None, help="forced steps (default: 2)")
    g.add_argument("--delta", type=_number("delta"), default=None, help="damage threshold Δ (default: 0)")
    g.add_argument("--max-sequences", type=_int_at_least(1, "max-sequences"), default=None, help="forced sequences per plan (default: 64)")
    g.add_argument(
        "--damage",
        choices=("auto", "return", "value", "termination"),
        default=None,
        help="damage metric: auto (termination first, then the victim's bootstrapped value loss, or the return lost), "
        "return (the return lost over m steps), value, termination (default: auto)",
    )
    p.add_argument("--no-progress", action="store_true", help="hide the progress bar")
    return p


def _run_vec_normalize(model: str) -> str | None:
    """The ``vecnormalize.pkl`` of the ``rad train`` run ``model`` belongs to (its ``config.json`` beside it), or ``None``."""
    from rad_wrappers.harness.runs import _run_dir, vec_normalize_path

    p = pathlib.Path(model)
    if not p.is_file() and pathlib.Path(f"{model}.zip").is_file():
        p = pathlib.Path(f"{model}.zip")
    if not p.is_file() or not (_run_dir(p) / "config.json").is_file():
        return None
    return vec_normalize_path(p)


def _eval(argv: list[str] | None) -> int:
    from rad_wrappers.error import RadError
    from rad_wrappers.evaluate import ATTACKS, EvalProtocol, load_model, run_protocol

    from rad_wrappers._io import check_output_dir

    parser = _eval_parser()
    args = parser.parse_args(argv)
    for key, users in _ATTACK_OPTIONS.items():
        if getattr(args, key) is not None and args.attack not in users:
            flag = "--" + key.replace("_", "-")
            which = "every --attack but none" if "none" not in users and len(users) == len(ATTACKS) - 1 else f"--attack {'/'.join(users)}"
            parser.error(f"argument {flag}: applies to {which}, not {args.attack}: drop it or pick one of those attacks")
    if args.beta is not None and args.budget is not None:
        parser.error("argument --budget: give at most one of --beta and --budget")
    if args.attack == "policy" and args.adversary is None:
        parser.error("argument --adversary: --attack policy needs a trained adversary: pass --adversary PATH --adversary-algo ALGO")
    if args.out is not None:
        try:
            check_output_dir(args.out, "out")  # before the evaluation, not after it
        except RadError as err:
            parser.error(_option(err, _EVAL_OPTIONS))
    attack_kwargs = {key: getattr(args, key) for key in ("steps", "sgld_noise", "objective") if getattr(args, key) is not None}
    vec_normalize = args.vec_normalize
    if vec_normalize is None:
        vec_normalize = _run_vec_normalize(args.model)
        if vec_normalize is not None:
            print(f"note: using the run's VecNormalize statistics {vec_normalize} (pass --vec-normalize to choose others)", file=sys.stderr)
    try:
        protocol = EvalProtocol(
            args.env_id, attack=args.attack, eps=args.eps, norm=args.norm or "linf", episodes=args.episodes, seed=args.seed, repeat=args.repeat,
            t_adv=args.t_adv, attack_kwargs=attack_kwargs, beta=args.beta, budget=args.budget, m=args.m, n=args.n, delta=args.delta,
            max_sequences=args.max_sequences, damage=args.damage, adversary_algo=args.adversary_algo, adversary_mode=args.adversary_mode or "auto",
        )  # fmt: skip
        model = load_model(args.model, args.algo)
        with _Notes():
            result = run_protocol(model, protocol, vec_normalize=vec_normalize, adversary=args.adversary, progress=not args.no_progress, algo=args.algo)
    except RadError as err:
        parser.error(_option(err, _EVAL_OPTIONS))
    print(result.format_summary())
    if args.out is not None:
        try:
            paths = result.write(args.out)
        except OSError as err:  # the folder was checked first; it went away or filled up since
            print(f"rad eval: error: argument --out: could not write the results into {args.out} ({err})", file=sys.stderr)
            return 1
        print(f"wrote {paths['json']} and {paths['csv']}")
    return 0


# -- rad attack-train -------------------------------------------------------------------

#: ``err.arg`` → the ``rad attack-train`` option named in the message.
_ATTACK_TRAIN_OPTIONS = {
    "victim": "--victim", "victim_algo": "--victim-algo", "algo": "--algo", "env": "--env", "env_id": "--env",
    "kind": "--kind", "eps": "--eps", "timesteps": "--timesteps", "seed": "--seed", "out": "--out", "recipe": "--recipe",
    "set": "--set", "vec_normalize": "--vec-normalize", "checkpoint_freq": "--checkpoint-freq", "resume": "--resume",
}  # fmt: skip


def _attack_train_parser() -> argparse.ArgumentParser:
    from rad_wrappers.attack_train import ALGOS, KINDS

    p = argparse.ArgumentParser(prog="rad attack-train", description=_first_paragraph("rad_wrappers.attack_train"))
    p.add_argument("--victim", required=True, help="the victim's .zip (e.g. the final.zip of a rad train run)")
    p.add_argument("--victim-algo", help="the algorithm that saved it (default: read from its rad train config.json or the zip)")
    p.add_argument("--algo", choices=ALGOS, help="the adversary's algorithm (default: the recipe's, dqn for neighbourhood, ppo otherwise)")
    p.add_argument("--env", required=True, help="the victim's gymnasium env id")
    p.add_argument("--kind", default="neighbourhood", choices=KINDS, help="neighbourhood (the paper's WC), continuous (SA-PPO), director (PA-AD)")
    p.add_argument("--eps", type=_eps, default=None, help="attack radius in the victim's policy space (default: 1.2 x the victim's training eps)")
    p.add_argument("--timesteps", type=_int_at_least(1, "timesteps"), default=None, help="adversary env steps (default: the recipe's)")
    p.add_argument("--seed", type=_int_at_least(0, "seed"), default=0, help="seed of the adversary, its envs and its neighbourhoods")
    p.add_argument("--out", required=True, help="run directory")
    p.add_argument("--resume", action="store_true", help="continue the run in --out (the same options) from its newest checkpoint")
    p.add_argument("--vec-normalize", help="the VecNormalize .pkl the victim was trained under (default: its rad train run's vecnormalize.pkl, if any)")
    p.add_argument("--recipe", help="a YAML recipe instead of agents/<family>.yaml")
    p.add_argument("--set", action="append", default=[], metavar="KEY=VALUE", help="override a recipe entry, e.g. kwargs.learning_rate=1e-3")
    p.add_argument("--scan", action="store_true", help="train the recipe's grid of learning rates x seeds and keep the strongest")
    p.add_argument("--checkpoint-freq", type=_int_at_least(1, "checkpoint-freq"), default=10_000, help="steps between checkpoints")
    p.add_argument("--no-progress", action="store_true", help="no progress bar")
    return p


def _attack_train(argv: list[str] | None) -> int:
    import gymnasium as gym

    from rad_wrappers.attack_train import AttackTrainConfig, attack_train, load_adversary_recipe
    from rad_wrappers.error import RadError
    from rad_wrappers.train import interrupted_message

    parser = _attack_train_parser()
    args = parser.parse_args(argv)
    for item in args.set:
        key = item.split("=", 1)[0].strip()
        if key.split(".")[0] == "scan" and not args.scan:
            parser.error(f"argument --set: {key} applies to --scan runs only: add --scan or drop it")
        if key == "timesteps" and args.timesteps is not None:
            parser.error(f"argument --set: {key} and --timesteps both set the adversary's steps: give one")
    try:
        recipe = load_adversary_recipe(args.env, args.kind, args.algo, args.recipe, args.set)
        cfg = AttackTrainConfig(
            victim=args.victim, env=args.env, kind=args.kind, algo=recipe["algo"], victim_algo=args.victim_algo, eps=args.eps,
            timesteps=args.timesteps, seed=args.seed, out=args.out, recipe=recipe, checkpoint_freq=args.checkpoint_freq,
            vec_normalize=args.vec_normalize, scan=args.scan,
        )  # fmt: skip
        with _Notes():
            summary = attack_train(cfg, resume=args.resume, progress=not args.no_progress)
    except RadError as err:
        parser.error(_option(err, _ATTACK_TRAIN_OPTIONS))
    except KeyboardInterrupt as interrupt:
        print(f"\ninterrupted: {interrupted_message(pathlib.Path(args.out) / 'checkpoints', interrupt)}", file=sys.stderr)
        raise SystemExit(130) from None
    except gym.error.Error as e:
        parser.error(f"argument --env: {args.env}: {e}")
    print(json.dumps(summary, indent=2))
    return 0


# -- rad cht ----------------------------------------------------------------------------

#: ``err.arg`` → the ``rad cht`` option named in the message.
_CHT_OPTIONS = {
    "env": "--env", "env_id": "--env", "agent": "--agent", "levels": "--levels", "out": "--out", "eps": "--eps",
    "kind": "--kind", "agent_timesteps": "--agent-timesteps", "agent-timesteps": "--agent-timesteps",
    "adversary_timesteps": "--adversary-timesteps", "adversary-timesteps": "--adversary-timesteps",
    "episodes": "--episodes", "seed": "--seed", "set": "--set", "adversary-set": "--adversary-set", "algo": "--agent",
}  # fmt: skip


def _cht_parser() -> argparse.ArgumentParser:
    from rad_wrappers.sb3.cht import AGENTS, KINDS

    p = argparse.ArgumentParser(prog="rad cht", description=_first_paragraph("rad_wrappers.cht"))
    p.add_argument("--env", required=True, help="a gymnasium env id (rad/..., classic control, highway-env, MuJoCo)")
    p.add_argument("--agent", required=True, choices=AGENTS, help="the agent of every level")
    p.add_argument("--levels", type=_int_at_least(1, "levels"), required=True, help="L >= 1: train agent and adversary levels 1..L")
    p.add_argument("--out", required=True, help="run directory; the same --out again resumes")
    p.add_argument("--eps", type=_eps, default=None, help="perturbation radius (default: the env's design_eps, else the recipe's ccer.eps)")
    p.add_argument("--kind", choices=KINDS, default=None, help="adversary kind (default: neighbourhood for rad-drn, continuous for rad-ppo)")
    p.add_argument("--agent-timesteps", type=_int_at_least(1, "agent-timesteps"), default=50_000, help="training steps of each agent level")
    p.add_argument("--adversary-timesteps", type=_int_at_least(1, "adversary-timesteps"), default=None,
                   help="training steps of each adversary level (default: the recipe's)")  # fmt: skip
    p.add_argument("--episodes", type=_int_at_least(1, "episodes"), default=10, help="seeded episodes per cross-play cell")
    p.add_argument("--seed", type=_int_at_least(0, "seed"), default=0, help="the run's seed (each piece derives its own)")
    p.add_argument("--set", action="append", default=[], metavar="KEY=VALUE", help="override an agent recipe entry, e.g. kwargs.n_steps=512")
    p.add_argument("--adversary-set", action="append", default=[], metavar="KEY=VALUE",
                   help="override an adversary recipe entry, e.g. kwargs.learning_rate=1e-3")  # fmt: skip
    p.add_argument("--threads", type=_int_at_least(1, "threads"), default=1, help="torch CPU threads (1: bit-reproducible resumes; the default)")
    p.add_argument("--no-progress", action="store_true", help="no progress bars")
    return p


def _cht(argv: list[str] | None) -> int:
    import gymnasium as gym

    from rad_wrappers._io import check_output_dir
    from rad_wrappers.error import RadError

    parser = _cht_parser()
    args = parser.parse_args(argv)
    for item in args.adversary_set:
        key = item.split("=", 1)[0].strip()
        if key.split(".")[0] == "scan":
            parser.error(f"argument --adversary-set: {key}: rad cht trains one adversary per level and runs no scan: drop it")
        if key == "timesteps" and args.adversary_timesteps is not None:
            parser.error(f"argument --adversary-set: {key} and --adversary-timesteps both set the adversary's steps: give one")
    try:
        check_output_dir(args.out, "out")
    except RadError as err:
        parser.error(_option(err, _CHT_OPTIONS))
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
        parser.error(_option(err, _CHT_OPTIONS))
    except KeyboardInterrupt:
        done = _saved(pathlib.Path(args.out) / "state.json").get("done") or []
        if done:
            what = f"the finished pieces ({', '.join(map(str, done))}) are saved in {args.out}; run the same command again to resume at the next one"
        else:
            what = f"no piece had finished, so nothing was saved; the same command starts {args.out} from the first level"
        print(f"\ninterrupted: {what}", file=sys.stderr)
        raise SystemExit(130) from None
    except gym.error.Error as e:
        parser.error(f"argument --env: {args.env}: {e}")
    print(open(summary["files"]["md"], encoding="utf-8").read(), end="")
    print(json.dumps({"final_agent": summary["final_agent"], "files": summary["files"], "trained": summary["trained"]}, indent=2))
    return 0


# -- rad demo ---------------------------------------------------------------------------


def _demo_parser() -> argparse.ArgumentParser:
    from rad_wrappers.demo import DEFAULT_ENVS

    p = argparse.ArgumentParser(prog="rad demo", description=_first_paragraph("rad_wrappers.demo").splitlines()[0])
    p.add_argument("--envs", nargs="+", default=list(DEFAULT_ENVS), help="env ids")
    p.add_argument("--episodes", type=_int_at_least(1, "episodes"), default=3, help="episodes per env")
    p.add_argument("--eps", type=_eps, default=3 / 255, help="neighbourhood radius, e.g. 3/255")
    p.add_argument("--k", type=_int_at_least(1, "k"), default=10, help="neighbours per step")
    p.add_argument("--seed", type=_int_at_least(0, "seed"), default=0, help="seed of envs, actions and neighbourhoods")
    return p


def _demo(argv: list[str] | None) -> int:
    from rad_wrappers.demo import run_demo

    args = _demo_parser().parse_args(argv)
    run_demo(args.envs, episodes=args.episodes, eps=args.eps, k=args.k, seed=args.seed)
    return 0


# -- rad bench --------------------------------------------------------------------------


def _bench_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(
        prog="rad bench",
        description="The paper's protocol as one command: train the methods, attack them, write the tables and curves "
        "(no flags: the demo suite).",
        epilog="The micro-benchmarks of docs/benchmarks.md are `python -m rad_wrappers.bench`.",
    )
    p.add_argument("--suite", default="demo", help="demo (default), highway, mujoco, atari, dmc, classic or all")
    p.add_argument("--envs", type=_names, nargs="+", default=None, help="env ids, space- or comma-separated (default: the suite's)")
    p.add_argument("--methods", type=_names, nargs="+", default=None, help="methods (default: all, each where its action space allows; the demo suite: dqn rad-drn rad-drn-util)")
    p.add_argument("--attacks", type=_names, nargs="+", default=None, help="attacks (default: all)")
    p.add_argument("--budget", default="small", help="smoke, small (default) or paper")
    p.add_argument("--workers", type=_int_at_least(1, "workers"), default=None, help="cells run in this many processes (default: 1; not with --ray)")
    p.add_argument("--ray", default=None, metavar="ADDRESS", help="run the cells as Ray tasks on the cluster at ADDRESS ('local': a local ray.init())")
    p.add_argument("--out", default="runs/bench", help="output directory; models and adversaries in it are reused (default: runs/bench)")
    p.add_argument("--seed", type=_int_at_least(0, "seed"), default=0, help="the bench's seed (default: 0)")
    p.add_argument("--no-progress", action="store_true", help="no progress bar")
    return p


def bench_args(argv: list[str] | None) -> Any:
    """The :class:`rad_wrappers.suite.BenchArgs` of a ``rad bench`` command line."""
    from rad_wrappers.suite import BenchArgs

    args = _bench_parser().parse_args(argv)

    def tup(value: list[list[str]] | None) -> tuple[str, ...] | None:
        return None if value is None else tuple(name for names in value for name in names)

    return BenchArgs(
        suite=args.suite, envs=tup(args.envs), methods=tup(args.methods), attacks=tup(args.attacks), budget=args.budget,
        workers=1 if args.workers is None else args.workers, ray=args.ray, out=args.out, seed=args.seed, progress=not args.no_progress,
    )  # fmt: skip


def _bench(argv: list[str] | None) -> int:
    from rad_wrappers.error import RadError

    parser = _bench_parser()
    try:
        from rad_wrappers.suite import run_bench
    except ImportError as err:
        parser.error(f"rad bench needs rad_wrappers.suite ({err})")
    args = bench_args(argv)
    try:
        summary = run_bench(args)
    except RadError as err:
        flag = {"progress": "--no-progress"}.get(err.arg or "", "--" + (err.arg or "").replace("_", "-"))
        parser.error(f"argument {flag}: {err}" if err.arg else str(err))
    except KeyboardInterrupt:
        from rad_wrappers.suite.cells import DONE

        done = sum(1 for _ in (pathlib.Path(args.out) / "cells").glob(f"*/*/{DONE}"))
        if done:
            print(f"\ninterrupted: {done} finished cells are saved in {args.out}/cells; run the same command again to resume", file=sys.stderr)
        else:
            print(f"\ninterrupted: no cell had finished, so nothing was saved in {args.out}", file=sys.stderr)
        raise SystemExit(130) from None
    files = summary.get("files") if isinstance(summary, dict) else None
    if files:
        print(json.dumps({"files": files}, indent=2, default=str))
    return 0


# -- dispatch ---------------------------------------------------------------------------

_PARSERS: dict[str, Callable[[], argparse.ArgumentParser]] = {
    "bench": _bench_parser,
    "eval": _eval_parser,
    "train": _train_parser,
    "attack-train": _attack_train_parser,
    "cht": _cht_parser,
    "demo": _demo_parser,
}
_RUNNERS: dict[str, Callable[[list[str] | None], int]] = {
    "bench": _bench,
    "eval": _eval,
    "train": _train,
    "attack-train": _attack_train,
    "cht": _cht,
    "demo": _demo,
}


def build_parser(command: str) -> argparse.ArgumentParser:
    """The argument parser of ``rad <command>`` (one of :data:`COMMANDS`)."""
    if command not in _PARSERS:
        raise KeyError(f"unknown rad command {command!r}: choose one of {', '.join(COMMANDS)}")
    return _PARSERS[command]()


def run(command: str, argv: list[str] | None = None) -> int:
    """Runs ``rad <command> <argv>``; returns the exit status (bad input exits with status 2, naming the option)."""
    if command not in _RUNNERS:
        raise KeyError(f"unknown rad command {command!r}: choose one of {', '.join(COMMANDS)}")
    return _RUNNERS[command](argv)


def main(argv: list[str] | None = None) -> int:
    """Entry point of ``rad``; returns the exit status."""
    argv = list(sys.argv[1:] if argv is None else argv)
    parser = argparse.ArgumentParser(prog="rad", description="Regret-based defense for Gymnasium agents.", epilog=__doc__.split("\n\n")[1])
    parser.formatter_class = argparse.RawDescriptionHelpFormatter
    parser.add_argument("command", choices=COMMANDS, help="what to run; `rad COMMAND --help` for its options")
    if not argv or argv[0] in ("-h", "--help"):
        parser.print_help()
        return 0 if argv else 2
    args, _ = parser.parse_known_args(argv[:1])
    return run(args.command, argv[1:])


if __name__ == "__main__":
    sys.exit(main())
