"""Snapshots: restore replays bit-identical trajectories on MuJoCo, ALE and highway-env (real envs)."""

from __future__ import annotations

import ale_py
import gymnasium as gym
import highway_env
import numpy as np
import pytest
from testing_env import ForgetfulCopyEnv

from rad_wrappers.snapshots import SnapshotError, family_of, restore, snapshot

gym.register_envs(ale_py)
gym.register_envs(highway_env)

CASES = [("Hopper-v5", "mujoco", 20), ("Ant-v5", "mujoco", 20), ("ALE/Pong-v5", "ale", 20), ("highway-fast-v0", "highway", 12)]


def play(env: gym.Env, actions: list) -> list[tuple]:
    out = []
    for a in actions:
        obs, reward, terminated, truncated, _ = env.step(a)
        out.append((np.array(obs, copy=True), float(reward), bool(terminated), bool(truncated)))
        if terminated or truncated:
            break
    return out


def assert_identical(a: list[tuple], b: list[tuple]) -> None:
    assert len(a) == len(b)
    for (oa, ra, ta, tra), (ob, rb, tb, trb) in zip(a, b):
        np.testing.assert_array_equal(oa, ob)
        assert (ra, ta, tra) == (rb, tb, trb)


@pytest.mark.parametrize("env_id, family, steps", CASES)
def test_restore_replays_bit_identical_trajectories(env_id: str, family: str, steps: int) -> None:
    env = gym.make(env_id)
    env.reset(seed=1)
    env.action_space.seed(1)
    warmup = [env.action_space.sample() for _ in range(5)]
    play(env, warmup)
    assert family_of(env) == family
    snap = snapshot(env, last_action=warmup[-1])
    elapsed = getattr(env, "_elapsed_steps", None)
    actions = [env.action_space.sample() for _ in range(steps)]
    first = play(env, actions)
    restore(env, snap)
    assert getattr(env, "_elapsed_steps", None) == elapsed
    second = play(env, actions)
    restore(env, snap)
    third = play(env, actions)
    assert_identical(first, second)
    assert_identical(first, third)
    # A different continuation really is different (the replays are not trivially equal).
    restore(env, snap)
    if isinstance(env.action_space, gym.spaces.Discrete):
        changed = [(int(a) + 1) % int(env.action_space.n) for a in actions]
    else:
        changed = [-a for a in actions]
    other = play(env, changed)
    assert any(not np.array_equal(x[0], y[0]) for x, y in zip(first, other))
    env.close()


def test_mujoco_integration_state_and_time_limit_are_restored() -> None:
    import mujoco

    env = gym.make("Hopper-v5", max_episode_steps=30)
    env.reset(seed=0)
    snap = snapshot(env)
    for _ in range(10):
        env.step(np.ones(3))
    restore(env, snap)
    u = env.unwrapped
    spec = mujoco.mjtState.mjSTATE_INTEGRATION
    state = np.empty(mujoco.mj_stateSize(u.model, spec))
    mujoco.mj_getState(u.model, u.data, state, spec)
    np.testing.assert_array_equal(state, snap.integration_state)
    assert env._elapsed_steps == 0
    # The TimeLimit counter runs on from the snapshot: truncation comes after 30 more steps, not 20.
    truncated = [env.step(np.zeros(3))[3] for _ in range(30)]
    assert truncated.index(True) == 29


def test_np_random_and_wrapper_counters_are_restored() -> None:
    env = gym.wrappers.RecordEpisodeStatistics(gym.make("highway-fast-v0"))
    env.reset(seed=2)
    env.step(1)
    snap = snapshot(env)
    draw = env.unwrapped.np_random.random()
    returns = env.episode_returns
    env.step(1)
    space = env.action_space
    restore(env, snap)
    assert env.action_space is space
    assert env.unwrapped.np_random.random() == draw
    assert env.episode_returns == returns and env.episode_lengths == 1
    # The restored env's internal references point at the live env, not at a copy.
    assert env.unwrapped.observation_type.env is env.unwrapped
    assert env.unwrapped.road.vehicles[0] is env.unwrapped.vehicle


def test_generic_deep_copy_is_used_when_it_reproduces_the_env() -> None:
    env = gym.make("CartPole-v1")
    env.reset(seed=0)
    env.step(0)
    assert family_of(env) == "generic"
    snap = snapshot(env)
    first = play(env, [1, 1, 0, 1])
    restore(env, snap)
    assert_identical(first, play(env, [1, 1, 0, 1]))


def test_generic_deep_copy_that_forgets_the_state_is_refused() -> None:
    env = ForgetfulCopyEnv()
    env.reset(seed=0)
    for _ in range(3):
        env.step(1)
    with pytest.raises(SnapshotError) as err:
        snapshot(env)
    assert err.value.arg == "env" and "does not reproduce" in str(err.value)


def test_restoring_into_another_env_is_refused() -> None:
    hopper, cartpole = gym.make("Hopper-v5"), gym.make("CartPole-v1")
    hopper.reset(seed=0)
    cartpole.reset(seed=0)
    with pytest.raises(SnapshotError) as err:
        restore(cartpole, snapshot(hopper))
    assert err.value.arg == "env"
    with pytest.raises(SnapshotError):
        restore(hopper, "not a snapshot")  # type: ignore[arg-type]


class _CountingCopyEnv(ForgetfulCopyEnv):
    """ForgetfulCopyEnv that counts its steps (the generic check steps the env it checks)."""

    steps = 0

    def step(self, action: int) -> tuple[np.ndarray, float, bool, bool, dict]:
        type(self).steps += 1
        return super().step(action)


def _env_at_a_freed_id() -> _CountingCopyEnv | None:
    """A new env at the address of a checked env that was freed, or ``None`` if none lands there.

    CPython hands a freed object's memory to one of the next objects of its size, so bare envs
    (nothing else allocated in between) are made until one lands at the freed id."""
    import weakref

    first = _CountingCopyEnv()
    first.reset(seed=0)
    before = _CountingCopyEnv.steps
    snapshot(first)
    assert _CountingCopyEnv.steps == before + 2  # the check steps the env twice (real, then replayed after a restore)
    snapshot(first)
    assert _CountingCopyEnv.steps == before + 2  # checked once per env: a second snapshot steps nothing
    freed, gone = id(first), weakref.ref(first)
    del first
    assert gone() is None  # nothing else holds the env: its memory is free
    keep = []
    for _ in range(200):
        env = _CountingCopyEnv.__new__(_CountingCopyEnv)
        if id(env) == freed:
            env.__init__()  # type: ignore[misc]
            return env
        keep.append(env)
    return None


def test_generic_check_runs_once_per_env_and_again_for_a_new_env_at_a_freed_id() -> None:
    for _ in range(20):
        reused = _env_at_a_freed_id()
        if reused is not None:
            break
    assert reused is not None, "no new env took a freed id (the test needs CPython's allocator)"
    # Mid-episode its deep copy forgets the count: the check must run for this env and refuse it,
    # not trust the verdict remembered for the env that held the id before.
    reused.reset(seed=0)
    for _ in range(3):
        reused.step(1)
    with pytest.raises(SnapshotError, match="does not reproduce"):
        snapshot(reused)
