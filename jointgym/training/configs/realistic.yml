# PPO for the realistic tasks, in rl-baselines3-zoo's format keyed by task id:
#   jointgym train --config THIS --env jointgym/TwoBeamField-v0 --seeds 0,1,2,3,4 --out OUT
# The policy reads only the task's readings: the last 8 of them, stacked and made amplitude-free
# (frame_stack, jointgym.agents.memory). Its action is a residual on a collocated K-law computed
# from the task's own (noisy, late) theta_dot reading, N = 2000 r |theta_dot_read| 8^a
# (kind reading-residual; K2 = 2000 N/(m/s) is the best of 800-16000 on the training set
# random:32 seed 1 for both tasks); no clipped-LQR or clipped-LQG term. The critic is asymmetric
# (jointgym.agents.networks.AsymmetricCriticPolicy): at training time only it also reads the
# plant's true state, mu, the time gone and log(E/E_ref), and is energy-scaled. Monte-Carlo
# advantages (gamma = GAE lambda = 1) on whole 1 s episodes, one episode per env per rollout.
# Results and what was tried: docs/training/ppo-per-step.md.
jointgym/TwoBeamField-v0: &realistic
  n_timesteps: !!float 1e6
  policy: jointgym.agents.networks.AsymmetricCriticPolicy
  n_envs: 64
  frame_stack: 8
  normalize: "{'norm_obs': False, 'norm_reward': False}"
  policy_kwargs: "dict(net_arch=dict(pi=[64, 64], vf=[64, 64]), log_std_init=-2.0)"
  n_steps: 1000
  batch_size: 16000
  gamma: 1.0
  gae_lambda: 1.0
  n_epochs: 4
  learning_rate: !!float 1e-4
  ent_coef: 0.0
  clip_range: 0.2
  vec_env_wrapper:
    - jointgym.training.ppo.action_wrappers.VecRewardScale:
        scale: 100
  env_wrapper:
    - jointgym.training.ppo.action_wrappers.ActionParametrization:
        kind: reading-residual
        res_base: 8
        res_gain: 2000
jointgym/TwoBeamSensors-v0: *realistic
