"""SB3 callbacks for regret-based training: CCER statistics in the logger, and robust evaluation.

- :class:`CCERCallback` reads the ``ccer_regret``, ``neighbour_reward_min`` and ``env_reward``
  that :class:`~rad_wrappers.CCERReward` puts in every step's ``info`` and writes their
  statistics to SB3's logger (so to tensorboard, CSV, stdout, whichever it writes).
- :class:`RobustEvalCallback` evaluates the model every ``eval_freq`` steps in a list of
  evaluation envs (clean and attacked) and keeps the model with the best robust score,
  by default the worst case over the envs.
"""

from __future__ import annotations

import math
import os
from typing import Any, Callable, Mapping, Sequence

import gymnasium as gym
import numpy as np
from stable_baselines3.common.base_class import BaseAlgorithm
from stable_baselines3.common.callbacks import BaseCallback

from rad_wrappers._io import atomic_write, atomic_write_json
from rad_wrappers.ccer import CCER_REGRET, ENV_REWARD, NEIGHBOUR_REWARD_MIN
from rad_wrappers.error import InvalidArgumentError, UnknownChoiceError
from rad_wrappers.validation import check_int

__all__ = ["CCERCallback", "RobustEvalCallback"]

_CRITERIA = ("worst", "mean")


# --------------------------------------------------------------------------- CCER statistics


class CCERCallback(BaseCallback):
    """Logs the CCER regret of the training env's steps to SB3's logger.

    Every rollout (and every ``log_freq`` steps when given) it records, over the steps since the
    last record:

    - ``ccer/regret_mean``, ``ccer/regret_max``: the per-step regret ``R(z, a) − min_{N(z)} R(·, a)``;
    - ``ccer/neighbour_reward_min``: the mean over steps of the smallest reward in the neighbourhood,
      and ``ccer/neighbour_reward_min_min`` its smallest value;
    - ``ccer/env_reward_mean``: the env's own reward;
    - ``ccer/ep_regret_mean``: the undiscounted regret summed over each episode that ended.

    The env (every member of a vector env) must be wrapped with :class:`~rad_wrappers.CCERReward`.

    Args:
        log_freq: also record every ``log_freq`` calls (vector steps); ``None`` records at rollout ends only.
        prefix: the logger key prefix.

    Example:
        >>> import gymnasium as gym
        >>> import numpy as np
        >>> import rad_wrappers as rw
        >>> from stable_baselines3 import PPO
        >>> from rad_wrappers.sb3.callbacks import CCERCallback
        >>> oracle = rw.oracles.CallableOracle(lambda obs, act: 1.0 - np.abs(obs[:, 2]))
        >>> env = rw.CCERReward(gym.make("CartPole-v1"), oracle, eps=0.05, output="utility", beta=0.0, seed=0)
        >>> callback = CCERCallback()
        >>> _ = PPO("MlpPolicy", env, n_steps=64, batch_size=32, n_epochs=1, seed=0).learn(64, callback=callback)
        >>> callback.last_record["ccer/regret_max"] >= callback.last_record["ccer/regret_mean"] >= 0
        True
    """

    def __init__(self, log_freq: int | None = None, prefix: str = "ccer", verbose: int = 0) -> None:
        super().__init__(verbose)
        self.log_freq = None if log_freq is None else check_int(log_freq, "log_freq", 1, meaning="vector steps between records, or None")
        self.prefix = str(prefix)
        self.last_record: dict[str, float] = {}
        self._reset_window()
        self._episode_regret: np.ndarray | None = None

    def _reset_window(self) -> None:
        self._regrets: list[float] = []
        self._minima: list[float] = []
        self._rewards: list[float] = []
        self._episodes: list[float] = []

    def _on_step(self) -> bool:
        infos = self.locals.get("infos")
        dones = self.locals.get("dones")
        if infos is None:
            return True
        if self._episode_regret is None or len(self._episode_regret) != len(infos):
            self._episode_regret = np.zeros(len(infos))
        for i, info in enumerate(infos):
            try:
                regret = float(info[CCER_REGRET])
                self._minima.append(float(info[NEIGHBOUR_REWARD_MIN]))
                self._rewards.append(float(info[ENV_REWARD]))
            except KeyError:
                raise InvalidArgumentError(
                    f"CCERCallback reads info[{CCER_REGRET!r}], info[{NEIGHBOUR_REWARD_MIN!r}] and info[{ENV_REWARD!r}], "
                    f"but env {i}'s info has {sorted(info)}: wrap the training env with rad_wrappers.CCERReward "
                    "(or RadPPO.wrap)",
                    "env",
                ) from None
            self._regrets.append(regret)
            self._episode_regret[i] += regret
            if dones is not None and dones[i]:
                self._episodes.append(float(self._episode_regret[i]))
                self._episode_regret[i] = 0.0
        if self.log_freq is not None and self.n_calls % self.log_freq == 0:
            self._record()
        return True

    def _on_rollout_end(self) -> None:
        self._record()

    def _record(self) -> None:
        if not self._regrets:
            return
        p = self.prefix
        record = {
            f"{p}/regret_mean": float(np.mean(self._regrets)),
            f"{p}/regret_max": float(np.max(self._regrets)),
            f"{p}/neighbour_reward_min": float(np.mean(self._minima)),
            f"{p}/neighbour_reward_min_min": float(np.min(self._minima)),
            f"{p}/env_reward_mean": float(np.mean(self._rewards)),
        }
        if self._episodes:
            record[f"{p}/ep_regret_mean"] = float(np.mean(self._episodes))
        for key, value in record.items():
            self.logger.record(key, value)
        self.last_record = record
        self._reset_window()


