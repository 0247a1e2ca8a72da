"""The Rust twin of highway-env as a gymnasium env: ids, spaces, config, seeding, vector env, state, integration.

Bit-for-bit agreement of the simulation with highway-env is tests/test_highway_twin_exact.py's; here the
API around it is checked, against highway-env itself where it defines the answer (spaces, default
configs, checkers' warnings, rendering, the reward oracle's settings).
"""

from __future__ import annotations

import copy
import subprocess
import sys
import warnings
from typing import Any

import gymnasium as gym
import numpy as np
import pytest
import torch
from gymnasium.utils.env_checker import check_env as gym_check_env
from gymnasium.vector import AutoresetMode
from stable_baselines3.common.env_checker import check_env as sb3_check_env

import rad_wrappers  # noqa: F401  (registers the rad/ ids)
from rad_wrappers.error import InvalidArgumentError, UnsupportedConfigError
from rad_wrappers.highway import HIGHWAY_IDS, TWIN_IDS

torch.set_num_threads(1)

# A config override every id takes (all five envs weigh collisions).
OVERRIDE = {"collision_reward": -2}


def need(env_id: str) -> None:
    """Skips ids the twin does not implement yet (its simulator refuses the id, ``arg="env_id"``)."""
    from rad_wrappers._core import HighwaySim

    try:
        HighwaySim(env_id)
    except UnsupportedConfigError as err:
        if err.arg == "env_id":
            pytest.skip(f"the twin does not implement {env_id} yet ({err})")
        raise


def real(env_id: str, **kwargs: Any) -> gym.Env:
    """highway-env's own env."""
    import highway_env  # noqa: F401  (registers the envs)

    with warnings.catch_warnings():
        warnings.simplefilter("ignore", DeprecationWarning)
        return gym.make(env_id, **kwargs)


def twin(env_id: str, **kwargs: Any) -> gym.Env:
    need(env_id)
    return gym.make(f"rad/{env_id}", **kwargs)


def highway_class(env_id: str) -> Any:
    import highway_env  # noqa: F401  (registers the envs)

    return gym.envs.registration.load_env_creator(gym.spec(env_id).entry_point)


