"""RAD-PPO on Hopper-v5, CleanRL style: a plain-torch PPO loop with ``rad_wrappers.regret``, no wrapper.

RAD-PPO (Belaire et al., AAMAS 2024, section 4.3) is PPO with a second critic ``δ(z)`` for the CCER
regret and a second advantage: the policy is updated on ``norm(A) + w·norm(A^CCER)`` with
``A^CCER = −GAE(regret, δ)``. The loop is CleanRL's ``ppo_continuous_action.py`` (the environment
wrappers trimmed to the two the regret needs to see raw: no observation or reward normalisation);
the only line that is not PPO's is the one call that scores the whole rollout:

    regrets = rad_wrappers.regret(obs, actions, oracle, eps, k, seed=..., observation_space=...)

(torch tensors in, a torch tensor out, on the rollout's device). The oracle is the analytic Hopper
reward in Rust, so sampling, scoring and the reduction over ``num_steps × num_envs × K`` neighbours
are one call.

    python docs/examples/rad_ppo_hopper_functional.py                     # 50 000 steps (4.5 min on 2 busy cores here)
    python docs/examples/rad_ppo_hopper_functional.py --total-timesteps 256 --num-steps 128   # a smoke run

The last line printed is ``RESULT {json}``: the mean return of the episodes finished in the last
iterations, the last rollout's mean regret, the CCER weight and the last losses.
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
from torch.distributions.normal import Normal

import rad_wrappers as rw


@dataclass
class Args:
    seed: int = 1
    """seed of the envs, the networks and the neighbourhoods"""
    env_id: str = "Hopper-v5"
    """a MuJoCo locomotion env with an analytic oracle (Hopper, Walker2d, HalfCheetah, Ant v5)"""
    total_timesteps: int = 50_000
    """env steps over all members"""
    learning_rate: float = 3e-4
    """Adam learning rate (annealed linearly)"""
    num_envs: int = 1
    """vector-env members"""
    num_steps: int = 2048
    """steps per member per rollout"""
    gamma: float = 0.99
    """discount"""
    gae_lambda: float = 0.95
    """GAE lambda (both advantages)"""
    num_minibatches: int = 32
    """minibatches per epoch"""
    update_epochs: int = 10
    """epochs per rollout"""
    clip_coef: float = 0.2
    """PPO's surrogate clipping"""
    ent_coef: float = 0.0
    """entropy bonus"""
    vf_coef: float = 0.5
    """value-loss weight (the CCER critic's too)"""
    max_grad_norm: float = 0.5
    """gradient clipping"""
    eps: float = 3 / 255
    """neighbourhood radius (the paper's 3/255)"""
    k: int = 10
    """neighbours per step (the paper's K)"""
    ccer_weight_max: float = 0.8
    """weight w of the CCER advantage at the end of the ramp (the authors' q_weight)"""
    torch_threads: int = 1
    """CPU threads for torch (one is fastest for networks this small)"""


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


def layer_init(layer: nn.Linear, std: float = float(np.sqrt(2)), bias_const: float = 0.0) -> nn.Linear:
    torch.nn.init.orthogonal_(layer.weight, std)
    torch.nn.init.constant_(layer.bias, bias_const)
    return layer


def mlp(n_in: int, n_out: int, out_std: float) -> nn.Sequential:
    return nn.Sequential(layer_init(nn.Linear(n_in, 64)), nn.Tanh(), layer_init(nn.Linear(64, 64)), nn.Tanh(), layer_init(nn.Linear(64, n_out), std=out_std))


class Agent(nn.Module):
    """CleanRL's Gaussian actor and value critic, plus the CCER critic ``δ(z)`` (a network of its own)."""

    def __init__(self, obs_dim: int, act_dim: int) -> None:
        super().__init__()
        self.critic = mlp(obs_dim, 1, 1.0)
        self.ccer_critic = mlp(obs_dim, 1, 1.0)
        self.actor_mean = mlp(obs_dim, act_dim, 0.01)
        self.actor_logstd = nn.Parameter(torch.zeros(1, act_dim))

    def get_value(self, x: torch.Tensor) -> torch.Tensor:
        return self.critic(x)

    def get_regret_value(self, x: torch.Tensor) -> torch.Tensor:
        return self.ccer_critic(x)

    def get_action_and_value(self, x: torch.Tensor, action: torch.Tensor | None = None) -> tuple[torch.Tensor, ...]:
        mean = self.actor_mean(x)
        probs = Normal(mean, self.actor_logstd.expand_as(mean).exp())
        if action is None:
            action = probs.sample()
        return action, probs.log_prob(action).sum(1), probs.entropy().sum(1), self.critic(x)


