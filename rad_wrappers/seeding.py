"""Seeded random actions that survive envs which rebuild their action space.

highway-env's ``AbstractEnv.reset`` calls ``define_spaces()``, which replaces
``env.action_space`` with a fresh, unseeded space; so ``env.action_space.seed(s)``
before a reset, or across episodes, leaves the actions drawn from OS entropy and
the same seed gives different rollouts in different processes.
:class:`RandomActions` samples from its own seeded copy of the space instead.
"""

from __future__ import annotations

import copy
from typing import Any

import gymnasium as gym
import numpy as np


class RandomActions:
    """``actions()`` draws a uniformly random action for ``env``, reproducibly from ``seed``.

    The draws come from a private copy of ``env.action_space`` seeded once with
    ``seed`` (the same draws as ``env.action_space.seed(seed)`` on an env that
    keeps its space), so a reset that rebuilds the env's space changes nothing. If
    the env's space ever changes (compares unequal), the copy is remade and seeded
    from a fresh ``SeedSequence`` child of ``seed``, so the stream stays reproducible.

    >>> env = gym.make("CartPole-v1")
    >>> a, b = RandomActions(env, seed=3), RandomActions(env, seed=3)
    >>> [a() for _ in range(5)] == [b() for _ in range(5)]
    True
    """

    def __init__(self, env: gym.Env[Any, Any], seed: int) -> None:
        self._env = env
        self._seed = int(seed)
        self._seeds = np.random.SeedSequence(self._seed)
        self._space: gym.Space[Any] | None = None

    def __call__(self) -> Any:
        space = self._env.action_space
        if self._space is None or self._space != space:
            first = self._space is None
            self._space = copy.deepcopy(space)
            self._space.seed(self._seed if first else int(self._seeds.spawn(1)[0].generate_state(1)[0]))
        return self._space.sample()
