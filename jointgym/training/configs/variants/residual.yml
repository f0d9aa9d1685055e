# PPO choosing a residual action on energy-normalised observations.
jointgym/TwoBeam-normalized-v0:
  n_timesteps: !!float 2e6
  policy: MlpPolicy
  n_envs: 16
  normalize: "{'norm_obs': False, 'norm_reward': False}"
  policy_kwargs: "dict(net_arch=dict(pi=[64, 64], vf=[64, 64]), log_std_init=-1.0)"
  n_steps: 256
  batch_size: 1024
  gamma: 0.99
  gae_lambda: 0.95
  n_epochs: 10
  learning_rate: !!float 1e-4
  ent_coef: 0.0
  clip_range: 0.2
  env_wrapper:
    - jointgym.training.ppo.action_wrappers.ActionParametrization:
        kind: residual
