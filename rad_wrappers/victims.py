"""Victims: one interface over the agents an observation attack targets.

A :class:`Victim` turns a batch of raw observations into what its policy network
sees (the *policy space*: VecNormalize-normalised when statistics are given, else
the raw values as floats), gives deterministic actions, differentiable scores
(Q-values, logits or the action mean), the action distribution and the critic.
Attacks measure ``eps`` in the policy space, as SA-PPO and WocaR do.

:func:`from_sb3` picks the adapter for a Stable-Baselines3 model; :class:`TorchVictim`
wraps any torch module.
"""

from __future__ import annotations

import numbers
from abc import ABC, abstractmethod
from collections.abc import Callable
from typing import Any, cast

import numpy as np
import torch
from gymnasium import spaces
from torch import distributions as D

from rad_wrappers.error import DtypeError, InvalidArgumentError, ShapeError, SpaceNotSupportedError, UnknownChoiceError
from rad_wrappers.neighbourhood import resolve_seed

__all__ = ["Victim", "TorchVictim", "UtilityVictim", "RandomVictim", "from_sb3", "is_argmin_policy", "KINDS"]

KINDS = ("q", "logits", "gaussian", "deterministic")
_OBS_DTYPES = (np.dtype(np.float32), np.dtype(np.float64), np.dtype(np.uint8))


class _Normalisation:
    """VecNormalize's observation map ``clip((x − μ) / sqrt(σ² + ε), −c, c)`` and its inverse."""

    def __init__(self, mean: np.ndarray, var: np.ndarray, clip: float, epsilon: float) -> None:
        self.mean = mean
        self.scale = np.sqrt(var + epsilon)
        self.clip = clip

    @classmethod
    def from_arg(cls, arg: Any, shape: tuple[int, ...]) -> _Normalisation | None:
        if arg is None:
            return None
        obs_rms: Any
        clip: Any
        epsilon: Any
        if isinstance(arg, dict):
            obs_rms, clip, epsilon, norm_obs = arg.get("obs_rms"), arg.get("clip_obs", 10.0), arg.get("epsilon", 1e-8), True
        elif isinstance(arg, tuple) and len(arg) == 3:
            (obs_rms, clip, epsilon), norm_obs = arg, True
        elif hasattr(arg, "obs_rms"):
            obs_rms, clip, epsilon = arg.obs_rms, getattr(arg, "clip_obs", 10.0), getattr(arg, "epsilon", 1e-8)
            norm_obs = bool(getattr(arg, "norm_obs", True))
        else:
            raise InvalidArgumentError(
                f"`vec_normalize` is a {type(arg).__name__}: pass a VecNormalize, its (obs_rms, clip_obs, epsilon), "
                "a dict with those keys, or None",
                "vec_normalize",
            )
        if not norm_obs:
            return None
        if isinstance(obs_rms, dict) or not (hasattr(obs_rms, "mean") and hasattr(obs_rms, "var")):
            raise SpaceNotSupportedError(
                "`vec_normalize.obs_rms` must be one RunningMeanStd (a Box observation space); Dict observations are not served",
                "vec_normalize",
            )
        mean = np.asarray(obs_rms.mean, dtype=np.float64)
        var = np.asarray(obs_rms.var, dtype=np.float64)
        if mean.shape != shape or var.shape != shape:
            raise ShapeError(
                f"`vec_normalize` statistics have shape {mean.shape}, the observations {shape}: pass the VecNormalize the model was trained with",
                "vec_normalize",
            )
        if not isinstance(clip, numbers.Real) or not isinstance(epsilon, numbers.Real) or not float(clip) > 0 or not float(epsilon) >= 0:
            raise InvalidArgumentError(f"`vec_normalize` needs clip_obs > 0 and epsilon >= 0, got {clip!r}, {epsilon!r}", "vec_normalize")
        if not (np.all(np.isfinite(mean)) and np.all(np.isfinite(var)) and np.all(var >= 0)):
            raise InvalidArgumentError("`vec_normalize` statistics hold NaN, inf or negative variances", "vec_normalize")
        return cls(mean, var, float(clip), float(epsilon))

    def forward(self, x: np.ndarray) -> np.ndarray:
        return np.clip((x - self.mean) / self.scale, -self.clip, self.clip)

    def inverse(self, z: np.ndarray) -> np.ndarray:
        return z * self.scale + self.mean


