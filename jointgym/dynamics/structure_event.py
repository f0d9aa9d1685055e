"""Event-driven reference for a structure with several friction joints under constant normal forces.

Between events the motion is linear with a constant input: the stuck joints ``S`` and the locked
ones held (``A_C = Pr_C A``), each slipping joint ``j`` with the moment ``sigma_j mu_j r N_j``
(``sigma_j`` the sign of its slip), the pulse on or off. Each phase is integrated exactly
(``x(t) = e^{A_C t} x0 + int_0^t e^{A_C s} ds v``). Events end a phase:

- a slipping joint's ``theta_dot_j`` reaches 0;
- a stuck joint's holding moment (equivalent control) reaches ``+-mu_j r N_j``;
- the pulse ends.

They are located on a fine sample grid and then to round-off by Brent's method on the exact
flow. At an event, the joints that are at rest (the stuck ones and the one whose rate reached 0)
decide together which stick: the acceleration-level box LCP ``theta_ddot_Z = a - G M_Z``,
``|M_j| <= mu_j r N_j`` (``box_lcp``), whose interior joints
stick and whose joints at a bound slip in the direction of their moment (docs/design.md, "Checks").

Passive joints (Eqs. 6-7) are covered: between crossings of ``theta_j = 0`` their moment is affine
in the state, so every phase stays linear and exact.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np
from scipy.optimize import brentq

from jointgym.dynamics import validation as check
from jointgym.dynamics.fixed_step import _phi_psi
from jointgym.dynamics.lcp_step import VERTEX_TOLERANCE, box_lcp
from jointgym.dynamics.structure import StructureModel

#: a slip rate below this fraction of the state's rate scale counts as at rest at an event
REST_TOLERANCE = 1e-12


@dataclass
class Phase:
    """One interval ``[t0, t1]`` of constant configuration: ``x' = A x + v`` from ``x0``."""

    t0: float
    t1: float
    x0: np.ndarray
    A: np.ndarray
    v: np.ndarray
    stuck: tuple[int, ...]

    def state(self, t: np.ndarray) -> np.ndarray:
        """States at times ``t`` in the phase, (len(t), s)."""
        Phi, Psi = _phi_psi(self.A, np.asarray(t, dtype=float) - self.t0)
        return np.einsum("kij,j->ki", Phi, self.x0) + np.einsum("kij,j->ki", Psi, self.v)


@dataclass
class ExactStructure:
    """The phases of a run and its events ``(t, kind, joint)``: ``kind`` ``"stick"`` (a joint's rate
    reached 0 and it stays), ``"slip"`` (a stuck joint breaks away), ``"reverse"`` (a rate reached 0
    and the joint slips back at once) or ``"pulse"`` (its end); ``joint`` the friction-joint position
    (-1 for the pulse)."""

    phases: list[Phase]
    events: list[tuple[float, str, int]] = field(default_factory=list)

    def states(self, t: np.ndarray) -> np.ndarray:
        """States at the times ``t`` [s] (sorted or not), (len(t), s)."""
        t = np.asarray(t, dtype=float)
        out = np.empty((len(t), len(self.phases[0].x0)))
        starts = np.array([p.t0 for p in self.phases])
        which = np.clip(np.searchsorted(starts, t, side="right") - 1, 0, len(self.phases) - 1)
        for i in np.unique(which):
            sel = which == i
            out[sel] = self.phases[i].state(t[sel])
        return out


@dataclass
class _EventFunctions:
    """Event functions of a phase at states (k, s): ``sigma theta_dot`` of the slipping joints,
    then ``bound - hold`` and ``bound + hold`` of the stuck ones; an event where one reaches 0."""

    rate_rows: np.ndarray
    sigma: np.ndarray
    hold_x: np.ndarray
    hold_c: np.ndarray
    bound: np.ndarray

    def __call__(self, xs: np.ndarray) -> np.ndarray:
        rate = (xs @ self.rate_rows.T) * self.sigma
        hold = xs @ self.hold_x.T + self.hold_c
        return np.concatenate([rate, self.bound - hold, self.bound + hold], axis=1)

    def at(self, phase: Phase, col: int) -> Callable[[float], float]:
        """Event function ``col`` along the exact flow of ``phase``, as a function of ``t``."""
        return lambda t: float(self(phase.state(np.array([t])))[0, col])


