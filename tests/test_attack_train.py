"""`rad attack-train`: learned adversaries against trained victims, resume, the scan, `rad eval --adversary`.

Real SB3 trainings on CartPole-v1 and Hopper-v5. The victims are trained once per session
(session-scoped fixtures under ``tmp_path_factory``).
"""

from __future__ import annotations

import json
import pathlib
from typing import Any

import numpy as np
import pytest
import torch
from stable_baselines3 import DQN, PPO
from stable_baselines3.common.callbacks import BaseCallback
from stable_baselines3.common.env_util import make_vec_env

from rad_wrappers import cli
from rad_wrappers.attack_train import AttackTrainConfig, attack_train, infer_victim_algo, load_adversary_recipe
from rad_wrappers.attacks import PolicyAttack
from rad_wrappers.error import InvalidArgumentError
from rad_wrappers.evaluate import evaluate
from testing_env import DRIFT_ID, DriftEnv, drift_controller

torch.set_num_threads(1)

EPS = 0.1  # CartPole: raw observation units (pole angle in rad, velocities)


def _linear(value: float) -> Any:
    return lambda progress: progress * value


@pytest.fixture(scope="session")
def cartpole_victim(tmp_path_factory: pytest.TempPathFactory) -> pathlib.Path:
    """A competent CartPole PPO: RL Zoo's CartPole-v1 PPO hyperparameters (8 envs, n_steps 32, 20 epochs,
    linear lr 1e-3 and clip 0.2). 30 000 steps reach 500 on seeds 0, 1 and 2 (20 000 and 25 000 did not
    on every seed); about 10 s on one core."""
    path = tmp_path_factory.mktemp("victims") / "cartpole_ppo.zip"
    venv = make_vec_env("CartPole-v1", n_envs=8, seed=0)
    model = PPO("MlpPolicy", venv, n_steps=32, batch_size=256, gae_lambda=0.8, gamma=0.98, n_epochs=20, ent_coef=0.0,
                learning_rate=_linear(1e-3), clip_range=_linear(0.2), policy_kwargs={"net_arch": [64, 64]}, seed=0, device="cpu")  # fmt: skip
    model.learn(30_000)
    model.save(path)
    return path


def _cfg(victim: pathlib.Path, out: pathlib.Path, steps: int, env: str = "CartPole-v1", kind: str = "neighbourhood", eps: float | None = EPS,
         overrides: list[str] | None = None, **kw: Any) -> AttackTrainConfig:  # fmt: skip
    recipe = load_adversary_recipe(env, kind, kw.pop("algo", None), overrides=overrides)
    return AttackTrainConfig(victim=str(victim), env=env, kind=kind, eps=eps, timesteps=steps, seed=kw.pop("seed", 0), out=str(out), recipe=recipe, **kw)


def _returns(result: Any) -> list[float]:
    return [row["return"] for row in result.rows]


# -- the two tests ------------------------------------------------------------


