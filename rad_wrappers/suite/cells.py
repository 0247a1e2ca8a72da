"""The bench's unit of work: a cell, its key, its folder and how to run one.

A cell trains a model (``train``), trains a worst-case adversary against a trained model
(``adversary``) or evaluates a model under one attack setting, one repeat, on one env
(``eval``). Its *spec* is a JSON-able dict with everything it depends on: the resolved recipe,
the steps, the seeds, the env, the algorithm and, for dependent cells, the ids of the cells it
depends on (which carry their keys). The key is a hash of the spec, so a changed recipe, budget
or seed gives a new cell (and retrains), and the same spec finds its finished cell again.

A cell lives in ``OUT/cells/<kind>/<readable-name>-<key>/``. Its result, ``done.json``, is written
atomically last: a folder without it is unfinished. An unfinished train cell resumes from its
checkpoints (``train(cfg, resume=True)``), an adversary from its own. :func:`run_cell` is a plain
top-level function of a JSON-able payload, so it runs the same in this process, in a spawned
worker process or as a Ray task; it pins torch to one thread and derives every seed from the spec,
so the numbers do not depend on where it ran.
"""

from __future__ import annotations

import hashlib
import json
import os
import pathlib
import time
from dataclasses import dataclass, field
from typing import Any

from rad_wrappers._io import atomic_write_json

__all__ = ["Cell", "SPEC_VERSION", "cell_key", "run_cell", "read_done", "DONE"]

#: Bumped when a cell's meaning changes, so old cells are not reused for new ones.
SPEC_VERSION = 1
#: The result file of a finished cell.
DONE = "done.json"


def cell_key(spec: dict[str, Any]) -> str:
    """The first 12 hex digits of the SHA-256 of ``spec`` as canonical JSON (sorted keys)."""
    text = json.dumps({"version": SPEC_VERSION, **spec}, sort_keys=True, separators=(",", ":"), default=str)
    return hashlib.sha256(text.encode()).hexdigest()[:12]


def _safe(text: str) -> str:
    return "".join(c if c.isalnum() or c in "-_." else "_" for c in text)


@dataclass(frozen=True)
class Cell:
    """One cell of the bench.

    Attributes:
        kind: ``train``, ``adversary`` or ``eval``.
        name: the readable part of its folder name.
        spec: its full configuration (hashed into its key).
        deps: role → id of each cell it needs (``victim``, ``adversary``, ``value``, ``regret``).
    """

    kind: str
    name: str
    spec: dict[str, Any]
    deps: dict[str, str] = field(default_factory=dict)

    @property
    def key(self) -> str:
        """:func:`cell_key` of the spec and the dependencies."""
        return cell_key({"kind": self.kind, "spec": self.spec, "deps": self.deps})

    @property
    def id(self) -> str:
        """``<kind>/<name>-<key>``: its folder under ``OUT/cells``."""
        return f"{self.kind}/{_safe(self.name)}-{self.key}"

    def folder(self, root: str | os.PathLike[str]) -> pathlib.Path:
        """Its folder under ``root/cells``."""
        return pathlib.Path(root) / "cells" / self.id

    def payload(self, root: str | os.PathLike[str]) -> dict[str, Any]:
        """What :func:`run_cell` takes: the spec, its folder and the folders of its dependencies."""
        return {
            "id": self.id,
            "kind": self.kind,
            "name": self.name,
            "spec": self.spec,
            "dir": str(self.folder(root)),
            "deps": {role: str(pathlib.Path(root) / "cells" / dep) for role, dep in self.deps.items()},
        }


def read_done(folder: str | os.PathLike[str]) -> dict[str, Any] | None:
    """The result of the finished cell in ``folder``, or ``None`` when it is not finished."""
    path = pathlib.Path(folder) / DONE
    if not path.is_file():
        return None
    try:
        data = json.loads(path.read_text())
    except (OSError, ValueError):
        return None
    return data if isinstance(data, dict) else None


def _need(folder: str) -> dict[str, Any]:
    done = read_done(folder)
    if done is None:
        from rad_wrappers.error import InternalError

        raise InternalError(f"the cell {folder} is needed but not finished (a dependency ran out of order)")
    return done


def _path(folder: str, rel: str | None) -> str | None:
    return None if rel is None else str(pathlib.Path(folder) / rel)


# -- the kinds ---------------------------------------------------------------------


