"""The attack interface and the threat set every attack is confined to.

Threat model: at an attacked step the agent observes ``z ∈ N(s) = {‖z − s‖_p ≤ eps} ∩ bounds``,
measured in the space the victim's policy sees (:meth:`Victim.to_policy_space`): the raw
observation space, or the VecNormalize-normalised one when the victim was built with its
statistics. For uint8 images ``eps`` is in [0, 1] units (``3/255`` moves a pixel by at most 3
levels). Every attack works on flattened float64 rows in that space, asks the Rust core to
project and step, maps the result back to raw observations and rounds them into the
observation dtype toward the clean observation, so rounding never leaves the ball.
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from typing import Any

import numpy as np
import torch
from gymnasium import spaces

from rad_wrappers import _core
from rad_wrappers.attacks import objectives as obj
from rad_wrappers.error import (
    DtypeError,
    InvalidArgumentError,
    ObservationOutOfBoundsError,
    ShapeError,
)
from rad_wrappers.neighbourhood import NeighbourhoodSampler, check_pixel_eps, resolve_seed
from rad_wrappers.validation import check_choice, check_int, check_radius
from rad_wrappers.victims import Victim

__all__ = ["Attack", "Threat", "derive_seed", "check_positive_int", "check_radius", "check_pixel_eps"]

_NORMS = ("linf", "l2")


def derive_seed(seed: int, *tags: int) -> int:
    """A seed for one random component of an attack, independent of the others."""
    state = np.random.SeedSequence([seed, *tags]).generate_state(2, dtype=np.uint32)
    return int(state[0]) << 32 | int(state[1])


def check_positive_int(value: Any, arg: str, minimum: int = 1) -> int:
    """:func:`rad_wrappers.validation.check_int` (kept under this name for its importers)."""
    return check_int(value, arg, minimum)


class Threat:
    """The threat set of one attack against one victim, in the victim's policy space.

    Holds the flattened policy-space bounds, the radii in raw policy units (``eps × unit``) and
    the Rust kernel that projects and steps; builds seeded neighbourhood samplers over the same set.
    """

    def __init__(self, victim: Victim, eps: np.ndarray, norm: str, seed: int) -> None:
        self.victim = victim
        self.obs_shape = victim.obs_shape
        self.dim = int(np.prod(self.obs_shape))
        self.eps = self.flat_radius(eps, "eps")
        self.unit = victim.unit
        check_pixel_eps(self.eps, self.unit, norm, self.dim)
        self.norm = norm
        self.low = np.ascontiguousarray(victim.policy_low, dtype=np.float64).reshape(-1)
        self.high = np.ascontiguousarray(victim.policy_high, dtype=np.float64).reshape(-1)
        space = victim.observation_space
        self.raw_low = np.asarray(space.low, dtype=np.float64).reshape(-1)
        self.raw_high = np.asarray(space.high, dtype=np.float64).reshape(-1)
        self.seed = seed
        self.kernel = self._build_kernel()
        self._box = spaces.Box(self.low, self.high, shape=(self.dim,), dtype=np.float64)

    def _build_kernel(self) -> _core.AttackKernel:
        return _core.AttackKernel(self.eps.tolist(), self.low.tolist(), self.high.tolist(), self.norm, self.unit, derive_seed(self.seed, 0))

    # Copies and pickles (``copy.deepcopy`` of a wrapper, subprocess vector envs) rebuild the Rust
    # kernel from the plain fields (the extension object does not pickle); its noise stream restarts
    # from the seed, as the samplers' do.
    def __getstate__(self) -> dict[str, Any]:
        state = dict(self.__dict__)
        state.pop("kernel", None)
        return state

    def __setstate__(self, state: dict[str, Any]) -> None:
        self.__dict__.update(state)
        self.kernel = self._build_kernel()

    def flat_radius(self, value: np.ndarray, arg: str) -> np.ndarray:
        """``value`` (scalar, per feature shaped like an observation, or flat) as ``[1]`` or ``[D]``."""
        if value.size == 1:
            return value.reshape(1)
        if value.shape not in (self.obs_shape, (self.dim,)):
            raise ShapeError(
                f"`{arg}` has shape {value.shape}: pass a scalar, or one value per feature shaped {self.obs_shape} or ({self.dim},)",
                arg,
            )
        return value.reshape(-1)

    def scaled(self, value: np.ndarray, arg: str) -> list[float]:
        """A radius-like value in [0, 1] units for uint8 (else policy units), in raw policy units."""
        return (self.flat_radius(value, arg) * self.unit).tolist()

    def sampler(self, radius: np.ndarray, k: int, mode: str, tag: int, include_centre: bool = False) -> NeighbourhoodSampler:
        """A seeded sampler of ``k`` points in the ``radius``-ball (eps units) around each row, within the bounds."""
        r = self.flat_radius(radius, "radius") * self.unit
        seed = derive_seed(self.seed, tag)
        return NeighbourhoodSampler(self._box, eps=r, k=k, norm=self.norm, mode=mode, seed=seed, include_centre=include_centre)

    def to_raw(self, clean_raw: np.ndarray, point: np.ndarray) -> np.ndarray:
        """Policy-space rows ``point [M, D]`` as raw observations of ``clean_raw``'s dtype, rounded toward ``clean_raw [M, D]``."""
        raw = np.ascontiguousarray(self.victim.from_policy_space(point.reshape((-1,) + self.obs_shape)).reshape(-1, self.dim))
        return _core.round_toward(np.ascontiguousarray(clean_raw), raw, self.raw_low.tolist(), self.raw_high.tolist())

    def project(self, centre: np.ndarray, point: np.ndarray) -> np.ndarray:
        return self.kernel.project(centre, np.ascontiguousarray(point, dtype=np.float64))


