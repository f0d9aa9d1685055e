"""What a policy file says it was trained on is checked, and a policy is scored only on its own task
unless asked."""

from __future__ import annotations

import json
import shutil
from pathlib import Path

import pytest

from jointgym.agents.learned import POLICIES_DIR
from jointgym.agents.trained import read_description
from jointgym.cli import main

SENSORS = "jointgym/TwoBeamSensors-v0"
FIELD = "jointgym/TwoBeamField-v0"


def evaluate(policy: str, task: str, out: Path, *extra: str) -> int:
    return main(["evaluate", "--task", task, "--policy", policy, "--scenario", "paper", "--out", str(out),
                 *extra])


def planted(tmp_path: Path, **changes) -> Path:
    """A copy of the shipped Sensors gain policy with ``changes`` to its ``policy.json``."""
    folder = tmp_path / "policy"
    shutil.copytree(POLICIES_DIR / "TwoBeamSensors-v0", folder)
    meta = json.loads((folder / "policy.json").read_text())
    for key, value in changes.items():
        if key == "env_kwargs":
            meta["env_kwargs"] = {**meta["env_kwargs"], **value}
        else:
            meta[key] = value
    (folder / "policy.json").write_text(json.dumps(meta))
    return folder


def one_line_error(capsys) -> str:
    lines = capsys.readouterr().err.strip().splitlines()
    assert len(lines) == 1, lines
    return lines[0]


@pytest.mark.parametrize(("changes", "key", "allowed"), [
    ({"env_id": "jointgym/Nope-v0"}, "'env_id'", "jointgym/TwoBeam-v0"),
    ({"env_id": None}, "'env_id'", "jointgym/TwoBeam-v0"),
    ({"env_kwargs": {"T": 1e9}}, "'env_kwargs'", "T must be at most"),
    ({"env_kwargs": {"frameskip": 2}}, "'env_kwargs'", "unknown settings"),
    ({"env_kwargs": {"obs_noise": -1}}, "'env_kwargs'", "obs_noise"),
])
def test_a_policy_files_env_is_checked_as_a_configs(tmp_path, capsys, changes, key, allowed) -> None:
    folder = planted(tmp_path, **changes)
    assert evaluate(f"learned:{folder}", SENSORS, tmp_path / "out") == 2
    error = one_line_error(capsys)
    assert "policy.json" in error and key in error and allowed in error, error
    assert not (tmp_path / "out").exists()


def test_a_network_policys_env_is_checked_too(tmp_path) -> None:
    path = tmp_path / "policy.json"
    path.write_text(json.dumps({"action": {"kind": "force"}, "env_id": "jointgym/TwoBeam-v0",
                                "env_kwargs": {"T": 1e9}}))
    with pytest.raises(ValueError, match="key 'env_kwargs': T must be at most"):
        read_description(path)


def test_another_tasks_id_is_refused_naming_the_task_it_was_trained_for(tmp_path, capsys) -> None:
    folder = planted(tmp_path, env_id=FIELD)  # the Sensors policy, relabelled as Field's
    assert evaluate(f"learned:{folder}", SENSORS, tmp_path / "out") == 2
    error = one_line_error(capsys)
    assert f"trained for {FIELD}, not {SENSORS}" in error and "--any-task" in error, error
    assert f"pass --task {FIELD} to score it on its own task" in error, error
    assert not (tmp_path / "out").exists()


def test_a_policy_on_another_task_is_refused_unless_asked(tmp_path, capsys) -> None:
    shipped = f"learned:{POLICIES_DIR / 'TwoBeamSensors-v0'}"
    assert evaluate(shipped, FIELD, tmp_path / "refused") == 2
    assert f"trained for {SENSORS}" in one_line_error(capsys)
    assert not (tmp_path / "refused").exists()
    assert evaluate(shipped, FIELD, tmp_path / "asked", "--any-task") == 0
    assert json.loads((tmp_path / "asked" / "summary.json").read_text())[shipped]["J_mean"] > 0


def test_the_normalized_view_is_the_same_task() -> None:
    from jointgym.agents.provenance import trained_task

    assert trained_task("jointgym/TwoBeam-normalized-v0") == "jointgym/TwoBeam-v0"
    assert trained_task("jointgym/SDOFJoint-v0") is None


def test_a_policy_on_another_plant_of_its_task_is_refused_on_any_structure(tmp_path, capsys) -> None:
    """``--modes`` makes another plant: a learned policy trained on the task's own is refused there
    (one rule for every task), by the settings that differ, unless asked."""
    shipped = f"learned:{POLICIES_DIR / 'TwoBeamSensors-v0'}"
    assert evaluate(shipped, SENSORS, tmp_path / "refused", "--modes", "5") == 2
    error = one_line_error(capsys)
    assert "trained on another plant" in error and "n_modes = 3 (here 5)" in error and "--any-task" in error
    assert not (tmp_path / "refused").exists()
    assert evaluate(shipped, SENSORS, tmp_path / "asked", "--modes", "5", "--any-task", "--no-progress") == 0
    chain = f"learned:{POLICIES_DIR / 'BeamChain-v0'}"
    assert evaluate(chain, "jointgym/BeamChain-v0", tmp_path / "chain", "--modes", "3") == 2
    assert "not {'n_modes': 3} (--kinds and --modes included)" in one_line_error(capsys)


def test_a_one_joint_policy_of_an_id_that_is_no_task_is_pointed_to_its_task(tmp_path, capsys) -> None:
    """A policy trained on ``TwoBeam-normalized-v0`` (an id, not a task) refused on a chain task
    names the task that scores it, which ``--task`` accepts."""
    folder = planted(tmp_path, env_id="jointgym/TwoBeam-normalized-v0", env_kwargs={})
    assert evaluate(f"learned:{folder}", "jointgym/BeamChain-v0", tmp_path / "out", "--any-task") == 2
    error = one_line_error(capsys)
    assert "is a one-joint policy, trained for jointgym/TwoBeam-normalized-v0" in error, error
    assert "(--task jointgym/TwoBeam-v0 scores it)" in error, error


def test_a_file_in_a_run_folder_is_no_policy_but_its_policy_json_names_the_run(tmp_path, capsys) -> None:
    folder = planted(tmp_path)
    (folder / "eval.csv").write_text("step,J\n")
    assert evaluate(f"learned:{folder / 'eval.csv'}", SENSORS, tmp_path / "out") == 2
    assert "eval.csv: a file, not a policy folder (give the run folder, which holds policy.json)" in \
        one_line_error(capsys)
    assert not (tmp_path / "out").exists()
    assert evaluate(f"learned:{folder / 'policy.json'}", SENSORS, tmp_path / "out", "--no-progress") == 0


def test_a_policy_that_cannot_act_on_the_other_plant_is_offered_no_any_task(tmp_path, capsys) -> None:
    """``TwoBeam-v0 --modes 2``: the shipped gain reads 4 states, the plant has 8; ``--any-task``
    would not help, and the refusal says why instead."""
    shipped = f"learned:{POLICIES_DIR / 'TwoBeam-v0'}"
    assert evaluate(shipped, "jointgym/TwoBeam-v0", tmp_path / "out", "--modes", "2") == 2
    error = one_line_error(capsys)
    assert "n_modes = 1 (here 2)" in error and "does not fit this one" in error and "--any-task" not in error
