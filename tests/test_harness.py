"""The harness: one env-family taxonomy, one env factory (the same stack for training and evaluation),
one algorithm registry, the recipe keys built at model time, VecNormalize runs, and evaluation repeats."""

from __future__ import annotations

import json
import pathlib
import pickle
from typing import Any

import gymnasium as gym
import numpy as np
import pytest
import torch

from rad_wrappers import harness
from rad_wrappers.error import InvalidArgumentError, UnknownChoiceError

torch.set_num_threads(1)


def chain(env: Any) -> list[Any]:
    """Every layer of a wrapper chain, outermost first."""
    layers = [env]
    while hasattr(layers[-1], "env"):
        layers.append(layers[-1].env)
    return layers


def names(env: Any) -> list[str]:
    return [type(layer).__name__ for layer in chain(env)]


def venv_layers(venv: Any) -> list[str]:
    layers = [type(venv).__name__]
    while hasattr(venv, "venv"):
        venv = venv.venv
        layers.append(type(venv).__name__)
    return layers


# -- families -------------------------------------------------------------------------


@pytest.mark.parametrize(
    ("env_id", "family", "t_adv"),
    [
        ("highway-fast-v0", "highway", 2),
        ("rad/highway-fast-v0", "highway", 2),
        ("rad/merge-v0", "highway", 2),
        ("Hopper-v5", "mujoco", 1),
        ("ALE/Pong-v5", "atari", 5),
        ("PongNoFrameskip-v4", "atari", 5),
        ("CartPole-v1", "classic", 1),
        ("rad/RiskyPath-v0", "classic", 1),
    ],
)
def test_one_family_taxonomy(env_id: str, family: str, t_adv: int) -> None:
    from rad_wrappers.evaluate import _family, default_t_adv
    from rad_wrappers.train import recipe_family

    assert harness.env_family(env_id) == recipe_family(env_id) == _family(env_id) == family
    assert harness.default_t_adv(env_id) == default_t_adv(env_id) == t_adv


def test_bad_ids_and_purposes_name_the_argument() -> None:
    with pytest.raises(InvalidArgumentError) as err:
        harness.make_env("NoSuchEnv-v0")
    assert err.value.arg == "env_id"
    with pytest.raises(InvalidArgumentError) as err:
        harness.make_env("CartPole-v1", purpose="test")
    assert err.value.arg == "purpose"


# -- the env factory --------------------------------------------------------------------


@pytest.mark.parametrize("purpose", ["train", "eval"])
def test_atari_stack_is_four_frames_for_both_purposes(purpose: str) -> None:
    pytest.importorskip("ale_py")
    from gymnasium.wrappers import AtariPreprocessing, FrameStackObservation

    env = harness.make_env("ALE/Pong-v5", purpose=purpose, seed=0)
    layers = chain(env)
    pre = [layer for layer in layers if isinstance(layer, AtariPreprocessing)]
    stacks = [layer for layer in layers if isinstance(layer, FrameStackObservation)]
    assert len(pre) == 1 and len(stacks) == 1
    # 4 emulator frames per step in all: the ALE env skips none, AtariPreprocessing 4; no SB3 AtariWrapper.
    assert env.unwrapped._frameskip == 1 and pre[0].frame_skip == 4
    assert "AtariWrapper" not in names(env) and "MaxAndSkipEnv" not in names(env)
    assert stacks[0].stack_size == 4
    assert env.observation_space.shape == (4, 84, 84) and env.observation_space.dtype == np.uint8
    obs, _ = env.reset(seed=0)
    assert obs.shape == (4, 84, 84) and obs.dtype == np.uint8
    # Training only: life-loss terminals that keep the game going (EpisodicLifeEnv, not AtariPreprocessing's
    # restart), Monitor below them (it logs whole games), the sign of the reward.
    assert pre[0].terminal_on_life_loss is False
    top = names(env)[:3]
    assert top == (["_SignReward", "EpisodicLifeEnv", "Monitor"] if purpose == "train" else ["FrameStackObservation", "AtariPreprocessing", "OrderEnforcing"])
    env.close()


