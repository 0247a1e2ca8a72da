"""Atomic writes: the old file survives a failed write, no temporary file is left, permissions are usual."""

from __future__ import annotations

import json
import os
import pathlib

import pytest

from rad_wrappers._io import atomic_write, atomic_write_json, atomic_write_text


def test_failed_write_keeps_the_old_file(tmp_path: pathlib.Path) -> None:
    target = tmp_path / "result.json"
    atomic_write_json(target, {"a": 1})

    def half_then_fail(tmp: str) -> None:
        with open(tmp, "w") as f:
            f.write('{"a": 2, "trunc')
        raise OSError("disk full")

    with pytest.raises(OSError, match="disk full"):
        atomic_write(target, half_then_fail, ".json")
    assert json.loads(target.read_text()) == {"a": 1}
    assert os.listdir(tmp_path) == ["result.json"]


def test_text_write_creates_folders_with_usual_permissions(tmp_path: pathlib.Path) -> None:
    target = tmp_path / "deep" / "er" / "out.csv"
    atomic_write_text(target, "x,y\n1,2\n")
    assert target.read_text() == "x,y\n1,2\n"
    umask = os.umask(0)
    os.umask(umask)
    assert target.stat().st_mode & 0o777 == 0o666 & ~umask
