"""Linear models with one friction joint: the paper's modal two-beam model (the two-span case of
``jointgym.dynamics.structure``) and the SDOF joint.

Both are written as ``x' = A x + B u + G F(t)`` (Eq. 20) with ``theta = D1 x`` and
``theta_dot = D2 x`` (Eq. 23), ``u`` the joint moment that is not linear (friction plus the
passive joint's ``Sgn(theta)`` term) and ``F`` the amplitude of a disturbance force acting at a
fixed point. The stored energy is ``x^T P x / 2`` plus the joint law's nonlinear potential.

Two-beam model (Eqs. 9-17): state ``x = [a_1..a_n, b_1..b_n, a_1'..a_n', b_1'..b_n']`` (Eq. 18),

    q'' = -W^2 q - 2 Z W q' + g F(t) - d M,     theta = d . q,
    d = [-phi_i'(L1) ..., psi_i'(0) ...]        (Eqs. 11, 12, 14 with the errata of docs/design.md)

with ``phi_i, psi_i`` the mass-normalised pinned-pinned mode shapes (Eq. 10) and
``omega_ij = j^2 pi^2 sqrt(EI_i / (m_i L_i^4))`` (Eq. 17).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from jointgym.dynamics import validation as check
from jointgym.dynamics.joints import PassiveLaw
from jointgym.dynamics.params import SDOFParams, TwoBeamParams
from jointgym.dynamics.structure import StructureModel, constrained_dynamics, two_beam_structure


@dataclass(frozen=True)
class LinearJointSystem:
    """A linear structure with one scalar joint moment input.

    :param A: state matrix including every linear joint stiffness, shape (s, s) [1/s, 1/s^2]
    :param B: input vector of the nonlinear joint moment, shape (s,)
    :param D1: ``theta = D1 . x`` [rad], shape (s,)
    :param D2: ``theta_dot = D2 . x`` [rad/s], shape (s,)
    :param P: energy matrix, stored linear energy ``x^T P x / 2`` [J], shape (s, s)
    :param Q: damping power matrix, structural dissipation rate ``x^T Q x`` [W], shape (s, s)
    :param r: friction lever arm [m] (1 for the SDOF joint)
    :param mu: friction coefficient [-]
    :param kind: ``"two-beam"`` or ``"sdof"``
    """

    A: np.ndarray
    B: np.ndarray
    D1: np.ndarray
    D2: np.ndarray
    P: np.ndarray
    Q: np.ndarray
    r: float
    mu: float
    kind: str

    @property
    def size(self) -> int:
        return self.A.shape[0]

    @property
    def slip_gain(self) -> float:
        """``D2 B``: how fast a joint moment changes ``theta_dot`` [rad/s^2 per N m], < 0."""
        return float(self.D2 @ self.B)

    @property
    def locked_matrix(self) -> np.ndarray:
        """``A - B (D2 B)^-1 D2 A``: the dynamics while the joint sticks (Eq. 31)."""
        return self.A - np.outer(self.B, self.D2 @ self.A) / self.slip_gain

    def locked_forcing(self, G: np.ndarray) -> np.ndarray:
        """``G - B (D2 B)^-1 D2 G`` for one or a batch of forcing vectors (Eq. 31)."""
        G = np.asarray(G, dtype=float)
        return G - np.multiply.outer(G @ self.D2, self.B) / self.slip_gain

    def holding_moment(self, x: np.ndarray, Gf: np.ndarray | float = 0.0) -> np.ndarray:
        """Nonlinear joint moment that keeps ``theta_ddot = 0`` (equivalent control, Eq. 31) [N m].

        :param x: states, shape (..., s)
        :param Gf: the disturbance term ``G F`` at that instant, shape (..., s) or 0
        """
        accel = x @ (self.D2 @ self.A)
        if not np.isscalar(Gf) or Gf != 0.0:
            accel = accel + np.asarray(Gf) @ self.D2
        return -accel / self.slip_gain

    def linear_energy(self, x: np.ndarray) -> np.ndarray:
        """Kinetic + strain + linear joint spring energy [J], shape (...)."""
        return 0.5 * np.einsum("...i,ij,...j->...", x, self.P, x)

    def damping_power(self, x: np.ndarray) -> np.ndarray:
        """Power dissipated by structural damping [W]."""
        return np.einsum("...i,ij,...j->...", x, self.Q, x)


class TwoBeamModel:
    """The paper's modal two-beam model (Eqs. 9-23) for ``params.n_modes`` modes per beam: the
    two-span ``StructureModel`` (``structure``) with the paper's names for its parts."""

    def __init__(self, params: TwoBeamParams | None = None) -> None:
        self.params = params if params is not None else TwoBeamParams()
        self.structure = StructureModel(two_beam_structure(self.params))
        n = self.n = self.params.n_modes
        self.omega1, self.omega2 = self.structure.omega[:n], self.structure.omega[n:]
        self.d = self.structure.D[0]

    @property
    def omega(self) -> np.ndarray:
        """Uncoupled natural frequencies ``[omega_11..omega_1n, omega_21..omega_2n]`` [rad/s]."""
        return np.concatenate([self.omega1, self.omega2])

    def phi(self, x1: float | np.ndarray) -> np.ndarray:
        """Mode shapes of beam 1 at ``x1`` [m] (Eq. 10a), shape (..., n) [1/sqrt(kg)]."""
        return self.structure.shapes(0, x1)

    def psi(self, x2: float | np.ndarray) -> np.ndarray:
        """Mode shapes of beam 2 at ``x2`` [m] (Eq. 10b), shape (..., n) [1/sqrt(kg)]."""
        return self.structure.shapes(1, x2)

    def force_vector(self, beam: int | np.ndarray, fraction: float | np.ndarray) -> np.ndarray:
        """``G`` for a unit force on ``beam`` (1 or 2) at ``fraction`` of its span, shape (..., 4n).

        Accepts arrays of beams and fractions for a batch of disturbances.
        """
        beam = np.asarray(beam)
        fraction = np.asarray(fraction, dtype=float)
        if not np.all((beam == 1) | (beam == 2)):
            raise ValueError(f"beam must be 1 or 2, got {beam!r}")
        if not np.all(np.isfinite(fraction)) or np.any((fraction < 0) | (fraction > 1)):
            raise ValueError(f"x (fraction of the span) must be in [0, 1], got {fraction!r}")
        on1 = (beam == 1)[..., None]
        shapes1 = self.phi(fraction * self.params.L1)
        shapes2 = self.psi(fraction * self.params.L2)
        g = np.concatenate([np.where(on1, shapes1, 0.0), np.where(on1, 0.0, shapes2)], axis=-1)
        return np.concatenate([np.zeros_like(g), g], axis=-1)

    def output_matrix(self) -> np.ndarray:
        """``C`` of Eq. 22: rows give ``y1 = w1(0.25 L1)`` and ``y2 = w2(0.75 L2)`` [m]."""
        n = self.n
        C = np.zeros((2, 4 * n))
        C[0, :n] = self.phi(0.25 * self.params.L1)
        C[1, n : 2 * n] = self.psi(0.75 * self.params.L2)
        return C

    def deflection(self, x: np.ndarray, beam: int, positions: np.ndarray) -> np.ndarray:
        """Deflection ``w_beam`` [m] at ``positions`` [m] for states ``x`` (Eq. 9)."""
        n = self.n
        if beam == 1:
            return x[..., :n] @ self.phi(positions).T
        return x[..., n : 2 * n] @ self.psi(positions).T

    def system(self, joint_stiffness: float = 0.0) -> LinearJointSystem:
        """The state-space model (Eq. 20) with the rotational stiffness ``k_r + joint_stiffness``.

        :param joint_stiffness: linear stiffness added by the joint law [N m/rad]
        """
        p = self.params
        k_lin = p.k_r + check.nonnegative("joint_stiffness", joint_stiffness)
        return one_joint_system(self.structure, np.array([k_lin]), "two-beam")


