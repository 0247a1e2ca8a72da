"""Issue 10, the Python wrappers: inputs that used to pass without a word now fail loudly with a
typed error naming the argument, and correct use is unchanged (each rejection is paired with the
accepted neighbouring value)."""

from __future__ import annotations

import copy
import pickle
from typing import Any

import gymnasium as gym
import numpy as np
import pytest
import torch
from gymnasium import spaces

from rad_wrappers import NeighbourhoodSampler, _core, error
from rad_wrappers.attack_wrappers import CriticalPoint, ObservationAttack, TimedAttack
from rad_wrappers.attacks import FGSM, MAD, PGD, AdversaryMap, RandomAttack
from rad_wrappers.schedules import Bernoulli, Every
from rad_wrappers.validation import check_radius as shared_check_radius
from rad_wrappers.victims import TorchVictim

torch.set_num_threads(1)

UNBOUNDED = spaces.Box(-np.inf, np.inf, (3,), np.float32)
PIXELS = spaces.Box(0, 255, (2, 3), np.uint8)
MIXED = spaces.Tuple((spaces.Box(-1.0, 1.0, (2,), np.float32), spaces.Box(0, 255, (3,), np.uint8)))
HUGE = (2**64, 2**63, 10**30)


def raises(cls: type[error.RadError], arg: str, fn: Any, *args: Any, match: str | None = None, **kwargs: Any) -> error.RadError:
    """``fn(*args, **kwargs)`` raises ``cls`` whose ``arg`` is ``arg`` (and message matches ``match``)."""
    with pytest.raises(cls, match=match) as info:
        fn(*args, **kwargs)
    assert info.value.arg == arg, f"error names {info.value.arg!r}, expected {arg!r}: {info.value}"
    return info.value


def float_victim(space: spaces.Box = spaces.Box(-1.0, 1.0, (4,), np.float32), n_actions: int = 3) -> TorchVictim:
    torch.manual_seed(0)
    return TorchVictim(torch.nn.Linear(int(np.prod(space.shape)), n_actions), space, spaces.Discrete(n_actions), kind="logits")


class Scaled(torch.nn.Module):
    def __init__(self, dim: int, n: int) -> None:
        super().__init__()
        self.net = torch.nn.Linear(dim, n)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        return self.net(x.reshape(x.shape[0], -1) / 255.0)


def pixel_victim() -> TorchVictim:
    torch.manual_seed(0)
    return TorchVictim(Scaled(6, 2), PIXELS, spaces.Discrete(2), kind="logits")


# -- non-finite observations -------------------------------------------------------------


@pytest.mark.parametrize("bad", [np.inf, -np.inf, np.nan])
def test_non_finite_observations_of_an_unbounded_space_are_rejected(bad: float) -> None:
    sampler = NeighbourhoodSampler(UNBOUNDED, eps=0.1, k=2, seed=0)
    one = np.array([0.0, bad, 1.0], np.float32)
    raises(error.InvalidArgumentError, "obs", sampler.sample, one, match="NaN|inf")
    batch = np.zeros((4, 3), np.float32)
    batch[2, 1] = bad
    raises(error.InvalidArgumentError, "obs", sampler.sample, batch)
    raises(error.InvalidArgumentError, "obs", sampler.sample, np.asfortranarray(batch))
    raises(error.InvalidArgumentError, "obs", sampler.sample, batch.tolist())
    raises(error.InvalidArgumentError, "obs", sampler.sample, batch, out=np.empty((4, 2, 3), np.float32))
    raises(error.InvalidArgumentError, "obs", sampler.sample_flat, batch)
    # Large finite values still sample, and stay finite and within eps.
    ok = np.array([3e38, -3e38, 0.0], np.float32)
    out = sampler.sample(ok)
    assert np.all(np.isfinite(out)) and np.all(np.abs(out.astype(np.float64) - ok) <= 0.1)


