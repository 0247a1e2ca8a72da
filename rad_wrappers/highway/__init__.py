"""A Rust twin of highway-env: the same scenes, steps and outputs, hundreds of times faster.

- :class:`TwinEnv` (``gym.make("rad/highway-fast-v0")``, and ``rad/highway-v0``, ``rad/merge-v0``,
  ``rad/roundabout-v0``, ``rad/intersection-v0``): one env over the Rust simulator, with
  highway-env's config keys, spaces, rewards, ``info`` and ``reset(seed)`` scenes.
- :class:`TwinVectorEnv` (``gym.make_vec("rad/highway-fast-v0", num_envs=N, threads=T)``): N members
  stepped in one Rust call, the GIL released, gymnasium's next-step autoreset.
- :func:`from_highway_env` / :func:`to_highway_env`: copy a live highway-env env's state into a twin
  and back (:mod:`rad_wrappers.highway.state`).

Importing this package registers the ids with gymnasium; it imports neither highway-env nor the
simulator (they load on first use). See docs/highway-twin.md.
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Any

import gymnasium as gym

if TYPE_CHECKING:
    from rad_wrappers.highway.env import TwinEnv
    from rad_wrappers.highway.state import from_highway_env, to_highway_env
    from rad_wrappers.highway.vector import TwinVectorEnv

__all__ = ["TwinEnv", "TwinVectorEnv", "from_highway_env", "to_highway_env", "TWIN_IDS", "HIGHWAY_IDS"]

HIGHWAY_IDS = ("highway-fast-v0", "highway-v0", "merge-v0", "roundabout-v0", "intersection-v0")
"""The highway-env ids the twin covers."""

TWIN_IDS = tuple(f"rad/{env_id}" for env_id in HIGHWAY_IDS)
"""The gymnasium ids of the twin: ``rad/`` + the highway-env id."""

# highway-env registers these ids without a step limit: the envs truncate themselves by `duration`.
for _env_id, _twin_id in zip(HIGHWAY_IDS, TWIN_IDS):
    if _twin_id not in gym.registry:
        gym.register(
            id=_twin_id,
            entry_point="rad_wrappers.highway.env:TwinEnv",
            vector_entry_point="rad_wrappers.highway.vector:TwinVectorEnv",
            kwargs={"env_id": _env_id},
        )

_LAZY = {
    "TwinEnv": "rad_wrappers.highway.env",
    "TwinVectorEnv": "rad_wrappers.highway.vector",
    "from_highway_env": "rad_wrappers.highway.state",
    "to_highway_env": "rad_wrappers.highway.state",
}


def __getattr__(name: str) -> Any:
    if name in _LAZY:
        import importlib

        value = getattr(importlib.import_module(_LAZY[name]), name)
        globals()[name] = value
        return value
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
