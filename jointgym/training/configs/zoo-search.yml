# A small hyperparameter search with rl-baselines3-zoo's optimiser, sized for a 2-core machine:
#   OMP_NUM_THREADS=1 python -m rl_zoo3.train --algo ppo --env jointgym/TwoBeam-normalized-v0 --gym-packages jointgym \
#       --conf-file jointgym/training/configs/zoo-search.yml -optimize --n-trials 10 --n-jobs 1 \
#       --sampler tpe --pruner median --n-evaluations 2 --eval-episodes 2 --seed 0
# Each trial trains 20,000 steps (4 envs) with the zoo's sampled PPO settings and the residual on
# the paper's law, and is scored on two full episodes. The shipped ppo.yml (16 envs, 1e6 steps)
# takes hours a trial under --optimize; this one takes the whole search in minutes (docs/commands.md).
jointgym/TwoBeam-normalized-v0:
  n_timesteps: 20000
  policy: MlpPolicy
  n_envs: 4
  normalize: "{'norm_obs': False, 'norm_reward': False}"
  env_wrapper:
    - jointgym.training.ppo.action_wrappers.ActionParametrization:
        kind: residual
