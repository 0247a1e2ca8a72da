"""``rad train``: train DQN, PPO, RAD-DRN, RAD-DRN-util or RAD-PPO from a recipe, with resume.

    rad train --algo rad-ppo --env Hopper-v5 --timesteps 200000 --seed 0 --out runs/hopper-radppo

The recipe is ``agents/<family>.yaml`` (highway, mujoco, atari, dmc, classic: picked from the env id)
or ``--recipe PATH``; ``--set key=value`` overrides an entry of the algorithm's section
(``--set kwargs.learning_rate=1e-4``). The run directory holds:

- ``config.json``: the resolved configuration (written once the model is built, before training;
  ``--resume`` checks the command against it and goes on with it);
- ``checkpoints/step_<N>.zip`` (+ ``replay_<N>.pkl`` for off-policy algorithms): written
  atomically every ``--checkpoint-freq`` steps and on interruption; the last two are kept;
- ``tb/``: tensorboard logs; ``final.zip``: the trained model; ``summary.json``;
- ``vecnormalize.pkl`` (and ``checkpoints/vecnormalize_<N>.pkl`` beside each checkpoint) when the
  algorithm's section says ``normalize: true`` (or a mapping of VecNormalize options): the training
  VecEnv is then wrapped in SB3's ``VecNormalize`` and ``--resume`` restores its statistics.

The env is :func:`rad_wrappers.harness.make_env` ``(purpose="train")``: the observation pipeline
``rad eval`` uses, plus Monitor (and on Atari life-loss terminals and reward clipping).
Recipe strings become objects when the model is built (:func:`rad_wrappers.harness.model_kwargs`):
``policy_kwargs.activation_fn: tanh`` and ``learning_rate: lin_3e-4`` (a linear schedule to 0).

``--resume`` continues from the newest checkpoint to the ``--timesteps`` total. It refuses a folder
that holds no run, and options that differ from the run's (``--algo``, ``--env``, ``--seed``, the
recipe of ``--set``/``--recipe``, ``--value-model``, ``--regret-model``); ``--timesteps`` and
``--checkpoint-freq`` may change, with a warning. A ``--set`` key the algorithm does not read, a
``kwargs`` key its class does not take and a value of the wrong type are refused before anything is
written (:func:`check_overrides`).
"""

from __future__ import annotations

import copy
import inspect
import json
import os
import pathlib
import re
import sys
import warnings
from dataclasses import asdict, dataclass, field, fields
from typing import Any, Callable, cast

import gymnasium as gym
import numpy as np
import yaml
from stable_baselines3 import DQN
from stable_baselines3.common.base_class import BaseAlgorithm
from stable_baselines3.common.callbacks import BaseCallback, CallbackList
from stable_baselines3.common.off_policy_algorithm import OffPolicyAlgorithm
from stable_baselines3.common.on_policy_algorithm import OnPolicyAlgorithm
from stable_baselines3.common.vec_env import DummyVecEnv, VecEnv, VecFrameStack, VecNormalize

from rad_wrappers._io import atomic_write, atomic_write_json, check_output_dir
from rad_wrappers.cli import parse_eps
from rad_wrappers.error import InvalidArgumentError, SpaceNotSupportedError, UnknownChoiceError
from rad_wrappers.harness import algo_class, env_family, model_kwargs, register_env_family, supports, vec_normalize_kwargs
from rad_wrappers.harness.recipes import SCHEDULED
from rad_wrappers.harness.envs import make_env as make_task_env
from rad_wrappers.harness.envs import member_seed
from rad_wrappers.harness.runs import VECNORMALIZE
from rad_wrappers.validation import check_choice, check_int

__all__ = ["TrainConfig", "train", "main", "recipe_family", "load_recipe", "make_env", "Checkpoints", "interrupted_message"]

ALGOS = ("dqn", "ppo", "rad-drn", "rad-drn-util", "rad-ppo")
AGENTS_DIR = pathlib.Path(__file__).resolve().parent.parent / "agents"

#: The recipe family of an env id (an alias of :func:`rad_wrappers.harness.env_family`).
recipe_family = env_family


def _coerce(text: str) -> Any:
    """A ``--set`` value: a number (``1e-4`` and fractions like ``3/255`` too), else YAML (lists, booleans)."""
    if re.fullmatch(r"\s*-?\d+(\.\d*)?\s*/\s*\d+(\.\d*)?\s*", text):
        return parse_eps(text)
    try:
        return int(text)
    except ValueError:
        pass
    try:
        return float(text)
    except ValueError:
        return yaml.safe_load(text)


def parse_override(item: Any) -> tuple[list[str], Any]:
    """One ``--set key.sub=value``: the key path and the value (:func:`_coerce`)."""
    if not isinstance(item, str) or "=" not in item:
        raise InvalidArgumentError(f"--set {item!r} is not key=value: write e.g. --set kwargs.learning_rate=1e-4", "set")
    key, value = item.split("=", 1)
    parts = key.strip().split(".")
    if not all(parts):
        raise InvalidArgumentError(f"--set {item!r}: the key {key!r} has an empty part: write e.g. --set kwargs.learning_rate=1e-4", "set")
    return parts, _coerce(value)


