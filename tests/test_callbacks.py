"""CCERCallback and RobustEvalCallback on real SB3 trainings."""

from __future__ import annotations

import csv
import json
import os

import gymnasium as gym
import numpy as np
import pytest
import torch as th
from gymnasium import spaces
from gymnasium.wrappers import TransformObservation
from stable_baselines3 import PPO
from stable_baselines3.common.logger import configure

import rad_wrappers as rw
from rad_wrappers.error import InvalidArgumentError, UnknownChoiceError
from rad_wrappers.sb3.callbacks import CCERCallback, RobustEvalCallback

th.set_num_threads(1)


def _rows(folder: str) -> list[dict[str, str]]:
    with open(os.path.join(folder, "progress.csv")) as f:
        return list(csv.DictReader(f))


def _oracle() -> rw.oracles.CallableOracle:
    return rw.oracles.CallableOracle(lambda obs, act: 1.0 - 10.0 * np.abs(obs[:, 2]))


# --------------------------------------------------------------------------- CCERCallback


class _Recorder(gym.Wrapper):
    """Keeps every step's observation acted on, info and end flag: an independent record of the run."""

    def __init__(self, env: gym.Env) -> None:
        super().__init__(env)
        self.steps: list[tuple[np.ndarray, dict, bool]] = []
        self._obs: np.ndarray | None = None

    def reset(self, **kwargs):  # type: ignore[no-untyped-def]
        obs, info = self.env.reset(**kwargs)
        self._obs = obs
        return obs, info

    def step(self, action):  # type: ignore[no-untyped-def]
        obs, reward, terminated, truncated, info = self.env.step(action)
        self.steps.append((np.array(self._obs, copy=True), dict(info), bool(terminated or truncated)))
        self._obs = obs
        return obs, reward, terminated, truncated, info


def test_ccer_callback_writes_the_rollout_regret_statistics_to_the_logger(tmp_path: os.PathLike[str]) -> None:
    # output="regret": PPO's own buffer then holds each step's regret, an independent record to compare with;
    # a wrapper outside CCERReward records every step's info and episode end, another.
    recorder = _Recorder(rw.CCERReward(gym.make("CartPole-v1"), _oracle(), eps=0.05, k=10, output="regret", seed=0))
    n_steps = 128
    model = PPO("MlpPolicy", recorder, n_steps=n_steps, batch_size=64, n_epochs=1, seed=0)
    model.set_logger(configure(str(tmp_path), ["csv", "tensorboard"]))
    model.learn(2 * n_steps, callback=CCERCallback())
    model.logger.dump(model.num_timesteps)
    model.logger.close()
    rows = [r for r in _rows(str(tmp_path)) if r.get("ccer/regret_mean")]
    assert len(rows) == 2  # one record per rollout
    regrets = model.rollout_buffer.rewards.reshape(-1)  # the last rollout
    last = rows[-1]
    assert float(last["ccer/regret_mean"]) == pytest.approx(regrets.mean(), rel=1e-5)
    assert float(last["ccer/regret_max"]) == pytest.approx(regrets.max(), rel=1e-5)
    assert float(last["ccer/env_reward_mean"]) == pytest.approx(1.0)
    # The recorded run: the oracle's R(z, a) = 1 − 10·|angle of z| (an inexact oracle, so the regret is
    # measured from it), the neighbourhood minimum R(z, a) − regret, per step of the last rollout.
    assert len(recorder.steps) == 2 * n_steps
    window = recorder.steps[n_steps:]
    z = np.array([obs for obs, _, _ in window], dtype=np.float64)
    step_regrets = np.array([info["ccer_regret"] for _, info, _ in window])
    np.testing.assert_allclose(step_regrets, regrets, rtol=1e-5, atol=1e-7)
    minima = 1.0 - 10.0 * np.abs(z[:, 2]) - step_regrets
    np.testing.assert_allclose([info["neighbour_reward_min"] for _, info, _ in window], minima, rtol=0, atol=1e-5)
    assert float(last["ccer/neighbour_reward_min"]) == pytest.approx(minima.mean(), rel=1e-5, abs=1e-6)
    assert float(last["ccer/neighbour_reward_min_min"]) == pytest.approx(minima.min(), rel=1e-5, abs=1e-6)
    # ep_regret_mean: the regret summed over each episode that ended in the last rollout, episodes
    # begun in the first rollout included.
    sums, total = [], 0.0
    for t, (_, info, done) in enumerate(recorder.steps):
        total += info["ccer_regret"]
        if done:
            if t >= n_steps:
                sums.append(total)
            total = 0.0
    assert len(sums) >= 2  # CartPole under a young policy: episodes of tens of steps
    assert float(last["ccer/ep_regret_mean"]) == pytest.approx(np.mean(sums), rel=1e-5)
    assert any(name.startswith("events.out.tfevents") for name in os.listdir(str(tmp_path)))


