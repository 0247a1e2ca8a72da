"""A reward oracle learned online from the env's own transitions (any env).

Where the reward is no known function of observation and action, CCER still
needs ``R(s, a)`` on the neighbours of the observed state (section 4.1 of the
paper). :class:`LearnedRewardModel` regresses the rewards the wrapper sees,
``(observation, action, reward)``, with a small torch network: an MLP for
vector observations, a small CNN for image observations.
"""

from __future__ import annotations

import math
import os
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any, Sequence

import numpy as np
import torch
from gymnasium import spaces
from torch import nn

from rad_wrappers._io import atomic_write
from rad_wrappers.error import DtypeError, InvalidArgumentError, ShapeError, SpaceNotSupportedError
from rad_wrappers.neighbourhood import resolve_seed
from rad_wrappers.oracles.base import RewardOracle
from rad_wrappers.validation import check_int, check_real

if TYPE_CHECKING:
    from stable_baselines3.common.running_mean_std import RunningMeanStd

__all__ = ["LearnedRewardModel"]

_FORMAT = 1
_OBS_STD_FLOOR = 1e-2  # a feature that never varied is not blown up by a small neighbourhood step
_OBS_CLIP = 10.0  # normalised vector features are clipped to +-10 standard deviations
_REWARD_STD_FLOOR = 1e-6
_PREDICT_CHUNK = 4096


# --------------------------------------------------------------------------- spaces


@dataclass(frozen=True)
class _ObsLayout:
    """How observations enter the network."""

    shape: tuple[int, ...]  # shape of one observation as passed in (flat for Dict/Tuple)
    image: str | None  # None (vector), "hw", "chw", "hwc", "shwc" or "schw"
    channels: int = 0
    height: int = 0
    width: int = 0

    @property
    def dim(self) -> int:
        return int(np.prod(self.shape))

    def signature(self) -> str:
        return f"{self.image or 'vector'}:{list(self.shape)}"


def _image_layout(shape: tuple[int, ...]) -> _ObsLayout:
    """The layout of a uint8 image: channels go on the axis that is shorter than the spatial ones."""
    if len(shape) == 2:
        return _ObsLayout(shape, "hw", 1, shape[0], shape[1])
    if len(shape) == 3:
        if shape[0] < shape[-1]:
            return _ObsLayout(shape, "chw", shape[0], shape[1], shape[2])
        return _ObsLayout(shape, "hwc", shape[2], shape[0], shape[1])
    s = shape[0]
    if shape[1] < shape[-1]:
        return _ObsLayout(shape, "schw", s * shape[1], shape[2], shape[3])
    return _ObsLayout(shape, "shwc", s * shape[3], shape[1], shape[2])


def _observation_layout(space: Any) -> tuple[_ObsLayout, spaces.Box]:
    """The layout of ``space``'s observations and the Box they live in."""
    if isinstance(space, spaces.Box):
        if space.dtype == np.uint8 and len(space.shape) in (2, 3, 4) and min(space.shape) > 0:
            return _image_layout(tuple(space.shape)), space
        return _ObsLayout(tuple(space.shape), None), space
    if isinstance(space, (spaces.Dict, spaces.Tuple)):
        try:
            flat = spaces.flatten_space(space)
        except (NotImplementedError, TypeError, ValueError):
            flat = None
        if isinstance(flat, spaces.Box) and flat.shape[0] > 0:
            return _ObsLayout(tuple(flat.shape), None), flat
        raise SpaceNotSupportedError(
            f"`observation_space` is {space}: a Dict/Tuple must flatten to a non-empty Box "
            "(leaves Box, Discrete, MultiDiscrete or MultiBinary); drop or encode the other leaves first",
            "observation_space",
        )
    raise SpaceNotSupportedError(
        f"`observation_space` is {space!r}: the learned reward model serves Box spaces (vectors, or uint8 images) "
        "and Dict/Tuple spaces (flattened); wrap discrete observations in a Box (e.g. one-hot) first",
        "observation_space",
    )