def apply_overrides(recipe: dict[str, Any], overrides: list[str] | None) -> dict[str, Any]:
    """``recipe`` with each ``--set key.sub=value`` of ``overrides`` written into it (in place; returned)."""
    for item in overrides or []:
        parts, value = parse_override(item)
        node = recipe
        for part in parts[:-1]:
            node = node.setdefault(part, {})
            if not isinstance(node, dict):
                raise InvalidArgumentError(f"--set {'.'.join(parts)}: {part} is not a section of the recipe", "set")
        node[parts[-1]] = value
    return recipe


#: The recipe entries ``rad train`` reads, and the algorithms it reads each for: a ``--set`` of any
#: other entry (or of one the algorithm does not read) is refused instead of being stored and ignored.
RECIPE_KEYS: dict[str, tuple[str, ...]] = {
    "policy": ALGOS,
    "kwargs": ALGOS,
    "frame_stack": ("dqn", "ppo", "rad-drn", "rad-ppo"),
    "normalize": ("dqn", "ppo", "rad-drn", "rad-ppo"),
    "n_envs": ("ppo", "rad-ppo"),
    "ccer": ("rad-drn", "rad-ppo", "rad-drn-util"),
    "oracle": ("rad-drn", "rad-ppo", "rad-drn-util"),
    "beta": ("rad-drn-util",),
    "n_episodes": ("rad-drn-util",),
    "timesteps": ALGOS,  # the budget table of rad bench (rad train itself takes --timesteps and refuses this entry)
}
#: The ``ccer`` entries: the neighbourhood of the regret wrapper (``CCERReward``'s eps, k, norm, mode).
CCER_KEYS = ("eps", "k", "norm", "mode")
#: Model arguments ``rad train`` sets itself (not recipe entries).
_SET_BY_TRAIN = frozenset(
    {"self", "policy", "env", "seed", "tensorboard_log", "verbose", "device", "_init_setup_model", "require_regret_env"}
)


def algo_kwargs(algo: str) -> dict[str, inspect.Parameter]:
    """The keyword arguments a recipe's ``kwargs`` may give ``algo``'s model class (its ``__init__``'s and,
    through ``**kwargs``, its base classes'), less those ``rad train`` sets itself. ``rad-drn-util``'s go to its DQN."""
    cls: type = DQN if algo == "rad-drn-util" else _algo_class(algo)
    params: dict[str, inspect.Parameter] = {}
    for klass in cls.__mro__:
        init = klass.__dict__.get("__init__")
        if init is None:
            continue
        forwards = False
        for name, prm in inspect.signature(init).parameters.items():
            if prm.kind is prm.VAR_KEYWORD:
                forwards = True
            elif prm.kind is not prm.VAR_POSITIONAL:
                params.setdefault(name, prm)
        if not forwards:
            break
    return {k: v for k, v in params.items() if k not in _SET_BY_TRAIN}


def _annotation(prm: inspect.Parameter) -> set[str]:
    ann = prm.annotation
    text = ann if isinstance(ann, str) else getattr(ann, "__name__", None) if isinstance(ann, type) else str(ann)
    return {part.strip().removeprefix("typing.") for part in str(text).split("|")}


def _check_kwarg(algo: str, key: str, prm: inspect.Parameter, value: Any) -> None:
    """A ``--set kwargs.<key>`` value of the type ``algo``'s class declares (numbers, booleans, ``lin_<x>`` schedules)."""
    kinds = _annotation(prm)
    number = isinstance(value, (int, float)) and not isinstance(value, bool)
    if value is None and "None" in kinds:
        return
    if kinds == {"int"}:
        ok, expected = isinstance(value, int) and not isinstance(value, bool), "an integer"
    elif kinds == {"bool"}:
        ok, expected = isinstance(value, bool), "true or false"
    elif kinds == {"float"}:
        ok, expected = number, "a number"
    elif "float" in kinds and key in SCHEDULED:
        ok = number or (isinstance(value, str) and value.startswith("lin_") and _is_number(value[4:]))
        expected = "a number or lin_<number> (a linear schedule to 0, e.g. lin_3e-4)"
    else:
        return
    if not ok:
        name = "DQN" if algo == "rad-drn-util" else _algo_class(algo).__name__
        raise InvalidArgumentError(f"--set kwargs.{key}={value!r}: {name} takes {expected} for {key}", "set")


def _is_number(text: str) -> bool:
    try:
        float(text)
    except ValueError:
        return False
    return True


