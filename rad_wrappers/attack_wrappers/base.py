"""What every attack wrapper shares: the per-step protocol and the ``info["attack"]`` record.

Protocol. Step ``t`` (0-based) of an episode is the step whose action the agent chooses from
observation ``o_t``: ``o_0`` comes from ``reset``, ``o_t`` from the ``t``-th ``step``. A wrapper
decides, when ``o_t`` is returned, whether step ``t`` is attacked; if so the agent receives a
perturbed ``z_t ∈ N(o_t) ∩ bounds`` instead of ``o_t``. The env never sees the perturbation:
its state, rewards and terminations are those of the clean run. A terminal observation (the
one returned with ``terminated`` or ``truncated``) starts no step and is never attacked.

``info["attack"]`` of every reset and step holds:

- ``attacked`` (bool): whether the returned observation is perturbed;
- ``norm`` (float): ``‖z_t − o_t‖`` in the attack's norm, in the victim's policy space and in
  eps units (divided by 255 for un-normalised uint8 pixels), 0 when not attacked;
- ``action_changed`` (bool): whether the victim's deterministic action at ``z_t`` differs from
  its action at ``o_t``;

plus what a wrapper adds (``target``, ``success``, ``preference``, ...). ``info["clean_obs"]``
is the clean ``o_t``.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from rad_wrappers.attacks.base import check_pixel_eps, derive_seed
from rad_wrappers.error import InvalidArgumentError, SpaceNotSupportedError
from rad_wrappers.neighbourhood import resolve_seed
from rad_wrappers.schedules import Every, Schedule

__all__ = ["AttackStep", "check_components", "episode_seed"]


def episode_seed(seed: int, reset_seed: int, tag: int = 0) -> int:
    """The attack's seed for an episode begun with ``reset(seed=reset_seed)``."""
    return derive_seed(seed, reset_seed, tag)


def check_components(observation_space: Any, victim: Any, attack: Any, schedule: Any = None, targeted: bool = False) -> Schedule:
    """Validates the victim, the attack and the schedule against the env's observation space."""
    from rad_wrappers.attacks.base import Attack
    from rad_wrappers.victims import Victim

    if not isinstance(victim, Victim):
        raise InvalidArgumentError(
            f"`victim` is a {type(victim).__name__}: wrap the agent with rad_wrappers.victims.from_sb3(model) or TorchVictim",
            "victim",
        )
    if not isinstance(attack, Attack):
        raise InvalidArgumentError(
            f"`attack` is a {type(attack).__name__}: pass an attack of rad_wrappers.attacks (PGD, FGSM, MAD, RandomAttack, ...)",
            "attack",
        )
    if targeted and not attack.targeted_capable:
        raise InvalidArgumentError(
            f"{type(attack).__name__} cannot aim at a target action, and this wrapper needs one: use PGD or FGSM", "attack"
        )
    check_pixel_eps(attack.eps, float(getattr(victim, "unit", 1.0)), attack.norm, int(np.prod(victim.obs_shape)))
    shape = getattr(observation_space, "shape", None)
    if shape is None or tuple(shape) != tuple(victim.obs_shape):
        raise SpaceNotSupportedError(
            f"the env's observations have shape {shape} but the victim takes {victim.obs_shape}: "
            "build the victim for this env (the same wrappers as in training)",
            "victim",
        )
    if schedule is None:
        return Every(1)
    if not isinstance(schedule, Schedule):
        raise InvalidArgumentError(
            f"`schedule` is a {type(schedule).__name__}: pass a rad_wrappers.schedules Schedule such as Every(2)", "schedule"
        )
    return schedule


def set_up(
    observation_space: Any, victim: Any, attack: Any, seed: int | None, schedule: Any = None, targeted: bool = False
) -> tuple[Schedule, int, AttackStep]:
    """The set-up every attack wrapper shares: checks the components (:func:`check_components`),
    resolves ``seed``, reseeds the attack for the first episode and builds its :class:`AttackStep`.

    Returns ``(schedule, seed, step)``.
    """
    schedule = check_components(observation_space, victim, attack, schedule, targeted)
    seed = resolve_seed(seed)
    attack.reseed(episode_seed(seed, 0, 1))
    return schedule, seed, AttackStep(victim, attack)


class AttackStep:
    """Perturbs the scheduled rows of a batch of observations in one attack call and records the outcome."""

    def __init__(self, victim: Any, attack: Any) -> None:
        self.victim = victim
        self.attack = attack

    def norms(self, clean: np.ndarray, perturbed: np.ndarray) -> np.ndarray:
        """``‖z − o‖`` per row in the attack's norm, policy space, eps units."""
        n = clean.shape[0]
        diff = (self.victim.to_policy_space(perturbed) - self.victim.to_policy_space(clean)).reshape(n, -1)
        diff = diff / float(getattr(self.victim, "unit", 1.0))
        if self.attack.norm == "l2":
            return np.sqrt(np.sum(diff * diff, axis=1))
        return np.abs(diff).max(axis=1) if diff.shape[1] else np.zeros(n)

    def __call__(self, obs: np.ndarray, mask: np.ndarray, target: np.ndarray | None = None) -> tuple[np.ndarray, dict[str, np.ndarray]]:
        """``(observations, record)`` for a batch ``obs [N, ...]`` of which rows ``mask`` are attacked.

        ``target`` (``[N]`` or ``[N, act_dim]``) is read at the attacked rows only. The record holds
        ``attacked``, ``norm``, ``action_changed`` and, for targeted calls, ``success``, each ``[N]``.
        """
        obs = np.asarray(obs)
        n = obs.shape[0]
        mask = np.asarray(mask, dtype=bool).reshape(n)
        out = obs.copy()
        record = {
            "attacked": mask.copy(),
            "norm": np.zeros(n, dtype=np.float64),
            "action_changed": np.zeros(n, dtype=bool),
        }
        if target is not None:
            record["success"] = np.zeros(n, dtype=bool)
        if not mask.any():
            return out, record
        rows = np.flatnonzero(mask)
        clean = obs[rows]
        tgt = None if target is None else np.asarray(target)[rows]
        perturbed = np.asarray(self.attack.perturb(self.victim, clean, target=tgt))
        perturbed = perturbed.reshape(clean.shape).astype(obs.dtype, copy=False)
        out[rows] = perturbed
        record["norm"][rows] = self.norms(clean, perturbed)
        # Attack.perturb (the only kind check_components admits) always reports "changed" [N],
        # and "success" [N] for a targeted call.
        info = self.attack.last_info
        record["action_changed"][rows] = np.asarray(info["changed"], dtype=bool)
        if tgt is not None:
            record["success"][rows] = np.asarray(info["success"], dtype=bool)
        return out, record

    @staticmethod
    def row(record: dict[str, np.ndarray], i: int, **extra: Any) -> dict[str, Any]:
        """Row ``i`` of a record as plain Python values (the single-env ``info["attack"]``)."""
        out: dict[str, Any] = {k: (bool(v[i]) if v.dtype == bool else float(v[i])) for k, v in record.items()}
        out.update(extra)
        return out
