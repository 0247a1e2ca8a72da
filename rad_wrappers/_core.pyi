"""Stubs of the Rust extension ``rad_wrappers._core`` (hand-written; checked by ``mypy.stubtest``)."""

from collections.abc import Mapping
from typing import Any, final

import numpy as np
import numpy.typing as npt
from typing_extensions import Self

__all__ = [
    "NeighbourhoodKernel",
    "ccer_regret",
    "ccer_step",
    "ccer_step_one",
    "LocomotionRewardKernel",
    "HighwayRewardKernel",
    "DmcRewardKernel",
    "AttackKernel",
    "round_toward",
    "every_mask",
    "bernoulli_mask",
    "TopFractionKernel",
    "forced_sequences",
    "forced_box_sequences",
    "critical_choice",
    "poisson_level_weights",
    "MAX_LEVELS",
    "MAX_ELEMENTS",
    "MAX_SEQUENCES",
    "NumpyGenerator",
    "HighwaySim",
    "HighwaySnapshot",
    "HighwayScene",
    "HighwayVecSim",
    "__version__",
    "_raise_for_test",
]

__version__: str

#: The most values one call allocates (2**31): a larger request (``k * N * D`` samples,
#: ``max_sequences * n`` forced actions, draw counts) raises ``InvalidArgumentError`` naming the
#: argument and the size before anything is allocated.
MAX_ELEMENTS: int

# Conventions of every function and class here: arrays may have any memory layout (C or
# Fortran order, transposed, negative strides); a wrong dtype raises ``DtypeError``, a wrong
# shape ``ShapeError``, an integer argument that is not an int or is out of range (``2**64``)
# ``InvalidArgumentError`` naming it; no Rust panic escapes (it becomes ``InternalError``).

def _raise_for_test(kind: str) -> None:
    """Raises the error of ``kind`` as the extension raises it (tests of the error model):
    ``"invalid"``, ``"shape"``, ``"unknown_choice"``, ``"out_of_bounds"``, ``"dtype"``,
    ``"internal"``, a caught Rust panic ``"panic"`` or a poisoned lock ``"poisoned_lock"``."""

@final
class NeighbourhoodKernel:
    """Batched neighbourhood sampler over flattened observations.

    Row ``i`` of every batch draws from random stream ``i`` of ``seed``.

    Args:
        eps: one radius, or one per feature, in [0, 1] units for uint8 observations.
        low: lower bounds per feature in raw units (``-inf`` where unbounded).
        high: upper bounds per feature in raw units (``inf`` where unbounded).
        k: samples per observation (>= 1).
        norm: ``"linf"`` or ``"l2"``.
        mode: ``"uniform"`` (in the ball) or ``"sign"`` (random L∞ corners / L2 sphere).
        include_centre: make sample 0 of each row the observation itself.
        seed: the seed of every stream.
    """

    def __new__(
        cls,
        eps: list[float],
        low: list[float],
        high: list[float],
        k: int,
        norm: str,
        mode: str,
        include_centre: bool,
        seed: int,
        obs_shape: list[int] | None = None,
        dtype: str | None = None,
    ) -> Self: ...
    def sample(self, obs: npt.NDArray[np.float32] | npt.NDArray[np.float64] | npt.NDArray[np.uint8]) -> npt.NDArray[np.generic]:
        """``[N, K, D]`` samples of the ``[N, D]`` observations (any memory layout), same dtype.
        ``DtypeError`` for another dtype or a non-array, ``ShapeError`` for another shape."""
    def sample_shaped(self, obs: object, out: npt.NDArray[np.generic] | None = None) -> npt.NDArray[np.generic] | None:
        """Samples of one observation ``obs_shape`` or a batch ``[N, *obs_shape]`` of the kernel's
        ``dtype`` (both given at construction), shaped ``[K, *obs_shape]`` / ``[N, K, *obs_shape]``
        and written into ``out`` when given (then returned); ``None`` for anything else (other
        dtypes, shapes, non-arrays). ``obs`` and ``out`` may have any memory layout (Fortran
        order, transposed, negative strides): the samples are those of the C-order call. An
        ``out`` of the wrong dtype raises ``DtypeError``, of the wrong shape ``ShapeError``, a
        read-only one ``InvalidArgumentError``."""
    def reseed(self, seed: int) -> None:
        """Restarts every stream from ``seed`` (undoing :meth:`reseed_rows`)."""
    def reseed_rows(self, rows: list[int], seeds: list[int]) -> None:
        """Gives row ``rows[j]`` the stream a fresh kernel of seed ``seeds[j]`` gives its row 0, so
        that row draws what a one-row kernel of that seed draws (a seed per vector-env member);
        rows not named keep their streams, and later calls never overwrite the rows set.
        ``ShapeError`` (``seeds``) for lists of different lengths, ``InvalidArgumentError``
        (``rows``/``seeds``) for a negative or non-int entry, a row named twice, or a row past any
        batch the size limit allows; nothing changes on an error."""
    @property
    def k(self) -> int:
        """Samples per observation."""

