"""The conservatism trick of section 4.2: choose, per observation, the value- or the regret-optimal action.

RAD-DRN alone can be overly cautious. The paper trains, on top of a DQN and a RAD-DRN obtained in
advance, a DQN over two choices per observation, ``argmax_a Q(z, a)`` (``choice 0``) or
``argmin_a δ(z, a)`` (``choice 1``), that maximises the utility

    ``Util(z, π) = V^π(z) − β·δ^π_CCER(z)``

for a caution weight β, with about 500 episodes in the unperturbed env.

- :class:`PolicyChoice` is that meta-env: ``Discrete(2)`` actions mapped to the two base models'
  actions. Under a :class:`~rad_wrappers.CCERReward` with ``output="utility"`` its reward is
  ``env_reward − β·ccer_regret``, whose discounted sum is ``V − β·δ``.
- :class:`RadDRNUtility` trains an SB3 DQN on it for a number of episodes (its exploration
  schedule runs over the episodes), and its ``predict`` returns base-env actions.

Example:
    >>> import gymnasium as gym
    >>> import rad_wrappers.envs
    >>> from rad_wrappers.oracles import CallableOracle
    >>> from rad_wrappers.sb3 import RadDRN, RadDRNUtility
    >>> from stable_baselines3 import DQN
    >>> base = gym.make("rad/RiskyPath-v0")
    >>> oracle = CallableOracle(base.unwrapped.reward_of, exact=True)
    >>> eps = base.unwrapped.design_eps
    >>> value = DQN("MlpPolicy", gym.make("rad/RiskyPath-v0"), learning_starts=10, seed=0).learn(30)
    >>> regret = RadDRN("MlpPolicy", RadDRN.wrap(gym.make("rad/RiskyPath-v0"), oracle, eps, seed=0), seed=0).learn(30)
    >>> env = RadDRNUtility.wrap(base, oracle, eps, beta=0.5, mode="sign", seed=0)
    >>> util = RadDRNUtility(value, regret, env, seed=0).learn(n_episodes=5)
    >>> obs, _ = base.reset(seed=0)
    >>> action, _ = util.predict(obs)
    >>> int(action) in (int(value.predict(obs, deterministic=True)[0]), int(regret.predict(obs, deterministic=True)[0]))
    True
"""

from __future__ import annotations

import importlib
import io
import json
import pathlib
import zipfile
from typing import Any, SupportsFloat

import gymnasium as gym
import numpy as np
from gymnasium import spaces
from stable_baselines3 import DQN
from stable_baselines3.common.base_class import BaseAlgorithm
from stable_baselines3.common.callbacks import BaseCallback, CallbackList, StopTrainingOnMaxEpisodes
from stable_baselines3.common.type_aliases import MaybeCallback

from rad_wrappers.ccer import CCERReward
from rad_wrappers.error import InvalidArgumentError
from rad_wrappers.sb3._saved import check_saved_model
from rad_wrappers.sb3.drn import VECTOR_NET_ARCH, RadDRN
from rad_wrappers.validation import check_int

__all__ = ["RadDRNUtility", "PolicyChoice", "ChoiceDQN", "VALUE_CHOICE", "REGRET_CHOICE"]

VALUE_CHOICE, REGRET_CHOICE = 0, 1
_FORMAT = 1
#: The chooser's DQN settings where the paper is silent: a short run (about 500 episodes), so
#: learning starts early, the target net follows quickly and exploration decays over half the episodes.
CHOOSER_DEFAULTS: dict[str, Any] = {
    "learning_rate": 5e-4,
    "learning_starts": 100,
    "train_freq": 1,
    "target_update_interval": 250,
    "exploration_fraction": 0.5,
    "exploration_final_eps": 0.05,
    "buffer_size": 50_000,
}


def _check_model(model: Any, arg: str) -> None:
    if not hasattr(model, "predict"):
        raise InvalidArgumentError(f"`{arg}` must be a trained SB3 model with predict(), got {type(model).__name__}", arg)


