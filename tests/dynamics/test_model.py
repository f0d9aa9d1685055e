"""The modal two-beam model against the paper's equations and the continuous beams it stands for.

Checked independently of the implementation: Eq. 17 frequencies (and the values docs/design.md gives),
Eq. 10 shapes and their slopes (by finite differences), mass-orthonormality (by quadrature),
force vectors and outputs (Eqs. 19-22), the energy matrix against the beams' kinetic and strain
energy integrals, and the locked dynamics of Eq. 31.
"""

from __future__ import annotations

import numpy as np
import pytest
from scipy.integrate import quad

from jointgym.dynamics import TwoBeamModel, TwoBeamParams, sdof_system


def test_paper_frequencies():
    """omega_11 = 69.79 rad/s and omega_21 = 21.54 rad/s (Eq. 17, paper parameters)."""
    model = TwoBeamModel()
    assert model.omega1[0] == pytest.approx(69.79, abs=0.005)
    assert model.omega2[0] == pytest.approx(21.54, abs=0.005)


def test_frequencies_scale_with_j_squared():
    model = TwoBeamModel(TwoBeamParams(n_modes=4))
    j = np.arange(1, 5)
    np.testing.assert_allclose(model.omega1, j**2 * model.omega1[0], rtol=1e-14)
    np.testing.assert_allclose(model.omega2, j**2 * model.omega2[0], rtol=1e-14)
    # the uncoupled structure (joint free, k_r = 0) vibrates at exactly these frequencies
    eig = np.linalg.eigvals(model.system().A)
    np.testing.assert_allclose(np.sort(np.abs(eig.imag))[::2], np.sort(model.omega), rtol=1e-10)


@pytest.mark.parametrize("n_modes", [1, 3])
def test_mode_shapes_and_slopes(n_modes):
    """Eq. 10 shapes; ``d = [-phi_i'(L1), psi_i'(0)]`` (Eq. 14) by central differences."""
    p = TwoBeamParams(m1=0.3, m2=0.5, L1=1.2, L2=1.7, n_modes=n_modes)
    model = TwoBeamModel(p)
    x1 = np.linspace(0.0, p.L1, 7)
    j = np.arange(1, n_modes + 1)
    expected = np.sqrt(2 / (p.m1 * p.L1)) * np.sin(np.outer(x1, j) * np.pi / p.L1)
    np.testing.assert_allclose(model.phi(x1), expected, atol=1e-14)
    step = 1e-6
    slope1 = (model.phi(p.L1 + step) - model.phi(p.L1 - step)) / (2 * step)
    slope2 = (model.psi(step) - model.psi(-step)) / (2 * step)
    np.testing.assert_allclose(model.d, np.concatenate([-slope1, slope2]), rtol=1e-7)


def test_modes_are_mass_orthonormal():
    p = TwoBeamParams(m1=0.3, m2=0.5, n_modes=3)
    model = TwoBeamModel(p)
    for i in range(3):
        for k in range(3):
            value = quad(lambda x, i=i, k=k: p.m1 * model.phi(x)[i] * model.phi(x)[k], 0, p.L1)[0]
            assert value == pytest.approx(float(i == k), abs=1e-10)
            value = quad(lambda x, i=i, k=k: p.m2 * model.psi(x)[i] * model.psi(x)[k], 0, p.L2)[0]
            assert value == pytest.approx(float(i == k), abs=1e-10)


def test_force_vector_and_outputs():
    """``G`` of a point force is the mode shapes there (Eqs. 11-12, errata); ``C`` of Eq. 22."""
    model = TwoBeamModel(TwoBeamParams(n_modes=2))
    p = model.params
    G = model.force_vector(1, 0.25)
    np.testing.assert_allclose(G, np.concatenate([np.zeros(4), model.phi(0.25 * p.L1), [0, 0]]))
    G2 = model.force_vector(2, 0.5)
    np.testing.assert_allclose(G2, np.concatenate([np.zeros(6), model.psi(0.5 * p.L2)]))
    batch = model.force_vector(np.array([1, 2]), np.array([0.25, 0.5]))
    np.testing.assert_array_equal(batch, np.stack([G, G2]))
    C = model.output_matrix()
    x = np.random.default_rng(0).standard_normal(8)
    assert C @ x == pytest.approx([model.deflection(x, 1, np.array([0.25 * p.L1]))[0],
                                   model.deflection(x, 2, np.array([0.75 * p.L2]))[0]])
    with pytest.raises(ValueError, match="beam"):
        model.force_vector(3, 0.5)
    with pytest.raises(ValueError, match=r"x .*\[0, 1\]"):
        model.force_vector(1, 1.5)


