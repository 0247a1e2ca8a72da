"""``TwinVectorEnv``: N highway-env twins stepped in one Rust call (gymnasium 1.x vector env).

``gym.make_vec("rad/highway-fast-v0", num_envs=N)`` returns one (``threads=T`` and ``config={...}``
pass through). The members are :class:`~rad_wrappers.highway.env.TwinEnv` simulators held in Rust:
``step`` releases the GIL and splits them over ``threads`` OS threads (opt-in; 1 by default), and the
arrays it returns are the same for any thread count. Autoreset follows gymnasium's
``AutoresetMode.NEXT_STEP``: the step after a member's episode ended resets it (its action is
ignored) and returns its reset observation with reward 0, as ``SyncVectorEnv`` does.

Example:
    >>> import gymnasium as gym
    >>> import numpy as np
    >>> import rad_wrappers  # noqa: F401  (registers the rad/ ids)
    >>> envs = gym.make_vec("rad/highway-fast-v0", num_envs=4)
    >>> obs, infos = envs.reset(seed=0)  # members seeded 0, 1, 2, 3
    >>> obs.shape
    (4, 5, 5)
    >>> obs, rewards, terminated, truncated, infos = envs.step(np.full(4, 1))
    >>> rewards.shape, bool(infos["_speed"].all())
    ((4,), True)
"""

from __future__ import annotations

import copy
import numbers
from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium import spaces
from gymnasium.vector import AutoresetMode, VectorEnv
from gymnasium.vector.utils import batch_space

from rad_wrappers._core import HighwaySim, HighwayVecSim
from rad_wrappers.error import InvalidArgumentError
from rad_wrappers.highway.env import _check_config, carry_generator, highway_id

__all__ = ["TwinVectorEnv"]


def _count(value: Any, arg: str) -> int:
    if isinstance(value, bool) or not isinstance(value, numbers.Integral) or int(value) < 1:
        raise InvalidArgumentError(f"`{arg}` must be an int >= 1, got {value!r}", arg)
    return int(value)


def _vector_infos(raw: dict[str, Any], n: int) -> dict[str, Any]:
    """gymnasium's vector info layout: every key with its ``_key`` mask (all members report every key)."""
    out: dict[str, Any] = {}
    for key, value in raw.items():
        out[key] = _vector_infos(value, n) if isinstance(value, dict) else value
        out[f"_{key}"] = np.ones(n, dtype=np.bool_)
    return out