def test_atari_training_episode_ends_on_a_lost_life_and_the_game_goes_on() -> None:
    pytest.importorskip("ale_py")
    env = harness.make_env("ALE/Breakout-v5", purpose="train", seed=0)
    env.reset(seed=0)
    lives = env.unwrapped.ale.lives()
    env.action_space.seed(0)
    for _ in range(5000):
        _, _, terminated, truncated, _ = env.step(env.action_space.sample())
        if terminated or truncated:
            break
    assert terminated and env.unwrapped.ale.lives() == lives - 1
    env.reset()
    assert env.unwrapped.ale.lives() == lives - 1  # the same game, one life fewer: not a new game
    env.close()


def test_atari_training_venv_needs_no_vec_stack_or_transpose() -> None:
    pytest.importorskip("ale_py")
    from stable_baselines3 import DQN
    from stable_baselines3.common.preprocessing import is_image_space_channels_first

    from rad_wrappers.train import TrainConfig, _vec_env, load_recipe

    cfg = TrainConfig("dqn", "ALE/Pong-v5", 100, 0, "unused", load_recipe("ALE/Pong-v5", "dqn"))
    venv = _vec_env(cfg)
    assert venv_layers(venv) == ["DummyVecEnv"]
    assert venv.observation_space.shape == (4, 84, 84) and is_image_space_channels_first(venv.observation_space)
    model = DQN("CnnPolicy", venv, buffer_size=100, learning_starts=10, device="cpu")
    assert type(model.get_env()).__name__ == "DummyVecEnv"  # SB3 adds no VecTransposeImage
    # The model fits the evaluation env as it is.
    from rad_wrappers.evaluate import _check_env_fits, make_env

    eval_env = make_env("ALE/Pong-v5")
    _check_env_fits(eval_env, model, "ALE/Pong-v5")
    eval_env.close()
    venv.close()


@pytest.mark.parametrize("normalize", [False, True])
def test_mujoco_training_venv_normalises_when_the_recipe_says_so(normalize: bool) -> None:
    from rad_wrappers.train import TrainConfig, _vec_env, load_recipe

    recipe = load_recipe("Hopper-v5", "ppo", overrides=[f"normalize={str(normalize).lower()}"])
    venv = _vec_env(TrainConfig("ppo", "Hopper-v5", 100, 0, "unused", recipe))
    assert venv_layers(venv) == (["VecNormalize", "DummyVecEnv"] if normalize else ["DummyVecEnv"])
    member = venv.unwrapped.envs[0] if hasattr(venv, "unwrapped") else venv.envs[0]  # type: ignore[attr-defined]
    assert names(member)[0] == "Monitor"
    if normalize:
        assert venv.gamma == pytest.approx(recipe["kwargs"].get("gamma", 0.99))  # type: ignore[attr-defined]
    venv.close()
    # Evaluation builds the bare task: the statistics are the victim's (evaluate(vec_normalize=...)).
    eval_names = names(harness.make_env("Hopper-v5"))
    assert "Monitor" not in eval_names and eval_names[-1] == "HopperEnv"


@pytest.mark.parametrize("env_id", ["CartPole-v1", "rad/highway-fast-v0"])
def test_classic_and_highway_stacks_differ_only_by_monitor(env_id: str) -> None:
    train_env = harness.make_env(env_id, purpose="train", seed=3, rank=1)
    eval_env = harness.make_env(env_id, purpose="eval")
    assert names(train_env) == ["Monitor", *names(eval_env)]
    assert train_env.observation_space == eval_env.observation_space
    a = harness.make_env(env_id, seed=3, rank=1).action_space.sample()
    assert np.array_equal(train_env.action_space.sample(), a)  # the member's seed: seed * 1000 + rank
    assert harness.member_seed(3, 1) == 3001


# -- the registry and the recipe keys -----------------------------------------------------


def test_registry_names_classes_and_action_spaces() -> None:
    from stable_baselines3 import DQN, PPO, SAC

    from rad_wrappers.evaluate import algorithms
    from rad_wrappers.sb3 import RadDRN, RadPPO

    registry = harness.algorithms()
    assert registry == algorithms() and list(registry) == list(harness.SPECS)
    assert (harness.algo_class("dqn"), harness.algo_class("PPO"), harness.algo_class("rad_drn"), harness.algo_class("rad-ppo")) == (DQN, PPO, RadDRN, RadPPO)
    assert harness.algo_class(SAC) is SAC
    box, discrete = gym.spaces.Box(-1, 1, (2,)), gym.spaces.Discrete(3)
    assert [a for a in registry if harness.supports(a, box)] == ["ppo", "a2c", "sac", "td3", "rad-ppo"]
    assert [a for a in registry if harness.supports(a, discrete)] == ["dqn", "ppo", "a2c", "rad-drn", "rad-ppo", "rad-drn-util"]
    assert [a for a in registry if harness.wraps_regret(a)] == ["rad-drn", "rad-ppo", "rad-drn-util"]
    with pytest.raises(UnknownChoiceError) as err:
        harness.algo_class("qr-dqn", "victim_algo")
    assert err.value.arg == "victim_algo"