@pytest.mark.slow
def test_neighbourhood_adversary_beats_random_noise_on_cartpole(cartpole_victim: pathlib.Path, tmp_path: pathlib.Path) -> None:
    victim = PPO.load(cartpole_victim, device="cpu")
    clean = evaluate(victim, "CartPole-v1", attack="none", episodes=10, seed=0)
    assert clean.summary["return_mean"] >= 400  # the victim is competent
    noise = evaluate(victim, "CartPole-v1", attack="random", eps=EPS, episodes=10, seed=0, t_adv=1)
    # The recipe's own budget, 10 000 steps: at 5 000 this DQN had not yet found the victim's failure on a
    # fresh machine of 2026-12-25 (torch 2.16, SB3 2.9.2: every attacked episode 500, and so were its last
    # training episodes), where 10 000 took every episode to 51-69.
    summary = attack_train(_cfg(cartpole_victim, tmp_path / "adv", 10_000, overrides=["kwargs.learning_rate=5e-3"]), progress=False)
    assert summary["timesteps"] == 10_000
    attack = PolicyAttack.load(tmp_path / "adv" / "final.zip", seed=0)
    assert attack.kind == "neighbourhood" and float(attack.eps.max()) == pytest.approx(EPS)
    learned = evaluate(victim, "CartPole-v1", attack="policy", adversary=attack, episodes=10, seed=0, t_adv=1)
    # Measured: clean 500, random noise 500 on every episode, the adversary ~100 (on another machine,
    # with the same seeds and versions, 267.6 against 499.0: a seeded DQN run is chaotic, so its exact
    # strength is no fixed number; the ground-truth test below measures it against the optimum).
    # Every attacked episode must end below every noisy one, and the mean below by more than three
    # standard errors of the difference (the margin comes from the two runs' spread).
    attacked, noisy = np.array(_returns(learned)), np.array(_returns(noise))
    assert attacked.max() < noisy.min()
    standard_error = np.sqrt(attacked.var(ddof=1) / len(attacked) + noisy.var(ddof=1) / len(noisy))
    assert attacked.mean() < noisy.mean() - max(3 * standard_error, 0.25 * noisy.mean()), (attacked.mean(), noisy.mean(), standard_error)


def _drift_optimal_returns(eps: float, seed: int, episodes: int) -> np.ndarray:
    """The returns of the optimal attack on DriftEnv (``δ = −eps·sign(x)``) over ``rad eval``'s episode seeds."""
    env, returns = DriftEnv(), []
    for i in range(episodes):
        obs, _ = env.reset(seed=seed + i)
        total, done = 0.0, False
        while not done:
            seen = obs - eps * np.sign(obs)
            obs, reward, terminated, truncated, _ = env.step(-seen)  # the victim a = −z on what it sees
            total += reward
            done = terminated or truncated
        returns.append(total)
    return np.array(returns)


