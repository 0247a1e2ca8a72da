"""Property tests (Hypothesis) of the Python API: the neighbourhood sampler, the attacks and the
schedules, on random shapes, dtypes (float32, float64, uint8), memory layouts (C, Fortran,
transposed, negative strides, strided views), NaN/inf, extreme sizes and radii.

Every call either raises a typed :class:`~rad_wrappers.error.RadError` or returns a result of the
right shape and dtype whose values lie inside the ball (within ``eps`` of their observation in
the norm, in [0, 1] units for uint8 pixels) and inside the space's bounds; a call on valid input
must not raise. Anything else (an untyped exception, a Rust ``PanicException``, a value outside
the ball) fails.

Settings: ``RAD_FUZZ_EXAMPLES`` examples per test (default 25, so the file runs in well under a
minute in CI), no deadline, derandomised unless ``RAD_FUZZ_DERANDOMIZE=0``.
``python -m rad_wrappers.bench.fuzz --minutes 10`` runs this file for a given time and reports the
counts, which the module writes to ``RAD_FUZZ_REPORT`` (a JSON path) when that is set.
"""

from __future__ import annotations

import atexit
import json
import os
from collections import defaultdict
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from typing import Any

import numpy as np
import pytest

pytest.importorskip("hypothesis")

import torch  # noqa: E402
from gymnasium import spaces  # noqa: E402
from hypothesis import HealthCheck, given, settings  # noqa: E402
from hypothesis import strategies as st  # noqa: E402

from rad_wrappers import NeighbourhoodSampler, error  # noqa: E402
from rad_wrappers.attacks import FGSM, MAD, PGD, RandomAttack  # noqa: E402
from rad_wrappers.schedules import Bernoulli, Every  # noqa: E402
from rad_wrappers.validation import MAX_INDEX  # noqa: E402
from rad_wrappers.victims import TorchVictim  # noqa: E402

torch.set_num_threads(1)

EXAMPLES = int(os.environ.get("RAD_FUZZ_EXAMPLES", "25"))
settings.register_profile(
    "rad-fuzz",
    max_examples=EXAMPLES,
    deadline=None,
    derandomize=os.environ.get("RAD_FUZZ_DERANDOMIZE", "1") != "0",
    database=None,
    print_blob=True,
    suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large, HealthCheck.filter_too_much],
)
FUZZ = settings.get_profile("rad-fuzz")

# -- counts (what rad_wrappers.bench.fuzz reports) ------------------------------------------------

COUNTS: dict[str, dict[str, int]] = defaultdict(lambda: defaultdict(int))


def _write_report() -> None:
    path = os.environ.get("RAD_FUZZ_REPORT")
    if path:
        with open(path, "w", encoding="utf-8") as f:
            json.dump({name: dict(c) for name, c in COUNTS.items()}, f)


atexit.register(_write_report)


@contextmanager
def counted(name: str) -> Iterator[dict[str, int]]:
    """Counts one example of property ``name``: ``examples``; ``typed_errors`` (a RadError, which
    ends the example as a pass: the body has checked it was due); ``results`` (checked results);
    ``violations`` (a failed check: a value outside the ball or the bounds, a wrong shape or dtype,
    valid input rejected or invalid input accepted); ``untyped_errors`` (anything else, a Rust
    ``PanicException`` included)."""
    c = COUNTS[name]
    c["examples"] += 1
    try:
        yield c
    except error.RadError as err:
        c["typed_errors"] += 1
        c[f"typed_errors[{type(err).__name__}:{err.arg}]"] += 1
        if os.environ.get("RAD_FUZZ_VERBOSE"):
            print(f"{name}: {type(err).__name__}: {err}")
    except AssertionError:
        c["violations"] += 1
        raise
    except BaseException:
        c["untyped_errors"] += 1
        raise


# -- strategies -------------------------------------------------------------------------------

DTYPES = (np.float32, np.float64, np.uint8)


def layouts(arr: np.ndarray) -> st.SearchStrategy[np.ndarray]:
    """``arr`` (equal values) in another memory layout: C, Fortran, a transposed copy viewed back,
    reversed strides, or a strided view."""

    def fortran(a: np.ndarray) -> np.ndarray:
        return np.asfortranarray(a)

    def transposed(a: np.ndarray) -> np.ndarray:
        return np.ascontiguousarray(a.T).T

    def reversed_(a: np.ndarray) -> np.ndarray:
        return np.ascontiguousarray(a[::-1])[::-1] if a.ndim else a

    def strided(a: np.ndarray) -> np.ndarray:
        if not a.ndim:
            return a
        return np.repeat(a, 2, axis=-1)[..., ::2]

    return st.sampled_from([np.ascontiguousarray, fortran, transposed, reversed_, strided]).map(lambda f: f(arr))


