"""RAD-PPO: PPO that also minimises the CCER of its policy (section 4.3 of the paper).

RAD-PPO keeps PPO's value critic ``V(z)`` on the env's own reward and adds a
**CCER critic** ``δ^π(z)`` fitted to the per-step contradictory regret
``r^δ_t = R(z_t, a_t) − min R`` (section 4.1). Both critics get a GAE advantage
over the same rollout:

- ``A_t = GAE_λ(r, V)`` on the reward, as PPO;
- ``Â^δ_t = GAE_λ(r^δ, δ)`` on the regret, an estimate of ``δ^π(z_t, a_t) − δ^π(z_t)``,
  so the paper's CCER advantage (eq. 4) is ``A^CCER_t = −Â^δ_t``.

The clipped surrogate is PPO's, on the combined advantage

    ``Ã_t = norm(A_t) + w · norm(A^CCER_t)``

where ``norm`` standardises over the minibatch (only when ``normalize_advantage``, as SB3
does for ``A``) and the weight ``w`` ramps linearly over training (see :meth:`RadPPO.ccer_weight`).

Where the regret comes from (``regret_source``):

- ``"wrapper"`` (default): the env is wrapped with :class:`~rad_wrappers.CCERReward`,
  whose ``info`` carries ``env_reward`` and ``ccer_regret`` for every step. RAD-PPO reads
  the task reward from ``info["env_reward"]`` and the regret from ``info["ccer_regret"]``,
  whatever the wrapper returns as its reward. :meth:`RadPPO.wrap` builds that wrapper with
  ``output="utility", beta=0`` so the returned reward, and hence the ``Monitor`` episode
  returns SB3 logs, is the env's own reward.
- ``"qproxy"``: the env is the plain env and the minimum reward comes from a learned
  worst-case Q proxy, :class:`~rad_wrappers.sb3.qproxy.QProxyOracle` (how the authors' released
  MuJoCo code estimates it); see that module for the estimate. RAD-PPO wraps its env in
  :class:`~rad_wrappers.sb3.qproxy.QProxyRegret`, which writes the proxy's regret into ``info``
  as the CCER wrapper does, and adds a :class:`~rad_wrappers.sb3.qproxy.QProxyCallback` that fits
  the proxy on each rollout.

When an episode terminates (not at a time limit), the regret after it is zero by default
(``terminal_regret="zero"``, the paper's definition), so ending an episode early also ends its
regret; ``terminal_regret="bootstrap"`` bootstraps it with the CCER critic as at a time limit.

Either way RAD-PPO reads the regret from ``info`` only (one route): PPO's own
``collect_rollouts`` runs on the env seen through a thin reader that stores each step's
``info["ccer_regret"]`` and the CCER critic's value in the rollout buffer.
"""

from __future__ import annotations

from typing import Any, ClassVar, Generator, NamedTuple, TypeVar

import numpy as np
import torch as th
from gymnasium import spaces
from stable_baselines3 import PPO
from stable_baselines3.common.buffers import RolloutBuffer
from stable_baselines3.common.callbacks import BaseCallback, ConvertCallback
from stable_baselines3.common.policies import ActorCriticCnnPolicy, ActorCriticPolicy, BasePolicy, MultiInputActorCriticPolicy
from stable_baselines3.common.preprocessing import preprocess_obs
from stable_baselines3.common.torch_layers import create_mlp
from stable_baselines3.common.type_aliases import GymEnv, MaybeCallback, Schedule
from stable_baselines3.common.utils import explained_variance, obs_as_tensor
from stable_baselines3.common.vec_env import VecEnv, VecEnvWrapper, VecNormalize
from stable_baselines3.common.vec_env.base_vec_env import VecEnvStepReturn
from torch import nn
from torch.nn import functional as F

from rad_wrappers.ccer import CCER_REGRET, ENV_REWARD
from rad_wrappers.error import InvalidArgumentError, SpaceNotSupportedError
from rad_wrappers.sb3._saved import check_saved_model
from rad_wrappers.schedules import ccer_weight
from rad_wrappers.validation import check_choice, check_int, check_real

__all__ = ["RadPPO", "CCERCritic", "RegretRolloutBuffer", "RegretRolloutBufferSamples"]

SelfRadPPO = TypeVar("SelfRadPPO", bound="RadPPO")

_REGRET_SOURCES = ("wrapper", "qproxy")
_TERMINAL_REGRETS = ("zero", "bootstrap")
_INFO_KEYS = (ENV_REWARD, CCER_REGRET)


# --------------------------------------------------------------------------- rollout buffer


class RegretRolloutBufferSamples(NamedTuple):
    """A minibatch of :class:`RegretRolloutBuffer`: SB3's fields, then the regret's."""

    observations: th.Tensor
    actions: th.Tensor
    old_values: th.Tensor
    old_log_prob: th.Tensor
    advantages: th.Tensor
    returns: th.Tensor
    old_regret_values: th.Tensor
    regret_advantages: th.Tensor
    regret_returns: th.Tensor


