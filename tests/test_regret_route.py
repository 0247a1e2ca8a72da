"""One regret route: every way of computing the CCER regret gives ``R(z, a) − min(R(z, a), min_k R(s_k, a))``,
every route feeds the oracle, RAD-PPO reads the regret from ``info`` only, the victims' argmin flag, and the
SB3-layer errors (continuous actions for RAD-DRN, loading the wrong or a damaged zip, broken own modules)."""

from __future__ import annotations

import subprocess
import sys
import textwrap

import gymnasium as gym
import numpy as np
import pytest
import torch as th
from gymnasium import spaces
from stable_baselines3 import DQN, PPO
from stable_baselines3.common.callbacks import BaseCallback
from stable_baselines3.dqn.policies import DQNPolicy

import rad_wrappers as rw
from rad_wrappers.ccer import CCER_REGRET, ENV_REWARD, NEIGHBOUR_REWARD_MIN, OBSERVED_REWARD, RegretSignal
from rad_wrappers.error import InvalidArgumentError, SpaceNotSupportedError
from rad_wrappers.neighbourhood import NeighbourhoodSampler
from rad_wrappers.oracles import CallableOracle, LearnedRewardModel, MujocoLocomotionReward
from rad_wrappers.sb3 import RadDRN, RadDRNUtility, RadPPO
from rad_wrappers.sb3.qproxy import QProxyRegret, find_qproxy_env
from rad_wrappers.victims import from_sb3, is_argmin_policy

th.set_num_threads(1)

EPS, K, SEED = 0.05, 6, 7


def _hopper_batch(n: int = 4) -> tuple[gym.Env, np.ndarray, np.ndarray, np.ndarray]:
    """``n`` real Hopper-v5 transitions: the observations acted on, the actions, the rewards."""
    env = gym.make("Hopper-v5")
    obs, _ = env.reset(seed=0)
    env.action_space.seed(0)
    zs, acts, rews = [], [], []
    for _ in range(n):
        a = env.action_space.sample()
        nxt, r, term, trunc, _ = env.step(a)
        zs.append(obs)
        acts.append(a)
        rews.append(r)
        obs = nxt
        assert not (term or trunc)
    return env, np.asarray(zs), np.asarray(acts), np.asarray(rews, dtype=np.float64)


def _by_hand(space: gym.Space, oracle, z: np.ndarray, a: np.ndarray, r: np.ndarray, source: str) -> np.ndarray:
    """``R(z, a) − min(R(z, a), min_k R(s_k, a))`` with the neighbours a fresh sampler of the same seed draws."""
    n = len(z)
    samples = NeighbourhoodSampler(space, EPS, k=K, seed=SEED).sample(z)  # [N, K, D]
    scores = np.asarray(oracle(samples.reshape(n * K, -1), np.repeat(a, K, axis=0)), dtype=np.float64).reshape(n, K)
    observed = np.asarray(oracle(z, a), dtype=np.float64) if source == "oracle" else r
    return observed - np.minimum(observed, scores.min(axis=1))


def _signal(space: gym.Space, oracle, source: str, fused: bool, update: bool = False) -> RegretSignal:
    return RegretSignal(space, oracle, EPS, K, "linf", "uniform", SEED, source, update, fused=fused)


# --------------------------------------------------------------------------- the routes agree


@pytest.mark.parametrize("source", ["env", "oracle"])
def test_batched_fused_and_one_transition_routes_equal_the_formula_by_hand(source: str) -> None:
    env, z, a, r = _hopper_batch()
    oracle = MujocoLocomotionReward(env)
    space = env.observation_space
    want = _by_hand(space, oracle, z, a, r, source)
    assert want.max() > 0  # the neighbourhood does pay less somewhere: a check that can fail
    general = _signal(space, oracle, source, fused=False).compute(z, a, r)
    fused_signal = _signal(space, oracle, source, fused=True)
    assert fused_signal._fused is oracle.kernel  # the public kernel, on the fused path
    fused = fused_signal.compute(z, a, r)
    for out in (general, fused):
        np.testing.assert_allclose(out[CCER_REGRET], want, rtol=0, atol=1e-10)
        np.testing.assert_allclose(out[CCER_REGRET], out[OBSERVED_REWARD] - out[NEIGHBOUR_REWARD_MIN], rtol=0, atol=1e-12)
    # One transition is the batch of one: the same numbers as the first row of a batch.
    for fused_path in (False, True):
        one = _signal(space, oracle, source, fused=fused_path).compute_one(z[0], a[0], float(r[0]))
        assert one[0] == pytest.approx(want[0], abs=1e-10)
        assert one[1] == pytest.approx(general[NEIGHBOUR_REWARD_MIN][0], abs=1e-10)
    env.close()


