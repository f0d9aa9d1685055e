"""The batched fixed-step solver of a structure whose friction joints interact (the box LCP), and
``structure_core``, which picks every structure's compiled solver.

The scheme is the one-joint scheme of ``jointgym.dynamics.fixed_step`` with every scalar made a
vector over the friction joints (docs/design.md, "Several joints (notes)"). One step of length ``h``
for an environment whose friction joints ``S0`` are stuck at the start:

1. The normal forces, the passive joints' conservative moments ``c_j Sgn(theta_j)`` and the pulse
   are held over the step. With the constrained set ``C = locked + S0`` held at ``theta_dot = 0``
   (the constrained dynamics ``A_C = Pr_C A``, Eq. 31 for several joints) the linear part is
   propagated exactly: ``Phi_C = e^{A_C h}``, ``Gamma_C = int_0^h e^{A_C s} ds Pr_C B_R`` for the
   slipping joints ``R``. Tables are cached per stuck set (at most ``2^6`` of them).
2. Implicit friction: the end-of-step slip rates are ``theta_dot_R = w - G M`` with ``G = -D2_R
   Gamma_C`` symmetric positive definite while ``h`` resolves every mode; ``|M_j| <= mu_j r N_j``,
   ``theta_dot_j = 0`` where ``|M_j| < mu_j r N_j`` and ``M_j theta_dot_j >= 0`` at the bound: a
   box-constrained LCP, solved exactly by projected Gauss-Seidel and an exact solve on the active
   set it finds, checked against the complementarity conditions (``box_lcp``; enumeration of
   the ``3^n`` sign patterns for the rare batch rows the check refuses).
3. Passivity: the held moments ``u`` do the work ``-u . delta_theta`` on the structure and the
   passive potentials change by ``sum c_j (|theta_j + delta_j| - |theta_j|)``; where the step of
   2 would add energy, ``delta_theta`` is moved along the segment to ``0`` to the last point at
   which it does not (``passivity_scale``; for one joint the window of energy-neutral
   displacements the one-joint kernel projects on), and joints that stuck in 2 get the plastic
   impulse that stops them.
4. The holding moments of ``S0`` at the end of the step are checked against their bounds (a
   passive joint stuck at its vertex ``theta = 0``, where ``Sgn(theta)`` is set-valued, holds up to
   ``mu_j r N_j + c_j``); the joints that exceed them are released and the step is taken again
   with the smaller ``S0`` (for one joint: the locked step or the free step, as in the two-beam
   solver, which has no vertex rule: the two agree while no passive joint is held at its vertex).

``LCPCore`` keeps a batch of such environments and advances them by a number of steps with
the commands held, as ``JointCore`` does for one joint; ``LCPKernelCore`` takes the same steps in
the compiled kernel. ``structure_core`` gives a structure whose one active joint moves alone (the
others free pins) to the one-joint kernel instead (``SingleJointCore``), the solver of the two-beam
tasks: one joint needs no LCP.
"""

from __future__ import annotations

import itertools
import math
from dataclasses import dataclass

import numpy as np

from jointgym.dynamics import validation as check
from jointgym.dynamics.compiled import compiled
from jointgym.dynamics.core import OUT_FRICTION, OUT_INTEGRAL, OUT_MOMENT_SUM, OUT_STUCK, OUT_WORK, JointCore
from jointgym.dynamics.fixed_step import _phi_psi, flow, row_products
from jointgym.dynamics.model import OneJointStructure, one_joint_system
from jointgym.dynamics.structure import StructureModel

#: relative tolerance of the complementarity check of ``box_lcp``
LCP_TOLERANCE = 1e-10
#: a passive joint with ``|theta_j|`` at most this fraction of ``sum_i |d_ji x_i|`` (the rounding
#: scale of the sum that gives it) is at the vertex of its contour, where ``Sgn(theta)`` is
#: set-valued: its conservative moment is taken as 0. Without it a joint stuck at ``theta = 0``
#: since the start would get ``+-c_j`` from the rounding of that sum, which differs between two
#: correct implementations (numpy's and the kernel's order of additions).
VERTEX_TOLERANCE = 1e-12
#: the longest run of all-stuck solver steps the kernel takes as one composed map
KERNEL_RUN = 16
#: projected Gauss-Seidel sweeps between exact finishes, and the rounds of them
PGS_SWEEPS = 6
PGS_ROUNDS = 4


def conservative_moments(c: np.ndarray, theta: np.ndarray, theta_scale: np.ndarray) -> np.ndarray:
    """The passive joints' moments ``c_j Sgn(theta_j)`` [N m] (Eq. 6), 0 at the vertex
    (``|theta_j| <= VERTEX_TOLERANCE theta_scale_j``); ``theta`` [rad] and ``theta_scale``
    (``sum_i |d_ji x_i|``, ``theta_scales``) (E, nF)."""
    return c * np.where(np.abs(theta) > VERTEX_TOLERANCE * theta_scale, np.sign(theta), 0.0)


