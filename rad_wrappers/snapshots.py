"""Exact snapshots of a live env, for lookahead attacks (the critical-point attack).

``snapshot(env)`` captures everything the env's next steps depend on; ``restore(env, snap)``
puts the same env object back in that state, as often as wanted, so stepping it with the
same actions replays the same trajectory bit for bit. The env stays the same object (its
wrappers, viewer and the references users hold keep working).

What is captured, by env family (:func:`family_of`):

- ``"mujoco"`` (``gymnasium.envs.mujoco.MujocoEnv``): the integration state of
  ``mj_getState(model, data, mjSTATE_INTEGRATION)`` and a full ``mj_copyData`` copy of
  ``mjData``. The integration state alone misses the derived quantities (``xpos``,
  ``cfrc_ext``, contacts) that v5 envs read *before* stepping — Ant's forward reward uses the
  torso's ``xpos`` — so ``restore`` copies the whole ``mjData`` back in place; its integration
  state then equals the saved one exactly.
- ``"ale"`` (``ale_py.AtariEnv``): ``ale.cloneState(include_rng=True)`` / ``restoreState`` (the
  RNG is included because v5 envs repeat actions with probability 0.25). The ALE keeps the sticky
  action (the action applied on the last frame) outside ``ALEState``, so with sticky actions
  ``restore`` re-arms it: it acts ``last_action`` (given to :func:`snapshot`; NOOP when not given,
  which is right just after a reset) a few frames and restores the state again. The applied action
  differs from the last requested one only if every frame of the last step repeated the previous
  one (probability ``0.25**frameskip`` = 1/256 for v5); only then, and only if the first frame after
  the snapshot is itself a repeat, can a replay differ.
- ``"highway"`` (``highway_env`` ``AbstractEnv``): a deep copy of the unwrapped env (highway-env's
  own ``__deepcopy__``, which leaves the viewer out); ``restore`` deep-copies it again and moves
  its attributes into the live env, with the copy's back-references (observation and action
  types point at their env) re-pointed to the live env. The live env keeps its viewer and its
  ``observation_space``/``action_space`` objects (their samplers' random state is not env state).
- ``"dm_control"`` (a dm-control suite env through shimmy's ``DmControlCompatibilityV0``, the
  ``dm_control/<domain>-<task>-v0`` ids): a full ``mj_copyData`` copy of the physics' ``mjData``
  (``physics.get_state()`` alone misses the warm start and the derived quantities, so a replay from
  it drifts), the plain attributes of the ``control.Environment`` (step count, reset flag) and of its
  task (hopper's and cheetah's timeout counters), and the task's ``RandomState``.
- ``"twin"`` (the Rust twin of highway-env, :class:`rad_wrappers.highway.TwinEnv`): the simulator's own
  ``snapshot()`` / ``restore()`` (a clone of the whole Rust simulator, generator included).
- ``"generic"``: the same deep copy, but only after checking, on the first snapshot of an env,
  that a copy reproduces the next observation, reward and termination of the env itself and
  that the restored env does too (the check steps the env once and restores it).
  ``copy.deepcopy`` of a MuJoCo or ALE env silently builds a fresh env at time 0, which this
  check catches; those families never use it.

Every family also restores the env's ``np_random`` (its bit generator state, in place), the
plain attributes of the unwrapped env (counters, flags, arrays) and those of every wrapper
around it: the ``TimeLimit`` counter ``_elapsed_steps``, ``OrderEnforcing``'s ``_has_reset``,
``RecordEpisodeStatistics``' running sums, ``AtariPreprocessing``'s frame buffer, frame stacks,
``NormalizeObservation``'s statistics.

Example:
    >>> import gymnasium as gym
    >>> import numpy as np
    >>> from rad_wrappers.snapshots import restore, snapshot
    >>> env = gym.make("Hopper-v5")
    >>> _ = env.reset(seed=0)
    >>> snap = snapshot(env)
    >>> a = env.step(np.full(3, 0.5))[0]
    >>> restore(env, snap)
    >>> bool(np.array_equal(a, env.step(np.full(3, 0.5))[0]))
    True
"""

from __future__ import annotations

import copy
import weakref
from collections import deque
from dataclasses import dataclass
from typing import Any, cast

import gymnasium as gym
import numpy as np

from rad_wrappers.error import RadError

__all__ = ["Snapshot", "SnapshotError", "snapshot", "restore", "family_of", "FAMILIES"]

FAMILIES = ("mujoco", "ale", "highway", "dm_control", "twin", "generic")