def test_recipe_strings_become_objects_at_build_time() -> None:
    from rad_wrappers.train import load_recipe

    recipe = load_recipe(
        "CartPole-v1",
        "ppo",
        overrides=["kwargs.learning_rate=lin_3e-4", "kwargs.clip_range=lin_0.2", "kwargs.policy_kwargs.activation_fn=tanh", "timesteps={smoke: 100, paper: 5000}"],
    )
    json.dumps(recipe)  # config.json keeps the strings
    built = harness.model_kwargs(recipe["kwargs"])
    assert built["learning_rate"](1.0) == pytest.approx(3e-4) and built["learning_rate"](0.5) == pytest.approx(1.5e-4)
    assert built["clip_range"](0.0) == 0.0 and built["policy_kwargs"]["activation_fn"] is torch.nn.Tanh
    assert recipe["kwargs"]["learning_rate"] == "lin_3e-4"  # not changed in place
    assert harness.budget_timesteps(recipe, "smoke") == 100 and harness.budget_timesteps(recipe, "small") is None
    with pytest.raises(UnknownChoiceError):
        harness.model_kwargs({"policy_kwargs": {"activation_fn": "swish"}})
    with pytest.raises(InvalidArgumentError):
        harness.model_kwargs({"learning_rate": "lin_fast"})
    assert harness.vec_normalize_kwargs({"normalize": True, "kwargs": {"gamma": 0.9}}) == {"gamma": 0.9}
    assert harness.vec_normalize_kwargs({"normalize": {"norm_reward": False}, "kwargs": {}}) == {"norm_reward": False}
    assert harness.vec_normalize_kwargs({"kwargs": {}}) is None
    with pytest.raises(InvalidArgumentError):
        harness.vec_normalize_kwargs({"normalize": {"norm_everything": True}})


# -- VecNormalize: train, resume, evaluate --------------------------------------------------


def test_vecnormalize_train_resume_eval_round_trip(tmp_path: pathlib.Path) -> None:
    from rad_wrappers.attack_train import AttackTrainConfig, _resolve
    from rad_wrappers.evaluate import evaluate
    from rad_wrappers.train import TrainConfig, load_recipe, train

    out = tmp_path / "run"
    recipe = load_recipe("CartPole-v1", "ppo", overrides=["normalize=true", "n_envs=1", "kwargs.n_steps=128", "kwargs.batch_size=64", "kwargs.learning_rate=lin_3e-4"])
    train(TrainConfig("ppo", "CartPole-v1", 256, 0, str(out), recipe, checkpoint_freq=128), progress=False)
    ckpt = out / "checkpoints"
    assert sorted(p.name for p in ckpt.iterdir()) == ["step_128.zip", "step_256.zip", "vecnormalize_128.pkl", "vecnormalize_256.pkl"]
    assert (out / "vecnormalize.pkl").is_file() and not [p for p in out.rglob(".*") if p.is_file()]
    with open(ckpt / "vecnormalize_256.pkl", "rb") as f:
        at_256 = pickle.load(f).obs_rms.count
    # Resume: the checkpoint's statistics go on counting from where they were.
    (out / "final.zip").unlink()
    train(TrainConfig("ppo", "CartPole-v1", 384, 0, str(out), recipe, checkpoint_freq=128), resume=True, progress=False)
    with open(out / "vecnormalize.pkl", "rb") as f:
        final = pickle.load(f)
    assert final.obs_rms.count == pytest.approx(at_256 + 1 + 128)  # the resumed run's first reset, then 128 steps
    assert sorted(p.name for p in ckpt.iterdir()) == ["step_256.zip", "step_384.zip", "vecnormalize_256.pkl", "vecnormalize_384.pkl"]
    # load_run finds the model, the algorithm and the statistics; evaluate acts in the normalised space.
    run = harness.load_run(out)
    assert run.algo == "ppo" and run.vec_normalize == str(out / "vecnormalize.pkl") and run.config["recipe"]["normalize"] is True
    assert harness.vec_normalize_path(ckpt / "step_256.zip") == str(ckpt / "vecnormalize_256.pkl")
    result = evaluate(run.model, "CartPole-v1", attack="fgsm", eps=0.1, episodes=2, vec_normalize=run.vec_normalize)
    assert result.config["normalised"] is True
    # attack-train picks the victim run's statistics when none are given.
    resolved = _resolve(AttackTrainConfig(victim=str(out / "final.zip"), env="CartPole-v1", eps=0.1, out=str(tmp_path / "adv")))
    assert resolved.vec_normalize == str(out / "vecnormalize.pkl")
    with pytest.raises(InvalidArgumentError) as err:
        harness.load_run(tmp_path)
    assert err.value.arg == "run_dir"