def one_joint_system(structure: StructureModel, stiffness: np.ndarray, kind: str) -> LinearJointSystem:
    """A structure whose one friction joint moves (the others free pins, none locked) as a
    ``LinearJointSystem`` of that joint's moment, with the joints' linear rotational stiffness
    ``stiffness`` (J,) [N m/rad]."""
    if len(structure.friction) != 1 or len(structure.locked):
        raise ValueError(f"one_joint_system: the structure's joints are {structure.params.kinds}; it takes "
                         "one active or passive joint, the others free")
    j = int(structure.friction[0])
    A, B, P, Q = structure.state_space(stiffness)
    p = structure.params
    return LinearJointSystem(A, np.ascontiguousarray(B[:, j]), structure.D1[j], structure.D2[j], P, Q,
                             p.r, p.mu[j], kind)


@dataclass(frozen=True)
class OneJointParams:
    """The joint settings of a ``OneJointStructure``, under the names ``StructureParams`` gives them."""

    kinds: tuple[str]
    mu: tuple[float]
    passive: tuple[PassiveLaw | None]
    r: float


class OneJointStructure:
    """A ``LinearJointSystem`` (the two beams, the SDOF joint) as the structure the several-joint
    solver reads (``jointgym.dynamics.lcp_step.LCPCore``, the one numpy reference of the
    fixed-step scheme): its one friction joint active, or passive with the law ``passive`` (whose
    linear stiffness ``system`` already holds)."""

    def __init__(self, system: LinearJointSystem, passive: PassiveLaw | None = None) -> None:
        self.system = system
        kind = "active" if passive is None else "passive"
        self.params = OneJointParams((kind,), (system.mu,), (passive,), system.r)
        one, none = np.array([0]), np.array([], dtype=np.int64)
        self.friction, self.locked = one, none
        self.active, self.passive = (one, none) if passive is None else (none, one)
        self.D1, self.D2 = system.D1[None], system.D2[None]
        self.matrices = (system.A, system.B[:, None], system.P)
        self.damping = system.Q
        self.size = system.size
        gain = 0.0 if passive is None else float(passive.conservative_moment(1.0, system.r))
        self.conservative_gain = np.array([gain])

    def stored_energy(self, x: np.ndarray) -> np.ndarray:
        """Kinetic + strain + joint spring + passive-joint potential ``c |theta|`` [J], (...)."""
        return self.system.linear_energy(x) + np.abs(x @ self.system.D1) * self.conservative_gain[0]

    def constrained(self, joints: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """As ``StructureModel.constrained``."""
        A, B, _ = self.matrices
        return constrained_dynamics(A, B, self.D2, joints)


def sdof_system(params: SDOFParams | None = None, joint_stiffness: float = 0.0) -> LinearJointSystem:
    """The SDOF joint of Eq. 1 as a ``LinearJointSystem``, state ``[x, x_dot]``, ``r = 1``.

    :param joint_stiffness: stiffness added by the joint law (passive: ``k1 tan^2 alpha``) [N/m]
    """
    p = params if params is not None else SDOFParams()
    k = p.k + check.nonnegative("joint_stiffness", joint_stiffness)
    A = np.array([[0.0, 1.0], [-k / p.m, -p.c / p.m]])
    B = np.array([0.0, -1.0 / p.m])
    P = np.diag([k, p.m])
    Q = np.diag([0.0, p.c])
    return LinearJointSystem(A, B, np.array([1.0, 0.0]), np.array([0.0, 1.0]), P, Q, 1.0, p.mu, "sdof")


def sdof_force_vector(params: SDOFParams | None = None) -> np.ndarray:
    """``G`` of a unit force on the SDOF mass."""
    p = params if params is not None else SDOFParams()
    return np.array([0.0, 1.0 / p.m])
