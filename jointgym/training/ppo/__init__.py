"""PPO (stable-baselines3): zoo-format configs, the action and memory wrappers it trains through,
the per-step trainer, PPO on the gain policy's weights, and the export of old run folders."""
