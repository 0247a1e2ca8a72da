"""``rad attack-train``: train a learned adversary against a frozen victim, with resume and a scan.

    rad attack-train --victim runs/cartpole/final.zip --env CartPole-v1 --kind neighbourhood --out runs/adv

The adversary is an SB3 DQN or PPO trained on :class:`~rad_wrappers.adversary.AdversaryEnv`: it
observes the true observation, perturbs what the victim sees inside the ``eps``-ball of the
victim's policy space and is rewarded with the negative of the victim's reward. Its defaults come
from the ``adversary-<kind>`` section of the recipe (``agents/<family>.yaml``, or ``--recipe``);
``--set key=value`` overrides an entry of the resolved section (``--set kwargs.learning_rate=1e-3``,
``--set env.k=20``, ``--set scan.seeds=[0,1,2]``). The run directory holds, as ``rad train``'s:

- ``config.json``: the resolved configuration (written first; ``--resume`` checks it against the command);
- ``checkpoints/step_<N>.zip`` (+ ``replay_<N>.pkl`` for DQN), written atomically; ``tb/``: tensorboard logs;
- ``final.zip``: the adversary; ``adversary.json``: what :meth:`PolicyAttack.load` needs to rebuild
  the perturbation map (:meth:`AdversaryEnv.describe` + ``"algo"`` + the victim); ``summary.json``.

``--scan`` trains the recipe's grid of learning rates × seeds into ``DIR/scan/<lr>-s<seed>/``,
evaluates each member against the victim with ``rad eval``'s protocol and keeps the strongest
(lowest victim return) as ``DIR/final.zip`` + ``adversary.json``; ``DIR/scan.json`` and
``DIR/scan.csv`` list every member. Finished members are not trained again.
"""

from __future__ import annotations

import csv
import io
import json
import os
import pathlib
import shutil
import sys
import zipfile
from dataclasses import asdict, dataclass
from typing import Any, Callable, cast

import gymnasium as gym
import numpy as np
import yaml
from stable_baselines3.common.base_class import BaseAlgorithm
from stable_baselines3.common.callbacks import BaseCallback, CallbackList
from stable_baselines3.common.monitor import Monitor
from stable_baselines3.common.off_policy_algorithm import OffPolicyAlgorithm
from stable_baselines3.common.vec_env import DummyVecEnv, VecEnv, VecNormalize

from rad_wrappers._io import atomic_write, atomic_write_json, atomic_write_text, check_output_dir
from rad_wrappers.adversary import AdversaryEnv, write_description
from rad_wrappers.attacks.base import derive_seed
from rad_wrappers.error import InvalidArgumentError, SpaceNotSupportedError, UnknownChoiceError
from rad_wrappers.harness import algo_class, algorithms, env_family, model_kwargs
from rad_wrappers.harness.runs import vec_normalize_path
from rad_wrappers.train import (
    AGENTS_DIR, Checkpoints, Progress, _check_kwarg, _checkpoints, algo_kwargs, apply_overrides, parse_override, steps_to_train,
    load_checkpoint,
)  # fmt: skip
from rad_wrappers.validation import check_int, check_real

__all__ = ["AttackTrainConfig", "attack_train", "attack_scan", "load_adversary_recipe", "infer_victim_algo", "main", "ALGOS", "KINDS"]

ALGOS = ("dqn", "ppo")
KINDS = ("neighbourhood", "continuous", "director")
#: The recipe's ``env`` entries that are AdversaryEnv arguments.
ENV_KEYS = ("radius_scale", "norm", "k", "sample_mode", "director_steps")
#: Options that may differ between a run and its ``--resume``.
_RESUMABLE = ("timesteps", "out", "checkpoint_freq")
#: The resolved recipe's entries a ``--set`` may write (``algo`` is ``--algo``'s).
RECIPE_KEYS = ("policy", "kwargs", "n_envs", "timesteps", "env", "scan", "normalize_reward")
#: The ``env`` entries each kind reads (the others would be stored and ignored).
KIND_ENV_KEYS = {
    "neighbourhood": ("radius_scale", "norm", "k", "sample_mode"),
    "continuous": ("radius_scale", "norm"),
    "director": ("radius_scale", "norm", "director_steps"),
}
#: The ``scan`` entries (read with ``--scan`` only).
SCAN_KEYS = ("learning_rates", "seeds", "episodes", "eval_seed", "t_adv")