def check_overrides(algo: str, overrides: list[str] | None) -> None:
    """Refuses a ``--set`` that ``rad train --algo algo`` would store and never read: an unknown entry, an
    entry of another algorithm, a ``kwargs`` key the model class does not take or a value of the wrong type."""
    for item in overrides or []:
        parts, value = parse_override(item)
        top, key = parts[0], ".".join(parts)
        if top not in RECIPE_KEYS:
            usable = [k for k, users in RECIPE_KEYS.items() if algo in users and k != "timesteps"]
            raise InvalidArgumentError(
                f"--set {key}: {top!r} is not a recipe entry rad train reads for --algo {algo}; it takes {', '.join(usable)} "
                "(e.g. --set kwargs.learning_rate=1e-4)",
                "set",
            )
        if algo not in RECIPE_KEYS[top]:
            raise InvalidArgumentError(f"--set {key}: {top} applies to --algo {'/'.join(RECIPE_KEYS[top])}, not {algo}", "set")
        if top == "kwargs" and len(parts) >= 2:
            accepted = algo_kwargs(algo)
            if parts[1] not in accepted:
                name = "DQN" if algo == "rad-drn-util" else _algo_class(algo).__name__
                raise InvalidArgumentError(
                    f"--set {key}: {name} has no argument {parts[1]!r}; its kwargs are {', '.join(sorted(accepted))}", "set"
                )
            if len(parts) == 2:
                _check_kwarg(algo, parts[1], accepted[parts[1]], value)
        elif top == "kwargs" and not isinstance(value, dict):
            raise InvalidArgumentError(f"--set kwargs={value!r}: set one entry at a time, e.g. --set kwargs.learning_rate=1e-4", "set")
        elif top == "ccer":
            if len(parts) != 2 or parts[1] not in CCER_KEYS:
                raise InvalidArgumentError(f"--set {key}: the ccer entries are {', '.join(CCER_KEYS)} (e.g. --set ccer.eps=5/255)", "set")
            if parts[1] == "k":
                check_int(value, "--set ccer.k", 1)
            elif parts[1] == "eps" and (isinstance(value, bool) or not isinstance(value, (int, float)) or not value >= 0):
                raise InvalidArgumentError(f"--set ccer.eps={value!r}: eps is a number >= 0 or a fraction such as 3/255", "set")
            elif parts[1] == "norm":
                check_choice(value, "--set ccer.norm", ("linf", "l2"))
        elif top in ("n_envs", "frame_stack", "n_episodes") and len(parts) == 1:
            check_int(value, f"--set {top}", 0 if top == "frame_stack" else 1)
        elif top == "beta" and (isinstance(value, bool) or not isinstance(value, (int, float))):
            raise InvalidArgumentError(f"--set beta={value!r}: beta is a number", "set")
        elif top == "policy" and len(parts) == 1 and not isinstance(value, str):
            raise InvalidArgumentError(f"--set policy={value!r}: the policy is an SB3 policy name such as MlpPolicy or CnnPolicy", "set")


def _merge(base: dict[str, Any], extra: dict[str, Any]) -> dict[str, Any]:
    """``base`` with ``extra`` written into it, mappings merged key by key (a new dict; neither is changed)."""
    out = copy.deepcopy(base)
    for key, value in extra.items():
        if isinstance(value, dict) and isinstance(out.get(key), dict):
            out[key] = _merge(out[key], value)
        else:
            out[key] = copy.deepcopy(value)
    return out


def load_recipe(env_id: str, algo: str, path: str | None = None, overrides: list[str] | None = None) -> dict[str, Any]:
    """The resolved recipe of ``algo`` for ``env_id``: family defaults, the algorithm's section, the
    section's ``envs: {<env id>: {...}}`` entry for ``env_id`` (merged key by key; a ``rad/`` twin takes
    its highway-env id's), then the ``--set`` overrides.

    The section's keys besides ``policy``, ``n_envs`` and ``kwargs`` are kept as they are: ``normalize``
    (VecNormalize, see :func:`rad_wrappers.harness.vec_normalize_kwargs`), ``timesteps`` (the budget
    per ``rad bench --budget``, :func:`rad_wrappers.harness.budget_timesteps`), ``beta``, ``n_episodes``.
    """
    file = pathlib.Path(path) if path else AGENTS_DIR / f"{recipe_family(env_id)}.yaml"
    if not file.is_file():
        raise InvalidArgumentError(f"--recipe {file} does not exist: pass a YAML recipe (see agents/)", "recipe")
    data = yaml.safe_load(file.read_text()) or {}
    if algo not in data:
        have = sorted(k for k in data if k in ALGOS)
        raise InvalidArgumentError(
            f"the recipe {file.name} has no section for --algo {algo} (it has {have}): "
            f"{'continuous actions rule out the Q-learning algorithms; ' if file.stem in ('mujoco', 'dmc') else ''}pick one of those or pass --recipe",
            "algo",
        )
    section = copy.deepcopy(dict(data[algo] or {}))
    per_env = section.pop("envs", None) or {}
    if not isinstance(per_env, dict):
        raise InvalidArgumentError(f"the {algo} section of {file.name}: envs must map env ids to entries, got {per_env!r}", "recipe")
    for key in (env_id.removeprefix("rad/"), env_id):
        if isinstance(per_env.get(key), dict):
            section = _merge(section, per_env[key])
    recipe = {
        "ccer": dict(data.get("ccer", {"eps": 3 / 255, "k": 10, "norm": "linf"})),
        "oracle": dict(data.get("oracle", {}) or {}),
        "n_envs": int(section.pop("n_envs", data.get("n_envs", 1))),
        "frame_stack": int(data.get("frame_stack", 0)),
        "policy": section.pop("policy", "MlpPolicy"),
        "kwargs": dict(section.pop("kwargs", {}) or {}),
        **section,
    }
    if isinstance(recipe["ccer"].get("eps"), str):
        recipe["ccer"]["eps"] = parse_eps(recipe["ccer"]["eps"])
    check_overrides(algo, overrides)
    recipe = apply_overrides(recipe, overrides)
    vec_normalize_kwargs(recipe)  # a bad `normalize` entry fails here, before anything is trained
    return recipe


