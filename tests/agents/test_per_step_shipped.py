"""The shipped per-step PPO policies (``jointgym/policies/per-step/<task>/``): each loads as data,
decides from the task's readings alone with an action that holds no model-based gain, was trained
with the difference reward, and scores on its task's validation set exactly the J its file
records (one joint or several)."""

from __future__ import annotations

import json

import pytest

from jointgym.agents.actions import READING_KINDS
from jointgym.agents.learned import PER_STEP_DIR, shipped_policy_dir, task_policy_spec
from jointgym.agents.specs import parse_policy
from jointgym.envs.registration import registered_kwargs
from jointgym.training.records import validation_set

SHIPPED = sorted(PER_STEP_DIR.glob("*-v0/policy.json"))


def test_per_step_policies_are_shipped_for_every_task() -> None:
    assert {path.parent.name for path in SHIPPED} == {"TwoBeam-v0", "TwoBeamSensors-v0", "TwoBeamField-v0",
                                                      "BeamChain-v0", "BeamChainField-v0"}


@pytest.mark.parametrize("path", SHIPPED, ids=lambda p: p.parent.name)
def test_a_shipped_per_step_policy_scores_its_recorded_validation_J(path) -> None:
    task = f"jointgym/{path.parent.name}"
    meta = json.loads(path.read_text())
    assert meta["env_id"] == task and meta["env_kwargs"]["reward"] == "difference"
    assert meta["action"]["kind"] in READING_KINDS and meta["action"]["repeat"] <= 8
    assert meta["env_kwargs"].get("obs") == registered_kwargs(task).get("obs")  # the task's own readings
    assert shipped_policy_dir(task, "per-step") == path.parent
    policy = parse_policy(task_policy_spec("per-step", task), task)
    J = validation_set(task).J(policy, meta["env_kwargs"]).mean()
    assert J == pytest.approx(meta["final_validation_J"], rel=1e-9)
