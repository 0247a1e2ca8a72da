"""Exact dynamic programming on :class:`~rad_wrappers.envs.RiskyPathEnv`: the ground truth for RAD.

The dynamics are deterministic and every step moves one column forward, so backward induction
over the columns is exact. The CCER regret of a cell-action pair uses the exact minimum of
``R(s, a)`` over the L∞ ball ``N(z) = {s : ‖s − z‖∞ ≤ eps} ∩ bounds`` around the cell's centre
``z`` (``R`` is constant on each cell, so the minimum runs over the cells the ball touches), not
a sample of it:

- :func:`regret_table`: ``R(z, a) − min_{s∈N(z)} R(s, a)`` for every cell and action.
- :func:`ccer_q`: the q-regret ``δ(z, a) = regret(z, a) + γ·min_a' δ(z', a')`` (section 4.2).
- :func:`nominal_q`: the action value ``Q(z, a)`` of the env's reward (value iteration).
- :func:`ccer_optimal_policy`, :func:`nominal_optimal_policy` and their optimal-action sets.
- :func:`policy_ccer`, :func:`policy_value`: exact evaluation of a deterministic or stochastic
  policy, ``δ^π(z)`` (eq. CCER) and ``V^π(z)``.
- :func:`utility_q`: the conservatism trick's value ``V − β·δ`` over the two choices.
- :func:`miss_probability`: how often ``K`` neighbour samples miss the minimum (``sign`` or ``uniform``).

Tables are indexed ``[lane, column, action]`` like the road's rows and columns; cells where
the agent never acts (ditch, last column) hold 0.

Example:
    >>> from rad_wrappers.envs import RiskyPathEnv, ccer_optimal_policy, nominal_optimal_policy
    >>> env = RiskyPathEnv()
    >>> nominal_optimal_policy(env, gamma=0.99)[2, :9].tolist()   # keep to the fast lane
    [1, 1, 1, 1, 1, 1, 1, 1, 1]
    >>> int(ccer_optimal_policy(env, env.design_eps, gamma=0.99)[2, 0])  # leave it, upward
    0
"""

from __future__ import annotations

from typing import Any, Callable

import numpy as np

from rad_wrappers.envs.risky_path import RiskyPathEnv
from rad_wrappers.error import InvalidArgumentError, ShapeError, SpaceNotSupportedError
from rad_wrappers.validation import check_choice, check_fraction, check_int, check_real

__all__ = [
    "reward_table",
    "neighbour_min_table",
    "regret_table",
    "ccer_q",
    "nominal_q",
    "optimal_actions",
    "ccer_optimal_policy",
    "ccer_optimal_actions",
    "nominal_optimal_policy",
    "nominal_optimal_actions",
    "policy_table",
    "policy_ccer",
    "policy_value",
    "utility_q",
    "at_start",
    "miss_probability",
]

N_ACTIONS = 3
_ALL_ACTIONS = np.arange(N_ACTIONS)


def _road(env: Any) -> RiskyPathEnv:
    base = getattr(env, "unwrapped", env)
    if not isinstance(base, RiskyPathEnv):
        raise SpaceNotSupportedError(
            f"`env` is {type(base).__name__}: the exact tools serve RiskyPathEnv (gym.make('rad/RiskyPath-v0'))", "env"
        )
    return base


def _check_gamma(gamma: Any) -> float:
    return check_fraction(gamma, "gamma", meaning="a discount")


def _eps_cells(road: RiskyPathEnv, eps: Any) -> np.ndarray:
    """``eps`` in cell units as ``[x, y]``."""
    try:
        arr = np.broadcast_to(np.asarray(eps, dtype=np.float64), (2,)).copy()
    except ValueError:
        raise ShapeError(f"`eps` must be a scalar or one radius per feature (2,), got {np.shape(eps)}", "eps") from None
    except TypeError:
        raise InvalidArgumentError(f"`eps` must be a number, got {eps!r}", "eps") from None
    if not np.all(np.isfinite(arr)) or np.any(arr < 0):
        raise InvalidArgumentError(f"`eps` must be finite and >= 0, got {eps!r}", "eps")
    return arr / road.cell_size


