"""State in and out of highway-env envs, and copies between highway-env and the Rust twin.

The state is a plain dict, the same for a live highway-env env (:func:`export_state`) and for the
twin (``HighwaySim.get_state()``); identical scenes give equal dicts::

    {
      "env_id": "highway-fast-v0", "config": {...effective config...},
      "time": float, "steps": int,                    # AbstractEnv.time, .steps
      "rng": {"state", "inc", "has_uint32", "uinteger"},   # env.np_random's PCG64 state
      "idm": {"ACC_MAX", "COMFORT_ACC_MAX", "COMFORT_ACC_MIN", "DISTANCE_WANTED", "TIME_WANTED",
              "DELTA", "DELTA_RANGE", "POLITENESS", "LANE_CHANGE_MIN_ACC_GAIN",
              "LANE_CHANGE_MAX_BRAKING_IMPOSED", "LANE_CHANGE_DELAY"},   # IDMVehicle class attributes
      "controlled": [i, ...],                         # indices into "vehicles" of controlled_vehicles
      "vehicles": [{"class": "MDPVehicle" | "IDMVehicle", "position", "heading", "speed",
                    "lane_index", "target_lane_index", "target_speed",
                    "speed_index", "target_speeds",            # MDPVehicle, else None
                    "route", "timer", "delta", "enable_lane_change",   # IDMVehicle, else None
                    "action": {"steering", "acceleration"}, "crashed", "hit", "impact",
                    "check_collisions", "collidable", "solid"}, ...],   # road.vehicles, in order
      "objects": [{"class": "Obstacle" | "Landmark", "position", "heading", "speed", "lane_index",
                   "crashed", "hit", "impact", "check_collisions", "collidable", "solid"}, ...],
      "observation_features_range": None | {feature: [lo, hi]},
      "regulation": {"steps": int, "yielding": [i, ...]},   # intersection-v0 only (RegulatedRoad)
    }

``observation_features_range`` (a key beyond the issue's list) is the Kinematics observation's
``features_range`` once resolved: highway-env computes its defaults at the first observation of an
episode from the ego's road, and keeps them for the episode.

``regulation`` (intersection-v0's ``RegulatedRoad``, absent for the other ids) is the road's frame
counter ``road.steps`` (its rules run every ``int(1 / dt / REGULATION_FREQUENCY)`` frames, counted
from the road's creation, warm-up included) and the indices into ``vehicles`` of those with
``is_yielding`` set (their ``yield_timer`` is 0: ``YIELD_DURATION`` is 0).

Exporting this plain state from a highway-env env and loading it into another (:func:`load_state`)
continues the episode bit for bit; the same holds between highway-env and the twin
(:func:`from_highway_env`, :func:`to_highway_env`).
"""

from __future__ import annotations

import copy
from typing import TYPE_CHECKING, Any

import numpy as np

from rad_wrappers.error import InvalidArgumentError

if TYPE_CHECKING:
    from rad_wrappers.highway.env import TwinEnv

__all__ = ["export_state", "load_state", "from_highway_env", "to_highway_env", "normalize", "states_equal", "IDM_KEYS"]

IDM_KEYS = (
    "ACC_MAX",
    "COMFORT_ACC_MAX",
    "COMFORT_ACC_MIN",
    "DISTANCE_WANTED",
    "TIME_WANTED",
    "DELTA",
    "DELTA_RANGE",
    "POLITENESS",
    "LANE_CHANGE_MIN_ACC_GAIN",
    "LANE_CHANGE_MAX_BRAKING_IMPOSED",
    "LANE_CHANGE_DELAY",
)
"""The ``IDMVehicle`` class attributes a state carries."""


