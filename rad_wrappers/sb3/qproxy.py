"""The minimum reward from a learned worst-case Q proxy, as the authors' released MuJoCo code estimates it.

What the authors' code does (``code_mujoco/ccer/policy_gradients/steps.py`` of
romanbelaire/robust-ccer, built on WocaR-PPO): besides PPO's critic it trains

1. a **worst-case Q network** ``Q_w(s, a)`` (``worst_q_step``) on each rollout with the target
   ``r + γ·(1 − done)·Q̄_w(s', a⁻')``, where ``a⁻'`` is the worst action the policy can be driven
   to at ``s'``: 50 steps of signed gradient descent on ``Q_w`` inside the interval bounds of the
   policy's output over an ε-ball around ``s'`` (``worst_action_pgd``); ``Q̄_w`` is a Polyak
   target (``tau = 0.001``), 10 epochs of 32 minibatches per rollout, Adam at 4e-4;
2. the **minimum reward** of a transition as a difference of worst-case Q values,
   ``min_r = Q_w(s, a⁻) − Q_w(s', a⁻')`` (no ``γ``, no done mask; their comment: "q − q_next = r"),
   from which a CCER Q network is regressed with ``r − min_r + γ·δ̄(s', π(s'))`` and enters the
   surrogate as ``norm(A) − w·norm(δ(s, a))``.

:class:`QProxyOracle` keeps the idea — the minimum reward is the one-step reward the worst-case
Q implies for the worst action an ε-perturbation of the observation can induce — with three
changes, each so the estimate is a reward and the regret is ≥ 0:

- the set of inducible actions at ``s`` is sampled, not bounded: ``A_ε(s) = {π(s)} ∪ {π(s̃) : s̃ ∈ N(s)}``
  over the K neighbours of the CCER neighbourhood (no interval bounds, no inner PGD loop; the
  same code serves discrete and continuous actions);
- ``γ`` and the done mask are kept, and the next-state term is a second output of the network,
  ``W(s, a) ≈ E[(1 − done)·min_{a'∈A_ε(s')} Q̄_w(s', a')]``, so the implied reward
  ``R̂(s, a) = Q_w(s, a) − γ·W(s, a)`` (:meth:`QProxyOracle.rewards`) is a function of ``(s, a)``
  alone and can be asked about actions the agent did not take;
- the regret of a step is ``R̂(z, a) − min_{ã ∈ {a} ∪ A_ε(z)} R̂(z, ã)`` (:meth:`QProxyOracle.regret`),
  the reward the taken action earns above the worst action the neighbourhood can induce, and it
  enters RAD-PPO's regret GAE like the wrapper's ``ccer_regret``.

The minimum here runs over the actions a perturbation can induce, where :class:`~rad_wrappers.CCERReward`
runs it over the neighbouring states with the action fixed; :meth:`QProxyOracle.rewards` is a
:class:`~rad_wrappers.oracles.RewardOracle` answer, so the proxy can also score neighbour states
for the wrapper (built with ``update_oracle=False``: the proxy learns by TD and needs the next
state, which the wrapper's ``update`` does not pass).

As a regret source the proxy is a wrapper and a callback, not a path inside an algorithm:
:class:`QProxyRegret` (a vec env wrapper) writes its regret into every step's ``info`` under the
keys :class:`~rad_wrappers.CCERReward` uses, and :class:`QProxyCallback` fits it on each rollout.
``RadPPO(regret_source="qproxy")`` installs both; RAD-PPO itself reads the regret from ``info`` only.
"""

from __future__ import annotations

import copy
import math
from typing import Any, Callable, Sequence

import numpy as np
import torch
from gymnasium import spaces
from stable_baselines3.common.callbacks import BaseCallback
from stable_baselines3.common.running_mean_std import RunningMeanStd
from stable_baselines3.common.vec_env.base_vec_env import VecEnvStepReturn
from stable_baselines3.common.vec_env import VecEnv, VecEnvWrapper, unwrap_vec_normalize
from torch import nn

