"""The simulation reward oracle of Gymnasium's v5 MuJoCo envs: ``R(s, a)`` is one env step from ``s``.

The Gymnasium MuJoCo observations are the physics state (``qpos`` without the translation-invariant
x, or x and y, and ``qvel``), so the reward of a state the env is not in can be *simulated*: set a
private copy of the model to the state the observation describes, run the env's frame skip with
the action, and pay the env's own reward terms on the result. The steps of a batch run in
``mujoco.rollout``'s thread pool, outside the GIL.
"""

from __future__ import annotations

import os
import pickle
from dataclasses import dataclass
from typing import Any, ClassVar

import numpy as np

from rad_wrappers.error import InvalidArgumentError, OracleError, ShapeError
from rad_wrappers.oracles.base import RewardOracle
from rad_wrappers.oracles.mujoco import _check_spaces, _pair, served_env
from rad_wrappers.validation import check_int

__all__ = ["MujocoSimulationReward", "RolloutPhysics", "SimulatedStep", "check_rows"]


@dataclass(frozen=True)
class _Task:
    """How one v5 env pays its reward (read by :func:`_configuration`)."""

    env_id: str
    forward: str | None  # "qpos": x = qpos[0]; "body": xpos of main_body; "mass_center": Humanoid's
    healthy: str | None  # which is_healthy rule
    contact: str | None  # "ant": Σclip(cfrc_ext)²; "humanoid": clip(Σcfrc_ext²)
    ctrl_from_data: bool = False  # Humanoid squares data.ctrl (float64), the others the action


_V5: dict[tuple[str, str], _Task] = {
    ("gymnasium.envs.mujoco.hopper_v5", "HopperEnv"): _Task("Hopper-v5", "qpos", "hopper", None),
    ("gymnasium.envs.mujoco.walker2d_v5", "Walker2dEnv"): _Task("Walker2d-v5", "qpos", "walker2d", None),
    ("gymnasium.envs.mujoco.half_cheetah_v5", "HalfCheetahEnv"): _Task("HalfCheetah-v5", "qpos", None, None),
    ("gymnasium.envs.mujoco.ant_v5", "AntEnv"): _Task("Ant-v5", "body", "ant", "ant"),
    ("gymnasium.envs.mujoco.humanoid_v5", "HumanoidEnv"): _Task(
        "Humanoid-v5", "mass_center", "humanoid", "humanoid", ctrl_from_data=True
    ),
    ("gymnasium.envs.mujoco.swimmer_v5", "SwimmerEnv"): _Task("Swimmer-v5", "qpos", None, None),
    ("gymnasium.envs.mujoco.inverted_pendulum_v5", "InvertedPendulumEnv"): _Task(
        "InvertedPendulum-v5", None, "pendulum", None
    ),
}
_UNBOUNDED = (float("-inf"), float("inf"))
# Envs whose reward is a function of (qpos, qvel, action) only and whose observation carries the
# whole state unclipped: the oracle reproduces the env to rounding on every true observation.
_EXACT = ("HalfCheetah-v5", "Swimmer-v5", "InvertedPendulum-v5")


@dataclass(frozen=True)
class SimulatedStep:
    """One simulated env step per row: the reward, its terms under the env's ``info`` names, termination.

    Attributes:
        rewards: ``[M]`` the reward the env would pay.
        terms: ``[M]`` arrays under the env's ``info`` names (``reward_forward``, ``reward_ctrl``,
            ``reward_survive``, ``reward_contact``, as the env reports them); they sum to ``rewards``.
        terminated: ``[M]`` bools, the env's ``terminated``.
        x_velocity: ``[M]`` the forward velocity the env pays (zeros for InvertedPendulum).
    """

    rewards: np.ndarray
    terms: dict[str, np.ndarray]
    terminated: np.ndarray
    x_velocity: np.ndarray


