# PPO choosing a residual on the paper's law, N = 6000 r |theta_dot| * 16^a, on energy-normalised
# observations, with the fixes of docs/training/ppo-per-step.md: 0.3 s training episodes (one per
# rollout), reward x 100, Monte-Carlo advantages (gamma 1, GAE lambda 1) and a critic homogeneous
# in the energy (V = E/E_ref * MLP). Seed 0, suite J/paper (final / best validation checkpoint):
#   jointgym train --config THIS --seed 0 --out R6                          6.0e6 steps, 343 s: 0.851 / 0.828
#   jointgym train --config THIS --seed 0 --resume R6 --timesteps 12e6 --out R12   +413 s: 0.776 / 0.763
#   jointgym train --config THIS --seed 0 --resume R12 --timesteps 20e6 --out R20  +572 s: 0.770 / 0.757
# (each resume restarts lin_3e-4 at 3e-4 * (1 - done/total)); 22 min in all. docs/training/ppo-per-step.md
jointgym/TwoBeam-normalized-v0:
  n_timesteps: !!float 6e6
  policy: jointgym.agents.networks.EnergyScaledValuePolicy
  n_envs: 64
  normalize: "{'norm_obs': False, 'norm_reward': False}"
  policy_kwargs: "dict(net_arch=dict(pi=[64, 64], vf=[64, 64]), log_std_init=-1.5)"
  n_steps: 300
  batch_size: 4800
  gamma: 1.0
  gae_lambda: 1.0
  n_epochs: 10
  learning_rate: lin_3e-4
  ent_coef: 0.0
  clip_range: 0.2
  env_kwargs:
    T: 0.3
  vec_env_wrapper:
    - jointgym.training.ppo.action_wrappers.VecRewardScale:
        scale: 100
  env_wrapper:
    - jointgym.training.ppo.action_wrappers.ActionParametrization:
        kind: residual
        lqr_shaping: 0.0
        res_base: 16