from rad_wrappers.ccer import CCER_REGRET, ENV_REWARD, NEIGHBOUR_REWARD_MIN
from rad_wrappers.error import InvalidArgumentError, OracleError, ShapeError, SpaceNotSupportedError
from rad_wrappers.neighbourhood import NeighbourhoodSampler, resolve_seed
from rad_wrappers.oracles.base import RewardOracle
from rad_wrappers.oracles.learned import _ActionEncoder
from rad_wrappers.validation import check_int, check_real

__all__ = ["QProxyOracle", "QProxyRegret", "QProxyCallback", "find_qproxy_env"]

_OBS_STD_FLOOR = 1e-2
_OBS_CLIP = 10.0
_REWARD_STD_FLOOR = 1e-6


class _ProxyNet(nn.Module):
    """``(s, a) -> (Q_w(s, a), W(s, a))``: an MLP on the standardised observation and the encoded action."""

    def __init__(self, obs_dim: int, act_dim: int, hidden: Sequence[int]) -> None:
        super().__init__()
        layers: list[nn.Module] = []
        width = obs_dim + act_dim
        for h in hidden:
            layers += [nn.Linear(width, h), nn.Tanh()]
            width = h
        self.body = nn.Sequential(*layers, nn.Linear(width, 2))

    def forward(self, obs: torch.Tensor, act: torch.Tensor) -> torch.Tensor:
        return self.body(torch.cat([obs, act], dim=1))


class _ProxyModule(nn.Module):
    """What is saved: the online and target networks and the input/reward statistics they were trained with."""

    count: torch.Tensor
    n_updates: torch.Tensor
    obs_mean: torch.Tensor
    obs_m2: torch.Tensor
    reward_sq_mean: torch.Tensor
    obs_std: torch.Tensor
    reward_scale: torch.Tensor

    def __init__(self, obs_dim: int, act_dim: int, hidden: Sequence[int], seed: int) -> None:
        super().__init__()
        self.online = _ProxyNet(obs_dim, act_dim, hidden)
        gen = torch.Generator().manual_seed(seed)
        with torch.no_grad():
            for module in self.online.modules():
                if isinstance(module, nn.Linear):
                    nn.init.kaiming_uniform_(module.weight, a=math.sqrt(5), generator=gen)
                    bound = 1.0 / math.sqrt(module.weight.shape[1])
                    nn.init.uniform_(module.bias, -bound, bound, generator=gen)
        self.target = copy.deepcopy(self.online)
        self.target.requires_grad_(False)
        # Running moments over every transition seen (SB3's RunningMeanStd), saved with the weights:
        # the observations' mean and sum of squared deviations, and the rewards' second moment.
        self.register_buffer("count", torch.zeros((), dtype=torch.float64))
        self.register_buffer("n_updates", torch.zeros((), dtype=torch.int64))
        self.register_buffer("obs_mean", torch.zeros(obs_dim, dtype=torch.float64))
        self.register_buffer("obs_m2", torch.zeros(obs_dim, dtype=torch.float64))
        self.register_buffer("reward_sq_mean", torch.zeros((), dtype=torch.float64))
        # What predictions use: frozen at the latest update, so answers change only when the proxy learns.
        self.register_buffer("obs_std", torch.ones(obs_dim, dtype=torch.float64))
        self.register_buffer("reward_scale", torch.ones((), dtype=torch.float64))

    def observe_statistics(self, obs: np.ndarray, rewards: np.ndarray) -> None:
        """Fold a batch into the running moments and refresh the prediction statistics."""
        count = float(self.count)
        obs_rms = RunningMeanStd(epsilon=0.0, shape=tuple(self.obs_mean.shape))
        obs_rms.count, obs_rms.mean = count, self.obs_mean.cpu().numpy().copy()
        obs_rms.var = self.obs_m2.cpu().numpy() / count if count > 0 else np.ones(obs_rms.mean.shape)
        obs_rms.update(np.asarray(obs, dtype=np.float64))
        # The reward scale is the root of the second moment: the running mean of the squared rewards.
        sq_rms = RunningMeanStd(epsilon=0.0, shape=())
        sq_rms.count, sq_rms.mean = count, np.asarray(float(self.reward_sq_mean))
        sq_rms.update(np.asarray(rewards, dtype=np.float64).reshape(-1) ** 2)
        self.count.fill_(float(obs_rms.count))
        self.obs_mean.copy_(torch.from_numpy(np.asarray(obs_rms.mean, dtype=np.float64)))
        self.obs_m2.copy_(torch.from_numpy(np.asarray(obs_rms.var * obs_rms.count, dtype=np.float64)))
        self.reward_sq_mean.fill_(float(sq_rms.mean))
        self.obs_std.copy_(torch.clamp(torch.from_numpy(np.sqrt(np.asarray(obs_rms.var, dtype=np.float64))), min=_OBS_STD_FLOOR))
        self.reward_scale.fill_(max(math.sqrt(float(sq_rms.mean)), _REWARD_STD_FLOOR))