# Keys of an unwrapped env that are not state (the physics and emulator handles, the viewers).
_SKIPPED_KEYS = {"env", "model", "data", "ale", "viewer", "mujoco_renderer", "_record_video_wrapper", "_viewer_env"}


class SnapshotError(RadError, TypeError):
    """An env that cannot be snapshotted exactly, or a snapshot restored into the wrong env."""


@dataclass(frozen=True)
class Snapshot:
    """The state of one env at one moment; restore it with :func:`restore` (any number of times).

    Attributes:
        family: ``"mujoco"``, ``"ale"``, ``"highway"``, ``"dm_control"``, ``"twin"`` or ``"generic"``.
        core: the family's own state (``{"state", "data"}`` for MuJoCo, ``{"state", "arm"}`` for ALE,
            ``{"state", "data", "env", "task", "random"}`` for dm-control, a deep copy otherwise).
        chain: the wrapper classes from the outside in, then the unwrapped env's class.
        layers: the plain attributes of each wrapper, in the order of ``chain``.
        attributes: the plain attributes of the unwrapped env (``mujoco``/``ale``/``twin``).
        rng_state: the unwrapped env's ``np_random`` bit generator state, if it has one.
    """

    family: str
    core: Any
    chain: tuple[type, ...]
    layers: tuple[dict[str, Any], ...]
    attributes: dict[str, Any]
    rng_state: dict[str, Any] | None

    @property
    def integration_state(self) -> np.ndarray | None:
        """MuJoCo's ``mjSTATE_INTEGRATION`` vector at the snapshot (MuJoCo and dm-control; ``None`` for other families)."""
        return self.core["state"] if self.family in ("mujoco", "dm_control") else None


def _is_plain(value: Any, depth: int = 0) -> bool:
    """Whether ``value`` is data (numbers, strings, arrays, containers of them): state to copy."""
    if value is None or isinstance(value, (bool, int, float, complex, str, bytes, np.generic)):
        return True
    if isinstance(value, np.ndarray):
        return value.dtype != object
    if depth >= 4:
        return False
    if isinstance(value, (list, tuple, deque)):
        return all(_is_plain(v, depth + 1) for v in value)
    if isinstance(value, dict):
        return all(isinstance(k, (str, int)) and _is_plain(v, depth + 1) for k, v in value.items())
    from gymnasium.wrappers.utils import RunningMeanStd

    return isinstance(value, RunningMeanStd)


def _plain_attributes(obj: Any) -> dict[str, Any]:
    """Deep copies of the plain attributes of ``obj``; generators as their bit generator states."""
    out: dict[str, Any] = {}
    for key, value in vars(obj).items():
        if key in _SKIPPED_KEYS:
            continue
        if isinstance(value, np.random.Generator):
            out[key] = ("generator", copy.deepcopy(value.bit_generator.state))
        elif _is_plain(value):
            out[key] = ("value", copy.deepcopy(value))
    return out


def _set_plain_attributes(obj: Any, saved: dict[str, Any]) -> None:
    for key, (kind, value) in saved.items():
        current = getattr(obj, key, None)
        if kind == "generator" and isinstance(current, np.random.Generator):
            current.bit_generator.state = copy.deepcopy(value)
        elif kind == "value":
            setattr(obj, key, copy.deepcopy(value))


def _wrappers(env: gym.Env[Any, Any]) -> list[gym.Wrapper[Any, Any, Any, Any]]:
    layers = []
    layer: Any = env
    while isinstance(layer, gym.Wrapper):
        layers.append(layer)
        layer = layer.env
    return layers


def family_of(env: gym.Env[Any, Any]) -> str:
    """The snapshot family of ``env``: ``"mujoco"``, ``"ale"``, ``"highway"``, ``"dm_control"``, ``"twin"`` or ``"generic"``."""
    u = env.unwrapped
    try:
        from gymnasium.envs.mujoco.mujoco_env import MujocoEnv

        if isinstance(u, MujocoEnv):
            return "mujoco"
    except ImportError:  # pragma: no cover - mujoco is a dependency
        pass
    if type(u).__module__.startswith("ale_py") and hasattr(u, "ale"):
        return "ale"
    if type(u).__module__.startswith("highway_env"):
        return "highway"
    if _dm_control_physics(u) is not None:
        return "dm_control"
    if type(u).__module__.startswith("rad_wrappers.highway") and hasattr(u, "snapshot") and hasattr(u, "restore"):
        return "twin"
    return "generic"