class PolicyChoice(gym.Wrapper[Any, int, Any, Any]):
    """Meta-env of the conservatism trick: action 0 plays ``value_model``'s action, 1 ``regret_model``'s.

    Both base models act greedily (``deterministic=True``) on the observation. ``info`` gains
    ``choice`` and ``base_action``. Wrap a :class:`~rad_wrappers.CCERReward` with
    ``output="utility"`` so the reward is ``env_reward − β·ccer_regret`` of the base action.

    Args:
        env: the base env (its actions are the base models' actions).
        value_model: the value-maximising model (a trained DQN: ``argmax_a Q``).
        regret_model: the regret-minimising model (a trained :class:`RadDRN`: ``argmin_a δ``).
    """

    def __init__(self, env: gym.Env[Any, Any], value_model: Any, regret_model: Any) -> None:
        _check_model(value_model, "value_model")
        _check_model(regret_model, "regret_model")
        super().__init__(env)
        self.value_model = value_model
        self.regret_model = regret_model
        self.action_space = spaces.Discrete(2)  # type: ignore[assignment]
        self._last_obs: Any = None

    def base_actions(self, observation: Any) -> tuple[np.ndarray, np.ndarray]:
        """The value model's and the regret model's greedy actions for ``observation`` (one or a batch)."""
        value_action, _ = self.value_model.predict(observation, deterministic=True)
        regret_action, _ = self.regret_model.predict(observation, deterministic=True)
        return np.asarray(value_action), np.asarray(regret_action)

    def reset(self, *, seed: int | None = None, options: dict[str, Any] | None = None) -> tuple[Any, dict[str, Any]]:
        obs, info = self.env.reset(seed=seed, options=options)
        self._last_obs = obs
        return obs, info

    def step(self, action: int) -> tuple[Any, SupportsFloat, bool, bool, dict[str, Any]]:
        if self._last_obs is None:
            raise gym.error.ResetNeeded("call reset() before step() on a PolicyChoice env")
        choice = int(action)
        if choice not in (VALUE_CHOICE, REGRET_CHOICE):
            raise InvalidArgumentError(f"`action` must be 0 (value model) or 1 (regret model), got {action!r}", "action")
        # Only the chosen model acts (greedy prediction draws no random numbers).
        model = self.regret_model if choice == REGRET_CHOICE else self.value_model
        base = np.asarray(model.predict(self._last_obs, deterministic=True)[0])
        base_action = base.item() if base.ndim == 0 else base
        obs, reward, terminated, truncated, info = self.env.step(base_action)  # type: ignore[arg-type]
        self._last_obs = obs
        info = dict(info)
        info["choice"] = choice
        info["base_action"] = base_action
        return obs, reward, terminated, truncated, info


class ChoiceDQN(DQN):
    """SB3's DQN whose schedules (exploration, learning rate) run over ``n_episodes`` episodes, not steps.

    The conservatism trick is budgeted in episodes (500 in the paper), whose lengths are not known
    in advance; the schedules' progress is the fraction of ``n_episodes`` played.
    """

    def __init__(self, *args: Any, n_episodes: int = 500, **kwargs: Any) -> None:
        self.n_episodes = int(n_episodes)
        super().__init__(*args, **kwargs)

    def _update_current_progress_remaining(self, num_timesteps: int, total_timesteps: int) -> None:
        self._current_progress_remaining = max(0.0, 1.0 - self._episode_num / max(self.n_episodes, 1))


def _utility_wrapper(env: gym.Env[Any, Any]) -> CCERReward | None:
    """The outermost :class:`CCERReward` of a wrapper stack, or ``None``."""
    while isinstance(env, gym.Wrapper):
        if isinstance(env, CCERReward):
            return env
        env = env.env
    return None


def _class_path(obj: Any) -> str:
    return f"{type(obj).__module__}:{type(obj).__qualname__}"


def _import_class(path: str) -> type[BaseAlgorithm]:
    module, _, name = path.partition(":")
    cls = getattr(importlib.import_module(module), name)
    if not (isinstance(cls, type) and issubclass(cls, BaseAlgorithm)):
        raise InvalidArgumentError(f"saved model class {path!r} is not an SB3 algorithm", "path")
    return cls


