"""Purpose-built envs with an exact ground truth for the regret-based defense.

- :class:`RiskyPathEnv` (``gym.make("rad/RiskyPath-v0")``): a road whose fast lane runs beside a
  ditch; the reward is defined at every point of the observation space, so the CCER regret and
  the CCER-optimal policy are computable exactly.
- The dynamic-programming tools of :mod:`rad_wrappers.envs.ground_truth`: :func:`ccer_q`,
  :func:`ccer_optimal_policy`, :func:`nominal_optimal_policy`, :func:`policy_ccer`,
  :func:`policy_value`, :func:`utility_q` and friends.

Importing this package registers the env ids with gymnasium.
"""

import gymnasium as gym

from rad_wrappers.envs.ground_truth import (
    at_start,
    ccer_optimal_actions,
    ccer_optimal_policy,
    ccer_q,
    neighbour_min_table,
    nominal_optimal_actions,
    nominal_optimal_policy,
    nominal_q,
    optimal_actions,
    policy_ccer,
    policy_table,
    policy_value,
    regret_table,
    reward_table,
    miss_probability,
    utility_q,
)
from rad_wrappers.envs.risky_path import DEFAULT_ROAD, KEEP_LANE, LANE_DOWN, LANE_UP, RiskyPathEnv

RISKY_PATH_ID = "rad/RiskyPath-v0"

if RISKY_PATH_ID not in gym.registry:
    gym.register(id=RISKY_PATH_ID, entry_point="rad_wrappers.envs.risky_path:RiskyPathEnv")

__all__ = [
    "RiskyPathEnv",
    "RISKY_PATH_ID",
    "DEFAULT_ROAD",
    "LANE_UP",
    "KEEP_LANE",
    "LANE_DOWN",
    "reward_table",
    "neighbour_min_table",
    "regret_table",
    "ccer_q",
    "nominal_q",
    "optimal_actions",
    "ccer_optimal_actions",
    "nominal_optimal_actions",
    "ccer_optimal_policy",
    "nominal_optimal_policy",
    "policy_table",
    "policy_ccer",
    "policy_value",
    "utility_q",
    "at_start",
    "miss_probability",
]
