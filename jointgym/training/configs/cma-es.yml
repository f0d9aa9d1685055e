# CMA-ES for the learned gain policy (jointgym.agents.gain), keyed by task id:
#   jointgym train --algo cma-es --env jointgym/TwoBeamField-v0 --seeds 0,1,2,3,4 --out OUT
# N = clip(G (w . z) sgn(u . z), 0, N_max) on the memory z: the last `frames` observations
# (and, with `filters`, low-passed readings; with `observer: kalman`, the nominal model's Kalman
# estimate of the modal state propagated over the delay, fixed features; Field's readings-only
# gain without the observer: cma-es-readings-only.yml),
# w and u searched by CMA-ES from the K-law K2 = 2000 (jointgym.training.cma_es); each generation
# scores `population` candidates on the same `episodes` fresh episodes; `restarts` searches run
# one after another and the run keeps the mean that scored best on `validation_episodes`
# (random:<n> seed 7). Results and what was tried: docs/training/cma-es.md.
# On the several-joint tasks (jointgym/BeamChain*-v0) the law is the centralised chain gain
# (jointgym.agents.gain on several joints): every active joint's w_j, u_j on the whole structure's stacked
# observations, from the collocated K-law with gain scale K2 [N/(m/s)]; the validation set is
# the task's episodes of reset(seed=7). Results: docs/beam-chain.md.
jointgym/TwoBeamField-v0:
  frames: 8
  observer: kalman
  population: 32
  episodes: 32
  sigma: 0.3
  generations: 150
  eval_every: 10
jointgym/TwoBeamSensors-v0:
  frames: 8
  population: 32
  episodes: 32
  sigma: 0.3
  generations: 150
  eval_every: 10
jointgym/TwoBeam-v0:
  frames: 1
  population: 16
  episodes: 32
  sigma: 0.3
  generations: 60
  eval_every: 5
jointgym/BeamChain-v0:
  frames: 1
  K2: 3000.0
  population: 16
  episodes: 16
  sigma: 0.3
  generations: 60
  eval_every: 10
  validation_episodes: 32
jointgym/BeamChainField-v0:
  frames: 4
  K2: 1500.0
  population: 24
  episodes: 16
  sigma: 0.3
  generations: 100
  eval_every: 10
  validation_episodes: 32
