"""``TwinEnv``: one highway-env env (highway-fast, highway, merge, roundabout, intersection) simulated in Rust.

``gym.make("rad/highway-fast-v0", config={...})`` builds one. It takes highway-env's config keys
(shallow ``dict.update`` over the id's defaults, as ``AbstractEnv.configure``), has highway-env's
observation and action spaces, and its ``reset(seed=s)`` gives the scene highway-env's
``reset(seed=s)`` gives; its steps, rewards, ``terminated`` / ``truncated`` and ``info`` follow
highway-env's (bit for bit in the exact tier, docs/highway-twin.md). A key or value the twin does not
implement raises :class:`~rad_wrappers.error.UnsupportedConfigError` naming it.

Example:
    >>> import gymnasium as gym
    >>> import rad_wrappers  # noqa: F401  (registers the rad/ ids)
    >>> env = gym.make("rad/highway-fast-v0")
    >>> obs, info = env.reset(seed=0)
    >>> obs.shape, env.action_space
    ((5, 5), Discrete(5))
    >>> obs, reward, terminated, truncated, info = env.step(3)  # FASTER
    >>> sorted(info["rewards"])
    ['collision_reward', 'high_speed_reward', 'on_road_reward', 'right_lane_reward']
"""

from __future__ import annotations

import copy
from typing import Any, SupportsFloat

import gymnasium as gym
import numpy as np
from gymnasium import spaces

from rad_wrappers._core import HighwaySim, HighwaySnapshot
from rad_wrappers.error import InvalidArgumentError

__all__ = ["TwinEnv", "highway_id"]


def highway_id(env_id: str) -> str:
    """The highway-env id of ``env_id`` (a ``rad/`` twin id or the highway-env id itself)."""
    if not isinstance(env_id, str):
        raise InvalidArgumentError(f"`env_id` must be a string such as 'highway-fast-v0', got {env_id!r}", "env_id")
    return env_id.removeprefix("rad/")


def _check_config(config: Any, arg: str = "config") -> dict[str, Any]:
    if config is None:
        return {}
    if not isinstance(config, dict):
        raise InvalidArgumentError(f"`{arg}` must be a dict of highway-env config keys, got {type(config).__name__}", arg)
    return copy.deepcopy(config)


def carry_generator(old_state: dict[str, Any] | None, sim: Any, index: int | None = None) -> None:
    """Loads the generator of ``old_state`` (a ``get_state()`` dict) into ``sim`` (or member ``index`` of a vector sim).

    highway-env keeps ``env.np_random`` when ``reset(options={"config": ...})`` reconfigures it; the
    twin rebuilds its simulator for a new config, so the old generator is moved over: the new sim is
    reset once (any seed) and its state's ``rng`` replaced.
    """
    if old_state is None:
        return
    state = sim.get_state() if index is None else sim.get_state(index)
    state["rng"] = copy.deepcopy(old_state["rng"])
    if index is None:
        sim.set_state(state)
    else:
        sim.set_state(index, state)


