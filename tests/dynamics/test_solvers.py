"""The two solvers against each other and against the paper: the Fig. 8 stick time, first-order
convergence of the fixed-step solver to the event-driven one, no creep while stuck, batching.

Every reference here is the event-driven solver (the exact flow of each phase between stick/slip
events located to round-off), an independent integration of the same equations.
"""

from __future__ import annotations

import numpy as np
import pytest

from jointgym.dynamics import (
    PAPER_PULSE,
    ActiveLaw,
    Pulse,
    TwoBeamModel,
    ZOHStepper,
    simulate_exact,
    simulate_two_beam,
)
from jointgym.dynamics.core import JointCore
from jointgym.dynamics.lcp_step import LCPCore
from jointgym.dynamics.model import OneJointStructure
from jointgym.dynamics.paper_values import PAPER_ACTIVE_LAW, PAPER_PASSIVE_JOINTS
from jointgym.evaluation.metrics import final_stick_time, stuck_intervals

FIG8 = ActiveLaw(K0=25.0)  # constant normal force 25 N: the passive joint with k0 = 25, alpha = 0


@pytest.fixture(scope="module")
def fig8_exact():
    return simulate_two_beam(FIG8, PAPER_PULSE, t_end=1.0, dt=1e-3, exact=True)


@pytest.fixture(scope="module")
def fig8_fixed():
    return simulate_two_beam(FIG8, PAPER_PULSE, t_end=1.0, dt=1e-3)


def exact_stick_events(law=FIG8, t_end=1.0):
    model = TwoBeamModel()
    system = model.system(law.linear_stiffness(model.params.r))
    t = np.array([0.0, t_end])
    return simulate_exact(system, law, model.force_vector(1, 0.25), 25.0, 0.01, np.zeros(4), t_end, t)


def test_fig8_sticks_for_good_near_025s(fig8_exact, fig8_fixed):
    """Paper, Fig. 8: "once permanent sticking has occurred (t ~ 0.25 s), no further energy
    dissipation takes place and a steady-state oscillation results"."""
    run = exact_stick_events()
    kind_last, t_last = run.events[-1][1], run.events[-1][0]
    assert kind_last == "stick" and t_last == pytest.approx(0.25, abs=0.005)
    assert run.stuck[-1]
    # stored energy constant after the stick: to the event-driven tolerance, to round-off fixed-step
    for trajectory, tolerance in ((fig8_exact, 1e-8), (fig8_fixed, 1e-12)):
        t_stick = final_stick_time(trajectory.t, trajectory.stuck[0])
        assert t_stick == pytest.approx(0.25, abs=0.005)
        after = trajectory.t >= t_stick
        energy = trajectory.energy[0, after]
        assert np.ptp(energy) <= tolerance * energy[0]
        # the beams keep oscillating
        assert np.ptp(trajectory.outputs[0, after, 0]) > 0.1 * np.abs(trajectory.outputs[0, :, 0]).max()


def test_fig8_fixed_step_at_1ms(fig8_exact, fig8_fixed):
    """At a 1 ms step the fixed-step y1 stays within 1 % of the event-driven peak and the final
    stick is detected within one step of the event-driven one (same sample grid)."""
    y_ref = fig8_exact.outputs[0, :, 0]
    error = np.abs(fig8_fixed.outputs[0, :, 0] - y_ref).max() / np.abs(y_ref).max()
    assert error < 0.01
    t_fixed = final_stick_time(fig8_fixed.t, fig8_fixed.stuck[0])
    t_exact = final_stick_time(fig8_exact.t, fig8_exact.stuck[0])
    assert abs(t_fixed - t_exact) <= 1e-3 * (1 + 1e-9)


def y1_errors(law, steps, t_end, x0=None):
    """Max |y1 - y1_exact| / max |y1_exact| of the fixed-step solver for each step size."""
    finest = min(steps)
    ref = simulate_two_beam(law, PAPER_PULSE, x0=x0, t_end=t_end, dt=finest, exact=True)
    y_ref = ref.outputs[0, :, 0]
    errors = []
    for h in steps:
        every = int(round(h / finest))
        run = simulate_two_beam(law, PAPER_PULSE, x0=x0, t_end=t_end, dt=h)
        errors.append(np.abs(run.outputs[0, :, 0] - y_ref[::every]).max() / np.abs(y_ref).max())
    return np.array(errors)


def fitted_order(steps, errors):
    return float(np.polyfit(np.log(steps), np.log(errors), 1)[0])


@pytest.mark.parametrize(
    "law",
    [PAPER_ACTIVE_LAW, PAPER_PASSIVE_JOINTS[5]],
    ids=["active-K2=6000", "passive-k0=0"],
)
def test_first_order_convergence_without_sticking(law):
    """Neither case sticks; the fixed-step solver converges to the event-driven one at order 1
    (the law is sampled at the start of each step and held, and so is the passive normal force)."""
    steps = [2e-3, 1e-3, 5e-4, 2.5e-4]
    errors = y1_errors(law, steps, t_end=0.3)
    order = fitted_order(steps, errors)
    assert 0.85 < order < 1.2, (order, errors)
    assert errors[-1] < 0.02


def test_convergence_with_stick_slip():
    """Fig. 8's stick-slip case converges too (first order on average; individual ratios vary
    because a stick can be detected one step later at one step size than at the next). Fitted
    from 1 ms down (a factor of 32): at 2 ms the error (3.1e-3) is below the 1 ms one (5.1e-3),
    which would make a fit that starts there meaningless (measured: 0.89 from 1 ms, 0.71 from 2 ms)."""
    steps = [1e-3, 5e-4, 2.5e-4, 1.25e-4, 6.25e-5, 3.125e-5]
    errors = y1_errors(FIG8, steps, t_end=0.5)
    assert fitted_order(steps, errors) > 0.8, errors
    assert errors[-1] < 0.003


