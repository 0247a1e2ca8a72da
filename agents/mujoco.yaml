# MuJoCo locomotion (Hopper-v5, Walker2d-v5, HalfCheetah-v5, Ant-v5): continuous actions, so the
# Q-learning algorithms (dqn, rad-drn, rad-drn-util) do not apply. Appendix C: RAD-PPO uses SB3's
# PPO defaults with a [256, 256] network; 200 000 frames suffice for the paper's MuJoCo runs.
ccer: {eps: 3/255, k: 10, norm: linf}
n_envs: 1
ppo:
  policy: MlpPolicy
  kwargs: {policy_kwargs: {net_arch: [256, 256]}}
rad-ppo:
  policy: MlpPolicy
  kwargs: {policy_kwargs: {net_arch: [256, 256]}}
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
