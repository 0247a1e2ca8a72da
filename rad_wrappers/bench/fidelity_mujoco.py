"""``python -m rad_wrappers.bench.fidelity_mujoco``: the fidelity table of docs/oracles-mujoco.md.

For each v5 locomotion env, rolls random actions (seeded) and compares
``MujocoLocomotionReward`` on the observation the action was taken in with the
reward the env paid for that step (:func:`rad_wrappers.oracles.measure_fidelity`).
"""

from __future__ import annotations

import argparse
from typing import Any

import gymnasium as gym
import numpy as np

from rad_wrappers.seeding import RandomActions
from rad_wrappers.oracles.fidelity import Fidelity, measure_fidelity
from rad_wrappers.oracles.mujoco import MujocoLocomotionReward


def run(steps: int = 5000, seed: int = 0) -> list[Fidelity]:
    """One :class:`Fidelity` per supported env, ``steps`` random-action steps each from ``seed``."""
    rows = []
    for env_id in MujocoLocomotionReward.supported_envs:
        env = gym.make(env_id)
        try:
            rows.append(measure_fidelity(env, MujocoLocomotionReward(env), steps=steps, seed=seed))
        finally:
            env.close()
    return rows


def term_check(env_id: str, steps: int = 5000, seed: int = 0) -> dict[str, Any]:
    """Where the error comes from, term by term, over ``steps`` random-action steps.

    Returns the correlation of the oracle's forward term (observed ``qvel[0]``) with
    the env's ``reward_forward``, and of the same term evaluated on the observation
    after the step; the steps where the healthy term judged on the observed state
    differs from the env's; and the largest difference between the env's
    ``reward_ctrl`` / ``reward_survive`` / ``reward_contact`` and the oracle's
    evaluated on the observation after the step (the state the env judges).
    """
    env = gym.make(env_id)
    oracle = MujocoLocomotionReward(env)
    random_action = RandomActions(env, seed)
    obs, _ = env.reset(seed=seed)
    fwd: list[tuple[float, float, float]] = []
    healthy_mismatch = 0
    post_diff: dict[str, float] = {}
    for _ in range(steps):
        action = random_action()
        next_obs, _, terminated, truncated, info = env.step(action)
        pre = oracle.terms(obs[None], action[None])
        post = oracle.terms(next_obs[None], action[None])
        fwd.append((info["reward_forward"], pre["reward_forward"][0], post["reward_forward"][0]))
        if "reward_survive" in pre:
            healthy_mismatch += int(pre["reward_survive"][0] != info["reward_survive"])
        for k in post:
            if k != "reward_forward":
                post_diff[k] = max(post_diff.get(k, 0.0), abs(float(post[k][0]) - float(info[k])))
        obs = next_obs
        if terminated or truncated:
            obs, _ = env.reset()
    env.close()
    f = np.asarray(fwd)
    return {
        "env_id": env_id,
        "forward_corr": float(np.corrcoef(f[:, 0], f[:, 1])[0, 1]),
        "forward_corr_post": float(np.corrcoef(f[:, 0], f[:, 2])[0, 1]),
        "healthy_mismatch": healthy_mismatch if "reward_survive" in post_diff else None,
        "post_diff": post_diff,
    }


def table(rows: list[Fidelity]) -> str:
    """The rows as a markdown table."""
    lines = [
        "| env | steps | episodes | correlation | max abs error | mean abs error | reward std |",
        "|---|---|---|---|---|---|---|",
    ]
    for f in rows:
        lines.append(
            f"| {f.env_id} | {f.steps} | {f.episodes} | {f.correlation:.3f} | {f.max_abs_error:.3f} "
            f"| {f.mean_abs_error:.3f} | {f.reward_std:.3f} |"
        )
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> None:
    """Prints the table."""
    parser = argparse.ArgumentParser(prog="python -m rad_wrappers.bench.fidelity_mujoco", description=__doc__)
    parser.add_argument("--steps", type=int, default=5000, help="random-action steps per env")
    parser.add_argument("--seed", type=int, default=0, help="seed of the env and the action space")
    args = parser.parse_args(argv)
    print(f"MujocoLocomotionReward vs env reward, random actions, seed {args.seed}\n")
    print(table(run(args.steps, args.seed)))
    print(f"\n## Term by term ({args.steps} steps, seed {args.seed})\n")
    print(
        "| env | forward corr (observed qvel[0]) | forward corr (qvel[0] after the step) "
        "| healthy mismatches | max diff on post-step obs: ctrl / survive / contact |"
    )
    print("|---|---|---|---|---|")
    for env_id in MujocoLocomotionReward.supported_envs:
        t = term_check(env_id, args.steps, args.seed)
        d = t["post_diff"]
        diffs = " / ".join(f"{d[k]:.1e}" if k in d else "—" for k in ("reward_ctrl", "reward_survive", "reward_contact"))
        mismatch = "—" if t["healthy_mismatch"] is None else str(t["healthy_mismatch"])
        print(f"| {env_id} | {t['forward_corr']:.3f} | {t['forward_corr_post']:.3f} | {mismatch} | {diffs} |")


if __name__ == "__main__":
    main()
