"""Clipped-optimal semi-active control: an LQR on the linear model gives a desired joint moment,
applied through friction only when friction can produce it (when it dissipates)."""

from __future__ import annotations

import numpy as np
from scipy.linalg import solve_continuous_are

from jointgym.agents.base import StateFeedbackPolicy
from jointgym.dynamics import validation as check

#: default control weight [1/(N m)^2 relative to the energy weight]; see README, "Baselines"
DEFAULT_R = 1e-3


class ClippedLQRPolicy(StateFeedbackPolicy):
    """``M_d = -K x`` from the LQR of ``x' = A x + B M`` with cost ``int (x^T P x + R M^2) dt``
    (``P`` the energy matrix, so the state cost is twice the stored energy [J]).

    A friction joint can only produce a moment that opposes the slip: the moment ``M`` dissipates
    when ``M theta_dot > 0``. Then ``N = |M_d| / (mu r)`` (nominal ``mu``), clipped to ``N_max``;
    otherwise ``N = 0``.

    :param R: weight on the squared moment [J/(N m)^2 s^-1 scale], > 0
    """

    def __init__(self, R: float = DEFAULT_R) -> None:
        super().__init__()
        self.R = check.positive("R", R)
        self.gain: np.ndarray | None = None

    def on_bind(self) -> None:
        sys = self.system
        B = sys.B[:, None]
        X = solve_continuous_are(sys.A, B, sys.P, np.array([[self.R]]))
        self.gain = (B.T @ X / self.R)[0]

    def normal_force(self, x: np.ndarray) -> np.ndarray:
        sys = self.system
        desired = -(x @ self.gain)
        dissipates = desired * (x @ sys.D2) > 0.0
        return np.where(dissipates, np.abs(desired) / (sys.mu * sys.r), 0.0)