class Victim(ABC):
    """The agent under attack.

    Attributes:
        observation_space: the raw observation space (a float32, float64 or uint8 Box).
        action_space: ``Discrete`` or ``Box``.
        discrete: whether the action space is ``Discrete``.
        kind: ``"q"`` (Q-values), ``"logits"`` (discrete policy gradient), ``"gaussian"``
            (continuous policy gradient: action mean and std) or ``"deterministic"`` (TD3/SAC actor).
        policy_low, policy_high: bounds of the policy space (raw bounds mapped through the normalisation).
        temperature: ``T`` of the Boltzmann distribution ``softmax(Q/T)`` of ``"q"`` victims.
        unit: raw units per unit of ``eps`` in the policy space: 255 for uint8 observations
            without normalisation (``eps`` in [0, 1] units), else 1.
        critic: ``"v"`` (a state-value critic), ``"q"`` (an action-value critic) or ``None``.
    """

    critic: str | None = None

    observation_space: spaces.Box
    action_space: spaces.Space[Any]
    discrete: bool
    kind: str

    def __deepcopy__(self, memo: dict[int, Any]) -> "Victim":
        # A victim is a view of a trained network: wrappers that record (and deep-copy) their
        # arguments, such as ObservationAttack for gym.make(env.spec), share it rather than
        # duplicating the model (whose policy may hold tensors that cannot be copied).
        return self

    def __init__(
        self,
        observation_space: spaces.Space[Any],
        action_space: spaces.Space[Any],
        kind: str,
        vec_normalize: Any = None,
        device: torch.device | str = "cpu",
    ) -> None:
        if not isinstance(observation_space, spaces.Box) or observation_space.dtype not in _OBS_DTYPES:
            raise SpaceNotSupportedError(
                f"`observation_space` is {observation_space}: victims serve float32, float64 and uint8 Boxes; "
                "flatten Dict observations (gymnasium.wrappers.FlattenObservation) first",
                "observation_space",
            )
        if not isinstance(kind, str) or kind not in KINDS:
            raise UnknownChoiceError(f"unknown victim kind {kind!r}: choose one of {KINDS}", "kind")
        discrete = isinstance(action_space, spaces.Discrete)
        if not discrete and not (isinstance(action_space, spaces.Box) and len(action_space.shape) == 1):
            raise SpaceNotSupportedError(
                f"`action_space` is {action_space}: victims serve Discrete and 1-D Box action spaces", "action_space"
            )
        if discrete != (kind in ("q", "logits")):
            raise InvalidArgumentError(
                f"kind {kind!r} does not fit the action space {action_space}: use 'q' or 'logits' for Discrete actions, "
                "'gaussian' or 'deterministic' for Box actions",
                "kind",
            )
        self.observation_space = observation_space
        self.action_space = action_space
        self.discrete = discrete
        self.kind = kind
        self.device = torch.device(device)
        self.temperature = 1.0
        self.obs_shape: tuple[int, ...] = tuple(observation_space.shape)
        self._norm = _Normalisation.from_arg(vec_normalize, self.obs_shape)
        self.unit = 255.0 if observation_space.dtype == np.uint8 and self._norm is None else 1.0
        low = np.asarray(observation_space.low, dtype=np.float64)
        high = np.asarray(observation_space.high, dtype=np.float64)
        self.policy_low = self.to_policy_space(low)
        self.policy_high = self.to_policy_space(high)
        if not discrete:
            assert isinstance(action_space, spaces.Box)
            self._act_low = torch.as_tensor(action_space.low, dtype=torch.float32, device=self.device)
            self._act_high = torch.as_tensor(action_space.high, dtype=torch.float32, device=self.device)

    @property
    def normalised(self) -> bool:
        """Whether the policy space is normalised (VecNormalize statistics were given)."""
        return self._norm is not None

    # -- spaces -------------------------------------------------------------------

    def check_obs(self, obs: Any, arg: str = "obs") -> np.ndarray:
        """``obs`` as a batch ``[N, *obs_shape]`` of raw observations (a single observation gets N = 1)."""
        arr = np.asarray(obs)
        if arr.dtype.kind not in "fiub":
            raise DtypeError(f"`{arg}` has dtype {arr.dtype}: pass numeric observations from {self.observation_space}", arg)
        if arr.shape == self.obs_shape:
            arr = arr[None]
        if arr.shape[1:] != self.obs_shape or arr.shape[0] < 1:
            raise ShapeError(f"`{arg}` has shape {arr.shape}: pass a batch [N, *{self.obs_shape}] of observations", arg)
        return arr

    def to_policy_space(self, obs: np.ndarray) -> np.ndarray:
        """Raw observations (any leading batch shape) to what the policy network sees, float64."""
        x = np.asarray(obs, dtype=np.float64)
        return self._norm.forward(x) if self._norm is not None else x

    def from_policy_space(self, z: np.ndarray) -> np.ndarray:
        """The inverse of :meth:`to_policy_space` (exact up to the normalisation's clipping), float64."""
        z = np.asarray(z, dtype=np.float64)
        return self._norm.inverse(z) if self._norm is not None else z

    def tensor(self, z: np.ndarray) -> torch.Tensor:
        """A policy-space batch as a float32 tensor on the victim's device."""
        return torch.as_tensor(np.asarray(z), dtype=torch.float32, device=self.device)

    # -- the policy ---------------------------------------------------------------

    @abstractmethod
    def scores(self, z: torch.Tensor) -> torch.Tensor:
        """Differentiable scores of policy-space observations ``[N, *obs_shape]``: Q-values or logits
        ``[N, A]`` for discrete victims, the action mean ``[N, act_dim]`` in env units for continuous ones."""

    def actions_of_scores(self, scores: torch.Tensor) -> torch.Tensor:
        """The deterministic action of each row of :meth:`scores`: argmax, or the mean clipped to the bounds."""
        if self.discrete:
            return scores.argmax(dim=-1)
        return torch.clamp(scores, self._act_low, self._act_high)

    def act(self, obs: np.ndarray) -> np.ndarray:
        """Deterministic actions of a raw observation batch ``[N, *obs_shape]`` (int64 ``[N]`` or float ``[N, act_dim]``)."""
        batch = self.check_obs(obs)
        with torch.no_grad():
            a = self.actions_of_scores(self.scores(self.tensor(self.to_policy_space(batch))))
        out = a.cpu().numpy()
        return out.astype(np.int64) if self.discrete else out.astype(self.action_space.dtype)  # type: ignore[arg-type]

    def distribution(self, z: torch.Tensor) -> D.Distribution:
        """The action distribution at policy-space observations, batch shape ``[N]``."""
        s = self.scores(z)
        if self.kind == "q":
            return D.Categorical(logits=s / self.temperature)
        if self.kind == "logits":
            return D.Categorical(logits=s)
        raise SpaceNotSupportedError(
            f"this {type(self).__name__} ({self.kind!r}) has no action distribution: attacks use its scores() instead",
            "victim",
        )

    def value(self, z: torch.Tensor, actions: torch.Tensor | None = None) -> torch.Tensor:
        """The critic ``[N]``: ``V(z)`` for actor-critic victims, ``Q(z, a)`` for Q critics (``a`` defaults to the
        victim's own action at ``z``; for DQN the max over actions)."""
        raise SpaceNotSupportedError(f"this {type(self).__name__} has no critic: pass value_fn or use the 'action' objective", "victim")

    def _scale_actions(self, a: torch.Tensor) -> torch.Tensor:
        """Env-unit actions to the squashed [-1, 1] scale of TD3/SAC actors and critics."""
        return 2.0 * (a - self._act_low) / (self._act_high - self._act_low) - 1.0

    def _unscale_actions(self, a: torch.Tensor) -> torch.Tensor:
        return self._act_low + 0.5 * (a + 1.0) * (self._act_high - self._act_low)

    def __repr__(self) -> str:
        return f"{type(self).__name__}(kind={self.kind!r}, obs={self.obs_shape}, normalised={self.normalised})"