def test_learned_oracle_route_equals_the_formula_by_hand_and_is_fed_every_row() -> None:
    env, z, a, r = _hopper_batch()
    space = env.observation_space
    # warmup above what is fed: the model stores but never trains here, so its answers stay those scored by hand
    oracle = LearnedRewardModel(space, env.action_space, hidden=(16,), warmup=1000, seed=0)
    want = _by_hand(space, oracle, z, a, r, "oracle")
    signal = _signal(space, oracle, "oracle", fused=True, update=True)
    assert signal._fused is None  # a learned oracle has no Rust kernel
    out = signal.compute(z, a, r)
    np.testing.assert_allclose(out[CCER_REGRET], want, rtol=0, atol=1e-10)
    assert oracle.n_seen == len(z)
    signal.compute_one(z[0], a[0], float(r[0]))
    assert oracle.n_seen == len(z) + 1
    env.close()


def test_z_counts_in_the_minimum_so_the_regret_is_never_negative() -> None:
    space = spaces.Box(-1.0, 1.0, (2,), np.float64)
    oracle = CallableOracle(lambda obs, act: 1.0 + np.abs(obs[:, 0]), exact=True)  # every neighbour pays >= 1
    z = np.zeros((3, 2))
    out = _signal(space, oracle, "env", fused=True).compute(z, np.zeros(3, dtype=np.int64), np.array([0.5, 0.0, -2.0]))
    np.testing.assert_array_equal(out[CCER_REGRET], 0.0)  # z paid less than all its neighbours
    np.testing.assert_array_equal(out[NEIGHBOUR_REWARD_MIN], [0.5, 0.0, -2.0])


def test_the_rule_lives_in_the_core_reduction() -> None:
    from rad_wrappers import _core

    # z's own reward (0) is below its neighbour's (1): the core's minimum takes it, the regret is 0, not -1.
    regret, low = _core.ccer_regret(np.array([0.0, 2.0]), np.array([[1.0], [1.0]]))
    np.testing.assert_array_equal(regret, [0.0, 1.0])
    np.testing.assert_array_equal(low, [0.0, 1.0])
    assert rw.CCER_REGRET == CCER_REGRET and rw.ENV_REWARD == ENV_REWARD  # the keys, at the top level too


class _CountingMujoco(MujocoLocomotionReward):
    """The analytic Hopper oracle, counting the transitions passed to ``update``."""

    def __init__(self, env: gym.Env) -> None:
        super().__init__(env)
        self.updates: list[int] = []

    def update(self, observations, actions, rewards) -> None:
        assert len(observations) == len(actions) == len(rewards)
        self.updates.append(len(observations))


def test_the_fused_route_feeds_update_oracle_like_the_general_route() -> None:
    for fused in (True, False):
        env = gym.make("Hopper-v5")
        oracle = _CountingMujoco(env)
        wrapped = rw.CCERReward(env, oracle, eps=EPS, k=K, seed=0)
        if not fused:
            wrapped.signal._fused = None
        else:
            assert wrapped.signal._fused is not None
        wrapped.reset(seed=0)
        for _ in range(3):
            wrapped.step(wrapped.action_space.sample())
        assert oracle.updates == [1, 1, 1], fused
        frozen = _CountingMujoco(env)
        still = rw.CCERReward(gym.make("Hopper-v5"), frozen, eps=EPS, k=K, seed=0, update_oracle=False)
        still.reset(seed=0)
        still.step(still.action_space.sample())
        assert frozen.updates == []
        env.close()


