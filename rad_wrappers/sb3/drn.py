"""RAD-DRN (section 4.2, algorithm 1 of the paper) as a stable-baselines3 DQN.

RAD-DRN learns the CCER q-regret

    ``δ(z, a) = R(z, a) − min_{s∈N(z)} R(s, a) + γ·E_{z'}[min_a' δ(z', a')]``

with DQN's machinery (replay buffer, target network, ε-greedy exploration), regressing on
``y = r + γ·min_a' δ̂(z', a'; w⁻)`` where the reward ``r`` is the per-step regret, and acts by
``argmin_a δ(z, a)``. The env supplies the regret: wrap it with
``CCERReward(env, oracle, eps, output="regret")`` (or :meth:`RadDRN.wrap`); RadDRN checks this.

Everything else is SB3's: ``learn``, callbacks, the logger, ``save``/``load``, resuming with
``learn(reset_num_timesteps=False)``. The defaults follow appendix C: learning rate 5e-4, one
64-unit hidden layer for vector observations, the Nature CNN for images.

Example:
    >>> import gymnasium as gym
    >>> import rad_wrappers.envs
    >>> from rad_wrappers.oracles import CallableOracle
    >>> from rad_wrappers.sb3 import RadDRN
    >>> base = gym.make("rad/RiskyPath-v0")
    >>> oracle = CallableOracle(base.unwrapped.reward_of, exact=True)
    >>> env = RadDRN.wrap(base, oracle, eps=base.unwrapped.design_eps, mode="sign", seed=0)
    >>> model = RadDRN("MlpPolicy", env, learning_starts=10, seed=0).learn(50)
    >>> model.policy.q_net.q_net  # one 64-unit hidden layer
    Sequential(
      (0): Linear(in_features=2, out_features=64, bias=True)
      (1): ReLU()
      (2): Linear(in_features=64, out_features=3, bias=True)
    )
"""

from __future__ import annotations

from typing import Any, ClassVar, TypeVar

import gymnasium as gym
import numpy as np
import torch as th
from gymnasium import spaces
from stable_baselines3 import DQN
from stable_baselines3.common.base_class import maybe_make_env
from stable_baselines3.common.policies import BasePolicy
from stable_baselines3.common.type_aliases import GymEnv, MaybeCallback, PyTorchObs, Schedule
from stable_baselines3.common.vec_env import VecEnv, VecEnvWrapper
from stable_baselines3.dqn.policies import CnnPolicy, DQNPolicy, MultiInputPolicy
from torch.nn import functional as F

from rad_wrappers.ccer import CCERReward
from rad_wrappers.error import InvalidArgumentError, SpaceNotSupportedError
from rad_wrappers.sb3._saved import check_saved_model
from rad_wrappers.validation import check_choice

__all__ = ["RadDRN", "RegretMlpPolicy", "RegretCnnPolicy", "RegretMultiInputPolicy"]

SelfRadDRN = TypeVar("SelfRadDRN", bound="RadDRN")

_LOSSES = ("mse", "huber")
#: Appendix C: "a linear input layer, a 64x hidden layer, and a fully connected output layer".
VECTOR_NET_ARCH = [64]


class _ArgminRegret:
    """Greedy action of a q-regret network: the action of least regret.

    ``argmin_policy = True`` tells :func:`rad_wrappers.victims.from_sb3` (and anything else that scores
    a DQN policy's network) that the greedy action is the ``argmin``, not SB3's ``argmax``.
    """

    argmin_policy: ClassVar[bool] = True
    q_net: Any

    def _predict(self, obs: PyTorchObs, deterministic: bool = True) -> th.Tensor:
        return self.q_net(obs).argmin(dim=1).reshape(-1)


class RegretMlpPolicy(_ArgminRegret, DQNPolicy):
    """SB3's DQN ``MlpPolicy`` whose network estimates ``δ(z, a)`` and acts by ``argmin``."""


class RegretCnnPolicy(_ArgminRegret, CnnPolicy):
    """SB3's DQN ``CnnPolicy`` (Nature CNN) whose network estimates ``δ(z, a)`` and acts by ``argmin``."""


class RegretMultiInputPolicy(_ArgminRegret, MultiInputPolicy):
    """SB3's DQN ``MultiInputPolicy`` whose network estimates ``δ(z, a)`` and acts by ``argmin``."""


def _is_image_policy(policy: Any) -> bool:
    return policy == "CnnPolicy" or (isinstance(policy, type) and issubclass(policy, CnnPolicy))


