"""Disturbance pulses: a force of constant amplitude on one beam from ``t = 0`` to ``t = dur``,
and the floor on the energy ``E_ref`` a scenario must leave for its ``J`` to mean anything."""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

from jointgym.dynamics import validation as check
from jointgym.dynamics.params import MAX_SPANS

if TYPE_CHECKING:
    from jointgym.dynamics.model import LinearJointSystem

#: the largest pulse amplitude [N] and duration [s]
AMP_MAX = 1e5
DUR_MAX = 10.0


@dataclass(frozen=True)
class Pulse:
    """A rectangular force pulse ``F(t) = amp`` for ``0 <= t < dur`` at ``x`` (fraction of span);
    the defaults are the paper's pulse (Sec. IV).

    :param beam: the span hit, 1 or 2 on the two beams (1 to ``MAX_SPANS`` on a chain)
    :param x: location as a fraction of the beam's span, in [0, 1]
    :param amp: amplitude [N], in ``[-AMP_MAX, AMP_MAX]``
    :param dur: duration [s], in ``[0, DUR_MAX]``; > 0 unless ``amp = 0``
    """

    beam: int = 1
    x: float = 0.25
    amp: float = 25.0
    dur: float = 0.01

    def __post_init__(self) -> None:
        if self.beam not in range(1, MAX_SPANS + 1) or isinstance(self.beam, bool):
            raise ValueError(f"beam must be a span number in 1..{MAX_SPANS} (1 or 2 on the two beams), "
                             f"got {self.beam!r}")
        object.__setattr__(self, "beam", int(self.beam))
        object.__setattr__(self, "x", check.in_range("x", self.x, 0.0, 1.0))
        object.__setattr__(self, "amp", check.magnitude_at_most("amp", self.amp, AMP_MAX, " N"))
        object.__setattr__(self, "dur", check.nonnegative("dur", self.dur, DUR_MAX, " s"))
        if self.dur == 0.0 and self.amp != 0.0:
            raise ValueError(f"dur must be > 0 for a pulse with amp != 0, got dur=0 with amp={self.amp:g}")

    @classmethod
    def parse(cls, text: str, n_spans: int = 2) -> Pulse:
        """Parse ``"beam=1,x=0.25,amp=25,dur=0.01"`` (keys optional, paper's values default);
        ``beam`` is the span, 1 to ``n_spans`` (1 or 2 on the two beams)."""
        allowed = "1 or 2" if n_spans == 2 else f"a span in 1..{n_spans}"
        values = check.key_values("pulse", text, ("beam", "x", "amp", "dur"),
                                  f"expected beam=<{allowed}>,x=<0..1>,amp=<N>,dur=<s>")
        if "beam" in values:
            if values["beam"] not in [float(k) for k in range(1, n_spans + 1)]:
                raise ValueError(f"pulse: beam must be {allowed}, got {values['beam']:g}")
            values["beam"] = int(values["beam"])
        return cls(**values)

    def spec(self) -> str:
        return f"beam={self.beam},x={self.x:g},amp={self.amp:g},dur={self.dur:g}"


PAPER_PULSE = Pulse()
NO_PULSE = Pulse(beam=1, x=0.25, amp=0.0, dur=0.0)


#: the environments' default pulse distribution: beam, location, amplitude, duration
DEFAULT_BEAMS: tuple[int, ...] = (1, 2)
DEFAULT_X_RANGE: tuple[float, float] = (0.1, 0.9)
DEFAULT_AMP_RANGE: tuple[float, float] = (5.0, 50.0)
DEFAULT_DUR_RANGE: tuple[float, float] = (0.002, 0.02)