def test_ccer_callback_needs_ccer_infos() -> None:
    model = PPO("MlpPolicy", "CartPole-v1", n_steps=64, batch_size=64, n_epochs=1, seed=0)
    with pytest.raises(InvalidArgumentError, match="CCERReward") as err:
        model.learn(64, callback=CCERCallback())
    assert err.value.arg == "env"


# --------------------------------------------------------------------------- RobustEvalCallback


class _Sign(gym.Env[np.ndarray, int]):
    """One step: observe z = ±1, pay 1 for action 1 when z > 0 or action 0 when z < 0 (or for action 0 always)."""

    observation_space = spaces.Box(-2.0, 2.0, shape=(1,), dtype=np.float32)
    action_space = spaces.Discrete(2)

    def __init__(self, constant: bool = False) -> None:
        self.constant = constant
        self._z = 1.0

    def reset(self, *, seed: int | None = None, options: dict | None = None) -> tuple[np.ndarray, dict]:
        super().reset(seed=seed)
        self._z = float(self.np_random.choice([-1.0, 1.0]))
        return np.array([self._z], dtype=np.float32), {}

    def step(self, action: int) -> tuple[np.ndarray, float, bool, bool, dict]:
        target = 0 if self.constant else int(self._z > 0)
        return np.array([self._z], dtype=np.float32), float(int(action) == target), True, False, {}


def _noisy(env: gym.Env, model: object) -> gym.Env:
    rng = np.random.default_rng(0)
    return TransformObservation(env, lambda o: (o + rng.normal(0, 0.1, o.shape)).astype(np.float32), env.observation_space)


def _flipped(env: gym.Env, model: object) -> gym.Env:
    return TransformObservation(env, lambda o: -o, env.observation_space)


ATTACKS = [("clean", lambda env, model: env), ("noise", _noisy), ("flip", _flipped)]


@pytest.fixture(scope="module")
def checkpoints() -> dict[str, PPO]:
    """A follows the sign (clean 1, noise 1, flip 0); B always plays 0 (the same fraction everywhere)."""
    kw = dict(n_steps=256, batch_size=64, n_epochs=4, learning_rate=3e-3, seed=0, policy_kwargs=dict(net_arch=[16]))
    return {
        "A": PPO("MlpPolicy", _Sign(), **kw).learn(3072),
        "B": PPO("MlpPolicy", _Sign(constant=True), **kw).learn(1024),
    }


def _drive(callback: RobustEvalCallback, model: PPO, sequence: list[PPO]) -> None:
    """Evaluate each checkpoint in turn through the callback's own on_step."""
    model.set_logger(configure(None, []))
    callback.init_callback(model)
    for step, checkpoint in enumerate(sequence):
        model.set_parameters(checkpoint.get_parameters())
        model.num_timesteps = 100 * (step + 1)
        callback.on_step()


def test_worst_case_criterion_keeps_the_robust_checkpoint(tmp_path: os.PathLike[str], checkpoints: dict[str, PPO]) -> None:
    a, b = checkpoints["A"], checkpoints["B"]
    folder = os.path.join(str(tmp_path), "best")
    model = PPO("MlpPolicy", _Sign(), seed=1, policy_kwargs=dict(net_arch=[16]))
    callback = RobustEvalCallback(ATTACKS, eval_freq=1, n_eval_episodes=20, best_model_save_path=folder, make_env=_Sign)
    _drive(callback, model, [a, b, a])
    first, second, third = (e["scores"] for e in callback.evaluations)
    assert first == third and first["clean"] == 1.0 and first["noise"] == 1.0 and first["flip"] == 0.0
    fraction = second["clean"]  # B plays 0: scores the share of z < 0 among the 20 seeded episodes
    assert second == {"clean": fraction, "noise": fraction, "flip": fraction} and 0 < fraction < 2 / 3
    # Worst case: A 0, B `fraction` -> B, the second evaluation, kept on disk.
    assert callback.best_timestep == 200 and callback.best_score == fraction
    best = PPO.load(os.path.join(folder, "best_model.zip"))
    obs = np.array([[-1.0], [1.0], [0.3], [-0.4]], dtype=np.float32)
    np.testing.assert_array_equal(best.predict(obs, deterministic=True)[0], b.predict(obs, deterministic=True)[0])
    with open(os.path.join(folder, "best_scores.json")) as f:
        assert json.load(f)["scores"] == second
    assert sorted(os.listdir(folder)) == ["best_model.zip", "best_scores.json"]  # no temporary files left


