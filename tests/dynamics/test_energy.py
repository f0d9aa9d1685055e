"""Energy: the balance stored + dissipated = injected, and passivity of the free response.

A semi-active joint can only remove energy (paper, Sec. II). The event-driven solver integrates
the friction, damping and disturbance work alongside the state; the fixed-step solver's friction
work per step is ``M_f * delta_theta`` (the moment is held over the step).
"""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from jointgym.dynamics import (
    PAPER_PULSE,
    ActiveLaw,
    JointCore,
    PassiveLaw,
    TwoBeamModel,
    TwoBeamParams,
    simulate_exact,
    simulate_two_beam,
)
from jointgym.dynamics.paper_values import PAPER_PASSIVE_JOINTS

LAWS = [
    ActiveLaw(K0=25.0),
    ActiveLaw(K0=5.0, K1=2000.0, K2=3000.0),
    PAPER_PASSIVE_JOINTS[6],
    PAPER_PASSIVE_JOINTS[9],
]
LAW_IDS = ["constant-25N", "K-law", "passive-k0=0", "passive-fig9"]


def exact_run(law, params, t_end=0.5, n=501):
    model = TwoBeamModel(params)
    system = model.system(law.linear_stiffness(params.r))
    t = np.linspace(0.0, t_end, n)
    return simulate_exact(system, law, model.force_vector(1, 0.25), 25.0, 0.01, np.zeros(4), t_end, t)


@pytest.mark.parametrize("zeta", [0.0, 0.02])
@pytest.mark.parametrize("law", LAWS, ids=LAW_IDS)
def test_event_driven_energy_balance(law, zeta):
    """``E(t) - E(0) = W_dist - W_fric - W_damp`` to 1e-8 of the peak energy (measured ~1e-10)."""
    run = exact_run(law, TwoBeamParams(zeta=zeta))
    residual = run.energy - run.energy[0] - (run.work_disturbance - run.work_friction - run.work_damping)
    assert np.abs(residual).max() <= 1e-8 * run.energy.max()
    assert run.work_friction[-1] > 0.1 * run.energy.max()  # friction did dissipate
    assert np.all(np.diff(run.work_friction) >= -1e-12 * run.energy.max())
    if zeta > 0:
        assert run.work_damping[-1] > 0.0


def disturbance_work(trajectory, model, pulse, h):
    """Work of a whole-step pulse ``F = amp`` on ``[0, dur)`` at ``x_F``: ``amp * (w(x_F, t) - w(x_F, 0))``
    while it acts, then constant [J]. Exact for the discrete trajectory (the force is constant over
    each step and its power is ``amp * w_dot(x_F)``)."""
    n = model.n
    g = model.force_vector(pulse.beam, pulse.x)[2 * n:]
    q = trajectory.x[0, :, : 2 * n]
    k_off = int(round(pulse.dur / h))
    assert abs(k_off * h - pulse.dur) < 1e-12
    work = pulse.amp * (q - q[0]) @ g
    work[k_off:] = work[k_off]
    return work


@pytest.mark.parametrize("law", [LAWS[0], LAWS[1], LAWS[2]], ids=LAW_IDS[:3])
def test_fixed_step_energy_balance_is_exact_for_zoh(law):
    """zeta = 0, active or linear-passive joint, pulse a whole number of steps: each step is the
    exact solution with the disturbance and the joint moment held, so ``E_k - E_0 = W_dist -
    sum(M_f delta_theta)`` holds to round-off (measured ~1e-14 of the peak energy)."""
    model = TwoBeamModel()
    h = 1e-3
    run = simulate_two_beam(law, PAPER_PULSE, t_end=0.5, dt=h)
    work_dist = disturbance_work(run, model, PAPER_PULSE, h)
    residual = run.energy[0] - run.energy[0, 0] - (work_dist - run.work_friction[0])
    assert np.abs(residual).max() <= 1e-12 * run.energy.max()


def test_fixed_step_energy_balance_with_damping_is_second_order():
    """zeta > 0: the only inexact term is the trapezoidal quadrature of the damping power used to
    check the balance, so the residual falls at order 2 (measured 1.2e-4 of the peak at 1 ms)."""
    params = TwoBeamParams(zeta=0.02)
    model = TwoBeamModel(params)
    system = model.system()
    residuals = []
    steps = [1e-3, 5e-4, 2.5e-4]
    for h in steps:
        run = simulate_two_beam(ActiveLaw(K0=25.0), PAPER_PULSE, params, t_end=0.3, dt=h)
        power = system.damping_power(run.x[0])
        work_damp = np.concatenate([[0.0], np.cumsum(0.5 * h * (power[1:] + power[:-1]))])
        work_dist = disturbance_work(run, model, PAPER_PULSE, h)
        residual = run.energy[0] - run.energy[0, 0] - (work_dist - run.work_friction[0] - work_damp)
        residuals.append(np.abs(residual).max() / run.energy.max())
    order = np.polyfit(np.log(steps), np.log(residuals), 1)[0]
    assert 1.8 < order < 2.2, residuals
    assert residuals[0] < 5e-4


