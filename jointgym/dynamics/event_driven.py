"""Event-driven reference solver of a linear structure with friction joints (the two beams, the
SDOF joint, a chain of spans): validation and ``jointgym simulate --exact``.

Every friction joint ``j`` presses with ``N_j = k0_j + k1_j |theta_j| + k2_j |theta_dot_j|`` [N]
(the active law of Eq. 3 with ``k1 = K1 r``, ``k2 = K2 r``, a constant force its ``K0`` case; the
passive joint of Eqs. 6-7 with ``k1 = k1 tan(alpha) r``) and may add the conservative moment
``c_j Sgn(theta_j)`` (``c = r k0 tan(alpha)``). While the sign of every slip rate, and of every
``theta_j`` a law reads, stays the same, the moments are affine in the state, so between events
the motion is linear with a constant input: the stuck joints and the locked ones held
(``A_C = Pr_C A``), each slipping joint's moment ``sigma_j mu_j r N_j + c_j Sgn(theta_j)``
(``sigma_j`` the sign of its slip), the pulse on or off. Each phase is integrated exactly
(``x(t) = e^{A_C t} x0 + int_0^t e^{A_C s} ds v``). Events end a phase:

- a slipping joint's ``theta_dot_j`` reaches 0;
- a ``theta_j`` whose sign its law reads reaches 0;
- a stuck joint's holding moment (equivalent control) reaches ``+-mu_j r N_j``;
- the pulse ends.

They are located on a sample grid (geometric from the phase's start, so that a short phase is
seen, then uniform) and then to round-off by Brent's method on the exact flow. At an event the
joints at rest decide together which stick: the acceleration-level box LCP
``theta_ddot_Z = a - G M_Z``, ``|M_j| <= mu_j r N_j`` (``box_lcp``), whose interior joints stick
and whose joints at a bound slip in the direction of their moment (docs/design.md, "Checks"). A
passive joint whose crossings of ``theta = 0`` accumulate (``mu < tan(alpha)`` with a preload,
Eq. 27) reaches rest at its vertex in finite time: a crossing slower than ``CAPTURE`` of the run's
rate scale is taken as that arrival (``jointgym.dynamics.sticking``).

The works of friction, structural damping and the pulse are integrated on the exact flow
(Gauss-Legendre), so the energy balance ``E(t) - E(0) = W_disturbance - W_friction - W_damping``
can be checked.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass, field

import numpy as np
from scipy.optimize import brentq

from jointgym.dynamics import validation as check
from jointgym.dynamics.fixed_step import _phi_psi, exponential_chunks
from jointgym.dynamics.joints import ActiveLaw, JointLaw, PassiveLaw
from jointgym.dynamics.lcp_step import VERTEX_TOLERANCE, box_lcp
from jointgym.dynamics.model import LinearJointSystem, OneJointStructure
from jointgym.dynamics.structure import StructureModel, constrained_dynamics

#: a slip rate below this fraction of the state's size counts as at rest at the start
REST_TOLERANCE = 1e-12
#: a crossing of a passive vertex slower than this fraction of the run's rate scale is arrival there
CAPTURE = 1e-9
#: an event function must exceed this fraction of its scale before its zero is an event
ARMED = 1e-12
#: the geometric head of a phase's sample grid: ``sample 4^-k`` for k = GEOMETRIC .. 1
GEOMETRIC = 20
#: samples propagated between checks for an event
BLOCK = 256
#: the most samples times state entries of a run (``T / sample * s``): about a minute here
MAX_SAMPLE_WORK = 4 * 10**7
#: the most state entries the event-driven solver takes (8 modes per beam of the two beams)
MAX_STATE = 32
#: a mode decayed to ``e^-DECAYED`` of its start no longer sets the quadrature's pieces
DECAYED = 40.0
#: Gauss-Legendre nodes per piece of the works' quadrature
_NODES, _WEIGHTS = np.polynomial.legendre.leggauss(8)


@dataclass(frozen=True)
class FrictionStructure:
    """What the solver reads: ``x' = A x + B M + G F`` with the joint moments ``M`` (J,),
    ``theta = D1 x`` and ``theta_dot = D2 x`` (J, s), stored energy ``x P x / 2 + sum c_j |theta_j|``
    [J], damping power ``x Q x`` [W]; the friction joints ``friction`` (F,) with their laws
    (``mu_r = mu r`` [m], ``k0`` [N], ``k1`` [N/rad], ``k2`` [N s/rad], ``c`` [N m], module
    docstring), the ``locked`` joints held."""

    A: np.ndarray
    B: np.ndarray
    D1: np.ndarray
    D2: np.ndarray
    P: np.ndarray
    Q: np.ndarray
    friction: np.ndarray
    locked: np.ndarray
    mu_r: np.ndarray
    k0: np.ndarray
    k1: np.ndarray
    k2: np.ndarray
    c: np.ndarray

    def constrained(self, joints: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        return constrained_dynamics(self.A, self.B, self.D2, joints)

    def energy(self, x: np.ndarray) -> np.ndarray:
        theta = x @ self.D1[self.friction].T
        return 0.5 * np.einsum("...i,ij,...j->...", x, self.P, x) + np.abs(theta) @ self.c


def law_terms(law: JointLaw, r: float) -> tuple[float, float, float, float]:
    """``k0, k1, k2, c`` of a joint law (module docstring) with the lever arm ``r`` [m]."""
    if isinstance(law, PassiveLaw):
        return law.k0, law.k1 * law.tan_alpha * r, 0.0, float(law.conservative_moment(1.0, r))
    return law.K0, law.K1 * r, law.K2 * r, 0.0


def joint_structure(model: StructureModel | OneJointStructure,
                    laws: Sequence[ActiveLaw]) -> FrictionStructure:
    """``model`` (a structure of spans, or a one-joint system as one) with ``laws`` on its active
    joints (in joint order) and its own passive laws."""
    p = model.params
    terms = [law_terms(law, p.r) for law in laws] + [law_terms(p.passive[j], p.r) for j in model.passive]
    k0, k1, k2, c = (np.array(column, dtype=float) for column in zip(*terms, strict=True))
    A, B, P = model.matrices
    return FrictionStructure(A, B, model.D1, model.D2, P, model.damping, model.friction, model.locked,
                             np.array(p.mu)[model.friction] * p.r, k0, k1, k2, c)


def one_joint_structure(system: LinearJointSystem, law: JointLaw) -> FrictionStructure:
    """The one friction joint of ``system`` (the law's linear stiffness already in it) with ``law``:
    an active law's, or the passive joint's."""
    if isinstance(law, PassiveLaw):
        return joint_structure(OneJointStructure(system, law), [])
    return joint_structure(OneJointStructure(system), [law])


@dataclass
class Phase:
    """One interval ``[t0, t1]`` of constant configuration: ``x' = A x + v`` from ``x0``; the
    friction joints' friction moments ``friction0 + friction1 x`` [N m] (their conservative
    moments apart), ``stuck`` (friction positions), the pulse on or off."""

    t0: float
    t1: float
    x0: np.ndarray
    A: np.ndarray
    v: np.ndarray
    stuck: tuple[int, ...]
    friction0: np.ndarray
    friction1: np.ndarray
    pulse_on: bool

    def state(self, t: np.ndarray) -> np.ndarray:
        """States at times ``t`` in the phase, (len(t), s)."""
        tau = np.asarray(t, dtype=float) - self.t0
        out = np.empty((len(tau), len(self.x0)))
        for rows in exponential_chunks(np.arange(len(tau)), len(self.x0)):
            Phi, Psi = _phi_psi(self.A, tau[rows])
            out[rows] = np.einsum("kij,j->ki", Phi, self.x0) + np.einsum("kij,j->ki", Psi, self.v)
        return out


@dataclass
class ExactResult:
    """An event-driven run sampled at the times ``t`` [s] (K,): ``x`` (K, s); per friction joint
    (K, F) ``normal_force`` [N], ``friction_moment`` [N m] and ``stuck``; ``energy`` [J] and the
    cumulative works of friction, damping and the disturbance [J] (K,). ``events`` lists
    ``(t, kind, joint)``: ``"stick"``, ``"slip"`` (a stuck joint breaks away), ``"reverse"`` (a rate
    reached 0 and the joint slips back at once), ``"zero"`` (a ``theta`` the law reads crossed 0)
    or ``"pulse"`` (its end, joint -1); ``joint`` the friction-joint position."""

    t: np.ndarray
    x: np.ndarray
    normal_force: np.ndarray
    friction_moment: np.ndarray
    stuck: np.ndarray
    energy: np.ndarray
    work_friction: np.ndarray
    work_damping: np.ndarray
    work_disturbance: np.ndarray
    events: list[tuple]


@dataclass
class ExactRun:
    """The phases of a run and its events (``ExactResult.events``)."""

    structure: FrictionStructure
    GF: np.ndarray
    phases: list[Phase]
    events: list[tuple[float, str, int]] = field(default_factory=list)

    def _which(self, t: np.ndarray) -> np.ndarray:
        starts = np.array([p.t0 for p in self.phases])
        return np.clip(np.searchsorted(starts, t, side="right") - 1, 0, len(self.phases) - 1)

    def states(self, t: np.ndarray) -> np.ndarray:
        """States at the times ``t`` [s] (sorted or not), (len(t), s)."""
        t = np.asarray(t, dtype=float)
        out = np.empty((len(t), len(self.phases[0].x0)))
        which = self._which(t)
        for i in np.unique(which):
            out[which == i] = self.phases[i].state(t[which == i])
        return out

    def _powers(self, phase: Phase, xs: np.ndarray) -> np.ndarray:
        """Friction, damping and disturbance power [W] at the states ``xs`` (..., s) of ``phase``,
        (..., 3)."""
        fs = self.structure
        friction = np.sum((phase.friction0 + xs @ phase.friction1.T) * (xs @ fs.D2[fs.friction].T), axis=-1)
        damping = np.einsum("...i,ij,...j->...", xs, fs.Q, xs)
        pulse = (xs @ (fs.P @ self.GF)) if phase.pulse_on else np.zeros(xs.shape[:-1])
        return np.stack([friction, damping, pulse], axis=-1)

    def _works(self, t: np.ndarray) -> np.ndarray:
        """The cumulative works of friction, damping and the pulse [J] at the sorted times ``t``,
        (K, 3): Gauss-Legendre on the exact flow of each phase between the samples (``_edges``)."""
        times, values, total = [0.0], [np.zeros(3)], np.zeros(3)
        for phase in self.phases:
            a, b = phase.t0, min(phase.t1, t[-1])
            if b <= a:
                continue
            points = np.unique(np.concatenate([[a], t[(t > a) & (t < b)], [b]]))
            lengths = np.diff(points)
            starts = phase.state(points[:-1])
            eig = np.linalg.eigvals(phase.A)
            oscillation, decay = float(np.abs(eig.imag).max()), np.maximum(-eig.real, 0.0)
            # intervals of one length and one set of pieces share their nodes' exponentials
            groups: dict[tuple, tuple[np.ndarray, list[int]]] = {}
            for i, (start, length) in enumerate(zip(points[:-1] - a, lengths, strict=True)):
                edges = _edges(float(length), oscillation, decay[decay * start < DECAYED])
                key = (round(float(length) / float(lengths.max()), 12), *np.round(edges / length, 12))
                groups.setdefault(key, (edges, []))[1].append(i)
            work = np.empty((len(lengths), 3))
            for edges, rows in groups.values():
                work[rows] = self._interval_works(phase, starts[rows], edges)
            times.extend(points[1:])
            values.extend(total + np.cumsum(work, axis=0))
            total = values[-1]
        return np.array(values)[np.searchsorted(np.array(times), t)]

    def _interval_works(self, phase: Phase, starts: np.ndarray, edges: np.ndarray) -> np.ndarray:
        """The works [J] (a, 3) over pieces ``edges`` [s] after each of the states ``starts`` (a, s)
        of ``phase``: one exponential per node, in bounded chunks."""
        half = np.diff(edges) / 2
        offsets = ((edges[:-1] + half)[:, None] + half[:, None] * _NODES).ravel()
        weights = (half[:, None] * _WEIGHTS).ravel()
        work = np.zeros((len(starts), 3))
        for nodes in exponential_chunks(np.arange(len(offsets)), len(phase.x0)):
            Phi, Psi = _phi_psi(phase.A, offsets[nodes])
            for rows in np.array_split(np.arange(len(starts)), max(1, len(starts) * len(nodes) // 4096)):
                xs = np.einsum("dij,aj->adi", Phi, starts[rows]) + Psi @ phase.v
                work[rows] += np.einsum("adw,d->aw", self._powers(phase, xs), weights[nodes])
        return work

    def sample(self, t: np.ndarray) -> ExactResult:
        """Everything at the sorted times ``t`` [s] (``ExactResult``)."""
        fs, t = self.structure, np.asarray(t, dtype=float)
        x = self.states(t)
        F = len(fs.friction)
        which = self._which(t)
        stuck, friction = np.zeros((len(t), F), dtype=bool), np.empty((len(t), F))
        for i in np.unique(which):
            phase, sel = self.phases[i], which == i
            if phase.stuck:
                stuck[np.ix_(sel, list(phase.stuck))] = True
            friction[sel] = phase.friction0 + x[sel] @ phase.friction1.T
        theta, theta_dot = x @ fs.D1[fs.friction].T, np.where(stuck, 0.0, x @ fs.D2[fs.friction].T)
        normal_force = fs.k0 + fs.k1 * np.abs(theta) + fs.k2 * np.abs(theta_dot)
        works = self._works(t)
        return ExactResult(t, x, normal_force, friction, stuck, fs.energy(x), works[:, 0], works[:, 1],
                           works[:, 2], self.events)


def _edges(length: float, oscillation: float, decay: np.ndarray) -> np.ndarray:
    """The pieces [s] of an interval ``length`` long for Gauss-Legendre on a flow whose fastest
    oscillation is ``oscillation`` [rad/s] and whose modes not yet decayed decay at ``decay``
    [1/s]: none longer than ``1 / oscillation``; graded from the interval's start by doubling
    from ``1 / max(decay)`` where a fast decay lives (each piece then spans at most ``2^j`` decay
    times where the mode is down to ``e^-(2^j)``)."""
    fast = float(decay.max(initial=0.0))
    if fast * length <= 2.0:
        n = max(1, int(np.ceil(length * max(oscillation, fast))))
        return np.linspace(0.0, length, n + 1)
    graded = np.concatenate([[0.0], 2.0 ** np.arange(int(np.log2(fast * length)) + 1) / fast, [length]])
    graded = np.unique(graded[graded <= length])
    pieces = [np.linspace(lo, hi, max(1, int(np.ceil((hi - lo) * oscillation))) + 1)[:-1]
              for lo, hi in zip(graded[:-1], graded[1:], strict=True)]
    return np.concatenate([*pieces, [length]])


@dataclass
class _EventFunctions:
    """Event functions of a phase at states (k, s): ``sign theta_dot`` of the slipping joints and
    ``sign theta`` of those that cross a ``theta = 0`` their law reads, then ``bound - hold`` and
    ``bound + hold`` of the stuck ones; an event where one reaches 0 after having been above
    ``armed``: 0, or for a joint the last event has just decided (at rest, released, crossed)
    ``ARMED`` of its scale at the phase's start, since its function starts at zero and must leave
    it by more than round-off first."""

    rate_rows: np.ndarray
    sigma: np.ndarray
    hold_x: np.ndarray
    hold_c: np.ndarray
    bound: np.ndarray
    armed: np.ndarray

    def __call__(self, xs: np.ndarray) -> np.ndarray:
        rate = (xs @ self.rate_rows.T) * self.sigma
        hold = xs @ self.hold_x.T + self.hold_c
        return np.concatenate([rate, self.bound - hold, self.bound + hold], axis=1)

    def at(self, phase: Phase, col: int) -> Callable[[float], float]:
        """Event function ``col`` along the exact flow of ``phase``, as a function of ``t``."""
        return lambda t: float(self(phase.state(np.array([t])))[0, col])


def _first_bracket(phase: Phase, events: _EventFunctions, sample: float, t_end: float):
    """The first sample interval ``(row, t_lo, t_hi)`` of ``phase`` up to ``t_end`` at whose end
    an event function is at or below 0 after having been above it (``row`` its values there), or
    ``None``."""
    span = t_end - phase.t0
    head = sample * 4.0 ** -np.arange(GEOMETRIC, 0, -1)
    times = np.concatenate([[0.0], head[head < span], [min(sample, span)]])
    states = phase.state(phase.t0 + times)
    Phi, Psi = _phi_psi(phase.A, sample)
    step = Psi @ phase.v
    done = 1  # uniform samples taken
    armed = None
    previous = None
    while True:
        values = events(states)
        positive = values > events.armed
        if armed is None:
            armed = np.zeros(values.shape[1], dtype=bool)
        seen = np.logical_or.accumulate(positive, axis=0)
        before = np.vstack([armed, armed | seen[:-1]])
        hits = np.flatnonzero(((values <= 0.0) & before).any(axis=1))
        if len(hits):
            i = int(hits[0])
            t_lo = times[i - 1] if i > 0 else previous
            return (values[i] <= 0.0) & before[i], phase.t0 + t_lo, phase.t0 + times[i]
        armed = armed | seen[-1]
        if times[-1] >= span:
            return None
        n = int(max(1, min(BLOCK, np.ceil(span / sample - done - 1e-9))))
        block, x = np.empty((n, len(step))), states[-1]
        for k in range(n):
            x = Phi @ x + step
            block[k] = x
        block_times = (done + 1 + np.arange(n)) * sample
        if block_times[-1] >= span:  # the last sample at the phase's end, exactly
            block_times[-1] = span
            block[-1] = phase.state(np.array([t_end]))[0]
        done += n
        previous, times, states = times[-1], block_times, block


def simulate_run(
    fs: FrictionStructure,
    T: float,
    x0: np.ndarray | None = None,
    G: np.ndarray | None = None,
    amp: float = 0.0,
    dur: float = 0.0,
    sample: float = 2e-6,
    max_events: int = 20_000,
) -> ExactRun:
    """The exact response of ``fs`` over ``[0, T]`` [s] from ``x0`` (s,) (default rest) with the
    pulse ``amp G`` on ``[0, dur)``.

    A joint at ``theta_j = 0`` (the vertex) has no conservative moment, as in the fixed-step
    solver; at the vertex a passive joint's contour reaction is set-valued: held, it holds up to
    ``c_j`` more.

    :param sample: spacing of the uniform grid events are searched on [s]; an event pair closer
        than that (a rate touching zero and leaving again within it) can be missed
    :param max_events: the most phases before the run is refused (``ValueError``)
    """
    T = check.positive("T", T)
    sample = check.positive("sample", sample)
    s = fs.A.shape[0]
    if s > MAX_STATE:
        raise ValueError(f"the event-driven solver takes at most {MAX_STATE} state entries (16 modes in all: "
                         f"8 per beam of the two beams), got {s}: use the fixed-step solver")
    if T / sample * s > MAX_SAMPLE_WORK:
        raise ValueError(f"an event-driven run of {s} state entries must be at most "
                         f"{MAX_SAMPLE_WORK * sample / s:g} s long (it is searched for events every "
                         f"{sample:g} s), got {T:g} s")
    x = np.zeros(s) if x0 is None else check.finite_array("x0", x0, (s,)).copy()
    GF = np.zeros(s) if G is None else float(amp) * check.finite_array("G", G, (s,))
    friction, nF = fs.friction, len(fs.friction)
    mu_r, k0, k1, k2, c = fs.mu_r, fs.k0, fs.k1, fs.k2, fs.c
    signed = (c != 0.0) | (k1 != 0.0)  # the joints whose law reads the sign of theta
    tracked = np.flatnonzero((k0 > 0.0) | (k1 > 0.0))  # joints that never press never stick
    A, B = fs.A, fs.B
    D1F, D2F = fs.D1[friction], fs.D2[friction]
    A_L, Pr_L, _ = fs.constrained(fs.locked)
    amplitude = max(float(np.abs(x).max()), float(np.abs(GF).max(initial=0.0)) * dur, 1e-300)
    capture = CAPTURE * np.abs(D2F).sum(axis=1) * amplitude  # [rad/s]
    result = ExactRun(fs, GF, [])
    t = 0.0
    stuck: set[int] = set()
    sigma = np.sign(D2F @ x)  # the slip direction of each joint

    def signs(x: np.ndarray) -> np.ndarray:
        """``Sgn(theta_j)``, 0 at the vertex (as ``lcp_step.conservative_moments``)."""
        theta = D1F @ x
        return np.where(np.abs(theta) > VERTEX_TOLERANCE * (np.abs(D1F) @ np.abs(x)), np.sign(theta), 0.0)

    def friction_map(joints: np.ndarray, sign: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """``f0 + F1 x``: the friction moments of the slipping joints ``joints``."""
        f0 = sigma[joints] * mu_r[joints] * k0[joints]
        F1 = ((sigma[joints] * mu_r[joints] * k1[joints] * sign[joints])[:, None] * D1F[joints]
              + (mu_r[joints] * k2[joints])[:, None] * D2F[joints])
        return f0, F1

    def hold(x: np.ndarray, joints: np.ndarray) -> None:
        """Project the rates of the friction joints ``joints`` out of ``x`` (in place)."""
        if len(joints):
            rows = D2F[joints]
            x -= rows.T @ np.linalg.solve(rows @ rows.T, rows @ x)

    at_rest = {int(j) for j in tracked if abs(D2F[j] @ x) <= REST_TOLERANCE * (np.abs(x).max() + 1e-30)}
    forced: dict[int, float] = {}
    fresh = set(at_rest)  # the joints the last event decided: their functions start at zero
    while t < T:
        if len(result.phases) >= max_events:
            raise ValueError(f"the event-driven run took more than {max_events} phases between events by "
                             f"t = {t:.6g} s (a law near a degenerate one sticks and slips without end): "
                             "use the fixed-step solver")
        pulse_on = t < dur
        g = GF if pulse_on else np.zeros(s)
        raw = signs(x)
        for j, value in forced.items():  # a theta that just reached 0 (to the root's precision)
            raw[j] = value
        vertex = signed & (raw == 0.0)
        capacity = mu_r * (k0 + k1 * np.abs(D1F @ x)) + np.where(vertex, np.abs(c), 0.0)
        sign = np.where(vertex, sigma, raw)  # at its vertex a slipping joint leaves the way it slips
        # the joints at rest decide together which of them stick (acceleration-level box LCP)
        Z = np.array(sorted(stuck | at_rest), dtype=np.int64)
        if len(Z):
            others = np.array([j for j in range(nF) if j not in set(Z)], dtype=np.int64)
            f0, F1 = friction_map(others, sign)
            sign_Z = raw[Z]
            B_Z, B_o = Pr_L @ B[:, friction[Z]], Pr_L @ B[:, friction[others]]
            moments = c[others] * sign[others] + f0 + F1 @ x
            accel = A_L @ x + B_o @ moments + B_Z @ (c[Z] * sign_Z) + Pr_L @ g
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
            hold(x, np.array(sorted(stuck), dtype=np.int64))
        S = np.array(sorted(stuck), dtype=np.int64)
        R = np.array([j for j in range(nF) if j not in stuck], dtype=np.int64)
        A_C, Pr, H = fs.constrained(np.concatenate([fs.locked, friction[S]]).astype(np.int64))
        f0, F1 = friction_map(R, sign)
        B_R = B[:, friction[R]]
        u0 = c[R] * sign[R] + f0
        A_phase = A_C + Pr @ B_R @ F1
        v = Pr @ (B_R @ u0 + g)
        rows = slice(len(fs.locked), None)
        hold_x = (H @ (A + B_R @ F1))[rows]
        hold_c = (H @ (B_R @ u0 + g))[rows] - c[S] * raw[S]
        friction0, friction1 = np.zeros(nF), np.zeros((nF, s))
        friction0[R], friction1[R] = f0, F1
        friction0[S], friction1[S] = hold_c, hold_x
        slipping = np.array([j for j in R if j in set(tracked)], dtype=np.int64)
        crossing = np.array([j for j in R if signed[j] and sign[j] != 0.0], dtype=np.int64)
        t_end = min(T, dur) if pulse_on else T
        rate_rows = np.vstack([D2F[slipping], D1F[crossing]])
        rate_signs = np.concatenate([sigma[slipping], sign[crossing]])
        scale = np.concatenate([np.abs(rate_rows) @ np.abs(x), capacity[S], capacity[S]])
        decided = np.isin(np.concatenate([slipping, crossing, S, S]), list(fresh))
        events = _EventFunctions(rate_rows, rate_signs, hold_x, hold_c, capacity[S],
                                 np.where(decided, ARMED * scale, 0.0))
        phase = Phase(t, t_end, x.copy(), A_phase, v, tuple(int(j) for j in S), friction0, friction1,
                      pulse_on)
        at_rest, forced, fresh = set(), {}, set()
        bracket = _first_bracket(phase, events, sample, t_end)
        if bracket is not None:
            hit, t_lo, t_hi = bracket
            roots = []
            for col in np.flatnonzero(hit):
                fn = events.at(phase, int(col))
                if fn(t_lo) <= 0.0:
                    root = t_lo
                elif fn(t_hi) > 0.0:  # at zero to round-off on the grid's states only
                    root = t_hi
                else:
                    root = brentq(fn, t_lo, t_hi, xtol=1e-16, rtol=1e-15)
                roots.append((root, col))
            t_event = min(r for r, _ in roots)
            x = phase.state(np.array([t_event]))[0]
            phase.t1 = t_event
            n_slip, n_cross, n_stuck = len(slipping), len(crossing), len(S)
            for root, col in roots:
                if root > t_event + 1e-15:
                    continue
                if col < n_slip:
                    at_rest.add(int(slipping[col]))
                elif col < n_slip + n_cross:  # theta reached 0: the sign the law reads flips
                    j = int(crossing[col - n_slip])
                    result.events.append((t_event, "zero", j))
                    if c[j] != 0.0 and abs(D2F[j] @ x) <= capture[j]:  # arrival at the vertex
                        x -= D1F[j] * ((D1F[j] @ x) / (D1F[j] @ D1F[j]))
                        hold(x, np.array([j]))
                        at_rest.add(j)
                        forced[j] = 0.0
                    else:
                        forced[j] = sigma[j]  # theta leaves 0 the way the joint slips
                else:  # a holding moment reached its bound: that joint slips its way
                    k = col - n_slip - n_cross
                    j = int(S[k % n_stuck])
                    stuck.discard(j)
                    sigma[j] = 1.0 if k < n_stuck else -1.0
                    fresh.add(j)
                    result.events.append((t_event, "slip", j))
            fresh |= at_rest | set(forced)
            t = t_event
        else:
            x = phase.state(np.array([t_end]))[0]
            t = t_end
            if t == dur and t < T:
                result.events.append((t, "pulse", -1))
        result.phases.append(phase)
    return result


def simulate_structure_exact(
    model: StructureModel,
    normal_force: np.ndarray | Sequence[ActiveLaw],
    T: float,
    x0: np.ndarray | None = None,
    G: np.ndarray | None = None,
    amp: float = 0.0,
    dur: float = 0.0,
    sample: float = 2e-6,
    max_events: int = 20_000,
) -> ExactRun:
    """The exact response of a structure over ``[0, T]`` [s] from ``x0`` (default rest) with the
    pulse ``amp G`` on ``[0, dur)``: its active joints under constant normal forces ``normal_force``
    (nA,) [N] or the laws (nA ``ActiveLaw``), its passive joints under their own laws
    (``simulate_run``'s ``sample`` and ``max_events``)."""
    n_active = len(model.active)
    if any(isinstance(law, JointLaw) for law in normal_force):
        laws = list(normal_force)
        if len(laws) != n_active or not all(isinstance(law, ActiveLaw) for law in laws):
            raise ValueError(f"normal_force must hold one ActiveLaw per active joint ({n_active}), "
                             f"got {laws!r}")
    else:
        force = check.finite_array("normal_force", normal_force, (n_active,))
        if np.any(force < 0.0):
            raise ValueError("normal_force must be >= 0 [N]")
        laws = [ActiveLaw(K0=float(value)) for value in force]
    return simulate_run(joint_structure(model, laws), T, x0, G, amp, dur, sample, max_events)


def simulate_exact(
    system: LinearJointSystem,
    law: JointLaw,
    G: np.ndarray,
    amp: float,
    dur: float,
    x0: np.ndarray,
    t_end: float,
    t_eval: np.ndarray,
    sample: float = 2e-6,
    max_events: int = 20_000,
) -> ExactResult:
    """One run of a one-joint ``system`` (the two beams or the SDOF joint; the law's linear
    stiffness already in it, ``law.linear_stiffness``) with the joint ``law`` and a pulse
    ``amp G`` on ``[0, dur)``, sampled at the sorted times ``t_eval`` [s] in ``[0, t_end]``: the
    ``ExactResult`` with the joint's entries as (K,) arrays and its events as ``(t, kind)``
    (``simulate_run``'s ``sample`` and ``max_events``)."""
    t_end = check.positive("t_end", t_end)
    t_eval = np.asarray(t_eval, dtype=float)
    if (len(t_eval) == 0 or not np.all(np.isfinite(t_eval)) or np.any(np.diff(t_eval) < 0.0)
            or t_eval[0] < 0.0 or t_eval[-1] > t_end):
        raise ValueError(f"t_eval must be sorted times in [0, t_end = {t_end:g}] s")
    run = simulate_run(one_joint_structure(system, law), t_end, x0, G, amp, dur, sample, max_events)
    result = run.sample(t_eval)
    result.normal_force, result.friction_moment = result.normal_force[:, 0], result.friction_moment[:, 0]
    result.stuck = result.stuck[:, 0]
    result.events = [(t, kind) for t, kind, _ in run.events if kind != "pulse"]
    return result
