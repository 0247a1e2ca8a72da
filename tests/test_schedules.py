"""Schedules: the paper's Every(t_adv) protocol with its shift between episodes, Bernoulli, Never."""

from __future__ import annotations

import numpy as np
import pytest

from rad_wrappers import _core
from rad_wrappers.error import InvalidArgumentError
from rad_wrappers.schedules import Always, Bernoulli, Every, Never


@pytest.mark.parametrize("t_adv", [1, 2, 3, 5])
@pytest.mark.parametrize("first_episode", [0, 1, 7])
@pytest.mark.parametrize("offset", [0, 3])
def test_every_step_attacked_exactly_once_across_t_adv_episodes(t_adv: int, first_episode: int, offset: int) -> None:
    schedule = Every(t_adv, offset=offset)
    steps = np.arange(200)
    hits = sum(schedule.mask(steps, np.full(200, e)).astype(int) for e in range(first_episode, first_episode + t_adv))
    np.testing.assert_array_equal(hits, np.ones(200, dtype=int))


@pytest.mark.parametrize("t_adv", [2, 5])
def test_every_attacks_one_step_in_t_adv_and_shifts_by_one(t_adv: int) -> None:
    schedule = Every(t_adv)
    for episode in range(2 * t_adv):
        attacked = [t for t in range(50) if schedule.attacked(t, episode)]
        assert attacked == list(range(episode % t_adv, 50, t_adv))
    # The batched mask agrees with the scalar form, pair by pair.
    rng = np.random.default_rng(0)
    steps, episodes = rng.integers(0, 1000, 300), rng.integers(0, 1000, 300)
    np.testing.assert_array_equal(schedule.mask(steps, episodes), [schedule.attacked(int(s), int(e)) for s, e in zip(steps, episodes)])


def test_always_and_never() -> None:
    assert all(Always().attacked(t, e) for t in range(10) for e in range(3))
    assert not any(Never().attacked(t, e) for t in range(10) for e in range(3))
    assert Never().mask(np.arange(4), np.zeros(4, dtype=int)).tolist() == [False] * 4


def test_bernoulli_is_seeded_order_free_and_has_rate_p() -> None:
    steps = np.arange(20_000)
    a = Bernoulli(0.2, seed=5).mask(steps, np.full(steps.size, 3))
    b = Bernoulli(0.2, seed=5).mask(steps[::-1], np.full(steps.size, 3))[::-1]
    np.testing.assert_array_equal(a, b)
    assert abs(a.mean() - 0.2) < 0.015
    assert not np.array_equal(a, Bernoulli(0.2, seed=6).mask(steps, np.full(steps.size, 3)))
    assert not np.array_equal(a, Bernoulli(0.2, seed=5).mask(steps, np.full(steps.size, 4)))
    assert not Bernoulli(0.0, seed=0).mask(steps, np.zeros(steps.size, dtype=int)).any()
    assert Bernoulli(1.0, seed=0).mask(steps, np.zeros(steps.size, dtype=int)).all()


@pytest.mark.parametrize(
    "build, arg",
    [
        (lambda: Every(0), "t_adv"),
        (lambda: Every(2.5), "t_adv"),
        (lambda: Every(2, offset=-1), "offset"),
        (lambda: Bernoulli(1.5), "p"),
        (lambda: Every(2).mask(np.array([-1]), np.array([0])), "steps"),
        (lambda: Every(2).mask(np.array([0.5]), np.array([0])), "steps"),
        (lambda: _core.every_mask([0], [0], 0), "t_adv"),
        (lambda: _core.every_mask([0, 1], [0], 2), "episodes"),
        (lambda: _core.bernoulli_mask([0], [0], -0.1, 0), "p"),
    ],
)
def test_bad_arguments_raise_typed_errors_naming_the_argument(build, arg: str) -> None:
    with pytest.raises(ValueError) as err:
        build()
    assert getattr(err.value, "arg", None) == arg
    assert isinstance(err.value, InvalidArgumentError) or type(err.value).__name__ == "ShapeError"
