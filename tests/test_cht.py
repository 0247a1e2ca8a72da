"""RAD-CHT (rad_wrappers.sb3.cht, rad cht): the Poisson level weights, LevelRegret, the resumable driver."""

from __future__ import annotations

import csv
import io
import math
import pathlib

import gymnasium as gym
import numpy as np
import pytest
import torch as th
from stable_baselines3.common.callbacks import BaseCallback

import rad_wrappers.envs as E
from rad_wrappers import _core, error
from rad_wrappers.attacks import PolicyAttack, RandomAttack
from rad_wrappers.cht import main as cht_main
from rad_wrappers.evaluate import load_model
from rad_wrappers.oracles import CallableOracle
from rad_wrappers.sb3 import CHT, LevelRegret, level_weights
from rad_wrappers.sb3.cht import format_table

th.set_num_threads(1)
EPS = 0.75  # RiskyPath's design radius: a ball around a fast-lane cell reaches the ditch
# Tiny budgets: enough that every piece really trains (learning starts at 100 steps).
DRN = ["kwargs.learning_starts=100", "kwargs.buffer_size=2000", "kwargs.target_update_interval=100"]
ADV = ["kwargs.learning_starts=100", "kwargs.buffer_size=2000"]
RUN = dict(agent="rad-drn", levels=3, agent_timesteps=800, adversary_timesteps=500, episodes=4, seed=3,
           agent_overrides=DRN, adversary_overrides=ADV)  # fmt: skip


def _road() -> gym.Env:
    return gym.make(E.RISKY_PATH_ID)


# -- the Poisson level weights ---------------------------------------------------------


def test_level_weights_match_the_closed_form() -> None:
    for k in range(1, 11):
        lam = k - 1
        terms = np.array([lam**i * math.exp(-lam) / math.factorial(i) for i in range(k)])
        np.testing.assert_allclose(level_weights(k), terms / terms.sum(), rtol=1e-12, atol=1e-15)
    np.testing.assert_allclose(level_weights(1), [1.0])
    np.testing.assert_allclose(level_weights(2), [0.5, 0.5])
    np.testing.assert_allclose(level_weights(3), [0.2, 0.4, 0.4])
    np.testing.assert_allclose(level_weights(4), [0.077, 0.231, 0.346, 0.346], atol=5e-4)
    big = level_weights(int(_core.MAX_LEVELS))
    assert np.all(np.isfinite(big)) and abs(big.sum() - 1.0) < 1e-9


@pytest.mark.parametrize("k", [0, -2, int(_core.MAX_LEVELS) + 1, True, 2.5, "3"])
def test_level_weights_reject_bad_k(k) -> None:
    with pytest.raises(error.InvalidArgumentError) as info:
        level_weights(k)
    assert info.value.arg == "k"


def _chi2_sf_df3(x: float) -> float:
    """The chi-square survival function with 3 degrees of freedom (closed form)."""
    return math.erfc(math.sqrt(x / 2)) + math.sqrt(2 * x / math.pi) * math.exp(-x / 2)


def test_per_episode_draws_match_the_weights() -> None:
    weights = level_weights(4)
    env = LevelRegret(_road(), [None] * 4, weights, oracle=CallableOracle(_road().unwrapped.reward_of, exact=True), eps=EPS, seed=11)
    env.reset(seed=0)
    n = 4000
    counts = np.zeros(4)
    for _ in range(n):  # unseeded resets: the episode draws of one training run
        _, info = env.reset()
        counts[info["adversary_level"]] += 1

    def p_value(w: np.ndarray) -> float:
        expected = n * w
        return _chi2_sf_df3(float(((counts - expected) ** 2 / expected).sum()))

    assert p_value(weights) > 1e-3, counts
    # The control: the same draws are told apart from nearby wrong weights.
    assert p_value(np.full(4, 0.25)) < 1e-6
    assert p_value(np.array([0.1, 0.25, 0.33, 0.32])) < 1e-3
    # A seeded reset replays its draw.
    a = [env.reset(seed=s)[1]["adversary_level"] for s in range(30)]
    assert a == [env.reset(seed=s)[1]["adversary_level"] for s in range(30)]


