"""Atomic file writes: every result, checkpoint and model file goes through :func:`atomic_write`."""

from __future__ import annotations

import json
import os
import tempfile
from typing import Any, Callable


def atomic_write(path: str | os.PathLike[str], write: Callable[[str], None], suffix: str = "") -> None:
    """``write(tmp)`` to a temporary file beside ``path``, flush it to disk, then rename it over ``path``.

    A reader sees the old file or the new one, never half of one; an error leaves no temporary file.
    ``suffix`` keeps libraries that append an extension (SB3's ``save`` adds ``.zip``) on the same name.
    The file gets the usual permissions (``0o666`` less the umask), not ``mkstemp``'s private ones.
    """
    path = os.fspath(path)
    folder = os.path.dirname(os.path.abspath(path))
    os.makedirs(folder, exist_ok=True)
    fd, tmp = tempfile.mkstemp(prefix=f".{os.path.basename(path)}.", suffix=suffix, dir=folder)
    os.close(fd)
    try:
        write(tmp)
        with open(tmp, "rb") as f:
            os.fsync(f.fileno())
        umask = os.umask(0)
        os.umask(umask)
        os.chmod(tmp, 0o666 & ~umask)
        os.replace(tmp, path)
    except BaseException:
        if os.path.exists(tmp):
            os.unlink(tmp)
        raise


def atomic_write_text(path: str | os.PathLike[str], text: str) -> None:
    """``text`` written to ``path`` atomically (UTF-8)."""

    def write(tmp: str) -> None:
        with open(tmp, "w", encoding="utf-8") as f:
            f.write(text)

    atomic_write(path, write, os.path.splitext(os.fspath(path))[1])


def atomic_write_json(path: str | os.PathLike[str], data: Any) -> None:
    """``data`` as indented JSON, written atomically."""
    atomic_write_text(path, json.dumps(data, indent=2, default=str))


def check_output_dir(path: str | os.PathLike[str], arg: str = "out") -> None:
    """Refuses, before any work, an output folder that could not be written: ``path`` (or the nearest
    folder above it that exists, when it is still to be created) must be a writable folder.

    Raises:
        InvalidArgumentError: ``path`` is a file, lies under a file, or is not writable (``err.arg`` is ``arg``).
    """
    from rad_wrappers.error import InvalidArgumentError

    option = "--" + arg.replace("_", "-")
    if not isinstance(path, (str, os.PathLike)) or not os.fspath(path):
        raise InvalidArgumentError(f"{option} must be a folder path, got {path!r}", arg)
    target = os.path.abspath(os.fspath(path))
    if os.path.exists(target) and not os.path.isdir(target):
        raise InvalidArgumentError(f"{option} {os.fspath(path)} is a file: {option} takes a folder (created if needed); pass another path", arg)
    probe = target
    while not os.path.exists(probe):
        probe = os.path.dirname(probe)
    if not os.path.isdir(probe):
        raise InvalidArgumentError(f"{option} {os.fspath(path)} cannot be created: {probe} is a file, not a folder; pass another path", arg)
    if not os.access(probe, os.W_OK | os.X_OK):
        raise InvalidArgumentError(f"{option} {os.fspath(path)}: {probe} is not writable; pass a folder you can write to", arg)
