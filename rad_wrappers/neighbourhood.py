"""Neighbourhood sampling ``N(z) = {s : ‖s − z‖_p ≤ eps} ∩ bounds`` (section 3 of the paper)."""

from __future__ import annotations

import numbers
from typing import Any, cast

import numpy as np
from gymnasium import spaces

from rad_wrappers import _core
from rad_wrappers.error import DtypeError, InvalidArgumentError, ShapeError, SpaceNotSupportedError, UnknownChoiceError

__all__ = ["NeighbourhoodSampler", "resolve_seed"]

_NORMS = ("linf", "l2")
_MODES = ("uniform", "sign")
_DTYPES = (np.float32, np.float64, np.uint8)


def resolve_seed(seed: int | None, arg: str = "seed") -> int:
    """``seed`` checked as a non-negative int below 2**64, or fresh entropy when ``None``."""
    if seed is None:
        return int(np.random.SeedSequence().entropy) % (1 << 64)  # type: ignore[arg-type]
    if isinstance(seed, bool) or not isinstance(seed, numbers.Integral) or not 0 <= int(seed) < (1 << 64):
        raise InvalidArgumentError(f"`{arg}` must be an int in [0, 2**64) or None, got {seed!r}", arg)
    return int(seed)


def _flat_box(space: spaces.Space[Any]) -> tuple[spaces.Box, bool]:
    """The Box the sampler works in, and whether it is a flattening of a Dict/Tuple."""
    if isinstance(space, spaces.Box):
        return space, False
    if isinstance(space, (spaces.Dict, spaces.Tuple)):
        leaves = list(space.spaces.values()) if isinstance(space, spaces.Dict) else list(space.spaces)
        for leaf in leaves:
            _flat_box(leaf)
        flat = spaces.flatten_space(space)
        assert isinstance(flat, spaces.Box)
        return flat, True
    raise SpaceNotSupportedError(
        f"`observation_space` is {space}: the sampler serves Box spaces, and Dict/Tuple spaces of Boxes "
        "(through their flattened form); wrap discrete observations in a Box (e.g. one-hot) first",
        "observation_space",
    )