def test_wrappers_feed_a_learned_oracle_every_real_transition() -> None:
    single = gym.make("CartPole-v1")
    oracle = LearnedRewardModel(single.observation_space, single.action_space, hidden=(8,), warmup=1000, seed=0)
    env = rw.CCERReward(single, oracle, eps=EPS, k=K, seed=0)
    env.reset(seed=0)
    for _ in range(5):
        env.step(0)
    assert oracle.n_seen == 5
    venv = gym.make_vec("CartPole-v1", num_envs=2, vectorization_mode="sync")
    shared = LearnedRewardModel(venv.single_observation_space, venv.single_action_space, hidden=(8,), warmup=1000, seed=0)
    vec = rw.VectorCCERReward(venv, shared, eps=EPS, k=K, seed=0)
    vec.reset(seed=0)
    for _ in range(3):
        vec.step(np.zeros(2, dtype=np.int64))
    assert shared.n_seen == 6
    vec.close()


def test_info_keys_are_the_module_constants() -> None:
    assert (CCER_REGRET, NEIGHBOUR_REWARD_MIN, OBSERVED_REWARD, ENV_REWARD) == (
        "ccer_regret", "neighbour_reward_min", "observed_reward", "env_reward",
    )  # fmt: skip
    env = rw.CCERReward(gym.make("CartPole-v1"), CallableOracle(lambda o, a: 1.0 - np.abs(o[:, 2])), eps=EPS, seed=0)
    env.reset(seed=0)
    info = env.step(0)[-1]
    assert {CCER_REGRET, NEIGHBOUR_REWARD_MIN, ENV_REWARD} <= set(info)


def test_an_invalid_action_is_named_before_the_env_asserts() -> None:
    env = rw.CCERReward(gym.make("CartPole-v1"), CallableOracle(lambda o, a: np.ones(len(o))), eps=EPS, seed=0)
    env.reset(seed=0)
    with pytest.raises(InvalidArgumentError) as info:
        env.step(5)
    assert info.value.arg == "action" and "Discrete(2)" in str(info.value)


# --------------------------------------------------------------------------- RAD-PPO reads info only


class _Walk(gym.Env[np.ndarray, int]):
    """A 2-D random walk paying 1 per step, ending (terminated) after 40 steps."""

    observation_space = spaces.Box(-10.0, 10.0, (2,), np.float32)
    action_space = spaces.Discrete(2)

    def reset(self, *, seed=None, options=None):
        super().reset(seed=seed)
        self.t, self.x = 0, np.zeros(2, dtype=np.float32)
        return self.x.copy(), {}

    def step(self, action):
        self.t += 1
        self.x = np.clip(self.x + (0.1 if int(action) else -0.1), -10, 10).astype(np.float32)
        return self.x.copy(), 1.0, self.t >= 40, False, {}


class _KnownRegret(gym.Wrapper):
    """Writes a known regret (0.01 per step so far) and env reward 2 into ``info``; returns reward 1."""

    def __init__(self, env: gym.Env) -> None:
        super().__init__(env)
        self.count = 0

    def step(self, action):
        obs, reward, term, trunc, info = self.env.step(action)
        self.count += 1
        info = dict(info, **{CCER_REGRET: 0.01 * self.count, ENV_REWARD: 2.0})
        return obs, reward, term, trunc, info


class _InfoLog(BaseCallback):
    def __init__(self) -> None:
        super().__init__()
        self.regrets: list[list[float]] = []

    def _on_step(self) -> bool:
        self.regrets.append([float(info[CCER_REGRET]) for info in self.locals["infos"]])
        return True


SMALL = dict(n_steps=64, batch_size=32, n_epochs=1, seed=0, policy_kwargs=dict(net_arch=[16]))


