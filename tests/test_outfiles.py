"""Every file is written to a temporary name and renamed: a full disk leaves no partial file and
the error names the file."""

from __future__ import annotations

import errno
import os

import pytest

from jointgym import outfiles
from jointgym.cli import main


def no_space() -> OSError:
    return OSError(errno.ENOSPC, os.strerror(errno.ENOSPC))


def test_a_failed_write_leaves_the_name_as_it_was_and_names_the_file(tmp_path) -> None:
    path = tmp_path / "summary.json"
    path.write_text("earlier\n")
    with pytest.raises(OSError) as raised:
        with outfiles.open_output(path) as handle:
            handle.write("half of the new content")
            handle.flush()
            raise no_space()
    assert raised.value.errno == errno.ENOSPC and raised.value.filename == str(path)
    assert path.read_text() == "earlier\n"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["summary.json"]  # no temporary file left


def test_a_new_file_is_complete_or_absent(tmp_path) -> None:
    path = tmp_path / "trajectory.csv"
    with outfiles.open_output(path) as handle:
        handle.write("t,y1\n")
        assert not path.exists()  # readers never see the file being written
    assert path.read_text() == "t,y1\n"


def test_a_full_disk_during_evaluates_plot_is_one_line_and_leaves_no_partial_png(
        monkeypatch, tmp_path, capsys) -> None:
    from matplotlib.figure import Figure

    savefig = Figure.savefig

    def half_then_full(self, handle, *args, **kwargs):  # the first figure, J_per_policy.png, fails
        handle.write(b"\x89PNG\r\n\x1a\n" + b"\0" * 64)  # a truncated PNG
        raise no_space()

    monkeypatch.setattr(Figure, "savefig", half_then_full)
    out = tmp_path / "eval"
    code = main(["evaluate", "--policy", "paper", "--scenario", "paper", "--out", str(out)])
    err = capsys.readouterr().err
    assert code == 2 and "Traceback" not in err, err
    last = err.rsplit("\r", 1)[-1]  # after what the progress bar drew and erased
    assert last.strip() == f"jointgym evaluate: error: {out / 'J_per_policy.png'}: No space left on device"
    assert last.count("\n") == 1, last
    assert not (out / "J_per_policy.png").exists()
    assert not [p.name for p in out.iterdir() if p.name.endswith(".tmp")]
    # what finished before the failure is kept, whole: the header and the policy's row
    rows = (out / "episodes.csv").read_text().splitlines()
    assert [row.split(",")[0] for row in rows] == ["policy", "paper"]
    monkeypatch.setattr(Figure, "savefig", savefig)
    assert main(["evaluate", "--policy", "paper", "--scenario", "paper", "--out", str(out), "--force"]) == 0
    assert (out / "J_per_policy.png").read_bytes().startswith(b"\x89PNG")


def test_a_full_disk_while_saving_weights_leaves_no_partial_file(monkeypatch, tmp_path) -> None:
    import torch

    from jointgym.agents.trained import write_weights

    def half_then_full(obj, handle, *args, **kwargs):
        handle.write(b"PK\x03\x04")
        raise no_space()

    monkeypatch.setattr(torch, "save", half_then_full)
    with pytest.raises(OSError, match="No space left on device") as raised:
        write_weights(tmp_path / "weights.pt", torch.nn.Linear(2, 1))
    assert raised.value.filename == str(tmp_path / "weights.pt")
    assert list(tmp_path.iterdir()) == []


def test_a_number_with_no_value_is_an_empty_csv_cell(tmp_path) -> None:
    """``t_1pct`` of a pulse whose energy never falls to 1 % in the episode: empty in
    episodes.csv (``null`` in summary.json), never ``nan``."""
    from jointgym.cli import main
    from jointgym.outfiles import csv_number

    assert csv_number(float("nan")) == "" and csv_number(0.1234567) == "0.123457"
    out = tmp_path / "e"
    assert main(["evaluate", "--policy", "zero", "--scenario", "paper", "--out", str(out)]) == 0
    header, row = (out / "episodes.csv").read_text().splitlines()
    cells = dict(zip(header.split(","), row.split(","), strict=True))
    assert cells["t_1pct"] == "" and "nan" not in row.lower()