def normalize(value: Any) -> Any:
    """``value`` as plain Python: tuples and arrays become lists, numpy scalars Python numbers."""
    if isinstance(value, dict):
        return {str(k): normalize(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [normalize(v) for v in value]
    if isinstance(value, np.ndarray):
        return [normalize(v) for v in value.tolist()]
    if isinstance(value, (bool, np.bool_)):
        return bool(value)
    if isinstance(value, (int, np.integer)):
        return int(value)
    if isinstance(value, (float, np.floating)):
        return float(value)
    if isinstance(value, np.str_):
        return str(value)
    return value


def _f(x: Any) -> float:
    return float(x)


def _lane(index: Any) -> list[Any]:
    return [str(index[0]), str(index[1]), int(index[2])]


def _route(route: Any) -> list[list[Any]] | None:
    if route is None:
        return None
    return [[str(r[0]), str(r[1]), None if r[2] is None else int(r[2])] for r in route]


def _vehicle(v: Any) -> dict[str, Any]:
    from highway_env.vehicle.behavior import IDMVehicle
    from highway_env.vehicle.controller import MDPVehicle

    cls = type(v)
    if cls is MDPVehicle:
        name = "MDPVehicle"
    elif cls is IDMVehicle:
        name = "IDMVehicle"
    else:
        raise InvalidArgumentError(
            f"vehicles of class {cls.__name__} are not part of the twin's state (MDPVehicle, IDMVehicle only)", "env"
        )
    idm = name == "IDMVehicle"
    mdp = name == "MDPVehicle"
    return {
        "class": name,
        "position": [_f(v.position[0]), _f(v.position[1])],
        "heading": _f(v.heading),
        "speed": _f(v.speed),
        "lane_index": _lane(v.lane_index),
        "target_lane_index": _lane(v.target_lane_index),
        "target_speed": _f(v.target_speed),
        "speed_index": int(v.speed_index) if mdp else None,
        "target_speeds": [_f(s) for s in v.target_speeds] if mdp else None,
        "route": _route(v.route),
        "timer": _f(v.timer) if idm else None,
        "delta": _f(v.DELTA) if idm else None,
        "enable_lane_change": bool(v.enable_lane_change) if idm else None,
        "action": {"steering": _f(v.action["steering"]), "acceleration": _f(v.action["acceleration"])},
        "crashed": bool(v.crashed),
        "hit": bool(v.hit),
        "impact": None if v.impact is None else [_f(v.impact[0]), _f(v.impact[1])],
        "check_collisions": bool(v.check_collisions),
        "collidable": bool(v.collidable),
        "solid": bool(v.solid),
    }


def _object(o: Any) -> dict[str, Any]:
    from highway_env.vehicle.objects import Landmark, Obstacle

    if type(o) is Obstacle:
        name = "Obstacle"
    elif type(o) is Landmark:
        name = "Landmark"
    else:
        raise InvalidArgumentError(f"road objects of class {type(o).__name__} are not part of the twin's state", "env")
    return {
        "class": name,
        "position": [_f(o.position[0]), _f(o.position[1])],
        "heading": _f(o.heading),
        "speed": _f(o.speed),
        "lane_index": _lane(o.lane_index),
        "crashed": bool(o.crashed),
        "hit": bool(o.hit),
        "impact": [_f(o.impact[0]), _f(o.impact[1])],
        "check_collisions": bool(o.check_collisions),
        "collidable": bool(o.collidable),
        "solid": bool(o.solid),
    }


def _env_id(env: Any) -> str:
    spec = getattr(env, "spec", None) or getattr(env.unwrapped, "spec", None)
    if spec is None:
        raise InvalidArgumentError("the highway-env env has no spec: make it with gym.make(<id>)", "env")
    return str(spec.id)


def export_state(env: Any) -> dict[str, Any]:
    """The state dict of a live (reset) highway-env env (wrapped or not)."""
    from highway_env.vehicle.behavior import IDMVehicle

    hw = env.unwrapped
    if hw.road is None or not hw.controlled_vehicles:
        raise InvalidArgumentError("the highway-env env has no scene: reset it first", "env")
    road = hw.road
    bg = hw.np_random.bit_generator.state
    if bg.get("bit_generator") != "PCG64":
        raise InvalidArgumentError(f"env.np_random must be a PCG64 generator, got {bg.get('bit_generator')}", "env")
    index = {id(v): i for i, v in enumerate(road.vehicles)}
    fr = getattr(hw.observation_type, "features_range", None)
    out = {
        "env_id": _env_id(env),
        "config": normalize(copy.deepcopy(hw.config)),
        "time": float(hw.time),
        "steps": int(hw.steps),
        "rng": {
            "state": int(bg["state"]["state"]),
            "inc": int(bg["state"]["inc"]),
            "has_uint32": int(bg["has_uint32"]),
            "uinteger": int(bg["uinteger"]),
        },
        "idm": {k: normalize(getattr(IDMVehicle, k)) for k in IDM_KEYS},
        "controlled": [index[id(v)] for v in hw.controlled_vehicles],
        "vehicles": [_vehicle(v) for v in road.vehicles],
        "objects": [_object(o) for o in road.objects],
        "observation_features_range": None
        if not fr
        else {str(k): [float(r[0]), float(r[1])] for k, r in fr.items()},
    }
    if _is_regulated(road):
        out["regulation"] = {
            "steps": int(road.steps),
            "yielding": [i for i, v in enumerate(road.vehicles) if getattr(v, "is_yielding", False)],
        }
    return out


def _is_regulated(road: Any) -> bool:
    from highway_env.road.regulation import RegulatedRoad

    return isinstance(road, RegulatedRoad)


def _index(road: Any, lane: list[Any]) -> tuple[str, str, int]:
    return (str(lane[0]), str(lane[1]), int(lane[2]))


def load_state(env: Any, state: dict[str, Any]) -> None:
    """Loads ``state`` into a live highway-env env of the same id so it continues bit for bit.

    Rebuilds ``road.vehicles`` and ``road.objects`` and sets time, steps, the generator, the
    controlled vehicles, the observation's ``features_range`` and the ``IDMVehicle`` class
    constants (process-wide, as highway-env's intersection-v0 sets them). A config different from
    the env's is applied first (``configure`` then ``reset``).
    """
    from highway_env.vehicle.behavior import IDMVehicle
    from highway_env.vehicle.controller import MDPVehicle
    from highway_env.vehicle.objects import Landmark, Obstacle

    hw = env.unwrapped
    if state.get("env_id") != _env_id(env):
        raise InvalidArgumentError(f"state of {state.get('env_id')!r} cannot load into a {_env_id(env)!r} env", "state")
    cfg = copy.deepcopy(state["config"])
    if hw.road is None or normalize(hw.config) != normalize(cfg):
        hw.config = hw.default_config()
        hw.configure(cfg)
        hw.reset()
    for k in IDM_KEYS:
        value = state["idm"][k]
        if normalize(getattr(IDMVehicle, k)) != value:
            setattr(IDMVehicle, k, list(value) if isinstance(value, list) else value)
    road = hw.road
    vehicles = []
    for d in state["vehicles"]:
        pos = np.array(d["position"], dtype=np.float64)
        route = None if d["route"] is None else [(r[0], r[1], r[2]) for r in d["route"]]
        target = _index(road, d["target_lane_index"])
        v: Any
        if d["class"] == "MDPVehicle":
            v = MDPVehicle(
                road, pos, d["heading"], d["speed"], target, d["target_speed"], np.array(d["target_speeds"]), route
            )
            v.speed_index = d["speed_index"]
        elif d["class"] == "IDMVehicle":
            v = IDMVehicle(road, pos, d["heading"], d["speed"], target, d["target_speed"], route, d["enable_lane_change"])
            v.timer = d["timer"]
            v.DELTA = d["delta"]
        else:
            raise InvalidArgumentError(f"unknown vehicle class {d['class']!r}", "state")
        v.position = pos
        v.heading = d["heading"]
        v.speed = d["speed"]
        v.lane_index = _index(road, d["lane_index"])
        v.lane = road.network.get_lane(v.lane_index)
        v.target_lane_index = target
        v.target_speed = d["target_speed"]
        v.route = route
        v.action = dict(d["action"])
        v.crashed = d["crashed"]
        v.hit = d["hit"]
        v.impact = None if d["impact"] is None else np.array(d["impact"], dtype=np.float64)
        v.check_collisions = d["check_collisions"]
        v.collidable = d["collidable"]
        v.solid = d["solid"]
        vehicles.append(v)
    objects = []
    for d in state.get("objects") or []:
        cls = {"Obstacle": Obstacle, "Landmark": Landmark}[d["class"]]
        o = cls(road, np.array(d["position"], dtype=np.float64), d["heading"], d["speed"])
        o.lane_index = _index(road, d["lane_index"])
        o.lane = road.network.get_lane(o.lane_index)
        o.crashed, o.hit = d["crashed"], d["hit"]
        o.impact = np.array(d["impact"], dtype=np.float64)
        o.check_collisions, o.collidable, o.solid = d["check_collisions"], d["collidable"], d["solid"]
        objects.append(o)
    road.vehicles = vehicles
    road.objects = objects
    reg = state.get("regulation")
    if reg is not None and _is_regulated(road):
        road.steps = int(reg["steps"])
        for i in reg["yielding"]:
            vehicles[i].is_yielding = True
            vehicles[i].yield_timer = 0
            vehicles[i].color = type(road).YIELDING_COLOR
    road.neighbour_vehicles_connected_lanes = hw.config["neighbour_vehicles_connected_lanes"]
    hw.controlled_vehicles = [vehicles[i] for i in state["controlled"]]
    hw.time = state["time"]
    hw.steps = state["steps"]
    hw.done = False
    rng = state["rng"]
    hw.np_random.bit_generator.state = {
        "bit_generator": "PCG64",
        "state": {"state": int(rng["state"]), "inc": int(rng["inc"])},
        "has_uint32": int(rng["has_uint32"]),
        "uinteger": int(rng["uinteger"]),
    }
    road.np_random = hw.np_random
    fr = state.get("observation_features_range")
    hw.observation_type.features_range = None if fr is None else {k: list(r) for k, r in fr.items()}


def _same(a: Any, b: Any) -> bool:
    if isinstance(a, float) and isinstance(b, float):
        return (a == b and np.signbit(a) == np.signbit(b)) or (a != a and b != b)
    if isinstance(a, dict) and isinstance(b, dict):
        return a.keys() == b.keys() and all(_same(a[k], b[k]) for k in a)
    if isinstance(a, list) and isinstance(b, list):
        return len(a) == len(b) and all(_same(x, y) for x, y in zip(a, b))
    if isinstance(a, bool) or isinstance(b, bool):
        return type(a) is type(b) and a == b
    if isinstance(a, (int, float)) and isinstance(b, (int, float)):
        return float(a) == float(b)
    return bool(a == b)


def states_equal(a: dict[str, Any], b: dict[str, Any]) -> bool:
    """Whether two state dicts are equal bit for bit (floats by value and sign; NaN equals NaN)."""
    return _same(normalize(a), normalize(b))


def from_highway_env(env: Any) -> TwinEnv:
    """A :class:`~rad_wrappers.highway.TwinEnv` holding a copy of a live highway-env env's state."""
    from rad_wrappers.highway.env import TwinEnv

    state = export_state(env)
    twin = TwinEnv(state["env_id"], config=state["config"])
    twin.set_state(state)
    return twin


def to_highway_env(twin: Any, env: Any = None) -> Any:
    """A highway-env env (``env``, or a new ``gym.make`` of the twin's id) holding the twin's state."""
    state = twin.get_state()
    if env is None:
        import gymnasium as gym
        import highway_env  # noqa: F401  (registers the highway-env ids)

        env = gym.make(state["env_id"], config=copy.deepcopy(state["config"]))
        env.reset()
    load_state(env, state)
    return env
