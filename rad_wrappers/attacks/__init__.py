"""Observation attacks inside ``N(s) = {‖z − s‖_p ≤ eps} ∩ bounds``, measured in the victim's policy space.

``RandomAttack`` (uniform noise), ``FGSM``, ``PGD`` (untargeted and targeted; action or critic
objective), ``MAD`` (SA-PPO's maximal action difference with SGLD noise) and ``PolicyAttack``
(a learned adversary: a neighbour, a bounded delta or a PA-AD direction, through the ``AdversaryMap``
that ``rad_wrappers.adversary.AdversaryEnv`` trains it with). See docs/attacks.md.
"""

from rad_wrappers.attacks.base import Attack, Threat
from rad_wrappers.attacks.gradient import FGSM, PGD
from rad_wrappers.attacks.mad import MAD
from rad_wrappers.attacks.policy import AdversaryMap, PolicyAttack
from rad_wrappers.attacks.random import RandomAttack

__all__ = ["Attack", "Threat", "RandomAttack", "FGSM", "PGD", "MAD", "PolicyAttack", "AdversaryMap"]
