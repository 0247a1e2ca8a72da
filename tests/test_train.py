"""`rad train`: recipes, checkpoints written atomically, resume after interruption, bad input."""

from __future__ import annotations

import json
import pathlib
from typing import Any

import numpy as np
import pytest
import torch

from rad_wrappers import cli
from rad_wrappers.error import InvalidArgumentError
from rad_wrappers.train import Checkpoints, TrainConfig, load_recipe, recipe_family, train

torch.set_num_threads(1)


@pytest.mark.parametrize(
    ("env_id", "family"),
    [("highway-fast-v0", "highway"), ("merge-v0", "highway"), ("Hopper-v5", "mujoco"), ("ALE/Pong-v5", "atari"), ("CartPole-v1", "classic")],
)
def test_recipe_family(env_id: str, family: str) -> None:
    assert recipe_family(env_id) == family


def test_recipes_follow_the_paper_and_take_overrides() -> None:
    drn = load_recipe("highway-fast-v0", "rad-drn")
    assert drn["kwargs"]["learning_rate"] == 5e-4 and drn["kwargs"]["policy_kwargs"]["net_arch"] == [64]
    assert drn["ccer"]["eps"] == pytest.approx(3 / 255) and drn["ccer"]["k"] == 10
    ppo = load_recipe("Hopper-v5", "rad-ppo", overrides=["kwargs.learning_rate=1e-4", "ccer.eps=5/255", "kwargs.n_steps=64"])
    # agents/mujoco.yaml: SB3's PPO defaults under VecNormalize for Hopper and Walker2d, only the overrides set,
    # with their per-env simulation oracle; the RL Zoo's tuned settings, network included, merged in from
    # HalfCheetah's per-env entry.
    assert set(ppo["kwargs"]) == {"learning_rate", "n_steps", "policy_kwargs"} and ppo["normalize"] is True
    walker = load_recipe("Walker2d-v5", "rad-ppo")
    assert walker["kwargs"] == {"policy_kwargs": {"net_arch": {"pi": [64, 64], "vf": [64, 64]}}}
    assert walker["oracle"] == {"prefer": "simulation"}
    assert load_recipe("HalfCheetah-v5", "rad-ppo")["oracle"] == {"prefer": "analytic"}
    cheetah = load_recipe("HalfCheetah-v5", "ppo")
    assert cheetah["kwargs"]["n_steps"] == 512 and cheetah["kwargs"]["policy_kwargs"]["net_arch"] == {"pi": [256, 256], "vf": [256, 256]}
    assert ppo["kwargs"]["learning_rate"] == 1e-4 and ppo["kwargs"]["n_steps"] == 64 and ppo["ccer"]["eps"] == pytest.approx(5 / 255)
    with pytest.raises(InvalidArgumentError, match="continuous actions") as info:
        load_recipe("Hopper-v5", "rad-drn")
    assert info.value.arg == "algo"
    with pytest.raises(InvalidArgumentError, match="key=value"):
        load_recipe("CartPole-v1", "ppo", overrides=["kwargs.learning_rate"])


def _recipe_envs() -> list[tuple[str, str]]:
    """(family file, env id) for every env a PPO or RAD-PPO section names, plus one per family: every file
    in agents/ (a new family without an env below fails here, rather than going unchecked)."""
    import yaml

    from rad_wrappers.train import AGENTS_DIR

    one_env = {"classic": "CartPole-v1", "mujoco": "Hopper-v5", "atari": "ALE/Pong-v5", "highway": "highway-fast-v0", "dmc": "dm_control/cartpole-balance-v0"}
    out = []
    for file in sorted(AGENTS_DIR.glob("*.yaml")):
        data = yaml.safe_load(file.read_text())
        named = {one_env[file.stem]} | {e for algo in ("ppo", "rad-ppo") for e in (data.get(algo) or {}).get("envs", {}) or {}}
        out += [(file.stem, e) for e in sorted(named)]
    return out


@pytest.mark.parametrize(("family", "env_id"), _recipe_envs())
def test_every_recipe_gives_rad_ppo_the_network_of_its_ppo(family: str, env_id: str) -> None:
    # RadPPO's own default network is [256, 256] (appendix C), SB3's PPO's [64, 64] (Nature CNN heads: []): a
    # recipe that leaves net_arch out trains RAD-PPO on a wider network than the PPO it is compared with, as
    # agents/mujoco.yaml did for Hopper and Walker2d until 2026-12-25. The CCER advantage must be the only change.
    ppo, rad = load_recipe(env_id, "ppo"), load_recipe(env_id, "rad-ppo")
    assert rad["policy"] == ppo["policy"]
    assert "net_arch" in rad["kwargs"].get("policy_kwargs", {}), f"agents/{family}.yaml: write rad-ppo's net_arch out for {env_id}"
    assert rad["kwargs"].get("policy_kwargs") == ppo["kwargs"].get("policy_kwargs")


