"""Several joints, the physics against physics: two spans against the two-beam solver,
the fixed-step solver's convergence to the event-driven reference, the event-driven solver on
two spans against the two-beam model and its passivity under the joint laws, sticking of two
joints at once, one joint releasing while the other holds, passivity over random structures and
forces."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from jointgym.dynamics.core import JointCore, reference_energy
from jointgym.dynamics.event_driven import simulate_exact, simulate_structure_exact
from jointgym.dynamics.fixed_step import _phi_psi
from jointgym.dynamics.joints import ActiveLaw, PassiveLaw
from jointgym.dynamics.lcp_step import VERTEX_TOLERANCE, LCPCore, box_lcp, theta_scales
from jointgym.dynamics.model import TwoBeamModel
from jointgym.dynamics.paper_values import PAPER_PASSIVE_JOINTS
from jointgym.dynamics.params import TwoBeamParams
from jointgym.dynamics.structure import StructureModel, StructureParams

STEEP = PassiveLaw(k0=5.0, k1=1_000_000.0, alpha_deg=10.0)


# -- settings ------------------------------------------------------------------------------------
@pytest.mark.parametrize(
    ("changes", "named"),
    [
        ({"L": (1.0,)}, "L must be"),
        ({"L": (1.0, -1.0)}, "L[1]"),
        ({"kinds": ("active",)}, "kinds must have 3"),
        ({"kinds": ("active", "glued", "free")}, "kinds[1]"),
        ({"mu": (0.5, 0.5, 11.0)}, "mu[2]"),
        ({"n_modes": 0}, "n_modes must be an integer >= 1 and <= 16, got 0"),
        ({"n_modes": (2, 0, 2, 2)}, "n_modes[1] must be an integer >= 1 and <= 32"),
        ({"mu": -1.0}, "mu must be >= 0"),
        ({"m": (0.4, 0.4)}, "m must have 4"),
        ({"zeta": 1.0}, "zeta"),
        ({"L": (1.0,) * 8, "kinds": ("active",) * 7}, "at most 6"),
        ({"n_modes": 17}, "n_modes must be an integer >= 1 and <= 16, got 17"),  # 4 spans: 64 in all
        ({"L": (1.0, 1.8), "kinds": ("active",), "n_modes": 33}, "n_modes must be an integer >= 1 and <= 32"),
        ({"L": (1.0, 1.8, 1.2), "kinds": ("active", "free"), "n_modes": (32, 32, 1)}, "at most 64 modes"),
    ],
)
def test_chain_params_refuse_bad_settings(changes: dict, named: str) -> None:
    with pytest.raises(ValueError, match=named.replace("[", r"\[").replace("]", r"\]")):
        StructureParams(**changes)


def test_a_structure_takes_up_to_the_kernels_state() -> None:
    """Modes per span up to 32 and 64 in all (the kernel's state of 128 entries): the two beams'
    limit, on any number of spans."""
    model = StructureModel(StructureParams(L=(1.0, 1.8, 1.2, 0.9), n_modes=16, kinds=("active",) * 3))
    assert model.size == 128
    assert StructureModel(StructureParams(L=(1.0, 1.8), n_modes=32, kinds=("active",))).size == 128


@pytest.mark.parametrize("params", [TwoBeamParams(n_modes=3),
                                    TwoBeamParams(m1=0.3, L2=2.2, EI2=11.0, n_modes=2, zeta=0.01, k_r=4.0)])
def test_the_two_beams_are_the_two_span_structure_by_the_papers_formulas(params: TwoBeamParams) -> None:
    """``TwoBeamModel`` is built on the structure; its parts are the paper's closed forms (Eqs. 10,
    12, 14, 17, 20) evaluated as written, bit for bit."""
    p, n = params, params.n_modes
    two = TwoBeamModel(params)
    j = np.arange(1, n + 1, dtype=float)
    omega1 = j**2 * np.pi**2 * np.sqrt(p.EI1 / (p.m1 * p.L1**4))
    omega2 = j**2 * np.pi**2 * np.sqrt(p.EI2 / (p.m2 * p.L2**4))
    amp1, amp2 = np.sqrt(2.0 / (p.m1 * p.L1)), np.sqrt(2.0 / (p.m2 * p.L2))
    d = np.concatenate([-(amp1 * (j * np.pi / p.L1) * np.cos(j * np.pi)), amp2 * (j * np.pi / p.L2)])
    np.testing.assert_array_equal(two.omega, np.concatenate([omega1, omega2]))
    np.testing.assert_array_equal(two.d, d)
    np.testing.assert_array_equal(two.phi(0.3), amp1 * np.sin(j * np.pi * 0.3 / p.L1))
    np.testing.assert_array_equal(two.psi(0.7), amp2 * np.sin(j * np.pi * 0.7 / p.L2))
    stiffness = 2.5
    system = two.system(stiffness)
    W = np.diag(two.omega)
    K = W @ W + (p.k_r + stiffness) * np.outer(d, d)
    m = 2 * n
    A = np.block([[np.zeros((m, m)), np.eye(m)], [-K, -2.0 * p.zeta * W]])
    np.testing.assert_array_equal(system.A, A)
    np.testing.assert_array_equal(system.B, np.concatenate([np.zeros(m), -d]))
    np.testing.assert_array_equal(system.D1, np.concatenate([d, np.zeros(m)]))
    np.testing.assert_array_equal(system.P, np.block([[K, np.zeros((m, m))], [np.zeros((m, m)), np.eye(m)]]))
    chain = StructureModel(StructureParams(L=(p.L1, p.L2), m=(p.m1, p.m2), EI=(p.EI1, p.EI2), n_modes=n,
                                           kinds=("active",)))
    np.testing.assert_array_equal(chain.D[0], d)


# -- S = 2 is the two-beam solver -----------------------------------------------------------------
@pytest.mark.parametrize("n_modes", [1, 3])
@pytest.mark.parametrize("kind", ["active", "passive"])
def test_two_spans_reproduce_the_two_beam_solver(n_modes: int, kind: str) -> None:
    """Random pulses and random (often zero) normal forces: states, stuck flags and energy
    integrals of the chain solver equal the two-beam tasks' compiled solver (``JointCore`` on the
    two-beam model, built apart) to round-off."""
    params = TwoBeamParams(n_modes=n_modes)
    law = PassiveLaw(k0=5.0, k1=200_000.0, alpha_deg=10.0)
    chain = StructureModel(StructureParams(L=(params.L1, params.L2), n_modes=n_modes, kinds=(kind,),
                                           passive=law))
    two = TwoBeamModel(params)
    system = two.system(law.linear_stiffness(params.r) if kind == "passive" else 0.0)
    rng = np.random.default_rng(3)
    E, h = 6, 1e-4
    G = two.force_vector(np.array([1, 2] * 3), rng.uniform(0.1, 0.9, E))
    amp, dur = rng.uniform(5, 50, E), rng.uniform(0.002, 0.02, E)
    reference = JointCore(system, h, E, passive=law if kind == "passive" else None)
    x0 = np.zeros((E, system.size))
    reference.reset(np.arange(E), x0, G, amp, dur, np.full(E, params.mu),
                    reference_energy(system, x0, G, amp, dur))
    core = LCPCore(chain, h, E)
    core.reset(np.arange(E), np.zeros((E, chain.size)), G, amp, dur)
    worst, scale, stuck_seen = 0.0, 0.0, 0
    for _ in range(300):
        force = rng.uniform(0, 100, E) * (rng.uniform(size=E) < 0.7)
        ref = reference.advance(force, 10)
        got = core.advance(force[:, None] if kind == "active" else np.zeros((E, 0)), 10)
        worst = max(worst, np.abs(reference.x - core.x).max())
        scale = max(scale, np.abs(reference.x).max())
        np.testing.assert_array_equal(core.stuck[:, 0], reference.stuck)
        np.testing.assert_allclose(got["integral"], ref.energy_integral, rtol=1e-11, atol=0)
        stuck_seen += int(reference.stuck.sum())
        if kind == "passive":  # the vertex rule (which the two-beam solver lacks) never comes in here
            theta = core.x @ core.stepper.D1F.T
            at_vertex = np.abs(theta) <= VERTEX_TOLERANCE * theta_scales(core.x, core.stepper.D1F)
            assert not np.any(at_vertex & core.stuck)
    assert stuck_seen > 0  # the runs exercise sticking
    assert worst <= 1e-12 * scale


def test_free_joint_is_an_active_joint_without_force() -> None:
    rng = np.random.default_rng(0)
    runs = []
    for kind in ("free", "active"):
        model = StructureModel(StructureParams(L=(1.0, 1.4, 1.2), kinds=(kind, "active")))
        core = LCPCore(model, 1e-4, 2)
        core.reset([0, 1], np.zeros((2, model.size)), model.force_vector([1, 3], [0.3, 0.6]), 20.0, 0.01)
        forces = rng.uniform(0, 50, (20, 2))
        for force in forces:
            active = force[1:].repeat(2)
            command = active[:, None] if kind == "free" else np.c_[np.zeros(2), active]
            core.advance(command, 10)
        runs.append(core.x.copy())
        rng = np.random.default_rng(0)
    np.testing.assert_allclose(runs[0], runs[1], rtol=0, atol=1e-12 * np.abs(runs[1]).max())


def test_locked_joint_holds_theta_at_zero() -> None:
    model = StructureModel(StructureParams(kinds=("active", "locked", "passive")))
    core = LCPCore(model, 1e-4, 1)
    core.reset([0], np.zeros((1, model.size)), model.force_vector(2, 0.4), 30.0, 0.01)
    theta_locked, theta_peak = 0.0, 0.0
    for _ in range(200):
        core.advance(np.array([[40.0]]), 10)
        theta = core.x[0] @ model.D1.T
        theta_locked = max(theta_locked, abs(theta[1]))
        theta_peak = max(theta_peak, np.abs(theta).max())
    assert theta_locked <= 1e-13 * theta_peak


# -- the box LCP ----------------------------------------------------------------------------------
def test_box_lcp_against_enumeration() -> None:
    """Random SPD ``G`` and data: the solution satisfies the complementarity conditions (checked
    here independently) and equals the brute-force minimiser of the box QP."""
    rng = np.random.default_rng(1)
    for n in (2, 3, 6):
        root = rng.normal(size=(n, n))
        G = root @ root.T + 0.1 * np.eye(n)
        w = rng.normal(size=(200, n))
        b = rng.uniform(0.0, 1.0, size=(200, n))
        M, interior = box_lcp(G, w, b)
        rate = w - M @ G.T
        assert np.all(np.abs(M) <= b * (1 + 1e-12))
        assert np.all(np.abs(rate[interior]) <= 1e-9)
        bound = ~interior
        assert np.all((rate * np.sign(M))[bound] >= -1e-9)
        # the QP objective 1/2 M G M - w M is no lower at random feasible points
        objective = 0.5 * np.einsum("ei,ij,ej->e", M, G, M) - np.sum(w * M, axis=1)
        for _ in range(50):
            other = rng.uniform(-1, 1, size=b.shape) * b
            assert np.all(objective <= 0.5 * np.einsum("ei,ij,ej->e", other, G, other)
                          - np.sum(w * other, axis=1) + 1e-12)


# -- convergence to the event-driven reference ----------------------------------------------------
@pytest.fixture(scope="module")
def three_span_exact():
    model = StructureModel(StructureParams(L=(1.0, 1.8, 1.2), n_modes=2, kinds=("active", "active")))
    G = model.force_vector(1, 0.3)[0]
    force = np.array([20.0, 8.0])
    return model, G, force, simulate_structure_exact(model, force, 0.1, G=G, amp=25.0, dur=0.01)


#: the solver steps of the convergence tests [s]
STEPS = np.array([2e-4, 1e-4, 5e-5, 2.5e-5, 1.25e-5])


def fixed_step_errors(model: StructureModel, G: np.ndarray, force: np.ndarray, exact) -> np.ndarray:
    """The numpy reference's error against the event-driven ``exact`` run (the paper's pulse on
    ``G``, constant ``force``) at every step of ``STEPS``: the largest state error over 0.1 s,
    sampled every 1 ms, relative to the state's peak."""
    times = np.arange(1, 101) * 1e-3
    reference = exact.states(times)
    errors = []
    for h in STEPS:
        core = LCPCore(model, h, 1)
        core.reset([0], np.zeros((1, model.size)), G[None], 25.0, 0.01)
        states = []
        for _ in times:
            core.advance(force[None], int(round(1e-3 / h)))
            states.append(core.x[0].copy())
        errors.append(np.abs(np.array(states) - reference).max() / np.abs(reference).max())
    return np.array(errors)