def test_non_finite_observations_of_a_dict_space_are_rejected() -> None:
    space = spaces.Dict({"a": spaces.Box(-np.inf, np.inf, (2,), np.float64), "b": spaces.Box(-1, 1, (1,), np.float64)})
    sampler = NeighbourhoodSampler(space, eps=0.1, k=2, seed=0)
    raises(error.InvalidArgumentError, "obs", sampler.sample, {"a": np.array([np.inf, 0.0]), "b": np.zeros(1)})
    assert sampler.sample({"a": np.array([1e300, 0.0]), "b": np.zeros(1)}).shape == (2, 3)


def test_attacks_reject_inf_observations_of_an_unbounded_victim() -> None:
    victim = float_victim(spaces.Box(-np.inf, np.inf, (4,), np.float32))
    obs = np.zeros((2, 4), np.float32)
    obs[1, 3] = np.inf
    for attack in (PGD(0.1, steps=2, seed=0), RandomAttack(0.1, seed=0), MAD(0.1, steps=2, seed=0)):
        raises(error.InvalidArgumentError, "obs", attack.perturb, victim, obs, match="NaN or inf")
        assert attack.perturb(victim, np.zeros((2, 4), np.float32)).shape == (2, 4)


# -- eps on uint8 pixels -----------------------------------------------------------------


@pytest.mark.parametrize("eps", [3, 1.5, 255])
def test_eps_in_pixel_levels_is_rejected_on_uint8_spaces(eps: float) -> None:
    err = raises(error.InvalidArgumentError, "eps", NeighbourhoodSampler, PIXELS, eps=eps, k=2, seed=0)
    assert "fraction of the pixel range" in str(err) and f"/255, not {round(eps)}" in str(err)


def test_eps_as_a_fraction_of_the_pixel_range_moves_whole_levels() -> None:
    sampler = NeighbourhoodSampler(PIXELS, eps=3 / 255, k=50, seed=0)
    obs = np.array([[0, 100, 255], [7, 128, 250]], np.uint8)
    out = sampler.sample(obs)
    diff = np.abs(out.astype(np.int64) - obs.astype(np.int64))
    assert out.dtype == np.uint8 and diff.max() == 3  # 3 levels, never more, and reached
    assert NeighbourhoodSampler(PIXELS, eps=1.0, k=1, seed=0).eps[0] == 1.0  # the whole range is allowed
    per_feature = np.full(6, 2 / 255)
    per_feature[4] = 4.0
    raises(error.InvalidArgumentError, "eps", NeighbourhoodSampler, PIXELS, eps=per_feature, k=2)


def test_eps_under_one_pixel_level_warns_that_nothing_moves() -> None:
    obs = np.array([[0, 100, 255], [7, 128, 250]], np.uint8)
    with pytest.warns(UserWarning, match="under one pixel level"):
        sampler = NeighbourhoodSampler(PIXELS, eps=0.5 / 255, k=20, seed=0)
    assert np.array_equal(sampler.sample(obs), np.broadcast_to(obs, (20, *obs.shape)))  # what the warning says
    import warnings

    with warnings.catch_warnings():
        warnings.simplefilter("error")
        NeighbourhoodSampler(PIXELS, eps=1 / 255, k=2, seed=0)  # one level moves: no warning
        NeighbourhoodSampler(PIXELS, eps=0.0, k=2, seed=0)  # eps 0 is a deliberate no-op


def test_eps_in_pixel_levels_is_rejected_by_attacks_on_uint8_victims() -> None:
    victim = pixel_victim()
    obs = np.full((1, 2, 3), 100, np.uint8)
    raises(error.InvalidArgumentError, "eps", PGD(3, steps=2, seed=0).perturb, victim, obs, match="3/255, not 3")
    env = gym.wrappers.TransformObservation(
        gym.make("CartPole-v1"), lambda o: np.full((2, 3), 100, np.uint8), PIXELS
    )
    raises(error.InvalidArgumentError, "eps", ObservationAttack, env, victim, RandomAttack(3, seed=0), seed=0)
    z = PGD(3 / 255, steps=2, seed=0).perturb(victim, obs)
    assert z.dtype == np.uint8 and np.abs(z.astype(int) - 100).max() <= 3
    # A float victim keeps eps in its own units: eps = 3 is a legitimate radius there.
    wide = float_victim(spaces.Box(-10.0, 10.0, (4,), np.float32))
    assert np.abs(RandomAttack(3, seed=0).perturb(wide, np.zeros((1, 4), np.float32))).max() <= 3