@dataclass
class TrainConfig:
    """Everything a run needs; written to ``config.json`` so ``--resume`` rebuilds the same run."""

    algo: str
    env: str
    timesteps: int
    seed: int
    out: str
    recipe: dict[str, Any] = field(default_factory=dict)
    checkpoint_freq: int = 10_000
    value_model: str | None = None
    regret_model: str | None = None


#: The registering imports of an env id (an alias of :func:`rad_wrappers.harness.register_env_family`).
_import_env_family = register_env_family


def make_env(cfg: TrainConfig, rank: int = 0) -> Callable[[], gym.Env[Any, Any]]:
    """A thunk building member ``rank``: the harness's training env (:func:`rad_wrappers.harness.make_env`,
    Monitor included, so logged returns are the task's), then the algorithm's regret wrapper."""

    def thunk() -> gym.Env[Any, Any]:
        seed = member_seed(cfg.seed, rank)
        env = make_task_env(cfg.env, seed=cfg.seed, rank=rank, purpose="train")
        if cfg.algo not in RECIPE_KEYS["ccer"]:  # no regret wrapper: the recipe's ccer and oracle are not read
            env.action_space.seed(seed)
            return env
        from rad_wrappers.oracles import for_env

        ccer = cfg.recipe["ccer"]
        oracle = for_env(env, **{"seed": seed, **cfg.recipe.get("oracle", {})})
        wrap_kwargs: dict[str, Any] = {"k": int(ccer["k"]), "norm": ccer.get("norm", "linf"), "seed": seed}
        if ccer.get("mode") is not None:  # how the K neighbours are drawn (CCERReward's `mode`: uniform, sign)
            wrap_kwargs["mode"] = ccer["mode"]
        if cfg.algo == "rad-drn":
            from rad_wrappers.sb3 import RadDRN

            env = RadDRN.wrap(env, oracle, ccer["eps"], **wrap_kwargs)
        elif cfg.algo == "rad-ppo":
            from rad_wrappers.sb3 import RadPPO

            env = RadPPO.wrap(env, oracle, ccer["eps"], **wrap_kwargs)
        elif cfg.algo == "rad-drn-util":
            from rad_wrappers.sb3 import RadDRNUtility

            env = RadDRNUtility.wrap(env, oracle, ccer["eps"], beta=float(cfg.recipe.get("beta", 1.0)), **wrap_kwargs)
        env.action_space.seed(seed)
        return env

    return thunk


def _vec_env(cfg: TrainConfig) -> VecEnv:
    """The training VecEnv: the members, the recipe's VecFrameStack (not on Atari, whose env stacks its
    own frames), and VecNormalize when the recipe says ``normalize``."""
    n = int(cfg.recipe.get("n_envs", 1)) if cfg.algo in ("ppo", "rad-ppo") else 1
    venv: VecEnv = DummyVecEnv([make_env(cfg, i) for i in range(n)])
    venv.seed(cfg.seed)
    stack = int(cfg.recipe.get("frame_stack") or 0)
    if env_family(cfg.env) == "atari":
        from rad_wrappers.harness.envs import ATARI_FRAME_STACK

        if stack not in (0, ATARI_FRAME_STACK):
            raise InvalidArgumentError(
                f"frame_stack {stack}: the Atari env stacks {ATARI_FRAME_STACK} frames itself; set frame_stack: {ATARI_FRAME_STACK}", "set"
            )
    elif stack:
        venv = VecFrameStack(venv, stack)
    options = vec_normalize_kwargs(cfg.recipe)
    if options is not None:
        venv = VecNormalize(venv, **options)
    return venv


def _algo_class(algo: str) -> type[BaseAlgorithm]:
    return cast(type[BaseAlgorithm], algo_class(algo))


def _save_stats(venv: Any, path: pathlib.Path) -> None:
    """Writes the VecNormalize statistics of ``venv`` to ``path`` atomically (nothing without VecNormalize)."""
    if isinstance(venv, VecNormalize):
        atomic_write(path, lambda tmp: venv.save(tmp), ".pkl")