def gae(rewards: torch.Tensor, values: torch.Tensor, dones: torch.Tensor, next_value: torch.Tensor, next_done: torch.Tensor, args: Args) -> torch.Tensor:
    """GAE(λ) advantages of a rollout ``[num_steps, num_envs]`` (CleanRL's recursion)."""
    advantages = torch.zeros_like(rewards)
    lastgaelam = torch.zeros_like(next_value)
    for t in reversed(range(args.num_steps)):
        nextnonterminal = 1.0 - (next_done if t == args.num_steps - 1 else dones[t + 1])
        nextvalues = next_value if t == args.num_steps - 1 else values[t + 1]
        delta = rewards[t] + args.gamma * nextvalues * nextnonterminal - values[t]
        advantages[t] = lastgaelam = delta + args.gamma * args.gae_lambda * nextnonterminal * lastgaelam
    return advantages


def normalise(x: torch.Tensor) -> torch.Tensor:
    return (x - x.mean()) / (x.std() + 1e-8)


def main(args: Args) -> dict[str, float]:
    batch_size = args.num_envs * args.num_steps
    minibatch_size = max(batch_size // args.num_minibatches, 1)
    num_iterations = max(args.total_timesteps // batch_size, 1)
    random.seed(args.seed)
    np.random.seed(args.seed)
    torch.manual_seed(args.seed)
    torch.set_num_threads(args.torch_threads)
    device = torch.device("cuda" if torch.cuda.is_available() else "cpu")

    envs = gym.wrappers.vector.RecordEpisodeStatistics(
        gym.vector.SyncVectorEnv(
            [lambda: gym.wrappers.ClipAction(gym.make(args.env_id))] * args.num_envs,
            autoreset_mode=gym.vector.AutoresetMode.SAME_STEP,  # CleanRL's convention: obs after a done is the reset obs
        )
    )
    space, act_space = envs.single_observation_space, envs.single_action_space
    assert isinstance(space, gym.spaces.Box) and isinstance(act_space, gym.spaces.Box)
    oracle = rw.oracles.for_env(gym.make(args.env_id), prefer="analytic")  # the analytic locomotion reward (a Rust kernel)
    obs_dim, act_dim = int(np.prod(space.shape)), int(np.prod(act_space.shape))
    agent = Agent(obs_dim, act_dim).to(device)
    optimizer = torch.optim.Adam(agent.parameters(), lr=args.learning_rate, eps=1e-5)
    low = torch.as_tensor(act_space.low, device=device)
    high = torch.as_tensor(act_space.high, device=device)

    obs = torch.zeros((args.num_steps, args.num_envs, obs_dim), device=device)
    actions = torch.zeros((args.num_steps, args.num_envs, act_dim), device=device)
    logprobs = torch.zeros((args.num_steps, args.num_envs), device=device)
    rewards = torch.zeros((args.num_steps, args.num_envs), device=device)
    dones = torch.zeros((args.num_steps, args.num_envs), device=device)
    values = torch.zeros((args.num_steps, args.num_envs), device=device)
    regret_values = torch.zeros((args.num_steps, args.num_envs), device=device)

    next_obs_np, _ = envs.reset(seed=args.seed)
    next_obs = torch.as_tensor(next_obs_np, dtype=torch.float32, device=device)
    next_done = torch.zeros(args.num_envs, device=device)
    episode_returns: list[float] = []
    stats: dict[str, float] = {}
    start = time.time()
    for iteration in range(1, num_iterations + 1):
        frac = 1.0 - (iteration - 1.0) / num_iterations
        optimizer.param_groups[0]["lr"] = frac * args.learning_rate
        for step in range(args.num_steps):
            obs[step], dones[step] = next_obs, next_done
            with torch.no_grad():
                action, logprob, _, value = agent.get_action_and_value(next_obs)
                regret_values[step] = agent.get_regret_value(next_obs).flatten()
            values[step], actions[step], logprobs[step] = value.flatten(), action, logprob
            next_obs_np, reward, terminations, truncations, infos = envs.step(action.cpu().numpy())
            next_done = torch.as_tensor(np.logical_or(terminations, truncations), dtype=torch.float32, device=device)
            rewards[step] = torch.as_tensor(reward, device=device).view(-1)
            next_obs = torch.as_tensor(next_obs_np, dtype=torch.float32, device=device)
            if "episode" in infos:
                episode_returns += [float(r) for r in infos["episode"]["r"][infos["_episode"]]]

        # The CCER regret of every step of the rollout in one call: torch in, torch out (on `device`).
        # The actions are those the env applied (ClipAction clips them); the regret's R(z, a) is the
        # oracle's own (the analytic Hopper reward is not exact), so `rewards` is not needed.
        regrets = rw.regret(
            obs.reshape(-1, obs_dim),
            torch.clamp(actions, low, high).reshape(-1, act_dim),
            oracle,
            args.eps,
            args.k,
            seed=args.seed * 1_000_003 + iteration,  # a fresh stream per rollout
            observation_space=space,
        ).reshape(args.num_steps, args.num_envs)

        with torch.no_grad():
            advantages = gae(rewards, values, dones, agent.get_value(next_obs).reshape(1, -1), next_done, args)
            regret_adv = gae(regrets, regret_values, dones, agent.get_regret_value(next_obs).reshape(1, -1), next_done, args)
        returns, regret_returns = advantages + values, regret_adv + regret_values
        weight = min(1.0, args.ccer_weight_max * (iteration / num_iterations))  # the linear ramp

        b_obs, b_actions, b_logprobs = obs.reshape(-1, obs_dim), actions.reshape(-1, act_dim), logprobs.reshape(-1)
        b_adv, b_ccer_adv = advantages.reshape(-1), -regret_adv.reshape(-1)  # A^CCER = −(δ(z, a) − δ(z))
        b_returns, b_regret_returns = returns.reshape(-1), regret_returns.reshape(-1)
        b_inds = np.arange(batch_size)
        for _ in range(args.update_epochs):
            np.random.shuffle(b_inds)
            for begin in range(0, batch_size, minibatch_size):
                mb = b_inds[begin : begin + minibatch_size]
                _, newlogprob, entropy, newvalue = agent.get_action_and_value(b_obs[mb], b_actions[mb])
                ratio = (newlogprob - b_logprobs[mb]).exp()
                mb_adv = normalise(b_adv[mb]) + weight * normalise(b_ccer_adv[mb])
                pg_loss = torch.max(-mb_adv * ratio, -mb_adv * torch.clamp(ratio, 1 - args.clip_coef, 1 + args.clip_coef)).mean()
                v_loss = 0.5 * ((newvalue.view(-1) - b_returns[mb]) ** 2).mean()
                ccer_loss = 0.5 * ((agent.get_regret_value(b_obs[mb]).view(-1) - b_regret_returns[mb]) ** 2).mean()
                loss = pg_loss - args.ent_coef * entropy.mean() + args.vf_coef * (v_loss + ccer_loss)
                optimizer.zero_grad()
                loss.backward()
                nn.utils.clip_grad_norm_(agent.parameters(), args.max_grad_norm)
                optimizer.step()
        stats = {
            "pg_loss": float(pg_loss.detach()),
            "v_loss": float(v_loss.detach()),
            "ccer_loss": float(ccer_loss.detach()),
            "mean_regret": float(regrets.mean()),
            "ccer_weight": weight,
        }
        recent = episode_returns[-10:]
        print(f"iteration {iteration}/{num_iterations}: return {np.mean(recent) if recent else float('nan'):.1f}, regret {stats['mean_regret']:.4f}")
    envs.close()
    recent = episode_returns[-10:]
    return {"steps": num_iterations * batch_size, "mean_return": float(np.mean(recent)) if recent else float("nan"),
            "episodes": len(episode_returns), "seconds": round(time.time() - start, 2), **stats}  # fmt: skip


if __name__ == "__main__":
    print("RESULT " + json.dumps(main(parse_args())))
