"""How much of the Field gain's result is the Kalman filter's: a K-law on the filter's estimate.

The shipped Field policy (``jointgym/policies/TwoBeamField-v0``) is a learned law on the readings
and on the nominal model's Kalman estimate (``observer: kalman``). This probe keeps its filter and
its feature scales and replaces the learned law by the K-law on the filter's own estimate of the
slip rate, ``N = K2 r |D2 . x_hat|`` (``w = u`` = the slip-rate row on the features, zero on the
readings), ``K2`` tuned over a grid on ``random:32`` seed 1 (the classical laws' tuning set), then
scores it on the standard suite beside clipped-LQG (delay compensated, the tuned ``R``).

Run: ``.venv/bin/python experiments/observer_k_law.py``.
"""

from __future__ import annotations

from dataclasses import replace

import numpy as np

from jointgym.agents.gain import K_REF, GainPolicy, slip_rate_row
from jointgym.agents.learned import shipped_policy_dir
from jointgym.agents.specs import parse_policy
from jointgym.agents.trained import load_policy
from jointgym.envs.task_env import make_env
from jointgym.envs.tasks import task_kwargs
from jointgym.evaluation.rollout import rollout
from jointgym.evaluation.scenarios import parse_scenario, standard_suite

TASK = "jointgym/TwoBeamField-v0"
LQG = "clipped-lqg:R=0.08338,compensate=delay"
GRID = (1000.0, 1500.0, 2000.0, 3000.0, 4000.0, 6000.0, 9000.0)


def k_law_on_estimate(policy: GainPolicy, K2: float, row: np.ndarray) -> GainPolicy:
    """``policy`` with ``N = K2 r |theta_dot_hat|``: weights only on the observer's features."""
    assert policy.observer is not None and policy.observer_scale is not None
    half = len(policy.weights) // 2
    states = len(policy.observer_scale)
    features = (K2 / K_REF) * policy.observer.system.D2 * policy.observer_scale / np.linalg.norm(row)
    weights = np.zeros_like(policy.weights)
    weights[half - states: half] = features
    weights[2 * half - states:] = features
    return replace(policy, weights=weights)


def main() -> None:
    kwargs = task_kwargs(TASK)
    shipped = load_policy(shipped_policy_dir(TASK, "cma-es"))
    env = make_env(1, kwargs)
    shipped.bind(env)
    row, _ = slip_rate_row(env)
    env.close()
    tuning, suite = parse_scenario("random:32", 1), standard_suite()
    paper_tuning = rollout(parse_policy("paper"), tuning, kwargs).metrics["J"].mean()
    scores = {}
    for K2 in GRID:
        scores[K2] = rollout(k_law_on_estimate(shipped, K2, row), tuning, kwargs).metrics["J"].mean()
        print(f"K2 {K2:7.0f} N/(m/s): tuning-set J / paper law {scores[K2] / paper_tuning:.4f}")
    best = min(scores, key=scores.__getitem__)
    J = {name: rollout(policy, suite, kwargs).metrics["J"].mean() for name, policy in (
        ("paper", parse_policy("paper")), ("clipped-lqg", parse_policy(LQG)), ("shipped gain", shipped),
        (f"k-law on the estimate, K2 = {best:g}", k_law_on_estimate(shipped, best, row)))}
    print(f"\nstandard suite, {TASK}: J, J / paper law, J / clipped-LQG")
    for name, value in J.items():
        print(f"  {name:34s} {value:.4f}  {value / J['paper']:.3f}  {value / J['clipped-lqg']:.3f}")


if __name__ == "__main__":
    main()
