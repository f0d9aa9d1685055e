"""What every subcommand shares: user errors (one line, exit status 2; the parser is
``jointgym.argparsing``), output folders."""

from __future__ import annotations

import argparse
import os
import shlex
import sys
from collections.abc import Sequence
from pathlib import Path

from jointgym.argparsing import cut


class CLIError(Exception):
    """A user error: printed as one line, exit status 2."""


def out_folder(text: str) -> str:
    """The ``--out`` of every command (an ``argparse`` type): a folder's name, not empty."""
    if not text.strip():
        raise argparse.ArgumentTypeError("must name a folder, got an empty name")
    return text


def add_no_progress(p: argparse.ArgumentParser, *aliases: str) -> None:
    """``--no-progress`` (and ``aliases``): the command draws no progress bar (for logs)."""
    p.add_argument("--no-progress", *aliases, dest="no_progress", action="store_true",
                   help="no progress bar (a log file gets none of its frames)")


def count(text: str) -> int:
    """A command-line whole number, also written like ``2e5`` (argparse ``type``); its range is
    checked by the command."""
    try:
        return int(text)
    except ValueError:
        pass
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a whole number, got {cut(repr(text), 60)}") from None
    if not value.is_integer():
        raise argparse.ArgumentTypeError(f"expected a whole number, got {cut(repr(text), 60)}")
    return int(value)


def processes(option: str, value: int, elsewhere: str = "") -> int:
    """``--option``'s number of processes at once, at most this machine's cores (each run is
    single-threaded: more only share them, and each holds its own memory); ``CLIError`` else."""
    cores = os.cpu_count() or 1
    if not 1 <= value <= cores:
        raise CLIError(f"--{option} must be in 1..{cores} (this machine's cores: more processes only share "
                       f"them), got {value}{elsewhere}")
    return value


def listing(names: list[str]) -> str:
    """The first three of ``names``, and ``...`` if there are more."""
    return ", ".join(names[:3]) + (", ..." if len(names) > 3 else "")


def holds_results(path: str | os.PathLike) -> list[str]:
    """The sorted names of what the folder ``path`` holds (empty if it is empty or absent).

    ``CLIError`` if ``path`` exists and is not a folder or cannot be read (too long a name, ...).
    """
    out = Path(path)
    try:
        if not out.exists():
            return []
        if not out.is_dir():
            raise CLIError(f"--out {out}: exists and is not a folder")
        return sorted(p.name for p in out.iterdir())
    except OSError as error:
        raise CLIError(f"--out {out}: {error.strerror or error}") from None


#: the file a command puts in its ``--out`` while it runs and removes when it succeeds: a folder
#: that holds it is a failed or interrupted run's, which the retry may write into without --force
UNFINISHED = ".unfinished"


#: the command line of this process's command, which ``UNFINISHED`` records (``set_command_line``)
_command_line: str | None = None


def set_command_line(words: Sequence[str]) -> None:
    """Record the command being run (``jointgym`` and its arguments), for ``UNFINISHED``."""
    global _command_line
    _command_line = shlex.join(["jointgym", *words])


def unfinished_marker_text() -> str:
    """What ``UNFINISHED`` holds: the command line of the run it marks."""
    return f"an unfinished run of: {_command_line or shlex.join(sys.argv)}\n"


def _unfinished_command(out: Path) -> str:
    """The command line an ``UNFINISHED`` marker in ``out`` records ("" if it records none)."""
    try:
        text = (out / UNFINISHED).read_text(errors="replace")
    except OSError:
        return ""
    prefix, _, line = text.partition(": ")
    return line.strip() if prefix == "an unfinished run of" else ""


def check_out_dir(path: str | os.PathLike, force: bool = False) -> Path:
    """Refuse ``path`` as an output folder if it holds anything, unless ``force`` or it holds an
    unfinished run (``UNFINISHED``) of the same command, which the retry replaces: a rerun never
    deletes the results of a run that finished, nor another command's unfinished ones. Creates
    nothing; ``CLIError`` (one line, exit status 2)."""
    out = Path(path)
    held = holds_results(out)
    if not held or force:
        return out
    if UNFINISHED not in held:
        raise CLIError(f"--out {out}: already holds results ({listing(held)}); pass --force to "
                       "write into it (files of the same names are replaced)")
    recorded = _unfinished_command(out)
    if _command_line is not None and recorded != _command_line:
        raise CLIError(f"--out {out}: holds the unfinished results of another command "
                       f"({cut(recorded or 'not recorded', 160)}); rerun that command to finish them, "
                       "or pass --force to write into it")
    return out


def prepare_out_dir(path: str | os.PathLike, force: bool = False, inside: bool = False) -> Path:
    """Create the folder ``path`` for a command's outputs and check it can be written.

    Refused as ``check_out_dir`` refuses; with ``force`` the command's outputs replace files of
    the same names and other files stay. The folder holds ``UNFINISHED`` until the command
    succeeds (``finish_out_dir``). Every refusal is a ``CLIError`` (one line, exit
    status 2): not a folder, not empty, a name too long, not writable.

    :param inside: ``path`` is a subfolder the command makes inside ``--out``: a symlink of that
        name is replaced by a real folder (removed only with ``force``), never written through
    """
    if inside and Path(path).is_symlink():
        if not force:
            raise CLIError(f"--out: {path} is a symbolic link; pass --force to replace it")
        Path(path).unlink()
    out = check_out_dir(path, force)
    try:
        out.mkdir(parents=True, exist_ok=True)
        probe = out / ".jointgym-write-test"
        fd = os.open(probe, os.O_WRONLY | os.O_CREAT | os.O_EXCL | getattr(os, "O_NOFOLLOW", 0), 0o600)
        os.close(fd)
        probe.unlink()
        marker = out / UNFINISHED
        if marker.is_symlink():
            marker.unlink()
        marker.write_text(unfinished_marker_text())
    except OSError as error:
        raise CLIError(f"--out {out}: cannot write there ({error.strerror or error})") from None
    return out


def finish_out_dir(path: str | os.PathLike) -> None:
    """Mark the command's ``--out`` (and the subfolders it made) as holding a finished run."""
    out = Path(path)
    for marker in [out / UNFINISHED, *out.glob(f"*/{UNFINISHED}")]:
        if marker.is_file() and not marker.is_symlink():
            marker.unlink()


def fail(prog: str, message: str) -> int:
    print(f"{prog}: error: {message}", file=sys.stderr)
    return 2