def crossing_error(theta_start, theta_end, c):
    """Energy the fixed-step scheme adds when ``theta`` crosses 0 inside a step with the passive
    moment ``c Sgn(theta)`` held at its start-of-step value: ``V(theta_end) - V(theta_start) -
    u (theta_end - theta_start)`` with ``V = c |theta|``, ``u = c Sgn(theta_start)``; it is
    ``2 c |theta_end|`` on a sign change (``c |theta_end|`` from ``theta_start = 0``), else 0."""
    u = c * np.sign(theta_start)
    return c * (np.abs(theta_end) - np.abs(theta_start)) - u * (theta_end - theta_start)


def test_fixed_step_passive_preload_balance_and_passivity():
    """Passive joint with ``k0 tan(alpha) > 0`` (Fig. 9). The moment ``r k0 tan(alpha) Sgn(theta)``
    is held at its start-of-step value, which at a zero crossing of theta would add
    :func:`crossing_error` (``2 c |theta_{k+1}|``); the balance ``E_k - E_0 = W_dist - W_fric +
    crossings`` closes to round-off with the reported friction work, crossings do occur, and the
    passivity projection makes the friction work of every step cover its crossing term, so the
    joint never adds energy (the disturbance's work aside)."""
    law = LAWS[3]
    model = TwoBeamModel()
    c = model.params.r * law.k0 * law.tan_alpha
    for h in (1e-3, 5e-4):
        run = simulate_two_beam(law, PAPER_PULSE, t_end=0.3, dt=h)
        theta = run.theta[0]
        crossing = crossing_error(theta[:-1], theta[1:], c)
        added = np.concatenate([[0.0], np.cumsum(crossing)])
        work_dist = disturbance_work(run, model, PAPER_PULSE, h)
        residual = run.energy[0] - run.energy[0, 0] - (work_dist - run.work_friction[0] + added)
        assert np.abs(residual).max() <= 1e-12 * run.energy.max()
        assert added[-1] > 0.0
        joint_gain = np.diff(run.energy[0] - work_dist)
        assert joint_gain.max() <= 1e-13 * run.energy.max()
        assert np.all(np.diff(run.work_friction[0]) >= crossing - 1e-13 * run.energy.max())


# ---------------------------------------------------------------------------------------------
# Passivity of the free response (hypothesis)

finite = dict(allow_nan=False, allow_infinity=False)
state_entries = st.floats(-1.0, 1.0, **finite)
active_laws = st.builds(
    ActiveLaw, K0=st.floats(0.0, 60.0, **finite), K1=st.floats(0.0, 1e4, **finite),
    K2=st.floats(0.0, 1e4, **finite),
)
passive_laws = st.builds(
    PassiveLaw, k0=st.floats(0.0, 30.0, **finite), k1=st.floats(0.0, 1e6, **finite),
    alpha_deg=st.floats(0.0, 30.0, **finite),
)
params_strategy = st.builds(
    TwoBeamParams, zeta=st.sampled_from([0.0, 0.01]), mu=st.floats(0.1, 0.8, **finite),
    k_r=st.sampled_from([0.0, 5.0]),
)


def random_state(entries, scale):
    """A modal state (one mode per beam) of displacement ~``scale`` m sqrt(kg) and velocity
    ~``60 scale`` (the beams' first frequencies are 22-70 rad/s)."""
    x = np.asarray(entries, dtype=float)
    return np.concatenate([x[:2] * scale, x[2:] * 60.0 * scale])


