"""HighwayReward: the analytic reward oracle of highway-env's Kinematics observation."""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from rad_wrappers.error import OracleError, ShapeError
from rad_wrappers.oracles.base import KernelOracle

# highway-env constants the oracle mirrors (Vehicle.LENGTH / WIDTH / MAX_SPEED,
# StraightLane.DEFAULT_WIDTH, ControlledVehicle.TAU_ACC).
VEHICLE_LENGTH = 5.0
VEHICLE_WIDTH = 2.0
MAX_SPEED = 40.0
LANE_WIDTH = 4.0
TAU_ACC = 0.6
# Time constant of the lateral approach to the target lane: the lateral
# controller's TAU_LATERAL (0.6 s) plus its heading lag TAU_HEADING (0.2 s).
TAU_LATERAL = 0.8
# IntersectionEnv.has_arrived's exit distance [m] and its road geometry.
EXIT_DISTANCE = 25.0
_INTERSECTION_OUTER = LANE_WIDTH + 5 + LANE_WIDTH / 2  # right-turn radius + half a lane
_INTERSECTION_ACCESS = 100.0
# MergeEnv: the merging vehicle's target speed.
MERGE_TARGET_SPEED = 30.0

# Which config weights each env's `_rewards` dict names (`config.get(name, 0)` of the others is unused).
_WEIGHTS = {
    "highway": ("collision_reward", "right_lane_reward", "high_speed_reward"),
    "merge": ("collision_reward", "right_lane_reward", "high_speed_reward", "lane_change_reward", "merging_speed_reward"),
    "roundabout": ("collision_reward", "high_speed_reward", "lane_change_reward"),
    "intersection": ("collision_reward", "high_speed_reward", "arrived_reward"),
}


def _env_form(u: Any) -> tuple[str, type]:
    """The reward form of the unwrapped env and the highway-env class whose reward it keeps."""
    try:
        from highway_env.envs import HighwayEnv, IntersectionEnv, MergeEnv, RoundaboutEnv
    except ImportError:  # pragma: no cover - highway-env is a dependency
        raise OracleError("HighwayReward needs highway-env: pip install highway-env", "env") from None
    for base, form in ((HighwayEnv, "highway"), (MergeEnv, "merge"), (RoundaboutEnv, "roundabout"), (IntersectionEnv, "intersection")):
        if isinstance(u, base):
            hooks = ("_reward", "_rewards", "_agent_reward", "_agent_rewards")
            changed = [h for h in hooks if hasattr(base, h) and getattr(type(u), h) is not getattr(base, h)]
            if changed:
                raise OracleError(
                    f"`env` is a {type(u).__name__}, which redefines {', '.join(changed)} of {base.__name__}: "
                    "HighwayReward only knows the stock rewards; use LearnedRewardModel or CallableOracle for it",
                    "env",
                )
            return form, base
    raise OracleError(
        f"`env` is a {type(u).__name__}: HighwayReward serves highway-env's HighwayEnv, MergeEnv, RoundaboutEnv "
        "and IntersectionEnv (and their fast/generic variants); use LearnedRewardModel for other envs",
        "env",
    )


def _exit_zones() -> list[tuple[float, float, float, float, float, float]]:
    """IntersectionEnv's four exit lanes `il{c} -> o{c}` as (x, y, dx, dy, min_long, half_width)."""
    zones = []
    for corner in range(4):
        a = math.radians(90 * corner)
        c, s = math.cos(a), math.sin(a)
        # The exit lane runs from rotation @ [outer, w/2] to rotation @ [access + outer, w/2].
        ox, oy = _INTERSECTION_OUTER, LANE_WIDTH / 2
        zones.append((c * ox - s * oy, s * ox + c * oy, c, s, EXIT_DISTANCE, LANE_WIDTH / 2))
    return zones


def _ramp(cfg: dict, lanes_count: int) -> tuple[float, float, float, float, float]:
    """The merge's access lane `("b", "c", lanes)` as (x_min, x_max, y, half_width, target_speed)."""
    if "before_merge_length" in cfg:  # MergeGenericEnv
        start = cfg["before_merge_length"] + cfg["converge_merge_length"]
        end = start + cfg["parallel_merge_length"]
    else:  # MergeEnv: ends = [150, 80, 80, 150]
        start, end = 230.0, 310.0
    return (float(start), float(end), lanes_count * LANE_WIDTH, LANE_WIDTH / 2, MERGE_TARGET_SPEED)


# The reward form of each highway-env id the Rust twin (`rad_wrappers.highway.TwinEnv`) covers.
_TWIN_FORMS = {"highway-v0": "highway", "highway-fast-v0": "highway", "merge-v0": "merge", "roundabout-v0": "roundabout", "intersection-v0": "intersection"}


