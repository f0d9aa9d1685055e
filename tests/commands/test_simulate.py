"""``jointgym simulate``: its files, and one-line errors with exit status 2 for bad options."""

from __future__ import annotations

import csv
import json
import subprocess
import sys

import numpy as np
import pytest

from jointgym import cli
from jointgym.dynamics import ActiveLaw, simulate_two_beam

HEADER = "t,y1,y2,theta,theta_dot,normal_force,friction_moment,stuck,energy"


def test_writes_trajectory_and_plot(tmp_path, capsys):
    out = tmp_path / "run"
    code = cli.main(["simulate", "--law", "constant", "--normal-force", "25", "--t-end", "0.05",
                     "--dt", "0.001", "--out", str(out)])
    assert code == 0
    printed = capsys.readouterr().out
    assert all(f"{out}/{name}" in printed and (out / name).is_file()
               for name in ("trajectory.csv", "response.png", "summary.json"))
    lines = (out / "trajectory.csv").read_text().splitlines()
    assert lines[0] == HEADER
    rows = list(csv.reader(lines[1:]))
    assert len(rows) == 51  # one row per --dt, t = 0 .. t_end
    data = np.array(rows, dtype=float)
    np.testing.assert_allclose(data[:, 0], np.arange(51) * 1e-3, atol=1e-12)
    assert set(np.unique(data[:, 7])) <= {0.0, 1.0}
    # the CSV holds the same run as the library call
    expected = simulate_two_beam(ActiveLaw(K0=25.0), t_end=0.05, dt=1e-3)
    np.testing.assert_allclose(data[:, 1], expected.outputs[0, :, 0], rtol=1e-8, atol=1e-15)
    np.testing.assert_allclose(data[:, 8], expected.energy[0], rtol=1e-8, atol=1e-15)
    png = (out / "response.png").read_bytes()
    assert png[:8] == b"\x89PNG\r\n\x1a\n" and len(png) > 1000
    summary = json.loads((out / "summary.json").read_text())
    assert summary["solver"] == "fixed-step" and summary["energy_ref"] > 0


def test_exact_solver_and_rerun_needs_force(tmp_path):
    out = tmp_path / "run"
    args = ["simulate", "--exact", "--law", "passive", "--k0", "5", "--t-end", "0.02", "--dt", "0.002",
            "--out", str(out)]
    assert cli.main(args) == 0
    first = (out / "trajectory.csv").read_text()
    assert cli.main(args) == 2  # a rerun never replaces earlier results unasked
    assert (out / "trajectory.csv").read_text() == first
    assert cli.main([*args, "--force"]) == 0
    lines = (out / "trajectory.csv").read_text().splitlines()
    assert lines[0] == HEADER and len(lines) == 1 + 11
    assert json.loads((out / "summary.json").read_text())["solver"] == "event-driven"


BAD = [
    (["--dt", "-1"], "dt must be > 0"),
    (["--t-end", "nan"], "t_end must be > 0"),
    (["--mu", "-0.5"], "mu must be >= 0"),
    (["--law", "passive", "--alpha", "95"], "alpha must be in [0, 90)"),
    (["--K2", "-5"], "K2 must be >= 0"),
    (["--modes", "0"], "n_modes must be an integer >= 1"),
    (["--pulse", "beam=3"], "beam must be 1 or 2"),
    (["--x0", "1,2"], "--x0"),
    (["--control-period", "0.00015"], "control_period must be a multiple of dt"),
    (["--control-period", "100"], "s (dt to t_end), got 100"),
    (["--dt", "abc"], "invalid float value"),
    (["--dt", "1"], "dt must be at most 0.05 of the beams' shorter fundamental period (0.09 s)"),
    (["--t-end", "1000"], "t_end / dt must be at most 2.41e+06 steps with a state of 4 entries"),
    (["--modes", "32", "--t-end", "10"], "steps with a state of 128 entries"),
    (["--law", "wrong"], "invalid choice"),
    (["--pulse", "amp=0"], "nothing to simulate"),
    (["--law", "active", "--normal-force", "25"], "--normal-force is an option of --law constant, not of"),
    (["--law", "constant", "--K2", "6000"], "--K2 is an option of --law active"),
    (["--law", "none", "--alpha", "20"], "--alpha is an option of --law passive"),
    (["--K2", "100", "--k1", "5"], "--k1 is an option of --law passive, not of --law active"),
]


@pytest.mark.parametrize("options, message", BAD, ids=[" ".join(o) for o, _ in BAD])
def test_bad_options_one_line_exit_2(options, message, tmp_path, capsys):
    out = tmp_path / "never"
    try:
        code = cli.main(["simulate", *options, "--t-end", "0.01", "--out", str(out)]
                        if "--t-end" not in options else ["simulate", *options, "--out", str(out)])
    except SystemExit as exit_:  # argparse errors exit from inside parse_args
        code = exit_.code
    captured = capsys.readouterr()
    assert code == 2
    assert captured.err.count("\n") == 1 and captured.err.endswith("\n")
    assert message in captured.err and captured.err.startswith("jointgym")
    assert "Traceback" not in captured.err
    assert not out.exists()  # validated before anything is written


def test_refuses_foreign_folder(tmp_path, capsys):
    (tmp_path / "notes.txt").write_text("mine")
    code = cli.main(["simulate", "--t-end", "0.01", "--out", str(tmp_path)])
    err = capsys.readouterr().err
    assert code == 2 and err.count("\n") == 1 and "--force" in err
    assert sorted(p.name for p in tmp_path.iterdir()) == ["notes.txt"]


def test_subprocess_bad_option(tmp_path):
    result = subprocess.run(
        [sys.executable, "-m", "jointgym.cli", "simulate", "--dt", "-1", "--t-end", "0.01"],
        capture_output=True, text=True, timeout=120, cwd=tmp_path,
    )
    assert result.returncode == 2
    assert result.stderr.splitlines() == ["jointgym simulate: error: dt must be > 0, got -1.0"]
    assert result.stdout == ""
    assert list(tmp_path.iterdir()) == []
