"""A steady-state Kalman filter on a task's nominal model: the estimate of the modal state from the
task's readings, shared by clipped-LQG (``jointgym.agents.lqg``) and the learned gain's
observer features (``jointgym.agents.gain``).

The filter runs on the zero-order-hold discretisation of the nominal model
(``env.unwrapped.nominal_model``: the modes the task's designer knows, its nominal friction
coefficient), with the measured joint moment as the known input (or, without a moment reading,
the moment the model's friction law transmits with the commanded force). The readings of step
``t`` describe period ``t - d`` (``d = obs_delay``); ``KalmanObserver.ahead`` propagates the
estimate over the ``d`` delayed periods with the commands already sent, so that it describes the
period the next command acts on.

Noise weights follow from the task: the measurement noise of reading ``i`` has the standard
deviation ``max(obs_noise, 1e-3) * scale_i`` (the task's noise in its units); the process noise
is a white force on every modal velocity of the size of the task's middle pulse amplitude times
the largest mode-shape value at the pulse locations (the unknown pulse and the unmodelled modes
are what the filter must absorb), held over one period.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from jointgym.agents.base import restart_rows
from jointgym.envs.sensors import SensorRows

#: the measurement noise floor (observation units) when the task's readings are noise-free
NOISE_FLOOR = 1e-3


def discretise(A: np.ndarray, B: np.ndarray, dt: float) -> tuple[np.ndarray, np.ndarray]:
    """``Ad = e^{A dt}``, ``Bd = int_0^dt e^{A s} ds B``: an input held over the period."""
    s = A.shape[0]
    block = np.zeros((s + 1, s + 1))
    block[:s, :s] = A
    block[:s, s] = B
    from scipy.linalg import expm  # scipy.linalg: only once a model is discretised

    E = expm(block * dt)
    return E[:s, :s], E[:s, s]


def state_readings(env: Any) -> Any:
    """The readings of a task that observes the modal state (``obs="full"``: ``x / obs_scale``) as
    sensor rows: the identity on the state, each divided by its scale, with no moment reading.
    ``ValueError`` for another observation (``obs="normalized"`` is not linear in the state)."""
    mode = getattr(env, "obs_mode", "full")
    if mode != "full":
        raise ValueError(f"a Kalman observer reads the task's readings or its modal state, not obs={mode!r}")
    scale = np.asarray(env.obs_scale, dtype=float)
    size = len(scale)
    return SensorRows(tuple(f"x[{i}]" for i in range(size)), np.eye(size), np.zeros(size), np.zeros(size),
                      np.zeros((size, size)), scale)


class KalmanObserver:
    """The filter of the module docstring for a batch of episodes; its state is a dict of arrays
    (``x`` the estimate of the period the readings describe, ``applied`` the force applied then
    [N], ``commands`` the last ``d + 1`` commands [N], ``fresh`` before an episode's first reading).

    :param compensate_delay: propagate ``ahead`` over the task's delay (else the estimate of
        the period the readings describe)
    :param reads_state: on a task that observes the modal state, filter it as identity readings
    """

    def __init__(self, compensate_delay: bool = True, reads_state: bool = False) -> None:
        self.compensate_delay = compensate_delay
        self.reads_state = reads_state
        self._bound = False

    def bind(self, env: Any) -> None:
        """Design the filter for ``env``'s nominal model and readings; on a task that observes the
        state, the identity readings (``state_readings``) with ``reads_state``, else ``ValueError``."""
        nominal = env.nominal_model
        if nominal.sensors is None and not self.reads_state:
            raise ValueError("a Kalman observer reads sensors (obs='sensors'); this task reads the state")
        rows = nominal.sensors if nominal.sensors is not None else state_readings(env)
        config = nominal.config
        system = nominal.system
        self.system = system
        self.size = system.size
        self.mu_r = nominal.mu * system.r
        self.delay = config.obs_delay if self.compensate_delay else 0
        self.queue_length = config.obs_delay + 1
        self.lag = math.exp(-config.dt / config.actuator_tau) if config.actuator_tau > 0 else 0.0
        self.Ad, self.Bd = discretise(system.A, system.B, config.dt)
        self.slip_gain = float(system.D2 @ self.Bd)
        # readings: the moment (if measured) is the input; the others are measurements
        moment_rows = np.flatnonzero(rows.mean_moment)
        self.moment_index = int(moment_rows[0]) if len(moment_rows) else None
        measured = np.array([i for i in range(len(rows.names)) if i != self.moment_index])
        self.measured = measured
        self.scale = rows.scale
        self.C = rows.C[measured]
        self.D = (rows.last_moment + rows.mean_moment)[measured]
        sigma = max(config.obs_noise, NOISE_FLOOR) * rows.scale[measured]
        noise = np.diag(sigma**2)
        s = system.size
        half = s // 2
        model = nominal.model
        if model is not None:
            fractions = np.linspace(config.x_range[0], config.x_range[1], 9)
            shapes = np.abs(model.force_vector(np.repeat([1, 2], 9), np.tile(fractions, 2)))
            shape_max = float(shapes.max())
        else:
            shape_max = float(np.abs(system.B).max())
        force = 0.5 * (abs(config.amp_range[0]) + abs(config.amp_range[1])) * shape_max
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
            "x": x, "applied": np.zeros(n), "commands": np.zeros((n, self.queue_length)),
            "fresh": np.ones(n, dtype=bool),
        }

    def friction(self, x: np.ndarray, applied: np.ndarray) -> np.ndarray:
        """The moment the joint transmits over one period from ``x`` with the applied force: the
        implicit set-valued law at period resolution (the one that stops the slip, within the bound)."""
        free_rate = (x @ self.Ad.T) @ self.system.D2
        bound = self.mu_r * applied
        return np.clip(-free_rate / self.slip_gain, -bound, bound)

    def next_applied(self, applied: np.ndarray, command: np.ndarray) -> np.ndarray:
        """The force applied over the next period [N]: the actuator's first-order lag."""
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
        applied = np.where(fresh, applied, self.next_applied(applied, commands[:, 0]))
        if self.moment_index is not None:
            moment = y[:, self.moment_index]
        else:
            moment = self.friction(x, applied)
        moment = np.where(fresh, 0.0, moment)
        prior = np.where(fresh[:, None], x, x @ self.Ad.T + np.outer(moment, self.Bd))
        innovation = y[:, self.measured] - prior @ self.C.T - np.outer(moment, self.D)
        x = prior + innovation @ self.L.T
        return {"x": x, "applied": applied, "commands": commands, "fresh": np.zeros(n, dtype=bool)}

    def ahead(self, state: dict[str, np.ndarray]) -> tuple[np.ndarray, np.ndarray]:
        """The estimate propagated over the compensated delay with the commands sent since, and
        the force applied then [N]: ``(x, applied)`` of the period the next command acts on."""
        ahead, ahead_applied = state["x"], state["applied"]
        commands = state["commands"]
        for k in range(1, self.delay + 1):
            ahead_applied = self.next_applied(ahead_applied, commands[:, k])
            moment = self.friction(ahead, ahead_applied)
            ahead = ahead @ self.Ad.T + np.outer(moment, self.Bd)
        return ahead, ahead_applied

    @staticmethod
    def sent(state: dict[str, np.ndarray], force: np.ndarray) -> dict[str, np.ndarray]:
        """``state`` with the command ``force`` [N] (n,) sent: the queue shifted by one period."""
        commands = np.concatenate([state["commands"][:, 1:], np.asarray(force, dtype=float)[:, None]], axis=1)
        return {**state, "commands": commands}

    @staticmethod
    def resent(state: dict[str, np.ndarray], force: np.ndarray) -> dict[str, np.ndarray]:
        """``state`` just after ``sent``, with ``force`` [N] (n,) as the command last sent instead:
        another controller drove the plant that period."""
        commands = state["commands"].copy()
        commands[:, -1] = np.asarray(force, dtype=float)
        return {**state, "commands": commands}
