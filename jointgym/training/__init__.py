"""PPO training: config (rl-baselines3-zoo format), action parametrisations, callbacks, runs."""
