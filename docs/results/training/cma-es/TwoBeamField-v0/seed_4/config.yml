jointgym/TwoBeamField-v0:
  frames: 8
  observer: kalman
  population: 32
  episodes: 32
  sigma: 0.3
  generations: 150
  eval_every: 10