def test_mean_criterion_keeps_the_nominal_checkpoint(checkpoints: dict[str, PPO]) -> None:
    model = PPO("MlpPolicy", _Sign(), seed=1, policy_kwargs=dict(net_arch=[16]))
    callback = RobustEvalCallback(ATTACKS, eval_freq=1, n_eval_episodes=20, criterion="mean", make_env=_Sign)
    _drive(callback, model, [checkpoints["B"], checkpoints["A"]])
    assert callback.best_timestep == 200 and callback.best_score == pytest.approx(2 / 3)


def test_a_failed_save_leaves_the_previous_best_intact(tmp_path: os.PathLike[str], checkpoints: dict[str, PPO]) -> None:
    folder = os.path.join(str(tmp_path), "best")
    model = PPO("MlpPolicy", _Sign(), seed=1, policy_kwargs=dict(net_arch=[16]))
    callback = RobustEvalCallback(
        [("clean", lambda m: _Sign())], eval_freq=1, n_eval_episodes=20, best_model_save_path=folder
    )
    _drive(callback, model, [checkpoints["B"]])
    path = os.path.join(folder, "best_model.zip")
    before = open(path, "rb").read()

    def broken_save(target: str, *args: object, **kwargs: object) -> None:
        with open(target, "wb") as f:
            f.write(b"half a zip")
        raise OSError("disk full")

    model.save = broken_save  # type: ignore[method-assign]
    model.set_parameters(checkpoints["A"].get_parameters())
    model.num_timesteps = 200
    with pytest.raises(OSError, match="disk full"):
        callback.on_step()  # A is better on the clean env, so the callback tries to save it
    assert open(path, "rb").read() == before
    assert sorted(os.listdir(folder)) == ["best_model.zip", "best_scores.json"]


def test_robust_eval_during_learning_logs_each_env(tmp_path: os.PathLike[str]) -> None:
    attacks = {
        "clean": lambda model: gym.make("CartPole-v1"),
        "noise": lambda model: _noisy(gym.make("CartPole-v1"), model),
    }
    callback = RobustEvalCallback(attacks, eval_freq=128, n_eval_episodes=2, best_model_save_path=str(tmp_path))
    model = PPO("MlpPolicy", "CartPole-v1", n_steps=128, batch_size=64, n_epochs=1, seed=0)
    model.set_logger(configure(str(tmp_path), ["csv"]))
    model.learn(256, callback=callback)
    model.logger.dump(model.num_timesteps)
    model.logger.close()
    assert [e["timesteps"] for e in callback.evaluations] == [128, 256]
    rows = [r for r in _rows(str(tmp_path)) if r.get("robust_eval/score")]
    assert len(rows) == 2
    for row, evaluation in zip(rows, callback.evaluations):
        assert float(row["robust_eval/clean"]) == pytest.approx(evaluation["scores"]["clean"])
        assert float(row["robust_eval/score"]) == pytest.approx(min(evaluation["scores"].values()))
    assert os.path.exists(os.path.join(str(tmp_path), "best_model.zip"))


@pytest.mark.parametrize(
    ("kwargs", "error", "arg"),
    [
        ({"attacks": []}, InvalidArgumentError, "attacks"),
        ({"attacks": [("a", None)]}, InvalidArgumentError, "attacks"),
        ({"attacks": [("a", _Sign), ("a", _Sign)]}, InvalidArgumentError, "attacks"),
        ({"attacks": [("a", _Sign)], "criterion": "median"}, UnknownChoiceError, "criterion"),
        ({"attacks": [("a", _Sign)], "eval_freq": 0}, InvalidArgumentError, "eval_freq"),
    ],
)
def test_bad_arguments(kwargs: dict, error: type, arg: str) -> None:
    with pytest.raises(error) as err:
        RobustEvalCallback(**kwargs)
    assert err.value.arg == arg
