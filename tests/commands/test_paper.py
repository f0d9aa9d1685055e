"""``jointgym paper`` end to end at reduced resolution, and its handling of bad output folders."""

from __future__ import annotations

import collections
import io
import json
import re
import sys

import pytest

from jointgym.cli import main
from jointgym.paper import claims as claims_module
from jointgym.paper.claims import CLAIMS
from jointgym.paper.reproduce import OUTPUT_NAMES

FIGURES = [f"fig{n}" for n in range(5, 12)]


JUDGED: collections.Counter[str] = collections.Counter()


def _counted(judge):
    def counted(results):
        JUDGED[judge.__name__] += 1
        return judge(results)
    return counted


@pytest.fixture(scope="module")
def run(tmp_path_factory):
    """One ``jointgym paper --fast --force`` into a folder that already holds a stray file and
    links, named as outputs, to files outside it, counting how often each claim is judged (in
    :data:`JUDGED`)."""
    out = tmp_path_factory.mktemp("paper")
    (out / "notes.txt").write_text("keep me")
    outside = out.parent / f"{out.name}-outside"
    outside.mkdir()
    for name in ("summary.json", "fig5.png", "report.md"):
        (outside / name).write_text("precious")
        (out / name).symlink_to(outside / name)
    capture = pytest.MonkeyPatch()
    stderr, stdout = io.StringIO(), io.StringIO()
    capture.setattr(sys, "stderr", stderr)
    capture.setattr(sys, "stdout", stdout)
    capture.setattr(claims_module, "CLAIMS", tuple(_counted(judge) for judge in CLAIMS))
    try:
        code = main(["paper", "--out", str(out), "--fast", "--force"])
    finally:
        capture.undo()
    return out, code, stdout.getvalue(), stderr.getvalue()


def test_planted_links_are_replaced_not_followed(run):
    out = run[0]
    for name in ("summary.json", "fig5.png", "report.md"):
        assert not (out / name).is_symlink() and (out / name).stat().st_size > 100, name
    targets = sorted((out.parent / f"{out.name}-outside").iterdir())
    assert [p.name for p in targets] == ["fig5.png", "report.md", "summary.json"]
    assert all(p.read_text() == "precious" for p in targets)


def test_summary_is_strict_json(run):
    from jointgym.jsonio import loads_strict

    summary = loads_strict((run[0] / "summary.json").read_text())  # raises on NaN / Infinity
    assert summary["figures"]["fig11"]["J"] > 0


def test_writes_every_output(run):
    out, code, stdout, stderr = run
    assert code == 0
    for name in OUTPUT_NAMES:
        assert (out / name).is_file(), name
    assert (out / "notes.txt").read_text() == "keep me"  # --force writes beside, deletes nothing
    assert "jointgym paper (fast resolution): 17 claims" in stdout
    assert "jointgym paper" in stderr and "task" in stderr  # the progress bar


def test_each_claim_is_judged_once(run):
    assert JUDGED == {judge.__name__: 1 for judge in CLAIMS}


def test_pngs_are_small_images(run):
    out = run[0]
    total = 0
    for name in OUTPUT_NAMES:
        if name.endswith(".png"):
            data = (out / name).read_bytes()
            assert data[:8] == b"\x89PNG\r\n\x1a\n"
            assert len(data) < 150_000, name
            total += len(data)
    assert total < 1_000_000


def test_summary_holds_the_required_numbers(run):
    summary = json.loads((run[0] / "summary.json").read_text())
    assert summary["omega_11"] == pytest.approx(69.79, abs=0.01)
    assert summary["omega_21"] == pytest.approx(21.54, abs=0.01)
    assert summary["k2_optimum"] == pytest.approx(5970, rel=0.01)
    assert summary["k2_optimum_min_damping_ratio"] == pytest.approx(0.314, abs=0.001)
    assert summary["fig8_permanent_stick_time"] == pytest.approx(0.25, abs=0.005)
    assert sorted(summary["figures"]) == sorted(FIGURES)
    for name in FIGURES:
        figure = summary["figures"][name]
        assert 0.0 <= figure["final_energy_fraction"] <= 1.0
        assert 0.0 <= figure["stuck_fraction"] <= 1.0
        envelope = figure["envelope"]
        assert envelope["kind"] in ("linear", "exponential", "undetermined")
        assert set(envelope) >= {"r2_linear", "r2_exponential", "n_peaks"}
    assert summary["figures"]["fig5"]["envelope"]["kind"] == "exponential"
    assert summary["figures"]["fig7"]["envelope"]["kind"] == "linear"
    assert len(summary["claims"]) == len(CLAIMS)


def test_report_has_one_row_per_claim(run):
    out = run[0]
    report = (out / "report.md").read_text()
    table = (out / "claims.md").read_text()
    rows = [line for line in table.splitlines() if line.startswith("| ") and not line.startswith("| claim")]
    assert len(rows) == len(CLAIMS)
    assert all(re.search(r"\| (yes|no|partly) \|$", row) for row in rows)
    assert table.strip() in report
    assert "(fig4.png)" in report and "(k_study.png)" in report


def test_non_empty_folder_is_refused_and_left_alone(tmp_path, capsys):
    (tmp_path / "fig5.png").write_text("not mine")
    (tmp_path / "data.csv").write_text("1,2")
    assert main(["paper", "--out", str(tmp_path), "--fast", "--quiet"]) == 2
    err = capsys.readouterr().err
    assert len(err.strip().splitlines()) == 1 and "--force" in err
    assert (tmp_path / "fig5.png").read_text() == "not mine"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["data.csv", "fig5.png"]


def test_unwritable_out_is_one_line_exit_2(tmp_path, capsys):
    blocker = tmp_path / "file"
    blocker.write_text("")
    for out in (blocker, blocker / "sub"):
        assert main(["paper", "--out", str(out), "--fast", "--quiet"]) == 2
        err = capsys.readouterr().err
        assert len(err.strip().splitlines()) == 1 and err.startswith("jointgym paper: error: --out")
