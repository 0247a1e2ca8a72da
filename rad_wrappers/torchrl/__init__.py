"""RAD for torchrl: the CCER regret as a ``Transform``, RAD-DRN and RAD-PPO as loss modules, attacks as a ``Transform``.

- :class:`CCERTransform`: writes ``ccer_regret`` and ``neighbour_reward_min`` into each step's
  ``"next"`` tensordict (one Rust call per batch), optionally paying the regret as the reward.
- :class:`RadDQNLoss`: torchrl's ``DQNLoss`` on the regret, target ``r + γ·min_a' δ̂(z', a')``;
  :class:`ArgminQValueActor` / :class:`ArgminQValueModule` act by ``argmin`` (torchrl's take ``argmax``).
- :class:`RadPPOLoss`: ``ClipPPOLoss`` with a CCER critic and the CCER advantage, weight ramp as :class:`~rad_wrappers.sb3.RadPPO`.
- :class:`ObservationAttackTransform`: perturbs what the policy observes, so torchrl evaluation loops can be attacked.

Importing :mod:`rad_wrappers` does not import torchrl; importing this package does.
"""

from rad_wrappers.torchrl.attack import ObservationAttackTransform
from rad_wrappers.torchrl.dqn import ArgminQValueActor, ArgminQValueModule, RadDQNLoss
from rad_wrappers.torchrl.ppo import RadPPOLoss, ccer_weight, make_ccer_critic
from rad_wrappers.torchrl.transform import CCERTransform

__all__ = [
    "CCERTransform",
    "RadDQNLoss",
    "ArgminQValueModule",
    "ArgminQValueActor",
    "RadPPOLoss",
    "make_ccer_critic",
    "ccer_weight",
    "ObservationAttackTransform",
]
