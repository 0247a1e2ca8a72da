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