def test_fixed_step_converges_at_first_order(three_span_exact) -> None:
    """Joint 1 reverses and joint 2 sticks and slips several times (events of the reference); the error
    over 0.1 s, as the step halves four times, falls at an order near one (least squares)."""
    model, G, force, exact = three_span_exact
    kinds = {(kind, joint) for _, kind, joint in exact.events}
    assert {("reverse", 0), ("stick", 1), ("slip", 1)} <= kinds  # joint 1 reverses; joint 2 sticks, slips
    errors = fixed_step_errors(model, G, force, exact)
    order = np.polyfit(np.log(STEPS), np.log(errors), 1)[0]
    assert 0.8 <= order <= 1.6, (order, errors)
    assert errors[-1] < 5e-4


@pytest.mark.parametrize(
    ("law", "events"),
    [
        # steep, no preload: its normal force follows |theta|; it sticks, breaks away, reverses, crosses 0
        (PassiveLaw(k0=0.0, k1=1_000_000.0, alpha_deg=10.0), {"stick", "slip", "reverse", "zero"}),
        # with a preload and its conservative moment: held at its vertex from the start, breaks away
        (PassiveLaw(k0=5.0, k1=200_000.0, alpha_deg=10.0), {"stick", "slip"}),
    ],
)
def test_fixed_step_converges_with_a_passive_joint(law: PassiveLaw, events: set[str]) -> None:
    """An active joint (10 N) and a passive joint: the fixed-step error falls at every halving of the
    step, at an order near one, against the event-driven reference."""
    model = StructureModel(StructureParams(L=(1.0, 1.8, 1.2), n_modes=2, kinds=("active", "passive"),
                                           passive=law))
    G = model.force_vector(1, 0.3)[0]
    force = np.array([10.0])
    exact = simulate_structure_exact(model, force, 0.1, G=G, amp=25.0, dur=0.01)
    assert events <= {kind for _, kind, joint in exact.events if joint == 1}
    errors = fixed_step_errors(model, G, force, exact)
    assert np.all(np.diff(errors) < 0)
    order = np.polyfit(np.log(STEPS), np.log(errors), 1)[0]
    assert 0.6 <= order <= 1.6, (order, errors)


