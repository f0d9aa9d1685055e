jointgym/BeamChain-v0:
  frames: 1
  K2: 3000.0
  n_envs: 512
  group: 2
  updates: 100
  learning_rate: 0.01
  n_epochs: 5
  batch_size: 512
  log_std_init: -1.6
  learn_std: false
  eval_every: 5
  validation_episodes: 32