@st.composite
def boxes(draw: Any, dtype: Any = None) -> spaces.Box:
    dtype = dtype or draw(st.sampled_from(DTYPES))
    shape = tuple(draw(st.lists(st.integers(1, 4), min_size=1, max_size=3)))
    if np.dtype(dtype) == np.uint8:
        low = draw(st.integers(0, 100))
        high = draw(st.integers(low, 255))
        return spaces.Box(low, high, shape, np.uint8)
    finite = 3e38 if np.dtype(dtype) == np.float32 else 1e300
    lo = draw(st.sampled_from([-np.inf, -1.0, -10.0, 0.0, -1e6, -finite]))
    width = draw(st.sampled_from([0.0, 1e-6, 1.0, 20.0, 1e6, np.inf]))
    hi = lo + width if np.isfinite(lo) else draw(st.sampled_from([np.inf, 0.0, 1.0]))
    return spaces.Box(np.float64(lo), np.float64(min(hi, np.inf)), shape, dtype)


def tame(box: spaces.Box, bound: float) -> spaces.Box:
    """``box`` with its bounds clipped into ``[-bound, bound]`` (kept ordered)."""
    low = np.clip(np.asarray(box.low, dtype=np.float64), -bound, bound).astype(box.dtype)
    high = np.clip(np.asarray(box.high, dtype=np.float64), low, bound).astype(box.dtype)
    return spaces.Box(low, high, box.shape, box.dtype)


def obs_in(draw: Any, box: spaces.Box, n: int | None) -> np.ndarray:
    """Observations inside ``box``: one (``n`` None) or a batch of ``n``."""
    shape = box.shape if n is None else (n, *box.shape)
    seed = draw(st.integers(0, 2**32 - 1))
    rng = np.random.default_rng(seed)
    low = np.broadcast_to(np.asarray(box.low, dtype=np.float64), shape)
    high = np.broadcast_to(np.asarray(box.high, dtype=np.float64), shape)
    if box.dtype == np.uint8:
        return rng.integers(low.astype(np.int64), high.astype(np.int64) + 1, size=shape).astype(np.uint8)
    lo = np.where(np.isfinite(low), low, -1e3)
    hi = np.where(np.isfinite(high), high, lo + 2e3)
    lo = np.minimum(lo, hi)
    u = rng.uniform(size=shape)
    return np.clip(lo + (hi - lo) * u, low, high).astype(box.dtype)


def radii(draw: Any, box: spaces.Box, pixels: bool) -> tuple[Any, np.ndarray]:
    """``(eps as given, eps as a [D] float64 array)``: a scalar or per-feature radius, occasionally bad."""
    dim = int(np.prod(box.shape))
    if pixels:
        base = st.one_of(st.sampled_from([0.0, 1 / 255, 3 / 255, 8 / 255, 0.5, 1.0]), st.floats(0.0, 1.0))
    else:
        base = st.one_of(
            st.sampled_from([0.0, 1e-30, 1e-8, 0.05, 1.0, 1e6, 1e30, 1e38]), st.floats(0.0, 100.0, allow_nan=False)
        )
    bad = st.sampled_from([-1.0, np.nan, np.inf, 3.0 if pixels else -0.5])
    per_feature = draw(st.booleans())
    if per_feature:
        values = np.array(draw(st.lists(base, min_size=dim, max_size=dim)), dtype=np.float64)
        if draw(st.integers(0, 19)) == 7:
            values[draw(st.integers(0, dim - 1))] = draw(bad)
        eps: Any = values.reshape(box.shape) if draw(st.booleans()) else values
        return eps, values
    value = draw(rarely(base, bad))
    return value, np.full(dim, value)


def spoil(draw: Any, obs: np.ndarray) -> tuple[np.ndarray, bool]:
    """``obs`` with, now and then, one entry made NaN, ±inf or out of range; and whether it still is valid."""
    choice = draw(st.integers(0, 19)) - 7
    if not 0 <= choice <= 2 or obs.size == 0:
        return obs, True
    out = np.array(obs, copy=True)
    flat = out.reshape(-1)
    i = draw(st.integers(0, flat.size - 1))
    if out.dtype == np.uint8:
        return out, True  # every uint8 value is representable; bounds are checked by the core (tested below)
    flat[i] = (np.nan, np.inf, -np.inf)[choice]
    return out, False