def check_adversary_overrides(kind: str, algo: str, overrides: list[str] | None) -> None:
    """Refuses a ``--set`` that ``rad attack-train`` would store and never read: an unknown entry, an ``env``
    entry the kind does not read, ``n_envs`` for a DQN, a ``kwargs`` key the adversary's class does not take."""
    for item in overrides or []:
        parts, value = parse_override(item)
        top, key = parts[0], ".".join(parts)
        if top == "algo":
            raise InvalidArgumentError(f"--set {key}: the adversary's algorithm is --algo {{dqn,ppo}}", "set")
        if top not in RECIPE_KEYS:
            raise InvalidArgumentError(
                f"--set {key}: {top!r} is not an adversary recipe entry; they are {', '.join(RECIPE_KEYS)} (e.g. --set kwargs.learning_rate=1e-3)",
                "set",
            )
        if top == "n_envs" and algo != "ppo":
            raise InvalidArgumentError(f"--set {key}: n_envs applies to --algo ppo, not {algo} (a DQN adversary trains on one env)", "set")
        if top == "env" and (len(parts) != 2 or parts[1] not in KIND_ENV_KEYS[kind]):
            raise InvalidArgumentError(f"--set {key}: --kind {kind} reads the env entries {', '.join(KIND_ENV_KEYS[kind])}", "set")
        if top == "scan" and (len(parts) != 2 or parts[1] not in SCAN_KEYS):
            raise InvalidArgumentError(f"--set {key}: the scan entries are {', '.join(SCAN_KEYS)} (with --scan)", "set")
        if top == "kwargs" and len(parts) >= 2:
            accepted = algo_kwargs(algo)
            if parts[1] not in accepted:
                name = algo_class(algo).__name__
                raise InvalidArgumentError(f"--set {key}: {name} has no argument {parts[1]!r}; its kwargs are {', '.join(sorted(accepted))}", "set")
            if len(parts) == 2:
                _check_kwarg(algo, parts[1], accepted[parts[1]], value)
        if top in ("n_envs", "timesteps") and len(parts) == 1:
            check_int(value, f"--set {top}", 1)


# -- recipes ----------------------------------------------------------------------


def load_adversary_recipe(env_id: str, kind: str, algo: str | None = None, path: str | None = None, overrides: list[str] | None = None) -> dict[str, Any]:
    """The resolved ``adversary-<kind>`` recipe for ``env_id``: ``algo``, ``policy``, ``kwargs``, ``n_envs``,
    ``timesteps``, ``env`` (AdversaryEnv options) and ``scan`` (the grid), then the ``--set`` overrides.

    ``algo`` ``None`` takes the section's default algorithm.

    Example:
        >>> r = load_adversary_recipe("highway-fast-v0", "neighbourhood")
        >>> r["algo"], r["kwargs"]["learning_rate"], r["timesteps"], r["env"]["radius_scale"]
        ('dqn', 0.05, 10000, 1.2)
    """
    if kind not in KINDS:
        raise UnknownChoiceError(f"unknown --kind {kind!r}: choose one of {KINDS}", "kind")
    file = pathlib.Path(path) if path else AGENTS_DIR / f"{env_family(env_id)}.yaml"
    if not file.is_file():
        raise InvalidArgumentError(f"--recipe {file} does not exist: pass a YAML recipe (see agents/)", "recipe")
    data = yaml.safe_load(file.read_text()) or {}
    name = f"adversary-{kind}"
    if name not in data:
        have = sorted(k for k in data if str(k).startswith("adversary-"))
        raise InvalidArgumentError(f"the recipe {file.name} has no {name} section (it has {have}): add one or pass --recipe", "kind")
    section = dict(data[name])
    algo = algo or section.get("algo")
    if algo not in ALGOS:
        raise UnknownChoiceError(f"unknown --algo {algo!r}: the adversary is one of {ALGOS}", "algo")
    if algo == "dqn" and kind != "neighbourhood":
        raise InvalidArgumentError(
            f"--algo dqn cannot drive --kind {kind}: its actions are continuous (a Box); use --algo ppo, or --kind neighbourhood for a DQN",
            "kind",
        )
    if algo not in section:
        raise InvalidArgumentError(f"the {name} section of {file.name} has no {algo} entry: pass another --algo or add one", "algo")
    algo_section = dict(section[algo] or {})
    recipe: dict[str, Any] = {
        "algo": algo,
        "policy": algo_section.pop("policy", "MlpPolicy"),
        "n_envs": int(algo_section.pop("n_envs", 1)),
        "kwargs": dict(algo_section.pop("kwargs", {}) or {}),
        "timesteps": int(section.get("timesteps", 10_000)),
        "env": dict(section.get("env", {}) or {}),
        "scan": dict(section.get("scan", {}) or {}),
        **algo_section,
    }
    check_adversary_overrides(kind, algo, overrides)
    recipe = apply_overrides(recipe, overrides)
    unknown = sorted(set(recipe["env"]) - set(ENV_KEYS))
    if unknown:
        raise InvalidArgumentError(f"the recipe's env entries {unknown} are not AdversaryEnv options: use {ENV_KEYS}", "set")
    return recipe


