"""The analytic reward oracle of dm-control suite tasks (walker, cheetah, hopper, cartpole) made through shimmy."""

from __future__ import annotations

from typing import Any, ClassVar

import gymnasium as gym
import numpy as np

from rad_wrappers.error import InvalidArgumentError, OracleError, ShapeError
from rad_wrappers.oracles.base import EnvOracle, RowKernelOracle

__all__ = ["DmcReward", "dm_control_task"]

# (task module, task class) -> the domain; the task's own attributes give the variant.
_TASKS: dict[tuple[str, str], str] = {
    ("dm_control.suite.walker", "PlanarWalker"): "walker",
    ("dm_control.suite.cheetah", "Cheetah"): "cheetah",
    ("dm_control.suite.hopper", "Hopper"): "hopper",
    ("dm_control.suite.cartpole", "Balance"): "cartpole",
}
_WALKER_SPEEDS = {0: "stand", 1: "walk", 8: "run"}


class DmcReward(EnvOracle, RowKernelOracle):
    """Reward ``R(s, a)`` of a dm-control suite task from the flattened observation and the action.

    Serves ``dm_control/walker-{stand,walk,run}-v0``, ``dm_control/cheetah-run-v0``,
    ``dm_control/hopper-{stand,hop}-v0`` and every one-or-more-pole ``dm_control/cartpole-*-v0``
    (``balance``, ``swingup``, their ``_sparse`` variants, ``two_poles``, ``three_poles``). The
    arithmetic runs in the Rust core (``_core.DmcRewardKernel``).

    dm-control pays a product of ``tolerance`` functions of physics quantities of the state the
    step ends in, which is the state its observation shows. Every quantity is a function of the
    observation, so the oracle is **exact** as a function of the observed state:

    - walker: torso height (``height``), uprightness (the torso's ``xx`` in ``orientations``, equal
      to the ``zz`` the env reads for a planar body) and the centre-of-mass x-velocity of the whole
      walker (the env's ``torso_subtreelinvel`` sensor), computed by planar forward kinematics from
      the body angles ``atan2(xz, xx)`` and ``velocity`` (= ``qvel``) with the env's masses and offsets;
    - cheetah, hopper: the same velocity from ``position`` (= ``qpos[1:]``) and ``velocity``;
      hopper's torso-over-foot height likewise; hopper-stand's control term from the action;
    - cartpole: cart position, pole cosines and angular velocities, and the control, all observed.

    Like every oracle it is asked for ``R(z_t, a_t)`` of the observation the agent acts on, while
    the env pays for the state after the step, so on rollouts the two differ by one step of
    dynamics (measured in ``docs/oracles-dmc.md``); asked for the observation the step returned,
    it reproduces the env's reward to rounding.

    Observations are rows of ``gymnasium.spaces.flatten`` of the env's Dict observation (its keys
    in sorted order), which is what ``CCERReward`` hands oracles for a Dict env and what
    ``FlattenObservation`` (the ``dmc`` family of ``rad_wrappers.harness.make_env``) gives the policy.

    Args:
        env: a ``dm_control/<domain>-<task>-v0`` env of a served task, raw (Dict observations) or
            under ``FlattenObservation``; wrappers that keep the spaces are looked through.

    Raises:
        OracleError: any other env or task, a modified model (rotated bodies, non-planar joints),
            or a wrapper that changes the spaces otherwise.

    Example:
        >>> import gymnasium as gym
        >>> import numpy as np
        >>> import shimmy  # registers the dm_control/ ids
        >>> from rad_wrappers.oracles import DmcReward
        >>> env = gym.make("dm_control/cartpole-swingup-v0")
        >>> oracle = DmcReward(env)
        >>> obs, _ = env.reset(seed=0)
        >>> action = np.array([0.5])
        >>> obs, reward, *_ = env.step(action)
        >>> flat = gym.spaces.flatten(env.observation_space, obs)
        >>> bool(abs(oracle(flat[None], action[None])[0] - reward) < 1e-12)
        True
        >>> oracle.task, oracle.exact
        ('cartpole-swingup', False)
    """

    # The oracle judges the observed state, the env the state after the step (see above), so the
    # env's reward stays the observed one in CCER (reward_source="auto" keeps the oracle's).
    exact = False
    supported_tasks: ClassVar[tuple[str, ...]] = (
        "walker-stand", "walker-walk", "walker-run", "cheetah-run", "hopper-stand", "hopper-hop",
        "cartpole-balance", "cartpole-balance_sparse", "cartpole-swingup", "cartpole-swingup_sparse",
        "cartpole-two_poles", "cartpole-three_poles",
    )  # fmt: skip

    def __init__(self, env: Any) -> None:
        reward_task, kernel_args = _configuration(env)
        #: The ``<domain>-<task>`` of the env id (``cartpole-balance`` and ``cartpole-swingup`` share one reward).
        self.task = _spec_task(env) or reward_task
        self._build_kernel("DmcRewardKernel", reward_task, **kernel_args)

    _batch_hint = "pass a batch of flattened rows (gymnasium.spaces.flatten; add a leading axis for a single row)"

    @property
    def _served_as(self) -> str:
        return f"dm_control/{self.task}"

    def quantities(self, observations: Any) -> dict[str, np.ndarray]:
        """The physics quantities the reward reads, ``[M]`` each: ``speed`` (the centre-of-mass
        x-velocity, the env's ``torso_subtreelinvel[0]``), ``height`` (walker: the torso's; hopper:
        torso over foot), ``upright`` (walker); NaN where the task reads none (cartpole: all)."""
        obs = np.asarray(observations, dtype=np.float64)
        if obs.ndim != 2:
            raise ShapeError(f"wrong shape for `observations`: expected [M, {self.obs_dim}], got {list(obs.shape)}", "observations")
        return dict(self._kernel.quantities(obs))

    def __repr__(self) -> str:
        return f"DmcReward({self.task})"


