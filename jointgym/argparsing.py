"""The command line of every jointgym command (``jointgym ...`` and the module scripts such as
``python -m jointgym.training.selection``): the parser, with one-line errors and exit status 2,
and how much of a message a command prints."""

from __future__ import annotations

import argparse
import difflib
import sys
from typing import Any, NoReturn


def cut(message: str, limit: int = 400) -> str:
    """A message cut to ``limit`` characters: what a command prints of an error."""
    return message if len(message) <= limit else message[: limit - 3] + "..."


class OneLineParser(argparse.ArgumentParser):
    """An ArgumentParser whose errors are one line (no usage dump) and exit with status 2.

    An option it does not know is named first, with the closest known options, even when a
    required option is missing too (``--polcy paper`` is a typo of ``--policy``, not a missing
    ``--policy``). Options are whole words: no abbreviations (``--forc`` is not ``--force``).
    """

    _arguments: list[str] = []

    def __init__(self, *args: Any, **kwargs: Any) -> None:
        kwargs.setdefault("allow_abbrev", False)
        super().__init__(*args, **kwargs)

    def parse_known_args(self, args=None, namespace=None):  # noqa: ANN001, ANN201 - argparse's own
        self._arguments = list(sys.argv[1:] if args is None else args)
        namespace, extras = super().parse_known_args(args, namespace)
        if self._unknown_options():
            self.error("unrecognized arguments")
        return namespace, extras

    def _unknown_options(self) -> list[str]:
        """The ``--options`` among this parser's arguments that it does not define (none for a
        parser of subcommands: its arguments are theirs)."""
        if self._subparsers is not None:
            return []
        known = self._option_string_actions
        unknown = []
        for argument in self._arguments:
            if argument == "--":
                break
            if argument.startswith("--") and argument.split("=", 1)[0] not in known:
                unknown.append(argument.split("=", 1)[0])
        return unknown

    def error(self, message: str) -> NoReturn:
        unknown = self._unknown_options()
        if unknown:
            options = sorted(option for option in self._option_string_actions if option.startswith("--"))
            close = difflib.get_close_matches(unknown[0], options, n=2, cutoff=0.6)
            hint = f" (did you mean {' or '.join(close)}?)" if close else f"; options: {', '.join(options)}"
            message = f"unknown option {cut(unknown[0], 40)}{hint}"
        self.exit(2, f"{self.prog}: error: {message}\n")
