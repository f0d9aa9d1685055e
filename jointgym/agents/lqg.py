"""Clipped-optimal control on a Kalman estimate (clipped-LQG): the output-feedback baseline of the
realistic tasks, Dyke et al.'s clipped-optimal control (1996) for friction joints, on one active
joint or centralised over several.

A steady-state Kalman filter on the zero-order-hold discretisation of the task's nominal model
(``jointgym.agents.observer.KalmanObserver``) estimates the modal state from the task's
readings, with the measured joint moments as the known input; the known observation delay is
compensated by propagating the estimate forward over the delayed periods with the commands
already sent; the known actuator lag is part of the design model (the applied moments first-order
states of time constant ``actuator_tau``). The clipped-optimal rule of ``clipped-lqr`` then acts
on the estimate: each active joint's desired LQR moment is applied through friction when friction
can produce it (when it dissipates), else ``N = 0``.

On a task that observes the modal state (``TwoBeam-v0``) the readings are the state itself (identity
rows, ``jointgym.agents.observer.state_readings``): clipped-LQG is then clipped-LQR behind a
Kalman filter of the observed state, on one joint or several. On several joints with readings
it needs a moment reading at every friction joint; the passive joints' friction enters the
filter's prediction.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from jointgym.agents.base import as_action
from jointgym.agents.lqr import DEFAULT_R, R_MAX, R_MIN, solve_care
from jointgym.agents.observer import KalmanObserver
from jointgym.dynamics import validation as check

#: ``compensate=`` values: what of the task's delay and lag the design takes into account
COMPENSATIONS = ("lag+delay", "delay", "none")
#: what the design compensates when ``compensate`` is not given
DEFAULT_COMPENSATION = COMPENSATIONS[0]


def lag_design(A: np.ndarray, B: np.ndarray, P: np.ndarray, tau: float) -> tuple[np.ndarray, ...]:
    """``(A_z, B_z, Q_z)`` of ``x' = A x + B m``, ``m' = (u - m) / tau``: the design model with the
    applied moments ``m`` (one per column of ``B``) as first-order states, the state cost ``P``."""
    s, p = B.shape
    A_z = np.zeros((s + p, s + p))
    A_z[:s, :s], A_z[:s, s:] = A, B
    A_z[s:, s:] = -np.eye(p) / tau
    B_z = np.zeros((s + p, p))
    B_z[s:] = np.eye(p) / tau
    Q_z = np.zeros((s + p, s + p))
    Q_z[:s, :s] = P
    return A_z, B_z, Q_z


class ClippedLQGPolicy:
    """Clipped-LQG on a task's readings (a recurrent policy: its filter is the ``state`` of
    ``predict(obs, state, episode_start)``, reset at ``episode_start``).

    The filter and its noise weights are ``jointgym.agents.observer.KalmanObserver``'s.

    :param R: LQR weight on the squared moments (as ``clipped-lqr``), in ``[R_MIN, R_MAX]``
    :param compensate: ``"lag+delay"`` (default), ``"delay"`` or ``"none"``
    """

    env_kwargs: dict[str, Any] = {}
    oracle = False

    def __init__(self, R: float = DEFAULT_R, compensate: str = DEFAULT_COMPENSATION) -> None:
        self.R = check.positive("R", R, R_MIN, R_MAX)
        if compensate not in COMPENSATIONS:
            raise ValueError(f"compensate must be one of {', '.join(COMPENSATIONS)}; got {compensate!r}")
        self.compensate = compensate
        self._bound = False

    # -- design ------------------------------------------------------------------------------------
    def bind(self, env: Any) -> None:
        observer = KalmanObserver(compensate_delay="delay" in self.compensate, reads_state=True)
        observer.bind(env)
        self.observer = observer
        design = observer.design
        self.mu_r = observer.mu_r
        self.N_max = float(design.config.N_max)
        self.nA = design.n_active
        self.rate_rows = design.D2[: self.nA]
        tau = design.config.actuator_tau if "lag" in self.compensate else 0.0
        # control: the LQR on the nominal model, with the actuators' first-order states when designed
        B_a = design.B[:, : self.nA]
        A, B, Q = lag_design(design.A, B_a, design.P, tau) if tau > 0 else (design.A, B_a, design.P)
        X = solve_care(A, B, Q, self.R * np.eye(self.nA))
        self.gain = B.T @ X / self.R
        self._bound = True

    def initial_state(self, n: int, x0: np.ndarray | None = None) -> dict[str, np.ndarray]:
        """The filter of ``n`` episodes (``KalmanObserver.initial_state``)."""
        return self.observer.initial_state(n, x0)

    def desired_moments(self, ahead: np.ndarray, applied: np.ndarray, rate: np.ndarray) -> np.ndarray:
        """The LQR's moments (n, active joints) [N m] on the estimate ``ahead`` (and, when the lag
        is designed, the applied moments the forces ``applied`` transmit against ``rate``)."""
        s = ahead.shape[1]
        if self.gain.shape[1] > s:  # the applied moments are states of the design
            applied_moment = self.mu_r * applied * np.sign(rate)
            return -(ahead @ self.gain[:, :s].T + applied_moment @ self.gain[:, s:].T)
        return -(ahead @ self.gain.T)

    def predict(
        self,
        observation: np.ndarray,
        state: Any = None,
        episode_start: np.ndarray | None = None,
        deterministic: bool = True,
    ) -> tuple[np.ndarray, dict[str, np.ndarray]]:
        """Normal forces [N] (n_envs, active joints) float32 and the updated filter."""
        if not self._bound:
            raise RuntimeError("ClippedLQGPolicy.bind(env) must be called before predict")
        single = np.ndim(observation) == 1
        state = self.observer.update(observation, state, episode_start)
        ahead, ahead_applied = self.observer.ahead(state)
        rate = ahead @ self.rate_rows.T
        desired = self.desired_moments(ahead, ahead_applied, rate)
        force = np.where(desired * rate > 0.0, np.abs(desired) / self.mu_r, 0.0)
        force = np.clip(force, 0.0, self.N_max)
        return as_action(force, single), self.observer.sent(state, force)

    def commanded(self, state: dict[str, np.ndarray], force: np.ndarray) -> dict[str, np.ndarray]:
        """The filter after ``predict`` when the forces [N] (n,) or (n, active joints) applied
        were another's."""
        return self.observer.resent(state, force)
