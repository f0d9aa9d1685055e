jointgym/BeamChain-v0:
  frames: 1
  K2: 3000.0
  population: 16
  episodes: 16
  sigma: 0.3
  generations: 60
  eval_every: 10
  validation_episodes: 32