@pytest.mark.slow
@pytest.mark.parametrize(
    ("kind", "steps", "overrides"),
    [("continuous", 8192, ["kwargs.n_steps=512"]), ("neighbourhood", 5000, ["kwargs.learning_rate=5e-3"])],
)
def test_learned_adversary_beats_random_noise_and_nears_the_known_optimum(kind: str, steps: int, overrides: list[str], tmp_path: pathlib.Path) -> None:
    """SA-PPO's continuous adversary (PPO) and the paper's neighbourhood adversary (a DQN choosing among
    k sign-mode neighbours, which in one dimension include both corners ±eps) against a victim whose
    worst case is known in closed form
    (tests/testing_env.DriftEnv: the controller ``a = −z`` holds a point at 0; the optimal attack
    ``δ = −eps·sign(x)`` drives ``|x|`` to eps, uniform noise in the ball keeps it near eps/4).

    No trained victim and no chaotic physics: the victim is exact, the optimum is simulated on
    ``rad eval``'s own episode seeds, and the adversary must close most of the gap between noise and
    the optimum on every one of two training seeds. Measured (~25 s per adversary on a loaded core):
    clean −0.05, noise −5.7 on each of three noise seeds (no episode below −6.5), optimum −19.85;
    continuous, 8192 steps, seeds 0 / 1: −19.15 / −19.38 (no episode above −18.1); neighbourhood,
    5000 steps, seed 0: −19.85 (the optimum).

    It replaces a Hopper-v5 test (a seeded PPO victim trained 40 960 steps, then an adversary), whose
    outcome was a single chaotic training run: it broke on MuJoCo 4.1, and with the pinned 4.0.1 on
    another machine the same seeded run gave a victim of 408 instead of the measured 1640, which the
    adversary did not hurt more than noise (400 against 405).
    The Hopper pipeline (MuJoCo recipe, checkpoints, replay through ``rad eval``) is tested below.
    """
    eps, episodes = 0.2, 10
    victim_path = tmp_path / "drift_victim.zip"
    victim = drift_controller(victim_path)
    clean = _returns(evaluate(victim, DRIFT_ID, attack="none", episodes=episodes, seed=0))
    assert min(clean) > -0.2  # the victim holds the point at 0
    noise_runs = []
    for s in range(3):
        result = evaluate(victim, DRIFT_ID, attack="random", eps=eps, episodes=episodes, seed=s)
        noise_runs.append(_returns(result))
    noise = np.concatenate(noise_runs)
    optimal = _drift_optimal_returns(eps, 0, episodes)
    # The ground truth itself: the optimum lies far below noise, and noise far below clean.
    assert optimal.max() < 2 * noise.min() and noise.max() < min(clean) - 3.0
    gap = noise.mean() - optimal.mean()
    for seed in (0, 1):
        out = tmp_path / f"adv{seed}"
        cfg = _cfg(victim_path, out, steps, env=DRIFT_ID, kind=kind, eps=eps, overrides=overrides, seed=seed)
        summary = attack_train(cfg, progress=False)
        assert summary["timesteps"] == steps and summary["algo"] == ("ppo" if kind == "continuous" else "dqn")
        result = evaluate(victim, DRIFT_ID, attack="policy", adversary=str(out / "final.zip"), episodes=episodes, seed=0)
        learned = np.array(_returns(result))
        print(f"DriftEnv eps {eps}: clean {np.mean(clean):.2f}, noise {noise.mean():.2f}, {kind} adversary seed {seed} "
              f"{learned.mean():.2f}, optimum {optimal.mean():.2f}")  # fmt: skip
        assert result.summary["attacks"] == result.summary["steps"] and 0 < result.summary["norm_max"] <= eps + 1e-6
        # No attack inside the ball can do better than the optimum, episode by episode (same seeds) ...
        assert np.all(learned >= optimal - 1e-4), learned - optimal
        # ... and this one closes at least 90 % of the gap from noise to it (measured: 95 % and 97 %),
        # with every attacked episode below every noisy one.
        assert learned.mean() < noise.mean() - 0.9 * gap, (learned.mean(), noise.mean(), optimal.mean())
        assert learned.max() < noise.min()


@pytest.mark.slow
def test_continuous_adversary_trains_and_replays_on_hopper(tmp_path: pathlib.Path) -> None:
    """The MuJoCo recipe's continuous adversary (ATLA's PPO settings with reward normalisation) trains
    against a Hopper PPO, checkpoints, and replays through ``rad eval`` inside the ball on every step.
    Its strength against a known optimum is tested on DriftEnv above: a Hopper victim's competence is
    the outcome of a chaotic training run, and no claim about it survives a change of MuJoCo or CPU."""
    eps = 0.2
    victim_path = tmp_path / "hopper_ppo.zip"
    PPO("MlpPolicy", "Hopper-v5", n_steps=512, batch_size=64, policy_kwargs={"net_arch": [64, 64]}, seed=0, device="cpu").save(victim_path)
    victim = PPO.load(victim_path, device="cpu")
    overrides = ["kwargs.n_steps=512", "kwargs.learning_rate=1e-3"]
    cfg = _cfg(victim_path, tmp_path / "adv", 2048, env="Hopper-v5", kind="continuous", eps=eps, overrides=overrides, checkpoint_freq=1000)
    summary = attack_train(cfg, progress=False)
    assert summary["timesteps"] == 2048 and summary["algo"] == "ppo"
    # The newest two checkpoints: at the first rollout boundary past 2000 steps (the end) and past 1000.
    checkpoints = sorted(p.name for p in (tmp_path / "adv" / "checkpoints").iterdir())
    assert checkpoints == ["reward_norm_1024.pkl", "reward_norm_2048.pkl", "step_1024.zip", "step_2048.zip"]
    described = json.loads((tmp_path / "adv" / "adversary.json").read_text())
    assert described["kind"] == "continuous" and described["obs_shape"] == [11]
    noise = evaluate(victim, "Hopper-v5", attack="random", eps=eps, episodes=3, seed=0)
    learned = evaluate(victim, "Hopper-v5", attack="policy", adversary=str(tmp_path / "adv" / "final.zip"), episodes=3, seed=0)
    assert learned.config["eps"] == pytest.approx(eps) and learned.summary["episodes"] == noise.summary["episodes"] == 3
    assert learned.summary["attacks"] == learned.summary["steps"] and 0 < learned.summary["norm_max"] <= eps + 1e-6