def test_one_adversary_perturbs_a_whole_episode() -> None:
    """The level is drawn at reset and kept for every step; the perturbations are that level's
    (the levels here differ in radius, so a step's perturbation size tells which one acted)."""
    radii = [0.0, 0.05, 0.3]
    attacks = [RandomAttack(r, seed=i) for i, r in enumerate(radii)]
    env = LevelRegret(_road(), attacks, [1 / 3] * 3, oracle=CallableOracle(_road().unwrapped.reward_of, exact=True), eps=EPS, seed=3)
    levels_seen = set()
    for episode in range(30):
        obs, info = env.reset(seed=episode)
        level, done, steps = info["adversary_level"], False, 0
        levels_seen.add(level)
        while not done and steps < 50:
            assert np.abs(obs - info["true_obs"]).max() <= radii[level] + 1e-9
            obs, _, terminated, truncated, info = env.step(env.action_space.sample())
            assert info["adversary_level"] == level
            done, steps = terminated or truncated, steps + 1
    assert levels_seen == {0, 1, 2}


# -- LevelRegret -------------------------------------------------------------------------


def test_regret_is_the_reward_of_the_perturbed_minus_the_true_state() -> None:
    road = _road()
    reward_of = road.unwrapped.reward_of
    env = LevelRegret(road, [None], oracle=CallableOracle(reward_of, exact=True), eps=EPS, seed=0)
    info_env = LevelRegret(_road(), [None], oracle=CallableOracle(reward_of, exact=True), eps=EPS, output="info", seed=0)
    rng = np.random.default_rng(0)
    regrets = []
    for episode in range(30):
        z, info = env.reset(seed=episode)
        z2, info2 = info_env.reset(seed=episode)
        assert np.array_equal(z, z2)
        done = False
        while not done:
            s = info["true_obs"]
            assert np.abs(z - s).max() <= EPS + 1e-6 and road.observation_space.contains(z)
            a = int(rng.integers(3))
            by_hand = float(reward_of(z[None], [a])[0] - reward_of(s[None], [a])[0])
            true_reward = float(reward_of(s[None], [a])[0])
            z, regret, terminated, truncated, info = env.step(a)
            z2, reward2, *_, info2 = info_env.step(a)
            assert regret == info["ccer_regret"] == pytest.approx(by_hand, abs=1e-12)
            assert info["env_reward"] == pytest.approx(true_reward)  # the exact oracle: R(s, a) is the env's reward
            assert reward2 == info2["env_reward"] == info["env_reward"] and info2["ccer_regret"] == regret
            regrets.append(regret)
            done = terminated or truncated
    regrets_arr = np.asarray(regrets)
    assert (regrets_arr != 0).mean() > 0.1 and regrets_arr.min() < 0 < regrets_arr.max()


def test_level_regret_rejects_bad_arguments() -> None:
    oracle = CallableOracle(_road().unwrapped.reward_of, exact=True)
    cases = [
        (dict(adversaries=[]), error.InvalidArgumentError, "adversaries"),
        (dict(adversaries=[None]), error.InvalidArgumentError, "eps"),  # random level without eps
        (dict(adversaries=[None, None], weights=[1.0], eps=EPS), error.ShapeError, "weights"),
        (dict(adversaries=[None, None], weights=[1.0, -1.0], eps=EPS), error.InvalidArgumentError, "weights"),
        (dict(adversaries=[None], eps=EPS, output="utility"), error.UnknownChoiceError, "output"),
        (dict(adversaries=[42], eps=EPS), error.InvalidArgumentError, "adversaries"),
        (dict(adversaries=[None], eps=EPS, oracle="exact"), error.UnknownChoiceError, "oracle"),
    ]
    for kwargs, cls, arg in cases:
        with pytest.raises(cls) as info:
            LevelRegret(_road(), **{"oracle": oracle, **kwargs})
        assert info.value.arg == arg, kwargs
    with pytest.raises(gym.error.ResetNeeded):
        LevelRegret(_road(), [None], oracle=oracle, eps=EPS).step(1)


