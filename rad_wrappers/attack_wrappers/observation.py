"""``ObservationAttack``: perturb what the agent observes on the steps a schedule names.

See :mod:`rad_wrappers.attack_wrappers.base` for the step protocol and the ``info`` record.
"""

from __future__ import annotations

from typing import Any, SupportsFloat

import gymnasium as gym
import numpy as np
from gymnasium.core import ActType, ObsType
from gymnasium.vector import VectorEnv, VectorWrapper
from gymnasium.vector.vector_env import ArrayType, AutoresetMode

from rad_wrappers.attack_wrappers.base import AttackStep, episode_seed, set_up
from rad_wrappers.neighbourhood import resolve_seed
from rad_wrappers.schedules import Schedule

__all__ = ["AttackWrapper", "ObservationAttack", "VectorObservationAttack"]


class AttackWrapper(gym.Wrapper[ObsType, ActType, ObsType, ActType]):
    """The single-env protocol shared by the attack wrappers: counts steps and episodes, asks
    :meth:`_decide` whether the step about to start is attacked (and at which target), perturbs.

    Attributes:
        episode: the current episode, counted from 0 over the wrapper's resets (the schedules'
            shift); set it to resume a protocol.
        step_index: the step the returned observation starts (0 after a reset).
    """

    def __init__(
        self, env: gym.Env[ObsType, ActType], victim: Any, attack: Any, seed: int | None, targeted: bool, schedule: Schedule | None = None
    ) -> None:
        gym.Wrapper.__init__(self, env)
        self.schedule, self.seed, self._perturb = set_up(env.observation_space, victim, attack, seed, schedule, targeted)
        self.victim = victim
        self.attack = attack
        self._targeted = bool(targeted)
        self.episode = -1
        self.step_index = 0
        self._started = False

    # -- the hook -------------------------------------------------------------------

    def _decide(self, obs: np.ndarray) -> tuple[bool, Any, dict[str, Any]]:
        """``(attacked, target or None, extra info)`` for the step that ``obs`` starts."""
        raise NotImplementedError

    def _on_reset(self, seed: int | None) -> None:
        """Hook: per-episode state of a subclass."""

    def _on_step(self, action: Any) -> None:
        """Hook: called with each action before the env steps."""

    # -- gymnasium ------------------------------------------------------------------

    def reset(self, *, seed: int | None = None, options: dict[str, Any] | None = None) -> tuple[ObsType, dict[str, Any]]:
        """Resets the env; starts the next episode of the protocol (a seeded reset also reseeds the attack)."""
        obs, info = self.env.reset(seed=seed, options=options)
        if seed is not None:
            self.attack.reseed(episode_seed(self.seed, seed, 1))
        self.episode += 1
        self.step_index = 0
        self._started = True
        self._on_reset(seed)
        return self._observe(obs, dict(info), terminal=False)

    def step(self, action: ActType) -> tuple[ObsType, SupportsFloat, bool, bool, dict[str, Any]]:
        """Steps the env with ``action``; perturbs the next observation if its step is attacked."""
        if not self._started:
            raise gym.error.ResetNeeded(f"call reset() before step() on a {type(self).__name__} env")
        self._on_step(action)
        obs, reward, terminated, truncated, info = self.env.step(action)
        self.step_index += 1
        obs, info = self._observe(obs, dict(info), terminal=bool(terminated or truncated))
        return obs, reward, terminated, truncated, info

    def _observe(self, obs: Any, info: dict[str, Any], terminal: bool) -> tuple[Any, dict[str, Any]]:
        attacked, target, extra = (False, None, {}) if terminal else self._decide(obs)
        batch = np.asarray(obs)[None]
        tgt = None if target is None else np.asarray(target)[None]
        out, record = self._perturb(batch, np.asarray([attacked]), tgt)
        if self._targeted:
            # Targeted wrappers report the same keys on every step.
            extra = {"target": target, **extra}
            record.setdefault("success", np.zeros(1, dtype=bool))
        info["attack"] = AttackStep.row(record, 0, **extra)
        info["clean_obs"] = obs
        return (out[0] if attacked else obs), info


