"""The one algorithm registry: ``--algo`` name → model class, the action spaces it handles, its env wrapper.

SB3's ``dqn``, ``ppo``, ``a2c``, ``sac``, ``td3`` and the project's ``rad-drn``, ``rad-ppo`` and
``rad-drn-util`` (:class:`~rad_wrappers.sb3.RadDRNUtility`, the conservatism trick). The Q-learners
(``dqn``, ``rad-drn``, ``rad-drn-util``) take Discrete actions only, ``sac``/``td3`` Box actions only,
``ppo``/``a2c``/``rad-ppo`` both. The RAD algorithms train on a regret wrapper of the env
(:func:`wraps_regret`).
"""

from __future__ import annotations

import importlib
import warnings
from dataclasses import dataclass
from typing import Any

import gymnasium as gym

from rad_wrappers.error import UnknownChoiceError

__all__ = ["AlgoSpec", "SPECS", "algorithms", "algo_class", "canonical", "supports", "wraps_regret", "spec"]


@dataclass(frozen=True)
class AlgoSpec:
    """One algorithm: where its class lives and what it needs.

    Attributes:
        name: the ``--algo`` name; module, attr: the class's import path.
        discrete, continuous: whether it acts in Discrete / Box action spaces.
        regret: whether ``rad train`` wraps its env in a regret wrapper (RadDRN.wrap / RadPPO.wrap / RadDRNUtility.wrap).
    """

    name: str
    module: str
    attr: str
    discrete: bool
    continuous: bool
    regret: bool = False


#: Every registered algorithm, in ``--algo`` order.
SPECS: dict[str, AlgoSpec] = {
    s.name: s
    for s in (
        AlgoSpec("dqn", "stable_baselines3", "DQN", discrete=True, continuous=False),
        AlgoSpec("ppo", "stable_baselines3", "PPO", discrete=True, continuous=True),
        AlgoSpec("a2c", "stable_baselines3", "A2C", discrete=True, continuous=True),
        AlgoSpec("sac", "stable_baselines3", "SAC", discrete=False, continuous=True),
        AlgoSpec("td3", "stable_baselines3", "TD3", discrete=False, continuous=True),
        AlgoSpec("rad-drn", "rad_wrappers.sb3.drn", "RadDRN", discrete=True, continuous=False, regret=True),
        AlgoSpec("rad-ppo", "rad_wrappers.sb3.ppo", "RadPPO", discrete=True, continuous=True, regret=True),
        AlgoSpec("rad-drn-util", "rad_wrappers.sb3.utility", "RadDRNUtility", discrete=True, continuous=False, regret=True),
    )
}


def canonical(name: str) -> str:
    """``name`` in the registry's spelling (lower case, ``-`` for ``_``): ``RAD_DRN`` → ``rad-drn``."""
    return name.lower().replace("_", "-")


def spec(name: str, arg: str = "algo") -> AlgoSpec:
    """The :class:`AlgoSpec` of ``name``; an :class:`~rad_wrappers.error.UnknownChoiceError` naming ``arg`` otherwise."""
    key = canonical(name) if isinstance(name, str) else None
    if key not in SPECS:
        raise UnknownChoiceError(f"unknown algorithm {name!r}: choose one of {', '.join(SPECS)}", arg)
    return SPECS[key]


def algorithms() -> dict[str, Any]:
    """``--algo`` name → model class, for every registered algorithm.

    An ``ImportError`` of one of rad-wrappers' own modules propagates (it is a bug, not a missing
    algorithm); only a third-party package that is not installed drops its algorithms."""
    registry: dict[str, Any] = {}
    for name, s in SPECS.items():
        try:
            module = importlib.import_module(s.module)
        except ImportError as err:
            if s.module.split(".")[0] == "rad_wrappers":
                raise  # our own modules always ship: a failed import is a bug to see, not an algorithm to hide
            warnings.warn(f"--algo {name} is unavailable: {s.module} does not import ({err}); install it to use {name}", stacklevel=2)
            continue
        cls = getattr(module, s.attr, None)
        if not isinstance(cls, type):
            raise ImportError(f"{s.module} has no class {s.attr} (the registry's {name!r})")
        registry[name] = cls
    return registry


def algo_class(name: Any, arg: str = "algo") -> Any:
    """The model class of ``name`` (a class is returned as it is)."""
    if isinstance(name, type):
        return name
    s = spec(name, arg)
    return getattr(importlib.import_module(s.module), s.attr)


def supports(algo: str, action_space: gym.Space[Any]) -> bool:
    """Whether ``algo`` can act in ``action_space`` (Q-learners: Discrete only; SAC/TD3: Box only)."""
    s = spec(algo)
    if isinstance(action_space, gym.spaces.Discrete):
        return s.discrete
    if isinstance(action_space, gym.spaces.Box):
        return s.continuous
    return False


def wraps_regret(algo: str) -> bool:
    """Whether ``rad train`` trains ``algo`` on a regret wrapper of the env (the RAD algorithms)."""
    return spec(algo).regret
