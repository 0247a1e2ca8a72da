"""Training throughput of RAD-PPO on torchrl against torchrl's own PPO, in one run.

``python -m rad_wrappers.bench.torchrl_throughput [--frames N] [--frames-per-batch B] [--epochs E]``

Both runs train on ``Hopper-v5`` through a torchrl ``Collector`` (torchrl's synchronous single-process
collector, ``SyncDataCollector`` before torchrl 0.15) for the same frames with the same networks and
hyperparameters (torchrl's MuJoCo PPO recipe: two 64-unit tanh layers, clip 0.2, GAE λ = 0.95, Adam
3e-4, minibatches of 64): ``ppo`` is ``ClipPPOLoss``; ``rad-ppo`` adds :class:`~rad_wrappers.torchrl.CCERTransform`
(K = 10 neighbours at eps = 3/255, the analytic MuJoCo oracle, one Rust call per step) and
:class:`~rad_wrappers.torchrl.RadPPOLoss` (the CCER critic, its GAE and loss). Frames per second
count the whole loop: collection, advantages and updates, per second of wall-clock time and per second of the
process's CPU time. Prints one line per run and the ratios.
"""

from __future__ import annotations

import argparse
import time
from dataclasses import dataclass
from typing import Any

import torch
from tensordict.nn import NormalParamExtractor, TensorDictModule
from torch import nn
from torchrl.collectors import Collector
from torchrl.data import LazyTensorStorage, ReplayBuffer
from torchrl.data.replay_buffers.samplers import SamplerWithoutReplacement
from torchrl.envs import Compose, DoubleToFloat, GymEnv, TransformedEnv
from torchrl.modules import MLP, ProbabilisticActor, TanhNormal, ValueOperator
from torchrl.objectives import ClipPPOLoss

from rad_wrappers.torchrl import CCERTransform, RadPPOLoss

__all__ = ["Args", "train", "main"]


@dataclass(frozen=True)
class Args:
    """The run: the same for both losses."""

    env_id: str = "Hopper-v5"  #: the MuJoCo task
    frames: int = 8192  #: frames collected per run
    frames_per_batch: int = 2048  #: frames per collected batch
    epochs: int = 10  #: passes over each batch
    minibatch: int = 64  #: minibatch size
    seed: int = 0  #: seeds torch, the env and the neighbourhood streams


def _modules(env: TransformedEnv) -> tuple[ProbabilisticActor, ValueOperator]:
    obs_dim = env.observation_spec["observation"].shape[-1]
    act_spec = env.action_spec
    body = MLP(in_features=obs_dim, out_features=2 * act_spec.shape[-1], num_cells=[64, 64], activation_class=nn.Tanh)
    actor = ProbabilisticActor(
        TensorDictModule(nn.Sequential(body, NormalParamExtractor()), ["observation"], ["loc", "scale"]),
        in_keys=["loc", "scale"], spec=act_spec, distribution_class=TanhNormal,
        distribution_kwargs={"low": act_spec.space.low, "high": act_spec.space.high}, return_log_prob=True,
    )  # fmt: skip
    critic = ValueOperator(MLP(in_features=obs_dim, out_features=1, num_cells=[64, 64], activation_class=nn.Tanh), in_keys=["observation"])
    return actor, critic


def train(kind: str, args: Args) -> tuple[float, float]:
    """Train ``kind`` (``"ppo"`` or ``"rad-ppo"``) for ``args.frames`` frames; returns frames per second of
    wall-clock time and per second of this process's CPU time (the fairer figure on a shared machine)."""
    torch.manual_seed(args.seed)
    transforms = [DoubleToFloat()]
    if kind == "rad-ppo":
        import gymnasium as gym

        from rad_wrappers.oracles import for_env

        oracle = for_env(gym.make(args.env_id), prefer="analytic")  # the fast analytic oracle, in Rust
        transforms.insert(0, CCERTransform(oracle, eps=3 / 255, k=10, seed=args.seed))
    env = TransformedEnv(GymEnv(args.env_id), Compose(*transforms))
    env.set_seed(args.seed)
    actor, critic = _modules(env)
    kwargs: dict[str, Any] = dict(clip_epsilon=0.2, entropy_coeff=0.0, critic_coeff=0.25, loss_critic_type="l2", normalize_advantage=True)
    loss = RadPPOLoss(actor, critic, seed=args.seed, **kwargs) if kind == "rad-ppo" else ClipPPOLoss(actor, critic, **kwargs)
    loss.make_value_estimator(gamma=0.99, lmbda=0.95)
    optim = torch.optim.Adam(loss.parameters(), lr=3e-4)
    buffer = ReplayBuffer(storage=LazyTensorStorage(args.frames_per_batch), sampler=SamplerWithoutReplacement(), batch_size=args.minibatch)
    collector = Collector(env, actor, frames_per_batch=args.frames_per_batch, total_frames=args.frames, auto_register_policy_transforms=False)
    start, cpu_start, frames = time.perf_counter(), time.process_time(), 0
    for data in collector:
        frames += data.numel()
        with torch.no_grad():
            if isinstance(loss, RadPPOLoss):
                loss.set_progress(frames, args.frames)
                loss.compute_advantages(data)
            else:
                loss.value_estimator(data)
        buffer.extend(data.reshape(-1))
        for _ in range(args.epochs):
            for _ in range(args.frames_per_batch // args.minibatch):
                out = loss(buffer.sample())
                total = torch.stack([v for k, v in out.items() if k.startswith("loss_")]).sum()
                optim.zero_grad()
                total.backward()
                nn.utils.clip_grad_norm_(loss.parameters(), 0.5)
                optim.step()
    elapsed, cpu = time.perf_counter() - start, time.process_time() - cpu_start
    collector.shutdown()
    env.close()
    return frames / elapsed, frames / cpu


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0] if __doc__ else None)
    defaults = Args()
    parser.add_argument("--frames", type=int, default=defaults.frames)
    parser.add_argument("--frames-per-batch", type=int, default=defaults.frames_per_batch)
    parser.add_argument("--epochs", type=int, default=defaults.epochs)
    parser.add_argument("--seed", type=int, default=defaults.seed)
    ns = parser.parse_args(argv)
    args = Args(frames=ns.frames, frames_per_batch=ns.frames_per_batch, epochs=ns.epochs, seed=ns.seed)
    torch.set_num_threads(1)
    rates = {kind: train(kind, args) for kind in ("ppo", "rad-ppo")}
    for kind, (wall, cpu) in rates.items():
        print(f"{kind:8s} {args.env_id} {args.frames} frames: {wall:8.1f} frames/s wall, {cpu:8.1f} frames per CPU-second")
    ratio_wall, ratio_cpu = (rates["rad-ppo"][i] / rates["ppo"][i] for i in (0, 1))
    print(f"rad-ppo / ppo throughput: {ratio_wall:.3f} (wall), {ratio_cpu:.3f} (CPU)")


if __name__ == "__main__":
    main()