# -- evaluation repeats ----------------------------------------------------------------------


def test_repeats_shift_the_phase_and_reseed_the_attack() -> None:
    from stable_baselines3 import PPO

    from rad_wrappers.evaluate import evaluate, repeat_seed

    model = PPO("MlpPolicy", "CartPole-v1", seed=0, device="cpu")
    plain = evaluate(model, "CartPole-v1", attack="random", eps=0.05, episodes=2, seed=4, t_adv=3)
    zero = evaluate(model, "CartPole-v1", attack="random", eps=0.05, episodes=2, seed=4, t_adv=3, repeat=0)
    assert zero.rows == plain.rows and zero.config["repeat"] == 0
    # eps 0: the same trajectories whatever the phase, so the attacked-step counts show the phase alone.
    rows = [evaluate(model, "CartPole-v1", attack="random", eps=0.0, episodes=1, seed=4, t_adv=3, repeat=r).rows[0] for r in range(3)]
    length = rows[0]["length"]
    assert all(row["length"] == length for row in rows)
    assert [row["attacks"] for row in rows] == [len(range(r, length, 3)) for r in range(3)]
    one = evaluate(model, "CartPole-v1", attack="random", eps=0.05, episodes=2, seed=4, t_adv=3, repeat=1)
    assert one.config["repeat"] == 1 and [row["seed"] for row in one.rows] == [4, 5]
    # Same env seeds, but the attack is reseeded (and the phase shifted): other perturbations.
    assert [row["norm_mean"] for row in one.rows] != [row["norm_mean"] for row in plain.rows]
    assert repeat_seed(4, 0) == 4 and len({repeat_seed(4, r) for r in range(5)}) == 5
    with pytest.raises(InvalidArgumentError) as err:
        evaluate(model, "CartPole-v1", episodes=1, repeat=-1)
    assert err.value.arg == "repeat"


# -- the command line ----------------------------------------------------------------------


def test_every_parser_lives_in_the_cli_and_bench_flags_map_onto_bench_args(capsys: pytest.CaptureFixture[str]) -> None:
    from rad_wrappers import cli
    from rad_wrappers.suite import BenchArgs

    for command in cli.COMMANDS:
        assert cli.build_parser(command).prog == f"rad {command}"
    assert cli.bench_args([]) == BenchArgs()
    args = cli.bench_args(["--suite", "classic", "--envs", "CartPole-v1,rad/highway-fast-v0", "Acrobot-v1", "--methods", "ppo", "--budget", "smoke",
                           "--workers", "2", "--ray", "local", "--out", "x", "--seed", "3", "--no-progress"])  # fmt: skip
    assert args == BenchArgs("classic", ("CartPole-v1", "rad/highway-fast-v0", "Acrobot-v1"), ("ppo",), None, "smoke", 2, "local", "x", 3, False)
    with pytest.raises(SystemExit) as exit_:
        cli.main(["eval", "--help"])
    assert exit_.value.code == 0 and "--repeat" in capsys.readouterr().out
    # The modules' main delegates to the CLI: the same parser, the same errors.
    from rad_wrappers import train

    with pytest.raises(SystemExit) as exit_:
        train.main(["--algo", "dqn", "--env", "CartPole-v1", "--timesteps", "0", "--out", "unused"])
    assert exit_.value.code == 2 and "--timesteps must be >= 1" in capsys.readouterr().err


