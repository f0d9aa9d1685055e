"""The benchmark protocol of ``jointgym benchmark``: tune the classical laws on the training set,
then score every baseline and the task's shipped learned policies on the standard suite with the
evaluator (``score_suite``, which scores a several-joint task as registered too).

Rules: the constant force, the K-law and the R of clipped-LQR/LQG are tuned on ``TUNING_SPEC``
(seed ``TUNING_SEED``), disjoint from the standard suite; the best of the paper's passive joints
is picked there too. On a task that observes readings, clipped-LQR is the full-state oracle (not
realisable); clipped-LQG (a Kalman filter on the readings, on a full-state task on the state) is
tuned for each delay/lag compensation the task calls for.
"""

from __future__ import annotations

import sys
from pathlib import Path
from typing import Any

from jointgym.agents.learned import task_policy_spec
from jointgym.agents.lqg import ClippedLQGPolicy
from jointgym.agents.lqr import ClippedLQRPolicy
from jointgym.agents.specs import k_law_spec
from jointgym.dynamics import validation as check
from jointgym.dynamics.paper_values import PAPER_K2
from jointgym.envs.task_env import task_config
from jointgym.evaluation.evaluate import evaluate_policies
from jointgym.evaluation.scenarios import (
    STANDARD_PER_BEAM,
    STANDARD_SEED,
    TUNING_SEED,
    TUNING_SPEC,
    parse_scenario,
    standard_suite,
)
from jointgym.evaluation.tuning import best_paper_passive, tune_constant, tune_k_law, tune_weight
from jointgym.outfiles import write_json

#: the shipped learned policies a benchmark scores, by spec name, and their labels
LEARNED_LABELS = {"cma-es": "CMA-ES gain (shipped)", "ppo": "PPO (shipped)",
                  "per-step": "per-step PPO (shipped)"}


def benchmark_task(task: str, out: Path, env_kwargs: dict[str, Any] | None, budget: int,
                   learned: dict[str, str], show_progress: bool = True) -> dict:
    """Tune on the training set, score every baseline on the standard suite of ``task`` (with
    ``env_kwargs`` on top of its settings: ``task_settings``), write into ``out``;
    ``learned`` maps the shipped learned policies' spec names (``cma-es``, ``ppo``, ``per-step``:
    the task's shipped policy) to their labels; returns ``{label: J / paper law}``. Each row carries the
    full-precision spec it ran, so that it can be re-run by copying it."""
    train = parse_scenario(TUNING_SPEC, TUNING_SEED)
    print(f"{task}: tuning on {TUNING_SPEC} (seed {TUNING_SEED}) ...", file=sys.stderr)
    config = task_config(env_kwargs, task)
    best_force, best_force_J = tune_constant(train, env_kwargs, task=task)
    figure, (k0, k1, alpha), passive_J = best_paper_passive(train, env_kwargs, task)
    tuned = tune_k_law(train, env_kwargs, max_evaluations=budget, task=task)
    tuning: dict[str, Any] = {
        "task": task,
        "training_set": f"{TUNING_SPEC} seed {TUNING_SEED}",
        "constant": {"N": best_force, "J": best_force_J},
        "passive": {"figure": figure, "k0": k0, "k1": k1, "alpha": alpha, "J": passive_J},
        "k_law": {"K0": tuned.K0, "K1": tuned.K1, "K2": tuned.K2, "J": tuned.J,
                  "paper_J": tuned.start_J, "evaluations": tuned.evaluations},
    }
    labels = {
        "zero": "zero (free joint)",
        f"constant:N={float(best_force)!r}": "constant (best)",
        f"passive:k0={k0:g},k1={k1:g},alpha={alpha:g}": f"passive (paper's best, {figure})",
        "paper": f"paper law (K2 = {PAPER_K2:g})",
        k_law_spec(tuned.K0, tuned.K1, tuned.K2): "k-law (tuned)",
        "clipped-lqr": "clipped-lqr",
    }
    if config.obs == "sensors":
        # the oracle's R is tuned like clipped-LQG's, so the gap between them is the estimation's
        R, J = tune_weight(ClippedLQRPolicy, train, env_kwargs, task)
        tuning["clipped_lqr"] = {"R": R, "J": J}
        del labels["clipped-lqr"]
        labels[f"clipped-lqr:R={float(R)!r}"] = "clipped-lqr"
    # on a task that observes the state, clipped-LQG's readings are that state (a filter on it)
    delayed_or_lagged = config.actuator_tau or config.obs_delay
    tuning["clipped_lqg"] = {}
    for compensate in ["lag+delay", "delay", "none"] if delayed_or_lagged else ["lag+delay"]:
        R, J = tune_weight(lambda R, c=compensate: ClippedLQGPolicy(R, c), train, env_kwargs, task)
        tuning["clipped_lqg"][compensate] = {"R": R, "J": J}
        label = "clipped-lqg" if compensate == "lag+delay" else f"clipped-lqg ({compensate})"
        labels[f"clipped-lqg:R={float(R)!r},compensate={compensate}"] = label
    for name, value in (("constant J", best_force_J), ("passive J", passive_J), ("k-law J", tuned.J)):
        check.finite(f"tuning: {name}", value, "finite (a tuning run diverged)")
    write_json(out / "tuning.json", tuning)
    header = (
        f"Task `{task}`. Standard suite: the paper's pulse and {STANDARD_PER_BEAM} seeded pulses on "
        f"each beam (seed {STANDARD_SEED}). Classical laws tuned on {TUNING_SPEC} seed "
        f"{TUNING_SEED}.\n"
    )
    return score_suite(task, out, labels, learned, header, env_kwargs, show_progress=show_progress)


def score_suite(task: str, out: Path, labels: dict[str, str], learned: dict[str, str], header: str,
                env_kwargs: dict[str, Any] | None = None, show_progress: bool = True) -> dict[str, float]:
    """Score the specs of ``labels`` and the shipped policies ``learned`` names (spec names such as
    ``cma-es``, with their labels) on ``task``'s standard suite with ``jointgym evaluate``'s
    evaluator, into ``out``, and print its table; returns ``{label: J / paper law}``.

    :param env_kwargs: the settings ``task``'s are changed by (``task_settings``); a task of
        several joints is scored on episodes of ``reset(seed=STANDARD_SEED)``
    """
    labels = {**labels, **learned}
    shown = {task_policy_spec(kind, task): kind for kind in learned}
    specs = [spec for spec in labels if spec not in learned] + list(shown)
    writer, table = evaluate_policies(specs, standard_suite(task=task), out, env_kwargs, labels=labels,
                                      header=header, show_progress=show_progress, shown=shown, task=task)
    print(table, end="")
    reference = writer.summary["paper"]["J_mean"]
    return {labels[spec]: s["J_mean"] / reference for spec, s in writer.summary.items()}
