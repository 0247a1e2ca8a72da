# dm-control suite through shimmy (dm_control/<domain>-<task>-v0: walker-walk, cheetah-run, hopper-hop,
# cartpole-swingup, ...): continuous actions in [-1, 1], so the Q-learning algorithms (dqn, rad-drn,
# rad-drn-util) do not apply. The env factory flattens the suite's Dict observation into one float64
# vector (FlattenObservation, keys sorted), as CleanRL does for these ids.
#
# PPO and RAD-PPO use the settings CleanRL benchmarks on every dm_control id
# (vwxyzjn/cleanrl, cleanrl/ppo_continuous_action.py defaults, run over the dm_control ids by
# benchmark/ppo.sh): one env, 2048-step rollouts, 32 minibatches (batch 64), 10 epochs, learning
# rate 3e-4 annealed linearly to 0, gamma 0.99, GAE lambda 0.95, clip 0.2, no entropy bonus, value
# coefficient 0.5, gradient norm 0.5, a [64, 64] tanh actor and critic, observations and rewards
# normalised (VecNormalize here, CleanRL's NormalizeObservation/NormalizeReward), 1 M steps.
# RAD-PPO takes the same settings: the CCER advantage is the only change.
# The CCER oracle is rad_wrappers.oracles.DmcReward (exact, analytic, docs/oracles-dmc.md) on the four
# suite tasks; rad_wrappers.oracles.for_env gives the learned model on other dm_control tasks.
ccer: {eps: 3/255, k: 10, norm: linf}
oracle: {train_every: 16, gradient_steps: 2, batch_size: 128}
n_envs: 1
ppo: &ppo
  policy: MlpPolicy
  normalize: true
  timesteps: {smoke: 2048, small: 500000, paper: 1000000}
  kwargs:
    n_steps: 2048
    batch_size: 64
    n_epochs: 10
    learning_rate: lin_3e-4
    gamma: 0.99
    gae_lambda: 0.95
    clip_range: 0.2
    ent_coef: 0.0
    vf_coef: 0.5
    max_grad_norm: 0.5
    policy_kwargs: {activation_fn: tanh, net_arch: {pi: [64, 64], vf: [64, 64]}}
rad-ppo: *ppo
# Learned adversaries (`rad attack-train`, docs/adversary.md): the MuJoCo recipe's settings (ATLA's PPO
# for the continuous and director kinds, the paper's WC DQN over K neighbours), as for any continuous control.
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
    normalize_reward: true
    kwargs: {n_steps: 2048, batch_size: 64, n_epochs: 10, learning_rate: 3.0e-3, gamma: 0.99, gae_lambda: 0.95,
             clip_range: 0.2, ent_coef: 0.0, policy_kwargs: {net_arch: [64, 64]}}
adversary-director:
  algo: ppo
  timesteps: 200000
  env: {norm: linf, radius_scale: 1.2, director_steps: 1}
  scan: {learning_rates: [3.0e-4, 1.0e-3, 3.0e-3], seeds: [0, 1], episodes: 10, eval_seed: 0}
  ppo:
    policy: MlpPolicy
    normalize_reward: true
    kwargs: {n_steps: 2048, batch_size: 64, n_epochs: 10, learning_rate: 3.0e-3, gamma: 0.99, gae_lambda: 0.95,
             clip_range: 0.2, ent_coef: 0.0, policy_kwargs: {net_arch: [64, 64]}}
