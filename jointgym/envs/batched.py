"""The batched logic shared by every jointgym environment.

:class:`JointBatch` holds one :class:`~jointgym.dynamics.core.JointCore` for ``num_envs``
environments and does everything an environment does apart from the Gymnasium/SB3 plumbing:
it validates the settings, draws disturbances with a numpy ``Generator``, resets environments,
advances them by one control period, and builds observations, rewards and infos as arrays.
The single environments are a batch of one on this code (through :meth:`JointBatch.step_one`,
which returns Python values) and the vector environment and the SB3 adapter a batch of many
(:meth:`JointBatch.step`); the compiled kernel advances each environment on its own, so all three
give the same trajectory for the same scenario and actions.

A :class:`Plant` says what the batch simulates: the two-beam system or the SDOF joint, with the
active joint (the action is the normal force) or the paper's passive joint (actions ignored).
"""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from jointgym.dynamics import validation as check
from jointgym.dynamics._kernel import clip_forces
from jointgym.dynamics.core import (
    OUT_APPLIED,
    OUT_ENERGY,
    OUT_FRICTION,
    OUT_INTEGRAL,
    OUT_ROWS,
    OUT_STUCK,
    JointCore,
    reference_energy,
)
from jointgym.dynamics.fixed_step import row_products
from jointgym.dynamics.joints import PassiveLaw
from jointgym.dynamics.model import (
    LinearJointSystem,
    TwoBeamModel,
    sdof_force_vector,
    sdof_system,
)
from jointgym.dynamics.params import SDOFParams, TwoBeamParams
from jointgym.dynamics.pulse import (
    DEFAULT_AMP_RANGE,
    DEFAULT_BEAMS,
    DEFAULT_DUR_RANGE,
    DEFAULT_X_RANGE,
    NO_PULSE,
    PAPER_PULSE,
    Pulse,
    sample_pulse_arrays,
)

OBS_MODES = ("full", "normalized", "sensors")
DISTURBANCES = ("random", "paper")
#: ``log(E / E_ref)`` and the unit-energy direction use ``max(E, ENERGY_FLOOR * E_ref)``
ENERGY_FLOOR = 1e-12
#: keys of every info dict, in this order (plus the plant's outputs after ``t``)
INFO_KEYS = (
    "energy",
    "energy_ref",
    "normal_force",
    "normal_force_command",
    "friction_moment",
    "stuck",
    "J",
    "stuck_fraction",
    "mu",
)


@dataclass(frozen=True)
class Plant:
    """What a batch simulates.

    :param kind: ``"two-beam"`` or ``"sdof"``
    :param params: the physical parameters
    :param model: the two-beam model (``None`` for the SDOF joint)
    :param system: the linear model the solver steps, with the passive law's linear stiffness
    :param base_system: the model with the joint free, for ``E_ref``
    :param passive: the passive joint's law when the plant is the passive joint, else ``None``
    :param force_vector: ``G`` of unit forces ``(beams, fractions) -> (n, s)``
    :param pulse_keys: keys a pulse option may have
    :param sensor_rows: the sensors' readings as rows on the state, (q, s)
    :param sensor_names: their names
    :param output_rows: rows giving the plant's info outputs, (p, s)
    :param output_names: their names (``theta, theta_dot, y1, y2`` or ``x, x_dot``)
    """

    kind: str
    params: TwoBeamParams | SDOFParams
    model: TwoBeamModel | None
    system: LinearJointSystem
    base_system: LinearJointSystem
    passive: PassiveLaw | None
    force_vector: Callable[[np.ndarray, np.ndarray], np.ndarray]
    pulse_keys: tuple[str, ...]
    sensor_rows: np.ndarray
    sensor_names: tuple[str, ...]
    output_rows: np.ndarray
    output_names: tuple[str, ...]


def _passive_law(passive: Mapping[str, float] | None) -> PassiveLaw | None:
    if passive is None:
        return None
    if not isinstance(passive, Mapping):
        raise ValueError(f"passive must be None or a dict with keys k0, k1, alpha; got {passive!r}")
    unknown = set(passive) - {"k0", "k1", "alpha"}
    if unknown:
        raise ValueError(f"passive: unknown keys {sorted(unknown)}; allowed: k0 [N], k1 [N/m], alpha [deg]")
    return PassiveLaw(
        k0=passive.get("k0", 0.0), k1=passive.get("k1", 0.0), alpha_deg=passive.get("alpha", 0.0)
    )


