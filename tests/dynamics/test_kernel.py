"""The compiled solver kernel (``_kernel.c``, behind :class:`JointCore`) against the numpy
reference of the scheme, :class:`~jointgym.dynamics.lcp_step.LCPCore` on the system's
:class:`~jointgym.dynamics.model.OneJointStructure`, on random
scenarios: both models, several mode counts, pulses that end inside a step, actuator lag, the
passive joint with its ``Sgn(theta)`` moment, per-environment friction and force sequences that
stick, slip and switch."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from jointgym.dynamics import JointCore, TwoBeamModel, TwoBeamParams, reference_energy
from jointgym.dynamics.joints import PassiveLaw
from jointgym.dynamics.lcp_step import LCPCore
from jointgym.dynamics.model import LinearJointSystem, OneJointStructure, sdof_force_vector, sdof_system
from jointgym.dynamics.params import SDOFParams
from jointgym.dynamics.pulse import sample_pulses


def forces(rng: np.random.Generator, steps: int, E: int) -> np.ndarray:
    """Piecewise-constant forces held 1-20 control periods: stick, slip and switch."""
    out = np.empty((steps, E))
    for e in range(E):
        k = 0
        while k < steps:
            hold = int(rng.integers(1, 20))
            out[k : k + hold, e] = rng.choice([0.0, 2.0, 10.0, 25.0, 60.0, 500.0])
            k += hold
    return out


def assert_moments_agree(got: np.ndarray, want: np.ndarray, vertex_gain: float) -> None:
    """Friction moments equal to round-off. With a passive joint resting at its vertex
    (``theta = 0`` to round-off) the held moment splits into friction and ``c Sgn(theta)`` by the
    round-off sign of theta, so there the two may differ by a whole multiple of ``c``
    (``vertex_gain``; a sum over substeps by several), with the total joint moment the same (the
    states are compared separately)."""
    close = np.isclose(got, want, rtol=1e-7, atol=1e-9)
    if vertex_gain:
        multiple = np.abs(got - want) / vertex_gain
        close |= np.isclose(multiple, np.round(multiple), rtol=0, atol=1e-6)
    assert close.all(), (got, want)


def reference(system: LinearJointSystem, h: float, passive: PassiveLaw | None, tau: float, x0: np.ndarray,
              G: np.ndarray, amp: np.ndarray, dur: np.ndarray, mu: np.ndarray) -> LCPCore:
    """The numpy reference of ``JointCore(system, h, passive=passive, actuator_tau=tau)``, reset
    to the same episodes."""
    ref = LCPCore(OneJointStructure(system, passive), h, len(x0), actuator_tau=tau)
    ref.reset(np.arange(len(x0)), x0, G, amp, dur, np.asarray(mu, dtype=float)[:, None])
    return ref


def compare(core: JointCore, ref: LCPCore, commands: np.ndarray, substeps: int) -> int:
    """Advance both; assert agreement at round-off every control period; return the number of
    stick/slip switches seen (so a test can require that the scenario exercised them)."""
    vertex_gain = float(ref.model.conservative_gain[0])
    passive = len(ref.model.passive) > 0  # its commands are ignored
    switches = 0
    for command in commands:
        before = core.stuck.copy()
        got = core.advance(command, substeps)
        want = ref.advance(command[:, None] if not passive else np.zeros((len(command), 0)), substeps)
        switches += int((before != core.stuck).sum())
        np.testing.assert_array_equal(core.stuck, ref.stuck[:, 0])
        np.testing.assert_allclose(core.x, ref.x, rtol=0, atol=1e-11 * np.abs(ref.x).max())
        np.testing.assert_allclose(got.energy, ref.energy, rtol=1e-10, atol=1e-14 * ref.energy.max())
        np.testing.assert_allclose(got.energy_integral, want["integral"], rtol=1e-10, atol=1e-18)
        np.testing.assert_allclose(got.friction_work, want["work"], rtol=1e-7, atol=1e-12 * ref.energy.max())
        assert_moments_agree(got.friction_moment, want["moment"][:, 0], vertex_gain)
        assert_moments_agree(got.moment_mean * substeps, want["moment_mean"][:, 0] * substeps, vertex_gain)
        np.testing.assert_array_equal(got.stuck_steps, want["stuck_steps"][:, 0])
        np.testing.assert_allclose(got.normal_force, ref.normal_force[:, 0], rtol=1e-11)  # theta to round-off
    return switches


@settings(max_examples=12, deadline=None)
@given(
    seed=st.integers(0, 2**31 - 1),
    n_modes=st.integers(1, 3),
    tau=st.sampled_from([0.0, 0.002]),
    substeps=st.sampled_from([1, 3, 10]),
    h=st.sampled_from([1e-4, 3.7e-4]),
)
def test_kernel_equals_the_numpy_reference_two_beam(seed, n_modes, tau, substeps, h) -> None:
    rng = np.random.default_rng(seed)
    model = TwoBeamModel(TwoBeamParams(n_modes=n_modes))
    system = model.system()
    E = 5
    pulses = sample_pulses(rng, E)
    G = model.force_vector(np.array([p.beam for p in pulses]), np.array([p.x for p in pulses]))
    amp = np.array([p.amp for p in pulses])
    dur = np.array([p.dur for p in pulses])
    x0 = rng.normal(0.0, 1e-4, (E, system.size)) * (rng.random((E, 1)) < 0.5)
    mu = rng.uniform(0.2, 0.6, E)
    core = JointCore(system, h, E, actuator_tau=tau)
    core.reset(np.arange(E), x0, G, amp, dur, mu, reference_energy(system, x0, G, amp, dur))
    ref = reference(system, h, None, tau, x0, G, amp, dur, mu)
    compare(core, ref, forces(rng, int(0.15 / (h * substeps)), E), substeps)


@pytest.mark.parametrize("substeps", [1, 10])
def test_kernel_equals_the_numpy_reference_with_unresolved_modes(substeps: int) -> None:
    """16 modes per beam at h = 0.1 ms (the fastest mode turns 1.8 rad per step): the passivity
    projection and the end-of-step impulse act in many steps, in the block path (1 substep) and
    between the composed runs (10), whose slip runs stop where a step would be projected."""
    rng = np.random.default_rng(16)
    model = TwoBeamModel(TwoBeamParams(n_modes=16))
    system = model.system()
    E = 4
    pulses = sample_pulses(rng, E)
    G = model.force_vector(np.array([p.beam for p in pulses]), np.array([p.x for p in pulses]))
    amp = np.array([p.amp for p in pulses])
    dur = np.array([p.dur for p in pulses])
    x0 = np.zeros((E, system.size))
    mu = np.full(E, system.mu)
    core = JointCore(system, 1e-4, E)
    core.reset(np.arange(E), x0, G, amp, dur, mu, reference_energy(system, x0, G, amp, dur))
    ref = reference(system, 1e-4, None, 0.0, x0, G, amp, dur, mu)
    switches = compare(core, ref, forces(rng, 600 // substeps, E), substeps)
    assert switches > 10


def test_kernel_and_the_numpy_reference_on_a_steep_passive_contour() -> None:
    """alpha = 80 deg (tan(alpha) > mu): theta swings through the contour's vertex ever faster and
    the joint comes to rest there, so the projection's crossing branch acts. Until the first rest
    at the vertex (10 control periods here) the two agree at round-off. Resting there, theta is a
    round-off residue (1e-18 rad): the kernel takes its sign for the held ``c Sgn(theta)``, the
    reference takes the vertex as set-valued (``Sgn = 0``, holding up to ``mu r N + c``), so the
    two trajectories part: measured, the states by up to 2.1e-3 of their size over the run, the
    stored energies by 8.9e-7 of the peak; asserted: 1e-6 of the peak energy, and neither gains
    energy after the pulse."""
    model = TwoBeamModel(TwoBeamParams(n_modes=2))
    law = PassiveLaw(k0=10.0, k1=2e5, alpha_deg=80.0)
    system = model.system(joint_stiffness=law.linear_stiffness(model.params.r))
    E = 4
    rng = np.random.default_rng(5)
    pulses = sample_pulses(rng, E)
    G = model.force_vector(np.array([p.beam for p in pulses]), np.array([p.x for p in pulses]))
    amp = np.array([p.amp for p in pulses])
    dur = np.array([p.dur for p in pulses])
    x0 = np.zeros((E, system.size))
    core = JointCore(system, 1e-4, E, passive=law)
    mu = np.full(E, system.mu)
    core.reset(np.arange(E), x0, G, amp, dur, mu, reference_energy(system, x0, G, amp, dur))
    ref = reference(system, 1e-4, law, 0.0, x0, G, amp, dur, mu)
    compare(core, ref, np.zeros((10, E)), 5)
    energies = []
    for _ in range(390):
        core.advance(np.zeros(E), 5)
        ref.advance(np.zeros((E, 0)), 5)
        energies.append((core.energy.copy(), ref.energy.copy()))
    got, want = (np.array(e) for e in zip(*energies, strict=True))
    np.testing.assert_allclose(got, want, rtol=0, atol=1e-6 * want.max())
    after = int(np.ceil(dur.max() / 5e-4)) - 9  # the first period after every pulse ended
    assert after < 300
    for energy in (got, want):
        assert np.diff(energy[after:], axis=0).max() <= 1e-12 * want.max()


@pytest.mark.parametrize("alpha", [0.0, 30.0])
def test_kernel_equals_the_numpy_reference_passive_joint(alpha: float) -> None:
    """The passive joint (normal force from the geometry, Sgn(theta) moment and its potential)."""
    model = TwoBeamModel(TwoBeamParams(n_modes=2))
    law = PassiveLaw(k0=10.0, k1=2e5, alpha_deg=alpha)
    system = model.system(joint_stiffness=law.linear_stiffness(model.params.r))
    E = 4
    rng = np.random.default_rng(5)
    pulses = sample_pulses(rng, E)
    G = model.force_vector(np.array([p.beam for p in pulses]), np.array([p.x for p in pulses]))
    amp = np.array([p.amp for p in pulses])
    dur = np.array([p.dur for p in pulses])
    x0 = np.zeros((E, system.size))
    core = JointCore(system, 1e-4, E, passive=law)
    mu = np.full(E, system.mu)
    core.reset(np.arange(E), x0, G, amp, dur, mu, reference_energy(system, x0, G, amp, dur))
    ref = reference(system, 1e-4, law, 0.0, x0, G, amp, dur, mu)
    switches = compare(core, ref, np.zeros((400, E)), 5)
    assert switches > 0


def test_kernel_equals_the_numpy_reference_sdof() -> None:
    """The SDOF joint (state size 2, the kernel's other specialised size), with switches."""
    system = sdof_system(SDOFParams())
    E = 6
    rng = np.random.default_rng(9)
    G = np.broadcast_to(sdof_force_vector(), (E, 2))
    amp = rng.uniform(50.0, 400.0, E)
    dur = rng.uniform(0.002, 0.03, E)
    x0 = np.zeros((E, 2))
    mu = np.full(E, system.mu)
    core = JointCore(system, 2.5e-4, E, actuator_tau=0.001)
    core.reset(np.arange(E), x0, G, amp, dur, mu, reference_energy(system, x0, G, amp, dur))
    ref = reference(system, 2.5e-4, None, 0.001, x0, G, amp, dur, mu)
    switches = compare(core, ref, forces(rng, 300, E) * 4.0, 4)
    assert switches > 10


@pytest.mark.parametrize("substeps", [1, 10])
def test_kernel_equals_the_numpy_reference_in_several_blocks(substeps: int) -> None:
    """37 environments (more than two blocks of 16), frictionless joints (mu = 0), pulses that end
    exactly on a solver step, lag: the block path (1 substep) and the composed one (10)."""
    rng = np.random.default_rng(21)
    model = TwoBeamModel(TwoBeamParams(n_modes=1))
    system = model.system()
    E = 37
    beam, x, amp, dur = rng.choice([1, 2], E), rng.uniform(0.1, 0.9, E), rng.uniform(5, 50, E), np.zeros(E)
    dur[:12] = 0.005  # ends on a step of h = 1e-4
    dur[12:] = rng.uniform(0.002, 0.02, E - 12)
    G = model.force_vector(beam, x)
    x0 = np.zeros((E, system.size))
    mu = rng.uniform(0.2, 0.6, E)
    mu[:5] = 0.0
    core = JointCore(system, 1e-4, E, actuator_tau=0.0015)
    core.reset(np.arange(E), x0, G, amp, dur, mu, reference_energy(system, x0, G, amp, dur))
    ref = reference(system, 1e-4, None, 0.0015, x0, G, amp, dur, mu)
    switches = compare(core, ref, forces(rng, 1500 // substeps, E), substeps)
    assert switches > 20


def test_kernel_refuses_bad_commands_and_mismatched_tables_before_any_change() -> None:
    from jointgym.dynamics import _kernel

    system = TwoBeamModel(TwoBeamParams(n_modes=1)).system()
    core = JointCore(system, 1e-4, 3)
    rng = np.random.default_rng(0)
    G = np.tile(TwoBeamModel().force_vector(1, 0.25), (3, 1))
    ones = np.ones(3)
    core.reset(np.arange(3), np.zeros((3, 4)), G, 25.0 * ones, 0.01 * ones, 0.5 * ones, ones)
    core.advance(rng.uniform(0, 50, 3), 10)
    before = (core.x.copy(), core.stuck.copy(), core.step_count.copy())
    for bad in (np.array([1.0, np.nan, 2.0]), np.array([1.0, -1.0, 2.0]), np.array([np.inf, 0.0, 0.0])):
        with pytest.raises(ValueError, match="command must be finite and >= 0"):
            core.advance_into(bad, 10)
    with pytest.raises(ValueError, match="substeps must be in"):
        core.advance_into(np.zeros(3), 2**31)
    passive = JointCore(system, 1e-4, 3, passive=PassiveLaw(k0=10.0))
    with pytest.raises(ValueError, match="tables do not match"):  # a passive joint has no runs
        _kernel.advance(passive._consts, core._tables[10], passive._state, passive.stuck, passive.step_count,
                        passive._forcing, np.zeros(3), np.empty((7, 3)), passive._no_obs, 10)
    with pytest.raises(ValueError, match="tables do not match"):  # tables for another substep count
        _kernel.advance(core._consts, core._tables[10], core._state, core.stuck, core.step_count,
                        core._forcing, np.zeros(3), np.empty((7, 3)), core._no_obs, 5)
    read_only = core._state.copy()
    read_only.flags.writeable = False
    with pytest.raises(ValueError, match="state must be a C-contiguous writable array"):
        _kernel.advance(core._consts, core._tables[10], read_only, core.stuck, core.step_count,
                        core._forcing, np.zeros(3), np.empty((7, 3)), core._no_obs, 10)
    for name, value in (("stuck", core.stuck.astype(np.int64)), ("command", np.zeros(3, dtype=np.float32))):
        args = dict(consts=core._consts, tables=core._tables[10], state=core._state, stuck=core.stuck,
                    steps=core.step_count, forcing=core._forcing, command=np.zeros(3), out=np.empty((7, 3)),
                    obs=core._no_obs)
        args[name] = value
        with pytest.raises(ValueError, match=name):
            _kernel.advance(*args.values(), 10)
    for now, then in zip((core.x, core.stuck, core.step_count), before, strict=True):
        np.testing.assert_array_equal(now, then)


def test_kernel_runs_on_a_small_thread_stack() -> None:
    """Its scratch is on the heap: the largest state it takes runs in a thread with a 256 KiB stack."""
    import threading

    system = TwoBeamModel(TwoBeamParams(n_modes=32)).system()
    cores = [JointCore(system, 1e-4, 20) for _ in range(2)]  # built here: LAPACK wants a big stack
    for core in cores:
        core.x[:] = 1e-6
        core.stuck[::2] = True
    cores[0].advance(np.zeros(20), 3)  # the composed tables, also numpy's
    results = []

    def work() -> None:
        results.append(cores[0].advance(np.full(20, 30.0), 3).energy)
        results.append(cores[1].advance(np.full(20, 30.0), 1).energy)

    old = threading.stack_size(256 * 1024)
    try:
        thread = threading.Thread(target=work)
        thread.start()
        thread.join()
    finally:
        threading.stack_size(old)
    assert len(results) == 2 and all(np.all(np.isfinite(r)) for r in results)


def test_kernel_rejects_mismatched_arrays_and_changes_nothing() -> None:
    """Arrays of the wrong size or layout raise ValueError naming the array, before any state
    is written."""
    from jointgym.dynamics import _kernel

    system = TwoBeamModel(TwoBeamParams(n_modes=1)).system()
    core = JointCore(system, 1e-4, 3, obs_rows=np.eye(4), obs_divisors=np.ones(4))
    core.advance(np.zeros(3), 10)  # builds the tables for 10 substeps
    x_before = core.x.copy()
    good = dict(consts=core._consts, tables=core._tables[10], state=core._state, stuck=core.stuck,
                steps=core.step_count, forcing=core._forcing, command=np.zeros(3), out=np.empty((7, 3)),
                obs=np.empty((3, 4), dtype=np.float32))
    bad = {
        "out": np.empty((7, 2)),
        "obs": np.empty((3, 4)),
        "state": core._state[:, ::2],
        "tables": np.zeros(7),
        "consts": core._consts[:-1],
        "steps": np.zeros(3),
    }
    for name, value in bad.items():
        args = {**good, name: value}
        with pytest.raises(ValueError, match=name):
            _kernel.advance(*args.values(), 10)
    np.testing.assert_array_equal(core.x, x_before)
    assert (core.step_count == 10).all()
