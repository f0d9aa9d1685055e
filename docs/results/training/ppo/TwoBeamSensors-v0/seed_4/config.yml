jointgym/TwoBeamSensors-v0:
  frames: 8
  n_envs: 1024
  group: 2
  updates: 150
  learning_rate: 0.003
  n_epochs: 5
  batch_size: 1024
  log_std_init: -1.6
  eval_every: 1