def sample_pulse_arrays(
    rng: np.random.Generator,
    n: int,
    beams: tuple[int, ...] = DEFAULT_BEAMS,
    x_range: tuple[float, float] = DEFAULT_X_RANGE,
    amp_range: tuple[float, float] = DEFAULT_AMP_RANGE,
    dur_range: tuple[float, float] = DEFAULT_DUR_RANGE,
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Draw ``n`` pulses uniformly, as arrays ``(beam, x, amp [N], dur [s])``: a beam from ``beams``,
    then locations, amplitudes and durations (the ranges are taken as valid)."""
    beam = rng.choice(np.asarray(beams), size=n)
    x = rng.uniform(*x_range, size=n)
    amp = rng.uniform(*amp_range, size=n)
    dur = rng.uniform(*dur_range, size=n)
    return beam, x, amp, dur


def sample_pulses(
    rng: np.random.Generator,
    n: int,
    beams: tuple[int, ...] = DEFAULT_BEAMS,
    x_range: tuple[float, float] = DEFAULT_X_RANGE,
    amp_range: tuple[float, float] = DEFAULT_AMP_RANGE,
    dur_range: tuple[float, float] = DEFAULT_DUR_RANGE,
) -> list[Pulse]:
    """The draws of ``sample_pulse_arrays`` as ``Pulse`` objects."""
    beam, x, amp, dur = sample_pulse_arrays(rng, n, beams, x_range, amp_range, dur_range)
    return [Pulse(int(b), float(p), float(a), float(d)) for b, p, a, d in zip(beam, x, amp, dur, strict=True)]


#: ``E_ref`` must be at least this fraction of the largest energy the free response holds during
#: the pulse (``check_reference_energy``)
REFERENCE_ENERGY_FLOOR = 0.05
#: times (equally spaced over the pulse, the end included) at which that largest energy is sampled
PEAK_SAMPLES = 32


def peak_pulse_energy(
    system: LinearJointSystem, x0: np.ndarray, G: np.ndarray, amp: np.ndarray, dur: np.ndarray
) -> np.ndarray:
    """The largest stored energy of the free-joint response (``N = 0``) from ``x0`` over the pulse,
    sampled at ``t = 0`` and at ``PEAK_SAMPLES`` equally spaced times of ``(0, dur]`` [J], (E,).

    The free response is linear: in the eigenvectors ``V`` of ``A`` (``A V = V diag(lambda)``),
    ``z(t) = e^{lambda t} z0 + (e^{lambda t} - 1) / lambda z_F`` with ``z_F = V^-1 G amp``. If ``V``
    is ill-conditioned (or an eigenvalue is 0), the exact flow of
    ``reference_energy`` is taken at each sample time instead.
    Arguments as ``reference_energy`` takes them.
    """
    G = np.atleast_2d(np.asarray(G, dtype=float))
    amp = np.atleast_1d(np.asarray(amp, dtype=float))
    dur = np.atleast_1d(np.asarray(dur, dtype=float))
    x0 = np.broadcast_to(np.atleast_2d(np.asarray(x0, dtype=float)), G.shape)
    peak = system.linear_energy(x0)
    times = [dur * (k / PEAK_SAMPLES) for k in range(1, PEAK_SAMPLES + 1)]
    lam, V = np.linalg.eig(system.A)
    if np.linalg.cond(V) > 1e8 or np.abs(lam).min() <= 1e-12 * np.abs(lam).max():
        from jointgym.dynamics.core import reference_energy  # the solvers load only when needed

        for t in times:
            peak = np.maximum(peak, reference_energy(system, x0, G, amp, t))
        return peak
    V_inv = np.linalg.inv(V)
    z0 = x0 @ V_inv.T
    zF = (amp[:, None] * G) @ V_inv.T / lam
    for t in times:
        growth = np.exp(lam * t[:, None])
        x = ((growth * (z0 + zF) - zF) @ V.T).real
        peak = np.maximum(peak, system.linear_energy(x))
    return peak


def check_reference_energy(
    system: LinearJointSystem,
    x0: np.ndarray,
    G: np.ndarray,
    amp: np.ndarray,
    dur: np.ndarray,
    energy_ref: np.ndarray | None = None,
    names: Sequence[str] | None = None,
) -> np.ndarray:
    """``E_ref`` of each scenario, or ``ValueError`` if one is too small for ``J`` to mean anything.

    ``J`` divides by ``E_ref``, the energy left at the end of the pulse with the joint free. A
    pulse lasting about a period of a mode cancels its own response: ``E_ref`` falls towards 0
    while the energy during the pulse stays large, and ``J`` reaches 1e7 for every controller (the
    free joint then "beats" the paper law). Refused unless, for every scenario, ``E_ref`` is a
    finite number > 0 and ``E_ref >= REFERENCE_ENERGY_FLOOR * peak``, ``peak`` the largest energy
    of the free response during the pulse (``peak_pulse_energy``; ``E(x0)`` without a pulse).

    ``system``, ``x0``, ``G``, ``amp`` and ``dur`` are as
    ``reference_energy`` takes them.

    :param energy_ref: ``E_ref`` if already computed (else computed here) [J], (E,)
    :param names: the scenarios' names, for the message
    :returns: ``E_ref`` [J], (E,)
    """
    from jointgym.dynamics.core import reference_energy

    amp = np.atleast_1d(np.asarray(amp, dtype=float))
    dur = np.atleast_1d(np.asarray(dur, dtype=float))
    with np.errstate(invalid="ignore", over="ignore"):
        if energy_ref is None:
            energy_ref = reference_energy(system, x0, G, amp, dur)
        energy_ref = np.atleast_1d(np.asarray(energy_ref, dtype=float))
        peak = peak_pulse_energy(system, x0, G, amp, dur)
        finite = np.isfinite(energy_ref) & np.isfinite(peak)
        bad = ~finite | ~(energy_ref > 0.0) | (energy_ref < REFERENCE_ENERGY_FLOOR * peak)
    if not bad.any():
        return energy_ref
    i = int(np.flatnonzero(bad)[0])
    amp, dur = np.broadcast_to(amp, bad.shape), np.broadcast_to(dur, bad.shape)
    where = f"scenario {names[i]}: " if names is not None else ""
    pulse = f"pulse amp={amp[i]:g} N, dur={dur[i]:g} s"
    if not finite[i]:
        raise ValueError(f"{where}the energy is not a finite number ({pulse}): reduce amp or x0")
    if not energy_ref[i] > 0.0:
        raise ValueError(
            f"{where}the scenario leaves no energy in the system (E_ref = 0; {pulse}): give a pulse "
            "with amp != 0 and dur > 0 away from the pins (0 < x < 1), or a nonzero x0"
        )
    raise ValueError(
        f"{where}the scenario leaves E_ref = {energy_ref[i]:.3g} J, "
        f"{100 * energy_ref[i] / peak[i]:.2g} % of the {peak[i]:.3g} J the free structure holds "
        f"during the pulse ({pulse}); the floor is {100 * REFERENCE_ENERGY_FLOOR:g} % (a pulse "
        "lasting about a period of a mode cancels its own response, and J would mean nothing): "
        "change dur"
    )
