"""Clipped-LQG for the several-joint tasks: a steady-state Kalman filter on the task's nominal
chain model estimates the modal state from the readings, and the centralised clipped-optimal rule
of ``ClippedLQRPolicy`` acts on the estimate (the one-joint
version is ``jointgym.agents.lqg``, whose design this follows).

- Filter: the zero-order-hold discretisation of the nominal model (``x_{k+1} = Ad x_k + Bd M_k`` with
  ``M_k`` the friction joints' mean moments over period ``k``, which the task's ``moment:j``
  readings measure and the filter takes as the known input); the other readings (``theta``,
  ``theta_dot``, accelerometers) are the measurements ``z = C x + D M``. Measurement noise
  ``max(obs_noise, 1e-3) * scale_i``; process noise a white force on every modal velocity of the
  task's middle pulse amplitude times the largest mode-shape value, held over one period.
- Delay: the readings describe the period ``obs_delay`` back; the estimate is propagated forward
  over those periods with the commands sent since, the friction moments predicted by the implicit
  law at period resolution (the box LCP of ``box_lcp``).
  With ``compensate="none"`` the estimate of the delayed period is acted on as it is.
- Lag: with ``compensate="lag+delay"`` (default) the LQR's design model carries the active joints'
  applied moments as first-order states of time constant ``actuator_tau``.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np
from scipy.linalg import expm, solve_discrete_are

from jointgym.agents.base import restart_rows
from jointgym.agents.lqg import check_lqg_settings
from jointgym.agents.lqr import DEFAULT_R, solve_care
from jointgym.agents.observer import NOISE_FLOOR
from jointgym.dynamics.chain_step import box_lcp

COMPENSATIONS = ("lag+delay", "delay", "none")


def discretise(A: np.ndarray, B: np.ndarray, dt: float) -> tuple[np.ndarray, np.ndarray]:
    """``Ad = e^{A dt}``, ``Bd = int_0^dt e^{A s} ds B`` for inputs (columns of ``B``) held over ``dt``."""
    s, p = B.shape
    block = np.zeros((s + p, s + p))
    block[:s, :s] = A
    block[:s, s:] = B
    E = expm(block * dt)
    return E[:s, :s], E[:s, s:]


class ChainClippedLQG:
    """Clipped-LQG on a chain task's readings (module docstring); recurrent: the filter is the
    ``state`` of ``predict(obs, state, episode_start)``, reset where ``episode_start``.

    :param R: LQR weight on the squared moments, in ``[R_MIN, R_MAX]``
    :param compensate: ``"lag+delay"``, ``"delay"`` or ``"none"``
    """

    env_kwargs: dict[str, Any] = {}
    oracle = False

    def __init__(self, R: float = DEFAULT_R, compensate: str = COMPENSATIONS[0]) -> None:
        self.R, self.compensate = check_lqg_settings(R, compensate, COMPENSATIONS)
        self._bound = False

    def bind(self, env: Any) -> None:
        batch = env.unwrapped.batch if hasattr(env, "unwrapped") else env.batch
        nominal = batch.nominal_model
        if nominal.readings is None:
            raise ValueError("ChainClippedLQG reads the readings (obs='sensors'); on the modal state, "
                             "use clipped-lqr")
        config, model, rows = nominal.config, nominal.model, nominal.readings
        if len(model.locked):
            raise ValueError("ChainClippedLQG: the design model has no locked joints; use passive or free "
                             "joints")
        self.model = model
        A, B, P = model.matrices
        friction, active = model.friction, model.active
        self.nF, self.nA = len(friction), len(active)
        self.mu_r = config.nominal_mu * model.params.r
        self.N_max = float(config.N_max)
        self.delay = config.obs_delay
        self.ahead = self.delay if "delay" in self.compensate else 0  # periods the estimate is propagated
        self.lag = math.exp(-config.dt / config.actuator_tau) if config.actuator_tau > 0 else 0.0
        self.Ad, self.Bd = discretise(A, B[:, friction], config.dt)
        self.D2F = model.D2[friction]
        self.slip_gain = -(self.D2F @ self.Bd)  # the period-resolution G of the box LCP
        self.passive_laws = [(pos, model.params.passive[j]) for pos, j in enumerate(friction)
                             if model.params.kinds[j] == "passive"]
        self.D1F = model.D1[friction]
        moments = np.flatnonzero(rows.mean_moment)
        names = rows.names
        self.moment_columns = np.array([names.index(f"moment:{j + 1}") for j in friction])
        if not np.array_equal(np.sort(self.moment_columns), moments):
            raise ValueError("ChainClippedLQG needs a moment reading at every friction joint")
        self.measured = np.array([i for i in range(len(names)) if i not in set(moments)])
        self.scale = rows.scale
        self.C = rows.C[self.measured]
        self.D = rows.Dm[self.measured]
        sigma = max(config.obs_noise, NOISE_FLOOR) * rows.scale[self.measured]
        s, m = model.size, model.n
        fractions = np.linspace(config.x_range[0], config.x_range[1], 9)
        spans = np.repeat(np.arange(1, model.params.n_spans + 1), 9)
        shape_max = float(np.abs(model.force_vector(spans, np.tile(fractions, model.params.n_spans))).max())
        force = 0.5 * (abs(config.amp_range[0]) + abs(config.amp_range[1])) * shape_max
        W = np.zeros((s, m))
        W[m:] = np.eye(m) * force * config.dt
        cov = solve_discrete_are(self.Ad.T, self.C.T, W @ W.T, np.diag(sigma**2))
        self.L = cov @ self.C.T @ np.linalg.inv(self.C @ cov @ self.C.T + np.diag(sigma**2))
        # control: the LQR of x' = A x + B_a m_a (and the lag's m_a' = (u - m_a) / tau when designed)
        B_a = B[:, active]
        tau = config.actuator_tau if "lag" in self.compensate else 0.0
        if tau > 0:
            n = s + self.nA
            A_z = np.zeros((n, n))
            A_z[:s, :s], A_z[:s, s:] = A, B_a
            A_z[s:, s:] = -np.eye(self.nA) / tau
            B_z = np.zeros((n, self.nA))
            B_z[s:] = np.eye(self.nA) / tau
            Q_z = np.zeros((n, n))
            Q_z[:s, :s] = P
            X = solve_care(A_z, B_z, Q_z, self.R * np.eye(self.nA))
            self.gain = B_z.T @ X / self.R
        else:
            X = solve_care(A, B_a, P, self.R * np.eye(self.nA))
            self.gain = B_a.T @ X / self.R
        self._bound = True

    def initial_state(self, n: int) -> dict[str, np.ndarray]:
        return {"x": np.zeros((n, self.model.size)), "applied": np.zeros((n, self.nA)),
                "commands": np.zeros((n, self.delay + 1, self.nA)), "fresh": np.ones(n, dtype=bool)}

    def _next_applied(self, applied: np.ndarray, command: np.ndarray) -> np.ndarray:
        return command + (applied - command) * self.lag if self.lag else command

    def _friction(self, x: np.ndarray, applied: np.ndarray) -> np.ndarray:
        """The friction joints' moments over one period from ``x`` (the implicit law, period resolution)."""
        bound = np.zeros((len(x), self.nF))
        bound[:, : self.nA] = self.mu_r * applied
        r = self.model.params.r
        for pos, law in self.passive_laws:
            bound[:, pos] = self.mu_r * law.normal_force(x @ self.D1F[pos], 0.0, r)
        moment, _ = box_lcp(self.slip_gain, (x @ self.Ad.T) @ self.D2F.T, bound)
        return moment

    def predict(self, observation: np.ndarray, state: Any = None, episode_start: np.ndarray | None = None,
                deterministic: bool = True) -> tuple[np.ndarray, dict[str, np.ndarray]]:
        if not self._bound:
            raise RuntimeError("ChainClippedLQG.bind(env) must be called before predict")
        single = np.ndim(observation) == 1
        y = np.atleast_2d(np.asarray(observation, dtype=float)) * self.scale
        n = len(y)
        state = restart_rows(state, n, episode_start, self.initial_state)
        x, applied, commands, fresh = state["x"], state["applied"], state["commands"], state["fresh"]
        applied = np.where(fresh[:, None], applied, self._next_applied(applied, commands[:, 0]))
        moment = np.where(fresh[:, None], 0.0, y[:, self.moment_columns])
        prior = np.where(fresh[:, None], x, x @ self.Ad.T + moment @ self.Bd.T)
        x = prior + (y[:, self.measured] - prior @ self.C.T - moment @ self.D.T) @ self.L.T
        ahead, ahead_applied = x, applied
        for k in range(1, self.ahead + 1):
            ahead_applied = self._next_applied(ahead_applied, commands[:, k])
            ahead = ahead @ self.Ad.T + self._friction(ahead, ahead_applied) @ self.Bd.T
        active_pos = slice(0, self.nA)
        rate = ahead @ self.D2F[active_pos].T
        s = self.model.size
        if self.gain.shape[1] > s:  # the applied moments are states of the design
            applied_moment = self.mu_r * ahead_applied * np.sign(rate)
            desired = -(ahead @ self.gain[:, :s].T + applied_moment @ self.gain[:, s:].T)
        else:
            desired = -(ahead @ self.gain.T)
        force = np.where(desired * rate > 0.0, np.abs(desired) / self.mu_r, 0.0)
        force = np.clip(force, 0.0, self.N_max)
        commands = np.concatenate([commands[:, 1:], force[:, None, :]], axis=1)
        new_state = {"x": x, "applied": applied, "commands": commands, "fresh": np.zeros(n, dtype=bool)}
        force = force.astype(np.float32)
        return (force[0] if single else force), new_state

    @staticmethod
    def commanded(state: dict[str, np.ndarray], force: np.ndarray) -> dict[str, np.ndarray]:
        """The filter after ``predict`` when the forces [N] (n, active joints) applied were
        another's: the last command of its queue replaced."""
        commands = state["commands"].copy()
        commands[:, -1] = np.asarray(force, dtype=float).reshape(len(commands), -1)
        return {**state, "commands": commands}
