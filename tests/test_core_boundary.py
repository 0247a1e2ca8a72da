"""The boundary of the Rust extension ``rad_wrappers._core`` (issue 10).

- One error model: each core error variant reaches Python as its ``rad_wrappers.error`` class
  (looked up once, when ``_core`` is initialised), a Rust panic or a poisoned lock as
  ``InternalError``, never pyo3's ``PanicException`` (a ``BaseException``).
- Any memory layout: Fortran order, transposed and negative-stride inputs and ``out=`` buffers
  give the samples of the C-order call with the same seed, inside the ball of their observation.
- Sizes before allocating: requests past ``MAX_ELEMENTS`` and ints too large for 64 bits raise
  ``InvalidArgumentError`` naming the argument (not an abort, a ``PanicException`` or a bare
  ``OverflowError``).
- One regret route: the observed reward joins the minimum; ``ccer_step_one`` is ``ccer_step`` on
  a batch of one.
- A walk over every public function and method with bad arguments: only ``Exception``s leave.
"""

from __future__ import annotations

import inspect
from collections.abc import Callable
from typing import Any

import numpy as np
import pytest

from rad_wrappers import _core, error

# --- one error model ----------------------------------------------------------------------


@pytest.mark.parametrize(
    ("kind", "cls", "arg"),
    [
        ("invalid", error.InvalidArgumentError, "k"),
        ("shape", error.ShapeError, "obs"),
        ("unknown_choice", error.UnknownChoiceError, "norm"),
        ("out_of_bounds", error.ObservationOutOfBoundsError, "obs"),
        ("dtype", error.DtypeError, "obs"),
        ("internal", error.InternalError, None),
        ("panic", error.InternalError, None),
        ("poisoned_lock", error.InternalError, None),
    ],
)
def test_every_core_error_variant_has_its_class(kind: str, cls: type, arg: str | None) -> None:
    with pytest.raises(cls) as info:
        _core._raise_for_test(kind)
    assert type(info.value) is cls
    assert info.value.arg == arg
    if arg is not None:
        assert arg in str(info.value)
    if cls is error.InternalError:
        assert "please report" in str(info.value)
    if kind == "poisoned_lock":
        assert "poisoned" in str(info.value)


def test_the_variants_arise_from_real_calls() -> None:
    with pytest.raises(error.InvalidArgumentError) as info:
        _core.NeighbourhoodKernel([0.1], [-1.0], [1.0], 0, "linf", "uniform", False, 0)
    assert info.value.arg == "k"
    with pytest.raises(error.UnknownChoiceError) as info:
        _core.NeighbourhoodKernel([0.1], [-1.0], [1.0], 3, "l1", "uniform", False, 0)
    assert info.value.arg == "norm"
    kernel = _core.NeighbourhoodKernel([0.1], [-1.0, -1.0], [1.0, 1.0], 3, "linf", "uniform", False, 0)
    with pytest.raises(error.ShapeError) as info:
        kernel.sample(np.zeros((2, 3)))
    assert info.value.arg == "obs"
    with pytest.raises(error.ObservationOutOfBoundsError) as info:
        kernel.sample(np.array([[0.0, 2.0]]))
    assert info.value.arg == "obs" and "feature 1" in str(info.value)
    # A wrong dtype is a DtypeError from Rust as it is from Python (was InvalidArgumentError).
    for bad in (np.zeros((2, 2), dtype=np.int32), [[0.0, 0.0]], "obs"):
        with pytest.raises(error.DtypeError) as info:
            kernel.sample(bad)
        assert info.value.arg == "obs" and "float32, float64 or uint8" in str(info.value)
    with pytest.raises(error.DtypeError) as info:
        _core.ccer_regret(np.zeros(2, dtype=np.float32), np.zeros((2, 3)))
    assert info.value.arg == "reward"
    with pytest.raises(error.UnsupportedConfigError):
        _core.HighwaySim("no-such-env-v0")
    # An infinite observation has no neighbourhood, even in an unbounded space.
    open_kernel = _core.NeighbourhoodKernel([0.1], [-np.inf], [np.inf], 3, "linf", "uniform", False, 0)
    for dtype in (np.float32, np.float64):
        with pytest.raises(error.InvalidArgumentError) as info:
            open_kernel.sample(np.array([[np.inf]], dtype=dtype))
        assert info.value.arg == "obs" and "inf" in str(info.value)


