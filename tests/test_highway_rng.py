"""The Rust twin of numpy's ``Generator(PCG64(SeedSequence(seed)))`` (``rad_wrappers._core.NumpyGenerator``):
seeding, every method highway-env calls on 10^6 draws each (floats compared bit for bit), interleaved scalar
sequences that exercise the ``uint32`` buffer, ``bit_generator.state`` round trips, bad input."""

from __future__ import annotations

import random
from collections.abc import Callable
from typing import Any

import numpy as np
import pytest

from rad_wrappers import error
from rad_wrappers._core import NumpyGenerator

N = 10**6
SEEDS = [0, 1, 2**32 + 17, 2**100 + 12345]  # 0, small, two words, four words (> 64 bits)


def _bits(a: np.ndarray) -> np.ndarray:
    return np.asarray(a, dtype=np.float64).view(np.uint64)


def _pair(seed: int) -> tuple[NumpyGenerator, np.random.Generator]:
    return NumpyGenerator(seed), np.random.Generator(np.random.PCG64(np.random.SeedSequence(seed)))


@pytest.mark.parametrize(
    "seed", [0, 1, 42, 2**32 - 1, 2**32, 2**64 - 1, 2**64, 2**100 + 12345, 2**128 + 5, 2**1000 + 3]
)
def test_seeding_gives_numpys_state(seed: int) -> None:
    # 2**1000 + 3 has more words than the pool: SeedSequence's remaining-entropy mixing.
    ours, theirs = _pair(seed)
    assert ours.get_state() == theirs.bit_generator.state


@pytest.mark.parametrize("seed", SEEDS)
def test_float_methods_equal_numpy_bit_for_bit(seed: int) -> None:
    ours, theirs = _pair(seed)
    np.testing.assert_array_equal(_bits(ours.random(N)), _bits(theirs.random(N)))
    np.testing.assert_array_equal(_bits(ours.uniform(-3.5, 7.25, N)), _bits(theirs.uniform(-3.5, 7.25, N)))
    np.testing.assert_array_equal(_bits(ours.standard_normal(N)), _bits(theirs.standard_normal(N)))
    np.testing.assert_array_equal(_bits(ours.normal(1.0, 2.5, N)), _bits(theirs.normal(1.0, 2.5, N)))
    assert ours.get_state() == theirs.bit_generator.state


def test_normal_tail_and_wedges_are_hit() -> None:
    # The draws above leave the ziggurat's fast path: the base strip's tail (|x| > r) and the wedges.
    ours, theirs = _pair(7)
    z = ours.standard_normal(N)
    np.testing.assert_array_equal(_bits(z), _bits(theirs.standard_normal(N)))
    assert (np.abs(z) > 3.6541528853610088).sum() > 100


RANGES = [
    (0, 2),  # highway-env's integers(2)
    (1, 4),
    (-7, 3),  # negative low
    (0, 1000),
    (0, 2**32 - 1),  # rng = 2^32 - 2: the widest 32-bit Lemire range
    (0, 2**32),  # rng = 2^32 - 1: plain next_uint32
    (-(2**31), 2**31),  # rng = 2^32 - 1 from a negative low
    (0, 2**32 + 1),  # rng = 2^32: 64-bit Lemire
    (-(2**40), 2**45),
    (-(2**63), 2**63 - 1),  # the whole int64 range but one
]


@pytest.mark.parametrize("low,high", RANGES)
def test_integers_equal_numpy(low: int, high: int) -> None:
    for seed in (0, 2**100 + 12345):
        ours, theirs = _pair(seed)
        np.testing.assert_array_equal(ours.integers(low, high, N), theirs.integers(low, high, N))
        assert ours.get_state() == theirs.bit_generator.state


def test_integers_of_one_value_draw_nothing() -> None:
    ours, theirs = _pair(3)
    np.testing.assert_array_equal(ours.integers(5, 6, 1000), theirs.integers(5, 6, 1000))
    assert ours.get_state() == theirs.bit_generator.state == NumpyGenerator(3).get_state()


@pytest.mark.parametrize("n_pop", [1, 2, 3, 7, 1000, 2**33])
def test_choice_index_equals_numpy(n_pop: int) -> None:
    ours, theirs = _pair(11)
    # Generator.choice(seq) draws integers(0, len(seq), size=()): 10^6 of them at once,
    np.testing.assert_array_equal(ours.choice_index(n_pop, N), theirs.integers(0, n_pop, N))
    # and the scalar call itself on a real sequence.
    if n_pop <= 1000:
        seq = list(range(n_pop))
        picks = [theirs.choice(seq) for _ in range(2000)]
        np.testing.assert_array_equal(ours.choice_index(n_pop, 2000), picks)
    assert ours.get_state() == theirs.bit_generator.state


