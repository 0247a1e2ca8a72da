"""The paper's adversary-agnostic defenses on stable-baselines3: change one import.

- :class:`RadDRN` (section 4.2, algorithm 1): SB3's DQN on the CCER regret, acting by ``argmin``.
- :class:`RadDRNUtility`: the conservatism trick, a DQN choosing per observation between a DQN's
  ``argmax_a Q`` and a RAD-DRN's ``argmin_a δ`` to maximise ``V − β·δ``.
- :class:`RadPPO` (section 4.3): SB3's PPO with a CCER critic and the CCER advantage.
- :class:`QProxyOracle`: a learned worst-case Q proxy for the minimum reward; :class:`QProxyRegret`
  puts its regret in ``info`` and :class:`QProxyCallback` fits it on each rollout.
- :class:`CCERCallback`, :class:`RobustEvalCallback`: regret logging, robust model selection.
- :class:`VecCCERReward`: :class:`~rad_wrappers.CCERReward` for every member of an SB3 ``VecEnv`` in one
  wrapper (one oracle call per step, each member's own neighbourhood stream).
- :class:`CHT` (section 4.4): RAD-CHT, agent and adversary levels; :class:`LevelRegret`, :func:`level_weights`.
"""

from rad_wrappers.sb3.callbacks import CCERCallback, RobustEvalCallback
from rad_wrappers.sb3.cht import CHT, LevelRegret, level_weights
from rad_wrappers.sb3.drn import RadDRN, RegretCnnPolicy, RegretMlpPolicy, RegretMultiInputPolicy
from rad_wrappers.sb3.ppo import RadPPO
from rad_wrappers.sb3.qproxy import QProxyCallback, QProxyOracle, QProxyRegret
from rad_wrappers.sb3.utility import PolicyChoice, RadDRNUtility
from rad_wrappers.sb3.vec import VecCCERReward

__all__ = [
    "RadDRN",
    "RadPPO",
    "QProxyOracle",
    "QProxyRegret",
    "QProxyCallback",
    "CCERCallback",
    "VecCCERReward",
    "RobustEvalCallback",
    "RadDRNUtility",
    "PolicyChoice",
    "RegretMlpPolicy",
    "RegretCnnPolicy",
    "RegretMultiInputPolicy",
    "CHT",
    "LevelRegret",
    "level_weights",
]
