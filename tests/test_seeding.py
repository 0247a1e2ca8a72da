"""RandomActions: seeded random actions on real envs, including highway-env, which rebuilds its action space on reset."""

from __future__ import annotations

import os
import subprocess
import sys

import gymnasium as gym
import highway_env  # noqa: F401  (registers the envs)
import numpy as np

from rad_wrappers.seeding import RandomActions
from rad_wrappers.oracles import HighwayReward, measure_fidelity


def test_highway_env_replaces_its_action_space_on_reset() -> None:
    # The premise: seeding env.action_space and then resetting seeds a space the env throws away.
    env = gym.make("highway-fast-v0")
    before = env.action_space
    env.reset(seed=0)
    assert env.action_space is not before
    env.close()


def _rollout(seed: int, steps: int) -> tuple[list[int], list[float], int]:
    env = gym.make("highway-fast-v0", config={"duration": 8})
    env.reset(seed=0)
    act = RandomActions(env, seed)
    actions, rewards, resets = [], [], 0
    for _ in range(steps):
        a = act()
        _, r, term, trunc, _ = env.step(a)
        actions.append(int(a))
        rewards.append(float(r))
        if term or trunc:
            env.reset()
            resets += 1
    env.close()
    return actions, rewards, resets


def test_same_seed_same_actions_across_highway_resets() -> None:
    a1, r1, resets = _rollout(5, 24)
    a2, r2, _ = _rollout(5, 24)
    assert resets >= 2  # episodes of at most 8 steps: the rebuilt spaces are exercised
    assert a1 == a2 and r1 == r2
    assert len(set(a1)) > 1
    a3, _, _ = _rollout(6, 24)
    assert a3 != a1


def test_first_draws_match_a_seeded_space() -> None:
    env = gym.make("Pendulum-v1")
    space = gym.spaces.Box(-2.0, 2.0, (1,), np.float32)
    space.seed(11)
    act = RandomActions(env, 11)
    np.testing.assert_array_equal(np.stack([act() for _ in range(6)]), np.stack([space.sample() for _ in range(6)]))


def test_a_changed_space_is_followed_and_stays_reproducible() -> None:
    class Grows(gym.Env):
        observation_space = gym.spaces.Discrete(1)

        def __init__(self) -> None:
            self.action_space = gym.spaces.Discrete(2)

        def reset(self, *, seed=None, options=None):  # type: ignore[no-untyped-def]
            super().reset(seed=seed)
            self.action_space = gym.spaces.Discrete(self.action_space.n + 3)
            return 0, {}

    def draws(seed: int = 2) -> list[int]:
        env = Grows()
        act = RandomActions(env, seed)
        out = [int(act()) for _ in range(20)]
        env.reset()
        out += [int(act()) for _ in range(40)]
        return out

    one, two = draws(), draws()
    assert one == two
    assert draws(3) != one  # the control: the seed decides the draws
    assert max(one[:20]) <= 1 and max(one[20:]) >= 2  # the new, larger space is sampled


def test_fidelity_is_the_same_in_another_process_and_hash_seed() -> None:
    env = gym.make("highway-fast-v0")
    here = measure_fidelity(env, HighwayReward(env), steps=40, seed=0)
    code = (
        "import gymnasium as gym, highway_env\n"
        "from rad_wrappers.oracles import HighwayReward, measure_fidelity\n"
        "env = gym.make('highway-fast-v0')\n"
        "f = measure_fidelity(env, HighwayReward(env), steps=40, seed=0)\n"
        "print(repr(f.correlation), repr(f.mean_abs_error), f.episodes)\n"
    )
    for hash_seed in ("1", "2"):
        out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True, env={**os.environ, "PYTHONHASHSEED": hash_seed})
        assert out.stdout.split() == [repr(here.correlation), repr(here.mean_abs_error), str(here.episodes)]
