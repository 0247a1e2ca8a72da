"""Neighbourhood sampling ``N(z) = {s : ‖s − z‖_p ≤ eps} ∩ bounds`` (section 3 of the paper)."""

from __future__ import annotations

import os
import warnings
from collections.abc import Mapping, Sequence
from typing import Any, cast

import numpy as np
from gymnasium import spaces

from rad_wrappers import _core
from rad_wrappers.error import DtypeError, InvalidArgumentError, ShapeError, SpaceNotSupportedError
from rad_wrappers.validation import check_choice, check_int, check_radius

__all__ = ["NeighbourhoodSampler", "resolve_seed", "check_pixel_eps", "check_sample_size"]

_NORMS = ("linf", "l2")
_MODES = ("uniform", "sign")
_DTYPES = (np.float32, np.float64, np.uint8)


def resolve_seed(seed: int | None, arg: str = "seed") -> int:
    """``seed`` checked as a non-negative int below 2**64, or fresh entropy when ``None``."""
    if seed is None:
        return int(np.random.SeedSequence().entropy) % (1 << 64)  # type: ignore[arg-type]
    return check_int(seed, arg, 0, (1 << 64) - 1, meaning="a seed below 2**64, or None for fresh entropy")


def _flat_box(space: spaces.Space[Any]) -> tuple[spaces.Box, bool]:
    """The Box the sampler works in, and whether it is a flattening of a Dict/Tuple."""
    if isinstance(space, spaces.Box):
        return space, False
    if isinstance(space, (spaces.Dict, spaces.Tuple)):
        _leaves(space)  # every part must be a Box
        flat = spaces.flatten_space(space)
        assert isinstance(flat, spaces.Box)
        return flat, True
    raise SpaceNotSupportedError(
        f"`observation_space` is {space}: the sampler serves Box spaces, and Dict/Tuple spaces of Boxes "
        "(through their flattened form); wrap discrete observations in a Box (e.g. one-hot) first",
        "observation_space",
    )


def _leaves(space: spaces.Space[Any], path: str = "") -> list[tuple[str, spaces.Box]]:
    """The Box parts of a (nested) Dict/Tuple space in the order ``spaces.flatten`` lays them out,
    each with its path (``['image'][0]``)."""
    if isinstance(space, spaces.Box):
        return [(path, space)]
    if isinstance(space, spaces.Dict):
        return [leaf for key, sub in space.spaces.items() for leaf in _leaves(sub, f"{path}[{key!r}]")]
    if isinstance(space, spaces.Tuple):
        return [leaf for i, sub in enumerate(space.spaces) for leaf in _leaves(sub, f"{path}[{i}]")]
    raise SpaceNotSupportedError(
        f"`observation_space` part {path or '(root)'} is {space}: the sampler serves Dict/Tuple spaces whose parts are all "
        "Boxes; wrap discrete parts in a Box (e.g. one-hot) first",
        "observation_space",
    )


def _check_structure(space: spaces.Space[Any], obs: Any, path: str = "obs") -> None:
    """That ``obs`` has the structure of the Dict/Tuple ``space``: the same keys, lengths and part
    shapes, and whole pixel values for uint8 parts (``spaces.flatten`` would raise a bare
    ``KeyError``, drop extra keys, reshape silently and cast floats to uint8)."""
    if isinstance(space, spaces.Dict):
        if not isinstance(obs, Mapping):
            raise ShapeError(f"`{path}` is a {type(obs).__name__}: pass a dict with the keys {list(space.spaces)}", "obs")
        missing = [k for k in space.spaces if k not in obs]
        extra = [k for k in obs if k not in space.spaces]
        if missing or extra:
            what = "; ".join(x for x in (f"missing {missing}" if missing else "", f"unknown {extra}" if extra else "") if x)
            raise ShapeError(f"`{path}` does not match the space's keys {list(space.spaces)}: {what}", "obs")
        for key, sub in space.spaces.items():
            _check_structure(sub, obs[key], f"{path}[{key!r}]")
        return
    if isinstance(space, spaces.Tuple):
        if not isinstance(obs, (tuple, list)) or len(obs) != len(space.spaces):
            got = f"{len(obs)} parts" if isinstance(obs, (tuple, list)) else f"a {type(obs).__name__}"
            raise ShapeError(f"`{path}` has {got}: pass a tuple of {len(space.spaces)} parts, one per part of the space", "obs")
        for i, (sub, part) in enumerate(zip(space.spaces, obs)):
            _check_structure(sub, part, f"{path}[{i}]")
        return
    arr = np.asarray(obs)
    if arr.dtype.kind not in "fiub":
        raise DtypeError(f"`{path}` has dtype {arr.dtype}: pass numeric observations of dtype {space.dtype}", "obs")
    if arr.shape != space.shape:
        raise ShapeError(f"`{path}` has shape {arr.shape}: this part of the space is {space.shape}", "obs")
    if space.dtype == np.uint8 and arr.dtype.kind not in "iub":
        raise DtypeError(f"`{path}` has dtype {arr.dtype} but this part of the space is uint8: pass the raw uint8 pixels", "obs")


