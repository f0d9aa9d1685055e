"""A bare law name on a task with a shipped tuning is the task's tuned baseline."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from jointgym import cli
from jointgym.agents.spec_grammar import law_spec
from jointgym.agents.specs import parse_policy
from jointgym.agents.tuned import TUNINGS_DIR, tuned_spec
from jointgym.envs.tasks import TASK_IDS, task_name

DOCS = Path(__file__).resolve().parents[2] / "docs" / "results" / "tasks"
FIELD = "jointgym/TwoBeamField-v0"


def docs_tuning(task: str) -> dict:
    return json.loads((DOCS / task_name(task) / "tuning.json").read_text())


@pytest.mark.parametrize("task", TASK_IDS)
def test_the_shipped_tunings_are_the_task_pages(task: str) -> None:
    shipped = TUNINGS_DIR / f"{task_name(task)}.json"
    assert shipped.read_text() == (DOCS / task_name(task) / "tuning.json").read_text(), (
        f"copy docs/results/tasks/{task_name(task)}/tuning.json to {shipped} after `jointgym benchmark`")


def test_bare_names_take_the_tasks_tuned_numbers_and_explicit_ones_win() -> None:
    tuning = docs_tuning(FIELD)
    lqg = tuned_spec("clipped-lqg", FIELD)  # bare: the variant best on the training set
    variants = tuning["clipped_lqg"]
    best = min(variants, key=lambda name: variants[name]["J"])
    assert best == "delay"  # Field's tuning: delay 0.1078, none 0.1087, lag+delay 0.1122
    assert lqg.tuned and parse_policy(lqg.spec).R == variants[best]["R"]
    assert parse_policy(lqg.spec).compensate == best
    assert parse_policy(tuned_spec("clipped-lqg:compensate=lag+delay", FIELD).spec).R == (
        variants["lag+delay"]["R"])
    none = parse_policy(tuned_spec("clipped-lqg:compensate=none", FIELD).spec)
    assert (none.R, none.compensate) == (tuning["clipped_lqg"]["none"]["R"], "none")
    law = parse_policy(tuned_spec("k-law", FIELD).spec).law
    assert (law.K0, law.K1, law.K2) == tuple(tuning["k_law"][k] for k in ("K0", "K1", "K2"))
    assert parse_policy(tuned_spec("constant", FIELD).spec).force == tuning["constant"]["N"]
    for explicit in ("clipped-lqg:R=0.001", "k-law:K2=7000", "constant:N=25", "paper", "zero"):
        run = tuned_spec(explicit, FIELD)
        assert run.spec == explicit and not run.tuned and run.note() == ""


def test_a_task_without_a_tuned_entry_keeps_the_default() -> None:
    # TwoBeam-v0's tuning has no clipped-LQR entry (its default R was tuned there)
    assert tuned_spec("clipped-lqr", "jointgym/TwoBeam-v0").spec == "clipped-lqr"
    assert tuned_spec("clipped-lqr", FIELD).tuned


def test_law_spec_is_full_precision() -> None:
    value = 0.1 + 0.2  # 0.30000000000000004: lost by %g
    assert parse_policy(law_spec("clipped-lqr", {"R": value})).R == value


def test_evaluate_runs_and_prints_the_tuned_spec_that_reruns(tmp_path: Path, capsys) -> None:
    args = ["evaluate", "--task", FIELD, "--scenario", "paper", "--policy", "clipped-lqg"]
    assert cli.main([*args, "--out", str(tmp_path / "bare")]) == 0
    printed = capsys.readouterr().out
    run = tuned_spec("clipped-lqg", FIELD)
    assert "the task's tuned baseline" in printed and f"`{run.spec}`" in printed
    assert "tuned" in (tmp_path / "bare" / "summary.md").read_text()
    bare = json.loads((tmp_path / "bare" / "summary.json").read_text())
    assert list(bare) == [run.spec]
    # the spec the table prints, copied, runs the same law
    again = ["evaluate", "--task", FIELD, "--scenario", "paper", "--policy", run.spec]
    assert cli.main([*again, "--out", str(tmp_path / "copied")]) == 0
    copied = json.loads((tmp_path / "copied" / "summary.json").read_text())
    assert copied[run.spec]["J_mean"] == bare[run.spec]["J_mean"]


def test_a_bare_name_and_its_tuned_spec_together_are_one_policy(tmp_path: Path, capsys) -> None:
    spec = tuned_spec("k-law", FIELD).spec
    code = cli.main(["evaluate", "--task", FIELD, "--scenario", "paper", "--policy", "k-law",
                     "--policy", spec, "--out", str(tmp_path / "out")])
    error = capsys.readouterr().err.strip()
    assert code == 2 and len(error.splitlines()) == 1
    assert f"--policy k-law and --policy {spec} run the same law or policy (both run {spec}: a bare law " \
           "name is the task's tuned baseline)" in error
    assert not (tmp_path / "out").exists()


@pytest.mark.parametrize("task", ["jointgym/BeamChain-v0", "jointgym/BeamChainField-v0"])
def test_the_chain_tunings_are_the_chain_benchmarks_K2_of_the_registered_placement(task: str) -> None:
    """The chain tasks' shipped K-law (the difference reward's default reference there) is the K2
    ``jointgym benchmark`` tuned for the placement the task registers (all joints active)."""
    summary = json.loads((DOCS.parent / "beam-chain" / task_name(task) / "placements.json").read_text())
    (placement,) = [p for p in summary["placements"] if p["kinds"] == ["active", "active", "active"]]
    law = parse_policy(tuned_spec("k-law", task).spec).law
    assert (law.K0, law.K1, law.K2) == (0.0, 0.0, placement["tuned_K2"])


@pytest.mark.parametrize("task", [*TASK_IDS, "jointgym/BeamChain-v0", "jointgym/BeamChainField-v0", None])
def test_a_bare_k_law_in_python_is_the_tasks_tuned_k_law(task: str | None) -> None:
    """``parse_policy("k-law", task)`` is the law the CLI runs for a bare ``k-law`` (the shipped
    tuning's gains; no task: ``TwoBeam-v0``'s), never the free joint of zero gains; a task with no
    shipped tuning is refused naming what to give."""
    shipped = TUNINGS_DIR / f"{task_name(task or 'jointgym/TwoBeam-v0')}.json"
    entry = json.loads(shipped.read_text())["k_law"]
    law = parse_policy("k-law", task).law
    assert (law.K0, law.K1, law.K2) == (entry["K0"], entry["K1"], entry["K2"]) and law.K2 > 0
    assert law == parse_policy(tuned_spec("k-law", task or TASK_IDS[0]).spec).law


def test_a_bare_k_law_without_a_shipped_tuning_is_refused() -> None:
    with pytest.raises(ValueError, match=r"SDOFJoint-v0 ships no tuning; give its gains \(k-law:K0="):
        parse_policy("k-law", "jointgym/SDOFJoint-v0")
    assert parse_policy("k-law:K2=100").law.K2 == 100.0  # a law with numbers: its own, the others 0


@pytest.mark.parametrize("task", [*TASK_IDS, "jointgym/BeamChain-v0", "jointgym/BeamChainField-v0", None])
@pytest.mark.parametrize("name", ["k-law", "constant", "passive", "clipped-lqr", "clipped-lqg",
                                  "clipped-lqg:compensate=none"])
def test_a_bare_law_in_python_is_the_law_the_command_runs(task: str | None, name: str) -> None:
    """``parse_policy(name, task)`` builds the law ``jointgym evaluate --policy name`` runs on the
    task (``tuned_spec``: the tuned numbers where the shipped tuning has them, the spec as given
    where it has none), so that a figure of the README's tables checks from Python as well."""
    from jointgym.envs.registration import CHAIN_ENV_IDS

    if task in CHAIN_ENV_IDS and name in ("constant", "passive"):
        with pytest.raises(ValueError, match="constant needs N=|not a policy of the several-joint tasks"):
            parse_policy(name, task)
        return
    run = tuned_spec(name, task or TASK_IDS[0])
    built, expected = parse_policy(name, task), parse_policy(run.spec, task)
    assert repr(vars(built)) == repr(vars(expected))
    if task in TASK_IDS and name == "clipped-lqg":
        assert run.tuned  # every one-joint task ships clipped-LQG's R (its best compensation)


def test_a_bare_constant_needs_a_tuning_or_its_force() -> None:
    with pytest.raises(ValueError, match="constant needs N=<newtons>"):
        parse_policy("constant", "jointgym/SDOFJoint-v0")
    assert parse_policy("constant", FIELD).force == docs_tuning(FIELD)["constant"]["N"]
