"""NeighbourhoodSampler: ball and bounds, dtypes, seeding, spaces, bad input."""

from __future__ import annotations

import numpy as np
import pytest
from gymnasium import spaces

import rad_wrappers as rw
from rad_wrappers import error


def _inside(samples: np.ndarray, centre: np.ndarray, eps: float, norm: str, scale: float = 1.0) -> bool:
    d = samples.astype(np.float64) - centre.astype(np.float64)
    d = d.reshape(d.shape[0], -1) / scale
    if norm == "linf":
        return bool(np.all(np.abs(d) <= eps * (1 + 1e-9)))
    return bool(np.all(np.linalg.norm(d, axis=1) <= eps * (1 + 1e-9)))


@pytest.mark.parametrize("norm", ["linf", "l2"])
@pytest.mark.parametrize("mode", ["uniform", "sign"])
@pytest.mark.parametrize("dtype", [np.float32, np.float64])
def test_float_samples_inside_ball_and_bounds(norm: str, mode: str, dtype: type) -> None:
    space = spaces.Box(-1.0, 1.0, shape=(2, 3), dtype=dtype)
    sampler = rw.NeighbourhoodSampler(space, eps=0.2, k=50, norm=norm, mode=mode, seed=3)
    obs = np.random.default_rng(0).uniform(-1, 1, size=(6, 2, 3)).astype(dtype)
    out = sampler.sample(obs)
    assert out.shape == (6, 50, 2, 3) and out.dtype == dtype
    assert np.all(out >= -1) and np.all(out <= 1)
    for i in range(6):
        assert _inside(out[i], obs[i], 0.2, norm)
    if mode == "sign" and norm == "linf":
        # Away from the bounds, every coordinate sits on a face of the box.
        inner = np.abs(obs) < 0.8
        gap = np.abs(out - obs[:, None])
        assert np.allclose(gap[np.broadcast_to(inner[:, None], gap.shape)], 0.2, atol=1e-6)


@pytest.mark.parametrize("norm", ["linf", "l2"])
def test_uint8_images_use_the_255_scale(norm: str) -> None:
    space = spaces.Box(0, 255, shape=(4, 84, 84), dtype=np.uint8)
    sampler = rw.NeighbourhoodSampler(space, eps=3 / 255, k=10, norm=norm, seed=1)
    obs = np.random.default_rng(1).integers(0, 256, size=(2, 4, 84, 84), dtype=np.uint8)
    out = sampler.sample(obs)
    assert out.dtype == np.uint8 and out.shape == (2, 10, 4, 84, 84)
    for i in range(2):
        assert _inside(out[i], obs[i], 3.0, norm)
    if norm == "linf":
        gaps = np.abs(out.astype(int) - obs[:, None].astype(int))
        assert gaps.max() == 3 and set(np.unique(gaps)) <= {0, 1, 2, 3}


def test_per_feature_eps_and_infinite_bounds() -> None:
    space = spaces.Box(-np.inf, np.inf, shape=(3,), dtype=np.float64)
    eps = np.array([0.0, 0.1, 1.0])
    out = rw.NeighbourhoodSampler(space, eps=eps, k=200, seed=0).sample(np.zeros(3))
    assert np.all(out[:, 0] == 0)
    assert np.abs(out[:, 1]).max() <= 0.1 and np.abs(out[:, 2]).max() > 0.5


def test_same_seed_same_samples_and_members_have_own_streams() -> None:
    space = spaces.Box(-1.0, 1.0, shape=(5,), dtype=np.float32)
    obs = np.zeros((3, 5), dtype=np.float32)
    a = rw.NeighbourhoodSampler(space, eps=0.1, seed=7).sample(obs)
    b = rw.NeighbourhoodSampler(space, eps=0.1, seed=7).sample(obs)
    c = rw.NeighbourhoodSampler(space, eps=0.1, seed=8).sample(obs)
    np.testing.assert_array_equal(a, b)
    assert not np.array_equal(a, c)
    assert not np.array_equal(a[0], a[1])
    # Member 0 of a batch draws what a lone env draws.
    single = rw.NeighbourhoodSampler(space, eps=0.1, seed=7).sample(obs[0])
    np.testing.assert_array_equal(single, a[0])
    s = rw.NeighbourhoodSampler(space, eps=0.1, seed=7)
    first = s.sample(obs)
    s.reseed(7)
    np.testing.assert_array_equal(s.sample(obs), first)


def test_include_centre() -> None:
    space = spaces.Box(-1.0, 1.0, shape=(4,), dtype=np.float32)
    z = np.full(4, 0.3, dtype=np.float32)
    out = rw.NeighbourhoodSampler(space, eps=0.1, k=5, include_centre=True, seed=0).sample(z)
    np.testing.assert_array_equal(out[0], z)
    assert not np.array_equal(out[1], z)