def simulate_structure_exact(
    model: StructureModel,
    normal_force: np.ndarray,
    T: float,
    x0: np.ndarray | None = None,
    G: np.ndarray | None = None,
    amp: float = 0.0,
    dur: float = 0.0,
    sample: float = 2e-6,
) -> ExactStructure:
    """The exact response over ``[0, T]`` [s] with constant normal forces ``normal_force`` (nA,) [N]
    on the active joints, from ``x0`` (s,) (default rest), with the pulse ``amp G`` on ``[0, dur)``.

    Passive joints (Eqs. 6-7): while one slips with ``Sgn(theta_j) = s_j`` fixed, its moment
    ``c_j s_j + sigma_j mu_j r (k0_j + k1_j tan(alpha_j) r s_j theta_j)`` is affine in the state, so a
    phase stays linear; ``theta_j`` reaching 0 ends the phase (event ``"zero"``). A joint at
    ``theta_j = 0`` (the vertex) has no conservative moment, as in the fixed-step solver.

    :param sample: spacing of the grid events are searched on [s]; an event pair closer than that
        (a rate touching zero and leaving again within it) can be missed
    """
    T = check.positive("T", T)
    s = model.size
    x = np.zeros(s) if x0 is None else check.finite_array("x0", x0, (s,)).copy()
    GF = np.zeros(s) if G is None else float(amp) * check.finite_array("G", G, (s,))
    force = check.finite_array("normal_force", normal_force, (len(model.active),))
    if np.any(force < 0.0):
        raise ValueError("normal_force must be >= 0 [N]")
    p = model.params
    nF = len(model.friction)
    mu_r = np.array(p.mu)[model.friction] * p.r
    passive = np.isin(model.friction, model.passive)
    # normal force of each friction joint: N = k0 + k1t |theta| (active: k0 the force, k1t = 0)
    k0, k1t = np.zeros(nF), np.zeros(nF)
    k0[: len(model.active)] = force
    for pos in np.flatnonzero(passive):
        law = p.passive[model.friction[pos]]
        k0[pos], k1t[pos] = law.k0, law.k1 * law.tan_alpha * p.r
    c = model.conservative_gain
    tracked = np.flatnonzero((k0 > 0.0) | (k1t > 0.0))  # joints that never press never stick
    A, B, _ = model.matrices
    D1F, D2F = model.D1[model.friction], model.D2[model.friction]
    A_L, Pr_L, _ = model.constrained(model.locked)
    result = ExactStructure([])
    t = 0.0
    stuck: set[int] = set()
    sigma = np.sign(D2F @ x)  # the slip direction of each joint

    def signs(x: np.ndarray) -> np.ndarray:
        """``Sgn(theta_j)``, 0 at the vertex (as ``lcp_step.conservative_moments``)."""
        theta = D1F @ x
        return np.where(np.abs(theta) > VERTEX_TOLERANCE * (np.abs(D1F) @ np.abs(x)), np.sign(theta), 0.0)

    def moment_map(joints: np.ndarray, sign: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """``u = u0 + U1 x`` of slipping joints ``joints`` (their moments, conservative included)."""
        u0 = c[joints] * sign[joints] + sigma[joints] * mu_r[joints] * k0[joints]
        U1 = (sigma[joints] * mu_r[joints] * k1t[joints] * sign[joints])[:, None] * D1F[joints]
        return u0, U1

    at_rest = set(int(j) for j in tracked if abs(D2F[j] @ x) <= REST_TOLERANCE * (np.abs(x).max() + 1e-30))
    forced: dict[int, float] = {}
    while t < T:
        pulse_on = t < dur
        g = GF if pulse_on else np.zeros(s)
        raw = signs(x)
        for j, value in forced.items():  # a theta that just reached 0 (to the root's precision)
            raw[j] = value
        # at its vertex a passive joint's contour reaction is set-valued: held, it holds up to c_j
        # more (and its conservative moment is part of that reaction); slipping, it leaves the vertex
        # the way it slips
        vertex = passive & (raw == 0.0)
        capacity = mu_r * (k0 + k1t * np.abs(D1F @ x)) + np.where(vertex, c, 0.0)
        sign = np.where(vertex, sigma, raw)
        # the joints at rest decide together which of them stick (acceleration-level box LCP)
        Z = np.array(sorted(stuck | at_rest), dtype=np.int64)
        if len(Z):
            others = np.array([j for j in range(nF) if j not in set(Z)], dtype=np.int64)
            u0, U1 = moment_map(others, sign)
            sign_Z = raw[Z]
            B_Z, B_o = Pr_L @ B[:, model.friction[Z]], Pr_L @ B[:, model.friction[others]]
            accel = A_L @ x + B_o @ (u0 + U1 @ x) + B_Z @ (c[Z] * sign_Z) + Pr_L @ g
            a = D2F[Z] @ accel
            G_acc = -(D2F[Z] @ B_Z)
            M, interior = box_lcp(G_acc, a[None], capacity[Z][None])
            was_stuck = stuck
            stuck = {int(j) for j, inside in zip(Z, interior[0], strict=True) if inside and capacity[j] > 0.0}
            residual = a - G_acc @ M[0]  # theta_ddot of the joints that slip: the way they go
            for j, m, going in zip(Z, M[0], residual, strict=True):
                if m == 0.0:  # no friction to tell (no bound): the acceleration does
                    m = going
                if int(j) in stuck and int(j) not in was_stuck:
                    result.events.append((t, "stick", int(j)))
                elif int(j) not in stuck:  # a breakaway, or a reversal of a joint whose rate reached 0
                    reverses = int(j) not in was_stuck and sigma[j] != 0.0 and np.sign(m) != sigma[j]
                    sigma[j] = np.sign(m)
                    result.events.append((t, "reverse" if reverses else "slip", int(j)))
            sign = np.where(vertex, sigma, raw)
        S = np.array(sorted(stuck), dtype=np.int64)
        R = np.array([j for j in range(nF) if j not in stuck], dtype=np.int64)
        joints = np.concatenate([model.locked, model.friction[S]]).astype(np.int64)
        A_C, Pr, H = model.constrained(joints)
        u0, U1 = moment_map(R, sign)
        B_R = B[:, model.friction[R]]
        A_phase = A_C + Pr @ B_R @ U1
        v = Pr @ (B_R @ u0 + g)
        rows = slice(len(model.locked), None)
        hold_x = (H @ (A + B_R @ U1))[rows]
        hold_c = (H @ (B_R @ u0 + g))[rows] - c[S] * raw[S]
        slipping = np.array([j for j in R if j in set(tracked)], dtype=np.int64)
        crossing = np.array([j for j in R if passive[j] and sign[j] != 0.0], dtype=np.int64)
        t_end = min(T, dur) if pulse_on else T
        rate_rows = np.vstack([D2F[slipping], D1F[crossing]])
        rate_signs = np.concatenate([sigma[slipping], sign[crossing]])
        events = _EventFunctions(rate_rows, rate_signs, hold_x, hold_c, capacity[S])
        Phi_d, Psi_d = _phi_psi(A_phase, sample)
        step_v = Psi_d @ v
        n_samples = int(np.ceil((t_end - t) / sample))
        xs = np.empty((n_samples + 1, s))
        xs[0] = x
        for i in range(n_samples):
            xs[i + 1] = Phi_d @ xs[i] + step_v
        values = events(xs)
        armed = np.maximum.accumulate(values > 0.0, axis=0)  # a rate must have left zero first
        hits = (values <= 0.0) & np.vstack([np.zeros((1, values.shape[1]), dtype=bool), armed[:-1]])
        hit_rows = np.flatnonzero(hits.any(axis=1))
        phase = Phase(t, t_end, x.copy(), A_phase, v, tuple(int(j) for j in S))
        at_rest, forced = set(), {}
        if len(hit_rows) and t + hit_rows[0] * sample <= t_end + sample:
            i = int(hit_rows[0])
            t_lo, t_hi = t + (i - 1) * sample, min(t + i * sample, t_end)
            roots = []
            for col in np.flatnonzero(hits[i]):
                fn = events.at(phase, int(col))
                root = brentq(fn, t_lo, t_hi, xtol=1e-16, rtol=1e-15) if fn(t_lo) > 0.0 else t_lo
                roots.append((root, col))
            t_event = min(r for r, _ in roots)
            x = phase.state(np.array([t_event]))[0]
            phase.t1 = t_event
            n_slip, n_cross, n_stuck = len(slipping), len(crossing), len(S)
            for root, col in roots:
                if root <= t_event + 1e-15:
                    if col < n_slip:
                        at_rest.add(int(slipping[col]))
                    elif col < n_slip + n_cross:  # theta reached 0: the passive moment flips
                        j = int(crossing[col - n_slip])
                        forced[j] = sigma[j]  # theta leaves 0 the way the joint slips
                        result.events.append((t_event, "zero", j))
                    else:  # a holding moment reached its bound: that joint slips its way
                        k = col - n_slip - n_cross
                        j = int(S[k % n_stuck])
                        stuck.discard(j)
                        sigma[j] = 1.0 if k < n_stuck else -1.0
                        result.events.append((t_event, "slip", j))
            t = t_event
        else:
            x = phase.state(np.array([t_end]))[0]
            t = t_end
            if t == dur and t < T:
                result.events.append((t, "pulse", -1))
        result.phases.append(phase)
    return result
