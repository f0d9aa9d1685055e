jointgym/TwoBeamSensors-v0:
  n_timesteps: 300000
  policy: MlpPolicy
  n_envs: 16
  frame_stack: 8
  env_kwargs:
    reward: difference
  normalize: '{''norm_obs'': False, ''norm_reward'': False}'
  policy_kwargs: dict(net_arch=[64, 64])
  learning_rate: 0.0003
  buffer_size: 1000000
  batch_size: 256
  gamma: 0.99
  train_freq: 1
  gradient_steps: 4
  learning_starts: 5000
  ent_coef: auto_0.01
  target_entropy: -12.0
  vec_env_wrapper:
  - jointgym.training.ppo.action_wrappers.VecRewardScale:
      scale: 100
  env_wrapper:
  - jointgym.training.ppo.action_wrappers.ActionParametrization:
      kind: reading-gain
      res_base: 8
      res_gain: 2000
      repeat: 4
