"""rad_wrappers.regret: the wrappers' numbers without a wrapper, numpy in numpy out, torch in torch out."""

from __future__ import annotations

from typing import Any

import gymnasium as gym
import numpy as np
import pytest
import torch
from testing_env import LinearRewardEnv

import rad_wrappers as rw
from rad_wrappers.error import DtypeError, InvalidArgumentError, OracleError, ShapeError, UnknownChoiceError


def _hopper_batch(n: int, seed: int = 0) -> tuple[gym.Env, np.ndarray, np.ndarray]:
    env = gym.make("Hopper-v5")
    obs, _ = env.reset(seed=seed)
    env.action_space.seed(seed)
    rows, acts = [], []
    for _ in range(n):
        a = env.action_space.sample()
        rows.append(obs)
        acts.append(a)
        obs, *_ = env.step(a)
    return env, np.asarray(rows), np.asarray(acts)


def test_is_the_first_step_of_ccer_reward_on_hopper() -> None:
    # The fused Rust path (MujocoLocomotionReward has a kernel): one row is CCERReward's first step.
    env = rw.CCERReward(gym.make("Hopper-v5"), "auto", eps=3 / 255, k=10, seed=11)
    obs, _ = env.reset()  # no reset seed: the streams start from the wrapper seed
    action = np.full(3, 0.4)
    _, regret, _, _, info = env.step(action)
    out = rw.regret(obs[None], action[None], env.oracle, 3 / 255, 10, seed=11, rewards=[info["env_reward"]], details=True)
    assert out[rw.CCER_REGRET][0] == regret
    assert out[rw.NEIGHBOUR_REWARD_MIN][0] == info["neighbour_reward_min"]
    assert float(regret) > 0
    assert rw.regret(obs[None], action[None], env.oracle, 3 / 255, 10, seed=12)[0] != regret  # the seed matters
    env.close()


def test_rows_are_vector_members_and_bounds_come_from_the_space() -> None:
    # The general path (a callable oracle): row i is member i's first regret under VectorCCERReward,
    # with the space's bounds clipping the neighbourhoods (LinearRewardEnv lives in [-1, 1]).
    def make() -> LinearRewardEnv:
        return LinearRewardEnv(w=(1.0, -1.0), horizon=100)

    oracle = rw.oracles.CallableOracle(make().reward_of, exact=True)
    envs = rw.VectorCCERReward(gym.vector.SyncVectorEnv([make, make, make]), oracle, eps=0.9, k=40, seed=3, mode="sign")
    envs.unwrapped.reset(seed=[1, 2, 3])  # type: ignore[arg-type]  # seeds the members' dynamics without reseeding the streams
    obs, _ = envs.reset()
    actions = np.array([1, 0, 1])
    _, regret, _, _, infos = envs.step(actions)
    space = envs.single_observation_space
    got = rw.regret(obs, actions, oracle, 0.9, 40, seed=3, mode="sign", rewards=infos["env_reward"], observation_space=space)
    np.testing.assert_array_equal(got, regret)
    unbounded = rw.regret(obs, actions, oracle, 0.9, 40, seed=3, mode="sign", rewards=infos["env_reward"])
    # Unclipped corners reach w·z − eps·‖w‖₁ exactly; the bounds can only cut that regret down.
    np.testing.assert_allclose(unbounded, 1.8, atol=1e-6)
    assert np.all(got <= unbounded + 1e-9) and np.any(got < unbounded - 1e-3)
    envs.close()