@pytest.mark.parametrize("law", [ActiveLaw(K0=25.0), ActiveLaw(K0=5.0, K1=2000.0, K2=3000.0)],
                         ids=["constant", "K-law"])
def test_the_two_span_structure_and_the_two_beam_model_give_one_run(law: ActiveLaw) -> None:
    """The event-driven solver on the two-beam model (``simulate_exact``, the model's one joint)
    and on the two-span structure (``simulate_structure_exact``, built apart) gives the same run."""
    two = TwoBeamModel()
    model = StructureModel(StructureParams(L=(1.0, 1.8), n_modes=1, kinds=("active",)))
    G = two.force_vector(1, 0.25)
    times = np.linspace(0.0, 0.3, 61)
    run = simulate_exact(two.system(), law, G, 25.0, 0.01, np.zeros(4), 0.3, times)
    ours = simulate_structure_exact(model, [law], 0.3, G=G, amp=25.0, dur=0.01).sample(times)
    assert np.abs(ours.x - run.x).max() <= 1e-9 * np.abs(run.x).max()
    np.testing.assert_array_equal(ours.stuck[:, 0], run.stuck)


@settings(max_examples=12, deadline=None, derandomize=True, suppress_health_check=[HealthCheck.too_slow])
@given(
    kinds=st.sampled_from([("active", "active"), ("active", "passive"), ("passive", "active")]),
    n_modes=st.integers(1, 2),
    gains=st.lists(st.tuples(st.floats(0.0, 40.0), st.floats(0.0, 2e4), st.floats(0.0, 5e3)),
                   min_size=2, max_size=2),
    zeta=st.sampled_from([0.0, 0.01]),
    seed=st.integers(0, 2**16),
)
def test_the_joint_laws_on_several_joints_never_add_energy(kinds, n_modes, gains, zeta, seed) -> None:
    """Free response of three spans whose active joints follow ``N = K0 + K1 |x| + K2 |x_dot|``
    (the passive one Fig. 9's joint): the stored energy never grows, and it is the initial energy
    less the works of friction and damping (to 1e-8 of the initial energy)."""
    params = StructureParams(L=(1.0, 1.8, 1.2), n_modes=n_modes, kinds=kinds, zeta=zeta,
                             passive=PAPER_PASSIVE_JOINTS[9])
    model = StructureModel(params)
    laws = [ActiveLaw(*gain) for gain, kind in zip(gains, kinds, strict=True) if kind == "active"]
    x0 = np.random.default_rng(seed).normal(size=model.size) * np.repeat([1e-3, 6e-2], model.n)
    run = simulate_structure_exact(model, laws, 0.1, x0=x0).sample(np.linspace(0.0, 0.1, 101))
    e0 = run.energy[0]
    assert np.diff(run.energy).max() <= 1e-8 * e0
    residual = run.energy - e0 + run.work_friction + run.work_damping
    assert np.abs(residual).max() <= 1e-8 * e0
    assert np.diff(run.work_friction).min() >= -1e-12 * e0