def test_classes_are_looked_up_once_at_init(monkeypatch: pytest.MonkeyPatch) -> None:
    """Replacing a class in rad_wrappers.error after import changes nothing: `_core` holds the
    class objects it imported at init, it does not look names up at each error."""

    class Impostor(Exception):
        pass

    monkeypatch.setattr(error, "ShapeError", Impostor)
    monkeypatch.setattr(error, "InternalError", Impostor)
    with pytest.raises(Exception) as info:
        _core._raise_for_test("shape")
    assert type(info.value).__name__ == "ShapeError" and not isinstance(info.value, Impostor)
    with pytest.raises(Exception) as info:
        _core._raise_for_test("panic")
    assert type(info.value).__name__ == "InternalError" and not isinstance(info.value, Impostor)


# --- any memory layout --------------------------------------------------------------------

EPS = 0.05


def _kernel(shape: tuple[int, ...], dtype: str = "float32", k: int = 4, seed: int = 7) -> _core.NeighbourhoodKernel:
    d = int(np.prod(shape))
    return _core.NeighbourhoodKernel([EPS], [-1.0] * d, [1.0] * d, k, "linf", "uniform", False, seed, obs_shape=list(shape), dtype=dtype)


def _inside(samples: np.ndarray, obs: np.ndarray, batch: bool) -> None:
    centre = obs[:, None] if batch else obs[None]
    assert np.all(np.abs(samples.astype(np.float64) - centre.astype(np.float64)) <= EPS + 1e-6)


def test_fortran_order_batch_gives_the_c_order_samples() -> None:
    obs = np.random.default_rng(0).uniform(-0.9, 0.9, size=(5, 3, 4)).astype(np.float32)
    want = _kernel((3, 4)).sample_shaped(obs)
    fortran = np.asfortranarray(obs)
    assert not fortran.flags.c_contiguous
    got = _kernel((3, 4)).sample_shaped(fortran)
    assert got is not None and want is not None
    np.testing.assert_array_equal(got, want)
    _inside(got, obs, batch=True)


def test_fortran_order_out_buffer_gives_the_c_order_samples() -> None:
    obs = np.random.default_rng(1).uniform(-0.9, 0.9, size=(5, 3, 4)).astype(np.float32)
    want = _kernel((3, 4)).sample_shaped(obs)
    out = np.asfortranarray(np.zeros((5, 4, 3, 4), dtype=np.float32))
    got = _kernel((3, 4)).sample_shaped(obs, out)
    assert got is out
    np.testing.assert_array_equal(out, want)
    _inside(out, obs, batch=True)
    # A strided view as out: written through its strides, the rest of the base untouched.
    base = np.full((5, 8, 3, 4), 9.0, dtype=np.float32)
    got = _kernel((3, 4)).sample_shaped(obs, base[:, ::2])
    np.testing.assert_array_equal(base[:, ::2], want)
    assert np.all(base[:, 1::2] == 9.0)


def test_transposed_observation_gives_the_samples_of_its_copy() -> None:
    a = np.random.default_rng(2).uniform(-0.9, 0.9, size=(4, 3)).astype(np.float32)
    obs = a.T  # (3, 4), column-major memory
    assert not obs.flags.c_contiguous
    want = _kernel((3, 4)).sample_shaped(np.ascontiguousarray(obs))
    got = _kernel((3, 4)).sample_shaped(obs)
    np.testing.assert_array_equal(got, want)
    _inside(got, obs, batch=False)
    # The 2-D entry point too: the transposed (3, 4) view as a batch of three rows.
    flat_want = _kernel((4,)).sample(np.ascontiguousarray(obs))
    np.testing.assert_array_equal(_kernel((4,)).sample(obs), flat_want)
    _inside(flat_want, obs, batch=True)


def test_negative_strides_give_the_samples_of_their_copy() -> None:
    obs = np.random.default_rng(3).uniform(-0.9, 0.9, size=(6, 5)).astype(np.float64)
    view = obs[::-1, ::-2]
    want = _kernel((3,), "float64").sample(np.ascontiguousarray(view))
    got = _kernel((3,), "float64").sample(view)
    np.testing.assert_array_equal(got, want)
    _inside(got, view, batch=True)
    shaped = _kernel((3,), "float64").sample_shaped(view)
    np.testing.assert_array_equal(shaped, want)