class QProxyOracle(RewardOracle):
    """A worst-case Q network fitted online; its implied one-step reward, and the minimum over inducible actions.

    See the module docstring for what it estimates and how that relates to the authors' code.

    Args:
        observation_space: a Box (vectors; images are flattened into the MLP).
        action_space: Discrete, MultiDiscrete or Box.
        gamma: the discount of the worst-case Q.
        eps, k, norm: the neighbourhood ``N(s)`` whose policy actions make ``A_ε(s)`` (the paper's
            ``eps=3/255``, ``K=10``).
        hidden: hidden widths (the authors' value network: ``(64, 64)``, tanh).
        lr: Adam learning rate (the authors' ``q_lr`` 4e-4).
        tau: Polyak rate of the target network per minibatch (the authors' 0.001).
        epochs, batch_size: passes over each :meth:`update` batch and minibatch size (the authors:
            10 epochs of 32 minibatches of a 2048-step rollout, i.e. 64 per minibatch).
        seed: seeds the network's initialisation, the minibatch order and the neighbourhood streams.
        device: torch device.

    Example:
        >>> import numpy as np
        >>> from gymnasium import spaces
        >>> from rad_wrappers.sb3.qproxy import QProxyOracle
        >>> obs_space = spaces.Box(-1.0, 1.0, shape=(2,), dtype=np.float32)
        >>> proxy = QProxyOracle(obs_space, spaces.Discrete(2), gamma=0.0, lr=3e-3, epochs=100, seed=0)
        >>> rng = np.random.default_rng(0)
        >>> obs = rng.uniform(-1, 1, (256, 2)).astype(np.float32)
        >>> act = rng.integers(0, 2, 256)
        >>> rew = np.where(act == 1, obs[:, 0], 0.0)
        >>> proxy.update(obs, act, rew, next_observations=obs, dones=np.ones(256),
        ...                     next_action_candidates=act[:, None])
        >>> fit = proxy.rewards(obs, act)
        >>> bool(np.corrcoef(fit, rew)[0, 1] > 0.9)
        True
    """

    exact = False

    def __init__(
        self,
        observation_space: spaces.Space[Any],
        action_space: spaces.Space[Any],
        gamma: float = 0.99,
        eps: float | np.ndarray = 3 / 255,
        k: int = 10,
        norm: str = "linf",
        hidden: Sequence[int] = (64, 64),
        lr: float = 4e-4,
        tau: float = 0.001,
        epochs: int = 10,
        batch_size: int = 64,
        seed: int | None = None,
        device: str | torch.device = "cpu",
    ) -> None:
        if not isinstance(observation_space, spaces.Box) or observation_space.dtype.kind not in "fu":
            raise SpaceNotSupportedError(
                f"`observation_space` is {observation_space!r}: QProxyOracle serves float or uint8 Box observations; "
                "flatten Dict/Tuple spaces (gymnasium.wrappers.FlattenObservation) or one-hot discrete ones first",
                "observation_space",
            )
        self.observation_space = observation_space
        self.action_space = action_space
        self.actions = _ActionEncoder(action_space)
        self.gamma = check_real(gamma, "gamma", 0.0, 1.0, meaning="the discount of the worst-case Q")
        self.lr = check_real(lr, "lr", 0.0, low_open=True, meaning="Adam's learning rate")
        self.tau = check_real(tau, "tau", 0.0, 1.0, meaning="the target network's Polyak rate")
        self.epochs = check_int(epochs, "epochs", 1, meaning="passes over each update batch")
        self.batch_size = check_int(batch_size, "batch_size", 1, meaning="transitions per minibatch")
        if isinstance(hidden, (str, bytes)) or not isinstance(hidden, Sequence):
            raise InvalidArgumentError(f"`hidden` must be a sequence of layer widths such as (64, 64), got {hidden!r}", "hidden")
        self.hidden = tuple(check_int(h, "hidden", 1, meaning="each hidden layer's width") for h in hidden)
        self.seed = resolve_seed(seed)
        self.device = torch.device(device)
        self.obs_dim = int(np.prod(observation_space.shape))
        self.sampler = NeighbourhoodSampler(observation_space, eps, k=k, norm=norm, seed=self.seed)
        with torch.random.fork_rng(devices=[]):  # layer constructors draw from the global RNG: leave it untouched
            self.module = _ProxyModule(self.obs_dim, self.actions.dim, self.hidden, self.seed).to(self.device)
        self.optimizer = torch.optim.Adam(self.module.online.parameters(), lr=self.lr, eps=1e-5)
        self._rng = np.random.default_rng(self.seed)
        self.last_loss = float("nan")

    @property
    def n_updates(self) -> int:
        """Gradient steps taken so far (saved with the weights)."""
        return int(self.module.n_updates)

    # ---------------------------------------------------------------- inputs

    def _obs(self, observations: Any) -> np.ndarray:
        arr = np.asarray(observations)
        if arr.ndim < 1 or arr.shape[1:] != self.observation_space.shape:
            raise ShapeError(
                f"`observations` has shape {arr.shape}: pass a batch [M, *{self.observation_space.shape}]", "observations"
            )
        return arr.reshape(len(arr), self.obs_dim).astype(np.float64)

    def _obs_tensor(self, flat: np.ndarray) -> torch.Tensor:
        mean = self.module.obs_mean.cpu().numpy() if self.module.count > 0 else 0.0
        std = self.module.obs_std.cpu().numpy()
        return torch.from_numpy(np.clip((flat - mean) / std, -_OBS_CLIP, _OBS_CLIP).astype(np.float32)).to(self.device)

    def _act_tensor(self, actions: Any, m: int) -> torch.Tensor:
        return torch.from_numpy(self.actions.encode(actions, m)).to(self.device)

    def _candidates(self, candidates: Any, m: int) -> tuple[np.ndarray, int]:
        """Candidate actions ``[M, C, *act]`` as ``[M·C, *act]`` rows and ``C``."""
        arr = np.asarray(candidates)
        shape = self.actions.shape
        if arr.ndim != 2 + len(shape) or arr.shape[0] != m or arr.shape[2:] != shape or arr.shape[1] < 1:
            raise ShapeError(
                f"`candidates` has shape {arr.shape}: pass [M={m}, C >= 1, *{shape}] actions per observation", "candidates"
            )
        c = arr.shape[1]
        return arr.reshape((m * c, *shape)), c

    def _forward(self, net: nn.Module, flat_obs: np.ndarray, actions: Any) -> torch.Tensor:
        return net(self._obs_tensor(flat_obs), self._act_tensor(actions, len(flat_obs)))

    # ---------------------------------------------------------------- answers

    def rewards(self, observations: Any, actions: Any) -> np.ndarray:
        """``R̂(s, a) = Q_w(s, a) − γ·W(s, a)``: the one-step reward the worst-case Q implies."""
        flat = self._obs(observations)
        with torch.no_grad():
            out = self._forward(self.module.online, flat, actions).double()
        scale = float(self.module.reward_scale)
        return ((out[:, 0] - self.gamma * out[:, 1]) * scale).cpu().numpy()

    def q_values(self, observations: Any, actions: Any) -> np.ndarray:
        """The worst-case Q ``Q_w(s, a)`` in reward units."""
        flat = self._obs(observations)
        with torch.no_grad():
            out = self._forward(self.module.online, flat, actions).double()
        return (out[:, 0] * float(self.module.reward_scale)).cpu().numpy()

    def admissible_actions(self, observations: Any, policy: Callable[[np.ndarray], np.ndarray]) -> np.ndarray:
        """``A_ε(s)``: the policy's actions at ``s`` and at its K neighbours, ``[M, K + 1, *act]``.

        Args:
            observations: a batch ``[M, *obs]``.
            policy: maps a batch of observations to the actions the env takes (deterministic).
        """
        obs = np.asarray(observations)
        m = len(obs)
        dtype: Any = self.sampler.dtype  # type: ignore[has-type]
        neighbours = self.sampler.sample(np.ascontiguousarray(obs, dtype=dtype).reshape((m, *self.sampler.obs_shape)))
        stacked = np.concatenate([obs.reshape((m, 1, *obs.shape[1:])).astype(neighbours.dtype), neighbours], axis=1)
        k = int(self.sampler.k)  # type: ignore[has-type]
        acts = np.asarray(policy(stacked.reshape((m * (k + 1), *obs.shape[1:]))))
        return acts.reshape((m, k + 1, *self.actions.shape))

    def min_rewards(self, observations: Any, candidates: Any) -> np.ndarray:
        """``min_{ã ∈ candidates} R̂(s, ã)`` per observation, ``[M]``."""
        flat = self._obs(observations)
        rows, c = self._candidates(candidates, len(flat))
        return self.rewards(np.repeat(np.asarray(observations), c, axis=0), rows).reshape(len(flat), c).min(axis=1)

    def regret(self, observations: Any, actions: Any, candidates: Any) -> np.ndarray:
        """``R̂(z, a) − min_{ã ∈ {a} ∪ candidates} R̂(z, ã)``, ``[M]``, never negative."""
        return self.regret_and_minimum(observations, actions, candidates)[0]

    def regret_and_minimum(self, observations: Any, actions: Any, candidates: Any) -> tuple[np.ndarray, np.ndarray]:
        """:meth:`regret` and the minimum it subtracts, ``min_{ã ∈ {a} ∪ candidates} R̂(z, ã)``, each ``[M]``."""
        own = self.rewards(observations, actions)
        low = np.minimum(own, self.min_rewards(observations, candidates))
        return own - low, low

    # ---------------------------------------------------------------- learning

    def update(
        self,
        observations: Any,
        actions: Any,
        rewards: np.ndarray,
        *,
        next_observations: Any = None,
        dones: Any = None,
        next_action_candidates: Any = None,
    ) -> None:
        """Fit on real transitions ``(s, a, r, s', done)``; ``last_loss`` keeps the last minibatch's loss.

        The targets are ``y_Q = r + γ·(1 − done)·min_c Q̄_w(s', c)`` and ``y_W = (1 − done)·min_c Q̄_w(s', c)``
        over the candidate next actions (:meth:`admissible_actions` at ``s'``), recomputed each epoch
        with the target network, which follows the online one by Polyak averaging after every minibatch.

        Raises:
            OracleError: without ``next_observations``, ``dones`` and ``next_action_candidates``
                (the proxy learns by TD; :class:`QProxyRegret` with :class:`QProxyCallback`, which
                :class:`~rad_wrappers.sb3.ppo.RadPPO` with ``regret_source="qproxy"`` installs, passes them).
        """
        if next_observations is None or dones is None or next_action_candidates is None:
            raise OracleError(
                "QProxyOracle learns by TD and needs `next_observations`, `dones` and `next_action_candidates`: "
                "use RadPPO(regret_source='qproxy'), which feeds them, or build CCERReward(..., update_oracle=False) "
                "and call proxy.update(obs, act, rew, next_observations=..., dones=..., next_action_candidates=...) yourself",
                "oracle",
            )
        flat = self._obs(observations)
        m = len(flat)
        next_flat = self._obs(next_observations)
        rew = np.asarray(rewards, dtype=np.float64).reshape(-1)
        done = np.asarray(dones, dtype=np.float64).reshape(-1)
        if len(next_flat) != m or len(rew) != m or len(done) != m:
            raise ShapeError(
                f"update got {m} observations, {len(next_flat)} next observations, {len(rew)} rewards and {len(done)} dones: "
                "pass one of each per transition",
                "rewards",
            )
        if not (np.all(np.isfinite(rew)) and np.all(np.isfinite(flat))):
            raise InvalidArgumentError("`rewards` and `observations` must be finite", "rewards")
        cand_rows, c = self._candidates(next_action_candidates, m)
        self.module.observe_statistics(flat, rew)
        scale = float(self.module.reward_scale)
        obs_t, act_t = self._obs_tensor(flat), self._act_tensor(actions, m)
        next_rows = np.repeat(next_flat, c, axis=0)
        next_obs_t, cand_t = self._obs_tensor(next_rows), self._act_tensor(cand_rows, m * c)
        rew_t = torch.from_numpy(rew / scale).float().to(self.device)
        live_t = torch.from_numpy(1.0 - done).float().to(self.device)
        loss = torch.zeros(())
        for _ in range(self.epochs):
            with torch.no_grad():
                worst_next = self.module.target(next_obs_t, cand_t)[:, 0].reshape(m, c).min(dim=1).values * live_t
                y_q = rew_t + self.gamma * worst_next
            order = self._rng.permutation(m)
            for start in range(0, m, self.batch_size):
                idx = torch.from_numpy(order[start : start + self.batch_size]).to(self.device)
                out = self.module.online(obs_t[idx], act_t[idx])
                loss = torch.mean((out[:, 0] - y_q[idx]) ** 2) + torch.mean((out[:, 1] - worst_next[idx]) ** 2)
                self.optimizer.zero_grad(set_to_none=True)
                loss.backward()
                self.optimizer.step()
                with torch.no_grad():
                    for target, online in zip(self.module.target.parameters(), self.module.online.parameters()):
                        target.mul_(1.0 - self.tau).add_(online, alpha=self.tau)
                self.module.n_updates += 1
        self.last_loss = float(loss.detach())

    def __repr__(self) -> str:
        return (
            f"QProxyOracle(hidden={self.hidden}, gamma={self.gamma}, eps={self.sampler!r}, tau={self.tau}, "
            f"n_updates={self.n_updates}, seed={self.seed})"
        )