def _check_discrete_actions(env: Any) -> None:
    """A :class:`SpaceNotSupportedError` naming the env's action space unless it is Discrete (SB3's DQN asserts)."""
    space = getattr(env, "action_space", None)
    if space is not None and not isinstance(space, spaces.Discrete):
        raise SpaceNotSupportedError(
            f"RadDRN picks argmin over a Discrete action set, but the env's action space is {space}: "
            "for continuous (Box) actions use RAD-PPO (rad_wrappers.sb3.RadPPO, `rad train --algo rad-ppo`)",
            "env",
        )


def regret_outputs(env: VecEnv) -> list[str | None]:
    """Per member of a vec env, the ``output`` of its :class:`CCERReward`, or of a
    :class:`~rad_wrappers.sb3.VecCCERReward` over all members (``None`` if it has none)."""
    from rad_wrappers.sb3.vec import VecCCERReward

    layer: Any = env
    while isinstance(layer, VecEnvWrapper):
        if isinstance(layer, VecCCERReward):
            return [layer.output] * env.num_envs
        layer = layer.venv
    wrapped = env.env_is_wrapped(CCERReward)
    outputs = env.get_attr("output") if any(wrapped) else [None] * env.num_envs
    return [out if w else None for w, out in zip(wrapped, outputs)]