def test_an_event_just_after_another_is_seen() -> None:
    """Two uncoupled copies of the two beams, the second 3e-15 s ahead of the first: each copy's
    rate reaches 0 just after the other's, and both reversals are events (friction never adds
    energy)."""
    from scipy.linalg import block_diag

    from jointgym.dynamics.event_driven import FrictionStructure, one_joint_structure, simulate_run

    one = one_joint_structure(TwoBeamModel().system(), ActiveLaw(K0=25.0))
    x0 = np.array([0.0, 0.0, 0.3, -0.2])
    ahead = simulate_run(one, 0.05, x0).states(np.array([3e-15]))[0]
    pair = FrictionStructure(*(block_diag(m, m) for m in (one.A, one.B, one.D1, one.D2, one.P, one.Q)),
                             np.array([0, 1]), np.array([], dtype=int),
                             *(np.r_[v, v] for v in (one.mu_r, one.k0, one.k1, one.k2, one.c)))
    run = simulate_run(pair, 0.05, np.r_[x0, ahead])
    assert {joint for _, kind, joint in run.events if kind == "reverse"} == {0, 1}
    sampled = run.sample(np.linspace(0.0, 0.05, 101))
    assert np.diff(sampled.energy).max() <= 0.0


def test_a_stiff_rate_gain_keeps_the_energy_balance() -> None:
    """``K2 = 1e6 N/(m/s)``: the slip phases are far faster than the beams; the works, integrated on
    each phase's own time scale, still balance the energy to 1e-8 of its peak."""
    two = TwoBeamModel()
    times = np.linspace(0.0, 0.1, 101)
    run = simulate_exact(two.system(), ActiveLaw(K0=5.0, K1=2000.0, K2=1e6), two.force_vector(1, 0.25),
                         25.0, 0.01, np.zeros(4), 0.1, times)
    residual = run.energy - run.energy[0] - (run.work_disturbance - run.work_friction - run.work_damping)
    assert np.abs(residual).max() <= 1e-8 * run.energy.max()