# -- Dict/Tuple spaces mixing uint8 and float parts -----------------------------------------


def test_a_mixed_tuple_perturbs_each_part_in_its_own_unit() -> None:
    sampler = NeighbourhoodSampler(MIXED, eps=3 / 255, k=200, seed=0)
    obs = (np.array([0.5, -1.0], np.float32), np.array([0, 100, 255], np.uint8))
    out = sampler.sample(obs)
    assert out.shape == (200, 5)
    floats, pixels = out[:, :2].astype(np.float64), out[:, 2:].astype(np.float64)
    assert np.all(np.abs(floats - obs[0]) <= 3 / 255 + 1e-7) and np.all(floats >= -1.0) and np.all(floats <= 1.0)
    assert np.array_equal(pixels, np.round(pixels))  # whole levels
    assert np.all(np.abs(pixels - obs[1]) <= 3) and np.abs(pixels - obs[1]).max() == 3  # levels, not raw eps
    assert np.all(pixels >= 0) and np.all(pixels <= 255)
    parts = sampler.unflatten(out)
    assert len(parts) == 200 and parts[0][0].dtype == np.float32 and parts[0][1].dtype == np.uint8
    assert np.array_equal(parts[7][1], out[7, 2:].astype(np.uint8))
    assert sampler.pixel_columns is not None and sampler.pixel_columns.tolist() == [2, 3, 4]
    # The flattened array form and a list of tuples take the same route.
    assert sampler.sample_flat(np.concatenate([obs[0], obs[1]]).astype(np.float32)[None]).shape == (1, 200, 5)
    assert sampler.sample([obs, obs]).shape == (2, 200, 5)


def test_a_mixed_dict_rejects_pixel_levels_and_fractional_pixels() -> None:
    space = spaces.Dict({"img": spaces.Box(0, 255, (2,), np.uint8), "vel": spaces.Box(-5.0, 5.0, (1,), np.float64)})
    raises(error.InvalidArgumentError, "eps", NeighbourhoodSampler, space, eps=3, k=2)
    # eps per feature: pixels in [0, 1] units, the float part in its own (here 3 is fine).
    sampler = NeighbourhoodSampler(space, eps=np.array([2 / 255, 2 / 255, 3.0]), k=20, seed=0)
    out = sampler.sample({"img": np.array([10, 20], np.uint8), "vel": np.array([0.0])})
    assert np.all(np.abs(out[:, :2] - [10, 20]) <= 2) and np.abs(out[:, 2]).max() > 1.0
    raises(error.DtypeError, "obs", sampler.sample, {"img": np.array([10.5, 20.0]), "vel": np.array([0.0])})
    raises(error.InvalidArgumentError, "obs", sampler.sample, np.array([10.5, 20.0, 0.0]))


def test_dict_and_tuple_parts_of_unsupported_dtypes_are_refused() -> None:
    space = spaces.Tuple((spaces.Box(-1, 1, (2,), np.float32), spaces.Box(0, 10, (2,), np.int64)))
    raises(error.SpaceNotSupportedError, "observation_space", NeighbourhoodSampler, space, eps=0.1, match=r"part \[1\].*int64")
    raises(error.SpaceNotSupportedError, "observation_space", NeighbourhoodSampler, spaces.Tuple((spaces.Discrete(3),)), eps=0.1)


# -- Dict/Tuple observations that do not match their space ----------------------------------