class Checkpoints(BaseCallback):
    """Atomic checkpoints (model + replay buffer) at the first rollout boundary past every multiple
    of ``freq`` steps and at the end of training; the newest ``keep`` are kept.

    The boundary is the start of the next rollout, after the update on the last one: a PPO
    checkpoint then holds the update of every step it counts (at the end of a rollout, before
    ``train()``, it would not, and a resumed run would skip that rollout's update), and every
    transition collected so far is in the replay buffer, so a resumed run loses none of them.
    """

    #: The VecNormalize statistics beside each checkpoint: ``<stats_prefix>_<N>.pkl``.
    stats_prefix = "vecnormalize"

    def __init__(self, directory: pathlib.Path, freq: int, keep: int = 2) -> None:
        super().__init__()
        self.directory, self.freq, self.keep = directory, max(1, int(freq)), keep
        self._last = 0

    def _on_training_start(self) -> None:
        self._last = self.model.num_timesteps

    def _on_step(self) -> bool:
        return True

    def _on_rollout_start(self) -> None:
        if self.num_timesteps // self.freq > self._last // self.freq:
            self.save()

    def _on_training_end(self) -> None:
        if self.num_timesteps != self._last:
            self.save()

    def save_on_interrupt(self) -> pathlib.Path | None:
        """The checkpoint to write when training is interrupted mid-rollout (Ctrl-C), or ``None``.

        Off-policy: the model and every stored transition (saved now). On-policy: nothing; the
        transitions of an unfinished rollout are not kept by SB3 and its update has not run, so a
        checkpoint now would count steps the model never learned from. The last checkpoint (at a
        rollout start) stays, and a resumed run collects that rollout again.
        """
        if isinstance(self.model, OffPolicyAlgorithm):
            return self.save()
        return None

    def save(self) -> pathlib.Path:
        """Writes a checkpoint at the current step; returns its path."""
        n = self.num_timesteps
        path = self.directory / f"step_{n}.zip"
        atomic_write(path, lambda tmp: self.model.save(tmp), ".zip")
        if isinstance(self.model, OffPolicyAlgorithm):
            atomic_write(self.directory / f"replay_{n}.pkl", lambda tmp: cast(OffPolicyAlgorithm, self.model).save_replay_buffer(tmp), ".pkl")
        _save_stats(self.model.get_env(), self.directory / f"{self.stats_prefix}_{n}.pkl")
        self._last = n
        for old in sorted(_checkpoints(self.directory))[: -self.keep]:
            old[1].unlink(missing_ok=True)
            (self.directory / f"replay_{old[0]}.pkl").unlink(missing_ok=True)
            (self.directory / f"{self.stats_prefix}_{old[0]}.pkl").unlink(missing_ok=True)
        return path


class Progress(BaseCallback):
    """A tqdm progress bar over the run's total steps.

    SB3's callbacks tick only on env steps, so during an on-policy update (PPO's epochs over a rollout)
    the count stands still: the bar's postfix then says ``updating`` (and ``collecting`` again at the
    next rollout), so a bar that has stopped moving is seen to be busy.
    """

    def __init__(self, total: int) -> None:
        super().__init__()
        self.total = total
        self.bar: Any = None
        self._phases = False

    def _on_training_start(self) -> None:
        from tqdm import tqdm

        self.bar = tqdm(total=self.total, initial=self.model.num_timesteps, unit="step", dynamic_ncols=True, file=sys.stderr)
        self._phases = isinstance(self.model, OnPolicyAlgorithm)

    def _on_rollout_start(self) -> None:
        if self._phases:
            self.bar.set_postfix_str("collecting", refresh=True)

    def _on_step(self) -> bool:
        self.bar.update(self.model.num_timesteps - self.bar.n)
        return True

    def _on_rollout_end(self) -> None:
        if self._phases:
            self.bar.update(self.model.num_timesteps - self.bar.n)
            epochs = getattr(self.model, "n_epochs", None)
            self.bar.set_postfix_str(f"updating ({epochs} epochs)" if epochs else "updating", refresh=True)

    def _on_training_end(self) -> None:
        self.bar.set_postfix_str("done", refresh=False)
        self.bar.close()


def _checkpoints(directory: pathlib.Path) -> list[tuple[int, pathlib.Path]]:
    found = []
    for p in directory.glob("step_*.zip"):
        m = re.fullmatch(r"step_(\d+)\.zip", p.name)
        if m:
            found.append((int(m.group(1)), p))
    return sorted(found)


