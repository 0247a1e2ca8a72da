"""A reward oracle around a user function."""

from __future__ import annotations

from typing import Any, Callable

import numpy as np

from rad_wrappers.error import InvalidArgumentError
from rad_wrappers.oracles.base import RewardOracle


class CallableOracle(RewardOracle):
    """Wraps ``fn(observations [M, ...], actions [M, ...]) -> rewards [M]``.

    Args:
        fn: the reward function, batched over the leading axis.
        exact: whether ``fn`` is the env's exact reward.

    Example:
        >>> import numpy as np
        >>> from rad_wrappers.oracles import CallableOracle
        >>> oracle = CallableOracle(lambda obs, act: -np.abs(obs).sum(axis=1))
        >>> oracle(np.array([[1.0, -2.0], [0.5, 0.0]]), np.zeros(2)).tolist()
        [-3.0, -0.5]
    """

    def __init__(self, fn: Callable[[Any, Any], Any], exact: bool = False) -> None:
        if not callable(fn):
            raise InvalidArgumentError(f"`fn` must be callable, got {type(fn).__name__}: pass a function (obs, actions) -> rewards", "fn")
        self.fn = fn
        self.exact = exact

    def rewards(self, observations: Any, actions: Any) -> np.ndarray:
        return np.asarray(self.fn(observations, actions))

    def __repr__(self) -> str:
        return f"CallableOracle({getattr(self.fn, '__name__', repr(self.fn))})"
