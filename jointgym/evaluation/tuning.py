"""Tuning the classical baselines on a training set of scenarios (never the benchmark suite):
the best constant force, the best K-law (``k-law (tuned)``) and the best of the paper's passive
joints. Every candidate is scored by ``rollout``, the same code
path the benchmark uses."""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
from scipy.optimize import minimize, minimize_scalar

from jointgym.agents.laws import ConstantPolicy, KLawPolicy, PassivePolicy
from jointgym.dynamics.paper_values import PAPER_K2, PAPER_PASSIVE_JOINTS
from jointgym.envs.task_env import task_config
from jointgym.evaluation.rollout import rollout
from jointgym.evaluation.scenarios import Scenario


def mean_J(policy: Any, scenarios: Sequence[Scenario], env_kwargs: dict[str, Any] | None = None,
           seed: int = 0, task: str | None = None) -> float:
    """The mean ``J`` of ``policy`` on ``scenarios`` (``rollout``'s arguments: the environment's
    ``seed``; ``env_kwargs`` on top of ``task``'s settings)."""
    return float(rollout(policy, scenarios, env_kwargs, seed, task=task, only_J=True).metrics["J"].mean())


@dataclass
class TunedLaw:
    """Result of ``tune_k_law``: gains [N, N/m, N/(m/s)], mean J, objective evaluations."""

    K0: float
    K1: float
    K2: float
    J: float
    evaluations: int
    start_J: float


#: scales that make the K-law gains of order one for the optimiser
_GAIN_SCALE = np.array([10.0, 1.0e5, PAPER_K2])


def tune_k_law(
    scenarios: Sequence[Scenario],
    env_kwargs: dict[str, Any] | None = None,
    start: tuple[float, float, float] = (0.0, 0.0, PAPER_K2),
    max_evaluations: int = 120,
    callback: Callable[[int, float], None] | None = None,
    seed: int = 0,
    task: str | None = None,
    K2_grid: Sequence[float] | None = None,
) -> TunedLaw:
    """Minimise the mean J of ``N = K0 + K1 |x| + K2 |x_dot|`` over ``K0, K1, K2 >= 0`` on any
    task (``mean_J``'s ``seed`` and ``task``; on several joints the law acts at each active joint
    from its own readings): bounded Powell from ``start``, the paper's law by default. Returns
    Powell's point; when the budget runs out before Powell has moved from the start (its first
    line search unfinished), the best point it evaluated, so a better point tried is never dropped
    for the start. With ``K2_grid`` (the several-joint benchmark's search) the law is ``K2``
    alone, the grid's value with the lowest mean J (the first of equal ones; every value is
    scored, whatever ``max_evaluations``)."""
    count = 0
    tried_J, tried = np.inf, np.asarray(start, dtype=float)

    def score(gains: np.ndarray) -> float:
        nonlocal count, tried_J, tried
        count += 1
        value = mean_J(KLawPolicy(*gains), scenarios, env_kwargs, seed, task)
        if value < tried_J:
            tried_J, tried = value, gains
        if callback is not None:
            callback(count, value)
        return value

    if K2_grid is not None:
        grid = [float(K2) for K2 in K2_grid]
        scores = [score(np.array([0.0, 0.0, K2])) for K2 in grid]
        on_grid = start[0] == start[1] == 0.0 and start[2] in grid
        start_J = scores[grid.index(start[2])] if on_grid else score(np.asarray(start, dtype=float))
        best = int(np.argmin(np.where(np.isfinite(scores), scores, np.inf)))  # a diverged score never wins
        return TunedLaw(0.0, 0.0, grid[best], scores[best], count, start_J)
    x0 = np.asarray(start, dtype=float) / _GAIN_SCALE
    start_J = score(np.maximum(x0, 0.0) * _GAIN_SCALE)
    result = minimize(
        lambda scaled: score(np.maximum(scaled, 0.0) * _GAIN_SCALE), x0, method="Powell",
        bounds=[(0.0, 20.0)] * 3, options={"maxfev": max_evaluations, "xtol": 1e-3, "ftol": 1e-5},
    )
    best = np.maximum(result.x, 0.0) * _GAIN_SCALE
    best_J = float(result.fun)
    if start_J <= best_J:  # Powell did not move: the best point tried, else the start itself
        better = tried_J < start_J
        best, best_J = (tried, float(tried_J)) if better else (np.asarray(start, dtype=float), start_J)
    return TunedLaw(float(best[0]), float(best[1]), float(best[2]), best_J, count, start_J)


def _best_argument(make_policy: Callable[[float], Any], bounds: tuple[float, float], xatol: float,
                   scenarios: Sequence[Scenario], env_kwargs: dict[str, Any] | None,
                   task: str | None) -> tuple[float, float]:
    """The argument of ``make_policy`` in ``bounds`` with the lowest mean J on ``task`` (with
    ``env_kwargs`` on top), and that J (bounded Brent to ``xatol``)."""
    result = minimize_scalar(lambda value: mean_J(make_policy(float(value)), scenarios, env_kwargs, 0, task),
                             bounds=bounds, method="bounded", options={"xatol": xatol})
    return float(result.x), float(result.fun)


def tune_constant(
    scenarios: Sequence[Scenario], env_kwargs: dict[str, Any] | None = None, N_max: float | None = None,
    task: str | None = None,
) -> tuple[float, float]:
    """The constant normal force [N] in ``[0, N_max]`` (default the environment's largest force)
    with the lowest mean J on ``task`` (``env_kwargs`` on top of its settings), and that J."""
    top = task_config(env_kwargs, task).N_max if N_max is None else N_max
    return _best_argument(ConstantPolicy, (0.0, top), 0.5, scenarios, env_kwargs, task)


def best_paper_passive(
    scenarios: Sequence[Scenario], env_kwargs: dict[str, Any] | None = None, task: str | None = None
) -> tuple[str, tuple[float, float, float], float]:
    """Which of the paper's passive joints (Figs. 5-10) has the lowest mean J on ``task``
    (``env_kwargs`` on top of its settings): (``"Fig. n"``, (k0 [N], k1 [N/m], alpha [deg]), J)."""
    scores = {
        number: mean_J(PassivePolicy(law.k0, law.k1, law.alpha_deg), scenarios, env_kwargs, task=task)
        for number, law in PAPER_PASSIVE_JOINTS.items()
    }
    best = min(scores, key=scores.get)
    law = PAPER_PASSIVE_JOINTS[best]
    return f"Fig. {best}", (law.k0, law.k1, law.alpha_deg), scores[best]


#: the range of the clipped-optimal laws' control weight searched by ``tune_weight`` (log10)
LOG_R_RANGE = (-7.0, -1.0)


def tune_weight(
    make_policy: Callable[[float], Any], scenarios: Sequence[Scenario],
    env_kwargs: dict[str, Any] | None = None, task: str | None = None,
) -> tuple[float, float]:
    """The control weight ``R`` of a clipped-optimal law (``make_policy(R)``: clipped-LQR or
    clipped-LQG) with the lowest mean J on ``task`` (``env_kwargs`` on top), and that J (on
    ``log10 R``)."""
    log_R, J = _best_argument(lambda log_R: make_policy(10.0**log_R), LOG_R_RANGE, 0.05, scenarios,
                              env_kwargs, task)
    return float(10.0**log_R), J