def two_beam_plant(
    n_modes: int | None = None,
    params: TwoBeamParams | None = None,
    passive: Mapping[str, float] | None = None,
    **overrides: float | None,
) -> Plant:
    """The paper's two-beam system; ``overrides`` are TwoBeamParams fields (None: unchanged)."""
    if params is not None and not isinstance(params, TwoBeamParams):
        raise ValueError(f"params must be a TwoBeamParams or None, got {type(params).__name__}")
    params = params if params is not None else TwoBeamParams()
    changes = {k: v for k, v in overrides.items() if v is not None}
    if n_modes is not None:
        changes["n_modes"] = n_modes
    if changes:
        params = params.with_(**changes)
    law = _passive_law(passive)
    model = TwoBeamModel(params)
    stiffness = law.linear_stiffness(params.r) if law is not None else 0.0
    n = model.n
    C = model.output_matrix()
    zeros = np.zeros((2, 2 * n))
    rates = np.concatenate([zeros, C[:, : 2 * n]], axis=1)
    base = model.system()
    system = model.system(stiffness)
    sensors = np.vstack([C, system.D1, rates, system.D2])
    return Plant(
        kind="two-beam",
        params=params,
        model=model,
        system=system,
        base_system=base,
        passive=law,
        force_vector=model.force_vector,
        pulse_keys=("beam", "x", "amp", "dur"),
        sensor_rows=sensors,
        sensor_names=("y1", "y2", "theta", "y1_dot", "y2_dot", "theta_dot"),
        output_rows=np.vstack([system.D1, system.D2, C]),
        output_names=("theta", "theta_dot", "y1", "y2"),
    )


def sdof_plant(
    params: SDOFParams | None = None,
    passive: Mapping[str, float] | None = None,
    **overrides: float | None,
) -> Plant:
    """The SDOF joint of Eqs. 1 and 5; ``overrides`` are SDOFParams fields (None: unchanged)."""
    if params is not None and not isinstance(params, SDOFParams):
        raise ValueError(f"params must be an SDOFParams or None, got {type(params).__name__}")
    params = params if params is not None else SDOFParams()
    changes = {k: v for k, v in overrides.items() if v is not None}
    if changes:
        fields = {"m": params.m, "c": params.c, "k": params.k, "mu": params.mu, **changes}
        params = SDOFParams(**fields)
    law = _passive_law(passive)
    stiffness = law.linear_stiffness(1.0) if law is not None else 0.0
    system = sdof_system(params, stiffness)
    G = sdof_force_vector(params)

    def force_vector(beam: np.ndarray, fraction: np.ndarray) -> np.ndarray:
        return np.tile(G, (np.size(beam), 1))

    eye = np.eye(2)
    return Plant(
        kind="sdof",
        params=params,
        model=None,
        system=system,
        base_system=sdof_system(params),
        passive=law,
        force_vector=force_vector,
        pulse_keys=("amp", "dur"),
        sensor_rows=eye,
        sensor_names=("x", "x_dot"),
        output_rows=eye,
        output_names=("x", "x_dot"),
    )


def _pair(name: str, value: Any, low: float, high: float) -> tuple[float, float]:
    """A ``(low, high)`` range inside ``[low, high]`` with ``value[0] <= value[1]``."""
    try:
        a, b = value
    except (TypeError, ValueError):
        raise ValueError(
            f"{name} must be a (low, high) pair within [{low:g}, {high:g}], got {value!r}"
        ) from None
    a = check.in_range(f"{name}[0]", a, low, high)
    b = check.in_range(f"{name}[1]", b, low, high)
    if a > b:
        raise ValueError(f"{name} must have low <= high, got {value!r}")
    return a, b