def test_a_dict_observation_missing_a_key_names_it_and_the_keys() -> None:
    space = spaces.Dict({"a": spaces.Box(-1, 1, (2,)), "b": spaces.Box(-1, 1, (1,))})
    sampler = NeighbourhoodSampler(space, eps=0.1, k=2, seed=0)
    err = raises(error.ShapeError, "obs", sampler.sample, {"a": np.zeros(2, np.float32)})
    assert "'b'" in str(err) and "['a', 'b']" in str(err)
    raises(error.ShapeError, "obs", sampler.sample, {"a": np.zeros(2), "b": np.zeros(1), "c": 1.0}, match="unknown")
    raises(error.ShapeError, "obs", sampler.sample, [{"a": np.zeros(2), "b": np.zeros(1)}, {"a": np.zeros(2)}], match=r"obs\[1\]")
    raises(error.ShapeError, "obs", sampler.sample, {"a": np.zeros(3), "b": np.zeros(1)}, match=r"\['a'\].*\(3,\)")
    assert sampler.sample({"a": np.zeros(2), "b": np.zeros(1)}).shape == (2, 3)


def test_a_tuple_observation_of_the_wrong_length_is_a_shape_error() -> None:
    sampler = NeighbourhoodSampler(MIXED, eps=0.01, k=2, seed=0)
    raises(error.ShapeError, "obs", sampler.sample, (np.zeros(2, np.float32),), match="2 parts")
    raises(error.ShapeError, "obs", sampler.sample, [np.zeros(2, np.float32), np.zeros(3, np.uint8)], match="tuple of its parts")
    nested = spaces.Dict({"x": spaces.Tuple((spaces.Box(-1, 1, (1,)), spaces.Box(-1, 1, (1,))))})
    inner = NeighbourhoodSampler(nested, eps=0.1, k=1, seed=0)
    raises(error.ShapeError, "obs", inner.sample, {"x": (np.zeros(1),)}, match=r"obs\['x'\]")


# -- thresholds outside their quantity's range ----------------------------------------------


def _cartpole_victim() -> TorchVictim:
    env = gym.make("CartPole-v1")
    torch.manual_seed(0)
    return TorchVictim(torch.nn.Linear(4, 2), env.observation_space, env.action_space, kind="logits")  # type: ignore[arg-type]


@pytest.mark.parametrize("beta", [2.0, 1.0001, -0.1, float("inf"), float("nan")])
def test_timed_attack_beta_outside_the_discrete_preference_range_is_rejected(beta: float) -> None:
    err = raises(error.InvalidArgumentError, "beta", TimedAttack, gym.make("CartPole-v1"), _cartpole_victim(), PGD(0.05, steps=2), beta=beta)
    assert "[0" in str(err)


def test_timed_attack_beta_inside_the_range_attacks() -> None:
    env = TimedAttack(gym.make("CartPole-v1"), _cartpole_victim(), PGD(0.05, steps=2), beta=0.0, seed=0)
    _, info = env.reset(seed=0)
    assert info["attack"]["attacked"] and 0.0 <= info["attack"]["preference"] <= 1.0
    assert TimedAttack(gym.make("CartPole-v1"), _cartpole_victim(), PGD(0.05, steps=2), beta=1.0, seed=0).beta == 1.0


# -- huge integers: a typed error, not a bare OverflowError -----------------------------------


@pytest.mark.parametrize("huge", HUGE)
def test_huge_counts_are_invalid_arguments(huge: int) -> None:
    box = spaces.Box(-1, 1, (3,), np.float32)
    raises(error.InvalidArgumentError, "k", NeighbourhoodSampler, box, eps=0.1, k=huge)
    raises(error.InvalidArgumentError, "t_adv", Every, huge)
    raises(error.InvalidArgumentError, "offset", Every, 2, offset=huge)
    raises(error.InvalidArgumentError, "steps", PGD, 0.1, steps=huge)
    raises(error.InvalidArgumentError, "steps", MAD, 0.1, steps=huge)
    raises(error.InvalidArgumentError, "k", AdversaryMap, 0.1, k=huge)
    raises(error.InvalidArgumentError, "director_steps", AdversaryMap, 0.1, "director", director_steps=huge)
    raises(error.InvalidArgumentError, "steps", Every(2).mask, np.array([huge], dtype=object), np.array([0]))
    victim = _cartpole_victim()
    raises(error.InvalidArgumentError, "window", TimedAttack, gym.make("CartPole-v1"), victim, PGD(0.05), fraction=0.5, window=huge)
    raises(error.InvalidArgumentError, "candidates", TimedAttack, gym.make("CartPole-v1"), victim, PGD(0.05), beta=0.5, candidates=huge)
    raises(error.InvalidArgumentError, "max_sequences", CriticalPoint, gym.make("CartPole-v1"), victim, PGD(0.05), max_sequences=huge)
    raises(error.InvalidArgumentError, "m", CriticalPoint, gym.make("CartPole-v1"), victim, PGD(0.05), m=huge)


