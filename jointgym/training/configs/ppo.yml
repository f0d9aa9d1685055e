# PPO hyperparameters for jointgym, in rl-baselines3-zoo's format (keyed by env id).
# `jointgym train` reads this file by default; rl-baselines3-zoo too (`python -m rl_zoo3.train --algo ppo
# --env jointgym/TwoBeam-normalized-v0 --gym-packages jointgym --conf-file THIS`). The id sets
# obs="normalized" itself, so the zoo's evaluation env (built without env_kwargs) matches.
# A learned residual on the clipped-LQR force (docs/learned.md, "PPO with per-step actions").
jointgym/TwoBeam-normalized-v0:
  n_timesteps: !!float 1e6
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
        kind: lqr-residual