class RadDRNUtility:
    """The conservatism trick: a DQN choosing between a DQN's and a RAD-DRN's action to maximise ``V − β·δ``.

    Args:
        value_model: a trained value-maximising model (SB3 DQN).
        regret_model: a trained :class:`RadDRN`.
        env: the base env wrapped with :class:`~rad_wrappers.CCERReward` ``output="utility"`` (its
            ``beta`` is the caution weight β), e.g. from :meth:`wrap`.
        policy: the chooser's SB3 DQN policy (``"MlpPolicy"``; ``"CnnPolicy"`` for images).
        n_episodes: training budget in episodes (the paper: 500).
        seed: seed of the chooser.
        **dqn_kwargs: the chooser's :class:`stable_baselines3.DQN` arguments, over
            :data:`CHOOSER_DEFAULTS` (``net_arch=[64]`` for vector observations, as RAD-DRN).

    Attributes:
        chooser: the SB3 DQN over ``{0: argmax Q, 1: argmin δ}``; its logger, callbacks and
            ``num_timesteps`` are SB3's.
        env: the :class:`PolicyChoice` meta-env it trains on.
        policy_chooser: ``True``: it picks, per observation, which of two models acts
            (:func:`rad_wrappers.victims.from_sb3` reads this flag and gives a ``UtilityVictim``).
    """

    policy_chooser: bool = True

    def __init__(
        self,
        value_model: Any,
        regret_model: Any,
        env: gym.Env[Any, Any],
        policy: str = "MlpPolicy",
        n_episodes: int = 500,
        seed: int | None = None,
        verbose: int = 0,
        **dqn_kwargs: Any,
    ) -> None:
        _check_n_episodes(n_episodes)
        _check_utility_env(env)
        self.value_model = value_model
        self.regret_model = regret_model
        self.env = PolicyChoice(env, value_model, regret_model)
        kwargs = {**CHOOSER_DEFAULTS, **dqn_kwargs}
        policy_kwargs = dict(kwargs.pop("policy_kwargs", None) or {})
        if policy != "CnnPolicy":
            policy_kwargs.setdefault("net_arch", list(VECTOR_NET_ARCH))
        self.chooser = ChoiceDQN(
            policy, self.env, n_episodes=n_episodes, seed=seed, verbose=verbose, policy_kwargs=policy_kwargs, **kwargs
        )

    @staticmethod
    def wrap(env: gym.Env[Any, Any] | str, oracle: Any = "auto", eps: float | np.ndarray = 3 / 255, k: int = 10, beta: float = 1.0, **kwargs: Any) -> CCERReward:
        """``env`` (or ``gym.make(env)``) wrapped to pay the utility ``env_reward − beta·ccer_regret``."""
        if kwargs.get("output", "utility") != "utility":
            raise InvalidArgumentError(f"the conservatism trick trains on output='utility', got {kwargs['output']!r}", "output")
        kwargs.pop("output", None)
        if isinstance(env, str):
            env = gym.make(env)
        return CCERReward(env, oracle, eps, k=k, output="utility", beta=beta, **kwargs)

    @property
    def beta(self) -> float:
        """The caution weight β of the env's utility."""
        wrapper = _utility_wrapper(self.env.env)
        return float(wrapper.beta) if wrapper is not None else float("nan")

    @property
    def observation_space(self) -> spaces.Space[Any]:
        """The base env's observation space (the base models')."""
        return self.value_model.observation_space

    @property
    def action_space(self) -> spaces.Space[Any]:
        """The base env's action space: :meth:`predict` returns base-env actions."""
        return self.value_model.action_space

    @property
    def n_episodes(self) -> int:
        """The training budget in episodes."""
        return self.chooser.n_episodes

    def learn(
        self,
        n_episodes: int | None = None,
        callback: MaybeCallback = None,
        log_interval: int = 4,
        tb_log_name: str = "RadDRNUtility",
        reset_num_timesteps: bool = True,
        max_timesteps: int = 10**8,
    ) -> RadDRNUtility:
        """Trains the chooser for ``n_episodes`` episodes (default: the constructor's).

        ``max_timesteps`` caps the steps, for envs whose episodes may not end. With
        ``reset_num_timesteps=False`` training resumes: the episodes count on from the last call.
        """
        done = 0 if reset_num_timesteps else self.chooser._episode_num
        if n_episodes is not None:
            _check_n_episodes(n_episodes)
            self.chooser.n_episodes = done + int(n_episodes)
        todo = self.chooser.n_episodes - done
        callbacks: list[BaseCallback] = [StopTrainingOnMaxEpisodes(max(todo, 1))]
        if callback is not None:
            callbacks += callback if isinstance(callback, list) else [callback]  # type: ignore[list-item]
        self.chooser.learn(
            total_timesteps=int(max_timesteps),
            callback=CallbackList(callbacks),
            log_interval=log_interval,
            tb_log_name=tb_log_name,
            reset_num_timesteps=reset_num_timesteps,
        )
        return self

    def choose(self, observation: Any, deterministic: bool = True) -> np.ndarray:
        """The chooser's choices (0: value model, 1: regret model) for ``observation``."""
        choice, _ = self.chooser.predict(observation, deterministic=deterministic)
        return np.asarray(choice)

    def predict(
        self,
        observation: Any,
        state: Any = None,
        episode_start: Any = None,
        deterministic: bool = True,
    ) -> tuple[np.ndarray, Any]:
        """Base-env actions, as SB3's ``predict``: the chosen model's greedy action per observation."""
        choice = self.choose(observation, deterministic=deterministic)
        value_action, regret_action = self.env.base_actions(observation)
        return np.where(choice == REGRET_CHOICE, regret_action, value_action), state

    def save(self, path: str | pathlib.Path) -> None:
        """One zip holding the three SB3 models (``value.zip``, ``regret.zip``, ``chooser.zip``)."""
        path = pathlib.Path(path)
        if path.suffix == "":
            path = path.with_suffix(".zip")
        path.parent.mkdir(parents=True, exist_ok=True)
        meta = {"format": _FORMAT, "value_class": _class_path(self.value_model), "regret_class": _class_path(self.regret_model)}
        with zipfile.ZipFile(path, "w") as archive:
            archive.writestr("utility.json", json.dumps(meta))
            for name, model in (("value", self.value_model), ("regret", self.regret_model), ("chooser", self.chooser)):
                buffer = io.BytesIO()
                model.save(buffer)
                archive.writestr(f"{name}.zip", buffer.getvalue())

    @classmethod
    def load(cls, path: str | pathlib.Path, env: gym.Env[Any, Any] | None = None, device: str = "auto") -> RadDRNUtility:
        """Loads :meth:`save`'s zip; pass ``env`` (wrapped for the utility) to train on.

        A missing, damaged or truncated file, or a zip another algorithm saved, gives an
        :class:`~rad_wrappers.error.InvalidArgumentError` naming the path (and what it holds).
        """
        check_saved_model(path, "RadDRNUtility")
        path = pathlib.Path(path)
        if not path.exists() and path.with_suffix(".zip").exists():
            path = path.with_suffix(".zip")
        with zipfile.ZipFile(path) as archive:
            meta = json.loads(archive.read("utility.json"))
            if meta.get("format") != _FORMAT:
                raise InvalidArgumentError(f"{path} is not a RadDRNUtility save (format {meta.get('format')!r})", "path")
            blobs = {name: io.BytesIO(archive.read(f"{name}.zip")) for name in ("value", "regret", "chooser")}
        value = _import_class(meta["value_class"]).load(blobs["value"], device=device)
        regret = _import_class(meta["regret_class"]).load(blobs["regret"], device=device)
        obj = cls.__new__(cls)
        obj.value_model, obj.regret_model = value, regret
        if env is not None:
            _check_utility_env(env)
            obj.env = PolicyChoice(env, value, regret)
        else:
            obj.env = PolicyChoice(_Placeholder(value), value, regret)
        obj.chooser = ChoiceDQN.load(blobs["chooser"], env=obj.env if env is not None else None, device=device)
        return obj


