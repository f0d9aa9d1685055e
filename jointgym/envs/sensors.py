"""What a real joint measures: the sensor catalogue and the readings as linear maps.

A reading is ``y = C x + d_u u + d_m m + d_F F`` at the end of a control period, with ``x`` the
modal state (Eq. 18), ``u`` the joint moment over the last solver step (friction plus the passive
joint's ``Sgn(theta)`` term), ``m`` the friction moment averaged over the control period and ``F``
the pulse force averaged over the last solver step. The catalogue (two-beam plant):

- ``theta`` [rad], ``theta_dot`` [rad/s]: the joint's encoder (``D1 x``, ``D2 x``, Eq. 23);
- ``moment`` [N m]: the friction moment averaged over the last control period (an anti-aliased
  torque sensor);
- ``disp:B:X`` [m], ``vel:B:X`` [m/s]: transverse displacement and velocity of beam ``B`` at the
  fraction ``X`` of its span (Eq. 9);
- ``acc:B:X`` [m/s^2]: its absolute acceleration ``v . x'`` with ``x' = A x + B u + G F`` (Eq. 20),
  the joint moment's and the pulse's direct terms included.

The SDOF joint has ``x`` [m], ``x_dot`` [m/s] and ``moment`` [N]. A structure of spans with
several joints (``structure_readings``) reads ``theta:j``, ``theta_dot:j`` and ``moment:j`` at every
friction joint ``j`` and ``acc:s`` at ``ACCELEROMETER_AT`` of every span ``s``.

Every reading is divided by a fixed scale of its size for the default pulses: its peak over the
episode while the structure rings freely (joint free) after the paper's pulse (25 N for 10 ms at
0.25 L1), sampled every control period; for ``moment``, the peak of the moment that would hold the
joint along that response (the most a joint could be asked to transmit). ``free_response_scales``
computes them; the task's nominal model carries the same scales. On a structure of spans a
reading ``c . x`` is divided by ``sqrt(2 E_s c P^-1 c)`` (the most it can take while the structure
holds the energy ``E_s`` the paper's pulse leaves) and a moment by ``mu r N_max``.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from scipy.linalg import expm

from jointgym.dynamics.fixed_step import row_products
from jointgym.dynamics.model import LinearJointSystem, TwoBeamModel
from jointgym.dynamics.structure import StructureModel

#: the reading kinds of the two-beam plant and of the SDOF joint
TWO_BEAM_KINDS = ("theta", "theta_dot", "moment", "disp", "vel", "acc")
SDOF_KINDS = ("x", "x_dot", "moment")
#: ``obs="sensors"`` without ``sensors``: the collocated readings of ``TwoBeam-v0`` (y1, y2, theta
#: and their rates)
DEFAULT_TWO_BEAM_SENSORS = ("disp:1:0.25", "disp:2:0.75", "theta", "vel:1:0.25", "vel:2:0.75", "theta_dot")
DEFAULT_SDOF_SENSORS = ("x", "x_dot")
#: the points of the plant's info outputs ``y1, y2`` and ``acc1, acc2``: (beam, fraction of the span)
OUTPUT_POINTS = ((1, 0.25), (2, 0.75))
#: where each span's accelerometer sits on a structure of spans (fraction of the span), as Field's
#: ``acc:1:0.25``
ACCELEROMETER_AT = 0.25


@dataclass(frozen=True)
class Sensor:
    """One reading: ``kind``, and for a point reading its ``beam`` (1 or 2) and span ``fraction``."""

    name: str
    kind: str
    beam: int = 0
    fraction: float = 0.0


def parse_sensor(name: object, plant_kind: str) -> Sensor:
    """A catalogue name (``"theta"``, ``"acc:1:0.25"``...) as a ``Sensor``; ``ValueError``
    naming what is allowed otherwise."""
    kinds = TWO_BEAM_KINDS if plant_kind == "two-beam" else SDOF_KINDS
    allowed = (
        "theta, theta_dot, moment, disp:B:X, vel:B:X, acc:B:X (B = 1 or 2, 0 < X < 1)"
        if plant_kind == "two-beam"
        else "x, x_dot, moment"
    )
    if not isinstance(name, str):
        raise ValueError(f"sensors: each entry must be a name ({allowed}), got {name!r}")
    kind, *point = name.split(":")
    if kind not in kinds or (kind in ("disp", "vel", "acc")) != bool(point):
        raise ValueError(f"sensors: unknown sensor {name!r}; allowed: {allowed}")
    if not point:
        return Sensor(name, kind)
    if len(point) != 2:
        raise ValueError(f"sensors: {name!r} must be {kind}:B:X (beam B = 1 or 2, span fraction 0 < X < 1)")
    beam_text, fraction_text = point
    if beam_text not in ("1", "2"):
        raise ValueError(f"sensors: {name!r}: the beam must be 1 or 2, got {beam_text!r}")
    try:
        fraction = float(fraction_text)
    except ValueError:
        fraction = float("nan")
    if not 0.0 < fraction < 1.0:
        raise ValueError(f"sensors: {name!r}: the span fraction must be in (0, 1), got {fraction_text!r}")
    return Sensor(name, kind, int(beam_text), fraction)


@dataclass(frozen=True)
class SensorRows:
    """The readings of a sensor tuple as linear maps on one system's state (physical units).

    A reading is ``C x + L u + M m + v . G F``: ``u`` the friction joints' moments over the last
    solver step (friction plus a passive joint's ``Sgn(theta)`` term), ``m`` their friction moments
    averaged over the control period (one friction joint, or several: ``jointgym.envs.chain``).

    :param names: the sensor names, in observation order
    :param C: state rows (q, s)
    :param last_moment: ``L``, the coefficients of the joint moments over the last solver step (q, nF)
    :param mean_moment: ``M``, the coefficients of the friction moments averaged over the control
        period (q, nF)
    :param pulse_rows: rows ``v`` (q, s) whose ``v . G F`` is the pulse's direct term
    :param scale: each reading's divisor (q,)
    """

    names: tuple[str, ...]
    C: np.ndarray
    last_moment: np.ndarray
    mean_moment: np.ndarray
    pulse_rows: np.ndarray
    scale: np.ndarray

    def subset(self, names: Sequence[str]) -> SensorRows:
        """These readings' rows of ``names`` (each one of ``self.names``), in that order."""
        rows = [self.names.index(name) for name in names]
        return SensorRows(tuple(names), self.C[rows], self.last_moment[rows], self.mean_moment[rows],
                          self.pulse_rows[rows], self.scale[rows])

    @property
    def state_linear(self) -> bool:
        """True when every reading is a function of the state alone (no moment, no acceleration)."""
        return not (self.last_moment.any() or self.mean_moment.any() or self.pulse_rows.any())


def sensor_rows(
    names: Sequence[str],
    plant_kind: str,
    system: LinearJointSystem,
    model: TwoBeamModel | None,
    scale: np.ndarray | None = None,
) -> SensorRows:
    """``SensorRows`` of ``names`` on ``system`` (and its ``model``, for point readings).

    :param scale: the readings' divisors (default 1: physical units; see ``free_response_scales``)
    """
    s = system.size
    q = len(names)
    C = np.zeros((q, s))
    last = np.zeros((q, 1))
    mean = np.zeros((q, 1))
    pulse = np.zeros((q, s))
    half = s // 2
    for i, name in enumerate(names):
        sensor = parse_sensor(name, plant_kind)
        if sensor.kind in ("theta", "x"):
            C[i] = system.D1
        elif sensor.kind in ("theta_dot", "x_dot"):
            C[i] = system.D2
        elif sensor.kind == "moment":
            mean[i, 0] = 1.0
        else:
            assert model is not None
            shapes = model.structure.point_row(sensor.beam - 1, sensor.fraction)
            row = np.concatenate([shapes, np.zeros(half)])
            if sensor.kind == "disp":
                C[i] = row
            else:
                velocity = np.concatenate([np.zeros(half), row[:half]])
                if sensor.kind == "vel":
                    C[i] = velocity
                else:
                    C[i] = velocity @ system.A
                    last[i, 0] = velocity @ system.B
                    pulse[i] = velocity
    if scale is None:
        scale = np.ones(q)
    return SensorRows(tuple(names), C, last, mean, pulse, np.asarray(scale, dtype=float))


def free_response_scales(
    rows: SensorRows, free_system: LinearJointSystem, x_start: np.ndarray, dt: float, steps: int
) -> np.ndarray:
    """Each reading's scale: its peak over ``steps`` control periods of ``dt`` after the state
    ``x_start``, the larger of the two extremes of the joint: free (``free_system``, the beams
    uncoupled) and locked (Eq. 31, the beams moving as one, held by the moment
    ``-(D2 A x) / (D2 B)``, which an accelerometer's direct term carries). A ``moment`` reading
    takes the peak of that holding moment along both responses."""
    locked = free_system.A - np.outer(free_system.B, free_system.D2 @ free_system.A) / free_system.slip_gain
    holding = -(free_system.D2 @ free_system.A) / free_system.slip_gain
    peak = np.zeros(len(rows.names))
    last, mean = rows.last_moment[:, 0], rows.mean_moment[:, 0]  # the one friction joint's
    for A in (free_system.A, locked):
        step = expm(A * dt)
        x = np.asarray(x_start, dtype=float)
        for _ in range(steps):
            state_part = rows.C @ x if A is free_system.A else rows.C @ x + last * (holding @ x)
            values = np.abs(state_part) + np.abs(mean * (holding @ x))
            peak = np.maximum(peak, values)
            x = step @ x
    if not np.all(np.isfinite(peak)) or np.any(peak <= 0.0):
        raise ValueError(f"sensors: a reading never moves after the paper's pulse ({rows.names})")
    return peak


def readings(
    rows: SensorRows,
    state_values: np.ndarray,
    last_moment: np.ndarray,
    mean_moment: np.ndarray,
    pulse_term: np.ndarray,
) -> np.ndarray:
    """The scaled readings (E, q) from their state part ``C x`` (E, q), the moments (E, nF) (or
    (E,) on one friction joint) and each environment's pulse term ``(pulse_rows . G) F`` (E, q)."""
    n, joints = len(state_values), rows.last_moment.shape[1]
    values = state_values + row_products(np.reshape(last_moment, (n, joints)), rows.last_moment.T)
    values = values + row_products(np.reshape(mean_moment, (n, joints)), rows.mean_moment.T) + pulse_term
    return values / rows.scale


def energy_scales(energy: float, P: np.ndarray, rows: np.ndarray | None = None) -> np.ndarray:
    """``sqrt(2 E c P^-1 c)`` for each row ``c`` of ``rows`` (default the state's coordinates,
    ``sqrt(2 E diag(P^-1))``): the largest value ``c . x`` takes while the structure, of energy
    matrix ``P``, holds the energy ``E`` [J]."""
    P_inv = np.linalg.inv(P)
    if rows is None:
        return np.sqrt(2.0 * energy * np.diag(P_inv))
    return np.sqrt(2.0 * energy * np.einsum("ij,jk,ik->i", rows, P_inv, rows))


def structure_sensor_names(kinds: Sequence[str], n_spans: int) -> tuple[str, ...]:
    """The catalogue of a structure of spans with joints of ``kinds``: ``theta:j``,
    ``theta_dot:j``, ``moment:j`` for each friction joint ``j`` (1-based) in the structure's
    friction order (the active joints, then the passive ones), then ``acc:s`` for each span ``s``;
    ``obs="sensors"`` reads them all unless ``sensors`` names some."""
    joints = [j + 1 for kind in ("active", "passive") for j, k in enumerate(kinds) if k == kind]
    return (*(f"{kind}:{j}" for j in joints for kind in ("theta", "theta_dot", "moment")),
            *(f"acc:{span}" for span in range(1, n_spans + 1)))


def structure_readings(model: StructureModel, energy_scale: float, moment_scale: float) -> SensorRows:
    """Every reading of a structure of spans (``structure_sensor_names``, in that order) and their
    scales: ``theta:j``, ``theta_dot:j``, ``moment:j`` per friction joint, then ``acc:s`` at
    ``ACCELEROMETER_AT`` of each span, each divided by ``sqrt(2 E_s c P^-1 c)`` for a reading
    ``c . x`` (``moment_scale`` for a moment)."""
    A, B, P = model.matrices
    s, m = model.size, model.n
    names, C, Dm, Dg, mean = [], [], [], [], []
    nF = len(model.friction)
    for pos, j in enumerate(model.friction):
        for kind, row in (("theta", model.D1[j]), ("theta_dot", model.D2[j])):
            names.append(f"{kind}:{j + 1}")
            C.append(row)
            Dm.append(np.zeros(nF))
            Dg.append(np.zeros(s))
            mean.append(False)
        names.append(f"moment:{j + 1}")
        C.append(np.zeros(s))
        unit = np.zeros(nF)
        unit[pos] = 1.0
        Dm.append(unit)
        Dg.append(np.zeros(s))
        mean.append(True)
    for span in range(model.params.n_spans):
        c = np.zeros(s)
        c[m:] = model.point_row(span, ACCELEROMETER_AT)
        names.append(f"acc:{span + 1}")
        C.append(c @ A)  # the acceleration c . q'' = c . (A x + B M + G F) on the velocity rows
        Dm.append(c @ B[:, model.friction])
        Dg.append(c)
        mean.append(False)
    C, Dm, mean = np.array(C), np.array(Dm), np.array(mean)
    scale = energy_scales(energy_scale, P, C)
    scale[mean] = moment_scale
    return SensorRows(tuple(names), C, Dm * ~mean[:, None], Dm * mean[:, None], np.array(Dg), scale)