def lists(value: Any) -> Any:
    """Tuples as lists, recursively (the twin's config holds lists)."""
    if isinstance(value, dict):
        return {k: lists(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [lists(v) for v in value]
    return value


def roll(env: gym.Env, seed: int, actions: list[int]) -> list[tuple[Any, ...]]:
    """``reset(seed)`` then the actions, reset (no seed) after an episode ends: every step's outputs."""
    out: list[tuple[Any, ...]] = [(env.reset(seed=seed)[0],)]
    for a in actions:
        obs, reward, terminated, truncated, info = env.step(a)
        out.append((obs, reward, terminated, truncated, info["speed"], dict(info["rewards"])))
        if terminated or truncated:
            out.append((env.reset()[0],))
    return out


def same(a: Any, b: Any) -> bool:
    if isinstance(a, dict) and isinstance(b, dict):
        return a.keys() == b.keys() and all(same(a[k], b[k]) for k in a)
    if isinstance(a, (tuple, list)) and isinstance(b, (tuple, list)):
        return len(a) == len(b) and all(same(x, y) for x, y in zip(a, b))
    return bool(np.array_equal(np.asarray(a), np.asarray(b)))


# -- registration and family detection (no simulator needed) -------------------------------------


def test_ids_are_registered_without_importing_highway_env() -> None:
    code = "import sys, gymnasium as gym, rad_wrappers; print('highway_env' in sys.modules, sorted(i for i in gym.registry if i.startswith('rad/') and i != 'rad/Adversary-v0' and i != 'rad/RiskyPath-v0'))"
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True).stdout.split(" ", 1)
    assert out[0] == "False"
    assert eval(out[1]) == sorted(TWIN_IDS)
    for env_id, twin_id in zip(HIGHWAY_IDS, TWIN_IDS):
        spec = gym.spec(twin_id)
        assert spec.kwargs == {"env_id": env_id}
        assert spec.entry_point == "rad_wrappers.highway.env:TwinEnv"
        assert spec.vector_entry_point == "rad_wrappers.highway.vector:TwinVectorEnv"
        # highway-env's ids have no step limit either: the envs truncate themselves.
        assert spec.max_episode_steps is None


def test_rad_ids_are_the_highway_family() -> None:
    from rad_wrappers.attack_train import load_adversary_recipe
    from rad_wrappers.evaluate import _family, default_t_adv
    from rad_wrappers.train import load_recipe, recipe_family

    for env_id, twin_id in zip(HIGHWAY_IDS, TWIN_IDS):
        assert recipe_family(twin_id) == recipe_family(env_id) == "highway"
        assert _family(twin_id) == "highway" and default_t_adv(twin_id) == 2
        for algo in ("dqn", "rad-drn", "ppo"):
            assert load_recipe(twin_id, algo) == load_recipe(env_id, algo)
        assert load_adversary_recipe(twin_id, "neighbourhood") == load_adversary_recipe(env_id, "neighbourhood")
    assert recipe_family("rad/RiskyPath-v0") == "classic"


# -- the single env ---------------------------------------------------------------------------------


def checker_warnings(env: gym.Env) -> set[str]:
    """Runs both checkers (errors raise); the warnings they gave."""
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        gym_check_env(env.unwrapped, skip_render_check=True)
        sb3_check_env(env.unwrapped, warn=True, skip_render_check=True)
    return {str(w.message) for w in caught if issubclass(w.category, UserWarning)}


@pytest.mark.parametrize("env_id", HIGHWAY_IDS)
def test_checkers_pass_and_warn_no_more_than_on_highway_env(env_id: str) -> None:
    env = twin(env_id)
    # highway-v0's 50 vehicles make highway-env slow; the checkers' warnings do not depend on the count.
    reference = real(env_id, config={"vehicles_count": 10} if env_id == "highway-v0" else None)
    assert checker_warnings(env) <= checker_warnings(reference)


@pytest.mark.parametrize("env_id", HIGHWAY_IDS)
def test_spaces_and_metadata_equal_highway_env(env_id: str) -> None:
    configs: list[dict[str, Any]] = [{}, {"observation": {"type": "Kinematics", "vehicles_count": 7, "features": ["presence", "x", "y"]}}]
    if env_id != "intersection-v0":
        configs.append({"action": {"type": "DiscreteMetaAction", "lateral": False}})
    for config in configs:
        t, r = twin(env_id, config=config), real(env_id, config=config)
        assert t.observation_space == r.observation_space
        assert t.action_space == r.action_space
        assert t.metadata["render_fps"] == r.unwrapped.metadata["render_fps"]
        assert t.metadata["render_modes"] == ["rgb_array"]
        obs, _ = t.reset(seed=0)
        assert obs.dtype == np.float32 and obs.shape == r.observation_space.shape


@pytest.mark.parametrize("env_id", HIGHWAY_IDS)
def test_default_config_equals_highway_env(env_id: str) -> None:
    from rad_wrappers._core import HighwaySim

    need(env_id)
    expected = lists(highway_class(env_id).default_config())
    assert lists(HighwaySim.default_config(env_id)) == expected
    # The effective config is the defaults, shallow-updated by the overrides (AbstractEnv.configure).
    config = twin(env_id, config=OVERRIDE).unwrapped.config
    for key, value in {**expected, **OVERRIDE}.items():
        if key != "offscreen_rendering":  # resolved from the render mode by highway-env's configure
            assert lists(config[key]) == value, key


@pytest.mark.parametrize("env_id", HIGHWAY_IDS)
def test_make_spec_round_trips(env_id: str) -> None:
    env = twin(env_id, config=OVERRIDE)
    again = gym.make(env.spec)
    assert again.spec == env.spec and again.unwrapped.env_id == env_id
    assert again.unwrapped.config == env.unwrapped.config
    assert again.unwrapped.config["collision_reward"] == -2
    env.action_space.seed(0)
    actions = [int(env.action_space.sample()) for _ in range(8)]
    assert same(roll(env, 3, actions), roll(again, 3, actions))


@pytest.mark.parametrize("env_id", HIGHWAY_IDS)
def test_reset_seed_is_deterministic(env_id: str) -> None:
    env, other = twin(env_id), twin(env_id)
    actions = [a % int(env.action_space.n) for a in (1, 3, 1, 0, 2, 4, 1, 1)]
    a = roll(env, 7, actions) + [(env.reset()[0],)]
    b = roll(other, 7, actions) + [(other.reset()[0],)]
    assert same(a, b)
    assert not np.array_equal(env.reset(seed=7)[0], env.reset(seed=8)[0])
    assert np.array_equal(env.reset(seed=7)[0], a[0][0])
    # Never seeded: a fresh entropy seed, as highway-env's lazily made np_random.
    fresh = twin(env_id)
    obs, _ = fresh.reset()
    assert fresh.unwrapped.sim.seeded and obs in fresh.observation_space


def test_unsupported_config_names_the_key() -> None:
    need("highway-fast-v0")
    cases = {
        "observation.type": {"observation": {"type": "OccupancyGrid"}},
        "action.type": {"action": {"type": "ContinuousAction"}},
        "no_such_key": {"no_such_key": 1},
    }
    for key, config in cases.items():
        with pytest.raises(UnsupportedConfigError) as err:
            gym.make("rad/highway-fast-v0", config=config)
        assert err.value.arg == key and key.split(".")[-1] in str(err.value)
    env = gym.make("rad/highway-fast-v0")
    with pytest.raises(UnsupportedConfigError) as err:
        env.reset(options={"config": {"no_such_key": 1}})
    assert err.value.arg == "no_such_key"
    with pytest.raises(InvalidArgumentError):
        gym.make("rad/highway-fast-v0", config=[("lanes_count", 2)])


def test_config_override_and_reconfigure_on_reset() -> None:
    env = twin("highway-fast-v0", config={"lanes_count": 2, "vehicles_count": 10})
    cfg = env.unwrapped.config
    assert cfg["lanes_count"] == 2 and cfg["vehicles_count"] == 10 and cfg["duration"] == 30
    # highway-env's reset(options={"config": ...}): configure, then a scene from the same generator.
    obs_config = {"observation": {"type": "Kinematics", "vehicles_count": 7}}
    env.reset(seed=5)
    obs, _ = env.reset(options={"config": obs_config})
    assert env.observation_space.shape == (7, 5) and obs.shape == (7, 5)
    assert env.unwrapped.config["lanes_count"] == 2  # earlier overrides stay
    ref = twin("highway-fast-v0", config={"lanes_count": 2, "vehicles_count": 10, **obs_config})
    ref.reset(seed=5)
    assert np.array_equal(obs, ref.reset()[0])


def test_action_out_of_range_raises() -> None:
    env = twin("highway-fast-v0")
    env.reset(seed=0)
    with pytest.raises(InvalidArgumentError):
        env.unwrapped.step(5)


@pytest.mark.parametrize("env_id", HIGHWAY_IDS)
def test_snapshot_restore_and_state_continue_identically(env_id: str) -> None:
    env = twin(env_id)
    u = env.unwrapped
    env.reset(seed=11)
    for a in (1, 3, 1):
        env.step(a % int(u.action_space.n))
    snap, state = u.snapshot(), u.get_state()
    actions = [a % int(u.action_space.n) for a in (1, 0, 3, 2, 1, 4)]

    def cont() -> list[tuple[Any, ...]]:
        return [env.step(a) for a in actions]

    first = cont()
    u.restore(snap)
    assert same(cont(), first)
    u.restore(snap)  # again: a snapshot restores any number of times
    assert same(cont(), first)
    u.set_state(state)
    assert same(u.get_state(), state)
    assert same(cont(), first)


def test_render_is_highway_envs_frame() -> None:
    env = twin("highway-fast-v0", render_mode="rgb_array")
    env.reset(seed=0)
    frame = env.render()
    assert frame.shape == (150, 600, 3) and frame.dtype == np.uint8
    # The reset scene equals highway-env's, so does its picture (drawn by highway-env's renderer).
    ref = real("highway-fast-v0", render_mode="rgb_array")
    ref.reset(seed=0)
    assert np.array_equal(frame, ref.render())
    env.step(1)
    assert env.render().shape == (150, 600, 3)
    env.close()
    plain = twin("highway-fast-v0")
    plain.reset(seed=0)
    with pytest.warns(UserWarning, match="render_mode"):
        assert plain.render() is None  # no render mode: a warning, as highway-env gives


# -- the vector env ---------------------------------------------------------------------------------


SHORT = {"duration": 4}  # episodes of 4 steps (or fewer, on a crash): autoresets come early


def test_make_vec_returns_the_twin_vector_env() -> None:
    from rad_wrappers.highway import TwinVectorEnv

    need("highway-fast-v0")
    envs = gym.make_vec("rad/highway-fast-v0", num_envs=3, threads=2, config=SHORT)
    assert isinstance(envs, TwinVectorEnv)
    assert envs.metadata["autoreset_mode"] == AutoresetMode.NEXT_STEP
    assert envs.num_envs == 3 and envs.threads == 2 and envs.config["duration"] == 4
    single = gym.make("rad/highway-fast-v0")
    assert envs.single_observation_space == single.observation_space
    assert envs.single_action_space == single.action_space
    assert envs.observation_space.shape == (3, 5, 5) and envs.action_space == gym.spaces.MultiDiscrete([5, 5, 5])
    obs, infos = envs.reset(seed=0)
    assert obs.shape == (3, 5, 5) and obs.dtype == np.float32
    obs, rewards, terminated, truncated, infos = envs.step(np.array([1, 3, 4]))
    assert rewards.shape == (3,) and terminated.dtype == np.bool_ and truncated.dtype == np.bool_
    # gymnasium's vector info layout: arrays with `_key` masks, the nested rewards too.
    assert infos["speed"].shape == (3,) and infos["_speed"].all()
    assert infos["_rewards"].all() and infos["rewards"]["collision_reward"].shape == (3,)
    assert infos["rewards"]["_collision_reward"].all()
    assert gym.make_vec(envs.spec).num_envs == 3


def vector_roll(envs: Any, seed: Any, actions: np.ndarray) -> list[tuple[Any, ...]]:
    out: list[tuple[Any, ...]] = [(envs.reset(seed=seed)[0],)]
    for a in actions:
        obs, rewards, terminated, truncated, infos = envs.step(a)
        out.append((obs, rewards, terminated, truncated, infos["speed"], {k: v for k, v in infos["rewards"].items() if not k.startswith("_")}))
    return out


def test_vector_members_equal_single_envs_with_next_step_autoreset() -> None:
    from rad_wrappers.highway import TwinEnv

    need("highway-fast-v0")
    n, steps = 4, 14
    envs = gym.make_vec("rad/highway-fast-v0", num_envs=n, config=SHORT)
    actions = np.random.default_rng(0).integers(0, 5, size=(steps, n))
    batch = vector_roll(envs, 20, actions)
    ended = 0
    for i in range(n):
        env = TwinEnv("highway-fast-v0", config=SHORT)
        obs, _ = env.reset(seed=20 + i)  # SyncVectorEnv's seeds: seed + i
        assert np.array_equal(batch[0][0][i], obs)
        done = False
        for t in range(steps):
            vec_obs, vec_reward, vec_term, vec_trunc, vec_speed, vec_rewards = batch[t + 1]
            if done:  # NEXT_STEP: this step resets the member; its action is ignored, the reward is 0
                obs, info = env.reset()
                reward, terminated, truncated = 0.0, False, False
                ended += 1
            else:
                obs, reward, terminated, truncated, info = env.step(int(actions[t, i]))
            assert np.array_equal(vec_obs[i], obs), (i, t)
            assert vec_reward[i] == reward and vec_term[i] == terminated and vec_trunc[i] == truncated, (i, t)
            assert vec_speed[i] == info["speed"] and {k: v[i] for k, v in vec_rewards.items()} == info["rewards"], (i, t)
            done = terminated or truncated
    assert ended >= n  # every member autoreset at least once


def test_vector_threads_and_seeds() -> None:
    need("highway-fast-v0")
    actions = np.random.default_rng(1).integers(0, 5, size=(10, 5))
    one = vector_roll(gym.make_vec("rad/highway-fast-v0", num_envs=5, threads=1, config=SHORT), 3, actions)
    two = vector_roll(gym.make_vec("rad/highway-fast-v0", num_envs=5, threads=2, config=SHORT), 3, actions)
    assert same(one, two)
    envs = gym.make_vec("rad/highway-fast-v0", num_envs=5, config=SHORT)
    listed, _ = envs.reset(seed=[3, 4, 5, 6, 7])
    assert np.array_equal(listed, one[0][0])
    mixed, _ = envs.reset(seed=[3, None, 5, None, 7])  # None: the member's generator continues
    assert np.array_equal(mixed[::2], one[0][0][::2]) and not np.array_equal(mixed[1], one[0][0][1])
    with pytest.raises(InvalidArgumentError):
        envs.reset(seed=[1, 2])
    with pytest.raises(InvalidArgumentError):
        envs.step(np.array([0, 1, 2, 3, 9]))
    state = envs.get_state(2)
    assert state["env_id"] == "highway-fast-v0"
    envs.set_state(0, state)
    assert same(envs.get_state(0), state)


# -- integration --------------------------------------------------------------------------------------


@pytest.mark.parametrize("env_id", HIGHWAY_IDS)
def test_highway_reward_reads_the_twin_as_highway_env(env_id: str) -> None:
    from rad_wrappers.oracles import HighwayReward, for_env
    from rad_wrappers.oracles.highway import _kernel_args

    t, r = twin(env_id), real(env_id)
    assert _kernel_args(t) == _kernel_args(r)
    config = {"observation": {"type": "Kinematics", "normalize": False, "vehicles_count": 6}}
    assert _kernel_args(twin(env_id, config=config)) == _kernel_args(real(env_id, config=config))
    oracle = for_env(t, prefer="analytic")
    assert isinstance(oracle, HighwayReward)
    obs, _ = t.reset(seed=0)
    n = int(t.action_space.n)
    rewards = oracle(np.repeat(obs[None], n, axis=0), np.arange(n))
    assert rewards.shape == (n,) and np.isfinite(rewards).all()


def test_critical_point_plans_on_the_twin() -> None:
    from rad_wrappers.attack_wrappers import CriticalPoint
    from rad_wrappers.attack_wrappers.critical import TERMINATION_DAMAGE
    from rad_wrappers.attacks import PGD
    from rad_wrappers.snapshots import family_of, restore, snapshot
    from rad_wrappers.victims import TorchVictim

    base = twin("highway-fast-v0")
    assert family_of(base) == "twin"
    base.reset(seed=4)
    snap = snapshot(base)
    first = [base.step(a) for a in (3, 1, 0)]
    restore(base, snap)
    assert same([base.step(a) for a in (3, 1, 0)], first)

    torch.manual_seed(0)
    net = torch.nn.Sequential(torch.nn.Flatten(), torch.nn.Linear(25, 5))
    victim = TorchVictim(net, base.observation_space, base.action_space, kind="logits")
    env = CriticalPoint(twin("highway-fast-v0"), victim, PGD(eps=0.1, steps=3, seed=0), m=4, n=2, delta=-1e9, max_sequences=4, seed=0)
    obs, info = env.reset(seed=4)
    assert info["attack"]["planned"]
    # Planning restored the twin: its state is the fresh reset's.
    fresh = twin("highway-fast-v0")
    fresh.reset(seed=4)
    assert same(env.unwrapped.get_state(), fresh.unwrapped.get_state())
    infos = [info]
    for _ in range(8):
        obs, _, terminated, truncated, info = env.step(int(victim.act(obs[None])[0]))
        infos.append(info)
        if terminated or truncated:
            break
    # The plan at step 0 found a sequence that crashes the ego within the horizon, forced it on steps 0
    # and 1 (n = 2), and the real twin crashed as the snapshot rollout predicted.
    assert infos[0]["attack"]["damage"] >= TERMINATION_DAMAGE
    assert [t for t, i in enumerate(infos) if i["attack"]["attacked"]] == [0, 1]
    state = env.unwrapped.get_state()
    assert terminated and len(infos) - 1 <= 4 and state["vehicles"][state["controlled"][0]]["crashed"]


def test_state_of_another_config_and_the_highway_env_copies() -> None:
    from rad_wrappers import highway
    from rad_wrappers.highway import state as state_module

    assert highway.from_highway_env is state_module.from_highway_env and highway.to_highway_env is state_module.to_highway_env
    two = twin("highway-fast-v0", config={"lanes_count": 2})
    two.reset(seed=6)
    env = twin("highway-fast-v0").unwrapped
    env.set_state(two.unwrapped.get_state())  # rebuilds the sim with the state's config
    assert env.config["lanes_count"] == 2
    assert same(env.step(1), two.step(1))
    again = copy.deepcopy(env)  # a copy keeps the loaded config
    assert again.config == env.config and same(again.step(3), env.step(3))
    # highway-env -> twin -> highway-env.
    r = real("highway-fast-v0")
    obs, _ = r.reset(seed=6)
    copied = highway.from_highway_env(r)
    assert isinstance(copied, highway.TwinEnv) and np.array_equal(copied.observe(), obs)
    back = highway.to_highway_env(copied)
    assert state_module.states_equal(state_module.export_state(back), copied.get_state())
