"""The decay-envelope measurement of jointgym/paper/envelopes.py on signals with known envelopes."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from jointgym.paper import envelopes
from jointgym.paper.envelopes import (
    Peaks,
    decaying_peaks,
    fit_envelope,
    half_cycle_peaks,
    peak_frequency,
    split_fits,
    window_end,
)

T = np.arange(0.0, 2.0 + 1e-12, 1e-4)


def test_half_cycle_peaks_of_a_decaying_sine_follow_the_envelope():
    omega, rate = 70.0, 2.0
    s = 0.008 * np.exp(-rate * T) * np.sin(omega * T)
    peaks = half_cycle_peaks(T, s)
    # peaks of e^{-rt} sin(wt) lie where tan(wt) = w / r: exactly half a period apart
    assert np.allclose(np.diff(peaks.t), np.pi / omega, atol=2e-5)
    expected = 0.008 * np.exp(-rate * peaks.t) * np.abs(np.sin(omega * peaks.t))
    assert np.allclose(peaks.amplitude, expected, rtol=1e-6)
    assert peak_frequency(peaks) == pytest.approx(omega, rel=1e-4)
    # the last half-cycle, cut short by the end of the record, is dropped
    assert peaks.t[-1] < T[-1] - 0.5 * np.pi / omega


def test_exponential_envelope_is_called_exponential_with_its_rate():
    s = np.exp(-2.5 * T) * np.sin(70.0 * T)
    fit = fit_envelope(decaying_peaks(T, s))
    assert fit.kind == "exponential"
    assert fit.r2_exponential > 0.99999 > fit.r2_linear
    assert fit.exponential_rate == pytest.approx(2.5, rel=1e-3)


def test_linear_envelope_is_called_linear_with_its_slope():
    s = np.clip(0.008 - 0.006 * T, 0.0, None) * np.sin(70.0 * T)
    fit = fit_envelope(decaying_peaks(T, s))
    assert fit.kind == "linear"
    assert fit.r2_linear > 0.9999 > fit.r2_exponential
    assert fit.linear_slope == pytest.approx(-0.006, rel=1e-3)


def test_window_ends_at_a_long_stick_not_at_a_momentary_one():
    stuck = np.zeros(T.shape, dtype=bool)
    stuck[1000] = True  # a one-sample stop at a reversal
    stuck[6000:6040] = True  # 4 ms: shorter than MIN_STICK
    assert window_end(T, stuck) == T[-1]
    stuck[9000:] = True  # stuck for good from t = 0.9 s
    assert window_end(T, stuck) == pytest.approx(0.9)
    s = np.exp(-1.0 * T) * np.sin(70.0 * T)
    peaks = decaying_peaks(T, s, stuck)
    assert peaks.t[-1] < 0.9 and len(peaks) == int(0.9 / (np.pi / 70.0))


def test_decaying_part_stops_below_the_floor_and_starts_at_the_largest_peak():
    s = (1.0 - np.exp(-40.0 * T)) * np.exp(-3.0 * T) * np.sin(70.0 * T)  # grows, then decays
    peaks = decaying_peaks(T, s)
    assert peaks.amplitude[0] == pytest.approx(half_cycle_peaks(T, s).amplitude.max())
    assert np.all(np.diff(peaks.amplitude) < 0)
    assert peaks.amplitude[-1] >= envelopes.FLOOR * peaks.amplitude[0]
    assert peaks.amplitude[-1] * np.exp(-3.0 * np.pi / 70.0) < envelopes.FLOOR * peaks.amplitude[0]


def test_too_few_peaks_is_undetermined_and_bad_floor_raises():
    fit = fit_envelope(Peaks(np.array([0.0, 0.1, 0.2]), np.array([3.0, 2.0, 1.0])))
    assert fit.kind == "undetermined" and np.isnan(fit.r2_linear)
    with pytest.raises(ValueError, match="floor"):
        decaying_peaks(T, np.sin(T), floor=1.5)
    with pytest.raises(ValueError, match="t and s"):
        half_cycle_peaks(T, np.sin(T)[:-1])


@pytest.mark.parametrize("n", [12, 13])
def test_split_halves_are_runs_of_successive_peaks(n):
    t = np.arange(n, dtype=float)
    large, small = split_fits(Peaks(t, np.exp(-t)))
    assert large.n_peaks == small.n_peaks == n - n // 2
    assert large.t_first == 0.0 and small.t_last == n - 1
    assert small.t_first == (n // 2)


@settings(max_examples=25, deadline=None)
@given(omega=st.floats(30.0, 120.0), rate=st.floats(1.0, 6.0), amplitude=st.floats(1e-4, 1.0))
def test_any_viscous_decay_is_exponential_and_any_coulomb_decay_linear(omega, rate, amplitude):
    viscous = amplitude * np.exp(-rate * T) * np.sin(omega * T)
    assert fit_envelope(decaying_peaks(T, viscous)).kind == "exponential"
    coulomb = amplitude * np.clip(1.0 - rate / 8.0 * T, 0.0, None) * np.sin(omega * T)
    assert fit_envelope(decaying_peaks(T, coulomb)).kind == "linear"
