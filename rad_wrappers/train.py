"""``rad train``: train DQN, PPO, RAD-DRN, RAD-DRN-util or RAD-PPO from a recipe, with resume.

    rad train --algo rad-ppo --env Hopper-v5 --timesteps 200000 --seed 0 --out runs/hopper-radppo

The recipe is ``agents/<family>.yaml`` (highway, mujoco, atari, classic: picked from the env id)
or ``--recipe PATH``; ``--set key=value`` overrides an entry of the algorithm's section
(``--set kwargs.learning_rate=1e-4``). The run directory holds:

- ``config.json``: the resolved configuration (written first; ``--resume`` reuses it);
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

``--resume`` continues from the newest checkpoint to the same ``--timesteps`` total.
"""

from __future__ import annotations

import copy
import json
import os
import pathlib
import re
import sys
from dataclasses import asdict, dataclass, field
from typing import Any, Callable, cast

import gymnasium as gym
import numpy as np
import yaml
from stable_baselines3 import DQN
from stable_baselines3.common.base_class import BaseAlgorithm
from stable_baselines3.common.callbacks import BaseCallback, CallbackList
from stable_baselines3.common.off_policy_algorithm import OffPolicyAlgorithm
from stable_baselines3.common.vec_env import DummyVecEnv, VecEnv, VecFrameStack, VecNormalize

from rad_wrappers._io import atomic_write, atomic_write_json
from rad_wrappers.cli import parse_eps
from rad_wrappers.error import InvalidArgumentError, UnknownChoiceError
from rad_wrappers.harness import algo_class, env_family, model_kwargs, register_env_family, vec_normalize_kwargs
from rad_wrappers.harness.envs import make_env as make_task_env
from rad_wrappers.harness.envs import member_seed
from rad_wrappers.harness.runs import VECNORMALIZE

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


def apply_overrides(recipe: dict[str, Any], overrides: list[str] | None) -> dict[str, Any]:
    """``recipe`` with each ``--set key.sub=value`` of ``overrides`` written into it (in place; returned)."""
    for item in overrides or []:
        if "=" not in item:
            raise InvalidArgumentError(f"--set {item!r} is not key=value: write e.g. --set kwargs.learning_rate=1e-4", "set")
        key, value = item.split("=", 1)
        node = recipe
        parts = key.strip().split(".")
        for part in parts[:-1]:
            node = node.setdefault(part, {})
            if not isinstance(node, dict):
                raise InvalidArgumentError(f"--set {key}: {part} is not a section of the recipe", "set")
        node[parts[-1]] = _coerce(value)
    return recipe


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
            f"{'continuous actions rule out the Q-learning algorithms; ' if 'mujoco' in file.name else ''}pick one of those or pass --recipe",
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
    return apply_overrides(recipe, overrides)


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
        ccer = cfg.recipe["ccer"]
        oracle: Any = "auto"
        if cfg.algo in ("rad-drn", "rad-ppo", "rad-drn-util"):
            from rad_wrappers.oracles import for_env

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
    """A tqdm progress bar over the run's total steps."""

    def __init__(self, total: int) -> None:
        super().__init__()
        self.total = total
        self.bar: Any = None

    def _on_training_start(self) -> None:
        from tqdm import tqdm

        self.bar = tqdm(total=self.total, initial=self.model.num_timesteps, unit="step", dynamic_ncols=True, file=sys.stderr)

    def _on_step(self) -> bool:
        self.bar.update(self.model.num_timesteps - self.bar.n)
        return True

    def _on_training_end(self) -> None:
        self.bar.close()


def _checkpoints(directory: pathlib.Path) -> list[tuple[int, pathlib.Path]]:
    found = []
    for p in directory.glob("step_*.zip"):
        m = re.fullmatch(r"step_(\d+)\.zip", p.name)
        if m:
            found.append((int(m.group(1)), p))
    return sorted(found)


def interrupted_message(directory: pathlib.Path) -> str:
    """What an interrupted run says: where its newest checkpoint is and how to resume, or that it has none."""
    found = _checkpoints(directory)
    if not found:
        return f"no checkpoint was written yet (the first comes after --checkpoint-freq steps); {directory.parent} starts over with --resume"
    return f"the newest checkpoint is {found[-1][1]} (step {found[-1][0]}); continue with the same command and --resume"


