"""Parameter checks shared by the physics, the environments and the CLIs.

Every check raises ``ValueError`` naming the parameter and its allowed range, so callers can
validate everything before they change any state.
"""

from __future__ import annotations

import math
import reprlib
from typing import Any

import numpy as np

#: the largest magnitude of an initial modal state entry [m sqrt(kg), m sqrt(kg)/s]: far beyond any
#: small-deflection motion, small enough that every energy stays a finite float
STATE_MAX = 1e3


#: the longest a quoted user value gets in a message [characters]
QUOTE_LIMIT = 80
_QUOTER = reprlib.Repr()
_QUOTER.maxlevel = 3
_QUOTER.maxtuple = _QUOTER.maxlist = _QUOTER.maxarray = _QUOTER.maxdict = _QUOTER.maxset = 6
_QUOTER.maxfrozenset = _QUOTER.maxdeque = 6
_QUOTER.maxstring = _QUOTER.maxother = QUOTE_LIMIT - 10
_QUOTER.maxlong = 40


def quote(value: Any, limit: int = QUOTE_LIMIT) -> str:
    """``repr(value)`` cut to about ``limit`` characters, built without the full repr (a value of
    a billion elements, or a 10^6-digit integer, costs no more than a short one)."""
    try:
        text = _QUOTER.repr(value)
    except Exception:  # noqa: BLE001 - a value whose repr fails is still named
        text = f"<{type(value).__name__}>"
    return text if len(text) <= limit else text[: limit - 3] + "..."


def closest_name(name: str, names: Any) -> str:
    """`` (did you mean X?)`` for the name of ``names`` closest to a misspelt ``name``, else ``""``."""
    import difflib

    close = difflib.get_close_matches(str(name), list(names), n=1, cutoff=0.6)
    return f" (did you mean {close[0]}?)" if close else ""


def real_array(name: str, value: Any, allowed: str) -> np.ndarray:
    """``value`` as a float64 array when it holds real numbers (a float, integer or bool dtype);
    ``ValueError`` naming ``name`` and what is ``allowed`` for anything else (complex numbers,
    strings, dates, objects), which a plain conversion would turn into numbers silently."""
    array = value if isinstance(value, np.ndarray) else np.asarray(value)
    if array.dtype.kind not in "fiub":
        raise ValueError(f"{name} must hold real numbers ({allowed}), got dtype {array.dtype}")
    return array.astype(np.float64, copy=False)


def finite_number(value: Any) -> bool:
    """Whether a JSON or YAML value is a finite number (not a bool; a huge integer is not)."""
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        return False
    try:
        return math.isfinite(float(value))
    except OverflowError:
        return False


def finite(name: str, value: Any, allowed: str = "a finite real number") -> float:
    """Return ``value`` as a float, or raise if it is not a finite real number.

    :param allowed: the allowed range, for the message (NaN and inf name it too)
    """
    if isinstance(value, (str, bytes, bool, np.bool_)):  # float() would take "1" and True
        raise ValueError(f"{name} must be {allowed} (a number, not {type(value).__name__}), got {value!r}")
    try:
        number = float(value)
    except (TypeError, ValueError, OverflowError):
        raise ValueError(f"{name} must be {allowed}, got {value!r}") from None
    if not math.isfinite(number):
        raise ValueError(f"{name} must be {allowed}, got {value!r}")
    return number


def _within(name: str, number: float, value: Any, low: float | None, high: float | None,
            unit: str) -> float:
    """``number`` if it lies in ``[low, high]`` (``None``: unbounded), else a ValueError."""
    if (low is not None and number < low) or (high is not None and number > high):
        lo = "-inf" if low is None else f"{low:g}"
        hi = "inf" if high is None else f"{high:g}"
        raise ValueError(f"{name} must be in [{lo}, {hi}]{unit}, got {value!r}")
    return number


def positive(name: str, value: Any, low: float | None = None, high: float | None = None,
             unit: str = "") -> float:
    """A finite number > 0, and in ``[low, high]`` when they are given.

    :param unit: appended to the range in the message, e.g. ``" kg/m"``
    """
    number = finite(name, value, "> 0 (finite)")
    if number <= 0.0:
        raise ValueError(f"{name} must be > 0, got {value!r}")
    return _within(name, number, value, low, high, unit)


