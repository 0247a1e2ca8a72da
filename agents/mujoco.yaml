# MuJoCo locomotion (Hopper-v5, Walker2d-v5, HalfCheetah-v5, Ant-v5): continuous actions, so the
# Q-learning algorithms (dqn, rad-drn, rad-drn-util) do not apply. RAD-PPO takes PPO's settings: the
# CCER advantage is the only change. `timesteps` is the training budget of each `rad bench --budget`.
# The network is written out: with `kwargs: {}` (this file from 2026-12-18 to 2026-12-25) PPO got SB3's
# [64, 64] and RAD-PPO its own default, [256, 256], so the Hopper and Walker2d RAD-PPOs docs/results.md
# measured then trained a network 4x wider than their PPO's (tests/test_train.py now checks every recipe).
# - The default (Hopper, Walker2d, Ant) is SB3's PPO defaults under VecNormalize, the settings of CleanRL's
#   ppo_continuous_action.py (2048-step rollouts, 64-sample minibatches, 10 epochs, lr 3e-4, gamma 0.99,
#   GAE 0.95, clip 0.2, a tanh [64, 64] actor and critic). The RL Zoo's tuned Hopper-v3 and Walker2d-v3
#   settings (512-step rollouts, 20 epochs, ReLU [256, 256], log_std_init -2) left every Hopper-v5 run here
#   (PPO and RAD-PPO, seeds 0 and 1) in the "stand still" optimum (~1 000 return) and a Walker2d-v5 PPO at
#   536; with SB3's defaults Walker2d PPO reached 2 016 (seed 0) and 4 163 (seed 1) in evaluation
#   (docs/results.md).
# - HalfCheetah-v5 keeps the RL Zoo's tuned settings (DLR-RM/rl-baselines3-zoo hyperparams/ppo.yml,
#   HalfCheetah-v3), written out in full in `envs:`; they reached 6 250 (PPO) and 6 786 (RAD-PPO) here.
ccer: {eps: 3/255, k: 10, norm: linf}
# Training scores the neighbours with the analytic oracle (Rust, fused with the sampling; +31-38 % on a
# Hopper step), not for_env's default simulation oracle (exact up to the clipped velocities, but ~7.2x a
# Hopper step at K = 10: docs/oracles-mujoco.md), except on Hopper-v5 and Walker2d-v5: on Hopper
# RAD-PPO reached 1 144 with the analytic oracle and 2 965 with the simulation one (same settings and
# seed; docs/results.md), so Hopper's entry below takes the simulation oracle, and Walker2d's follows it
# (its RAD-PPO with it reached 950 and 1 082 at seeds 0 and 1 on [256, 256], 2 564 at seed 1 on [64, 64]:
# not competent; with `kwargs: {terminal_regret: bootstrap}` in a RAD-PPO section of its own, 5 372 at
# seed 1, one seed, so RadPPO's default, the paper's zero regret after a fall, stays here). PPO does not
# read the oracle.
oracle: {prefer: analytic}
n_envs: 1
ppo: &ppo
  policy: MlpPolicy
  normalize: true
  timesteps: {smoke: 2048, small: 1000000, paper: 1000000}
  kwargs: {policy_kwargs: {net_arch: {pi: [64, 64], vf: [64, 64]}}}
  envs:
    Hopper-v5:
      oracle: {prefer: simulation}
    Walker2d-v5:
      oracle: {prefer: simulation}
    HalfCheetah-v5:
      kwargs: {batch_size: 64, n_steps: 512, gamma: 0.98, learning_rate: 2.0633e-05, ent_coef: 0.000401762,
               clip_range: 0.1, n_epochs: 20, gae_lambda: 0.92, max_grad_norm: 0.8, vf_coef: 0.58096,
               policy_kwargs: {log_std_init: -2, ortho_init: false, activation_fn: relu,
                               net_arch: {pi: [256, 256], vf: [256, 256]}}}
rad-ppo: *ppo
# Learned adversaries (`rad attack-train`, docs/adversary.md). Continuous (SA-PPO's optimal attack)
# and director (PA-AD): PPO with ATLA's settings (huanzhang12/ATLA_robust_RL,
# src/config_hopper_atla_ppo.json: adversary learning rate 3e-3, clip 0.2, entropy 0, 2048 steps
# per rollout, 32 minibatches, 10 epochs, gamma 0.99, lambda 0.95, a [64, 64] tanh network: SB3's
# default activation for PPO). ATLA's
# scan for Hopper (configs/attack_ppo_hopper_scan.py) is lr {3e-4, 1e-3, 3e-3} x clip {0.2, 0.4} x
# entropy {0, 1e-5, 3e-5, 1e-4, 3e-4, 1e-3} x anneal over 1 M steps; ours is lr x seed on 200 000.
# Neighbourhood: the paper's WC adversary (appendix C): a DQN over K neighbours (its actions are
# Discrete(K) whatever the victim's), learning rate 0.05, 10 000 frames; --algo ppo uses ATLA's PPO.
adversary-neighbourhood:
  algo: dqn
  timesteps: 10000
  env: {k: 10, norm: linf, sample_mode: sign, radius_scale: 1.2}
  scan: {learning_rates: [0.05, 5.0e-3, 5.0e-4], seeds: [0, 1], episodes: 10, eval_seed: 0}
  dqn:
    policy: MlpPolicy
    kwargs: {learning_rate: 0.05, buffer_size: 10000, learning_starts: 500, batch_size: 64, gamma: 0.99,
             train_freq: 1, gradient_steps: 1, target_update_interval: 250, exploration_fraction: 0.3,
             exploration_final_eps: 0.05, policy_kwargs: {net_arch: [64]}}
  ppo:
    policy: MlpPolicy
    kwargs: {n_steps: 2048, batch_size: 64, n_epochs: 10, learning_rate: 3.0e-3, gamma: 0.99, gae_lambda: 0.95,
             clip_range: 0.2, ent_coef: 0.0, policy_kwargs: {net_arch: [64, 64]}}
adversary-continuous:
  algo: ppo
  timesteps: 200000
  env: {norm: linf, radius_scale: 1.2}
  scan: {learning_rates: [3.0e-4, 1.0e-3, 3.0e-3], seeds: [0, 1], episodes: 10, eval_seed: 0}
  ppo:
    policy: MlpPolicy
    normalize_reward: true   # ATLA's norm_rewards: returns
    kwargs: {n_steps: 2048, batch_size: 64, n_epochs: 10, learning_rate: 3.0e-3, gamma: 0.99, gae_lambda: 0.95,
             clip_range: 0.2, ent_coef: 0.0, policy_kwargs: {net_arch: [64, 64]}}
adversary-director:
  algo: ppo
  timesteps: 200000
  env: {norm: linf, radius_scale: 1.2, director_steps: 1}
  scan: {learning_rates: [3.0e-4, 1.0e-3, 3.0e-3], seeds: [0, 1], episodes: 10, eval_seed: 0}
  ppo:
    policy: MlpPolicy
    normalize_reward: true   # ATLA's norm_rewards: returns
    kwargs: {n_steps: 2048, batch_size: 64, n_epochs: 10, learning_rate: 3.0e-3, gamma: 0.99, gae_lambda: 0.95,
             clip_range: 0.2, ent_coef: 0.0, policy_kwargs: {net_arch: [64, 64]}}