class RolloutPhysics:
    """A private copy of a MuJoCo model that steps batches of states in ``mujoco.rollout``'s thread pool.

    Shared by the simulation oracles (:class:`MujocoSimulationReward`, and
    :class:`~rad_wrappers.oracles.DmcSimulationReward` for dm-control). The live env's ``MjData``
    is never touched. States are ``mjSTATE_FULLPHYSICS`` rows (time, qpos, qvel, act, ...) built from
    the model's defaults with ``time = 0``. Pickles carry the model's bytes and rebuild the pool.

    Args:
        model: the env's ``mujoco.MjModel`` (copied).
        nthread: threads of the pool; 0 runs on the calling thread.
        private_data: also keep one ``MjData`` (``private``) for steps run outside the pool.
    """

    def __init__(self, model: Any, nthread: int, private_data: bool = False) -> None:
        self.nthread = int(nthread)
        self.private_data = bool(private_data)
        self._model_bytes = pickle.dumps(model)
        self._setup()

    def _setup(self) -> None:
        import mujoco
        from mujoco import rollout

        self.model = model = pickle.loads(self._model_bytes)
        #: The ``mjtState`` spec of a state row.
        self.spec = int(mujoco.mjtState.mjSTATE_FULLPHYSICS.value)
        self.nstate = int(mujoco.mj_stateSize(model, self.spec))
        self._datas = [mujoco.MjData(model) for _ in range(max(1, self.nthread))]
        #: The extra ``MjData`` (``private_data=True``), else ``None``.
        self.private: Any = mujoco.MjData(model) if self.private_data else None
        self._pool = rollout.Rollout(nthread=self.nthread)
        template = mujoco.MjData(model)
        self._template = np.empty(self.nstate)
        mujoco.mj_getState(model, template, self._template, self.spec)
        self._template[0] = 0.0  # time

    def initial_states(self, qpos: np.ndarray, qvel: np.ndarray) -> np.ndarray:
        """State rows ``[M, nstate]`` with ``qpos [M, nq]`` and ``qvel [M, nv]``, the rest the model's defaults."""
        nq = self.model.nq
        state = np.tile(self._template, (qpos.shape[0], 1))
        state[:, 1 : 1 + nq] = qpos
        state[:, 1 + nq : 1 + nq + self.model.nv] = qvel
        return state

    def split(self, state: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """``(qpos [M, nq], qvel [M, nv])`` of state rows (views)."""
        nq = self.model.nq
        return state[:, 1 : 1 + nq], state[:, 1 + nq : 1 + nq + self.model.nv]

    def rollout(self, state: np.ndarray, act: np.ndarray, nstep: int) -> np.ndarray:
        """The states after ``nstep`` physics steps of each row with ``ctrl = act``, in one ``mujoco.rollout`` call (GIL released).

        Every row starts from a zero warm start, so a row's result does not depend on the batch,
        the thread that ran it or the row before it. The arrays are built to the shapes
        ``rollout`` takes, so its Python-side checks are skipped (``skip_checks=True``).
        """
        m = state.shape[0]
        model = self.model
        out = np.empty((m, nstep, self.nstate))
        self._pool.rollout(
            [model] * m,
            self._datas,
            np.ascontiguousarray(state),
            np.ascontiguousarray(np.broadcast_to(act[:, None, :], (m, nstep, act.shape[1]))),
            nstep=nstep,
            initial_warmstart=np.zeros((m, model.nv)),
            state=out,
            sensordata=np.empty((m, nstep, model.nsensordata)),
            skip_checks=True,
        )
        return out[:, -1, :]

    def __getstate__(self) -> dict[str, Any]:
        return {"nthread": self.nthread, "private_data": self.private_data, "_model_bytes": self._model_bytes}

    def __setstate__(self, state: dict[str, Any]) -> None:
        self.__dict__.update(state)
        self._setup()


class MujocoSimulationReward(RewardOracle):
    """Reward ``R(s, a)`` of a v5 MuJoCo env by simulating one env step from the state ``s`` describes.

    Serves Hopper, Walker2d, HalfCheetah, Ant, Humanoid, Swimmer and InvertedPendulum (v5).
    Each observation row is turned into ``qpos``/``qvel`` (the x, or x and y, position the
    observation omits is set to 0: the dynamics and the reward are translation-invariant), the
    env's ``frame_skip`` physics steps run with the action on a private copy of the env's model
    (the live env is never touched), and the env's own terms are paid: forward reward from the
    x displacement over the step, control cost, contact cost, healthy reward and termination.
    The weights, ranges, ``frame_skip``, ``main_body`` and observation layout are read from the
    env, so non-default constructor arguments are honoured.

    A batch runs in one ``mujoco.rollout`` call on ``nthread`` threads (outside the GIL). Ant's and
    Humanoid's terms also need quantities the env reads after ``mj_rnePostConstraint`` (contact
    forces ``cfrc_ext``, body positions); for those the last physics step of each row runs on a
    private ``MjData`` (``mj_step`` then ``mj_rnePostConstraint``, as the env does), the first
    ``frame_skip − 1`` steps still batched.

    Where it equals the env on the env's true observation (``tests/test_oracle_simulation.py``):

    - **HalfCheetah, Swimmer, InvertedPendulum**: exact (to rounding, ~1e-15, and to the solver's
      tolerance where a constraint is active: the env's ``qacc_warmstart`` is not in the
      observation, the oracle starts from zero; up to ~1e-7 measured); ``exact`` is True.
    - **Hopper, Walker2d**: exact unless a velocity is clipped: the observation carries ``qvel``
      clipped to ±10, so a step from a state faster than that is simulated from the clipped one.
    - **Ant**: the control, contact and healthy terms and termination are exact. The forward
      reward is exact on the first step after a reset; later it differs by up to ~0.1 (mean
      ~0.003 under random actions): the env takes the torso's ``xpos`` before the step from the kinematics that its
      previous step's last RK4 stage left behind, which the observation does not carry; the
      oracle uses the kinematics of the observed state itself.
    - **Humanoid**: the same forward-reward caveat (its centre of mass, from ``xipos``; mean
      error ~5e-5), and the PGS solver's warm start is not in the observation (the oracle starts
      from zero), which moves the result by ~1e-8.

    The observation's other parts (Ant's contact forces, Humanoid's ``cinert``, ``cvel``,
    ``qfrc_actuator``, ``cfrc_ext``) are functions of the state and are *not* read: a neighbour
    that perturbs only them gets the reward of its ``qpos``/``qvel``. ``data.time`` is set to 0
    (no served env depends on it). The oracle holds private ``MjData`` objects, so one instance
    must not be called from two threads at once.

    Args:
        env: one of the served v5 envs, optionally inside wrappers that keep its observation and
            action spaces (``gym.make``'s own).
        nthread: threads of the ``mujoco.rollout`` pool; 0 runs the physics on the calling
            thread. The results do not depend on it. Default ``min(2, os.cpu_count())``.

    Raises:
        OracleError: for any other env (v4 versions, subclasses, other tasks), for wrappers that
            change the spaces, or for an observation that does not start with ``qpos`` and ``qvel``.
        InvalidArgumentError: for a bad ``nthread``.

    Example:
        >>> import gymnasium as gym
        >>> import numpy as np
        >>> from rad_wrappers.oracles.simulation import MujocoSimulationReward
        >>> env = gym.make("HalfCheetah-v5")
        >>> oracle = MujocoSimulationReward(env, nthread=0)
        >>> obs, _ = env.reset(seed=0)
        >>> action = np.array([0.5, -1.0, 0.2, 0.0, 0.3, -0.4])
        >>> simulated = oracle(obs[None], action[None])
        >>> _, reward, terminated, _, _ = env.step(action)
        >>> bool(abs(simulated[0] - reward) < 1e-9)
        True
    """

    exact = False
    supported_envs: ClassVar[tuple[str, ...]] = tuple(t.env_id for t in _V5.values())

    def __init__(self, env: Any, nthread: int | None = None) -> None:
        self.nthread = min(2, os.cpu_count() or 1) if nthread is None else check_int(
            nthread, "nthread", minimum=0, maximum=256, meaning="threads of the mujoco.rollout pool; 0 = calling thread"
        )
        self.task, self.config = _configuration(env)
        self.env_id = self.task.env_id
        self.exact = self.env_id in _EXACT
        u = env.unwrapped
        self._physics = RolloutPhysics(u.model, self.nthread, private_data=True)
        width = self.config["skipped_qpos"]
        if self.task.forward == "body":
            self._body_id = int(self.config["main_body_id"])
        need = self._physics.model.nq - width + self._physics.model.nv
        self.obs_dim = int(np.prod(u.observation_space.shape))
        if self.obs_dim < need:
            raise OracleError(
                f"`env` observes {self.obs_dim} values but its model needs {need} (qpos without the "
                f"{width} skipped positions, then qvel): the env's model is not the stock {self.env_id} one; "
                "pass a stock env or a CallableOracle of your own reward",
                "env",
            )
        self.action_dim = int(self._physics.model.nu)

    @classmethod
    def supports(cls, env: Any) -> bool:
        """Whether ``MujocoSimulationReward(env)`` would succeed (``for_env`` asks this)."""
        try:
            _configuration(env)
        except (OracleError, InvalidArgumentError):
            return False
        return True

    def rewards(self, observations: Any, actions: Any) -> np.ndarray:
        """Rewards ``[M]`` of ``observations [M, obs_dim]`` and ``actions [M, action_dim]``."""
        return self.simulate(observations, actions).rewards

    def terms(self, observations: Any, actions: Any) -> dict[str, np.ndarray]:
        """The reward's terms ``[M]`` under the env's ``info`` names and signs; they sum to :meth:`rewards`."""
        return self.simulate(observations, actions).terms

    def terminated(self, observations: Any, actions: Any) -> np.ndarray:
        """``[M]`` bools: whether the env would terminate after the step."""
        return self.simulate(observations, actions).terminated

    def simulate(self, observations: Any, actions: Any) -> SimulatedStep:
        """One simulated env step per row: reward, terms and termination (:class:`SimulatedStep`)."""
        obs, act = self._inputs(observations, actions)
        qpos0, qvel0 = self.states(obs)
        m = obs.shape[0]
        fs = int(self.config["frame_skip"])
        needs_data = self.task.forward in ("body", "mass_center") or self.task.contact is not None
        batched = fs - 1 if needs_data else fs
        state = self._physics.initial_states(qpos0, qvel0)
        if batched > 0:
            state = self._physics.rollout(state, act, batched)
        qpos, qvel = self._physics.split(state)
        extra = self._last_step(state, act, qpos0, qvel0) if needs_data else {}
        if needs_data:
            qpos, qvel = extra["qpos"], extra["qvel"]
        return self._pay(qpos0, qpos, qvel, act, extra)

    def states(self, observations: Any) -> tuple[np.ndarray, np.ndarray]:
        """``(qpos [M, nq], qvel [M, nv])`` the observation rows describe (omitted positions set to 0)."""
        obs = np.asarray(observations, dtype=np.float64)
        skip, nq, nv = int(self.config["skipped_qpos"]), self._physics.model.nq, self._physics.model.nv
        qpos = np.zeros((obs.shape[0], nq))
        qpos[:, skip:] = obs[:, : nq - skip]
        qvel = np.array(obs[:, nq - skip : nq - skip + nv])
        return qpos, qvel

    def _last_step(self, state: np.ndarray, act: np.ndarray, qpos0: np.ndarray, qvel0: np.ndarray) -> dict[str, np.ndarray]:
        """The last physics step of each row on a private MjData, and what the env reads after it."""
        import mujoco

        model, d = self._physics.model, self._physics.private
        m = state.shape[0]
        out: dict[str, np.ndarray] = {
            "qpos": np.empty((m, model.nq)),
            "qvel": np.empty((m, model.nv)),
            "pos_before": np.empty((m, 2)),
            "pos_after": np.empty((m, 2)),
            "contact_cost": np.zeros(m),
        }
        for i in range(m):
            # Position before the step: the kinematics of the observed state.
            d.qpos[:] = qpos0[i]
            d.qvel[:] = qvel0[i]
            mujoco.mj_kinematics(model, d)
            out["pos_before"][i] = self._position(d)
            mujoco.mj_setState(model, d, state[i], self._physics.spec)
            d.qacc_warmstart[:] = 0.0
            d.ctrl[:] = act[i]
            mujoco.mj_step(model, d)
            mujoco.mj_rnePostConstraint(model, d)
            out["qpos"][i] = d.qpos
            out["qvel"][i] = d.qvel
            out["pos_after"][i] = self._position(d)
            out["contact_cost"][i] = self._contact_cost(d.cfrc_ext)
        return out

    def _position(self, d: Any) -> np.ndarray:
        if self.task.forward == "body":
            return np.array(d.xpos[self._body_id, :2])
        mass = self._physics.model.body_mass
        return np.asarray((mass[:, None] * d.xipos).sum(axis=0)[:2] / mass.sum())

    def _contact_cost(self, cfrc_ext: np.ndarray) -> float:
        c = self.config
        if self.task.contact == "ant":
            lo, hi = c["contact_force_range"]
            return float(c["contact_cost_weight"] * np.sum(np.square(np.clip(cfrc_ext, lo, hi))))
        if self.task.contact == "humanoid":
            lo, hi = c["contact_cost_range"]
            return float(np.clip(c["contact_cost_weight"] * np.sum(np.square(cfrc_ext)), lo, hi))
        return 0.0

    def _pay(
        self, qpos0: np.ndarray, qpos: np.ndarray, qvel: np.ndarray, act: np.ndarray, extra: dict[str, np.ndarray]
    ) -> SimulatedStep:
        c, task = self.config, self.task
        m = qpos.shape[0]
        dt = float(c["dt"])
        if task.forward == "qpos":
            x_velocity = (qpos[:, 0] - qpos0[:, 0]) / dt
        elif task.forward is not None:
            x_velocity = (extra["pos_after"][:, 0] - extra["pos_before"][:, 0]) / dt
        else:
            x_velocity = np.zeros(m)
        if task.healthy == "pendulum":
            terminated = ~np.isfinite(qpos).all(axis=1) | ~np.isfinite(qvel).all(axis=1) | (np.abs(qpos[:, 1]) > 0.2)
            survive = (~terminated).astype(np.float64)
            return SimulatedStep(survive, {"reward_survive": survive}, terminated, x_velocity)
        terms: dict[str, np.ndarray] = {}
        if task.healthy is not None:
            healthy = self._healthy(qpos, qvel)
            terms["reward_survive"] = healthy * float(c["healthy_reward"])
            terminated = ~healthy if c["terminate_when_unhealthy"] else np.zeros(m, dtype=bool)
        else:
            terminated = np.zeros(m, dtype=bool)
        terms["reward_forward"] = float(c["forward_reward_weight"]) * x_velocity
        terms["reward_ctrl"] = -float(c["ctrl_cost_weight"]) * np.sum(np.square(act), axis=1)
        if task.contact is not None:
            terms["reward_contact"] = -extra["contact_cost"]
        total = terms.get("reward_survive", 0.0) + terms["reward_forward"] + terms["reward_ctrl"] + terms.get("reward_contact", 0.0)
        return SimulatedStep(np.asarray(total, dtype=np.float64), terms, terminated, x_velocity)

    def _healthy(self, qpos: np.ndarray, qvel: np.ndarray) -> np.ndarray:
        c, rule = self.config, self.task.healthy
        z_lo, z_hi = c["healthy_z_range"]
        if rule in ("hopper", "walker2d"):
            z, angle = qpos[:, 1], qpos[:, 2]
            a_lo, a_hi = c["healthy_angle_range"]
            ok = (z_lo < z) & (z < z_hi) & (a_lo < angle) & (angle < a_hi)
            if rule == "hopper":
                s_lo, s_hi = c["healthy_state_range"]
                state = np.concatenate([qpos, qvel], axis=1)[:, 2:]
                ok &= np.all((s_lo < state) & (state < s_hi), axis=1)
            return np.asarray(ok)
        z = qpos[:, 2]
        if rule == "ant":
            finite = np.isfinite(qpos).all(axis=1) & np.isfinite(qvel).all(axis=1)
            return np.asarray(finite & (z_lo <= z) & (z <= z_hi))
        return np.asarray((z_lo < z) & (z < z_hi))  # humanoid

    def _inputs(self, observations: Any, actions: Any) -> tuple[np.ndarray, np.ndarray]:
        return check_rows(observations, actions, self.obs_dim, self.action_dim, self.env_id, "pass a batch (add a leading axis for a single row)")

    def __repr__(self) -> str:
        return f"MujocoSimulationReward({self.env_id}, nthread={self.nthread})"


def check_rows(observations: Any, actions: Any, obs_dim: int, action_dim: int, served: str, hint: str) -> tuple[np.ndarray, np.ndarray]:
    """``(observations [M, obs_dim], actions [M, action_dim])`` as float64 (the actions C-contiguous, as
    ``mujoco.rollout`` takes them), or :class:`ShapeError` / :class:`InvalidArgumentError` naming the argument."""
    obs = np.asarray(observations, dtype=np.float64)
    act = np.asarray(actions, dtype=np.float64)
    for arg, x, width in (("observations", obs, obs_dim), ("actions", act, action_dim)):
        if x.ndim != 2 or x.shape[1] != width:
            raise ShapeError(f"wrong shape for `{arg}`: expected [M, {width}] for {served}, got {list(x.shape)}: {hint}", arg)
        if not np.all(np.isfinite(x)):
            raise InvalidArgumentError(f"`{arg}` contains NaN or infinite values: pass finite {arg}", arg)
    if obs.shape[0] != act.shape[0]:
        raise ShapeError(
            f"`actions` has {act.shape[0]} rows but `observations` has {obs.shape[0]}: pass one action per observation",
            "actions",
        )
    return obs, np.ascontiguousarray(act)


def _configuration(env: Any) -> tuple[_Task, dict[str, Any]]:
    """``(task, configuration)`` read from ``env``, or :class:`OracleError`."""
    u, task = served_env(env, _V5, _unsupported_reason)
    _check_spaces(env, u, task.env_id)
    structure = dict(getattr(u, "observation_structure", {}) or {})
    config: dict[str, Any] = {
        "frame_skip": int(u.frame_skip),
        "dt": float(u.dt),
        "skipped_qpos": int(structure.get("skipped_qpos", 0)),
    }
    if task.healthy == "pendulum":
        return task, config
    config["forward_reward_weight"] = float(u._forward_reward_weight)
    config["ctrl_cost_weight"] = float(u._ctrl_cost_weight)
    if task.healthy is not None:
        config["healthy_reward"] = float(u._healthy_reward)
        config["healthy_z_range"] = _pair(u._healthy_z_range)
        config["terminate_when_unhealthy"] = bool(u._terminate_when_unhealthy)
    if task.healthy in ("hopper", "walker2d"):
        config["healthy_angle_range"] = _pair(u._healthy_angle_range)
    config["healthy_state_range"] = _pair(u._healthy_state_range) if task.healthy == "hopper" else _UNBOUNDED
    if task.contact is not None:
        config["contact_cost_weight"] = float(u._contact_cost_weight)
    if task.contact == "ant":
        config["contact_force_range"] = _pair(u._contact_force_range)
        import mujoco

        config["main_body_id"] = _body_id(mujoco, u.model, u._main_body)
    if task.contact == "humanoid":
        config["contact_cost_range"] = _pair(u._contact_cost_range)
    return task, config


def _body_id(mujoco: Any, model: Any, body: Any) -> int:
    if isinstance(body, str):
        i = int(mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, body))
    elif isinstance(body, (int, np.integer)) and not isinstance(body, bool):
        i = int(body)
    else:
        i = -1
    if not 0 <= i < model.nbody:
        raise OracleError(f"`main_body` {body!r} is not a body of the model: pass a body name or index", "main_body")
    return i


def _unsupported_reason(cls: type) -> str:
    module, name = cls.__module__, cls.__name__
    for base in cls.__mro__[1:]:
        task = _V5.get((base.__module__, base.__name__))
        if task is not None:
            return (
                f"`env` is {name}, a subclass of the {task.env_id} env, which may change its reward or dynamics: "
                f"pass a stock {task.env_id} env, or wrap your reward in CallableOracle"
            )
    prefix = "gymnasium.envs.mujoco."
    if module.startswith(prefix):
        stem, _, version = module[len(prefix) :].rpartition("_v")
        for task in _V5.values():
            if task.env_id.split("-")[0].lower() == stem.replace("_", ""):
                return (
                    f"`env` is {task.env_id.split('-')[0]}-v{version}; only the v5 envs are simulated: "
                    f"make the env with gym.make('{task.env_id}')"
                )
    return (
        f"`env` is {module}.{name}; MujocoSimulationReward serves only "
        f"{', '.join(MujocoSimulationReward.supported_envs)}: use LearnedRewardModel or CallableOracle for other envs"
    )