class _ActionEncoder:
    """Actions ``[M, ...]`` as float32 features ``[M, dim]``: one-hot for Discrete and MultiDiscrete, scaled for Box."""

    def __init__(self, space: Any) -> None:
        self.shape: tuple[int, ...]
        if isinstance(space, spaces.Discrete):
            self.kind, self.shape = "discrete", ()
            self.nvec = np.array([int(space.n)], dtype=np.int64)
            self.start = np.array([int(space.start)], dtype=np.int64)
        elif isinstance(space, spaces.MultiDiscrete):
            self.kind, self.shape = "multidiscrete", tuple(space.shape)
            self.nvec = np.asarray(space.nvec, dtype=np.int64).reshape(-1)
            self.start = np.asarray(space.start, dtype=np.int64).reshape(-1)
        elif isinstance(space, spaces.Box):
            self.kind, self.shape = "box", tuple(space.shape)
            low = np.asarray(space.low, dtype=np.float64).reshape(-1)
            high = np.asarray(space.high, dtype=np.float64).reshape(-1)
            bounded = np.isfinite(low) & np.isfinite(high) & (high > low)
            self.mid = np.where(bounded, (low + high) / 2, 0.0)
            self.half = np.where(bounded, (high - low) / 2, 1.0)
        else:
            raise SpaceNotSupportedError(
                f"`action_space` is {space!r}: the learned reward model serves Discrete, MultiDiscrete and Box actions",
                "action_space",
            )
        self.dim = int(self.nvec.sum()) if self.kind != "box" else int(np.prod(self.shape))

    def signature(self) -> str:
        sizes = self.nvec.tolist() if self.kind != "box" else list(self.shape)
        return f"{self.kind}:{sizes}"

    def encode(self, actions: Any, m: int) -> np.ndarray:
        arr = np.asarray(actions)
        if arr.dtype.kind not in "fiub":
            raise DtypeError(f"`actions` has dtype {arr.dtype}: pass numeric actions", "actions")
        if arr.shape == (m,) + self.shape or (self.shape in ((), (1,)) and arr.shape in ((m,), (m, 1))):
            arr = arr.reshape(m, -1)
        else:
            raise ShapeError(
                f"`actions` has shape {arr.shape}: pass one action per observation, shape ({m}, *{self.shape})", "actions"
            )
        if self.kind == "box":
            x = arr.astype(np.float64)
            if not np.all(np.isfinite(x)):
                raise InvalidArgumentError("`actions` contains NaN or infinite values: pass finite actions", "actions")
            return ((x - self.mid) / self.half).astype(np.float32)
        return self._one_hot(arr, m)

    def _one_hot(self, arr: np.ndarray, m: int) -> np.ndarray:
        if arr.dtype.kind == "f" and not np.all(np.isfinite(arr) & (arr == np.round(arr))):
            raise InvalidArgumentError("`actions` of a discrete space must be whole numbers", "actions")
        index = arr.astype(np.int64) - self.start
        if np.any(index < 0) or np.any(index >= self.nvec):
            raise InvalidArgumentError(
                f"`actions` has values outside the action space (start {self.start.tolist()}, sizes {self.nvec.tolist()}): "
                "pass actions drawn from the env's action space",
                "actions",
            )
        offsets = np.concatenate([[0], np.cumsum(self.nvec)[:-1]])
        out = np.zeros((m, self.dim), dtype=np.float32)
        out[np.arange(m)[:, None], offsets + index] = 1.0
        return out


# --------------------------------------------------------------------------- statistics and storage


def _moments(shape: tuple[int, ...]) -> RunningMeanStd:
    """SB3's :class:`~stable_baselines3.common.running_mean_std.RunningMeanStd` over every row seen,
    started from nothing (``count`` 0, so the first batch's moments are taken exactly)."""
    from stable_baselines3.common.running_mean_std import RunningMeanStd

    return RunningMeanStd(epsilon=0.0, shape=shape)


def _moments_std(rms: RunningMeanStd, floor: float) -> np.ndarray:
    """The running standard deviation, at least ``floor`` (ones before any row was seen)."""
    if rms.count == 0:
        return np.ones_like(rms.mean)
    return np.maximum(np.sqrt(rms.var), floor)


