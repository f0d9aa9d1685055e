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
    PPO_DIR,
    SELECTION_FILE,
    learned_kind,
    load_learned_policy,
    shipped_policy_dir,
    task_policy_spec,
)
from jointgym.envs.tasks import CHAIN_TASK_IDS, TASK_IDS, task_name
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
    assert task_policy_spec("learned", task) == f"{kind}:{root / task_name(task)}"  # one policy, one spec
    assert task_policy_spec("cma-es", task) == f"cma-es:{POLICIES_DIR / task_name(task)}"
    assert shipped_policy_dir(task, "cma-es") == POLICIES_DIR / task_name(task)


def test_per_step_is_learned_where_it_scores_lower_on_validation() -> None:
    """The measured outcome: per-step PPO passes the CMA-ES gain on validation on Field and both
    chains, and not on TwoBeam-v0 and Sensors."""
    chosen = {task: RECORD[task_name(task)]["learned"] for task in TASKS}
    assert chosen == {"jointgym/TwoBeam-v0": "cma-es", "jointgym/TwoBeamSensors-v0": "cma-es",
                      "jointgym/TwoBeamField-v0": "per-step", "jointgym/BeamChain-v0": "per-step",
                      "jointgym/BeamChainField-v0": "per-step"}


def test_a_task_the_record_does_not_name_has_its_cma_es_gain_and_a_bad_record_is_refused(
        tmp_path, monkeypatch) -> None:
    record = tmp_path / "learned.json"
    monkeypatch.setattr(learned, "SELECTION_FILE", record)
    with pytest.raises(ValueError, match="learned.json: missing"):
        learned_kind("jointgym/TwoBeamField-v0")
    record.write_text(json.dumps({"TwoBeam-v0": {"learned": "per-step"}}))
    assert learned_kind("jointgym/TwoBeamField-v0") == "cma-es"
    for bad, message in (([], "must map task names"), ({"TwoBeamField-v0": {"learned": "ppo"}}, "got 'ppo'"),
                         ({"TwoBeamField-v0": "per-step"}, "got None"),
                         ({"TwoBeamField-v0": {}}, "got None")):
        record.write_text(json.dumps(bad))
        with pytest.raises(ValueError, match=message):
            learned_kind("jointgym/TwoBeamField-v0")


def test_learned_beside_the_policy_it_names_is_one_policy_twice(capsys) -> None:
    from jointgym.cli import main

    code = main(["evaluate", "--task", "jointgym/TwoBeamField-v0", "--scenario", "paper",
                 "--policy", "learned", "--policy", "per-step", "--out", "/nonexistent/never-written"])
    err = capsys.readouterr().err
    assert code == 2 and len(err.strip().splitlines()) == 1
    assert "--policy learned and --policy per-step run the same law or policy (learned on this task is " \
           "per-step); give each once" in err


def test_each_kind_refuses_a_run_of_another_kind() -> None:
    """cma-es takes CMA-ES runs, ppo PPO runs (gain or per step), per-step per-step runs."""
    per_step, gain = str(PER_STEP_DIR / "TwoBeamField-v0"), str(PPO_DIR / "TwoBeamField-v0")
    for path, kind, message in ((per_step, "cma-es", "a per-step PPO run, not a CMA-ES one"),
                                (gain, "per-step", r"a PPO gain run, not a per-step \(PPO or SAC\) one")):
        with pytest.raises(ValueError, match=message + "; pass learned:"):
            load_learned_policy(path, kind)
    for path, kind in ((per_step, "learned"), (per_step, "ppo"), (gain, "ppo"), (gain, "learned")):
        assert load_learned_policy(path, kind) is not None


def test_the_selection_keeps_a_record_without_force(tmp_path, monkeypatch, capsys) -> None:
    record = tmp_path / "learned.json"
    record.write_text("{}")
    monkeypatch.setattr(selection, "SELECTION_FILE", record)
    assert selection.main([]) == 2
    assert "exists; pass --force" in capsys.readouterr().err
    assert record.read_text() == "{}"


def test_the_learned_page_quotes_the_record() -> None:
    """docs/learned.md's table of the choice: each task's two validation J to 4 decimals and its pick."""
    from pathlib import Path

    text = (Path(__file__).resolve().parents[2] / "docs" / "learned.md").read_text()
    names = {"cma-es": "the CMA-ES gain", "per-step": "per-step PPO"}
    for task in TASKS:
        entry = RECORD[task_name(task)]
        J = entry["validation_J"]
        row = f"| {task_name(task)} | {J['cma-es']:.4f} | {J['per-step']:.4f} | {names[entry['learned']]} |"
        assert row in text, row


