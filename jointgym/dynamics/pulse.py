"""Disturbance pulses: a force of constant amplitude on one beam from ``t = 0`` to ``t = dur``."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from jointgym.dynamics import validation as check


@dataclass(frozen=True)
class Pulse:
    """A rectangular force pulse ``F(t) = amp`` for ``0 <= t < dur`` at ``x`` (fraction of span);
    the defaults are the paper's pulse (Sec. IV).

    :param beam: 1 or 2
    :param x: location as a fraction of the beam's span, in [0, 1]
    :param amp: amplitude [N] (any sign)
    :param dur: duration [s], >= 0
    """

    beam: int = 1
    x: float = 0.25
    amp: float = 25.0
    dur: float = 0.01

    def __post_init__(self) -> None:
        if self.beam not in (1, 2) or isinstance(self.beam, bool):
            raise ValueError(f"beam must be 1 or 2, got {self.beam!r}")
        object.__setattr__(self, "beam", int(self.beam))
        object.__setattr__(self, "x", check.in_range("x", self.x, 0.0, 1.0))
        object.__setattr__(self, "amp", check.finite("amp", self.amp))
        object.__setattr__(self, "dur", check.nonnegative("dur", self.dur))

    @classmethod
    def parse(cls, text: str) -> Pulse:
        """Parse ``"beam=1,x=0.25,amp=25,dur=0.01"`` (keys optional, paper's values default)."""
        values: dict[str, float] = {}
        allowed = ("beam", "x", "amp", "dur")
        for item in filter(None, (part.strip() for part in text.split(","))):
            key, sep, raw = item.partition("=")
            key = key.strip()
            if not sep or key not in allowed:
                raise ValueError(
                    f"pulse: bad item {item!r}; expected beam=1|2,x=<0..1>,amp=<N>,dur=<s>"
                )
            try:
                values[key] = float(raw)
            except ValueError:
                raise ValueError(f"pulse: {key} must be a number, got {raw!r}") from None
        if "beam" in values:
            if values["beam"] not in (1.0, 2.0):
                raise ValueError(f"pulse: beam must be 1 or 2, got {values['beam']:g}")
            values["beam"] = int(values["beam"])
        return cls(**values)

    def spec(self) -> str:
        return f"beam={self.beam},x={self.x:g},amp={self.amp:g},dur={self.dur:g}"


PAPER_PULSE = Pulse()
NO_PULSE = Pulse(beam=1, x=0.25, amp=0.0, dur=0.0)


#: the environments' default pulse distribution (issue 4): beam, location, amplitude, duration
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
    """The draws of :func:`sample_pulse_arrays` as :class:`Pulse` objects."""
    beam, x, amp, dur = sample_pulse_arrays(rng, n, beams, x_range, amp_range, dur_range)
    return [Pulse(int(b), float(p), float(a), float(d)) for b, p, a, d in zip(beam, x, amp, dur, strict=True)]