def _cells_and_actions(road: RiskyPathEnv) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Broadcast ``[lanes, columns, actions]`` index grids."""
    lanes, cols, acts = np.indices((road.lanes, road.columns, N_ACTIONS))
    return lanes, cols, acts


def reward_table(env: Any) -> np.ndarray:
    """``R(z, a)`` of every cell (any point of it) and action, ``[lanes, columns, 3]``."""
    road = _road(env)
    return road.transition_reward(*_cells_and_actions(road))


def _ball_ranges(road: RiskyPathEnv, eps: Any) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Per cell, the inclusive range of lanes and columns the ball ``N(centre)`` touches (bounds applied)."""
    ex, ey = _eps_cells(road, eps)
    centres_x = np.arange(road.columns) + 0.5
    centres_y = np.arange(road.lanes) + 0.5
    col_lo = np.floor(np.maximum(centres_x - ex, 0.0)).astype(np.int64)
    col_hi = np.minimum(np.floor(np.minimum(centres_x + ex, road.columns)), road.columns - 1).astype(np.int64)
    lane_lo = np.floor(np.maximum(centres_y - ey, 0.0)).astype(np.int64)
    lane_hi = np.minimum(np.floor(np.minimum(centres_y + ey, road.lanes)), road.lanes - 1).astype(np.int64)
    return lane_lo, lane_hi, col_lo, col_hi


def _neighbour_min(road: RiskyPathEnv, rewards: np.ndarray, eps: Any) -> np.ndarray:
    """``min_{s∈N(z)} R(s, a)`` per cell and action, given ``rewards`` = :func:`reward_table`."""
    lane_lo, lane_hi, col_lo, col_hi = _ball_ranges(road, eps)
    out = np.empty_like(rewards)
    for lane in range(road.lanes):
        for col in range(road.columns):
            block = rewards[lane_lo[lane] : lane_hi[lane] + 1, col_lo[col] : col_hi[col] + 1]
            out[lane, col] = block.min(axis=(0, 1))
    return out


def neighbour_min_table(env: Any, eps: Any) -> np.ndarray:
    """``min_{s∈N(z)} R(s, a)`` over the whole L∞ ball (exact), ``[lanes, columns, 3]``."""
    road = _road(env)
    return _neighbour_min(road, reward_table(road), eps)


def regret_table(env: Any, eps: Any) -> np.ndarray:
    """The per-step CCER regret ``R(z, a) − min_{s∈N(z)} R(s, a)``, ``[lanes, columns, 3]``, >= 0."""
    road = _road(env)
    rewards = reward_table(road)
    return rewards - _neighbour_min(road, rewards, eps)


def _backward(
    road: RiskyPathEnv,
    step_value: np.ndarray,
    gamma: float,
    acts: np.ndarray,
    cont: Callable[[np.ndarray, np.ndarray, np.ndarray], np.ndarray],
) -> np.ndarray:
    """``q(z, k) = step_value(z, k) + γ·cont(q, z')`` by backward induction over the columns.

    ``z'`` is the cell entered from ``z`` with action ``acts[..., k]`` (``acts`` broadcasts to
    ``step_value``'s shape ``[lanes, columns, K]``); ``cont(q, next_lanes, next_cols)`` is the
    value of continuing from those cells (``[lanes, K]``), 0 past a terminal one. Cells where the
    agent never acts hold 0.
    """
    lanes, cols = np.indices((road.lanes, road.columns))
    nxt_lane, nxt_col = road.next_cells(lanes[..., None], cols[..., None], acts)
    terminal_next = road.is_terminal(nxt_lane, nxt_col)
    q = np.zeros_like(step_value)
    for col in range(road.columns - 2, -1, -1):
        nl, nc = nxt_lane[:, col], nxt_col[:, col]
        q[:, col] = step_value[:, col] + gamma * np.where(terminal_next[:, col], 0.0, cont(q, nl, nc))
    return np.where(road.decision_cells()[..., None], q, 0.0)


def _min_next(q: np.ndarray, next_lanes: np.ndarray, next_cols: np.ndarray) -> np.ndarray:
    return q[next_lanes, next_cols].min(axis=-1)


def _max_next(q: np.ndarray, next_lanes: np.ndarray, next_cols: np.ndarray) -> np.ndarray:
    return q[next_lanes, next_cols].max(axis=-1)


def ccer_q(env: Any, eps: Any, gamma: float = 0.99) -> np.ndarray:
    """The CCER q-regret ``δ(z, a) = regret(z, a) + γ·min_a' δ(z', a')``, ``[lanes, columns, 3]``."""
    road = _road(env)
    return _backward(road, regret_table(road, eps), _check_gamma(gamma), _ALL_ACTIONS, _min_next)


def nominal_q(env: Any, gamma: float = 0.99) -> np.ndarray:
    """The action value ``Q(z, a) = R(z, a) + γ·max_a' Q(z', a')``, ``[lanes, columns, 3]``."""
    road = _road(env)
    return _backward(road, reward_table(road), _check_gamma(gamma), _ALL_ACTIONS, _max_next)


def optimal_actions(q: np.ndarray, minimise: bool, atol: float = 1e-9) -> np.ndarray:
    """``[..., actions]`` mask of the actions within ``atol`` of the best (ties kept)."""
    best = q.min(axis=-1, keepdims=True) if minimise else q.max(axis=-1, keepdims=True)
    return np.abs(q - best) <= atol


