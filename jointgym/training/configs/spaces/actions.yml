# A `jointgym sweep` search space (README, "jointgym sweep"): which action parametrisation wins,
# with the residual's range and PPO's step size and epochs. Keys: hyperparameters of the config,
# wrapper.<name> (the action parametrisation's options) and env.<name> (environment arguments).
wrapper.kind: {choices: [residual, lqr-residual, damping-gain, stick-fraction]}
wrapper.res_base: {low: 4, high: 64, log: true}
learning_rate: {low: 1.0e-5, high: 1.0e-3, log: true}
n_epochs: {choices: [5, 10, 20]}