def in_ball(c: np.ndarray, x: np.ndarray, eps: np.ndarray, norm: str, unit: float, integer: bool) -> None:
    """Asserts every sample ``x [..., K, D]`` lies within ``eps`` (``[D]``, in eps units) of its
    centre ``c [..., 1, D]`` in ``norm``; raw radius ``eps·unit`` (whole levels for integers)."""
    c = c.astype(np.float64)
    x = x.astype(np.float64)
    r = eps * unit
    if integer and norm == "linf":
        r = np.floor(np.minimum(r, 255.0))
    d = np.abs(x - c)
    slack = 0.0 if integer else 4.0 * np.spacing(np.maximum(np.abs(c), np.abs(x)))
    if norm == "linf":
        assert np.all(d <= r + slack), f"a sample is {float(np.max(d - r))} beyond the L-inf ball"
        return
    zero = r == 0
    zero_slack = np.broadcast_to(slack, d.shape)[..., zero]
    assert np.all(d[..., zero] <= zero_slack), "a zero-radius feature moved"
    scaled = np.where(zero, 0.0, np.maximum(d - slack, 0.0) / np.where(zero, 1.0, r))
    norms = np.sqrt(np.sum(scaled**2, axis=-1))
    assert np.all(norms <= 1.0 + 1e-9), f"a sample lies at {float(np.max(norms))} of the L2 radius"


def in_bounds(x: np.ndarray, box: spaces.Box) -> None:
    xf = x.astype(np.float64)
    low = np.asarray(box.low, dtype=np.float64).reshape(-1)
    high = np.asarray(box.high, dtype=np.float64).reshape(-1)
    flat = xf.reshape(-1, low.size)
    assert not np.isnan(flat).any(), "a sample is NaN"
    assert np.all(flat >= low) and np.all(flat <= high), "a sample lies outside the space's bounds"
    if box.dtype != np.uint8:
        # A finite observation's neighbours are finite (an infinite one is rejected before sampling).
        assert np.all(np.isfinite(flat)), "a sample is infinite"


# -- the neighbourhood sampler ----------------------------------------------------------------------


@FUZZ
@given(data=st.data())
def test_sampler_samples_lie_in_the_ball_and_the_bounds(data: Any) -> None:
    draw = data.draw
    box = draw(boxes())
    pixels = box.dtype == np.uint8
    eps, eps_flat = radii(draw, box, pixels)
    norm = draw(st.sampled_from(["linf", "l2"]))
    mode = draw(st.sampled_from(["uniform", "sign"]))
    k = draw(rarely(st.integers(1, 6), st.sampled_from([0, -1, 2**40, 2**64, 10**30])))
    include_centre = draw(st.booleans())
    n = draw(st.one_of(st.none(), st.integers(0, 5)))
    clean = obs_in(draw, box, n)
    obs, valid_obs = spoil(draw, clean)
    obs = draw(layouts(obs))
    use_out = draw(st.integers(0, 3)) == 0
    dim = int(np.prod(box.shape))
    limit = 1.0 if norm == "linf" else float(np.sqrt(dim))
    valid_eps = bool(np.all(np.isfinite(eps_flat)) and np.all(eps_flat >= 0) and (not pixels or np.all(eps_flat <= limit)))
    valid_k = 1 <= k <= 2**20
    seed = draw(st.integers(0, 2**64 - 1))
    out_buf = None
    if use_out and valid_k:
        shape = (k, *box.shape) if n is None else (n, k, *box.shape)
        out_buf = draw(layouts(np.zeros(shape, dtype=box.dtype)))
    with counted("sampler") as c:
        try:
            sampler = NeighbourhoodSampler(box, eps=eps, k=k, norm=norm, mode=mode, seed=seed, include_centre=include_centre)
            result = sampler.sample(obs, out=out_buf)
        except error.RadError:
            assert not (valid_eps and valid_k and valid_obs), "valid input was rejected"
            raise
        assert valid_eps and valid_k and valid_obs, "invalid input was accepted"
        expected = (k, *box.shape) if n is None else (n, k, *box.shape)
        assert result.shape == expected and result.dtype == box.dtype
        if out_buf is not None:
            assert result is out_buf
        batch = clean[None] if n is None else clean
        samples = result[None] if n is None else result
        flat_c = batch.reshape(batch.shape[0], 1, dim)
        flat_x = samples.reshape(batch.shape[0], k, dim)
        in_ball(flat_c, flat_x, eps_flat, norm, 255.0 if pixels else 1.0, pixels)
        in_bounds(flat_x, box)
        if include_centre and flat_x.size:
            assert np.array_equal(flat_x[:, 0], flat_c[:, 0]), "sample 0 is not the observation"
        c["results"] += 1




