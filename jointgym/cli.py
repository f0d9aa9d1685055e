"""The ``jointgym`` command: ``jointgym <subcommand> [options]``; ``jointgym -h`` lists them."""

from __future__ import annotations

import importlib
import sys
from collections.abc import Sequence

from jointgym.commands.common import CLIError, OneLineParser, fail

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


def build_parser() -> OneLineParser:
    parser = OneLineParser(
        prog="jointgym",
        description="Semi-active friction-joint damping of two flexible beams: simulate, "
        "reproduce the paper, evaluate and train controllers.",
    )
    subparsers = parser.add_subparsers(dest="command", required=True, metavar="COMMAND")
    for name, module_name in COMMANDS.items():
        try:
            module = importlib.import_module(module_name)
        except ModuleNotFoundError as error:
            if error.name == module_name:
                continue  # subcommand not built yet
            raise
        module.add_parser(subparsers, name)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    prog = f"jointgym {args.command}"
    try:
        return int(args.func(args) or 0)
    except (CLIError, ValueError) as error:
        return fail(prog, str(error).splitlines()[0] if str(error) else type(error).__name__)
    except KeyboardInterrupt:
        print(f"{prog}: interrupted", file=sys.stderr)
        return 130


if __name__ == "__main__":
    sys.exit(main())
