"""Conversions between torchrl specs and tensors and what the rest of rad_wrappers takes (gymnasium spaces, numpy)."""

from __future__ import annotations

from typing import Any

import numpy as np
import torch
from gymnasium import spaces
from torchrl.data import Bounded, Categorical, OneHot, Unbounded

from rad_wrappers.error import SpaceNotSupportedError

__all__ = ["box_from_spec", "discrete_from_spec", "gym_env_of", "leaf_spec", "actions_as_env_takes"]


def leaf_spec(env: Any, key: Any, group: str = "observation") -> Any:
    """The spec of ``key`` in ``env``'s observation (or ``"action"``) specs, without the env's batch dims."""
    specs = env.full_action_spec if group == "action" else env.full_observation_spec
    spec = specs[key]
    nb = len(env.batch_size)
    return spec[(0,) * nb] if nb else spec


def box_from_spec(spec: Any, arg: str = "observation_space") -> spaces.Box:
    """A gymnasium ``Box`` for a continuous torchrl spec (``Bounded``: its bounds; ``Unbounded``: ±inf)."""
    dtype = np.dtype(str(spec.dtype).replace("torch.", ""))
    shape = tuple(spec.shape)
    if isinstance(spec, Bounded):
        low = spec.space.low.detach().cpu().numpy().astype(dtype)
        high = spec.space.high.detach().cpu().numpy().astype(dtype)
        return spaces.Box(low, high, shape, dtype)  # type: ignore[arg-type]
    if isinstance(spec, Unbounded):
        return spaces.Box(-np.inf, np.inf, shape, dtype)  # type: ignore[arg-type]
    raise SpaceNotSupportedError(
        f"the observation spec is a {type(spec).__name__}; the neighbourhood is defined on continuous (Bounded or "
        "Unbounded) observations: pass `observation_space=` (a gymnasium Box) explicitly",
        arg,
    )


def discrete_from_spec(spec: Any) -> spaces.Space[Any]:
    """The gymnasium action space of a torchrl action spec (``Discrete`` for one-hot and categorical)."""
    if isinstance(spec, (OneHot, Categorical)):
        return spaces.Discrete(int(spec.space.n))
    return box_from_spec(spec, "action_space")


def gym_env_of(env: Any) -> Any:
    """The gymnasium env under a torchrl ``GymEnv`` / ``GymWrapper`` (through ``TransformedEnv``), or ``None``."""
    from torchrl.envs import GymWrapper

    base = getattr(env, "base_env", env)
    return base._env if isinstance(base, GymWrapper) else None


def actions_as_env_takes(action: torch.Tensor, spec: Any, n: int) -> np.ndarray:
    """The actions of a batch of ``n`` steps as the gymnasium env took them: indices for one-hot and
    categorical specs (``[n]``), the action vectors otherwise (``[n, *shape]``)."""
    if isinstance(spec, OneHot):
        return action.argmax(dim=-1).reshape(n).detach().cpu().numpy()
    if isinstance(spec, Categorical):
        return action.reshape(n).detach().cpu().numpy()
    return action.reshape((n, *tuple(spec.shape))).detach().cpu().numpy()