def interrupted_message(directory: pathlib.Path, interrupt: BaseException | None = None) -> str:
    """What an interrupted run says: what was saved (the checkpoint written on the interrupt, else the
    newest one, else nothing) and how to continue.

    ``interrupt`` is the ``KeyboardInterrupt`` that :func:`train` re-raised: its ``checkpoint`` (the path
    written on the interrupt, or ``None``), ``step`` (the step reached) and ``checkpoint_freq`` say what happened.
    """
    saved = getattr(interrupt, "checkpoint", None)
    step = getattr(interrupt, "step", None)
    directory = pathlib.Path(getattr(interrupt, "checkpoint_dir", None) or directory)
    at = f" at step {step}" if step is not None else ""
    if saved is not None:
        return f"stopped{at}; saved the model and its replay buffer as {saved}: continue with the same command and --resume"
    found = _checkpoints(directory)
    if not found:
        freq = getattr(interrupt, "checkpoint_freq", None)
        first = f"every {freq} steps" if freq else "every --checkpoint-freq steps"
        return (
            f"no checkpoint was written yet (stopped{at}, before the first one; they come {first}), so nothing was saved: "
            f"the same command with --resume starts {directory.parent} over from step 0"
        )
    n, path = found[-1]
    lost = f" (the {step - n} steps since are not saved: an on-policy update needs its whole rollout)" if step is not None and step > n else ""
    return f"stopped{at}; the newest checkpoint is {path} (step {n}){lost}: continue with the same command and --resume"


def _build(cfg: TrainConfig, venv: VecEnv, tb: str) -> BaseAlgorithm:
    cls = _algo_class(cfg.algo)
    kwargs = model_kwargs(cfg.recipe.get("kwargs", {}))
    try:
        return cls(cfg.recipe.get("policy", "MlpPolicy"), venv, seed=cfg.seed, tensorboard_log=tb, verbose=0, **kwargs)
    except (AssertionError, TypeError, ValueError, KeyError) as err:
        if isinstance(err, (InvalidArgumentError, SpaceNotSupportedError, UnknownChoiceError)):
            raise
        # SB3 checks its arguments with asserts (batch_size > 1, n_steps * n_envs > 1, ...): name the recipe.
        raise InvalidArgumentError(
            f"{cls.__name__} refuses the recipe's settings (policy {cfg.recipe.get('policy', 'MlpPolicy')!r}, kwargs "
            f"{cfg.recipe.get('kwargs', {})}): {type(err).__name__}: {err}: fix the entry with --set kwargs.<key>=... or --recipe",
            "set",
        ) from None


def _train_utility(cfg: TrainConfig, out: pathlib.Path) -> dict[str, Any]:
    from rad_wrappers.sb3 import RadDRN, RadDRNUtility

    assert cfg.value_model and cfg.regret_model  # _check_config
    value = DQN.load(cfg.value_model, device="cpu")
    regret = RadDRN.load(cfg.regret_model, device="cpu", custom_objects={"require_regret_env": False})
    env = make_env(cfg)()
    episodes = int(cfg.recipe.get("n_episodes", 500))
    util = RadDRNUtility(value, regret, env, policy=cfg.recipe.get("policy", "MlpPolicy"), n_episodes=episodes, seed=cfg.seed,
                         **model_kwargs(cfg.recipe.get("kwargs", {})))  # fmt: skip
    util.learn()
    atomic_write(out / "final.zip", lambda tmp: util.save(tmp), ".zip")
    return {"episodes": episodes}


#: The config entries a resumed run may change: the total (a larger --timesteps extends a run), the
#: checkpoint interval and the spelling of --out. Every other one must match config.json.
RESUMABLE = ("timesteps", "checkpoint_freq", "out")
#: config.json's entries → the option that sets them (for messages).
_CONFIG_OPTIONS = {"algo": "--algo", "env": "--env", "seed": "--seed", "recipe": "--set/--recipe", "value_model": "--value-model",
                   "regret_model": "--regret-model"}  # fmt: skip


def _differences(ours: Any, theirs: Any, prefix: str = "") -> list[tuple[str, Any, Any]]:
    """The entries where two JSON-like values differ, as ``(dotted key, ours, theirs)``."""
    if isinstance(ours, dict) and isinstance(theirs, dict):
        out: list[tuple[str, Any, Any]] = []
        for key in sorted(set(ours) | set(theirs), key=str):
            out += _differences(ours.get(key), theirs.get(key), f"{prefix}{key}.")
        return out
    return [] if ours == theirs else [(prefix.rstrip("."), ours, theirs)]


def _check_resume(cfg: TrainConfig, saved: dict[str, Any], path: pathlib.Path) -> None:
    """Refuses to resume the run of ``config.json`` (``saved``) with other options than it was started with."""
    ours = json.loads(json.dumps(asdict(cfg), default=str))
    for key, option in _CONFIG_OPTIONS.items():
        diff = _differences(ours.get(key), saved.get(key))
        if not diff:
            continue
        if key == "recipe":
            where = "; ".join(f"{k}: {a!r} here, {b!r} in the run" for k, a, b in diff[:4])
            raise InvalidArgumentError(
                f"--resume: the recipe differs from the run's ({path}): {where}: pass the --set/--recipe options the run "
                "was started with (its config.json holds the recipe it used), or another --out for a new run",
                "set",
            )
        raise InvalidArgumentError(
            f"--resume: {option} {ours.get(key)!r} differs from the run's {option} {saved.get(key)!r} ({path}): "
            f"pass {option} {saved.get(key)} to continue it, or another --out for a new run",
            key.replace("_", "-"),
        )


