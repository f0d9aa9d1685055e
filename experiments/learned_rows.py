"""The README's results table and figure from their sources: the benchmark's pages for the
classical rows, the learners' seeds folders re-scored for the learned rows.

    python experiments/learned_rows.py

Each learned row is ``jointgym evaluate --suite standard --policy <kind>:<seeds folder>`` on the
task: the IQM of the five seeds' mean J, its 95 % stratified-bootstrap interval and the worst
seed, each divided by the paper law's J on the same suite. Writes ``docs/results/learned_rows.json``
(one source for every learned figure the README and the learner pages quote; a test re-scores it)
and ``docs/results/J_by_task.png`` (every row of the README's table, the learned ones with their
intervals), and prints the table's rows.
"""

from __future__ import annotations

import json
import tempfile
from pathlib import Path
from typing import Any

from jointgym.envs.tasks import task_kwargs
from jointgym.evaluation.evaluate import evaluate_policies
from jointgym.evaluation.plots import plot_tasks
from jointgym.evaluation.scenarios import standard_suite

REPOSITORY = Path(__file__).resolve().parent.parent
TASKS = ("jointgym/TwoBeam-v0", "jointgym/TwoBeamSensors-v0", "jointgym/TwoBeamField-v0")
#: learner -> (the spec's kind, its seeds folder under docs/results/training/, the table's label)
LEARNERS = {
    "cma-es": ("learned", "cma-es", "CMA-ES gain"),
    "ppo-gain": ("ppo", "ppo", "PPO gain"),
    "per-step": ("per-step", "per-step", "per-step PPO"),
    "per-step-teacher": ("per-step", "per-step-teacher", "per-step PPO, teacher"),
}
#: rows the learner pages quote beside the README's: (task, row name) -> (spec kind, seeds folder)
FIELD = "jointgym/TwoBeamField-v0"
VARIANTS = {
    (FIELD, "cma-es, readings only"): ("learned", "cma-es/TwoBeamField-v0-readings-only"),
    (FIELD, "ppo-gain, readings only"): ("ppo", "ppo/TwoBeamField-v0-readings-only"),
    ("jointgym/TwoBeamSensors-v0", "per-step-teacher, CMA-ES teacher"):
        ("per-step", "per-step-teacher/TwoBeamSensors-v0-cma-es-teacher"),
    (FIELD, "per-step-teacher, 8 readings"): ("per-step", "per-step-teacher/TwoBeamField-v0-8-readings"),
    (FIELD, "per-step-teacher, CMA-ES teacher"):
        ("per-step", "per-step-teacher/TwoBeamField-v0-gain-teacher"),
    (FIELD, "per-step-teacher, 64 envs"): ("per-step", "per-step-teacher/TwoBeamField-v0-64-envs"),
    (FIELD, "per-step-teacher, the oracle's tuned R"):
        ("per-step", "per-step-teacher/TwoBeamField-v0-tuned-R"),
}
OUT_JSON = REPOSITORY / "docs/results/learned_rows.json"
OUT_FIGURE = REPOSITORY / "docs/results/J_by_task.png"


def seeds_folder(task: str, learner: str) -> Path:
    """Where the seeds of a row are recorded (``docs/results/training/<learner>/<task>``, or a
    variant's folder)."""
    if (task, learner) in VARIANTS:
        return REPOSITORY / "docs/results/training" / VARIANTS[task, learner][1]
    return REPOSITORY / "docs/results/training" / LEARNERS[learner][1] / task.split("/")[-1]


def spec_kind(task: str, learner: str) -> str:
    """The ``evaluate --policy`` kind of a row's seeds folder."""
    return VARIANTS[task, learner][0] if (task, learner) in VARIANTS else LEARNERS[learner][0]


def score(task: str, learner: str) -> dict[str, Any]:
    """The learned row of ``learner`` (or a variant's name) on ``task``: the seeds' IQM, interval
    and worst seed, in J and over the paper law's J."""
    folder = seeds_folder(task, learner)
    spec = f"{spec_kind(task, learner)}:{folder.relative_to(REPOSITORY)}"
    with tempfile.TemporaryDirectory() as out:
        writer, _ = evaluate_policies(["paper", spec], standard_suite(), Path(out), task_kwargs(task), 0,
                                      None, show_progress=False)
    entry, paper = writer.summary[spec], writer.summary["paper"]["J_mean"]
    low, high = entry["J_iqm_ci95"]
    return {"spec": spec, "seeds": len(entry["J_per_seed"]), "paper_J": paper, "J_iqm": entry["J_iqm"],
            "J_ci95": [low, high], "J_worst_seed": entry["J_worst_seed"],
            "ratio": entry["J_iqm"] / paper, "ratio_ci95": [low / paper, high / paper],
            "ratio_worst_seed": entry["J_worst_seed"] / paper}


def row_text(row: dict[str, Any]) -> str:
    """``0.474 [0.468, 0.482], 0.483``: a learned row as the README's table gives it."""
    low, high = row["ratio_ci95"]
    return f"{row['ratio']:.3f} [{low:.3f}, {high:.3f}], {row['ratio_worst_seed']:.3f}"


def classical_ratios(task: str) -> dict[str, float]:
    """The classical rows of the README's table from the benchmark's page of ``task``."""
    page = REPOSITORY / "docs/results/tasks" / task.split("/")[-1] / "summary.json"
    summary = json.loads(page.read_text())
    paper = summary["paper"]["J_mean"]

    def ratio(prefix: str) -> float:
        return min(entry["J_mean"] for spec, entry in summary.items() if spec.startswith(prefix)) / paper

    return {"zero (free joint)": ratio("zero"), "constant force (tuned)": ratio("constant"),
            "passive joint (Fig. 6)": ratio("passive"), "paper law": 1.0, "k-law (tuned)": ratio("k-law"),
            "clipped-lqg (best variant)": ratio("clipped-lqg"),
            "clipped-lqr (full state)": ratio("clipped-lqr")}


def main() -> None:
    rows: dict[str, dict[str, Any]] = {}
    ratios: dict[str, dict[str, float]] = {}
    intervals: dict[str, dict[str, tuple[float, float]]] = {}
    for task in TASKS:
        rows[task], ratios[task], intervals[task] = {}, classical_ratios(task), {}
        for learner, (_, _, label) in LEARNERS.items():
            if not (seeds_folder(task, learner) / "seeds.json").is_file():
                continue
            row = rows[task][learner] = score(task, learner)
            ratios[task][label] = row["ratio"]
            intervals[task][label] = tuple(row["ratio_ci95"])
            print(f"{task} {label}: {row_text(row)}")
    for task, name in VARIANTS:  # quoted by the learner pages, not drawn
        rows[task][name] = score(task, name)
        print(f"{task} {name}: {row_text(rows[task][name])}")
    OUT_JSON.write_text(json.dumps(rows, indent=2) + "\n")
    plot_tasks(ratios, OUT_FIGURE, intervals)
    print(f"-> {OUT_JSON}, {OUT_FIGURE}")


if __name__ == "__main__":
    main()