def test_the_works_balance_however_coarse_the_samples() -> None:
    """A damped free ring-down over 10 s (one phase, about 110 periods of the faster mode) sampled
    only at its ends: the damping's work is integrated on the flow between the samples and
    balances the energy to 1e-8."""
    two = TwoBeamModel(TwoBeamParams(zeta=0.02))
    x0 = np.array([0.0, 0.0, 0.3, 0.2])
    run = simulate_exact(two.system(), ActiveLaw(), two.force_vector(1, 0.25), 0.0, 0.0, x0, 10.0,
                         np.array([0.0, 10.0]), sample=2e-5)
    residual = run.energy - run.energy[0] + run.work_friction + run.work_damping
    assert run.work_damping[-1] > 0.9 * run.energy[0]
    assert np.abs(residual).max() <= 1e-8 * run.energy[0]


def test_the_event_driven_solver_refuses_bad_input() -> None:
    model = StructureModel(StructureParams(L=(1.0, 1.8, 1.2), n_modes=1, kinds=("active", "active")))
    with pytest.raises(ValueError, match="one ActiveLaw per active joint"):
        simulate_structure_exact(model, [ActiveLaw(K0=1.0)], 0.1)
    with pytest.raises(ValueError, match="normal_force must be >= 0"):
        simulate_structure_exact(model, np.array([1.0, -1.0]), 0.1)
    with pytest.raises(ValueError, match="must be at most 13.3333 s long"):
        simulate_structure_exact(model, np.array([1.0, 1.0]), 1000.0)
    with pytest.raises(ValueError, match="one ActiveLaw per active joint"):
        simulate_structure_exact(model, [ActiveLaw(K0=5.0), PassiveLaw(k0=5.0, k1=2e5, alpha_deg=10.0)], 0.1)
    with pytest.raises(ValueError, match="more than 3 phases between events"):
        simulate_structure_exact(model, np.array([20.0, 8.0]), 0.1, G=model.force_vector(1, 0.3)[0],
                                 amp=25.0, dur=0.01, max_events=3)
    two = TwoBeamModel()
    with pytest.raises(ValueError, match="t_eval must be sorted times"):
        simulate_exact(two.system(), ActiveLaw(K0=5.0), two.force_vector(1, 0.25), 25.0, 0.01, np.zeros(4),
                       0.1, np.array([0.0, np.nan]))