def _twin_view(u: Any) -> tuple[str, dict[str, Any], dict[str, Any], dict[str, Any]]:
    """The form, config and the Kinematics / DiscreteMetaAction settings of a twin env, from its config.

    The settings a highway-env env reads off its observation and action types are the config's
    entries over the defaults of highway-env's ``KinematicObservation`` and ``DiscreteMetaAction``
    (the twin implements no other type).
    """
    import inspect

    from highway_env.envs.common.action import DiscreteMetaAction
    from highway_env.envs.common.observation import KinematicObservation
    from highway_env.vehicle.controller import MDPVehicle

    def defaults(cls: type) -> dict[str, Any]:
        return {k: p.default for k, p in inspect.signature(cls).parameters.items() if p.default is not inspect.Parameter.empty}

    form = _TWIN_FORMS.get(u.env_id)
    if form is None:
        raise OracleError(f"`env` is a twin of {u.env_id}: HighwayReward serves the twins of {', '.join(_TWIN_FORMS)}", "env")
    cfg = u.config
    obs = {**defaults(KinematicObservation), **cfg["observation"]}
    obs["features"] = list(obs.get("features") or KinematicObservation.FEATURES)
    act = {**defaults(DiscreteMetaAction), **cfg["action"]}
    act["actions"] = (
        DiscreteMetaAction.ACTIONS_ALL
        if act["longitudinal"] and act["lateral"]
        else DiscreteMetaAction.ACTIONS_LONGI if act["longitudinal"] else DiscreteMetaAction.ACTIONS_LAT
    )
    act["target_speeds"] = MDPVehicle.DEFAULT_TARGET_SPEEDS if act.get("target_speeds") is None else act["target_speeds"]
    return form, cfg, obs, act


