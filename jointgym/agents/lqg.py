"""Clipped-optimal control on a Kalman estimate (clipped-LQG): the output-feedback baseline of the
realistic tasks, Dyke et al.'s clipped-optimal control (1996) for a friction joint.

A steady-state Kalman filter on the zero-order-hold discretisation of the task's nominal model
(``env.unwrapped.nominal_model``) estimates the modal state from the task's readings, with the
measured joint moment as the known input; the known observation delay is compensated by
propagating the estimate forward over the delayed periods with the commands already sent; the
known actuator lag is part of the design model (the applied moment a first-order state). The
clipped-optimal rule of ``clipped-lqr`` then acts on the estimate: the LQR's desired moment is
applied through friction when friction can produce it (when it dissipates), else ``N = 0``.
"""

from __future__ import annotations

from typing import Any

import numpy as np
from scipy.linalg import expm, solve_continuous_are, solve_discrete_are

from jointgym.agents.base import as_action
from jointgym.agents.lqr import DEFAULT_R, R_MAX, R_MIN, lqr_gain
from jointgym.dynamics import validation as check

#: ``compensate=`` values: what of the task's delay and lag the design takes into account
COMPENSATIONS = ("lag+delay", "delay", "none")
#: the measurement noise floor (observation units) when the task's readings are noise-free
NOISE_FLOOR = 1e-3


def discretise(A: np.ndarray, B: np.ndarray, dt: float) -> tuple[np.ndarray, np.ndarray]:
    """``Ad = e^{A dt}``, ``Bd = int_0^dt e^{A s} ds B``: an input held over the period."""
    s = A.shape[0]
    block = np.zeros((s + 1, s + 1))
    block[:s, :s] = A
    block[:s, s] = B
    E = expm(block * dt)
    return E[:s, :s], E[:s, s]