class TwinVectorEnv(VectorEnv[np.ndarray, np.ndarray, np.ndarray]):
    """``num_envs`` twins of one highway-env id, stepped together in Rust.

    Args:
        num_envs: the number of members.
        env_id: the highway-env id (a ``rad/`` prefix is accepted).
        config: highway-env config overrides, the same for every member.
        threads: OS threads a step splits the members over (1: the calling thread only). The results do
            not depend on it.
        render_mode: ``None`` (render a member with a :class:`~rad_wrappers.highway.env.TwinEnv` loaded
            from :meth:`get_state`).

    Raises:
        UnsupportedConfigError: a config key, value or id the twin does not implement (``arg`` names it).
    """

    metadata: dict[str, Any] = {"autoreset_mode": AutoresetMode.NEXT_STEP, "render_modes": []}

    def __init__(
        self,
        num_envs: int = 1,
        env_id: str = "highway-fast-v0",
        config: dict[str, Any] | None = None,
        threads: int = 1,
        render_mode: str | None = None,
    ) -> None:
        if render_mode is not None:
            raise InvalidArgumentError(
                f"TwinVectorEnv does not render (render_mode={render_mode!r}): load a member's get_state(i) into a "
                "TwinEnv made with render_mode='rgb_array' and render that",
                "render_mode",
            )
        self.env_id = highway_id(env_id)
        self.num_envs = _count(num_envs, "num_envs")
        self._threads = _count(threads, "threads")
        self._overrides = _check_config(config)
        self._sim = HighwayVecSim(self.env_id, self._overrides, self.num_envs, self._threads)
        self._config = dict(HighwaySim(self.env_id, self._overrides).config)
        self._seeded = np.zeros(self.num_envs, dtype=np.bool_)
        self._reset_once = False
        self.metadata = dict(type(self).metadata)
        self._define_spaces()

    def _define_spaces(self) -> None:
        shape = tuple(self._sim.observation_shape)
        self._n_actions = int(self._sim.n_actions)
        self.single_observation_space = spaces.Box(-np.inf, np.inf, shape=shape, dtype=np.float32)
        self.single_action_space = spaces.Discrete(self._n_actions)
        self.observation_space = batch_space(self.single_observation_space, self.num_envs)
        self.action_space = batch_space(self.single_action_space, self.num_envs)

    @property
    def threads(self) -> int:
        """The OS threads a step uses."""
        return self._threads

    @property
    def config(self) -> dict[str, Any]:
        """The members' effective highway-env config (a fresh dict)."""
        return copy.deepcopy(self._config)

    @property
    def sim(self) -> HighwayVecSim:
        """The Rust simulator (``rad_wrappers._core.HighwayVecSim``)."""
        return self._sim

    def reset(
        self, *, seed: int | list[int | None] | None = None, options: dict[str, Any] | None = None
    ) -> tuple[np.ndarray, dict[str, Any]]:
        """Resets every member, seeded as ``SyncVectorEnv`` seeds them.

        Args:
            seed: ``None`` (each member continues its generator; fresh entropy on its first reset),
                an int ``s`` (member ``i`` gets ``s + i``) or a list of ``num_envs`` ints or ``None``.
            options: ``{"config": {...}}`` reconfigures every member first (generators kept).
                ``reset_mask`` is not supported (every member is reset).
        """
        if seed is None:
            seeds: list[int | None] = [None] * self.num_envs
        elif isinstance(seed, numbers.Integral) and not isinstance(seed, bool):
            seeds = [int(seed) + i for i in range(self.num_envs)]
        elif isinstance(seed, (list, tuple)):
            seeds = [None if s is None else int(s) for s in seed]
            if len(seeds) != self.num_envs:
                raise InvalidArgumentError(f"`seed` has {len(seeds)} entries for {self.num_envs} members: pass one per member", "seed")
        else:
            raise InvalidArgumentError(f"`seed` must be None, an int or a list of num_envs ints, got {seed!r}", "seed")
        if any(s is not None and s < 0 for s in seeds):
            raise InvalidArgumentError(f"seeds must be non-negative, got {seeds}", "seed")
        super().reset(seed=seed if isinstance(seed, int) else None)
        if options and "reset_mask" in options:
            raise InvalidArgumentError("TwinVectorEnv resets all its members: drop options['reset_mask']", "options")
        if options and "config" in options:
            self._reconfigure(options["config"])
        for i, s in enumerate(seeds):
            if s is None and not self._seeded[i]:
                seeds[i] = int(np.random.SeedSequence().entropy)  # type: ignore[arg-type]
        self._seeded[:] = True
        obs, infos = self._sim.reset(seeds)
        self._reset_once = True
        return obs, _vector_infos(infos, self.num_envs)

    def _reconfigure(self, config: Any) -> None:
        overrides = {**self._overrides, **_check_config(config, "options.config")}
        sim = HighwayVecSim(self.env_id, overrides, self.num_envs, self._threads)
        if self._reset_once:
            sim.reset([0] * self.num_envs)
            for i in range(self.num_envs):
                carry_generator(self._sim.get_state(i), sim, i)
        self._sim, self._overrides = sim, overrides
        self._config = dict(HighwaySim(self.env_id, overrides).config)
        self._define_spaces()

    def step(self, actions: Any) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, dict[str, Any]]:
        """One decision step of every member (a member whose last step ended is reset instead)."""
        if not self._reset_once:
            raise InvalidArgumentError("TwinVectorEnv.step before reset: call reset(seed=...) first", "actions")
        a = np.asarray(actions)
        if a.shape != (self.num_envs,) or not (np.issubdtype(a.dtype, np.integer) or a.dtype == np.bool_):
            raise InvalidArgumentError(
                f"`actions` must be {self.num_envs} integer actions, got shape {a.shape} dtype {a.dtype}", "actions"
            )
        a = a.astype(np.int64, copy=False)
        if a.size and (int(a.min()) < 0 or int(a.max()) >= self._n_actions):
            raise InvalidArgumentError(f"`actions` must lie in [0, {self._n_actions}), got {a}", "actions")
        obs, rewards, terminated, truncated, infos = self._sim.step(np.ascontiguousarray(a))
        return obs, rewards, terminated, truncated, _vector_infos(infos, self.num_envs)

    def get_state(self, i: int) -> dict[str, Any]:
        """Member ``i``'s state (the schema of :mod:`rad_wrappers.highway.state`)."""
        return self._sim.get_state(self._member(i))

    def set_state(self, i: int, state: dict[str, Any]) -> None:
        """Loads a state dict into member ``i``."""
        self._sim.set_state(self._member(i), copy.deepcopy(state))

    def _member(self, i: Any) -> int:
        if isinstance(i, bool) or not isinstance(i, numbers.Integral) or not 0 <= int(i) < self.num_envs:
            raise InvalidArgumentError(f"`i` must be a member index in [0, {self.num_envs}), got {i!r}", "i")
        return int(i)

    def __repr__(self) -> str:
        return f"TwinVectorEnv({self.env_id!r}, num_envs={self.num_envs}, threads={self._threads})"