# -- known answers ---------------------------------------------------------------------------------
def _locked_flow(model: StructureModel, joints: np.ndarray, x0: np.ndarray, t: np.ndarray) -> np.ndarray:
    A_C, _, _ = model.constrained(joints)
    Phi, _ = _phi_psi(A_C, t)
    return np.einsum("kij,j->ki", Phi, x0)


def test_two_joints_stick_at_once() -> None:
    """Spans 1 and 3 alike and only span 2 moving: by symmetry both joints' rates are equal, so
    both stick in the same step (and at the same instant in the event-driven reference); from
    there on the structure is the continuous beam: the motion equals the exact flow of the
    both-locked dynamics and the energy stays constant."""
    model = StructureModel(StructureParams(L=(1.0, 1.8, 1.0), n_modes=1, kinds=("active", "active")))
    x0 = np.zeros(model.size)
    x0[model.n + 1] = 0.5  # span 2's first mode, moving
    force = np.array([300.0, 300.0])
    exact = simulate_structure_exact(model, force, 0.2, x0=x0)
    sticks = [t for t, kind, _ in exact.events if kind == "stick"]
    assert len(sticks) >= 2 and sticks[1] - sticks[0] <= 1e-12
    h = 1e-5
    core = LCPCore(model, h, 1)
    core.reset([0], x0[None], np.zeros((1, model.size)), 0.0, 0.0)
    step = 0
    while not core.stuck.any():
        core.advance(force[None], 1)
        step += 1
    assert core.stuck.all()  # the two in the same step
    assert abs(step * h - sticks[0]) <= 2 * h
    start = core.x[0].copy()
    states, energies = [], []
    for _ in range(2000):
        core.advance(force[None], 1)
        states.append(core.x[0].copy())
        energies.append(core.energy[0])
    assert core.stuck.all()
    expected = _locked_flow(model, np.array([0, 1]), start, h * np.arange(1, 2001))
    assert np.abs(np.array(states) - expected).max() <= 1e-10 * np.abs(expected).max()
    assert np.ptp(energies) <= 1e-12 * energies[0]