def theta_scales(x: np.ndarray, D1F: np.ndarray) -> np.ndarray:
    """``sum_i |d_ji x_i|`` [rad] (E, nF): the size of the terms whose sum is ``theta_j``."""
    return row_products(np.abs(x), np.abs(D1F).T)


def _kkt_ok(G: np.ndarray, w: np.ndarray, b: np.ndarray, M: np.ndarray, free: np.ndarray) -> np.ndarray:
    """Whether ``M`` with the interior set ``free`` solves the box LCP (rows), to a tolerance."""
    rate = w - M @ G.T
    scale = np.abs(w).max(axis=1, keepdims=True) + np.abs(M).max(axis=1, keepdims=True) * np.abs(G).max()
    tol = LCP_TOLERANCE * scale + 1e-300
    inside = np.abs(M) <= b * (1.0 + LCP_TOLERANCE) + tol / np.abs(G).max()
    signed = rate * np.sign(M) >= -tol
    return np.all(np.where(free, inside & (np.abs(rate) <= tol), signed & inside), axis=1)


def _solve_pattern(G: np.ndarray, w: np.ndarray, b: np.ndarray, sign: np.ndarray,
                   free: np.ndarray) -> np.ndarray:
    """``M`` with ``M_j = sign_j b_j`` off ``free`` and ``theta_dot_j = 0`` on it (rows)."""
    E, n = w.shape
    matrix = np.broadcast_to(G, (E, n, n)).copy()
    rhs = w.copy()
    fixed = ~free
    eye = np.eye(n)
    matrix[fixed] = np.broadcast_to(eye, (E, n, n))[fixed]
    rhs[fixed] = (sign * b)[fixed]
    return np.linalg.solve(matrix, rhs[..., None])[..., 0]