def test_energy_matrix_is_the_beams_energy():
    """``x^T P x / 2`` = kinetic + bending strain energy of both beams + ``k_r theta^2 / 2``."""
    p = TwoBeamParams(m1=0.3, m2=0.5, EI1=15.0, EI2=25.0, k_r=3.0, n_modes=2)
    model = TwoBeamModel(p)
    system = model.system(joint_stiffness=1.5)
    x = np.random.default_rng(1).standard_normal(8)
    a, b, a_dot, b_dot = x[:2], x[2:4], x[4:6], x[6:]
    j = np.arange(1, 3)

    def beam_energy(m, L, EI, q, q_dot):
        def curvature(s):
            return np.sum(q * np.sqrt(2 / (m * L)) * -(j * np.pi / L) ** 2 * np.sin(j * np.pi * s / L))

        def velocity(s):
            return np.sum(q_dot * np.sqrt(2 / (m * L)) * np.sin(j * np.pi * s / L))

        strain = quad(lambda s: 0.5 * EI * curvature(s) ** 2, 0, L, limit=200)[0]
        kinetic = quad(lambda s: 0.5 * m * velocity(s) ** 2, 0, L, limit=200)[0]
        return strain + kinetic

    theta = model.d @ x[:4]
    expected = (beam_energy(p.m1, p.L1, p.EI1, a, a_dot) + beam_energy(p.m2, p.L2, p.EI2, b, b_dot)
                + 0.5 * (p.k_r + 1.5) * theta**2)
    assert system.linear_energy(x) == pytest.approx(expected, rel=1e-9)
    # and the state matrix conserves it when zeta = 0 (P A is skew)
    PA = system.P @ system.A
    np.testing.assert_allclose(PA + PA.T, 0.0, atol=1e-9 * np.abs(PA).max())


def test_locked_dynamics_eq31():
    """Eq. 31 keeps ``theta_dot`` constant and has two zero eigenvalues; the holding moment is the
    joint moment that gives ``theta_ddot = 0``."""
    system = TwoBeamModel(TwoBeamParams(n_modes=2)).system()
    locked = system.locked_matrix
    scale = np.abs(system.D2 @ system.A).max()
    np.testing.assert_allclose(system.D2 @ locked, 0.0, atol=1e-14 * scale)
    eig = np.linalg.eigvals(locked)
    assert np.sum(np.abs(eig) < 1e-6 * np.abs(eig).max()) == 2
    x = np.random.default_rng(2).standard_normal(8)
    Gf = 7.0 * TwoBeamModel(TwoBeamParams(n_modes=2)).force_vector(1, 0.3)
    u = system.holding_moment(x, Gf)
    assert system.D2 @ (system.A @ x + system.B * u + Gf) == pytest.approx(0.0, abs=1e-9)
    np.testing.assert_allclose(system.locked_forcing(Gf) @ system.D2, 0.0, atol=1e-12)


def test_sdof_system_is_eq1():
    from jointgym.dynamics import SDOFParams

    p = SDOFParams(m=2.0, c=0.3, k=500.0, mu=0.4)
    system = sdof_system(p, joint_stiffness=20.0)
    x = np.array([0.01, -0.2])
    u = 1.5
    # m x'' = -c x' - (k + k_j) x - R
    expected = (-p.c * x[1] - 520.0 * x[0] - u) / p.m
    assert (system.A @ x + system.B * u)[1] == pytest.approx(expected)
    assert system.linear_energy(x) == pytest.approx(0.5 * 520.0 * x[0] ** 2 + 0.5 * p.m * x[1] ** 2)