class NeighbourhoodSampler:
    """Draws ``k`` states inside the ``eps``-ball of each observation and the space's bounds.

    One Rust call serves a whole batch; row ``i`` of a batch (vector-env member ``i``)
    draws from a random stream of its own, so the same seed gives the same samples
    whatever the batch split. uint8 observations (images) are perturbed in the
    [0, 255] scale with ``eps`` in [0, 1] units: ``eps=3/255`` moves a pixel by at
    most 3 levels.

    Args:
        observation_space: a Box (float32, float64 or uint8), or a Dict/Tuple of Boxes.
        eps: the radius: a scalar, or one per feature (shaped like an observation, or flat).
        k: samples per observation.
        norm: ``"linf"`` (the paper's) or ``"l2"``.
        mode: ``"uniform"`` in the ball (the paper's) or ``"sign"`` (random L∞ corners; the
            L2 sphere for ``norm="l2"``).
        seed: seed of the random streams; ``None`` draws one (kept in :attr:`seed`).
        include_centre: make sample 0 the observation itself (then ``k - 1`` are drawn).

    Example:
        >>> import numpy as np
        >>> from gymnasium import spaces
        >>> from rad_wrappers import NeighbourhoodSampler
        >>> space = spaces.Box(-1.0, 1.0, shape=(3,), dtype=np.float32)
        >>> sampler = NeighbourhoodSampler(space, eps=0.1, k=4, seed=0)
        >>> z = np.zeros(3, dtype=np.float32)
        >>> samples = sampler.sample(z)
        >>> samples.shape, bool(np.abs(samples - z).max() <= 0.1)
        ((4, 3), True)
    """

    flattened: bool
    observation_space: spaces.Space[Any]
    box: spaces.Box
    dim: int
    dtype: np.dtype[Any]
    eps: np.ndarray
    k: int
    norm: str
    mode: str
    include_centre: bool
    seed: int
    _kernel: _core.NeighbourhoodKernel

    def __init__(
        self,
        observation_space: spaces.Space[Any],
        eps: float | np.ndarray,
        k: int = 10,
        norm: str = "linf",
        mode: str = "uniform",
        seed: int | None = None,
        include_centre: bool = False,
    ) -> None:
        if not isinstance(observation_space, spaces.Space):
            raise SpaceNotSupportedError(f"`observation_space` must be a gymnasium Space, got {type(observation_space).__name__}", "observation_space")
        box, self.flattened = _flat_box(observation_space)
        if box.dtype not in [np.dtype(d) for d in _DTYPES]:
            raise SpaceNotSupportedError(
                f"`observation_space` has dtype {box.dtype}: the sampler serves float32, float64 and uint8 Boxes; "
                "cast the observations with gymnasium.wrappers.DtypeObservation first",
                "observation_space",
            )
        if isinstance(k, bool) or not isinstance(k, numbers.Integral) or k < 1:
            raise InvalidArgumentError(f"`k` must be an int >= 1 (the number of neighbours), got {k!r}", "k")
        if not isinstance(norm, str) or norm.lower() not in _NORMS:
            raise UnknownChoiceError(f"unknown norm {norm!r}: choose one of {_NORMS}", "norm")
        if not isinstance(mode, str) or mode.lower() not in _MODES:
            raise UnknownChoiceError(f"unknown mode {mode!r}: choose one of {_MODES}", "mode")
        self.observation_space = observation_space
        self.box = box
        self.obs_shape: tuple[int, ...] = tuple(box.shape)
        self.dim = int(np.prod(self.obs_shape))
        self.dtype = box.dtype
        self.eps = self._check_eps(eps)
        self.k = int(k)
        self.norm = norm.lower()
        self.mode = mode.lower()
        self.include_centre = bool(include_centre)
        self.seed = resolve_seed(seed)
        low = np.asarray(box.low, dtype=np.float64).reshape(-1)
        high = np.asarray(box.high, dtype=np.float64).reshape(-1)
        self._kernel = _core.NeighbourhoodKernel(
            self.eps.reshape(-1).tolist(), low.tolist(), high.tolist(), self.k, self.norm, self.mode, self.include_centre, self.seed,
            obs_shape=list(self.obs_shape), dtype=self.dtype.name,
        )  # fmt: skip

    def _check_eps(self, eps: Any) -> np.ndarray:
        try:
            arr = np.asarray(eps, dtype=np.float64)
        except (TypeError, ValueError):
            raise InvalidArgumentError(f"`eps` must be a number or an array of numbers, got {eps!r}", "eps") from None
        if arr.ndim > 0 and arr.size != 1 and arr.shape not in (self.obs_shape, (self.dim,)):
            raise ShapeError(
                f"`eps` has shape {arr.shape}: pass a scalar, or one radius per feature shaped {self.obs_shape} or ({self.dim},)",
                "eps",
            )
        if np.any(np.isnan(arr)) or np.any(arr < 0) or np.any(np.isinf(arr)):
            raise InvalidArgumentError(f"`eps` must be finite and >= 0, got {eps!r}", "eps")
        return arr.reshape(-1) if arr.size != 1 else arr.reshape(1)

    def reseed(self, seed: int | None) -> None:
        """Restart every stream from ``seed`` (``None``: fresh entropy)."""
        self.seed = resolve_seed(seed)
        self._kernel.reseed(self.seed)

    def flat_batch(self, obs: Any) -> tuple[np.ndarray, bool]:
        """``obs`` as a ``[N, D]`` array of the space's dtype, and whether it was a single observation."""
        if self.flattened:
            if isinstance(obs, (dict, tuple)):
                return cast(np.ndarray, spaces.flatten(self.observation_space, obs)).astype(self.dtype, copy=False)[None], True
            if isinstance(obs, list) and obs and isinstance(obs[0], (dict, tuple)):
                return np.stack([cast(np.ndarray, spaces.flatten(self.observation_space, o)) for o in obs]).astype(self.dtype, copy=False), False
        arr = np.asarray(obs)
        if arr.dtype.kind not in "fiub":
            raise DtypeError(f"`obs` has dtype {arr.dtype}: pass numeric observations of dtype {self.dtype}", "obs")
        if self.dtype == np.uint8 and arr.dtype != np.uint8:
            raise DtypeError(
                f"`obs` has dtype {arr.dtype} but the space is uint8: pass the raw uint8 pixels (eps is scaled to [0, 255] inside)",
                "obs",
            )
        shape = self.obs_shape  # (dim,) for a flattened Dict/Tuple
        if arr.shape == shape:
            single = True
            arr = arr.reshape(1, self.dim)
        elif arr.shape[1:] == shape:
            single = False
            arr = arr.reshape(arr.shape[0], self.dim)
        else:
            raise ShapeError(f"`obs` has shape {arr.shape}: pass one observation {shape} or a batch [N, *{shape}]", "obs")
        return np.ascontiguousarray(arr, dtype=self.dtype), single

    def sample(self, obs: Any, out: np.ndarray | None = None) -> np.ndarray:
        """Neighbours of ``obs``.

        Args:
            obs: one observation (shape ``obs_shape``) or a batch ``[N, *obs_shape]``; for
                Dict/Tuple spaces a dict/tuple, a list of them, or flattened arrays.
            out: an array to write the samples into (shape and dtype of the result,
                C-contiguous), reused across calls to save allocating, and the OS zeroing,
                fresh memory every step; ``obs`` must then be an array of the space's dtype.

        Returns:
            ``[K, *obs_shape]`` for one observation, ``[N, K, *obs_shape]`` for a batch,
            in the space's dtype (flattened ``[.., K, D]`` for Dict/Tuple spaces).
        """
        # Fast path: a contiguous array of the space's dtype and shape (or a batch of them),
        # checked, sampled and shaped in one Rust call.
        result = self._kernel.sample_shaped(obs, out)
        if result is not None:
            return result
        if out is not None:
            raise DtypeError(
                f"`obs` must be a C-contiguous {self.dtype} array of shape {self.obs_shape} or [N, *{self.obs_shape}] when `out` is given",
                "obs",
            )
        flat, single = self.flat_batch(obs)
        out = self._kernel.sample(flat)
        shape = self.obs_shape  # (dim,) for a flattened Dict/Tuple
        out = out.reshape((flat.shape[0], self.k) + shape)
        return out[0] if single else out

    def __repr__(self) -> str:
        eps = float(self.eps[0]) if self.eps.size == 1 else f"<{self.eps.size} radii>"
        return f"NeighbourhoodSampler(eps={eps}, k={self.k}, norm={self.norm!r}, mode={self.mode!r}, seed={self.seed})"
