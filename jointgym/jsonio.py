"""The one JSON encoder of jointgym: every JSON file the package writes goes through ``dumps``.

JSON has no NaN or infinity. A number that is missing or not finite is written as ``null``;
numpy scalars and arrays become plain numbers and lists, tuples become lists, paths become their
text and keys become strings. The result always parses with a strict parser
(``json.loads(text, parse_constant=...)`` raising on ``NaN``/``Infinity``). Depends on nothing
but numpy, so every layer can use it.
"""

from __future__ import annotations

import json
import math
from collections.abc import Mapping
from pathlib import PurePath
from typing import Any

import numpy as np


def to_json(value: Any) -> Any:
    """``value`` as plain JSON types, with every non-finite number replaced by ``None``.

    ``TypeError`` names the type of anything that has no JSON form (an object, a set, ...).
    """
    if isinstance(value, Mapping):
        return {str(k): to_json(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [to_json(v) for v in value]
    if isinstance(value, np.ndarray):
        return [to_json(v) for v in value.tolist()]
    if isinstance(value, PurePath):
        return str(value)
    if value is None or isinstance(value, (str, bool, np.bool_)):
        return bool(value) if isinstance(value, np.bool_) else value
    if isinstance(value, (int, np.integer)):
        return int(value)
    if isinstance(value, (float, np.floating)):
        number = float(value)
        return number if math.isfinite(number) else None
    raise TypeError(f"no JSON form for a {type(value).__name__}: {value!r}")


def dumps(value: Any) -> str:
    """Strict JSON text of ``value`` (indented, trailing newline); see ``to_json``."""
    return json.dumps(to_json(value), indent=2, allow_nan=False) + "\n"


def _refuse_constant(name: str) -> float:
    raise ValueError(f"not JSON: {name}")


#: the most digits of an integer in a file jointgym reads (a weight or a seed needs a few dozen)
MAX_INT_DIGITS = 100
#: the largest JSON file jointgym reads from a user [bytes] (a policy file is a few kilobytes)
MAX_JSON_BYTES = 16 * 2**20


def _parse_int(text: str) -> int:
    if len(text.lstrip("-")) > MAX_INT_DIGITS:
        raise ValueError(f"an integer of {len(text)} digits (at most {MAX_INT_DIGITS})")
    return int(text)


def loads_strict(text: str) -> Any:
    """Parse JSON, refusing ``NaN``, ``Infinity`` and ``-Infinity``, integers of more than
    ``MAX_INT_DIGITS`` digits and nesting deeper than Python's recursion allows: each a
    ``ValueError`` of one line."""
    try:
        return json.loads(text, parse_constant=_refuse_constant, parse_int=_parse_int)
    except RecursionError:
        raise ValueError("not JSON jointgym reads: nested too deeply") from None


def _int_or_infinity(text: str) -> int | float:
    if len(text.lstrip("-")) <= MAX_INT_DIGITS:
        return int(text)
    return -math.inf if text[0] == "-" else math.inf


def read_json(path: str | PurePath) -> Any:
    """A user's JSON file (at most ``MAX_JSON_BYTES``, nested no deeper than Python's recursion
    allows); ``ValueError`` ``"<path>: corrupt (...)"`` of one line for anything unreadable.
    ``NaN``, ``Infinity`` and integers of more than ``MAX_INT_DIGITS`` digits (read as
    infinite) are left for the reader's checks, which name the key that holds them."""
    from pathlib import Path

    try:
        with open(path, "rb") as handle:
            data = handle.read(MAX_JSON_BYTES + 1)
        if len(data) > MAX_JSON_BYTES:
            raise ValueError(f"larger than {MAX_JSON_BYTES} bytes")
        try:
            return json.loads(data.decode("utf-8"), parse_int=_int_or_infinity)
        except RecursionError:
            raise ValueError("nested too deeply") from None
    except (OSError, UnicodeDecodeError, ValueError) as error:
        reason = getattr(error, "strerror", None) or str(error).strip().splitlines()[0][:160]
        raise ValueError(f"{Path(path)}: corrupt ({type(error).__name__}: {reason})") from None


def whole_number(value: Any, low: int = 0, high: float = math.inf) -> bool:
    """Whether a value read from JSON is a whole number (not ``true``/``false``) in ``[low, high]``."""
    return isinstance(value, int) and not isinstance(value, bool) and low <= value <= high