def ccer_step(
    sampler: NeighbourhoodKernel,
    oracle: LocomotionRewardKernel | HighwayRewardKernel | DmcRewardKernel,
    obs: npt.NDArray[np.float32] | npt.NDArray[np.float64] | npt.NDArray[np.uint8],
    actions: npt.NDArray[np.float64],
    env_reward: npt.NDArray[np.float64] | None = None,
) -> tuple[npt.NDArray[np.float64], npt.NDArray[np.float64], npt.NDArray[np.float64]]:
    """Sample, score and reduce in one call: ``(regret, neighbour_min, observed_reward)``, each ``[N]``.

    ``obs`` is ``[N, D]`` flattened, ``actions`` ``[N, A]`` (discrete codes as one column);
    ``R(z, a)`` is ``env_reward`` when given, else the oracle's own.
    """

def ccer_step_one(
    sampler: NeighbourhoodKernel,
    oracle: LocomotionRewardKernel | HighwayRewardKernel | DmcRewardKernel,
    obs: npt.NDArray[np.float32] | npt.NDArray[np.float64] | npt.NDArray[np.uint8],
    action: float | npt.NDArray[np.float64] | npt.NDArray[np.float32] | npt.NDArray[np.int64],
    env_reward: float | None = None,
) -> tuple[float, float, float]:
    """:func:`ccer_step` on a batch of one: one observation (any shape, flattened) and one action,
    the results as floats."""

def ccer_regret(
    reward: npt.NDArray[np.float64], neighbour_rewards: npt.NDArray[np.float64]
) -> tuple[npt.NDArray[np.float64], npt.NDArray[np.float64]]:
    """``(regret [N], neighbour_min [N])`` with ``neighbour_min = min(reward, min_k neighbour_rewards[:, k])``
    (the observed state counts in its own neighbourhood, ``z ∈ N(z)``) and
    ``regret = reward - neighbour_min >= 0``. ``InvalidArgumentError`` for a NaN entry."""

# --- MuJoCo locomotion oracle -------------------------------------------------

@final
class LocomotionRewardKernel:
    """Analytic reward of one Hopper/Walker2d/HalfCheetah/Ant v5 configuration.

    ``r = forward_reward_weight * qvel[0] + healthy_reward * [healthy] - ctrl_cost_weight * sum(a**2)
    - contact_cost_weight * sum(clip(cfrc_ext, contact_force_range)**2)``, judged on the observation
    ``[qpos[skipped_qpos:], qvel, cfrc_ext[1:]]``.

    Args:
        body: ``"hopper"``, ``"walker2d"``, ``"halfcheetah"`` or ``"ant"``.
        skipped_qpos: leading qpos left out of the observation (``observation_structure["skipped_qpos"]``).
        nq: ``model.nq``.
        nv: ``model.nv``.
        contact_forces: contact-force values after ``qvel`` (Ant; 0 if not observed).
        action_dim: width of one action.
        forward_reward_weight: weight of the x-velocity.
        ctrl_cost_weight: weight of ``sum(a**2)``.
        healthy_reward: paid while healthy (ignored for HalfCheetah).
        healthy_z_range: torso height bounds (open for Hopper/Walker2d, closed for Ant).
        healthy_angle_range: torso pitch bounds (Hopper, Walker2d).
        healthy_state_range: bounds of ``state_vector()[2:]`` (Hopper).
        contact_cost_weight: weight of the squared clipped contact forces (Ant).
        contact_force_range: clip range of the contact forces (Ant).
    """

    def __new__(
        cls,
        body: str,
        *,
        skipped_qpos: int,
        nq: int,
        nv: int,
        contact_forces: int,
        action_dim: int,
        forward_reward_weight: float,
        ctrl_cost_weight: float,
        healthy_reward: float,
        healthy_z_range: tuple[float, float],
        healthy_angle_range: tuple[float, float],
        healthy_state_range: tuple[float, float],
        contact_cost_weight: float,
        contact_force_range: tuple[float, float],
    ) -> Self: ...
    def rewards(self, obs: npt.NDArray[np.float64], actions: npt.NDArray[np.float64]) -> npt.NDArray[np.float64]:
        """Rewards ``[M]`` of ``obs [M, obs_dim]`` and ``actions [M, action_dim]``."""
    def terms(self, obs: npt.NDArray[np.float64], actions: npt.NDArray[np.float64]) -> dict[str, npt.NDArray[np.float64]]:
        """``{"forward", "ctrl_cost", "healthy", "contact_cost"}``, each ``[M]``; costs are positive."""
    @property
    def body(self) -> str:
        """The body model."""
    @property
    def obs_dim(self) -> int:
        """Width of one observation."""
    @property
    def action_dim(self) -> int:
        """Width of one action."""

