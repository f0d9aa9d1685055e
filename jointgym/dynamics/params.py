"""Physical parameters of the paper's two-beam system and SDOF joint, with validation.

Defaults are the paper's (Sec. IV, with the errata of docs/design.md): ``m1 = m2 = 0.4 kg/m``,
``L1 = 1.0 m``, ``L2 = 1.8 m``, ``EI1 = EI2 = 20 N m^2``, ``mu = 0.5``, ``r = 0.025 m``,
``zeta = 0``, one mode per beam, ``k_r = 0``.

Every parameter has a documented range (``TWO_BEAM_RANGES``, ``SDOF_RANGES``): three or
more orders of magnitude around the paper's values, narrow enough that every frequency, energy and
force of a run stays a finite float (``EI1 = 1e300`` would make ``omega^2`` overflow).
"""

from __future__ import annotations

from dataclasses import dataclass, fields, replace

from jointgym.dynamics import validation as check

#: the most modes per beam (the kernel's state holds 4 * 32 entries; ``tests`` check it against
#: ``_kernel.MAX_STATE``, kept out of this module so the parameters load without the kernel)
MAX_MODES = 32

#: the most spans of a structure (so the most joints is 7, at most ``MAX_FRICTION_JOINTS`` of them
#: frictional: ``jointgym.dynamics.structure``)
MAX_SPANS = 8

#: allowed ``(low, high, unit)`` of the positive two-beam parameters
TWO_BEAM_RANGES: dict[str, tuple[float, float, str]] = {
    "m1": (1e-3, 1e3, " kg/m"), "m2": (1e-3, 1e3, " kg/m"),
    "L1": (1e-2, 1e2, " m"), "L2": (1e-2, 1e2, " m"),
    "EI1": (1e-3, 1e7, " N m^2"), "EI2": (1e-3, 1e7, " N m^2"),
    "r": (1e-4, 1.0, " m"),
}
#: the largest friction coefficient (two-beam and SDOF) and joint spring k_r [N m/rad]
MU_MAX = 10.0
K_R_MAX = 1e7
#: allowed ``(low, high, unit)`` of the positive SDOF parameters, and the most viscous damping
SDOF_RANGES: dict[str, tuple[float, float, str]] = {"m": (1e-3, 1e6, " kg"), "k": (1e-3, 1e9, " N/m")}
SDOF_C_MAX = 1e7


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
    :param n_modes: modes per beam, 1 to ``MAX_MODES`` = 32 (the paper uses 1)

    Ranges: ``TWO_BEAM_RANGES``, ``mu`` in ``[0, MU_MAX]``, ``k_r`` in ``[0, K_R_MAX]``,
    ``zeta`` in ``[0, 1)``.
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
        for name, (low, high, unit) in TWO_BEAM_RANGES.items():
            object.__setattr__(self, name, check.positive(name, getattr(self, name), low, high, unit))
        object.__setattr__(self, "mu", check.nonnegative("mu", self.mu, MU_MAX))
        object.__setattr__(self, "k_r", check.nonnegative("k_r", self.k_r, K_R_MAX, " N m/rad"))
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

    Ranges: ``SDOF_RANGES``, ``c`` in ``[0, SDOF_C_MAX]``, ``mu`` in ``[0, MU_MAX]``.
    """

    m: float = 1.0
    c: float = 0.0
    k: float = 1000.0
    mu: float = 0.5

    def __post_init__(self) -> None:
        for name, (low, high, unit) in SDOF_RANGES.items():
            object.__setattr__(self, name, check.positive(name, getattr(self, name), low, high, unit))
        object.__setattr__(self, "c", check.nonnegative("c", self.c, SDOF_C_MAX, " N s/m"))
        object.__setattr__(self, "mu", check.nonnegative("mu", self.mu, MU_MAX))