@FUZZ
@given(data=st.data())
def test_the_kernel_honours_every_memory_layout(data: Any) -> None:
    """The core itself (``sampler.kernel``, which ``ccer`` calls directly) on non-C layouts: a
    Fortran, transposed, reversed or strided batch or ``out`` buffer is read and written by its
    own indices (the Rust side copies or walks strides), or refused with a typed error."""
    draw = data.draw
    box = draw(boxes())
    box = tame(box, 1e6) if box.dtype != np.uint8 else box
    pixels = box.dtype == np.uint8
    eps = draw(st.sampled_from([0.0, 1 / 255, 3 / 255, 0.1]))
    k = draw(st.integers(1, 4))
    n = draw(st.integers(1, 4))
    dim = int(np.prod(box.shape))
    clean = obs_in(draw, box, n)
    flat = draw(layouts(clean.reshape(n, dim)))
    shaped = draw(layouts(clean))
    out_buf = draw(layouts(np.zeros((n, k, *box.shape), dtype=box.dtype)))
    sampler = NeighbourhoodSampler(box, eps=eps, k=k, seed=draw(st.integers(0, 2**64 - 1)))
    eps_flat = np.full(dim, eps)
    unit = 255.0 if pixels else 1.0
    with counted("kernel-layouts") as c:
        samples = sampler.kernel.sample(flat)
        assert samples.shape == (n, k, dim) and samples.dtype == box.dtype
        in_ball(clean.reshape(n, 1, dim), samples, eps_flat, "linf", unit, pixels)
        result = sampler.kernel.sample_shaped(shaped, out_buf)
        if result is not None:  # None: the kernel leaves this layout to the Python path
            assert result.shape == (n, k, *box.shape)
            in_ball(clean.reshape(n, 1, dim), np.asarray(out_buf).reshape(n, k, dim), eps_flat, "linf", unit, pixels)
            in_bounds(np.asarray(out_buf).reshape(-1, dim), box)
        c["results"] += 1


@st.composite
def structured(draw: Any) -> spaces.Space[Any]:
    """A Dict or Tuple of 1-3 Boxes of mixed dtypes (possibly nested one level)."""
    parts = [draw(boxes(draw(st.sampled_from(DTYPES)))) for _ in range(draw(st.integers(1, 3)))]
    parts = [tame(p, 1e3) if p.dtype != np.uint8 else p for p in parts]
    if draw(st.booleans()):
        return spaces.Tuple(parts)
    inner: Any = spaces.Tuple(parts[1:]) if len(parts) > 1 and draw(st.booleans()) else None
    keys = {f"k{i}": p for i, p in enumerate(parts)}
    if inner is not None:
        keys = {"k0": parts[0], "nested": inner}
    return spaces.Dict(keys)


def _parts(space: spaces.Space[Any]) -> list[spaces.Box]:
    if isinstance(space, spaces.Box):
        return [space]
    sub = space.spaces.values() if isinstance(space, spaces.Dict) else space.spaces  # type: ignore[attr-defined]
    return [leaf for s in sub for leaf in _parts(s)]


