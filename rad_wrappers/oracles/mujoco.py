"""The analytic reward oracle of Gymnasium's v5 MuJoCo locomotion envs (Hopper, Walker2d, HalfCheetah, Ant)."""

from __future__ import annotations

from typing import Any, Callable, ClassVar

import numpy as np

from rad_wrappers.error import InvalidArgumentError, OracleError
from rad_wrappers.oracles.base import EnvOracle, RowKernelOracle

__all__ = ["MujocoLocomotionReward"]

# (module, class) of each served env -> (env id, body name of the Rust kernel).
_V5: dict[tuple[str, str], tuple[str, str]] = {
    ("gymnasium.envs.mujoco.hopper_v5", "HopperEnv"): ("Hopper-v5", "hopper"),
    ("gymnasium.envs.mujoco.walker2d_v5", "Walker2dEnv"): ("Walker2d-v5", "walker2d"),
    ("gymnasium.envs.mujoco.half_cheetah_v5", "HalfCheetahEnv"): ("HalfCheetah-v5", "halfcheetah"),
    ("gymnasium.envs.mujoco.ant_v5", "AntEnv"): ("Ant-v5", "ant"),
}
_OLDER = {"hopper": "Hopper", "walker2d": "Walker2d", "half_cheetah": "HalfCheetah", "ant": "Ant"}
_UNBOUNDED = (float("-inf"), float("inf"))


class MujocoLocomotionReward(EnvOracle, RowKernelOracle):
    """Reward ``R(s, a)`` of Hopper-v5, Walker2d-v5, HalfCheetah-v5 or Ant-v5 from observation and action.

    The weights, healthy ranges and observation layout are read from the env
    instance, so non-default constructor arguments (``ctrl_cost_weight=…``,
    ``exclude_current_positions_from_observation=False``, …) are honoured. The
    arithmetic runs in the Rust core (``_core.LocomotionRewardKernel``).

    Per step the envs pay ``w_f·v_x + h·[healthy] − w_c·Σa² − w_k·Σclip(f)²``
    (the healthy term for Hopper, Walker2d and Ant, the contact term for Ant only).
    Which terms are exact:

    - **ctrl cost** ``w_c·Σa²``: exact.
    - **healthy reward** ``h·[healthy]``: exact as a function of the observed state
      (torso z, pitch, Hopper's joint-state range, all in the observation). The env
      judges the state *after* the step, the oracle the observed one; Hopper's state
      check sees ``qvel`` clipped to ±10 as the observation carries it. Gymnasium v5
      pays no healthy reward when unhealthy whatever ``terminate_when_unhealthy`` is.
    - **contact cost** (Ant) ``w_k·Σclip(cfrc_ext, range)²``: exact as a function of
      the observed contact forces (again those of the observed state, not the state
      after the step). Needs ``include_cfrc_ext_in_observation=True`` (the default)
      unless ``contact_cost_weight=0``.
    - **forward reward** ``w_f·v_x``: approximate. The env uses the torso's
      x-displacement over the step divided by ``dt``; the oracle uses the observed
      ``qvel[0]``, the x-velocity at the observed state (clipped to ±10 in the
      Hopper and Walker2d observations).

    Measured agreement with the env reward is in ``docs/oracles-mujoco.md``.

    Args:
        env: a ``Hopper-v5``, ``Walker2d-v5``, ``HalfCheetah-v5`` or ``Ant-v5`` env,
            optionally inside wrappers that keep its observation and action spaces
            (``gym.make``'s own). The oracle scores the env's raw observations and
            actions.

    Raises:
        OracleError: for any other env (v4 versions, subclasses, other tasks), for
            wrappers that change the spaces, for Ant with a ``main_body`` other than
            the torso, or for Ant without contact forces in its observation.

    Example:
        >>> import gymnasium as gym
        >>> import numpy as np
        >>> from rad_wrappers.oracles import MujocoLocomotionReward
        >>> env = gym.make("Hopper-v5")
        >>> oracle = MujocoLocomotionReward(env)
        >>> obs, _ = env.reset(seed=0)
        >>> action = np.array([0.5, -1.0, 0.2])
        >>> terms = oracle.terms(obs[None], action[None])
        >>> round(float(terms["reward_ctrl"][0]), 8)   # -1e-3 * (0.25 + 1 + 0.04)
        -0.00129
        >>> float(terms["reward_survive"][0])          # z = obs[0] is about 1.25
        1.0
        >>> reward = oracle(obs[None], action[None])
        >>> bool(np.isclose(reward[0], sum(t[0] for t in terms.values())))
        True
    """

    exact = False
    supported_envs: ClassVar[tuple[str, ...]] = tuple(env_id for env_id, _ in _V5.values())

    def __init__(self, env: Any) -> None:
        self.env_id, self.body, kernel_args = _configuration(env)
        self._build_kernel("LocomotionRewardKernel", self.body, **kernel_args)
        expected = tuple(env.unwrapped.observation_space.shape)
        if expected != (self._kernel.obs_dim,):
            raise OracleError(
                f"`env` observes {expected} but its configuration gives a {self.body} observation of "
                f"{self._kernel.obs_dim} values: the env's model is not the stock {self.env_id} one; "
                "pass a stock env or a CallableOracle of your own reward",
                "env",
            )

    @property
    def _served_as(self) -> str:
        return self.env_id

    def terms(self, observations: Any, actions: Any) -> dict[str, np.ndarray]:
        """The reward's terms ``[M]`` under the env's ``info`` names and signs.

        ``reward_forward`` and ``reward_ctrl`` (negative) always; ``reward_survive``
        for Hopper, Walker2d and Ant; ``reward_contact`` (negative) for Ant. They sum
        to :meth:`rewards`.
        """
        obs, act = self._inputs(observations, actions)
        t = self._kernel.terms(obs, act)
        out = {"reward_forward": t["forward"], "reward_ctrl": -t["ctrl_cost"]}
        if self.body != "halfcheetah":
            out["reward_survive"] = t["healthy"]
        if self.body == "ant":
            out["reward_contact"] = -t["contact_cost"]
        return out

    def __repr__(self) -> str:
        return f"MujocoLocomotionReward({self.env_id})"