class TwinEnv(gym.Env[np.ndarray, np.int64]):
    """One highway-env env simulated by the Rust twin.

    Args:
        env_id: the highway-env id (``"highway-fast-v0"``, ``"highway-v0"``, ``"merge-v0"``,
            ``"roundabout-v0"``, ``"intersection-v0"``; a ``rad/`` prefix is accepted).
        config: highway-env config overrides of the id's ``default_config()`` (shallow update).
        render_mode: ``None`` or ``"rgb_array"`` (frames from highway-env's own renderer on a copy
            of the twin's state; needs pygame).

    Raises:
        UnsupportedConfigError: a config key or value the twin does not implement (``arg`` names the
            key path, e.g. ``"observation.type"``), or an id it does not implement (``arg="env_id"``).

    Attributes:
        env_id: the highway-env id.
    """

    metadata: dict[str, Any] = {"render_modes": ["rgb_array"], "render_fps": 2}

    def __init__(self, env_id: str = "highway-fast-v0", config: dict[str, Any] | None = None, render_mode: str | None = None) -> None:
        if render_mode is not None and render_mode not in self.metadata["render_modes"]:
            raise InvalidArgumentError(f"`render_mode` {render_mode!r} is not supported: pass None or 'rgb_array'", "render_mode")
        self.env_id = highway_id(env_id)
        self.render_mode = render_mode
        self._overrides = _check_config(config)
        self._sim = HighwaySim(self.env_id, self._overrides)
        self._viewer_env: Any = None
        self._define_spaces()

    def _define_spaces(self) -> None:
        shape = tuple(self._sim.observation_shape)
        space = getattr(self, "observation_space", None)
        if not (isinstance(space, spaces.Box) and space.shape == shape):
            self.observation_space = spaces.Box(-np.inf, np.inf, shape=shape, dtype=np.float32)
        self._n_actions = int(self._sim.n_actions)
        action_space = getattr(self, "action_space", None)
        if not (isinstance(action_space, spaces.Discrete) and int(action_space.n) == self._n_actions):
            self.action_space = spaces.Discrete(self._n_actions)
        # AbstractEnv.update_metadata: twice the decision rate (no video recorder wrapper).
        self.metadata = {**type(self).metadata, "render_fps": 2 * self._sim.config["policy_frequency"]}

    @property
    def config(self) -> dict[str, Any]:
        """The effective highway-env config (a fresh dict: editing it changes nothing; reconfigure with
        ``reset(options={"config": {...}})``)."""
        return dict(self._sim.config)

    @property
    def sim(self) -> HighwaySim:
        """The Rust simulator (``rad_wrappers._core.HighwaySim``)."""
        return self._sim

    def reset(self, *, seed: int | None = None, options: dict[str, Any] | None = None) -> tuple[np.ndarray, dict[str, Any]]:
        """Starts an episode, as highway-env's ``reset``.

        Args:
            seed: seeds the scene generator (``reset(seed=s)`` gives highway-env's scene for ``s``);
                ``None`` continues the generator (a fresh entropy seed on the first reset).
            options: ``{"config": {...}}`` reconfigures the env first (highway-env's semantics; the
                generator is kept).
        """
        super().reset(seed=seed)
        if options and "config" in options:
            self._reconfigure(options["config"])
        if seed is None and not self._sim.seeded:
            seed = int(np.random.SeedSequence().entropy)  # type: ignore[arg-type]
        return self._sim.reset(seed)

    def _reconfigure(self, config: Any) -> None:
        overrides = {**self._overrides, **_check_config(config, "options.config")}
        sim = HighwaySim(self.env_id, overrides)
        if self._sim.seeded:
            sim.reset(0)
            carry_generator(self._sim.get_state(), sim)
        self._sim, self._overrides = sim, overrides
        self._define_spaces()

    def step(self, action: Any) -> tuple[np.ndarray, SupportsFloat, bool, bool, dict[str, Any]]:
        """One decision step (``policy_frequency``): the action, then ``simulation_frequency / policy_frequency`` frames."""
        return self._sim.step(int(action))  # an action outside [0, n) raises InvalidArgumentError

    def observe(self) -> np.ndarray:
        """The observation of the current state (as the last ``reset`` / ``step`` returned it)."""
        return self._sim.observe()

    def snapshot(self) -> HighwaySnapshot:
        """The whole simulator state (scene, generator, counters) now; cheap. Put it back with :meth:`restore`."""
        return self._sim.snapshot()

    def restore(self, snapshot: HighwaySnapshot) -> None:
        """Puts the simulator back in the state of ``snapshot`` (taken of this env, any number of times)."""
        self._sim.restore(snapshot)

    def get_state(self) -> dict[str, Any]:
        """The state as plain data (the schema of :mod:`rad_wrappers.highway.state`)."""
        return self._sim.get_state()

    def set_state(self, state: dict[str, Any]) -> None:
        """Loads a :meth:`get_state` dict (also one exported from highway-env by :mod:`rad_wrappers.highway.state`)."""
        before = self._sim.config
        self._sim.set_state(state)  # a state of another config rebuilds the sim with that config
        after = self._sim.config
        if after != before:
            self._overrides = after
            self._define_spaces()

    def render(self) -> np.ndarray | None:  # type: ignore[override]
        """An RGB frame ``[screen_height, screen_width, 3]`` uint8 of the current state, drawn by highway-env."""
        if self.render_mode is None:
            gym.logger.warn(
                "You are calling render method without specifying any render mode: "
                f"make the env with render_mode='rgb_array', e.g. gym.make('rad/{self.env_id}', render_mode='rgb_array')"
            )
            return None
        from rad_wrappers.highway.state import to_highway_env

        if self._viewer_env is None:
            import highway_env  # noqa: F401  (registers the envs)

            self._viewer_env = gym.make(self.env_id, config=self.config, render_mode="rgb_array").unwrapped
        self._viewer_env = to_highway_env(self, env=self._viewer_env)
        return self._viewer_env.render()  # type: ignore[no-any-return]

    def close(self) -> None:
        """Closes the renderer's highway-env env, if one was made."""
        if self._viewer_env is not None:
            self._viewer_env.close()
            self._viewer_env = None

    def __deepcopy__(self, memo: dict[int, Any]) -> TwinEnv:
        """A copy with its own simulator in the same state (the renderer is left out)."""
        cls = type(self)
        out = cls.__new__(cls)
        memo[id(self)] = out
        for key, value in vars(self).items():
            if key == "_sim":
                sim = HighwaySim(self.env_id, self._overrides)
                sim.restore(value.snapshot())
                out._sim = sim
            elif key == "_viewer_env":
                out._viewer_env = None
            else:
                setattr(out, key, copy.deepcopy(value, memo))
        return out