def _check_actions(victim: Victim, actions: torch.Tensor, n: int) -> torch.Tensor:
    if victim.discrete:
        if actions.shape != (n,):
            raise ShapeError(f"`actions` has shape {tuple(actions.shape)}: pass one action index per row, [{n}]", "actions")
        return actions.long()
    dim = victim.action_space.shape[0]  # type: ignore[index]
    if actions.shape != (n, dim):
        raise ShapeError(f"`actions` has shape {tuple(actions.shape)}: pass [{n}, {dim}] actions in env units", "actions")
    return actions.float()


class TorchVictim(Victim):
    """Any torch module as a victim.

    Args:
        module: maps a policy-space float batch ``[N, *obs_shape]`` to Q-values or logits ``[N, A]``
            (``"q"``, ``"logits"``), to the action mean ``[N, act_dim]`` or ``(mean, std)``
            (``"gaussian"``), or to the action in env units (``"deterministic"``).
        observation_space: the raw observation space.
        action_space: ``Discrete`` or 1-D ``Box``.
        kind: ``"q"``, ``"logits"``, ``"gaussian"`` or ``"deterministic"``.
        value_fn: the critic, ``value_fn(z) -> [N]`` (V) or ``value_fn(z, actions) -> [N]`` (Q); optional.
        std: the action std of a ``"gaussian"`` module that returns the mean only.
        critic: what ``value_fn`` is: ``"v"`` (the default when given) or ``"q"``.
        vec_normalize: observation statistics, as for :func:`from_sb3`.

    Example:
        >>> import numpy as np, torch
        >>> from gymnasium import spaces
        >>> from rad_wrappers.victims import TorchVictim
        >>> net = torch.nn.Linear(3, 2)
        >>> v = TorchVictim(net, spaces.Box(-1.0, 1.0, (3,), np.float32), spaces.Discrete(2), kind="logits")
        >>> v.act(np.zeros((4, 3), dtype=np.float32)).shape
        (4,)
    """

    def __init__(
        self,
        module: Callable[[torch.Tensor], Any],
        observation_space: spaces.Space[Any],
        action_space: spaces.Space[Any],
        kind: str = "logits",
        value_fn: Callable[..., torch.Tensor] | None = None,
        std: float | torch.Tensor = 1.0,
        critic: str | None = None,
        vec_normalize: Any = None,
        device: torch.device | str = "cpu",
    ) -> None:
        if not callable(module):
            raise InvalidArgumentError(f"`module` must be a callable torch module, got {type(module).__name__}", "module")
        if value_fn is not None and not callable(value_fn):
            raise InvalidArgumentError(f"`value_fn` must be callable or None, got {type(value_fn).__name__}", "value_fn")
        super().__init__(observation_space, action_space, kind, vec_normalize, device)
        if critic not in (None, "v", "q"):
            raise UnknownChoiceError(f"unknown critic {critic!r}: choose 'v', 'q' or None", "critic")
        self.module = module
        self.value_fn = value_fn
        self.critic = None if value_fn is None else (critic or "v")
        std_t = torch.as_tensor(std, dtype=torch.float32, device=self.device)
        if not bool(torch.all(std_t > 0)):
            raise InvalidArgumentError(f"`std` must be > 0, got {std!r}", "std")
        self._std = std_t

    def _forward(self, z: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor | None]:
        out = self.module(z)
        if isinstance(out, tuple):
            if self.kind != "gaussian" or len(out) != 2:
                raise ShapeError("`module` returned a tuple: only 'gaussian' modules may return (mean, std)", "module")
            return out[0], out[1]
        return out, None

    def scores(self, z: torch.Tensor) -> torch.Tensor:
        return self._forward(z)[0]

    def distribution(self, z: torch.Tensor) -> D.Distribution:
        if self.kind != "gaussian":
            return super().distribution(z)
        mean, std = self._forward(z)
        std = self._std.expand_as(mean) if std is None else std.expand_as(mean)
        return D.Independent(D.Normal(mean, std), 1)

    def value(self, z: torch.Tensor, actions: torch.Tensor | None = None) -> torch.Tensor:
        if self.value_fn is None:
            return super().value(z, actions)
        out = self.value_fn(z) if actions is None else self.value_fn(z, _check_actions(self, actions, z.shape[0]))
        return out.reshape(z.shape[0])


