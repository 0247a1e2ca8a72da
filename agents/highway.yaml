# highway-env (highway-fast-v0, merge-v0, roundabout-v0, intersection-v0): Kinematics
# observations, discrete meta-actions. DQN follows highway-env's own recommended SB3 settings
# (a [256, 256] MLP, short discount, frequent target updates); RAD-DRN the paper's appendix C.
ccer: {eps: 3/255, k: 10, norm: linf}
n_envs: 1
dqn:
  policy: MlpPolicy
  kwargs: {learning_rate: 5.0e-4, buffer_size: 15000, learning_starts: 200, batch_size: 32,
           gamma: 0.8, train_freq: 1, gradient_steps: 1, target_update_interval: 50,
           exploration_fraction: 0.7, policy_kwargs: {net_arch: [256, 256]}}
rad-drn:
  policy: MlpPolicy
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
  kwargs: {policy_kwargs: {net_arch: [256, 256]}}
rad-ppo:
  policy: MlpPolicy
  kwargs: {policy_kwargs: {net_arch: [256, 256]}}
