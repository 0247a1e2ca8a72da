"""The simulation reward oracle of highway-env: ``R(s, a)`` is one policy step of the scene ``s`` describes.

A Kinematics observation lists the ego and its nearest vehicles, so the reward of an observation
the env is not in can be *simulated*: take the env's scene as it stands before the step, move the
ego and every observed vehicle to where ``s`` puts it, step that scene one policy step with the
action on the Rust twin (IDM/MOBIL driving the others), and pay the env's reward. On the env's own
observation nothing moves, and the reward is the env's, bit for bit.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from rad_wrappers._core import HighwayScene, HighwaySim
from rad_wrappers.error import InvalidArgumentError, OracleError, ShapeError
from rad_wrappers.oracles.base import EnvOracle, RewardOracle
from rad_wrappers.validation import check_int

__all__ = ["HighwaySimulationReward"]


def _twin_ids() -> tuple[str, ...]:
    return tuple(HighwaySim.env_ids())


def _is_highway_env(u: Any) -> bool:
    try:
        from highway_env.envs.common.abstract import AbstractEnv
    except ImportError:  # pragma: no cover - highway-env is a dependency
        return False
    return isinstance(u, AbstractEnv)


class _Member:
    """Where one env's scene comes from: a twin's simulator, a twin vector env's member, or a live highway-env env."""

    def __init__(self, env: Any, index: int | None = None) -> None:
        from rad_wrappers.highway.env import TwinEnv
        from rad_wrappers.highway.vector import TwinVectorEnv

        self.env, self.index = env, index
        u = getattr(env, "unwrapped", env)
        if isinstance(u, TwinVectorEnv):
            self.kind = "vector"
            self.env_id = u.env_id
        elif isinstance(u, TwinEnv):
            self.kind = "twin"
            self.env_id = u.env_id
        elif _is_highway_env(u):
            spec_id = getattr(getattr(u, "spec", None), "id", None)
            from rad_wrappers.highway.state import export_state

            self.kind = "highway-env"
            self.env_id = spec_id or type(u).__name__
            if self.env_id not in _twin_ids():
                raise OracleError(
                    f"`env` is highway-env's {self.env_id}, which the Rust twin does not simulate (it has {list(_twin_ids())}): "
                    "use HighwayReward or LearnedRewardModel for it",
                    "env",
                )
            self._export = export_state
        else:
            raise OracleError(
                f"`env` is a {type(u).__name__}: HighwaySimulationReward serves highway-env's envs and the twin's "
                f"rad/ envs {list(_twin_ids())} (one env, a TwinVectorEnv, or a synchronous vector env of them); "
                "use LearnedRewardModel for other envs",
                "env",
            )
        self.u = u

    def scene(self, observation: Any = None) -> HighwayScene:
        """The scene as it stands. A twin's reference is the observation it last returned (its snapshot
        carries it); a highway-env env's is ``observation`` (the one acted on), else the one it shows now."""
        if self.kind == "twin":
            return HighwayScene(self.u.snapshot())
        if self.kind == "vector":
            return HighwayScene(self.u.sim.snapshot(self.index))
        if getattr(self.u, "road", None) is None:
            raise OracleError("the highway-env env has no scene yet: reset it before scoring observations", "env")
        state = self._export(self.u)
        sim = HighwaySim(state["env_id"], state["config"])
        sim.set_state(state)
        snapshot = sim.snapshot()
        reference = None if observation is None else np.ascontiguousarray(observation, dtype=np.float32).reshape(-1)
        return HighwayScene(snapshot, reference)


def _members(env: Any) -> list[_Member]:
    """One :class:`_Member` per env of ``env`` (a gymnasium env, a gymnasium or SB3 vector env, or a TwinVectorEnv)."""
    from rad_wrappers.highway.vector import TwinVectorEnv

    u = getattr(env, "unwrapped", env)
    if isinstance(u, TwinVectorEnv):
        return [_Member(u, i) for i in range(u.num_envs)]
    envs = getattr(u, "envs", None)
    if isinstance(envs, (list, tuple)) and envs:  # gymnasium's SyncVectorEnv, SB3's DummyVecEnv
        return [_Member(e) for e in envs]
    if hasattr(u, "num_envs") and not hasattr(u, "road") and not hasattr(u, "snapshot"):
        raise OracleError(
            f"`env` is a {type(u).__name__} whose members live in other processes: HighwaySimulationReward reads each "
            "member's scene before every step, so build the vector env synchronously (SyncVectorEnv, DummyVecEnv or "
            "TwinVectorEnv) or use HighwayReward",
            "env",
        )
    return [_Member(env)]


