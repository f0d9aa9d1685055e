"""The batched joint core: a thin stateful shell over :class:`ZOHStepper` shared by
``jointgym simulate``, the environments and the evaluator.

It holds, per environment, the modal state, the stuck flag, the step count since reset, the
friction coefficient, the applied normal force (for the optional first-order actuator lag) and the
disturbance, and advances every environment by a number of solver steps with one normal-force
command held over them. Energies are integrated with the trapezoidal rule at solver-step
resolution, which is how the benchmark metric ``J`` is defined everywhere.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from jointgym.dynamics import validation as check
from jointgym.dynamics.fixed_step import ZOHStepper, _phi_psi
from jointgym.dynamics.joints import PassiveLaw, clip_normal_force
from jointgym.dynamics.model import LinearJointSystem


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
        self._lag = np.exp(-self.h / self.actuator_tau) if self.actuator_tau > 0 else 0.0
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
        index = np.asarray(index, dtype=np.int64)
        self.x[index] = x0
        self.stuck[index] = False
        self.step_count[index] = 0
        self.mu[index] = mu
        self.applied_force[index] = 0.0
        self.energy_ref[index] = energy_ref
        self.energy[index] = self.stored_energy(self.x[index])
        self.forcing.assign(index, self.stepper.forcing(G, amp, dur))

    def joint_state(self) -> tuple[np.ndarray, np.ndarray]:
        """``theta`` [rad] and ``theta_dot`` [rad/s] of every environment."""
        return self.x @ self.system.D1, self.x @ self.system.D2

    def advance(self, normal_force: np.ndarray, substeps: int) -> AdvanceResult:
        """Advance every environment by ``substeps`` solver steps holding the command.

        :param normal_force: commanded normal force [N], (E,); negative values are clipped to 0
            (a joint cannot pull; a negative friction bound would inject energy), NaN or inf
            raises ``ValueError`` before any state changes
        """
        normal_force = clip_normal_force(normal_force)
        substeps = check.positive_int("substeps", substeps)
        sys = self.system
        r = sys.r
        stepper = self.stepper
        energy_integral = np.zeros(self.n_envs)
        friction_work = np.zeros(self.n_envs)
        stuck_steps = np.zeros(self.n_envs, dtype=np.int64)
        conservative: np.ndarray | float = 0.0
        for _ in range(substeps):
            theta = self.x @ sys.D1
            if self.passive is None:
                if self._lag:
                    self.applied_force = normal_force + (self.applied_force - normal_force) * self._lag
                else:
                    self.applied_force = normal_force
            else:
                self.applied_force = self.passive.normal_force(theta, 0.0, r)
                conservative = self._conservative_gain * np.sign(theta)
            bound = self.mu * r * self.applied_force
            x_new, self.stuck, friction = stepper.step(
                self.x, self.stuck, bound, conservative, self.step_count, self.forcing
            )
            friction_work += friction * (x_new @ sys.D1 - theta)
            self.x = x_new
            self.step_count += 1
            energy = self.stored_energy(x_new)
            energy_integral += 0.5 * self.h * (self.energy + energy)
            self.energy = energy
            stuck_steps += self.stuck
        return AdvanceResult(
            energy_integral, self.energy.copy(), friction, np.asarray(self.applied_force).copy(),
            stuck_steps, friction_work,
        )
