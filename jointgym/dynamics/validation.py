"""Parameter checks shared by the physics, the environments and the CLIs.

Every check raises :class:`ValueError` naming the parameter and its allowed range, so callers can
validate everything before they change any state.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np


def finite(name: str, value: Any, allowed: str = "a finite real number") -> float:
    """Return ``value`` as a float, or raise if it is not a finite real number.

    :param allowed: the allowed range, for the message (NaN and inf name it too)
    """
    try:
        number = float(value)
    except (TypeError, ValueError):
        raise ValueError(f"{name} must be {allowed}, got {value!r}") from None
    if not math.isfinite(number):
        raise ValueError(f"{name} must be {allowed}, got {value!r}")
    return number


def positive(name: str, value: Any) -> float:
    """A finite number > 0."""
    number = finite(name, value, "> 0 (finite)")
    if number <= 0.0:
        raise ValueError(f"{name} must be > 0, got {value!r}")
    return number


def nonnegative(name: str, value: Any) -> float:
    """A finite number >= 0."""
    number = finite(name, value, ">= 0 (finite)")
    if number < 0.0:
        raise ValueError(f"{name} must be >= 0, got {value!r}")
    return number


def in_range(name: str, value: Any, low: float, high: float, *, high_open: bool = False) -> float:
    """A finite number in ``[low, high]`` (or ``[low, high)``)."""
    bracket = ")" if high_open else "]"
    allowed = f"in [{low:g}, {high:g}{bracket}"
    number = finite(name, value, allowed)
    above = number >= high if high_open else number > high
    if number < low or above:
        raise ValueError(f"{name} must be {allowed}, got {value!r}")
    return number


def positive_int(name: str, value: Any) -> int:
    """An integer >= 1."""
    if isinstance(value, bool) or not isinstance(value, (int, np.integer)):
        if isinstance(value, float) and value.is_integer():
            value = int(value)
        else:
            raise ValueError(f"{name} must be an integer >= 1, got {value!r}")
    if value < 1:
        raise ValueError(f"{name} must be an integer >= 1, got {value!r}")
    return int(value)


def finite_array(name: str, value: Any, shape: tuple[int, ...] | None = None) -> np.ndarray:
    """A float64 array with no NaN or inf, optionally of a given shape."""
    try:
        array = np.asarray(value, dtype=np.float64)
    except (TypeError, ValueError):
        raise ValueError(f"{name} must be an array of finite numbers, got {value!r}") from None
    if shape is not None and array.shape != shape:
        raise ValueError(f"{name} must have shape {shape}, got {array.shape}")
    if not np.all(np.isfinite(array)):
        raise ValueError(f"{name} must contain only finite numbers (no NaN or inf)")
    return array
