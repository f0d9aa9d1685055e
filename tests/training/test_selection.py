"""Each task's ``learned`` policy is the better of its shipped CMA-ES gain and per-step policy on
the validation set (``jointgym.training.selection``): the record re-scores, ``learned`` follows
it, and the other kinds keep their folders."""

from __future__ import annotations

import json

import pytest

import jointgym.agents.learned as learned
from jointgym.agents.learned import (
    LEARNED_CANDIDATES,
    PER_STEP_DIR,
    POLICIES_DIR,
    SELECTION_FILE,
    learned_kind,
    load_learned_policy,
    shipped_policy_dir,
    task_policy_spec,
)
from jointgym.envs.chain_tasks import CHAIN_TASK_IDS
from jointgym.envs.tasks import TASK_IDS, task_name
from jointgym.training import selection
from jointgym.training.records import validation_set

RECORD = json.loads(SELECTION_FILE.read_text())
TASKS = (*TASK_IDS, *CHAIN_TASK_IDS)


def test_the_record_names_every_task_and_one_of_the_candidates() -> None:
    assert set(RECORD) == {task_name(task) for task in TASKS}
    for task in TASKS:
        entry = RECORD[task_name(task)]
        assert entry["learned"] in LEARNED_CANDIDATES
        assert entry["validation_set"] == validation_set(task).description
        assert entry["learned"] == min(entry["validation_J"], key=entry["validation_J"].__getitem__)


@pytest.mark.parametrize("task", TASKS)
def test_the_record_re_scores_on_the_validation_set(task: str) -> None:
    again = selection.score_candidates(task)
    entry = RECORD[task_name(task)]
    assert again["learned"] == entry["learned"]
    assert set(again["validation_J"]) == set(entry["validation_J"])
    for kind, J in entry["validation_J"].items():
        assert again["validation_J"][kind] == pytest.approx(J, rel=1e-9), kind
    assert again["paper_validation_J"] == pytest.approx(entry["paper_validation_J"], rel=1e-9)


@pytest.mark.parametrize("task", TASKS)
def test_learned_is_the_recorded_kind_and_cma_es_the_gain(task: str) -> None:
    kind = RECORD[task_name(task)]["learned"]
    root = {"cma-es": POLICIES_DIR, "per-step": PER_STEP_DIR}[kind]
    assert task_policy_spec("learned", task) == f"learned:{root / task_name(task)}"
    assert task_policy_spec("cma-es", task) == f"cma-es:{POLICIES_DIR / task_name(task)}"
    assert shipped_policy_dir(task, "cma-es") == POLICIES_DIR / task_name(task)


def test_per_step_is_learned_where_it_scores_lower_on_validation() -> None:
    """The measured outcome: per-step PPO passes the CMA-ES gain on validation on Field and both
    chains, and not on TwoBeam-v0 and Sensors."""
    chosen = {task: RECORD[task_name(task)]["learned"] for task in TASKS}
    assert chosen == {"jointgym/TwoBeam-v0": "cma-es", "jointgym/TwoBeamSensors-v0": "cma-es",
                      "jointgym/TwoBeamField-v0": "per-step", "jointgym/BeamChain-v0": "per-step",
                      "jointgym/BeamChainField-v0": "per-step"}


def test_a_task_the_record_does_not_name_has_its_cma_es_gain(tmp_path, monkeypatch) -> None:
    monkeypatch.setattr(learned, "SELECTION_FILE", tmp_path / "learned.json")
    assert learned_kind("jointgym/TwoBeamField-v0") == "cma-es"
    (tmp_path / "learned.json").write_text(json.dumps({"TwoBeamField-v0": {"learned": "ppo"}}))
    with pytest.raises(ValueError, match="'learned' must be one of cma-es, per-step, got 'ppo'"):
        learned_kind("jointgym/TwoBeamField-v0")


def test_cma_es_refuses_a_run_of_another_trainer() -> None:
    with pytest.raises(ValueError, match="a ppo run, not a CMA-ES one; pass learned:"):
        load_learned_policy(str(PER_STEP_DIR / "TwoBeamField-v0"), "cma-es")
    assert load_learned_policy(str(PER_STEP_DIR / "TwoBeamField-v0"), "learned") is not None


def test_the_selection_keeps_a_record_without_force(tmp_path, monkeypatch, capsys) -> None:
    record = tmp_path / "learned.json"
    record.write_text("{}")
    monkeypatch.setattr(selection, "SELECTION_FILE", record)
    assert selection.main([]) == 2
    assert "exists; pass --force" in capsys.readouterr().err
    assert record.read_text() == "{}"


def test_the_readme_quotes_the_record() -> None:
    """The README's table of the choice: each task's two validation J to 4 decimals and its pick."""
    from pathlib import Path

    text = (Path(__file__).resolve().parents[2] / "README.md").read_text()
    names = {"cma-es": "the CMA-ES gain", "per-step": "per-step PPO"}
    for task in TASKS:
        entry = RECORD[task_name(task)]
        J = entry["validation_J"]
        row = f"| {task_name(task)} | {J['cma-es']:.4f} | {J['per-step']:.4f} | {names[entry['learned']]} |"
        assert row in text, row
