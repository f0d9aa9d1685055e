"""The floor on ``E_ref``: the largest free-joint energy during a pulse, checked against
the analytic oscillator and an independent solver, and the scenarios it refuses and accepts."""

from __future__ import annotations

import math

import numpy as np
import pytest

from jointgym.dynamics import SDOFParams, TwoBeamModel, TwoBeamParams, reference_energy, sdof_system
from jointgym.dynamics.model import sdof_force_vector
from jointgym.dynamics.pulse import (
    PEAK_SAMPLES,
    REFERENCE_ENERGY_FLOOR,
    check_reference_energy,
    peak_pulse_energy,
    sample_pulse_arrays,
)
from jointgym.evaluation.scenarios import check_scenarios, parse_scenario, standard_suite

SDOF = SDOFParams(m=2.0, c=0.0, k=800.0)  # omega = 20 rad/s


def test_peak_of_the_undamped_oscillator_is_analytic() -> None:
    # x'' + omega^2 x = F/m from rest: E(t) = 2 E_s (1 - cos omega t), E_s = F^2 / (2 k)
    system, G = sdof_system(SDOF), sdof_force_vector(SDOF)
    omega, F = math.sqrt(SDOF.k / SDOF.m), 3.0
    E_s = F**2 / (2 * SDOF.k)
    quarter = 0.5 * math.pi / omega  # energy still rising: the peak is the end of the pulse
    period = 2 * math.pi / omega  # the sample at dur/2 falls on the half period: 4 E_s
    peak = peak_pulse_energy(system, np.zeros(2), np.stack([G, G]), [F, F], [quarter, period])
    np.testing.assert_allclose(peak, [2 * E_s * (1 - math.cos(omega * quarter)), 4 * E_s], rtol=1e-12)
    E_ref = reference_energy(system, np.zeros(2), np.stack([G, G]), [F, F], [quarter, period])
    assert E_ref[0] == pytest.approx(peak[0], rel=1e-12) and E_ref[1] < 1e-20 * peak[1]


@pytest.mark.parametrize("params", [TwoBeamParams(n_modes=3), TwoBeamParams(n_modes=2, k_r=40.0, zeta=0.05)])
def test_peak_agrees_with_the_exact_flow(params) -> None:
    # the eigenvector form against the flow of reference_energy at the same sample times
    model = TwoBeamModel(params)
    system = model.system()
    rng = np.random.default_rng(4)
    beam, x, amp, dur = sample_pulse_arrays(rng, 12, dur_range=(0.002, 0.4))
    G = model.force_vector(beam, x)
    x0 = rng.normal(scale=1e-3, size=G.shape) * (rng.uniform(size=(12, 1)) < 0.5)
    flow_peak = system.linear_energy(x0)
    for k in range(1, PEAK_SAMPLES + 1):
        flow_peak = np.maximum(flow_peak, reference_energy(system, x0, G, amp, dur * k / PEAK_SAMPLES))
    np.testing.assert_allclose(peak_pulse_energy(system, x0, G, amp, dur), flow_peak, rtol=1e-10)


def test_a_pulse_lasting_a_period_is_refused_one_nearby_is_not() -> None:
    model = TwoBeamModel()
    system = model.system()
    period = 2 * math.pi / model.omega1[0]
    G = model.force_vector(1, 0.25)
    floor = rf"scenario near: .*the floor is {100 * REFERENCE_ENERGY_FLOOR:g} %"
    with pytest.raises(ValueError, match=floor):
        check_reference_energy(system, np.zeros(4), G, 25.0, period, names=["near"])
    E_ref = check_reference_energy(system, np.zeros(4), G, 25.0, 0.5 * period)
    assert E_ref[0] > 0
    with pytest.raises(ValueError, match="no energy"):
        check_reference_energy(system, np.zeros(4), model.force_vector(1, 0.0), 25.0, 0.01)
    with pytest.raises(ValueError, match="no energy"):
        check_reference_energy(system, np.zeros(4), G, 0.0, 0.0)
    # an initial state alone is its own peak: E_ref = E(x0)
    x0 = np.array([1e-3, 0.0, 0.0, 0.0])
    assert check_reference_energy(system, x0, G, 0.0, 0.0)[0] == pytest.approx(system.linear_energy(x0))


@pytest.mark.parametrize("n_modes", [1, 2, 4])
def test_the_suites_and_the_default_distribution_pass_the_floor(n_modes) -> None:
    check_scenarios(standard_suite(), {"n_modes": n_modes})
    check_scenarios(parse_scenario("random:200", 11), {"n_modes": n_modes})