@pytest.mark.parametrize("env_id", ["CartPole-v1", "Walker2d-v5"])
def test_rad_ppo_and_ppo_built_from_their_recipes_have_the_same_policy_network(tmp_path: pathlib.Path, env_id: str) -> None:
    from rad_wrappers.train import _build, _vec_env

    shapes = {}
    for algo in ("ppo", "rad-ppo"):
        cfg = TrainConfig(algo, env_id, 2048, 0, str(tmp_path / algo), load_recipe(env_id, algo))
        venv = _vec_env(cfg)
        try:
            model = _build(cfg, venv, str(tmp_path / algo / "tb"))
            shapes[algo] = {k: tuple(v.shape) for k, v in model.policy.state_dict().items()}
        finally:
            venv.close()
    assert shapes["rad-ppo"] == shapes["ppo"]
    assert any(shape == (64, 64) for shape in shapes["ppo"].values())  # two hidden layers of 64, not [256, 256]


def _cfg(tmp: pathlib.Path, algo: str, env: str, steps: int, **recipe_set: str) -> TrainConfig:
    overrides = [f"{k}={v}" for k, v in recipe_set.items()]
    return TrainConfig(algo, env, steps, 0, str(tmp), load_recipe(env, algo, overrides=overrides), checkpoint_freq=256)


def test_ppo_run_writes_checkpoints_and_resumes(tmp_path: pathlib.Path) -> None:
    out = tmp_path / "ppo"
    overrides = {"n_envs": "1", "kwargs.n_steps": "128", "kwargs.batch_size": "64"}
    summary = train(_cfg(out, "ppo", "CartPole-v1", 512, **overrides), progress=False)
    assert summary["timesteps"] == 512
    assert sorted(p.name for p in (out / "checkpoints").iterdir()) == ["step_256.zip", "step_512.zip"]
    assert not [p for p in out.rglob(".*") if p.is_file()]  # no temporary file left behind
    assert json.loads((out / "config.json").read_text())["algo"] == "ppo"
    # An interrupted run: the final model is gone, the last checkpoint stays; resume to a larger total.
    (out / "final.zip").unlink()
    (out / "checkpoints" / "step_512.zip").unlink()
    # A resume must repeat the run's settings: another recipe is refused, naming what differs.
    with pytest.raises(InvalidArgumentError, match="n_steps"):
        train(_cfg(out, "ppo", "CartPole-v1", 768), resume=True, progress=False)
    resumed = train(_cfg(out, "ppo", "CartPole-v1", 768, **overrides), resume=True, progress=False)
    assert resumed["timesteps"] == 768
    assert (out / "final.zip").is_file()
    assert sorted(p.name for p in (out / "checkpoints").iterdir()) == ["step_512.zip", "step_768.zip"]
    assert any((out / "tb").rglob("events.out.tfevents.*"))
    with pytest.raises(InvalidArgumentError, match="--resume"):
        train(_cfg(out, "ppo", "CartPole-v1", 768, **overrides), progress=False)


def test_dqn_resume_restores_the_replay_buffer(tmp_path: pathlib.Path) -> None:
    import pickle

    out = tmp_path / "dqn"
    overrides = {"kwargs.learning_starts": "50"}
    train(_cfg(out, "dqn", "CartPole-v1", 300, **overrides), progress=False)
    assert (out / "checkpoints" / "replay_256.pkl").is_file()
    (out / "checkpoints" / "step_300.zip").unlink()
    (out / "checkpoints" / "replay_300.pkl").unlink()

    def buffer(path: pathlib.Path) -> Any:
        with open(path, "rb") as f:
            return pickle.load(f)

    saved = buffer(out / "checkpoints" / "replay_256.pkl")
    assert saved.size() == 256
    summary = train(_cfg(out, "dqn", "CartPole-v1", 400, **overrides), resume=True, progress=False)
    assert summary["timesteps"] == 400
    # The resumed run's buffer (written with its final checkpoint) holds the 256 saved transitions,
    # unchanged and in place, then the 144 it collected: a fresh buffer would hold only those 144.
    after = buffer(out / "checkpoints" / "replay_400.pkl")
    assert after.size() == 400 and after.pos == 400 and not after.full
    fields = ("observations", "next_observations", "actions", "rewards", "dones", "timeouts")
    for name in fields:
        np.testing.assert_array_equal(getattr(after, name)[:256], getattr(saved, name)[:256], err_msg=name)
    # Rows 256..399 were filled by the resumed run.
    assert not np.array_equal(after.observations[256:400], np.zeros_like(after.observations[256:400]))
    # The saved buffer is not trivially constant (the comparison above has something to compare).
    assert len(np.unique(saved.observations[:256].reshape(256, -1), axis=0)) > 200


def test_rad_ppo_on_hopper_and_rad_drn_on_the_ground_truth_env(tmp_path: pathlib.Path) -> None:
    hopper = train(_cfg(tmp_path / "hop", "rad-ppo", "Hopper-v5", 256, **{"kwargs.n_steps": "128", "kwargs.batch_size": "64"}), progress=False)
    assert hopper["timesteps"] == 256
    from rad_wrappers.sb3 import RadDRN, RadPPO

    model = RadPPO.load(tmp_path / "hop" / "final.zip")
    assert model.num_timesteps == 256
    drn = train(_cfg(tmp_path / "drn", "rad-drn", "rad/RiskyPath-v0", 300, **{"kwargs.learning_starts": "50"}), progress=False)
    assert drn["timesteps"] == 300
    assert RadDRN.load(tmp_path / "drn" / "final.zip", custom_objects={"require_regret_env": False}).num_timesteps == 300


