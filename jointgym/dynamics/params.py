"""Physical parameters of the paper's two-beam system and SDOF joint, with validation.

Defaults are the paper's (Sec. IV, with the errata of docs/design.md): ``m1 = m2 = 0.4 kg/m``,
``L1 = 1.0 m``, ``L2 = 1.8 m``, ``EI1 = EI2 = 20 N m^2``, ``mu = 0.5``, ``r = 0.025 m``,
``zeta = 0``, one mode per beam, ``k_r = 0``.
"""

from __future__ import annotations

from dataclasses import dataclass, fields, replace

from jointgym.dynamics import validation as check
from jointgym.dynamics._kernel import MAX_STATE

#: the most modes per beam: the kernel's largest state holds 4 entries per mode pair
MAX_MODES = MAX_STATE // 4


@dataclass(frozen=True)
class TwoBeamParams:
    """Two pinned-pinned Euler-Bernoulli beams joined by a friction revolute joint (Fig. 3).

    :param m1, m2: mass per unit length of beams 1 and 2 [kg/m]
    :param L1, L2: spans [m]
    :param EI1, EI2: bending stiffness [N m^2]
    :param mu: friction coefficient of the joint interface [-]
    :param r: lever arm of the friction force, so the friction moment is ``mu r N`` [m]
    :param k_r: rotational restraining spring of the joint, Eq. 13 [N m/rad]
    :param zeta: modal structural damping ratio of every mode [-]
    :param n_modes: modes per beam, 1 to :data:`MAX_MODES` = 32 (the paper uses 1)
    """

    m1: float = 0.4
    m2: float = 0.4
    L1: float = 1.0
    L2: float = 1.8
    EI1: float = 20.0
    EI2: float = 20.0
    mu: float = 0.5
    r: float = 0.025
    k_r: float = 0.0
    zeta: float = 0.0
    n_modes: int = 1

    def __post_init__(self) -> None:
        for name in ("m1", "m2", "L1", "L2", "EI1", "EI2", "r"):
            object.__setattr__(self, name, check.positive(name, getattr(self, name)))
        object.__setattr__(self, "mu", check.nonnegative("mu", self.mu))
        object.__setattr__(self, "k_r", check.nonnegative("k_r", self.k_r))
        object.__setattr__(self, "zeta", check.in_range("zeta", self.zeta, 0.0, 1.0, high_open=True))
        n_modes = check.positive_int("n_modes", self.n_modes)
        if n_modes > MAX_MODES:  # refused before any model matrix is built
            raise ValueError(f"n_modes must be in [1, {MAX_MODES}] (the kernel's limit), got {n_modes}")
        object.__setattr__(self, "n_modes", n_modes)

    def with_(self, **changes: float) -> TwoBeamParams:
        """A copy with some fields changed (validated again)."""
        known = {f.name for f in fields(self)}
        for name in changes:
            if name not in known:
                raise ValueError(f"unknown parameter {name!r}; allowed: {', '.join(sorted(known))}")
        return replace(self, **changes)


@dataclass(frozen=True)
class SDOFParams:
    """The SDOF prismatic joint of Fig. 2 and Eq. 1: ``m x'' + c x' + k x + R(x, x') = F(t)``.

    :param m: moving mass [kg]
    :param c: viscous damping [N s/m]
    :param k: spring constant [N/m] (the ``K`` of the sticking conditions, docs/design.md, errata)
    :param mu: friction coefficient [-]
    """

    m: float = 1.0
    c: float = 0.0
    k: float = 1000.0
    mu: float = 0.5

    def __post_init__(self) -> None:
        object.__setattr__(self, "m", check.positive("m", self.m))
        object.__setattr__(self, "c", check.nonnegative("c", self.c))
        object.__setattr__(self, "k", check.positive("k", self.k))
        object.__setattr__(self, "mu", check.nonnegative("mu", self.mu))