def _moments_state(rms: RunningMeanStd) -> dict[str, Any]:
    var = np.asarray(rms.var, dtype=np.float64)
    return {
        "count": float(rms.count),
        "mean": torch.from_numpy(np.array(rms.mean, dtype=np.float64)),
        "var": torch.from_numpy(var.copy()),
        "m2": torch.from_numpy(np.asarray(var * float(rms.count), dtype=np.float64)),  # what older files held
    }


def _load_moments(rms: RunningMeanStd, state: dict[str, Any]) -> None:
    mean = state["mean"].numpy().astype(np.float64)
    if mean.shape != np.shape(rms.mean):
        raise ShapeError(f"saved statistics have shape {mean.shape}, this model's {np.shape(rms.mean)}", "state")
    count = float(state["count"])
    if "var" in state:
        var = state["var"].numpy().astype(np.float64)
    else:  # an older file: Chan's sum of squared deviations
        var = state["m2"].numpy().astype(np.float64) / count if count > 0 else np.ones_like(mean)
    rms.count, rms.mean, rms.var = count, mean, var


class _RingBuffer:
    """The last ``capacity`` transitions; storage grows by doubling until it reaches ``capacity``."""

    def __init__(self, capacity: int, obs_shape: tuple[int, ...], obs_dtype: np.dtype, act_dim: int) -> None:
        self.capacity, self.pos, self.size = capacity, 0, 0
        self.obs = np.zeros((0,) + obs_shape, dtype=obs_dtype)
        self.act = np.zeros((0, act_dim), dtype=np.float32)
        self.rew = np.zeros((0,), dtype=np.float64)

    def __len__(self) -> int:
        return self.size

    def _grow(self, needed: int) -> None:
        if len(self.obs) >= needed:
            return
        new = min(self.capacity, max(needed, 2 * len(self.obs), 1024))
        for name in ("obs", "act", "rew"):
            old = getattr(self, name)
            grown = np.zeros((new,) + old.shape[1:], dtype=old.dtype)
            grown[: len(old)] = old
            setattr(self, name, grown)

    def add(self, obs: np.ndarray, act: np.ndarray, rew: np.ndarray) -> None:
        n = len(obs)
        if n >= self.capacity:
            obs, act, rew = obs[-self.capacity :], act[-self.capacity :], rew[-self.capacity :]
            self._grow(self.capacity)
            self.obs[:], self.act[:], self.rew[:] = obs, act, rew
            self.pos, self.size = 0, self.capacity
            return
        self._grow(min(self.capacity, self.size + n))
        index = (self.pos + np.arange(n)) % self.capacity
        self.obs[index], self.act[index], self.rew[index] = obs, act, rew
        self.pos = (self.pos + n) % self.capacity
        self.size = min(self.size + n, self.capacity)

    def state(self) -> dict[str, Any]:
        s = self.size
        return {
            "obs": torch.from_numpy(self.obs[:s].copy()),
            "act": torch.from_numpy(self.act[:s].copy()),
            "rew": torch.from_numpy(self.rew[:s].copy()),
            "pos": self.pos,
        }

    def load(self, state: dict[str, Any]) -> None:
        obs, act, rew = state["obs"].numpy(), state["act"].numpy(), state["rew"].numpy()
        if len(obs) > self.capacity:
            raise InvalidArgumentError(
                f"the saved buffer holds {len(obs)} transitions but `buffer_size` is {self.capacity}: "
                f"construct the model with buffer_size >= {len(obs)}, or save without the buffer",
                "buffer_size",
            )
        self.obs = np.zeros((0,) + self.obs.shape[1:], dtype=self.obs.dtype)
        self.act = np.zeros((0, self.act.shape[1]), dtype=np.float32)
        self.rew = np.zeros((0,), dtype=np.float64)
        self.pos, self.size = 0, 0
        if len(obs):
            self._grow(len(obs))
            self.obs[: len(obs)], self.act[: len(obs)], self.rew[: len(obs)] = obs, act, rew
            self.size, self.pos = len(obs), int(state["pos"]) % self.capacity


# --------------------------------------------------------------------------- network