def test_the_public_sampler_honours_every_layout() -> None:
    from gymnasium import spaces

    import rad_wrappers as rw

    space = spaces.Box(-1.0, 1.0, shape=(2, 3), dtype=np.float32)
    obs = np.random.default_rng(4).uniform(-0.9, 0.9, size=(4, 2, 3)).astype(np.float32)
    want = rw.NeighbourhoodSampler(space, eps=EPS, k=3, seed=5).sample(obs)
    for layout in (np.asfortranarray(obs), obs[::-1][::-1], np.ascontiguousarray(obs.transpose(0, 2, 1)).transpose(0, 2, 1)):
        got = rw.NeighbourhoodSampler(space, eps=EPS, k=3, seed=5).sample(layout)
        np.testing.assert_array_equal(got, want)
    buf = np.asfortranarray(np.empty((4, 3, 2, 3), dtype=np.float32))
    rw.NeighbourhoodSampler(space, eps=EPS, k=3, seed=5).sample(obs, out=buf)
    np.testing.assert_array_equal(buf, want)


def test_bad_out_buffers_get_typed_errors() -> None:
    obs = np.zeros((2, 3), dtype=np.float32)
    kernel = _kernel((3,))
    with pytest.raises(error.ShapeError) as info:
        kernel.sample_shaped(obs, np.zeros((2, 4, 4), dtype=np.float32))
    assert info.value.arg == "out"
    with pytest.raises(error.DtypeError) as info:
        kernel.sample_shaped(obs, np.zeros((2, 4, 3), dtype=np.float64))
    assert info.value.arg == "out"
    frozen = np.zeros((2, 4, 3), dtype=np.float32)
    frozen.flags.writeable = False
    with pytest.raises(error.InvalidArgumentError) as info:
        kernel.sample_shaped(obs, frozen)
    assert info.value.arg == "out"


def _hopper() -> _core.LocomotionRewardKernel:
    return _core.LocomotionRewardKernel(
        "hopper", skipped_qpos=1, nq=6, nv=6, contact_forces=0, action_dim=3,
        forward_reward_weight=1.0, ctrl_cost_weight=1e-3, healthy_reward=1.0,
        healthy_z_range=(0.7, float("inf")), healthy_angle_range=(-0.2, 0.2),
        healthy_state_range=(-100.0, 100.0), contact_cost_weight=0.0, contact_force_range=(-1.0, 1.0),
    )  # fmt: skip


def _hopper_sampler(seed: int = 3) -> _core.NeighbourhoodKernel:
    return _core.NeighbourhoodKernel([0.05], [-10.0] * 11, [10.0] * 11, 6, "linf", "uniform", False, seed)


def _hopper_obs(n: int) -> np.ndarray:
    obs = np.random.default_rng(5).uniform(-0.5, 0.5, size=(n, 11))
    obs[:, 0] = 1.25
    return obs


def test_oracles_and_regret_honour_every_layout() -> None:
    oracle = _hopper()
    obs = _hopper_obs(4)
    acts = np.random.default_rng(6).uniform(-1, 1, size=(4, 3))
    want = oracle.rewards(obs, acts)
    np.testing.assert_array_equal(oracle.rewards(np.asfortranarray(obs), np.asfortranarray(acts)), want)
    np.testing.assert_array_equal(oracle.rewards(obs[::-1][::-1], acts[::-1][::-1]), want)
    terms = oracle.terms(np.asfortranarray(obs), acts)
    assert set(terms) == {"forward", "ctrl_cost", "healthy", "contact_cost"}
    step = _core.ccer_step(_hopper_sampler(), oracle, obs, acts)
    fortran = _core.ccer_step(_hopper_sampler(), oracle, np.asfortranarray(obs), np.asfortranarray(acts))
    for a, b in zip(step, fortran):
        np.testing.assert_array_equal(a, b)
    nb = np.random.default_rng(7).normal(size=(3, 5))
    r = np.array([0.1, -0.2, 0.3])
    want_r = _core.ccer_regret(r, nb)
    for a, b in zip(want_r, _core.ccer_regret(r[::-1][::-1], np.asfortranarray(nb))):
        np.testing.assert_array_equal(a, b)


