# SAC (stable-baselines3) per step on the readings, in rl-baselines3-zoo's format keyed by task id:
#   jointgym train --algo sac --config THIS --env jointgym/TwoBeamSensors-v0 --out OUT
# The env stack of per-step.yml (the difference reward against the tuned K-law, the reading-gain
# action held 4 control periods, the last 8 readings stacked and made amplitude-free, the reward
# times 100); SAC's actor and twin critics read the memory only (MlpPolicy: no privileged critic).
# The actor starts at mean action 0, the K-law. 16 envs, 4 gradient steps per vector step (one
# per 4 decisions), discount 0.99 over decisions, a replay buffer of 10^6 decisions.
# n_timesteps counts decisions. Results and what was tried: docs/training/ppo-per-step.md.
jointgym/TwoBeamSensors-v0: &sac
  n_timesteps: !!float 3e5
  policy: MlpPolicy
  n_envs: 16
  frame_stack: 8
  env_kwargs:
    reward: difference
  normalize: "{'norm_obs': False, 'norm_reward': False}"
  policy_kwargs: "dict(net_arch=[64, 64])"
  learning_rate: !!float 3e-4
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
jointgym/TwoBeamField-v0: *sac
# TwoBeam-v0 reads the modal state: the base law is the tuned K-law's K2 (as in per-step.yml), the
# linear term a law on the state; 5 action entries.
jointgym/TwoBeam-v0:
  <<: *sac
  target_entropy: -10.0
  env_wrapper:
    - jointgym.training.ppo.action_wrappers.ActionParametrization:
        kind: reading-gain
        res_base: 8
        res_gain: 6500
        repeat: 4
# The several-joint tasks: one entry per active joint on its own rate reading (reading-residual,
# K2 the task's tuned collocated K-law, as in per-step.yml); 3 action entries.
jointgym/BeamChainField-v0: &sac-chain
  <<: *sac
  target_entropy: -6.0
  env_wrapper:
    - jointgym.training.ppo.action_wrappers.ActionParametrization:
        kind: reading-residual
        res_base: 8
        res_gain: 1500
        repeat: 4
jointgym/BeamChain-v0:
  <<: *sac-chain
  env_wrapper:
    - jointgym.training.ppo.action_wrappers.ActionParametrization:
        kind: reading-residual
        res_base: 8
        res_gain: 3000
        repeat: 4
