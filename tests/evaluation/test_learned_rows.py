"""Every learned row the README and the learner pages quote has one source,
``docs/results/learned_rows.json`` (``experiments/learned_rows.py``): re-scoring each seeds folder
gives its numbers, and the pages quote them as it rounds them."""

from __future__ import annotations

import importlib.util
import json
import re
from pathlib import Path

import pytest

REPOSITORY = Path(__file__).resolve().parents[2]
ROWS = json.loads((REPOSITORY / "docs/results/learned_rows.json").read_text())
CASES = [(task, learner) for task, rows in ROWS.items() for learner in rows]
PAGES = [REPOSITORY / "README.md", REPOSITORY / "docs/learned.md",
         *sorted((REPOSITORY / "docs/training").glob("*.md"))]


def _script():
    spec = importlib.util.spec_from_file_location("learned_rows", REPOSITORY / "experiments/learned_rows.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def test_every_learner_of_every_one_joint_task_has_a_row() -> None:
    assert set(ROWS) == {"jointgym/TwoBeam-v0", "jointgym/TwoBeamSensors-v0", "jointgym/TwoBeamField-v0"}
    for task, rows in ROWS.items():
        assert {"cma-es", "ppo-gain", "per-step"} <= set(rows), task
        assert all(row["seeds"] == 5 for row in rows.values()), task


@pytest.mark.parametrize(("task", "learner"), CASES, ids=[f"{t.split('/')[-1]}-{lr}" for t, lr in CASES])
def test_a_learned_row_re_scores_to_its_recorded_numbers(task: str, learner: str) -> None:
    recorded, scored = ROWS[task][learner], _script().score(task, learner)
    assert scored["spec"] == recorded["spec"]
    for key in ("J_iqm", "J_worst_seed", "paper_J", "ratio", "ratio_worst_seed"):
        assert scored[key] == pytest.approx(recorded[key], rel=1e-9), key
    assert scored["J_ci95"] == pytest.approx(recorded["J_ci95"], rel=1e-9)


def test_the_readme_table_quotes_every_learned_row_as_recorded() -> None:
    text = _script().row_text
    readme = (REPOSITORY / "README.md").read_text().replace("**", "")
    labels = {"cma-es": "| CMA-ES gain", "ppo-gain": "| PPO gain", "per-step": "| per-step PPO (difference",
              "per-step-teacher": "| per-step PPO with a teacher"}
    tasks = ["jointgym/TwoBeam-v0", "jointgym/TwoBeamSensors-v0", "jointgym/TwoBeamField-v0"]
    for learner, label in labels.items():
        line = next(line for line in readme.splitlines() if line.startswith(label))
        cells = [cell.strip() for cell in line.strip("|").split("|")[1:]]
        assert cells == [text(ROWS[task][learner]) if learner in ROWS[task] else "-" for task in tasks], line


def test_no_page_quotes_a_learned_ratio_with_another_interval() -> None:
    """Where a page gives a learned row's ratio with an interval, on a line about its task, the
    interval is the recorded one; where it gives a recorded interval, the ratio is the recorded one."""
    quoted = re.compile(r"(\d\.\d{3})\]? \[(\d\.\d{3}), (\d\.\d{3})\]")
    checked = 0
    for page in PAGES:
        for line in page.read_text().replace("**", "").splitlines():
            for task, rows in ROWS.items():
                if f"`{task.split('/')[-1]}`" not in line and f"| {task.split('/')[-1]} " not in line:
                    continue
                for row in rows.values():
                    low, high = row["ratio_ci95"]
                    for ratio, quoted_low, quoted_high in quoted.findall(line):
                        if ratio == f"{row['ratio']:.3f}" and quoted_low == f"{low:.3f}":
                            checked += 1
                            assert quoted_high == f"{high:.3f}", f"{page.name}: {line}"
                        if (quoted_low, quoted_high) == (f"{low:.3f}", f"{high:.3f}"):
                            assert ratio == f"{row['ratio']:.3f}", f"{page.name}: {line}"
    assert checked >= 6
