"""Joint laws: how the normal force and the conservative joint moment follow the joint state.

The joint transmits ``M = k_r theta + r R(r theta, r theta_dot)`` (Eq. 13) between the beams. Each
law splits ``r R`` into

* a linear stiffness (passive joint: ``r^2 k1 tan^2(alpha)``, the ``k1 tan^2 alpha`` of Eq. 8),
  folded into the linear model,
* a conservative moment that is not linear (passive joint: ``r k0 tan(alpha) Sgn(theta)``),
* the set-valued friction moment ``mu r N Sgn(theta_dot)`` with ``N >= 0`` the normal force.

``x = r theta`` is the slip displacement of the interface [m]. For the SDOF joint, ``r = 1`` and
``theta`` is the displacement ``x`` itself.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from jointgym.dynamics import validation as check

#: the largest gains of the active law: K0 [N], K1 [N/m], K2 [N/(m/s)]
ACTIVE_GAIN_MAX = {"K0": 1e6, "K1": 1e10, "K2": 1e9}
#: the largest preload k0 [N] and spring k1 [N/m] of the passive joint
PASSIVE_MAX = {"k0": 1e6, "k1": 1e10}
_UNITS = {"K0": " N", "K1": " N/m", "K2": " N/(m/s)", "k0": " N", "k1": " N/m"}


@dataclass(frozen=True)
class ActiveLaw:
    """The paper's active joint, Eq. 3: ``N = K0 + K1 |x| + K2 |x_dot|`` with ``x = r theta``.

    ``ActiveLaw(K0=25)`` is the constant normal force (classic dry friction); ``ActiveLaw()`` is the
    free joint. Units: ``K0`` [N], ``K1`` [N/m], ``K2`` [N/(m/s)]; each in ``[0, ACTIVE_GAIN_MAX]``.
    """

    K0: float = 0.0
    K1: float = 0.0
    K2: float = 0.0

    def __post_init__(self) -> None:
        for name, high in ACTIVE_GAIN_MAX.items():
            object.__setattr__(self, name, check.nonnegative(name, getattr(self, name), high, _UNITS[name]))

    @property
    def has_conservative_moment(self) -> bool:
        return False

    def linear_stiffness(self, r: float) -> float:
        """Rotational stiffness the law adds to the linear model [N m/rad]."""
        return 0.0

    def normal_force(self, theta: np.ndarray, theta_dot: np.ndarray, r: float) -> np.ndarray:
        """Normal force [N] at the joint state (Eq. 3)."""
        return self.K0 + self.K1 * r * np.abs(theta) + self.K2 * r * np.abs(theta_dot)

    def conservative_moment(self, theta: np.ndarray, r: float) -> np.ndarray:
        """Nonlinear conservative joint moment [N m] (none for the active joint)."""
        return np.zeros_like(np.asarray(theta, dtype=float))

    def potential(self, theta: np.ndarray, r: float) -> np.ndarray:
        """Potential energy of the nonlinear conservative moment [J] (none)."""
        return np.zeros_like(np.asarray(theta, dtype=float))


@dataclass(frozen=True)
class PassiveLaw:
    """The passive joint, Eqs. 6-7: ``N_p = k0 + k1 tan(alpha) |x|`` and the moment
    ``r N_p tan(alpha) Sgn(x)``, with ``alpha`` the contour angle.

    Units: ``k0`` [N] (preload), ``k1`` [N/m] (each in ``[0, PASSIVE_MAX]``), ``alpha_deg`` [deg]
    in ``[0, 90)``.
    """

    k0: float = 0.0
    k1: float = 0.0
    alpha_deg: float = 0.0

    def __post_init__(self) -> None:
        for name, high in PASSIVE_MAX.items():
            object.__setattr__(self, name, check.nonnegative(name, getattr(self, name), high, _UNITS[name]))
        object.__setattr__(
            self, "alpha_deg", check.in_range("alpha", self.alpha_deg, 0.0, 90.0, high_open=True)
        )

    @property
    def tan_alpha(self) -> float:
        return math.tan(math.radians(self.alpha_deg))

    @property
    def has_conservative_moment(self) -> bool:
        return self.k0 * self.tan_alpha != 0.0

    def linear_stiffness(self, r: float) -> float:
        """``r^2 k1 tan^2(alpha)`` [N m/rad], the linear part of ``r N_p tan(alpha) Sgn(x)``."""
        return r * r * self.k1 * self.tan_alpha**2

    def normal_force(self, theta: np.ndarray, theta_dot: np.ndarray, r: float) -> np.ndarray:
        """``N_p = k0 + k1 tan(alpha) r |theta|`` [N] (Eq. 7)."""
        return self.k0 + self.k1 * self.tan_alpha * r * np.abs(theta)

    def conservative_moment(self, theta: np.ndarray, r: float) -> np.ndarray:
        """``r k0 tan(alpha) Sgn(theta)`` [N m], the part of Eq. 6's second term not linear."""
        return r * self.k0 * self.tan_alpha * np.sign(theta)

    def potential(self, theta: np.ndarray, r: float) -> np.ndarray:
        """``r k0 tan(alpha) |theta|`` [J]; the linear part's ``r^2 k1 tan^2(alpha) theta^2 / 2``
        is in the model's strain energy."""
        return r * self.k0 * self.tan_alpha * np.abs(theta)


JointLaw = ActiveLaw | PassiveLaw


def clip_normal_force(normal_force: np.ndarray) -> np.ndarray:
    """Clip a normal-force input to ``N >= 0`` (a joint cannot pull); NaN or inf raises."""
    array = np.asarray(normal_force, dtype=np.float64)
    if not np.all(np.isfinite(array)):
        raise ValueError("normal_force must be finite (no NaN or inf); allowed range [0, inf)")
    return np.maximum(array, 0.0)
