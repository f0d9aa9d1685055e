"""``jointgym benchmark``: its rows carry the spec a user can copy (full precision, no machine's
paths), and a copied row re-runs to the same numbers."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from jointgym.cli import main
from tests.conftest import table_rows


@pytest.fixture(scope="module")
def benchmarked(tmp_path_factory) -> Path:
    out = tmp_path_factory.mktemp("bench") / "reports"
    assert main(["benchmark", "--tune-evaluations", "3", "--out", str(out)]) == 0
    return out


def test_rows_name_the_shipped_policies_as_typed_and_no_path(benchmarked) -> None:
    rows = table_rows(benchmarked / "summary.md")
    assert {"cma-es", "ppo", "per-step", "paper", "zero"} <= set(rows)
    text = (benchmarked / "summary.md").read_text() + (benchmarked / "summary.json").read_text()
    assert str(Path.cwd()) not in text and "/policies/" not in text


def test_tuned_rows_hold_the_tuning_at_full_precision(benchmarked) -> None:
    tuning = json.loads((benchmarked / "tuning.json").read_text())
    rows = table_rows(benchmarked / "summary.md")
    assert f"constant:N={tuning['constant']['N']!r}" in rows
    law = tuning["k_law"]
    assert f"k-law:K0={law['K0']!r},K1={law['K1']!r},K2={law['K2']!r}" in rows


def test_a_copied_row_re_runs_to_the_same_J(benchmarked, tmp_path, capsys) -> None:
    rows = table_rows(benchmarked / "summary.md")
    copied = [spec for spec in rows if spec.startswith(("constant:", "k-law:"))] + ["cma-es"]
    args = ["evaluate", "--suite", "standard", "--out", str(tmp_path / "again")]
    for spec in copied:
        args += ["--policy", spec]
    assert main(args) == 0
    again = table_rows(tmp_path / "again" / "summary.md")
    for spec in copied:
        assert again[spec] == rows[spec], spec