class RandomVictim(Victim):
    """A uniformly random agent: RAD-CHT's level-0 agent, and a victim for attacks that only need the spaces.

    :meth:`act` draws one uniform action per row (``Discrete``: an index; ``Box``: uniform in the
    bounds) from a private seeded generator, so it is *not* deterministic: two calls give fresh draws,
    and :meth:`reseed` restarts them. :meth:`scores` is zero everywhere (uniform logits, or a zero action
    mean) yet depends on ``z`` in the autograd graph, so a gradient attack on it is well defined (zero
    gradient) and useless, as it should be against an agent that ignores what it sees.

    Args:
        observation_space: the raw observation space (a float32, float64 or uint8 Box).
        action_space: ``Discrete`` (kind ``"logits"``) or a bounded 1-D ``Box`` (kind ``"gaussian"``).
        seed: the seed of the action draws; ``None`` draws one (kept in :attr:`seed`).
        vec_normalize: observation statistics, as for :func:`from_sb3` (they set the policy space
            attacks measure ``eps`` in).

    Example:
        >>> import numpy as np
        >>> from gymnasium import spaces
        >>> from rad_wrappers.victims import RandomVictim
        >>> v = RandomVictim(spaces.Box(-1.0, 1.0, (3,), np.float32), spaces.Discrete(4), seed=0)
        >>> a = v.act(np.zeros((5, 3), np.float32))
        >>> a.shape, bool(np.all((0 <= a) & (a < 4)))
        ((5,), True)
        >>> v.reseed(0); bool(np.array_equal(v.act(np.zeros((5, 3), np.float32)), a))
        True
    """

    def __init__(
        self,
        observation_space: spaces.Space[Any],
        action_space: spaces.Space[Any],
        seed: int | None = None,
        vec_normalize: Any = None,
    ) -> None:
        kind = "logits" if isinstance(action_space, spaces.Discrete) else "gaussian"
        if isinstance(action_space, spaces.Box) and not (np.all(np.isfinite(action_space.low)) and np.all(np.isfinite(action_space.high))):
            raise SpaceNotSupportedError(
                f"`action_space` is {action_space}: a random victim draws uniformly in the bounds, so they must be finite "
                "(rescale the actions with gymnasium.wrappers.RescaleAction)",
                "action_space",
            )
        super().__init__(observation_space, action_space, kind, vec_normalize)
        self.seed = resolve_seed(seed)
        self._rng = np.random.default_rng(self.seed)
        self._width = int(action_space.n) if self.discrete else int(action_space.shape[0])  # type: ignore[attr-defined, index]

    def reseed(self, seed: int | None) -> None:
        """Restart the action draws from ``seed`` (``None``: fresh entropy)."""
        self.seed = resolve_seed(seed)
        self._rng = np.random.default_rng(self.seed)

    def scores(self, z: torch.Tensor) -> torch.Tensor:
        # Zero, but in the graph of z: autograd.grad then returns a zero gradient instead of failing.
        return (z.reshape(z.shape[0], -1).sum(dim=1, keepdim=True) * 0.0).expand(z.shape[0], self._width)

    def act(self, obs: np.ndarray) -> np.ndarray:
        """One uniform random action per row of the raw batch ``obs`` (int64 ``[N]`` or ``[N, act_dim]``)."""
        n = self.check_obs(obs).shape[0]
        if self.discrete:
            return np.asarray(self._rng.integers(0, self._width, size=n), dtype=np.int64)
        space = self.action_space
        assert isinstance(space, spaces.Box)
        return np.asarray(self._rng.uniform(space.low, space.high, size=(n, self._width)), dtype=space.dtype)

    def distribution(self, z: torch.Tensor) -> D.Distribution:
        if self.discrete:
            return super().distribution(z)
        mean = self.scores(z)
        return D.Independent(D.Normal(mean, torch.ones_like(mean)), 1)


