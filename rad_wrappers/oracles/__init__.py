"""Reward oracles ``R(s, a)`` for scoring neighbourhood states.

- :class:`MujocoSimulationReward`: the v5 MuJoCo envs, one simulated env step per row (``mujoco.rollout``).
- :class:`MujocoLocomotionReward`: Hopper, Walker2d, HalfCheetah, Ant (v5), analytic, in Rust.
- :class:`HighwaySimulationReward`: highway-env and its twin, one policy step of the scene each row describes, on the Rust twin.
- :class:`HighwayReward`: highway-env kinematics observations, analytic.
- :class:`DmcSimulationReward`: dm-control's walker, cheetah, hopper and cartpole tasks, one simulated control step per row (``mujoco.rollout``).
- :class:`DmcReward`: the same tasks, analytic, in Rust.
- :class:`LearnedRewardModel`: a small torch network fitted online, for any env.
- :class:`CallableOracle`: a user function.
- :func:`for_env`: the simulation oracle where one exists (``prefer="analytic"``: the analytic one), the learned model otherwise.
"""

from rad_wrappers.oracles.base import RewardOracle, check_rewards
from rad_wrappers.oracles.callable import CallableOracle
from rad_wrappers.oracles.dmc import DmcReward
from rad_wrappers.oracles.dmc_simulation import DmcSimulationReward
from rad_wrappers.oracles.fidelity import Fidelity, measure_fidelity
from rad_wrappers.oracles.highway import HighwayReward
from rad_wrappers.oracles.highway_simulation import HighwaySimulationReward
from rad_wrappers.oracles.learned import LearnedRewardModel
from rad_wrappers.oracles.mujoco import MujocoLocomotionReward
from rad_wrappers.oracles.selection import for_env
from rad_wrappers.oracles.simulation import MujocoSimulationReward, SimulatedStep

__all__ = [
    "RewardOracle",
    "CallableOracle",
    "DmcReward",
    "DmcSimulationReward",
    "HighwayReward",
    "HighwaySimulationReward",
    "LearnedRewardModel",
    "MujocoLocomotionReward",
    "MujocoSimulationReward",
    "SimulatedStep",
    "Fidelity",
    "measure_fidelity",
    "check_rewards",
    "for_env",
]