class ClippedLQGPolicy:
    """Clipped-LQG on a task's readings (a recurrent policy: its filter is the ``state`` of
    ``predict(obs, state, episode_start)``, reset at ``episode_start``).

    Noise weights follow from the task: the measurement noise of reading ``i`` has the standard
    deviation ``max(obs_noise, 1e-3) * scale_i`` (the task's noise in its units); the process
    noise is a white force on every modal velocity of the size of the task's middle pulse
    amplitude times the largest mode-shape value at the pulse locations (the unknown pulse and the
    unmodelled modes are what the filter must absorb), held over one period.

    :param R: LQR weight on the squared moment (as ``clipped-lqr``), in ``[R_MIN, R_MAX]``
    :param compensate: ``"lag+delay"`` (default), ``"delay"`` or ``"none"``
    """

    env_kwargs: dict[str, Any] = {}

    def __init__(self, R: float = DEFAULT_R, compensate: str = "lag+delay") -> None:
        self.R = check.positive("R", R, R_MIN, R_MAX)
        if compensate not in COMPENSATIONS:
            raise ValueError(f"compensate must be one of {', '.join(COMPENSATIONS)}; got {compensate!r}")
        self.compensate = compensate
        self._bound = False

    # -- design ------------------------------------------------------------------------------------
    def bind(self, env: Any) -> None:
        nominal = env.nominal_model
        if nominal.sensors is None:
            raise ValueError("clipped-lqg reads sensors (obs='sensors'); on a full-state task, clipped-lqr")
        config = nominal.config
        system, rows = nominal.system, nominal.sensors
        self.system = system
        self.mu_r = nominal.mu * system.r
        self.N_max = float(config.N_max)
        self.dt = config.dt
        self.delay = config.obs_delay if "delay" in self.compensate else 0
        self.queue_length = config.obs_delay + 1
        tau = config.actuator_tau if "lag" in self.compensate else 0.0
        self.lag = float(np.exp(-self.dt / config.actuator_tau)) if config.actuator_tau > 0 else 0.0
        self.model_lag = self.lag if tau > 0 else 0.0
        self.Ad, self.Bd = discretise(system.A, system.B, self.dt)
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
        W[half:] = np.eye(half) * force * self.dt
        process = W @ W.T
        P = solve_discrete_are(self.Ad.T, self.C.T, process, noise)
        self.L = P @ self.C.T @ np.linalg.inv(self.C @ P @ self.C.T + noise)
        # control: the LQR on the nominal model, with the actuator's first-order state when designed
        if tau > 0:
            A_z = np.zeros((s + 1, s + 1))
            A_z[:s, :s] = system.A
            A_z[:s, s] = system.B
            A_z[s, s] = -1.0 / tau
            B_z = np.zeros((s + 1, 1))
            B_z[s, 0] = 1.0 / tau
            Q_z = np.zeros((s + 1, s + 1))
            Q_z[:s, :s] = system.P
            X = solve_continuous_are(A_z, B_z, Q_z, np.array([[self.R]]))
            self.gain = (B_z.T @ X / self.R)[0]
        else:
            self.gain = lqr_gain(system, self.R)
        self._bound = True

    # -- filter state ------------------------------------------------------------------------------
    def initial_state(self, n: int, x0: np.ndarray | None = None) -> dict[str, np.ndarray]:
        """The filter of ``n`` episodes at rest (or at the modal states ``x0``, (n, s)) before
        their first reading (which it corrects without a prediction: ``fresh``)."""
        s = self.system.size
        x = np.zeros((n, s)) if x0 is None else np.array(x0, dtype=float).reshape(n, s)
        return {
            "x": x, "applied": np.zeros(n), "commands": np.zeros((n, self.queue_length)),
            "fresh": np.ones(n, dtype=bool),
        }

    def _friction(self, x: np.ndarray, applied: np.ndarray) -> np.ndarray:
        """The moment the joint transmits over one period from ``x`` with the applied force: the
        implicit set-valued law at period resolution (the one that stops the slip, within the bound)."""
        free_rate = (x @ self.Ad.T) @ self.system.D2
        bound = self.mu_r * applied
        return np.clip(-free_rate / self.slip_gain, -bound, bound)

    def _next_applied(self, applied: np.ndarray, command: np.ndarray) -> np.ndarray:
        return command + (applied - command) * self.lag if self.lag else command

    def predict(
        self,
        observation: np.ndarray,
        state: Any = None,
        episode_start: np.ndarray | None = None,
        deterministic: bool = True,
    ) -> tuple[np.ndarray, dict[str, np.ndarray]]:
        """Normal force [N] (n_envs, 1) float32 and the updated filter."""
        if not self._bound:
            raise RuntimeError("ClippedLQGPolicy.bind(env) must be called before predict")
        single = np.ndim(observation) == 1
        y = np.atleast_2d(np.asarray(observation, dtype=float)) * self.scale
        n = len(y)
        if state is None:
            state = self.initial_state(n)
        else:
            state = {key: value.copy() for key, value in state.items()}
            if episode_start is not None and np.any(episode_start):
                fresh = self.initial_state(n)
                for key in state:
                    state[key][episode_start] = fresh[key][episode_start]
        x, applied, commands, fresh = state["x"], state["applied"], state["commands"], state["fresh"]
        # the period the readings describe: its command is the oldest in the queue
        applied = np.where(fresh, applied, self._next_applied(applied, commands[:, 0]))
        if self.moment_index is not None:
            moment = y[:, self.moment_index]
        else:
            moment = self._friction(x, applied)
        moment = np.where(fresh, 0.0, moment)
        prior = np.where(fresh[:, None], x, x @ self.Ad.T + np.outer(moment, self.Bd))
        innovation = y[:, self.measured] - prior @ self.C.T - np.outer(moment, self.D)
        x = prior + innovation @ self.L.T
        # forward over the delayed periods with the commands sent since
        ahead, ahead_applied = x, applied
        for k in range(1, self.delay + 1):
            ahead_applied = self._next_applied(ahead_applied, commands[:, k])
            moment = self._friction(ahead, ahead_applied)
            ahead = ahead @ self.Ad.T + np.outer(moment, self.Bd)
        rate = ahead @ self.system.D2
        if len(self.gain) > self.system.size:  # the applied moment is a state of the design
            applied_moment = self.mu_r * ahead_applied * np.sign(rate)
            desired = -(ahead @ self.gain[:-1] + applied_moment * self.gain[-1])
        else:
            desired = -(ahead @ self.gain)
        force = np.where(desired * rate > 0.0, np.abs(desired) / self.mu_r, 0.0)
        force = np.clip(force, 0.0, self.N_max)
        commands = np.concatenate([commands[:, 1:], force[:, None]], axis=1)
        new_state = {"x": x, "applied": applied, "commands": commands, "fresh": np.zeros(n, dtype=bool)}
        return as_action(force, single), new_state
