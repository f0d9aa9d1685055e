jointgym/BeamChain-v0:
  n_timesteps: 4000000
  policy: MlpPolicy
  n_envs: 64
  frame_stack: 8
  env_kwargs:
    reward: difference
  normalize: '{''norm_obs'': False, ''norm_reward'': False}'
  policy_kwargs: dict(net_arch=dict(pi=[64, 64], vf=[64, 64]), log_std_init=-2.0)
  n_steps: 250
  batch_size: 4000
  gamma: 1.0
  gae_lambda: 1.0
  n_epochs: 10
  learning_rate: 0.0003
  ent_coef: 0.0
  clip_range: 0.2
  vec_env_wrapper:
  - jointgym.training.ppo.action_wrappers.VecRewardScale:
      scale: 100
  env_wrapper:
  - jointgym.training.ppo.action_wrappers.ActionParametrization:
      kind: reading-residual
      res_base: 8
      res_gain: 3000
      repeat: 4
  callback:
  - jointgym.training.ppo.teacher.TeacherCallback:
      policy: learned
      iterations: 10
      epochs: 30
