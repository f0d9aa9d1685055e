# Off-the-shelf PPO on raw newtons, as a new user would try it (8 envs, 64x64, SB3 defaults).
jointgym/TwoBeam-v0:
  n_timesteps: !!float 1e6
  policy: MlpPolicy
  n_envs: 8
  normalize: "{'norm_obs': True, 'norm_reward': False}"
  env_kwargs:
    obs: full
  env_wrapper:
    - jointgym.training.ppo.action_wrappers.ActionParametrization:
        kind: force