def test_the_readme_scores_the_learned_policy_from_python_as_it_prints(capsys) -> None:
    """The README's Python block that scores a shipped policy runs and prints what it says."""
    import re
    from pathlib import Path

    text = (Path(__file__).resolve().parents[2] / "README.md").read_text()
    block = next(b for b in re.findall(r"```python\n(.*?)```", text, re.S) if "rollout(" in b)
    exec(compile(block, "README.md", "exec"), {})  # noqa: S102 - the repository's own README
    expected = re.search(r"# (J = .*)", block).group(1)
    assert capsys.readouterr().out.strip() == expected


def test_a_misspelt_policy_name_is_answered_with_the_closest_one() -> None:
    from jointgym.agents.specs import parse_policy

    for typed, meant in (("cmaes", "cma-es"), ("lerned", "learned"), ("per_step", "per-step")):
        with pytest.raises(ValueError, match=f"did you mean {meant}\\?"):
            parse_policy(typed)


def test_a_network_policy_given_a_single_env_says_it_binds_to_a_vector_env() -> None:
    import gymnasium as gym

    from jointgym.agents.specs import parse_policy

    policy = parse_policy("per-step", "jointgym/TwoBeamField-v0")
    with pytest.raises(ValueError, match="binds to a vector environment: gymnasium.make_vec"):
        policy.bind(gym.make("jointgym/TwoBeamField-v0").unwrapped)


def test_a_recorded_teacher_learned_resumes_as_the_cma_es_gain_it_meant() -> None:
    """A run recorded before ``learned`` named each task's chosen policy (the shipped TwoBeam-v0
    per-step run: its teacher ``policy: learned``, then the CMA-ES gain) parses for ``--resume``
    with that teacher, while a new config's bare ``learned`` teacher is refused."""
    from jointgym.commands.train import _checkpoint_config
    from jointgym.training.entries import ConfigError
    from jointgym.training.ppo.config import parse_config

    folder = PER_STEP_DIR / "TwoBeam-v0"
    recorded = json.loads((folder / "policy.json").read_text())["config"]
    assert [item for item in recorded["callback"] if "policy" in str(item)][0] and "learned" in str(recorded)
    own = _checkpoint_config(folder)
    config = parse_config(own, "jointgym/TwoBeam-v0")
    assert config.teacher["policy"] == "cma-es"
    with pytest.raises(ConfigError, match="a bare 'learned'"):
        parse_config({"jointgym/TwoBeam-v0": recorded}, "jointgym/TwoBeam-v0")


def test_the_several_joint_tasks_name_the_closest_policy_too() -> None:
    from jointgym.agents.specs import parse_policy

    with pytest.raises(ValueError, match=r"not a policy of the several-joint tasks \(did you mean learned\?"):
        parse_policy("learnd", "jointgym/BeamChain-v0")


def test_the_training_draws_and_validation_follow_the_trained_settings() -> None:
    """A one-joint gain problem trained on other pulses (beams and ranges of its ``env_kwargs``)
    draws its training episodes and its validation set from them; on the registered settings the
    validation set is ``random:16`` seed 7, the pulses every run was selected on."""
    import numpy as np

    from jointgym.envs.tasks import task_kwargs
    from jointgym.evaluation.scenarios import parse_scenario
    from jointgym.training.gain_task import training_episodes
    from jointgym.training.records import VALIDATION_SEED

    kwargs = {**task_kwargs("jointgym/TwoBeamField-v0"), "spans": (2,), "x_range": (0.3, 0.4),
              "amp_range": (60.0, 70.0), "dur_range": (0.005, 0.006)}
    drawn, mu = training_episodes(20, np.random.default_rng(0), None, kwargs)
    validation = validation_set("jointgym/TwoBeamField-v0", 20, kwargs).scenarios
    for scenario in [*drawn, *validation]:
        p = scenario.pulse
        assert p.beam == 2 and 0.3 <= p.x <= 0.4 and 60.0 <= p.amp <= 70.0 and 0.005 <= p.dur <= 0.006, p
    assert mu.shape == (20,) and np.all((mu >= 0.35) & (mu <= 0.65))
    for task in ("jointgym/TwoBeam-v0", "jointgym/TwoBeamField-v0"):
        assert validation_set(task).scenarios == parse_scenario("random:16", VALIDATION_SEED)