def test_attack_kernel_and_rounding_honour_every_layout() -> None:
    rng = np.random.default_rng(8)
    centre = rng.uniform(-0.5, 0.5, size=(3, 4))
    point = rng.uniform(-2, 2, size=(3, 4))
    kernel = _core.AttackKernel([0.1], [-1.0] * 4, [1.0] * 4, "linf", 1.0, 0)
    want = kernel.project(centre, point)
    np.testing.assert_array_equal(kernel.project(np.asfortranarray(centre), point[::-1][::-1]), want)
    assert np.all(np.abs(want - centre) <= 0.1 + 1e-12)
    c32 = centre.astype(np.float32)
    want = _core.round_toward(c32, point, [-1.0] * 4, [1.0] * 4)
    np.testing.assert_array_equal(_core.round_toward(np.asfortranarray(c32), np.asfortranarray(point), [-1.0] * 4, [1.0] * 4), want)


# --- one regret route ---------------------------------------------------------------------


def test_the_observed_reward_joins_the_minimum() -> None:
    regret, low = _core.ccer_regret(np.array([0.0, 1.0]), np.array([[1.0, 2.0], [-1.0, 3.0]]))
    np.testing.assert_array_equal(low, [0.0, -1.0])
    np.testing.assert_array_equal(regret, [0.0, 2.0])
    regret, _ = _core.ccer_regret(np.array([-np.inf]), np.array([[-np.inf]]))
    assert regret[0] == 0.0
    with pytest.raises(error.InvalidArgumentError) as info:
        _core.ccer_regret(np.array([np.nan]), np.array([[0.0]]))
    assert info.value.arg == "reward"


def test_ccer_step_one_is_ccer_step_on_a_batch_of_one() -> None:
    oracle = _hopper()
    obs = _hopper_obs(1)
    act = np.array([0.2, -0.1, 0.4])
    batch = _core.ccer_step(_hopper_sampler(), oracle, obs, act[None], np.array([0.5]))
    one = _core.ccer_step_one(_hopper_sampler(), oracle, obs[0], act, 0.5)
    assert one == (batch[0][0], batch[1][0], batch[2][0])
    assert one[0] >= 0.0
    # The observation in any layout and shape: a Fortran-order 2-D view of the same values.
    as_grid = np.asfortranarray(obs.reshape(1, 11))
    assert _core.ccer_step_one(_hopper_sampler(), oracle, as_grid, act, 0.5) == one
    batch_none = _core.ccer_step(_hopper_sampler(), oracle, obs, act[None])
    assert _core.ccer_step_one(_hopper_sampler(), oracle, obs[0], act) == (batch_none[0][0], batch_none[1][0], batch_none[2][0])


# --- sizes before allocating --------------------------------------------------------------


@pytest.mark.parametrize("k", [10**9, 2**62, 2**64 - 1])
def test_huge_k_is_refused_before_allocating(k: int) -> None:
    with pytest.raises(error.InvalidArgumentError) as info:
        _core.NeighbourhoodKernel([0.1], [-1.0] * 11, [1.0] * 11, k, "linf", "uniform", False, 0)
    assert info.value.arg == "k"
    assert "exceeds the limit" in str(info.value) and "GB" in str(info.value) or "k" in str(info.value)


def test_a_batch_past_the_limit_names_k_and_the_size() -> None:
    kernel = _core.NeighbourhoodKernel([0.1], [-1.0], [1.0], 2**30, "linf", "uniform", False, 0)
    with pytest.raises(error.InvalidArgumentError) as info:
        kernel.sample(np.zeros((4, 1)))
    msg = str(info.value)
    assert info.value.arg == "k" and "k * N * D" in msg and "4.29e9" in msg and "GB" in msg


@pytest.mark.parametrize("k", [2**64, 10**30, -1, 2.5, float("nan"), True])
def test_ints_outside_64_bits_name_the_argument(k: Any) -> None:
    with pytest.raises(error.InvalidArgumentError) as info:
        _core.NeighbourhoodKernel([0.1], [-1.0], [1.0], k, "linf", "uniform", False, 0)
    assert info.value.arg == "k"


