"""rad-wrappers: regret-based defense against adversarial observations.

Gymnasium wrappers over a Rust core implementing Belaire et al., *Regret-based
Defense in Adversarial Reinforcement Learning* (AAMAS 2024).
"""

from rad_wrappers import error, oracles
from rad_wrappers.ccer import CCERReward, VectorCCERReward
from rad_wrappers.neighbourhood import NeighbourhoodSampler

__all__ = ["CCERReward", "VectorCCERReward", "NeighbourhoodSampler", "error", "oracles"]
__version__ = "0.1.0"