@pytest.mark.parametrize(
    "n_pop,size,calls",
    [
        (4, 2, 50_000),  # intersection-v0's route choice
        (1, 1, 1000),
        (10, 10, 5000),
        (100, 37, 5000),
        (5, 0, 10),
        (20_000, 400, 100),  # Floyd: size is not above n // 50
        (20_000, 401, 100),  # tail shuffle: n > 10000 and size > n // 50
        (20_000, 1000, 200),
        (10**6, 10**4, 30),  # Floyd on a large population
    ],
)
def test_choice_without_replacement_equals_numpy(n_pop: int, size: int, calls: int) -> None:
    ours, theirs = _pair(5)
    population = range(n_pop)
    for _ in range(calls):
        expected = theirs.choice(population, size, replace=False)
        np.testing.assert_array_equal(ours.choice_no_replace(n_pop, size), expected)
    assert ours.get_state() == theirs.bit_generator.state


@pytest.mark.parametrize("seed", [0, 2**100 + 12345])
def test_shuffle_equals_numpy(seed: int) -> None:
    ours, theirs = _pair(seed)
    arr = np.arange(N)
    theirs.shuffle(arr)
    np.testing.assert_array_equal(ours.shuffle(N), arr)
    for length in (0, 1, 2, 3, 10, 100):  # the list path highway-env's observation shuffle takes
        xs = list(range(length))
        theirs.shuffle(xs)
        np.testing.assert_array_equal(ours.shuffle(length), np.array(xs, dtype=np.int64))
    obs = np.arange(30).reshape(15, 2)  # a 2-D array: rows swap, as observation.py's obs[1:]
    theirs.shuffle(obs)
    np.testing.assert_array_equal(ours.shuffle(15), obs[:, 0] // 2)
    assert ours.get_state() == theirs.bit_generator.state


Op = tuple[Callable[[NumpyGenerator], Any], Callable[[np.random.Generator], Any]]

OPS: list[Op] = [
    (lambda g: g.integers(0, 2, 1)[0], lambda r: r.integers(2)),
    (lambda g: g.integers(1, 4, 1)[0], lambda r: r.integers(1, 4)),
    (lambda g: g.integers(-3, 2**32, 1)[0], lambda r: r.integers(-3, 2**32)),
    (lambda g: g.integers(0, 2**40, 1)[0], lambda r: r.integers(0, 2**40)),
    (lambda g: g.uniform(-5.0, 5.0, 1)[0], lambda r: r.uniform(-5.0, 5.0)),
    (lambda g: g.random(1)[0], lambda r: r.uniform()),
    (lambda g: g.random(1)[0], lambda r: r.random()),
    (lambda g: g.normal(1.0, 1.0, 1)[0], lambda r: r.normal(1.0)),
    (lambda g: g.standard_normal(1)[0], lambda r: r.normal()),
    (lambda g: g.choice_index(3, 1)[0], lambda r: "abc".index(r.choice(["a", "b", "c"]))),
    (lambda g: g.choice_no_replace(4, 2).tolist(), lambda r: r.choice(range(4), size=2, replace=False).tolist()),
    (lambda g: g.shuffle(6).tolist(), lambda r: _shuffled(r, 6)),
]


def _shuffled(r: np.random.Generator, n: int) -> list[int]:
    xs = list(range(n))
    r.shuffle(xs)
    return xs


@pytest.mark.parametrize("seed", [0, 2**64 + 9])
def test_interleaved_scalar_calls_equal_numpy(seed: int) -> None:
    # Odd runs of 32-bit draws leave the uint32 buffer full for whatever comes next.
    ours, theirs = _pair(seed)
    order = random.Random(seed).choices(range(len(OPS)), k=20_000)
    for step, k in enumerate(order):
        mine, numpys = OPS[k]
        got, want = mine(ours), numpys(theirs)
        if isinstance(want, float):
            assert np.float64(got).view(np.uint64) == np.float64(want).view(np.uint64), (step, k)
        else:
            assert got == want, (step, k)
        if step % 997 == 0:
            assert ours.get_state() == theirs.bit_generator.state, step
    assert ours.get_state() == theirs.bit_generator.state


def test_choice_of_a_sequence_picks_numpys_element() -> None:
    ours, theirs = _pair(21)
    seq = ["a", "b", "c", "d", "e"]
    for _ in range(5000):
        assert seq[ours.choice_index(len(seq), 1)[0]] == theirs.choice(seq)


def test_state_round_trips_with_numpy_mid_stream() -> None:
    theirs = np.random.default_rng(2**70 + 1)
    theirs.integers(0, 10, 3)  # three 32-bit draws: the buffer holds a word
    state = theirs.bit_generator.state
    assert state["has_uint32"] == 1
    ours = NumpyGenerator(0)
    ours.set_state(state)
    assert ours.get_state() == state
    for _ in range(3):
        np.testing.assert_array_equal(ours.integers(0, 10, 7), theirs.integers(0, 10, 7))
        np.testing.assert_array_equal(_bits(ours.normal(2.0, 3.0, 1001)), _bits(theirs.normal(2.0, 3.0, 1001)))
        np.testing.assert_array_equal(ours.integers(-(2**35), 2**35, 5), theirs.integers(-(2**35), 2**35, 5))
    # Ours into numpy's, mid-stream, with the buffer full again.
    ours.integers(0, 3, 1)
    back = np.random.Generator(np.random.PCG64())
    back.bit_generator.state = ours.get_state()
    np.testing.assert_array_equal(back.integers(0, 2**20, 1000), ours.integers(0, 2**20, 1000))
    np.testing.assert_array_equal(_bits(back.uniform(0.0, 1.0, 1000)), _bits(ours.uniform(0.0, 1.0, 1000)))
    assert back.bit_generator.state == ours.get_state()


def test_state_with_an_even_increment_is_kept() -> None:
    # numpy's setter takes any increment; so does ours.
    state = {"bit_generator": "PCG64", "state": {"state": 2**127 + 3, "inc": 2**100}, "has_uint32": 0, "uinteger": 9}
    theirs = np.random.Generator(np.random.PCG64())
    theirs.bit_generator.state = state
    ours = NumpyGenerator(0)
    ours.set_state(state)
    np.testing.assert_array_equal(ours.integers(0, 2**40, 100), theirs.integers(0, 2**40, 100))
    assert ours.get_state() == theirs.bit_generator.state


@pytest.mark.parametrize(
    "call,arg",
    [
        (lambda: NumpyGenerator(-1), "seed"),
        (lambda: NumpyGenerator(1.5), "seed"),  # type: ignore[arg-type]
        (lambda: NumpyGenerator(0).integers(3, 3, 1), "high"),
        (lambda: NumpyGenerator(0).integers(0, 2**63, 1), "high"),
        (lambda: NumpyGenerator(0).random(-1), "n"),
        (lambda: NumpyGenerator(0).uniform(1.0, 0.0, 1), "high"),
        (lambda: NumpyGenerator(0).uniform(-1e308, 1e308, 1), "high"),
        (lambda: NumpyGenerator(0).normal(0.0, -1.0, 1), "scale"),
        (lambda: NumpyGenerator(0).choice_index(0, 1), "n_pop"),
        (lambda: NumpyGenerator(0).choice_no_replace(3, 4), "size"),
        (lambda: NumpyGenerator(0).shuffle(-2), "list_len"),
        (lambda: NumpyGenerator(0).set_state({"bit_generator": "MT19937"}), "state"),
        (lambda: NumpyGenerator(0).set_state({"bit_generator": "PCG64", "state": {"state": 1}}), "state"),
        (lambda: NumpyGenerator(0).set_state([1, 2]), "state"),  # type: ignore[arg-type]
        (
            lambda: NumpyGenerator(0).set_state(
                {"bit_generator": "PCG64", "state": {"state": 1, "inc": 1}, "has_uint32": 0, "uinteger": 2**32}
            ),
            "state",
        ),
        (
            lambda: NumpyGenerator(0).set_state(
                {"bit_generator": "PCG64", "state": {"state": -1, "inc": 1}, "has_uint32": 0, "uinteger": 0}
            ),
            "state",
        ),
    ],
)
def test_bad_input_raises_typed_errors(call: Callable[[], Any], arg: str) -> None:
    with pytest.raises(error.InvalidArgumentError) as exc:
        call()
    assert exc.value.arg == arg


def test_a_failed_set_state_leaves_the_generator_alone() -> None:
    ours = NumpyGenerator(4)
    before = ours.get_state()
    with pytest.raises(error.InvalidArgumentError):
        ours.set_state({"bit_generator": "PCG64", "state": {"state": 1, "inc": 1}, "has_uint32": 0})
    assert ours.get_state() == before
    np.testing.assert_array_equal(ours.integers(0, 9, 50), np.random.default_rng(4).integers(0, 9, 50))
