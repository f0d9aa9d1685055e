"""The report of a ``jointgym sweep`` study: ``trials.csv``, ``best.yml`` and Optuna's matplotlib figures."""

from __future__ import annotations

import csv
import math
import warnings
from pathlib import Path
from typing import Any

import optuna
import yaml
from optuna.trial import TrialState

from jointgym.outfiles import save_figure
from jointgym.training.ppo.config import migrate_entry
from jointgym.training.sweep.space import apply_params
from jointgym.training.sweep.study import (
    PAPER_J_ATTR,
    SLOT_ATTR,
    SweepDefinition,
    seed_J_attr,
    trial_error,
)

TRIALS_FILE = "trials.csv"
BEST_FILE = "best.yml"
#: figure file -> Optuna matplotlib plot (``history.png`` is jointgym's own: J / paper law per trial)
FIGURES = {
    "history.png": "history",
    "importances.png": "plot_param_importances",
    "parallel_coordinates.png": "plot_parallel_coordinate",
}
#: what a trial's value is, on the axes of Optuna's figures
TARGET_NAME = "mean validation J (energy fraction)"
REPORT_FILES = (TRIALS_FILE, BEST_FILE, *FIGURES)


def _retry_of(trial: optuna.trial.FrozenTrial) -> int | None:
    history = trial.system_attrs.get("retry_history") or []
    return history[-1] if history else None


def trial_rows(study: optuna.Study, definition: SweepDefinition) -> list[dict[str, Any]]:
    """One row per trial: number, slot, state, value, params, per-seed J, wall time, retry of."""
    rows = []
    for trial in study.get_trials(deepcopy=False):
        if trial.state == TrialState.WAITING:
            continue
        wall = (trial.datetime_complete - trial.datetime_start).total_seconds() \
            if trial.datetime_complete and trial.datetime_start else None
        row = {"number": trial.number, "slot": trial.user_attrs.get(SLOT_ATTR),
               "state": trial.state.name, "value": trial.value,
               **{f"param.{k}": trial.params.get(k) for k in definition.space},
               **{seed_J_attr(k): trial.user_attrs.get(seed_J_attr(k)) for k in range(definition.seeds)},
               "wall_time_s": None if wall is None else round(wall, 1),
               "retry_of": _retry_of(trial), "error": trial_error(trial)}
        rows.append(row)
    return rows


def best_config(study: optuna.Study, definition: SweepDefinition) -> dict[str, Any]:
    """The best complete trial's ``jointgym train`` config (zoo format, keyed by env id), in
    today's form where the study was made by an earlier jointgym."""
    entry = migrate_entry(apply_params(definition.config, study.best_trial.params))
    entry["n_timesteps"] = definition.timesteps
    return {definition.env_id: entry}


def _history(study: optuna.Study) -> Any:
    """Each complete trial's mean validation J over the paper law's on the same validation set
    (the trial's value alone where a study did not record the paper law's), and the best so far."""
    import matplotlib.pyplot as plt
    from matplotlib.ticker import MaxNLocator

    trials = study.get_trials(deepcopy=False, states=(TrialState.COMPLETE,))
    ratio = all(PAPER_J_ATTR in t.user_attrs for t in trials)
    numbers = [t.number for t in trials]
    values = [t.value / t.user_attrs[PAPER_J_ATTR] if ratio else t.value for t in trials]
    fig, ax = plt.subplots()
    ax.plot(numbers, values, "o", ms=5, label="trial")
    ax.step(numbers, [min(values[: k + 1]) for k in range(len(values))], where="post", color="k", lw=1,
            label="best so far")
    ax.xaxis.set_major_locator(MaxNLocator(integer=True))
    ax.set_xlabel("trial")
    ax.set_ylabel("J / paper law (validation set; lower is better)" if ratio else TARGET_NAME)
    ax.set_title(f"Study {study.study_name!r}: each trial's mean over its seeds")
    ax.grid(alpha=0.3)
    ax.legend(loc="upper left", bbox_to_anchor=(1.01, 1.0), frameon=False)
    return ax


def _figure(study: optuna.Study, plot: str, path: Path) -> str | None:
    """Save one figure; returns why it could not be drawn, or None."""
    import matplotlib

    matplotlib.use("Agg")

    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        try:
            if plot == "history":
                result = _history(study)
            else:
                result = getattr(optuna.visualization.matplotlib, plot)(study, target_name=TARGET_NAME)
        except (ValueError, RuntimeError) as error:
            return str(error).splitlines()[0] if str(error) else type(error).__name__
    figure = (result.flat[0] if hasattr(result, "flat") else result).figure
    figure.set_size_inches(8, 5)
    figure.tight_layout()
    save_figure(figure, path, dpi=90)
    return None


def write_report(study: optuna.Study, definition: SweepDefinition, out: Path) -> list[str]:
    """Write the report files into ``out``; returns one line per file (written or why not)."""
    out.mkdir(parents=True, exist_ok=True)
    lines = []
    rows = trial_rows(study, definition)
    with open(out / TRIALS_FILE, "w", newline="") as handle:
        fields = list(rows[0]) if rows else ["number", "state", "value"]
        writer = csv.DictWriter(handle, fieldnames=fields)
        writer.writeheader()
        writer.writerows({k: ("" if v is None else v) for k, v in row.items()} for row in rows)
    lines.append(f"{TRIALS_FILE}: {len(rows)} trials")
    complete = study.get_trials(deepcopy=False, states=(TrialState.COMPLETE,))
    if complete:
        best = study.best_trial
        if not math.isfinite(best.value):
            raise ValueError(f"best trial {best.number} has a non-finite J {best.value}")
        (out / BEST_FILE).write_text(
            f"# jointgym sweep: best trial {best.number} of study {study.study_name!r}, mean validation "
            f"J {best.value:.6g} over {definition.seeds} seeds\n"
            + yaml.safe_dump(best_config(study, definition), sort_keys=False))
        lines.append(f"{BEST_FILE}: trial {best.number}, J = {best.value:.4g}")
    else:
        lines.append(f"{BEST_FILE}: not written (no complete trial)")
    for name, plot in FIGURES.items():
        reason = _figure(study, plot, out / name) if complete else "no complete trial"
        lines.append(f"{name}: " + ("written" if reason is None else f"not drawn ({reason})"))
    return lines
