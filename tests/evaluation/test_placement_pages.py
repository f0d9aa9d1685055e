"""The placement study's pages (``docs/results/beam-chain/<task>/summary.json``) hold what the code
that ships computes: every designed controller's J on every placement re-runs to the J recorded
as the page prints it, to 4 decimals (the K-law at the placement's recorded K2)."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from jointgym.envs.tasks import task_name
from jointgym.evaluation.placements import EPISODES, task_controllers
from jointgym.evaluation.rollout import drawn_J
from jointgym.evaluation.scenarios import STANDARD_SEED

PAGES = Path(__file__).resolve().parents[2] / "docs" / "results" / "beam-chain"


@pytest.mark.parametrize("task", ["jointgym/BeamChain-v0", "jointgym/BeamChainField-v0"])
def test_every_designed_controller_re_runs_to_its_recorded_J(task: str) -> None:
    result = json.loads((PAGES / task_name(task) / "summary.json").read_text())
    assert result["episodes"] == EPISODES and result["episodes_seed"] == STANDARD_SEED
    recorded = [c["label"] for c in result["controllers"] if c["learned"] is None]
    designed = task_controllers(task, learned=False)
    assert [c.label for c in designed] == recorded and len(designed) >= 3
    for row in result["placements"]:
        kinds = tuple(row["kinds"])
        for controller in designed:
            policy = controller.policy(row["tuned_K2"], task)
            J = drawn_J(policy, EPISODES, STANDARD_SEED, task, kinds=kinds).mean()
            assert round(J, 4) == round(row["controllers"][controller.label]["J_mean"], 4), (
                f"{task} {row['label']}: {controller.label}")
