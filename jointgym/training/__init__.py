"""The trainers of jointgym and what they share.

- :mod:`jointgym.training.ppo`: stable-baselines3 PPO, per step (``jointgym train``) and on the
  gain policy's weights (``--algo ppo-gain``);
- :mod:`jointgym.training.cma_es`: CMA-ES on the gain policy's weights (``--algo cma-es``);
- :mod:`jointgym.training.sweep`: Optuna studies over training configs (``jointgym sweep``);
- shared: config files (:mod:`~jointgym.training.entries`), the gain trainers' task settings
  (:mod:`~jointgym.training.gain_task`), run records and the validation set
  (:mod:`~jointgym.training.records`), one run per seed (:mod:`~jointgym.training.seeds`).
"""