def _memory_bytes() -> int:
    """The machine's physical memory (0 if unknown): no single sample call can allocate more."""
    try:
        return int(os.sysconf("SC_PAGE_SIZE")) * int(os.sysconf("SC_PHYS_PAGES"))
    except (ValueError, OSError, AttributeError):
        return 0


_MEMORY = _memory_bytes()


def check_sample_size(n: int, k: int, dim: int, itemsize: int, arg: str = "k") -> None:
    """Raises :class:`InvalidArgumentError` naming ``arg`` when ``n × k × dim`` samples of
    ``itemsize`` bytes could never be allocated (more than the machine's memory), before anything is."""
    size = n * k * dim * itemsize
    if _MEMORY and size > _MEMORY:
        raise InvalidArgumentError(
            f"`{arg}` asks for {n} x {k} x {dim} samples ({size / 2**30:.1f} GiB), more than this machine's memory "
            f"({_MEMORY / 2**30:.1f} GiB): lower `k` or sample smaller batches",
            arg,
        )


def pixel_eps_limit(norm: str, pixels: int) -> float:
    """The largest meaningful ``eps`` in [0, 1] units over ``pixels`` uint8 features: 1 in L∞ (the
    whole range), ``sqrt(pixels)`` in L2 (the diagonal of the pixel cube)."""
    return 1.0 if norm == "linf" else float(np.sqrt(max(pixels, 1)))


def check_pixel_eps(eps: np.ndarray, unit: float, norm: str = "linf", pixels: int = 1, arg: str = "eps") -> None:
    """Rejects an ``eps`` beyond :func:`pixel_eps_limit` where it is in [0, 1] units (``unit`` 255:
    un-normalised uint8 pixels), the sign of pixel levels given by mistake (``eps=3`` for ``3/255``)."""
    if unit == 1.0 or not np.size(eps):
        return
    limit = pixel_eps_limit(norm, pixels)
    worst = float(np.max(eps))
    if worst > limit:
        levels = int(round(worst))
        bound = "1 = all 255 levels" if norm == "linf" else f"at most sqrt({pixels}) = {limit:.4g} in L2 over {pixels} pixels"
        raise InvalidArgumentError(
            f"`{arg}` is {worst:g} against uint8 pixels: eps is a fraction of the pixel range ([0, 1] units, {bound}): "
            f"pass {levels}/255, not {levels}",
            arg,
        )
    smallest = float(np.min(eps))
    if norm == "linf" and 0.0 < smallest * unit < 1.0:
        warnings.warn(
            f"`{arg}` is {smallest:g} against uint8 pixels: under one pixel level (1/255 = {1 / 255:.4g}), so the "
            f"pixels it covers cannot move; pass at least 1/255",
            stacklevel=3,
        )