# --------------------------------------------------------------------------- the proxy as a regret source


class QProxyRegret(VecEnvWrapper):
    """A vec env whose every step's ``info`` carries the Q proxy's regret, as :class:`~rad_wrappers.CCERReward`'s does.

    After each step it writes ``info["ccer_regret"]`` (:meth:`QProxyOracle.regret` of the observation
    acted on, the action taken and the actions the neighbourhood can induce under ``act``),
    ``info["neighbour_reward_min"]`` (the minimum it subtracts) and ``info["env_reward"]`` (the env's
    reward, before any ``VecNormalize`` beneath), so RAD-PPO, :class:`~rad_wrappers.sb3.CCERCallback`
    or any reader of the CCER infos takes the proxy's regret the one way they take the wrapper's.
    It also keeps the transitions since the last :meth:`fit` (what the proxy learns from by TD);
    :class:`QProxyCallback` calls :meth:`fit` at the end of each rollout.

    Args:
        venv: the training vec env (the proxy sees what the agent sees, normalised or not).
        proxy: the :class:`QProxyOracle`.
        act: the policy's deterministic actions, as the env takes them, of a batch of observations
            (``RadPPO._env_actions``); ``None`` until :class:`QProxyCallback` sets it from the model.
    """

    def __init__(self, venv: VecEnv, proxy: QProxyOracle, act: Callable[[np.ndarray], np.ndarray] | None = None) -> None:
        if not isinstance(proxy, QProxyOracle):
            raise InvalidArgumentError(f"`proxy` must be a QProxyOracle, got {type(proxy).__name__}", "proxy")
        if act is not None and not callable(act):
            raise InvalidArgumentError(f"`act` must map a batch of observations to actions, got {type(act).__name__}", "act")
        super().__init__(venv)
        self.proxy = proxy
        self.act = act
        self._last_obs: Any = None
        self._actions: np.ndarray | None = None
        self._steps: list[tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray]] = []

    def reset(self) -> Any:
        self._last_obs = self.venv.reset()
        return self._last_obs

    def step_async(self, actions: np.ndarray) -> None:
        self._actions = np.array(actions, copy=True)
        self.venv.step_async(actions)

    def _policy(self) -> Callable[[np.ndarray], np.ndarray]:
        if self.act is None:
            raise InvalidArgumentError(
                "QProxyRegret needs the policy's actions (`act`) to find the actions a perturbation can induce: "
                "pass act=, or train with RadPPO(regret_source='qproxy') or a QProxyCallback, which set it",
                "act",
            )
        return self.act

    def step_wait(self) -> VecEnvStepReturn:
        if self._last_obs is None or self._actions is None:
            raise InvalidArgumentError("QProxyRegret: call reset() before step()", "env")
        obs, rewards, dones, infos = self.venv.step_wait()
        last, actions = self._last_obs, self._actions
        candidates = self.proxy.admissible_actions(last, self._policy())
        regrets, minima = self.proxy.regret_and_minimum(last, actions, candidates)
        vec_normalize = unwrap_vec_normalize(self.venv)
        raw = vec_normalize.get_original_reward() if vec_normalize is not None and vec_normalize.norm_reward else rewards
        next_obs = np.array(obs, copy=True)
        terminated = np.zeros(self.num_envs, dtype=np.float64)
        for i, info in enumerate(infos):
            info[CCER_REGRET] = float(regrets[i])
            info[NEIGHBOUR_REWARD_MIN] = float(minima[i])
            info[ENV_REWARD] = float(np.asarray(raw).reshape(-1)[i])
            if dones[i]:
                terminated[i] = 0.0 if info.get("TimeLimit.truncated", False) else 1.0
                if info.get("terminal_observation") is not None:
                    next_obs[i] = info["terminal_observation"]
        dtype = self.proxy.observation_space.dtype
        self._steps.append((np.asarray(last, dtype=dtype), actions, np.asarray(rewards, dtype=np.float64), next_obs.astype(dtype), terminated))
        self._last_obs = obs
        return obs, rewards, dones, infos

    @property
    def n_pending(self) -> int:
        """Transitions kept since the last :meth:`fit` (or :meth:`discard`)."""
        return len(self._steps) * self.num_envs

    def discard(self) -> None:
        """Forget the transitions kept since the last fit (a rollout cut short is not learned from)."""
        self._steps = []

    def fit(self) -> float:
        """Fit the proxy on the transitions since the last fit (by TD, candidates under the current policy); the last loss."""
        if not self._steps:
            return float("nan")
        obs, actions, rewards, next_obs, terminated = (np.concatenate(part) for part in zip(*self._steps))
        self._steps = []
        act_shape = self.proxy.actions.shape
        actions = actions.reshape((-1, *act_shape))
        if isinstance(self.proxy.action_space, spaces.Discrete):
            actions = actions.reshape(-1).astype(np.int64)
        candidates = self.proxy.admissible_actions(next_obs, self._policy())
        self.proxy.update(obs, actions, rewards, next_observations=next_obs, dones=terminated, next_action_candidates=candidates)
        return self.proxy.last_loss


