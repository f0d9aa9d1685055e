"""`jointgym evaluate`, `tune-law` and `benchmark` as a user runs them."""

from __future__ import annotations

import csv
import json
import subprocess
import sys

import pytest

from jointgym.cli import main


def test_evaluate_writes_every_output(tmp_path, capsys) -> None:
    out = tmp_path / "eval"
    code = main(["evaluate", "--policy", "paper", "--policy", "constant:N=25", "--scenario", "paper",
                 "--scenario", "random:2", "--out", str(out)])
    assert code == 0
    for name in ("episodes.csv", "summary.json", "summary.md", "J_per_policy.png", "paper_response.png"):
        assert (out / name).is_file(), name
    rows = list(csv.DictReader(open(out / "episodes.csv")))
    assert [r["policy"] for r in rows] == ["paper"] * 3 + ["constant:N=25"] * 3
    assert [r["scenario"] for r in rows[:3]] == ["paper", "random:2#0", "random:2#1"]
    assert set(rows[0]) == {"policy", "scenario", "J", "t_1pct", "final_fraction", "peak_force",
                            "mean_force", "stuck_fraction", "peak_disp_ratio", "rms_disp_ratio",
                            "peak_acc_ratio", "rms_acc_ratio"}
    summary = json.loads((out / "summary.json").read_text())
    assert set(summary) == {"paper", "constant:N=25"}
    assert summary["paper"]["episodes"] == 3
    assert summary["paper"]["J_mean"] == pytest.approx(sum(float(r["J"]) for r in rows[:3]) / 3, rel=1e-5)
    table = capsys.readouterr().out
    assert "| `paper` |" in table and "1.000" in table
    header = (out / "summary.md").read_text().splitlines()[0]
    assert header == ("Task `jointgym/TwoBeam-v0`: 3 pulses (paper, random:2), any noise and friction from "
                      "reset(seed=0).")


def test_a_summary_says_what_its_numbers_are_of(tmp_path) -> None:
    """summary.md names the task, the plant's changes, mu, the scenarios and the seed: the
    command that reproduces it, on one joint as on several."""
    out = tmp_path / "eval"
    assert main(["evaluate", "--task", "TwoBeamField-v0", "--policy", "paper", "--episodes", "2",
                 "--seed", "4", "--modes", "4", "--mu", "0.4", "--out", str(out), "--no-progress"]) == 0
    assert (out / "summary.md").read_text().splitlines()[0] == (
        "Task `jointgym/TwoBeamField-v0`, 4 modes per beam, mu = 0.4: 2 pulses (random:2), any noise and "
        "friction from reset(seed=4).")


@pytest.mark.parametrize(("task", "modes", "expected"), [
    ("jointgym/TwoBeamField-v0", "2 modes per beam",
     "1 pulse (paper), any noise and friction from reset(seed=5)"),
    # 3 modes per span is the task's own: shown as given all the same
    ("jointgym/BeamChainField-v0", "3 modes per span", "paper, any noise and friction from reset(seed=5)"),
])
def test_a_summary_of_given_pulses_names_the_seed_of_their_draws(tmp_path, task, modes, expected) -> None:
    """Given pulses on a task that draws noise and friction: the seed of those draws is named, on
    one joint as on several (their J depends on it), and ``--modes`` is shown as given."""
    out = tmp_path / "eval"
    assert main(["evaluate", "--task", task, "--policy", "paper", "--scenario", "paper", "--seed", "5",
                 "--modes", modes.split()[0], "--out", str(out), "--no-progress"]) == 0
    header = (out / "summary.md").read_text().splitlines()[0]
    assert header == f"Task `{task}`, {modes}: {expected}."


def test_interrupted_evaluate_keeps_finished_policies(tmp_path, monkeypatch) -> None:
    import jointgym.evaluation.evaluate as evaluate

    real = evaluate.rollout
    calls = []

    def flaky(*args, **kwargs):
        if kwargs.get("steps") == 0:  # the up-front check of every policy
            return real(*args, **kwargs)
        calls.append(1)
        if len(calls) == 3:  # the free-joint twin, then zero, then paper is interrupted
            raise KeyboardInterrupt
        return real(*args, **kwargs)

    monkeypatch.setattr(evaluate, "rollout", flaky)
    out = tmp_path / "eval"
    assert main(["evaluate", "--policy", "zero", "--policy", "paper", "--scenario", "paper",
                 "--out", str(out)]) == 130
    rows = list(csv.DictReader(open(out / "episodes.csv")))
    assert [r["policy"] for r in rows] == ["zero"]
    assert "zero" in json.loads((out / "summary.json").read_text())


@pytest.mark.parametrize(
    ("argv", "needle"),
    [
        (["--policy", "bogus"], "valid forms"),
        (["--policy", "paper", "--scenario", "random:0"], "valid forms"),
        (["--policy", "paper", "--scenario", "paper", "--suite", "standard"], "not both"),
        (["--policy", "ppo:/nonexistent/run"], "no such file"),
        (["--policy", "paper", "--modes", "0"], "modes"),
        (["--policy", "paper", "--seed", "-1", "--scenario", "paper"], "--seed"),
        (["--policy", "paper", "--scenario", "pulse:amp=0"], "no energy"),
        (["--policy", "paper", "--suite", "standard", "--episodes", "3"], "--episodes is the number of"),
        (["--policy", "paper", "--scenario", "paper", "--episodes", "3"], "give random:N as a --scenario"),
        (["--policy", "paper", "--scenario", "pulse:x=1.5"], "x must be in [0, 1]"),
    ],
)
def test_evaluate_bad_input_exits_2_with_one_line(argv, needle, tmp_path, capsys) -> None:
    out = tmp_path / "x"
    assert main(["evaluate", *argv, "--out", str(out)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and needle in err[0]
    assert not out.exists()


def test_evaluate_refuses_a_folder_with_other_files(tmp_path, capsys) -> None:
    (tmp_path / "notes.txt").write_text("keep me")
    assert main(["evaluate", "--policy", "zero", "--scenario", "paper", "--out", str(tmp_path)]) == 2
    assert (tmp_path / "notes.txt").read_text() == "keep me"


def test_cli_error_has_no_traceback() -> None:
    result = subprocess.run([sys.executable, "-m", "jointgym.cli", "evaluate", "--policy", "nope"],
                            capture_output=True, text=True)
    assert result.returncode == 2
    assert len(result.stderr.strip().splitlines()) == 1 and "Traceback" not in result.stderr


def test_python_m_jointgym_is_the_command() -> None:
    """``python -m jointgym`` runs the ``jointgym`` command: its version, and its one-line errors."""
    from jointgym import __version__

    version = subprocess.run([sys.executable, "-m", "jointgym", "--version"], capture_output=True, text=True)
    assert version.returncode == 0 and __version__ in version.stdout
    bad = subprocess.run([sys.executable, "-m", "jointgym", "evaluate", "--policy", "nope"],
                         capture_output=True, text=True)
    assert bad.returncode == 2 and len(bad.stderr.strip().splitlines()) == 1


def test_tune_law_improves_on_the_paper_law(capsys) -> None:
    assert main(["tune-law", "--scenario", "random:3", "--seed", "5", "--max-evaluations", "20"]) == 0
    out = capsys.readouterr().out
    J_tuned = float(out.split("mean J = ")[1].split()[0])
    J_paper = float(out.split("paper's law: ")[1].split(";")[0])
    assert J_tuned < J_paper
    assert "policy spec: k-law:K0=" in out
