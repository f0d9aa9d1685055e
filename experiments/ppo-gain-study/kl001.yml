# the PPO study on Sensors (docs/training/ppo.md): the shipped config but for what the file name says
jointgym/TwoBeamSensors-v0:
  frames: 8
  updates: 50
  eval_every: 1
  learning_rate: 0.003
  n_epochs: 5
  log_std_init: -1.6
  n_envs: 1024
  group: 2
  batch_size: 1024
  target_kl: 0.01