# --- highway-env oracle -------------------------------------------------------

@final
class HighwayRewardKernel:
    """highway-env rewards of Kinematics observations, one decision step ahead.

    Built by ``rad_wrappers.oracles.HighwayReward`` from an env's config; see
    docs/oracles-highway.md for the formulas.

    Args:
        form: ``"highway"``, ``"merge"``, ``"roundabout"`` or ``"intersection"``.
        features: the observation's feature names, in order.
        ranges: ``(name, low, high)`` normalisation ranges (empty when ``normalize`` is off).
        vehicles: vehicle rows ``V`` (row 0 the ego).
        absolute: whether the other rows are absolute (else relative to the ego).
        weights: config weights by name (``collision_reward``, ``right_lane_reward``,
            ``high_speed_reward``, ``lane_change_reward``, ``merging_speed_reward``, ``arrived_reward``).
        speed_range: ``reward_speed_range`` [m/s].
        normalize: ``normalize_reward``.
        target_speeds: the MDP vehicle's target speeds [m/s], increasing.
        frames: simulation frames per decision step.
        dt: seconds per frame.
        tau_speed: the speed controller's time constant [s].
        tau_lateral: time constant [s] of the approach to the target lane (straight roads).
        collision_frames: frames ``0..=collision_frames`` of the step tested for overlap.
        lanes: ``(count, width)`` of straight lanes (highway, merge), else ``None``.
        actions: per action code, ``(lane_shift, speed_shift, counts_as_lane_change)``.
        exits: exit lanes ``(x, y, dx, dy, min_longitudinal, half_width)`` (intersection).
        ramp: access lane ``(x_min, x_max, y, half_width, target_speed)`` (merge), else ``None``.
        vehicle_size: ``(length, width)`` [m] of the overlap test.
    """

    def __new__(
        cls,
        *,
        form: str,
        features: list[str],
        ranges: list[tuple[str, float, float]],
        vehicles: int,
        absolute: bool,
        weights: dict[str, float],
        speed_range: tuple[float, float],
        normalize: bool,
        target_speeds: list[float],
        frames: int,
        dt: float,
        tau_speed: float,
        tau_lateral: float,
        collision_frames: int,
        lanes: tuple[int, float] | None,
        actions: list[tuple[int, int, bool]],
        exits: list[tuple[float, float, float, float, float, float]],
        ramp: tuple[float, float, float, float, float] | None,
        vehicle_size: tuple[float, float],
    ) -> Self: ...
    def rewards(
        self, obs: npt.NDArray[np.float64], actions: npt.NDArray[np.int64] | npt.NDArray[np.float64]
    ) -> npt.NDArray[np.float64]:
        """``[M]`` rewards of ``[M, V*F]`` observations and ``[M]`` action codes."""
    def terms(
        self, obs: npt.NDArray[np.float64], actions: npt.NDArray[np.int64] | npt.NDArray[np.float64]
    ) -> dict[str, npt.NDArray[np.float64]]:
        """The unweighted terms by name, ``[M]`` each."""
    @property
    def features(self) -> int:
        """Features per vehicle row."""
    @property
    def vehicles(self) -> int:
        """Vehicle rows."""

# --- dm-control suite oracle -------------------------------------------------

