# Atari (ALE/Pong-v5, ...): the harness's Atari stack (rad_wrappers.harness.make_env, the same for
# rad train and rad eval): Gymnasium's AtariPreprocessing (84x84 grey frames, frame skip 4 in all,
# noop reset), `frame_stack` = 4 frames stacked by the env, channel-first; training adds life-loss
# terminals and reward clipping. The Nature CNN. Appendix C: RAD-DRN learning rate 5e-4 on the
# same CNN; 1 000 episodes (~3 M frames) in the paper, which is far beyond a CPU.
ccer: {eps: 3/255, k: 10, norm: linf}
# No analytic reward here: the learned reward model (rad_wrappers.oracles.LearnedRewardModel)
# scores the neighbours; it trains every `train_every` steps to keep the cost down.
oracle: {train_every: 16, gradient_steps: 2, batch_size: 128}
n_envs: 1
frame_stack: 4
dqn:
  policy: CnnPolicy
  timesteps: {smoke: 2000, small: 1000000, paper: 3000000}
  kwargs: {learning_rate: 1.0e-4, buffer_size: 100000, learning_starts: 10000, batch_size: 32,
           gamma: 0.99, train_freq: 4, gradient_steps: 1, target_update_interval: 1000,
           exploration_fraction: 0.1, exploration_final_eps: 0.01, optimize_memory_usage: false}
rad-drn:
  policy: CnnPolicy
  timesteps: {smoke: 2000, small: 1000000, paper: 3000000}
  kwargs: {learning_rate: 5.0e-4, buffer_size: 100000, learning_starts: 10000, batch_size: 32,
           gamma: 0.99, train_freq: 4, gradient_steps: 1, target_update_interval: 1000,
           exploration_fraction: 0.1, exploration_final_eps: 0.01}
rad-drn-util:
  policy: CnnPolicy
  n_episodes: 500
  beta: 1.0
  kwargs: {learning_rate: 5.0e-4, learning_starts: 1000}
# PPO and RAD-PPO: the Nature CNN with linear heads (`net_arch: []`, SB3's PPO default for CnnPolicy),
# written out because RadPPO's own default is [256, 256] (appendix C); tests/test_train.py checks that
# every recipe gives RAD-PPO PPO's network.
ppo:
  policy: CnnPolicy
  timesteps: {smoke: 2048, small: 1000000, paper: 10000000}
  n_envs: 8
  kwargs: {n_steps: 128, n_epochs: 4, batch_size: 256, learning_rate: 2.5e-4, clip_range: 0.1,
           ent_coef: 0.01, vf_coef: 0.5, policy_kwargs: {net_arch: []}}
rad-ppo:
  policy: CnnPolicy
  timesteps: {smoke: 2048, small: 1000000, paper: 10000000}
  n_envs: 8
  kwargs: {n_steps: 128, n_epochs: 4, batch_size: 256, learning_rate: 2.5e-4, clip_range: 0.1,
           ent_coef: 0.01, vf_coef: 0.5, policy_kwargs: {net_arch: []}}
# Learned adversaries (`rad attack-train`, docs/adversary.md): they observe the victim's stacked
# frames through the Nature CNN. Neighbourhood: the paper's WC adversary (appendix C), a Q-learner
# over K neighbours, learning rate 0.05, 10 000 frames (the scan tries smaller rates: Adam at 0.05
# is aggressive for a CNN). Continuous / director: PPO with ATLA's settings (lr 3e-3, clip 0.2).
adversary-neighbourhood:
  algo: dqn
  timesteps: 10000
  env: {k: 10, norm: linf, sample_mode: sign, radius_scale: 1.2}
  scan: {learning_rates: [0.05, 5.0e-3, 5.0e-4], seeds: [0, 1], episodes: 10, eval_seed: 0}
  dqn:
    policy: CnnPolicy
    kwargs: {learning_rate: 0.05, buffer_size: 10000, learning_starts: 1000, batch_size: 32, gamma: 0.99,
             train_freq: 4, gradient_steps: 1, target_update_interval: 500, exploration_fraction: 0.3,
             exploration_final_eps: 0.01}
  ppo:
    policy: CnnPolicy
    kwargs: {n_steps: 512, batch_size: 64, n_epochs: 4, learning_rate: 3.0e-3, clip_range: 0.2, ent_coef: 0.0}
adversary-continuous:
  algo: ppo
  timesteps: 100000
  env: {norm: linf, radius_scale: 1.2}
  scan: {learning_rates: [3.0e-4, 1.0e-3, 3.0e-3], seeds: [0, 1], episodes: 10, eval_seed: 0}
  ppo:
    policy: CnnPolicy
    kwargs: {n_steps: 512, batch_size: 64, n_epochs: 4, learning_rate: 3.0e-3, clip_range: 0.2, ent_coef: 0.0}
adversary-director:
  algo: ppo
  timesteps: 100000
  env: {norm: linf, radius_scale: 1.2, director_steps: 1}
  scan: {learning_rates: [3.0e-4, 1.0e-3, 3.0e-3], seeds: [0, 1], episodes: 10, eval_seed: 0}
  ppo:
    policy: CnnPolicy
    kwargs: {n_steps: 512, batch_size: 64, n_epochs: 4, learning_rate: 3.0e-3, clip_range: 0.2, ent_coef: 0.0}