def regret_gae(
    regrets: np.ndarray,
    regret_values: np.ndarray,
    episode_starts: np.ndarray,
    last_regret_values: np.ndarray,
    dones: np.ndarray,
    gamma: float,
    gae_lambda: float,
) -> np.ndarray:
    """GAE(λ) advantages ``[T, N]`` of the regret signal against the CCER critic.

    The same recursion as SB3's reward GAE: ``d_t = r^δ_t + γ·δ(z_{t+1})·(1 − done) − δ(z_t)``,
    ``Â_t = d_t + γλ·(1 − done)·Â_{t+1}``.
    """
    steps = regrets.shape[0]
    advantages = np.zeros_like(regrets)
    last = np.zeros(regrets.shape[1], dtype=np.float32)
    for step in reversed(range(steps)):
        if step == steps - 1:
            non_terminal = 1.0 - dones.astype(np.float32)
            next_values = last_regret_values
        else:
            non_terminal = 1.0 - episode_starts[step + 1]
            next_values = regret_values[step + 1]
        delta = regrets[step] + gamma * next_values * non_terminal - regret_values[step]
        last = delta + gamma * gae_lambda * non_terminal * last
        advantages[step] = last
    return advantages


class RegretRolloutBuffer(RolloutBuffer):
    """SB3's :class:`~stable_baselines3.common.buffers.RolloutBuffer` that also keeps the regret.

    Per step it stores the regret ``r^δ_t`` and the CCER critic's ``δ(z_t)``; after the rollout,
    :meth:`compute_regret_returns_and_advantage` fills ``regret_advantages`` (GAE on the regret)
    and ``regret_returns`` (the critic's TD(λ) target). With ``keep_transitions`` it also keeps
    the next observation and whether the episode terminated there (what
    :class:`~rad_wrappers.sb3.qproxy.QProxyOracle` learns from).
    """

    regrets: np.ndarray
    regret_values: np.ndarray
    regret_advantages: np.ndarray
    regret_returns: np.ndarray

    _REGRET_TENSORS = ("regret_values", "regret_advantages", "regret_returns")

    def __init__(self, *args: Any, keep_transitions: bool = False, **kwargs: Any) -> None:
        self.keep_transitions = keep_transitions
        super().__init__(*args, **kwargs)

    def reset(self) -> None:
        #: The CCER critic's values at the observations after the last step (set while the rollout is read).
        self.last_regret_values: th.Tensor | None = None
        shape = (self.buffer_size, self.n_envs)
        self.regrets = np.zeros(shape, dtype=np.float32)
        self.regret_values = np.zeros(shape, dtype=np.float32)
        self.regret_advantages = np.zeros(shape, dtype=np.float32)
        self.regret_returns = np.zeros(shape, dtype=np.float32)
        if self.keep_transitions:
            self.next_observations = np.zeros((self.buffer_size, self.n_envs, *self.obs_shape), dtype=self.observation_space.dtype)
            self.env_actions = np.zeros((self.buffer_size, self.n_envs, self.action_dim), dtype=np.float64)
            self.env_rewards = np.zeros(shape, dtype=np.float64)
            self.terminations = np.zeros(shape, dtype=np.float32)
        super().reset()

    def add_regret(self, regret: np.ndarray, regret_value: th.Tensor) -> None:
        """Store the regret of the step about to be :meth:`add`-ed and the critic's value there."""
        self.regrets[self.pos] = np.asarray(regret, dtype=np.float32).reshape(self.n_envs)
        self.regret_values[self.pos] = regret_value.clone().cpu().numpy().flatten()

    def add_transition(self, env_actions: np.ndarray, env_rewards: np.ndarray, next_obs: np.ndarray, terminated: np.ndarray) -> None:
        """Store what the env did with the step about to be :meth:`add`-ed (``keep_transitions`` only)."""
        self.env_actions[self.pos] = np.asarray(env_actions, dtype=np.float64).reshape(self.n_envs, self.action_dim)
        self.env_rewards[self.pos] = np.asarray(env_rewards, dtype=np.float64).reshape(self.n_envs)
        self.next_observations[self.pos] = np.asarray(next_obs).reshape((self.n_envs, *self.obs_shape))
        self.terminations[self.pos] = np.asarray(terminated, dtype=np.float32)

    def compute_returns_and_advantage(self, last_values: th.Tensor, dones: np.ndarray) -> None:
        """SB3's GAE on the reward, then :meth:`compute_regret_returns_and_advantage` with the CCER critic's
        values after the last step (stored while RAD-PPO read the rollout)."""
        super().compute_returns_and_advantage(last_values, dones)
        if self.last_regret_values is None:
            raise InvalidArgumentError(
                "RegretRolloutBuffer holds no regrets for this rollout: it is filled by RadPPO's collect_rollouts, "
                "which reads info['ccer_regret'] at every step; use it with RadPPO",
                "rollout_buffer",
            )
        self.compute_regret_returns_and_advantage(self.last_regret_values, dones)

    def compute_regret_returns_and_advantage(self, last_regret_values: th.Tensor, dones: np.ndarray) -> None:
        """GAE on the regret (``regret_advantages``) and the critic's target ``regret_returns``."""
        last = last_regret_values.clone().cpu().numpy().flatten()
        self.regret_advantages = regret_gae(
            self.regrets, self.regret_values, self.episode_starts, last, dones, self.gamma, self.gae_lambda
        )
        self.regret_returns = self.regret_advantages + self.regret_values

    def get(self, batch_size: int | None = None) -> Generator[RegretRolloutBufferSamples, None, None]:  # type: ignore[override]
        assert self.full, "the rollout buffer is not full yet"
        if not self.generator_ready:
            for name in self._REGRET_TENSORS:
                self.__dict__[name] = self.swap_and_flatten(self.__dict__[name])
        yield from super().get(batch_size)  # type: ignore[misc]

    def _get_samples(self, batch_inds: np.ndarray, env: VecNormalize | None = None) -> RegretRolloutBufferSamples:  # type: ignore[override]
        base = super()._get_samples(batch_inds, env)
        extra = tuple(self.to_torch(self.__dict__[name][batch_inds].flatten()) for name in self._REGRET_TENSORS)
        return RegretRolloutBufferSamples(*base, *extra)