@final
class DmcRewardKernel:
    """Analytic reward of one dm-control suite task from the flattened Dict observation and the action.

    Walker, cheetah and hopper compute their centre-of-mass x-velocity (the env's
    ``torso_subtreelinvel[0]``) and hopper its torso-over-foot height by planar forward kinematics
    of the model given as MuJoCo's arrays; cartpole reads everything from the observation.

    Args:
        task: ``"walker-stand"``, ``"walker-walk"``, ``"walker-run"``, ``"cheetah-run"``,
            ``"hopper-stand"``, ``"hopper-hop"``, ``"cartpole-balance"``, ``"cartpole-swingup"``,
            ``"cartpole-balance_sparse"``, ``"cartpole-swingup_sparse"``, ``"cartpole-two_poles"``
            or ``"cartpole-three_poles"``.
        fields: ``(key, start, length)`` of each key of the Dict observation, back to back in
            ``gymnasium.spaces.flatten`` order.
        action_dim: ``model.nu``.
        bodies: per body ``(body_parentid, body_pos, body_quat, body_ipos, body_mass)`` (not cartpole).
        joints: per joint ``(jnt_bodyid, jnt_type, jnt_axis, jnt_pos, qpos0, jnt_qposadr, jnt_dofadr)``.
        torso: the torso's body id.
        foot: the foot's body id (hopper).
    """

    def __new__(
        cls,
        task: str,
        *,
        fields: list[tuple[str, int, int]],
        action_dim: int,
        bodies: list[tuple[int, tuple[float, float, float], tuple[float, float, float, float], tuple[float, float, float], float]]
        | None = None,
        joints: list[tuple[int, int, tuple[float, float, float], tuple[float, float, float], float, int, int]] | None = None,
        torso: int | None = None,
        foot: int | None = None,
    ) -> Self: ...
    def rewards(self, obs: npt.NDArray[np.float64], actions: npt.NDArray[np.float64]) -> npt.NDArray[np.float64]:
        """Rewards ``[M]`` of ``obs [M, obs_dim]`` and ``actions [M, action_dim]``."""
    def quantities(self, obs: npt.NDArray[np.float64]) -> dict[str, npt.NDArray[np.float64]]:
        """``{"speed", "height", "upright"}``, each ``[M]``; NaN where the task reads none."""
    @property
    def domain(self) -> str:
        """``"walker"``, ``"cheetah"``, ``"hopper"`` or ``"cartpole"``."""
    @property
    def obs_dim(self) -> int:
        """Width of one flattened observation."""
    @property
    def action_dim(self) -> int:
        """Width of one action."""

# --- attacks (projection, sign steps) -------------------------------------------

@final
class AttackKernel:
    """The threat set ``{z : ‖z − s‖_p ≤ eps·unit} ∩ [low, high]`` of an attack, on flattened rows.

    Row ``i`` of every batch draws its gradient noise from random stream ``i`` of ``seed``.

    Args:
        eps: one radius, or one per feature, in units of ``unit``.
        low: lower bounds per feature of the space the attack works in (``-inf`` where unbounded).
        high: upper bounds per feature (``inf`` where unbounded).
        norm: ``"linf"`` or ``"l2"``.
        unit: raw units per unit of ``eps`` (255 for uint8 images, else 1).
        seed: the seed of every noise stream.
    """

    def __new__(
        cls, eps: list[float], low: list[float], high: list[float], norm: str, unit: float, seed: int) -> Self: ...
    def project(self, centre: npt.NDArray[np.float64], point: npt.NDArray[np.float64]) -> npt.NDArray[np.float64]:
        """``[N, D]`` points moved into the ball around each ``centre`` row and the bounds."""
    def step(
        self,
        centre: npt.NDArray[np.float64],
        point: npt.NDArray[np.float64],
        grad: npt.NDArray[np.float64],
        step_size: list[float],
        noise: float = 0.0,
    ) -> npt.NDArray[np.float64]:
        """``Π(point + step_size ⊙ dir(grad + noise·ξ))``: ``dir`` is ``sign`` (L∞) or ``g/‖g‖₂`` (L2), zero for a
        zero gradient; ``ξ`` standard normal; ``step_size`` one value or one per feature, in raw units."""
    def reseed(self, seed: int) -> None:
        """Restarts every noise stream from ``seed``."""