def _conv_encoder(layout: _ObsLayout) -> nn.Sequential:
    """Three conv layers: Nature-DQN strides (narrower) for frames of 36 px and more, 3x3 ones below."""
    c = layout.channels
    if min(layout.height, layout.width) >= 36:
        convs = [nn.Conv2d(c, 16, 8, stride=4), nn.Conv2d(16, 32, 4, stride=2), nn.Conv2d(32, 32, 3, stride=1)]
    else:
        convs = [nn.Conv2d(c, 16, 3, 1, 1), nn.Conv2d(16, 32, 3, 2, 1), nn.Conv2d(32, 32, 3, 2, 1)]
    layers: list[nn.Module] = []
    for conv in convs:
        layers += [conv, nn.ReLU()]
    return nn.Sequential(*layers, nn.Flatten())


class _RewardNet(nn.Module):
    """``R(s, a)``: an encoder of the observation, concatenated with the action features, then an MLP to one output."""

    def __init__(self, layout: _ObsLayout, act_dim: int, hidden: Sequence[int]) -> None:
        super().__init__()
        if layout.image is None:
            self.encoder: nn.Module = nn.Identity()
            width = layout.dim
        else:
            self.encoder = _conv_encoder(layout)
            probe = torch.zeros(1, layout.channels, layout.height, layout.width, device="meta")
            width = int(self.encoder(probe).shape[1])
        layers: list[nn.Module] = []
        width += act_dim
        for h in hidden:
            layers += [nn.Linear(width, h), nn.ReLU()]
            width = h
        self.head = nn.Sequential(*layers, nn.Linear(width, 1))

    def forward(self, obs: torch.Tensor, act: torch.Tensor) -> torch.Tensor:
        return self.head(torch.cat([self.encoder(obs), act], dim=1)).squeeze(1)


def _build_net(layout: _ObsLayout, act_dim: int, hidden: Sequence[int], seed: int) -> _RewardNet:
    """The network, initialised as torch's defaults do but from a generator of its own (global RNG untouched)."""
    with torch.device("meta"):
        net = _RewardNet(layout, act_dim, hidden)
    net = net.to_empty(device="cpu")
    gen = torch.Generator(device="cpu").manual_seed(seed)
    with torch.no_grad():
        for module in net.modules():
            if isinstance(module, (nn.Linear, nn.Conv2d)):
                nn.init.kaiming_uniform_(module.weight, a=math.sqrt(5), generator=gen)
                bound = 1.0 / math.sqrt(module.weight[0].numel())
                assert module.bias is not None
                nn.init.uniform_(module.bias, -bound, bound, generator=gen)
    return net


# --------------------------------------------------------------------------- argument checks


def _check_hidden(hidden: Any) -> tuple[int, ...]:
    if isinstance(hidden, (str, bytes)) or not isinstance(hidden, Sequence):
        raise InvalidArgumentError(f"`hidden` must be a sequence of layer widths such as (64, 64), got {hidden!r}", "hidden")
    return tuple(check_int(h, "hidden", 1, meaning="each hidden layer's width") for h in hidden)


def _check_device(device: Any) -> torch.device:
    try:
        dev = torch.device(device)
        torch.zeros(1, device=dev)
    except (RuntimeError, TypeError, AssertionError) as exc:
        raise InvalidArgumentError(f"`device` {device!r} is not usable here ({exc}): pass 'cpu' or an available device", "device") from None
    return dev


# --------------------------------------------------------------------------- the oracle