def ccer_optimal_actions(env: Any, eps: Any, gamma: float = 0.99, atol: float = 1e-9) -> np.ndarray:
    """Mask ``[lanes, columns, 3]`` of the CCER-minimising actions of each cell."""
    return optimal_actions(ccer_q(env, eps, gamma), minimise=True, atol=atol)


def nominal_optimal_actions(env: Any, gamma: float = 0.99, atol: float = 1e-9) -> np.ndarray:
    """Mask ``[lanes, columns, 3]`` of the reward-maximising actions of each cell."""
    return optimal_actions(nominal_q(env, gamma), minimise=False, atol=atol)


def ccer_optimal_policy(env: Any, eps: Any, gamma: float = 0.99, atol: float = 1e-9) -> np.ndarray:
    """``argmin_a δ(z, a)`` per cell, ``[lanes, columns]``.

    Ties (within ``atol``) go to the action of highest nominal ``Q(z, a)``, then the lowest index:
    CCER alone is indifferent between them (in the top lane, steering into the barrier costs
    reward but no regret).
    """
    optimal = ccer_optimal_actions(env, eps, gamma, atol)
    return np.where(optimal, nominal_q(env, gamma), -np.inf).argmax(axis=-1)


def nominal_optimal_policy(env: Any, gamma: float = 0.99) -> np.ndarray:
    """``argmax_a Q(z, a)`` per cell, ``[lanes, columns]`` (ties to the lowest action)."""
    return nominal_q(env, gamma).argmax(axis=-1)


def policy_table(env: Any, policy: Any) -> np.ndarray:
    """The actions ``[lanes, columns]`` a policy takes at every cell centre.

    Args:
        env: the RiskyPath env.
        policy: an object with SB3's ``predict(obs, deterministic=True)`` (a model), or a callable
            ``obs [M, 2] -> actions [M]``.
    """
    road = _road(env)
    lanes, cols = np.indices((road.lanes, road.columns))
    obs = road.centre(lanes.reshape(-1), cols.reshape(-1))
    if hasattr(policy, "predict"):
        actions = policy.predict(obs, deterministic=True)[0]
    elif callable(policy):
        actions = policy(obs)
    else:
        raise InvalidArgumentError(f"`policy` must have predict() or be callable, got {type(policy).__name__}", "policy")
    return np.asarray(actions, dtype=np.int64).reshape(road.lanes, road.columns)


def _action_probs(road: RiskyPathEnv, policy: Any) -> np.ndarray:
    """``policy`` as probabilities ``[lanes, columns, 3]``."""
    arr = np.asarray(policy)
    shape = (road.lanes, road.columns)
    if arr.shape == shape and arr.dtype.kind in "iu":
        if arr.min() < 0 or arr.max() >= N_ACTIONS:
            raise InvalidArgumentError("`policy` actions must be in {0, 1, 2}", "policy")
        return np.eye(N_ACTIONS)[arr]
    if arr.shape == shape + (N_ACTIONS,):
        probs = arr.astype(np.float64)
        if np.any(probs < 0) or not np.allclose(probs.sum(axis=-1), 1.0):
            raise InvalidArgumentError("`policy` probabilities must be >= 0 and sum to 1 over the actions", "policy")
        return probs
    raise ShapeError(
        f"`policy` has shape {arr.shape} ({arr.dtype}): pass integer actions {shape} or probabilities {shape + (N_ACTIONS,)}",
        "policy",
    )


def _evaluate(road: RiskyPathEnv, policy: Any, step_value: np.ndarray, gamma: float) -> np.ndarray:
    """``v^π(z) = Σ_a π(a|z)·q^π(z, a)`` with ``q^π(z, a) = step_value(z, a) + γ·v^π(z')``."""
    probs = _action_probs(road, policy)

    def expected_next(q: np.ndarray, next_lanes: np.ndarray, next_cols: np.ndarray) -> np.ndarray:
        return (probs[next_lanes, next_cols] * q[next_lanes, next_cols]).sum(axis=-1)

    return (probs * _backward(road, step_value, gamma, _ALL_ACTIONS, expected_next)).sum(axis=-1)


def policy_ccer(env: Any, policy: Any, eps: Any, gamma: float = 0.99) -> np.ndarray:
    """Exact ``δ^π(z)`` of a policy at every cell, ``[lanes, columns]`` (the CCER equation of section 4.1).

    Args:
        env: the RiskyPath env.
        policy: integer actions ``[lanes, columns]`` or probabilities ``[lanes, columns, 3]``
            (see :func:`policy_table` for a trained model).
        eps: the L∞ radius, in observation units.
        gamma: the discount.
    """
    road = _road(env)
    return _evaluate(road, policy, regret_table(road, eps), _check_gamma(gamma))


