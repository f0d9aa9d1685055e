"""The placement study's pages (``docs/results/beam-chain/<task>/placements.json``) hold what the
code that ships computes: every designed controller's J on every placement re-runs to the J
recorded as the page prints it, to 4 decimals (the K-law at the placement's recorded K2); the
evaluator's page of the task as registered (``summary.json`` beside it) holds the same J."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from jointgym.agents.specs import parse_policy
from jointgym.envs.tasks import task_name
from jointgym.evaluation.placements import EPISODES, registered_specs, task_controllers
from jointgym.evaluation.rollout import drawn_J
from jointgym.evaluation.scenarios import STANDARD_SEED

PAGES = Path(__file__).resolve().parents[2] / "docs" / "results" / "beam-chain"


@pytest.mark.parametrize("task", ["jointgym/BeamChain-v0", "jointgym/BeamChainField-v0"])
def test_every_designed_controller_re_runs_to_its_recorded_J(task: str) -> None:
    result = json.loads((PAGES / task_name(task) / "placements.json").read_text())
    assert result["episodes"] == EPISODES and result["episodes_seed"] == STANDARD_SEED
    recorded = [c["label"] for c in result["controllers"] if c["learned"] is None]
    designed = task_controllers(task, learned=False)
    assert [c.label for c in designed] == recorded and len(designed) >= 3
    for row in result["placements"]:
        kinds = tuple(row["kinds"])
        for controller in designed:
            policy = parse_policy(controller.spec_at(row["tuned_K2"]), task)
            J = drawn_J(policy, EPISODES, STANDARD_SEED, task, kinds=kinds).mean()
            assert round(J, 4) == round(row["controllers"][controller.label]["J_mean"], 4), (
                f"{task} {row['label']}: {controller.label}")


@pytest.mark.parametrize("task", ["jointgym/BeamChain-v0", "jointgym/BeamChainField-v0"])
def test_the_evaluator_page_holds_the_registered_placements_J(task: str) -> None:
    """Two code paths, one number: the evaluator's J of each controller on the task as registered
    (``summary.json``) is the placement study's (``placements.json``) on the same episodes."""
    page = PAGES / task_name(task)
    study, summary = (json.loads((page / name).read_text()) for name in ("placements.json", "summary.json"))
    (row,) = [row for row in study["placements"] if row["kinds"] == ["active"] * 3]
    labels = registered_specs(study)  # the designed controllers, by their specs there
    labels.update({c.learned: c.label for c in task_controllers(task) if c.learned})
    assert set(summary) == {*labels, "per-step"}  # every shipped learned policy, per-step PPO too
    assert summary["zero"]["J_mean"] == pytest.approx(study["free_J"], rel=1e-12)
    for spec, label in labels.items():
        if spec != "zero":
            recorded = row["controllers"][label]["J_mean"]
            assert summary[spec]["J_mean"] == pytest.approx(recorded, rel=1e-12), label