def _build(cfg: TrainConfig, venv: VecEnv, tb: str) -> BaseAlgorithm:
    cls = _algo_class(cfg.algo)
    kwargs = model_kwargs(cfg.recipe.get("kwargs", {}))
    return cls(cfg.recipe.get("policy", "MlpPolicy"), venv, seed=cfg.seed, tensorboard_log=tb, verbose=0, **kwargs)


def _train_utility(cfg: TrainConfig, out: pathlib.Path) -> dict[str, Any]:
    from rad_wrappers.sb3 import RadDRN, RadDRNUtility

    if not cfg.value_model or not cfg.regret_model:
        raise InvalidArgumentError(
            "--algo rad-drn-util needs --value-model (a trained DQN) and --regret-model (a trained RAD-DRN): train them first with rad train",
            "value-model",
        )
    for opt, p in (("value-model", cfg.value_model), ("regret-model", cfg.regret_model)):
        if not os.path.isfile(p):
            raise InvalidArgumentError(f"--{opt} {p} does not exist: pass the final.zip of an earlier rad train run", opt)
    value = DQN.load(cfg.value_model, device="cpu")
    regret = RadDRN.load(cfg.regret_model, device="cpu", custom_objects={"require_regret_env": False})
    env = make_env(cfg)()
    episodes = int(cfg.recipe.get("n_episodes", 500))
    util = RadDRNUtility(value, regret, env, policy=cfg.recipe.get("policy", "MlpPolicy"), n_episodes=episodes, seed=cfg.seed,
                         **model_kwargs(cfg.recipe.get("kwargs", {})))  # fmt: skip
    util.learn()
    atomic_write(out / "final.zip", lambda tmp: util.save(tmp), ".zip")
    return {"episodes": episodes}


def train(cfg: TrainConfig, resume: bool = False, progress: bool = True) -> dict[str, Any]:
    """Runs (or resumes) a training run; returns the summary written to ``summary.json``."""
    if cfg.algo not in ALGOS:
        raise UnknownChoiceError(f"unknown --algo {cfg.algo!r}: choose one of {ALGOS}", "algo")
    if cfg.timesteps < 1:
        raise InvalidArgumentError(f"--timesteps must be >= 1, got {cfg.timesteps}", "timesteps")
    out = pathlib.Path(cfg.out)
    ckpt_dir = out / "checkpoints"
    if resume and (out / "config.json").is_file():
        saved = json.loads((out / "config.json").read_text())
        saved.update({"timesteps": cfg.timesteps, "out": cfg.out})
        cfg = TrainConfig(**saved)
    elif (out / "config.json").is_file() and not resume:
        raise InvalidArgumentError(f"--out {out} holds a run already: pass --resume to continue it, or another --out", "out")
    atomic_write_json(out / "config.json", asdict(cfg))
    if cfg.algo == "rad-drn-util":
        summary = {"algo": cfg.algo, "env": cfg.env, **_train_utility(cfg, out)}
        atomic_write_json(out / "summary.json", summary)
        return summary
    venv = _vec_env(cfg)
    tb = str(out / "tb")
    found = _checkpoints(ckpt_dir) if resume else []
    if found:
        step, path = found[-1]
        stats = ckpt_dir / f"{Checkpoints.stats_prefix}_{step}.pkl"
        if isinstance(venv, VecNormalize) and stats.is_file():
            venv = VecNormalize.load(str(stats), venv.venv)  # the statistics the checkpoint was trained with
        model = _algo_class(cfg.algo).load(path, env=venv, device="cpu", tensorboard_log=tb)
        replay = ckpt_dir / f"replay_{step}.pkl"
        if isinstance(model, OffPolicyAlgorithm) and replay.is_file():
            model.load_replay_buffer(replay)
    else:
        model = _build(cfg, venv, tb)
    checkpoints = Checkpoints(ckpt_dir, cfg.checkpoint_freq)
    callbacks: list[BaseCallback] = [checkpoints]
    if progress:
        callbacks.append(Progress(cfg.timesteps))
    remaining = cfg.timesteps - model.num_timesteps
    try:
        if remaining > 0:
            model.learn(remaining, callback=CallbackList(callbacks), reset_num_timesteps=not found, tb_log_name=cfg.algo)
    except KeyboardInterrupt:
        checkpoints.save_on_interrupt()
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
