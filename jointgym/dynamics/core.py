"""The batched joint core: a thin stateful shell over the compiled solver kernel, shared by
``jointgym simulate``, the environments and the evaluator.

It holds, per environment, the modal state, the stuck flag, the step count since reset, the
friction coefficient, the applied normal force (for the optional first-order actuator lag) and the
disturbance, and advances every environment by a number of solver steps with one normal-force
command held over them. Energies are integrated with the trapezoidal rule at solver-step
resolution, which is how the benchmark metric ``J`` is defined everywhere.

The solver steps are those of ``jointgym.dynamics.fixed_step`` (exact zero-order hold,
implicit set-valued friction, the passivity projection of the held moment, locked propagator
while stuck; docs/design.md, section 3), taken by ``_kernel.c``, a compiled loop over
environments and substeps, with the matrices computed here from ``ZOHStepper``. Between
stick/slip switches, with the pulse over and the command held, it takes a run of substeps as one
affine map (``composed_tables``) after predicting that every decision in the run comes out the
same. ``jointgym.dynamics.lcp_step.LCPCore`` on the system's ``OneJointStructure`` (numpy) is the
readable reference; the tests hold the kernel to it at round-off. An environment is
advanced on its own, so its trajectory does not depend on how many environments share the batch.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from jointgym.dynamics import libm
from jointgym.dynamics import validation as check
from jointgym.dynamics.compiled import compiled
from jointgym.dynamics.fixed_step import ZOHStepper, flow
from jointgym.dynamics.joints import PassiveLaw, clip_normal_force
from jointgym.dynamics.model import LinearJointSystem

_kernel = compiled("_kernel")

#: composed tables larger than this (float64 entries) are not built: the plain steps are taken
_MAX_TABLE_ENTRIES = 8_000_000


def reference_energy(
    system: LinearJointSystem, x0: np.ndarray, G: np.ndarray, amp: np.ndarray, dur: np.ndarray
) -> np.ndarray:
    """``E_ref``: the energy a disturbance leaves in the system with the joint free (``N = 0``).

    The free response is linear, so it is evaluated exactly at the end of the pulse ``t = dur``
    from the initial state ``x0`` (docs/design.md, section 4) [J], shape (E,).
    """
    G = np.atleast_2d(G)
    amp = np.atleast_1d(np.asarray(amp, dtype=float))
    dur = np.atleast_1d(np.asarray(dur, dtype=float))
    force = amp[:, None] * G
    x0 = np.broadcast_to(np.atleast_2d(x0), force.shape)
    return system.linear_energy(flow(system.A, dur, x0, force))


@dataclass
class AdvanceResult:
    """What ``JointCore.advance`` returns, per environment.

    :param energy_integral: ``int E dt`` over the advanced interval [J s]
    :param energy: stored energy at the end [J]
    :param friction_moment: friction moment over the last solver step [N m]
    :param normal_force: normal force applied over the last solver step [N]
    :param stuck_steps: number of solver steps that ended stuck
    :param friction_work: energy dissipated by friction over the interval [J]
    :param moment_mean: friction moment averaged over the solver steps of the interval [N m]
    :param outputs: the core's output rows times the final state, (E, n_out)
    """

    energy_integral: np.ndarray
    energy: np.ndarray
    friction_moment: np.ndarray
    normal_force: np.ndarray
    stuck_steps: np.ndarray
    friction_work: np.ndarray
    moment_mean: np.ndarray
    outputs: np.ndarray


#: rows of the kernel's output, one per quantity (then one per output row); ``OUT_MOMENT_SUM`` is
#: the sum of the solver steps' friction moments [N m] (divided by the substeps: their mean)
OUT_INTEGRAL, OUT_WORK, OUT_FRICTION, OUT_STUCK, OUT_ENERGY, OUT_APPLIED, OUT_MOMENT_SUM, OUT_ROWS = range(8)
if OUT_ROWS != _kernel.OUT_QUANTITIES:
    raise ImportError(f"core.OUT_* has {OUT_ROWS} quantity rows, _kernel.c {_kernel.OUT_QUANTITIES}: rebuild")


def kernel_constants(
    stepper: ZOHStepper, passive: PassiveLaw | None, lag: float, output_rows: np.ndarray,
    obs_rows: np.ndarray, obs_divisors: np.ndarray,
) -> np.ndarray:
    """The constants of ``_kernel.advance`` (layout in ``_kernel.c``) for ``stepper``'s system."""
    sys = stepper.system
    s = sys.size
    values = {
        "H_S": s, "H_NOUT": len(output_rows), "H_H": stepper.h, "H_R": sys.r, "H_LAG": lag,
        "H_GM": stepper.g_M, "H_NEG_INV_GM": stepper.neg_inv_g_M, "H_NOBS": len(obs_rows),
        "H_OBS_IDENTITY": float(obs_rows.shape == (s, s) and np.array_equal(obs_rows, np.eye(s))),
        "H_A": stepper.a, "H_INV_SLIP": stepper.inv_slip_gain,
    }
    if passive is not None:
        values.update(
            H_PASSIVE=1.0, H_PK0=passive.k0, H_PK1=passive.k1 * passive.tan_alpha * sys.r,
            H_CONS=passive.conservative_moment(1.0, sys.r),
        )
    header = np.zeros(_kernel.HEADER)
    for name, value in values.items():
        header[getattr(_kernel, name)] = value
    parts = [
        header, stepper.Phi, sys.D2 @ stepper.Phi, stepper.Phi_locked, stepper.hold_row @ stepper.Phi_locked,
        stepper.Gamma_B, sys.D1, sys.D2, stepper.hold_row, sys.B, sys.P, output_rows, obs_rows, obs_divisors,
    ]
    return np.ascontiguousarray(np.concatenate([np.ravel(p) for p in parts]), dtype=np.float64)


