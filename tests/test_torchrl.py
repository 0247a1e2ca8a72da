"""rad_wrappers.torchrl on real torchrl: the transform against CCERReward, RAD-DRN's loss against the exact
ground truth of RiskyPath, RAD-PPO's loss against ClipPPOLoss's maths and on CartPole / Hopper, the attack transform."""

from __future__ import annotations

import ast
import functools
import pathlib
import re
from types import SimpleNamespace

import gymnasium as gym
import numpy as np
import pytest
import torch
from tensordict import TensorDict
from tensordict.nn import TensorDictModule, TensorDictSequential
from torch import nn
from torch.distributions import Categorical as CategoricalDist
from torchrl.collectors import Collector
from torchrl.data import LazyTensorStorage, OneHot, ReplayBuffer
from torchrl.data.replay_buffers.samplers import SamplerWithoutReplacement
from torchrl.envs import Compose, GymEnv, ParallelEnv, SerialEnv, TransformedEnv
from torchrl.envs.utils import ExplorationType, check_env_specs, set_exploration_type
from torchrl.modules import MLP, EGreedyModule, ProbabilisticActor, QValueActor, ValueOperator
from torchrl.objectives import ClipPPOLoss, HardUpdate

import rad_wrappers as rw
import rad_wrappers.envs as E
from rad_wrappers import error
from rad_wrappers.attacks import FGSM
from rad_wrappers.schedules import Every
from rad_wrappers.sb3.ppo import RadPPO
from rad_wrappers.torchrl import (
    ArgminQValueActor,
    CCERTransform,
    ObservationAttackTransform,
    RadDQNLoss,
    RadPPOLoss,
    ccer_weight,
)
from rad_wrappers.torchrl.attack import gym_spaces
from rad_wrappers.victims import TorchVictim

torch.set_num_threads(1)
ROOT = pathlib.Path(__file__).resolve().parents[1]
GAMMA = 0.99


def _cartpole_oracle() -> rw.oracles.CallableOracle:
    """An action-dependent oracle, so that the actions the transform passes on matter."""
    return rw.oracles.CallableOracle(lambda obs, act: 1.0 - np.abs(obs[:, 2]) + 0.1 * np.asarray(act).reshape(-1))


# --------------------------------------------------------------------------- CCERTransform


def test_transform_regret_equals_ccer_reward_on_the_same_seeds() -> None:
    oracle = _cartpole_oracle()
    transform = CCERTransform(oracle, eps=0.05, k=10, seed=0, output="utility", beta=0.5)
    env = TransformedEnv(GymEnv("CartPole-v1"), transform)
    env.set_seed(5)  # GymEnv.set_seed resets the gymnasium env with seed 5 ...
    transform.reseed(5)  # ... and CCERReward.reset(seed=5) restarts its streams from (seed, 5)
    td = env.rollout(60, break_when_any_done=False)  # random one-hot actions, across episode ends
    assert td["next", "done"].any()  # the comparison spans a reset

    ref = rw.CCERReward(gym.make("CartPole-v1"), oracle, eps=0.05, k=10, seed=0, output="utility", beta=0.5)
    ref.reset(seed=5)
    obs, _ = ref.reset()  # torchrl's rollout resets once more, unseeded
    regrets, minima, rewards, observations = [], [], [], []
    for t in range(60):
        observations.append(obs)
        obs, reward, terminated, truncated, info = ref.step(int(td["action"][t].argmax()))
        regrets.append(info["ccer_regret"])
        minima.append(info["neighbour_reward_min"])
        rewards.append(reward)
        if terminated or truncated:
            obs, _ = ref.reset()
    np.testing.assert_array_equal(td["observation"].numpy(), np.asarray(observations, dtype=np.float32))
    np.testing.assert_allclose(td["next", "ccer_regret"].numpy().ravel(), regrets, rtol=1e-6, atol=1e-7)
    np.testing.assert_allclose(td["next", "neighbour_reward_min"].numpy().ravel(), minima, rtol=1e-6, atol=1e-7)
    np.testing.assert_allclose(td["next", "reward"].numpy().ravel(), np.asarray(rewards, dtype=np.float64), rtol=1e-6, atol=1e-7)  # reward − β·regret
    assert (td["next", "env_reward"] == 1.0).all()
    assert (td["next", "ccer_regret"] > 0).all()


