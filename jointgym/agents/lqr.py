"""Clipped-optimal semi-active control: an LQR on the linear model gives a desired joint moment,
applied through friction only when friction can produce it (when it dissipates)."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from jointgym.agents.base import StateFeedbackPolicy
from jointgym.dynamics import validation as check

#: default control weight; the best of R = 1e-1 ... 1e-6 on the tuning set (random:32, seed 1)
DEFAULT_R = 1e-4
#: the allowed control weights: the Riccati solver finds the gain for 1 to 32 modes per beam
#: from 1e-12 to 1e12; outside, its Hamiltonian pencil is too ill-conditioned
R_MIN, R_MAX = 1e-10, 1e10


@dataclass(frozen=True)
class LQRSolution:
    """The Riccati solution ``X`` of the LQR of ``x' = A x + B_a M`` (``M`` the active joints'
    moments) with cost ``int (x^T P x + R |M|^2) dt`` and its gain ``K = B_a^T X / R``.

    :ivar gain: ``K`` of ``M_d = -K x``, shape (active joints, s) [N m per state unit]
    :ivar cost_to_go: ``X``, shape (s, s): ``x^T X x`` is the optimal cost from ``x`` [J s]
    """

    gain: np.ndarray
    cost_to_go: np.ndarray


#: the decay rate [1/s] a Riccati design adds to every mode of its model when the equation is
#: ill-posed: far below the damping of any mode that matters here (0.5 % of a 3 Hz mode is 0.1/s)
FALLBACK_MARGIN = 1e-6


def solve_care(A: np.ndarray, B: np.ndarray, Q: np.ndarray, R: np.ndarray) -> np.ndarray:
    """``X`` of the continuous algebraic Riccati equation ``A^T X + X A - X B R^-1 B^T X + Q = 0``
    (``scipy.linalg.solve_continuous_are``). A structure with an undamped mode the input cannot
    reach (a span that free joints cut off) has no stabilizing solution, only a marginal one, which
    the solver finds or not depending on the machine's LAPACK; then the design's model gets a decay
    of :data:`FALLBACK_MARGIN` on every mode (``A - margin I``, which makes every mode stable, so a
    stabilizing solution exists) and its gain is that model's. ``ValueError`` (or ``LinAlgError``)
    when neither is found."""
    from scipy.linalg import solve_continuous_are  # scipy.linalg: only once a controller is designed

    try:
        return solve_continuous_are(A, B, Q, R)
    except (ValueError, np.linalg.LinAlgError):
        shifted = A - FALLBACK_MARGIN * np.eye(len(A))
        return solve_continuous_are(shifted, B, Q, R)


def solve_lqr(model: Any, R: float = DEFAULT_R) -> LQRSolution:
    """The LQR of a structure (``batch.structure``: a ``StructureModel`` or a one-joint system's
    ``OneJointStructure``) once (``R`` > 0): ``x' = A x + B_a M`` (``B_a`` the active joints'
    inputs; the passive joints' linear stiffness in ``A``, their friction left out), cost
    ``int (x^T P x + R |M|^2) dt``. ``ValueError`` for a model with locked joints (their
    constraint leaves uncontrollable zero modes) or without a solution the solver finds."""
    R = check.positive("R", R)
    if len(model.locked):
        raise ValueError("ClippedLQRPolicy: the design model has no locked joints (their constraint "
                         "leaves uncontrollable zero modes); use passive or free joints")
    A, B, P = model.matrices
    B_a = B[:, model.active]
    try:
        X = solve_care(A, B_a, P, R * np.eye(B_a.shape[1]))
    except (ValueError, np.linalg.LinAlgError):
        raise ValueError(f"R = {R:g}: the LQR's Riccati equation has no solution the solver can find "
                         f"for this model; try an R nearer {DEFAULT_R:g}") from None
    gain = B_a.T @ X / R
    if not np.all(np.isfinite(gain)):
        raise ValueError(f"R = {R:g}: the LQR gain is not finite; try an R nearer {DEFAULT_R:g}")
    return LQRSolution(gain=gain, cost_to_go=X)


def clipped_normal_force(x: np.ndarray, gain: np.ndarray, rate_rows: np.ndarray, mu_r: Any) -> np.ndarray:
    """``|M_d| / (mu r)`` at each active joint where its desired moment ``M_d = -K x`` dissipates
    (opposes the joint's rate ``rate_rows x``), else 0 [N], (n, active joints)."""
    desired = -(x @ gain.T)
    dissipates = desired * (x @ rate_rows.T) > 0.0
    return np.where(dissipates, np.abs(desired) / mu_r, 0.0)


class ClippedLQRPolicy(StateFeedbackPolicy):
    """``M_d = -K x`` from the LQR of ``x' = A x + B M`` with cost ``int (x^T P x + R M^2) dt``
    (``P`` the energy matrix, so the state cost is twice the stored energy [J]).

    A friction joint can only produce a moment that opposes the slip: the moment ``M`` dissipates
    when ``M theta_dot > 0``. Then ``N = |M_d| / (mu r)`` (nominal ``mu``), clipped to ``N_max``;
    otherwise ``N = 0``. On a several-joint task the LQR is centralised (``solve_lqr``: one
    desired moment per active joint from the full state) and each active joint presses by the
    same rule.

    :param R: weight on the squared moment [J/(N m)^2 s^-1 scale], in ``[R_MIN, R_MAX]``
    """

    def __init__(self, R: float = DEFAULT_R) -> None:
        super().__init__()
        self.R = check.positive("R", R, R_MIN, R_MAX)
        self.gain: np.ndarray | None = None

    def on_bind(self) -> None:
        self.gain = solve_lqr(self.model, self.R).gain

    def normal_force(self, x: np.ndarray) -> np.ndarray:
        model = self.model
        return clipped_normal_force(x, self.gain, model.D2[model.active], self.mu * model.params.r)
