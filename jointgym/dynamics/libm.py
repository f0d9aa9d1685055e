"""``exp``, ``log``, ``log2`` and ``power`` of arrays, evaluated by the C library element by
element: the same numbers on every x86-64 CPU.

numpy picks its loops for these functions by the CPU it runs on: on a CPU with AVX-512 they are
numpy's own, which differ from the C library's in the last bit for about one value in twenty, and
elsewhere they are the C library's. A last bit is enough for a stick-slip switch or a switching
law to take another branch, so the solver, the observations and the policies take these
functions from here (``sin``, ``cos``, ``sqrt`` and complex ``exp`` are the C library's, or exact,
on every CPU and stay numpy's). For a Python float use :mod:`math`, which is the C library.
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import ArrayLike


def _exp(x: float) -> float:
    try:
        return math.exp(x)
    except OverflowError:
        return math.inf


def _log(x: float) -> float:
    return math.log(x) if x > 0.0 else (-math.inf if x == 0.0 else math.nan)


def _log2(x: float) -> float:
    return math.log2(x) if x > 0.0 else (-math.inf if x == 0.0 else math.nan)


def _power(base: float, exponent: float) -> float:
    try:
        return math.pow(base, exponent)
    except (OverflowError, ValueError):
        return float(np.power(base, exponent))


_UFUNCS = {name: np.frompyfunc(function, arity, 1) for name, function, arity in (
    ("exp", _exp, 1), ("log", _log, 1), ("log2", _log2, 1), ("power", _power, 2))}


def _apply(name: str, *arrays: ArrayLike) -> np.ndarray:
    values = [np.asarray(a, dtype=float) for a in arrays]
    return np.asarray(_UFUNCS[name](*values), dtype=float)


def exp(x: ArrayLike) -> np.ndarray:
    """``e**x`` element by element (float64; ``inf`` where it overflows)."""
    return _apply("exp", x)


def log(x: ArrayLike) -> np.ndarray:
    """The natural logarithm element by element (``-inf`` at 0, ``nan`` below)."""
    return _apply("log", x)


def log2(x: ArrayLike) -> np.ndarray:
    """The base-2 logarithm element by element (``-inf`` at 0, ``nan`` below)."""
    return _apply("log2", x)


def power(base: ArrayLike, exponent: ArrayLike) -> np.ndarray:
    """``base**exponent`` element by element, broadcast (float64)."""
    return _apply("power", base, exponent)
