"""The simulation reward oracle of dm-control's walker, cheetah, hopper and cartpole tasks.

dm-control pays for the state its step ends in (:class:`~rad_wrappers.oracles.DmcReward` computes
that reward from an observation). This oracle first *simulates* the step: it turns each observation
row back into ``qpos``/``qvel``, runs the env's physics sub-steps with the action in
``mujoco.rollout``'s thread pool (outside the GIL), writes the observation of the state reached and
pays :class:`DmcReward` on it.
"""

from __future__ import annotations

import os
from typing import Any, ClassVar

import gymnasium as gym
import numpy as np

from rad_wrappers.error import OracleError
from rad_wrappers.oracles.base import EnvOracle, RewardOracle
from rad_wrappers.oracles.dmc import DmcReward, _flat_fields
from rad_wrappers.oracles.simulation import RolloutPhysics, check_rows
from rad_wrappers.validation import check_int

__all__ = ["DmcSimulationReward"]

_HINGE, _SLIDE = 3, 2
_PROBE = 0.3  # radians: the joint offset the planar calibration probes with


class DmcSimulationReward(EnvOracle, RewardOracle):
    """Reward ``R(s, a)`` of a dm-control suite task by simulating one control step from the state ``s`` describes.

    Serves the tasks :class:`DmcReward` serves: ``dm_control/walker-{stand,walk,run}-v0``,
    ``cheetah-run``, ``hopper-{stand,hop}`` and the ``cartpole`` tasks. For each row:

    1. **State.** ``qvel`` is ``velocity``. ``qpos`` comes from the observation:

       - cheetah, hopper: ``position`` is ``qpos[1:]``; the translation-invariant ``rootx`` is 0;
       - walker: each hinge angle is the difference of its body's and its parent's planar angle
         ``atan2(xz, xx)`` in ``orientations`` (less the angles at ``qpos0``, times the axis
         sign), ``rootz`` is ``height`` less the torso's height at ``qpos0``, ``rootx`` is 0;
       - cartpole: the cart position is ``position[0]``, the pole hinges as the walker's from
         the poles' ``(zz, xz)``.

       Hinge angles come back modulo 2π; only the unlimited root and pole hinges can leave
       (−π, π], and the dynamics do not see the turn. hopper's ``touch`` is not read.
    2. **Step.** The env's ``n_sub_steps`` physics steps with ``ctrl = action`` on a private copy
       of the model (``time`` 0, zero solver warm start), batched in one ``mujoco.rollout`` call.
    3. **Reward.** :class:`DmcReward` of the observation of the state reached (hopper's ``touch``
       is written as 0; no reward reads it).

    On the env's true observation it reproduces the env's reward (``tests/test_oracle_dmc_simulation.py``):
    to rounding where no contact is active, and to the constraint solver's tolerance where one is
    (the env's ``qacc_warmstart`` is not in the observation). The planar model is checked when the
    oracle is built: each hinge must turn its body and all below it about ``y`` and nothing else.
    One instance must not be called from two threads at once.

    Args:
        env: a served ``dm_control/<domain>-<task>-v0`` env, raw (Dict observations) or under
            ``FlattenObservation``.
        nthread: threads of the ``mujoco.rollout`` pool; 0 runs on the calling thread. The results
            do not depend on it. Default ``min(2, os.cpu_count())``.

    Raises:
        OracleError: for any other env or task, or a modified model (see :class:`DmcReward`).
        InvalidArgumentError: for a bad ``nthread``.

    Example:
        >>> import gymnasium as gym
        >>> import numpy as np
        >>> import shimmy  # registers the dm_control/ ids
        >>> from rad_wrappers.oracles import DmcSimulationReward
        >>> env = gym.wrappers.FlattenObservation(gym.make("dm_control/cheetah-run-v0"))
        >>> oracle = DmcSimulationReward(env, nthread=0)
        >>> obs, _ = env.reset(seed=0)
        >>> action = np.full(6, 0.5)
        >>> simulated = oracle(obs[None], action[None])
        >>> _, reward, *_ = env.step(action)
        >>> bool(abs(simulated[0] - reward) < 1e-9)
        True
    """

    # Exact on the true observation (to rounding, and to the solver's tolerance under contact), so
    # CCER's reward_source="auto" takes R(z, a) from the env.
    exact = True
    supported_tasks: ClassVar[tuple[str, ...]] = DmcReward.supported_tasks

    def __init__(self, env: Any, nthread: int | None = None) -> None:
        self.nthread = min(2, os.cpu_count() or 1) if nthread is None else check_int(
            nthread, "nthread", minimum=0, maximum=256, meaning="threads of the mujoco.rollout pool; 0 = calling thread"
        )
        self._reward = DmcReward(env)  # checks the env, the task and the wrappers
        self.task = self._reward.task
        u = env.unwrapped
        inner = vars(u)["_env"]
        self.n_sub_steps = int(inner._n_sub_steps)
        self.fields = {key: (start, width) for key, start, width in _flat_fields(u.observation_space)}
        self.obs_dim = int(gym.spaces.flatdim(u.observation_space))
        self._physics = RolloutPhysics(inner.physics.model.ptr, self.nthread, private_data=True)
        self.action_dim = int(self._physics.model.nu)
        self._layout = _calibrate(self._physics, self.task.split("-")[0])

    def rewards(self, observations: Any, actions: Any) -> np.ndarray:
        """Rewards ``[M]`` of flattened ``observations [M, obs_dim]`` and ``actions [M, action_dim]``."""
        obs, act = self._inputs(observations, actions)
        return np.asarray(self._reward(self._step(obs, act), act))

    def step_observations(self, observations: Any, actions: Any) -> np.ndarray:
        """The flattened observations ``[M, obs_dim]`` of the states one control step from each row's."""
        return self._step(*self._inputs(observations, actions))

    def _step(self, obs: np.ndarray, act: np.ndarray) -> np.ndarray:
        qpos, qvel = self.states(obs)
        state = self._physics.rollout(self._physics.initial_states(qpos, qvel), act, self.n_sub_steps)
        return self.observations(*self._physics.split(state))

    def states(self, observations: Any) -> tuple[np.ndarray, np.ndarray]:
        """``(qpos [M, nq], qvel [M, nv])`` the flattened observation rows describe (``rootx`` 0)."""
        obs = np.asarray(observations, dtype=np.float64)
        lay, model = self._layout, self._physics.model
        qpos = np.tile(model.qpos0, (obs.shape[0], 1))
        qvel = np.array(self._field(obs, "velocity"))
        if lay["kind"] == "qpos":
            qpos[:, 0] = 0.0
            qpos[:, 1:] = self._field(obs, "position")
            return qpos, qvel
        if lay["kind"] == "walker":
            pairs = self._field(obs, "orientations").reshape(obs.shape[0], -1, 2)  # (xx, xz) per body 1..
            height = self._field(obs, "height")[:, 0]
            qpos[:, lay["rootx"]] = 0.0
            qpos[:, lay["rootz"]] = model.qpos0[lay["rootz"]] + height - lay["z0"]
        else:  # cartpole
            position = self._field(obs, "position")
            pairs = position[:, 1:].reshape(obs.shape[0], -1, 2)  # (zz, xz) per pole
            qpos[:, lay["slider"]] = position[:, 0]
        angles = np.arctan2(pairs[:, :, 1], pairs[:, :, 0])  # the observed bodies' planar angles (cos, sin pairs)
        full = np.zeros((obs.shape[0], model.nbody))
        full[:, lay["observed"]] = angles
        for adr, body, parent, sign in lay["hinges"]:
            rel = (full[:, body] - lay["c"][body]) - (full[:, parent] - lay["c"][parent])
            qpos[:, adr] = model.qpos0[adr] + sign * _wrap(rel)
        return qpos, qvel

    def observations(self, qpos: np.ndarray, qvel: np.ndarray) -> np.ndarray:
        """Flattened observations ``[M, obs_dim]`` of states ``qpos [M, nq]``, ``qvel [M, nv]`` (hopper's ``touch`` 0)."""
        lay, model = self._layout, self._physics.model
        m = qpos.shape[0]
        out = np.zeros((m, self.obs_dim))
        self._put(out, "velocity", qvel)
        if lay["kind"] == "qpos":
            self._put(out, "position", qpos[:, 1:])
            return out
        angles = np.tile(lay["c"], (m, 1))
        for adr, body, _parent, sign in lay["hinges"]:
            turn = sign * (qpos[:, adr] - model.qpos0[adr])
            angles[:, lay["below"][body]] += turn[:, None]
        observed = angles[:, lay["observed"]]
        cos_sin = np.stack([np.cos(observed), np.sin(observed)], axis=2).reshape(m, -1)
        if lay["kind"] == "walker":
            self._put(out, "orientations", cos_sin)
            self._put(out, "height", (lay["z0"] + qpos[:, lay["rootz"]] - model.qpos0[lay["rootz"]])[:, None])
        else:
            self._put(out, "position", np.concatenate([qpos[:, [lay["slider"]]], cos_sin], axis=1))
        return out

    def _field(self, obs: np.ndarray, key: str) -> np.ndarray:
        start, width = self.fields[key]
        return obs[:, start : start + width]

    def _put(self, out: np.ndarray, key: str, values: np.ndarray) -> None:
        start, width = self.fields[key]
        out[:, start : start + width] = values

    def _inputs(self, observations: Any, actions: Any) -> tuple[np.ndarray, np.ndarray]:
        hint = "pass a batch of flattened rows (gymnasium.spaces.flatten; add a leading axis for a single row)"
        return check_rows(observations, actions, self.obs_dim, self.action_dim, f"dm_control/{self.task}", hint)

    def __repr__(self) -> str:
        return f"DmcSimulationReward({self.task}, nthread={self.nthread})"


