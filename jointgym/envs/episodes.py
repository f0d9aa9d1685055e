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
from jointgym.dynamics.params import MU_MAX
from jointgym.dynamics.pulse import NO_PULSE, PAPER_PULSE, Pulse, sample_pulse_arrays
from jointgym.envs.config import TaskSettings

#: the keys ``reset(options=...)`` takes
RESET_OPTIONS = ("pulse", "x0", "mu")


@dataclass(frozen=True)
class Episodes:
    """The starts of ``n`` episodes: pulse ``beam`` (the span hit, 1-based) (n,), span ``fraction``
    (n,), amplitude ``amp`` [N] (n,), duration ``dur`` [s] (n,), friction coefficients ``mu`` of
    the friction joints (n, joints) and initial state ``x0`` (n, s)."""

    beam: np.ndarray
    fraction: np.ndarray
    amp: np.ndarray
    dur: np.ndarray
    mu: np.ndarray
    x0: np.ndarray


def pulse_keys(config: TaskSettings) -> tuple[str, ...]:
    """The keys a pulse option may have on this structure (the SDOF mass has no spans)."""
    return ("beam", "x", "amp", "dur") if config.n_spans else ("amp", "dur")


def _span_rule(n_spans: int) -> str:
    return "1 or 2" if n_spans == 2 else f"a span in 1..{n_spans}"


def parse_pulse(spec: Any, keys: tuple[str, ...], n_spans: int = 2) -> Pulse:
    """A pulse option (a dict, missing keys the paper's values, or a ``Pulse``); ``beam`` is the
    span hit, 1 to ``n_spans``."""
    if isinstance(spec, Pulse):
        if "beam" in keys and spec.beam not in range(1, n_spans + 1):
            raise ValueError(f"options['pulse']: beam must be {_span_rule(n_spans)}, got {spec.beam!r}")
        return spec
    if not isinstance(spec, Mapping):
        raise ValueError(f"options['pulse'] must be a dict with keys {', '.join(keys)}, got {spec!r}")
    unknown = set(spec) - set(keys)
    if unknown:
        raise ValueError(f"options['pulse']: unknown keys {sorted(unknown)}; allowed: {', '.join(keys)}")
    fields = {"beam": PAPER_PULSE.beam, "x": PAPER_PULSE.x, "amp": PAPER_PULSE.amp, "dur": PAPER_PULSE.dur}
    fields.update(spec)
    beam = fields["beam"]
    if isinstance(beam, (float, np.floating)) and float(beam) in range(1, n_spans + 1):
        fields["beam"] = beam = int(beam)
    if isinstance(beam, np.integer):
        fields["beam"] = beam = int(beam)
    if "beam" in keys and (isinstance(beam, bool) or beam not in range(1, n_spans + 1)):
        raise ValueError(f"options['pulse']: beam must be {_span_rule(n_spans)}, got {beam!r}")
    try:
        return Pulse(**fields)
    except ValueError as error:
        raise ValueError(f"options['pulse']: {error}") from None


def per_env(name: str, value: Any, n: int) -> list[Any]:
    """A reset option given once or as one entry per environment, as a list of ``n``."""
    if isinstance(value, np.ndarray) and value.ndim == 0:
        return [value.item()] * n
    if isinstance(value, (list, tuple, np.ndarray)):
        if len(value) != n:
            raise ValueError(
                f"options[{name!r}] as a list must have one entry per environment ({n}), got {len(value)}"
            )
        return list(value)
    return [value] * n


def _given_mu(value: Any, n: int, joints: int, per_environment: bool) -> np.ndarray:
    """The ``mu`` option as (n, joints), ``nan`` where it leaves a coefficient to draw: one number,
    or one per environment (``None`` entries drawn) where the structure has one joint
    (``per_environment``), else one per friction joint or one row per environment."""
    allowed = (f"a number in [0, {MU_MAX:g}] or one per environment ({n})" if per_environment else
               f"a number in [0, {MU_MAX:g}] or one per friction joint ({joints},) or ({n}, {joints})")
    if per_environment:
        entries = per_env("mu", value, n)
        return np.array([[np.nan if m is None else check.nonnegative("options['mu']", m, MU_MAX)]
                         for m in entries])
    array = check.real_array("options['mu']", value, allowed)
    if array.shape not in ((), (joints,), (n, joints)):
        raise ValueError(f"options['mu'] must be {allowed}, got shape {array.shape}")
    if not (np.all(np.isfinite(array)) and np.all(array >= 0) and np.all(array <= MU_MAX)):
        raise ValueError(f"options['mu'] must be a number in [0, {MU_MAX:g}] at every entry, "
                         f"got {check.quote(value)}")
    return np.array(np.broadcast_to(array, (n, joints)), dtype=float)


def draw_episodes(
    config: TaskSettings,
    state_size: int,
    n: int,
    rng: np.random.Generator,
    options: Mapping[str, Any] | None = None,
    nominal_mu: np.ndarray | float | None = None,
) -> Episodes:
    """The starts of ``n`` episodes under ``config``; ``options`` as ``reset(options=...)`` takes
    them (``pulse``, ``x0``, ``mu``); ``nominal_mu`` the friction joints' coefficients where
    ``config.mu_range`` draws none (default the plant's one ``mu``). Everything is validated
    before anything is drawn: pulses first, then friction coefficients, in that order."""
    s = state_size
    options = dict(options or {})
    unknown = set(options) - set(RESET_OPTIONS)
    if unknown:
        raise ValueError(
            f"reset options: unknown keys {sorted(unknown)}; allowed: {', '.join(RESET_OPTIONS)}"
        )
    nominal = np.atleast_1d(np.asarray(config.params.mu if nominal_mu is None else nominal_mu, dtype=float))
    joints = len(nominal)
    pulse_specs = per_env("pulse", options.get("pulse"), n)
    if "x0" in options and options["x0"] is not None:
        x0 = check.finite_array("options['x0']", options["x0"], bound=check.STATE_MAX)
        if x0.shape == (s,):
            x0 = np.broadcast_to(x0, (n, s))
        elif x0.shape != (n, s):
            raise ValueError(f"options['x0'] must have shape ({s},) or ({n}, {s}), got {x0.shape}")
        no_pulse = "pulse" not in options or options["pulse"] is None
    else:
        x0 = np.zeros((n, s))
        no_pulse = False
    keys = pulse_keys(config)
    given = [(i, parse_pulse(p, keys, config.n_spans)) for i, p in enumerate(pulse_specs) if p is not None]
    mu_given = options.get("mu")
    mu = (np.full((n, joints), np.nan) if mu_given is None
          else _given_mu(mu_given, n, joints, config.mu_per_environment))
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
            drawn = sample_pulse_arrays(rng, count, *config.pulse_ranges)
            beam[missing], frac[missing], amp[missing], dur[missing] = drawn
    todo = np.isnan(mu)
    if todo.any():
        if config.mu_range is not None:
            mu[todo] = rng.uniform(config.mu_range[0], config.mu_range[1], size=int(todo.sum()))
        else:
            mu[todo] = np.broadcast_to(nominal, (n, joints))[todo]
    return Episodes(beam, frac, amp, dur, mu, np.array(x0, dtype=float))


def pulse_arrays(pulses: Sequence[Pulse]) -> tuple[np.ndarray, ...]:
    """``beam, fraction, amp, dur`` arrays of a list of pulses."""
    return (
        np.array([p.beam for p in pulses]),
        np.array([p.x for p in pulses]),
        np.array([p.amp for p in pulses], dtype=float),
        np.array([p.dur for p in pulses], dtype=float),
    )