class _SB3Victim(Victim):
    """Shared set-up of the Stable-Baselines3 adapters."""

    def __init__(self, model: Any, kind: str, vec_normalize: Any) -> None:
        self.model = model
        self.policy = model.policy
        self.policy.set_training_mode(False)
        super().__init__(model.observation_space, model.action_space, kind, vec_normalize, self.policy.device)


class SB3DQNVictim(_SB3Victim):
    """SB3 DQN: scores are the Q-values ``[N, A]``; ``value`` is ``Q(z, a)`` or ``max_a Q(z, a)``.

    A RAD-DRN acts by ``argmin_a δ(z, a)`` on its q-regret: with ``minimise=True`` (what
    :func:`from_sb3` picks for it) the scores are ``−δ``, so the greedy action, the softmax
    preference and every attack's loss treat it as they treat a DQN's ``argmax Q``.
    """

    critic = "q"

    def __init__(self, model: Any, vec_normalize: Any = None, minimise: bool = False) -> None:
        self.minimise = bool(minimise)
        super().__init__(model, "q", vec_normalize)

    def scores(self, z: torch.Tensor) -> torch.Tensor:
        q = self.policy.q_net(z)
        return -q if self.minimise else q

    def value(self, z: torch.Tensor, actions: torch.Tensor | None = None) -> torch.Tensor:
        q = self.scores(z)
        if actions is None:
            return q.max(dim=-1).values
        return q.gather(1, _check_actions(self, actions, z.shape[0])[:, None])[:, 0]