# -- the evaluation protocol ---------------------------------------------------------------


def test_eval_protocol_fills_the_env_and_attack_defaults_and_is_frozen() -> None:
    import dataclasses

    from rad_wrappers.harness.protocol import DEFAULT_EPS, EvalProtocol

    assert EvalProtocol("rad/highway-fast-v0").t_adv == 2 and EvalProtocol("ALE/Pong-v5").t_adv == 5
    assert EvalProtocol("Hopper-v5").t_adv == 1 and EvalProtocol("Hopper-v5", t_adv=3).t_adv == 3
    assert EvalProtocol("CartPole-v1", attack="pgd").eps == DEFAULT_EPS and EvalProtocol("CartPole-v1", attack="policy").eps is None
    assert EvalProtocol("CartPole-v1", attack="timed").budget == 0.25 and EvalProtocol("CartPole-v1", attack="timed", beta=0.1).budget is None
    assert EvalProtocol("CartPole-v1", attack="critical", m=4).attack_options() == {"m": 4, "n": None, "delta": None, "max_sequences": None, "damage": None}
    with pytest.raises(dataclasses.FrozenInstanceError):
        EvalProtocol("CartPole-v1").seed = 3  # type: ignore[misc]


@pytest.mark.parametrize(
    "kwargs, arg",
    [({"attack": "gauss"}, "attack"), ({"episodes": 0}, "episodes"), ({"seed": -1}, "seed"), ({"repeat": True}, "repeat"),
     ({"t_adv": 0}, "t_adv"), ({"eps": float("nan")}, "eps"), ({"eps": -0.1}, "eps"), ({"norm": "l1"}, "norm"),
     ({"beta": 0.1, "budget": 0.2}, "beta"), ({"budget": 1.5}, "budget"), ({"m": 0}, "m"), ({"adversary_mode": "x"}, "mode"),
     ({"attack_kwargs": [1]}, "attack_kwargs")],
)  # fmt: skip
def test_eval_protocol_rejects_bad_fields_naming_them(kwargs: dict, arg: str) -> None:
    from rad_wrappers.error import RadError
    from rad_wrappers.harness.protocol import EvalProtocol

    with pytest.raises(RadError) as info:
        EvalProtocol("CartPole-v1", **kwargs)
    assert info.value.arg == arg


def test_evaluate_keywords_run_the_same_protocol() -> None:
    from stable_baselines3 import PPO

    from rad_wrappers.evaluate import evaluate, run_protocol
    from rad_wrappers.harness.protocol import EvalProtocol

    model = PPO("MlpPolicy", "CartPole-v1", n_steps=64, batch_size=32, seed=0, device="cpu")
    by_keywords = evaluate(model, "CartPole-v1", attack="pgd", eps=0.2, episodes=3, seed=5, t_adv=2, repeat=1)
    by_protocol = run_protocol(model, EvalProtocol("CartPole-v1", attack="pgd", eps=0.2, episodes=3, seed=5, t_adv=2, repeat=1))
    assert by_keywords.rows == by_protocol.rows and by_keywords.rows[0]["attacks"] > 0
    assert by_protocol.config["repeat"] == 1 and by_protocol.config["t_adv"] == 2


def test_an_env_with_its_own_exact_reward_gets_it_as_the_oracle_in_training() -> None:
    import rad_wrappers as rw
    from rad_wrappers.train import TrainConfig, load_recipe, make_env

    env = gym.make("rad/RiskyPath-v0")
    oracle = rw.oracles.for_env(env)
    assert isinstance(oracle, rw.oracles.CallableOracle) and oracle.exact
    obs = np.array([[0.0, 1.0], [0.0, 2.0]], dtype=np.float32)
    np.testing.assert_array_equal(oracle(obs, np.array([1, 1])), env.unwrapped.reward_of(obs, np.array([1, 1])))
    # rad train's RAD-DRN env: the recipe's envs entry (eps 0.75, corners of the ball) and that oracle.
    cfg = TrainConfig("rad-drn", "rad/RiskyPath-v0", 100, 0, "unused", load_recipe("rad/RiskyPath-v0", "rad-drn"))
    wrapped = make_env(cfg)()
    assert wrapped.sampler.mode == "sign" and float(np.max(wrapped.sampler.eps)) == 0.75 and wrapped.oracle.exact