def _member_seeds(first: int, n: int) -> list[int]:
    """The seeds a SerialEnv / ParallelEnv of GymEnvs gives its members from ``set_seed(first)``."""
    seeds, seed = [], first
    for _ in range(n):
        seeds.append(seed)
        seed = GymEnv("CartPole-v1").set_seed(seed)
    return seeds


def test_transform_on_a_serial_batch_equals_vector_ccer_reward_in_one_call_per_step(monkeypatch: pytest.MonkeyPatch) -> None:
    oracle, n, steps = _cartpole_oracle(), 3, 8  # CartPole lives >= 8 steps: no member ends in the window
    transform = CCERTransform(oracle, eps=0.05, seed=1)
    env = TransformedEnv(SerialEnv(n, lambda: GymEnv("CartPole-v1")), transform)
    env.set_seed(7)
    transform.reseed(7)
    calls: list[int] = []
    compute = transform.signal.compute

    def counted(observations: np.ndarray, actions: np.ndarray, *args: object, **kwargs: object) -> dict[str, np.ndarray]:
        calls.append(len(actions))
        return compute(observations, actions, *args, **kwargs)  # type: ignore[arg-type]

    monkeypatch.setattr(transform.signal, "compute", counted)
    td = env.rollout(steps)
    assert calls == [n] * steps  # the whole batch in one call per step

    ref = rw.VectorCCERReward(gym.make_vec("CartPole-v1", num_envs=n, vectorization_mode="sync"), oracle, eps=0.05, seed=1)
    ref.reset(seed=_member_seeds(7, n))
    ref.reset()
    regrets = [ref.step(td["action"][:, t].argmax(-1).numpy())[4]["ccer_regret"] for t in range(steps)]
    np.testing.assert_allclose(td["next", "ccer_regret"].numpy()[..., 0], np.stack(regrets, axis=1), rtol=1e-6, atol=1e-7)


def test_transform_on_a_parallel_batch_equals_the_serial_one() -> None:
    def run(batched: type, **kwargs: str) -> TensorDict:
        transform = CCERTransform(_cartpole_oracle(), eps=0.05, seed=3)
        env = TransformedEnv(batched(2, functools.partial(GymEnv, "CartPole-v1"), **kwargs), transform)
        env.set_seed(11)
        torch.manual_seed(0)
        td = env.rollout(30, break_when_any_done=False)
        env.close()
        return td

    serial, parallel = run(SerialEnv), run(ParallelEnv, mp_start_method="fork")  # fork: no re-import in the workers
    assert parallel["next", "done"].any()  # partial resets of the members happened
    torch.testing.assert_close(parallel["observation"], serial["observation"])
    torch.testing.assert_close(parallel["next", "ccer_regret"], serial["next", "ccer_regret"])
    assert (parallel["next", "ccer_regret"] > 0).all()


@pytest.mark.parametrize("output", [None, "regret", "utility"])
@pytest.mark.parametrize("batched", [False, True])
def test_transformed_envs_pass_torchrls_spec_check(output: str | None, batched: bool) -> None:
    make = functools.partial(GymEnv, "CartPole-v1")
    base = SerialEnv(2, make) if batched else make()
    victim = TorchVictim(nn.Linear(4, 2), *gym_spaces(base), kind="logits")
    env = TransformedEnv(base, Compose(CCERTransform(_cartpole_oracle(), eps=0.05, seed=0, output=output),
                                       ObservationAttackTransform(victim, FGSM(eps=0.05), seed=0)))  # fmt: skip
    check_env_specs(env, seed=0)  # the keys written at reset and step match the specs the transforms declare
    td = env.rollout(3)
    assert td["next", "ccer_regret"].shape == td["next", "reward"].shape
    if output == "regret":
        torch.testing.assert_close(td["next", "reward"], td["next", "ccer_regret"])