def test_schedule_and_critical_sizes() -> None:
    with pytest.raises(error.InvalidArgumentError) as info:
        _core.every_mask([0, 1], [0, 0], 10**30)
    assert info.value.arg == "t_adv"
    with pytest.raises(error.InvalidArgumentError) as info:
        _core.every_mask([0, -1], [0, 0], 2)
    assert info.value.arg == "steps" and "entry 1" in str(info.value)
    with pytest.raises(error.InvalidArgumentError) as info:
        _core.bernoulli_mask([0], [0], 0.5, 2**64)
    assert info.value.arg == "seed"
    # CriticalPoint's core with m = 40, n = 40, max_sequences = 10**9 (was a 54 GB abort).
    with pytest.raises(error.InvalidArgumentError) as info:
        _core.forced_sequences(40, 40, 10**9, 0, 0)
    assert info.value.arg == "max_sequences"
    with pytest.raises(error.InvalidArgumentError) as info:
        _core.forced_box_sequences([0.0] * 3, [1.0] * 3, 2**40, 2**30, 0, 0)
    assert info.value.arg == "max_sequences"
    with pytest.raises(error.InvalidArgumentError) as info:
        _core.poisson_level_weights(2**64)
    assert info.value.arg == "k"
    with pytest.raises(error.InvalidArgumentError) as info:
        _core.NumpyGenerator(0).random(10**12)
    assert info.value.arg == "n"
    # A population size allocates nothing: it is not limited.
    assert _core.NumpyGenerator(0).choice_index(2**40, 3).shape == (3,)
    with pytest.raises(error.InvalidArgumentError) as info:
        _core.HighwayVecSim("highway-fast-v0", None, 10**9)
    assert info.value.arg == "num_envs"
    # Config counts size the twin's scene: refused past its cap, not allocated.
    for cfg in ({"vehicles_count": 10**9}, {"vehicles_count": 2**70}, {"lanes_count": 10**9}):
        with pytest.raises(error.UnsupportedConfigError) as cinfo:
            _core.HighwaySim("highway-fast-v0", cfg)
        assert cinfo.value.arg == next(iter(cfg))
    with pytest.raises(error.UnsupportedConfigError) as cinfo:
        _core.HighwaySim("highway-fast-v0", {"observation": {"type": "Kinematics", "vehicles_count": 10**9}})
    assert cinfo.value.arg == "observation.vehicles_count"
    assert _core.MAX_ELEMENTS == 2**31


# --- no PanicException leaves any function -------------------------------------------------


def _highway_kernel(**over: Any) -> _core.HighwayRewardKernel:
    kwargs: dict[str, Any] = dict(
        form="highway", features=["presence", "x", "y", "vx", "vy"],
        ranges=[("x", -100.0, 100.0), ("y", -100.0, 100.0), ("vx", -20.0, 20.0), ("vy", -20.0, 20.0)],
        vehicles=5, absolute=False,
        weights={"collision_reward": -1.0, "right_lane_reward": 0.1, "high_speed_reward": 0.4, "lane_change_reward": 0.0},
        speed_range=(20.0, 30.0), normalize=True, target_speeds=[20.0, 25.0, 30.0], frames=5, dt=0.2,
        tau_speed=0.6, tau_lateral=0.6, collision_frames=5, lanes=(3, 4.0),
        actions=[(-1, 0, True), (0, 0, False), (1, 0, True), (0, 1, False), (0, -1, False)],
        exits=[], ramp=None, vehicle_size=(5.0, 2.0),
    )  # fmt: skip
    kwargs.update(over)
    return _core.HighwayRewardKernel(**kwargs)


def _dmc_kernel_args() -> tuple[list[Any], dict[str, Any]]:
    """A walker-walk kernel's arguments: a two-body planar model on root slides and a hinge."""
    bodies = [(0, (0.0, 0.0, 0.0), (1.0, 0.0, 0.0, 0.0), (0.0, 0.0, 0.0), 0.0),
              (0, (0.0, 0.0, 1.3), (1.0, 0.0, 0.0, 0.0), (0.0, 0.0, 0.0), 10.0),
              (1, (0.0, 0.0, -0.3), (1.0, 0.0, 0.0, 0.0), (0.0, 0.0, -0.2), 4.0)]
    joints = [(1, 2, (0.0, 0.0, 1.0), (0.0, 0.0, 0.0), 0.0, 0, 0), (1, 2, (1.0, 0.0, 0.0), (0.0, 0.0, 0.0), 0.0, 1, 1),
              (1, 3, (0.0, 1.0, 0.0), (0.0, 0.0, 0.0), 0.0, 2, 2), (2, 3, (0.0, -1.0, 0.0), (0.0, 0.0, 0.0), 0.0, 3, 3)]
    fields = [("height", 0, 1), ("orientations", 1, 4), ("velocity", 5, 4)]
    return ["walker-walk"], dict(fields=fields, action_dim=2, bodies=bodies, joints=joints, torso=1, foot=None)  # fmt: skip