def test_dict_and_tuple_spaces_sample_flattened() -> None:
    space = spaces.Dict({"pos": spaces.Box(-1, 1, (2,)), "img": spaces.Box(0.0, 1.0, (2, 2))})
    sampler = rw.NeighbourhoodSampler(space, eps=0.05, k=4, seed=0)
    obs = space.sample()
    out = sampler.sample(obs)
    assert out.shape == (4, 6)
    flat = spaces.flatten(space, obs)
    assert _inside(out, flat, 0.05, "linf")
    batch = sampler.sample([obs, obs])
    assert batch.shape == (2, 4, 6)
    tup = spaces.Tuple((spaces.Box(-1, 1, (3,)), spaces.Box(-2, 2, (1,))))
    assert rw.NeighbourhoodSampler(tup, eps=0.1, k=2, seed=0).sample(tup.sample()).shape == (2, 4)


@pytest.mark.parametrize(
    ("kwargs", "exc", "arg"),
    [
        ({"eps": -0.1}, error.InvalidArgumentError, "eps"),
        ({"eps": float("nan")}, error.InvalidArgumentError, "eps"),
        ({"eps": np.ones(4)}, error.ShapeError, "eps"),
        ({"eps": 0.1, "k": 0}, error.InvalidArgumentError, "k"),
        ({"eps": 0.1, "k": 2.5}, error.InvalidArgumentError, "k"),
        ({"eps": 0.1, "norm": "l1"}, error.UnknownChoiceError, "norm"),
        ({"eps": 0.1, "mode": "gauss"}, error.UnknownChoiceError, "mode"),
        ({"eps": 0.1, "seed": -1}, error.InvalidArgumentError, "seed"),
    ],
)
def test_bad_arguments_raise_typed_errors(kwargs: dict, exc: type, arg: str) -> None:
    space = spaces.Box(-1.0, 1.0, shape=(3,), dtype=np.float32)
    with pytest.raises(exc) as info:
        rw.NeighbourhoodSampler(space, **kwargs)
    assert info.value.arg == arg and arg in str(info.value)
    assert isinstance(info.value, (ValueError, TypeError))


def test_unservable_spaces_and_observations() -> None:
    with pytest.raises(error.SpaceNotSupportedError):
        rw.NeighbourhoodSampler(spaces.Discrete(3), eps=0.1)
    with pytest.raises(error.SpaceNotSupportedError):
        rw.NeighbourhoodSampler(spaces.Dict({"a": spaces.Discrete(2)}), eps=0.1)
    with pytest.raises(error.SpaceNotSupportedError):
        rw.NeighbourhoodSampler(spaces.Box(0, 10, (2,), dtype=np.int64), eps=0.1)
    sampler = rw.NeighbourhoodSampler(spaces.Box(-1.0, 1.0, shape=(3,), dtype=np.float32), eps=0.1, seed=0)
    with pytest.raises(error.ShapeError, match="obs"):
        sampler.sample(np.zeros(4, dtype=np.float32))
    with pytest.raises(error.InvalidArgumentError, match="NaN"):
        sampler.sample(np.array([0.0, np.nan, 0.0], dtype=np.float32))
    with pytest.raises(error.ObservationOutOfBoundsError, match="feature 2"):
        sampler.sample(np.array([0.0, 0.0, 3.0], dtype=np.float32))
    with pytest.raises(error.DtypeError):
        sampler.sample(np.array(["a", "b", "c"]))
    img = rw.NeighbourhoodSampler(spaces.Box(0, 255, (2, 2), dtype=np.uint8), eps=3 / 255, seed=0)
    with pytest.raises(error.DtypeError, match="uint8"):
        img.sample(np.zeros((2, 2), dtype=np.float32))


def test_kernel_rejects_wrong_dtype_directly() -> None:
    kernel = rw._core.NeighbourhoodKernel([0.1], [-1.0], [1.0], 3, "linf", "uniform", False, 0)
    with pytest.raises(error.DtypeError, match="float32, float64 or uint8"):
        kernel.sample(np.zeros((2, 1), dtype=np.int32))
    with pytest.raises(error.ShapeError):
        kernel.sample(np.zeros((2, 2)))


