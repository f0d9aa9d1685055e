"""The structure of every beam task: a beam over ``S`` pinned-pinned spans with a rotational joint
at every interior support (docs/design.md, "Several joints (notes)"). The paper's two beams are
the two-span structure with one active joint (``two_beam_structure``; ``jointgym.dynamics.model``
names its parts as the paper does).

Span ``s`` (``s = 1..S``) has ``n_s`` mass-normalised pinned-pinned modes (Eq. 10 shapes, Eq. 17
frequencies); the state is ``x = [q_1 .. q_S, q_1' .. q_S']`` and

    q'' = -W^2 q - 2 Z W q' + g F(t) - D^T M,        theta_j = d_j . q,

with joint ``j`` (between spans ``j`` and ``j + 1``) coupling ``-phi'_j(L_j)`` on span ``j``'s
modes and ``phi'_{j+1}(0)`` on span ``j + 1``'s (for ``S = 2`` exactly the two-beam ``d`` of
``jointgym.dynamics.model``). Each joint is one of

- ``active``: friction ``|M_j| <= mu_j r N_j`` with ``N_j`` one entry of the command;
- ``passive``: the paper's Eqs. 6-7 (a ``PassiveLaw`` per joint);
- ``locked``: the constraint ``theta_j = 0`` (a continuous beam over that support);
- ``free``: a pin, ``M_j = 0``.

The defaults are the paper's beam (``m = 0.4 kg/m``, ``EI = 20 N m^2``, ``mu = 0.5``,
``r = 0.025 m``, ``zeta = 0``, ``k_r = 0``: the defaults of
``TwoBeamParams``, their one home) over four spans alternating the
paper's ``L1, L2``.
"""

from __future__ import annotations

from dataclasses import dataclass, fields
from functools import cached_property

import numpy as np

from jointgym.dynamics import validation as check
from jointgym.dynamics.joints import PassiveLaw
from jointgym.dynamics.params import K_R_MAX, MAX_MODES, MAX_SPANS, MU_MAX, TWO_BEAM_RANGES, TwoBeamParams

#: the joint kinds of a chain
JOINT_KINDS = ("active", "passive", "locked", "free")
#: the most active plus passive joints: the exact step enumerates up to 2^6 stuck sets
MAX_FRICTION_JOINTS = 6
#: the most modes of a structure in total (its state of ``4 MAX_MODES`` entries is the solver
#: kernel's largest: two beams of ``MAX_MODES`` modes each)
MAX_TOTAL_MODES = 2 * MAX_MODES

_PAPER = {f.name: f.default for f in fields(TwoBeamParams)}
#: the default spans [m]: the paper's two spans, repeated
DEFAULT_SPANS = (_PAPER["L1"], _PAPER["L2"], _PAPER["L1"], _PAPER["L2"])


def _per_span(name: str, value: float | PassiveLaw | tuple, n: int) -> list[tuple[str, float | PassiveLaw]]:
    """A setting given once or per span/joint: ``n`` entries, each with the name an error gives it
    (``name`` for a value given once, ``name[i]`` for entry ``i`` of a sequence)."""
    if isinstance(value, (tuple, list, np.ndarray)):
        if len(value) != n:
            raise ValueError(f"{name} must have {n} entries (one per span or joint), got {len(value)}")
        return [(f"{name}[{i}]", v) for i, v in enumerate(value)]
    return [(name, value)] * n