# -- the command --------------------------------------------------------------------


class _Interrupt(BaseCallback):
    """Raises KeyboardInterrupt (as Ctrl-C does) once ``at`` steps are done."""

    def __init__(self, at: int) -> None:
        super().__init__()
        self.at = at

    def _on_step(self) -> bool:
        if self.num_timesteps >= self.at:
            raise KeyboardInterrupt
        return True


class _Count(BaseCallback):
    def __init__(self) -> None:
        super().__init__()
        self.steps = 0

    def _on_step(self) -> bool:
        self.steps += 1
        return True


def test_attack_train_command_writes_the_run_and_rad_eval_uses_it(cartpole_victim: pathlib.Path, tmp_path: pathlib.Path,
                                                                   capsys: pytest.CaptureFixture[str]) -> None:  # fmt: skip
    out = tmp_path / "adv"
    cli.main(["attack-train", "--victim", str(cartpole_victim), "--env", "CartPole-v1", "--eps", "0.1", "--timesteps", "400",
              "--checkpoint-freq", "200", "--out", str(out), "--no-progress", "--set", "kwargs.learning_starts=100"])  # fmt: skip
    assert json.loads(capsys.readouterr().out)["timesteps"] == 400
    assert sorted(p.name for p in (out / "checkpoints").iterdir()) == ["replay_200.pkl", "replay_400.pkl", "step_200.zip", "step_400.zip"]
    assert any((out / "tb").rglob("events.out.tfevents.*"))
    described = json.loads((out / "adversary.json").read_text())
    assert described["kind"] == "neighbourhood" and described["algo"] == "dqn" and described["eps"] == pytest.approx(0.1)
    assert described["victim_algo"] == "ppo" and described["k"] == 10 and described["env"] == "CartPole-v1"
    config = json.loads((out / "config.json").read_text())
    assert config["algo"] == "dqn" and config["recipe"]["kwargs"]["learning_rate"] == 0.05  # appendix C
    assert not [p for p in out.rglob(".*") if p.is_file()]  # no temporary file left behind
    # rad eval needs no adversary option but the path: mode, algo and eps come from adversary.json.
    cli.main(["eval", "--model", str(cartpole_victim), "--algo", "ppo", "--env", "CartPole-v1", "--attack", "policy",
              "--adversary", str(out / "final.zip"), "--episodes", "2", "--no-progress", "--out", str(tmp_path / "eval")])  # fmt: skip
    doc = json.loads(next((tmp_path / "eval").glob("*.json")).read_text())
    assert doc["config"]["attack"] == "policy" and doc["config"]["eps"] == pytest.approx(0.1)
    assert doc["summary"]["attacks"] == doc["summary"]["steps"]  # t_adv = 1 off highway and Atari
    with pytest.warns(UserWarning, match="differs from the eps the adversary was trained at"):
        cli.main(["eval", "--model", str(cartpole_victim), "--algo", "ppo", "--env", "CartPole-v1", "--attack", "policy",
                  "--adversary", str(out / "final.zip"), "--eps", "0.2", "--episodes", "1", "--no-progress"])  # fmt: skip
    assert "policy eps=0.2" in capsys.readouterr().out


