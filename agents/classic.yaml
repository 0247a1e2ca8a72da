# Classic control (CartPole-v1, Acrobot-v1, MountainCar-v0, Pendulum-v1, ...).
# Keys: `ccer` (the neighbourhood of the regret signal), `n_envs`, and per algorithm the
# policy and keyword arguments of the SB3 class. `rad train --set algo.key=value` overrides any.
ccer: {eps: 3/255, k: 10, norm: linf}
# No analytic reward here: the learned reward model (rad_wrappers.oracles.LearnedRewardModel)
# scores the neighbours; it trains every `train_every` steps to keep the cost down.
oracle: {train_every: 16, gradient_steps: 2, batch_size: 128}
n_envs: 1
dqn:
  policy: MlpPolicy
  kwargs: {learning_rate: 1.0e-3, buffer_size: 50000, learning_starts: 1000, batch_size: 64,
           gamma: 0.99, train_freq: 4, gradient_steps: 1, target_update_interval: 500,
           exploration_fraction: 0.2, exploration_final_eps: 0.05, policy_kwargs: {net_arch: [64, 64]}}
rad-drn:
  # Appendix C: learning rate 5e-4, one 64-unit hidden layer.
  policy: MlpPolicy
  kwargs: {learning_rate: 5.0e-4, buffer_size: 50000, learning_starts: 1000, batch_size: 64,
           gamma: 0.99, train_freq: 4, gradient_steps: 1, target_update_interval: 500,
           exploration_fraction: 0.2, exploration_final_eps: 0.05, policy_kwargs: {net_arch: [64]}}
rad-drn-util:
  policy: MlpPolicy
  n_episodes: 500
  beta: 1.0
  kwargs: {learning_rate: 5.0e-4, learning_starts: 200, policy_kwargs: {net_arch: [64]}}
ppo:
  policy: MlpPolicy
  n_envs: 4
  kwargs: {n_steps: 256, batch_size: 64, n_epochs: 10, learning_rate: 3.0e-4, gamma: 0.99,
           policy_kwargs: {net_arch: [64, 64]}}
rad-ppo:
  policy: MlpPolicy
  n_envs: 4
  kwargs: {n_steps: 256, batch_size: 64, n_epochs: 10, learning_rate: 3.0e-4, gamma: 0.99,
           policy_kwargs: {net_arch: [64, 64]}}
