# The readings-only CMA-ES gain on Field (no observer features), kept for comparison:
# its five seeds are in docs/results/training/cma-es/TwoBeamField-v0-readings-only/:
#   jointgym train --algo cma-es --config jointgym/training/configs/cma-es-readings-only.yml \
#       --seeds 0,1,2,3,4 --jobs 2 --out OUT
# The same law as cma-es.yml's Field entry on the last 8 readings alone, without the Kalman
# observer's features. Results: docs/training/cma-es.md.
jointgym/TwoBeamField-v0:
  frames: 8
  population: 32
  episodes: 32
  sigma: 0.3
  generations: 200
  eval_every: 10
