"""Scenarios, metrics, rollouts and reports: one metric for every policy."""