class _Placeholder(gym.Env[Any, Any]):
    """Stands in for the env of a model loaded without one: spaces only, no stepping."""

    def __init__(self, model: Any) -> None:
        self.observation_space = model.observation_space
        self.action_space = model.action_space

    def step(self, action: Any) -> Any:
        raise gym.error.Error("this RadDRNUtility was loaded without an env: pass env= to load() to train")

    def reset(self, *, seed: int | None = None, options: dict[str, Any] | None = None) -> Any:
        raise gym.error.Error("this RadDRNUtility was loaded without an env: pass env= to load() to train")


def _check_n_episodes(n_episodes: Any) -> None:
    check_int(n_episodes, "n_episodes", 1, meaning="the training budget in episodes; the paper uses 500")


def _check_utility_env(env: Any) -> None:
    wrapper = _utility_wrapper(env) if isinstance(env, gym.Env) else None
    if wrapper is None or wrapper.output != "utility":
        found = "not a gymnasium Env" if not isinstance(env, gym.Env) else (
            "no CCERReward" if wrapper is None else f"CCERReward output={wrapper.output!r}"
        )
        raise InvalidArgumentError(
            f"the conservatism trick maximises env_reward − beta·ccer_regret, but `env` has {found}: "
            "wrap it with RadDRNUtility.wrap(env, oracle, eps, beta=...) (a CCERReward with output='utility')",
            "env",
        )
