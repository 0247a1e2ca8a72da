"""What an SB3 model zip holds, checked before SB3 unpacks it.

``RadDRN.load`` and ``RadPPO.load`` call :func:`check_saved_model` first, so a zip written by another
algorithm, or a truncated or damaged file, gives an :class:`~rad_wrappers.error.InvalidArgumentError`
naming the path and what it holds, instead of an assertion or an ``AttributeError`` from deep
inside SB3's loader.
"""

from __future__ import annotations

import io
import json
import os
import pathlib
import zipfile
import zlib
from typing import Any

from rad_wrappers.error import InvalidArgumentError

__all__ = ["check_saved_model", "saved_by"]

#: What each of the project's loaders reads, and what else a user may have meant.
_LOADERS = {
    "RadDRN": "rad_wrappers.sb3.RadDRN.load",
    "RadPPO": "rad_wrappers.sb3.RadPPO.load",
    "RadDRNUtility": "rad_wrappers.sb3.RadDRNUtility.load",
}
_OTHER_LOADERS = {
    "DQN": "stable_baselines3.DQN.load",
    "PPO": "stable_baselines3.PPO.load",
    "A2C": "stable_baselines3.A2C.load",
    "SAC": "stable_baselines3.SAC.load",
    "TD3": "stable_baselines3.TD3.load",
    "RadDRN": "rad_wrappers.sb3.RadDRN.load",
    "RadPPO": "rad_wrappers.sb3.RadPPO.load",
    "RadDRNUtility": "rad_wrappers.sb3.RadDRNUtility.load",
}


def _policy_module(data: dict[str, Any]) -> str:
    policy = data.get("policy_class")
    return str(policy.get("__module__", "")) if isinstance(policy, dict) else ""


def saved_by(data: dict[str, Any], names: list[str] | None = None) -> str:
    """The algorithm that wrote an SB3 zip, from its ``data`` record (and member ``names``): ``"RadPPO"``,
    ``"RadDRN"``, ``"DQN"``, ``"PPO"``, ``"A2C"``, ``"SAC"``, ``"TD3"``, ``"RadDRNUtility"`` or ``"unknown"``."""
    keys = set(data)
    module = _policy_module(data)
    if names is not None and "utility.json" in names:
        return "RadDRNUtility"
    if {"regret_source", "ccer_weight_max"} <= keys:
        return "RadPPO"
    if {"loss", "require_regret_env"} <= keys or module == "rad_wrappers.sb3.drn":
        return "RadDRN"
    if "target_entropy" in keys:
        return "SAC"
    if "policy_delay" in keys:
        return "TD3"
    if "exploration_schedule" in keys or module == "stable_baselines3.dqn.policies":
        return "DQN"
    if "clip_range" in keys:
        return "PPO"
    if "rollout_buffer_class" in keys:
        return "A2C"
    return "unknown"


def _resolve(path: str | os.PathLike[str]) -> pathlib.Path:
    """``path``, or ``path.zip`` as SB3's loader tries; an error naming both when neither is a file."""
    p = pathlib.Path(path)
    if p.is_file():
        return p
    zipped = p.with_name(p.name + ".zip") if p.suffix != ".zip" else p
    if zipped.is_file():
        return zipped
    also = f" (nor {str(zipped)!r})" if zipped != p else ""
    raise InvalidArgumentError(f"no model file at {str(p)!r}{also}: pass the .zip written by model.save", "path")


def _read(source: Any, shown: str) -> tuple[dict[str, Any], list[str]]:
    """The ``data`` record and member names of the zip ``source``; a damaged file raises."""
    try:
        with zipfile.ZipFile(source) as archive:
            names = archive.namelist()
            broken = archive.testzip()
            if broken is not None:
                raise InvalidArgumentError(
                    f"{shown} is damaged: its member {broken!r} fails its checksum; save the model again or use an intact copy",
                    "path",
                )
            if "utility.json" in names:
                return {}, names
            if "data" not in names or "policy.pth" not in names:
                missing = [n for n in ("data", "policy.pth") if n not in names]
                raise InvalidArgumentError(
                    f"{shown} is a zip without {missing}: it is not a model saved by stable-baselines3's model.save", "path"
                )
            data = json.loads(archive.read("data").decode("utf-8"))
    except InvalidArgumentError:
        raise
    except (zipfile.BadZipFile, zipfile.LargeZipFile, EOFError, zlib.error, UnicodeDecodeError, json.JSONDecodeError, OSError) as err:
        raise InvalidArgumentError(
            f"{shown} is damaged or truncated ({type(err).__name__}: {err}): it is not a complete model zip; "
            "save the model again or use an intact copy",
            "path",
        ) from None
    if not isinstance(data, dict):
        raise InvalidArgumentError(f"{shown} is damaged: its `data` record is not a mapping; save the model again", "path")
    return data, names


def check_saved_model(path: Any, expected: str) -> None:
    """Raise :class:`InvalidArgumentError` (``arg="path"``) unless ``path`` is an intact zip saved by ``expected``.

    Args:
        path: a file path (``.zip`` optional, as for SB3) or a binary file object (left where it was).
        expected: ``"RadDRN"``, ``"RadPPO"`` or ``"RadDRNUtility"``.
    """
    if isinstance(path, io.IOBase) or hasattr(path, "read"):
        shown = "the model file object"
        where = path.tell() if hasattr(path, "tell") else None
        try:
            data, names = _read(path, shown)
        finally:
            if where is not None:
                path.seek(where)
    else:
        resolved = _resolve(path)
        shown = repr(str(resolved))
        data, names = _read(resolved, shown)
    found = saved_by(data, names)
    if found != expected:
        holds = "a model of an algorithm it does not recognise" if found == "unknown" else f"a {found} model"
        hint = f"load it with {_OTHER_LOADERS[found]}" if found in _OTHER_LOADERS else "load it with the algorithm that saved it"
        raise InvalidArgumentError(
            f"{shown} holds {holds}, not a {expected} model: {hint} (or pass the zip a {expected} saved to {_LOADERS[expected]})",
            "path",
        )
