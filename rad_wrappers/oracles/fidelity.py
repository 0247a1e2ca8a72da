"""Fidelity of a reward oracle against the env's own reward, measured on rollouts.

At each step the oracle is asked for ``R(z_t, a_t)`` of the observation the agent
acted on and its action, and compared with the reward the env paid for that step.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass
from typing import Any, Callable

import gymnasium as gym
import numpy as np

from rad_wrappers.seeding import RandomActions
from rad_wrappers.oracles.base import RewardOracle


@dataclass(frozen=True)
class Fidelity:
    """Agreement of an oracle with the env reward over ``steps`` transitions."""

    env_id: str
    steps: int
    episodes: int
    correlation: float
    max_abs_error: float
    mean_abs_error: float
    reward_std: float

    def as_dict(self) -> dict[str, Any]:
        """The figures as a plain dict."""
        return asdict(self)


def collect_transitions(
    env: gym.Env,
    steps: int,
    seed: int,
    act: Callable[[Any], Any],
    before_step: Callable[[Any, Any], dict[str, Any]] | None = None,
) -> dict[str, np.ndarray]:
    """``steps`` transitions of ``env`` from ``reset(seed=seed)``, acting ``act(obs)``, resetting at episode ends.

    Returns ``obs``, ``act`` (stacked, the observations acted on), ``reward`` (float64) and
    ``episodes`` (a one-element array: the episodes begun). ``before_step(obs, action)``, when given,
    runs just before each step (where a scene-dependent oracle must score it) and returns a dict of
    values; each key is stacked over the steps into the result.
    """
    obs, _ = env.reset(seed=seed)
    seen, taken, paid, episodes = [], [], [], 1
    extra: dict[str, list[Any]] = {}
    for _ in range(steps):
        action = act(obs)
        if before_step is not None:
            for key, value in before_step(obs, action).items():
                extra.setdefault(key, []).append(value)
        next_obs, reward, terminated, truncated, _ = env.step(action)
        seen.append(np.array(obs))
        taken.append(np.array(action))
        paid.append(float(reward))
        obs = next_obs
        if terminated or truncated:
            obs, _ = env.reset()
            episodes += 1
    out = {"obs": np.stack(seen), "act": np.stack(taken), "reward": np.asarray(paid), "episodes": np.asarray([episodes])}
    out.update({key: np.stack([np.asarray(v) for v in values]) for key, values in extra.items()})
    return out


def score_before_step(oracle: RewardOracle) -> Callable[[Any, Any], dict[str, Any]]:
    """A ``collect_transitions`` hook scoring ``R(z_t, a_t)`` with a scene-dependent oracle, before the step, under ``"oracle"``."""

    def score(obs: Any, action: Any) -> dict[str, Any]:
        batch = np.asarray(obs)[None]
        oracle.before_step(batch)
        try:
            return {"oracle": float(oracle(batch, np.asarray(action)[None])[0])}
        finally:
            oracle.after_step()

    return score


def measure_fidelity(
    env: gym.Env,
    oracle: RewardOracle,
    steps: int = 2000,
    seed: int = 0,
    policy: Callable[[Any], Any] | None = None,
) -> Fidelity:
    """Roll ``env`` for ``steps`` steps (random actions unless ``policy`` is given) and compare rewards.

    Args:
        env: the env (its reward is the reference).
        oracle: the oracle under test.
        steps: transitions to compare.
        seed: seeds the env and the random actions (:class:`~rad_wrappers.seeding.RandomActions`).
        policy: maps an observation to an action; random actions by default.
    """
    random_action = RandomActions(env, seed)
    # A scene-dependent oracle scores each step before it is taken; any other, once for the whole rollout.
    hook = score_before_step(oracle) if oracle.scene_dependent else None
    data = collect_transitions(env, steps, seed, (lambda obs: random_action()) if policy is None else policy, hook)
    scored = data["oracle"] if hook is not None else oracle(data["obs"], data["act"])
    a, b = data["reward"], np.asarray(scored, dtype=np.float64)
    episodes = int(data["episodes"][0])
    corr = float(np.corrcoef(a, b)[0, 1]) if a.std() > 0 and b.std() > 0 else float("nan")
    err = np.abs(a - b)
    spec = env.spec.id if env.spec is not None else type(env.unwrapped).__name__
    return Fidelity(spec, steps, episodes, corr, float(err.max()), float(err.mean()), float(a.std()))
