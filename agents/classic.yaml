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
  timesteps: {smoke: 2000, small: 50000, paper: 100000}
  kwargs: {learning_rate: 1.0e-3, buffer_size: 50000, learning_starts: 1000, batch_size: 64,
           gamma: 0.99, train_freq: 4, gradient_steps: 1, target_update_interval: 500,
           exploration_fraction: 0.2, exploration_final_eps: 0.05, policy_kwargs: {net_arch: [64, 64]}}
  envs:
    # rad/RiskyPath-v0 (docs/rad-drn.md): observations in cell units, so the neighbourhood is the road's
    # design radius (0.75 cells), drawn at the ball's corners (mode sign: K = 10 samples miss the worst
    # neighbour with probability 2^-10); the settings of the runs measured there. RAD-DRN's oracle is the
    # env's exact reward_of (rad_wrappers.oracles.for_env picks it).
    rad/RiskyPath-v0: &risky
      timesteps: {smoke: 2000, small: 12000, paper: 12000, demo: 8000}
      ccer: {eps: 0.75, k: 10, norm: linf, mode: sign}
      kwargs: {learning_rate: 5.0e-4, buffer_size: 12000, learning_starts: 500, batch_size: 64, gamma: 0.99, train_freq: 1,
               gradient_steps: 1, target_update_interval: 200, exploration_fraction: 0.5, exploration_final_eps: 0.1,
               policy_kwargs: {net_arch: [64]}}
rad-drn:
  # Appendix C: learning rate 5e-4, one 64-unit hidden layer.
  policy: MlpPolicy
  timesteps: {smoke: 2000, small: 50000, paper: 100000}
  kwargs: {learning_rate: 5.0e-4, buffer_size: 50000, learning_starts: 1000, batch_size: 64,
           gamma: 0.99, train_freq: 4, gradient_steps: 1, target_update_interval: 500,
           exploration_fraction: 0.2, exploration_final_eps: 0.05, policy_kwargs: {net_arch: [64]}}
  envs:
    rad/RiskyPath-v0: *risky
rad-drn-util:
  policy: MlpPolicy
  n_episodes: 500
  beta: 1.0
  kwargs: {learning_rate: 5.0e-4, learning_starts: 200, policy_kwargs: {net_arch: [64]}}
  envs:
    rad/RiskyPath-v0:
      ccer: {eps: 0.75, k: 10, norm: linf, mode: sign}
      kwargs: {learning_rate: 5.0e-4, learning_starts: 100, gamma: 0.99, policy_kwargs: {net_arch: [64]}}
# PPO and RAD-PPO: the RL Zoo's tuned CartPole-v1 settings (rl-baselines3-zoo hyperparams/ppo.yml:
# 8 envs, 32-step rollouts, 20 epochs, linear learning-rate and clip schedules, 100 000 steps).
# The network is written out: RadPPO's own default is [256, 256] (appendix C), SB3's PPO's [64, 64],
# and RAD-PPO must train PPO's network (tests/test_train.py checks every recipe).
ppo: &ppo
  policy: MlpPolicy
  n_envs: 8
  timesteps: {smoke: 2048, small: 100000, paper: 100000}
  kwargs: {n_steps: 32, batch_size: 256, gae_lambda: 0.8, gamma: 0.98, n_epochs: 20, ent_coef: 0.0,
           learning_rate: lin_1.0e-3, clip_range: lin_0.2, policy_kwargs: {net_arch: [64, 64]}}
rad-ppo: *ppo
# Learned adversaries (`rad attack-train`, docs/adversary.md): one section per AdversaryEnv kind,
# with the default algorithm, the AdversaryEnv options (`env`), the default budget and the
# `--scan` grid (learning rates x seeds, each member evaluated over `episodes` episodes).
# Neighbourhood: the paper's WC adversary (appendix C), a Q-learner over K neighbours of the
# radius 1.2 x the victim's training eps, learning rate 0.05, 10 000 frames.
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
    n_envs: 4
    kwargs: {n_steps: 256, batch_size: 64, n_epochs: 10, learning_rate: 3.0e-3, gamma: 0.99, gae_lambda: 0.95,
             clip_range: 0.2, ent_coef: 0.0, policy_kwargs: {net_arch: [64, 64]}}
# Continuous (SA-PPO's optimal attack) and director (PA-AD): PPO with ATLA's adversary settings as
# the starting point (huanzhang12/ATLA_robust_RL configs: adversary learning rate 3e-3, clip 0.2,
# entropy 0; its scan: lr {3e-4, 1e-3, 3e-3} x clip {0.2, 0.4} x entropy 0..1e-3), on a budget a CPU affords.
adversary-continuous:
  algo: ppo
  timesteps: 50000
  env: {norm: linf, radius_scale: 1.2}
  scan: {learning_rates: [3.0e-4, 1.0e-3, 3.0e-3], seeds: [0, 1], episodes: 10, eval_seed: 0}
  ppo:
    policy: MlpPolicy
    n_envs: 4
    kwargs: {n_steps: 512, batch_size: 64, n_epochs: 10, learning_rate: 3.0e-3, gamma: 0.99, gae_lambda: 0.95,
             clip_range: 0.2, ent_coef: 0.0, policy_kwargs: {net_arch: [64, 64]}}
adversary-director:
  algo: ppo
  timesteps: 50000
  env: {norm: linf, radius_scale: 1.2, director_steps: 1}
  scan: {learning_rates: [3.0e-4, 1.0e-3, 3.0e-3], seeds: [0, 1], episodes: 10, eval_seed: 0}
  ppo:
    policy: MlpPolicy
    n_envs: 4
    kwargs: {n_steps: 512, batch_size: 64, n_epochs: 10, learning_rate: 3.0e-3, gamma: 0.99, gae_lambda: 0.95,
             clip_range: 0.2, ent_coef: 0.0, policy_kwargs: {net_arch: [64, 64]}}