# -- the victim -------------------------------------------------------------------


def _run_dir(victim: pathlib.Path) -> pathlib.Path:
    """The ``rad train`` run directory of a victim zip (``DIR/final.zip`` or ``DIR/checkpoints/step_N.zip``)."""
    parent = victim.resolve().parent
    return parent.parent if parent.name == "checkpoints" else parent


def _victim_run_config(victim: pathlib.Path) -> dict[str, Any] | None:
    cfg = _run_dir(victim) / "config.json"
    if not cfg.is_file():
        return None
    try:
        data = json.loads(cfg.read_text())
    except (OSError, ValueError):
        return None
    return data if isinstance(data, dict) and "algo" in data else None


def infer_victim_algo(path: str) -> str | None:
    """The algorithm that saved the victim at ``path``: from its ``rad train`` ``config.json`` when it has
    one, else from the zip's policy class (``None`` when the zip does not tell, e.g. an unknown class)."""
    p = pathlib.Path(path)
    run = _victim_run_config(p)
    if run is not None:
        return str(run["algo"])
    try:
        data = json.loads(zipfile.ZipFile(p).read("data"))
    except (OSError, KeyError, ValueError, zipfile.BadZipFile):
        return None
    policy = data.get("policy_class", {})
    module = policy.get("__module__", "") if isinstance(policy, dict) else ""
    if module.startswith("rad_wrappers.sb3.drn"):
        return "rad-drn"
    if module.startswith("rad_wrappers.sb3.ppo"):
        return "rad-ppo"
    for algo in ("dqn", "sac", "td3"):
        if module == f"stable_baselines3.{algo}.policies":
            return algo
    if module == "stable_baselines3.common.policies":
        # RadPPO keeps SB3's actor-critic policy; its saved data carries the CCER weight ramp.
        if "clip_range" in data:
            return "rad-ppo" if "ccer_weight_max" in data else "ppo"
        return "a2c"
    return None


def _victim_eps(path: str) -> float | None:
    """The victim's training eps (its ``rad train`` recipe's ``ccer.eps``), or ``None``."""
    run = _victim_run_config(pathlib.Path(path))
    try:
        eps = run["recipe"]["ccer"]["eps"] if run else None
        return None if eps is None else float(eps)
    except (KeyError, TypeError, ValueError):
        return None


def _load_victim(path: str, algo: str) -> Any:
    cls = algo_class(algo, "victim_algo")
    try:
        return cls.load(path, device="cpu")
    except Exception as err:  # SB3 raises KeyError, ValueError, zipfile and pickle errors
        raise InvalidArgumentError(
            f"could not load --victim {path} as {cls.__name__} ({type(err).__name__}: {err}): pass the --victim-algo that saved it",
            "victim_algo",
        ) from None


# -- configuration ----------------------------------------------------------------