class RadDRN(DQN):
    """RAD-DRN: a DQN on the CCER regret that minimises it (algorithm 1 of the paper).

    Takes every argument of :class:`stable_baselines3.DQN` (by keyword after ``learning_rate``); the differences:

    - the target is ``r + γ·min_a' δ̂(z', a'; w⁻)`` and the greedy action ``argmin_a δ(z, a)``
      (``policy_aliases`` map ``"MlpPolicy"``/``"CnnPolicy"``/``"MultiInputPolicy"`` to the
      argmin policies of this module);
    - the env's reward must be the per-step regret: a :class:`~rad_wrappers.CCERReward` with
      ``output="regret"`` somewhere in each member's wrapper stack, or a
      :class:`~rad_wrappers.sb3.VecCCERReward` with ``output="regret"`` over the vec env (else
      :class:`~rad_wrappers.error.InvalidArgumentError`; ``require_regret_env=False`` skips the
      check for a regret signal of your own);
    - defaults from appendix C: ``learning_rate=5e-4``, ``net_arch=[64]`` for vector observations
      (the Nature CNN, no extra hidden layer, for ``"CnnPolicy"``);
    - ``loss``: ``"mse"`` (algorithm 1's squared error, default) or ``"huber"`` (SB3 DQN's).

    The episode return SB3 logs as ``rollout/ep_rew_mean`` is the episode's summed regret;
    ``train/q_regret`` is the mean estimate ``δ(z, a)`` over each batch.
    """

    policy_aliases: ClassVar[dict[str, type[BasePolicy]]] = {
        "MlpPolicy": RegretMlpPolicy,
        "CnnPolicy": RegretCnnPolicy,
        "MultiInputPolicy": RegretMultiInputPolicy,
    }

    def __init__(
        self,
        policy: str | type[DQNPolicy],
        env: GymEnv | str,
        learning_rate: float | Schedule = 5e-4,
        *,
        loss: str = "mse",
        require_regret_env: bool = True,
        policy_kwargs: dict[str, Any] | None = None,
        **kwargs: Any,
    ) -> None:
        check_choice(loss, "loss", _LOSSES)
        if env is not None:
            env = maybe_make_env(env, kwargs.get("verbose", 0))
            _check_discrete_actions(env)
        policy_kwargs = dict(policy_kwargs or {})
        if not _is_image_policy(policy):
            policy_kwargs.setdefault("net_arch", list(VECTOR_NET_ARCH))
        self.loss = loss
        self.require_regret_env = bool(require_regret_env)
        super().__init__(policy, env, learning_rate, policy_kwargs=policy_kwargs, **kwargs)
        if kwargs.get("_init_setup_model", True):  # SB3's load checks in set_env/learn, once its data is restored
            self._check_regret_env(self.env)

    @staticmethod
    def wrap(env: gym.Env[Any, Any] | str, oracle: Any = "auto", eps: float | np.ndarray = 3 / 255, k: int = 10, **kwargs: Any) -> CCERReward:
        """``env`` (or ``gym.make(env)``) wrapped to pay the CCER regret, as RAD-DRN trains on.

        Args:
            env: an env or an env id.
            oracle: the reward oracle (``"auto"``: :func:`rad_wrappers.oracles.for_env`).
            eps: neighbourhood radius (the paper: 3/255).
            k: neighbours per step (the paper: 10).
            **kwargs: the other arguments of :class:`~rad_wrappers.CCERReward` (``seed``, ``mode``, ...).
        """
        if kwargs.get("output", "regret") != "regret":
            raise InvalidArgumentError(f"RAD-DRN trains on output='regret', got output={kwargs['output']!r}", "output")
        kwargs.pop("output", None)
        if isinstance(env, str):
            env = gym.make(env)
        return CCERReward(env, oracle, eps, k=k, output="regret", **kwargs)

    def _check_regret_env(self, env: VecEnv | None) -> None:
        if env is None or not self.require_regret_env:
            return
        outputs = regret_outputs(env)
        if any(out != "regret" for out in outputs):
            found = sorted({str(out) for out in outputs})
            raise InvalidArgumentError(
                f"RAD-DRN learns from the CCER regret, but the env's reward is not it (CCERReward output: {found}): "
                "wrap the env with rad_wrappers.CCERReward(env, oracle, eps, output='regret') or RadDRN.wrap(env, oracle, eps); "
                "pass require_regret_env=False if the reward already is a regret",
                "env",
            )

    @classmethod
    def load(  # type: ignore[override]
        cls: type[SelfRadDRN], path: Any, env: GymEnv | None = None, device: th.device | str = "auto", **kwargs: Any
    ) -> SelfRadDRN:
        """SB3's ``load``, after checking that ``path`` is an intact zip written by a RadDRN
        (:class:`~rad_wrappers.error.InvalidArgumentError` naming the path and what it holds otherwise)."""
        check_saved_model(path, "RadDRN")
        return super().load(path, env=env, device=device, **kwargs)

    def set_env(self, env: GymEnv, force_reset: bool = True) -> None:
        """SB3's ``set_env``, checking that the new env pays the regret."""
        _check_discrete_actions(env)
        super().set_env(env, force_reset=force_reset)
        self._check_regret_env(self.env)

    def _setup_learn(self, total_timesteps: int, *args: Any, **kwargs: Any) -> Any:
        self._check_regret_env(self.env)
        return super()._setup_learn(total_timesteps, *args, **kwargs)

    def train(self, gradient_steps: int, batch_size: int = 100) -> None:
        """Algorithm 1's update: regress ``δ(z, a)`` on ``r + γ·min_a' δ̂(z', a'; w⁻)``."""
        self.policy.set_training_mode(True)
        self._update_learning_rate(self.policy.optimizer)
        losses, estimates = [], []
        for _ in range(gradient_steps):
            batch = self.replay_buffer.sample(batch_size, env=self._vec_normalize_env)  # type: ignore[union-attr]
            discounts = batch.discounts if batch.discounts is not None else self.gamma
            with th.no_grad():
                next_regret = self.q_net_target(batch.next_observations).min(dim=1).values.reshape(-1, 1)
                target = batch.rewards + (1 - batch.dones) * discounts * next_regret
            current = th.gather(self.q_net(batch.observations), dim=1, index=batch.actions.long())
            loss = F.mse_loss(current, target) if self.loss == "mse" else F.smooth_l1_loss(current, target)
            losses.append(loss.item())
            estimates.append(current.mean().item())
            self.policy.optimizer.zero_grad()
            loss.backward()
            th.nn.utils.clip_grad_norm_(self.policy.parameters(), self.max_grad_norm)
            self.policy.optimizer.step()
        self._n_updates += gradient_steps
        self.logger.record("train/n_updates", self._n_updates, exclude="tensorboard")
        self.logger.record("train/loss", float(np.mean(losses)))
        self.logger.record("train/q_regret", float(np.mean(estimates)))

    def q_regret(self, observation: np.ndarray) -> np.ndarray:
        """The estimates ``δ(z, a)`` ``[N, actions]`` of a batch of observations (vector or image Boxes)."""
        obs, _ = self.policy.obs_to_tensor(observation)
        with th.no_grad():
            return self.q_net(obs).cpu().numpy()

    def learn(
        self: SelfRadDRN,
        total_timesteps: int,
        callback: MaybeCallback = None,
        log_interval: int = 4,
        tb_log_name: str = "RadDRN",
        reset_num_timesteps: bool = True,
        progress_bar: bool = False,
    ) -> SelfRadDRN:
        return super().learn(
            total_timesteps=total_timesteps,
            callback=callback,
            log_interval=log_interval,
            tb_log_name=tb_log_name,
            reset_num_timesteps=reset_num_timesteps,
            progress_bar=progress_bar,
        )