# --------------------------------------------------------------------------- the CCER critic


class CCERCritic(nn.Module):
    """The CCER critic ``δ^π(z)``: a separate small network, not a head on the value critic.

    Regrets are orders of magnitude smaller than returns (~0.01 per step on Hopper-v5 at
    eps = 3/255, against ~1 of reward), so a head sharing the value trunk would learn almost
    nothing from its share of the gradient; a network of its own, with its own optimiser,
    learns at its own scale. It has its own instance of the policy's features extractor
    (a CNN for images) followed by an MLP (``net_arch``, default ``[64, 64]``) and one output.

    Args:
        policy: the PPO policy whose features extractor kind and optimiser class are copied.
        net_arch: hidden widths of the MLP.
        lr: the initial learning rate (RAD-PPO follows the policy's schedule).
    """

    def __init__(self, policy: BasePolicy, net_arch: list[int], lr: float) -> None:
        super().__init__()
        self.observation_space = policy.observation_space
        self.normalize_images = policy.normalize_images
        self.features_extractor = policy.make_features_extractor()
        activation = getattr(policy, "activation_fn", nn.Tanh)
        self.net = nn.Sequential(*create_mlp(self.features_extractor.features_dim, 1, list(net_arch), activation))
        self.optimizer = policy.optimizer_class(self.parameters(), lr=lr, **policy.optimizer_kwargs)  # type: ignore[call-arg]

    def forward(self, obs: th.Tensor) -> th.Tensor:
        features = self.features_extractor(preprocess_obs(obs, self.observation_space, normalize_images=self.normalize_images))
        return self.net(features).flatten()


# --------------------------------------------------------------------------- RAD-PPO


def _critic_seed(seed: int | None) -> int:
    """The CCER critic's initialisation seed: derived from the algorithm's seed, fresh when it has none."""
    entropy = [int(seed), 0xCCE5] if seed is not None else None
    return int(np.random.SeedSequence(entropy).generate_state(1, np.uint32)[0])


