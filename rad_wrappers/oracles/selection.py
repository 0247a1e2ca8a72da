"""Work in progress: for_env."""

from __future__ import annotations

from typing import Any


def for_env(env: Any, **kwargs: Any) -> Any:
    """Not yet implemented."""
    raise NotImplementedError
