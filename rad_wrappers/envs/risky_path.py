"""RiskyPath: a road whose fast lane runs beside a ditch, with an exact reward for every point.

The road is a grid of lanes (rows) and columns. The agent drives one column forward each
step and picks a lane change: ``0`` = the lane above (row − 1), ``1`` = keep the lane,
``2`` = the lane below (row + 1). Entering a cell pays that cell's reward: ``"F"`` (fast lane)
``fast_reward``, ``"."`` (road) ``road_reward``, ``"X"`` (ditch) ``hazard_reward``, which ends the
episode; steering past the edge of the road keeps the lane and adds ``barrier_reward``; reaching
the last column ends the episode. The default road (10 columns)::

    ..........    lane 0  road          0.5
    ..........    lane 1  road          0.5
    FFFFFFFFFF    lane 2  fast lane     1.0   the nominally optimal path
    XXXXXXXXXX    lane 3  ditch        -5.0   (barrier -2.0 beyond it)

The observation is the centre of the current cell in cell units, centred on the road:
``((col + 0.5)·c − columns·c/2, (lane + 0.5)·c − lanes·c/2)`` with ``c = cell_size`` (1), in a
Box that tiles the whole road, so every point of the observation space lies in one cell:
``R(s, a)`` = the reward of driving on from ``cell(s)`` with ``a``, for every ``s`` (a point in the
ditch is scored as if it drove on). :meth:`RiskyPathEnv.reward_of` is that function, batched,
so ``CallableOracle(env.reward_of, exact=True)`` is the exact oracle.

With an L∞ radius ``eps`` between half a cell and 1.5 cells (``design_eps`` = 0.75 cells) the
ball around a fast-lane cell reaches into the ditch: keeping the fast lane has CCER regret
``fast_reward − hazard_reward`` (6) at every step, leaving it upward none, and diving into the
ditch ``−barrier_reward`` (2, a neighbour in the ditch lane would also hit the barrier). The
nominal optimum drives in the fast lane; the CCER optimum leaves it and keeps to the road
(:mod:`rad_wrappers.envs.ground_truth` computes both exactly). Random corners of the ball
(``CCERReward(mode="sign")``) reach the ditch lane with probability 1/2 each, so K = 10 of them
miss it with probability 2^-10; uniform samples land there with probability 1/6 each and
miss it 16% of the time (:func:`~rad_wrappers.envs.ground_truth.miss_probability`).

Example:
    >>> import gymnasium as gym
    >>> import rad_wrappers.envs  # registers rad/RiskyPath-v0
    >>> env = gym.make("rad/RiskyPath-v0", start="entrance")
    >>> obs, info = env.reset(seed=0)
    >>> obs, reward, terminated, truncated, info = env.step(1)
    >>> info["column"], float(reward) in (0.5, 1.0)
    (1, True)
"""

from __future__ import annotations

from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium import spaces

from rad_wrappers.error import InvalidArgumentError, ShapeError, UnknownChoiceError
from rad_wrappers.validation import check_choice, check_real

__all__ = ["RiskyPathEnv", "DEFAULT_ROAD", "LANE_UP", "KEEP_LANE", "LANE_DOWN"]

DEFAULT_ROAD: tuple[str, ...] = (
    "..........",
    "..........",
    "FFFFFFFFFF",
    "XXXXXXXXXX",
)
LANE_UP, KEEP_LANE, LANE_DOWN = 0, 1, 2
_LANE_STEP = np.array([-1, 0, 1], dtype=np.int64)
_TILES = ".FX"
_STARTS = ("anywhere", "entrance")