@pytest.fixture(scope="module")
def fig6_runs():
    """Fig. 6: passive joint, k1 = 1e6, alpha = 10 deg, x(0) = [0.01, 0, 0, 0], no pulse."""
    law = PAPER_PASSIVE_JOINTS[6]
    kwargs = dict(pulse=Pulse(amp=0.0, dur=0.0), x0=[0.01, 0, 0, 0], t_end=0.6, dt=5e-4)
    return simulate_two_beam(law, exact=True, **kwargs), simulate_two_beam(law, **kwargs)


def test_no_creep_while_stuck(fig8_exact, fig8_fixed, fig6_runs):
    """While stuck, theta stays constant to round-off, in every stuck interval, with both solvers.

    Fixed-step: the last step of an interval may be the breakaway step, where the locked holding
    moment exceeded ``mu r N`` by the end of the step and the implicit slip step that replaces it
    still ends at rest after a slip of O(h^2); that step is a slip, not creep, and is left out."""
    exact6, fixed6 = fig6_runs
    for trajectory, breakaway_step in ((fig8_exact, 0), (exact6, 0), (fig8_fixed, 1), (fixed6, 1)):
        theta = trajectory.theta[0]
        intervals = stuck_intervals(trajectory.t, trajectory.stuck[0])
        assert intervals
        for start, end in intervals:
            inside = np.flatnonzero((trajectory.t >= start) & (trajectory.t <= end))
            if end < trajectory.t[-1]:
                inside = inside[: len(inside) - breakaway_step]
            if len(inside) < 2:
                continue
            assert np.ptp(theta[inside]) <= 1e-13 * np.abs(theta).max(), (start, end)
    assert len(stuck_intervals(exact6.t, exact6.stuck[0])) >= 3  # stick-slip is prevalent (Fig. 6)
    long_stuck = [b - a for a, b in stuck_intervals(fixed6.t, fixed6.stuck[0]) if b - a > 0.01]
    assert len(long_stuck) >= 3


def test_locked_propagator_does_not_creep():
    """A joint stuck with a large friction capacity, beams vibrating and a pulse acting: theta stays
    constant to round-off over 2000 steps of the scheme's reference (and of the kernel). Holding
    the step's initial holding moment constant over each step instead (the scheme docs/design.md
    warns about) drifts by orders of magnitude more."""
    model = TwoBeamModel()
    system = model.system()
    h = 1e-4
    n_steps = 2000
    stepper = ZOHStepper(system, h)
    x = np.array([[0.01, -0.02, 0.0, 0.0]])
    G, amp, dur = model.force_vector(1, 0.25)[None], np.array([25.0]), np.array([0.01])
    reference = LCPCore(OneJointStructure(system), h, 1)
    reference.reset([0], x, G, amp, dur, stuck=np.array([[True]]))
    kernel = JointCore(system, h, 1)
    kernel.reset([0], x, G, amp, dur, np.array([system.mu]), np.ones(1))
    kernel.stuck[:] = True
    force = 1e3 / (system.mu * system.r)  # a friction capacity mu r N of 1e3 N m
    x_held = x.copy()
    theta0 = float(x[0] @ system.D1)
    for _ in range(n_steps):
        reference.advance(np.array([[force]]), 1)
        kernel.advance(np.array([force]), 1)
        assert reference.stuck[0, 0] and kernel.stuck[0]
        # held-moment variant, no pulse: x' = A x + B u with u frozen at its start-of-step value
        u = system.holding_moment(x_held[0])
        x_held = (stepper.Phi @ x_held[0] + stepper.Gamma_B * u)[None]
    held_drift = abs(float(x_held[0] @ system.D1) - theta0)
    for x_end in (reference.x, kernel.x):
        drift = abs(float(x_end[0] @ system.D1) - theta0)
        # round-off: a few ulps of theta per step
        assert drift <= n_steps * 4 * np.finfo(float).eps * abs(theta0)
        assert held_drift > 1e3 * drift
        assert np.ptp(x_end[0, :2]) > 0  # the beams did move


def test_batch_equals_one_at_a_time():
    """A batch of different laws and pulses (fixed-step) equals each run alone, to round-off."""
    laws = [FIG8, PAPER_ACTIVE_LAW, ActiveLaw(K0=5.0, K1=2000.0, K2=3000.0), ActiveLaw(),
            ActiveLaw(K0=10.0, K1=500.0)]
    pulses = [PAPER_PULSE, Pulse(2, 0.6, -30.0, 0.004), Pulse(1, 0.5, 10.0, 0.0137),
              Pulse(2, 0.1, 50.0, 0.02), Pulse(1, 0.9, 5.0, 0.00033)]
    batch = simulate_two_beam(laws, pulses, t_end=0.3, dt=1e-3)
    assert batch.x.shape[0] == 5
    assert batch.stuck.any() and not batch.stuck.all()
    for e, (law, pulse) in enumerate(zip(laws, pulses, strict=True)):
        alone = simulate_two_beam(law, pulse, t_end=0.3, dt=1e-3)
        scale = np.abs(alone.x).max()
        np.testing.assert_allclose(batch.x[e], alone.x[0], rtol=0, atol=1e-12 * scale)
        np.testing.assert_array_equal(batch.stuck[e], alone.stuck[0])
        np.testing.assert_allclose(batch.normal_force[e], alone.normal_force[0], rtol=1e-12, atol=1e-12)
        assert batch.energy_ref[e] == pytest.approx(alone.energy_ref[0], rel=1e-12)