def test_cli_errors_name_the_option(tmp_path: pathlib.Path, capsys: pytest.CaptureFixture[str]) -> None:
    for argv, word in [
        (["train", "--algo", "sarsa", "--env", "CartPole-v1", "--timesteps", "10", "--out", str(tmp_path / "a")], "--algo"),
        (["train", "--algo", "rad-drn", "--env", "Hopper-v5", "--timesteps", "10", "--out", str(tmp_path / "b")], "--algo"),
        (["train", "--algo", "ppo", "--env", "CartPole-v1", "--timesteps", "0", "--out", str(tmp_path / "c")], "--timesteps"),
        (["train", "--algo", "rad-drn-util", "--env", "CartPole-v1", "--timesteps", "10", "--out", str(tmp_path / "d")], "--value-model"),
        (["train", "--algo", "ppo", "--env", "NoSuchEnv-v0", "--timesteps", "10", "--out", str(tmp_path / "e")], "--env"),
    ]:
        with pytest.raises(SystemExit) as info:
            cli.main(argv)
        assert info.value.code == 2
        assert word in capsys.readouterr().err


def test_checkpoints_keep_the_newest_two(tmp_path: pathlib.Path) -> None:
    from stable_baselines3 import PPO

    model = PPO("MlpPolicy", "CartPole-v1", n_steps=64, batch_size=32, seed=0)
    cb = Checkpoints(tmp_path, freq=64)
    model.learn(256, callback=cb)
    assert sorted(p.name for p in tmp_path.iterdir()) == ["step_192.zip", "step_256.zip"]  # one per 64-step rollout


def test_a_ppo_checkpoint_holds_the_update_of_the_steps_it_counts(tmp_path: pathlib.Path) -> None:
    """step_N.zip is the model after the update on the rollout that ends at step N.

    Saved at the end of a rollout (before SB3's ``train()``), it held the parameters of one update
    earlier, and a run resumed from it skipped that rollout's update."""
    import torch
    from stable_baselines3 import PPO
    from stable_baselines3.common.callbacks import BaseCallback, CallbackList

    class AtRolloutEnd(BaseCallback):
        """The parameters while each rollout is collected (after the previous update), by the step the rollout ends at."""

        def __init__(self) -> None:
            super().__init__()
            self.params: dict[int, list[torch.Tensor]] = {}

        def _on_step(self) -> bool:
            return True

        def _on_rollout_end(self) -> None:
            self.params[self.num_timesteps] = [p.detach().clone() for p in self.model.policy.parameters()]

    model = PPO("MlpPolicy", "CartPole-v1", n_steps=64, batch_size=32, n_epochs=2, seed=0, device="cpu")
    seen = AtRolloutEnd()
    model.learn(192, callback=CallbackList([seen, Checkpoints(tmp_path, freq=64)]))
    saved = list(PPO.load(tmp_path / "step_128.zip", device="cpu").policy.parameters())
    after_two_updates, after_one_update = seen.params[192], seen.params[128]
    assert not all(torch.equal(a, b) for a, b in zip(after_one_update, after_two_updates))
    assert all(torch.equal(a, b) for a, b in zip(saved, after_two_updates))


def test_an_interrupted_on_policy_run_keeps_its_last_rollout_start_checkpoint(tmp_path: pathlib.Path) -> None:
    """Ctrl-C mid-rollout: a PPO checkpoint then would count steps it never learned from, so none is
    written and the newest stays the one at the last rollout start; DQN's (with its buffer) is written."""
    from stable_baselines3 import DQN, PPO
    from stable_baselines3.common.callbacks import BaseCallback, CallbackList

    from rad_wrappers.train import interrupted_message

    class Interrupt(BaseCallback):
        def _on_step(self) -> bool:
            if self.num_timesteps >= 100:
                raise KeyboardInterrupt
            return True

    for cls, expected in ((PPO, ["step_64.zip"]), (DQN, ["replay_100.pkl", "step_100.zip"])):
        folder = tmp_path / cls.__name__
        kwargs: dict[str, Any] = {"n_steps": 64, "batch_size": 32} if cls is PPO else {"learning_starts": 10}
        model = cls("MlpPolicy", "CartPole-v1", seed=0, device="cpu", **kwargs)
        checkpoints = Checkpoints(folder, freq=64 if cls is PPO else 1000)
        with pytest.raises(KeyboardInterrupt):
            try:
                model.learn(500, callback=CallbackList([checkpoints, Interrupt()]))
            except KeyboardInterrupt:
                checkpoints.save_on_interrupt()
                raise
        assert sorted(p.name for p in folder.iterdir()) == expected
        assert expected[-1] in interrupted_message(folder)
    assert "no checkpoint was written yet" in interrupted_message(tmp_path / "nothing")
