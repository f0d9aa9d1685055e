"""A steady-state Kalman filter on a task's nominal model: the estimate of the modal state from the
task's readings, shared by clipped-LQG (``jointgym.agents.lqg``) and the learned gain's
observer features (``jointgym.agents.gain``), for one friction joint or several.

The filter runs on the zero-order-hold discretisation of the nominal model
(``env.unwrapped.nominal_model``: the modes the task's designer knows, its nominal friction
coefficient), with the measured joint moments as the known input (or, without moment readings,
the moments the model's friction law transmits with the commanded forces: on several joints the
box LCP of ``jointgym.dynamics.lcp_step.box_lcp`` at period resolution, on one joint its
closed form). The readings of step ``t`` describe period ``t - d`` (``d = obs_delay``);
``KalmanObserver.ahead`` propagates the estimate over the ``d`` delayed periods with the commands
already sent, so that it describes the period the next command acts on.

Noise weights follow from the task: the measurement noise of reading ``i`` has the standard
deviation ``max(obs_noise, 1e-3) * scale_i`` (the task's noise in its units); the process noise
is a white force on every modal velocity of the size of the task's middle pulse amplitude times
the largest mode-shape value at the pulse locations (the unknown pulse and the unmodelled modes
are what the filter must absorb), held over one period.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np

from jointgym.agents.base import restart_rows
from jointgym.dynamics.lcp_step import box_lcp
from jointgym.envs.sensors import SensorRows

#: the measurement noise floor (observation units) when the task's readings are noise-free
NOISE_FLOOR = 1e-3


def discretise(A: np.ndarray, B: np.ndarray, dt: float) -> tuple[np.ndarray, np.ndarray]:
    """``Ad = e^{A dt}``, ``Bd = int_0^dt e^{A s} ds B`` for the inputs (columns of ``B``, (s, p))
    held over the period."""
    s, p = B.shape
    block = np.zeros((s + p, s + p))
    block[:s, :s] = A
    block[:s, s:] = B
    from scipy.linalg import expm  # scipy.linalg: only once a model is discretised

    E = expm(block * dt)
    return E[:s, :s], E[:s, s:]


def state_readings(env: Any, joints: int) -> Any:
    """The readings of a task that observes the modal state (``obs="full"``: ``x / obs_scale``) as
    sensor rows: the identity on the state, each divided by its scale, with no moment reading at
    any of its ``joints`` friction joints. ``ValueError`` for another observation
    (``obs="normalized"`` is not linear in the state)."""
    mode = getattr(env, "obs_mode", "full")
    if mode != "full":
        raise ValueError(f"a Kalman observer reads the task's readings or its modal state, not obs={mode!r}")
    scale = np.asarray(env.obs_scale, dtype=float)
    size = len(scale)
    no_moment = np.zeros((size, joints))
    return SensorRows(tuple(f"x[{i}]" for i in range(size)), np.eye(size), no_moment, no_moment,
                      np.zeros((size, size)), scale)


@dataclass(frozen=True)
class ObserverDesign:
    """The nominal structure as a filter and a controller on it see it, for ``nF`` friction
    joints of which the first ``n_active`` are active (the others passive).

    :param A: state matrix (s, s); ``B`` the friction joints' moment inputs (s, nF)
    :param D1: the friction joints' ``theta = D1 x`` rows (nF, s); ``D2`` their ``theta_dot`` rows
    :param P: energy matrix (s, s)
    :param passive: (position among the friction joints, its ``PassiveLaw``) of each passive joint
    :param mu_r: nominal ``mu`` times the lever ``r`` [m]
    :param r: the lever [m]
    :param rows: the readings as maps on the state (moment columns: ``moment_columns``)
    :param feedthrough: each reading's coefficient of the friction moments (q, nF)
    :param moment_columns: the reading of each friction joint's mean moment, or None (no moment
        reading: the filter predicts the moments by the friction law)
    :param shape_max: the largest mode-shape value at the pulse locations (process noise)
    :param config: the task's settings (period, delay, lag, noise, pulse ranges, ``N_max``)
    :param system: the one-joint linear model (None on a structure of spans)
    """

    A: np.ndarray
    B: np.ndarray
    D1: np.ndarray
    D2: np.ndarray
    P: np.ndarray
    n_active: int
    passive: tuple[tuple[int, Any], ...]
    mu_r: float
    r: float
    rows: Any
    feedthrough: np.ndarray
    moment_columns: np.ndarray | None
    shape_max: float
    config: Any
    system: Any = None

    @property
    def size(self) -> int:
        return self.A.shape[0]


def observer_design(env: Any, reads_state: bool = False) -> ObserverDesign:
    """The ``ObserverDesign`` of ``env``'s nominal model and readings; on a task that observes the
    state, the identity readings (``state_readings``) with ``reads_state``; else ``ValueError``
    naming what the task lacks."""
    base = getattr(env, "unwrapped", env)
    nominal = getattr(base, "nominal_model", None) or base.batch.nominal_model
    config, model, rows = nominal.config, nominal.structure, nominal.readings
    if len(model.locked):
        raise ValueError("a Kalman observer's design model has no locked joints; use passive or free joints")
    A, B, P = model.matrices
    friction = model.friction
    if rows is None:
        if not reads_state:
            raise ValueError("a Kalman observer reads sensors (obs='sensors'); this task reads the state")
        rows = state_readings(base, len(friction))
    # each friction joint's mean-moment reading, or none at all (the friction law predicts them)
    measured = [np.flatnonzero(rows.mean_moment[:, k]) for k in range(len(friction))]
    columns = np.array([found[0] for found in measured]) if all(len(found) for found in measured) else None
    if columns is None and any(len(found) for found in measured):
        missing = [f"moment:{j + 1}" for j, found in zip(friction, measured, strict=True) if not len(found)]
        raise ValueError(f"a Kalman observer on several joints needs a moment reading at every friction "
                         f"joint (missing {', '.join(missing)})")
    passive = tuple((pos, model.params.passive[j]) for pos, j in enumerate(friction)
                    if model.params.kinds[j] == "passive")
    r = float(model.params.r)
    single = nominal.system if nominal.system is not model else None
    return ObserverDesign(A, B[:, friction], model.D1[friction], model.D2[friction], P, len(model.active),
                          passive, config.nominal_mu * r, r, rows, rows.last_moment + rows.mean_moment,
                          columns, _shape_max(nominal), config, single)


def _shape_max(nominal: Any) -> float:
    """The largest mode-shape value of the nominal model at the task's pulse locations (the
    SDOF joint's: its input's)."""
    model, (low, high) = nominal.model, nominal.config.x_range
    if model is None:
        return float(np.abs(nominal.system.B).max())
    spans = getattr(model.params, "n_spans", 2)
    beams = np.repeat(np.arange(1, spans + 1), 9)
    return float(np.abs(model.force_vector(beams, np.tile(np.linspace(low, high, 9), spans))).max())


class KalmanObserver:
    """The filter of the module docstring for a batch of episodes; its state is a dict of arrays
    (``x`` the estimate of the period the readings describe, ``applied`` the forces applied then
    (n, active joints) [N], ``commands`` the last ``d + 1`` commands (n, d + 1, active joints)
    [N], ``fresh`` before an episode's first reading).

    :param compensate_delay: propagate ``ahead`` over the task's delay (else the estimate of
        the period the readings describe)
    :param reads_state: on a task that observes the modal state, filter it as identity readings
    """

    def __init__(self, compensate_delay: bool = True, reads_state: bool = False) -> None:
        self.compensate_delay = compensate_delay
        self.reads_state = reads_state
        self._bound = False

    def bind(self, env: Any) -> None:
        """Design the filter for ``env``'s nominal model and readings (``observer_design``)."""
        design = observer_design(env, self.reads_state)
        config, rows = design.config, design.rows
        self.design = design
        self.system = design.system
        self.size = s = design.size
        self.n_active = design.n_active
        self.mu_r = design.mu_r
        self.delay = config.obs_delay if self.compensate_delay else 0
        self.queue_length = config.obs_delay + 1
        self.lag = math.exp(-config.dt / config.actuator_tau) if config.actuator_tau > 0 else 0.0
        self.Ad, self.Bd = discretise(design.A, design.B, config.dt)
        #: the one-joint structures: the closed form of the joint's period-resolution law (no LCP)
        self.single = design.system is not None
        self.D2 = design.D2
        self.slip_gain = -(design.D2 @ self.Bd)  # the period-resolution G of the box LCP (> 0)
        self._single_slip = float(design.D2[0] @ self.Bd[:, 0])  # one joint's D2 Bd (< 0)
        # readings: the moments (if measured) are the input; the others are measurements
        self.moment_columns = design.moment_columns
        skip = set() if design.moment_columns is None else set(design.moment_columns.tolist())
        measured = np.array([i for i in range(len(rows.names)) if i not in skip])
        self.measured = measured
        self.scale = rows.scale
        self.C = rows.C[measured]
        self.D = design.feedthrough[measured]
        sigma = max(config.obs_noise, NOISE_FLOOR) * rows.scale[measured]
        noise = np.diag(sigma**2)
        half = s // 2
        force = 0.5 * (abs(config.amp_range[0]) + abs(config.amp_range[1])) * design.shape_max
        W = np.zeros((s, half))
        W[half:] = np.eye(half) * force * config.dt
        process = W @ W.T
        from scipy.linalg import solve_discrete_are

        P = solve_discrete_are(self.Ad.T, self.C.T, process, noise)
        self.L = P @ self.C.T @ np.linalg.inv(self.C @ P @ self.C.T + noise)
        self._bound = True

    def initial_state(self, n: int, x0: np.ndarray | None = None) -> dict[str, np.ndarray]:
        """The filter of ``n`` episodes at rest (or at the modal states ``x0``, (n, s)) before
        their first reading (which it corrects without a prediction: ``fresh``)."""
        x = np.zeros((n, self.size)) if x0 is None else np.array(x0, dtype=float).reshape(n, self.size)
        return {
            "x": x, "applied": np.zeros((n, self.n_active)),
            "commands": np.zeros((n, self.queue_length, self.n_active)), "fresh": np.ones(n, dtype=bool),
        }

    def friction(self, x: np.ndarray, applied: np.ndarray) -> np.ndarray:
        """The moments (n, nF) the friction joints transmit over one period from ``x`` with the
        applied forces (n, active joints): the implicit set-valued law at period resolution (the
        moments that stop the slip, within the bounds; the passive joints' bounds from their law)."""
        if self.single:
            free_rate = (x @ self.Ad.T) @ self.D2[0]
            bound = self.mu_r * applied[:, 0]
            return np.clip(-free_rate / self._single_slip, -bound, bound)[:, None]
        bound = np.zeros((len(x), self.D2.shape[0]))
        bound[:, : self.n_active] = self.mu_r * applied
        for pos, law in self.design.passive:
            bound[:, pos] = self.mu_r * law.normal_force(x @ self.design.D1[pos], 0.0, self.design.r)
        moment, _ = box_lcp(self.slip_gain, (x @ self.Ad.T) @ self.D2.T, bound)
        return moment

    def _input(self, moment: np.ndarray, B: np.ndarray) -> np.ndarray:
        """``moment @ B.T`` (n, rows of ``B``) of the moments (n, nF); one joint's as an outer product."""
        return np.outer(moment[:, 0], B[:, 0]) if self.single else moment @ B.T

    def next_applied(self, applied: np.ndarray, command: np.ndarray) -> np.ndarray:
        """The forces applied over the next period [N]: the actuator's first-order lag."""
        return command + (applied - command) * self.lag if self.lag else command

    def update(self, observation: np.ndarray, state: Any = None,
               episode_start: np.ndarray | None = None) -> dict[str, np.ndarray]:
        """The state corrected with the readings ``observation`` (n, q) (observation units); rows
        with ``episode_start`` start afresh first (``state`` None: every row)."""
        if not self._bound:
            raise RuntimeError("KalmanObserver.bind(env) must be called before update")
        y = np.atleast_2d(np.asarray(observation, dtype=float)) * self.scale
        n = len(y)
        state = restart_rows(state, n, episode_start, self.initial_state)
        x, applied, commands, fresh = state["x"], state["applied"], state["commands"], state["fresh"]
        # the period the readings describe: its command is the oldest in the queue
        applied = np.where(fresh[:, None], applied, self.next_applied(applied, commands[:, 0]))
        if self.moment_columns is not None:
            moment = y[:, self.moment_columns]
        else:
            moment = self.friction(x, applied)
        moment = np.where(fresh[:, None], 0.0, moment)
        prior = np.where(fresh[:, None], x, x @ self.Ad.T + self._input(moment, self.Bd))
        innovation = y[:, self.measured] - prior @ self.C.T - self._input(moment, self.D)
        x = prior + innovation @ self.L.T
        return {"x": x, "applied": applied, "commands": commands, "fresh": np.zeros(n, dtype=bool)}

    def ahead(self, state: dict[str, np.ndarray]) -> tuple[np.ndarray, np.ndarray]:
        """The estimate propagated over the compensated delay with the commands sent since, and
        the forces applied then [N]: ``(x, applied)`` of the period the next command acts on."""
        ahead, ahead_applied = state["x"], state["applied"]
        commands = state["commands"]
        for k in range(1, self.delay + 1):
            ahead_applied = self.next_applied(ahead_applied, commands[:, k])
            ahead = ahead @ self.Ad.T + self._input(self.friction(ahead, ahead_applied), self.Bd)
        return ahead, ahead_applied

    @staticmethod
    def sent(state: dict[str, np.ndarray], force: np.ndarray) -> dict[str, np.ndarray]:
        """``state`` with the commands ``force`` [N] (n,) or (n, active joints) sent: the queue
        shifted by one period."""
        commands = state["commands"]
        force = np.asarray(force, dtype=float).reshape(len(commands), 1, -1)
        return {**state, "commands": np.concatenate([commands[:, 1:], force], axis=1)}

    @staticmethod
    def resent(state: dict[str, np.ndarray], force: np.ndarray) -> dict[str, np.ndarray]:
        """``state`` just after ``sent``, with ``force`` [N] (n,) or (n, active joints) as the
        commands last sent instead: another controller drove the plant that period."""
        commands = state["commands"].copy()
        commands[:, -1] = np.asarray(force, dtype=float).reshape(len(commands), -1)
        return {**state, "commands": commands}