@FUZZ
@given(data=st.data())
def test_dict_and_tuple_parts_are_perturbed_each_in_its_own_unit(data: Any) -> None:
    draw = data.draw
    space = draw(structured())
    parts = _parts(space)
    flat_box = spaces.flatten_space(space)
    dim = int(np.prod(flat_box.shape))
    pixel = np.concatenate([np.full(int(np.prod(p.shape)), p.dtype == np.uint8) for p in parts])
    norm = draw(st.sampled_from(["linf", "l2"]))
    eps = draw(st.sampled_from([0.0, 1 / 255, 3 / 255, 0.02, 0.3, 1.0, 3.0]))
    k = draw(st.integers(1, 8))
    limit = 1.0 if norm == "linf" else float(np.sqrt(max(int(pixel.sum()), 1)))
    valid = not pixel.any() or eps <= limit
    rng = np.random.default_rng(draw(st.integers(0, 2**32 - 1)))
    space.seed(int(rng.integers(2**31)))
    obs = space.sample()
    with counted("structured") as c:
        try:
            sampler = NeighbourhoodSampler(space, eps=eps, k=k, norm=norm, seed=int(rng.integers(2**63)))
            out = sampler.sample(obs)
        except error.RadError:
            assert not valid, "valid input was rejected"
            raise
        assert valid, "eps in pixel levels was accepted"
        centre = spaces.flatten(space, obs).astype(np.float64)
        assert out.shape == (k, dim) and out.dtype == flat_box.dtype
        x = out.astype(np.float64)
        assert np.array_equal(x[:, pixel], np.round(x[:, pixel])), "a uint8 part is not whole levels"
        unit = np.where(pixel, 255.0, 1.0)
        d = np.abs(x - centre)
        r = eps * unit
        if norm == "linf":
            r = np.where(pixel, np.floor(r), r)
            slack = np.where(pixel, 0.0, 4.0 * np.spacing(np.maximum(np.abs(centre), np.abs(x))))
            assert np.all(d <= r + slack), "a part left its ball"
        else:
            scaled = np.where(r > 0, d / np.where(r > 0, r, 1.0), np.where(d > 1e-9, np.inf, 0.0))
            assert np.all(np.sqrt(np.sum(scaled**2, axis=-1)) <= 1.0 + 1e-6), "a sample left the L2 ellipsoid"
        assert np.all(x >= flat_box.low.astype(np.float64)) and np.all(x <= flat_box.high.astype(np.float64))
        for row in sampler.unflatten(out):
            assert all(np.asarray(a).dtype == p.dtype for a, p in zip(_leaf_values(row), parts)), "a part lost its dtype"
        c["results"] += 1


def _leaf_values(value: Any) -> list[Any]:
    if isinstance(value, dict):
        return [leaf for v in value.values() for leaf in _leaf_values(v)]
    if isinstance(value, tuple):
        return [leaf for v in value for leaf in _leaf_values(v)]
    return [value]


# -- the attacks --------------------------------------------------------------------------------------


class _Net(torch.nn.Module):
    def __init__(self, dim: int, n: int, scale: float) -> None:
        super().__init__()
        self.lin = torch.nn.Linear(dim, n)
        self.scale = scale

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        return self.lin(x.reshape(x.shape[0], -1).float() * self.scale)


ATTACKS: dict[str, Callable[[Any, str, int], Any]] = {
    "random": lambda eps, norm, seed: RandomAttack(eps, norm=norm, seed=seed),
    "fgsm": lambda eps, norm, seed: FGSM(eps, norm=norm, seed=seed),
    "pgd": lambda eps, norm, seed: PGD(eps, steps=2, norm=norm, seed=seed),
    "mad": lambda eps, norm, seed: MAD(eps, steps=2, norm=norm, seed=seed),
}


@FUZZ
@given(data=st.data())
def test_attack_perturbations_lie_in_the_ball_and_the_bounds(data: Any) -> None:
    draw = data.draw
    dtype = draw(st.sampled_from(DTYPES))
    box = draw(boxes(dtype))
    if dtype != np.uint8:
        # Attacks need finite policy-space arithmetic: keep the bounds in a sane range.
        box = tame(box, 1e6)
    pixels = dtype == np.uint8
    eps, eps_flat = radii(draw, box, pixels)
    norm = draw(st.sampled_from(["linf", "l2"]))
    name = draw(st.sampled_from(sorted(ATTACKS)))
    n = draw(st.one_of(st.none(), st.integers(1, 4)))
    clean = obs_in(draw, box, n)
    obs, valid_obs = spoil(draw, clean)
    obs = draw(layouts(obs))
    dim = int(np.prod(box.shape))
    limit = 1.0 if norm == "linf" else float(np.sqrt(dim))
    valid_eps = bool(np.all(np.isfinite(eps_flat)) and np.all(eps_flat >= 0) and (not pixels or np.all(eps_flat <= limit)))
    torch.manual_seed(draw(st.integers(0, 1000)))
    victim = TorchVictim(_Net(dim, 3, 1 / 255 if pixels else 1.0), box, spaces.Discrete(3), kind="logits")
    seed = draw(st.integers(0, 2**64 - 1))
    with counted(f"attack-{name}") as c:
        try:
            attack = ATTACKS[name](eps, norm, seed)
            z = attack.perturb(victim, obs)
        except error.RadError:
            assert not (valid_eps and valid_obs), "valid input was rejected"
            raise
        assert valid_eps and valid_obs, "invalid input was accepted"
        assert z.shape == clean.shape and z.dtype == box.dtype
        batch = clean[None] if n is None else clean
        out = z[None] if n is None else z
        in_ball(batch.reshape(-1, 1, dim), out.reshape(-1, 1, dim), eps_flat, norm, 255.0 if pixels else 1.0, pixels)
        in_bounds(out.reshape(-1, dim), box)
        info = attack.last_info
        assert info["changed"].shape == (batch.shape[0],) and info["loss"].shape == (batch.shape[0],)
        c["results"] += 1




