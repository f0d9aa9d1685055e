"""The batched matrix exponential against SciPy's, and the batched flow ``e^{A tau} x0 +
int_0^tau e^{A s} ds v`` (reset terms) against the exponentials, on its series and its fallback."""

from __future__ import annotations

import numpy as np
import pytest
import scipy.linalg

from jointgym.dynamics import TwoBeamModel, TwoBeamParams
from jointgym.dynamics.expm import expm_batch
from jointgym.dynamics.fixed_step import _phi_psi, flow
from jointgym.dynamics.pulse import sample_pulse_arrays


@pytest.mark.parametrize("scale", [1e-4, 0.1, 1.0])
def test_expm_batch_equals_scipy(scale: float) -> None:
    rng = np.random.default_rng(1)
    M = rng.normal(0.0, scale, (40, 6, 6))
    got = expm_batch(M)
    want = np.array([scipy.linalg.expm(m) for m in M])
    err = np.abs(got - want).max(axis=(1, 2)) / np.abs(want).max(axis=(1, 2))
    assert err.max() < 1e-12
    # a matrix's result does not depend on the batch it is in
    np.testing.assert_array_equal(expm_batch(M[3:4])[0], got[3])


@pytest.mark.parametrize("n_modes", [1, 3, 5])
def test_phi_psi_of_the_model_equals_scipy(n_modes: int) -> None:
    """The solver's and the resets' exponentials of the (stiff) model, balanced, against SciPy's
    exponential of the same augmented matrix, from a solver step to the longest pulse."""
    A = TwoBeamModel(TwoBeamParams(n_modes=n_modes)).system().A
    s = A.shape[0]
    M = np.zeros((2 * s, 2 * s))
    M[:s, :s] = A
    M[:s, s:] = np.eye(s)
    taus = np.array([1e-4, 1e-3, 0.01, 0.02])
    phi, psi = _phi_psi(A, taus)
    for k, tau in enumerate(taus):
        want = scipy.linalg.expm(M * tau)
        for got, ref in ((phi[k], want[:s, :s]), (psi[k], want[:s, s:])):
            assert np.abs(got - ref).max() <= 1e-12 * np.abs(ref).max()


def test_expm_batch_rejects_bad_input() -> None:
    with pytest.raises(ValueError, match="shape"):
        expm_batch(np.zeros((3, 2)))
    with pytest.raises(ValueError, match="finite"):
        expm_batch(np.full((2, 2), np.nan))


@pytest.mark.parametrize("n_modes", [1, 2, 5])
@pytest.mark.parametrize("longest", [1e-4, 0.02, 0.3])
def test_flow_equals_the_exponentials(n_modes: int, longest: float) -> None:
    """Pulse tails (tau <= 1e-4 s) and durations (up to 0.02 s) take the series for one mode; long
    times and many modes take the exponentials. Either way the flow is the exponentials'."""
    rng = np.random.default_rng(n_modes)
    model = TwoBeamModel(TwoBeamParams(n_modes=n_modes))
    system = model.system()
    beam, x, amp, _ = sample_pulse_arrays(rng, 200)
    v = model.force_vector(beam, x) * amp[:, None]
    x0 = rng.normal(0.0, 1e-4, v.shape) * (rng.random((200, 1)) < 0.5)
    tau = rng.uniform(0.0, longest, 200)
    phi, psi = _phi_psi(system.A, tau)
    want = np.einsum("eij,ej->ei", phi, x0) + np.einsum("eij,ej->ei", psi, v)
    for start in (x0, None):
        got = flow(system.A, tau, start, v)
        ref = want if start is not None else np.einsum("eij,ej->ei", psi, v)
        err = np.abs(got - ref).max(axis=1) / np.abs(ref).max(axis=1)
        assert err.max() < 1e-12


@pytest.mark.parametrize("n_modes", [1, 3])
def test_flow_of_a_row_does_not_depend_on_its_batch(n_modes: int) -> None:
    """A row sums its own series and falls back on its own: alone, or beside a row that needs many
    more terms (or the exponentials), it gets the same numbers, bit for bit."""
    model = TwoBeamModel(TwoBeamParams(n_modes=n_modes))
    A = model.system().A
    v = model.force_vector(np.array([1, 2, 1]), np.array([0.25, 0.6, 0.4])) * 20.0
    tau = np.array([0.002, 0.3, 1e-4])
    together = flow(A, tau, None, v)
    for e in range(3):
        np.testing.assert_array_equal(flow(A, tau[e : e + 1], None, v[e : e + 1])[0], together[e])


def test_a_batch_larger_than_a_chunk_gives_each_matrix_its_own_exponential_bit_for_bit() -> None:
    """Above ``_CHUNK`` matrices the batch is exponentiated chunk by chunk (bounded memory): every
    matrix's result is the one it gets alone, to the last bit."""
    from jointgym.dynamics import expm

    rng = np.random.default_rng(4)
    M = rng.normal(size=(expm._CHUNK + 37, 6, 6)) * rng.uniform(0.01, 30.0, size=(expm._CHUNK + 37, 1, 1))
    whole = expm.expm_batch(M)
    for i in (0, 5, expm._CHUNK - 1, expm._CHUNK, expm._CHUNK + 36):
        np.testing.assert_array_equal(whole[i], expm.expm_batch(M[i:i + 1])[0])
    np.testing.assert_array_equal(expm.expm_batch(M.reshape(-1, 1, 6, 6)).reshape(M.shape), whole)