def _configuration(env: Any) -> tuple[str, str, dict[str, Any]]:
    """``(env id, body, kernel keyword arguments)`` read from ``env``, or :class:`OracleError`."""
    u, served = served_env(env, _V5, _unsupported_reason)
    env_id, body = served
    _check_spaces(env, u, env_id)
    structure = dict(u.observation_structure)
    kwargs: dict[str, Any] = {
        "skipped_qpos": int(structure["skipped_qpos"]),
        "nq": int(u.model.nq),
        "nv": int(u.model.nv),
        "contact_forces": 0,
        "action_dim": int(np.prod(u.action_space.shape)),
        "forward_reward_weight": float(u._forward_reward_weight),
        "ctrl_cost_weight": float(u._ctrl_cost_weight),
        "healthy_reward": 0.0,
        "healthy_z_range": _UNBOUNDED,
        "healthy_angle_range": _UNBOUNDED,
        "healthy_state_range": _UNBOUNDED,
        "contact_cost_weight": 0.0,
        "contact_force_range": _UNBOUNDED,
    }
    if body != "halfcheetah":
        kwargs["healthy_reward"] = float(u._healthy_reward)
        kwargs["healthy_z_range"] = _pair(u._healthy_z_range)
    if body in ("hopper", "walker2d"):
        kwargs["healthy_angle_range"] = _pair(u._healthy_angle_range)
    if body == "hopper":
        kwargs["healthy_state_range"] = _pair(u._healthy_state_range)
    if body == "ant":
        _check_ant(u)
        kwargs["contact_forces"] = int(structure.get("cfrc_ext", 0))
        kwargs["contact_cost_weight"] = float(u._contact_cost_weight)
        kwargs["contact_force_range"] = _pair(u._contact_force_range)
    return env_id, body, kwargs


def served_env(env: Any, table: dict[tuple[str, str], Any], reason: Callable[[type], str]) -> tuple[Any, Any]:
    """``(env.unwrapped, table entry of its class)``, keyed by ``(module, class name)``; an
    :class:`OracleError` naming ``env`` for a non-gymnasium env or, with ``reason(cls)``, a class not served."""
    u = getattr(env, "unwrapped", None)
    if u is None:
        raise OracleError(
            f"`env` must be a gymnasium env, got {type(env).__name__}: pass e.g. gym.make('Hopper-v5')", "env"
        )
    cls = type(u)
    entry = table.get((cls.__module__, cls.__name__))
    if entry is None:
        raise OracleError(reason(cls), "env")
    return u, entry


def _unsupported_reason(cls: type) -> str:
    module, name = cls.__module__, cls.__name__
    for base in cls.__mro__[1:]:
        if (base.__module__, base.__name__) in _V5:
            env_id = _V5[(base.__module__, base.__name__)][0]
            return (
                f"`env` is {name}, a subclass of the {env_id} env, which may change its reward: "
                f"pass a stock {env_id} env, or wrap your reward in CallableOracle"
            )
    prefix = "gymnasium.envs.mujoco."
    if module.startswith(prefix):
        task, _, version = module[len(prefix) :].rpartition("_v")
        if task in _OLDER:
            return (
                f"`env` is {_OLDER[task]}-v{version}; only the v5 reward is implemented: "
                f"make the env with gym.make('{_OLDER[task]}-v5')"
            )
    return (
        f"`env` is {module}.{name}; MujocoLocomotionReward serves only "
        f"{', '.join(MujocoLocomotionReward.supported_envs)}: use LearnedRewardModel or CallableOracle for other envs"
    )


def _check_spaces(env: Any, u: Any, env_id: str) -> None:
    for space in ("observation_space", "action_space"):
        if getattr(env, space) != getattr(u, space):
            raise OracleError(
                f"`env` is wrapped in a wrapper that changes the {space} of {env_id} "
                f"({getattr(u, space)} -> {getattr(env, space)}); the oracle scores the env's raw observations "
                "and actions: build it from the env before such wrappers",
                "env",
            )


def _check_ant(u: Any) -> None:
    if u._main_body not in (1, "torso"):
        raise OracleError(
            f"`main_body` of Ant-v5 is {u._main_body!r}; the oracle's x-velocity is the torso's (qvel[0]): "
            "build the env with main_body=1 (the default)",
            "main_body",
        )
    if not u._include_cfrc_ext_in_observation and float(u._contact_cost_weight) != 0.0:
        raise OracleError(
            "Ant-v5 was built with include_cfrc_ext_in_observation=False, so its contact cost cannot be computed "
            "from the observation: build it with include_cfrc_ext_in_observation=True (the default), "
            "or with contact_cost_weight=0",
            "include_cfrc_ext_in_observation",
        )


def _pair(r: Any) -> tuple[float, float]:
    lo, hi = r
    return float(lo), float(hi)