class SB3ActorCriticVictim(_SB3Victim):
    """SB3 PPO/A2C: ``"logits"`` for Discrete actions, ``"gaussian"`` (mean in env units, state-independent std)
    for Box actions; ``value`` is ``V(z)``."""

    critic = "v"

    def __init__(self, model: Any, vec_normalize: Any = None) -> None:
        if getattr(model.policy, "squash_output", False):
            raise SpaceNotSupportedError("PPO/A2C with squash_output=True (gSDE squashing) is not served", "model")
        kind = "logits" if isinstance(model.action_space, spaces.Discrete) else "gaussian"
        super().__init__(model, kind, vec_normalize)

    def scores(self, z: torch.Tensor) -> torch.Tensor:
        dist = self.policy.get_distribution(z).distribution
        return dist.logits if self.discrete else dist.mean

    def distribution(self, z: torch.Tensor) -> D.Distribution:
        dist = self.policy.get_distribution(z).distribution
        if self.discrete:
            return D.Categorical(logits=dist.logits)
        return D.Independent(D.Normal(dist.mean, dist.stddev), 1)

    def value(self, z: torch.Tensor, actions: torch.Tensor | None = None) -> torch.Tensor:
        if actions is not None:
            raise InvalidArgumentError("this victim's critic is V(s): call value(z) without `actions`", "actions")
        return self.policy.predict_values(z).reshape(z.shape[0])


