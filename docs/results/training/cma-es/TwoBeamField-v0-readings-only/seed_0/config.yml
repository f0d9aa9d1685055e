jointgym/TwoBeamField-v0:
  frames: 8
  population: 32
  episodes: 32
  sigma: 0.3
  generations: 200
  eval_every: 10
