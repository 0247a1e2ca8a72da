"""RAD-DRN on highway-fast, CleanRL style: one file, plain torch, no SB3.

RAD-DRN (Belaire et al., AAMAS 2024, section 4.2, algorithm 1) is a DQN whose reward is the
per-step CCER regret ``R(z, a) − min_{s ∈ N(z)} R(s, a)`` and which *minimises* it: the target is
``r + γ·min_a' δ̄(z', a')`` and the greedy action is ``argmin_a δ(z, a)``. The regret comes from
``rad_wrappers.VectorCCERReward`` around a Gymnasium vector env (all members, one Rust call per step).

    python docs/examples/rad_drn_highway.py                               # the Rust twin of highway-fast-v0
    python docs/examples/rad_drn_highway.py --env-id highway-fast-v0      # highway-env itself (~100x slower)
    python docs/examples/rad_drn_highway.py --total-timesteps 300 --eval-episodes 1   # a smoke run

The last line printed is ``RESULT {json}``: the greedy policy's mean env return and mean regret
per step over ``--eval-episodes`` episodes, and the last TD loss.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import random
import time
from dataclasses import dataclass

import gymnasium as gym
import numpy as np
import torch
import torch.nn as nn
import torch.nn.functional as F

import rad_wrappers as rw


@dataclass
class Args:
    seed: int = 1
    """seed of the envs, the network, exploration and the neighbourhoods"""
    env_id: str = "rad/highway-fast-v0"
    """the env: the Rust twin by default; highway-env's own id (highway-fast-v0) works too"""
    total_timesteps: int = 20_000
    """env steps over all members"""
    num_envs: int = 4
    """vector-env members"""
    eps: float = 3 / 255
    """neighbourhood radius (the paper's 3/255)"""
    k: int = 10
    """neighbours sampled per step (the paper's K)"""
    learning_rate: float = 5e-4
    """Adam learning rate (appendix C)"""
    buffer_size: int = 15_000
    """replay buffer capacity (transitions)"""
    gamma: float = 0.8
    """discount (highway-env's recommended DQN setting)"""
    target_network_frequency: int = 50
    """env steps (per member) between target-network copies"""
    batch_size: int = 32
    """minibatch size"""
    start_e: float = 1.0
    """initial exploration rate"""
    end_e: float = 0.05
    """final exploration rate"""
    exploration_fraction: float = 0.7
    """fraction of the run over which exploration decays"""
    learning_starts: int = 200
    """env steps before learning starts"""
    train_frequency: int = 1
    """env steps (per member) between gradient steps"""
    hidden: int = 64
    """width of the one hidden layer (appendix C)"""
    eval_episodes: int = 5
    """greedy episodes at the end"""
    torch_threads: int = 1
    """CPU threads for torch (one is fastest for a network this small)"""


def parse_args() -> Args:
    """``Args`` from the command line: one ``--flag`` per field, its docstring as the help."""
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0], formatter_class=argparse.ArgumentDefaultsHelpFormatter)
    docs = _field_docs(Args)
    for field in dataclasses.fields(Args):
        parser.add_argument(f"--{field.name.replace('_', '-')}", type=type(field.default), default=field.default, help=docs.get(field.name, ""))
    return Args(**vars(parser.parse_args()))


def _field_docs(cls: type) -> dict[str, str]:
    """The string under each field of a dataclass (its one-line doc)."""
    import ast
    import inspect

    body = ast.parse(inspect.getsource(cls)).body[0].body  # type: ignore[attr-defined]
    docs = {}
    for node, nxt in zip(body, body[1:]):
        if isinstance(node, ast.AnnAssign) and isinstance(nxt, ast.Expr) and isinstance(nxt.value, ast.Constant):
            docs[node.target.id] = str(nxt.value.value)  # type: ignore[union-attr]
    return docs


def make_envs(args: Args) -> gym.vector.VectorEnv:
    """The vector env with the regret as its reward (``output="regret"``, what RAD-DRN minimises)."""
    if not args.env_id.startswith("rad/"):
        import highway_env  # noqa: F401  (registers highway-env's ids)
    if args.env_id.startswith("rad/"):
        envs = gym.make_vec(args.env_id, num_envs=args.num_envs)  # the twin's threaded vector env
    else:
        envs = gym.vector.SyncVectorEnv([lambda: gym.make(args.env_id)] * args.num_envs)
    oracle = rw.oracles.for_env(envs)  # the analytic highway reward (HighwayReward)
    return rw.VectorCCERReward(envs, oracle, eps=args.eps, k=args.k, output="regret", seed=args.seed)


class QNetwork(nn.Module):
    """``δ(z, ·)``: one hidden layer over the flattened Kinematics observation."""

    def __init__(self, obs_dim: int, n_actions: int, hidden: int) -> None:
        super().__init__()
        self.net = nn.Sequential(nn.Flatten(), nn.Linear(obs_dim, hidden), nn.ReLU(), nn.Linear(hidden, n_actions))

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        return self.net(x)