class Attack(ABC):
    """An observation attack: perturbs a batch of observations inside the threat set.

    Args:
        eps: the radius, in the victim's policy space ([0, 1] units for uint8 images): a scalar,
            or one per feature (shaped like an observation, or flat).
        norm: ``"linf"`` or ``"l2"``.
        seed: the seed of every random draw; ``None`` draws one (kept in :attr:`seed`).

    Attributes:
        targeted_capable: whether :meth:`perturb` takes a ``target``.
        last_info: after :meth:`perturb`: ``"changed"`` (bool ``[N]``, the victim's deterministic
            action differs from its clean one), ``"loss"`` (float ``[N]``, the attack objective at the
            returned observations) and, for targeted calls, ``"success"`` (bool ``[N]``: target reached).
    """

    targeted_capable: bool = False

    def __init__(self, eps: float | np.ndarray, norm: str = "linf", seed: int | None = None) -> None:
        self.eps = check_radius(eps, "eps")
        self.norm = check_choice(norm.lower() if isinstance(norm, str) else norm, "norm", _NORMS)
        self.seed = resolve_seed(seed)
        self.last_info: dict[str, np.ndarray] = {}
        self._threat: Threat | None = None
        self._builds = 0

    # -- public -------------------------------------------------------------------

    def perturb(self, victim: Victim, obs: np.ndarray, target: np.ndarray | None = None) -> np.ndarray:
        """Perturbed raw observations.

        Args:
            victim: the agent under attack.
            obs: raw observations ``[N, *obs_shape]`` (or one observation) from ``victim.observation_space``.
            target: desired actions for a targeted attack: ``[N]`` action indices (discrete) or
                ``[N, act_dim]`` actions in env units (continuous).

        Returns:
            Raw observations shaped and typed like ``obs``, inside the raw bounds and inside the
            ``eps``-ball of ``obs`` in the victim's policy space.
        """
        if target is not None and not self.targeted_capable:
            raise InvalidArgumentError(f"{type(self).__name__} is untargeted: call perturb without `target`", "target")
        checked: list[torch.Tensor | None] = []

        def point(threat: Threat, centre: np.ndarray, batch: np.ndarray) -> np.ndarray:
            checked.append(None if target is None else self._check_target(victim, target, batch.shape[0]))
            return self._attack(victim, threat, centre, batch, checked[0])

        batch, out, single = self._perturb_with(victim, obs, point)
        self.last_info = self._report(victim, batch, out, checked[0])
        return out[0] if single else out

    def _perturb_with(
        self, victim: Victim, obs: Any, point: Any
    ) -> tuple[np.ndarray, np.ndarray, bool]:
        """The steps every attack shares: check the victim and ``obs``, map the batch into the policy
        space, ask ``point(threat, centre, batch)`` for the policy-space points, project them into the
        threat set and map them back to raw observations. Returns ``(batch, out, single)``."""
        if not isinstance(victim, Victim):
            raise InvalidArgumentError(
                f"`victim` is a {type(victim).__name__}: wrap the agent with rad_wrappers.victims.from_sb3 or TorchVictim", "victim"
            )
        single = np.asarray(obs).shape == victim.obs_shape
        batch = self._check_raw(victim, obs)
        n = batch.shape[0]
        threat = self._threat_for(victim)
        raw_flat = np.ascontiguousarray(batch.reshape(n, threat.dim))
        centre = np.ascontiguousarray(victim.to_policy_space(batch).reshape(n, threat.dim))
        z = threat.project(centre, point(threat, centre, batch))
        return batch, threat.to_raw(raw_flat, z).reshape(batch.shape), single

    def reseed(self, seed: int | None) -> None:
        """Restart every random stream from ``seed`` (``None``: fresh entropy)."""
        self.seed = resolve_seed(seed)
        self._threat = None
        self._builds = 0

    # -- for subclasses -----------------------------------------------------------

    @abstractmethod
    def _attack(self, victim: Victim, threat: Threat, centre: np.ndarray, raw: np.ndarray, target: torch.Tensor | None) -> np.ndarray:
        """Policy-space points ``[N, D]`` (float64) for the clean policy-space rows ``centre``."""

    def _objective(self, victim: Victim, z: torch.Tensor, clean: obj.Clean, target: torch.Tensor | None) -> torch.Tensor:
        """The per-row loss reported in ``last_info["loss"]`` (the attack's own objective)."""
        if target is not None:
            return -obj.target_closeness(victim, z, target)
        return obj.action_deviation(victim, z, clean)

    def _params(self) -> dict[str, Any]:
        return {"eps": float(self.eps) if self.eps.size == 1 else f"<{self.eps.size} radii>", "norm": self.norm, "seed": self.seed}

    # -- internals ----------------------------------------------------------------

    def _threat_for(self, victim: Victim) -> Threat:
        if self._threat is None or self._threat.victim is not victim:
            # A new victim gets fresh streams; the build count keeps them apart from earlier ones.
            seed = self.seed if self._builds == 0 else derive_seed(self.seed, 1000 + self._builds)
            self._threat = Threat(victim, self.eps, self.norm, seed)
            self._builds += 1
            self._on_new_threat(self._threat)
        return self._threat

    def _on_new_threat(self, threat: Threat) -> None:
        """Hook: build per-threat state (samplers)."""

    @staticmethod
    def _check_raw(victim: Victim, obs: Any) -> np.ndarray:
        # C order: torch takes no negative strides, and the core reads rows.
        batch = np.ascontiguousarray(victim.check_obs(obs))
        space_dtype = victim.observation_space.dtype
        if space_dtype == np.uint8 and batch.dtype != np.uint8:
            raise DtypeError(f"`obs` has dtype {batch.dtype} but the space is uint8: pass the raw uint8 pixels", "obs")
        if space_dtype != np.uint8 and batch.dtype not in (np.float32, np.float64):
            raise DtypeError(f"`obs` has dtype {batch.dtype}: pass float32 or float64 observations", "obs")
        if batch.dtype.kind == "f" and not np.isfinite(batch).all():
            idx = tuple(int(i) for i in np.argwhere(~np.isfinite(batch))[0])
            raise InvalidArgumentError(f"`obs` holds NaN or inf ({batch[idx]} at index {idx}): pass finite observations", "obs")
        low, high = victim.observation_space.low, victim.observation_space.high
        outside = (batch < low) | (batch > high)
        if outside.any():
            idx = tuple(int(i) for i in np.argwhere(outside)[0])
            raise ObservationOutOfBoundsError(
                f"`obs` lies outside the victim's observation space at index {idx} (value {batch[idx]}): "
                "pass observations from victim.observation_space (clip them to its bounds if the env overshoots)",
                "obs",
            )
        return batch

    @staticmethod
    def _check_target(victim: Victim, target: Any, n: int) -> torch.Tensor:
        arr = np.asarray(target)
        if victim.discrete:
            n_actions = int(victim.action_space.n)  # type: ignore[attr-defined]
            if arr.shape == ():
                arr = np.full(n, arr)
            if arr.shape != (n,) or arr.dtype.kind not in "iu":
                raise ShapeError(f"`target` must be {n} integer action indices [N], got shape {arr.shape} and dtype {arr.dtype}", "target")
            if np.any(arr < 0) or np.any(arr >= n_actions):
                raise InvalidArgumentError(f"`target` holds actions outside [0, {n_actions}): {arr.tolist()}", "target")
            return torch.as_tensor(arr.astype(np.int64), device=victim.device)
        dim = victim.action_space.shape[0]  # type: ignore[index]
        if arr.shape == (dim,):
            arr = np.broadcast_to(arr, (n, dim))
        if arr.shape != (n, dim) or arr.dtype.kind not in "fiu":
            raise ShapeError(f"`target` must be [{n}, {dim}] actions in env units, got shape {arr.shape}", "target")
        if not np.all(np.isfinite(arr)):
            raise InvalidArgumentError("`target` holds NaN or inf actions", "target")
        return torch.as_tensor(np.array(arr, dtype=np.float32), device=victim.device)

    def _success(self, victim: Victim, actions: np.ndarray, target: torch.Tensor) -> np.ndarray:
        t = target.cpu().numpy()
        if victim.discrete:
            return np.asarray(actions == t)
        return np.asarray(np.abs(actions - t).max(axis=-1) <= getattr(self, "target_tol", 0.0))

    def _report(self, victim: Victim, clean_raw: np.ndarray, out: np.ndarray, target: torch.Tensor | None) -> dict[str, np.ndarray]:
        z_clean = victim.tensor(victim.to_policy_space(clean_raw))
        z_out = victim.tensor(victim.to_policy_space(out))
        clean = obj.Clean.of(victim, z_clean)
        with torch.no_grad():
            loss = self._objective(victim, z_out, clean, target).cpu().numpy().astype(np.float64)
            a_out = victim.actions_of_scores(victim.scores(z_out)).cpu().numpy()
        a_clean = clean.actions.cpu().numpy()
        changed = a_out != a_clean if victim.discrete else np.any(a_out != a_clean, axis=-1)
        info = {"changed": np.asarray(changed), "loss": loss}
        if target is not None:
            info["success"] = self._success(victim, a_out, target)
        return info

    def __repr__(self) -> str:
        args = ", ".join(f"{k}={v!r}" for k, v in self._params().items())
        return f"{type(self).__name__}({args})"
