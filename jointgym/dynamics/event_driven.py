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
    atol: float = 2.5e-13,
    max_events: int = 200_000,
) -> ExactResult:
    """Simulate one run of ``system`` with the joint ``law`` and a pulse ``amp G`` on ``[0, dur)``.

    ``system`` must already contain the law's linear stiffness (``law.linear_stiffness``).

    :param rtol: relative tolerance of the DOP853 integration
    :param atol: absolute tolerance per unit of the run's amplitude ``S = max(|x0|, |amp| |G| dur)``
        (states get ``atol S``, the work integrals ``atol S^2``), so the relative accuracy does not
        depend on the amplitude of the run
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

    # the holding moment along the locked motion, for the degenerate case need = bound = 0:
    # augmented state z = [x, F] with z' = A_aug z and need = hold_aug . z (+ a constant)
    A_aug = np.zeros((s + 1, s + 1))
    A_aug[:s, :s] = A_locked
    A_aug[:s, s] = G_locked
    hold_aug = np.concatenate([-(D2 @ A) / sys.slip_gain, [-(D2 @ G) / sys.slip_gain]])

    def need_direction(x: np.ndarray, force: float) -> int:
        """Sign of the first time derivative of the holding moment that is not zero along the
        locked motion from ``x``, 0 if the holding moment stays zero (then a joint with no
        friction capacity stays at rest without needing any)."""
        z = np.concatenate([x, [force]])
        row = hold_aug @ A_aug
        for _ in range(s + 1):
            value = float(row @ z)
            if abs(value) > 1e-12 * float(np.abs(row) @ np.abs(z)):
                return 1 if value > 0 else -1
            row = row @ A_aug
        return 0

    def decide(x: np.ndarray, force: float, vertex: bool = False) -> tuple[str, int, bool]:
        """Stick or slip (and which way) for a joint at rest at ``x``; the third value says the
        joint sticks at the vertex ``theta = 0`` of the passive contour, where the contour's
        reaction ``r k0 tan(alpha) Sgn(theta)`` is set-valued too and adds to the capacity."""
        theta = float(D1 @ x)
        at_vertex = vertex or theta == 0.0
        sign_theta = 0.0 if at_vertex else float(np.sign(theta))
        need = float(sys.holding_moment(x, force * G)) - conservative_gain * sign_theta
        capacity = mu * r * float(law.normal_force(0.0 if at_vertex else theta, 0.0, r))
        if at_vertex:
            capacity += abs(conservative_gain)
        if abs(need) < capacity:
            return "stuck", 0, at_vertex
        if abs(need) > capacity or capacity > 0.0:
            return "slip", 1 if need > 0 else -1, False
        # need = capacity = 0 (e.g. a free joint at rest in the zero state): the higher
        # derivatives of the holding moment decide; choosing a direction from need = 0 would
        # stop the rest/breakaway events from ever advancing time
        direction = need_direction(x, force)
        return ("stuck", 0, at_vertex) if direction == 0 else ("slip", direction, False)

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

    amplitude = max(float(np.abs(x0).max(initial=0.0)), abs(amp) * float(np.abs(G).max()) * dur)
    amplitude = amplitude if amplitude > 0.0 else 1.0
    tiny = np.finfo(float).tiny  # keep the tolerances normal numbers for states near underflow
    atol_vector = np.concatenate(
        [np.full(s, max(atol * amplitude, tiny)), np.full(3, max(atol * amplitude**2, tiny))]
    )
    rest_tol = 1e-11 * float(np.abs(D2).sum()) * amplitude  # [rad/s]
    # a crossing of the passive contour's vertex theta = 0 slower than this is taken as arrival
    # at rest there: with mu < tan(alpha) and k0 > 0 the crossings accumulate (Zeno) and the joint
    # reaches rest at the vertex in finite time (see jointgym.dynamics.sticking)
    capture_tol = 1e-9 * float(np.abs(D2).sum()) * amplitude  # [rad/s]
    boundaries = sorted({b for b in (dur, t_end) if 0.0 < b <= t_end})
    t = 0.0
    y = np.concatenate([np.asarray(x0, dtype=float), np.zeros(3)])
    theta_dot0 = float(D2 @ y[:s])
    force = force_at(0.0)
    if abs(theta_dot0) <= 1e-14 * max(1.0, float(np.abs(y[:s]).max())):
        y[:s] -= D2 * (theta_dot0 / (D2 @ D2))
        mode, direction, vertex = decide(y[:s], force)
    else:
        mode, direction, vertex = "slip", int(np.sign(theta_dot0)), False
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
            theta_fixed = 0.0 if vertex else theta
            sign_theta = float(np.sign(theta_fixed))
            bound = mu * r * float(law.normal_force(theta_fixed, 0.0, r))
            if vertex:
                bound += abs(conservative_gain)

            def breakaway(t_, y_, _bound=bound, _force=force, _sign=sign_theta):
                need = sys.holding_moment(y_[:s], _force * G) - conservative_gain * _sign
                return _bound - abs(need)

            breakaway.terminal = True
            breakaway.direction = -1
            # stuck with no friction capacity only when the holding moment stays zero (decide)
            event_list = [breakaway] if bound > 0.0 else []
        else:
            if just_crossed_zero or theta == 0.0:
                sign_theta = float(direction)
            else:
                sign_theta = float(np.sign(theta))
            rhs = slip_rhs(direction, sign_theta, force)

            def rest(t_, y_, _direction=direction):
                # slip rate along the slip direction, offset by a tolerance far above round-off:
                # a phase that starts at rest (after a reversal or a breakaway) then starts at
                # +rest_tol, not at a round-off zero of either sign, so a short excursion that
                # returns to rest within one integration step is still seen as a sign change
                return _direction * (D2 @ y_[:s]) + rest_tol

            rest.terminal = True
            rest.direction = -1
            event_list = [rest]
            if direction * theta < 0 and not just_crossed_zero:

                def zero(t_, y_):
                    return D1 @ y_[:s]

                zero.terminal = True
                zero.direction = direction
                event_list.append(zero)
        sol = solve_ivp(
            rhs, (t, stop), y, method="DOP853", rtol=rtol, atol=atol_vector, events=event_list,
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
                theta_dot = float(D2 @ y[:s])
                if conservative_gain != 0.0 and abs(theta_dot) <= capture_tol:
                    at_rest = y[:s] - D2 * (theta_dot / (D2 @ D2))
                    verdict = decide(at_rest, force_at(t), vertex=True)
                    if verdict[0] == "stuck":
                        y[:s] = at_rest
                        mode, direction, vertex = verdict
                        events.append((t, "stick"))
                        continue
                just_crossed_zero = True
                continue
            if which == "rest":
                y[:s] -= D2 * ((D2 @ y[:s]) / (D2 @ D2))
                mode, direction, vertex = decide(y[:s], force_at(t))
                events.append((t, "stick" if mode == "stuck" else "reverse"))
                continue
            # breakaway from sticking (from the vertex: theta takes the sign of the slip)
            need = float(sys.holding_moment(y[:s], force * G)) - conservative_gain * sign_theta
            mode, direction = "slip", 1 if need > 0 else -1
            just_crossed_zero, vertex = vertex, False
            events.append((t, "slip"))
            continue
        # reached a boundary (end of pulse or t_end): the force changes
        if mode == "stuck" and t < t_end - 1e-15:
            was_at_vertex = vertex
            mode, direction, vertex = decide(y[:s], force_at(t), vertex)
            if mode == "slip":
                just_crossed_zero = was_at_vertex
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