def _wrap(angle: np.ndarray) -> np.ndarray:
    """``angle`` into [−π, π)."""
    return np.asarray((angle + np.pi) % (2 * np.pi) - np.pi)


def _planar_angles(mujoco: Any, model: Any, data: Any, qpos: np.ndarray) -> np.ndarray:
    """Every body's angle about ``y`` (``atan2(xz, xx)`` of its ``xmat``) at ``qpos``, and ``data`` at it."""
    data.qpos[:] = qpos
    mujoco.mj_kinematics(model, data)
    xmat = data.xmat.reshape(-1, 3, 3)
    return np.asarray(np.arctan2(xmat[:, 0, 2], xmat[:, 0, 0]))


def _calibrate(physics: RolloutPhysics, domain: str) -> dict[str, Any]:
    """How the domain's observation maps to ``qpos``: checked against the model's kinematics.

    For walker and cartpole: each hinge's ``(qpos address, body, parent, axis sign)``, every body's
    angle ``c`` at ``qpos0``, the bodies below each body, and the walker's torso height at ``qpos0``.
    """
    import mujoco

    model, data = physics.model, physics.private
    if domain in ("cheetah", "hopper"):
        if model.jnt_type[0] != _SLIDE or not np.allclose(model.jnt_axis[0], [1, 0, 0]) or model.jnt_qposadr[0] != 0:
            raise OracleError(f"the {domain} model's first joint is not the x slide the observation omits: pass a stock suite env", "env")
        return {"kind": "qpos"}
    c = _planar_angles(mujoco, model, data, model.qpos0)
    xmat0 = data.xmat.reshape(-1, 3, 3).copy()
    xpos0 = data.xpos.copy()
    if not np.allclose(xmat0[:, 1], [0, 1, 0], atol=1e-12):
        raise OracleError(f"the {domain} model has a body not upright about y at qpos0: the oracle needs a planar model", "env")
    below = {b: [d for d in range(model.nbody) if _is_below(model, d, b)] for b in range(model.nbody)}
    hinges, seen = [], set()
    for j in range(model.njnt):
        body, adr = int(model.jnt_bodyid[j]), int(model.jnt_qposadr[j])
        if model.jnt_type[j] == _SLIDE:
            continue
        if model.jnt_type[j] != _HINGE or body in seen:
            raise OracleError(f"the {domain} model's joint {j} is not the one hinge of its body: the oracle needs a planar chain", "env")
        seen.add(body)
        q = model.qpos0.copy()
        q[adr] += _PROBE
        turn = _planar_angles(mujoco, model, data, q) - c
        sign = float(np.round(turn[body] / _PROBE))
        expect = np.zeros(model.nbody)
        expect[below[body]] = sign * _PROBE
        if sign not in (-1.0, 1.0) or not np.allclose(_wrap(turn - expect), 0.0, atol=1e-9):
            raise OracleError(f"the {domain} model's hinge {j} does not turn its body and those below it about y: the oracle needs a planar chain", "env")
        hinges.append((adr, body, int(model.body_parentid[body]), sign))
    layout: dict[str, Any] = {"kind": domain, "c": c, "below": below, "hinges": hinges}
    slides = {tuple(np.round(model.jnt_axis[j]).astype(int)): int(model.jnt_qposadr[j]) for j in range(model.njnt) if model.jnt_type[j] == _SLIDE}
    if domain == "walker":
        torso = int(model.body("torso").id)
        layout.update(observed=list(range(1, model.nbody)), rootx=slides[(1, 0, 0)], rootz=slides[(0, 0, 1)])
        layout["z0"] = float(xpos0[torso, 2])
        q = model.qpos0.copy()
        q[[adr for adr, *_ in hinges]] += _PROBE
        _planar_angles(mujoco, model, data, q)
        if abs(data.xpos[torso, 2] - layout["z0"]) > 1e-12:
            raise OracleError("the walker's torso height depends on its hinges: the oracle needs the stock model", "env")
    else:
        layout.update(observed=list(range(2, model.nbody)), slider=slides[(1, 0, 0)])
    return layout


def _is_below(model: Any, body: int, ancestor: int) -> bool:
    while body != ancestor and body != 0:
        body = int(model.body_parentid[body])
    return body == ancestor

