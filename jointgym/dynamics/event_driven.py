"""Event-driven reference solver for single runs (validation and ``jointgym simulate --exact``).

Each slip phase is integrated with a high-order Runge-Kutta method (DOP853) and stopped where the
slip rate reaches zero (and where ``theta`` crosses zero, where the passive law's ``Sgn(theta)``
jumps and the normal-force laws have a kink). There the holding moment (equivalent control, the
moment that keeps ``theta_ddot = 0``) decides: if it is within ``mu r N`` the joint sticks,
otherwise it slips in the direction the holding moment cannot prevent. A stuck phase follows the
constrained dynamics of Eq. 31 and ends when the holding moment reaches ``mu r N``. The work done
by friction, structural damping and the disturbance is integrated alongside, so the energy
balance ``E(t) - E(0) = W_disturbance - W_friction - W_damping`` can be checked.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.integrate import solve_ivp

from jointgym.dynamics import validation as check
from jointgym.dynamics.joints import JointLaw
from jointgym.dynamics.model import LinearJointSystem


@dataclass
class ExactResult:
    """Samples of an event-driven run at the requested times.

    Arrays have one entry per sample time: ``x`` (K, s), ``normal_force`` [N],
    ``friction_moment`` [N m], ``stuck`` (bool), ``energy`` [J] and the cumulative works [J].
    ``events`` lists ``(t, kind)`` with kind ``"stick"``, ``"slip"``, ``"reverse"`` or ``"zero"``.
    """

    t: np.ndarray
    x: np.ndarray
    normal_force: np.ndarray
    friction_moment: np.ndarray
    stuck: np.ndarray
    energy: np.ndarray
    work_friction: np.ndarray
    work_damping: np.ndarray
    work_disturbance: np.ndarray
    events: list[tuple[float, str]]


def simulate_exact(
    system: LinearJointSystem,
    law: JointLaw,
    G: np.ndarray,
    amp: float,
    dur: float,
    x0: np.ndarray,
    t_end: float,
    t_eval: np.ndarray,
    rtol: float = 1e-10,
    atol: float = 1e-13,
    max_events: int = 200_000,
) -> ExactResult:
    """Simulate one run of ``system`` with the joint ``law`` and a pulse ``amp G`` on ``[0, dur)``.

    ``system`` must already contain the law's linear stiffness (``law.linear_stiffness``).
    """
    t_end = check.positive("t_end", t_end)
    t_eval = np.asarray(t_eval, dtype=float)
    sys = system
    s = sys.size
    r, mu = sys.r, sys.mu
    G = np.asarray(G, dtype=float)
    A, B, P, Q, D1, D2 = sys.A, sys.B, sys.P, sys.Q, sys.D1, sys.D2
    A_locked = sys.locked_matrix
    G_locked = sys.locked_forcing(G)
    power_row = G @ P
    conservative_gain = float(law.conservative_moment(1.0, r))

    def force_at(t: float) -> float:
        return amp if t < dur else 0.0

    def decide(x: np.ndarray, force: float) -> tuple[str, int]:
        theta = float(D1 @ x)
        sign_theta = float(np.sign(theta))
        need = float(sys.holding_moment(x, force * G)) - conservative_gain * sign_theta
        bound = mu * r * float(law.normal_force(theta, 0.0, r))
        if abs(need) < bound:
            return "stuck", 0
        return "slip", 1 if need > 0 else -1

    def slip_rhs(direction: int, sign_theta: float, force: float):
        conservative = conservative_gain * sign_theta

        def rhs(t, y):
            x = y[:s]
            theta = D1 @ x
            theta_dot = D2 @ x
            friction = direction * mu * r * law.normal_force(theta, theta_dot, r)
            dx = A @ x + B * (conservative + friction) + G * force
            return np.concatenate(
                [dx, [friction * theta_dot, x @ Q @ x, force * (power_row @ x)]]
            )

        return rhs

    def stuck_rhs(force: float):
        def rhs(t, y):
            x = y[:s]
            dx = A_locked @ x + G_locked * force
            return np.concatenate([dx, [0.0, x @ Q @ x, force * (power_row @ x)]])

        return rhs

    boundaries = sorted({b for b in (dur, t_end) if 0.0 < b <= t_end})
    t = 0.0
    y = np.concatenate([np.asarray(x0, dtype=float), np.zeros(3)])
    theta_dot0 = float(D2 @ y[:s])
    force = force_at(0.0)
    if abs(theta_dot0) <= 1e-14 * max(1.0, float(np.abs(y[:s]).max())):
        y[:s] -= D2 * (theta_dot0 / (D2 @ D2))
        mode, direction = decide(y[:s], force)
    else:
        mode, direction = "slip", int(np.sign(theta_dot0))
    samples_y = np.zeros((len(t_eval), s + 3))
    samples_mode = np.zeros(len(t_eval), dtype=bool)
    samples_dir = np.zeros(len(t_eval))
    samples_sign = np.zeros(len(t_eval))
    filled = np.zeros(len(t_eval), dtype=bool)
    events: list[tuple[float, str]] = []
    count = 0
    just_crossed_zero = False
    while t < t_end - 1e-15:
        count += 1
        if count > max_events:
            raise RuntimeError(f"event-driven solver: more than {max_events} events before t_end")
        stop = next(b for b in boundaries if b > t + 1e-15)
        force = force_at(t)
        theta = float(D1 @ y[:s])
        if mode == "stuck":
            rhs = stuck_rhs(force)
            theta_fixed = theta
            sign_theta = float(np.sign(theta_fixed))
            bound = mu * r * float(law.normal_force(theta_fixed, 0.0, r))

            def breakaway(t_, y_, _bound=bound, _force=force, _sign=sign_theta):
                need = sys.holding_moment(y_[:s], _force * G) - conservative_gain * _sign
                return _bound - abs(need)

            breakaway.terminal = True
            breakaway.direction = -1
            event_list = [breakaway]
        else:
            if just_crossed_zero or theta == 0.0:
                sign_theta = float(direction)
            else:
                sign_theta = float(np.sign(theta))
            rhs = slip_rhs(direction, sign_theta, force)

            def rest(t_, y_):
                return D2 @ y_[:s]

            rest.terminal = True
            rest.direction = -direction
            event_list = [rest]
            if direction * theta < 0 and not just_crossed_zero:

                def zero(t_, y_):
                    return D1 @ y_[:s]

                zero.terminal = True
                zero.direction = direction
                event_list.append(zero)
        sol = solve_ivp(
            rhs, (t, stop), y, method="DOP853", rtol=rtol, atol=atol, events=event_list,
            dense_output=True, max_step=max(stop - t, 1e-9), first_step=None,
        )
        if sol.status == -1:
            raise RuntimeError(f"event-driven solver failed at t={t:.6g}: {sol.message}")
        t_new = float(sol.t[-1])
        take = (~filled) & (t_eval <= t_new + 1e-15) & (t_eval >= t - 1e-15)
        if take.any():
            samples_y[take] = sol.sol(np.clip(t_eval[take], t, t_new)).T
            samples_mode[take] = mode == "stuck"
            samples_dir[take] = direction
            samples_sign[take] = sign_theta
            filled |= take
        y = sol.y[:, -1].copy()
        t = t_new
        just_crossed_zero = False
        if sol.status == 1:
            fired = [i for i, te in enumerate(sol.t_events) if len(te)]
            which = event_list[fired[0]].__name__
            if which == "zero":
                y[:s] -= D1 * ((D1 @ y[:s]) / (D1 @ D1))
                events.append((t, "zero"))
                just_crossed_zero = True
                continue
            if which == "rest":
                y[:s] -= D2 * ((D2 @ y[:s]) / (D2 @ D2))
                mode, direction = decide(y[:s], force_at(t))
                events.append((t, "stick" if mode == "stuck" else "reverse"))
                continue
            # breakaway from sticking
            need = float(sys.holding_moment(y[:s], force * G)) - conservative_gain * sign_theta
            mode, direction = "slip", 1 if need > 0 else -1
            events.append((t, "slip"))
            continue
        # reached a boundary (end of pulse or t_end): the force changes
        if mode == "stuck" and t < t_end - 1e-15:
            mode, direction = decide(y[:s], force_at(t))
            if mode == "slip":
                events.append((t, "slip"))
    if not filled.all():
        raise RuntimeError("event-driven solver: some sample times were not reached")
    x = samples_y[:, :s]
    theta = x @ D1
    theta_dot = np.where(samples_mode, 0.0, x @ D2)
    normal_force = law.normal_force(theta, theta_dot, r)
    friction = np.where(
        samples_mode,
        sys.holding_moment(x, np.multiply.outer(np.where(t_eval < dur, amp, 0.0), G))
        - conservative_gain * samples_sign,
        samples_dir * mu * r * normal_force,
    )
    energy = sys.linear_energy(x) + law.potential(theta, r)
    return ExactResult(
        t_eval, x, normal_force, friction, samples_mode, energy,
        samples_y[:, s], samples_y[:, s + 1], samples_y[:, s + 2], events,
    )