def nonnegative(name: str, value: Any, high: float | None = None, unit: str = "") -> float:
    """A finite number >= 0, and <= ``high`` when it is given."""
    number = finite(name, value, ">= 0 (finite)")
    if number < 0.0:
        raise ValueError(f"{name} must be >= 0, got {value!r}")
    return _within(name, number, value, 0.0, high, unit)


def magnitude_at_most(name: str, value: Any, high: float, unit: str = "") -> float:
    """A finite number in ``[-high, high]``."""
    return _within(name, finite(name, value, f"in [-{high:g}, {high:g}]{unit}"), value, -high, high, unit)


def in_range(name: str, value: Any, low: float, high: float, *, high_open: bool = False) -> float:
    """A finite number in ``[low, high]`` (or ``[low, high)``)."""
    bracket = ")" if high_open else "]"
    allowed = f"in [{low:g}, {high:g}{bracket}"
    number = finite(name, value, allowed)
    above = number >= high if high_open else number > high
    if number < low or above:
        raise ValueError(f"{name} must be {allowed}, got {value!r}")
    return number


def positive_int(name: str, value: Any, high: int | None = None) -> int:
    """An integer >= 1, and <= ``high`` when it is given."""
    allowed = "an integer >= 1" + ("" if high is None else f" and <= {high}")
    if isinstance(value, bool) or not isinstance(value, (int, np.integer)):
        if isinstance(value, float) and value.is_integer():
            value = int(value)
        else:
            raise ValueError(f"{name} must be {allowed}, got {value!r}")
    if value < 1 or (high is not None and value > high):
        raise ValueError(f"{name} must be {allowed}, got {value!r}")
    return int(value)


def seed(name: str, value: Any) -> int | None:
    """A random seed: ``None`` (fresh entropy) or a whole number >= 0, as Gymnasium's ``reset``
    and numpy take it."""
    if value is None:
        return None
    if isinstance(value, bool) or not isinstance(value, (int, np.integer)) or value < 0:
        raise ValueError(f"{name} must be a whole number >= 0 or None, got {quote(value)}")
    return int(value)


def finite_array(
    name: str, value: Any, shape: tuple[int, ...] | None = None, bound: float | None = None
) -> np.ndarray:
    """A float64 array with no NaN or inf, optionally of a given shape and with every entry in
    ``[-bound, bound]``."""
    try:
        array = np.asarray(value, dtype=np.float64)
    except (TypeError, ValueError):
        raise ValueError(f"{name} must be an array of finite numbers, got {value!r}") from None
    if shape is not None and array.shape != shape:
        raise ValueError(f"{name} must have shape {shape}, got {array.shape}")
    if not np.all(np.isfinite(array)):
        raise ValueError(f"{name} must contain only finite numbers (no NaN or inf)")
    if bound is not None and array.size and float(np.abs(array).max()) > bound:
        raise ValueError(f"{name} must have every entry in [-{bound:g}, {bound:g}], "
                         f"got {float(np.abs(array).max()):g}")
    return array


def key_values(
    what: str, text: str, allowed: tuple[str, ...], forms: str, text_keys: tuple[str, ...] = ()
) -> dict[str, Any]:
    """``"key=number,key=number"`` as a dict; ``ValueError`` (``what: ...``) for an empty item, an
    unknown or repeated key or a value that is not a number. Ranges are the caller's to check.

    :param forms: the valid forms, appended to the messages
    :param text_keys: keys whose values are words (kept as stripped text, not converted)
    """
    values: dict[str, Any] = {}
    for item in text.split(","):
        key, sep, raw = item.partition("=")
        key = key.strip()
        if not sep or key not in allowed:
            shown = "an empty item" if not item.strip() else f"bad item {item.strip()!r}"
            raise ValueError(f"{what}: {shown}, allowed keys {', '.join(allowed)}; {forms}")
        if key in values:
            raise ValueError(f"{what}: {key} is given twice; {forms}")
        if key in text_keys:
            values[key] = raw.strip()
            continue
        try:
            values[key] = float(raw)
        except ValueError:
            raise ValueError(f"{what}: {key} must be a number, got {raw.strip()!r}") from None
    return values