def test_sampling_into_a_reused_buffer_gives_the_same_samples() -> None:
    space = spaces.Box(-1.0, 1.0, shape=(2, 3), dtype=np.float32)
    obs = np.random.default_rng(0).uniform(-1, 1, size=(4, 2, 3)).astype(np.float32)
    want = rw.NeighbourhoodSampler(space, eps=0.1, k=5, seed=2).sample(obs)
    sampler = rw.NeighbourhoodSampler(space, eps=0.1, k=5, seed=2)
    buf = np.empty((4, 5, 2, 3), dtype=np.float32)
    got = sampler.sample(obs, out=buf)
    assert got is buf
    np.testing.assert_array_equal(buf, want)
    with pytest.raises(error.ShapeError, match="out"):
        sampler.sample(obs, out=np.empty((4, 5, 6), dtype=np.float32))
    with pytest.raises(error.DtypeError, match="out"):
        sampler.sample(obs, out=np.empty((4, 5, 2, 3), dtype=np.float64))
    with pytest.raises(error.DtypeError, match="out"):
        sampler.sample(obs.astype(np.float64), out=buf)


@pytest.mark.parametrize("dtype", [np.float32, np.float64, np.uint8])
def test_reseed_rows_gives_each_row_the_draws_of_a_sampler_of_its_own_seed(dtype: type) -> None:
    import copy
    import pickle

    high = 255 if dtype == np.uint8 else 1.0
    space = spaces.Box(0, high, shape=(2, 3), dtype=dtype)
    obs = (np.random.default_rng(1).uniform(0.2, 0.8, size=(4, 2, 3)) * high).astype(dtype)
    eps = 3 / 255 if dtype == np.uint8 else 0.05
    batch = rw.NeighbourhoodSampler(space, eps=eps, k=5, seed=0)
    plain = rw.NeighbourhoodSampler(space, eps=eps, k=5, seed=0)
    batch.reseed_rows([3, 1], [2**64 - 1, 11])
    assert batch.row_seeds == {3: 2**64 - 1, 1: 11}
    own = {i: rw.NeighbourhoodSampler(space, eps=eps, k=5, seed=s) for i, s in ((1, 11), (3, 2**64 - 1))}
    for step in range(3):
        if step == 2:  # a copy and a pickle restart every row from its own seed
            batch = pickle.loads(pickle.dumps(copy.deepcopy(batch)))
            plain = rw.NeighbourhoodSampler(space, eps=eps, k=5, seed=0)
            own = {i: rw.NeighbourhoodSampler(space, eps=eps, k=5, seed=s) for i, s in ((1, 11), (3, 2**64 - 1))}
        got, want = batch.sample(obs), plain.sample(obs)
        for i in (0, 2):
            np.testing.assert_array_equal(got[i], want[i])
        for i, sampler in own.items():
            np.testing.assert_array_equal(got[i], sampler.sample(obs[i : i + 1])[0])
    batch.reseed(0)
    assert batch.row_seeds == {}
    np.testing.assert_array_equal(batch.sample(obs), rw.NeighbourhoodSampler(space, eps=eps, k=5, seed=0).sample(obs))


def test_reseed_rows_rejects_bad_input_and_changes_nothing() -> None:
    space = spaces.Box(-1.0, 1.0, shape=(3,), dtype=np.float64)
    obs = np.zeros((2, 3))
    s = rw.NeighbourhoodSampler(space, eps=0.1, k=2, seed=4)
    cases: list[tuple[object, object, type, str]] = [
        ([0, 1], [5], error.ShapeError, "seeds"),
        ([0], [5, 6], error.ShapeError, "seeds"),
        ([1, 1], [5, 6], error.InvalidArgumentError, "rows"),
        ([-1], [5], error.InvalidArgumentError, "rows"),
        ([0.0], [5], error.InvalidArgumentError, "rows"),
        ([True], [5], error.InvalidArgumentError, "rows"),
        ([2**40], [5], error.InvalidArgumentError, "rows"),
        ([0], [2**64], error.InvalidArgumentError, "seeds"),
        ([0], [-3], error.InvalidArgumentError, "seeds"),
        ([0], [None], error.InvalidArgumentError, "seeds"),
        (0, [5], error.InvalidArgumentError, "rows"),
        ([0], "5", error.InvalidArgumentError, "seeds"),
    ]
    for rows, seeds, cls, arg in cases:
        with pytest.raises(cls) as info:
            s.reseed_rows(rows, seeds)  # type: ignore[arg-type]
        assert info.value.arg == arg, (rows, seeds)
    assert s.row_seeds == {}
    np.testing.assert_array_equal(s.sample(obs), rw.NeighbourhoodSampler(space, eps=0.1, k=2, seed=4).sample(obs))
    # The kernel's own checks name the argument too.
    with pytest.raises(error.ShapeError) as info:
        s.kernel.reseed_rows([0, 1], [5])
    assert info.value.arg == "seeds"
    with pytest.raises(error.InvalidArgumentError) as info:
        s.kernel.reseed_rows([2**63], [5])
    assert info.value.arg == "rows"