@dataclass
class AttackTrainConfig:
    """Everything an adversary run needs; written to ``config.json`` so ``--resume`` rebuilds the same run.

    Attributes:
        victim: the victim's zip; victim_algo: the algorithm that saved it.
        algo: the adversary's algorithm (``dqn`` or ``ppo``); kind: the AdversaryEnv kind.
        env: the env id; eps: the attack radius in the victim's policy space (``None``: the recipe's
            ``radius_scale`` × the victim's training eps, from its ``rad train`` run).
        timesteps, seed, out: the budget, the seed, the run directory.
        recipe: the resolved ``adversary-<kind>`` section (:func:`load_adversary_recipe`); ``None``: the default one.
        vec_normalize: the victim's VecNormalize ``.pkl`` (``None``: the ``vecnormalize.pkl`` of the victim's
            ``rad train`` run when it has one, else none); victim_eps: the victim's training eps (recorded).
    """

    victim: str
    env: str
    kind: str = "neighbourhood"
    algo: str | None = None
    victim_algo: str | None = None
    eps: float | None = None
    timesteps: int | None = None
    seed: int = 0
    out: str = "runs/adversary"
    recipe: dict[str, Any] | None = None
    checkpoint_freq: int = 10_000
    vec_normalize: str | None = None
    victim_eps: float | None = None
    scan: bool = False


def _resolve(cfg: AttackTrainConfig) -> AttackTrainConfig:
    """``cfg`` with every default filled in and every option checked (nothing is trained or built)."""
    if not isinstance(cfg.victim, (str, os.PathLike)) or not os.path.isfile(cfg.victim):
        raise InvalidArgumentError(f"--victim {cfg.victim} is not a file: pass the .zip of a trained agent (e.g. runs/x/final.zip)", "victim")
    victim = os.fspath(cfg.victim)
    inferred = infer_victim_algo(victim)
    victim_algo = cfg.victim_algo or inferred
    if victim_algo is None:
        raise InvalidArgumentError(f"cannot tell which algorithm saved --victim {victim}: pass --victim-algo", "victim_algo")
    if cfg.victim_algo and inferred and cfg.victim_algo != inferred:
        raise InvalidArgumentError(
            f"--victim-algo {cfg.victim_algo} does not match --victim {victim}, which {inferred} saved: pass --victim-algo {inferred}",
            "victim_algo",
        )
    if victim_algo not in algorithms():
        raise UnknownChoiceError(f"unknown --victim-algo {victim_algo!r}: choose one of {sorted(algorithms())}", "victim_algo")
    if cfg.kind not in KINDS:
        raise UnknownChoiceError(f"unknown --kind {cfg.kind!r}: choose one of {KINDS}", "kind")
    if cfg.algo is not None and cfg.algo not in ALGOS:
        raise UnknownChoiceError(f"unknown --algo {cfg.algo!r}: the adversary is one of {ALGOS}", "algo")
    recipe = cfg.recipe if cfg.recipe is not None else load_adversary_recipe(cfg.env, cfg.kind, cfg.algo)
    algo = cfg.algo or recipe["algo"]
    if algo != recipe.get("algo", algo):
        raise InvalidArgumentError(f"--algo {algo} but the recipe given is for {recipe['algo']}: resolve it with load_adversary_recipe", "algo")
    if algo == "dqn" and cfg.kind != "neighbourhood":
        raise InvalidArgumentError(f"--algo dqn cannot drive --kind {cfg.kind} (continuous actions): use --algo ppo", "kind")
    timesteps = check_int(cfg.timesteps if cfg.timesteps is not None else recipe["timesteps"], "timesteps", 1, meaning="adversary env steps")
    check_int(cfg.seed, "seed", 0, maximum=2**32 - 1, meaning="numpy's seeds are 32-bit")
    victim_eps = cfg.victim_eps if cfg.victim_eps is not None else _victim_eps(victim)
    eps = cfg.eps
    if eps is None:
        if victim_eps is None:
            raise InvalidArgumentError(
                f"--eps is needed: --victim {victim} has no rad train config.json to read its training eps from", "eps"
            )
        eps = float(recipe["env"].get("radius_scale", 1.2)) * victim_eps
    eps = check_real(eps, "eps", 0.0, low_open=True, meaning="the attack radius")
    vec_normalize = cfg.vec_normalize
    if vec_normalize is None and _victim_run_config(pathlib.Path(victim)) is not None:
        # A rad train victim trained under VecNormalize: its statistics sit in its run directory.
        vec_normalize = vec_normalize_path(victim)
    if vec_normalize is not None and not os.path.isfile(vec_normalize):
        raise InvalidArgumentError(f"--vec-normalize {vec_normalize} is not a file: pass the .pkl written by VecNormalize.save", "vec_normalize")
    check_int(cfg.checkpoint_freq, "checkpoint_freq", 1, meaning="steps between checkpoints")
    check_output_dir(cfg.out, "out")
    return AttackTrainConfig(
        victim=victim, env=cfg.env, kind=cfg.kind, algo=algo, victim_algo=victim_algo, eps=float(eps), timesteps=timesteps,
        seed=int(cfg.seed), out=os.fspath(cfg.out), recipe=recipe, checkpoint_freq=int(cfg.checkpoint_freq),
        vec_normalize=None if vec_normalize is None else os.fspath(vec_normalize), victim_eps=victim_eps, scan=cfg.scan,
    )  # fmt: skip


