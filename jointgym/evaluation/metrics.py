"""The benchmark metric ``J`` and the figures reported beside it (docs/design.md, section 4).

``J = (1 / (E_ref T)) * int_0^T E(t) dt`` with ``E`` the stored mechanical energy and ``E_ref`` the
energy the same disturbance leaves with the joint free. Lower is better. Integrals use the
trapezoidal rule on the solver-step grid, as the environments' rewards do.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass
class Response:
    """One run's time response at control-step resolution, t = 0 included (SI units): ``y1`` the
    displacement at the first response point [m], ``theta`` [rad], ``normal_force`` [N] and
    ``stuck`` (None: not shown) of the first joint (the active one on one joint), ``energy`` [J]."""

    label: str
    t: np.ndarray
    y1: np.ndarray
    theta: np.ndarray
    normal_force: np.ndarray
    energy: np.ndarray
    stuck: np.ndarray | None = None


def energy_fraction_integral(t: np.ndarray, energy: np.ndarray, energy_ref: np.ndarray | float) -> np.ndarray:
    """``J`` for energies sampled on the grid ``t`` [s]; ``energy`` is (..., K) [J]."""
    t = np.asarray(t, dtype=float)
    duration = t[-1] - t[0]
    integral = np.trapezoid(energy, t, axis=-1)
    return integral / (np.asarray(energy_ref) * duration)


def time_to_fraction(
    t: np.ndarray, energy: np.ndarray, energy_ref: np.ndarray | float, fraction: float = 0.01
) -> np.ndarray:
    """First time after which ``E / E_ref`` stays below ``fraction`` [s]; NaN if it never does."""
    below = np.asarray(energy) / np.asarray(energy_ref)[..., None] < fraction
    # index of the first sample of the final run of samples below the threshold
    stays = np.flip(np.logical_and.accumulate(np.flip(below, -1), axis=-1), -1)
    first = np.argmax(stays, axis=-1)
    return np.where(stays.any(axis=-1), np.asarray(t)[first], np.nan)


def final_stick_time(t: np.ndarray, stuck: np.ndarray) -> float:
    """Start of the stuck interval that lasts to the end of the run [s]; NaN if it ends slipping."""
    stuck = np.asarray(stuck, dtype=bool)
    if not stuck[-1]:
        return float("nan")
    slipping = np.flatnonzero(~stuck)
    return float(t[slipping[-1] + 1]) if len(slipping) else float(t[0])


def stuck_intervals(t: np.ndarray, stuck: np.ndarray) -> list[tuple[float, float]]:
    """Maximal intervals ``(start, end)`` [s] during which the joint is stuck."""
    stuck = np.asarray(stuck, dtype=bool)
    edges = np.diff(np.concatenate([[0], stuck.astype(np.int8), [0]]))
    starts = np.flatnonzero(edges == 1)
    ends = np.flatnonzero(edges == -1) - 1
    return [(float(t[a]), float(t[b])) for a, b in zip(starts, ends, strict=True)]
