"""Decay envelopes of a free response: successive peaks, and linear vs exponential fits.

The paper calls an envelope of decay *linear* ("like those traditionally associated with dry
friction", Figs. 7-8) or *exponential* ("similar to the case of linear, viscous damping", Fig. 5).
jointgym measures that as follows.

1. **Peaks.** The signal (``y1`` [m], or ``theta`` [rad] for Fig. 6) is cut into half-cycles at
   its zero crossings (a sign change between two samples). The peak of a half-cycle is its
   largest ``|s|``, refined by a parabola through the three samples around the largest sample.
   The first half-cycle starts at ``t = 0`` (the responses start at rest or at a turning
   point); the last one, which the end of the window may cut short, is dropped.
2. **The decaying part.** The window ends at the start of the first stuck interval that lasts at
   least ``min_stick`` (5 ms, about a ninth of the dominant half-period of 44 ms: the joint is
   then locked, and the envelope no longer that of the slipping joint; a permanent stick is such
   an interval). Momentary stops at a reversal last one sample and do not end it. Within the
   window the peaks used run from the largest peak to the last one before the first peak below
   ``floor`` (2 %) of the largest: below that the response is at noise level (the fine
   structure of the coupled beam-2 mode and of stick-slip dominates it).
3. **Fits.** With ``A_i`` the peak amplitudes at times ``t_i``: the *linear* envelope is the
   least-squares line ``A = a + b t``; the *exponential* envelope is ``A = exp(c + d t)`` with
   ``c, d`` the least-squares line through ``log A_i``. Both are scored by the coefficient of
   determination in amplitude space, ``R^2 = 1 - sum (A_i - fit_i)^2 / sum (A_i - mean A)^2``,
   and the envelope is called the kind with the larger ``R^2``. At least four peaks are needed.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass

import numpy as np

from jointgym.evaluation.metrics import stuck_intervals

#: fewest peaks for which an envelope kind is reported
MIN_PEAKS = 4
#: the decaying part ends at the first stuck interval at least this long [s]
MIN_STICK = 5e-3
#: and at the first peak below this fraction of the largest peak
FLOOR = 0.02


@dataclass(frozen=True)
class Peaks:
    """Half-cycle peaks: times [s] and amplitudes (units of the signal), in time order."""

    t: np.ndarray
    amplitude: np.ndarray

    def __len__(self) -> int:
        return len(self.t)

    def slice(self, start: int, stop: int | None = None) -> Peaks:
        return Peaks(self.t[start:stop], self.amplitude[start:stop])


@dataclass(frozen=True)
class EnvelopeFit:
    """Linear and exponential fits of a sequence of peaks.

    :param n_peaks: number of peaks fitted
    :param t_first, t_last: times of the first and last of them [s]
    :param r2_linear, r2_exponential: ``R^2`` of the two fits in amplitude space
    :param linear_slope: ``b`` of ``A = a + b t`` [signal units / s]
    :param exponential_rate: ``-d`` of ``A = exp(c + d t)`` [1/s] (> 0 for a decay)
    :param kind: ``"linear"``, ``"exponential"``, or ``"undetermined"`` (too few peaks or a tie)
    """

    n_peaks: int
    t_first: float
    t_last: float
    r2_linear: float
    r2_exponential: float
    linear_slope: float
    exponential_rate: float
    kind: str

    def as_dict(self) -> dict[str, float | int | str]:
        return asdict(self)


def _crossings(s: np.ndarray) -> np.ndarray:
    """Indices ``k`` such that a sign change happens between samples ``k - 1`` and ``k``."""
    sign = np.sign(s)
    nonzero = np.flatnonzero(sign)
    if len(nonzero) < 2:
        return np.zeros(0, dtype=np.int64)
    change = sign[nonzero[1:]] != sign[nonzero[:-1]]
    return nonzero[1:][change]


def half_cycle_peaks(t: np.ndarray, s: np.ndarray) -> Peaks:
    """The peak ``max |s|`` of every complete half-cycle of ``s(t)`` (see the module docstring)."""
    t = np.asarray(t, dtype=float)
    s = np.asarray(s, dtype=float)
    if t.shape != s.shape or t.ndim != 1:
        raise ValueError(f"t and s must be 1-D arrays of one length, got {t.shape} and {s.shape}")
    bounds = np.concatenate([[0], _crossings(s)])
    a = np.abs(s)
    times, amps = [], []
    for start, stop in zip(bounds[:-1], bounds[1:], strict=True):
        k = start + int(np.argmax(a[start:stop]))
        peak_t, peak_a = t[k], a[k]
        if 0 < k < len(s) - 1:
            left, right = a[k - 1], a[k + 1]
            curvature = left - 2.0 * a[k] + right
            if curvature < 0.0:
                offset = 0.5 * (left - right) / curvature
                if abs(offset) <= 1.0:
                    peak_t = t[k] + offset * (t[k + 1] - t[k])
                    peak_a = a[k] - 0.25 * (left - right) * offset
        times.append(peak_t)
        amps.append(peak_a)
    return Peaks(np.asarray(times, dtype=float), np.asarray(amps, dtype=float))


def window_end(t: np.ndarray, stuck: np.ndarray | None, min_stick: float = MIN_STICK) -> float:
    """Start of the first stuck interval lasting at least ``min_stick`` [s]; ``t[-1]`` if none."""
    t = np.asarray(t, dtype=float)
    if stuck is None:
        return float(t[-1])
    for start, end in stuck_intervals(t, stuck):
        if end - start >= min_stick:
            return start
    return float(t[-1])


def decaying_peaks(
    t: np.ndarray,
    s: np.ndarray,
    stuck: np.ndarray | None = None,
    floor: float = FLOOR,
    min_stick: float = MIN_STICK,
) -> Peaks:
    """The peaks of the decaying part of a free response (see the module docstring).

    :param t: sample times [s]
    :param s: the signal
    :param stuck: the joint's stuck flags at the samples, or ``None``
    :param floor: peaks from the first one below ``floor`` times the largest are dropped
    :param min_stick: a stuck interval at least this long [s] ends the window
    """
    if not 0.0 < floor < 1.0:
        raise ValueError(f"floor must be in (0, 1), got {floor!r}")
    t = np.asarray(t, dtype=float)
    s = np.asarray(s, dtype=float)
    inside = t <= window_end(t, stuck, min_stick)
    peaks = half_cycle_peaks(t[inside], s[inside])
    if len(peaks) == 0:
        return peaks
    peaks = peaks.slice(int(np.argmax(peaks.amplitude)))
    below = np.flatnonzero(peaks.amplitude < floor * peaks.amplitude[0])
    return peaks.slice(0, int(below[0]) if len(below) else None)


def _r2(values: np.ndarray, fitted: np.ndarray) -> float:
    total = float(np.sum((values - values.mean()) ** 2))
    if total == 0.0:
        return float("nan")
    return 1.0 - float(np.sum((values - fitted) ** 2)) / total


def fit_envelope(peaks: Peaks) -> EnvelopeFit:
    """Linear and exponential envelope fits of ``peaks``, ``R^2`` in amplitude space."""
    n = len(peaks)
    if n < MIN_PEAKS or np.any(peaks.amplitude <= 0.0):
        nan = float("nan")
        first = float(peaks.t[0]) if n else nan
        last = float(peaks.t[-1]) if n else nan
        return EnvelopeFit(n, first, last, nan, nan, nan, nan, "undetermined")
    t, amp = peaks.t, peaks.amplitude
    slope, intercept = np.polyfit(t, amp, 1)
    log_slope, log_intercept = np.polyfit(t, np.log(amp), 1)
    r2_lin = _r2(amp, intercept + slope * t)
    r2_exp = _r2(amp, np.exp(log_intercept + log_slope * t))
    if not (np.isfinite(r2_lin) and np.isfinite(r2_exp)) or r2_lin == r2_exp:
        kind = "undetermined"
    else:
        kind = "exponential" if r2_exp > r2_lin else "linear"
    return EnvelopeFit(n, float(t[0]), float(t[-1]), r2_lin, r2_exp, float(slope), float(-log_slope), kind)


def split_fits(peaks: Peaks) -> tuple[EnvelopeFit, EnvelopeFit]:
    """Envelope fits of the large-amplitude half and the small-amplitude half of ``peaks``.

    The halves are the first ``n - n // 2`` and the last ``n - n // 2`` peaks: each is a run of
    successive peaks, and they share the middle peak when ``n`` is odd.
    """
    n = len(peaks)
    middle = n // 2
    return fit_envelope(peaks.slice(0, n - middle)), fit_envelope(peaks.slice(middle))


def peak_frequency(peaks: Peaks) -> float:
    """Dominant angular frequency [rad/s] from the mean spacing of half-cycle peaks (half a
    period apart); NaN with fewer than two peaks."""
    if len(peaks) < 2:
        return float("nan")
    return float(np.pi / np.mean(np.diff(peaks.t)))
