"""A ``rad train`` run directory, read back: the model, its algorithm, its VecNormalize statistics, its config."""

from __future__ import annotations

import json
import os
import pathlib
from dataclasses import dataclass
from typing import Any

from rad_wrappers.error import InvalidArgumentError

__all__ = ["Run", "load_run", "vec_normalize_path", "VECNORMALIZE"]

#: The VecNormalize statistics of a run (beside ``final.zip``); ``checkpoints/vecnormalize_<N>.pkl`` beside each checkpoint.
VECNORMALIZE = "vecnormalize.pkl"


@dataclass
class Run:
    """A trained run.

    Attributes:
        model: the loaded model (``final.zip`` or the checkpoint asked for).
        algo: its ``--algo`` name.
        vec_normalize: the path of the VecNormalize statistics it was trained under, or ``None``.
        config: the run's ``config.json`` (a :class:`~rad_wrappers.train.TrainConfig` as a dict).
        path: the model file.
    """

    model: Any
    algo: str
    vec_normalize: str | None
    config: dict[str, Any]
    path: str = ""


def _run_dir(model_path: pathlib.Path) -> pathlib.Path:
    parent = model_path.resolve().parent
    return parent.parent if parent.name == "checkpoints" else parent


def vec_normalize_path(model_path: str | os.PathLike[str]) -> str | None:
    """The VecNormalize statistics that belong to a model file of a run: ``checkpoints/vecnormalize_<N>.pkl``
    for ``checkpoints/step_<N>.zip``, the run's ``vecnormalize.pkl`` otherwise; ``None`` when there are none."""
    p = pathlib.Path(model_path)
    if p.suffix != ".zip" and not p.is_file():
        p = p.with_name(p.name + ".zip")
    if p.parent.name == "checkpoints" and p.stem.startswith("step_"):
        beside = p.parent / f"vecnormalize_{p.stem[5:]}.pkl"
        if beside.is_file():
            return str(beside)
    stats = _run_dir(p) / VECNORMALIZE
    return str(stats) if stats.is_file() else None


def load_run(run_dir: str | os.PathLike[str], model: str = "final.zip") -> Run:
    """The run in ``run_dir`` (written by ``rad train``): its ``model`` file loaded on the CPU, with its
    algorithm from ``config.json`` and its ``vecnormalize.pkl`` when it has one.

    Pass ``Run.vec_normalize`` to :func:`rad_wrappers.evaluate.evaluate` (``vec_normalize=``).

    Raises:
        InvalidArgumentError: ``run_dir`` has no ``config.json`` or no model file (``arg="run_dir"``).
    """
    from rad_wrappers.evaluate import load_model

    root = pathlib.Path(run_dir)
    cfg_path = root / "config.json"
    if not cfg_path.is_file():
        raise InvalidArgumentError(f"{root} has no config.json: pass the --out directory of a rad train run", "run_dir")
    try:
        config = json.loads(cfg_path.read_text())
    except (OSError, ValueError) as err:
        raise InvalidArgumentError(f"{cfg_path} is not a rad train config ({err})", "run_dir") from None
    if not isinstance(config, dict) or "algo" not in config:
        raise InvalidArgumentError(f"{cfg_path} names no algorithm: pass the --out directory of a rad train run", "run_dir")
    path = root / model
    if not path.is_file():
        raise InvalidArgumentError(f"{root} has no {model}: finish the run first (rad train ... --resume)", "run_dir")
    algo = str(config["algo"])
    return Run(model=load_model(str(path), algo), algo=algo, vec_normalize=vec_normalize_path(path), config=config, path=str(path))
