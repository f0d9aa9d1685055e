"""Creating output files atomically, without following symlinks.

Every file jointgym writes is created by ``open_output``: the content goes to a new temporary
file in the same folder (``.<name>.<random>.tmp``, created with ``O_CREAT | O_EXCL | O_NOFOLLOW``)
which is renamed to the file's name once it is complete. A reader never sees half a file, and a
write that fails (a full disk, ...) removes its temporary file, leaves the name with what it held
before, and raises an ``OSError`` naming the file. An output folder may hold a link planted (or
left) under the name of an output, pointing at a file elsewhere: the rename replaces the link,
never writes through it. Whether an existing folder may be written into at all is the caller's
decision (``--force``).
"""

from __future__ import annotations

import errno
import math
import os
import secrets
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import IO, Any

from jointgym import jsonio

_CREATE = os.O_WRONLY | os.O_CREAT | os.O_EXCL | getattr(os, "O_NOFOLLOW", 0)
#: the most characters of the final name kept in a temporary name (a file name has at most 255 bytes)
_NAME_KEPT = 200


def _create_temporary(path: Path) -> tuple[int, Path]:
    """A new file beside ``path``, open for writing: its descriptor and name."""
    while True:
        temporary = path.with_name(f".{path.name[:_NAME_KEPT]}.{secrets.token_hex(4)}.tmp")
        try:
            return os.open(temporary, _CREATE, 0o666), temporary
        except FileExistsError:
            continue


def _naming(error: OSError, path: Path) -> OSError:
    """``error`` naming ``path`` (the file being written, not its temporary name)."""
    if error.errno is None:
        return error
    return type(error)(error.errno, error.strerror, str(path))


@contextmanager
def open_output(
    path: str | os.PathLike, binary: bool = False, newline: str | None = None
) -> Iterator[IO[Any]]:
    """A handle to write the new content of ``path`` into (text unless ``binary``); when the block
    ends the content replaces whatever file or link held the name (module docstring).

    A folder of that name raises ``IsADirectoryError`` before anything is created. If the block or
    the writing fails, the temporary file is removed and the error propagates (an ``OSError``
    naming ``path``).
    """
    path = Path(path)
    if path.exists() and not (path.is_symlink() or path.is_file()):
        raise IsADirectoryError(errno.EISDIR, "exists and is not a file", str(path))
    try:
        fd, temporary = _create_temporary(path)
    except OSError as error:
        raise _naming(error, path) from None
    try:
        handle = os.fdopen(fd, "wb") if binary else os.fdopen(fd, "w", encoding="utf-8", newline=newline)
        with handle:
            yield handle
        os.replace(temporary, path)
    except BaseException as error:
        temporary.unlink(missing_ok=True)
        if isinstance(error, OSError):
            raise _naming(error, path) from None
        raise


def csv_number(value: float, digits: int = 6) -> str:
    """A number as a results CSV cell of ``digits`` significant digits; an empty cell where it
    has no finite value (NaN: the energy never fell to 1 %), as JSON writes ``null``."""
    return f"{value:.{digits}g}" if math.isfinite(value) else ""


def write_text(path: str | os.PathLike, text: str) -> Path:
    """Write ``text`` to a new file at ``path`` (see ``open_output``); return the path."""
    with open_output(path) as handle:
        handle.write(text)
    return Path(path)


def write_json(path: str | os.PathLike, value: Any) -> Path:
    """Write ``value`` as strict JSON (``null`` for missing or non-finite numbers, ``jsonio``)."""
    return write_text(path, jsonio.dumps(value))


def save_figure(figure: Any, path: str | os.PathLike, **savefig_kwargs: Any) -> Path:
    """``figure.savefig`` into a new file at ``path``, the format taken from its suffix; the
    figure is closed (written or not)."""
    import matplotlib.pyplot as plt

    path = Path(path)
    try:
        with open_output(path, binary=True) as handle:
            figure.savefig(handle, format=path.suffix.lstrip(".") or "png", **savefig_kwargs)
    finally:
        plt.close(figure)
    return path
