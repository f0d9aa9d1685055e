"""What every subcommand shares: one-line errors with exit status 2, output folders."""

from __future__ import annotations

import argparse
import os
import sys
from pathlib import Path
from typing import NoReturn


class CLIError(Exception):
    """A user error: printed as one line, exit status 2."""


class OneLineParser(argparse.ArgumentParser):
    """An ArgumentParser whose errors are one line (no usage dump) and exit with status 2."""

    def error(self, message: str) -> NoReturn:
        self.exit(2, f"{self.prog}: error: {message}\n")


def prepare_out_dir(path: str | os.PathLike, force: bool = False, expected: tuple[str, ...] = ()) -> Path:
    """Create ``path`` for outputs; refuse a folder holding other files unless ``force``.

    :param expected: names this command writes itself; a folder holding only these is reused
    """
    out = Path(path)
    if out.exists() and not out.is_dir():
        raise CLIError(f"--out {out}: exists and is not a folder")
    if out.is_dir() and not force:
        others = sorted(p.name for p in out.iterdir() if p.name not in expected)
        if others:
            raise CLIError(
                f"--out {out}: folder is not empty ({', '.join(others[:3])}"
                f"{', ...' if len(others) > 3 else ''}); pass --force to overwrite"
            )
    try:
        out.mkdir(parents=True, exist_ok=True)
        probe = out / ".jointgym-write-test"
        probe.write_text("")
        probe.unlink()
    except OSError as error:
        raise CLIError(f"--out {out}: cannot write there ({error.strerror or error})") from None
    return out


def fail(prog: str, message: str) -> int:
    print(f"{prog}: error: {message}", file=sys.stderr)
    return 2