class NeighbourhoodSampler:
    """Draws ``k`` states inside the ``eps``-ball of each observation and the space's bounds.

    One Rust call serves a whole batch; row ``i`` of a batch (vector-env member ``i``)
    draws from a random stream of its own, so the same seed gives the same samples
    whatever the batch split. uint8 observations (images) are perturbed in the
    [0, 255] scale with ``eps`` in [0, 1] units, a fraction of the pixel range:
    ``eps=3/255`` moves a pixel by at most 3 levels, and an ``eps`` beyond the pixel
    cube (above 1 in L∞, above ``sqrt(pixels)`` in L2: ``eps=3``, levels given by
    mistake) is rejected. A Dict/Tuple of
    Boxes is sampled in its flattened form, each part in its own unit: the uint8 parts
    of one that mixes uint8 and float parts take ``eps`` in [0, 1] units too and come
    back as whole levels (in the flattened float array; :meth:`unflatten` restores
    each part's dtype). Non-finite observations are rejected.

    Args:
        observation_space: a Box (float32, float64 or uint8), or a Dict/Tuple of Boxes.
        eps: the radius: a scalar, or one per feature (shaped like an observation, or flat);
            in [0, 1] units on uint8 features.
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
    row_seeds: dict[int, int]
    pixel_columns: np.ndarray | None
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
        allowed = [np.dtype(d) for d in _DTYPES]
        parts = _leaves(observation_space) if self.flattened else [("", box)]
        for path, leaf in parts:
            if leaf.dtype not in allowed:
                where = f" part {path}" if path else ""
                raise SpaceNotSupportedError(
                    f"`observation_space`{where} has dtype {leaf.dtype}: the sampler serves float32, float64 and uint8 Boxes; "
                    "cast the observations with gymnasium.wrappers.DtypeObservation first",
                    "observation_space",
                )
        if box.dtype not in allowed:
            raise SpaceNotSupportedError(
                f"`observation_space` has dtype {box.dtype}: the sampler serves float32, float64 and uint8 Boxes; "
                "cast the observations with gymnasium.wrappers.DtypeObservation first",
                "observation_space",
            )
        k = check_int(k, "k", 1, meaning="the number of neighbours")
        self.norm = check_choice(norm.lower() if isinstance(norm, str) else norm, "norm", _NORMS)
        self.mode = check_choice(mode.lower() if isinstance(mode, str) else mode, "mode", _MODES)
        self.observation_space = observation_space
        self.box = box
        self.obs_shape: tuple[int, ...] = tuple(box.shape)
        self.dim = int(np.prod(self.obs_shape))
        self.dtype = box.dtype
        check_sample_size(1, k, self.dim, self.dtype.itemsize)
        # Which features are uint8 pixels: their eps is in [0, 1] units (a fraction of the 255 levels).
        pixel = np.zeros(self.dim, dtype=bool)
        offset = 0
        for _, leaf in parts:
            size = int(np.prod(leaf.shape))
            pixel[offset : offset + size] = leaf.dtype == np.uint8
            offset += size
        self._pixel = pixel
        # A Dict/Tuple mixing uint8 and float parts is sampled in its float flattening: the kernel
        # gets the pixel radii in levels, and the pixel columns are rounded to whole levels after.
        self.pixel_columns = np.flatnonzero(pixel) if pixel.any() and self.dtype != np.uint8 else None
        self.eps = self._check_eps(eps)
        self.k = k
        self.include_centre = bool(include_centre)
        self.seed = resolve_seed(seed)
        low = np.asarray(box.low, dtype=np.float64).reshape(-1)
        high = np.asarray(box.high, dtype=np.float64).reshape(-1)
        kernel_eps = self.eps.reshape(-1)
        if self.pixel_columns is not None:
            full = np.broadcast_to(kernel_eps, (self.dim,))
            if self.norm == "linf":
                # Whole levels, as for uint8 Boxes: the usable radius is ⌊eps·255⌋.
                kernel_eps = np.where(pixel, np.floor(full * 255.0), full)
            else:
                kernel_eps = full * np.where(pixel, 255.0, 1.0)
            cols = self.pixel_columns
            self._pixel_levels = np.asarray(kernel_eps, dtype=np.float64)[cols]
            self._pixel_low = np.ceil(low[cols])
            self._pixel_high = np.floor(high[cols])
        self._kernel_spec = (
            kernel_eps.tolist(), low.tolist(), high.tolist(), self.k, self.norm, self.mode, self.include_centre,
        )  # fmt: skip
        #: Rows given a seed of their own by :meth:`reseed_rows` (row -> seed); empty after :meth:`reseed`.
        self.row_seeds = {}
        self._kernel = self._build_kernel(self.seed)

    def _build_kernel(self, seed: int) -> _core.NeighbourhoodKernel:
        return _core.NeighbourhoodKernel(*self._kernel_spec, seed, obs_shape=list(self.obs_shape), dtype=self.dtype.name)

    @property
    def kernel(self) -> _core.NeighbourhoodKernel:
        """The Rust kernel behind the sampler (for fused core calls such as ``_core.ccer_step``).

        It samples flattened ``[N, D]`` rows of :attr:`dtype` and checks shape, NaN and bounds. For a
        Dict/Tuple mixing uint8 and float parts its samples lie in the ball and the bounds but the
        uint8 parts (:attr:`pixel_columns`) are not whole levels: :meth:`sample_flat` maps them.
        """
        return self._kernel

    # Copies and pickles carry the configuration and rebuild the kernel (the extension object does
    # not pickle); the copy's streams restart from :attr:`seed`, as after ``reseed(seed)``, and the
    # rows in :attr:`row_seeds` from theirs, as after ``reseed_rows``.
    def __getstate__(self) -> dict[str, Any]:
        state = dict(self.__dict__)
        state.pop("_kernel", None)
        return state

    def __setstate__(self, state: dict[str, Any]) -> None:
        self.__dict__.update(state)
        self.row_seeds = dict(state.get("row_seeds", {}))
        self._kernel = self._build_kernel(self.seed)
        if self.row_seeds:
            self._kernel.reseed_rows(list(self.row_seeds), list(self.row_seeds.values()))

    def _check_eps(self, eps: Any) -> np.ndarray:
        arr = check_radius(eps, "eps")
        if arr.ndim > 0 and arr.size != 1 and arr.shape not in (self.obs_shape, (self.dim,)):
            raise ShapeError(
                f"`eps` has shape {arr.shape}: pass a scalar, or one radius per feature shaped {self.obs_shape} or ({self.dim},)",
                "eps",
            )
        flat = arr.reshape(-1) if arr.size != 1 else arr.reshape(1)
        if self._pixel.any():
            check_pixel_eps(np.broadcast_to(flat, (self.dim,))[self._pixel], 255.0, self.norm, int(self._pixel.sum()))
        return flat

    def reseed(self, seed: int | None) -> None:
        """Restart every stream from ``seed`` (``None``: fresh entropy), undoing :meth:`reseed_rows`."""
        self.seed = resolve_seed(seed)
        self.row_seeds = {}
        self._kernel.reseed(self.seed)

    def reseed_rows(self, rows: Sequence[int], seeds: Sequence[int]) -> None:
        """Give batch row ``rows[j]`` a stream of its own seed ``seeds[j]``: from then on that row
        draws exactly what row 0 of a fresh ``NeighbourhoodSampler(..., seed=seeds[j])`` draws.

        This is how one sampler serves ``N`` vector-env members that each have a seed of their own
        (member ``i`` number for number a one-env wrapper seeded ``s_i``), in one call per batch.
        Rows not named keep their streams (mid-way, if already drawn from); rows never set draw
        stream ``i`` of :attr:`seed` as usual. :meth:`reseed` undoes it. The rows set are kept in
        :attr:`row_seeds` and survive copies and pickles (which restart each stream from its seed).

        Args:
            rows: batch rows (ints >= 0), each named once.
            seeds: one seed (an int in ``[0, 2**64)``) per entry of ``rows``.

        Raises:
            ShapeError: ``seeds`` is not as long as ``rows`` (``arg`` ``"seeds"``).
            InvalidArgumentError: a row or seed that is not an int in range, a row named twice, or a
                row past any batch the core's size limit allows (``arg`` ``"rows"`` / ``"seeds"``).
                Nothing changes on an error.

        Example:
            >>> import numpy as np
            >>> from gymnasium import spaces
            >>> space = spaces.Box(-1.0, 1.0, shape=(2,), dtype=np.float64)
            >>> both = NeighbourhoodSampler(space, eps=0.1, k=3, seed=0)
            >>> both.reseed_rows([0, 1], [11, 22])
            >>> z = np.zeros((2, 2))
            >>> own = [NeighbourhoodSampler(space, eps=0.1, k=3, seed=s).sample(z[:1])[0] for s in (11, 22)]
            >>> bool(np.array_equal(both.sample(z), np.stack(own)))
            True
        """
        if isinstance(rows, (str, bytes)) or not isinstance(rows, (Sequence, np.ndarray)):
            raise InvalidArgumentError(f"`rows` must be a list of batch rows (ints >= 0), got {rows!r}", "rows")
        if isinstance(seeds, (str, bytes)) or not isinstance(seeds, (Sequence, np.ndarray)):
            raise InvalidArgumentError(f"`seeds` must be a list of seeds, one per row, got {seeds!r}", "seeds")
        if len(rows) != len(seeds):
            raise ShapeError(f"`seeds` has {len(seeds)} entries for {len(rows)} rows: pass one seed per row", "seeds")
        rs = [check_int(r, "rows", 0, meaning="a batch row") for r in rows]
        ss = [check_int(s, "seeds", 0, (1 << 64) - 1, meaning="a seed below 2**64") for s in seeds]
        if len(set(rs)) != len(rs):
            dup = next(r for r in rs if rs.count(r) > 1)
            raise InvalidArgumentError(f"`rows` names row {dup} twice: name each row once, with its seed", "rows")
        self._kernel.reseed_rows(rs, ss)
        self.row_seeds = {**self.row_seeds, **dict(zip(rs, ss))}

    def flat_batch(self, obs: Any) -> tuple[np.ndarray, bool]:
        """``obs`` as a ``[N, D]`` array of the space's dtype, and whether it was a single observation."""
        if self.flattened:
            if isinstance(obs, (Mapping, tuple)):
                _check_structure(self.observation_space, obs)
                return cast(np.ndarray, spaces.flatten(self.observation_space, obs)).astype(self.dtype, copy=False)[None], True
            if isinstance(obs, list) and obs and isinstance(obs[0], (Mapping, tuple)):
                for i, o in enumerate(obs):
                    _check_structure(self.observation_space, o, f"obs[{i}]")
                return np.stack([cast(np.ndarray, spaces.flatten(self.observation_space, o)) for o in obs]).astype(self.dtype, copy=False), False
        try:
            arr = np.asarray(obs)
        except (ValueError, TypeError):  # ragged nested lists
            what = "a tuple of its parts (or a list of such tuples)" if self.flattened else f"arrays of shape {self.obs_shape}"
            raise ShapeError(f"`obs` is not an array of one shape: pass {what}", "obs") from None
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
        return self._checked_rows(arr), single

    def _checked_rows(self, arr: np.ndarray) -> np.ndarray:
        """Numeric ``[N, D]`` rows as a C-ordered array of the space's dtype (NaN, ±inf and bounds are the core's checks)."""
        flat = np.ascontiguousarray(arr, dtype=self.dtype)
        if self.pixel_columns is not None:
            px = flat[:, self.pixel_columns]
            if not np.array_equal(px, np.round(px)):
                raise InvalidArgumentError("`obs` has fractional values in its uint8 parts: pass whole pixel levels", "obs")
        return flat

    def _round_pixels(self, flat: np.ndarray, out: np.ndarray) -> None:
        """Maps the uint8 parts of flattened samples ``out [N, K, D]`` to whole levels.

        L∞: the kernel draws each pixel uniformly on ``[lo, hi] = [c − m, c + m] ∩ bounds`` (``m``
        whole levels); the affine map ``lo + ⌊t·(hi − lo + 1)⌋`` of ``t = (x − lo)/(hi − lo)`` makes
        that uniform on the ``hi − lo + 1`` levels (corners stay corners, the centre stays itself),
        as the uint8 kernel's own draws are. L2: rounded toward the observation, which never
        leaves the ball.
        """
        cols = self.pixel_columns
        if cols is None:
            return
        centre = flat[:, None, cols].astype(np.float64)
        x = out[:, :, cols].astype(np.float64)
        if self.norm == "linf":
            lo = np.maximum(centre - self._pixel_levels, self._pixel_low)
            hi = np.minimum(centre + self._pixel_levels, self._pixel_high)
            width = hi - lo
            t = np.clip((x - lo) / np.where(width > 0, width, 1.0), 0.0, 1.0)
            level = lo + np.minimum(np.floor(t * (width + 1.0)), width)
        else:
            level = np.where(x >= centre, np.floor(x), np.ceil(x))
        out[:, :, cols] = level

    def sample_flat(self, flat: np.ndarray) -> np.ndarray:
        """``[N, K, D]`` samples of flattened observations ``flat [N, D]`` (what :meth:`flat_batch`
        returns), with every check :meth:`sample` makes (and the uint8 parts of a mixed Dict/Tuple
        rounded to whole levels, which :attr:`kernel` alone does not do)."""
        arr = np.asarray(flat)
        if arr.ndim != 2 or arr.shape[1] != self.dim:
            raise ShapeError(f"`flat` has shape {arr.shape}: pass flattened observations [N, {self.dim}]", "flat")
        if arr.dtype.kind not in "fiub" or (self.dtype == np.uint8 and arr.dtype != np.uint8):
            raise DtypeError(f"`flat` has dtype {arr.dtype}: pass observations of dtype {self.dtype}", "flat")
        rows = self._checked_rows(arr)
        check_sample_size(rows.shape[0], self.k, self.dim, self.dtype.itemsize)
        out = self._kernel.sample(rows)
        self._round_pixels(rows, out)
        return out

    def sample(self, obs: Any, out: np.ndarray | None = None) -> np.ndarray:
        """Neighbours of ``obs``.

        Args:
            obs: one observation (shape ``obs_shape``) or a batch ``[N, *obs_shape]``; for
                Dict/Tuple spaces a dict/tuple, a list of them, or flattened arrays.
            out: an array to write the samples into (shape and dtype of the result), reused
                across calls to save allocating, and the OS zeroing, fresh memory every step;
                ``obs`` must then be an array of the space's dtype.

        Returns:
            ``[K, *obs_shape]`` for one observation, ``[N, K, *obs_shape]`` for a batch,
            in the space's dtype (flattened ``[.., K, D]`` for Dict/Tuple spaces: the uint8
            parts of a mixed one hold whole levels; :meth:`unflatten` gives each part its dtype).
        """
        if isinstance(obs, np.ndarray):
            shape = obs.shape
            n = shape[0] if len(shape) == len(self.obs_shape) + 1 else 1
            check_sample_size(n, self.k, self.dim, self.dtype.itemsize)
            if self.pixel_columns is None:
                # Fast path: an array of the space's dtype and shape (or a batch of them), in any
                # layout, checked, sampled and shaped (into ``out`` when given) in one Rust call.
                result = self._kernel.sample_shaped(obs, out)
                if result is not None:
                    return result
        if out is not None:
            if self.pixel_columns is not None:
                raise InvalidArgumentError(
                    "`out` is not supported for a Dict/Tuple space mixing uint8 and float parts: call sample(obs) without it", "out"
                )
            raise DtypeError(
                f"`obs` must be a {self.dtype} array of shape {self.obs_shape} or [N, *{self.obs_shape}] when `out` is given",
                "obs",
            )
        flat, single = self.flat_batch(obs)
        check_sample_size(flat.shape[0], self.k, self.dim, self.dtype.itemsize)
        samples = self._kernel.sample(flat)
        self._round_pixels(flat, samples)
        shape = self.obs_shape  # (dim,) for a flattened Dict/Tuple
        samples = samples.reshape((flat.shape[0], self.k) + shape)
        return samples[0] if single else samples

    def unflatten(self, samples: np.ndarray) -> Any:
        """Flattened samples of a Dict/Tuple space (``[.., D]``, as :meth:`sample` returns them) as
        nested lists of dicts/tuples, each part in its own shape and dtype."""
        if not self.flattened:
            raise InvalidArgumentError("`unflatten` is for Dict/Tuple spaces: this sampler's samples are already shaped", "samples")
        arr = np.asarray(samples)
        if arr.ndim < 1 or arr.shape[-1] != self.dim:
            raise ShapeError(f"`samples` has shape {arr.shape}: pass flattened samples [..., {self.dim}]", "samples")
        if arr.ndim == 1:
            return spaces.unflatten(self.observation_space, arr)
        return [self.unflatten(row) for row in arr]

    def __repr__(self) -> str:
        eps = float(self.eps[0]) if self.eps.size == 1 else f"<{self.eps.size} radii>"
        return f"NeighbourhoodSampler(eps={eps}, k={self.k}, norm={self.norm!r}, mode={self.mode!r}, seed={self.seed})"