def _run_train(spec: dict[str, Any], out: pathlib.Path, deps: dict[str, str]) -> dict[str, Any]:
    if spec["method"] == "rad-cht":
        from rad_wrappers.sb3.cht import CHT

        c = spec["cht"]
        summary = CHT(spec["env"], agent=c["agent"], levels=c["levels"], out=out, agent_timesteps=c["agent_timesteps"],
                      adversary_timesteps=c["adversary_timesteps"], episodes=c["episodes"], seed=spec["seed"], progress=False).run()  # fmt: skip
        final = pathlib.Path(summary["final_agent"])
        return {"model": os.path.relpath(final, out), "algo": c["agent"], "vec_normalize": None,
                "summary": {"crossplay": summary.get("crossplay"), "trained": summary.get("trained")}}  # fmt: skip
    from rad_wrappers.train import TrainConfig, train

    extra: dict[str, Any] = {}
    if spec["algo"] == "rad-drn-util":
        extra = {"value_model": _path(deps["value"], _need(deps["value"])["model"]),
                 "regret_model": _path(deps["regret"], _need(deps["regret"])["model"])}  # fmt: skip
    cfg = TrainConfig(spec["algo"], spec["env"], int(spec["timesteps"]), int(spec["seed"]), str(out), spec["recipe"],
                      checkpoint_freq=int(spec["checkpoint_freq"]), **extra)  # fmt: skip
    summary = train(cfg, resume=(out / "config.json").is_file(), progress=False)
    vec = "vecnormalize.pkl" if (out / "vecnormalize.pkl").is_file() else None
    return {"model": "final.zip", "algo": spec["algo"], "vec_normalize": vec, "summary": summary}


def _run_adversary(spec: dict[str, Any], out: pathlib.Path, deps: dict[str, str]) -> dict[str, Any]:
    from rad_wrappers.attack_train import AttackTrainConfig, attack_train

    victim = _need(deps["victim"])
    cfg = AttackTrainConfig(
        victim=str(_path(deps["victim"], victim["model"])), env=spec["env"], kind=spec["adversary_kind"], algo=spec["recipe"]["algo"],
        victim_algo=victim["algo"], eps=float(spec["eps"]), timesteps=int(spec["timesteps"]), seed=int(spec["seed"]), out=str(out),
        recipe=spec["recipe"], checkpoint_freq=int(spec["checkpoint_freq"]), vec_normalize=_path(deps["victim"], victim.get("vec_normalize")),
        victim_eps=float(spec["victim_eps"]),
    )  # fmt: skip
    summary = attack_train(cfg, resume=(out / "config.json").is_file(), progress=False)
    return {"model": "final.zip", "summary": summary}


def _run_eval(spec: dict[str, Any], out: pathlib.Path, deps: dict[str, str]) -> dict[str, Any]:
    from rad_wrappers.evaluate import EvalProtocol, load_model, run_protocol

    victim = _need(deps["victim"])
    model = load_model(str(_path(deps["victim"], victim["model"])), victim["algo"])
    protocol = EvalProtocol(spec["eval_env"], repeat=int(spec["repeat"]), **spec["evaluate"])
    adversary = _path(deps["adversary"], _need(deps["adversary"])["model"]) if "adversary" in deps else None
    result = run_protocol(model, protocol, vec_normalize=_path(deps["victim"], victim.get("vec_normalize")), adversary=adversary, algo=spec["method"])
    keys = ("episode", "seed", "return", "length", "attacks", "action_changed")
    return {"episodes": [{k: r[k] for k in keys} for r in result.rows], "summary": result.summary, "config": result.config}


_RUNNERS = {"train": _run_train, "adversary": _run_adversary, "eval": _run_eval}


def run_cell(payload: dict[str, Any]) -> dict[str, Any]:
    """Runs the cell of ``payload`` (:meth:`Cell.payload`) unless it is finished; returns its ``done.json``.

    Torch runs on one thread while it runs (the numbers are then the same in any process).
    The result gets ``"seconds"`` (this run's wall time; 0 for a finished cell) and ``"ran"``.
    """
    out = pathlib.Path(payload["dir"])
    done = read_done(out)
    if done is not None:
        return {**done, "ran": False}
    import torch

    threads = torch.get_num_threads()
    torch.set_num_threads(1)
    start = time.perf_counter()
    try:
        out.mkdir(parents=True, exist_ok=True)
        result = _RUNNERS[payload["kind"]](payload["spec"], out, payload["deps"])
    finally:
        torch.set_num_threads(threads)
    result = {"id": payload["id"], "kind": payload["kind"], "name": payload["name"], "spec": payload["spec"],
              "seconds": time.perf_counter() - start, **result}  # fmt: skip
    atomic_write_json(out / DONE, result)
    return {**result, "ran": True}