# -- the driver --------------------------------------------------------------------------


class _Kill(BaseCallback):
    """Raises once the CHT run is ``at`` a piece and ``after`` steps into it (a killed process)."""

    def __init__(self, at: tuple[str, int], after: int) -> None:
        super().__init__()
        self.at, self.after = at, after
        self.cht: CHT | None = None

    def _on_step(self) -> bool:
        if self.cht is not None and self.cht.piece == self.at and self.num_timesteps >= self.after:
            raise KeyboardInterrupt("killed during level 2")
        return True


def _params(path: pathlib.Path, algo: str) -> list[np.ndarray]:
    model = load_model(str(path), algo)
    return [p.detach().cpu().numpy().copy() for p in model.policy.parameters()]


@pytest.fixture(scope="module")
def full_run(tmp_path_factory: pytest.TempPathFactory) -> tuple[pathlib.Path, dict]:
    out = tmp_path_factory.mktemp("cht") / "full"
    return out, CHT(E.RISKY_PATH_ID, out=out, **RUN).run()


@pytest.mark.slow
def test_three_levels_end_to_end_and_artifacts(full_run) -> None:
    out, summary = full_run
    n = RUN["levels"] + 1
    assert summary["trained"] == [f"{p}_{k}" for k in range(1, n) for p in ("agent", "adversary")]
    assert summary["config"]["eps"] == EPS and summary["config"]["kind"] == "neighbourhood"
    for k in range(1, n):
        assert (out / f"level_{k}" / "agent.zip").is_file()
        assert (out / f"level_{k}" / "adversary" / "final.zip").is_file() and (out / f"level_{k}" / "adversary" / "adversary.json").is_file()
    rows = list(csv.DictReader(io.StringIO((out / "crossplay.csv").read_text())))
    assert len(rows) == n * n and {(int(r["agent_level"]), int(r["adversary_level"])) for r in rows} == {(i, j) for i in range(n) for j in range(n)}
    table = np.array([[float(r["return_mean"]), float(r["return_std"])] for r in rows]).reshape(n, n, 2)
    assert np.all(np.isfinite(table)) and np.all(table[:, :, 1] >= 0)
    got = [[(c["mean"], c["std"]) for c in row] for row in summary["crossplay"]]
    np.testing.assert_allclose(np.array(got), table)
    # The random agent ignores what it sees: with the same episode seeds, its row is one number.
    assert np.all(table[0, :, 0] == table[0, 0, 0])
    md = (out / "crossplay.md").read_text()
    assert md == format_table(table, CHT(E.RISKY_PATH_ID, out=out, **RUN).config)
    assert md.count("\n| L") == n and "| agent \\ adversary | A0 | A1 | A2 | A3 |" in md
    assert (out / "crossplay.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


@pytest.mark.slow
def test_a_run_killed_in_level_2_resumes_to_the_same_results(full_run, tmp_path: pathlib.Path) -> None:
    ref, _ = full_run
    out = tmp_path / "killed"
    kill = _Kill(("agent", 2), after=300)
    cht = CHT(E.RISKY_PATH_ID, out=out, callbacks=[kill], **RUN)
    kill.cht = cht
    with pytest.raises(KeyboardInterrupt):
        cht.run()
    assert not (out / "level_2" / "agent.zip").exists() and not (out / "crossplay.csv").exists()
    kept = {p: p.stat().st_mtime_ns for p in (out / "level_1").rglob("*.zip")}
    assert len(kept) == 2
    summary = CHT(E.RISKY_PATH_ID, out=out, **RUN).run()
    assert summary["trained"] == ["agent_2", "adversary_2", "agent_3", "adversary_3"]  # nothing finished retrained
    assert {p: p.stat().st_mtime_ns for p in kept} == kept
    assert (out / "crossplay.csv").read_text() == (ref / "crossplay.csv").read_text()
    for k in range(1, RUN["levels"] + 1):
        for name, algo in (("agent.zip", "rad-drn"), ("adversary/final.zip", "dqn")):
            for a, b in zip(_params(out / f"level_{k}" / name, algo), _params(ref / f"level_{k}" / name, algo), strict=True):
                assert np.array_equal(a, b), (k, name)
    # A finished run run again trains nothing and rewrites the same table.
    assert CHT(E.RISKY_PATH_ID, out=out, **RUN).run()["trained"] == []
    assert (out / "crossplay.csv").read_text() == (ref / "crossplay.csv").read_text()


def test_a_different_config_for_the_same_out_is_refused(full_run) -> None:
    out, _ = full_run
    with pytest.raises(error.InvalidArgumentError, match="--episodes") as info:
        CHT(E.RISKY_PATH_ID, out=out, **{**RUN, "episodes": 5}).run()
    assert info.value.arg == "episodes"
    with pytest.raises(error.InvalidArgumentError, match="--eps"):
        CHT(E.RISKY_PATH_ID, out=out, **{**RUN, "eps": 0.5}).run()


def test_driver_rejects_bad_arguments(tmp_path: pathlib.Path) -> None:
    cases = [
        (dict(agent="dqn"), error.UnknownChoiceError, "agent"),
        (dict(levels=0), error.InvalidArgumentError, "levels"),
        (dict(adversary_kind="director"), error.UnknownChoiceError, "kind"),
        (dict(eps=-1.0), error.InvalidArgumentError, "eps"),
        (dict(episodes=0), error.InvalidArgumentError, "episodes"),
    ]
    for kwargs, cls, arg in cases:
        with pytest.raises(cls) as info:
            CHT(E.RISKY_PATH_ID, out=tmp_path, **kwargs)
        assert info.value.arg == arg, kwargs
    with pytest.raises(error.SpaceNotSupportedError) as info:
        CHT("Pendulum-v1", agent="rad-drn", out=tmp_path)
    assert info.value.arg == "agent"


@pytest.mark.slow
def test_cli_trains_rad_ppo_and_resumes(tmp_path: pathlib.Path, capsys: pytest.CaptureFixture[str]) -> None:
    out = tmp_path / "ppo"
    argv = ["--env", E.RISKY_PATH_ID, "--agent", "rad-ppo", "--levels", "1", "--out", str(out), "--agent-timesteps", "128",
            "--adversary-timesteps", "128", "--episodes", "2", "--seed", "1", "--no-progress",
            "--set", "n_envs=1", "--set", "kwargs.n_steps=64", "--set", "kwargs.batch_size=32", "--set", "kwargs.n_epochs=1",
            "--adversary-set", "n_envs=1", "--adversary-set", "kwargs.n_steps=64", "--adversary-set", "kwargs.batch_size=32"]  # fmt: skip
    cht_main(argv)
    printed = capsys.readouterr().out
    assert "| agent \\ adversary | A0 | A1 |" in printed and '"final_agent"' in printed
    adversary = _policy_attack(out / "level_1" / "adversary" / "final.zip")
    assert adversary.kind == "continuous"
    cht_main(argv)  # resumes a finished run: trains nothing
    assert '"trained": []' in capsys.readouterr().out
    with pytest.raises(SystemExit) as exit_info:
        cht_main([*argv, "--episodes", "3"])
    assert exit_info.value.code == 2 and "--episodes" in capsys.readouterr().err
    with pytest.raises(SystemExit) as exit_info:  # a broken adversary override names --adversary-set, not --set
        cht_main([*argv[:-6], "--adversary-set", "kwargs"])
    err = capsys.readouterr().err
    assert exit_info.value.code == 2 and "--adversary-set" in err and " --set" not in err


def _policy_attack(path: pathlib.Path) -> PolicyAttack:
    return PolicyAttack.load(path)
