"""The paper's free-response figures (Figs. 5-11) as simulation cases, with their captions.

Parameters are the captions' (Sec. IV); every case uses the paper's system (one mode per beam,
``k_r = 0``, ``zeta = 0``) and the paper's pulse (25 N for 0.01 s at 0.25 L1), except Fig. 6,
which the paper generates "using the initial condition x = [0.01, 0, 0, 0]^T" instead of the
pulse (modal coordinate ``a_1 = 0.01 m sqrt(kg)``, Eq. 18).
"""

from __future__ import annotations

from dataclasses import dataclass

from jointgym.dynamics.joints import ActiveLaw, PassiveLaw
from jointgym.dynamics.paper_values import PAPER_ACTIVE_LAW, PAPER_PASSIVE_JOINTS
from jointgym.dynamics.pulse import NO_PULSE, PAPER_PULSE, Pulse

#: simulated time of every figure and of the K study [s]
T_END = 2.0

#: Fig. 6's initial state (Eq. 18, one mode per beam)
FIG6_X0 = (0.01, 0.0, 0.0, 0.0)


@dataclass(frozen=True)
class FigureCase:
    """One free-response figure.

    :param number: the paper's figure number
    :param law: the joint law of the caption
    :param signal: the plotted output, ``"y1"`` [m] or ``"theta"`` [rad]
    :param pulse: the disturbance
    :param x0: initial modal state, or ``None`` for rest
    """

    number: int
    law: ActiveLaw | PassiveLaw
    signal: str = "y1"
    pulse: Pulse = PAPER_PULSE
    x0: tuple[float, ...] | None = None

    @property
    def name(self) -> str:
        return f"fig{self.number}"

    def parameters(self) -> str:
        """The caption's parameters, e.g. ``"passive joint: k0 = 0 N, k1 = 200000 N/m, alpha = 10 deg"``."""
        law = self.law
        if isinstance(law, PassiveLaw):
            return (f"passive joint: k0 = {law.k0:g} N, k1 = {law.k1:g} N/m, "
                    f"alpha = {law.alpha_deg:g} deg")
        return f"active joint: K0 = {law.K0:g} N, K1 = {law.K1:g} N/m, K2 = {law.K2:g} N/(m/s)"

    def excitation(self) -> str:
        if self.x0 is not None:
            return f"x(0) = [{', '.join(f'{v:g}' for v in self.x0)}], no pulse"
        p = self.pulse
        return f"pulse {p.amp:g} N for {p.dur:g} s at {p.x:g} L{p.beam}"

    def title(self) -> str:
        what = "y1" if self.signal == "y1" else "theta"
        return f"Fig. {self.number}: {what}, {self.parameters()}\n{self.excitation()}"


_PASSIVE = PAPER_PASSIVE_JOINTS
FIGURES: tuple[FigureCase, ...] = (
    FigureCase(5, _PASSIVE[5]),
    FigureCase(6, _PASSIVE[6], signal="theta", pulse=NO_PULSE, x0=FIG6_X0),
    FigureCase(7, _PASSIVE[7]),
    FigureCase(8, _PASSIVE[8]),
    FigureCase(9, _PASSIVE[9]),
    FigureCase(10, _PASSIVE[10]),
    FigureCase(11, PAPER_ACTIVE_LAW),
)


def figure(number: int) -> FigureCase:
    """The case of the paper's figure ``number`` (5-11)."""
    for case in FIGURES:
        if case.number == number:
            return case
    raise ValueError(f"figure must be one of {[c.number for c in FIGURES]}, got {number!r}")