class HighwaySimulationReward(EnvOracle, RewardOracle):
    """Reward ``R(s, a)`` of a highway-env env by simulating one policy step of the scene ``s`` describes.

    Serves highway-fast-v0, highway-v0, merge-v0, roundabout-v0 and intersection-v0 with the
    Kinematics observation (any features, absolute or relative, normalised or not, clipped or
    not; not ``order: "shuffled"``), on highway-env itself (its scene is exported to the twin) or on
    the twin (``rad/<id>``), one env or a synchronous vector env of them.

    **How a row becomes a scene.** The oracle starts from the env's scene as it stands before the
    step: the regret wrappers (:class:`~rad_wrappers.CCERReward`,
    :class:`~rad_wrappers.VectorCCERReward`, :class:`~rad_wrappers.sb3.VecCCERReward`) call
    :meth:`before_step` just before the env steps and :meth:`after_step` once the step's regret is
    computed; called outside a step, the oracle reads the env's current scene. Each observation row
    ``s`` then moves the entity its row shows (row 0 the ego, row ``i`` the ``i``-th nearest
    vehicle or obstacle of the current observation) by the difference between ``s`` and the
    current observation, decoded through the observation's normalisation; relative rows move with
    the ego. The scene is stepped one policy step with the action on the Rust twin (IDM and MOBIL
    drive the others, exactly as highway-env's step would) and the env's reward is paid.

    What the observation does not carry, and the default taken (the env's own, so the scene of the
    env's true observation *is* the env and its reward is exact):

    - vehicles no row shows (beyond ``vehicles_count`` or the perception distance): where they are;
    - each vehicle's IDM/MOBIL parameters (``DELTA``, politeness, …), target speed, route, MOBIL
      decision timer, crash flags: the vehicle's own;
    - the road, the time, the regulation state (intersection) and the generator (the spawns of
      intersection-v0's next step): the env's;
    - heading, where the observation has no heading feature: turned to the new velocity's direction
      (kept below 1 m/s, where the speed is the velocity projected on it); lanes: the closest lane
      to the new position (a vehicle not changing lanes targets its new lane);
    - ``presence`` and the route/lane-offset features are not read: a row keeps its vehicle and an
      empty row stays empty (at ε ≤ 0.5 a neighbour cannot flip a presence bit across 0.5 anyway).

    ``exact`` is True: on the env's true observation the oracle equals the env's reward bit for bit
    on the twin, and on highway-env as far as the twin does (docs/highway-twin.md's exact tier).

    Rows are assigned to members in order: ``M`` rows over ``n`` members are ``M / n`` consecutive
    rows per member (how :class:`~rad_wrappers.ccer.RegretSignal` lays out a batch's neighbours).

    The oracle holds its env (not pickled: a copy or an unpickled oracle must be re-bound with
    :meth:`bind`, which the regret wrappers do for an oracle they are given unbound).

    Args:
        env: the env whose scenes the oracle simulates (as above).
        threads: OS threads over which a member's rows run (the GIL released); the results do not
            depend on it.

    Raises:
        OracleError: an env that is not a served highway-env or twin env, or whose members live in
            other processes; an ``order: "shuffled"`` observation.

    Example:
        >>> import gymnasium as gym
        >>> import rad_wrappers  # noqa: F401  (registers the rad/ ids)
        >>> from rad_wrappers.oracles import HighwaySimulationReward
        >>> env = gym.make("rad/highway-fast-v0")
        >>> obs, _ = env.reset(seed=0)
        >>> oracle = HighwaySimulationReward(env)
        >>> simulated = oracle(obs[None], [3])
        >>> _, reward, *_ = env.step(3)
        >>> bool(simulated[0] == reward)
        True
    """

    exact = True
    scene_dependent = True

    def __init__(self, env: Any, threads: int = 1) -> None:
        self.threads = check_int(threads, "threads", minimum=1, maximum=256)
        self._env: Any = None
        self._members: list[_Member] = []
        self._scenes: list[HighwayScene] | None = None
        self.bind(env)

    # ------------------------------------------------------------------ binding and scenes
    @property
    def env(self) -> Any:
        """The env the oracle simulates (``None`` once copied or unpickled, until :meth:`bind`)."""
        return self._env

    def bind(self, env: Any) -> None:
        """Simulates the scenes of ``env`` from now on (checked as the constructor checks it)."""
        members = _members(env)
        self._check_order(members)
        self._env, self._members, self._scenes = env, members, None

    @staticmethod
    def _check_order(members: list[_Member]) -> None:
        cfg = getattr(members[0].u, "config", None)
        obs_cfg = cfg.get("observation", {}) if isinstance(cfg, dict) else {}
        if isinstance(obs_cfg, dict):
            if obs_cfg.get("type", "Kinematics") != "Kinematics":
                raise OracleError(
                    f"HighwaySimulationReward reads Kinematics observations, and this env observes {obs_cfg.get('type')!r}: "
                    "configure observation type 'Kinematics' or use LearnedRewardModel",
                    "env",
                )
            if obs_cfg.get("order") == "shuffled":
                raise OracleError(
                    "observation order 'shuffled' hides which vehicle each row shows: configure order 'sorted' (the default)",
                    "env",
                )

    def _bound(self) -> list[_Member]:
        if self._env is None:
            raise OracleError(
                "this HighwaySimulationReward is not bound to an env (a copy or an unpickled one): call oracle.bind(env)", "env"
            )
        return self._members

    def before_step(self, observations: Any = None) -> None:
        """Takes every member's scene as it stands (the regret wrappers call this just before the env steps,
        with the observations acted on: a highway-env member's rows are matched against them)."""
        members = self._bound()
        obs = None if observations is None else np.asarray(observations)
        if obs is not None and len(obs) != len(members):
            obs = None
        self._scenes = [m.scene(None if obs is None else obs[i]) for i, m in enumerate(members)]

    def after_step(self) -> None:
        """Drops the scenes :meth:`before_step` took."""
        self._scenes = None

    def scenes(self) -> list[HighwayScene]:
        """The members' scenes the next call scores against: :meth:`before_step`'s, or the current ones."""
        return self._scenes if self._scenes is not None else [m.scene() for m in self._bound()]

    # ------------------------------------------------------------------ scoring
    def rewards(self, observations: Any, actions: Any) -> np.ndarray:
        return self.step(observations, actions)[0]

    def step(self, observations: Any, actions: Any) -> tuple[np.ndarray, np.ndarray]:
        """``(rewards [M], terminated [M])`` of one simulated policy step per row."""
        scenes = self.scenes()
        n = len(scenes)
        shape = tuple(np.shape(scenes[0].observation))
        obs = np.asarray(observations, dtype=np.float32)
        m = len(obs)
        if obs.shape[1:] != shape and obs.shape[1:] != (int(np.prod(shape)),):
            raise ShapeError(f"`observations` has shape {obs.shape}: rows of the env's observation shape {shape} are expected", "observations")
        try:
            acts = np.asarray(actions).reshape(-1)
        except (TypeError, ValueError):
            raise InvalidArgumentError(f"`actions` must be {m} ints, got {actions!r}", "actions") from None
        if acts.dtype.kind not in "iu" and not (acts.dtype.kind == "f" and np.all(acts == np.round(acts))):
            raise InvalidArgumentError(f"`actions` must be whole numbers (discrete meta-actions), got {acts!r}", "actions")
        if len(acts) != m:
            raise ShapeError(f"`actions` has {len(acts)} entries for {m} observations: pass one per observation", "actions")
        if m % n:
            raise ShapeError(
                f"{m} rows cannot be split over the env's {n} members: pass M = g x {n} rows, member i's being rows [i g, (i + 1) g)",
                "observations",
            )
        acts = acts.astype(np.int64)
        flat = np.ascontiguousarray(obs.reshape(m, -1))
        g = m // n
        rewards, terminated = np.empty(m), np.empty(m, dtype=bool)
        for i, scene in enumerate(scenes):
            rows = slice(i * g, (i + 1) * g)
            if g:
                rewards[rows], terminated[rows] = scene.step_batch(flat[rows], acts[rows], threads=self.threads)
        return rewards, terminated

    # ------------------------------------------------------------------ copies
    def __getstate__(self) -> dict[str, Any]:
        """Pickles the configuration only: the env (and its scenes) stay behind; :meth:`bind` a copy."""
        return {"threads": self.threads}

    def __setstate__(self, state: dict[str, Any]) -> None:
        self.threads = int(state["threads"])
        self._env, self._members, self._scenes = None, [], None

    def __deepcopy__(self, memo: dict[int, Any]) -> HighwaySimulationReward:
        new = type(self).__new__(type(self))
        new.__setstate__(self.__getstate__())
        return new