class SB3ActorQVictim(_SB3Victim):
    """SB3 SAC/TD3: ``"deterministic"``; scores are the deterministic action in env units; ``value`` is the
    smaller of the twin critics ``min_i Q_i(z, a)``, ``a`` defaulting to the actor's action at ``z``."""

    critic = "q"

    def __init__(self, model: Any, vec_normalize: Any = None, stochastic_actor: bool = False) -> None:
        super().__init__(model, "deterministic", vec_normalize)
        self._stochastic_actor = stochastic_actor

    def _actor_scaled(self, z: torch.Tensor) -> torch.Tensor:
        if self._stochastic_actor:
            return self.policy.actor(z, deterministic=True)
        return self.policy.actor(z)

    def scores(self, z: torch.Tensor) -> torch.Tensor:
        return self._unscale_actions(self._actor_scaled(z))

    def distribution(self, z: torch.Tensor) -> D.Distribution:
        if not self._stochastic_actor or getattr(self.policy, "use_sde", False):
            return super().distribution(z)
        mean, log_std, _ = self.policy.actor.get_action_dist_params(z)
        half = 0.5 * (self._act_high - self._act_low)
        squash = [D.TanhTransform(cache_size=1), D.AffineTransform(self._act_low + half, half)]
        return D.Independent(D.TransformedDistribution(D.Normal(mean, log_std.exp()), squash), 1)

    def value(self, z: torch.Tensor, actions: torch.Tensor | None = None) -> torch.Tensor:
        a = self._actor_scaled(z) if actions is None else self._scale_actions(_check_actions(self, actions, z.shape[0]))
        qs = self.policy.critic(z, a)
        return torch.min(torch.cat(qs, dim=1), dim=1).values


class UtilityVictim(Victim):
    """:class:`~rad_wrappers.sb3.RadDRNUtility` (the conservatism trick) as a ``"q"`` victim.

    Per row, the chooser's greedy choice at ``z`` selects the scores: the value DQN's ``Q(z, ·)``
    (choice 0) or the RAD-DRN's ``−δ(z, ·)`` (choice 1). Their argmax is the action
    ``RadDRNUtility.predict`` takes. Gradients flow through the chosen model's scores, not through
    the choice, which is a hard switch. A perturbation that flips the choice still changes
    :meth:`act`, and so the success an attack wrapper measures.

    Attributes:
        chooser, value_victim, regret_victim: the three underlying :class:`SB3DQNVictim` adapters
            (the regret one minimising).
    """

    def __init__(self, model: Any, vec_normalize: Any = None) -> None:
        self.model = model
        self.chooser = SB3DQNVictim(model.chooser, vec_normalize)
        self.value_victim = from_sb3(model.value_model, vec_normalize)
        self.regret_victim = from_sb3(model.regret_model, vec_normalize)
        for name, v in (("value_model", self.value_victim), ("regret_model", self.regret_victim)):
            if not isinstance(v, SB3DQNVictim):
                # from_sb3 returns an _SB3Victim or a UtilityVictim: both keep the model.
                raise SpaceNotSupportedError(f"the utility's {name} is a {type(cast('_SB3Victim | UtilityVictim', v).model).__name__}: the conservatism trick serves DQN-family models", "model")
        super().__init__(self.value_victim.observation_space, self.value_victim.action_space, "q", vec_normalize, self.value_victim.device)

    def choices(self, z: torch.Tensor) -> torch.Tensor:
        """The chooser's greedy choice per row (0: the value model, 1: the regret model)."""
        return self.chooser.scores(z).argmax(dim=-1)

    def scores(self, z: torch.Tensor) -> torch.Tensor:
        pick_regret = (self.choices(z) == 1)[:, None]
        return torch.where(pick_regret, self.regret_victim.scores(z), self.value_victim.scores(z))