def _dmc() -> _core.DmcRewardKernel:
    args, kwargs = _dmc_kernel_args()
    return _core.DmcRewardKernel(*args, **kwargs)


def _valid_calls() -> dict[str, tuple[Callable[[], Any], list[Any], dict[str, Any]]]:
    """For each public callable of `_core`: how to get it (fresh each time), and a valid call."""
    obs3 = np.zeros((2, 3), dtype=np.float32)
    hw_obs = np.zeros((2, 25))
    hw_obs[:, 0] = 1.0
    sampler3 = lambda: _core.NeighbourhoodKernel([0.1], [-1.0] * 3, [1.0] * 3, 2, "linf", "uniform", False, 0, obs_shape=[3], dtype="float32")  # noqa: E731
    attack = lambda: _core.AttackKernel([0.1], [-1.0] * 3, [1.0] * 3, "linf", 1.0, 0)  # noqa: E731
    top = lambda: _core.TopFractionKernel(0.5, 10, 0)  # noqa: E731
    gen = lambda: _core.NumpyGenerator(0)  # noqa: E731
    sim = lambda: _core.HighwaySim("highway-fast-v0")  # noqa: E731
    vec = lambda: _core.HighwayVecSim("highway-fast-v0", None, 2)  # noqa: E731
    c = np.zeros((2, 3))
    hop_obs = _hopper_obs(2)
    return {
        "NeighbourhoodKernel": (lambda: _core.NeighbourhoodKernel, [[0.1], [-1.0] * 3, [1.0] * 3, 2, "linf", "uniform", False, 0], {"obs_shape": [3], "dtype": "float32"}),
        "NeighbourhoodKernel.sample": (lambda: sampler3().sample, [obs3], {}),
        "NeighbourhoodKernel.sample_shaped": (lambda: sampler3().sample_shaped, [obs3, np.zeros((2, 2, 3), dtype=np.float32)], {}),
        "NeighbourhoodKernel.reseed": (lambda: sampler3().reseed, [1], {}),
        "NeighbourhoodKernel.reseed_rows": (lambda: sampler3().reseed_rows, [[0, 1], [5, 6]], {}),
        "ccer_regret": (lambda: _core.ccer_regret, [np.zeros(2), np.zeros((2, 3))], {}),
        "ccer_step": (lambda: _core.ccer_step, [_hopper_sampler(), _hopper(), hop_obs, np.zeros((2, 3)), np.zeros(2)], {}),
        "ccer_step_one": (lambda: _core.ccer_step_one, [_hopper_sampler(), _hopper(), hop_obs[0], np.zeros(3), 0.0], {}),
        "LocomotionRewardKernel": (lambda: _core.LocomotionRewardKernel, ["hopper"], dict(
            skipped_qpos=1, nq=6, nv=6, contact_forces=0, action_dim=3, forward_reward_weight=1.0, ctrl_cost_weight=1e-3,
            healthy_reward=1.0, healthy_z_range=(0.7, 10.0), healthy_angle_range=(-0.2, 0.2), healthy_state_range=(-100.0, 100.0),
            contact_cost_weight=0.0, contact_force_range=(-1.0, 1.0))),  # fmt: skip
        "LocomotionRewardKernel.rewards": (lambda: _hopper().rewards, [hop_obs, np.zeros((2, 3))], {}),
        "LocomotionRewardKernel.terms": (lambda: _hopper().terms, [hop_obs, np.zeros((2, 3))], {}),
        "DmcRewardKernel": (lambda: _core.DmcRewardKernel, *_dmc_kernel_args()),
        "DmcRewardKernel.rewards": (lambda: _dmc().rewards, [np.ones((2, 9)), np.zeros((2, 2))], {}),
        "DmcRewardKernel.quantities": (lambda: _dmc().quantities, [np.ones((2, 9))], {}),
        "HighwayRewardKernel": (lambda: _highway_kernel, [], {"vehicles": 5, "frames": 5, "collision_frames": 5}),
        "HighwayRewardKernel.rewards": (lambda: _highway_kernel().rewards, [hw_obs, np.array([1, 1])], {}),
        "HighwayRewardKernel.terms": (lambda: _highway_kernel().terms, [hw_obs, np.array([1, 1])], {}),
        "AttackKernel": (lambda: _core.AttackKernel, [[0.1], [-1.0] * 3, [1.0] * 3, "linf", 1.0, 0], {}),
        "AttackKernel.project": (lambda: attack().project, [c, c], {}),
        "AttackKernel.step": (lambda: attack().step, [c, c, c, [0.01], 0.1], {}),
        "AttackKernel.reseed": (lambda: attack().reseed, [3], {}),
        "round_toward": (lambda: _core.round_toward, [obs3, c, [-1.0] * 3, [1.0] * 3], {}),
        "every_mask": (lambda: _core.every_mask, [[0, 1], [0, 0], 2, 1], {}),
        "bernoulli_mask": (lambda: _core.bernoulli_mask, [[0, 1], [0, 0], 0.5, 1], {}),
        "TopFractionKernel": (lambda: _core.TopFractionKernel, [0.5, 10, 0], {}),
        "TopFractionKernel.admit": (lambda: top().admit, [[0.1, 0.2]], {}),
        "TopFractionKernel.reseed": (lambda: top().reseed, [1], {}),
        "forced_sequences": (lambda: _core.forced_sequences, [3, 2, 4, 0, 0], {}),
        "forced_box_sequences": (lambda: _core.forced_box_sequences, [[0.0], [1.0], 2, 3, 0, 0], {}),
        "critical_choice": (lambda: _core.critical_choice, [[0.0, 1.0], 0.5], {}),
        "poisson_level_weights": (lambda: _core.poisson_level_weights, [3], {}),
        "NumpyGenerator": (lambda: _core.NumpyGenerator, [0], {}),
        "NumpyGenerator.random": (lambda: gen().random, [3], {}),
        "NumpyGenerator.uniform": (lambda: gen().uniform, [0.0, 1.0, 3], {}),
        "NumpyGenerator.integers": (lambda: gen().integers, [0, 5, 3], {}),
        "NumpyGenerator.choice_index": (lambda: gen().choice_index, [5, 3], {}),
        "NumpyGenerator.choice_no_replace": (lambda: gen().choice_no_replace, [5, 3], {}),
        "NumpyGenerator.standard_normal": (lambda: gen().standard_normal, [3], {}),
        "NumpyGenerator.normal": (lambda: gen().normal, [0.0, 1.0, 3], {}),
        "NumpyGenerator.shuffle": (lambda: gen().shuffle, [4], {}),
        "NumpyGenerator.set_state": (lambda: gen().set_state, [_core.NumpyGenerator(1).get_state()], {}),
        "HighwaySim": (lambda: _core.HighwaySim, ["highway-fast-v0", {"duration": 5}], {}),
        "HighwaySim.default_config": (lambda: _core.HighwaySim.default_config, ["highway-fast-v0"], {}),
        "HighwaySim.reset": (lambda: sim().reset, [1], {}),
        "HighwaySim.step": (lambda: sim().step, [1], {}),
        "HighwaySim.set_state": (lambda: sim().set_state, [_core.HighwaySim("highway-fast-v0").get_state()], {}),
        "HighwaySim.restore": (lambda: sim().restore, [_core.HighwaySim("highway-fast-v0").snapshot()], {}),
        "HighwayVecSim": (lambda: _core.HighwayVecSim, ["highway-fast-v0", None, 2, 1], {}),
        "HighwayVecSim.reset": (lambda: vec().reset, [[1, None]], {}),
        "HighwayVecSim.step": (lambda: vec().step, [np.array([1, 1])], {}),
        "HighwayVecSim.get_state": (lambda: vec().get_state, [1], {}),
        "HighwayVecSim.set_state": (lambda: vec().set_state, [0, _core.HighwaySim("highway-fast-v0").get_state()], {}),
        "HighwayVecSim.snapshot": (lambda: vec().snapshot, [1], {}),
        "HighwayScene": (lambda: _core.HighwayScene, [_core.HighwaySim("highway-fast-v0").snapshot()], {}),
        "HighwayScene.step_batch": (
            lambda: _core.HighwayScene(_core.HighwaySim("highway-fast-v0").snapshot()).step_batch,
            [np.zeros((2, 25), dtype=np.float32), np.array([1, 3], dtype=np.int64)],
            {"threads": 2},
        ),
    }


