"""Clipped-optimal control on a Kalman estimate (clipped-LQG): the output-feedback baseline of the
realistic tasks, Dyke et al.'s clipped-optimal control (1996) for a friction joint.

A steady-state Kalman filter on the zero-order-hold discretisation of the task's nominal model
(``jointgym.agents.observer.KalmanObserver``) estimates the modal state from the task's
readings, with the measured joint moment as the known input; the known observation delay is
compensated by propagating the estimate forward over the delayed periods with the commands
already sent; the known actuator lag is part of the design model (the applied moment a first-order state). The
clipped-optimal rule of ``clipped-lqr`` then acts on the estimate: the LQR's desired moment is
applied through friction when friction can produce it (when it dissipates), else ``N = 0``.

On a task that observes the modal state (``TwoBeam-v0``) the readings are the state itself (identity
rows, ``jointgym.agents.observer.state_readings``): clipped-LQG is then clipped-LQR behind a
Kalman filter of the observed state.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from jointgym.agents.base import as_action
from jointgym.agents.lqr import DEFAULT_R, R_MAX, R_MIN, lqr_gain, solve_care
from jointgym.agents.observer import KalmanObserver
from jointgym.dynamics import validation as check

#: ``compensate=`` values: what of the task's delay and lag the design takes into account
COMPENSATIONS = ("lag+delay", "delay", "none")
#: what the design compensates when ``compensate`` is not given
DEFAULT_COMPENSATION = COMPENSATIONS[0]


def check_lqg_settings(R: float, compensate: str,
                       allowed: tuple[str, ...] = COMPENSATIONS) -> tuple[float, str]:
    """A clipped-LQG's control weight ``R`` (in ``[R_MIN, R_MAX]``) and compensation (one of
    ``allowed``), checked; ``ValueError`` naming the setting otherwise."""
    R = check.positive("R", R, R_MIN, R_MAX)
    if compensate not in allowed:
        raise ValueError(f"compensate must be one of {', '.join(allowed)}; got {compensate!r}")
    return R, compensate


class ClippedLQGPolicy:
    """Clipped-LQG on a task's readings (a recurrent policy: its filter is the ``state`` of
    ``predict(obs, state, episode_start)``, reset at ``episode_start``).

    The filter and its noise weights are ``jointgym.agents.observer.KalmanObserver``'s.

    :param R: LQR weight on the squared moment (as ``clipped-lqr``), in ``[R_MIN, R_MAX]``
    :param compensate: ``"lag+delay"`` (default), ``"delay"`` or ``"none"``
    """

    env_kwargs: dict[str, Any] = {}

    def __init__(self, R: float = DEFAULT_R, compensate: str = DEFAULT_COMPENSATION) -> None:
        self.R, self.compensate = check_lqg_settings(R, compensate)
        self._bound = False

    # -- design ------------------------------------------------------------------------------------
    def bind(self, env: Any) -> None:
        nominal = env.nominal_model
        self.observer = KalmanObserver(compensate_delay="delay" in self.compensate, reads_state=True)
        self.observer.bind(env)
        config = nominal.config
        system = nominal.system
        self.system = system
        self.mu_r = self.observer.mu_r
        self.N_max = float(config.N_max)
        tau = config.actuator_tau if "lag" in self.compensate else 0.0
        # control: the LQR on the nominal model, with the actuator's first-order state when designed
        s = system.size
        if tau > 0:
            A_z = np.zeros((s + 1, s + 1))
            A_z[:s, :s] = system.A
            A_z[:s, s] = system.B
            A_z[s, s] = -1.0 / tau
            B_z = np.zeros((s + 1, 1))
            B_z[s, 0] = 1.0 / tau
            Q_z = np.zeros((s + 1, s + 1))
            Q_z[:s, :s] = system.P
            X = solve_care(A_z, B_z, Q_z, np.array([[self.R]]))
            self.gain = (B_z.T @ X / self.R)[0]
        else:
            self.gain = lqr_gain(system, self.R)
        self._bound = True

    def initial_state(self, n: int, x0: np.ndarray | None = None) -> dict[str, np.ndarray]:
        """The filter of ``n`` episodes (``KalmanObserver.initial_state``)."""
        return self.observer.initial_state(n, x0)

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
        state = self.observer.update(observation, state, episode_start)
        ahead, ahead_applied = self.observer.ahead(state)
        rate = ahead @ self.system.D2
        if len(self.gain) > self.system.size:  # the applied moment is a state of the design
            applied_moment = self.mu_r * ahead_applied * np.sign(rate)
            desired = -(ahead @ self.gain[:-1] + applied_moment * self.gain[-1])
        else:
            desired = -(ahead @ self.gain)
        force = np.where(desired * rate > 0.0, np.abs(desired) / self.mu_r, 0.0)
        force = np.clip(force, 0.0, self.N_max)
        return as_action(force, single), self.observer.sent(state, force)

    def commanded(self, state: dict[str, np.ndarray], force: np.ndarray) -> dict[str, np.ndarray]:
        """The filter after ``predict`` when the force [N] (n,) applied was another's."""
        return self.observer.resent(state, force)