class ObservationAttack(AttackWrapper[ObsType, ActType], gym.utils.RecordConstructorArgs):
    """Perturbs the agent's observation on the steps ``schedule`` names; the env's state is untouched.

    Step ``t`` of episode ``e`` (both counted from 0 by the wrapper) is attacked iff
    ``schedule.attacked(t, e)``; with the paper's ``Every(t_adv)`` (t_adv = 2 on highway, 5 on
    Atari) the attacked phase moves by one step per episode. ``info["attack"]`` holds
    ``attacked``, ``norm`` and ``action_changed`` (see :mod:`rad_wrappers.attack_wrappers.base`),
    ``info["clean_obs"]`` the clean observation.

    Args:
        env: the env the victim acts in.
        victim: the agent under attack (:func:`rad_wrappers.victims.from_sb3`, ``TorchVictim``).
        attack: the attack (``PGD``, ``FGSM``, ``MAD``, ``RandomAttack``, ``PolicyAttack``).
        schedule: which steps are attacked (default ``Every(1)``: all).
        seed: seed of the attack's draws; ``reset(seed=s)`` restarts them from ``(seed, s)``.

    Example:
        >>> import gymnasium as gym, numpy as np, torch
        >>> from rad_wrappers.attack_wrappers import ObservationAttack
        >>> from rad_wrappers.attacks import FGSM
        >>> from rad_wrappers.schedules import Every
        >>> from rad_wrappers.victims import TorchVictim
        >>> env = gym.make("CartPole-v1")
        >>> victim = TorchVictim(torch.nn.Linear(4, 2), env.observation_space, env.action_space, kind="logits")
        >>> env = ObservationAttack(env, victim, FGSM(eps=0.05), schedule=Every(2), seed=0)
        >>> obs, info = env.reset(seed=0)
        >>> info["attack"]["attacked"], info["attack"]["norm"] <= 0.05 + 1e-6
        (True, True)
        >>> obs, *_, info = env.step(0)
        >>> info["attack"]["attacked"], bool(np.array_equal(obs, info["clean_obs"]))
        (False, True)
    """

    def __init__(
        self,
        env: gym.Env[ObsType, ActType],
        victim: Any,
        attack: Any,
        schedule: Schedule | None = None,
        seed: int | None = None,
    ) -> None:
        seed = resolve_seed(seed)
        gym.utils.RecordConstructorArgs.__init__(self, victim=victim, attack=attack, schedule=schedule, seed=seed)
        AttackWrapper.__init__(self, env, victim, attack, seed, targeted=False, schedule=schedule)

    def _decide(self, obs: np.ndarray) -> tuple[bool, Any, dict[str, Any]]:
        return self.schedule.attacked(self.step_index, self.episode), None, {}


