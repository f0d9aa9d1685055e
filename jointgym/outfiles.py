"""Creating output files without following symlinks.

An output folder may hold a link planted (or left) under the name of an output, pointing at a file
elsewhere. Every file jointgym writes into an output folder is created by :func:`open_output`:
whatever entry holds the name (a file or a link) is removed, and the new file is created with
``O_CREAT | O_EXCL | O_NOFOLLOW``, so a link is replaced, never written through. Whether an
existing folder may be written into at all is the caller's decision (``--force``).
"""

from __future__ import annotations

import os
from pathlib import Path
from typing import IO, Any

from jointgym import jsonio

_CREATE = os.O_WRONLY | os.O_CREAT | os.O_EXCL | getattr(os, "O_NOFOLLOW", 0)


def open_output(path: str | os.PathLike, binary: bool = False, newline: str | None = None) -> IO[Any]:
    """A new, empty file at ``path`` open for writing (text unless ``binary``).

    An existing file or symlink of that name is removed first (the link, not its target); a
    folder of that name raises ``IsADirectoryError``.
    """
    path = Path(path)
    if path.is_symlink() or path.is_file():
        path.unlink()
    elif path.exists():
        raise IsADirectoryError(f"{path} exists and is not a file")
    fd = os.open(path, _CREATE, 0o666)
    if binary:
        return os.fdopen(fd, "wb")
    return os.fdopen(fd, "w", encoding="utf-8", newline=newline)


def write_text(path: str | os.PathLike, text: str) -> Path:
    """Write ``text`` to a new file at ``path`` (see :func:`open_output`); return the path."""
    with open_output(path) as handle:
        handle.write(text)
    return Path(path)


def write_json(path: str | os.PathLike, value: Any) -> Path:
    """Write ``value`` as strict JSON (``null`` for missing or non-finite numbers, :mod:`jsonio`)."""
    return write_text(path, jsonio.dumps(value))


def save_figure(figure: Any, path: str | os.PathLike, **savefig_kwargs: Any) -> Path:
    """``figure.savefig`` into a new file at ``path``, the format taken from its suffix."""
    path = Path(path)
    with open_output(path, binary=True) as handle:
        figure.savefig(handle, format=path.suffix.lstrip(".") or "png", **savefig_kwargs)
    return path
