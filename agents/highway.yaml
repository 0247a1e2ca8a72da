# highway-env (highway-fast-v0, merge-v0, roundabout-v0, intersection-v0): Kinematics
# observations, discrete meta-actions. DQN follows highway-env's own recommended SB3 settings
# (a [256, 256] MLP, short discount, frequent target updates); RAD-DRN the paper's appendix C.
ccer: {eps: 3/255, k: 10, norm: linf}
n_envs: 1
dqn:
  policy: MlpPolicy
  timesteps: {smoke: 1000, small: 20000, paper: 50000, demo: 10000}
  kwargs: {learning_rate: 5.0e-4, buffer_size: 15000, learning_starts: 200, batch_size: 32,
           gamma: 0.8, train_freq: 1, gradient_steps: 1, target_update_interval: 50,
           exploration_fraction: 0.7, policy_kwargs: {net_arch: [256, 256]}}
rad-drn:
  policy: MlpPolicy
  timesteps: {smoke: 1000, small: 20000, paper: 50000, demo: 10000}
  kwargs: {learning_rate: 5.0e-4, buffer_size: 15000, learning_starts: 200, batch_size: 32,
           gamma: 0.8, train_freq: 1, gradient_steps: 1, target_update_interval: 50,
           exploration_fraction: 0.7, policy_kwargs: {net_arch: [64]}}
rad-drn-util:
  policy: MlpPolicy
  n_episodes: 500
  beta: 1.0
  kwargs: {learning_rate: 5.0e-4, learning_starts: 100, gamma: 0.8, policy_kwargs: {net_arch: [64]}}
ppo:
  # Appendix C: SB3's PPO defaults with a [256, 256] network.
  policy: MlpPolicy
  timesteps: {smoke: 1024, small: 20000, paper: 50000}
  kwargs: {policy_kwargs: {net_arch: [256, 256]}}
rad-ppo:
  policy: MlpPolicy
  timesteps: {smoke: 1024, small: 20000, paper: 50000}
  kwargs: {policy_kwargs: {net_arch: [256, 256]}}
# Learned adversaries (`rad attack-train`, docs/adversary.md). Neighbourhood: the paper's WC
# adversary (appendix C): a Q-learner over K neighbours of radius 1.2 x the victim's training eps,
# learning rate 0.05, 10 000 frames, the victim's observation perturbed at every step.
# Continuous / director: PPO with ATLA's adversary settings (lr 3e-3, clip 0.2, entropy 0).
adversary-neighbourhood:
  algo: dqn
  timesteps: 10000
  env: {k: 10, norm: linf, sample_mode: sign, radius_scale: 1.2}
  scan: {learning_rates: [0.05, 5.0e-3, 5.0e-4], seeds: [0, 1], episodes: 10, eval_seed: 0}
  dqn:
    policy: MlpPolicy
    kwargs: {learning_rate: 0.05, buffer_size: 10000, learning_starts: 200, batch_size: 32, gamma: 0.8,
             train_freq: 1, gradient_steps: 1, target_update_interval: 50, exploration_fraction: 0.5,
             policy_kwargs: {net_arch: [64]}}
  ppo:
    policy: MlpPolicy
    kwargs: {n_steps: 512, batch_size: 64, n_epochs: 10, learning_rate: 3.0e-3, gamma: 0.8,
             clip_range: 0.2, ent_coef: 0.0, policy_kwargs: {net_arch: [64, 64]}}
adversary-continuous:
  algo: ppo
  timesteps: 20000
  env: {norm: linf, radius_scale: 1.2}
  scan: {learning_rates: [3.0e-4, 1.0e-3, 3.0e-3], seeds: [0, 1], episodes: 10, eval_seed: 0}
  ppo:
    policy: MlpPolicy
    kwargs: {n_steps: 512, batch_size: 64, n_epochs: 10, learning_rate: 3.0e-3, gamma: 0.8,
             clip_range: 0.2, ent_coef: 0.0, policy_kwargs: {net_arch: [64, 64]}}
adversary-director:
  algo: ppo
  timesteps: 20000
  env: {norm: linf, radius_scale: 1.2, director_steps: 1}
  scan: {learning_rates: [3.0e-4, 1.0e-3, 3.0e-3], seeds: [0, 1], episodes: 10, eval_seed: 0}
  ppo:
    policy: MlpPolicy
    kwargs: {n_steps: 512, batch_size: 64, n_epochs: 10, learning_rate: 3.0e-3, gamma: 0.8,
             clip_range: 0.2, ent_coef: 0.0, policy_kwargs: {net_arch: [64, 64]}}
