"""The one JSON encoder of jointgym: every JSON file the package writes goes through :func:`dumps`.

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
    """Strict JSON text of ``value`` (indented, trailing newline); see :func:`to_json`."""
    return json.dumps(to_json(value), indent=2, allow_nan=False) + "\n"


def _refuse_constant(name: str) -> float:
    raise ValueError(f"not JSON: {name}")


def loads_strict(text: str) -> Any:
    """Parse JSON, refusing ``NaN``, ``Infinity`` and ``-Infinity`` (``ValueError``)."""
    return json.loads(text, parse_constant=_refuse_constant)
