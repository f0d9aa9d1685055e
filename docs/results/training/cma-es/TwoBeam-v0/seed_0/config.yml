jointgym/TwoBeam-v0:
  frames: 1
  population: 16
  episodes: 32
  sigma: 0.3
  generations: 60
  eval_every: 5
