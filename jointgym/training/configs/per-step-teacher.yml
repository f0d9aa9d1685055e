# Per-step PPO with a teacher at training time only, in rl-baselines3-zoo's format keyed by task id:
#   jointgym train --config THIS --env jointgym/TwoBeamSensors-v0 --seeds 0,1,2,3,4 --out OUT
# The shipped per-step recipe (per-step.yml: the difference reward, the reading-gain action held 4
# periods, the stacked readings, the asymmetric critic), preceded by DAgger from a teacher
# (callback jointgym.training.ppo.teacher.TeacherCallback): a shipped gain policy of the task, or
# its clipped-LQR on the plant's state (on Field and BeamChainField-v0 the full-state oracle);
# 10, 12 or 20 rounds of one episode per env, the first driven by the teacher, the others by the
# policy, each followed by 30 epochs fitting the policy's forces to the teacher's. The deployed
# policy is the network on the readings: it never reads the teacher, its observer or the state.
# Results and what was tried: docs/training/ppo-per-step.md.
# On Sensors the teacher is the shipped PPO gain (policy: ppo): its student scores lower on the
# validation set after the rounds (0.0893 against 0.0912 with the CMA-ES gain).
jointgym/TwoBeamSensors-v0: &teacher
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
  callback:
    - jointgym.training.ppo.teacher.TeacherCallback:
        policy: ppo
        iterations: 10
        epochs: 30
# On Field the teacher is the full-state oracle (clipped-LQR, which reads the plant's state; the
# policy never does) with a control weight R = 0.005, a third of the task's tuned one: its forces
# are nearer bang-bang and the student follows them more closely (seed 0's validation J after the
# rounds 0.0994 against 0.1020 with the tuned R = 0.015, 0.1011 with R = 0.002 at round 10, 0.1075
# with R = 0.06 at round 9; five seeds' final 0.0990-0.1007 against 0.1020-0.1038). 12 rounds of
# 256 episodes each (256 envs), then 2e5 decisions of PPO, which move the imitation little (with
# the tuned R, five seeds' final validation J 0.1020-0.1038 against 0.1044-0.1063 with 64 envs
# and 20 rounds, and 0.1069-0.1104 with the CMA-ES gain as teacher). The policy's memory holds
# the last 64 readings, which fit a teacher that sums the readings' history better (after the
# rounds with the CMA-ES gain: 0.1109 on the validation set, against 0.1119 with 32 and 0.1206
# with 8).
jointgym/TwoBeamField-v0:
  <<: *teacher
  frame_stack: 64
  n_envs: 256
  batch_size: 16000
  n_timesteps: !!float 2e5
  callback:
    - jointgym.training.ppo.teacher.TeacherCallback:
        policy: clipped-lqr:R=0.005
        iterations: 12
        epochs: 30
# The several-joint tasks: per-step.yml's chain recipe (one entry of the action per active joint,
# N_j = K2 r |theta_dot_j| 8^a_j on joint j's own rate reading, K2 the task's tuned K-law; the
# critic on the memory), the teacher the task's clipped-LQR (centralised, on the plant's state), 20
# rounds, then 1e6 decisions of PPO. On BeamChainField-v0 it is the full-state oracle, which reads
# the plant's true state at training time only: five seeds' final validation J 0.0839-0.0852
# against 0.0927-0.0952 with the shipped CMA-ES chain gain as teacher (10 rounds, 4e6 decisions).
jointgym/BeamChainField-v0: &chain
  <<: *teacher
  n_timesteps: !!float 1e6
  policy: MlpPolicy
  env_wrapper:
    - jointgym.training.ppo.action_wrappers.ActionParametrization:
        kind: reading-residual
        res_base: 8
        res_gain: 1500
        repeat: 4
  callback:
    - jointgym.training.ppo.teacher.TeacherCallback:
        policy: clipped-lqr
        iterations: 20
        epochs: 30
# BeamChain-v0 observes the modal state, so its clipped-LQR is realisable there: five seeds' final
# validation J 0.0652-0.0653 against 0.0699-0.0711 with the CMA-ES chain gain as teacher.
jointgym/BeamChain-v0:
  <<: *chain
  env_wrapper:
    - jointgym.training.ppo.action_wrappers.ActionParametrization:
        kind: reading-residual
        res_base: 8
        res_gain: 3000
        repeat: 4
# TwoBeam-v0 reads the plant's modal state: the base law is the tuned K-law's K2 (6500); the
# teacher is the CMA-ES gain on the state, which its student fits closely (loss 0.03).
jointgym/TwoBeam-v0:
  <<: *teacher
  env_wrapper:
    - jointgym.training.ppo.action_wrappers.ActionParametrization:
        kind: reading-gain
        res_base: 8
        res_gain: 6500
        repeat: 4
  callback:
    - jointgym.training.ppo.teacher.TeacherCallback:
        policy: cma-es
        iterations: 10
        epochs: 30