# --------------------------------------------------------------------------- robust evaluation


EnvFactory = Callable[..., gym.Env]


class RobustEvalCallback(BaseCallback):
    """Evaluates the model under a list of attacks every ``eval_freq`` steps; keeps the most robust model.

    The evaluation envs are given as ``(name, factory)`` pairs, so the callback knows nothing of how
    an attack works: any env that perturbs what the agent sees will do (an
    ``ObservationAttack``, a noise wrapper, the clean env). Each factory is called at every
    evaluation with the model being trained, because white-box attacks need the current victim:

    - without ``make_env``: ``factory(model) -> env`` builds the evaluation env;
    - with ``make_env``: ``factory(env, model) -> env`` wraps a fresh ``make_env()``.

    Each env's score is the mean undiscounted return of ``n_eval_episodes`` episodes of the
    model's (deterministic by default) policy; episode ``j`` starts from ``reset(seed=seed + j)``,
    so every evaluation, and every env, sees the same initial states. The robust score is the
    ``criterion`` of the scores: ``"worst"`` (the minimum over the envs, the default), ``"mean"``, or
    a callable ``{name: score} -> float``. When it improves, the model is saved to
    ``best_model_save_path/best_model.zip`` and its scores to ``best_scores.json``, each written to
    a temporary file and moved over the old one with ``os.replace``, so an interrupted save never
    leaves a broken best model.

    Logged: ``robust_eval/<name>`` per env, ``robust_eval/score``, ``robust_eval/best_score``.

    Args:
        attacks: ``(name, factory)`` pairs, or a mapping ``{name: factory}``.
        eval_freq: evaluate every ``eval_freq`` calls (vector steps of the training env).
        n_eval_episodes: episodes per env and evaluation.
        criterion: ``"worst"``, ``"mean"`` or a callable of the scores.
        best_model_save_path: folder of the best model; ``None`` keeps nothing on disk.
        make_env: the base env factory when the factories are wrappers.
        deterministic: act with the deterministic policy.
        seed: the first episode's reset seed.
        max_episode_steps: stop an episode after this many steps (a guard for envs without a time limit).
    """

    def __init__(
        self,
        attacks: Sequence[tuple[str, EnvFactory]] | Mapping[str, EnvFactory],
        eval_freq: int = 10_000,
        n_eval_episodes: int = 5,
        criterion: str | Callable[[dict[str, float]], float] = "worst",
        best_model_save_path: str | os.PathLike[str] | None = None,
        make_env: Callable[[], gym.Env] | None = None,
        deterministic: bool = True,
        seed: int = 0,
        max_episode_steps: int | None = None,
        verbose: int = 0,
    ) -> None:
        super().__init__(verbose)
        pairs = list(attacks.items()) if isinstance(attacks, Mapping) else list(attacks)
        if not pairs:
            raise InvalidArgumentError("`attacks` is empty: pass at least one (name, factory) pair, e.g. ('clean', make_env)", "attacks")
        names: list[str] = []
        for pair in pairs:
            if not (isinstance(pair, tuple) and len(pair) == 2 and isinstance(pair[0], str) and callable(pair[1])):
                raise InvalidArgumentError(f"each attack must be a (name, factory) pair with a callable factory, got {pair!r}", "attacks")
            names.append(pair[0])
        if len(set(names)) != len(names):
            raise InvalidArgumentError(f"attack names must be unique, got {names}", "attacks")
        check_int(eval_freq, "eval_freq", 1, meaning="calls between evaluations")
        check_int(n_eval_episodes, "n_eval_episodes", 1, meaning="episodes per env and evaluation")
        if isinstance(criterion, str) and criterion not in _CRITERIA:
            raise UnknownChoiceError(f"unknown criterion {criterion!r}: choose one of {_CRITERIA} or pass a callable", "criterion")
        if max_episode_steps is not None:
            max_episode_steps = check_int(max_episode_steps, "max_episode_steps", 1, meaning="a cap on each episode's steps, or None")
        check_int(seed, "seed", 0, meaning="the first episode's reset seed")
        if not isinstance(criterion, str) and not callable(criterion):
            raise InvalidArgumentError(f"`criterion` must be 'worst', 'mean' or a callable, got {criterion!r}", "criterion")
        if make_env is not None and not callable(make_env):
            raise InvalidArgumentError(f"`make_env` must be a callable returning an env, got {make_env!r}", "make_env")
        self.attacks = pairs
        self.eval_freq = int(eval_freq)
        self.n_eval_episodes = int(n_eval_episodes)
        self.criterion = criterion
        self.best_model_save_path = None if best_model_save_path is None else os.fspath(best_model_save_path)
        self.make_env = make_env
        self.deterministic = bool(deterministic)
        self.seed = int(seed)
        self.max_episode_steps = max_episode_steps
        self.best_score = -math.inf
        self.best_timestep: int | None = None
        self.evaluations: list[dict[str, Any]] = []

    # ---------------------------------------------------------------- evaluation

    def _build(self, factory: EnvFactory) -> gym.Env:
        return factory(self.make_env(), self.model) if self.make_env is not None else factory(self.model)

    def episode_returns(self, env: gym.Env, model: BaseAlgorithm | None = None) -> list[float]:
        """Returns of ``n_eval_episodes`` seeded episodes of ``model`` (the trained one by default) in ``env``."""
        model = self.model if model is None else model
        returns = []
        for episode in range(self.n_eval_episodes):
            obs, _ = env.reset(seed=self.seed + episode)
            total, steps, done = 0.0, 0, False
            while not done:
                action, _ = model.predict(obs, deterministic=self.deterministic)
                obs, reward, terminated, truncated, _ = env.step(action)
                total += float(reward)
                steps += 1
                done = terminated or truncated or (self.max_episode_steps is not None and steps >= self.max_episode_steps)
            returns.append(total)
        return returns

    def evaluate(self) -> dict[str, float]:
        """The mean return of the model in each evaluation env, ``{name: score}``."""
        scores = {}
        for name, factory in self.attacks:
            env = self._build(factory)
            try:
                scores[name] = float(np.mean(self.episode_returns(env)))
            finally:
                env.close()
        return scores

    def robust_score(self, scores: dict[str, float]) -> float:
        """The criterion applied to one evaluation's scores."""
        if self.criterion == "worst":
            return float(min(scores.values()))
        if self.criterion == "mean":
            return float(np.mean(list(scores.values())))
        return float(self.criterion(dict(scores)))  # type: ignore[operator]

    def _on_step(self) -> bool:
        if self.n_calls % self.eval_freq != 0:
            return True
        scores = self.evaluate()
        score = self.robust_score(scores)
        self.evaluations.append({"timesteps": int(self.num_timesteps), "scores": scores, "score": score})
        for name, value in scores.items():
            self.logger.record(f"robust_eval/{name}", value)
        self.logger.record("robust_eval/score", score)
        if score > self.best_score:
            self.best_score, self.best_timestep = score, int(self.num_timesteps)
            if self.best_model_save_path is not None:
                self._save_best(scores, score)
            if self.verbose >= 1:
                print(f"RobustEvalCallback: new best robust score {score:.3f} at {self.num_timesteps} steps {scores}")
        self.logger.record("robust_eval/best_score", self.best_score)
        return True

    def _save_best(self, scores: dict[str, float], score: float) -> None:
        assert self.best_model_save_path is not None
        folder = self.best_model_save_path
        atomic_write(os.path.join(folder, "best_model.zip"), lambda tmp: self.model.save(tmp), ".zip")
        record = {"timesteps": int(self.num_timesteps), "score": score, "scores": scores, "criterion": str(self.criterion)}
        atomic_write_json(os.path.join(folder, "best_scores.json"), record)
