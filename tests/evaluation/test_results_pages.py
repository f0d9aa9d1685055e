"""The generated task pages (``docs/results/tasks/<task>/``) hold what the code that ships
computes: every row of each ``summary.md`` re-runs, from the spec it prints, to the J it prints,
and the tuned rows hold the settings of the page's ``tuning.json`` at full precision."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from jointgym.agents.learned import task_policy_spec
from jointgym.envs.tasks import TASK_IDS, task_kwargs, task_name
from jointgym.evaluation.evaluate import evaluate_policies
from jointgym.evaluation.scenarios import standard_suite
from tests.conftest import table_rows

PAGES = Path(__file__).resolve().parents[2] / "docs" / "results" / "tasks"


@pytest.mark.parametrize("task", TASK_IDS)
def test_a_task_page_re_runs_to_its_numbers(task: str, tmp_path) -> None:
    page = PAGES / task_name(task)
    rows = table_rows(page / "summary.md")
    tuning = json.loads((page / "tuning.json").read_text())
    assert f"constant:N={tuning['constant']['N']!r}" in rows
    for variant, entry in tuning.get("clipped_lqg", {}).items():
        assert f"clipped-lqg:R={entry['R']!r},compensate={variant}" in rows
    shown = {task_policy_spec(spec, task): spec for spec in rows}
    writer, _ = evaluate_policies(list(shown), standard_suite(), tmp_path, task_kwargs(task),
                                  shown=shown, show_progress=False)
    for spec, J in rows.items():
        assert round(writer.summary[spec]["J_mean"], 4) == J, f"{task}: {spec}"


CHAIN_PAGES = PAGES.parent / "beam-chain"


@pytest.mark.parametrize("task", ["jointgym/BeamChain-v0", "jointgym/BeamChainField-v0"])
def test_a_chain_learned_page_re_runs_to_its_numbers(task: str, tmp_path) -> None:
    """``docs/results/beam-chain/<task>/learned/summary.md``: every row (the seeds of both learners
    and the baselines) re-runs on the chain benchmark's pulses to the J it prints, and the seeds
    it scores are the training folders of ``docs/results/training/``."""
    from jointgym.evaluation.scenarios import STANDARD_SEED

    rows = table_rows(CHAIN_PAGES / task_name(task) / "learned" / "summary.md")
    folders = [spec for spec in rows if spec.startswith(("learned:", "ppo:")) and "#seed_" not in spec]
    assert sorted(folders) == [f"learned:docs/results/training/cma-es/{task_name(task)}",
                               f"ppo:docs/results/training/ppo/{task_name(task)}"]
    root = PAGES.parents[2]
    specs = [spec.replace(":docs/", f":{root}/docs/") for spec in rows if "#seed_" not in spec]
    shown = {spec: spec.replace(f":{root}/docs/", ":docs/") for spec in specs}
    writer, _ = evaluate_policies(specs, standard_suite(task), tmp_path, seed=STANDARD_SEED,
                                  shown=shown, show_progress=False, task=task)
    for spec, J in rows.items():
        assert round(writer.summary[spec]["J_mean"], 4) == J, f"{task}: {spec}"
