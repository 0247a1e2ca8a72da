"""rad-wrappers: regret-based defense against adversarial observations.

Gymnasium wrappers over a Rust core implementing Belaire et al., *Regret-based
Defense in Adversarial Reinforcement Learning* (AAMAS 2024).
"""

from rad_wrappers import adversary, attacks, envs, error, highway, oracles, schedules, snapshots, victims
from rad_wrappers.attack_wrappers import CriticalPoint, ObservationAttack, TimedAttack, VectorObservationAttack
from rad_wrappers.ccer import CCER_REGRET, ENV_REWARD, NEIGHBOUR_REWARD_MIN, OBSERVED_REWARD, CCERReward, VectorCCERReward
from rad_wrappers.functional import regret
from rad_wrappers.neighbourhood import NeighbourhoodSampler
from rad_wrappers.schedules import Always, Bernoulli, Every, Never

__all__ = [
    "CCERReward",
    "VectorCCERReward",
    "CCER_REGRET",
    "NEIGHBOUR_REWARD_MIN",
    "OBSERVED_REWARD",
    "ENV_REWARD",
    "NeighbourhoodSampler",
    "regret",
    "ObservationAttack",
    "VectorObservationAttack",
    "TimedAttack",
    "CriticalPoint",
    "Every",
    "Always",
    "Never",
    "Bernoulli",
    "attacks",
    "envs",
    "error",
    "highway",
    "oracles",
    "schedules",
    "snapshots",
    "victims",
]
__version__ = "0.1.0"
