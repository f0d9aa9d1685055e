"""Batched fixed-step solver: exact zero-order hold for the linear part, implicit set-valued
friction, the locked-joint propagator while the joint sticks, and a passivity projection of the
held joint moment, with the matrices the compiled kernel (``_kernel.c``, behind ``JointCore``)
steps with (``ZOHStepper``). The readable numpy reference of the scheme, for one joint and for
several, is ``jointgym.dynamics.lcp_step.LCPCore`` (a one-joint system through
``jointgym.dynamics.model.OneJointStructure``); the tests hold the kernel to it at round-off.

One solver step of length ``h`` (docs/design.md, "The fixed-step scheme"):

1. The normal force ``N`` (command, actuator lag or the passive joint's geometry), the passive
   joint's conservative moment ``u_c = r k0 tan(alpha) Sgn(theta_k)`` and the disturbance are
   held over the step; the linear dynamics ``x' = A x + B u + G F`` are propagated exactly with
   ``Phi = e^{A h}`` and ``Gamma = int_0^h e^{A s} ds B``.
2. Implicit friction on the end-of-step slip rate (Moreau time stepping): with the free
   end-of-step rate ``w`` and ``g_M = D2 Gamma``, ``M_f = clip(-w / g_M, -mu r N, mu r N)``. When
   the clip is inactive the joint sticks at the end of the step (``theta_dot = 0``).
3. Passivity projection. The held moment ``u = u_c + M_f`` does the work ``-u delta_theta`` on
   the structure over the step, exactly (``delta_theta = theta_{k+1} - theta_k``), and the
   passive joint's potential changes by ``V(theta_{k+1}) - V(theta_k)``, ``V = |u_c| |theta|``.
   The joint may only remove energy: ``u delta_theta >= V(theta_{k+1}) - V(theta_k)``. The rule of
   step 2 breaks that whenever the slip rate changes sign inside the step (a reversal, or modes
   too fast for the step, whose oscillation inside the step the end-of-step rate does not see)
   and whenever theta crosses 0 under the held ``Sgn(theta_k)``; then ``delta_theta`` is moved to
   the nearest value of the interval on which the inequality holds (``passivity_scale`` of
   ``jointgym.dynamics.lcp_step``), and
   ``u`` follows from ``delta_theta = delta_theta_0 - a u`` (``a = -D1 Gamma > 0``). That interval
   always holds ``delta_theta = 0``, so the projection always exists. If step 2 had the joint
   stick, the rest of its moment is applied as a plastic impulse at the end of the step, which
   sets ``theta_dot = 0`` and can only take energy out (``theta_dot^2 / (2 |D2 B|)``): the joint
   sticks in the same step as without the projection.
4. A joint stuck at the start of the step is stepped with the locked propagator of Eq. 31
   (``theta`` constant to round-off, no work) if the holding moment at the end of the step stays
   within ``mu r N``; otherwise the step is taken as above.

A pulse that ends inside a step is integrated exactly. Everything is an array over a batch of
environments.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.linalg import matrix_balance

from jointgym.dynamics import validation as check
from jointgym.dynamics.expm import expm_batch
from jointgym.dynamics.model import LinearJointSystem


def _phi_psi(A: np.ndarray, tau: np.ndarray | float) -> tuple[np.ndarray, np.ndarray]:
    """``e^{A tau}`` and ``int_0^tau e^{A s} ds`` for one or a batch of ``tau``, from one exponential
    of ``M tau`` with ``M = [[A, I], [0, 0]]``.

    ``M`` is balanced first by a diagonal similarity of powers of two (exact): the model's
    stiffness entries (omega^2) dwarf the others, and unbalanced, the exponential's scaling and
    squaring would take many more squarings than the spectrum asks for and lose digits.
    """
    A = np.asarray(A, dtype=float)
    s = A.shape[0]
    tau = np.asarray(tau, dtype=float)
    M = np.zeros((2 * s, 2 * s))
    M[:s, :s] = A
    M[:s, s:] = np.eye(s)
    _, (scale, _) = matrix_balance(M, permute=False, separate=True)
    balanced = M * scale[None, :] / scale[:, None]
    E = expm_batch(tau[..., None, None] * balanced)
    E = E * scale[:, None] / scale[None, :]
    return E[..., :s, :s], E[..., :s, s:]


def row_products(X: np.ndarray, M: np.ndarray) -> np.ndarray:
    """``X @ M`` row by row, (E, p) @ (p, q) or (E, p) @ (p,): each row's sums in a fixed order, so
    an environment's numbers do not depend on the batch it is in (BLAS may round a row differently
    by where it falls in its blocks)."""
    return np.einsum("ei,i...->e...", X, M)


def flow(A: np.ndarray, tau: np.ndarray, x0: np.ndarray | None, v: np.ndarray) -> np.ndarray:
    """``e^{A tau} x0 + int_0^tau e^{A s} ds v`` for a batch: ``tau`` (E,), ``x0``, ``v`` (E, s) and one
    ``A`` (s, s); ``x0 = None`` for zero. The response of ``x' = A x + v`` over ``tau`` from ``x0``.

    Each row sums its own Taylor series ``sum_k A^k (tau^k / k! x0 + tau^(k+1) / (k+1)! v)`` until
    it has converged to round-off, checked every fourth term, provided no term grew past ten times
    the sum (no cancellation); a row for which that fails gets the matrix exponentials. A row's
    result depends on that row alone.
    """
    tau = np.asarray(tau, dtype=float)
    v = np.asarray(v, dtype=float)
    E = len(tau)
    AT = np.ascontiguousarray(A.T)
    t = tau[:, None]
    w = v * t
    total = w.copy()
    u = None
    if x0 is not None and np.any(x0):
        u = np.array(np.broadcast_to(x0, v.shape), dtype=float)
        total += u
    peak = np.abs(total).max(axis=1)
    result = np.empty_like(total)
    done = np.zeros(E, dtype=bool)  # converged cleanly, result taken
    open_ = np.ones(E, dtype=bool)  # still summing
    for k in range(1, 60):
        w = row_products(w, AT) * (t / (k + 1))
        term = w
        if u is not None:
            u = row_products(u, AT) * (t / k)
            term = w + u
        total += term
        size = np.abs(term).max(axis=1)
        np.maximum(peak, size, out=peak)
        if k % 4 == 0:
            scale = np.abs(total).max(axis=1)
            settled = open_ & (size <= 1e-17 * scale)
            clean = settled & (peak <= 10.0 * scale)
            result[clean] = total[clean]
            done |= clean
            open_ &= ~settled
            if not open_.any():
                break
    x0 = None if x0 is None else np.broadcast_to(x0, v.shape)
    for rows in exponential_chunks(np.flatnonzero(~done), len(A)):
        phi, psi = _phi_psi(A, tau[rows])
        result[rows] = np.einsum("eij,ej->ei", psi, v[rows])
        if x0 is not None:
            result[rows] += np.einsum("eij,ej->ei", phi, x0[rows])
    return result


#: the most matrix entries ``_phi_psi`` is asked for at once (about 0.5 GB of its work arrays)
EXPONENTIAL_ENTRIES = 2**23


def exponential_chunks(rows: np.ndarray, size: int) -> list[np.ndarray]:
    """``rows`` in chunks whose exponentials of ``2 size`` square matrices stay within
    ``EXPONENTIAL_ENTRIES`` (each matrix's exponential depends on that matrix alone)."""
    per_chunk = max(1, EXPONENTIAL_ENTRIES // (2 * size) ** 2)
    return [rows[i:i + per_chunk] for i in range(0, len(rows), per_chunk)]


@dataclass
class Forcing:
    """Per-environment disturbance terms over the solver steps (see ``ZOHStepper.forcing``).

    :param full: the disturbance's contribution over a step spent wholly inside the pulse, (E, s)
    :param partial: its contribution over the step in which the pulse ends, (E, s)
    :param full_locked, partial_locked: the same for the locked dynamics, (E, s)
    :param hold: the holding-moment shift while the pulse is on, (E,) [N m]
    :param steps_on: steps wholly inside the pulse, (E,)
    :param tail: fraction of the ending step during which the pulse is still on, (E,)
    """

    full: np.ndarray
    partial: np.ndarray
    full_locked: np.ndarray
    partial_locked: np.ndarray
    hold: np.ndarray
    steps_on: np.ndarray
    tail: np.ndarray


class ZOHStepper:
    """The fixed-step matrices of a ``LinearJointSystem`` at step ``h`` [s], as the kernel reads them.

    The matrices depend only on the model and ``h`` and are computed once here.
    """

    def __init__(self, system: LinearJointSystem, h: float) -> None:
        self.system = system
        self.h = check.positive("h", h)
        sys = system
        self.Phi, self.Psi = _phi_psi(sys.A, self.h)
        self.A_locked = sys.locked_matrix
        self.Phi_locked, self.Psi_locked = _phi_psi(self.A_locked, self.h)
        self.Gamma_B = self.Psi @ sys.B
        self.g_M = float(sys.D2 @ self.Gamma_B)
        self.neg_inv_g_M = -1.0 / self.g_M
        self.inv_slip_gain = 1.0 / sys.slip_gain
        #: ``-D1 Gamma``: how much a held unit moment reduces the step's displacement [rad/(N m)]
        self.a = -float(sys.D1 @ self.Gamma_B)
        if not self.a > 0.0:
            raise ValueError(f"h = {self.h:g} s is too short for this model (D1 Gamma = {-self.a:g} >= 0)")
        self.hold_row = -(sys.D2 @ sys.A) / sys.slip_gain

    def forcing(self, G: np.ndarray, amp: np.ndarray, dur: np.ndarray) -> Forcing:
        """Disturbance terms for pulses ``amp * G`` on ``[0, dur)``, batched over environments.

        :param G: force vectors, (E, s)
        :param amp: amplitudes [N], (E,)
        :param dur: durations [s], (E,)
        """
        G = np.atleast_2d(np.asarray(G, dtype=float))
        amp = np.atleast_1d(np.asarray(amp, dtype=float))
        dur = np.atleast_1d(np.asarray(dur, dtype=float))
        h = self.h
        ratio = dur / h
        steps_on = np.floor(ratio + 1e-9).astype(np.int64)
        tail = np.clip(ratio - steps_on, 0.0, 1.0)
        tail[tail < 1e-9] = 0.0
        sys = self.system
        AG = amp[:, None] * G
        AG_locked = AG - np.multiply.outer(row_products(AG, sys.D2), sys.B) / sys.slip_gain  # Eq. 31
        full = row_products(AG, self.Psi.T)
        full_locked = row_products(AG_locked, self.Psi_locked.T)
        rest = h * (1.0 - tail)  # the part of the ending step after the pulse
        partial = full - flow(sys.A, rest, None, AG)
        partial_locked = full_locked - flow(self.A_locked, rest, None, AG_locked)
        hold = -row_products(AG, sys.D2) / sys.slip_gain
        return Forcing(full, partial, full_locked, partial_locked, hold, steps_on, tail)
