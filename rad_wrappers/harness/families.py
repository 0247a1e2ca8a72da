"""The env-family taxonomy of an env id: which recipe, which registering import, which attack interval.

One function answers "what kind of env is this id" for the whole toolkit (``rad train``'s recipe,
``rad eval``'s ``t_adv``, the env factory's Atari stack, the bench suites):

- ``highway``: highway-env's ids (``highway-fast-v0``, ``merge-v0``, ...) and their ``rad/`` twins;
- ``mujoco``: Gymnasium's MuJoCo locomotion and manipulation ids;
- ``atari``: ``ALE/<Game>-v5`` and the ``<Game>NoFrameskip-v4`` ids;
- ``dmc``: the dm-control suite through shimmy, ``dm_control/<domain>-<task>-v0``;
- ``classic``: everything else (classic control, ``rad/RiskyPath-v0``, user envs).

:func:`rad_wrappers.snapshots.family_of` answers a different question (how to snapshot a live env
object) and stays there.
"""

from __future__ import annotations

import re

import gymnasium as gym

from rad_wrappers.error import InvalidArgumentError

__all__ = ["FAMILIES", "env_family", "register_env_family", "default_t_adv"]

#: The families :func:`env_family` returns.
FAMILIES = ("highway", "mujoco", "atari", "dmc", "classic")

_HIGHWAY = re.compile(r"^(highway|highway-fast|merge|roundabout|intersection|racetrack|exit|two-way|u-turn|lane-keeping|parking)-v\d+$")
_MUJOCO = re.compile(
    r"^(Hopper|Walker2d|HalfCheetah|Ant|Humanoid|HumanoidStandup|Swimmer|Reacher|Pusher|InvertedPendulum|InvertedDoublePendulum)-v\d+$"
)


def env_family(env_id: str) -> str:
    """The family of ``env_id``: ``highway``, ``mujoco``, ``atari``, ``dmc`` or ``classic``.

    Example:
        >>> [env_family(i) for i in ("rad/highway-fast-v0", "Hopper-v5", "ALE/Pong-v5", "dm_control/walker-walk-v0", "CartPole-v1")]
        ['highway', 'mujoco', 'atari', 'dmc', 'classic']
    """
    if not isinstance(env_id, str) or not env_id:
        raise InvalidArgumentError(f"`env_id` must be a registered Gymnasium id, got {env_id!r}", "env_id")
    if env_id.startswith("ALE/") or env_id.endswith("NoFrameskip-v4"):
        return "atari"
    if env_id.startswith("dm_control/"):
        return "dmc"
    if _HIGHWAY.match(env_id.removeprefix("rad/")):
        return "highway"
    if _MUJOCO.match(env_id):
        return "mujoco"
    return "classic"


def register_env_family(env_id: str) -> None:
    """Does the imports that register ``env_id`` with Gymnasium: highway-env for its ids, ale-py for
    Atari, shimmy for ``dm_control/`` (``gym.make`` raises ``NamespaceNotFound`` without it); the
    ``rad/`` ids register on ``import rad_wrappers``.

    Raises:
        InvalidArgumentError: the package the id needs is not installed (``arg="env_id"``).
    """
    family = env_family(env_id)
    try:
        if family == "highway" and not env_id.startswith("rad/"):
            import highway_env  # type: ignore[import-untyped]  # noqa: F401  (registers the envs)
        elif family == "atari":
            import ale_py

            gym.register_envs(ale_py)
        elif family == "dmc":
            import shimmy  # type: ignore[import-untyped]  # noqa: F401  (registers the dm_control/ ids)
    except ImportError as err:
        raise InvalidArgumentError(
            f"{env_id!r} needs {err.name}: install it (pip install highway-env / ale-py / 'shimmy[dm-control]')", "env_id"
        ) from None
    if env_id.startswith("rad/"):
        import rad_wrappers.envs  # noqa: F401  (registers the rad/ ids)


def default_t_adv(env_id: str) -> int:
    """The paper's attack interval: 2 on highway, 5 on Atari; 1 (every step, as SA-PPO evaluates MuJoCo) elsewhere."""
    return {"highway": 2, "atari": 5}.get(env_family(env_id), 1)
