"""The recipe keys that become Python objects only when a model is built.

``config.json`` keeps the recipe JSON-able (strings); :func:`model_kwargs` turns

- ``policy_kwargs.activation_fn: relu|tanh|elu|gelu|leaky_relu`` into the torch class, and
- ``learning_rate`` / ``clip_range`` ``lin_<x>`` into RL Zoo's linear schedule from ``x`` to 0,

and :func:`vec_normalize_kwargs` reads the ``normalize`` key (``true`` or a mapping of VecNormalize
keyword arguments; ``gamma`` defaults to the algorithm's ``kwargs.gamma``).
"""

from __future__ import annotations

import copy
from typing import Any, Callable

from rad_wrappers.error import InvalidArgumentError, UnknownChoiceError

__all__ = ["ACTIVATIONS", "SCHEDULED", "activation", "linear_schedule", "model_kwargs", "vec_normalize_kwargs", "budget_timesteps"]

#: ``activation_fn`` names → ``torch.nn`` class names.
ACTIVATIONS = {"relu": "ReLU", "tanh": "Tanh", "elu": "ELU", "gelu": "GELU", "leaky_relu": "LeakyReLU"}
#: The ``kwargs`` entries that may be ``lin_<x>`` schedules.
SCHEDULED = ("learning_rate", "clip_range")
#: VecNormalize's keyword arguments a recipe may set.
_VECNORM_KEYS = ("norm_obs", "norm_reward", "clip_obs", "clip_reward", "gamma", "epsilon", "norm_obs_keys")


def activation(name: Any) -> Any:
    """The ``torch.nn`` class of an ``activation_fn`` name (a class is returned as it is)."""
    import torch

    if isinstance(name, type):
        return name
    key = str(name).lower()
    if key not in ACTIVATIONS:
        raise UnknownChoiceError(f"unknown policy_kwargs.activation_fn {name!r}: choose one of {', '.join(ACTIVATIONS)}", "set")
    return getattr(torch.nn, ACTIVATIONS[key])


def linear_schedule(initial: float) -> Callable[[float], float]:
    """RL Zoo's linear schedule: ``initial * progress_remaining`` (``initial`` at the start, 0 at the end)."""

    def schedule(progress_remaining: float) -> float:
        return progress_remaining * initial

    return schedule


def _schedule(key: str, value: Any) -> Any:
    if isinstance(value, str) and value.startswith("lin_"):
        try:
            return linear_schedule(float(value[4:]))
        except ValueError:
            raise InvalidArgumentError(f"kwargs.{key} {value!r} is not lin_<number>: write e.g. lin_3e-4", "set") from None
    return value


def model_kwargs(kwargs: dict[str, Any]) -> dict[str, Any]:
    """A copy of a recipe's ``kwargs`` with ``activation_fn`` and ``lin_<x>`` schedules made Python objects."""
    out = copy.deepcopy(dict(kwargs or {}))
    for key in SCHEDULED:
        if key in out:
            out[key] = _schedule(key, out[key])
    policy = out.get("policy_kwargs")
    if isinstance(policy, dict) and "activation_fn" in policy:
        out["policy_kwargs"] = {**policy, "activation_fn": activation(policy["activation_fn"])}
    return out


def vec_normalize_kwargs(recipe: dict[str, Any]) -> dict[str, Any] | None:
    """VecNormalize's keyword arguments for the recipe's ``normalize`` key, or ``None`` without normalisation."""
    value = recipe.get("normalize")
    if value is None or value is False:
        return None
    if value is True:
        options: dict[str, Any] = {}
    elif isinstance(value, dict):
        unknown = sorted(set(value) - set(_VECNORM_KEYS))
        if unknown:
            raise InvalidArgumentError(f"normalize entries {unknown} are not VecNormalize options: use {_VECNORM_KEYS}", "set")
        options = dict(value)
    else:
        raise InvalidArgumentError(f"normalize must be true, false or a mapping of VecNormalize options, got {value!r}", "set")
    gamma = (recipe.get("kwargs") or {}).get("gamma")
    if gamma is not None:
        options.setdefault("gamma", float(gamma))
    return options


def budget_timesteps(recipe: dict[str, Any], budget: str) -> int | None:
    """The recipe's ``timesteps[budget]`` (``smoke``/``small``/``paper``), or ``None`` when it gives none."""
    table = recipe.get("timesteps")
    if isinstance(table, dict) and table.get(budget) is not None:
        return int(table[budget])
    if isinstance(table, (int, float)) and not isinstance(table, bool):
        return int(table)
    return None