def _bad_values() -> list[Any]:
    f = np.asfortranarray(np.ones((3, 4)))
    return [
        None, True, -1, 0, 2**62, 2**64, 10**30, -(10**30), float("nan"), float("inf"), -float("inf"), "x", b"x",
        [], [float("nan")], [2**64], [[1.0]], {}, {"x": 1}, object(),
        np.zeros(0), np.zeros((0, 0)), np.zeros((0, 3)), np.zeros((0, 3), dtype=np.float32), np.zeros((3, 0)),
        f, f[::-1, ::-2], np.ones((2, 3), dtype=np.int32), np.ones((2, 3, 4), dtype=np.float32)[..., ::-1],
        np.full((2, 3), np.nan), np.full((2, 3), np.inf, dtype=np.float32), np.array(2.0), np.ones((2, 3), dtype=">f8"),
        np.uint64(2**64 - 1), np.int64(-5), np.float32(np.nan),
    ]  # fmt: skip


def _is_panic(e: BaseException) -> bool:
    return type(e).__name__ == "PanicException" or not isinstance(e, Exception)


def test_every_public_callable_is_covered() -> None:
    """The walk below covers every public function, class and method of `_core`."""
    names = set()
    for name, obj in vars(_core).items():
        if name.startswith("_") or not callable(obj):
            continue
        names.add(name)
        if inspect.isclass(obj):
            for attr, member in vars(obj).items():
                if not attr.startswith("_") and callable(member) and not isinstance(member, property):
                    names.add(f"{name}.{attr}")
    # Methods without arguments are called plainly in the walk; the rest need a valid call.
    no_args = {
        "TopFractionKernel.clear", "NumpyGenerator.get_state", "HighwaySim.env_ids", "HighwaySim.observe",
        "HighwaySim.get_state", "HighwaySim.snapshot",
    }  # fmt: skip
    # Made only by HighwaySim.snapshot(): calling the class is a TypeError, not a panic.
    not_constructible = {"HighwaySnapshot"}
    with pytest.raises(TypeError):
        _core.HighwaySnapshot()
    missing = names - set(_valid_calls()) - no_args - not_constructible
    assert not missing, f"no valid call recorded for {sorted(missing)}"