def _check_resume(cfg: AttackTrainConfig, out: pathlib.Path, resume: bool) -> None:
    """Refuses to overwrite a run, and to resume one with other options."""
    path = out / "config.json"
    if not path.is_file():
        if resume:
            what = "does not exist" if not out.exists() else "holds no rad attack-train run (no config.json)"
            raise InvalidArgumentError(f"--out {out} {what}, so there is nothing to resume: drop --resume to start a fresh run there", "resume")
        return
    if not resume:
        raise InvalidArgumentError(f"--out {out} holds a run already: pass --resume to continue it, or another --out", "out")
    saved = json.loads(path.read_text())
    ours = json.loads(json.dumps(asdict(cfg), default=str))
    for key in ours:
        if key in _RESUMABLE:
            continue
        if saved.get(key) != ours[key]:
            option = key.replace("_", "-")
            raise InvalidArgumentError(
                f"--resume: --{option} differs from the run in --out {out} ({ours[key]!r} here, {saved.get(key)!r} there): "
                "pass the options the run was started with, or another --out",
                key,
            )


# -- the environment ----------------------------------------------------------------


def _build_victim(cfg: AttackTrainConfig) -> tuple[Any, Any]:
    from rad_wrappers.evaluate import load_vec_normalize
    from rad_wrappers.victims import from_sb3

    assert cfg.victim_algo is not None
    model = _load_victim(cfg.victim, cfg.victim_algo)
    stats = load_vec_normalize(cfg.vec_normalize) if cfg.vec_normalize else None
    return model, from_sb3(model, vec_normalize=stats)


def _base_env(cfg: AttackTrainConfig, model: Any) -> gym.Env[Any, Any]:
    from rad_wrappers.evaluate import _check_env_fits
    from rad_wrappers.harness import make_env

    try:
        env = make_env(cfg.env, purpose="eval")
    except InvalidArgumentError as err:
        raise InvalidArgumentError(str(err), "env") from None
    try:
        _check_env_fits(env, model, cfg.env)
    except SpaceNotSupportedError as err:
        env.close()
        raise SpaceNotSupportedError(f"{err} (--victim {cfg.victim})", "env") from None
    return env


def _adversary_env(cfg: AttackTrainConfig, victim: Any, model: Any, rank: int) -> AdversaryEnv:

    assert cfg.recipe is not None
    options = {k: v for k, v in cfg.recipe["env"].items() if k in ENV_KEYS}
    # One offset seed for every member: a neighbourhood index must mean the same offset in all of
    # them, and adversary.json records that one map.
    return AdversaryEnv(
        _base_env(cfg, model), victim, kind=cfg.kind, eps=cfg.eps, victim_eps=cfg.victim_eps, seed=cfg.seed * 1000 + rank,
        offset_seed=derive_seed(cfg.seed * 1000, 3), **options,
    )  # fmt: skip


def _thunk(env: AdversaryEnv) -> Callable[[], gym.Env[Any, Any]]:
    return lambda: Monitor(env)