def _dm_control_physics(u: Any) -> Any:
    """The ``Physics`` of a shimmy-wrapped dm-control suite env (``control.Environment``), else ``None``."""
    if not type(u).__module__.startswith("shimmy.dm_control"):
        return None
    inner = vars(u).get("_env")
    try:
        from dm_control.rl import control
    except ImportError:  # pragma: no cover - dm-control is a dependency
        return None
    return inner.physics if isinstance(inner, control.Environment) else None


def _integration_state(model: Any, data: Any) -> np.ndarray:
    import mujoco

    spec = mujoco.mjtState.mjSTATE_INTEGRATION
    state = np.empty(mujoco.mj_stateSize(model, spec), dtype=np.float64)
    mujoco.mj_getState(model, data, state, spec)
    return state


def _dm_control_core(u: Any) -> dict[str, Any]:
    import mujoco

    physics = _dm_control_physics(u)
    model, live = physics.model.ptr, physics.data.ptr
    data = mujoco.MjData(model)
    mujoco.mj_copyData(data, model, live)
    task = u._env.task
    return {
        "state": _integration_state(model, live),
        "data": data,
        "env": _plain_attributes(u._env),
        "task": _plain_attributes(task),
        "random": task.random.get_state(),
    }


def _dm_control_restore(u: Any, core: dict[str, Any]) -> None:
    import mujoco

    physics = _dm_control_physics(u)
    mujoco.mj_copyData(physics.data.ptr, physics.model.ptr, core["data"])
    _set_plain_attributes(u._env, core["env"])
    _set_plain_attributes(u._env.task, core["task"])
    u._env.task.random.set_state(core["random"])


def _rng_state(u: Any) -> dict[str, Any] | None:
    gen = getattr(u, "_np_random", None)
    return cast(dict[str, Any], copy.deepcopy(gen.bit_generator.state)) if isinstance(gen, np.random.Generator) else None


def _transplant(live: Any, saved_copy: Any) -> None:
    """Moves a fresh deep copy of ``saved_copy``'s attributes into ``live``, back-references re-pointed."""
    kept = {k: v for k, v in vars(live).items() if k in _LIVE_KEYS}
    fresh = copy.deepcopy(vars(saved_copy), memo={id(saved_copy): live})
    live.__dict__.clear()
    live.__dict__.update(fresh)
    live.__dict__.update(kept)


# Attributes a transplant keeps from the live env: the viewer, and the spaces (users hold them, and
# their samplers' random state is the user's, not the env's).
_LIVE_KEYS = ("viewer", "_record_video_wrapper", "observation_space", "action_space")

# Frames acted to re-arm ALE's sticky action: it fails to stick with probability 0.25**16.
_ARM_FRAMES = 16

# Unwrapped envs whose deep copies were checked to reproduce the env: id -> a weak reference to
# the env itself. An id alone is not enough (CPython reuses a freed env's id for a later object),
# so an entry counts only while its reference still resolves to the same env, and it is dropped
# when that env is collected.
_checked: dict[int, weakref.ReferenceType[Any]] = {}


def _was_checked(u: Any) -> bool:
    ref = _checked.get(id(u))
    return ref is not None and ref() is u


def _mark_checked(u: Any) -> None:
    key = id(u)

    def forget(dead: weakref.ReferenceType[Any]) -> None:
        if _checked.get(key) is dead:
            del _checked[key]

    try:
        _checked[key] = weakref.ref(u, forget)
    except TypeError:  # an env class without weak reference support: check it on every snapshot
        pass


def _outcome(result: tuple[Any, ...]) -> tuple[Any, ...]:
    obs, reward, terminated, truncated, _ = result
    return obs, float(reward), bool(terminated), bool(truncated)


def _same(a: Any, b: Any) -> bool:
    if isinstance(a, dict) and isinstance(b, dict):
        return a.keys() == b.keys() and all(_same(a[k], b[k]) for k in a)
    if isinstance(a, (tuple, list)) and isinstance(b, (tuple, list)):
        return len(a) == len(b) and all(_same(x, y) for x, y in zip(a, b))
    return bool(np.array_equal(np.asarray(a), np.asarray(b)))