def test_torch_in_torch_out_numpy_in_numpy_out() -> None:
    env, obs, acts = _hopper_batch(6)
    oracle = rw.oracles.for_env(env)
    want = rw.regret(obs, acts, oracle, 3 / 255, 10, seed=5)
    assert isinstance(want, np.ndarray) and want.dtype == np.float64 and want.shape == (6,)
    assert np.all(want >= 0) and np.all(np.isfinite(want)) and np.any(want > 0)
    got64 = rw.regret(torch.as_tensor(obs), torch.as_tensor(acts), oracle, 3 / 255, 10, seed=5)
    assert isinstance(got64, torch.Tensor) and got64.dtype == torch.float64 and got64.device == torch.device("cpu")
    np.testing.assert_array_equal(got64.numpy(), want)
    obs32 = torch.as_tensor(obs, dtype=torch.float32, device="cpu").requires_grad_(True)
    got32 = rw.regret(obs32, acts, oracle, 3 / 255, 10, seed=5, details=True)
    assert set(got32) == {rw.CCER_REGRET, rw.NEIGHBOUR_REWARD_MIN, rw.OBSERVED_REWARD}
    assert all(v.dtype == torch.float32 and not v.requires_grad for v in got32.values())
    # float32 rows are the rows a float32 numpy batch gives.
    np.testing.assert_array_equal(got32[rw.CCER_REGRET].numpy(), rw.regret(obs.astype(np.float32), acts, oracle, 3 / 255, 10, seed=5).astype(np.float32))
    if torch.cuda.is_available():
        on_gpu = rw.regret(torch.as_tensor(obs, device="cuda"), torch.as_tensor(acts, device="cuda"), oracle, 3 / 255, 10, seed=5)
        assert on_gpu.device.type == "cuda"
        np.testing.assert_array_equal(on_gpu.cpu().numpy(), want)
    env.close()


def test_uint8_pixels_and_the_default_torch_dtype() -> None:
    pixels = torch.tensor([[[0, 128], [255, 7]]] * 2, dtype=torch.uint8)  # two 2x2 images
    oracle = rw.oracles.CallableOracle(lambda o, a: np.asarray(o, dtype=np.float64).reshape(len(a), -1).mean(axis=1))
    out = rw.regret(pixels, np.zeros(2, dtype=np.int64), oracle, 3 / 255, 4, seed=0, mode="sign")
    assert out.dtype == torch.get_default_dtype() and out.shape == (2,)
    assert torch.all(out >= 0) and torch.all(out <= 3.0)


def test_arguments_are_checked_with_typed_errors() -> None:
    obs = np.zeros((4, 3))
    acts = np.zeros(4, dtype=np.int64)
    oracle = rw.oracles.CallableOracle(lambda o, a: o.sum(axis=1))
    cases: list[tuple[dict[str, Any], type[Exception], str]] = [
        (dict(actions=np.zeros(3, dtype=np.int64)), ShapeError, "actions"),
        (dict(rewards=np.zeros(5)), ShapeError, "rewards"),
        (dict(reward_source="env"), ShapeError, "rewards"),
        (dict(reward_source="nope"), UnknownChoiceError, "reward_source"),
        (dict(oracle="auto"), OracleError, "oracle"),
        (dict(oracle=3), OracleError, "oracle"),
        (dict(obs=np.zeros((4, 3), dtype=np.int64)), DtypeError, "obs"),
        (dict(obs=np.zeros((0, 3))), ShapeError, "obs"),
        (dict(obs=np.zeros(4)), ShapeError, "obs"),  # one observation, not a batch
        (dict(observation_space=gym.spaces.Box(-1, 1, (2,))), ShapeError, "obs"),
        (dict(observation_space=gym.spaces.Discrete(3)), rw.error.SpaceNotSupportedError, "observation_space"),
        (dict(eps=-0.1), InvalidArgumentError, "eps"),
        (dict(k=0), InvalidArgumentError, "k"),
        (dict(norm="l1"), UnknownChoiceError, "norm"),
        (dict(seed=-1), InvalidArgumentError, "seed"),
    ]
    for override, error, arg in cases:
        kwargs: dict[str, Any] = dict(obs=obs, actions=acts, oracle=oracle, eps=0.1, k=4, seed=0)
        kwargs.update(override)
        with pytest.raises(error) as info:
            rw.regret(**kwargs)
        assert getattr(info.value, "arg", None) == arg, (override, info.value)


def test_no_module_shadows_the_function() -> None:
    import importlib.util

    assert callable(rw.regret) and rw.regret.__module__ == "rad_wrappers.functional"
    assert importlib.util.find_spec("rad_wrappers.regret") is None