class _InfoRegret(VecEnvWrapper):
    """RAD-PPO's view of its env during a rollout: each step's regret goes from ``info`` to the buffer.

    PPO's own ``collect_rollouts`` steps this view. At each step it reads ``info["env_reward"]`` and
    ``info["ccer_regret"]`` (:meth:`RadPPO._regret_from_infos`), stores the regret and the CCER
    critic's value of the observation acted on in the :class:`RegretRolloutBuffer`, bootstraps a
    time-limited episode's regret with the critic as PPO bootstraps its reward (a terminated one's too
    with ``terminal_regret="bootstrap"``), and returns the
    env's reward (at the scale PPO's critic learns) as the step's reward.
    """

    def __init__(self, venv: VecEnv, model: "RadPPO") -> None:
        super().__init__(venv)
        self.model = model
        self._values: th.Tensor | None = None
        self._actions: np.ndarray | None = None

    def reset(self) -> Any:
        self._values = None
        return self.venv.reset()

    def step_async(self, actions: np.ndarray) -> None:
        self._actions = actions
        self.venv.step_async(actions)

    def _critic(self, obs: Any) -> th.Tensor:
        with th.no_grad():
            return self.model.ccer_critic(obs_as_tensor(obs, self.model.device))

    def step_wait(self) -> VecEnvStepReturn:
        model, buf = self.model, self.model.rollout_buffer
        values = self._values if self._values is not None else self._critic(model._last_obs)
        new_obs, rewards, dones, infos = self.venv.step_wait()
        env_rewards, regrets = model._regret_from_infos(infos)
        regrets = regrets.astype(np.float32)
        for idx, done in enumerate(dones):
            # A time limit is not a terminal state: bootstrap the regret as PPO bootstraps the reward (SB3 issue #633).
            # With terminal_regret="bootstrap" a termination is bootstrapped too, so ending the episode stops no regret.
            truncated = infos[idx].get("TimeLimit.truncated", False)
            if done and infos[idx].get("terminal_observation") is not None and (truncated or model.terminal_regret == "bootstrap"):
                terminal_obs = model.policy.obs_to_tensor(infos[idx]["terminal_observation"])[0]
                with th.no_grad():
                    regrets[idx] += model.gamma * float(model.ccer_critic(terminal_obs)[0])  # type: ignore[arg-type]
        buf.add_regret(regrets, values)
        if buf.keep_transitions:
            next_obs = np.array(new_obs, copy=True)
            terminated = np.zeros(len(dones), dtype=bool)
            for idx, done in enumerate(dones):
                if done:
                    terminated[idx] = not infos[idx].get("TimeLimit.truncated", False)
                    if infos[idx].get("terminal_observation") is not None:
                        next_obs[idx] = infos[idx]["terminal_observation"]
            buf.add_transition(self._actions, env_rewards, next_obs, terminated)  # type: ignore[arg-type]
        self._values = self._critic(new_obs)
        buf.last_regret_values = self._values
        return new_obs, model._scaled_like_rewards(env_rewards).astype(np.float32), dones, infos


