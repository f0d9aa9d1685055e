# Per-step PPO on the readings, in rl-baselines3-zoo's format keyed by task id:
#   jointgym train --config THIS --env jointgym/TwoBeamSensors-v0 --seeds 0,1,2,3,4 --out OUT
# The reward is the difference to a shadow plant under the task's tuned K-law on the same episode
# (env_kwargs reward: difference; jointgym.envs.reward): it takes the disturbance's variance out
# of the return. The policy decides every 4 control periods (env_wrapper repeat) from the last 8
# readings, stacked and made amplitude-free (frame_stack); its action is the K-law on the task's
# own theta_dot reading scaled by 8^a_0 plus a linear law on the current readings
# (kind reading-gain, N = 2000 r (|theta_dot_read| 8^a_0 + s Sum_i a_i z_i)): no model-based gain.
# The critic is asymmetric (jointgym.agents.networks.AsymmetricCriticPolicy): at training time only
# it also reads the plant's true state, mu, the time gone and log(E/E_ref). Monte-Carlo advantages
# (gamma = GAE lambda = 1) on whole 1 s episodes, one episode per env per rollout.
# n_timesteps counts the policy's decisions: the environment steps are 4 times as many.
# Results and what was tried: docs/training/ppo-per-step.md.
jointgym/TwoBeamSensors-v0: &per-step
  n_timesteps: !!float 4e6
  policy: jointgym.agents.networks.AsymmetricCriticPolicy
  n_envs: 64
  frame_stack: 8
  env_kwargs:
    reward: difference
  normalize: "{'norm_obs': False, 'norm_reward': False}"
  policy_kwargs: "dict(net_arch=dict(pi=[64, 64], vf=[64, 64]), log_std_init=-2.0)"
  n_steps: 250
  batch_size: 4000
  gamma: 1.0
  gae_lambda: 1.0
  n_epochs: 10
  learning_rate: !!float 3e-4
  ent_coef: 0.0
  clip_range: 0.2
  vec_env_wrapper:
    - jointgym.training.ppo.action_wrappers.VecRewardScale:
        scale: 100
  env_wrapper:
    - jointgym.training.ppo.action_wrappers.ActionParametrization:
        kind: reading-gain
        res_base: 8
        res_gain: 2000
        repeat: 4
jointgym/TwoBeamField-v0: *per-step
# TwoBeam-v0 reads the plant's modal state: the linear term is a law on the state, the base law
# the tuned K-law's K2 (jointgym/policies/tuned/TwoBeam-v0.json); it trains twice as long.
jointgym/TwoBeam-v0:
  <<: *per-step
  n_timesteps: !!float 8e6
  env_wrapper:
    - jointgym.training.ppo.action_wrappers.ActionParametrization:
        kind: reading-gain
        res_base: 8
        res_gain: 6500
        repeat: 4
# The several-joint tasks: one entry of the action per active joint, N_j = K2 r |theta_dot_j| 8^a_j
# on joint j's own rate reading (kind reading-residual, K2 the task's tuned collocated K-law:
# jointgym/policies/tuned/<task>.json), the same memory, hold and Monte-Carlo advantages; the
# critic reads the memory too (MlpPolicy). 1e7 decisions (4e7 control periods).
jointgym/BeamChainField-v0: &chain
  <<: *per-step
  n_timesteps: !!float 1e7
  policy: MlpPolicy
  env_wrapper:
    - jointgym.training.ppo.action_wrappers.ActionParametrization:
        kind: reading-residual
        res_base: 8
        res_gain: 1500
        repeat: 4
jointgym/BeamChain-v0:
  <<: *chain
  env_wrapper:
    - jointgym.training.ppo.action_wrappers.ActionParametrization:
        kind: reading-residual
        res_base: 8
        res_gain: 3000
        repeat: 4
