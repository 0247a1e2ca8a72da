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


def collect_transitions(env: gym.Env, steps: int, seed: int, act: Callable[[Any], Any]) -> dict[str, np.ndarray]:
    """``steps`` transitions of ``env`` from ``reset(seed=seed)``, acting ``act(obs)``, resetting at episode ends.

    Returns ``obs``, ``act`` (stacked, the observations acted on), ``reward`` (float64) and
    ``episodes`` (a one-element array: the episodes begun).
    """
    obs, _ = env.reset(seed=seed)
    seen, taken, paid, episodes = [], [], [], 1
    for _ in range(steps):
        action = act(obs)
        next_obs, reward, terminated, truncated, _ = env.step(action)
        seen.append(np.array(obs))
        taken.append(np.array(action))
        paid.append(float(reward))
        obs = next_obs
        if terminated or truncated:
            obs, _ = env.reset()
            episodes += 1
    return {"obs": np.stack(seen), "act": np.stack(taken), "reward": np.asarray(paid), "episodes": np.asarray([episodes])}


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
    data = collect_transitions(env, steps, seed, (lambda obs: random_action()) if policy is None else policy)
    # One batched oracle call for the whole rollout (the oracle is stateless here).
    a, b = data["reward"], np.asarray(oracle(data["obs"], data["act"]), dtype=np.float64)
    episodes = int(data["episodes"][0])
    corr = float(np.corrcoef(a, b)[0, 1]) if a.std() > 0 and b.std() > 0 else float("nan")
    err = np.abs(a - b)
    spec = env.spec.id if env.spec is not None else type(env.unwrapped).__name__
    return Fidelity(spec, steps, episodes, corr, float(err.max()), float(err.mean()), float(a.std()))