def test_one_joint_releases_while_the_other_holds() -> None:
    """Both joints start stuck on a state of the continuous beam. Joint 1 (a large force) holds
    for good; joint 2 releases in the first step at which the continuous beam's holding moment
    there (the exact locked flow, computed here apart from the solver) exceeds ``mu r N_2``.
    After that, joint 1's ``theta`` is constant and the motion is that of the structure with joint
    1 locked and joint 2 slipping under the same force."""
    params = StructureParams(L=(1.0, 1.8, 1.2), n_modes=2, kinds=("active", "active"))
    model = StructureModel(params)
    rng = np.random.default_rng(5)
    x0 = rng.normal(size=model.size) * 0.02
    D = model.D
    for part in (slice(0, model.n), slice(model.n, None)):  # theta = theta_dot = 0 at both joints
        x0[part] -= D.T @ np.linalg.solve(D @ D.T, D @ x0[part])
    h = 1e-4
    force = np.array([1e5, 800.0])
    bound = params.mu[1] * params.r * force[1]
    joints = np.array([0, 1])
    A_C, _, H = model.constrained(joints)
    times = h * np.arange(1, 3001)
    holding = _locked_flow(model, joints, x0, times) @ (H @ model.matrices[0]).T
    first = int(np.flatnonzero(np.abs(holding[:, 1]) > bound)[0])  # step index (0-based)
    assert first > 5
    core = LCPCore(model, h, 1)
    core.reset([0], x0[None], np.zeros((1, model.size)), 0.0, 0.0, stuck=np.ones((1, 2), dtype=bool))
    released = None
    for k in range(3000):
        core.advance(force[None], 1)
        if released is None and not core.stuck[0, 1]:
            released = k
            after = core.x[0].copy()
            break
    assert released == first
    assert core.stuck[0, 0]
    theta_1 = core.x[0, : model.n] @ D[0]
    # the same from here with joint 1 locked
    locked = StructureModel(params.with_(kinds=("locked", "active")))
    twin = LCPCore(locked, h, 1)
    twin.reset([0], after[None], np.zeros((1, model.size)), 0.0, 0.0)
    thetas = []
    for _ in range(1000):
        core.advance(force[None], 1)
        twin.advance(force[1:][None], 1)
        thetas.append(core.x[0, : model.n] @ D[0])
    assert core.stuck[0, 0]
    assert np.ptp(thetas + [theta_1]) <= 1e-12 * np.abs(core.x[0]).max()
    assert np.abs(core.x - twin.x).max() <= 1e-9 * np.abs(core.x).max()


# -- passivity -------------------------------------------------------------------------------------
@settings(max_examples=30, deadline=None, derandomize=True, suppress_health_check=[HealthCheck.too_slow])
@given(
    spans=st.integers(2, 5),
    modes=st.integers(1, 3),
    kinds_seed=st.integers(0, 10**6),
    steep=st.booleans(),
    zeta=st.sampled_from([0.0, 0.01]),
)
def test_energy_never_grows_without_a_pulse(spans: int, modes: int, kinds_seed: int, steep: bool,
                                            zeta: float) -> None:
    """Random structures (span lengths, joint kinds), random initial states on the locked
    constraints, random normal forces changing every 1 ms (half of them zero), steep passive
    joints: the stored energy never rises over a solver step beyond round-off."""
    rng = np.random.default_rng(kinds_seed)
    kinds = tuple(rng.choice(["active", "passive", "locked", "free"], size=spans - 1))
    law = STEEP if steep else PassiveLaw(k0=20.0, k1=200_000.0, alpha_deg=25.0)
    params = StructureParams(L=tuple(rng.uniform(0.6, 2.0, spans)), n_modes=modes, kinds=kinds, passive=law,
                         zeta=zeta, mu=tuple(rng.uniform(0.2, 0.8, spans - 1)))
    model = StructureModel(params)
    E = 4
    x0 = rng.normal(size=(E, model.size)) * 0.05
    if len(model.locked):
        D = model.D[model.locked]
        for part in (slice(0, model.n), slice(model.n, None)):
            x0[:, part] -= np.linalg.solve(D @ D.T, D @ x0[:, part].T).T @ D
    core = LCPCore(model, 1e-4, E)
    core.reset(np.arange(E), x0, np.zeros((E, model.size)), 0.0, 0.0)
    energy = core.energy.copy()
    start = energy.copy()
    for _ in range(60):
        force = rng.uniform(0, 200, (E, len(model.active))) * (rng.uniform(size=(E, 1)) < 0.5)
        for _ in range(10):
            core.advance(force, 1)
            assert np.all(core.energy <= energy + 1e-11 * start)
            energy = core.energy.copy()
