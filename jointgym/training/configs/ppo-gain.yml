# PPO on the gain policy's weights (jointgym.training.ppo.gain), keyed by task id:
#   jointgym train --algo ppo-gain --env jointgym/TwoBeamField-v0 --seeds 0,1,2,3,4 --jobs 2 --out OUT
# stable-baselines3's PPO decides, once per episode, the gain [w, u] = x0 + a of the law
# N = clip(G (w . z) sgn(u . z), 0, N_max) on the last `frames` readings (and with `observer: kalman`
# the nominal model's Kalman estimate), starting at the K-law (a = 0). Each rollout runs `n_envs`
# episodes in groups of `group` that share pulse and friction; an episode's advantage is its return
# minus the mean of the rest of its group. Results and what was tried: docs/training/ppo.md.
# On the several-joint tasks (jointgym/BeamChain*-v0) the action is the centralised chain gain of
# every active joint (jointgym.agents.gain on several joints; a vector of 2 x joints x frames x readings),
# from the collocated K-law with gain scale K2 [N/(m/s)]. Results: docs/beam-chain.md.
jointgym/TwoBeamSensors-v0:
  frames: 8
  n_envs: 1024
  group: 2
  updates: 150
  learning_rate: 0.003
  n_epochs: 5
  batch_size: 1024
  log_std_init: -1.6
  eval_every: 1
jointgym/TwoBeamField-v0:
  frames: 8
  observer: kalman
  n_envs: 1024
  group: 2
  updates: 100
  learning_rate: 0.003
  n_epochs: 5
  batch_size: 1024
  log_std_init: -1.6
  eval_every: 2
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