@pytest.mark.filterwarnings("ignore::RuntimeWarning")
def test_no_panic_exception_leaves_any_function() -> None:
    calls = _valid_calls()
    bad = _bad_values()
    tried = 0
    for name, (get, args, kwargs) in calls.items():
        # The valid call itself succeeds: the walk starts from a working call.
        get()(*args, **kwargs)
        slots = [("pos", i) for i in range(len(args))] + [("kw", k) for k in kwargs]
        for kind, key in slots:
            for value in bad:
                a, kw = list(args), dict(kwargs)
                if kind == "pos":
                    a[key] = value  # type: ignore[index]
                else:
                    kw[key] = value  # type: ignore[index]
                tried += 1
                try:
                    get()(*a, **kw)
                except BaseException as e:  # noqa: BLE001 - the point is to see every exception
                    where = f"{name} with {kind} {key} = {value!r}: {type(e).__name__}: {e}"
                    assert not _is_panic(e), where
                    # Ints too large for 64 bits are typed errors naming the argument, not bare OverflowErrors.
                    assert type(e) is not OverflowError, where
    # Methods of no arguments, and every getter, on fresh objects.
    objects = [
        _core.NeighbourhoodKernel([0.1], [-1.0], [1.0], 2, "linf", "uniform", False, 0), _core.TopFractionKernel(0.5, 10, 0),
        _core.NumpyGenerator(0), _core.HighwaySim("highway-fast-v0"), _core.HighwayVecSim("highway-fast-v0", None, 2),
        _hopper(), _highway_kernel(), _dmc(), _core.AttackKernel([0.1], [-1.0], [1.0], "linf", 1.0, 0),
    ]  # fmt: skip
    for obj in objects:
        for attr in dir(type(obj)):
            if attr.startswith("_"):
                continue
            try:
                member = getattr(obj, attr)
                if callable(member) and not inspect.signature(member).parameters:
                    member()
            except (ValueError, TypeError) as e:
                if isinstance(e, ValueError) and "signature" in str(e):
                    continue
                raise
    assert tried > 1000