class VectorObservationAttack(VectorWrapper, gym.utils.RecordConstructorArgs):
    """:class:`ObservationAttack` for a Gymnasium ``VectorEnv``: one attack call per step for all members.

    Episodes are numbered across the members in the order they start (the first reset gives
    members ``0..n-1`` episodes ``0..n-1``; each later episode, of any member, takes the next
    number), so the schedule's shift runs over the members' episodes as over one env's.
    ``infos["attack"]`` holds ``attacked``, ``norm`` and ``action_changed`` as arrays over the
    members and ``infos["clean_obs"]`` the clean batch. Next-step, same-step and disabled
    autoreset are followed (with ``DISABLED``, reset finished members with ``options={"reset_mask": m}``).

    Args:
        env: the vector env.
        victim, attack, schedule, seed: as for :class:`ObservationAttack`.

    Example:
        >>> import gymnasium as gym, numpy as np, torch
        >>> from rad_wrappers.attack_wrappers import VectorObservationAttack
        >>> from rad_wrappers.attacks import RandomAttack
        >>> from rad_wrappers.schedules import Every
        >>> from rad_wrappers.victims import TorchVictim
        >>> envs = gym.make_vec("CartPole-v1", num_envs=2, vectorization_mode="sync")
        >>> victim = TorchVictim(torch.nn.Linear(4, 2), envs.single_observation_space, envs.single_action_space)
        >>> envs = VectorObservationAttack(envs, victim, RandomAttack(eps=0.05), schedule=Every(2), seed=0)
        >>> obs, infos = envs.reset(seed=0)
        >>> infos["attack"]["attacked"].tolist()
        [True, False]
        >>> envs.close()
    """

    def __init__(
        self,
        env: VectorEnv[ObsType, ActType, ArrayType],
        victim: Any,
        attack: Any,
        schedule: Schedule | None = None,
        seed: int | None = None,
    ) -> None:
        seed = resolve_seed(seed)
        gym.utils.RecordConstructorArgs.__init__(self, victim=victim, attack=attack, schedule=schedule, seed=seed)
        VectorWrapper.__init__(self, env)
        self.schedule, self.seed, self._perturb = set_up(env.single_observation_space, victim, attack, seed, schedule)
        self.victim = victim
        self.attack = attack
        self._autoreset_mode = env.metadata.get("autoreset_mode", AutoresetMode.NEXT_STEP)
        self.episodes = np.zeros(self.num_envs, dtype=np.int64)
        self.steps = np.zeros(self.num_envs, dtype=np.int64)
        self.next_episode = 0
        self._resetting = np.zeros(self.num_envs, dtype=bool)
        self._started = False

    def _new_episodes(self, members: np.ndarray) -> None:
        rows = np.flatnonzero(members)
        self.episodes[rows] = self.next_episode + np.arange(rows.size)
        self.steps[rows] = 0
        self.next_episode += int(rows.size)

    def reset(self, *, seed: int | list[int] | None = None, options: dict[str, Any] | None = None) -> tuple[ObsType, dict[str, Any]]:
        """Resets the members (all, or ``options["reset_mask"]``); each starts a new episode of the protocol."""
        obs, infos = self.env.reset(seed=seed, options=options)  # type: ignore[arg-type]  # gymnasium's VectorEnv.reset annotates int | None; the vector envs take a list of seeds too
        if seed is not None:
            first = seed if isinstance(seed, int) else int(seed[0] if seed[0] is not None else 0)
            self.attack.reseed(episode_seed(self.seed, first, 1))
        mask = np.ones(self.num_envs, dtype=bool)
        if options is not None and "reset_mask" in options:
            mask = np.asarray(options["reset_mask"], dtype=bool)
        self._new_episodes(mask)
        self._resetting[mask] = False
        self._started = True
        return self._observe(obs, dict(infos), np.zeros(self.num_envs, dtype=bool))

    def step(self, actions: ActType) -> tuple[ObsType, ArrayType, ArrayType, ArrayType, dict[str, Any]]:
        """Steps all members; the members whose next step is scheduled are attacked in one call."""
        if not self._started:
            raise gym.error.ResetNeeded("call reset() before step() on a VectorObservationAttack env")
        obs, rewards, terminated, truncated, infos = self.env.step(actions)
        done = np.logical_or(terminated, truncated)
        if self._autoreset_mode == AutoresetMode.NEXT_STEP:
            restarted = self._resetting.copy()
            self.steps[~restarted] += 1
            self._new_episodes(restarted)
            self._resetting = done & ~restarted
            terminal = self._resetting
        elif self._autoreset_mode == AutoresetMode.SAME_STEP:
            self.steps += 1
            self._new_episodes(done)
            terminal = np.zeros(self.num_envs, dtype=bool)
        else:
            self.steps += 1
            terminal = done
        obs, infos = self._observe(obs, dict(infos), terminal)
        return obs, rewards, terminated, truncated, infos

    def _observe(self, obs: Any, infos: dict[str, Any], terminal: np.ndarray) -> tuple[Any, dict[str, Any]]:
        mask = self.schedule.mask(self.steps, self.episodes) & ~terminal
        out, record = self._perturb(np.asarray(obs), mask)
        infos["attack"] = record
        infos["clean_obs"] = obs
        return out, infos