# -- the schedules ----------------------------------------------------------------------------------

def rarely(good: st.SearchStrategy[Any], bad: st.SearchStrategy[Any]) -> st.SearchStrategy[Any]:
    """``good`` nine times in ten, else ``bad``."""
    return st.integers(0, 19).flatmap(lambda i: bad if i == 7 else good)


INDEX = rarely(st.one_of(st.integers(0, 1000), st.integers(0, MAX_INDEX)), st.sampled_from([-1, MAX_INDEX + 1, 2**64, 10**30]))


@FUZZ
@given(
    t_adv=rarely(st.one_of(st.integers(1, 20), st.integers(1, MAX_INDEX)), st.sampled_from([0, -3, 2**63, 2**64, 10**30, True, 2.0])),
    offset=rarely(st.integers(0, 50), st.sampled_from([-1, 2**64])),
    steps=st.lists(INDEX, min_size=1, max_size=4),
    episode=INDEX,
)
def test_every_attacks_the_steps_its_formula_names(t_adv: Any, offset: Any, steps: list[int], episode: int) -> None:
    valid_args = isinstance(t_adv, int) and not isinstance(t_adv, bool) and 1 <= t_adv <= MAX_INDEX and 0 <= offset <= MAX_INDEX
    valid_idx = all(0 <= s <= MAX_INDEX for s in steps) and 0 <= episode <= MAX_INDEX
    with counted("every") as c:
        try:
            schedule = Every(t_adv, offset=offset)
            mask = schedule.mask(steps, [episode] * len(steps))
        except error.RadError:
            assert not (valid_args and valid_idx), "valid input was rejected"
            raise
        assert valid_args and valid_idx, "invalid input was accepted"
        expected = [(s % t_adv) == (episode % t_adv + offset % t_adv) % t_adv for s in steps]
        assert mask.dtype == bool and mask.tolist() == expected
        assert schedule.attacked(steps[0], episode) == expected[0]
        c["results"] += 1


@FUZZ
@given(
    p=rarely(st.one_of(st.floats(0.0, 1.0), st.sampled_from([0.0, 1.0])), st.sampled_from([-0.1, 1.5, float("nan"), float("inf"), True])),
    seed=st.integers(0, 2**64 - 1),
    steps=st.lists(st.integers(0, 10**6), min_size=1, max_size=30),
    episodes=st.lists(st.integers(0, 10**6), min_size=1, max_size=30),
)
def test_bernoulli_is_a_pure_function_of_its_pairs(p: Any, seed: int, steps: list[int], episodes: list[int]) -> None:
    n = min(len(steps), len(episodes))
    s, e = np.array(steps[:n], dtype=np.uint64), np.array(episodes[:n], dtype=np.uint64)
    valid = isinstance(p, float) and 0.0 <= p <= 1.0
    with counted("bernoulli") as c:
        try:
            schedule = Bernoulli(p, seed=seed)
        except error.RadError:
            assert not valid, "valid input was rejected"
            raise
        assert valid, "invalid input was accepted"
        mask = schedule.mask(s, e)
        assert mask.dtype == bool and mask.shape == (n,)
        if p == 0.0:
            assert not mask.any()
        if p == 1.0:
            assert mask.all()
        order = np.random.default_rng(seed % 2**32).permutation(n)
        assert np.array_equal(schedule.mask(s[order], e[order]), mask[order]), "the mask depends on the order of the pairs"
        assert np.array_equal(Bernoulli(p, seed=seed).mask(s, e), mask), "the same seed gave another mask"
        c["results"] += 1


def test_the_fuzz_counts_saw_results_and_no_untyped_errors() -> None:
    """Runs after the properties in this file (pytest keeps file order): each property produced checked
    results, and no call raised anything but a RadError."""
    ran = {name: counts for name, counts in COUNTS.items() if counts["examples"]}
    if not ran:
        pytest.skip("run with the property tests of this file")
    for name, counts in ran.items():
        assert counts["untyped_errors"] == 0, f"{name}: {counts}"
        assert counts["results"] > 0, f"{name} checked no result: {counts}"
