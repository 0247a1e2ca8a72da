"""The one env factory of train, eval, attack-train, CHT and bench.

:func:`make_env` builds the same observation pipeline for training and for evaluation, so a model
sees at test time exactly what it saw in training; only the training-time extras differ:

- every family: ``gym.make(env_id, **env_kwargs)`` after the registering imports
  (:func:`~rad_wrappers.harness.families.register_env_family`);
- Atari (``ALE/...`` ids are made with ``frameskip=1``; the ``NoFrameskip-v4`` ids need nothing):
  ``AtariPreprocessing(frame_skip=4, noop_max=30, screen_size=84, grayscale_obs=True)`` and
  ``FrameStackObservation(4)``: ``(4, 84, 84)`` uint8 frames, channel-first, 4 emulator frames per
  step in all. Training adds life-loss terminals (SB3's ``EpisodicLifeEnv``: the game goes on
  after the reset) and the sign of the reward (DQN's clipping); evaluation keeps full games and the game's own score, as the paper reports;
- dm-control (``dm_control/<domain>-<task>-v0``, registered by shimmy): ``FlattenObservation`` of the
  suite's Dict of float64 arrays into the one float64 vector SB3's ``MlpPolicy``, the victims and the
  attacks take (``gymnasium.spaces.flatten`` order: the keys sorted, as ``CCERReward`` flattens the raw
  Dict env too, so an oracle scores the same rows either way); episodes end by dm-control's own time
  limit (1000 steps for the suite), reported as truncations;
- training: SB3's ``Monitor`` (under the reward clipping, so the returns logged are the task's).

The training VecEnv therefore needs neither ``VecFrameStack`` nor ``VecTransposeImage``: SB3's
``CnnPolicy`` takes the channel-first uint8 stack as it is (``is_image_space``).
"""

from __future__ import annotations

from typing import Any, Callable

import gymnasium as gym
import numpy as np

from rad_wrappers.error import InvalidArgumentError
from rad_wrappers.harness.families import env_family, register_env_family

__all__ = ["PURPOSES", "ATARI_FRAME_SKIP", "ATARI_FRAME_STACK", "make_env", "env_thunk", "member_seed"]

#: ``purpose`` choices of :func:`make_env`.
PURPOSES = ("eval", "train")
#: Emulator frames per agent step on Atari (all of them in AtariPreprocessing; the ALE env skips none).
ATARI_FRAME_SKIP = 4
#: Frames stacked into one Atari observation (``agents/atari.yaml``'s ``frame_stack``).
ATARI_FRAME_STACK = 4


def member_seed(seed: int, rank: int = 0) -> int:
    """The seed of member ``rank`` of a run seeded ``seed`` (``seed * 1000 + rank``, as ``rad train`` has always used)."""
    return int(seed) * 1000 + int(rank)


class _SignReward(gym.RewardWrapper[Any, Any]):
    """The sign of the reward (DQN's reward clipping), for Atari training."""

    def reward(self, reward: Any) -> float:
        return float(np.sign(reward))


def _atari(env_id: str, purpose: str, kwargs: dict[str, Any]) -> gym.Env[Any, Any]:
    from gymnasium.wrappers import AtariPreprocessing, FrameStackObservation

    if env_id.startswith("ALE/"):
        kwargs.setdefault("frameskip", 1)  # v5 ids skip 4 frames themselves: AtariPreprocessing does it instead
    env = gym.make(env_id, **kwargs)
    env = AtariPreprocessing(
        env, noop_max=30, frame_skip=ATARI_FRAME_SKIP, screen_size=84, grayscale_obs=True, terminal_on_life_loss=False
    )
    return FrameStackObservation(env, ATARI_FRAME_STACK)


def make_env(
    env_id: str, *, seed: int | None = None, rank: int = 0, purpose: str = "eval", env_kwargs: dict[str, Any] | None = None
) -> gym.Env[Any, Any]:
    """Member ``rank`` of ``env_id``'s env for ``purpose`` (see the module docstring for the stack).

    Args:
        env_id: a Gymnasium id (highway-env, MuJoCo, ``ALE/...``, ``dm_control/...``, classic control, ``rad/...``).
        seed: when given, the action and observation spaces are seeded with
            :func:`member_seed` ``(seed, rank)``; the episodes' seeds are the caller's (``reset(seed=...)``).
        rank: the member's index in a vector env.
        purpose: ``"eval"`` or ``"train"`` (adds Monitor, and on Atari life-loss terminals and reward clipping).
        env_kwargs: keyword arguments of ``gym.make``.

    Raises:
        InvalidArgumentError: an unknown or unmakeable id (``arg="env_id"``), a bad ``purpose``.
    """
    if purpose not in PURPOSES:
        raise InvalidArgumentError(f"`purpose` must be one of {PURPOSES}, got {purpose!r}", "purpose")
    family = env_family(env_id)
    register_env_family(env_id)
    kwargs = dict(env_kwargs or {})
    try:
        env = _atari(env_id, purpose, kwargs) if family == "atari" else gym.make(env_id, **kwargs)
    except gym.error.Error as err:
        raise InvalidArgumentError(f"cannot make {env_id!r}: {err}", "env_id") from None
    if family == "dmc":
        env = gym.wrappers.FlattenObservation(env)
    if purpose == "train":
        from stable_baselines3.common.monitor import Monitor

        env = Monitor(env)
        if family == "atari":
            # SB3's EpisodicLifeEnv: a lost life ends the training episode but not the game (the next
            # reset plays on from there); Gymnasium's terminal_on_life_loss would restart the game, so
            # training would only ever see its first life. Above Monitor: the logged returns are whole games.
            from stable_baselines3.common.atari_wrappers import EpisodicLifeEnv

            env = _SignReward(EpisodicLifeEnv(env))
    if seed is not None:
        s = member_seed(seed, rank)
        env.action_space.seed(s)
        env.observation_space.seed(s)
    return env


def env_thunk(
    env_id: str, *, seed: int | None = None, rank: int = 0, purpose: str = "train", env_kwargs: dict[str, Any] | None = None
) -> Callable[[], gym.Env[Any, Any]]:
    """A thunk of :func:`make_env` (for ``DummyVecEnv`` / ``SubprocVecEnv``), CleanRL style."""
    return lambda: make_env(env_id, seed=seed, rank=rank, purpose=purpose, env_kwargs=env_kwargs)