def find_qproxy_env(env: Any) -> QProxyRegret | None:
    """The :class:`QProxyRegret` in a stack of vec env wrappers, or ``None``."""
    while env is not None:
        if isinstance(env, QProxyRegret):
            return env
        env = getattr(env, "venv", None)
    return None


class QProxyCallback(BaseCallback):
    """Fits the training env's :class:`QProxyRegret` on each rollout (logged as ``train/qproxy_loss``).

    At the start it gives the wrapper the model's deterministic actions if it has none; at each
    rollout's start it forgets transitions of a rollout cut short; at each rollout's end, before the
    policy changes, it fits the proxy on the rollout just collected.

    Args:
        env: the wrapper; ``None`` finds it in the model's training env.
    """

    def __init__(self, env: QProxyRegret | None = None, verbose: int = 0) -> None:
        super().__init__(verbose)
        self.env = env

    def _init_callback(self) -> None:
        if self.env is None:
            self.env = find_qproxy_env(self.training_env)
        if self.env is None:
            raise InvalidArgumentError(
                "QProxyCallback fits a QProxyRegret, but the training env has none: wrap it with "
                "QProxyRegret(venv, proxy) or train RadPPO(regret_source='qproxy')",
                "env",
            )
        if self.env.act is None:
            act = getattr(self.model, "_env_actions", None)
            if act is None:
                raise InvalidArgumentError("QProxyCallback: pass the policy's actions to QProxyRegret(act=...)", "act")
            self.env.act = act

    def _on_rollout_start(self) -> None:
        assert self.env is not None
        self.env.discard()

    def _on_step(self) -> bool:
        return True

    def _on_rollout_end(self) -> None:
        assert self.env is not None
        self.logger.record("train/qproxy_loss", self.env.fit())