def _vec_env(cfg: AttackTrainConfig, victim: Any, model: Any) -> tuple[VecEnv, AdversaryEnv]:
    assert cfg.recipe is not None
    n = int(cfg.recipe.get("n_envs", 1)) if cfg.algo == "ppo" else 1
    envs = [_adversary_env(cfg, victim, model, i) for i in range(n)]
    venv: VecEnv = DummyVecEnv([_thunk(e) for e in envs])
    venv.seed(cfg.seed)
    if cfg.recipe.get("normalize_reward"):
        # ATLA's norm_rewards="returns": the rewards scaled by a running std of the discounted return.
        # Only training sees it; the adversary's observations stay raw, so PolicyAttack replays it as is.
        gamma = float(cfg.recipe["kwargs"].get("gamma", 0.99))
        venv = VecNormalize(venv, norm_obs=False, norm_reward=True, gamma=gamma)
    return venv, envs[0]


class _Checkpoints(Checkpoints):
    """train.Checkpoints, with the reward normaliser's statistics (when there is one) as ``reward_norm_<N>.pkl``."""

    stats_prefix = "reward_norm"


def _adversary_json(cfg: AttackTrainConfig, env: AdversaryEnv) -> dict[str, Any]:
    return {
        **env.describe(),
        "victim": os.path.abspath(cfg.victim),
        "victim_algo": cfg.victim_algo,
        "env": cfg.env,
        "vec_normalize": os.path.abspath(cfg.vec_normalize) if cfg.vec_normalize else None,
    }


# -- training -----------------------------------------------------------------------


def _algo_class(algo: str) -> type[BaseAlgorithm]:
    return cast(type[BaseAlgorithm], algo_class(algo))


def _identity(cfg: AttackTrainConfig) -> dict[str, Any]:
    """The keys that open every ``summary.json``: which adversary, against which victim, at which radius."""
    return {"algo": cfg.algo, "kind": cfg.kind, "env": cfg.env, "victim": cfg.victim, "eps": cfg.eps}


def attack_train(cfg: AttackTrainConfig, resume: bool = False, progress: bool = True, callback: BaseCallback | None = None) -> dict[str, Any]:
    """Trains (or resumes) one adversary; returns the summary written to ``summary.json``.

    With ``cfg.scan`` set it runs :func:`attack_scan` instead. ``callback`` is added to SB3's callbacks.
    Every option is checked before anything is built or trained; bad ones raise the typed errors of
    :mod:`rad_wrappers.error` with ``arg`` naming the option.
    """
    cfg = _resolve(cfg)
    if cfg.scan:
        return attack_scan(cfg, resume=resume, progress=progress)
    out = pathlib.Path(cfg.out)
    _check_resume(cfg, out, resume)
    assert cfg.recipe is not None and cfg.timesteps is not None and cfg.algo is not None
    atomic_write_json(out / "config.json", asdict(cfg))
    model_victim, victim = _build_victim(cfg)
    venv, first = _vec_env(cfg, victim, model_victim)
    # PolicyAttack.load reads it beside final.zip (and, one folder up, beside checkpoints/step_N.zip).
    write_description(out, _adversary_json(cfg, first), cfg.algo)
    ckpt_dir = out / "checkpoints"
    tb = str(out / "tb")
    cls = _algo_class(cfg.algo)
    found = _checkpoints(ckpt_dir) if resume else []
    if found:
        step, path = found[-1]
        stats = ckpt_dir / f"reward_norm_{step}.pkl"
        if isinstance(venv, VecNormalize) and stats.is_file():
            venv = VecNormalize.load(str(stats), cast(VecNormalize, venv).venv)
        model = load_checkpoint(cls, path, venv, tb)
        replay = ckpt_dir / f"replay_{step}.pkl"
        if isinstance(model, OffPolicyAlgorithm) and replay.is_file():
            model.load_replay_buffer(replay)
    else:
        model = cls(cfg.recipe.get("policy", "MlpPolicy"), venv, seed=cfg.seed, tensorboard_log=tb, verbose=0, device="cpu", **model_kwargs(cfg.recipe["kwargs"]))
    checkpoints = _Checkpoints(ckpt_dir, cfg.checkpoint_freq)
    callbacks: list[BaseCallback] = [checkpoints]
    total = steps_to_train(model, cfg.timesteps)
    if progress:
        callbacks.append(Progress(total))
    if callback is not None:
        callbacks.append(callback)
    remaining = cfg.timesteps - model.num_timesteps
    try:
        if remaining > 0:
            name = f"adversary-{cfg.kind}-{cfg.algo}"
            model.learn(remaining, callback=CallbackList(callbacks), reset_num_timesteps=not found, tb_log_name=name)
    except KeyboardInterrupt as interrupt:
        interrupt.checkpoint = checkpoints.save_on_interrupt() if getattr(checkpoints, "model", None) is not None else None  # type: ignore[attr-defined]
        interrupt.step = int(model.num_timesteps)  # type: ignore[attr-defined]
        interrupt.checkpoint_freq = cfg.checkpoint_freq  # type: ignore[attr-defined]
        interrupt.checkpoint_dir = str(ckpt_dir)  # type: ignore[attr-defined]
        raise
    finally:
        venv.close()
    atomic_write(out / "final.zip", lambda tmp: model.save(tmp), ".zip")
    returns = [ep["r"] for ep in model.ep_info_buffer] if model.ep_info_buffer else []
    summary = {
        **_identity(cfg),
        "timesteps": int(model.num_timesteps),
        "recent_episodes": len(returns),
        # The adversary's reward is the negative of the victim's: its recent returns, negated.
        "recent_victim_return_mean": float(-np.mean(returns)) if returns else None,
        "recent_victim_return_std": float(np.std(returns)) if returns else None,
    }
    atomic_write_json(out / "summary.json", summary)
    return summary


