"""Attack wrappers: perturb only what the agent observes, never the env's state.

- :class:`ObservationAttack` / :class:`VectorObservationAttack`: attack on the steps a
  schedule names (the paper's ``Every(t_adv)`` protocol).
- :class:`TimedAttack`: the strategically-timed attack (Lin et al. 2017).
- :class:`CriticalPoint`: the critical-point attack (Sun et al. 2020), planned on exact env snapshots.

See docs/attack-wrappers.md.
"""

from rad_wrappers.attack_wrappers.critical import (
    DAMAGES,
    CriticalPoint,
    Rollout,
    auto_loss,
    return_loss,
    termination_loss,
    value_loss,
)
from rad_wrappers.attack_wrappers.observation import AttackWrapper, ObservationAttack, VectorObservationAttack
from rad_wrappers.attack_wrappers.timed import TimedAttack, preference

__all__ = [
    "AttackWrapper",
    "ObservationAttack",
    "VectorObservationAttack",
    "TimedAttack",
    "preference",
    "CriticalPoint",
    "Rollout",
    "DAMAGES",
    "auto_loss",
    "return_loss",
    "termination_loss",
    "value_loss",
]
