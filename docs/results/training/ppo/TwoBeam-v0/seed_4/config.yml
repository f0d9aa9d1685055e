jointgym/TwoBeam-v0:
  frames: 1
  n_envs: 1024
  group: 2
  updates: 150
  learning_rate: 0.01
  n_epochs: 5
  batch_size: 1024
  log_std_init: -1.6
  learn_std: false
  eval_every: 1
