"""The batched joint core: a thin stateful shell over :class:`ZOHStepper` shared by
``jointgym simulate``, the environments and the evaluator.

It holds, per environment, the modal state, the stuck flag, the step count since reset, the
friction coefficient, the applied normal force (for the optional first-order actuator lag) and the
disturbance, and advances every environment by a number of solver steps with one normal-force
command held over them. Energies are integrated with the trapezoidal rule at solver-step
resolution, which is how the benchmark metric ``J`` is defined everywhere.

Composed substeps. Between stick/slip switches, with the disturbance over and the command held,
``m`` solver steps of :class:`ZOHStepper` are one affine map of the state: while the joint slips
the implicit friction law returns ``sigma mu r N_k`` every substep, while it sticks the locked
propagator applies. :meth:`JointCore.advance` therefore predicts, with one matrix product, the
quantities each substep's decision uses (the end-of-substep sticking moment and the holding
moment) and applies the composed map wherever every decision comes out the same as in the first
substep; the substep in which a switch happens (and every substep while a pulse is on) is taken
with :meth:`ZOHStepper.step` itself. The result is the substep loop's, to round-off, at a
fraction of its cost. Single-row batches are padded to two rows in every matrix product, so an
environment's trajectory does not depend on how many environments share the batch (numpy's
one-row products take another BLAS path).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from jointgym.dynamics import validation as check
from jointgym.dynamics.fixed_step import ZOHStepper, _phi_psi
from jointgym.dynamics.joints import PassiveLaw, clip_normal_force
from jointgym.dynamics.model import LinearJointSystem


def rows_matmul(X: np.ndarray, A: np.ndarray) -> np.ndarray:
    """``X @ A`` for a batch ``X`` (n, p) whose rows do not depend on ``n``.

    numpy sends a one-row product to BLAS gemv, whose rounding differs from gemm's; padding the
    row to two keeps every batch size on gemm. ``A`` must be 2-D.
    """
    if X.shape[0] == 1:
        return (np.concatenate((X, X)) @ A)[:1]
    return X @ A


def cols_matmul(A: np.ndarray, X: np.ndarray) -> np.ndarray:
    """``A @ X.T`` (k, n) for a batch ``X`` (n, p), its columns not depending on ``n`` (see
    :func:`rows_matmul`)."""
    if X.shape[0] == 1:
        return (A @ np.concatenate((X, X)).T)[:, :1]
    return A @ X.T


def reference_energy(
    system: LinearJointSystem, x0: np.ndarray, G: np.ndarray, amp: np.ndarray, dur: np.ndarray
) -> np.ndarray:
    """``E_ref``: the energy a disturbance leaves in the system with the joint free (``N = 0``).

    The free response is linear, so it is evaluated exactly at the end of the pulse ``t = dur``
    from the initial state ``x0`` (DESIGN.md, benchmark metric) [J], shape (E,).
    """
    x0 = np.atleast_2d(x0)
    G = np.atleast_2d(G)
    amp = np.atleast_1d(np.asarray(amp, dtype=float))
    dur = np.atleast_1d(np.asarray(dur, dtype=float))
    phi, psi = _phi_psi(system.A, dur)
    x_end = np.einsum("eij,ej->ei", phi, x0) + np.einsum("eij,ej->ei", psi, amp[:, None] * G)
    return system.linear_energy(x_end)


@dataclass
class AdvanceResult:
    """What :meth:`JointCore.advance` returns, per environment.

    :param energy_integral: ``int E dt`` over the advanced interval [J s]
    :param energy: stored energy at the end [J]
    :param friction_moment: friction moment over the last solver step [N m]
    :param normal_force: normal force applied over the last solver step [N]
    :param stuck_steps: number of solver steps that ended stuck
    :param friction_work: energy dissipated by friction over the interval [J]
    """

    energy_integral: np.ndarray
    energy: np.ndarray
    friction_moment: np.ndarray
    normal_force: np.ndarray
    stuck_steps: np.ndarray
    friction_work: np.ndarray


class _Composed:
    """Maps of ``j = 1..m`` substeps for :meth:`JointCore.advance` (no pulse, no passive law).

    With ``z = [x, m_c, m_d]`` (state, and the slip moment split as ``M_k = m_c + m_d lag^k``):
    ``predict = x @ W`` holds, for substeps ``k = 1..m``, the sticking moment at ``m_c = m_d = 0``
    (columns ``:m``; the moment terms add ``m_c Sc_k + m_d Sd_k``) and the locked holding moment
    (columns ``m:``). ``z @ big[j-1]`` holds the state after ``j`` slipping substeps, after ``j``
    locked ones, the quadratic forms (on ``z``) of the trapezoidal energy integral minus
    ``h E_0 / 2`` and of the final energy (slip, locked, slip, locked), the slip's ``theta_j -
    theta_0`` and ``sum_k lag^k (theta_k - theta_{k-1})`` (friction work).
    """

    def __init__(self, stepper: ZOHStepper, system: LinearJointSystem, m: int, lag: float) -> None:
        s = system.size
        h = stepper.h
        P = system.P
        D1 = system.D1
        Phi, Gamma, Phi_l = stepper.Phi, stepper.Gamma_B, stepper.Phi_locked
        a = -(Phi.T @ system.D2) / stepper.g_M
        self.m = m
        self.lam = lag ** np.arange(0, m + 1) if lag else np.zeros(m + 1)
        self.lam[0] = 1.0
        L = np.zeros((s, s + 2))
        L[:, :s] = np.eye(s)
        L_lock = L.copy()
        theta0 = D1 @ L
        W = np.zeros((s, 2 * m))
        self.Sc = np.zeros(m)
        self.Sd = np.zeros(m)
        width = 2 * s + 4 * (s + 2) + 2
        big = np.zeros((m, s + 2, width))
        integral = np.zeros((s + 2, s + 2))
        integral_lock = np.zeros((s + 2, s + 2))
        work = np.zeros(s + 2)
        moment_row = np.zeros(s + 2)
        for k in range(1, m + 1):
            S_row = a @ L
            W[:, k - 1] = S_row[:s]
            self.Sc[k - 1], self.Sd[k - 1] = S_row[s], S_row[s + 1]
            theta_prev = D1 @ L
            moment_row[s], moment_row[s + 1] = 1.0, (self.lam[k] if lag else 0.0)
            L = Phi @ L + np.outer(Gamma, moment_row)
            L_lock = Phi_l @ L_lock
            W[:, m + k - 1] = stepper.hold_row @ L_lock[:, :s]
            energy = 0.5 * L.T @ P @ L
            energy_lock = 0.5 * L_lock.T @ P @ L_lock
            work = work + (self.lam[k] if lag else 0.0) * (D1 @ L - theta_prev)
            blocks = [
                L.T, L_lock.T, integral + 0.5 * h * energy, integral_lock + 0.5 * h * energy_lock,
                energy, energy_lock, (D1 @ L - theta0)[:, None], work[:, None],
            ]
            big[k - 1] = np.concatenate(blocks, axis=1)
            integral = integral + h * energy
            integral_lock = integral_lock + h * energy_lock
        self.WT = np.ascontiguousarray(W.T)
        self.Sc_col = self.Sc[:, None]
        self.Sd_col = self.Sd[:, None]
        self.lam_col = self.lam[1:, None]
        self.big = big
        self.big_fullT = np.ascontiguousarray(big[m - 1].T)
        self.k_col = np.arange(m)[:, None]


class _Totals:
    """Per-environment sums over one :meth:`JointCore.advance` call."""

    def __init__(self, n: int) -> None:
        self.energy_integral = np.zeros(n)
        self.friction_work = np.zeros(n)
        self.friction = np.zeros(n)
        self.stuck_steps = np.zeros(n, dtype=np.int64)


class JointCore:
    """Batched state of ``n_envs`` joints on one linear model and solver step ``h``.

    :param system: the linear model, including any linear stiffness of the plant's joint law
    :param h: solver step [s]
    :param n_envs: batch size
    :param passive: the passive joint's law when the plant is the passive joint (its normal force
        then follows the geometry every solver step and commands are ignored), else ``None``
    :param actuator_tau: time constant of a first-order lag between the commanded and the applied
        normal force [s]; 0 applies the command at once
    """

    def __init__(
        self,
        system: LinearJointSystem,
        h: float,
        n_envs: int,
        passive: PassiveLaw | None = None,
        actuator_tau: float = 0.0,
    ) -> None:
        self.system = system
        self.stepper = ZOHStepper(system, h)
        self.h = self.stepper.h
        self.n_envs = check.positive_int("n_envs", n_envs)
        self.passive = passive
        self.actuator_tau = check.nonnegative("actuator_tau", actuator_tau)
        self._lag = float(np.exp(-self.h / self.actuator_tau)) if self.actuator_tau > 0 else 0.0
        s = system.size
        E = self.n_envs
        self.x = np.zeros((E, s))
        self.stuck = np.zeros(E, dtype=bool)
        self.step_count = np.zeros(E, dtype=np.int64)
        self.mu = np.full(E, system.mu)
        self.applied_force = np.zeros(E)
        self.energy = np.zeros(E)
        self.energy_ref = np.ones(E)
        self.forcing = self.stepper.forcing(np.zeros((E, s)), np.zeros(E), np.zeros(E))
        # first solver-step index from which no pulse term acts (see ZOHStepper.step)
        self._pulse_end = self.forcing.steps_on + 1
        self._forcing_pad = self.forcing.select(np.zeros(2, dtype=np.int64)) if E == 1 else None
        self._composed: dict[int, _Composed] = {}
        if passive is not None:
            self._conservative_gain = passive.conservative_moment(1.0, system.r)
        else:
            self._conservative_gain = 0.0

    def stored_energy(self, x: np.ndarray) -> np.ndarray:
        """Kinetic + strain + joint spring + passive-joint potential energy [J]."""
        energy = self.system.linear_energy(x)
        if self.passive is not None:
            energy = energy + self.passive.potential(x @ self.system.D1, self.system.r)
        return energy

    def reset(
        self,
        index: np.ndarray,
        x0: np.ndarray,
        G: np.ndarray,
        amp: np.ndarray,
        dur: np.ndarray,
        mu: np.ndarray,
        energy_ref: np.ndarray,
    ) -> None:
        """Start the environments ``index`` (int array) from ``x0`` with pulses ``amp G``."""
        index = np.atleast_1d(np.asarray(index, dtype=np.int64))
        self.x[index] = x0
        self.stuck[index] = False
        self.step_count[index] = 0
        self.mu[index] = mu
        self.applied_force[index] = 0.0
        self.energy_ref[index] = energy_ref
        self.energy[index] = self.stored_energy(self.x[index])
        G = np.broadcast_to(np.atleast_2d(G), (len(index), self.system.size))
        amp = np.broadcast_to(np.asarray(amp, dtype=float), (len(index),))
        dur = np.broadcast_to(np.asarray(dur, dtype=float), (len(index),))
        if len(index) == 1:  # two rows, so the pulse terms round as in any batch
            forcing = self.stepper.forcing(np.concatenate((G, G)), np.repeat(amp, 2), np.repeat(dur, 2))
            forcing = forcing.select(np.zeros(1, dtype=np.int64))
        else:
            forcing = self.stepper.forcing(G, amp, dur)
        self.forcing.assign(index, forcing)
        self._pulse_end[index] = forcing.steps_on + 1
        if self._forcing_pad is not None:
            self._forcing_pad = self.forcing.select(np.zeros(2, dtype=np.int64))

    def joint_state(self) -> tuple[np.ndarray, np.ndarray]:
        """``theta`` [rad] and ``theta_dot`` [rad/s] of every environment."""
        return self.x @ self.system.D1, self.x @ self.system.D2

    def advance(self, normal_force: np.ndarray, substeps: int) -> AdvanceResult:
        """Advance every environment by ``substeps`` solver steps holding the command.

        :param normal_force: commanded normal force [N], (E,); negative values are clipped to 0
            (a joint cannot pull; a negative friction bound would inject energy), NaN or inf
            raises ``ValueError`` before any state changes
        """
        normal_force = np.broadcast_to(clip_normal_force(normal_force), (self.n_envs,))
        substeps = check.positive_int("substeps", substeps)
        totals = _Totals(self.n_envs)
        if substeps == 1 or self.passive is not None:
            for _ in range(substeps):
                self._substep(None, normal_force, totals)
        else:
            self._advance_composed(normal_force, substeps, totals)
        return AdvanceResult(
            totals.energy_integral, self.energy.copy(), totals.friction, self.applied_force.copy(),
            totals.stuck_steps, totals.friction_work,
        )

    # -- one solver step with ZOHStepper.step, for all environments or a subset ------------------
    def _substep(self, index: np.ndarray | None, normal_force: np.ndarray, totals: _Totals) -> None:
        """One solver step of the environments ``index`` (None: all) with :meth:`ZOHStepper.step`."""
        sys = self.system
        E = self.n_envs
        pad = (index is None and E == 1) or (index is not None and len(index) == 1)
        if index is None and not pad:
            x, stuck, steps, mu, forcing = self.x, self.stuck, self.step_count, self.mu, self.forcing
            applied, command = self.applied_force, normal_force
        else:
            rows = np.zeros(2, dtype=np.int64) if index is None else index
            if pad:
                rows = np.repeat(rows[:1], 2)
            x, stuck, steps, mu = self.x[rows], self.stuck[rows], self.step_count[rows], self.mu[rows]
            applied, command = self.applied_force[rows], normal_force[rows]
            if index is None or E == 1:
                forcing = self._forcing_pad
            else:
                forcing = self.forcing.select(rows)
        theta = x @ sys.D1
        conservative: np.ndarray | float = 0.0
        if self.passive is None:
            if self._lag:
                applied = command + (applied - command) * self._lag
            else:
                applied = command
        else:
            applied = self.passive.normal_force(theta, 0.0, sys.r)
            conservative = self._conservative_gain * np.sign(theta)
        bound = mu * sys.r * applied
        x_new, stuck_new, friction = self.stepper.step(x, stuck, bound, conservative, steps, forcing)
        work = friction * (x_new @ sys.D1 - theta)
        energy = self.stored_energy(x_new)
        if pad:
            x_new, stuck_new, friction, work, energy, applied = (
                a[:1] for a in (x_new, stuck_new, friction, work, energy, applied)
            )
        target = slice(None) if index is None else index
        old_energy = self.energy if index is None else self.energy[index]
        totals.energy_integral[target] += 0.5 * self.h * (old_energy + energy)
        totals.friction_work[target] += work
        totals.friction[target] = friction
        totals.stuck_steps[target] += stuck_new
        self.x[target] = x_new
        self.stuck[target] = stuck_new
        self.energy[target] = energy
        self.applied_force[target] = applied
        self.step_count[target] += 1

    # -- composed substeps ------------------------------------------------------------------------
    def _advance_composed(self, normal_force: np.ndarray, m: int, totals: _Totals) -> None:
        plan = self._composed.get(m)
        if plan is None:
            plan = self._composed[m] = _Composed(self.stepper, self.system, m, self._lag)
        E = self.n_envs
        done = np.zeros(E, dtype=np.int64)
        index = None  # all environments
        while True:
            if self._jump(index, normal_force, m, done, plan, totals):
                return
            index = np.flatnonzero(done < m)
            if not len(index):
                return
            # solver steps taken one by one: the one with the switch, or all of a pulse
            plain = np.clip(self._pulse_end[index] - self.step_count[index], 1, m - done[index])
            for i in range(int(plain.max())):
                sub = index[plain > i]
                self._substep(sub, normal_force, totals)
            done[index] += plain
            index = index[done[index] < m]
            if not len(index):
                return

    def _jump(
        self, index: np.ndarray | None, normal_force: np.ndarray, m: int, done: np.ndarray,
        plan: _Composed, totals: _Totals,
    ) -> bool:
        """Apply, to each environment of ``index`` (None: all), the longest run of its remaining
        substeps whose decisions all match the first one's; True if every environment is done.

        Works in the (quantity, environment) layout: numpy is fastest along the long axis."""
        everyone = index is None
        x = self.x if everyone else self.x[index]
        predict = cols_matmul(plan.WT, x)  # (2m, n)
        free = predict[:m]
        hold = predict[m:]
        mu_r = (self.mu if everyone else self.mu[index]) * self.system.r
        command = normal_force if everyone else normal_force[index]
        sigma = np.sign(free[0])
        bound_c = mu_r * command
        m_c = sigma * bound_c
        if self._lag:
            start = self.applied_force if everyone else self.applied_force[index]
            bound_d = mu_r * (start - command)
            m_d = sigma * bound_d
            bound = bound_c + bound_d * plan.lam_col  # (m, n)
            moment = free + plan.Sc_col * m_c + plan.Sd_col * m_d
            no_friction = (bound_c == 0.0) & (bound_d == 0.0)
        else:
            m_d = np.zeros_like(m_c)
            bound = bound_c
            moment = free + plan.Sc_col * m_c
            no_friction = bound_c == 0.0
        slip_ok = sigma * moment > bound
        stuck = self.stuck if everyone else self.stuck[index]
        hold_abs = np.abs(hold)
        locked = stuck & (hold_abs[0] <= (bound[0] if self._lag else bound))
        any_locked = bool(locked.any())
        if any_locked:
            lock_ok = hold_abs <= bound
            ok = np.where(locked, lock_ok, slip_ok | no_friction)
        else:
            ok = slip_ok | no_friction
        remaining = m - (done if everyone else done[index])
        if not everyone:
            ok |= plan.k_col >= remaining
        steps = self.step_count if everyone else self.step_count[index]
        pulse_free = steps >= (self._pulse_end if everyone else self._pulse_end[index])
        all_ok = ok.all(axis=0) & pulse_free
        if everyone and all_ok.all():
            self._apply(None, x, m_c, m_d, locked, any_locked, hold[m - 1], command, m, None, plan, totals)
            done += m
            return True
        if everyone and all_ok.any():
            # the composed step for everyone (one product), then the few that switch or are
            # in a pulse are put back and taken through the partial jumps and single steps
            fail = np.flatnonzero(~all_ok)
            saved = self._save(fail, totals)
            self._apply(None, x, m_c, m_d, locked, any_locked, hold[m - 1], command, m, None, plan, totals)
            self._restore(fail, saved, totals)
            done += m
            done[fail] = 0
            x, m_c, m_d, locked, command = saved[0], m_c[fail], m_d[fail], locked[fail], command[fail]
            hold, ok, all_ok = hold[:, fail], ok[:, fail], all_ok[fail]
            pulse_free, remaining, index = pulse_free[fail], remaining[fail], fail
            everyone = False
        elif everyone:
            index = np.arange(self.n_envs)
        runs = np.where(all_ok, remaining, np.where(pulse_free, ok.argmin(axis=0), 0))
        runs = np.minimum(runs, remaining)
        for full in (True, False):
            pick = (runs == m) if full else (runs > 0) & (runs < m)
            if not pick.any():
                continue
            j = runs[pick]
            hold_j = hold[j - 1, np.flatnonzero(pick)]
            lock_pick = locked[pick]
            self._apply(
                index[pick], x[pick], m_c[pick], m_d[pick], lock_pick, bool(lock_pick.any()), hold_j,
                command[pick], m if full else None, j, plan, totals,
            )
        done[index] += runs
        return False

    def _save(self, index: np.ndarray, totals: _Totals) -> tuple[np.ndarray, ...]:
        return (
            self.x[index], self.stuck[index], self.energy[index], self.applied_force[index],
            self.step_count[index], totals.energy_integral[index], totals.friction_work[index],
            totals.friction[index], totals.stuck_steps[index],
        )

    def _restore(self, index: np.ndarray, saved: tuple[np.ndarray, ...], totals: _Totals) -> None:
        (
            self.x[index], self.stuck[index], self.energy[index], self.applied_force[index],
            self.step_count[index], totals.energy_integral[index], totals.friction_work[index],
            totals.friction[index], totals.stuck_steps[index],
        ) = saved

    def _apply(
        self, index: np.ndarray | None, x: np.ndarray, m_c: np.ndarray, m_d: np.ndarray,
        locked: np.ndarray, any_locked: bool, hold_j: np.ndarray, command: np.ndarray, m: int | None,
        j: np.ndarray | None, plan: _Composed, totals: _Totals,
    ) -> None:
        """Advance ``index`` by ``m`` substeps (one product) or by ``j`` substeps each (gathered)."""
        s = self.system.size
        n = x.shape[0]
        if m is not None:
            z = np.concatenate((x, m_c[:, None], m_d[:, None]), axis=1)
            out = cols_matmul(plan.big_fullT, z)  # (K, n)
            lam_j: np.ndarray | float = plan.lam[m]
            count: np.ndarray | int = m
        else:
            z = np.concatenate((x, m_c[:, None], m_d[:, None]), axis=1)
            out = np.einsum("ni,nik->kn", z, plan.big[j - 1])
            lam_j = plan.lam[j]
            count = j
        zT = z.T
        if any_locked:
            x_new = np.where(locked, out[s : 2 * s], out[:s])
            quad = (out[2 * s : 2 * s + 4 * (s + 2)].reshape(4, s + 2, n) * zT).sum(axis=1)
            integral = np.where(locked, quad[1], quad[0])
            energy = np.where(locked, quad[3], quad[2])
            work = np.where(locked, 0.0, m_c * out[-2] + m_d * out[-1])
            friction = np.where(locked, hold_j, m_c + m_d * lam_j)
        else:
            x_new = out[:s]
            quad = (out[2 * s : 2 * s + 4 * (s + 2)].reshape(4, s + 2, n)[0::2] * zT).sum(axis=1)
            integral, energy = quad[0], quad[1]
            work = m_c * out[-2] + m_d * out[-1] if self._lag else m_c * out[-2]
            friction = m_c + m_d * lam_j if self._lag else m_c
        rows = slice(None) if index is None else index
        if self._lag:
            start = self.applied_force[rows]
            self.applied_force[rows] = command + (start - command) * lam_j
        else:
            self.applied_force[rows] = command
        totals.energy_integral[rows] += 0.5 * self.h * self.energy[rows] + integral
        totals.friction_work[rows] += work
        totals.friction[rows] = friction
        if any_locked:
            totals.stuck_steps[rows] += locked * count
        self.x[rows] = x_new.T
        self.stuck[rows] = locked
        self.energy[rows] = energy
        self.step_count[rows] += count