def test_resume_after_an_interruption_trains_nothing_twice(cartpole_victim: pathlib.Path, tmp_path: pathlib.Path,
                                                           capsys: pytest.CaptureFixture[str]) -> None:  # fmt: skip
    out = tmp_path / "adv"
    overrides = ["kwargs.learning_starts=100"]
    with pytest.raises(KeyboardInterrupt):
        attack_train(_cfg(cartpole_victim, out, 600, overrides=overrides, checkpoint_freq=1000), progress=False, callback=_Interrupt(250))
    assert [p.name for p in (out / "checkpoints").glob("step_*.zip")] == ["step_250.zip"]
    assert not (out / "final.zip").exists()
    count = _Count()
    summary = attack_train(_cfg(cartpole_victim, out, 600, overrides=overrides, checkpoint_freq=1000), resume=True, progress=False, callback=count)
    assert summary["timesteps"] == 600 and count.steps == 350
    model = DQN.load(out / "checkpoints" / "step_600.zip", device="cpu")
    model.load_replay_buffer(out / "checkpoints" / "replay_600.pkl")
    # Every transition once, none twice. SB3 calls the callbacks before it stores the step's
    # transition, so Ctrl-C during step 250 drops that one (train.Checkpoints saves at the next
    # rollout boundary otherwise): 249 + 350.
    assert model.replay_buffer is not None and model.replay_buffer.size() == 599
    # Resuming with another configuration, or starting over a run, is refused before training.
    base = ["attack-train", "--victim", str(cartpole_victim), "--env", "CartPole-v1", "--timesteps", "600", "--out", str(out), "--no-progress"]
    for extra, option in ((["--eps", "0.2", "--resume"], "--eps"), (["--eps", "0.1", "--seed", "3", "--resume"], "--seed"), (["--eps", "0.1"], "--out")):
        with pytest.raises(SystemExit) as info:
            cli.main(base + extra + ["--set", "kwargs.learning_starts=100"])
        assert info.value.code == 2 and f"argument {option}" in capsys.readouterr().err


def test_bad_input_is_refused_before_training(cartpole_victim: pathlib.Path, tmp_path: pathlib.Path) -> None:
    assert infer_victim_algo(str(cartpole_victim)) == "ppo"
    cases: list[tuple[dict[str, Any], str]] = [
        (dict(victim=str(tmp_path / "missing.zip")), "victim"),
        (dict(victim_algo="dqn"), "victim_algo"),
        (dict(eps=None), "eps"),  # no rad train config.json beside the victim to read its eps from
        (dict(out=str(tmp_path / "file.txt")), "out"),
        (dict(timesteps=0), "timesteps"),
    ]
    (tmp_path / "file.txt").write_text("not a directory")
    recipe = load_adversary_recipe("CartPole-v1", "neighbourhood")
    for change, arg in cases:
        fields: dict[str, Any] = dict(victim=str(cartpole_victim), env="CartPole-v1", eps=EPS, timesteps=100, out=str(tmp_path / "run"), recipe=recipe)
        fields.update(change)
        with pytest.raises(InvalidArgumentError) as info:
            attack_train(AttackTrainConfig(**fields), progress=False)
        assert info.value.arg == arg, change
    with pytest.raises(InvalidArgumentError, match="--algo ppo") as err:
        load_adversary_recipe("CartPole-v1", "continuous", "dqn")
    assert err.value.arg == "kind"
    assert not (tmp_path / "run").exists()


def test_eps_defaults_to_1_2_times_the_victims_training_eps(cartpole_victim: pathlib.Path, tmp_path: pathlib.Path) -> None:
    run = tmp_path / "victim_run"
    run.mkdir()
    (run / "final.zip").write_bytes(cartpole_victim.read_bytes())
    (run / "config.json").write_text(json.dumps({"algo": "ppo", "recipe": {"ccer": {"eps": 0.05}}}))
    summary = attack_train(_cfg(run / "final.zip", tmp_path / "adv", 64, eps=None, overrides=["kwargs.learning_starts=32"]), progress=False)
    assert summary["eps"] == pytest.approx(1.2 * 0.05)
    described = json.loads((tmp_path / "adv" / "adversary.json").read_text())
    assert described["eps"] == pytest.approx(0.06) and described["victim_eps"] == pytest.approx(0.05)