def round_toward(
    centre: npt.NDArray[np.float32] | npt.NDArray[np.float64] | npt.NDArray[np.uint8],
    point: npt.NDArray[np.float64],
    low: list[float],
    high: list[float],
) -> npt.NDArray[np.generic]:
    """``point [N, D]`` clipped to ``[low, high]`` and rounded into ``centre``'s dtype toward ``centre``
    (never farther from it in any feature)."""

# --- schedules and critical-point bookkeeping -----------------------------------

def every_mask(steps: list[int], episodes: list[int], t_adv: int, offset: int = 0) -> npt.NDArray[np.bool_]:
    """Whether ``Every(t_adv, offset)`` attacks each ``(step, episode)`` pair: ``step ≡ episode + offset (mod t_adv)``."""

def bernoulli_mask(steps: list[int], episodes: list[int], p: float, seed: int) -> npt.NDArray[np.bool_]:
    """Whether ``Bernoulli(p, seed)`` attacks each pair: a counter-based draw of ``(seed, episode, step)``."""

@final
class TopFractionKernel:
    """Online top-fraction selection: a score is admitted iff its rank among the last ``window``
    scores (itself included, ties broken at random) lies in the top ``fraction`` of them.

    Args:
        fraction: the share of scores to admit, in [0, 1].
        window: how many recent scores the rank is taken over (>= 1).
        seed: seed of the tie-breaking stream.
    """

    def __new__(
        cls, fraction: float, window: int, seed: int) -> Self: ...
    def admit(self, scores: list[float]) -> npt.NDArray[np.bool_]:
        """Adds each score in turn; ``True`` where it is in the top fraction."""
    def clear(self) -> None:
        """Forgets every score."""
    def reseed(self, seed: int) -> None:
        """Forgets every score and restarts the tie-breaking stream from ``seed``."""
    @property
    def seen(self) -> int:
        """Scores currently in the window."""
    @property
    def fraction(self) -> float:
        """The admitted fraction."""
    @property
    def window(self) -> int:
        """The window length."""

def forced_sequences(n_actions: int, n: int, max_sequences: int, seed: int, draw: int) -> npt.NDArray[np.int64]:
    """``[S, n]`` forced action sequences: all ``n_actions**n`` in lexicographic order if there are at most
    ``max_sequences``, else ``max_sequences`` distinct ones drawn from stream ``draw`` of ``seed``."""

def forced_box_sequences(
    low: list[float], high: list[float], n: int, count: int, seed: int, draw: int
) -> npt.NDArray[np.float64]:
    """``[count, n, D]`` action sequences uniform in ``[low, high]`` from stream ``draw`` of ``seed``."""

def critical_choice(damages: list[float], delta: float) -> int | None:
    """The index of the first largest damage if it exceeds ``delta``, else ``None``."""

# --- RAD-CHT ------------------------------------------------------------------

MAX_LEVELS: int

#: The most forced sequences one ``forced_sequences`` / ``forced_box_sequences`` call makes.
MAX_SEQUENCES: int

def poisson_level_weights(k: int) -> list[float]:
    """The weights over levels ``0..k-1`` of a level-``k`` player: Poisson(``λ = k - 1``) truncated to
    ``0..k-1`` and renormalised (``k=3``: ``[.2, .4, .4]``), computed in log space.
    ``InvalidArgumentError`` (arg ``"k"``) for ``k < 1`` or ``k > MAX_LEVELS``."""

# --- highway twin: numpy's Generator in Rust (helper R) -------------------------