class JointBatch:
    """``num_envs`` environments on one plant, as arrays. See the environments' docstrings for the
    meaning of every setting; all are validated here, before anything is built.
    """

    def __init__(
        self,
        plant: Plant,
        num_envs: int,
        *,
        N_max: float = 500.0,
        dt: float = 1e-3,
        substeps: int = 10,
        T: float = 1.0,
        obs: str = "full",
        obs_noise: float = 0.0,
        disturbance: str = "random",
        beams: Sequence[int] = DEFAULT_BEAMS,
        x_range: tuple[float, float] = DEFAULT_X_RANGE,
        amp_range: tuple[float, float] = DEFAULT_AMP_RANGE,
        dur_range: tuple[float, float] = DEFAULT_DUR_RANGE,
        mu_range: tuple[float, float] | None = None,
        actuator_tau: float = 0.0,
        force_penalty: float = 0.0,
    ) -> None:
        self.plant = plant
        self.num_envs = check.positive_int("num_envs", num_envs)
        self.N_max = check.positive("N_max", N_max)
        self.dt = check.positive("dt", dt)
        self.substeps = check.positive_int("substeps", substeps)
        self.T = check.positive("T", T)
        steps = round(self.T / self.dt)
        if steps < 1 or abs(steps * self.dt - self.T) > 1e-9 * self.T:
            raise ValueError(f"T must be a positive multiple of dt ({self.dt:g} s), got {T!r}")
        self.max_episode_steps = int(steps)
        if obs not in OBS_MODES:
            raise ValueError(f"obs must be one of {', '.join(OBS_MODES)}; got {obs!r}")
        self.obs_mode = obs
        self.obs_noise = check.nonnegative("obs_noise", obs_noise)
        if disturbance not in DISTURBANCES:
            raise ValueError(f"disturbance must be one of {', '.join(DISTURBANCES)}; got {disturbance!r}")
        self.disturbance = disturbance
        try:
            beams = tuple(beams)
        except TypeError:
            beams = ()
        if not beams or any(isinstance(b, bool) or b not in (1, 2) for b in beams):
            raise ValueError(f"beams must be a non-empty sequence of beam numbers 1 and 2, got {beams!r}")
        beams = tuple(int(b) for b in beams)
        self.beams = beams
        self.x_range = _pair("x_range", x_range, 0.0, 1.0)
        self.amp_range = _pair("amp_range", amp_range, -math.inf, math.inf)
        self.dur_range = _pair("dur_range", dur_range, 0.0, math.inf)
        self.mu_range = None if mu_range is None else _pair("mu_range", mu_range, 0.0, math.inf)
        self.actuator_tau = check.nonnegative("actuator_tau", actuator_tau)
        self.force_penalty = check.nonnegative("force_penalty", force_penalty)

        self.system = plant.system
        self.model = plant.model
        self.passive = plant.passive
        self.state_size = plant.system.size
        # Scales: the largest value a coordinate (or sensor) can take while the system holds the
        # energy E_s that the paper's pulse leaves with the joint free: sqrt(2 E_s c P^-1 c).
        paper = self._pulse_arrays([PAPER_PULSE])
        G = plant.force_vector(paper[0], paper[1])
        s = self.state_size
        self.energy_scale = float(
            reference_energy(plant.base_system, np.zeros((1, s)), G, paper[2], paper[3])[0]
        )
        P_inv = np.linalg.inv(plant.system.P)
        self.obs_scale = np.sqrt(2.0 * self.energy_scale * np.diag(P_inv))
        rows = plant.sensor_rows
        self.sensor_scale = np.sqrt(2.0 * self.energy_scale * np.einsum("ij,jk,ik->i", rows, P_inv, rows))
        self._sensor_matrix = np.ascontiguousarray((rows / self.sensor_scale[:, None]).T)
        # the kernel writes the observation itself when it is linear in x and noise-free
        self._plain_obs = obs in ("full", "sensors") and not self.obs_noise
        if self._plain_obs:
            full = obs == "full"
            obs_rows, obs_divisors = (np.eye(s), self.obs_scale) if full else (rows, self.sensor_scale)
        else:
            obs_rows = obs_divisors = None
        self.core = JointCore(
            plant.system,
            self.dt / self.substeps,
            self.num_envs,
            passive=plant.passive,
            actuator_tau=self.actuator_tau,
            output_rows=plant.output_rows,
            obs_rows=obs_rows,
            obs_divisors=obs_divisors,
        )
        self._no_command = np.zeros(self.num_envs)
        self._output_matrix = np.ascontiguousarray(plant.output_rows.T)
        self.obs_size = {"full": s, "normalized": s + 1, "sensors": rows.shape[0]}[obs]
        self.info_keys = ("t", *plant.output_names, *INFO_KEYS)
        self.steps = np.zeros(self.num_envs, dtype=np.int64)
        self.J = np.zeros(self.num_envs)
        self.command = np.zeros(self.num_envs)
        self._command_one = np.zeros(1)
        self._mu = self.core.mu.copy()  # contiguous; changes only at reset
        self._J_scale = np.ones(self.num_envs)
        # each environment's pulse: beam, location (fraction of the span), amplitude [N], duration [s]
        self._pulses = np.zeros((4, self.num_envs))

    def pulse(self, i: int) -> Pulse:
        """The pulse environment ``i`` was last reset with."""
        beam, x, amp, dur = self._pulses[:, i]
        return Pulse(int(beam), float(x), float(amp), float(dur))

    # -- actions ----------------------------------------------------------------------------------
    def normal_force(self, action: Any, shape: tuple[int, ...]) -> np.ndarray:
        """The commanded normal force (E,) from an action of ``shape``: clipped into
        ``[0, N_max]``; a wrong shape or a NaN/inf raises ``ValueError`` (nothing changes).
        Returns a new array."""
        array = action if type(action) is np.ndarray else np.asarray(action, dtype=np.float64)
        if array.shape != shape:
            raise ValueError(f"action must have shape {shape} (normal force [N]), got shape {array.shape}")
        if array.dtype not in (np.float32, np.float64) or not array.flags.c_contiguous:
            array = np.ascontiguousarray(array, dtype=np.float64)
        force = np.empty(self.num_envs)
        if not clip_forces(array, force, self.N_max):
            raise ValueError(f"action must be finite (no NaN or inf); allowed range [0, {self.N_max:g}] N")
        return force

    # -- reset ------------------------------------------------------------------------------------
    def _pulse_arrays(self, pulses: Sequence[Pulse]) -> tuple[np.ndarray, ...]:
        return (
            np.array([p.beam for p in pulses]),
            np.array([p.x for p in pulses]),
            np.array([p.amp for p in pulses], dtype=float),
            np.array([p.dur for p in pulses], dtype=float),
        )

    def _parse_pulse(self, spec: Any) -> Pulse:
        if isinstance(spec, Pulse):
            return spec
        if not isinstance(spec, Mapping):
            raise ValueError(
                f"options['pulse'] must be a dict with keys {', '.join(self.plant.pulse_keys)}, got {spec!r}"
            )
        unknown = set(spec) - set(self.plant.pulse_keys)
        if unknown:
            raise ValueError(
                f"options['pulse']: unknown keys {sorted(unknown)}; "
                f"allowed: {', '.join(self.plant.pulse_keys)}"
            )
        fields = {
            "beam": PAPER_PULSE.beam,
            "x": PAPER_PULSE.x,
            "amp": PAPER_PULSE.amp,
            "dur": PAPER_PULSE.dur,
        }
        fields.update(spec)
        if isinstance(fields["beam"], (float, np.floating)) and float(fields["beam"]) in (1.0, 2.0):
            fields["beam"] = int(fields["beam"])
        if isinstance(fields["beam"], np.integer):
            fields["beam"] = int(fields["beam"])
        return Pulse(**fields)

    def _per_env(self, name: str, value: Any, n: int) -> list[Any]:
        if isinstance(value, (list, tuple, np.ndarray)):
            if len(value) != n:
                raise ValueError(
                    f"options[{name!r}] as a list must have one entry per environment ({n}), got {len(value)}"
                )
            return list(value)
        return [value] * n

    def reset(
        self, index: np.ndarray, rng: np.random.Generator, options: Mapping[str, Any] | None = None
    ) -> tuple[np.ndarray, dict[str, np.ndarray]]:
        """Start the environments ``index`` and return their observations and infos.

        ``options``: ``pulse`` (a dict, or one per environment, ``None`` entries drawn), ``x0``
        (initial modal state, (s,) or one per environment), ``mu`` (a number or one per
        environment). Everything is validated before any state changes.
        """
        index = np.asarray(index, dtype=np.int64)
        n = len(index)
        s = self.state_size
        options = dict(options or {})
        unknown = set(options) - {"pulse", "x0", "mu"}
        if unknown:
            raise ValueError(f"reset options: unknown keys {sorted(unknown)}; allowed: pulse, x0, mu")
        pulse_specs = self._per_env("pulse", options.get("pulse"), n)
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
        given = [(i, self._parse_pulse(p)) for i, p in enumerate(pulse_specs) if p is not None]
        mu_given = options.get("mu")
        if mu_given is None:
            mu = np.full(n, np.nan)
        else:
            mu_specs = self._per_env("mu", mu_given, n)
            mu = np.array([np.nan if m is None else check.nonnegative("options['mu']", m) for m in mu_specs])
        # draws: pulses first, then friction coefficients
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
            if count and self.disturbance == "paper":
                p = PAPER_PULSE
                beam[missing], frac[missing], amp[missing], dur[missing] = p.beam, p.x, p.amp, p.dur
            elif count:
                ranges = (self.beams, self.x_range, self.amp_range, self.dur_range)
                drawn = sample_pulse_arrays(rng, count, *ranges)
                beam[missing], frac[missing], amp[missing], dur[missing] = drawn
        todo = np.isnan(mu)
        if todo.any():
            if self.mu_range is not None:
                mu[todo] = rng.uniform(self.mu_range[0], self.mu_range[1], size=int(todo.sum()))
            else:
                mu[todo] = self.system.mu
        G = self.plant.force_vector(beam, frac)
        energy_ref = reference_energy(self.plant.base_system, x0, G, amp, dur)
        if np.any(energy_ref <= 0.0):
            raise ValueError(
                "the scenario leaves no energy in the system (E_ref = 0): give a pulse with amp != 0 "
                "or a nonzero options['x0']"
            )
        self.core.reset(index, x0, G, amp, dur, mu, energy_ref)
        self._mu[index] = mu
        self._J_scale[index] = self.core.energy_ref[index] * self.T  # J = int E dt / (E_ref T)
        self.steps[index] = 0
        self.J[index] = 0.0
        self.command[index] = 0.0
        self._pulses[:, index] = beam, frac, amp, dur
        x = self.core.x[index]
        zeros = np.zeros(n)
        info = self._info(
            x,
            index,
            t=zeros,
            energy=self.core.energy[index],
            normal_force=zeros,
            command=zeros,
            friction=zeros,
            stuck=np.zeros(n, dtype=bool),
            J=zeros,
            stuck_fraction=zeros,
        )
        return self._observe(x, self.core.energy[index], self.core.energy_ref[index], rng), info

    # -- step -------------------------------------------------------------------------------------
    def step(
        self, normal_force: np.ndarray, rng: np.random.Generator
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray, dict[str, np.ndarray]]:
        """Advance every environment by one control period ``dt`` holding ``normal_force`` (E,),
        already validated and clipped (a new array the batch may keep). Returns observations,
        rewards, truncation flags, infos (new arrays every step)."""
        core = self.core
        command = normal_force if self.passive is None else self._no_command.copy()
        obs = np.empty((self.num_envs, self.obs_size), dtype=np.float32) if self._plain_obs else None
        out = core.advance_into(command, self.substeps, obs)
        self.steps += 1
        self.command = command
        cost = out[OUT_INTEGRAL] / self._J_scale
        self.J += cost
        reward = -cost
        if self.force_penalty and self.passive is None:
            reward = reward - self.force_penalty * (command / self.N_max) ** 2 * (self.dt / self.T)
        truncated = self.steps >= self.max_episode_steps
        info: dict[str, np.ndarray] = {"t": self.steps * self.dt}
        for k, name in enumerate(self.plant.output_names):
            info[name] = out[OUT_ROWS + k]
        info["energy"] = out[OUT_ENERGY]
        info["energy_ref"] = core.energy_ref.copy()
        info["normal_force"] = out[OUT_APPLIED]
        info["normal_force_command"] = command.copy()
        info["friction_moment"] = out[OUT_FRICTION]
        info["stuck"] = core.stuck.copy()
        info["J"] = self.J.copy()
        info["stuck_fraction"] = out[OUT_STUCK] / self.substeps
        info["mu"] = self._mu.copy()
        if obs is None:
            obs = self._observe(core.x, out[OUT_ENERGY], core.energy_ref, rng)
        return obs, reward, truncated, info

    def normal_force_one(self, action: Any) -> float:
        """:meth:`normal_force` for a batch of one, as a Python float (the same checks and clip)."""
        if type(action) is np.ndarray and action.shape == (1,) and action.dtype.kind == "f":
            value = float(action[0])
        else:
            value = float(self.normal_force(action, (1,))[0])
        if not math.isfinite(value):
            raise ValueError(f"action must be finite (no NaN or inf); allowed range [0, {self.N_max:g}] N")
        return min(max(value, 0.0), self.N_max)

    def step_one(self, normal_force: float, rng: np.random.Generator) -> tuple[np.ndarray, float, bool, dict]:
        """:meth:`step` for a batch of one, with a Python float force and Python values out: the
        same kernel call and the same arithmetic, so the same numbers as in any batch."""
        core = self.core
        command = self._command_one
        command[0] = normal_force if self.passive is None else 0.0
        obs = np.empty((1, self.obs_size), dtype=np.float32) if self._plain_obs else None
        out = core.advance_into(command, self.substeps, obs)
        integral, _, friction, stuck_steps, energy, applied, _, *outputs = out[:, 0].tolist()
        self.command[0] = command[0]
        steps = int(self.steps[0]) + 1
        self.steps[0] = steps
        energy_ref = float(core.energy_ref[0])
        cost = integral / (energy_ref * self.T)
        J = float(self.J[0]) + cost
        self.J[0] = J
        reward = -cost
        if self.force_penalty and self.passive is None:
            reward = reward - self.force_penalty * (command[0] / self.N_max) ** 2 * (self.dt / self.T)
        values = (
            steps * self.dt, *outputs, energy, energy_ref, applied, float(command[0]), friction,
            bool(core.stuck[0]), J, stuck_steps / self.substeps, float(self._mu[0]),
        )
        info = dict(zip(self.info_keys, values, strict=True))
        if obs is None:
            obs = self._observe(core.x, core.energy, core.energy_ref, rng)
        return obs[0], float(reward), steps >= self.max_episode_steps, info

    # -- observations and infos -------------------------------------------------------------------
    def _observe(
        self, x: np.ndarray, energy: np.ndarray, energy_ref: np.ndarray, rng: np.random.Generator
    ) -> np.ndarray:
        mode = self.obs_mode
        if mode == "sensors":
            obs = row_products(x, self._sensor_matrix)
        else:
            obs = x / self.obs_scale
            if mode == "normalized":
                safe = np.maximum(energy, ENERGY_FLOOR * energy_ref)
                obs = np.concatenate(
                    (obs * np.sqrt(self.energy_scale / safe)[:, None], np.log(safe / energy_ref)[:, None]),
                    axis=1,
                )
        if self.obs_noise:
            obs = obs + rng.normal(0.0, self.obs_noise, size=obs.shape)
        return obs.astype(np.float32)

    def _info(
        self,
        x: np.ndarray,
        index: np.ndarray | None,
        *,
        t: np.ndarray,
        energy: np.ndarray,
        normal_force: np.ndarray,
        command: np.ndarray,
        friction: np.ndarray,
        stuck: np.ndarray,
        J: np.ndarray,
        stuck_fraction: np.ndarray,
    ) -> dict[str, np.ndarray]:
        rows = slice(None) if index is None else index
        outputs = row_products(x, self._output_matrix)
        info: dict[str, np.ndarray] = {"t": np.array(t, dtype=float)}  # each entry its own array
        for k, name in enumerate(self.plant.output_names):
            info[name] = outputs[:, k]
        info["energy"] = np.array(energy, dtype=float)
        info["energy_ref"] = self.core.energy_ref[rows].copy()
        info["normal_force"] = np.array(normal_force, dtype=float)
        info["normal_force_command"] = np.array(command, dtype=float)
        info["friction_moment"] = np.array(friction, dtype=float)
        info["stuck"] = np.array(stuck, dtype=bool)
        info["J"] = np.array(J, dtype=float)
        info["stuck_fraction"] = np.array(stuck_fraction, dtype=float)
        info["mu"] = self.core.mu[rows].copy()
        return info

    @property
    def state(self) -> np.ndarray:
        """The modal states, (E, s) (a copy)."""
        return self.core.x.copy()