def linear_schedule(start_e: float, end_e: float, duration: int, t: int) -> float:
    slope = (end_e - start_e) / max(duration, 1)
    return max(slope * t + start_e, end_e)


def evaluate(args: Args, q_network: QNetwork, device: torch.device) -> dict[str, float]:
    """Greedy (``argmin δ``) episodes on one env: the mean env return and the mean regret per step."""
    env = make_envs(dataclasses.replace(args, num_envs=1))
    obs, _ = env.reset(seed=args.seed + 10_000)
    returns: list[float] = []
    regrets: list[float] = []
    ep_return = 0.0
    resetting = False
    while len(returns) < args.eval_episodes:
        with torch.no_grad():
            action = q_network(torch.as_tensor(obs, device=device)).argmin(dim=1).cpu().numpy()
        obs, _, terminated, truncated, infos = env.step(action)
        if not resetting:  # the next-step autoreset's reset step carries no transition
            ep_return += float(infos[rw.ENV_REWARD][0])
            regrets.append(float(infos[rw.CCER_REGRET][0]))
        resetting = bool(terminated[0] or truncated[0])
        if resetting:
            returns.append(ep_return)
            ep_return = 0.0
    env.close()
    return {"mean_return": float(np.mean(returns)), "mean_regret": float(np.mean(regrets))}


def main(args: Args) -> dict[str, float]:
    random.seed(args.seed)
    np.random.seed(args.seed)
    torch.manual_seed(args.seed)
    torch.set_num_threads(args.torch_threads)
    device = torch.device("cuda" if torch.cuda.is_available() else "cpu")
    envs = make_envs(args)
    obs_space, n_actions = envs.single_observation_space, int(envs.single_action_space.n)  # type: ignore[attr-defined]
    assert obs_space.shape is not None
    obs_dim = int(np.prod(obs_space.shape))
    q_network = QNetwork(obs_dim, n_actions, args.hidden).to(device)
    target_network = QNetwork(obs_dim, n_actions, args.hidden).to(device)
    target_network.load_state_dict(q_network.state_dict())
    optimizer = torch.optim.Adam(q_network.parameters(), lr=args.learning_rate)

    # A plain ring buffer of (z, a, regret, z', terminated).
    buf_obs = np.zeros((args.buffer_size, *obs_space.shape), dtype=np.float32)
    buf_next = np.zeros_like(buf_obs)
    buf_act = np.zeros(args.buffer_size, dtype=np.int64)
    buf_rew = np.zeros(args.buffer_size, dtype=np.float32)
    buf_done = np.zeros(args.buffer_size, dtype=np.float32)
    size = pos = 0

    rng = np.random.default_rng(args.seed)
    obs, _ = envs.reset(seed=args.seed)
    resetting = np.zeros(args.num_envs, dtype=bool)
    loss_value, start = float("nan"), time.time()
    iterations = max(args.total_timesteps // args.num_envs, 1)
    for it in range(iterations):
        epsilon = linear_schedule(args.start_e, args.end_e, int(args.exploration_fraction * iterations), it)
        with torch.no_grad():
            greedy = q_network(torch.as_tensor(obs, device=device)).argmin(dim=1).cpu().numpy()  # argmin: least regret
        explore = rng.random(args.num_envs) < epsilon
        actions = np.where(explore, rng.integers(0, n_actions, args.num_envs), greedy)
        next_obs, regret, terminated, truncated, _ = envs.step(actions)
        for i in np.flatnonzero(~resetting):  # a next-step autoreset's reset step carries no transition
            buf_obs[pos], buf_next[pos], buf_act[pos] = obs[i], next_obs[i], actions[i]
            buf_rew[pos], buf_done[pos] = regret[i], float(terminated[i])
            pos, size = (pos + 1) % args.buffer_size, min(size + 1, args.buffer_size)
        resetting = np.logical_or(terminated, truncated)
        obs = next_obs

        if it * args.num_envs >= args.learning_starts and it % args.train_frequency == 0 and size >= args.batch_size:
            idx = rng.integers(0, size, args.batch_size)
            with torch.no_grad():
                target_min = target_network(torch.as_tensor(buf_next[idx], device=device)).min(dim=1).values
                td_target = torch.as_tensor(buf_rew[idx], device=device) + args.gamma * target_min * (1 - torch.as_tensor(buf_done[idx], device=device))
            q = q_network(torch.as_tensor(buf_obs[idx], device=device)).gather(1, torch.as_tensor(buf_act[idx], device=device)[:, None]).squeeze(1)
            loss = F.mse_loss(q, td_target)  # algorithm 1's squared error
            optimizer.zero_grad()
            loss.backward()
            optimizer.step()
            loss_value = float(loss.detach())
        if it % args.target_network_frequency == 0:
            target_network.load_state_dict(q_network.state_dict())
    envs.close()
    result = {"steps": iterations * args.num_envs, "td_loss": loss_value, "seconds": round(time.time() - start, 2)}
    result.update(evaluate(args, q_network, device))
    return result


if __name__ == "__main__":
    print("RESULT " + json.dumps(main(parse_args())))