# -- the scan -----------------------------------------------------------------------

_SCAN_COLUMNS = ("member", "learning_rate", "seed", "return_mean", "return_std", "episodes", "timesteps", "best")


def _member_name(lr: float, seed: int) -> str:
    return f"{lr:g}-s{seed}"


def _grid(cfg: AttackTrainConfig) -> tuple[list[float], list[int], dict[str, Any]]:
    assert cfg.recipe is not None
    scan = dict(cfg.recipe.get("scan", {}))
    lrs = scan.get("learning_rates", [cfg.recipe["kwargs"].get("learning_rate", 3e-4)])
    seeds = scan.get("seeds", [cfg.seed])
    if not isinstance(lrs, list) or not lrs or not all(isinstance(x, (int, float)) and x > 0 for x in lrs):
        raise InvalidArgumentError(f"scan.learning_rates must be a non-empty list of numbers > 0, got {lrs!r}: e.g. --set scan.learning_rates=[1e-3,3e-3]", "set")
    if not isinstance(seeds, list) or not seeds or not all(isinstance(x, int) and x >= 0 for x in seeds):
        raise InvalidArgumentError(f"scan.seeds must be a non-empty list of ints >= 0, got {seeds!r}: e.g. --set scan.seeds=[0,1]", "set")
    return [float(x) for x in lrs], [int(x) for x in seeds], scan


def _evaluate_member(cfg: AttackTrainConfig, member: pathlib.Path, scan: dict[str, Any], victim_model: Any) -> dict[str, Any]:
    from rad_wrappers.attacks import PolicyAttack
    from rad_wrappers.evaluate import evaluate

    cached = member / "eval.json"
    if cached.is_file() and (member / "final.zip").stat().st_mtime <= cached.stat().st_mtime:
        return cast(dict[str, Any], json.loads(cached.read_text())["summary"])
    seed = int(scan.get("eval_seed", 0))
    attack = PolicyAttack.load(str(member / "final.zip"), seed=seed)
    result = evaluate(
        victim_model, cfg.env, attack="policy", eps=cfg.eps, episodes=int(scan.get("episodes", 10)), seed=seed,
        t_adv=scan.get("t_adv"), vec_normalize=cfg.vec_normalize, adversary=attack, algo=cfg.victim_algo,
    )  # fmt: skip
    atomic_write_json(cached, result.to_dict())
    return result.summary