@final
class NumpyGenerator:
    """``np.random.Generator(np.random.PCG64(np.random.SeedSequence(seed)))`` in Rust, bit for bit
    (the generator the highway twin draws from); each method returns ``n`` draws at once, equal to
    ``n`` scalar calls of the numpy method (floats equal bit for bit).

    Args:
        seed: a non-negative int of any size (SeedSequence entropy).

    Bad input raises ``InvalidArgumentError`` naming the argument (numpy's checks: ``high > low``,
    ``high - low`` finite and non-negative, ``scale >= 0``, ``size <= n_pop``, ...).
    """

    def __new__(cls, seed: int) -> Self: ...
    def random(self, n: int) -> npt.NDArray[np.float64]:
        """``n`` draws of ``Generator.random()``."""
    def uniform(self, low: float, high: float, n: int) -> npt.NDArray[np.float64]:
        """``n`` draws of ``Generator.uniform(low, high)``."""
    def integers(self, low: int, high: int, n: int) -> npt.NDArray[np.int64]:
        """``n`` draws of ``Generator.integers(low, high)`` (int64, ``high`` exclusive)."""
    def choice_index(self, n_pop: int, n: int) -> npt.NDArray[np.int64]:
        """``n`` draws of the index ``Generator.choice(seq)`` picks from a sequence of length ``n_pop``."""
    def choice_no_replace(self, n_pop: int, size: int) -> npt.NDArray[np.int64]:
        """``Generator.choice(range(n_pop), size, replace=False)``."""
    def standard_normal(self, n: int) -> npt.NDArray[np.float64]:
        """``n`` draws of ``Generator.standard_normal()``."""
    def normal(self, loc: float, scale: float, n: int) -> npt.NDArray[np.float64]:
        """``n`` draws of ``Generator.normal(loc, scale)``."""
    def shuffle(self, list_len: int) -> npt.NDArray[np.int64]:
        """The order ``Generator.shuffle`` leaves ``list(range(list_len))`` in."""
    def get_state(self) -> dict[str, Any]:
        """The state in numpy's ``bit_generator.state`` format: ``{"bit_generator": "PCG64",
        "state": {"state": int, "inc": int}, "has_uint32": int, "uinteger": int}``."""
    def set_state(self, state: Mapping[str, Any]) -> None:
        """Sets the state from numpy's ``bit_generator.state`` format."""

# --- highway twin: the simulator (helper C) ------------------------------------

@final
class HighwaySnapshot:
    """An opaque copy of a whole :class:`HighwaySim` (scene, time, generator); see ``snapshot()``."""

    @property
    def env_id(self) -> str:
        """The env id of the snapshotted sim."""

@final
class HighwayScene:
    """The scenes the observations of one snapshot describe (``rad_highway::scene``): row ``i`` of an
    observation moves the entity row ``i`` of the snapshot's own observation shows by the decoded
    difference (see :class:`rad_wrappers.oracles.HighwaySimulationReward`).

    Raises ``InvalidArgumentError`` (``arg="env"``) for a snapshot of a sim not reset, or with the
    observation order ``"shuffled"``."""

    def __new__(cls, snapshot: HighwaySnapshot, reference: npt.NDArray[np.float32] | None = None) -> Self:
        """``reference``: the observation the snapshot's env returned last, flat float32 (default: the
        one its sim last returned, carried by the snapshot, else the one it shows now). Its rows are
        matched to the scene's vehicles and obstacles bit for bit (intersection-v0 clears and spawns
        vehicles after the observation it returns); a row matching none shows nothing."""
    @property
    def env_id(self) -> str:
        """The env id of the snapshot."""
    @property
    def n_actions(self) -> int:
        """The number of discrete meta-actions."""
    @property
    def observation(self) -> npt.NDArray[np.float32]:
        """The observation the snapshot's env shows, ``(vehicles_count, len(features))``."""
    def step_batch(
        self, observations: npt.NDArray[np.float32], actions: npt.NDArray[np.int64], threads: int = 1
    ) -> tuple[npt.NDArray[np.float64], npt.NDArray[np.bool_]]:
        """``(rewards [M], terminated [M])`` of one policy step of the scene each row of
        ``observations`` (``[M, vehicles_count * len(features)]``, C-contiguous float32) describes,
        with ``actions [M]`` (int64); the rows split over ``threads`` OS threads (1–256), the GIL
        released. ``InvalidArgumentError`` names a bad argument (shape, an action out of range, a
        non-finite value where the snapshot's observation is finite)."""