def composed_tables(stepper: ZOHStepper, lag: float, m: int) -> np.ndarray:
    """The kernel's composed maps for runs of ``1..m`` solver steps (layout ``Tables`` in
    ``_kernel.c``): products of the plain step's matrices, so a run equals its steps to round-off.

    A slip run acts on ``z = [x, z_c, z_d]`` with the friction moment ``z_c + z_d lag^l`` in its
    step ``l`` (a held command through the actuator lag); a locked run on ``x``.
    """
    sys = stepper.system
    s = sys.size
    n = s + 2
    h = stepper.h
    lam = libm.power(lag, np.arange(m + 1)) if lag else np.zeros(m + 1)
    lam[0] = 1.0
    Phi, Phi_l, Gamma, P = stepper.Phi, stepper.Phi_locked, stepper.Gamma_B, sys.P
    rate_row = -(sys.D2 @ Phi) / stepper.g_M
    hold_l = stepper.hold_row @ Phi_l
    LS = np.zeros((s, n))
    LS[:, :s] = np.eye(s)
    LL = np.eye(s)
    W = np.zeros((m, n))
    DT = np.zeros((m, n))
    H = np.zeros((m, s))
    QS = np.zeros((n, n))
    QL = np.zeros((s, s))
    KS = np.zeros(n)
    per_run = []
    for step in range(1, m + 1):
        W[step - 1] = rate_row @ LS
        H[step - 1] = hold_l @ LL
        theta_prev = sys.D1 @ LS
        moment = np.zeros(n)
        moment[s], moment[s + 1] = 1.0, lam[step]
        LS = Phi @ LS + np.outer(Gamma, moment)
        LL = Phi_l @ LL
        DT[step - 1] = sys.D1 @ LS - theta_prev
        KS = KS + lam[step] * DT[step - 1]
        per_run.append(np.concatenate([LS.ravel(), QS.ravel(), KS, LL.ravel(), QL.ravel()]))
        QS = QS + h * 0.5 * (LS.T @ P @ LS)
        QL = QL + h * 0.5 * (LL.T @ P @ LL)
    header = np.array([s, m, lag])
    lam_sums = np.concatenate([[0.0], np.cumsum(lam[1:])])
    parts = [
        header, W.ravel(), H.ravel(), lam, np.abs(H).max(axis=0), np.cumsum(H, axis=0).ravel(), lam_sums,
        DT.ravel(),
    ]
    tables = np.concatenate([*parts, *per_run])
    return np.ascontiguousarray(tables, dtype=np.float64)


