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


def test_every_tuner_scores_on_the_task_it_is_given(monkeypatch) -> None:
    """The constant force, the passive joints, the K-law and the control weight are tuned on
    ``task``'s plant with ``env_kwargs`` on top, as the evaluator scores them (``task_settings``)."""
    from jointgym.agents.lqr import ClippedLQRPolicy

    task, changes = "jointgym/TwoBeamField-v0", {"N_max": 300.0}
    calls: list[tuple] = []

    def mean_J(policy, scenarios, env_kwargs=None, seed=0, task=None) -> float:
        calls.append((env_kwargs, task))
        return 1.0

    monkeypatch.setattr(tuning, "mean_J", mean_J)
    tuning.tune_constant([], changes, task=task)
    tuning.best_paper_passive([], changes, task)
    tuning.tune_k_law([], changes, max_evaluations=3, task=task)
    tuning.tune_weight(ClippedLQRPolicy, [], changes, task)
    assert len(calls) > 4 and set(map(repr, calls)) == {repr((changes, task))}


def test_a_tuning_with_the_task_id_is_the_tuning_of_its_whole_settings() -> None:
    """``tune_constant(..., task=id)`` tunes the task's plant: the same force and J as its whole
    settings given without the id, and not ``TwoBeam-v0``'s."""
    from jointgym.envs.tasks import task_kwargs
    from jointgym.evaluation.scenarios import parse_scenario

    task = "jointgym/TwoBeamSensors-v0"
    scenarios = parse_scenario("random:2", 1)
    with_id = tuning.tune_constant(scenarios, {"T": 0.1}, task=task)
    assert with_id == tuning.tune_constant(scenarios, {**task_kwargs(task), "T": 0.1})
    assert with_id != tuning.tune_constant(scenarios, {"T": 0.1})


def test_the_benchmark_tunes_on_the_task_it_scores(monkeypatch, tmp_path) -> None:
    """``benchmark_task(task, out, changes, ...)`` tunes every baseline on ``task`` with the
    changes on top, as it scores them: the readings task's clipped-LQR oracle is tuned too (what
    the task observes is read from the task, not from the changes given)."""
    from jointgym.agents.lqr import ClippedLQRPolicy
    from jointgym.evaluation import benchmark

    task, changes = "jointgym/TwoBeamSensors-v0", {"N_max": 300.0}
    seen: list[tuple[str, object, object]] = []  # each tuner's env_kwargs and task
    weighted: list[object] = []  # the laws whose control weight is tuned

    def constant(scenarios, env_kwargs=None, N_max=None, task=None):
        seen.append(("constant", env_kwargs, task))
        return 100.0, 0.1

    def passive(scenarios, env_kwargs=None, task=None):
        seen.append(("passive", env_kwargs, task))
        return "Fig. 9", (1.0, 2.0, 3.0), 0.1

    def k_law(scenarios, env_kwargs=None, max_evaluations=120, task=None, **rest):
        seen.append(("k-law", env_kwargs, task))
        return tuning.TunedLaw(0.0, 0.0, 6000.0, 0.1, 1, 0.1)

    def weight(make_policy, scenarios, env_kwargs=None, task=None):
        seen.append(("weight", env_kwargs, task))
        weighted.append(make_policy)
        return 1e-4, 0.1

    for name, fake in (("tune_constant", constant), ("best_paper_passive", passive), ("tune_k_law", k_law),
                       ("tune_weight", weight)):
        monkeypatch.setattr(benchmark, name, fake)
    scored = {}
    monkeypatch.setattr(benchmark, "score_suite", lambda *args, **kwargs: scored.update(task=args[0]) or {})
    benchmark.benchmark_task(task, tmp_path, changes, 3, {}, show_progress=False)
    assert [name for name, _, _ in seen][:3] == ["constant", "passive", "k-law"]
    assert all(kwargs is changes and where == task for _, kwargs, where in seen), seen
    assert scored["task"] == task and ClippedLQRPolicy in weighted  # the oracle: the task observes readings