class RadPPO(PPO):
    """RAD-PPO: SB3's PPO with a CCER critic and the CCER advantage (section 4.3 of the paper).

    Everything PPO takes is accepted and means the same; the defaults are SB3's PPO defaults
    with ``net_arch=[256, 256]`` (appendix C). The additions:

    Args:
        regret_source: ``"wrapper"``: read ``info["env_reward"]`` and ``info["ccer_regret"]``
            from a :class:`~rad_wrappers.CCERReward`-wrapped env (see :meth:`wrap`);
            ``"qproxy"``: a plain env, the minimum reward from a learned worst-case Q proxy
            (:class:`~rad_wrappers.sb3.qproxy.QProxyOracle`).
        ccer_weight_max: ``w_max``, the weight of ``norm(A^CCER)`` at the end of the ramp
            (0.8, the authors' ``q_weight``).
        ccer_weight_ramp: the fraction of each ``learn`` call over which ``w`` rises linearly from
            0 to ``w_max`` (1.0: the whole call, the authors' ``linear`` schedule; 0: constant ``w_max``).
        ccer_critic_arch: hidden widths of the CCER critic's MLP.
        terminal_regret: what the regret is after an episode *terminates* (a time limit is always
            bootstrapped): ``"zero"`` (the paper's and the authors' definition: the regret stops with the
            episode, so ending an episode early also ends its regret, and the CCER advantage favours the
            actions that do) or ``"bootstrap"`` (the CCER critic's value of the terminal observation, as at a
            time limit: a termination neither escapes regret nor adds any, and whether to end the episode is
            left to the reward). See docs/rad-ppo.md, "Termination".
        qproxy: the :class:`~rad_wrappers.sb3.qproxy.QProxyOracle` to use with ``regret_source="qproxy"``;
            ``None`` builds one from ``qproxy_kwargs`` for the env's spaces. The env is then seen through
            :class:`~rad_wrappers.sb3.qproxy.QProxyRegret` (``get_env()`` returns it) and ``learn`` runs a
            :class:`~rad_wrappers.sb3.qproxy.QProxyCallback` first, which fits the proxy on each rollout.
        qproxy_kwargs: arguments of the proxy built when ``qproxy`` is ``None`` (``eps``, ``k``, ``hidden``, ...).

    Example:
        >>> import gymnasium as gym
        >>> import numpy as np
        >>> import rad_wrappers as rw
        >>> from rad_wrappers.sb3.ppo import RadPPO
        >>> oracle = rw.oracles.CallableOracle(lambda obs, act: 1.0 - np.abs(obs[:, 2]))
        >>> env = RadPPO.wrap(gym.make("CartPole-v1"), oracle, eps=0.05, k=10, seed=0)
        >>> model = RadPPO("MlpPolicy", env, n_steps=64, batch_size=32, n_epochs=1, seed=0).learn(128)
        >>> model.num_timesteps, round(model.ccer_weight(1.0), 2)
        (128, 0.8)
    """

    policy_aliases: ClassVar[dict[str, type[BasePolicy]]] = {
        "MlpPolicy": ActorCriticPolicy,
        "CnnPolicy": ActorCriticCnnPolicy,
        "MultiInputPolicy": MultiInputActorCriticPolicy,
    }
    rollout_buffer: RegretRolloutBuffer
    ccer_critic: CCERCritic

    def __init__(
        self,
        policy: str | type[ActorCriticPolicy],
        env: GymEnv | str,
        learning_rate: float | Schedule = 3e-4,
        n_steps: int = 2048,
        batch_size: int = 64,
        n_epochs: int = 10,
        gamma: float = 0.99,
        gae_lambda: float = 0.95,
        clip_range: float | Schedule = 0.2,
        clip_range_vf: float | Schedule | None = None,
        normalize_advantage: bool = True,
        ent_coef: float = 0.0,
        vf_coef: float = 0.5,
        max_grad_norm: float = 0.5,
        use_sde: bool = False,
        sde_sample_freq: int = -1,
        target_kl: float | None = None,
        stats_window_size: int = 100,
        tensorboard_log: str | None = None,
        policy_kwargs: dict[str, Any] | None = None,
        verbose: int = 0,
        seed: int | None = None,
        device: th.device | str = "auto",
        regret_source: str = "wrapper",
        ccer_weight_max: float = 0.8,
        ccer_weight_ramp: float = 1.0,
        ccer_critic_arch: list[int] | tuple[int, ...] = (64, 64),
        terminal_regret: str = "zero",
        qproxy: Any = None,
        qproxy_kwargs: dict[str, Any] | None = None,
        _init_setup_model: bool = True,
    ) -> None:
        self.regret_source = check_choice(regret_source, "regret_source", _REGRET_SOURCES)
        self.terminal_regret = check_choice(terminal_regret, "terminal_regret", _TERMINAL_REGRETS)
        self.ccer_weight_max = check_real(ccer_weight_max, "ccer_weight_max", 0.0, meaning="the final weight of the CCER advantage")
        self.ccer_weight_ramp = check_real(ccer_weight_ramp, "ccer_weight_ramp", 0.0, 1.0, meaning="a fraction of training")
        if isinstance(ccer_critic_arch, (str, bytes)) or not isinstance(ccer_critic_arch, (list, tuple)):
            raise InvalidArgumentError(f"`ccer_critic_arch` must be a list of positive layer widths, got {ccer_critic_arch!r}", "ccer_critic_arch")
        self.ccer_critic_arch = [check_int(h, "ccer_critic_arch", 1, meaning="each hidden layer's width") for h in ccer_critic_arch]
        self.qproxy = qproxy
        self.qproxy_kwargs = dict(qproxy_kwargs or {})
        policy_kwargs = dict(policy_kwargs or {})
        policy_kwargs.setdefault("net_arch", [256, 256])
        super().__init__(
            policy,
            env,
            learning_rate=learning_rate,
            n_steps=n_steps,
            batch_size=batch_size,
            n_epochs=n_epochs,
            gamma=gamma,
            gae_lambda=gae_lambda,
            clip_range=clip_range,
            clip_range_vf=clip_range_vf,
            normalize_advantage=normalize_advantage,
            ent_coef=ent_coef,
            vf_coef=vf_coef,
            max_grad_norm=max_grad_norm,
            use_sde=use_sde,
            sde_sample_freq=sde_sample_freq,
            rollout_buffer_class=RegretRolloutBuffer,
            rollout_buffer_kwargs={"keep_transitions": regret_source == "qproxy"},
            target_kl=target_kl,
            stats_window_size=stats_window_size,
            tensorboard_log=tensorboard_log,
            policy_kwargs=policy_kwargs,
            verbose=verbose,
            seed=seed,
            device=device,
            _init_setup_model=False,
        )
        if _init_setup_model:
            self._setup_model()

    # ---------------------------------------------------------------- construction

    @staticmethod
    def wrap(env: Any, oracle: Any = "auto", eps: float | np.ndarray = 3 / 255, k: int = 10, **kwargs: Any) -> Any:
        """``env`` inside a :class:`~rad_wrappers.CCERReward` set up for RAD-PPO.

        The wrapper returns the env's own reward (``output="utility"`` with ``beta=0``) and puts
        the regret in ``info["ccer_regret"]``, so SB3's episode statistics stay the task's.

        Args:
            env: a gymnasium env.
            oracle, eps, k: as for :class:`~rad_wrappers.CCERReward` (the paper's ``eps=3/255``, ``K=10``).
            **kwargs: other :class:`~rad_wrappers.CCERReward` arguments (``seed``, ``norm``, ...).
        """
        from rad_wrappers.ccer import CCERReward

        for fixed in ("output", "beta"):
            if fixed in kwargs:
                raise InvalidArgumentError(
                    f"RadPPO.wrap sets `{fixed}` itself (the reward stays the env's); build CCERReward directly to choose it", fixed
                )
        return CCERReward(env, oracle, eps=eps, k=k, output="utility", beta=0.0, **kwargs)

    def _setup_model(self) -> None:
        if isinstance(self.observation_space, spaces.Dict):
            raise SpaceNotSupportedError(
                "RadPPO serves Box and Discrete observation spaces; flatten a Dict observation space first "
                "(gymnasium.wrappers.FlattenObservation)",
                "env",
            )
        self.rollout_buffer_class = RegretRolloutBuffer
        self.rollout_buffer_kwargs = {"keep_transitions": self.regret_source == "qproxy"}
        super()._setup_model()
        # The critic draws its initial weights from a stream of its own: the global torch RNG, which
        # samples the policy's actions, is left where PPO leaves it, so with w = 0 RAD-PPO replays PPO.
        with th.random.fork_rng(devices=[]):
            th.manual_seed(_critic_seed(self.seed))
            self.ccer_critic = CCERCritic(self.policy, self.ccer_critic_arch, self.lr_schedule(1.0)).to(self.device)
        if self.regret_source == "qproxy":
            self._setup_qproxy()
            self._wrap_qproxy_env()

    def _wrap_qproxy_env(self) -> None:
        """With ``regret_source="qproxy"``: the env, seen through :class:`~rad_wrappers.sb3.qproxy.QProxyRegret`."""
        from rad_wrappers.sb3.qproxy import QProxyRegret, find_qproxy_env

        if self.env is not None and find_qproxy_env(self.env) is None:
            self.env = QProxyRegret(self.env, self.qproxy, self._env_actions)

    def set_env(self, env: GymEnv, force_reset: bool = True) -> None:
        """SB3's ``set_env``; with ``regret_source="qproxy"`` the env is seen through the proxy's regret wrapper."""
        super().set_env(env, force_reset=force_reset)
        if self.regret_source == "qproxy":
            self._wrap_qproxy_env()

    def learn(
        self: SelfRadPPO,
        total_timesteps: int,
        callback: MaybeCallback = None,
        log_interval: int = 1,
        tb_log_name: str = "PPO",
        reset_num_timesteps: bool = True,
        progress_bar: bool = False,
    ) -> SelfRadPPO:
        """PPO's ``learn``; with ``regret_source="qproxy"`` a :class:`~rad_wrappers.sb3.qproxy.QProxyCallback`
        runs first among the callbacks and fits the proxy on every rollout."""
        if self.regret_source == "qproxy":
            from rad_wrappers.sb3.qproxy import QProxyCallback

            if callback is None:
                rest: list[BaseCallback] = []
            elif isinstance(callback, list):
                rest = list(callback)
            elif isinstance(callback, BaseCallback):
                rest = [callback]
            else:
                rest = [ConvertCallback(callback)]
            callback = [QProxyCallback(), *rest]
        return super().learn(
            total_timesteps, callback=callback, log_interval=log_interval, tb_log_name=tb_log_name,
            reset_num_timesteps=reset_num_timesteps, progress_bar=progress_bar,
        )  # fmt: skip

    @classmethod
    def load(  # type: ignore[override]
        cls: type[SelfRadPPO], path: Any, env: GymEnv | None = None, device: th.device | str = "auto", **kwargs: Any
    ) -> SelfRadPPO:
        """SB3's ``load``, after checking that ``path`` is an intact zip written by a RadPPO
        (:class:`~rad_wrappers.error.InvalidArgumentError` naming the path and what it holds otherwise)."""
        check_saved_model(path, "RadPPO")
        return super().load(path, env=env, device=device, **kwargs)

    def _setup_qproxy(self) -> None:
        from rad_wrappers.sb3.qproxy import QProxyOracle

        if self.qproxy is None:
            kwargs = dict(self.qproxy_kwargs)
            kwargs.setdefault("gamma", self.gamma)
            if self.seed is not None:
                kwargs.setdefault("seed", int(self.seed))
            self.qproxy = QProxyOracle(self.observation_space, self.action_space, **kwargs)
        elif not isinstance(self.qproxy, QProxyOracle):
            raise InvalidArgumentError(
                f"`qproxy` must be a QProxyOracle (or None to build one), got {type(self.qproxy).__name__}", "qproxy"
            )

    def _excluded_save_params(self) -> list[str]:
        return super()._excluded_save_params() + ["ccer_critic", "qproxy"]

    def _get_torch_save_params(self) -> tuple[list[str], list[str]]:
        state_dicts, tensors = super()._get_torch_save_params()
        state_dicts = state_dicts + ["ccer_critic", "ccer_critic.optimizer"]
        if self.regret_source == "qproxy":
            state_dicts = state_dicts + ["qproxy.module", "qproxy.optimizer"]
        return state_dicts, tensors

    # ---------------------------------------------------------------- the weight ramp

    def ccer_weight(self, elapsed: float) -> float:
        """The weight ``w`` of ``norm(A^CCER)`` after a fraction ``elapsed`` ∈ [0, 1] of the ``learn`` call.

        ``w = min(1, w_max · min(1, elapsed / ramp))`` (``w = min(1, w_max)`` when ``ramp = 0``): a
        linear rise from 0 to ``w_max`` over the first ``ramp`` of training, capped at 1 as the
        authors' code caps its ``q_weight``. With the defaults (``w_max = 0.8``, ``ramp = 1``) this
        is the authors' ``linear`` schedule ``0.8 · t / T``. ``train`` uses
        ``elapsed = 1 − progress_remaining``, so the first update of a call of ``n`` rollouts
        uses ``w_max / n`` and the last ``w_max``.
        """
        return ccer_weight(elapsed, self.ccer_weight_max, self.ccer_weight_ramp)

    # ---------------------------------------------------------------- rollouts

    def _scaled_like_rewards(self, env_rewards: np.ndarray) -> np.ndarray:
        """``info["env_reward"]`` at the scale PPO's critic learns: under a ``VecNormalize`` that normalises
        rewards, divided by the same running return std it divides the env's rewards by (SB3's
        ``normalize_reward``), as PPO sees them; otherwise as they are."""
        vec = self._vec_normalize_env
        if vec is None or not vec.norm_reward:
            return env_rewards
        return np.asarray(vec.normalize_reward(env_rewards), dtype=np.float64)

    def _regret_from_infos(self, infos: list[dict[str, Any]]) -> tuple[np.ndarray, np.ndarray]:
        """``(env rewards, regrets)`` of one vector step from a CCERReward-wrapped env's infos."""
        rewards = np.empty(len(infos), dtype=np.float64)
        regrets = np.empty(len(infos), dtype=np.float64)
        for i, info in enumerate(infos):
            try:
                rewards[i] = info[ENV_REWARD]
                regrets[i] = info[CCER_REGRET]
            except KeyError:
                missing = [key for key in _INFO_KEYS if key not in info]
                raise InvalidArgumentError(
                    f"RadPPO(regret_source='wrapper') reads info['env_reward'] and info['ccer_regret'] at every step, "
                    f"but env {i}'s info lacks {missing}: wrap the env with RadPPO.wrap(env, oracle, eps, k) "
                    "(or rad_wrappers.CCERReward), or pass regret_source='qproxy' to learn the minimum reward instead",
                    "env",
                ) from None
        return rewards, regrets

    def _env_actions(self, obs: np.ndarray) -> np.ndarray:
        """The policy's deterministic actions at a batch of observations, as the env takes them."""
        with th.no_grad():
            actions = self.policy._predict(obs_as_tensor(obs, self.device), deterministic=True).cpu().numpy()
        shape = tuple(self.action_space.shape or ())
        actions = actions.reshape((-1, *shape))
        if isinstance(self.action_space, spaces.Box):
            if self.policy.squash_output:
                return self.policy.unscale_action(actions)
            return np.clip(actions, self.action_space.low, self.action_space.high)
        return actions

    def collect_rollouts(
        self, env: VecEnv, callback: BaseCallback, rollout_buffer: RolloutBuffer, n_rollout_steps: int
    ) -> bool:
        """PPO's rollout, on ``env`` seen through :class:`_InfoRegret`: each step's ``info["ccer_regret"]``
        and the CCER critic's value go to the buffer, and its regret GAE follows PPO's reward GAE."""
        if not isinstance(rollout_buffer, RegretRolloutBuffer):
            raise InvalidArgumentError(
                f"RadPPO's rollout buffer must be a RegretRolloutBuffer, got {type(rollout_buffer).__name__}", "rollout_buffer"
            )
        return super().collect_rollouts(_InfoRegret(env, self), callback, rollout_buffer, n_rollout_steps)

    # ---------------------------------------------------------------- training

    def train(self) -> None:
        """PPO's update on ``norm(A) + w·norm(A^CCER)``, and a regression step of the CCER critic per minibatch."""
        self.policy.set_training_mode(True)
        self.ccer_critic.train(True)
        self._update_learning_rate([self.policy.optimizer, self.ccer_critic.optimizer])
        clip_range = self.clip_range(self._current_progress_remaining)  # type: ignore[operator]
        if self.clip_range_vf is not None:
            clip_range_vf = self.clip_range_vf(self._current_progress_remaining)  # type: ignore[operator]
        weight = self.ccer_weight(1.0 - self._current_progress_remaining)

        entropy_losses, pg_losses, value_losses, regret_losses, clip_fractions = [], [], [], [], []
        approx_kl_divs: list[float] = []
        continue_training = True
        loss = th.zeros(())
        for epoch in range(self.n_epochs):
            approx_kl_divs = []
            for data in self.rollout_buffer.get(self.batch_size):
                actions = data.actions
                if isinstance(self.action_space, spaces.Discrete):
                    actions = data.actions.long().flatten()
                values, log_prob, entropy = self.policy.evaluate_actions(data.observations, actions)
                values = values.flatten()

                advantages = data.advantages
                ccer_advantages = -data.regret_advantages  # A^CCER = −(δ(z, a) − δ(z)), eq. 4
                if self.normalize_advantage and len(advantages) > 1:
                    advantages = (advantages - advantages.mean()) / (advantages.std() + 1e-8)
                    ccer_advantages = (ccer_advantages - ccer_advantages.mean()) / (ccer_advantages.std() + 1e-8)
                combined = advantages + weight * ccer_advantages

                ratio = th.exp(log_prob - data.old_log_prob)
                policy_loss_1 = combined * ratio
                policy_loss_2 = combined * th.clamp(ratio, 1 - clip_range, 1 + clip_range)
                policy_loss = -th.min(policy_loss_1, policy_loss_2).mean()
                pg_losses.append(policy_loss.item())
                clip_fractions.append(th.mean((th.abs(ratio - 1) > clip_range).float()).item())

                if self.clip_range_vf is None:
                    values_pred = values
                else:
                    values_pred = data.old_values + th.clamp(values - data.old_values, -clip_range_vf, clip_range_vf)
                value_loss = F.mse_loss(data.returns, values_pred)
                value_losses.append(value_loss.item())
                entropy_loss = -th.mean(-log_prob) if entropy is None else -th.mean(entropy)
                entropy_losses.append(entropy_loss.item())
                loss = policy_loss + self.ent_coef * entropy_loss + self.vf_coef * value_loss

                with th.no_grad():
                    log_ratio = log_prob - data.old_log_prob
                    approx_kl_div = th.mean((th.exp(log_ratio) - 1) - log_ratio).cpu().numpy()
                    approx_kl_divs.append(float(approx_kl_div))
                if self.target_kl is not None and approx_kl_div > 1.5 * self.target_kl:
                    continue_training = False
                    if self.verbose >= 1:
                        print(f"Early stopping at step {epoch} due to reaching max kl: {approx_kl_div:.2f}")
                    break

                self.policy.optimizer.zero_grad()
                loss.backward()
                th.nn.utils.clip_grad_norm_(self.policy.parameters(), self.max_grad_norm)
                self.policy.optimizer.step()

                regret_losses.append(self._critic_step(data))

            self._n_updates += 1
            if not continue_training:
                break

        buf = self.rollout_buffer
        self.logger.record("train/entropy_loss", np.mean(entropy_losses))
        self.logger.record("train/policy_gradient_loss", np.mean(pg_losses))
        self.logger.record("train/value_loss", np.mean(value_losses))
        self.logger.record("train/approx_kl", np.mean(approx_kl_divs))
        self.logger.record("train/clip_fraction", np.mean(clip_fractions))
        self.logger.record("train/loss", loss.item())
        self.logger.record("train/explained_variance", explained_variance(buf.values.flatten(), buf.returns.flatten()))
        self.logger.record("train/ccer_weight", weight)
        self.logger.record("train/ccer_critic_loss", np.mean(regret_losses) if regret_losses else float("nan"))
        self.logger.record(
            "train/ccer_explained_variance", explained_variance(buf.regret_values.flatten(), buf.regret_returns.flatten())
        )
        self.logger.record("rollout/regret_mean", float(np.mean(buf.regrets)))
        if hasattr(self.policy, "log_std"):
            self.logger.record("train/std", th.exp(self.policy.log_std).mean().item())
        self.logger.record("train/n_updates", self._n_updates, exclude="tensorboard")
        self.logger.record("train/clip_range", clip_range)
        if self.clip_range_vf is not None:
            self.logger.record("train/clip_range_vf", clip_range_vf)

    def _critic_step(self, data: RegretRolloutBufferSamples) -> float:
        """One regression step of the CCER critic towards the regret's TD(λ) target."""
        pred = self.ccer_critic(data.observations)
        if self.clip_range_vf is not None:
            clip = self.clip_range_vf(self._current_progress_remaining)  # type: ignore[operator]
            pred = data.old_regret_values + th.clamp(pred - data.old_regret_values, -clip, clip)
        critic_loss = F.mse_loss(data.regret_returns, pred)
        self.ccer_critic.optimizer.zero_grad()
        critic_loss.backward()
        th.nn.utils.clip_grad_norm_(self.ccer_critic.parameters(), self.max_grad_norm)
        self.ccer_critic.optimizer.step()
        return float(critic_loss.item())