def test_counts_reject_bools_floats_and_values_below_their_minimum() -> None:
    box = spaces.Box(-1, 1, (3,), np.float32)
    for k in (0, -1, True, 2.0, "3", None):
        raises(error.InvalidArgumentError, "k", NeighbourhoodSampler, box, eps=0.1, k=k)
    assert NeighbourhoodSampler(box, eps=0.1, k=np.int64(3)).k == 3
    raises(error.InvalidArgumentError, "p", Bernoulli, 1.5)
    raises(error.InvalidArgumentError, "p", Bernoulli, True)
    assert Every(np.uint8(3)).t_adv == 3 and Every(1, offset=0).offset == 0


# -- sizes that could never be allocated -------------------------------------------------------


def test_a_neighbourhood_larger_than_memory_fails_before_allocating() -> None:
    image = spaces.Box(0, 255, (4, 84, 84), np.uint8)
    err = raises(error.InvalidArgumentError, "k", NeighbourhoodSampler, image, eps=3 / 255, k=10**9)
    assert "GiB" in str(err)
    sampler = NeighbourhoodSampler(spaces.Box(-1, 1, (1000,), np.float32), eps=0.1, k=10**6, seed=0)  # 4 GB per observation
    raises(error.InvalidArgumentError, "k", sampler.sample, np.zeros((10**4, 1000), np.float32), match="GiB")
    raises(error.InvalidArgumentError, "k", sampler.sample_flat, np.zeros((10**4, 1000), np.float32))


def test_adversary_candidates_larger_than_memory_fail_before_allocating() -> None:
    space = spaces.Box(-1.0, 1.0, (1000,), np.float32)
    victim = float_victim(space)
    adversary = AdversaryMap(0.1, "neighbourhood", k=10**6, seed=0)
    raises(error.InvalidArgumentError, "k", adversary.candidates, victim, np.zeros((10**4, 1000), np.float32))


# -- the sampler's kernel -------------------------------------------------------------------


def test_the_sampler_kernel_is_public_and_read_only() -> None:
    sampler = NeighbourhoodSampler(spaces.Box(-1, 1, (3,), np.float32), eps=0.1, k=4, seed=5)
    assert isinstance(sampler.kernel, _core.NeighbourhoodKernel) and sampler.kernel is sampler._kernel
    assert sampler.kernel.k == 4
    with pytest.raises(AttributeError):
        sampler.kernel = None  # type: ignore[misc, assignment]
    obs = np.zeros((2, 3), np.float32)
    direct = sampler.kernel.sample(obs)
    sampler.reseed(5)
    assert np.array_equal(direct, sampler.sample(obs))


# -- copies and pickles of bound attacks -------------------------------------------------------


ATTACKS = {
    "pgd": lambda: PGD(0.1, steps=3, seed=11),
    "fgsm": lambda: FGSM(0.1, seed=11),
    "mad": lambda: MAD(0.1, steps=3, seed=11),
    "random": lambda: RandomAttack(0.1, seed=11),
}


