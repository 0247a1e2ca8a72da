"""CCERReward and VectorCCERReward against closed-form regrets on LinearRewardEnv."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest

import rad_wrappers as rw
from rad_wrappers import error
from rad_wrappers.seeding import RandomActions
from testing_env import LinearRewardEnv


def _exact(env: LinearRewardEnv) -> rw.oracles.CallableOracle:
    return rw.oracles.CallableOracle(env.reward_of, exact=True)


def test_regret_matches_closed_form_with_corner_sampling() -> None:
    # 1-D linear reward: min over the L∞ ball is w·z − eps·|w|, reached at a corner.
    base = LinearRewardEnv(w=(2.0,), c=(0.0, 0.5))
    env = rw.CCERReward(base, _exact(base), eps=0.1, k=10, mode="sign", seed=0)
    obs, _ = env.reset(seed=1)
    for t in range(30):
        a = t % 2
        obs, regret, _, _, info = env.step(a)
        assert regret == pytest.approx(0.2, abs=1e-6)
        assert info["ccer_regret"] == regret
        assert info["neighbour_reward_min"] == pytest.approx(info["env_reward"] - 0.2, abs=1e-6)


def test_uniform_regret_is_bounded_by_the_worst_case() -> None:
    w = np.array([1.0, -0.5, 0.25])
    base = LinearRewardEnv(w=w)
    env = rw.CCERReward(base, _exact(base), eps=0.05, k=10, seed=0)
    env.reset(seed=0)
    worst = 0.05 * np.abs(w).sum()
    regrets = [env.step(1)[1] for _ in range(40)]
    assert all(0 <= r <= worst + 1e-9 for r in regrets)
    assert np.mean(regrets) > 0.3 * worst  # uniform samples get near the worst corner


def test_utility_output_and_reward_source_oracle() -> None:
    base = LinearRewardEnv(w=(1.0,))
    env = rw.CCERReward(base, _exact(base), eps=0.1, mode="sign", output="utility", beta=2.0, seed=0)
    env.reset(seed=0)
    _, utility, _, _, info = env.step(0)
    assert utility == pytest.approx(info["env_reward"] - 2.0 * info["ccer_regret"])
    # The oracle's R(z, a) with an oracle biased by +1: the regret stays the true spread.
    biased = rw.oracles.CallableOracle(lambda o, a: base.reward_of(o, a) + 1.0)
    env = rw.CCERReward(LinearRewardEnv(w=(1.0,)), biased, eps=0.1, mode="sign", reward_source="oracle", seed=0)
    env.reset(seed=0)
    assert env.step(0)[1] == pytest.approx(0.1, abs=1e-6)


def test_regret_never_negative_when_the_oracle_overestimates() -> None:
    # An oracle biased upward would give a negative env-reward-based regret; z ∈ N(z) caps it at 0.
    base = LinearRewardEnv(w=(1.0,))
    biased = rw.oracles.CallableOracle(lambda o, a: base.reward_of(o, a) + 5.0)
    env = rw.CCERReward(base, biased, eps=0.1, seed=0, reward_source="env")
    env.reset(seed=0)
    _, regret, _, _, info = env.step(0)
    assert regret == 0.0 and info["neighbour_reward_min"] == info["env_reward"]


def test_seeded_reset_replays_the_same_regrets() -> None:
    # With a linear reward and no clipping (|z| <= 0.9, eps 0.1 inside [-1, 1]) the regret is
    # max_s w·(z − s): a function of the neighbourhood offsets alone, so it shows the sampler's stream.
    def wrapper(seed: int) -> rw.CCERReward:
        base = LinearRewardEnv(w=(1.0, 1.0))
        return rw.CCERReward(base, _exact(base), eps=0.1, seed=seed)

    def episode(env: rw.CCERReward, reset_seed: int | None) -> list[float]:
        env.reset(seed=reset_seed)
        return [env.step(1)[1] for _ in range(10)]

    def run(seed: int = 5, resets: tuple[int, ...] = (0, 1)) -> list[float]:
        env = wrapper(seed)
        return [r for ep in resets for r in episode(env, ep)]

    first = run()
    assert first == run()
    assert len(set(first)) == len(first)  # the regrets vary from step to step: they are drawn
    # Controls: another reset seed, or another wrapper seed, draws other neighbours.
    assert not np.allclose(first, run(resets=(2, 3)))
    assert not np.allclose(first, run(seed=6))
    # reset(seed=0) restarts the stream: after other draws it gives episode 0's regrets again ...
    env = wrapper(5)
    again = episode(env, 0)
    assert again == first[:10]
    episode(env, 1)
    episode(env, 7)
    assert episode(env, 0) == again
    # ... while an unseeded reset continues the stream instead of restarting it.
    assert not np.allclose(episode(env, None), again)


def test_learned_oracle_receives_the_transitions() -> None:
    seen: list[int] = []

    class Counting(rw.oracles.RewardOracle):
        def rewards(self, observations, actions):  # type: ignore[no-untyped-def]
            return np.zeros(len(observations))

        def update(self, observations, actions, rewards):  # type: ignore[no-untyped-def]
            seen.append(len(observations))

    env = rw.CCERReward(LinearRewardEnv(), Counting(), eps=0.1, seed=0)
    env.reset(seed=0)
    env.step(0)
    env.update_oracle = False
    env.step(0)
    assert seen == [1]


def test_bad_oracle_output_and_arguments() -> None:
    base = LinearRewardEnv()
    wrong_shape = rw.CCERReward(base, lambda o, a: np.zeros((len(o), 2)), eps=0.1, seed=0)
    wrong_shape.reset(seed=0)
    with pytest.raises(error.OracleError, match="shape"):
        wrong_shape.step(0)
    nan = rw.CCERReward(LinearRewardEnv(), lambda o, a: np.full(len(o), np.nan), eps=0.1, seed=0)
    nan.reset(seed=0)
    with pytest.raises(error.OracleError, match="non-finite"):
        nan.step(0)
    with pytest.raises(error.UnknownChoiceError, match="output"):
        rw.CCERReward(LinearRewardEnv(), _exact(base), eps=0.1, output="reward")
    with pytest.raises(error.InvalidArgumentError, match="beta"):
        rw.CCERReward(LinearRewardEnv(), _exact(base), eps=0.1, output="utility", beta=float("inf"))
    with pytest.raises(error.OracleError, match="oracle"):
        rw.CCERReward(LinearRewardEnv(), 42, eps=0.1)
    with pytest.raises(error.UnknownChoiceError, match="reward_source"):
        rw.CCERReward(LinearRewardEnv(), _exact(base), eps=0.1, reward_source="model")
    with pytest.raises(error.InvalidArgumentError, match="eps"):
        rw.CCERReward(LinearRewardEnv(), _exact(base), eps=-1.0)
    with pytest.raises(gym.error.ResetNeeded):
        rw.CCERReward(LinearRewardEnv(), _exact(base), eps=0.1).step(0)


def test_vector_version_matches_closed_form_and_handles_autoreset() -> None:
    def make() -> LinearRewardEnv:
        return LinearRewardEnv(w=(1.0,), horizon=5)

    envs = gym.vector.SyncVectorEnv([make, make, make])
    oracle = rw.oracles.CallableOracle(make().reward_of)
    envs = rw.VectorCCERReward(envs, oracle, eps=0.1, k=10, mode="sign", seed=0)
    envs.reset(seed=0)
    for t in range(12):
        _, regret, term, trunc, infos = envs.step(np.ones(3, dtype=np.int64))
        # Steps 0..4 are real; step 5 is the autoreset step (no transition), then again.
        expected = 0.0 if t % 6 == 5 else 0.1
        np.testing.assert_allclose(regret, expected, atol=1e-6)
        np.testing.assert_array_equal(infos["ccer_regret"], regret)
        assert infos["env_reward"].shape == (3,)
    envs.close()


def test_vector_members_draw_from_own_streams_like_single_envs() -> None:
    # Member 0 of the vector wrapper sees the regrets the single wrapper sees for the same seeds.
    def make() -> LinearRewardEnv:
        return LinearRewardEnv(w=(1.0, -1.0), horizon=100)

    def vector_run() -> list[dict[str, np.ndarray]]:
        envs = rw.VectorCCERReward(gym.vector.SyncVectorEnv([make, make]), oracle, eps=0.1, seed=3)
        envs.reset(seed=[10, 11])
        out = []
        for _ in range(5):
            _, regret, _, _, infos = envs.step(np.array([1, 1]))
            out.append({"regret": regret, "min": infos["neighbour_reward_min"], "reward": infos["env_reward"]})
        envs.close()
        return out

    oracle = rw.oracles.CallableOracle(make().reward_of)
    vec = vector_run()
    regrets = np.array([v["regret"] for v in vec])
    assert not np.allclose(regrets[:, 0], regrets[:, 1])  # the members draw from streams of their own
    np.testing.assert_array_equal(regrets, [v["regret"] for v in vector_run()])
    # The single-env wrapper on the same env, wrapper seed and reset seed, fed the same actions.
    single = rw.CCERReward(make(), oracle, eps=0.1, seed=3)
    single.reset(seed=10)
    for t in range(5):
        _, regret, _, _, info = single.step(1)
        assert regret == vec[t]["regret"][0]
        assert info["neighbour_reward_min"] == vec[t]["min"][0]
        assert info["env_reward"] == vec[t]["reward"][0]
    # A single wrapper with another seed draws other neighbours (the equality above is not trivial).
    other = rw.CCERReward(make(), oracle, eps=0.1, seed=4)
    other.reset(seed=10)
    assert not np.allclose([other.step(1)[1] for _ in range(5)], regrets[:, 0])


def test_auto_reward_source_uses_env_reward_only_for_exact_oracles() -> None:
    base = LinearRewardEnv(w=(1.0,))
    exact = rw.CCERReward(base, _exact(base), eps=0.1, seed=0)
    approx = rw.CCERReward(LinearRewardEnv(w=(1.0,)), lambda o, a: base.reward_of(o, a) + 1.0, eps=0.1, mode="sign", seed=0)
    assert exact.signal.reward_source == "env" and approx.signal.reward_source == "oracle"
    approx.reset(seed=0)
    # The +1 bias cancels in the oracle's own difference: the regret is the true spread.
    assert approx.step(0)[1] == pytest.approx(0.1, abs=1e-6)


@pytest.mark.parametrize("env_id", ["Hopper-v5", "highway-fast-v0"])
def test_analytic_oracles_survive_copy_and_pickle(env_id: str) -> None:
    import copy
    import pickle

    if env_id.startswith("highway"):
        import highway_env  # noqa: F401
    env = gym.make(env_id)
    oracle = rw.oracles.for_env(env, prefer="analytic")
    obs, _ = env.reset(seed=0)
    act = np.asarray([RandomActions(env, 0)()])
    want = oracle(np.asarray(obs)[None], act)
    for clone in (copy.deepcopy(oracle), pickle.loads(pickle.dumps(oracle))):
        np.testing.assert_array_equal(clone(np.asarray(obs)[None], act), want)
    env.close()


@pytest.mark.parametrize("env_id", ["Hopper-v5", "highway-fast-v0"])
@pytest.mark.parametrize("source", ["env", "oracle"])
def test_fused_path_gives_the_general_paths_numbers(env_id: str, source: str) -> None:
    if env_id.startswith("highway"):
        import highway_env  # noqa: F401
    env = gym.make(env_id)
    oracle = rw.oracles.for_env(env, prefer="analytic")
    obs, _ = env.reset(seed=0)
    env.action_space.seed(0)
    fused = rw.ccer.RegretSignal(env.observation_space, oracle, 3 / 255, 10, "linf", "uniform", 7, source, False)
    general = rw.ccer.RegretSignal(env.observation_space, oracle, 3 / 255, 10, "linf", "uniform", 7, source, False, fused=False)
    assert fused._fused is not None and general._fused is None
    for _ in range(5):
        a = env.action_space.sample()
        next_obs, r, term, trunc, _ = env.step(a)
        batch = np.asarray(obs)[None]
        one, two = fused.compute(batch, np.asarray(a)[None], np.asarray([r])), general.compute(batch, np.asarray(a)[None], np.asarray([r]))
        for key in one:
            np.testing.assert_allclose(one[key], two[key], rtol=0, atol=1e-12)
        obs = next_obs
        if term or trunc:
            break
    env.close()


@pytest.mark.parametrize("env_id", ["Hopper-v5", "highway-fast-v0"])
def test_single_env_fast_path_matches_the_general_path(env_id: str) -> None:
    if env_id.startswith("highway"):
        import highway_env  # noqa: F401

    def run(fused: bool) -> list[tuple[float, float]]:
        env = rw.CCERReward(gym.make(env_id), "auto", eps=3 / 255, k=10, seed=4)
        if not fused:
            env.signal._fused = None
        env.reset(seed=1)
        env.action_space.seed(1)
        out = []
        for _ in range(8):
            _, r, term, trunc, info = env.step(env.action_space.sample())
            out.append((r, info["neighbour_reward_min"]))
            if term or trunc:
                break
        env.close()
        return out

    np.testing.assert_allclose(run(True), run(False), rtol=0, atol=1e-12)