def _spec_task(env: Any) -> str | None:
    spec = getattr(env, "spec", None)
    env_id = getattr(spec, "id", None) or ""
    if env_id.startswith("dm_control/") and env_id.endswith("-v0"):
        return str(env_id[len("dm_control/") : -len("-v0")])
    return None


def dm_control_task(env: Any) -> Any:
    """The dm-control ``Task`` inside a shimmy-wrapped suite env, or ``None`` for any other env."""
    u = getattr(env, "unwrapped", None)
    if u is None or not type(u).__module__.startswith("shimmy.dm_control"):
        return None
    inner = vars(u).get("_env")
    return getattr(inner, "task", None)


def _task_name(task: Any) -> str:
    cls = type(task)
    domain = _TASKS.get((cls.__module__, cls.__name__))
    if domain is None:
        raise OracleError(
            f"`env` runs the dm-control task {cls.__module__}.{cls.__name__}; DmcReward serves "
            f"{', '.join(DmcReward.supported_tasks)}: use LearnedRewardModel or CallableOracle for other tasks",
            "env",
        )
    if domain == "walker":
        speed = task._move_speed
        if speed not in _WALKER_SPEEDS:
            raise OracleError(f"`env` is a walker with move_speed {speed}; the oracle serves the suite's 0, 1 and 8", "env")
        return f"walker-{_WALKER_SPEEDS[speed]}"
    if domain == "hopper":
        return "hopper-hop" if task._hopping else "hopper-stand"
    if domain == "cartpole":
        return "cartpole-swingup_sparse" if task._sparse else "cartpole-swingup"
    return "cheetah-run"


def _flat_fields(space: gym.spaces.Dict) -> list[tuple[str, int, int]]:
    """``(key, start, length)`` of each key of ``space`` in ``gymnasium.spaces.flatten`` order."""
    out, start = [], 0
    for key, sub in space.spaces.items():
        width = int(gym.spaces.flatdim(sub))
        out.append((str(key), start, width))
        start += width
    return out


def _configuration(env: Any) -> tuple[str, dict[str, Any]]:
    """``(task name, kernel keyword arguments)`` read from ``env``, or :class:`OracleError`."""
    task = dm_control_task(env)
    if task is None:
        raise OracleError(
            f"`env` must be a dm-control suite env made with gym.make('dm_control/<domain>-<task>-v0') "
            f"(after import shimmy), got {type(getattr(env, 'unwrapped', env)).__name__}",
            "env",
        )
    name = _task_name(task)
    u = env.unwrapped
    space = u.observation_space
    if not isinstance(space, gym.spaces.Dict):
        raise OracleError(f"`env` observes {space}, not the suite's Dict of arrays: pass a stock suite env", "env")
    if env.observation_space != space and env.observation_space != gym.spaces.flatten_space(space):
        raise OracleError(
            f"`env` is wrapped in a wrapper that changes its observation space ({space} -> {env.observation_space}); "
            "the oracle scores the raw observation or its FlattenObservation: build it from the env before such wrappers",
            "env",
        )
    if env.action_space != u.action_space:
        raise OracleError(
            f"`env` is wrapped in a wrapper that changes its action space ({u.action_space} -> {env.action_space}): "
            "build the oracle from the env before such wrappers",
            "env",
        )
    model = u._env.physics.model
    kwargs: dict[str, Any] = {"fields": _flat_fields(space), "action_dim": int(model.nu)}
    if not name.startswith("cartpole"):
        kwargs["bodies"] = [
            (int(model.body_parentid[b]), _floats(model.body_pos[b]), _floats(model.body_quat[b]), _floats(model.body_ipos[b]), float(model.body_mass[b]))
            for b in range(model.nbody)
        ]
        kwargs["joints"] = [
            (
                int(model.jnt_bodyid[j]), int(model.jnt_type[j]), _floats(model.jnt_axis[j]), _floats(model.jnt_pos[j]),
                float(model.qpos0[model.jnt_qposadr[j]]), int(model.jnt_qposadr[j]), int(model.jnt_dofadr[j]),
            )  # fmt: skip
            for j in range(model.njnt)
        ]
        kwargs["torso"] = _body_id(model, "torso")
        kwargs["foot"] = _body_id(model, "foot") if name.startswith("hopper") else None
    return name, kwargs


def _floats(row: Any) -> tuple[float, ...]:
    return tuple(float(v) for v in row)


def _body_id(model: Any, name: str) -> int:
    try:
        return int(model.body(name).id)
    except KeyError:
        raise OracleError(f"the env's model has no body {name!r}: pass a stock suite env", "env") from None