@pytest.mark.parametrize("name", sorted(ATTACKS))
@pytest.mark.parametrize("how", ["deepcopy", "pickle"])
def test_bound_attacks_copy_and_pickle_with_the_same_perturbations(name: str, how: str) -> None:
    victim = float_victim()
    obs = np.random.default_rng(0).uniform(-0.9, 0.9, (5, 4)).astype(np.float32)
    attack = ATTACKS[name]()
    first = attack.perturb(victim, obs)  # binds the attack (kernel, samplers) to the victim
    pair = (attack, victim)
    twin, twin_victim = copy.deepcopy(pair) if how == "deepcopy" else pickle.loads(pickle.dumps(pair))
    # A copy's streams restart from the seed: its first perturbation is the original's first.
    np.testing.assert_array_equal(twin.perturb(twin_victim, obs), first)
    # After the same reseed, original and copy agree step for step.
    attack.reseed(42)
    twin.reseed(42)
    for _ in range(2):
        np.testing.assert_array_equal(attack.perturb(victim, obs), twin.perturb(twin_victim, obs))
    assert np.all(np.abs(first - obs) <= 0.1 + 1e-6)


def test_a_wrapper_with_a_bound_attack_deep_copies() -> None:
    env = ObservationAttack(gym.make("CartPole-v1"), _cartpole_victim(), PGD(0.05, steps=2, seed=0), seed=3)
    env.reset(seed=1)
    twin = copy.deepcopy(env)
    a, info_a = env.reset(seed=9)
    b, info_b = twin.reset(seed=9)
    assert info_a["attack"]["attacked"] and info_b["attack"]["attacked"]
    np.testing.assert_array_equal(a, b)
    assert not np.array_equal(a, info_a["clean_obs"])  # the copy's attack perturbs, and exactly as the original's


def test_a_sampler_copies_and_pickles_with_the_same_samples() -> None:
    sampler = NeighbourhoodSampler(MIXED, eps=2 / 255, k=3, seed=8)
    obs = (np.zeros(2, np.float32), np.array([5, 6, 7], np.uint8))
    first = sampler.sample(obs)
    for twin in (copy.deepcopy(sampler), pickle.loads(pickle.dumps(sampler))):
        np.testing.assert_array_equal(twin.sample(obs), first)
        assert twin.kernel is not sampler.kernel


# -- the shared validators behind the old names -------------------------------------------------


def test_the_old_validator_names_are_the_shared_ones() -> None:
    from rad_wrappers.attacks.base import check_positive_int, check_radius

    assert check_radius is shared_check_radius
    assert check_positive_int(0, "seed", 0) == 0
    raises(error.InvalidArgumentError, "episodes", check_positive_int, True, "episodes")
    raises(error.InvalidArgumentError, "episodes", check_positive_int, 2**64, "episodes")


# -- memory layouts (the Python side hands the core C-ordered rows) -----------------------------


def test_every_layout_of_a_batch_samples_around_its_own_rows() -> None:
    box = spaces.Box(-10.0, 10.0, (3, 4), np.float32)
    sampler = NeighbourhoodSampler(box, eps=0.01, k=3, seed=0)
    base = np.random.default_rng(1).uniform(-5, 5, (6, 3, 4)).astype(np.float32)
    views = {
        "fortran": np.asfortranarray(base),
        "transposed": np.ascontiguousarray(base.transpose(0, 2, 1)).transpose(0, 2, 1),
        "reversed": np.ascontiguousarray(base[::-1])[::-1],
        "strided": np.repeat(base, 2, axis=0)[::2],
    }
    for name, view in views.items():
        np.testing.assert_array_equal(view, base)
        out = sampler.sample(view)
        assert np.abs(out - base[:, None]).max() <= 0.01 + 1e-6, name
        one = sampler.sample(view[2].T.copy().T)  # a transposed single observation
        assert np.abs(one - base[2]).max() <= 0.01 + 1e-6, name
    target = np.asfortranarray(np.zeros((6, 3, 3, 4), np.float32))
    result = sampler.sample(base, out=target)
    assert result is target and np.abs(target - base[:, None]).max() <= 0.01 + 1e-6
    raises(error.ShapeError, "out", sampler.sample, base, out=np.zeros((6, 3, 3, 4), np.float32)[..., ::-1][..., :2])
