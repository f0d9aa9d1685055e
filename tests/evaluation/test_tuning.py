"""The K-law tuner: Powell's point, and never the start when a better point was tried; the grid
of the several-joint benchmark."""

from __future__ import annotations

import numpy as np
import pytest

from jointgym.evaluation import tuning


def _bowl(scored: dict):
    """A smooth bowl of the gains with its minimum at K0 = 5 N, K1 = 0, K2 = 9000 N/(m/s)."""

    def mean_J(policy, scenarios, env_kwargs=None, seed=0, task=None) -> float:
        K0, K1, K2 = policy.law.K0, policy.law.K1, policy.law.K2
        value = 0.05 + 1e-3 * (((K0 - 5.0) / 10.0) ** 2 + (K1 / 1e5) ** 2 + ((K2 - 9000.0) / 6000.0) ** 2)
        scored[(K0, K1, K2)] = value
        return value

    return mean_J


@pytest.mark.parametrize("budget", [8, 10, 12, 20])
def test_a_budget_running_out_in_the_first_line_search_keeps_the_best_tried(monkeypatch, budget) -> None:
    scored: dict[tuple[float, float, float], float] = {}
    monkeypatch.setattr(tuning, "mean_J", _bowl(scored))
    values: list[float] = []
    result = tuning.tune_k_law([], max_evaluations=budget, callback=lambda n, J: values.append(J))
    assert result.start_J == values[0] and result.evaluations == len(values)
    assert min(values) < values[0]  # a better point than the start was tried
    assert result.J < result.start_J and result.J == pytest.approx(min(values), rel=1e-6)
    assert scored[(result.K0, result.K1, result.K2)] == result.J


def test_a_budget_that_lets_powell_converge_finds_the_minimum(monkeypatch) -> None:
    scored: dict[tuple[float, float, float], float] = {}
    monkeypatch.setattr(tuning, "mean_J", _bowl(scored))
    result = tuning.tune_k_law([], max_evaluations=300)
    assert result.K0 == pytest.approx(5.0, abs=0.05) and result.K2 == pytest.approx(9000.0, rel=1e-3)
    assert result.J == pytest.approx(min(scored.values()), rel=1e-9)


def test_a_start_no_evaluation_beats_is_returned_exactly(monkeypatch) -> None:
    monkeypatch.setattr(tuning, "mean_J", lambda policy, scenarios, env_kwargs=None, seed=0, task=None: float(
        np.hypot(policy.law.K0, policy.law.K1) + abs(policy.law.K2 - 6000.0)))
    result = tuning.tune_k_law([], start=(0.0, 0.0, 6000.0), max_evaluations=30)
    assert (result.K0, result.K1, result.K2) == (0.0, 0.0, 6000.0) and result.J == result.start_J


def test_on_a_grid_the_tuner_takes_the_k2_of_lowest_j_and_scores_the_start_once(monkeypatch) -> None:
    scored: dict[tuple[float, float, float], float] = {}
    monkeypatch.setattr(tuning, "mean_J", _bowl(scored))
    grid = (750.0, 3000.0, 6000.0, 10000.0)
    result = tuning.tune_k_law([], K2_grid=grid)
    assert set(scored) == {(0.0, 0.0, K2) for K2 in grid} and result.evaluations == len(grid)
    best = min(grid, key=lambda K2: scored[(0.0, 0.0, K2)])
    assert (result.K0, result.K1, result.K2, result.J) == (0.0, 0.0, best, scored[(0.0, 0.0, best)])
    assert best == 10000.0 and result.start_J == scored[(0.0, 0.0, 6000.0)]  # the paper's law, on the grid
    off_grid = tuning.tune_k_law([], start=(0.0, 0.0, 5000.0), K2_grid=grid)
    assert off_grid.evaluations == len(grid) + 1 and off_grid.start_J == scored[(0.0, 0.0, 5000.0)]


def test_the_constant_force_is_tuned_within_the_environments_largest_force() -> None:
    """``tune_constant`` searches ``[0, N_max]`` of the environment it scores on (a task with a
    smaller actuator is never given a force it cannot apply)."""
    from jointgym.evaluation.scenarios import parse_scenario
    from jointgym.evaluation.tuning import tune_constant

    scenarios = parse_scenario("random:2", 1)
    free, _ = tune_constant(scenarios, {"T": 0.1})
    small, _ = tune_constant(scenarios, {"T": 0.1, "N_max": 0.5 * free})
    assert free > 1.0 and 0.0 <= small <= 0.5 * free