@final
class HighwaySim:
    """One highway-env env simulated in Rust, step for step as highway-env 1.12.

    Args:
        env_id: the highway-env id (``"highway-fast-v0"``, ``"highway-v0"``; more as implemented,
            see ``env_ids()``).
        config: overrides of the id's ``default_config()`` (shallow ``dict.update``, as
            ``AbstractEnv.configure``). Render-only keys are accepted and kept.

    Raises:
        UnsupportedConfigError: an env id, config key or value the twin does not implement
            (``arg`` is the key path, e.g. ``"observation.type"``, or ``"env_id"``).

    The sim is reset once on construction (with an unseeded generator); ``reset(seed)`` seeds it as
    highway-env's ``reset(seed=seed)`` does.
    """

    def __new__(cls, env_id: str, config: Mapping[str, Any] | None = None) -> Self: ...
    @staticmethod
    def default_config(env_id: str) -> dict[str, Any]:
        """highway-env's ``<EnvClass>.default_config()`` for ``env_id`` (lists for tuples)."""
    @staticmethod
    def env_ids() -> list[str]:
        """The env ids implemented."""
    @property
    def env_id(self) -> str:
        """The highway-env id."""
    @property
    def config(self) -> dict[str, Any]:
        """The effective config (a fresh dict)."""
    @property
    def observation_shape(self) -> tuple[int, int]:
        """``(vehicles_count, len(features))`` of the Kinematics observation."""
    @property
    def n_actions(self) -> int:
        """The number of ``DiscreteMetaAction`` actions (5, or 3 with only one axis)."""
    @property
    def seeded(self) -> bool:
        """Whether ``reset`` ever got a seed."""
    def reset(self, seed: int | None = None) -> tuple[npt.NDArray[np.float32], dict[str, Any]]:
        """``reset(seed=seed)`` -> ``(obs, info)``; ``seed`` a non-negative int of any size, or
        ``None`` to keep the generator. ``info["action"]`` is ``-1`` (highway-env samples one)."""
    def step(self, action: int) -> tuple[npt.NDArray[np.float32], float, bool, bool, dict[str, Any]]:
        """``step(action)`` -> ``(obs, reward, terminated, truncated, info)``; ``info`` as
        highway-env's: ``{"speed", "crashed", "action", "rewards": {name: value}}`` (+ env keys).
        ``InvalidArgumentError`` (arg ``"action"``) for an action outside ``[0, n_actions)``."""
    def observe(self) -> npt.NDArray[np.float32]:
        """The current observation (``observation_type.observe()``)."""
    def get_state(self) -> dict[str, Any]:
        """The state dict (schema in ``rad_wrappers.highway.state``)."""
    def set_state(self, state: Mapping[str, Any]) -> None:
        """Loads a state dict (``InvalidArgumentError`` naming the bad entry); a different
        ``config`` in it rebuilds the sim with that config first."""
    def snapshot(self) -> HighwaySnapshot:
        """An opaque copy of the whole sim (generator included)."""
    def restore(self, snapshot: HighwaySnapshot) -> None:
        """Restores a snapshot of a sim of the same env id."""

@final
class HighwayVecSim:
    """``num_envs`` :class:`HighwaySim` members stepped in one call with the GIL released, split
    over ``threads`` OS threads, with gymnasium's NEXT_STEP autoreset: a member whose previous step
    ended is reset instead (its action ignored, its generator continuing as ``reset(seed=None)``)
    and returns the reset observation, reward 0, not terminated, not truncated, and its reset info
    (``action`` -1)."""

    def __new__(cls, env_id: str, config: Mapping[str, Any] | None, num_envs: int, threads: int = 1) -> Self: ...
    @property
    def num_envs(self) -> int: ...
    @property
    def threads(self) -> int: ...
    @property
    def env_id(self) -> str: ...
    @property
    def observation_shape(self) -> tuple[int, int]: ...
    @property
    def n_actions(self) -> int: ...
    def reset(self, seeds: list[int | None]) -> tuple[npt.NDArray[np.float32], dict[str, Any]]:
        """Resets every member (``seeds[i]`` or ``None``) -> ``(obs[N, ...], infos)``."""
    def step(
        self, actions: npt.ArrayLike
    ) -> tuple[
        npt.NDArray[np.float32], npt.NDArray[np.float64], npt.NDArray[np.bool_], npt.NDArray[np.bool_], dict[str, Any]
    ]:
        """``actions`` int ``(N,)`` -> ``(obs, rewards, terminated, truncated, infos)``; ``infos``:
        ``{"speed": f64[N], "crashed": bool[N], "action": i64[N], "rewards": {name: f64[N]}}``."""
    def get_state(self, i: int) -> dict[str, Any]:
        """The state dict of member ``i``."""
    def snapshot(self, i: int) -> HighwaySnapshot:
        """An opaque copy of member ``i``."""
    def set_state(self, i: int, state: Mapping[str, Any]) -> None:
        """Loads a state dict into member ``i`` (its episode goes on from there)."""
