jointgym/BeamChainField-v0:
  frames: 4
  K2: 1500.0
  n_envs: 512
  group: 2
  updates: 100
  learning_rate: 0.003
  n_epochs: 5
  batch_size: 512
  log_std_init: -1.6
  eval_every: 5
  validation_episodes: 32
