"""``ObservationAttackTransform``: perturb what a torchrl policy observes, on the steps a schedule names.

The torchrl counterpart of :class:`~rad_wrappers.ObservationAttack` (same victims, attacks and
schedules, same per-episode numbering): placed last in a ``TransformedEnv``, it replaces the
observation the policy reads with the attacked one and keeps the clean one under
``clean_observation``; the env's state is untouched. ``attacked`` says which steps were.
With a batched env every step is one attack call for the members whose step is scheduled.
"""

from __future__ import annotations

from typing import Any

import gymnasium as gym
import numpy as np
import torch
from tensordict import TensorDictBase
from torchrl.data import Categorical, Composite
from torchrl.envs.transforms import Transform

from rad_wrappers.attack_wrappers.base import episode_seed, set_up
from rad_wrappers.schedules import Schedule
from rad_wrappers.torchrl._specs import box_from_spec, discrete_from_spec, leaf_spec

__all__ = ["ObservationAttackTransform", "gym_spaces", "ATTACKED", "CLEAN_OBSERVATION"]

#: Key of whether the step's observation was attacked.
ATTACKED = "attacked"
#: Key of the clean observation.
CLEAN_OBSERVATION = "clean_observation"


def gym_spaces(env: Any, observation_key: Any = "observation", action_key: Any = "action") -> tuple[gym.Space[Any], gym.Space[Any]]:
    """``(observation_space, action_space)`` of a torchrl env as gymnasium spaces (one member's), for
    :class:`~rad_wrappers.victims.TorchVictim`: ``TorchVictim(net, *gym_spaces(env), kind=...)``."""
    return box_from_spec(leaf_spec(env, observation_key)), discrete_from_spec(leaf_spec(env, action_key, "action"))


class ObservationAttackTransform(Transform):  # type: ignore[misc]
    """Attacks the policy's input: the observation of step ``t`` of episode ``e`` is perturbed iff
    ``schedule.attacked(t, e)`` (steps and episodes counted from 0 by the transform; a batched env's
    episodes are numbered across its members in the order they start, as
    :class:`~rad_wrappers.VectorObservationAttack` numbers them). Terminal observations are not attacked.

    Args:
        victim: the agent under attack, a :class:`~rad_wrappers.victims.Victim` (for a torchrl policy's network,
            ``TorchVictim(net, *gym_spaces(env), kind=...)``).
        attack: the attack (``PGD``, ``FGSM``, ``MAD``, ``RandomAttack``, ``PolicyAttack``).
        schedule: which steps are attacked (default ``Every(1)``: all).
        seed: seed of the attack's draws (:meth:`reseed` restarts them as ``ObservationAttack.reset(seed=s)`` does).
        observation_key: the observation the policy reads.

    Example:
        >>> import torch
        >>> from torchrl.envs import GymEnv, TransformedEnv
        >>> from rad_wrappers.attacks import FGSM
        >>> from rad_wrappers.victims import TorchVictim
        >>> from rad_wrappers.torchrl import ObservationAttackTransform
        >>> from rad_wrappers.torchrl.attack import gym_spaces
        >>> base = GymEnv("CartPole-v1")
        >>> victim = TorchVictim(torch.nn.Linear(4, 2), *gym_spaces(base), kind="logits")
        >>> env = TransformedEnv(base, ObservationAttackTransform(victim, FGSM(eps=0.05), seed=0))
        >>> td = env.rollout(3)
        >>> bool(td["attacked"].all()), float((td["observation"] - td["clean_observation"]).abs().max()) <= 0.05 + 1e-6
        (True, True)
    """

    def __init__(
        self,
        victim: Any,
        attack: Any,
        schedule: Schedule | None = None,
        seed: int | None = None,
        observation_key: Any = "observation",
    ) -> None:
        super().__init__(in_keys=[observation_key], out_keys=[observation_key, CLEAN_OBSERVATION, ATTACKED])
        self.schedule, self.seed, self._perturb = set_up(victim.observation_space, victim, attack, seed, schedule)
        self.victim = victim
        self.attack = attack
        self.observation_key = observation_key
        self.episodes = np.zeros(0, dtype=np.int64)
        self.steps = np.zeros(0, dtype=np.int64)
        self.next_episode = 0

    def reseed(self, reset_seed: int) -> None:
        """Restart the attack's draws as ``ObservationAttack.reset(seed=reset_seed)`` does."""
        self.attack.reseed(episode_seed(self.seed, int(reset_seed), 1))

    def _observe(self, target: TensorDictBase, mask: np.ndarray, batch: torch.Size) -> TensorDictBase:
        clean = target.get(self.observation_key)
        n = int(np.prod(batch)) if len(batch) else 1
        obs = clean.detach().cpu().numpy().reshape((n, *clean.shape[len(batch) :]))
        with torch.enable_grad():  # evaluation loops run under no_grad; gradient attacks need it
            out, record = self._perturb(obs, mask)
        target.set(CLEAN_OBSERVATION, clean)
        target.set(self.observation_key, torch.as_tensor(out, dtype=clean.dtype, device=clean.device).reshape(clean.shape))
        target.set(ATTACKED, torch.as_tensor(record["attacked"], device=clean.device).reshape((*batch, 1)))
        return target

    def _reset(self, tensordict: TensorDictBase, tensordict_reset: TensorDictBase) -> TensorDictBase:
        """Members that reset start new episodes; their first observations are attacked if scheduled."""
        batch = tensordict_reset.batch_size
        n = int(np.prod(batch)) if len(batch) else 1
        if self.steps.shape[0] != n:
            self.steps, self.episodes = np.zeros(n, dtype=np.int64), np.zeros(n, dtype=np.int64)
        reset = tensordict.get("_reset", None) if tensordict is not None else None
        members = np.ones(n, dtype=bool) if reset is None else reset.detach().cpu().numpy().reshape(n, -1).any(axis=1)
        rows = np.flatnonzero(members)
        self.episodes[rows] = self.next_episode + np.arange(rows.size)
        self.steps[rows] = 0
        self.next_episode += int(rows.size)
        return self._observe(tensordict_reset, self.schedule.mask(self.steps, self.episodes) & members, batch)

    def _step(self, tensordict: TensorDictBase, next_tensordict: TensorDictBase) -> TensorDictBase:
        """The next observation is attacked if its step is scheduled (and is not terminal)."""
        batch = next_tensordict.batch_size
        n = int(np.prod(batch)) if len(batch) else 1
        self.steps += 1
        done = next_tensordict.get("done").detach().cpu().numpy().reshape(n, -1).any(axis=1)
        return self._observe(next_tensordict, self.schedule.mask(self.steps, self.episodes) & ~done, batch)

    def transform_observation_spec(self, observation_spec: Composite) -> Composite:
        """Adds ``clean_observation`` (as the observation) and ``attacked`` (a bool per member)."""
        spec = observation_spec[self.observation_key]
        observation_spec[CLEAN_OBSERVATION] = spec.clone()
        observation_spec[ATTACKED] = Categorical(2, shape=(*self.parent.batch_size, 1), dtype=torch.bool, device=spec.device)
        return observation_spec