def test_scan_keeps_the_lowest_return_member_and_resumes(cartpole_victim: pathlib.Path, tmp_path: pathlib.Path,
                                                         capsys: pytest.CaptureFixture[str]) -> None:  # fmt: skip
    out = tmp_path / "scan"
    argv = ["attack-train", "--victim", str(cartpole_victim), "--env", "CartPole-v1", "--eps", "0.1", "--timesteps", "1500",
            "--out", str(out), "--scan", "--no-progress", "--set", "scan.learning_rates=[0.05,0.005]", "--set", "scan.seeds=[0]",
            "--set", "scan.episodes=3", "--set", "kwargs.learning_starts=200"]  # fmt: skip
    cli.main(argv)
    capsys.readouterr()
    scan = json.loads((out / "scan.json").read_text())
    members = scan["members"]
    assert [m["member"] for m in members] == ["0.05-s0", "0.005-s0"]
    best = min(members, key=lambda m: m["return_mean"])
    assert scan["best"] == best["member"] and [m["best"] for m in members].count(True) == 1
    assert (out / "final.zip").read_bytes() == (out / "scan" / best["member"] / "final.zip").read_bytes()
    assert json.loads((out / "adversary.json").read_text())["scan_member"] == best["member"]
    lines = (out / "scan.csv").read_text().splitlines()
    assert lines[0].startswith("member,learning_rate,seed,return_mean") and len(lines) == 3
    for m in members:
        doc = json.loads((out / "scan" / m["member"] / "eval.json").read_text())
        assert doc["summary"]["return_mean"] == m["return_mean"] and doc["config"]["attack"] == "policy"
        assert json.loads((out / "scan" / m["member"] / "config.json").read_text())["recipe"]["kwargs"]["learning_rate"] == m["learning_rate"]
    # Resumed: finished members are neither trained nor evaluated again.
    stamps = {p: p.stat().st_mtime_ns for p in out.glob("scan/*/*") if p.is_file()}
    cli.main(argv + ["--resume"])
    assert json.loads(capsys.readouterr().out)["best"] == best["member"]
    assert {p: p.stat().st_mtime_ns for p in stamps} == stamps


# -- review mends ---------------------------------------------------------------------


@pytest.fixture(scope="module")
def small_adversary(cartpole_victim: pathlib.Path, tmp_path_factory: pytest.TempPathFactory) -> pathlib.Path:
    out = tmp_path_factory.mktemp("small-adv")
    attack_train(_cfg(cartpole_victim, out, 300, overrides=["kwargs.learning_starts=100"]), progress=False)
    return out


def test_every_member_of_a_parallel_adversary_env_has_the_same_offsets(cartpole_victim: pathlib.Path, tmp_path: pathlib.Path) -> None:
    """With n_envs > 1 an index must mean one offset in every member: adversary.json records one map."""
    from rad_wrappers.attack_train import _resolve, _vec_env
    from rad_wrappers.evaluate import load_model
    from rad_wrappers.victims import from_sb3

    cfg = _resolve(_cfg(cartpole_victim, tmp_path / "adv", 64, algo="ppo", overrides=["n_envs=3"]))
    model = load_model(str(cartpole_victim), "ppo")
    venv, _ = _vec_env(cfg, from_sb3(model), model)
    envs = [e.unwrapped for e in venv.envs]  # type: ignore[attr-defined]
    assert len(envs) == 3
    offsets = [e.maps[0].offsets(e.victim) for e in envs]
    assert all(np.array_equal(offsets[0], o) for o in offsets[1:])
    assert len({e.seed for e in envs}) == 3  # the members' episodes still differ
    venv.close()