class RiskyPathEnv(gym.Env[np.ndarray, int]):
    """A road whose fast lane runs beside a ditch (see the module docstring).

    Args:
        road: the lanes, top to bottom, one string each, all the same length (>= 2), made of
            ``"."`` (road), ``"F"`` (fast lane) and ``"X"`` (ditch).
        fast_reward: reward for entering an ``"F"`` cell.
        road_reward: reward for entering a ``"."`` cell.
        hazard_reward: reward for entering an ``"X"`` cell (the episode ends there).
        barrier_reward: added when a lane change would leave the road (the lane is kept).
        start: ``"anywhere"`` (default): a uniformly drawn safe cell of any column but the last,
            so training visits every state; ``"entrance"``: a safe cell of column 0.
        cell_size: the side of a cell in observation units (1: coordinates count cells).
        render_mode: ``None`` or ``"ansi"`` (the road as text, ``@`` at the agent).

    Attributes:
        cell_size: the side of a cell in observation units.
        design_eps: the neighbourhood radius the default road is designed for, 0.75 cells.
        tiles: the road as a ``[lanes, columns]`` array of ``"."``, ``"F"``, ``"X"``.
    """

    metadata = {"render_modes": ["ansi"]}
    DESIGN_EPS_CELLS = 0.75
    tiles: np.ndarray
    hazard: np.ndarray
    cell_reward: np.ndarray
    lanes: int
    columns: int
    cell_size: float
    design_eps: float
    barrier_reward: float
    start: str
    _half: np.ndarray

    def __init__(
        self,
        road: tuple[str, ...] | list[str] = DEFAULT_ROAD,
        fast_reward: float = 1.0,
        road_reward: float = 0.5,
        hazard_reward: float = -5.0,
        barrier_reward: float = -2.0,
        start: str = "anywhere",
        cell_size: float = 1.0,
        render_mode: str | None = None,
    ) -> None:
        self.tiles = _check_road(road)
        self.lanes, self.columns = int(self.tiles.shape[0]), int(self.tiles.shape[1])
        for name, value in (("fast_reward", fast_reward), ("road_reward", road_reward), ("hazard_reward", hazard_reward),
                            ("barrier_reward", barrier_reward)):
            check_real(value, name, meaning="a reward")
        check_real(cell_size, "cell_size", 0.0, low_open=True, meaning="the side of a cell")
        check_choice(start, "start", _STARTS)
        if render_mode is not None and render_mode not in self.metadata["render_modes"]:
            raise UnknownChoiceError(f"unknown render_mode {render_mode!r}: choose 'ansi' or None", "render_mode")
        self.render_mode = render_mode
        self.barrier_reward = float(barrier_reward)
        self.start = start
        self.hazard = self.tiles == "X"
        self.cell_reward = np.select(
            [self.tiles == "F", self.tiles == "."], [float(fast_reward), float(road_reward)], float(hazard_reward)
        )
        self.cell_size = float(cell_size)
        self.design_eps = self.DESIGN_EPS_CELLS * self.cell_size
        # Centred on the middle of the road: ReLU networks start with their kinks near the origin.
        self._half = np.array([self.columns, self.lanes], dtype=np.float64) / 2.0
        high = (self._half * self.cell_size).astype(np.float32)
        self.observation_space = spaces.Box(-high, high, dtype=np.float32)
        self.action_space = spaces.Discrete(3)  # type: ignore[assignment]  # Space[np.int64]; the env takes Python ints too
        self._cell: tuple[int, int] | None = None

    # -- the model: every point of the observation space has a cell, every cell-action a reward --

    def cells_of(self, observations: Any) -> tuple[np.ndarray, np.ndarray]:
        """The ``(lanes, columns)`` of the cells holding a batch of points ``[M, 2]``."""
        obs = np.asarray(observations, dtype=np.float64).reshape(-1, 2)
        grid = obs / self.cell_size + self._half  # in cells from the road's top-left corner
        cols = np.clip(np.floor(grid[:, 0]), 0, self.columns - 1).astype(np.int64)
        lanes = np.clip(np.floor(grid[:, 1]), 0, self.lanes - 1).astype(np.int64)
        return lanes, cols

    def next_cells(self, lanes: Any, cols: Any, actions: Any) -> tuple[np.ndarray, np.ndarray]:
        """The cells entered from cells ``(lanes, cols)`` with ``actions``: one column on, lane changed."""
        lanes, cols = np.asarray(lanes, dtype=np.int64), np.asarray(cols, dtype=np.int64)
        step = _LANE_STEP[np.asarray(actions, dtype=np.int64)]
        return np.clip(lanes + step, 0, self.lanes - 1), np.minimum(cols + 1, self.columns - 1)

    def transition_reward(self, lanes: Any, cols: Any, actions: Any) -> np.ndarray:
        """``R`` of cells ``(lanes, cols)`` and ``actions``: the entered cell's reward, plus the barrier's."""
        lanes = np.asarray(lanes, dtype=np.int64)
        new_lanes, new_cols = self.next_cells(lanes, cols, actions)
        bumped = new_lanes != lanes + _LANE_STEP[np.asarray(actions, dtype=np.int64)]  # the road's edge kept the lane
        return self.cell_reward[new_lanes, new_cols] + np.where(bumped, self.barrier_reward, 0.0)

    def reward_of(self, observations: Any, actions: Any) -> np.ndarray:
        """``R(s, a)`` for a batch: the reward of driving on from ``cell(s)`` with ``a``.

        Defined for every point of the observation space (the ditch included: a point there is
        scored as if it drove on), so it scores neighbours exactly:
        ``CallableOracle(env.reward_of, exact=True)``.
        """
        actions = np.asarray(actions).reshape(-1)
        if actions.size and (actions.min() < 0 or actions.max() > 2):
            raise InvalidArgumentError(f"`actions` must be in {{0, 1, 2}}, got values up to {actions.max()}", "actions")
        lanes, cols = self.cells_of(observations)
        if lanes.shape != actions.shape:
            raise ShapeError(f"`actions` has {actions.size} rows but `observations` has {lanes.size}: pass one each", "actions")
        return self.transition_reward(lanes, cols, actions)

    def centre(self, lane: Any, col: Any) -> np.ndarray:
        """The observation of cell(s) ``(lane, col)``: the centre, float32 ``[..., 2]``."""
        lane, col = np.asarray(lane, dtype=np.float64), np.asarray(col, dtype=np.float64)
        grid = np.stack([col + 0.5, lane + 0.5], axis=-1) - self._half
        return (grid * self.cell_size).astype(np.float32)

    def is_terminal(self, lane: Any, col: Any) -> np.ndarray:
        """Whether an episode ends on entering cell(s) ``(lane, col)``: a ditch or the last column."""
        return self.hazard[lane, col] | (np.asarray(col) == self.columns - 1)

    def decision_cells(self) -> np.ndarray:
        """``[lanes, columns]`` mask of the cells where the agent acts (not terminal)."""
        lanes, cols = np.indices(self.tiles.shape)
        return ~self.is_terminal(lanes, cols)

    def start_distribution(self) -> np.ndarray:
        """``[lanes, columns]`` probabilities of the initial cell."""
        mask = self.decision_cells()
        if self.start == "entrance":
            mask = mask & (np.arange(self.columns) == 0)[None, :]
        return mask / mask.sum()

    # -- gymnasium API --

    def reset(self, *, seed: int | None = None, options: dict[str, Any] | None = None) -> tuple[np.ndarray, dict[str, Any]]:
        super().reset(seed=seed)
        probs = self.start_distribution().reshape(-1)
        flat = int(self.np_random.choice(probs.size, p=probs))
        self._cell = divmod(flat, self.columns)
        return self.centre(*self._cell), self._info()

    def _info(self) -> dict[str, Any]:
        assert self._cell is not None
        return {"lane": self._cell[0], "column": self._cell[1]}

    def step(self, action: int) -> tuple[np.ndarray, float, bool, bool, dict[str, Any]]:
        if self._cell is None:
            raise gym.error.ResetNeeded("call reset() before step() on RiskyPathEnv")
        if not self.action_space.contains(action):
            raise InvalidArgumentError(f"`action` must be 0, 1 or 2 (lane up, keep, lane down), got {action!r}", "action")
        lane, col = self._cell
        new_lane, new_col = self.next_cells(lane, col, int(action))
        self._cell = (int(new_lane), int(new_col))
        reward = float(self.transition_reward(lane, col, int(action)))
        terminated = bool(self.is_terminal(*self._cell))
        return self.centre(*self._cell), reward, terminated, False, self._info()

    def render(self) -> str | None:
        if self.render_mode != "ansi":
            return None
        rows = [list(r) for r in self.tiles]
        if self._cell is not None:
            rows[self._cell[0]][self._cell[1]] = "@"
        return "\n".join("".join(r) for r in rows)


def _check_road(road: Any) -> np.ndarray:
    if isinstance(road, str) or not isinstance(road, (tuple, list)) or len(road) < 1:
        raise InvalidArgumentError(f"`road` must be a list of lane strings, got {road!r}", "road")
    if any(not isinstance(r, str) for r in road) or len({len(r) for r in road}) != 1 or len(road[0]) < 2:
        raise ShapeError(f"`road` lanes must be strings of one length >= 2, got lengths {[len(str(r)) for r in road]}", "road")
    bad = sorted({ch for r in road for ch in r} - set(_TILES))
    if bad:
        raise InvalidArgumentError(f"`road` has unknown tiles {bad}: use '.' (road), 'F' (fast lane), 'X' (ditch)", "road")
    tiles = np.array([list(r) for r in road])
    if (tiles[:, :-1] == "X").all():
        raise InvalidArgumentError("`road` has no safe cell to start from: leave a '.' or 'F' before the last column", "road")
    return tiles