def policy_value(env: Any, policy: Any, gamma: float = 0.99) -> np.ndarray:
    """Exact ``V^π(z)`` of a policy at every cell, ``[lanes, columns]`` (the env's reward)."""
    road = _road(env)
    return _evaluate(road, policy, reward_table(road), _check_gamma(gamma))


def utility_q(
    env: Any,
    eps: Any,
    gamma: float = 0.99,
    beta: float = 1.0,
    value_policy: Any = None,
    regret_policy: Any = None,
) -> np.ndarray:
    """The conservatism trick: ``U(z, c)`` of choosing ``c`` = 0 (``value_policy``) or 1 (``regret_policy``).

    Maximises the discounted utility ``r − β·regret`` when each step may follow either base policy;
    ``U(z, c) = u(z, π_c(z)) + γ·max_c' U(z', c')``. The base policies default to the exact
    nominal-optimal and CCER-optimal ones. Returns ``[lanes, columns, 2]``.
    """
    road = _road(env)
    gamma = _check_gamma(gamma)
    beta = check_real(beta, "beta", meaning="the weight of the regret in the utility")
    value_policy = nominal_optimal_policy(road, gamma) if value_policy is None else np.asarray(value_policy)
    regret_policy = ccer_optimal_policy(road, eps, gamma) if regret_policy is None else np.asarray(regret_policy)
    choices = np.stack([value_policy, regret_policy], axis=-1).astype(np.int64)  # [lanes, columns, 2]
    _action_probs(road, choices[..., 0])
    _action_probs(road, choices[..., 1])
    utility = reward_table(road) - float(beta) * regret_table(road, eps)
    step_u = np.take_along_axis(utility, choices, axis=-1)
    return _backward(road, step_u, gamma, choices, _max_next)


def at_start(env: Any, per_cell: np.ndarray) -> float:
    """The expectation of a ``[lanes, columns]`` table under the env's initial-cell distribution."""
    road = _road(env)
    return float((road.start_distribution() * np.asarray(per_cell)).sum())


def _coordinate_probs(n: int, e: float, mode: str) -> np.ndarray:
    """``[n centres, n cells]``: where one coordinate of a sample around each cell centre lands.

    Matches the sampler: ``"uniform"`` draws ``centre + e·u`` (u uniform in [-1, 1]) and clips it
    to the bounds, ``"sign"`` picks ``centre ± e`` (clipped) with probability 1/2 each.
    """
    centres = np.arange(n) + 0.5
    out = np.zeros((n, n))
    if mode == "sign" or e == 0.0:
        for sign in (-1.0, 1.0):
            cells = np.clip(np.floor(np.clip(centres + sign * e, 0.0, n)), 0, n - 1).astype(np.int64)
            out[np.arange(n), cells] += 0.5
        return out
    edges_lo = np.arange(n, dtype=np.float64)
    edges_hi = edges_lo + 1.0
    edges_lo[0], edges_hi[-1] = -np.inf, np.inf  # clipped samples land in the edge cells
    lo, hi = centres[:, None] - e, centres[:, None] + e
    overlap = np.clip(np.minimum(hi, edges_hi[None, :]) - np.maximum(lo, edges_lo[None, :]), 0.0, None)
    return overlap / (2.0 * e)


def miss_probability(env: Any, eps: Any, k: int = 10, mode: str = "sign") -> np.ndarray:
    """Probability ``[lanes, columns, 3]`` that ``k`` neighbour samples all miss the minimum.

    ``CCERReward`` scores the observation and ``k`` samples of its ball; the step's regret is the
    exact one unless none of them falls in a cell attaining ``min_{s∈N(z)} R(s, a)``. 0 where the
    observation's own cell attains it. ``mode`` is the sampler's: ``"sign"`` (random corners,
    each coordinate's sign drawn independently) or ``"uniform"``.
    """
    road = _road(env)
    check_choice(mode, "mode", ("sign", "uniform"))
    k = check_int(k, "k", 1, meaning="neighbour samples")
    ex, ey = _eps_cells(road, eps)
    px = _coordinate_probs(road.columns, float(ex), mode)  # [centre col, col]
    py = _coordinate_probs(road.lanes, float(ey), mode)  # [centre lane, lane]
    rewards = reward_table(road)
    exact = _neighbour_min(road, rewards, eps)
    attains = rewards[None, None] <= exact[:, :, None, None] + 1e-12  # [lane, col, lane', col', a]
    hit = np.einsum("ip,jq,ijpqa->ija", py, px, attains.astype(np.float64))
    centre_hits = rewards <= exact + 1e-12
    out = np.where(centre_hits, 0.0, np.clip(1.0 - hit, 0.0, 1.0) ** int(k))
    return np.where(road.decision_cells()[..., None], out, 0.0)