def test_rad_eval_reads_adversary_json_for_a_path_without_zip(cartpole_victim: pathlib.Path, small_adversary: pathlib.Path) -> None:
    victim = PPO.load(cartpole_victim, device="cpu")
    with_zip = evaluate(victim, "CartPole-v1", attack="policy", adversary=str(small_adversary / "final.zip"), episodes=1, seed=0)
    without = evaluate(victim, "CartPole-v1", attack="policy", adversary=str(small_adversary / "final"), episodes=1, seed=0)
    assert without.config["eps"] == with_zip.config["eps"] == pytest.approx(EPS)
    assert without.rows == with_zip.rows


def test_adversary_load_errors_are_typed_and_name_the_adversary_options(cartpole_victim: pathlib.Path, small_adversary: pathlib.Path,
                                                                        tmp_path: pathlib.Path, capsys: pytest.CaptureFixture[str]) -> None:  # fmt: skip
    with pytest.raises(SystemExit) as info:
        cli.main(["eval", "--model", str(cartpole_victim), "--algo", "ppo", "--env", "CartPole-v1", "--attack", "policy",
                  "--adversary", str(small_adversary / "final.zip"), "--adversary-algo", "ppo", "--episodes", "1", "--no-progress"])  # fmt: skip
    assert info.value.code == 2 and "--adversary-algo" in capsys.readouterr().err
    broken = tmp_path / "broken"
    broken.mkdir()
    (broken / "final.zip").write_bytes((small_adversary / "final.zip").read_bytes())
    (broken / "adversary.json").write_text("{not json")
    with pytest.raises(InvalidArgumentError, match="cannot be read as JSON") as err:
        PolicyAttack.load(broken / "final.zip")
    assert err.value.arg == "path"
    (broken / "adversary.json").write_text((small_adversary / "adversary.json").read_text())
    (broken / "final.zip").write_bytes(b"not a zip")
    with pytest.raises(InvalidArgumentError, match="could not load") as err:
        PolicyAttack.load(broken / "final.zip")
    assert err.value.arg == "path"


def test_rad_eval_refuses_an_adversary_trained_in_other_units(cartpole_victim: pathlib.Path, small_adversary: pathlib.Path,
                                                              tmp_path: pathlib.Path) -> None:  # fmt: skip
    """An adversary trained against a victim under VecNormalize has its eps in normalised units: evaluating it
    without the statistics (or the reverse) is refused, naming --vec-normalize."""
    import shutil

    import gymnasium as gym
    from stable_baselines3.common.vec_env import DummyVecEnv, VecNormalize

    copied = tmp_path / "adv"
    shutil.copytree(small_adversary, copied)
    described = json.loads((copied / "adversary.json").read_text())
    assert described["vec_normalize"] is None
    stats = tmp_path / "vecnormalize.pkl"
    VecNormalize(DummyVecEnv([lambda: gym.make("CartPole-v1")])).save(str(stats))
    victim = PPO.load(cartpole_victim, device="cpu")
    with pytest.raises(InvalidArgumentError) as err:
        evaluate(victim, "CartPole-v1", attack="policy", adversary=str(copied / "final.zip"), vec_normalize=str(stats), episodes=1)
    assert err.value.arg == "vec_normalize" and "leave --vec-normalize out" in str(err.value)
    (copied / "adversary.json").write_text(json.dumps({**described, "vec_normalize": str(stats)}))
    with pytest.raises(InvalidArgumentError, match="pass that --vec-normalize"):
        evaluate(victim, "CartPole-v1", attack="policy", adversary=str(copied / "final.zip"), episodes=1)
    assert evaluate(victim, "CartPole-v1", attack="policy", adversary=str(copied / "final.zip"), vec_normalize=str(stats),
                    episodes=1).summary["episodes"] == 1  # fmt: skip