def test_transform_auto_oracle_and_typed_errors() -> None:
    hopper = TransformedEnv(GymEnv("Hopper-v5"), CCERTransform("auto", eps=3 / 255, seed=0))
    assert type(hopper.transform.oracle).__name__ == "MujocoSimulationReward"  # for_env's default on v5 MuJoCo
    td = hopper.rollout(5)
    assert (td["next", "ccer_regret"] >= 0).all() and (td["next", "ccer_regret"] > 0).any()
    batched = TransformedEnv(SerialEnv(2, lambda: GymEnv("CartPole-v1")), CCERTransform("auto", eps=0.05))
    with pytest.raises(error.OracleError, match="for_env") as info:
        batched.rollout(2)
    assert info.value.arg == "oracle"
    with pytest.raises(error.UnknownChoiceError, match="output"):
        CCERTransform(_cartpole_oracle(), eps=0.05, output="reward")
    with pytest.raises(error.InvalidArgumentError, match="observation_space"):
        CCERTransform(_cartpole_oracle(), eps=0.05).signal


# --------------------------------------------------------------------------- RadDQNLoss


def _fixed_bias_net() -> nn.Linear:
    net = nn.Linear(2, 3)
    with torch.no_grad():
        net.weight.zero_()
        net.bias.copy_(torch.tensor([1.0, 5.0, 3.0]))
    return net


def test_rad_dqn_loss_regresses_on_the_min_target() -> None:
    # stored (z, a=1, r^δ=2, z'): target r + γ·min_a' b[a'] = 2 + 0.9·1 (the max would give 2 + 0.9·5), estimate b[1] = 5
    def loss_of(terminated: bool) -> float:
        actor = ArgminQValueActor(_fixed_bias_net(), in_keys=["observation"], spec=OneHot(3))
        loss = RadDQNLoss(actor, delay_value=True)
        loss.make_value_estimator(gamma=0.9)
        data = TensorDict(
            {"observation": torch.zeros(1, 2), "action": torch.tensor([[0, 1, 0]]),
             "next": {"observation": torch.zeros(1, 2), "ccer_regret": torch.tensor([[2.0]]), "reward": torch.tensor([[-7.0]]),
                      "done": torch.tensor([[terminated]]), "terminated": torch.tensor([[terminated]])}}, [1],
        )  # fmt: skip
        return float(loss(data)["loss"].detach())

    assert loss_of(False) == pytest.approx((5.0 - (2.0 + 0.9 * 1.0)) ** 2)
    assert loss_of(True) == pytest.approx((5.0 - 2.0) ** 2)
    actor = ArgminQValueActor(_fixed_bias_net(), in_keys=["observation"], spec=OneHot(3))
    out = actor(TensorDict({"observation": torch.zeros(2, 2)}, [2]))
    assert out["action"].argmax(-1).tolist() == [0, 0] and out["chosen_action_value"].flatten().tolist() == [1.0, 1.0]
    with pytest.raises(error.InvalidArgumentError, match="ArgminQValueActor") as info:
        RadDQNLoss(QValueActor(_fixed_bias_net(), in_keys=["observation"], spec=OneHot(3)))
    assert info.value.arg == "value_network"
    with pytest.raises(error.UnsupportedConfigError, match="action_mask_key"):
        ArgminQValueActor(_fixed_bias_net(), spec=OneHot(3), action_mask_key="mask")