def _kernel_args(env: Any) -> dict[str, Any]:
    """The `HighwayRewardKernel` arguments for `env`, or :class:`OracleError`."""
    u = getattr(env, "unwrapped", env)
    if type(u).__module__.startswith("rad_wrappers.highway") and hasattr(u, "env_id") and hasattr(u, "config"):
        # The Rust twin: one ego vehicle, Kinematics observations and DiscreteMetaAction actions always.
        form, cfg, obs, act = _twin_view(u)
        if cfg.get("controlled_vehicles", 1) != 1:
            raise OracleError(f"`env` controls {cfg['controlled_vehicles']} vehicles: HighwayReward needs one ego vehicle", "env")
    else:
        if not hasattr(u, "config") or not hasattr(u, "observation_type"):
            raise OracleError(f"`env` ({type(u).__name__}) is not a highway-env env: pass one made with gymnasium.make('highway-fast-v0') or similar", "env")
        form, _ = _env_form(u)
        cfg = u.config
        from highway_env.envs.common.action import DiscreteMetaAction
        from highway_env.envs.common.observation import KinematicObservation

        obs_type = u.observation_type
        if type(obs_type) is not KinematicObservation:
            raise OracleError(
                f"`env` observes with {type(obs_type).__name__}: HighwayReward needs the Kinematics observation; "
                "configure env.unwrapped.configure({'observation': {'type': 'Kinematics'}}) and reset",
                "env",
            )
        if not isinstance(u.action_type, DiscreteMetaAction) or cfg.get("controlled_vehicles", 1) != 1:
            raise OracleError(
                f"`env` acts with {type(u.action_type).__name__} for {cfg.get('controlled_vehicles', 1)} vehicle(s): "
                "HighwayReward needs one ego vehicle with DiscreteMetaAction actions",
                "env",
            )
        obs = {k: getattr(obs_type, k) for k in ("features", "normalize", "features_range", "vehicles_count", "absolute")}
        act = {"actions": u.action_type.actions, "target_speeds": u.action_type.target_speeds}
    features = list(obs["features"])
    for need in ("x", "y", "vx"):
        if need not in features:
            raise OracleError(f"`env`'s Kinematics observation lacks `{need}` (features {features}): add it to the observation config's features", "env")
    lanes_count = int(cfg.get("lanes_count", 2))
    ranges: dict[str, Any] = {}
    if obs["normalize"]:
        # KinematicObservation.normalize_obs: the config's ranges, else defaults from the ego's road.
        ranges = obs["features_range"] or {
            "x": [-5.0 * MAX_SPEED, 5.0 * MAX_SPEED],
            "y": [-LANE_WIDTH * (lanes_count if form in ("highway", "merge") else 1), LANE_WIDTH * (lanes_count if form in ("highway", "merge") else 1)],
            "vx": [-2 * MAX_SPEED, 2 * MAX_SPEED],
            "vy": [-2 * MAX_SPEED, 2 * MAX_SPEED],
        }
    # MDP action codes: lane shift, target-speed shift, and the env's literal `action in [0, 2]`.
    shifts = {"LANE_LEFT": (-1, 0), "LANE_RIGHT": (1, 0), "FASTER": (0, 1), "SLOWER": (0, -1), "IDLE": (0, 0)}
    actions = [(*shifts[label], code in (0, 2)) for code, label in sorted(act["actions"].items())]
    frames = int(cfg["simulation_frequency"] // cfg["policy_frequency"])
    return dict(
        form=form,
        features=features,
        ranges=[(k, float(v[0]), float(v[1])) for k, v in ranges.items()],
        vehicles=int(obs["vehicles_count"]),
        absolute=bool(obs["absolute"]),
        weights={k: float(cfg.get(k, 0)) for k in _WEIGHTS[form]},
        speed_range=tuple(float(v) for v in cfg.get("reward_speed_range", (20.0, 30.0))),
        normalize=bool(cfg.get("normalize_reward", True)),
        target_speeds=[float(v) for v in act["target_speeds"]],
        frames=frames,
        dt=1.0 / float(cfg["simulation_frequency"]),
        tau_speed=TAU_ACC,
        tau_lateral=TAU_LATERAL,
        collision_frames=frames,
        lanes=(lanes_count, LANE_WIDTH) if form in ("highway", "merge") else None,
        actions=actions,
        exits=_exit_zones() if form == "intersection" else [],
        ramp=_ramp(cfg, lanes_count) if form == "merge" else None,
        vehicle_size=(VEHICLE_LENGTH, VEHICLE_WIDTH),
    )


class HighwayReward(KernelOracle):
    """Analytic ``R(s, a)`` for highway-env's highway, merge, roundabout and intersection envs.

    Reads the env's config and Kinematics observation type (features, ranges,
    ``absolute``, ``vehicles_count``, reward weights, ``normalize_reward``,
    target speeds, frequencies) and recomputes each env's own reward formula
    from an observation and a discrete meta-action, in the Rust core. The env
    pays the reward of the state *after* its step, so the oracle looks one
    decision step ahead (see docs/oracles-highway.md for the formulas):

    - exact given the observation: the weights, the normalisation to [0, 1],
      the right-lane term of the highway (the lane the action targets, from the
      ego's ``y``), the lane-change term (``action in [0, 2]``);
    - approximate: the speed term (the ego speed relaxed toward the target speed
      the action picks, with the env's controller gain, from the nearest target
      speed for IDLE and lane changes); the collision term (overlap of the ego's
      and another observed vehicle's 5 m x 2 m rectangles at some frame of the
      step, the others at constant velocity: unobserved vehicles and the
      others' accelerations are missed); the merge's current lane and
      merging-speed penalty (access-lane vehicles identified by their ``y``,
      target speed 30 m/s); the intersection's arrival (the ego's extrapolated
      position on an exit lane past 25 m); the on-road factor (1 except off the
      highway's outer lanes).

    Args:
        env: a highway-env env (wrappers allowed) with a Kinematics observation
            and ``DiscreteMetaAction`` actions, one ego vehicle.

    Raises:
        OracleError: for an env it cannot serve (another env class or a
            redefined reward, another observation or action type).

    Example:
        >>> import gymnasium as gym
        >>> import highway_env  # noqa: F401  (registers the envs)
        >>> from rad_wrappers.oracles import HighwayReward
        >>> env = gym.make("highway-fast-v0")
        >>> obs, _ = env.reset(seed=0)
        >>> oracle = HighwayReward(env)
        >>> r = oracle(obs[None].repeat(2, axis=0), np.array([3, 4]))  # FASTER, SLOWER
        >>> r.shape, bool(r[0] > r[1])
        ((2,), True)
    """

    exact = False

    def __init__(self, env: Any) -> None:
        args = _kernel_args(env)
        self.form: str = args["form"]
        self._vehicles: int = args["vehicles"]
        self._features: int = len(args["features"])
        self._build_kernel("HighwayRewardKernel", **args)

    @staticmethod
    def supports(env: Any) -> bool:
        """Whether ``HighwayReward(env)`` can serve ``env``."""
        try:
            _kernel_args(env)
        except OracleError:
            return False
        return True

    def _batch(self, observations: Any, actions: Any) -> tuple[np.ndarray, np.ndarray]:
        obs = np.asarray(observations, dtype=np.float64)
        d = self._vehicles * self._features
        if obs.ndim < 2 or math.prod(obs.shape[1:]) != d:
            raise ShapeError(
                f"`observations` has shape {obs.shape}: pass [M, {self._vehicles}, {self._features}] or [M, {d}] Kinematics observations",
                "observations",
            )
        obs = obs.reshape(len(obs), d)
        act = np.asarray(actions)
        if act.ndim == 2 and act.shape[1] == 1:
            act = act[:, 0]
        if act.ndim != 1:
            raise ShapeError(f"`actions` has shape {act.shape}: pass [M] discrete action codes", "actions")
        act = act.astype(np.int64) if np.issubdtype(act.dtype, np.integer) else act.astype(np.float64)
        return np.ascontiguousarray(obs), np.ascontiguousarray(act)

    def rewards(self, observations: Any, actions: Any) -> np.ndarray:
        """Rewards ``[M]`` of Kinematics observations ``[M, V, F]`` (or ``[M, V*F]``) and action codes ``[M]``."""
        obs, act = self._batch(observations, actions)
        return np.asarray(self._kernel.rewards(obs, act))

    def terms(self, observations: Any, actions: Any) -> dict[str, np.ndarray]:
        """The unweighted terms ``[M]`` each: collision, right_lane, high_speed, lane_change, merging_speed, arrived, on_road."""
        obs, act = self._batch(observations, actions)
        return dict(self._kernel.terms(obs, act))
