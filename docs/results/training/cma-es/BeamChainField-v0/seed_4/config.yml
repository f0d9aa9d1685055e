jointgym/BeamChainField-v0:
  frames: 4
  K2: 1500.0
  population: 24
  episodes: 16
  sigma: 0.3
  generations: 100
  eval_every: 10
  validation_episodes: 32