def test_rad_dqn_loss_learns_the_exact_ccer_optimal_policy_on_risky_path() -> None:
    # RadDRN's budget and settings (tests/test_rad_drn.py): 5k steps, learning from 500, one update per step,
    # batches of 64, target copied every 200 updates, ε from 1 to 0.1 over half the run, one 64-unit layer.
    steps, per_batch, seed = 5_000, 50, 0
    torch.manual_seed(seed)
    base = GymEnv("rad/RiskyPath-v0")
    road = base._env.unwrapped
    env = TransformedEnv(base, CCERTransform("auto", eps=road.design_eps, k=10, mode="sign", seed=seed))
    env.set_seed(seed)
    net = MLP(in_features=2, out_features=3, num_cells=[64])
    actor = ArgminQValueActor(net, in_keys=["observation"], spec=env.action_spec)
    explore = EGreedyModule(env.action_spec, eps_init=1.0, eps_end=0.1, annealing_num_steps=steps // 2)
    loss = RadDQNLoss(actor)
    loss.make_value_estimator(gamma=GAMMA)
    target = HardUpdate(loss, value_network_update_interval=200)
    optim = torch.optim.Adam(loss.parameters(), lr=5e-4)
    buffer = ReplayBuffer(storage=LazyTensorStorage(steps), batch_size=64)
    collector = Collector(env, TensorDictSequential(actor, explore), frames_per_batch=per_batch, total_frames=steps,
                          auto_register_policy_transforms=False)  # fmt: skip
    frames = 0
    for data in collector:
        buffer.extend(data)
        frames += data.numel()
        explore.step(data.numel())
        if frames < 500:
            continue
        for _ in range(per_batch):
            out = loss(buffer.sample())
            optim.zero_grad()
            out["loss"].backward()
            nn.utils.clip_grad_norm_(loss.parameters(), 10.0)
            optim.step()
            target.step()
    collector.shutdown()

    def greedy(obs: np.ndarray) -> np.ndarray:
        with torch.no_grad():
            td = actor(TensorDict({"observation": torch.as_tensor(obs, dtype=torch.float32)}, [len(obs)]))
        return td["action"].argmax(-1).numpy()

    learned = E.policy_table(road, greedy)
    optimal = E.ccer_optimal_actions(road, road.design_eps, GAMMA)
    ok = np.take_along_axis(optimal, learned[..., None], axis=-1)[..., 0] | ~road.decision_cells()
    assert ok.all(), np.argwhere(~ok).tolist()
    assert E.at_start(road, E.policy_ccer(road, learned, road.design_eps, GAMMA)) == pytest.approx(0.0, abs=1e-12)
    assert (learned[2, :-1] != E.KEEP_LANE).all()  # it left the fast lane beside the ditch, as the DP policy does


# --------------------------------------------------------------------------- RadPPOLoss


@pytest.mark.parametrize("w_max, ramp", [(0.8, 1.0), (0.5, 0.25), (0.8, 0.0), (2.0, 0.5)])
def test_ccer_weight_is_rad_ppos_ramp(w_max: float, ramp: float) -> None:
    sb3 = SimpleNamespace(ccer_weight_max=w_max, ccer_weight_ramp=ramp)
    for elapsed in np.linspace(-0.1, 1.1, 25):
        assert ccer_weight(elapsed, w_max, ramp) == RadPPO.ccer_weight(sb3, elapsed)  # type: ignore[arg-type]


def _discrete_modules(obs_dim: int = 4, n_actions: int = 2) -> tuple[ProbabilisticActor, ValueOperator]:
    logits = TensorDictModule(MLP(in_features=obs_dim, out_features=n_actions, num_cells=[64, 64], activation_class=nn.Tanh), ["observation"], ["logits"])
    actor = ProbabilisticActor(logits, in_keys=["logits"], distribution_class=CategoricalDist, return_log_prob=True)
    critic = ValueOperator(MLP(in_features=obs_dim, out_features=1, num_cells=[64, 64], activation_class=nn.Tanh), in_keys=["observation"])
    return actor, critic


def test_rad_ppo_objective_is_clip_ppo_on_the_combined_advantage() -> None:
    torch.manual_seed(0)
    actor, critic = _discrete_modules()
    rad = RadPPOLoss(actor, critic, normalize_advantage=True, seed=0)
    rad.set_progress(1, 2)  # w = 0.8 · 1/2
    n = 32
    with torch.no_grad():
        data = actor(TensorDict({"observation": torch.randn(n, 4)}, [n]))
    data.update({"advantage": torch.randn(n, 1), "ccer_advantage": torch.rand(n, 1), "value_target": torch.randn(n, 1),
                 "ccer_value_target": torch.rand(n, 1)})  # fmt: skip
    out = rad(data)

    def norm(x: torch.Tensor) -> torch.Tensor:
        return (x - x.mean()) / x.std(correction=0).clamp_min(1e-4)

    combined = norm(data["advantage"]) + 0.4 * norm(-data["ccer_advantage"])  # A^CCER = −Â^δ
    plain = ClipPPOLoss(actor, critic, normalize_advantage=False)
    expected = plain(data.clone().set("advantage", combined))
    torch.testing.assert_close(out["loss_objective"], expected["loss_objective"])
    assert float(out["ccer_weight"]) == pytest.approx(0.4)
    with torch.no_grad():
        pred = rad.ccer_critic(data.clone())["ccer_value"]
    torch.testing.assert_close(out["loss_ccer_critic"], nn.functional.smooth_l1_loss(pred, data["ccer_value_target"]))
    with pytest.raises(error.InvalidArgumentError, match="compute_advantages"):
        rad(data.exclude("ccer_advantage"))


def test_rad_ppo_regret_gae_is_rad_ppos() -> None:
    from rad_wrappers.sb3.ppo import regret_gae

    torch.manual_seed(0)
    actor, critic = _discrete_modules()
    loss = RadPPOLoss(actor, critic, seed=0)
    loss.make_value_estimator(gamma=0.9, lmbda=0.8)
    t = 12
    done = torch.zeros(t, 1, dtype=torch.bool)
    done[4] = True  # an episode ends (terminates) at step 4
    obs = torch.randn(t + 1, 4)
    data = TensorDict({"observation": obs[:-1], "next": {"observation": obs[1:], "ccer_regret": torch.rand(t, 1),
                       "reward": torch.ones(t, 1), "done": done, "terminated": done.clone()}}, [t], names=["time"])  # fmt: skip
    loss.compute_advantages(data)
    with torch.no_grad():
        values = loss.ccer_critic(data.select("observation").clone())["ccer_value"].numpy().ravel()
        next_values = loss.ccer_critic(data["next"].select("observation").clone())["ccer_value"].numpy().ravel()
    starts = np.zeros(t, dtype=np.float32)
    starts[5] = 1.0
    # SB3's buffer sees the step after the end as an episode start; it bootstraps the last step with the next value
    expected = regret_gae(data["next", "ccer_regret"].numpy().reshape(t, 1), values.reshape(t, 1), starts.reshape(t, 1),
                          next_values[-1:], np.zeros(1), 0.9, 0.8)  # fmt: skip
    np.testing.assert_allclose(data["ccer_advantage"].numpy().ravel(), expected.ravel(), rtol=1e-5, atol=1e-6)


def _evaluate(env: GymEnv, policy: object, episodes: int = 5) -> float:
    returns = []
    for i in range(episodes):
        env.set_seed(100 + i)
        with set_exploration_type(ExplorationType.DETERMINISTIC), torch.no_grad():
            td = env.rollout(500, policy)  # type: ignore[arg-type]
        returns.append(float(td["next", "reward"].sum()))
    return float(np.mean(returns))


def test_rad_ppo_loss_trains_on_cartpole() -> None:
    frames, per_batch, seed = 4096, 512, 0
    torch.manual_seed(seed)
    # CartPole's own reward, exactly: 1 while the pole and cart are inside the bounds (regret 1 next to them)
    oracle = rw.oracles.CallableOracle(lambda o, a: ((np.abs(o[:, 2]) < 0.2095) & (np.abs(o[:, 0]) < 2.4)).astype(float), exact=True)
    env = TransformedEnv(GymEnv("CartPole-v1", categorical_action_encoding=True), CCERTransform(oracle, eps=0.05, seed=seed))
    env.set_seed(seed)
    actor, critic = _discrete_modules()
    loss = RadPPOLoss(actor, critic, clip_epsilon=0.2, entropy_coeff=0.0, normalize_advantage=True, loss_critic_type="l2", seed=seed)
    loss.make_value_estimator(gamma=GAMMA, lmbda=0.95)
    optim = torch.optim.Adam(loss.parameters(), lr=1e-3)
    buffer = ReplayBuffer(storage=LazyTensorStorage(per_batch), sampler=SamplerWithoutReplacement(), batch_size=64)
    collector = Collector(env, actor, frames_per_batch=per_batch, total_frames=frames, auto_register_policy_transforms=False)
    done, weights = 0, []
    for data in collector:
        done += data.numel()
        loss.set_progress(done, frames)
        loss.compute_advantages(data)
        buffer.extend(data.reshape(-1))
        for _ in range(4 * per_batch // 64):
            out = loss(buffer.sample())
            optim.zero_grad()
            sum(v for k, v in out.items() if k.startswith("loss_")).backward()
            nn.utils.clip_grad_norm_(loss.parameters(), 0.5)
            optim.step()
        weights.append(float(out["ccer_weight"]))
    collector.shutdown()
    assert weights == pytest.approx([0.8 * (i + 1) / len(weights) for i in range(len(weights))])  # RadPPO's ramp
    assert (data["next", "ccer_regret"] >= 0).all()
    evaluation = GymEnv("CartPole-v1", categorical_action_encoding=True)
    trained, random_return = _evaluate(evaluation, actor), _evaluate(evaluation, None)
    assert trained > random_return + 50, (trained, random_return)


def _docs_block(marker: str) -> str:
    text = (ROOT / "docs" / "torchrl.md").read_text()
    match = re.search(rf"<!-- {marker} -->\s*```python\n(.*?)```", text, re.S)
    assert match, f"docs/torchrl.md lost its block marked {marker!r}"
    return match.group(1)


def test_docs_example_trains_rad_ppo_on_hopper(monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]) -> None:
    # The two blocks as written, run in this process (torch and torchrl are imported already) at a tiny budget.
    for name, value in {"RAD_TORCHRL_FRAMES": "512", "RAD_TORCHRL_FRAMES_PER_BATCH": "256", "RAD_TORCHRL_EPOCHS": "1"}.items():
        monkeypatch.setenv(name, value)
    code = _docs_block("example") + "\n" + _docs_block("example: attack")
    exec(compile(code, "docs/torchrl.md", "exec"), {"__name__": "__main__"})
    stdout = capsys.readouterr().out
    rows = [line for line in stdout.splitlines() if line.startswith("frames")]
    assert len(rows) == 2, stdout  # one line per batch of 256 frames
    last = dict(item.split("=") for item in rows[-1].split()[1:])
    assert float(last["regret"]) > 0 and float(last["ccer_weight"]) == pytest.approx(0.8)
    assert np.isfinite(float(last["loss"]))
    attack = re.search(r"attacked (\d+) of (\d+) steps, largest change ([\d.]+)", stdout)
    assert attack, stdout
    attacked, steps, change = int(attack.group(1)), int(attack.group(2)), float(attack.group(3))
    assert attacked == (steps + 1) // 2 and 0 < change <= 0.075 + 1e-6  # Every(2), within the ball


def test_torchrl_is_imported_only_inside_rad_wrappers_torchrl() -> None:
    """``import rad_wrappers`` must not pull in torchrl: no module outside the subpackage (and its bench) imports it."""
    allowed = {ROOT / "rad_wrappers" / "bench" / "torchrl_throughput.py"}
    offenders = []
    for path in (ROOT / "rad_wrappers").rglob("*.py"):
        if (ROOT / "rad_wrappers" / "torchrl") in path.parents or path in allowed:
            continue
        for node in ast.walk(ast.parse(path.read_text(), str(path))):
            names = [a.name for a in node.names] if isinstance(node, ast.Import) else [node.module or ""] if isinstance(node, ast.ImportFrom) else []
            if any(n == "torchrl" or n.startswith(("torchrl.", "rad_wrappers.torchrl")) for n in names):
                offenders.append(str(path.relative_to(ROOT)))
    assert offenders == []


# --------------------------------------------------------------------------- ObservationAttackTransform


def test_observation_attack_transform_perturbs_the_policy_input_on_schedule() -> None:
    torch.manual_seed(0)
    base = GymEnv("CartPole-v1")
    net = nn.Linear(4, 2)
    victim = TorchVictim(net, *gym_spaces(base), kind="logits")
    attacked_env = TransformedEnv(base, ObservationAttackTransform(victim, FGSM(eps=0.05), schedule=Every(2), seed=0))
    policy = TensorDictModule(lambda obs: nn.functional.one_hot(net(obs).argmax(-1), 2), ["observation"], ["action"])
    attacked_env.set_seed(3)
    with torch.no_grad():  # as evaluation loops run: the transform re-enables the gradients FGSM needs
        td = attacked_env.rollout(40, policy, break_when_any_done=False)
    flags = td["attacked"].flatten().numpy()
    ends = np.flatnonzero(td["next", "done"].numpy())
    first = int(ends[0]) + 1 if ends.size else 40  # the steps of episode 0
    np.testing.assert_array_equal(flags[:first], np.arange(first) % 2 == 0)  # Every(2), episode 0
    gap = (td["observation"] - td["clean_observation"]).abs().amax(-1)
    assert (gap[td["attacked"].flatten()] <= 0.05 + 1e-6).all() and (gap[td["attacked"].flatten()] > 0).any()
    assert (gap[~td["attacked"].flatten()] == 0).all()
    # the env's state is untouched: the clean observations are those of the same actions without the attack
    clean_env = GymEnv("CartPole-v1")
    clean_env.set_seed(3)
    replay = clean_env.rollout(40, _Replay(td["action"]), break_when_any_done=False)
    torch.testing.assert_close(replay["observation"], td["clean_observation"])
    # the policy acted on the attacked observation: FGSM flipped some of its choices
    with torch.no_grad():
        clean_choice = net(td["clean_observation"]).argmax(-1)
    assert (td["action"].argmax(-1) != clean_choice).any()


def test_observation_attack_transform_numbers_a_batchs_episodes_across_members() -> None:
    base = SerialEnv(2, functools.partial(GymEnv, "CartPole-v1"))
    victim = TorchVictim(nn.Linear(4, 2), *gym_spaces(base), kind="logits")
    schedule = Every(3)
    env = TransformedEnv(base, ObservationAttackTransform(victim, FGSM(eps=0.05), schedule=schedule, seed=0))
    env.set_seed(0)
    torch.manual_seed(0)
    td = env.rollout(80, break_when_any_done=False)  # random actions: members end episodes at different steps
    done = td["next", "done"][..., 0].numpy()
    assert done.sum() >= 3
    # VectorObservationAttack's numbering: the first reset gives members 0..n-1 episodes 0..n-1, each later
    # episode (of any member, lower members first within a step) the next number
    expected = np.zeros_like(done)
    step, episode, following = [0, 0], [0, 1], 2
    for t in range(done.shape[1]):
        for m in range(2):
            expected[m, t] = schedule.attacked(step[m], episode[m])
        for m in range(2):
            step[m], episode[m], following = (0, following, following + 1) if done[m, t] else (step[m] + 1, episode[m], following)
    np.testing.assert_array_equal(td["attacked"][..., 0].numpy(), expected)


class _Replay:
    """A policy that plays back recorded actions."""

    def __init__(self, actions: torch.Tensor) -> None:
        self.actions, self.t = actions, 0

    def __call__(self, td: TensorDict) -> TensorDict:
        td.set("action", self.actions[self.t])
        self.t += 1
        return td