def attack_scan(cfg: AttackTrainConfig, resume: bool = False, progress: bool = True) -> dict[str, Any]:
    """Trains the recipe's ``scan`` grid (learning rates × seeds) and keeps the strongest adversary.

    Each member is an :func:`attack_train` run in ``DIR/scan/<lr>-s<seed>/`` evaluated with ``rad eval``'s
    protocol (``scan.episodes`` episodes from ``scan.eval_seed``, ``scan.t_adv`` or the env's default);
    the member with the lowest victim return becomes ``DIR/final.zip`` + ``DIR/adversary.json``.
    Writes ``DIR/scan.json`` and ``DIR/scan.csv``. A finished member (its ``summary.json`` and
    ``eval.json``) is neither trained nor evaluated again; an unfinished one resumes from its checkpoint.
    """
    cfg = _resolve(cfg)
    out = pathlib.Path(cfg.out)
    _check_resume(cfg, out, resume)
    lrs, seeds, scan = _grid(cfg)
    atomic_write_json(out / "config.json", asdict(cfg))
    assert cfg.recipe is not None
    victim_model = _load_victim(cfg.victim, cast(str, cfg.victim_algo))
    members: list[dict[str, Any]] = []
    for lr in lrs:
        for seed in seeds:
            name = _member_name(lr, seed)
            member = out / "scan" / name
            recipe = json.loads(json.dumps(cfg.recipe))
            recipe["kwargs"]["learning_rate"] = lr
            sub = AttackTrainConfig(
                victim=cfg.victim, env=cfg.env, kind=cfg.kind, algo=cfg.algo, victim_algo=cfg.victim_algo, eps=cfg.eps,
                timesteps=cfg.timesteps, seed=seed, out=str(member), recipe=recipe, checkpoint_freq=cfg.checkpoint_freq,
                vec_normalize=cfg.vec_normalize, victim_eps=cfg.victim_eps,
            )  # fmt: skip
            if (member / "summary.json").is_file() and (member / "final.zip").is_file():
                trained = json.loads((member / "summary.json").read_text())
            else:
                if progress:
                    print(f"scan member {name} ({len(members) + 1} of {len(lrs) * len(seeds)})", file=sys.stderr)
                trained = attack_train(sub, resume=(member / "config.json").is_file(), progress=progress)
            result = _evaluate_member(cfg, member, scan, victim_model)
            members.append({
                "member": name, "learning_rate": lr, "seed": seed, "return_mean": result["return_mean"],
                "return_std": result["return_std"], "episodes": result["episodes"], "timesteps": trained["timesteps"], "best": False,
            })  # fmt: skip
    best = min(range(len(members)), key=lambda i: members[i]["return_mean"])
    members[best]["best"] = True
    chosen = out / "scan" / members[best]["member"]
    atomic_write(out / "final.zip", lambda tmp: None if shutil.copyfile(chosen / "final.zip", tmp) else None, ".zip")
    described = json.loads((chosen / "adversary.json").read_text())
    atomic_write_json(out / "adversary.json", {**described, "scan_member": members[best]["member"]})
    buf = io.StringIO()
    writer = csv.DictWriter(buf, fieldnames=list(_SCAN_COLUMNS), lineterminator="\n")
    writer.writeheader()
    writer.writerows(members)
    atomic_write_text(out / "scan.csv", buf.getvalue())
    grid = {"learning_rates": lrs, "seeds": seeds, **{k: v for k, v in scan.items() if k not in ("learning_rates", "seeds")}}
    atomic_write_json(out / "scan.json", {"grid": grid, "members": members, "best": members[best]["member"]})
    summary = {
        **_identity(cfg),
        "scan": True,
        "members": len(members),
        "best": members[best]["member"],
        "best_return_mean": members[best]["return_mean"],
        "best_return_std": members[best]["return_std"],
    }
    atomic_write_json(out / "summary.json", summary)
    return summary


# -- the command --------------------------------------------------------------------


def main(argv: list[str] | None = None) -> None:
    """Entry point of ``rad attack-train`` (the parser is :func:`rad_wrappers.cli.build_parser` ``("attack-train")``)."""
    from rad_wrappers.cli import run

    run("attack-train", argv)


if __name__ == "__main__":
    main()