@dataclass(frozen=True)
class StructureParams:
    """A beam over ``len(L)`` pinned-pinned spans with a friction joint at each interior support.

    :param L: span lengths [m], 2 to ``MAX_SPANS`` spans, each in ``TWO_BEAM_RANGES["L1"]``
    :param m: mass per unit length [kg/m], one number or one per span
    :param EI: bending stiffness [N m^2], one number or one per span
    :param n_modes: modes per span, 1 to ``MAX_MODES``, one number or one per span, at most
        ``MAX_TOTAL_MODES`` in all
    :param kinds: each joint's kind (``JOINT_KINDS``), one per interior support; at most
        ``MAX_FRICTION_JOINTS`` are ``active`` or ``passive``
    :param mu: friction coefficient [-] in ``[0, MU_MAX]``, one number or one per joint
    :param r: lever arm of the friction force [m] (one for all joints)
    :param k_r: rotational spring of every active and passive joint, Eq. 13 [N m/rad]
    :param zeta: modal damping ratio of every mode [-], ``[0, 1)``
    :param passive: the law of each passive joint (Eqs. 6-7), one ``PassiveLaw`` for all or one
        per joint (entries of other kinds are ignored); default the paper's Fig. 9 joint
    """

    L: tuple[float, ...] = DEFAULT_SPANS
    m: float | tuple[float, ...] = _PAPER["m1"]
    EI: float | tuple[float, ...] = _PAPER["EI1"]
    n_modes: int | tuple[int, ...] = 2
    kinds: tuple[str, ...] = ("active", "active", "active")
    mu: float | tuple[float, ...] = _PAPER["mu"]
    r: float = _PAPER["r"]
    k_r: float = _PAPER["k_r"]
    zeta: float = _PAPER["zeta"]
    passive: PassiveLaw | tuple[PassiveLaw, ...] = PassiveLaw(k0=5.0, k1=200_000.0, alpha_deg=10.0)

    def __post_init__(self) -> None:
        put = object.__setattr__
        spans = self.L if isinstance(self.L, (tuple, list, np.ndarray)) else None
        if spans is None or not 2 <= len(spans) <= MAX_SPANS:
            raise ValueError(f"L must be a sequence of 2 to {MAX_SPANS} span lengths [m], got {self.L!r}")
        S = len(spans)
        low, high, unit = TWO_BEAM_RANGES["L1"]
        put(self, "L", tuple(check.positive(f"L[{i}]", v, low, high, unit) for i, v in enumerate(spans)))
        low, high, unit = TWO_BEAM_RANGES["m1"]
        put(self, "m", tuple(check.positive(name, v, low, high, unit)
                             for name, v in _per_span("m", self.m, S)))
        low, high, unit = TWO_BEAM_RANGES["EI1"]
        put(self, "EI", tuple(check.positive(name, v, low, high, unit)
                              for name, v in _per_span("EI", self.EI, S)))
        once = min(MAX_MODES, MAX_TOTAL_MODES // S)  # the most modes of every span, given once
        put(self, "n_modes", tuple(check.positive_int(name, v, once if name == "n_modes" else MAX_MODES)
                                   for name, v in _per_span("n_modes", self.n_modes, S)))
        if sum(self.n_modes) > MAX_TOTAL_MODES:
            raise ValueError(f"n_modes: at most {MAX_TOTAL_MODES} modes in all spans together (the solver "
                             f"kernel's state), got {sum(self.n_modes)} ({self.n_modes!r})")
        if not isinstance(self.kinds, (tuple, list)) or len(self.kinds) != S - 1:
            raise ValueError(f"kinds must have {S - 1} entries (one per interior support), "
                             f"got {self.kinds!r}")
        for i, kind in enumerate(self.kinds):
            if kind not in JOINT_KINDS:
                raise ValueError(f"kinds[{i}] must be one of {', '.join(JOINT_KINDS)}, got {kind!r}")
        put(self, "kinds", tuple(self.kinds))
        n_friction = sum(kind in ("active", "passive") for kind in self.kinds)
        if n_friction > MAX_FRICTION_JOINTS:
            raise ValueError(
                f"kinds: at most {MAX_FRICTION_JOINTS} joints may be active or passive, got {n_friction}"
            )
        put(self, "mu", tuple(check.nonnegative(name, v, MU_MAX)
                              for name, v in _per_span("mu", self.mu, S - 1)))
        low, high, unit = TWO_BEAM_RANGES["r"]
        put(self, "r", check.positive("r", self.r, low, high, unit))
        put(self, "k_r", check.nonnegative("k_r", self.k_r, K_R_MAX, " N m/rad"))
        put(self, "zeta", check.in_range("zeta", self.zeta, 0.0, 1.0, high_open=True))
        laws = _per_span("passive", self.passive, S - 1)
        for name, law in laws:
            if not isinstance(law, PassiveLaw):
                raise ValueError(f"{name} must be a PassiveLaw, got {type(law).__name__}")
        put(self, "passive", tuple(law for _, law in laws))

    @property
    def n_spans(self) -> int:
        return len(self.L)

    @property
    def n_joints(self) -> int:
        return len(self.L) - 1

    def with_(self, **changes: object) -> StructureParams:
        """A copy with some fields changed (validated again)."""
        known = {f.name for f in fields(self)}
        for name in changes:
            if name not in known:
                raise ValueError(f"unknown parameter {name!r}; allowed: {', '.join(sorted(known))}")
        values = {f.name: getattr(self, f.name) for f in fields(self)}
        for name in ("m", "EI", "n_modes", "mu", "passive"):  # uniform settings follow a new span count
            if len(set(values[name])) == 1:
                values[name] = values[name][0]
        values.update(changes)
        return StructureParams(**values)


class StructureModel:
    """The modal model of a ``StructureParams`` structure (module docstring).

    Attributes: ``omega`` (m,) uncoupled frequencies [rad/s] (Eq. 17), ``D`` (J, m) the joint rows
    ``d_j``, ``span_of_mode`` (m,), ``n`` (m,) modes in total, index sets ``active``, ``passive``,
    ``locked``, ``free`` and ``friction`` (active then passive in joint order: the joints whose
    moment is set by friction).
    """

    def __init__(self, params: StructureParams | None = None) -> None:
        self.params = p = params if params is not None else StructureParams()
        omegas, amps, js, slopes0, slopesL, spans = [], [], [], [], [], []
        for s, (L, m, EI, n) in enumerate(zip(p.L, p.m, p.EI, p.n_modes, strict=True)):
            j = np.arange(1, n + 1, dtype=float)
            amp = np.sqrt(2.0 / (m * L))
            omegas.append(j**2 * np.pi**2 * np.sqrt(EI / (m * L**4)))
            amps.append(amp)
            js.append(j)
            slopes0.append(amp * (j * np.pi / L))
            slopesL.append(amp * (j * np.pi / L) * np.cos(j * np.pi))
            spans.append(np.full(n, s))
        self.omega = np.concatenate(omegas)
        self._amps, self._js = amps, js
        self.span_of_mode = np.concatenate(spans)
        self.n = len(self.omega)
        self.offsets = np.concatenate([[0], np.cumsum(p.n_modes)])
        J = p.n_joints
        self.D = np.zeros((J, self.n))
        for j in range(J):
            self.D[j, self.offsets[j] : self.offsets[j + 1]] = -slopesL[j]
            self.D[j, self.offsets[j + 1] : self.offsets[j + 2]] = slopes0[j + 1]
        kinds = np.array(p.kinds)
        self.active = np.flatnonzero(kinds == "active")
        self.passive = np.flatnonzero(kinds == "passive")
        self.locked = np.flatnonzero(kinds == "locked")
        self.free = np.flatnonzero(kinds == "free")
        self.friction = np.concatenate([self.active, self.passive])

    @property
    def size(self) -> int:
        """State size ``2 m``."""
        return 2 * self.n

    def shapes(self, span: int, x: float | np.ndarray) -> np.ndarray:
        """Mode shapes of span ``span`` (0-based) at ``x`` [m] from its left support (Eq. 10),
        shape (..., n_span) [1/sqrt(kg)]."""
        x = np.asarray(x, dtype=float)[..., None]
        return self._amps[span] * np.sin(self._js[span] * np.pi * x / self.params.L[span])

    def point_row(self, span: int, fraction: float) -> np.ndarray:
        """``c`` with ``w_span(fraction L_span) = c . q``, shape (m,)."""
        row = np.zeros(self.n)
        row[self.offsets[span] : self.offsets[span + 1]] = self.shapes(span, fraction * self.params.L[span])
        return row

    def force_vector(self, span: np.ndarray | int, fraction: np.ndarray | float) -> np.ndarray:
        """``G`` for unit forces on spans ``span`` (1-based, as the pulses name beams) at
        ``fraction`` of their length, shape (..., 2 m)."""
        span = np.atleast_1d(np.asarray(span))
        fraction = np.broadcast_to(np.asarray(fraction, dtype=float), span.shape)
        S = self.params.n_spans
        if not np.all((span >= 1) & (span <= S)):
            raise ValueError(f"span must be in [1, {S}], got {span!r}")
        if not np.all(np.isfinite(fraction)) or np.any((fraction < 0) | (fraction > 1)):
            raise ValueError(f"x (fraction of the span) must be in [0, 1], got {fraction!r}")
        G = np.zeros((len(span), 2 * self.n))
        for i, (s, f) in enumerate(zip(span, fraction, strict=True)):
            G[i, self.n :] = self.point_row(int(s) - 1, float(f))
        return G

    @cached_property
    def linear_stiffness(self) -> np.ndarray:
        """Rotational stiffness of each joint in the linear model [N m/rad], (J,): ``k_r`` at the
        active and passive joints plus ``r^2 k1 tan^2(alpha)`` (Eq. 8) at the passive ones."""
        p = self.params
        k = np.zeros(p.n_joints)
        k[self.friction] = p.k_r
        for j in self.passive:
            k[j] += p.passive[j].linear_stiffness(p.r)
        return k

    @cached_property
    def conservative_gain(self) -> np.ndarray:
        """``c_j`` of each friction joint's moment ``c_j Sgn(theta_j)`` (Eq. 6, ``r k0 tan alpha``)
        [N m], (F,) in ``friction`` order (0 at active joints)."""
        p = self.params
        return np.array([float(p.passive[j].conservative_moment(1.0, p.r)) if p.kinds[j] == "passive"
                         else 0.0 for j in self.friction])

    def state_space(self, stiffness: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """``A`` (s, s), ``B`` (s, J) (moment inputs, ``-D^T`` on the velocities), the energy matrix
        ``P`` (s, s) and the damping power matrix ``Q`` (s, s) (structural dissipation ``x^T Q x``
        [W]) of ``x' = A x + B M + G F`` (Eq. 20 for several joints) with the joints' linear
        rotational stiffness ``stiffness`` (J,) [N m/rad]."""
        p = self.params
        m = self.n
        W = np.diag(self.omega)
        K = W @ W
        for j, k in enumerate(stiffness):
            if k:
                K = K + k * np.outer(self.D[j], self.D[j])
        Cd = 2.0 * p.zeta * W
        zeros = np.zeros((m, m))
        A = np.block([[zeros, np.eye(m)], [-K, -Cd]])
        B = np.concatenate([np.zeros((m, p.n_joints)), -self.D.T])
        P = np.block([[K, zeros], [zeros, np.eye(m)]])
        Q = np.block([[zeros, zeros], [zeros, Cd]])
        return A, B, P, Q

    @cached_property
    def _linear(self) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        return self.state_space(self.linear_stiffness)

    @property
    def matrices(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """``A``, ``B`` and ``P`` of ``state_space`` with the joints' ``linear_stiffness``."""
        return self._linear[:3]

    @property
    def damping(self) -> np.ndarray:
        """``Q`` of ``state_space`` (the structural dissipation ``x^T Q x`` [W]), (s, s)."""
        return self._linear[3]

    @property
    def D1(self) -> np.ndarray:
        """``theta = D1 x`` [rad], (J, s)."""
        return np.concatenate([self.D, np.zeros_like(self.D)], axis=1)

    @property
    def D2(self) -> np.ndarray:
        """``theta_dot = D2 x`` [rad/s], (J, s)."""
        return np.concatenate([np.zeros_like(self.D), self.D], axis=1)

    def stored_energy(self, x: np.ndarray) -> np.ndarray:
        """Kinetic + strain + joint springs + passive-joint potentials ``c_j |theta_j|`` [J], (...)."""
        _, _, P = self.matrices
        energy = 0.5 * np.einsum("...i,ij,...j->...", x, P, x)
        c = self.conservative_gain
        if np.any(c):
            energy = energy + np.abs(x @ self.D1[self.friction].T) @ c
        return energy

    def constrained(self, joints: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """The dynamics with the joints ``joints`` (indices) held at ``theta_dot = 0`` (Eq. 31 for
        several joints): ``A_C = Pr A``, the projector ``Pr = I - B_C (D2_C B_C)^-1 D2_C`` that
        applies to every input, and ``H = -(D2_C B_C)^-1 D2_C``, the map from ``x'`` without the
        constraint moments to the constraint moments [N m]."""
        A, B, _ = self.matrices
        return constrained_dynamics(A, B, self.D2, joints)


def constrained_dynamics(A: np.ndarray, B: np.ndarray, D2: np.ndarray,
                         joints: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """``StructureModel.constrained`` of any ``x' = A x + B M`` with ``theta_dot = D2 x``."""
    s = A.shape[0]
    if len(joints) == 0:
        return A, np.eye(s), np.zeros((0, s))
    D2c = D2[joints]
    Bc = B[:, joints]
    H = -np.linalg.solve(D2c @ Bc, D2c)
    Pr = np.eye(s) + Bc @ H
    return Pr @ A, Pr, H


def two_beam_structure(params: TwoBeamParams | None = None) -> StructureParams:
    """The paper's two beams (Fig. 3) as a structure: spans ``L1, L2`` joined by one active joint."""
    p = params if params is not None else TwoBeamParams()
    return StructureParams(L=(p.L1, p.L2), m=(p.m1, p.m2), EI=(p.EI1, p.EI2), n_modes=p.n_modes,
                           kinds=("active",), mu=p.mu, r=p.r, k_r=p.k_r, zeta=p.zeta)
