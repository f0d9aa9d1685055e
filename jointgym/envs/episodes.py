"""Drawing episodes: the pulse, initial state and friction coefficient of each environment reset.

``draw_episodes`` is a pure function of the config, the reset options and a numpy
``Generator``: it validates the options, draws what they leave open (pulses first, then friction
coefficients, in that order) and returns arrays. Nothing here touches an environment's state.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from jointgym.dynamics import validation as check
from jointgym.dynamics.pulse import NO_PULSE, PAPER_PULSE, Pulse, sample_pulse_arrays
from jointgym.envs.config import JointEnvConfig

#: the keys ``reset(options=...)`` takes
RESET_OPTIONS = ("pulse", "x0", "mu")


@dataclass(frozen=True)
class Episodes:
    """The starts of ``n`` episodes: pulse ``beam`` (n,), span ``fraction`` (n,), amplitude ``amp``
    [N] (n,), duration ``dur`` [s] (n,), friction coefficient ``mu`` (n,) and initial state ``x0``
    (n, s)."""

    beam: np.ndarray
    fraction: np.ndarray
    amp: np.ndarray
    dur: np.ndarray
    mu: np.ndarray
    x0: np.ndarray


def pulse_keys(config: JointEnvConfig) -> tuple[str, ...]:
    """The keys a pulse option may have on this plant."""
    return ("beam", "x", "amp", "dur") if config.plant_kind == "two-beam" else ("amp", "dur")


def parse_pulse(spec: Any, keys: tuple[str, ...]) -> Pulse:
    """A pulse option (a dict, missing keys the paper's values, or a ``Pulse``)."""
    if isinstance(spec, Pulse):
        if "beam" in keys and spec.beam not in (1, 2):
            raise ValueError(f"options['pulse']: beam must be 1 or 2, got {spec.beam!r}")
        return spec
    if not isinstance(spec, Mapping):
        raise ValueError(f"options['pulse'] must be a dict with keys {', '.join(keys)}, got {spec!r}")
    unknown = set(spec) - set(keys)
    if unknown:
        raise ValueError(f"options['pulse']: unknown keys {sorted(unknown)}; allowed: {', '.join(keys)}")
    fields = {"beam": PAPER_PULSE.beam, "x": PAPER_PULSE.x, "amp": PAPER_PULSE.amp, "dur": PAPER_PULSE.dur}
    fields.update(spec)
    if isinstance(fields["beam"], (float, np.floating)) and float(fields["beam"]) in (1.0, 2.0):
        fields["beam"] = int(fields["beam"])
    if isinstance(fields["beam"], np.integer):
        fields["beam"] = int(fields["beam"])
    if "beam" in keys and (isinstance(fields["beam"], bool) or fields["beam"] not in (1, 2)):
        raise ValueError(f"options['pulse']: beam must be 1 or 2, got {fields['beam']!r}")
    return Pulse(**fields)


def per_env(name: str, value: Any, n: int) -> list[Any]:
    """A reset option given once or as one entry per environment, as a list of ``n``."""
    if isinstance(value, (list, tuple, np.ndarray)):
        if len(value) != n:
            raise ValueError(
                f"options[{name!r}] as a list must have one entry per environment ({n}), got {len(value)}"
            )
        return list(value)
    return [value] * n


def draw_episodes(
    config: JointEnvConfig,
    state_size: int,
    n: int,
    rng: np.random.Generator,
    options: Mapping[str, Any] | None = None,
) -> Episodes:
    """The starts of ``n`` episodes under ``config``; ``options`` as ``reset(options=...)`` takes
    them (``pulse``, ``x0``, ``mu``). Everything is validated before anything is drawn."""
    s = state_size
    options = dict(options or {})
    unknown = set(options) - set(RESET_OPTIONS)
    if unknown:
        raise ValueError(
            f"reset options: unknown keys {sorted(unknown)}; allowed: {', '.join(RESET_OPTIONS)}"
        )
    pulse_specs = per_env("pulse", options.get("pulse"), n)
    if "x0" in options and options["x0"] is not None:
        x0 = check.finite_array("x0", options["x0"])
        if x0.shape == (s,):
            x0 = np.broadcast_to(x0, (n, s))
        elif x0.shape != (n, s):
            raise ValueError(f"options['x0'] must have shape ({s},) or ({n}, {s}), got {x0.shape}")
        no_pulse = "pulse" not in options or options["pulse"] is None
    else:
        x0 = np.zeros((n, s))
        no_pulse = False
    keys = pulse_keys(config)
    given = [(i, parse_pulse(p, keys)) for i, p in enumerate(pulse_specs) if p is not None]
    mu_given = options.get("mu")
    if mu_given is None:
        mu = np.full(n, np.nan)
    else:
        mu = np.array(
            [
                np.nan if m is None else check.nonnegative("options['mu']", m)
                for m in per_env("mu", mu_given, n)
            ]
        )
    beam = np.full(n, NO_PULSE.beam, dtype=np.int64)
    frac = np.full(n, NO_PULSE.x)
    amp = np.zeros(n)
    dur = np.zeros(n)
    for i, p in given:
        beam[i], frac[i], amp[i], dur[i] = p.beam, p.x, p.amp, p.dur
    if not no_pulse:
        missing = np.ones(n, dtype=bool)
        missing[[i for i, _ in given]] = False
        count = int(missing.sum())
        if count and config.disturbance == "paper":
            p = PAPER_PULSE
            beam[missing], frac[missing], amp[missing], dur[missing] = p.beam, p.x, p.amp, p.dur
        elif count:
            ranges = (config.beams, config.x_range, config.amp_range, config.dur_range)
            drawn = sample_pulse_arrays(rng, count, *ranges)
            beam[missing], frac[missing], amp[missing], dur[missing] = drawn
    todo = np.isnan(mu)
    if todo.any():
        if config.mu_range is not None:
            mu[todo] = rng.uniform(config.mu_range[0], config.mu_range[1], size=int(todo.sum()))
        else:
            mu[todo] = config.params.mu
    return Episodes(beam, frac, amp, dur, mu, np.array(x0, dtype=float))


def pulse_arrays(pulses: Sequence[Pulse]) -> tuple[np.ndarray, ...]:
    """``beam, fraction, amp, dur`` arrays of a list of pulses."""
    return (
        np.array([p.beam for p in pulses]),
        np.array([p.x for p in pulses]),
        np.array([p.amp for p in pulses], dtype=float),
        np.array([p.dur for p in pulses], dtype=float),
    )