def is_argmin_policy(policy: Any) -> bool:
    """Whether ``policy`` acts by ``argmin`` over its network's outputs: its class says so with
    ``argmin_policy = True`` (RAD-DRN's policies do); absent means ``False`` (SB3's argmax)."""
    return getattr(type(policy), "argmin_policy", False) is True


def _is_policy_chooser(model: Any) -> bool:
    """Whether ``model`` is a conservatism-trick chooser (:class:`~rad_wrappers.sb3.RadDRNUtility`):
    its class says so with ``policy_chooser = True`` and it has ``chooser``, ``value_model`` and ``regret_model``."""
    return getattr(type(model), "policy_chooser", False) is True and all(
        hasattr(model, name) for name in ("chooser", "value_model", "regret_model")
    )


def from_sb3(model: Any, vec_normalize: Any = None) -> Victim:
    """The victim adapter of a Stable-Baselines3 model.

    DQN gives a ``"q"`` victim, PPO/A2C a ``"logits"`` (Discrete) or ``"gaussian"`` (Box) one,
    SAC/TD3 a ``"deterministic"`` one. Subclasses of these algorithms (RAD-DRN, RAD-PPO) are
    recognised by their policy class; a DQN policy whose class sets ``argmin_policy = True``
    (RAD-DRN's) is scored by ``−Q`` (:func:`is_argmin_policy`). A model whose class sets
    ``policy_chooser = True`` (:class:`~rad_wrappers.sb3.RadDRNUtility`) gives a :class:`UtilityVictim`.
    This module imports nothing of :mod:`rad_wrappers.sb3`: the flags are the interface.

    Args:
        model: a trained (or untrained) SB3 model.
        vec_normalize: the ``VecNormalize`` the model was trained under (or its
            ``(obs_rms, clip_obs, epsilon)``, or a dict with those keys): the attack then works,
            and measures ``eps``, in the normalised space the policy sees.

    Returns:
        The victim. Its ``observation_space`` is ``model.observation_space``: pass observations
        laid out as the model receives them (e.g. channel-first after ``VecTransposeImage``).

    Example:
        >>> import gymnasium as gym
        >>> from stable_baselines3 import DQN
        >>> from rad_wrappers.victims import from_sb3
        >>> from_sb3(DQN("MlpPolicy", gym.make("CartPole-v1"))).kind
        'q'
    """
    from stable_baselines3.common.policies import ActorCriticPolicy
    from stable_baselines3.dqn.policies import DQNPolicy
    from stable_baselines3.sac.policies import SACPolicy
    from stable_baselines3.td3.policies import TD3Policy

    if _is_policy_chooser(model):
        return UtilityVictim(model, vec_normalize)
    policy = getattr(model, "policy", None)
    if isinstance(policy, DQNPolicy):
        # An argmin policy (RAD-DRN's, rad_wrappers.sb3.drn) acts by argmin over its q-regret.
        return SB3DQNVictim(model, vec_normalize, minimise=is_argmin_policy(policy))
    if isinstance(policy, ActorCriticPolicy):
        return SB3ActorCriticVictim(model, vec_normalize)
    if isinstance(policy, SACPolicy):
        return SB3ActorQVictim(model, vec_normalize, stochastic_actor=True)
    if isinstance(policy, TD3Policy):
        return SB3ActorQVictim(model, vec_normalize, stochastic_actor=False)
    raise SpaceNotSupportedError(
        f"`model` is a {type(model).__name__} with policy {type(policy).__name__}: from_sb3 serves DQN, PPO, A2C, SAC "
        "and TD3 (and their subclasses) and RadDRNUtility; wrap other networks in TorchVictim",
        "model",
    )