class LearnedRewardModel(RewardOracle):
    """A small torch network ``R(s, a)`` fitted online to the transitions the wrapper observes.

    :meth:`update` stores ``(observation, action, reward)`` in a ring buffer; once it holds
    ``warmup`` transitions, every ``train_every``-th call runs ``gradient_steps`` Adam steps on
    the mean squared error of a minibatch of ``batch_size`` drawn (with replacement) from it.
    :meth:`rewards` answers ``R(s, a)`` for a batch without training.

    Networks: vector observations (a Box, or a Dict/Tuple given flattened) are standardised
    with running statistics (standard deviations floored at 0.01, so that a feature that never
    varied is not blown up by a neighbourhood step; values clipped to 10 standard deviations)
    and go through an MLP of widths ``hidden``; image observations
    (a uint8 Box of 2, 3 or 4 axes: HxW, CxHxW or HxWxC, and stacks SxHxWxC or SxCxHxW; the
    channel axis is the one shorter than the spatial ones) are scaled to [0, 1] and go
    through three conv layers before that MLP. Discrete and MultiDiscrete actions are
    one-hot encoded (per dimension), Box actions flattened and scaled to [-1, 1] where
    bounded. The regression target is the reward standardised with running statistics.

    Before any training the predictions are those of the random initial network and mean
    nothing: check :attr:`is_fitted` (and :attr:`n_seen`, :attr:`n_updates`) before trusting
    them, and measure the fidelity (:func:`rad_wrappers.oracles.measure_fidelity`).
    The same seed and the same transitions give bit-identical predictions; the global torch
    and numpy random states are not touched. Image buffers hold ``buffer_size`` raw frames:
    an 84x84x4 Atari stack costs 28 kB each, so pass a smaller ``buffer_size`` there.

    Args:
        observation_space: the env's (single) observation space.
        action_space: the env's (single) action space: Discrete, MultiDiscrete or Box.
        hidden: widths of the MLP's hidden layers; ``()`` gives a linear model.
        lr: Adam's learning rate.
        buffer_size: transitions kept (the most recent).
        batch_size: transitions per gradient step.
        train_every: train on every ``train_every``-th call of :meth:`update`.
        gradient_steps: Adam steps per training round.
        warmup: transitions in the buffer before the first training round.
        seed: seed of the initial weights and of the minibatch draws; ``None`` draws one
            (kept in :attr:`seed`).
        device: the torch device of the network.

    Attributes:
        layout: how observations enter the network: ``layout.image`` is ``None`` for vectors,
            else the image layout (``"hw"``, ``"chw"``, ``"hwc"``, ``"shwc"`` or ``"schw"``).
        frozen: when True, :meth:`update` neither stores nor trains (for evaluation).
        last_loss: the last minibatch loss (MSE of standardised rewards), NaN before training.

    Example:
        >>> import numpy as np
        >>> from gymnasium import spaces
        >>> from rad_wrappers.oracles import LearnedRewardModel
        >>> obs_space = spaces.Box(-1.0, 1.0, shape=(2,), dtype=np.float32)
        >>> model = LearnedRewardModel(obs_space, spaces.Discrete(2), hidden=(32,), batch_size=64,
        ...                            warmup=64, gradient_steps=8, seed=0)
        >>> rng = np.random.default_rng(0)
        >>> for _ in range(40):  # r = s0 + a
        ...     obs, act = rng.uniform(-1, 1, (16, 2)), rng.integers(0, 2, 16)
        ...     model.update(obs, act, obs[:, 0] + act)
        >>> model.n_seen, model.is_fitted
        (640, True)
        >>> pred = model(np.array([[0.5, 0.0], [-0.5, 0.0]]), np.array([1, 0]))
        >>> pred.shape, bool(np.all(np.abs(pred - [1.5, -0.5]) < 0.25))
        ((2,), True)
    """

    exact = False

    layout: _ObsLayout
    actions: _ActionEncoder
    hidden: tuple[int, ...]
    lr: float
    buffer_size: int
    batch_size: int
    train_every: int
    gradient_steps: int
    warmup: int
    seed: int
    device: torch.device
    observation_space: spaces.Space[Any]
    action_space: spaces.Space[Any]
    frozen: bool
    last_loss: float
    _net: _RewardNet
    _opt: torch.optim.Adam
    _rng: np.random.Generator
    _obs_dtype: np.dtype[Any]
    _buffer: _RingBuffer
    _obs_moments: RunningMeanStd
    _reward_moments: RunningMeanStd
    _n_seen: int
    _n_updates: int
    _n_calls: int
    _pixel_low: torch.Tensor
    _pixel_scale: torch.Tensor
    _stats: dict[str, Any]

    def __init__(
        self,
        observation_space: spaces.Space[Any],
        action_space: spaces.Space[Any],
        hidden: Sequence[int] = (64, 64),
        lr: float = 1e-3,
        buffer_size: int = 100_000,
        batch_size: int = 256,
        train_every: int = 1,
        gradient_steps: int = 1,
        warmup: int = 256,
        seed: int | None = None,
        device: str | torch.device = "cpu",
    ) -> None:
        self.layout, box = _observation_layout(observation_space)
        self.actions = _ActionEncoder(action_space)
        self.hidden = _check_hidden(hidden)
        self.lr = check_real(lr, "lr", 0.0, low_open=True, meaning="Adam's learning rate")
        self.buffer_size = check_int(buffer_size, "buffer_size", 1, meaning="transitions kept")
        self.batch_size = check_int(batch_size, "batch_size", 1, meaning="transitions per gradient step")
        self.train_every = check_int(train_every, "train_every", 1, meaning="train on every n-th update call")
        self.gradient_steps = check_int(gradient_steps, "gradient_steps", 1, meaning="Adam steps per training round")
        self.warmup = check_int(warmup, "warmup", 0, meaning="transitions stored before training starts")
        if self.warmup > self.buffer_size:
            raise InvalidArgumentError(
                f"`warmup` ({self.warmup}) exceeds `buffer_size` ({self.buffer_size}), so training would never start: "
                "lower warmup or raise buffer_size",
                "warmup",
            )
        self.seed = resolve_seed(seed)
        self.device = _check_device(device)
        self.observation_space, self.action_space = observation_space, action_space
        self.frozen = False
        self.last_loss = math.nan
        init_seq, draw_seq = np.random.SeedSequence(self.seed).spawn(2)
        self._net = _build_net(self.layout, self.actions.dim, self.hidden, int(init_seq.generate_state(1, np.uint64)[0]))
        self._net.to(self.device)
        self._opt = torch.optim.Adam(self._net.parameters(), lr=self.lr)
        self._rng = np.random.default_rng(draw_seq)
        self._obs_dtype = np.dtype(np.uint8) if self.layout.image else np.dtype(np.float32)
        self._buffer = _RingBuffer(self.buffer_size, self.layout.shape, self._obs_dtype, self.actions.dim)
        self._obs_moments = _moments((self.layout.dim,))
        self._reward_moments = _moments(())
        self._n_seen = self._n_updates = self._n_calls = 0
        self._snapshot_statistics()
        if self.layout.image:
            low = np.asarray(box.low, dtype=np.float32)
            span = np.maximum(np.asarray(box.high, dtype=np.float32) - low, 1.0)
            self._pixel_low = torch.from_numpy(low).to(self.device)
            self._pixel_scale = torch.from_numpy(1.0 / span).to(self.device)

    # ---------------------------------------------------------------- properties

    @property
    def n_seen(self) -> int:
        """Transitions passed to :meth:`update` (while not frozen)."""
        return self._n_seen

    @property
    def n_updates(self) -> int:
        """Adam steps taken."""
        return self._n_updates

    @property
    def is_fitted(self) -> bool:
        """Whether the network has been trained at all (otherwise its predictions are meaningless)."""
        return self._n_updates > 0

    # ---------------------------------------------------------------- the oracle interface

    def rewards(self, observations: Any, actions: Any) -> np.ndarray:
        """Predicted rewards ``[M]`` (float64) of ``M`` observation-action pairs; no training."""
        obs = self._check_observations(observations)
        m = len(obs)
        act = self.actions.encode(actions, m)
        mean, std = self._stats["reward_mean"], self._stats["reward_std"]
        out = np.empty(m, dtype=np.float64)
        with torch.inference_mode():
            for i in range(0, m, _PREDICT_CHUNK):
                j = min(i + _PREDICT_CHUNK, m)
                pred = self._net(self._obs_tensor(obs[i:j]), torch.from_numpy(act[i:j]).to(self.device))
                out[i:j] = pred.double().cpu().numpy()
        return mean + std * out

    def update(self, observations: Any, actions: Any, rewards: Any) -> None:
        """Store the transitions ``(s, a, r)`` and, when due, train.

        Args:
            observations: ``[M, *obs_shape]`` (flattened ``[M, D]`` for Dict/Tuple spaces).
            actions: ``[M, *action_shape]``, the actions taken in those observations.
            rewards: ``[M]``, the rewards the env returned for them.
        """
        if self.frozen:
            return
        obs = self._check_observations(observations)
        m = len(obs)
        act = self.actions.encode(actions, m)
        rew = self._check_rewards(rewards, m)
        if m == 0:
            return
        if self.layout.image is None:
            self._obs_moments.update(obs.reshape(m, -1).astype(np.float64))
        self._reward_moments.update(rew)
        self._buffer.add(obs.astype(self._obs_dtype, copy=False), act, rew)
        self._n_seen += m
        self._n_calls += 1
        if len(self._buffer) >= max(self.warmup, 1) and self._n_calls % self.train_every == 0:
            self._train()

    # ---------------------------------------------------------------- internals

    def _check_observations(self, observations: Any) -> np.ndarray:
        arr = np.asarray(observations)
        if arr.dtype.kind not in "fiub":
            raise DtypeError(f"`observations` has dtype {arr.dtype}: pass numeric observations", "observations")
        shape = self.layout.shape
        if arr.ndim != len(shape) + 1 or arr.shape[1:] != shape:
            flat = " (flatten Dict/Tuple observations with gymnasium.spaces.flatten)" if isinstance(
                self.observation_space, (spaces.Dict, spaces.Tuple)
            ) else ""
            raise ShapeError(f"`observations` has shape {arr.shape}: pass a batch [M, *{shape}]{flat}", "observations")
        if arr.dtype.kind == "f" and not np.all(np.isfinite(arr)):
            raise InvalidArgumentError("`observations` contains NaN or infinite values: pass finite observations", "observations")
        return arr

    @staticmethod
    def _check_rewards(rewards: Any, m: int) -> np.ndarray:
        try:
            rew = np.asarray(rewards, dtype=np.float64)
        except (TypeError, ValueError):
            raise InvalidArgumentError(f"`rewards` must be numbers, got {type(rewards).__name__}", "rewards") from None
        if rew.size != m or rew.ndim > 2:
            raise ShapeError(f"`rewards` has shape {rew.shape}: pass one reward per observation, shape ({m},)", "rewards")
        rew = rew.reshape(m)
        if not np.all(np.isfinite(rew)):
            raise InvalidArgumentError("`rewards` contains NaN or infinite values: pass finite rewards", "rewards")
        return rew

    def _obs_tensor(self, obs: np.ndarray) -> torch.Tensor:
        """A batch of raw observations as the network's input (standardised vectors, or NCHW images in [0, 1])."""
        b = len(obs)
        if self.layout.image is None:
            mean, std = self._stats["obs_mean"], self._stats["obs_std"]
            x = np.clip((obs.reshape(b, -1) - mean) / std, -_OBS_CLIP, _OBS_CLIP)
            return torch.from_numpy(x.astype(np.float32)).to(self.device)
        pixels = np.ascontiguousarray(obs if obs.dtype == np.uint8 else obs.astype(np.float32))
        x = (torch.from_numpy(pixels).to(self.device).float() - self._pixel_low) * self._pixel_scale
        lay = self.layout
        if lay.image == "hw":
            x = x.unsqueeze(1)
        elif lay.image == "hwc":
            x = x.permute(0, 3, 1, 2)
        elif lay.image == "shwc":
            x = x.permute(0, 1, 4, 2, 3)
        return x.reshape(b, lay.channels, lay.height, lay.width)

    def _snapshot_statistics(self) -> None:
        # Predictions use the statistics of the latest training step, not the running ones:
        # between training steps the model's answers stay fixed, so storing transitions alone
        # (e.g. before ``warmup``) never changes them and seeded runs replay exactly.
        self._stats = {
            "obs_mean": np.array(self._obs_moments.mean, dtype=np.float64),
            "obs_std": _moments_std(self._obs_moments, _OBS_STD_FLOOR),
            "reward_mean": float(self._reward_moments.mean),
            "reward_std": float(_moments_std(self._reward_moments, _REWARD_STD_FLOOR)),
        }

    def _train(self) -> None:
        buf = self._buffer
        self._snapshot_statistics()
        mean, std = self._stats["reward_mean"], self._stats["reward_std"]
        for _ in range(self.gradient_steps):
            index = self._rng.integers(0, len(buf), size=self.batch_size)
            target = torch.from_numpy(((buf.rew[index] - mean) / std).astype(np.float32)).to(self.device)
            pred = self._net(self._obs_tensor(buf.obs[index]), torch.from_numpy(buf.act[index]).to(self.device))
            loss = torch.mean((pred - target) ** 2)
            self._opt.zero_grad(set_to_none=True)
            loss.backward()
            self._opt.step()
            self._n_updates += 1
        self.last_loss = float(loss.detach())

    def _config(self) -> dict[str, Any]:
        return {"observations": self.layout.signature(), "actions": self.actions.signature(), "hidden": list(self.hidden)}

    # ---------------------------------------------------------------- persistence

    def state_dict(self, include_buffer: bool = False) -> dict[str, Any]:
        """Everything learned: weights, optimiser, running statistics, counters and the minibatch RNG.

        Args:
            include_buffer: also keep the stored transitions, so that training resumes exactly
                as if never interrupted (large for image observations).
        """
        return {
            "format": _FORMAT,
            "config": self._config(),
            "net": {k: v.detach().cpu().clone() for k, v in self._net.state_dict().items()},
            "optimizer": self._opt.state_dict(),
            "obs_moments": _moments_state(self._obs_moments),
            "reward_moments": _moments_state(self._reward_moments),
            "prediction_statistics": {k: np.asarray(v).tolist() for k, v in self._stats.items()},
            "counters": {"n_seen": self._n_seen, "n_updates": self._n_updates, "n_calls": self._n_calls},
            "rng": self._rng.bit_generator.state,
            "last_loss": self.last_loss,
            "buffer": self._buffer.state() if include_buffer else None,
        }

    def load_state_dict(self, state: dict[str, Any]) -> None:
        """Restore :meth:`state_dict`'s output into a model built for the same spaces and ``hidden``.

        Hyperparameters (``lr``, ``batch_size``, ...) stay this model's. Without a saved buffer the
        buffer starts empty and training resumes after ``warmup`` new transitions.
        """
        if not isinstance(state, dict) or state.get("format") != _FORMAT:
            raise InvalidArgumentError(f"`state` is not a LearnedRewardModel state (format {_FORMAT})", "state")
        if state["config"] != self._config():
            raise ShapeError(
                f"`state` was saved by a model for {state['config']}, this one is for {self._config()}: "
                "build the model with the same spaces and hidden widths",
                "state",
            )
        self._net.load_state_dict(state["net"])
        self._opt.load_state_dict(state["optimizer"])
        for group in self._opt.param_groups:
            group["lr"] = self.lr
        _load_moments(self._obs_moments, state["obs_moments"])
        _load_moments(self._reward_moments, state["reward_moments"])
        saved = state["prediction_statistics"]
        self._stats = {
            "obs_mean": np.asarray(saved["obs_mean"], dtype=np.float64),
            "obs_std": np.asarray(saved["obs_std"], dtype=np.float64),
            "reward_mean": float(saved["reward_mean"]),
            "reward_std": float(saved["reward_std"]),
        }
        counters = state["counters"]
        self._n_seen, self._n_updates, self._n_calls = int(counters["n_seen"]), int(counters["n_updates"]), int(counters["n_calls"])
        self._rng.bit_generator.state = state["rng"]
        self.last_loss = float(state["last_loss"])
        if state["buffer"] is not None:
            self._buffer.load(state["buffer"])
        else:
            self._buffer = _RingBuffer(self.buffer_size, self.layout.shape, self._obs_dtype, self.actions.dim)

    def save(self, path: str | os.PathLike[str], include_buffer: bool = False) -> None:
        """Write :meth:`state_dict` to ``path`` atomically (a temporary file in the same folder, then a rename)."""
        state = self.state_dict(include_buffer)
        atomic_write(path, lambda tmp: torch.save(state, tmp), ".pt")

    def load(self, path: str | os.PathLike[str]) -> "LearnedRewardModel":
        """Read a file written by :meth:`save` into this model (built for the same spaces); returns ``self``."""
        state = torch.load(os.fspath(path), map_location="cpu", weights_only=True)
        self.load_state_dict(state)
        return self

    def __repr__(self) -> str:
        net = "cnn+mlp" if self.layout.image else "mlp"
        return (
            f"LearnedRewardModel({net}, hidden={self.hidden}, observations={self.layout.signature()}, "
            f"actions={self.actions.signature()}, n_seen={self._n_seen}, n_updates={self._n_updates}, seed={self.seed})"
        )