def box_lcp(G: np.ndarray, w: np.ndarray, b: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The moments ``M`` [N m] with ``|M_j| <= b_j``, ``theta_dot = w - G M`` zero where
    ``|M_j| < b_j`` and of the sign of ``M_j`` where ``|M_j| = b_j``; ``G`` SPD (n, n), ``w`` [rad/s]
    and ``b`` [N m] (E, n). The solution is unique (a strictly convex box QP). Returns ``M`` and the
    interior (stuck) flags (E, n). One joint: ``clip(w / G, -b, b)``, as in the two-beam solver."""
    E, n = w.shape
    if n == 1:
        sticking = w * (1.0 / G[0, 0])
        return np.clip(sticking, -b, b), np.abs(sticking) <= b
    inv_diag = 1.0 / np.diag(G)
    M = np.clip(w * inv_diag, -b, b)
    result = np.empty_like(M)
    interior = np.zeros((E, n), dtype=bool)
    open_rows = np.arange(E)
    for round_ in range(PGS_ROUNDS + 1):
        for _ in range(PGS_SWEEPS if round_ else 0):  # round 0 checks the clipped guess
            for j in range(n):
                rest = w[open_rows, j] - M[open_rows] @ G[j] + G[j, j] * M[open_rows, j]
                M[open_rows, j] = np.clip(rest * inv_diag[j], -b[open_rows, j], b[open_rows, j])
        Mo, wo, bo = M[open_rows], w[open_rows], b[open_rows]
        free = np.abs(Mo) < bo
        exact = _solve_pattern(G, wo, bo, np.sign(Mo), free)
        ok = _kkt_ok(G, wo, bo, exact, free)
        done = open_rows[ok]
        result[done] = np.clip(exact[ok], -bo[ok], bo[ok])
        interior[done] = free[ok]
        open_rows = open_rows[~ok]
        if not len(open_rows):
            return result, interior
    # the exact solution by enumeration of every pattern (free, +bound, -bound) for what is left
    wo, bo = w[open_rows], b[open_rows]
    pending = np.ones(len(open_rows), dtype=bool)
    best = M[open_rows].copy()
    best_free = np.abs(best) < bo
    for pattern in itertools.product((0, 1, -1), repeat=n):
        if not pending.any():
            break
        pat = np.array(pattern)
        free = np.broadcast_to(pat == 0, wo.shape)
        sign = np.broadcast_to(pat.astype(float), wo.shape)
        trial = _solve_pattern(G, wo, bo, sign, free)
        ok = pending & _kkt_ok(G, wo, bo, trial, free)
        best[ok], best_free[ok] = trial[ok], free[ok]
        pending &= ~ok
    result[open_rows] = np.clip(best, -bo, bo)
    interior[open_rows] = best_free
    return result, interior


def passivity_scale(u0: np.ndarray, u_star: np.ndarray, delta_star: np.ndarray, theta: np.ndarray,
                    c: np.ndarray) -> np.ndarray:
    """The largest ``t`` in ``[0, 1]`` at which the step ``delta = t delta_star`` [rad] with the
    held moments ``u(t) = (1 - t) u0 + t u_star`` [N m] does not add energy (step 3):
    ``Pi(t) = u(t) . delta - sum_j c_j (|theta_j + delta_j| - |theta_j|) >= 0``.

    ``u0`` holds the joints still (``delta = 0``); ``Pi`` is concave in ``t`` and ``Pi(0) = 0``, so
    ``{Pi >= 0} = [0, t*]``. ``t*`` is bracketed by bisection, then taken exactly from the quadratic
    ``Pi`` is on the piece (fixed signs of ``theta + t delta``) that holds it. Rows (E, n)."""
    theta_abs = np.abs(theta)

    def energy_balance(t: np.ndarray) -> np.ndarray:
        tt = t[:, None]
        u = (1.0 - tt) * u0 + tt * u_star
        return np.sum(u * tt * delta_star - c * (np.abs(theta + tt * delta_star) - theta_abs), axis=1)

    lo = np.zeros(len(u0))
    hi = np.ones(len(u0))
    for _ in range(64):
        mid = 0.5 * (lo + hi)
        up = energy_balance(mid) >= 0.0
        lo = np.where(up, mid, lo)
        hi = np.where(up, hi, mid)
    sigma = np.sign(theta + (0.5 * (lo + hi))[:, None] * delta_star)
    q = np.sum((u0 - u_star) * delta_star, axis=1)
    alpha = np.sum(u0 * delta_star - c * sigma * delta_star, axis=1)
    gamma = -np.sum(c * (sigma * theta - theta_abs), axis=1)
    root = np.sqrt(np.maximum(alpha * alpha + 4.0 * q * gamma, 0.0))
    with np.errstate(divide="ignore", invalid="ignore"):
        t = np.where(alpha >= 0.0, (alpha + root) / (2.0 * q), -2.0 * gamma / (alpha - root))
    width = 1e-9
    good = np.isfinite(t) & (t >= lo - width) & (t <= hi + width) & (q > 0.0)
    return np.clip(np.where(good, t, lo), 0.0, 1.0)


@dataclass
class StuckSetTables:
    """The matrices of one stuck set (step 1), computed once per model, ``h`` and set.

    :param stuck: friction-joint positions (in ``model.friction``) held stuck
    :param slipping: the others, ``R``
    :param Phi: ``e^{A_C h}`` (s, s); ``Pr`` the constraint projector (s, s)
    :param Psi: ``int_0^h e^{A_C s} ds`` (s, s); ``A`` the constrained matrix ``A_C``
    :param Gamma: ``Psi Pr B_R`` (s, nR); ``G`` the slip gain ``-D2_R Gamma`` (nR, nR);
        ``Adisp`` ``-D1_R Gamma`` (nR, nR) and its inverse ``Adisp_inv``
    :param hold_x: with ``hold_u`` and ``hold_g``, the holding moments of the stuck joints
        ``hold_x x + hold_u u_R + hold_g (G F)`` [N m]; (nS, s), (nS, nR), (nS, s)
    """

    stuck: np.ndarray
    slipping: np.ndarray
    A: np.ndarray
    Pr: np.ndarray
    Phi: np.ndarray
    Psi: np.ndarray
    Gamma: np.ndarray
    G: np.ndarray
    Adisp: np.ndarray
    Adisp_inv: np.ndarray
    hold_x: np.ndarray
    hold_u: np.ndarray
    hold_g: np.ndarray


class LCPStepper:
    """The stuck-set tables of a ``StructureModel`` (or a ``OneJointStructure``) at step ``h``
    [s], built on first use."""

    def __init__(self, model: StructureModel | OneJointStructure, h: float) -> None:
        self.model = model
        self.h = check.positive("h", h)
        self.n_friction = len(model.friction)
        self.n_sets = 2**self.n_friction
        self._tables: dict[int, StuckSetTables] = {}
        self.D1F = model.D1[model.friction]
        self.D2F = model.D2[model.friction]
        self.c = model.conservative_gain

    def tables(self, mask: int) -> StuckSetTables:
        """The tables of the stuck set ``mask`` (bit ``i``: friction joint ``model.friction[i]``)."""
        table = self._tables.get(mask)
        if table is None:
            table = self._tables[mask] = self._build(mask)
        return table

    def _build(self, mask: int) -> StuckSetTables:
        model = self.model
        nF = self.n_friction
        stuck = np.array([i for i in range(nF) if mask >> i & 1], dtype=np.int64)
        slipping = np.array([i for i in range(nF) if not mask >> i & 1], dtype=np.int64)
        joints = np.concatenate([model.locked, model.friction[stuck]]).astype(np.int64)
        A_C, Pr, H = model.constrained(joints)
        _, B, _ = model.matrices
        Phi, Psi = _phi_psi(A_C, self.h)
        B_R = B[:, model.friction[slipping]]
        Gamma = Psi @ (Pr @ B_R) if len(joints) else Psi @ B_R
        D1R, D2R = self.D1F[slipping], self.D2F[slipping]
        G = -(D2R @ Gamma)
        Adisp = -(D1R @ Gamma)
        if len(slipping) and not np.all(np.linalg.eigvalsh(0.5 * (Adisp + Adisp.T)) > 0.0):
            raise ValueError(f"h = {self.h:g} s is too short for this model (-D1 Gamma is not positive)")
        A, _, _ = model.matrices
        rows = slice(len(model.locked), None)
        return StuckSetTables(
            stuck=stuck, slipping=slipping, A=A_C, Pr=Pr, Phi=Phi, Psi=Psi, Gamma=Gamma, G=G, Adisp=Adisp,
            Adisp_inv=np.linalg.inv(Adisp) if len(slipping) else np.zeros((0, 0)),
            hold_x=(H @ A)[rows], hold_u=(H @ B_R)[rows], hold_g=H[rows],
        )


class LCPCore:
    """A batch of ``n_envs`` structures on one ``StructureModel`` at solver step ``h`` [s]: the numpy
    reference of the fixed-step scheme (module docstring), for several joints and, on a
    ``OneJointStructure``, for the one-joint kernel (``JointCore``) too.

    Per environment: the state ``x`` (E, s), the stuck flags of the friction joints (E, nF), the
    step count, ``mu`` per friction joint (E, nF), the applied normal forces of the active joints
    (E, nA; through a first-order lag of time constant ``actuator_tau`` [s]) and the pulse.
    """

    def __init__(self, model: StructureModel | OneJointStructure, h: float, n_envs: int,
                 actuator_tau: float = 0.0) -> None:
        self.model = model
        self.stepper = LCPStepper(model, h)
        self.h = self.stepper.h
        self.n_envs = E = check.positive_int("n_envs", n_envs)
        self.actuator_tau = check.nonnegative("actuator_tau", actuator_tau, unit=" s")
        self._lag = math.exp(-self.h / self.actuator_tau) if self.actuator_tau > 0 else 0.0
        s, nF = model.size, len(model.friction)
        self.nF, self.nA = nF, len(model.active)
        n_sets = self.stepper.n_sets
        # one row per environment (the compiled kernel's layout): x, mu, applied forces, energy
        self._state = np.zeros((E, s + nF + self.nA + 1))
        self.x = self._state[:, :s]
        self.mu = self._state[:, s : s + nF]
        self.applied = self._state[:, s + nF : s + nF + self.nA]
        self.energy = self._state[:, -1]
        self.stuck = np.zeros((E, nF), dtype=bool)
        self.step_count = np.zeros(E, dtype=np.int64)
        #: every friction joint's normal force over the last numpy step [N] (E, nF), as ``bounds``
        #: set it (the compiled ``LCPKernelCore.advance`` leaves it)
        self.normal_force = np.zeros((E, nF))
        p = model.params
        self.mu[:] = np.array(p.mu)[model.friction]
        # pulses, one row per environment: per-set forcing over a whole and the ending step
        # (n_sets, s) each, amp G (s), steps wholly inside the pulse, tail fraction of the ending step
        self._forcing = np.zeros((E, 2 * n_sets * s + s + 2))
        self._full = self._forcing[:, : n_sets * s].reshape(E, n_sets, s)
        self._partial = self._forcing[:, n_sets * s : 2 * n_sets * s].reshape(E, n_sets, s)
        self._AG = self._forcing[:, 2 * n_sets * s : 2 * n_sets * s + s]
        self._steps_on = self._forcing[:, -2]
        self._tail = self._forcing[:, -1]
        self._passive_pos = np.flatnonzero(np.isin(model.friction, model.passive))
        self._laws = [p.passive[j] for j in model.friction[self._passive_pos]]

    def stored_energy(self, x: np.ndarray) -> np.ndarray:
        return self.model.stored_energy(x)

    def reset(self, index: np.ndarray, x0: np.ndarray, G: np.ndarray, amp: np.ndarray, dur: np.ndarray,
              mu: np.ndarray | None = None, stuck: np.ndarray | None = None) -> None:
        """Start the environments ``index`` from ``x0`` (n, s) with pulses ``amp G`` on
        ``[0, dur)`` (``G`` (n, s), ``amp`` [N], ``dur`` [s]), friction coefficients ``mu`` (n, nF)
        (default the model's) and stuck flags ``stuck`` (n, nF) (default none stuck)."""
        index = np.atleast_1d(np.asarray(index, dtype=np.int64))
        n = len(index)
        s = self.model.size
        self.x[index] = x0
        self.stuck[index] = False if stuck is None else stuck
        self.step_count[index] = 0
        if mu is not None:
            self.mu[index] = mu
        self.applied[index] = 0.0
        self.energy[index] = self.stored_energy(self.x[index])
        G = np.broadcast_to(np.atleast_2d(G), (n, s))
        amp = np.broadcast_to(np.asarray(amp, dtype=float), (n,))
        dur = np.broadcast_to(np.asarray(dur, dtype=float), (n,))
        AG = amp[:, None] * G
        ratio = dur / self.h
        steps_on = np.floor(ratio + 1e-9).astype(np.int64)
        tail = np.clip(ratio - steps_on, 0.0, 1.0)
        tail[tail < 1e-9] = 0.0
        self._AG[index], self._steps_on[index], self._tail[index] = AG, steps_on, tail
        rest = self.h * (1.0 - tail)
        no_locked = len(self.model.locked) == 0
        for mask in range(self.stepper.n_sets):
            table = self.stepper.tables(mask)
            AG_C = AG if (mask == 0 and no_locked) else row_products(AG, table.Pr.T)
            full = row_products(AG_C, table.Psi.T)
            self._full[index, mask] = full
            self._partial[index, mask] = full - flow(table.A, rest, None, AG_C)

    def bounds(self, command: np.ndarray) -> np.ndarray:
        """``mu_j r N_j`` of every friction joint [N m] (E, nF): the applied forces of the active
        joints, the passive joints' ``N_p`` of Eq. 7 at the start of the step."""
        r = self.model.params.r
        N = np.zeros((self.n_envs, self.nF))
        N[:, : self.nA] = self.applied
        if len(self._passive_pos):
            theta = row_products(self.x, self.stepper.D1F[self._passive_pos].T)
            for col, (pos, law) in enumerate(zip(self._passive_pos, self._laws, strict=True)):
                N[:, pos] = law.normal_force(theta[:, col], 0.0, r)
        self.normal_force = N
        return self.mu * r * N

    def step(self, bound: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """One solver step of every environment with the friction bounds ``bound`` (E, nF) [N m].
        Returns the new states, stuck flags, the friction moments held over the step (holding
        moments for stuck joints) [N m] and the energy the friction took out [J] (E,)."""
        E = self.n_envs
        x_new = np.empty_like(self.x)
        stuck_new = np.empty_like(self.stuck)
        moment = np.zeros((E, self.nF))
        work = np.zeros(E)
        trial = self.stuck @ (1 << np.arange(self.nF)) if self.nF else np.zeros(E, dtype=np.int64)
        pending = np.arange(E)
        while len(pending):
            retry = []
            for mask in np.unique(trial[pending]):
                idx = pending[trial[pending] == mask]
                out = self._step_set(int(mask), idx, bound[idx])
                xs, st, mo, wk, violated = out
                ok = ~violated.any(axis=1)
                keep = idx[ok]
                x_new[keep], stuck_new[keep], moment[keep], work[keep] = xs[ok], st[ok], mo[ok], wk[ok]
                if not ok.all():
                    bits = violated[~ok] @ (1 << np.arange(self.nF))
                    trial[idx[~ok]] = mask & ~bits
                    retry.append(idx[~ok])
            pending = np.concatenate(retry) if retry else np.zeros(0, dtype=np.int64)
        return x_new, stuck_new, moment, work

    def _step_set(self, mask: int, idx: np.ndarray, bound: np.ndarray) -> tuple[np.ndarray, ...]:
        """Steps 1-3 for the environments ``idx`` with the stuck set ``mask``, and the check of
        step 4: returns states, stuck flags, moments, friction work and the stuck joints whose
        holding moment exceeds its bound (n, nF) bool."""
        st = self.stepper
        table = st.tables(mask)
        n, nF = len(idx), self.nF
        R, S = table.slipping, table.stuck
        x = self.x[idx]
        k = self.step_count[idx]
        steps_on = self._steps_on[idx]
        on_full = (k < steps_on)[:, None]
        on = (k <= steps_on)[:, None]
        force = np.where(on_full, self._full[idx, mask], np.where(on, self._partial[idx, mask], 0.0))
        theta = row_products(x, st.D1F.T)
        cons = conservative_moments(st.c, theta, theta_scales(x, st.D1F))
        x_free = row_products(x, table.Phi.T) + force
        moment = np.zeros((n, nF))
        stuck = np.zeros((n, nF), dtype=bool)
        work = np.zeros(n)
        u = np.zeros((n, len(R)))
        if len(R):
            theta_R = theta[:, R]
            theta_free = row_products(x_free, st.D1F[R].T)
            cons_R = cons[:, R]
            x_free = x_free + row_products(cons_R, table.Gamma.T)
            w = row_products(x_free, st.D2F[R].T)
            b_R = bound[:, R]
            M, interior = box_lcp(table.G, w, b_R)
            stuck_R = interior & (b_R > 0.0)
            # step 3: passivity of the held moments
            c_R = st.c[R]
            d_free = theta_free - theta_R
            u_star = cons_R + M
            delta = d_free - row_products(u_star, table.Adisp.T)
            balance = np.sum(u_star * delta - c_R * (np.abs(theta_R + delta) - np.abs(theta_R)), axis=1)
            projected = balance < 0.0
            if projected.any():
                rows = np.flatnonzero(projected)
                u0 = row_products(d_free[rows], table.Adisp_inv.T)
                t = passivity_scale(u0, u_star[rows], delta[rows], theta_R[rows], c_R)[:, None]
                M[rows] = (1.0 - t) * u0 + t * u_star[rows] - cons_R[rows]
            x_new = x_free + row_products(M, table.Gamma.T)
            kicked = projected & stuck_R.any(axis=1)
            if kicked.any():
                work += self._impulse(x_new, np.flatnonzero(kicked), S, R, stuck_R)
            u = cons_R + M
            moment[:, R] = M
            stuck[:, R] = stuck_R
            work += np.sum(M * (row_products(x_new, st.D1F[R].T) - theta_R), axis=1)
        else:
            x_new = x_free
        violated = np.zeros((n, nF), dtype=bool)
        if len(S):
            ends_in_pulse = ((k + 1) < steps_on + (self._tail[idx] > 0.0))[:, None]
            holding = row_products(x_new, table.hold_x.T) - cons[:, S]
            if len(R):
                holding = holding + row_products(u, table.hold_u.T)
            holding = holding + ends_in_pulse * row_products(self._AG[idx], table.hold_g.T)
            # at the vertex the contour's reaction is set-valued too: it holds up to c_j more (Eq. 6)
            vertex = (cons[:, S] == 0.0) * st.c[S]
            violated[:, S] = np.abs(holding) > bound[:, S] + vertex
            moment[:, S] = holding
            stuck[:, S] = True
        return x_new, stuck, moment, work, violated

    def _impulse(self, x_new: np.ndarray, rows: np.ndarray, S: np.ndarray, R: np.ndarray,
                 stuck_R: np.ndarray) -> np.ndarray:
        """Stop the joints of ``stuck_R`` (and keep the constrained ones stopped) in the rows
        ``rows`` of ``x_new`` with a plastic impulse; returns the energy it took out [J] (len(x_new),)."""
        model = self.model
        _, B, P = model.matrices
        work = np.zeros(len(x_new))
        patterns = stuck_R[rows] @ (1 << np.arange(len(R)))
        for pattern in np.unique(patterns):
            sel = rows[patterns == pattern]
            T = R[[i for i in range(len(R)) if pattern >> i & 1]]
            joints = np.concatenate([model.locked, model.friction[S], model.friction[T]]).astype(np.int64)
            D2u, Bu = model.D2[joints], B[:, joints]
            rate = row_products(x_new[sel], D2u.T)
            lam = -np.linalg.solve(D2u @ Bu, rate.T).T
            kick = row_products(lam, Bu.T)
            # the energy it takes out, x P x / 2 before less after, without their cancellation
            work[sel] = -np.einsum("ei,ij,ej->e", x_new[sel] + 0.5 * kick, P, kick)
            x_new[sel] = x_new[sel] + kick
        return work

    def advance(self, command: np.ndarray, substeps: int) -> dict[str, np.ndarray]:
        """``substeps`` solver steps with the active joints' commands ``command`` (E, nA) [N] held
        (negative values clipped to 0). Returns per environment ``integral`` ``int E dt`` [J s]
        (trapezoidal), ``work`` the friction work [J], ``moment`` the last friction moments and
        ``moment_mean`` their mean over the steps [N m] (E, nF), ``stuck_steps`` per joint (E, nF),
        ``energy`` [J] and ``applied`` the last applied normal forces [N] (E, nA)."""
        command = np.maximum(np.broadcast_to(np.asarray(command, dtype=float), (self.n_envs, self.nA)), 0.0)
        h = self.h
        E = self.n_envs
        totals = {"integral": np.zeros(E), "work": np.zeros(E), "moment_mean": np.zeros((E, self.nF)),
                  "stuck_steps": np.zeros((E, self.nF), dtype=np.int64)}
        moment = np.zeros((E, self.nF))
        for _ in range(check.positive_int("substeps", substeps)):
            self.applied[:] = command + (self.applied - command) * self._lag if self._lag else command
            x_new, stuck_new, moment, work = self.step(self.bounds(command))
            energy = self.stored_energy(x_new)
            totals["integral"] += 0.5 * h * (self.energy + energy)
            totals["work"] += work
            totals["moment_mean"] += moment
            totals["stuck_steps"] += stuck_new
            self.x[:], self.stuck[:], self.energy[:] = x_new, stuck_new, energy
            self.step_count += 1
        totals["moment_mean"] /= substeps
        totals.update(moment=moment, energy=self.energy.copy(), applied=self.applied.copy())
        return totals


def kernel_constants(stepper: LCPStepper, lag: float) -> np.ndarray:
    """The constants of ``_kernel.advance_joints`` (layout in ``_kernel.c``, section "Several
    joints"): the model's rows, then every stuck set's tables (all ``2^nF`` of them are built)."""
    kernel = compiled("_kernel")

    model = stepper.model
    s, m, nF = model.size, model.n, stepper.n_friction
    width = kernel.MAX_FRICTION
    header = np.zeros(kernel.JOINTS_HEADER)
    run = KERNEL_RUN if nF else 0
    header[:12] = (s, nF, len(model.active), model.params.n_joints, m, len(model.locked), stepper.n_sets,
                   stepper.h, lag, model.params.r, VERTEX_TOLERANCE, run)
    passive = np.isin(model.friction, model.passive).astype(float)
    pk0, pk1 = np.zeros(nF), np.zeros(nF)
    for pos, j in enumerate(model.friction):
        if passive[pos]:
            law = model.params.passive[j]
            pk0[pos], pk1[pos] = law.k0, law.k1 * law.tan_alpha * model.params.r
    _, _, P = model.matrices
    parts = [header, stepper.D1F, stepper.D2F, stepper.c, P, model.D, model.friction.astype(float),
             model.locked.astype(float), passive, pk0, pk1]
    for mask in range(stepper.n_sets):
        t = stepper.tables(mask)
        nR, nS = len(t.slipping), len(t.stuck)
        ids = np.zeros(12)
        ids[:nR], ids[6 : 6 + nS] = t.slipping, t.stuck
        block = lambda rows, cols, values: _padded(rows, cols, values)  # noqa: E731
        G = np.zeros(36)
        G[: nR * nR] = t.G.ravel()
        parts += [
            np.array([nR, nS]), ids, t.Phi.T, block(s, width, t.Gamma), G, block(width, width, t.Adisp),
            block(width, width, t.Adisp_inv), block(width, s, t.hold_x), block(width, width, t.hold_u),
            block(width, s, t.hold_g),
        ]
    if run:  # composed runs of the all-stuck set (every friction joint held): Phi^k, hold_x Phi^k, Q_k
        t = stepper.tables(stepper.n_sets - 1)
        power = np.eye(s)
        energy_sum = 0.5 * P  # h/2 (P/2 + sum_{i<k} Phi_i^T P Phi_i + Phi_k^T P Phi_k / 2), E = x^T P x / 2
        for _ in range(run):
            power = t.Phi @ power
            term = power.T @ P @ power
            Q = 0.5 * stepper.h * (energy_sum + 0.5 * term)
            energy_sum = energy_sum + term
            parts += [power.T, _padded(width, s, t.hold_x @ power), 0.5 * Q + 0.5 * Q.T]
    return np.ascontiguousarray(np.concatenate([np.ravel(p) for p in parts]), dtype=np.float64)


def _padded(rows: int, cols: int, values: np.ndarray) -> np.ndarray:
    """``values`` in the top-left corner of a zero (rows, cols) array."""
    out = np.zeros((rows, cols))
    out[: values.shape[0], : values.shape[1]] = values
    return out


class LCPKernelCore(LCPCore):
    """``LCPCore`` with the solver steps taken by the compiled kernel (``_kernel.c``, section
    "Several joints"): the same state, the same results to round-off (the tests hold the two
    together), much faster."""

    def __init__(self, model: StructureModel, h: float, n_envs: int, actuator_tau: float = 0.0) -> None:
        kernel = compiled("_kernel")

        super().__init__(model, h, n_envs, actuator_tau)
        if model.size > kernel.MAX_STATE:
            raise ValueError(f"the model's state has {model.size} entries; the solver kernel takes at most "
                             f"{kernel.MAX_STATE}")
        self._kernel = kernel
        self._consts = kernel_constants(self.stepper, self._lag)
        self._out = np.zeros((self.n_envs, 2 + 3 * self.nF))

    def advance(self, command: np.ndarray, substeps: int) -> dict[str, np.ndarray]:
        """As ``LCPCore.advance`` (same arguments and results)."""
        command = np.ascontiguousarray(
            np.maximum(np.broadcast_to(np.asarray(command, dtype=float), (self.n_envs, self.nA)), 0.0))
        substeps = check.positive_int("substeps", substeps)
        out = self._out
        self._kernel.advance_joints(self._consts, self._state, self.stuck, self.step_count, self._forcing,
                                    command, out, substeps)
        nF = self.nF
        return {
            "integral": out[:, 0].copy(), "work": out[:, 1].copy(), "moment": out[:, 2 : 2 + nF].copy(),
            "moment_mean": out[:, 2 + nF : 2 + 2 * nF] / substeps,
            "stuck_steps": out[:, 2 + 2 * nF :].astype(np.int64), "energy": self.energy.copy(),
            "applied": self.applied.copy(),
        }


class SingleJointCore:
    """A structure with one active joint (the others free pins) on the one-joint kernel
    (``JointCore``, no LCP: its closed-form friction step, composed slip and stuck runs): the
    interface and state of ``LCPCore`` (one friction joint), the speed of the two-beam tasks.
    The scheme is the same; the results equal ``LCPKernelCore``'s to round-off (the order of the
    sums differs), and bit for bit those of ``TwoBeamModel``'s system when the structure is the
    two beams."""

    def __init__(self, model: StructureModel, h: float, n_envs: int, actuator_tau: float = 0.0) -> None:
        if len(model.active) != 1 or len(model.passive) or len(model.locked):
            raise ValueError(f"SingleJointCore takes one active joint and free ones, got kinds "
                             f"{model.params.kinds}")
        self.model = model
        self._core = core = JointCore(one_joint_system(model, model.linear_stiffness, "structure"), h, n_envs,
                                      actuator_tau=actuator_tau)
        self.h, self.n_envs, self.actuator_tau = core.h, core.n_envs, core.actuator_tau
        self.nF = self.nA = 1
        # views of the one-joint core's state, in ``LCPCore``'s shapes (E, 1)
        self.x, self.energy, self.step_count = core.x, core.energy, core.step_count
        self.mu, self.applied, self.stuck = core.mu[:, None], core.applied_force[:, None], core.stuck[:, None]
        self.mu[:] = model.params.mu[int(model.friction[0])]

    def stored_energy(self, x: np.ndarray) -> np.ndarray:
        return self.model.stored_energy(x)

    def reset(self, index: np.ndarray, x0: np.ndarray, G: np.ndarray, amp: np.ndarray, dur: np.ndarray,
              mu: np.ndarray | None = None, stuck: np.ndarray | None = None) -> None:
        """As ``LCPCore.reset``."""
        index = np.atleast_1d(np.asarray(index, dtype=np.int64))
        n = len(index)
        mu = self.mu[index, 0].copy() if mu is None else np.broadcast_to(np.asarray(mu, float), (n, 1))[:, 0]
        self._core.reset(index, x0, G, amp, dur, mu, np.ones(len(index)))
        if stuck is not None:
            self.stuck[index] = stuck

    def advance(self, command: np.ndarray, substeps: int) -> dict[str, np.ndarray]:
        """As ``LCPCore.advance`` (same arguments and results)."""
        command = np.ascontiguousarray(
            np.maximum(np.broadcast_to(np.asarray(command, dtype=float), (self.n_envs, 1)), 0.0)[:, 0])
        substeps = check.positive_int("substeps", substeps)
        out = self._core.advance_into(command, substeps)
        return {
            "integral": out[OUT_INTEGRAL], "work": out[OUT_WORK], "moment": out[OUT_FRICTION][:, None],
            "moment_mean": out[OUT_MOMENT_SUM][:, None] / substeps,
            "stuck_steps": out[OUT_STUCK][:, None].astype(np.int64), "energy": self.energy.copy(),
            "applied": self.applied.copy(),
        }


def structure_core(model: StructureModel, h: float, n_envs: int,
                   actuator_tau: float = 0.0) -> SingleJointCore | LCPKernelCore:
    """The compiled core of a structure: the one-joint specialisation (``SingleJointCore``) when one
    joint is active and the others free, else the box-LCP path (``LCPKernelCore``)."""
    one_joint = len(model.active) == 1 and not len(model.passive) and not len(model.locked)
    return (SingleJointCore if one_joint else LCPKernelCore)(model, h, n_envs, actuator_tau)
