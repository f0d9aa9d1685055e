# jointgym sweep: best trial 3 of study 'sweep', mean validation J 0.13832 over 2 seeds
jointgym/TwoBeamField-v0:
  n_timesteps: 128000
  policy: jointgym.agents.networks.AsymmetricCriticPolicy
  n_envs: 64
  frame_stack: 4
  normalize: '{''norm_obs'': False, ''norm_reward'': False}'
  policy_kwargs: dict(net_arch=dict(pi=[64, 64], vf=[64, 64]), log_std_init=-2.0)
  n_steps: 1000
  batch_size: 16000
  gamma: 1.0
  gae_lambda: 1.0
  n_epochs: 4
  learning_rate: 0.0003387667037436458
  ent_coef: 0.0
  clip_range: 0.2
  env_wrapper:
  - jointgym.training.ppo.action_wrappers.ActionParametrization:
      kind: reading-residual
      res_base: 25.14379656481875
      res_gain: 2411.367928828669
  vec_env_wrapper:
  - jointgym.training.ppo.action_wrappers.VecRewardScale:
      scale: 100
