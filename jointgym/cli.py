"""The ``jointgym`` command: ``jointgym <subcommand> [options]``; ``jointgym -h`` lists them.

Subcommand modules import only what their parsers need; the simulation, plotting and learning
libraries load inside each command's ``run``, so ``jointgym -h`` stays fast.
"""

from __future__ import annotations

import contextlib
import importlib
import os
import sys
from collections.abc import Iterator, Sequence

from jointgym.argparsing import OneLineParser
from jointgym.commands.common import CLIError, fail, finish_out_dir, set_command_line

#: subcommand name -> module with ``add_parser(subparsers)`` setting ``func(args) -> int``
COMMANDS = {
    "simulate": "jointgym.commands.simulate",
    "paper": "jointgym.commands.paper",
    "evaluate": "jointgym.commands.evaluate",
    "benchmark": "jointgym.commands.benchmark",
    "tune-law": "jointgym.commands.tune_law",
    "train": "jointgym.commands.train",
    "sweep": "jointgym.commands.sweep",
}


class SubcommandImportError(ImportError):
    """A subcommand module failed to import (a broken installation, not a user error)."""


def build_parser() -> OneLineParser:
    """The parser of every subcommand; ``SubcommandImportError`` if a module fails to import."""
    parser = OneLineParser(
        prog="jointgym",
        description="Semi-active friction-joint damping of two flexible beams: simulate, "
        "reproduce the paper, evaluate and train controllers.",
    )
    from importlib.metadata import PackageNotFoundError, version

    try:
        installed = version("jointgym")
    except PackageNotFoundError:  # a clone used without installing
        installed = "unknown (not installed)"
    parser.add_argument("--version", action="version", version=f"jointgym {installed}")
    subparsers = parser.add_subparsers(dest="command", required=True, metavar="COMMAND")
    for name, module_name in COMMANDS.items():
        try:
            module = importlib.import_module(module_name)
        except Exception as error:
            raise SubcommandImportError(
                f"subcommand {name} ({module_name}) failed to import: {type(error).__name__}: {error}"
            ) from error
        module.add_parser(subparsers, name)
    return parser


def _one_line(error: BaseException) -> str:
    text = str(error).strip()
    return text.splitlines()[0] if text else type(error).__name__


@contextlib.contextmanager
def one_blas_thread() -> Iterator[None]:
    """numpy's BLAS on one thread in this process and in the processes it starts (``--jobs``): the
    small products of the batched environments give the same bits whatever the machine's core
    count (on the Field tasks a last-bit difference can change a switching law's episode), and
    are no slower. Torch's threads are ``--torch-threads``'s."""
    from threadpoolctl import threadpool_limits

    before = os.environ.get("OPENBLAS_NUM_THREADS")
    os.environ["OPENBLAS_NUM_THREADS"] = "1"
    try:
        with threadpool_limits(limits=1, user_api="blas"):
            yield
    finally:
        if before is None:
            os.environ.pop("OPENBLAS_NUM_THREADS", None)
        else:
            os.environ["OPENBLAS_NUM_THREADS"] = before


def main(argv: Sequence[str] | None = None) -> int:
    try:
        parser = build_parser()
    except SubcommandImportError as error:
        print(f"jointgym: internal error: {_one_line(error)}", file=sys.stderr)
        return 1
    if not (sys.argv[1:] if argv is None else list(argv)):
        parser.print_usage(sys.stderr)
        print(f"jointgym: error: a command is needed: {', '.join(COMMANDS)} (jointgym -h says what each "
              "does)", file=sys.stderr)
        return 2
    words = sys.argv[1:] if argv is None else list(argv)
    if words[0].startswith("-") and words[0] not in ("-h", "--help", "--version"):
        print(f"jointgym: error: unknown option {words[0]!r}; a command comes first: {', '.join(COMMANDS)} "
              "(jointgym -h says what each does)", file=sys.stderr)
        return 2
    args = parser.parse_args(argv)
    set_command_line(words)
    prog = f"jointgym {args.command}"
    try:
        with one_blas_thread():
            code = int(args.func(args) or 0)
        if code == 0 and getattr(args, "out", None) and args.command != "train":
            finish_out_dir(args.out)
        return code
    except (CLIError, ValueError) as error:
        return fail(prog, _one_line(error))
    except OSError as error:  # a write that failed midway: disk full, folder removed, ...
        where = f"{error.filename}: " if error.filename else ""
        return fail(prog, f"{where}{error.strerror or _one_line(error)}")
    except KeyboardInterrupt:
        print(f"{prog}: interrupted", file=sys.stderr)
        return 130
    except MemoryError:
        return fail(prog, "not enough memory for this run: use fewer environments, episodes or modes, or "
                          "a shorter run")


if __name__ == "__main__":
    sys.exit(main())