@settings(max_examples=40, deadline=None, derandomize=True, suppress_health_check=[HealthCheck.too_slow])
@given(
    law=st.one_of(active_laws, passive_laws),
    params=params_strategy,
    entries=st.lists(state_entries, min_size=4, max_size=4),
    scale=st.floats(1e-4, 1e-2, **finite),
)
def test_event_driven_free_response_never_gains_energy(law, params, entries, scale):
    """No disturbance: the stored energy is non-increasing (to the solver tolerance, 1e-8 of E(0)),
    and the energy balance holds."""
    x0 = random_state(entries, scale)
    model = TwoBeamModel(params)
    system = model.system(law.linear_stiffness(params.r))
    t = np.linspace(0.0, 0.15, 151)
    run = simulate_exact(system, law, model.force_vector(1, 0.25), 0.0, 0.0, x0, t[-1], t)
    e0 = run.energy[0]
    assert np.diff(run.energy).max(initial=0.0) <= 1e-8 * max(e0, 1e-300)
    residual = run.energy - e0 + run.work_friction + run.work_damping
    assert np.abs(residual).max() <= 1e-8 * max(e0, 1e-300)


def free_fixed_step_run(law, params, x0, h, n_steps, forces):
    """Run a batch through :class:`JointCore`; return the per-step stored energies and the
    friction work of every step."""
    model = TwoBeamModel(params)
    system = model.system(law.linear_stiffness(params.r))
    E = len(x0)
    passive = law if isinstance(law, PassiveLaw) else None
    core = JointCore(system, h, E, passive=passive)
    zeros = np.zeros(E)
    core.reset(np.arange(E), x0, np.zeros_like(x0), zeros, zeros, np.full(E, params.mu), np.ones(E))
    energy = [core.energy.copy()]
    work = []
    for k in range(n_steps):
        if passive is None:
            th, th_dot = core.joint_state()
            command = forces[k] + law.normal_force(th, th_dot, params.r)
        else:
            command = zeros
        result = core.advance(command, 1)
        energy.append(result.energy)
        work.append(result.friction_work)
    return np.array(energy), np.array(work)


def random_states(params, entries, scale, rng):
    """Four modal states: with one mode per beam, :func:`random_state` of ``entries``; with more,
    random states whose energy is spread evenly over the modes (``x = P^-1/2 z``, so the stiff
    high modes move fast), of the same energy as the one-mode states of that ``scale``."""
    if params.n_modes == 1:
        return np.stack([random_state(row, scale) for row in entries])
    system = TwoBeamModel(params).system()
    L = np.linalg.cholesky(system.P)
    z = rng.standard_normal((len(entries), system.size)) * (60.0 * scale / np.sqrt(system.size / 4))
    return np.linalg.solve(L.T, z.T).T


steep_passive_laws = st.builds(
    PassiveLaw, k0=st.floats(0.0, 30.0, **finite), k1=st.floats(0.0, 1e6, **finite),
    alpha_deg=st.floats(30.0, 85.0, **finite),
)


@settings(max_examples=60, deadline=None, derandomize=True, suppress_health_check=[HealthCheck.too_slow])
@given(
    law=st.one_of(active_laws, passive_laws, steep_passive_laws),
    params=params_strategy,
    n_modes=st.sampled_from([1, 1, 2, 4, 8, 16, 24, 32]),
    entries=st.lists(st.lists(state_entries, min_size=4, max_size=4), min_size=4, max_size=4),
    scale=st.floats(1e-4, 1e-2, **finite),
    h=st.sampled_from([1e-4, 5e-4, 2e-3]),
    seed=st.integers(0, 2**31 - 1),
)
def test_fixed_step_free_response_never_gains_energy(law, params, n_modes, entries, scale, h, seed):
    """Free response of a batch of four random states under a random law (steep passive contours
    up to 85 degrees included) plus random normal-force commands (some negative: they are clipped
    to 0), 1 to 32 modes per beam: no step adds energy, beyond round-off (1e-12 of E_0), and no
    step's friction work is negative. (Before the passivity projection of the held moment a step
    could gain up to ``h^2 |M_f| max|theta_ddot| / 2`` at a reversal inside the step, plus
    ``2 c |theta_{k+1}|`` at a zero crossing under the passive joint's held ``c Sgn(theta)``, and
    much more with modes the step does not resolve: a 16-mode run under ``K2 = 6000`` grew to
    1e40 times its energy.)"""
    params = params.with_(n_modes=n_modes)
    rng = np.random.default_rng(seed)
    x0 = random_states(params, entries, scale, rng)
    n_steps = 150
    forces = rng.uniform(-20.0, 60.0, size=(n_steps, len(x0)))
    energy, work = free_fixed_step_run(law, params, x0, h, n_steps, forces)
    tolerance = 1e-12 * energy[0]
    assert np.all(np.diff(energy, axis=0) <= tolerance), float(np.max(np.diff(energy, axis=0) / energy[0]))
    assert np.all(work >= -tolerance)
