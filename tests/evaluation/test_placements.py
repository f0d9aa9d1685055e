"""``jointgym benchmark`` on a several-joint task: every placement scored by every controller on
the same pulses, the coordination figure recomputed from the rows, the files written."""

from __future__ import annotations

import json

import pytest

import jointgym.evaluation.placements as placements
from jointgym.cli import main


@pytest.fixture(scope="module")
def field(tmp_path_factory):
    patch = pytest.MonkeyPatch()
    patch.setattr(placements, "EPISODES", 6)  # the protocol on fewer pulses: seconds, not a minute
    patch.setattr(placements, "TUNE_EPISODES", 3)
    out = tmp_path_factory.mktemp("chain") / "field"
    try:
        assert main(["benchmark", "--task", "jointgym/BeamChainField-v0", "--out", str(out)]) == 0
    finally:
        patch.undo()
    return out


def test_every_placement_is_scored_by_every_controller(field) -> None:
    result = json.loads((field / "placements.json").read_text())
    labels = [c["label"] for c in result["controllers"]]
    designed = ["paper law (own readings)", "K-law (tuned, own readings)", "clipped-LQR (full state)",
                "clipped-LQG (readings)"]
    assert labels == [*designed, "CMA-ES gain (learned)", "PPO gain (learned)"]
    # Field observes readings only: the full-state clipped-LQR is the oracle
    assert [c["realisable"] for c in result["controllers"]] == [True, True, False, True, True, True]
    rows = result["placements"]
    assert len(rows) == 13 and rows[0]["kinds"] == ["active"] * 3 and result["episodes"] == 6
    assert len({tuple(row["kinds"]) for row in rows}) == 13
    # the learned policies on the placement they were trained for only
    assert list(rows[0]["controllers"]) == labels
    assert all(list(row["controllers"]) == designed for row in rows[1:])
    labels = designed
    for row in rows:
        J = {label: row["controllers"][label]["J_mean"] for label in labels}
        assert all(0 < value < result["free_J"] for value in J.values()), row
        assert row["tuned_K2"] in placements.K2_GRID
        decentralised = min(J["paper law (own readings)"], J["K-law (tuned, own readings)"])
        assert row["coordination_gain"] == pytest.approx(J["clipped-LQG (readings)"] / decentralised)
    table = (field / "placements.md").read_text()
    assert "| A P A |" in table and "clipped-LQR (full state) (oracle)" in table
    assert table.count(" | - | - |") == 12
    assert (field / "placement.png").stat().st_size > 0


def test_the_task_as_registered_is_scored_by_the_evaluator(field) -> None:
    """The benchmark's top-level files are the evaluator's on the task's standard suite (as on
    every task): every controller of the registered placement and the free structure, with the
    twin criteria, the K-law at the K2 the placement study tuned."""
    from jointgym.evaluation.scenarios import CHAIN_STANDARD_EPISODES

    study = json.loads((field / "placements.json").read_text())
    summary = json.loads((field / "summary.json").read_text())
    K2 = study["placements"][0]["tuned_K2"]
    designed = ["zero", "paper", f"k-law:K2={K2!r}", "clipped-lqr", "clipped-lqg"]
    assert list(summary) == [*designed, "cma-es", "ppo", "per-step"]  # every shipped learned policy
    assert all(entry["episodes"] == CHAIN_STANDARD_EPISODES for entry in summary.values())
    assert summary["zero"]["peak_disp_ratio_mean"] == 1.0 and summary["ppo"]["rms_acc_ratio_mean"] > 0
    table = (field / "summary.md").read_text()
    assert "| CMA-ES gain (shipped) (`cma-es`) |" in table and "its joints as registered" in table
    assert "| per-step PPO (shipped) (`per-step`) |" in table
    assert (field / "episodes.csv").read_text().count("\n") == 1 + 8 * CHAIN_STANDARD_EPISODES
    assert (field / "J_per_policy.png").stat().st_size > 0


@pytest.mark.parametrize("task", ["jointgym/BeamChain-v0", "BeamChain-v0", "jointgym:BeamChain-v0"])
def test_the_tuning_budget_is_refused_on_a_chain_task(task, tmp_path, capsys) -> None:
    """(The bare name and the prefixed id are the registered task: its own refusal.)"""
    out = tmp_path / "o"
    argv = ["benchmark", "--task", task, "--tune-evaluations", "3", "--out", str(out)]
    assert main(argv) == 2
    assert "--tune-evaluations" in capsys.readouterr().err and not out.exists()