def test_rad_ppo_stores_the_regret_and_the_env_reward_from_info() -> None:
    model = RadPPO("MlpPolicy", _KnownRegret(_Walk()), **SMALL).learn(64)
    buf = model.rollout_buffer
    np.testing.assert_array_equal(buf.regrets[:, 0], (0.01 * np.arange(1, 65)).astype(np.float32))
    np.testing.assert_array_equal(buf.rewards[:, 0], 2.0)  # info's env reward, not the returned 1


def test_rad_ppo_qproxy_regret_arrives_through_info() -> None:
    log = _InfoLog()
    model = RadPPO("MlpPolicy", _Walk(), regret_source="qproxy", **SMALL)
    assert isinstance(model.get_env(), QProxyRegret) and find_qproxy_env(model.get_env()) is not None
    model.learn(64, callback=log)
    seen = np.asarray(log.regrets, dtype=np.float32)  # what the wrapper wrote into info, per step
    assert seen.shape == (64, 1) and np.all(seen >= 0)
    np.testing.assert_array_equal(model.rollout_buffer.regrets, seen)
    proxy = model.qproxy
    assert proxy.n_updates == proxy.epochs * -(-64 // proxy.batch_size)  # fitted once, on the rollout's 64 transitions


# --------------------------------------------------------------------------- the argmin flag


class _MyArgminPolicy(DQNPolicy):
    """A user's own argmin policy: nothing in its name says so, only the flag."""

    argmin_policy = True

    def _predict(self, obs, deterministic=True):
        return self.q_net(obs).argmin(dim=1).reshape(-1)


def test_victims_read_the_argmin_flag_not_a_class_name() -> None:
    oracle = CallableOracle(lambda o, a: 1.0 - np.abs(o[:, 2]))
    drn = RadDRN("MlpPolicy", RadDRN.wrap(gym.make("CartPole-v1"), oracle, EPS, seed=0), buffer_size=100, seed=0)
    dqn = DQN("MlpPolicy", "CartPole-v1", buffer_size=100, seed=0)
    mine = DQN(_MyArgminPolicy, "CartPole-v1", buffer_size=100, seed=0)
    assert type(drn.policy).argmin_policy is True and is_argmin_policy(drn.policy)
    assert not is_argmin_policy(dqn.policy)
    z = th.zeros((3, 4))
    for model, minimise in ((drn, True), (dqn, False), (mine, True)):
        victim = from_sb3(model)
        assert victim.minimise is minimise
        q = model.policy.q_net(z)
        assert th.equal(victim.scores(z), -q if minimise else q)


def test_victims_module_does_not_import_the_agents_layer() -> None:
    code = textwrap.dedent(
        """
        import sys
        import gymnasium as gym
        from stable_baselines3 import DQN
        from rad_wrappers.victims import from_sb3
        from_sb3(DQN("MlpPolicy", gym.make("CartPole-v1"), buffer_size=100))
        print(sorted(m for m in sys.modules if m.startswith("rad_wrappers.sb3")))
        """
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=300, check=True)
    assert out.stdout.strip().splitlines()[-1] == "[]"


# --------------------------------------------------------------------------- SB3 errors


@pytest.mark.parametrize("env", ["Pendulum-v1", "env"])
def test_rad_drn_on_continuous_actions_names_the_space_and_rad_ppo(env: str) -> None:
    arg = gym.make("Pendulum-v1") if env == "env" else env
    with pytest.raises(SpaceNotSupportedError) as info:
        RadDRN("MlpPolicy", arg, require_regret_env=False)
    assert info.value.arg == "env"
    assert "Box" in str(info.value) and "RadPPO" in str(info.value)


@pytest.fixture(scope="module")
def zips(tmp_path_factory: pytest.TempPathFactory) -> dict[str, str]:
    folder = tmp_path_factory.mktemp("zips")
    oracle = CallableOracle(lambda o, a: 1.0 - np.abs(o[:, 2]))
    models = {
        "ppo": PPO("MlpPolicy", "CartPole-v1", n_steps=64, seed=0),
        "dqn": DQN("MlpPolicy", "CartPole-v1", buffer_size=100, seed=0),
        "rad-drn": RadDRN("MlpPolicy", RadDRN.wrap(gym.make("CartPole-v1"), oracle, EPS, seed=0), buffer_size=100, seed=0),
        "rad-ppo": RadPPO("MlpPolicy", RadPPO.wrap(gym.make("CartPole-v1"), oracle, EPS, seed=0), n_steps=64, seed=0),
    }
    paths = {}
    for name, model in models.items():
        paths[name] = str(folder / f"{name}.zip")
        model.save(paths[name])
    with open(paths["rad-ppo"], "rb") as f:
        blob = f.read()
    paths["truncated"] = str(folder / "truncated.zip")
    with open(paths["truncated"], "wb") as f:
        f.write(blob[: len(blob) // 2])
    damaged = bytearray(blob)
    middle = len(damaged) // 3
    damaged[middle : middle + 64] = bytes(64)  # zeroed bytes inside a member: its checksum fails
    paths["damaged"] = str(folder / "damaged.zip")
    with open(paths["damaged"], "wb") as f:
        f.write(bytes(damaged))
    return paths


@pytest.mark.parametrize(
    ("cls", "which", "holds"),
    [
        (RadDRN, "ppo", "PPO"), (RadDRN, "rad-ppo", "RadPPO"), (RadDRN, "dqn", "DQN"), (RadPPO, "ppo", "PPO"),
        (RadPPO, "rad-drn", "RadDRN"), (RadDRNUtility, "ppo", "PPO"),
    ],  # fmt: skip
)
def test_loading_another_algorithms_zip_names_the_path_and_what_it_holds(zips, cls, which: str, holds: str) -> None:
    with pytest.raises(InvalidArgumentError) as info:
        cls.load(zips[which])
    message = str(info.value)
    assert info.value.arg == "path" and zips[which] in message and f"holds a {holds} model" in message


@pytest.mark.parametrize("which", ["truncated", "damaged"])
def test_loading_a_damaged_zip_says_so(zips, which: str) -> None:
    for cls in (RadPPO, RadDRN, RadDRNUtility):
        with pytest.raises(InvalidArgumentError) as info:
            cls.load(zips[which])
        assert info.value.arg == "path" and zips[which] in str(info.value) and "damaged" in str(info.value)


def test_loading_a_missing_file_names_it_and_intact_zips_still_load(zips, tmp_path) -> None:
    missing = str(tmp_path / "nothing-here")
    with pytest.raises(InvalidArgumentError, match="no model file") as info:
        RadPPO.load(missing)
    assert missing in str(info.value)
    assert isinstance(RadPPO.load(zips["rad-ppo"]), RadPPO)
    assert isinstance(RadDRN.load(zips["rad-drn"][: -len(".zip")]), RadDRN)  # SB3's optional suffix
    with open(zips["rad-drn"], "rb") as f:  # a file object (RadDRNUtility.load passes one)
        assert isinstance(RadDRN.load(f), RadDRN)


# --------------------------------------------------------------------------- no hidden import failures


def test_algorithms_raises_when_one_of_our_modules_is_broken(monkeypatch: pytest.MonkeyPatch) -> None:
    from rad_wrappers.harness import registry

    assert {"rad-drn", "rad-ppo", "dqn"} <= set(registry.algorithms())
    monkeypatch.setitem(sys.modules, "rad_wrappers.sb3.drn", None)  # importing it now raises ImportError
    with pytest.raises(ImportError):
        registry.algorithms()


def test_algorithms_drops_only_a_missing_third_party_package(monkeypatch: pytest.MonkeyPatch) -> None:
    from rad_wrappers.harness import registry

    ghost = registry.AlgoSpec("ghost", "no_such_thirdparty_package_rad", "Ghost", discrete=True, continuous=False)
    monkeypatch.setitem(registry.SPECS, "ghost", ghost)
    with pytest.warns(UserWarning, match="--algo ghost is unavailable: no_such_thirdparty_package_rad"):
        found = registry.algorithms()
    assert "ghost" not in found and {"rad-drn", "rad-ppo", "ppo"} <= set(found)