def _check_generic(u: Any) -> None:
    """Steps ``u`` once and a deep copy once with the same action; both must agree, also after restore."""
    if _was_checked(u):
        return
    name = type(u).__name__
    try:
        saved = copy.deepcopy(u)
        probe = copy.deepcopy(u)
        action = _probe_action(u.action_space)
        real = _outcome(u.step(action))
        _transplant(u, saved)
        replayed = _outcome(u.step(action))
        _transplant(u, saved)
        copied = _outcome(probe.step(action))
    except Exception as err:  # the env refuses deep copies or a step
        raise SnapshotError(
            f"cannot snapshot {name}: copy.deepcopy or a probe step failed ({type(err).__name__}: {err}); "
            "snapshot an env of a supported family (MuJoCo, ALE, highway-env) or one whose deep copy is exact",
            "env",
        ) from err
    if not (_same(real, copied) and _same(real, replayed)):
        raise SnapshotError(
            f"copy.deepcopy of {name} does not reproduce its next observation, reward and termination, so a "
            "deep copy is not an exact snapshot; the check stepped the env once and restored it from that "
            "inexact copy: reset it before further use, and give the env exact state access (a supported family)",
            "env",
        )
    _mark_checked(u)


def _probe_action(space: gym.Space[Any]) -> Any:
    probe = copy.deepcopy(space)
    probe.seed(0)
    return probe.sample()


def snapshot(env: gym.Env[Any, Any], last_action: Any = None) -> Snapshot:
    """The exact state of ``env`` (wrappers included) now.

    Args:
        env: the env.
        last_action: the action of the env's last step (ALE envs with sticky actions use it to
            re-arm the sticky action on restore; ignored by the other families).

    Raises:
        SnapshotError: the env is of the generic family and a deep copy of it is not exact.
    """
    u: Any = env.unwrapped  # family-specific attributes (model/data, ale) are dispatched on family_of
    family = family_of(env)
    if family == "mujoco":
        import mujoco

        data = mujoco.MjData(u.model)
        mujoco.mj_copyData(data, u.model, u.data)
        core: Any = {"state": _integration_state(u.model, u.data), "data": data}
    elif family == "dm_control":
        core = _dm_control_core(u)
    elif family == "ale":
        sticky = float(u.ale.getFloat("repeat_action_probability")) > 0.0
        arm = None
        if sticky:
            arm = u._action_set[int(last_action)] if last_action is not None else u._action_set[0]
        core = {"state": u.ale.cloneState(include_rng=True), "arm": arm}
    elif family == "twin":
        core = u.snapshot()
    else:
        if family == "generic":
            _check_generic(u)
        core = copy.deepcopy(u)
    wrappers = _wrappers(env)
    return Snapshot(
        family=family,
        core=core,
        chain=tuple(type(w) for w in wrappers) + (type(u),),
        layers=tuple(_plain_attributes(w) for w in wrappers),
        attributes=_plain_attributes(u) if family in ("mujoco", "ale", "dm_control", "twin") else {},
        rng_state=_rng_state(u),
    )


def restore(env: gym.Env[Any, Any], snap: Snapshot) -> None:
    """Puts ``env`` (the env ``snap`` was taken of) back in the state of ``snap``.

    Raises:
        SnapshotError: ``snap`` was taken of an env with another wrapper chain or family.
    """
    if not isinstance(snap, Snapshot):
        raise SnapshotError(f"`snap` must be a Snapshot from rad_wrappers.snapshots.snapshot, got {type(snap).__name__}", "snap")
    wrappers = _wrappers(env)
    u: Any = env.unwrapped  # family-specific attributes (model/data, ale) are dispatched on family_of
    chain = tuple(type(w) for w in wrappers) + (type(u),)
    if chain != snap.chain or family_of(env) != snap.family:
        raise SnapshotError(
            f"the snapshot was taken of {[c.__name__ for c in snap.chain]} but restored into "
            f"{[c.__name__ for c in chain]}: restore a snapshot into the env it was taken of",
            "env",
        )
    if snap.family == "mujoco":
        import mujoco

        mujoco.mj_copyData(u.data, u.model, snap.core["data"])
    elif snap.family == "ale":
        u.ale.restoreState(snap.core["state"])
        if snap.core["arm"] is not None:
            # The sticky action lives outside ALEState: act it until it sticks, then restore again.
            for _ in range(_ARM_FRAMES):
                u.ale.act(snap.core["arm"])
            u.ale.restoreState(snap.core["state"])
    elif snap.family == "dm_control":
        _dm_control_restore(u, snap.core)
    elif snap.family == "twin":
        u.restore(snap.core)
    else:
        _transplant(u, snap.core)
    _set_plain_attributes(u, snap.attributes)
    gen = getattr(u, "_np_random", None)
    if snap.rng_state is not None and isinstance(gen, np.random.Generator):
        gen.bit_generator.state = copy.deepcopy(snap.rng_state)
    for layer, saved in zip(wrappers, snap.layers):
        _set_plain_attributes(layer, saved)
