"""The viscous-joint eigen-analysis and the paper's K2 = 6000 optimum (Sec. IV, Fig. 11)."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.linalg import expm

from jointgym.dynamics import TwoBeamModel, TwoBeamParams, simulate_exact
from jointgym.dynamics.linear import damping_ratios, modal_ratios, optimal_viscous_gain, viscous_matrix
from jointgym.dynamics.paper_values import PAPER_ACTIVE_LAW, PAPER_K2


def test_paper_optimum():
    """The gain that maximises the least-damped mode's damping ratio (one mode per beam,
    k_r = 0) is about 5950 N/(m/s) (the paper's 6000), with that ratio about 0.314."""
    gain, ratio = optimal_viscous_gain()
    assert 5900.0 < gain < 6050.0
    assert ratio == pytest.approx(0.314, abs=0.001)
    system = TwoBeamModel().system()
    assert damping_ratios(system, gain)[0] == pytest.approx(ratio, rel=1e-12)
    # it is a maximum: both neighbours are less damped
    for other in (0.97 * gain, 1.03 * gain, 3000.0, 12000.0):
        assert damping_ratios(system, other)[0] < ratio


def test_ratios_by_hand():
    system = TwoBeamModel().system()
    np.testing.assert_allclose(damping_ratios(system, 0.0), 0.0, atol=1e-12)
    # a known pair of modes: 2 * 0.1 * 10 and 2 * 0.5 * 3 plus an overdamped pair (roots -1, -4)
    lam = np.concatenate([np.roots([1, 2.0, 100.0]), np.roots([1, 3.0, 9.0]), [-1.0, -4.0]])
    np.testing.assert_allclose(modal_ratios(lam), [0.1, 0.5, 5 / 4], rtol=1e-12)


def test_ratios_are_those_of_the_simulated_viscous_joint():
    """With ``K0 = K1 = 0`` the joint is exactly linear (Eq. 4): the event-driven solver's
    response equals ``expm(A_v t) x`` of the matrix whose eigenvalues give the ratios."""
    model = TwoBeamModel()
    system = model.system()
    x0 = np.array([0.004, -0.002, 0.3, 0.1])
    t = np.linspace(0.0, 0.3, 31)
    run = simulate_exact(system, PAPER_ACTIVE_LAW, model.force_vector(1, 0.25), 0.0, 0.0, x0,
                         t[-1], t)
    Av = viscous_matrix(system, PAPER_K2)
    expected = np.stack([expm(Av * tk) @ x0 for tk in t])
    np.testing.assert_allclose(run.x, expected, atol=1e-8 * np.abs(x0).max())


def test_more_modes_and_bad_input():
    gain, ratio = optimal_viscous_gain(TwoBeamParams(n_modes=2))
    system = TwoBeamModel(TwoBeamParams(n_modes=2)).system()
    assert len(damping_ratios(system, gain)) == 4
    assert 0.0 < ratio < 0.314
    with pytest.raises(ValueError, match="viscous_gain must be >= 0"):
        damping_ratios(system, -1.0)
    with pytest.raises(ValueError, match="bounds"):
        optimal_viscous_gain(bounds=(100.0, 10.0))
