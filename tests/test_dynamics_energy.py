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


def test_fixed_step_passive_preload_balance_and_its_crossing_error():
    """Passive joint with ``k0 tan(alpha) > 0`` (Fig. 9): holding ``r k0 tan(alpha) Sgn(theta)``
    over a step adds ``2 c |theta_{k+1}|`` at each zero crossing of theta (first order). With that
    term the fixed-step balance closes to round-off, and the term itself shrinks like h."""
    law = LAWS[3]
    model = TwoBeamModel()
    c = model.params.r * law.k0 * law.tan_alpha
    totals = []
    for h in (1e-3, 5e-4):
        run = simulate_two_beam(law, PAPER_PULSE, t_end=0.3, dt=h)
        theta = run.theta[0]
        added = np.concatenate([[0.0], np.cumsum(crossing_error(theta[:-1], theta[1:], c))])
        work_dist = disturbance_work(run, model, PAPER_PULSE, h)
        residual = run.energy[0] - run.energy[0, 0] - (work_dist - run.work_friction[0] + added)
        assert np.abs(residual).max() <= 1e-12 * run.energy.max()
        assert added[-1] > 0.0
        totals.append(added[-1] / run.energy.max())
    assert totals[1] < 0.75 * totals[0]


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


def fixed_step_gain_bound(system, h, e_lin, friction, conservative):
    """Largest energy gain a correctly signed implicit friction step can produce [J].

    In a step with the joint moment ``u = M_f + u_c`` held, the exact ZOH solution changes the
    stored linear energy by ``-u delta_theta - W_damp``. Friction gains energy only if
    ``M_f delta_theta < 0``; since the end-of-step slip rate has the sign of ``M_f`` (or is 0),
    theta_dot then vanishes somewhere in the step, so ``|theta_dot| <= h a`` and
    ``|delta_theta| <= h^2 a / 2`` with ``a = max |theta_ddot|`` over the step. And
    ``|theta_ddot| <= sigma sqrt(2 E_lin(t)) + beta`` (``sigma = ||D2 A P^-1/2||`` in the energy
    norm, ``beta = |D2 B| |u|``) with ``E_lin(t) <= E_lin,k + |u| h^2 a`` inside such a step, so
    ``a - beta <= y`` where ``y^2 = sigma^2 (2 E_lin,k + 2 |u| h^2 (y + beta))``; solving gives the
    bound ``|M_f| h^2 a / 2`` used here, without any fudge factor.

    A sign error in the friction (moment along the motion) gains ``|M_f| h |theta_dot|`` in every
    slipping step instead, i.e. ~``2 / (h omega)`` times this bound.

    :param e_lin: linear stored energy at the start of each step [J]
    """
    P_inv_sqrt = np.linalg.inv(np.linalg.cholesky(system.P)).T
    sigma = np.linalg.norm(system.D2 @ system.A @ P_inv_sqrt)
    u = np.abs(friction + conservative)
    beta = abs(system.slip_gain) * u
    c = sigma**2 * u * h * h
    y = c + np.sqrt(c * c + 2.0 * sigma**2 * (e_lin + u * h * h * beta))
    return 0.5 * h * h * np.abs(friction) * (y + beta)


def free_fixed_step_run(law, params, x0, h, n_steps, forces):
    """Run a batch through :class:`JointCore`; return per-step energies, moments and thetas."""
    model = TwoBeamModel(params)
    system = model.system(law.linear_stiffness(params.r))
    E = len(x0)
    passive = law if isinstance(law, PassiveLaw) else None
    core = JointCore(system, h, E, passive=passive)
    zeros = np.zeros(E)
    core.reset(np.arange(E), x0, np.zeros_like(x0), zeros, zeros, np.full(E, params.mu), np.ones(E))
    energy = [core.energy.copy()]
    e_lin = [system.linear_energy(core.x)]
    theta = [core.x @ system.D1]
    friction = []
    for k in range(n_steps):
        if passive is None:
            th, th_dot = core.joint_state()
            command = forces[k] + law.normal_force(th, th_dot, params.r)
        else:
            command = zeros
        result = core.advance(command, 1)
        energy.append(result.energy)
        e_lin.append(system.linear_energy(core.x))
        theta.append(core.x @ system.D1)
        friction.append(result.friction_moment)
    c = params.r * law.k0 * law.tan_alpha if passive is not None else 0.0
    return system, np.array(energy), np.array(e_lin), np.array(theta), np.array(friction), c


@settings(max_examples=50, deadline=None, derandomize=True, suppress_health_check=[HealthCheck.too_slow])
@given(
    law=st.one_of(active_laws, passive_laws),
    params=params_strategy,
    entries=st.lists(st.lists(state_entries, min_size=4, max_size=4), min_size=4, max_size=4),
    scale=st.floats(1e-4, 1e-2, **finite),
    h=st.sampled_from([1e-4, 5e-4, 2e-3]),
    seed=st.integers(0, 2**31 - 1),
)
def test_fixed_step_free_response_gains_at_most_the_reversal_bound(law, params, entries, scale, h, seed):
    """Free response of a batch of four random states under a random law plus random normal-force
    commands (some negative: they are clipped to 0).

    The bound: the implicit friction can inject energy only in a step in which the slip rate
    vanishes (a reversal or a stick inside the step), by at most ``h^2 |M_f| max|theta_ddot| / 2``
    (derived in :func:`fixed_step_gain_bound`); the passive preload term adds exactly
    :func:`crossing_error` at a zero crossing of theta. The assertion is ``gain_k <= bound_k +
    crossing_k + 1e-13 E_0`` for every step (the last term is round-off).

    Measured: a hypothesis search that maximises gain/bound (``target``, 400 examples) reaches
    0.984, so the bound is tight; it is approached when the joint comes to rest at the very end
    of a step under strong deceleration, where the held implicit moment pushes along the motion
    to stop it exactly there. With the friction sign flipped the ratio is 15-270 (h = 2e-3 to
    1e-4) from the first slipping step, so a sign error cannot pass."""
    x0 = np.stack([random_state(row, scale) for row in entries])
    rng = np.random.default_rng(seed)
    n_steps = 150
    forces = rng.uniform(-20.0, 60.0, size=(n_steps, len(x0)))
    system, energy, e_lin, theta, friction, c = free_fixed_step_run(law, params, x0, h, n_steps, forces)
    gain = np.diff(energy, axis=0)
    conservative = c * np.sign(theta[:-1])
    bound = fixed_step_gain_bound(system, h, e_lin[:-1], friction, conservative)
    crossing = crossing_error(theta[:-1], theta[1:], c)
    allowed = bound + crossing + 1e-13 * energy[0]
    assert np.all(gain <= allowed), float(np.max(gain - allowed))