def test_modes_on_a_chain_task_need_policies_that_act_on_them(tmp_path, capsys) -> None:
    out = tmp_path / "o"
    assert main(["benchmark", "--task", "jointgym/BeamChain-v0", "--modes", "1", "--out", str(out)]) == 2
    err = capsys.readouterr().err.strip()
    assert "not with n_modes = 1" in err and "--no-learned" in err and len(err.splitlines()) == 1
    assert not out.exists()


def test_the_modes_a_chain_task_has_are_no_change_and_fewer_keep_a_smaller_model() -> None:
    from jointgym.commands.arguments import several_joint_settings

    assert several_joint_settings("jointgym/BeamChain-v0", None, 2) == ({}, 4)
    assert several_joint_settings("jointgym/BeamChainField-v0", None, 3) == ({}, 4)
    # Field's nominal model has 2 modes per span: at most the plant's
    field = "jointgym/BeamChainField-v0"
    assert several_joint_settings(field, None, 1) == ({"n_modes": 1, "model_modes": 1}, 4)
    assert several_joint_settings("jointgym/BeamChainField-v0", None, 5) == ({"n_modes": 5}, 4)


def test_a_chain_benchmark_runs_on_the_modes_given(tmp_path, monkeypatch) -> None:
    monkeypatch.setattr(placements, "EPISODES", 2)
    monkeypatch.setattr(placements, "TUNE_EPISODES", 2)
    out = tmp_path / "modes"
    argv = ["benchmark", "--task", "jointgym/BeamChain-v0", "--modes", "1", "--no-learned", "--out", str(out)]
    assert main(argv) == 0
    result = json.loads((out / "placements.json").read_text())
    assert result["settings"] == {"n_modes": 1} and len(result["placements"]) == 13
    assert "Task `jointgym/BeamChain-v0` (n_modes = 1)" in (out / "placements.md").read_text()
    header = "Task `jointgym/BeamChain-v0`, n_modes = 1, its joints as registered"
    assert header in (out / "summary.md").read_text()
    # the free structure and the controllers at one mode per span: J differs from the task's two
    from jointgym.agents.specs import parse_policy
    from jointgym.evaluation.rollout import drawn_J

    seed, task = placements.STANDARD_SEED, "jointgym/BeamChain-v0"
    row = result["placements"][1]  # a placement other than the registered one
    paper = row["controllers"]["paper law (own readings)"]["J_mean"]
    for spec, settings, recorded in (("zero", {}, result["free_J"]),
                                     ("paper", {"kinds": tuple(row["kinds"])}, paper)):
        policy = parse_policy(spec, task)
        J = {n: drawn_J(policy, 2, seed, task, n_modes=n, **settings).mean() for n in (1, 2)}
        assert recorded == pytest.approx(J[1], rel=1e-12) and J[1] != pytest.approx(J[2]), spec
    summary = json.loads((out / "summary.json").read_text())
    free = drawn_J(parse_policy("zero", task), 64, seed, task, n_modes=1).mean()  # the evaluator's suite
    assert summary["zero"]["J_mean"] == pytest.approx(free, rel=1e-12)


def test_drawn_episodes_are_the_same_disturbances_for_every_policy() -> None:
    """Episodes given as reset options (a pulse each, and each joint's mu on Field) do not depend
    on the reset seed; the reset seed alone draws other ones."""
    import numpy as np

    from jointgym.agents.laws import KLawPolicy
    from jointgym.evaluation.rollout import drawn_J, rollout
    from jointgym.training.gain_task import training_episodes

    task = "jointgym/BeamChain-v0"
    scenarios, mu = training_episodes(4, np.random.default_rng(3), task)
    first, again = (rollout(KLawPolicy(), scenarios, {}, seed, mu, task=task, only_J=True).metrics["J"]
                    for seed in (1, 2))
    np.testing.assert_array_equal(first, again)
    assert not np.array_equal(first, drawn_J(KLawPolicy(), 4, 1, task))
    _, mu = training_episodes(4, np.random.default_rng(3), "jointgym/BeamChainField-v0")
    assert mu.shape == (4, 3) and np.all((mu >= 0.35) & (mu <= 0.65))


def test_the_learned_rows_are_the_shipped_policies_on_the_same_pulses(field) -> None:
    from jointgym.agents.learned import shipped_policy_dir
    from jointgym.agents.trained import load_policy
    from jointgym.evaluation.rollout import drawn_J
    from jointgym.evaluation.scenarios import STANDARD_SEED

    task = "jointgym/BeamChainField-v0"
    row = json.loads((field / "placements.json").read_text())["placements"][0]["controllers"]
    for kind, label in (("cma-es", "CMA-ES gain (learned)"), ("ppo", "PPO gain (learned)")):
        J = drawn_J(load_policy(shipped_policy_dir(task, kind)), 6, STANDARD_SEED, task).mean()
        assert row[label]["J_mean"] == pytest.approx(J, rel=1e-12)