def _check_config(cfg: TrainConfig) -> None:
    """The options of ``cfg`` checked before anything is written or built."""
    check_choice(cfg.algo, "algo", ALGOS)
    if cfg.algo != "rad-drn-util":
        check_int(cfg.timesteps, "timesteps", 1, meaning="total env steps")
    check_int(cfg.seed, "seed", 0, maximum=2**32 - 1, meaning="numpy's seeds are 32-bit")
    check_int(cfg.checkpoint_freq, "checkpoint_freq", 1, meaning="steps between checkpoints")
    if cfg.algo != "rad-drn-util":
        for opt, value in (("value-model", cfg.value_model), ("regret-model", cfg.regret_model)):
            if value is not None:
                raise InvalidArgumentError(f"--{opt} applies to --algo rad-drn-util only, not {cfg.algo}: drop it", opt)
        return
    if not cfg.value_model or not cfg.regret_model:
        raise InvalidArgumentError(
            "--algo rad-drn-util needs --value-model (a trained DQN) and --regret-model (a trained RAD-DRN): train them first with rad train",
            "value-model" if not cfg.value_model else "regret-model",
        )
    for opt, path in (("value-model", cfg.value_model), ("regret-model", cfg.regret_model)):
        if not os.path.isfile(path):
            raise InvalidArgumentError(f"--{opt} {path} does not exist: pass the final.zip of an earlier rad train run", opt)


def _check_action_space(cfg: TrainConfig) -> None:
    """Refuses an algorithm that cannot act in the env's action space (RAD-DRN on Pendulum-v1), before training."""
    env = make_task_env(cfg.env, purpose="eval")
    try:
        space = env.action_space
    finally:
        env.close()
    if supports(cfg.algo, space):
        return
    from rad_wrappers.harness.registry import spec

    fits = [a for a in ALGOS if a != "rad-drn-util" and supports(a, space)]
    s = spec(cfg.algo)
    kind = " and ".join(k for k, ok in (("Discrete", s.discrete), ("Box", s.continuous)) if ok)
    raise SpaceNotSupportedError(
        f"--algo {cfg.algo} acts in {kind} action spaces only, and {cfg.env} has the action space {space}: "
        f"use --algo {' or '.join(fits) if fits else 'another algorithm'}",
        "algo",
    )


def load_checkpoint(cls: type[BaseAlgorithm], path: pathlib.Path, venv: VecEnv, tb: str) -> BaseAlgorithm:
    """The checkpoint at ``path`` loaded onto ``venv``; a typed error naming it when it cannot be read
    (a file cut short by a full disk, or one another algorithm wrote)."""
    try:
        return cls.load(path, env=venv, device="cpu", tensorboard_log=tb)
    except Exception as err:  # SB3 raises zipfile, pickle, KeyError and ValueError errors
        if isinstance(err, (InvalidArgumentError, SpaceNotSupportedError, UnknownChoiceError)):
            raise
        raise InvalidArgumentError(
            f"--resume: cannot load the checkpoint {path} as {cls.__name__} ({type(err).__name__}: {err}): "
            "remove it to resume from the one before, or pass another --out",
            "resume",
        ) from None


def _note(message: str) -> None:
    warnings.warn(message, UserWarning, stacklevel=3)