class JointCore:
    """Batched state of ``n_envs`` joints on one linear model and solver step ``h``.

    :param system: the linear model, including any linear stiffness of the plant's joint law
    :param h: solver step [s]
    :param n_envs: batch size
    :param passive: the passive joint's law when the plant is the passive joint (its normal force
        then follows the geometry every solver step and commands are ignored), else ``None``
    :param actuator_tau: time constant of a first-order lag between the commanded and the applied
        normal force [s]; 0 applies the command at once
    :param output_rows: rows ``C`` (n_out, s) whose values ``C x`` at the end of each advance are
        returned in ``AdvanceResult.outputs`` (e.g. the environments' measured outputs)
    :param obs_rows: rows ``O`` (n_obs, s) and ``obs_divisors`` (n_obs,) of an observation
        ``float32((O x) / divisors)`` that ``advance_into`` writes at the end of each advance
    """

    def __init__(
        self,
        system: LinearJointSystem,
        h: float,
        n_envs: int,
        passive: PassiveLaw | None = None,
        actuator_tau: float = 0.0,
        output_rows: np.ndarray | None = None,
        obs_rows: np.ndarray | None = None,
        obs_divisors: np.ndarray | None = None,
    ) -> None:
        self.system = system
        self.stepper = ZOHStepper(system, h)
        self.h = self.stepper.h
        self.n_envs = check.positive_int("n_envs", n_envs)
        self.passive = passive
        self.actuator_tau = check.nonnegative("actuator_tau", actuator_tau)
        self._lag = math.exp(-self.h / self.actuator_tau) if self.actuator_tau > 0 else 0.0
        s = system.size
        E = self.n_envs
        if s > _kernel.MAX_STATE:
            raise ValueError(
                f"the model's state has {s} entries; the solver kernel takes at most {_kernel.MAX_STATE} "
                f"(n_modes at most {_kernel.MAX_STATE // 4} per beam)"
            )
        rows = np.zeros((0, s)) if output_rows is None else np.atleast_2d(np.asarray(output_rows, float))
        if rows.shape[1] != s:
            raise ValueError(f"output_rows must have shape (n_out, {s}), got {rows.shape}")
        obs = np.zeros((0, s)) if obs_rows is None else np.atleast_2d(np.asarray(obs_rows, float))
        divisors = np.ones(len(obs)) if obs_divisors is None else np.asarray(obs_divisors, float)
        if obs.shape[1] != s or divisors.shape != (len(obs),):
            raise ValueError(
                f"obs_rows must have shape (n_obs, {s}) and obs_divisors (n_obs,), "
                f"got {obs.shape} and {divisors.shape}"
            )
        self.n_outputs = rows.shape[0]
        self.n_obs = obs.shape[0]
        self._consts = kernel_constants(self.stepper, passive, self._lag, rows, obs, divisors)
        self._no_obs = np.zeros((E, 0), dtype=np.float32)
        # one array per environment row: x, mu, applied normal force, stored energy
        self._state = np.zeros((E, s + 3))
        self.x = self._state[:, :s]
        self.mu = self._state[:, s]
        self.applied_force = self._state[:, s + 1]
        self.energy = self._state[:, s + 2]
        self.mu[:] = system.mu
        self.stuck = np.zeros(E, dtype=bool)
        self.step_count = np.zeros(E, dtype=np.int64)
        self.energy_ref = np.ones(E)
        # per environment: full, partial, full_locked, partial_locked (s each), hold, steps_on, tail
        self._forcing = np.zeros((E, 4 * s + 3))
        self._tables: dict[int, np.ndarray] = {}
        self._no_tables = np.zeros(0)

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
        n = len(index)
        self.x[index] = x0
        self.stuck[index] = False
        self.step_count[index] = 0
        self.mu[index] = mu
        self.applied_force[index] = 0.0
        self.energy_ref[index] = energy_ref
        self.energy[index] = self.stored_energy(self.x[index])
        G = np.broadcast_to(np.atleast_2d(G), (n, self.system.size))
        amp = np.broadcast_to(np.asarray(amp, dtype=float), (n,))
        dur = np.broadcast_to(np.asarray(dur, dtype=float), (n,))
        forcing = self.stepper.forcing(G, amp, dur)
        self._forcing[index] = np.concatenate(
            (
                forcing.full, forcing.partial, forcing.full_locked, forcing.partial_locked,
                forcing.hold[:, None], forcing.steps_on[:, None], forcing.tail[:, None],
            ),
            axis=1,
        )

    def joint_state(self) -> tuple[np.ndarray, np.ndarray]:
        """``theta`` [rad] and ``theta_dot`` [rad/s] of every environment."""
        return self.x @ self.system.D1, self.x @ self.system.D2

    def advance(self, normal_force: np.ndarray, substeps: int) -> AdvanceResult:
        """Advance every environment by ``substeps`` solver steps holding the command.

        :param normal_force: commanded normal force [N], (E,); negative values are clipped to 0
            (a joint cannot pull; a negative friction bound would inject energy), NaN or inf
            raises ``ValueError`` before any state changes
        """
        command = np.ascontiguousarray(
            np.broadcast_to(clip_normal_force(normal_force), (self.n_envs,)), dtype=np.float64
        )
        substeps = check.positive_int("substeps", substeps)
        out = self.advance_into(command, substeps)
        return AdvanceResult(
            out[OUT_INTEGRAL], out[OUT_ENERGY], out[OUT_FRICTION], out[OUT_APPLIED],
            out[OUT_STUCK].astype(np.int64), out[OUT_WORK], out[OUT_MOMENT_SUM] / substeps, out[OUT_ROWS:].T,
        )

    def advance_into(self, command: np.ndarray, substeps: int, obs: np.ndarray | None = None) -> np.ndarray:
        """``advance`` without the checks, for callers that validated already: ``command`` a
        C-contiguous float64 (E,) of forces >= 0 [N] (ignored by a passive core), ``substeps`` a
        positive int. Returns a new (7 + n_out, E) array, one row per quantity (``OUT_*``):
        ``int E dt`` [J s], the friction work [J], the last friction moment [N m], the stuck solver
        steps, the stored energy [J], the applied normal force [N], the sum of the solver steps'
        friction moments [N m], then the output rows' values.
        ``obs``, a C-contiguous float32 (E, n_obs), receives the observation (none if ``None``)."""
        out = np.empty((OUT_ROWS + self.n_outputs, self.n_envs))
        tables = self._tables.get(substeps)
        if tables is None:
            # composing pays from two steps on; the passive joint's force follows theta every step;
            # the tables hold maps for every run length, so they are kept under 64 MB
            s, n = self.system.size, self.system.size + 2
            too_big = substeps * (s * n + n * n + n + 2 * s * s) > _MAX_TABLE_ENTRIES
            if substeps == 1 or self.passive is not None or too_big:
                tables = self._no_tables
            else:
                tables = composed_tables(self.stepper, self._lag, substeps)
            self._tables[substeps] = tables
        _kernel.advance(
            self._consts, tables, self._state, self.stuck, self.step_count, self._forcing, command, out,
            self._no_obs if obs is None else obs, substeps,
        )
        return out
