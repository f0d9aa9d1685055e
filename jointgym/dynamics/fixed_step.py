"""Batched fixed-step solver: exact zero-order hold for the linear part, implicit set-valued
friction, and the locked-joint propagator while the joint sticks.

Over a substep of length ``h`` the normal force, the conservative joint moment and the
disturbance are held; the linear dynamics ``x' = A x + B u + G F`` are propagated exactly with
``Phi = e^{A h}`` and ``Psi = int_0^h e^{A s} ds``. The friction moment is chosen implicitly so that
it opposes the *end-of-step* slip rate (Moreau / zero-order-hold time stepping of nonsmooth
systems): with the free end-of-step rate ``w`` and ``g_M = d(theta_dot_end)/dM = D2 Psi B < 0``,

    M_f = clip(-w / g_M, -mu r N, mu r N).

When the clip is inactive the joint is stuck at the end of the step (``theta_dot = 0`` exactly).
A stuck joint is stepped with the locked propagator of Eq. 31 (``theta`` constant to round-off, no
creep); if at the end of that step the holding moment exceeds ``mu r N`` the step is taken as a
slip step instead. A pulse that ends inside a step is integrated exactly. Everything is an array
over a batch of environments: two small matrix products and a clip per substep.
The ``(E, s)`` states are handled as ``(s, E)`` internally (see :meth:`ZOHStepper.step`).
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
    rest = np.flatnonzero(~done)
    if len(rest):
        phi, psi = _phi_psi(A, tau[rest])
        result[rest] = np.einsum("eij,ej->ei", psi, v[rest])
        if x0 is not None:
            result[rest] += np.einsum("eij,ej->ei", phi, np.broadcast_to(x0, v.shape)[rest])
    return result


@dataclass
class Forcing:
    """Per-environment disturbance terms over the solver steps (see :meth:`ZOHStepper.forcing`).

    :param full: the disturbance's contribution over a step spent wholly inside the pulse, (E, s)
    :param partial: its contribution over the step in which the pulse ends, (E, s)
    :param full_locked, partial_locked: the same for the locked dynamics, (E, s)
    :param hold: the holding-moment shift while the pulse is on, (E,) [N m]
    :param power_row: ``amp G^T P``, disturbance power ``power_row . x`` while on, (E, s) [W]
    :param steps_on: steps wholly inside the pulse, (E,)
    :param tail: fraction of the ending step during which the pulse is still on, (E,)
    """

    full: np.ndarray
    partial: np.ndarray
    full_locked: np.ndarray
    partial_locked: np.ndarray
    hold: np.ndarray
    power_row: np.ndarray
    steps_on: np.ndarray
    tail: np.ndarray


class ZOHStepper:
    """Fixed-step solver for a :class:`LinearJointSystem` with step ``h`` [s].

    The matrices depend only on the model and ``h`` and are computed once here.
    """

    def __init__(self, system: LinearJointSystem, h: float) -> None:
        self.system = system
        self.h = check.positive("h", h)
        sys = system
        self.Phi, self.Psi = _phi_psi(sys.A, self.h)
        self.A_locked = sys.locked_matrix
        self.Phi_locked, self.Psi_locked = _phi_psi(self.A_locked, self.h)
        self.PhiT = np.ascontiguousarray(self.Phi.T)
        self.Phi_lockedT = np.ascontiguousarray(self.Phi_locked.T)
        self.Gamma_B = self.Psi @ sys.B
        self.g_M = float(sys.D2 @ self.Gamma_B)
        self.hold_row = -(sys.D2 @ sys.A) / sys.slip_gain
        self._Gamma_B_col = self.Gamma_B[:, None]
        self._neg_inv_g_M = -1.0 / self.g_M
        # one product per step gives the free end state, its slip rate, the locked end state
        # and its holding moment: rows [Phi; D2 Phi; Phi_locked; hold_row Phi_locked]
        self._stacked = np.vstack(
            [self.Phi, sys.D2 @ self.Phi, self.Phi_locked, self.hold_row @ self.Phi_locked]
        )
        self._stacked_free = np.ascontiguousarray(self._stacked[: sys.size + 1])
        self.D1 = sys.D1
        self.D2 = sys.D2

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
        return Forcing(
            full, partial, full_locked, partial_locked, hold, row_products(AG, sys.P), steps_on, tail
        )

    def step(
        self,
        x: np.ndarray,
        stuck: np.ndarray,
        friction_bound: np.ndarray,
        conservative_moment: np.ndarray | float,
        step_index: np.ndarray | int,
        forcing: Forcing,
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Advance a batch of states by one step ``h``.

        :param x: states at the start of the step, (E, s)
        :param stuck: whether each joint is stuck at the start of the step, (E,) bool
        :param friction_bound: ``mu r N >= 0`` held over the step [N m], (E,)
        :param conservative_moment: nonlinear conservative joint moment held over the step [N m]
        :param step_index: index ``k`` of the step (its start is ``t = k h``), scalar or (E,)
        :param forcing: disturbance terms from :meth:`forcing`
        :returns: states at the end of the step (E, s) (a transposed view of an (s, E) array),
            stuck flags there, and the friction moment applied over the step [N m] (the holding
            moment for a stuck joint)
        """
        # Work in the (s, E) layout: with s = 4 and E ~ 1000, numpy's broadcasting of an (E,)
        # vector against the short state axis is several times slower than along the long axis.
        k = np.asarray(step_index)
        steps_on = forcing.steps_on
        on = k <= steps_on
        pulse = bool(on.any())
        if pulse:
            on_full = (k < steps_on)[:, None]
            on_part = on[:, None]
            force = np.where(on_full, forcing.full, np.where(on_part, forcing.partial, 0.0))
        s = self.Phi.shape[0]
        any_stuck = bool(stuck.any())
        out = (self._stacked if any_stuck else self._stacked_free) @ x.T
        x_free, slip_rate = out[:s], out[s]
        if pulse:
            x_free += force.T
            slip_rate += force @ self.D2
        conservative = np.ndim(conservative_moment) or conservative_moment != 0.0
        if conservative:
            x_free += self._Gamma_B_col * conservative_moment
            slip_rate += self.g_M * conservative_moment
        sticking_moment = slip_rate * self._neg_inv_g_M
        friction = np.minimum(np.maximum(sticking_moment, -friction_bound), friction_bound)
        stuck_new = np.abs(sticking_moment) <= friction_bound
        stuck_new &= friction_bound > 0.0
        x_free += self._Gamma_B_col * friction
        x_new = x_free
        if any_stuck:
            x_locked, holding = out[s + 1 : 2 * s + 1], out[2 * s + 1]
            if pulse:
                force_locked = np.where(
                    on_full, forcing.full_locked, np.where(on_part, forcing.partial_locked, 0.0)
                )
                x_locked += force_locked.T
                holding += force_locked @ self.hold_row
                holding += forcing.hold * ((k + 1) < steps_on + (forcing.tail > 0.0))
            if conservative:
                holding -= conservative_moment
            hold = np.abs(holding) <= friction_bound
            hold &= stuck
            x_new = np.where(hold, x_locked, x_new)
            np.copyto(friction, holding, where=hold)
            stuck_new |= hold
        return x_new.T, stuck_new, friction