def steps_to_train(model: BaseAlgorithm, timesteps: int) -> int:
    """The step count ``model.learn`` will reach for a ``timesteps`` total, warning when it is not ``timesteps``:
    an on-policy model collects whole rollouts of ``n_steps x n_envs`` steps, so it rounds the rest up."""
    remaining = timesteps - model.num_timesteps
    if remaining <= 0:
        _note(f"the run is at step {model.num_timesteps} already, --timesteps {timesteps}: nothing to train (a larger --timesteps extends it)")
        return int(model.num_timesteps)
    if isinstance(model, OnPolicyAlgorithm):
        rollout = model.n_steps * model.n_envs
        if remaining % rollout:
            total = model.num_timesteps + -(-remaining // rollout) * rollout
            _note(
                f"{type(model).__name__} collects whole rollouts of n_steps x n_envs = {model.n_steps} x {model.n_envs} = {rollout} steps: "
                f"--timesteps {timesteps} trains {total} steps (pass a multiple of {rollout} to train exactly that many)"
            )
            return int(total)
    return int(timesteps)


def train(cfg: TrainConfig, resume: bool = False, progress: bool = True) -> dict[str, Any]:
    """Runs (or resumes) a training run; returns the summary written to ``summary.json``.

    Every option is checked before anything is written: a typed error (``err.arg`` the option) for a
    bad value, an algorithm that cannot act in the env's action space, an ``--out`` that cannot be a
    folder, ``resume`` without a run to resume, or a resume with other options than the run's
    (:data:`RESUMABLE` may change). A PPO total that is not a whole number of rollouts warns with the
    number of steps it trains. An interrupt (Ctrl-C) saves what can be saved and re-raises the
    ``KeyboardInterrupt`` with ``checkpoint``, ``step`` and ``checkpoint_freq`` set (:func:`interrupted_message`).
    """
    _check_config(cfg)
    out = pathlib.Path(cfg.out)
    check_output_dir(out, "out")
    ckpt_dir = out / "checkpoints"
    config_path = out / "config.json"
    if resume:
        if not config_path.is_file():
            what = "does not exist" if not out.exists() else "holds no rad train run (no config.json)"
            raise InvalidArgumentError(
                f"--out {out} {what}, so there is nothing to resume: drop --resume to start a fresh run there", "resume"
            )
        try:
            saved = json.loads(config_path.read_text())
        except (OSError, ValueError) as err:
            raise InvalidArgumentError(f"--resume: {config_path} is not a rad train config ({err}): pass another --out", "out") from None
        _check_resume(cfg, saved, config_path)
        names = {f.name for f in fields(TrainConfig)}
        changed = [(k, saved.get(k), getattr(cfg, k)) for k in ("timesteps", "checkpoint_freq") if saved.get(k) != getattr(cfg, k)]
        cfg = TrainConfig(**{**{k: v for k, v in saved.items() if k in names}, "timesteps": cfg.timesteps, "out": cfg.out,
                             "checkpoint_freq": cfg.checkpoint_freq})  # fmt: skip
    elif config_path.is_file():
        raise InvalidArgumentError(f"--out {out} holds a run already: pass --resume to continue it, or another --out", "out")
    else:
        changed = []
    _check_action_space(cfg)
    if cfg.algo == "rad-drn-util":
        if resume:
            _note("--algo rad-drn-util keeps no checkpoints: --resume trains it again from the start")
        atomic_write_json(config_path, asdict(cfg))
        summary = {"algo": cfg.algo, "env": cfg.env, **_train_utility(cfg, out)}
        atomic_write_json(out / "summary.json", summary)
        return summary
    venv = _vec_env(cfg)
    tb = str(out / "tb")
    found = _checkpoints(ckpt_dir) if resume else []
    if resume and not found:
        _note(f"--resume: {ckpt_dir} holds no checkpoint yet: the run starts over from step 0 with its config.json")
    if found:
        step, path = found[-1]
        stats = ckpt_dir / f"{Checkpoints.stats_prefix}_{step}.pkl"
        if isinstance(venv, VecNormalize) and stats.is_file():
            venv = VecNormalize.load(str(stats), venv.venv)  # the statistics the checkpoint was trained with
        model = load_checkpoint(_algo_class(cfg.algo), path, venv, tb)
        replay = ckpt_dir / f"replay_{step}.pkl"
        if isinstance(model, OffPolicyAlgorithm) and replay.is_file():
            model.load_replay_buffer(replay)
    else:
        model = _build(cfg, venv, tb)
    for key, before, now in changed:
        _note(f"--resume: --{key.replace('_', '-')} is {now} now ({before} when the run started); the run goes on with {now}")
    # Written once the model is built: a start that fails on its settings leaves no run behind to refuse.
    atomic_write_json(config_path, asdict(cfg))
    remaining = cfg.timesteps - model.num_timesteps
    total = steps_to_train(model, cfg.timesteps)
    checkpoints = Checkpoints(ckpt_dir, cfg.checkpoint_freq)
    callbacks: list[BaseCallback] = [checkpoints]
    if progress:
        callbacks.append(Progress(total))
    try:
        if remaining > 0:
            model.learn(remaining, callback=CallbackList(callbacks), reset_num_timesteps=not found, tb_log_name=cfg.algo)
    except KeyboardInterrupt as interrupt:
        saved_now = checkpoints.save_on_interrupt() if getattr(checkpoints, "model", None) is not None else None
        interrupt.checkpoint = saved_now  # type: ignore[attr-defined]
        interrupt.step = int(model.num_timesteps)  # type: ignore[attr-defined]
        interrupt.checkpoint_freq = cfg.checkpoint_freq  # type: ignore[attr-defined]
        interrupt.checkpoint_dir = str(ckpt_dir)  # type: ignore[attr-defined]
        raise
    atomic_write(out / "final.zip", lambda tmp: model.save(tmp), ".zip")
    _save_stats(model.get_env(), out / VECNORMALIZE)
    returns = [ep["r"] for ep in model.ep_info_buffer] if model.ep_info_buffer else []
    summary = {
        "algo": cfg.algo,
        "env": cfg.env,
        "timesteps": int(model.num_timesteps),
        "recent_episodes": len(returns),
        "recent_return_mean": float(np.mean(returns)) if returns else None,
        "recent_return_std": float(np.std(returns)) if returns else None,
    }
    atomic_write_json(out / "summary.json", summary)
    venv.close()
    return summary


def main(argv: list[str] | None = None) -> None:
    """Entry point of ``rad train`` (the parser is :func:`rad_wrappers.cli.build_parser` ``("train")``)."""
    from rad_wrappers.cli import run

    run("train", argv)


if __name__ == "__main__":
    main()
