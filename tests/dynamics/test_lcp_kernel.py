"""The compiled several-joint solver (``_kernel.c``, its section "Several joints") against its
numpy reference (:class:`~jointgym.dynamics.lcp_step.LCPCore`): the same states, flags and
results to round-off over joint kinds, passive joints, an actuator lag, random pulses and random forces."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from jointgym.dynamics.joints import PassiveLaw
from jointgym.dynamics.lcp_step import LCPCore, LCPKernelCore, SingleJointCore, structure_core
from jointgym.dynamics.structure import StructureModel, StructureParams


@pytest.mark.parametrize(
    ("kinds", "tau"),
    [
        (("active", "active", "active"), 0.0),
        (("active", "passive", "locked"), 0.002),
        (("passive", "active", "free"), 0.0),
        (("active",), 0.0),
        (("active", "active", "passive", "active", "locked"), 0.001),
        (("active", "passive", "active", "active", "passive", "active"), 0.0),  # 6 friction joints
    ],
)
def test_kernel_equals_numpy_reference(kinds: tuple[str, ...], tau: float) -> None:
    L = (1.0, 1.8, 1.0, 1.8, 1.3, 0.9, 1.5)[: len(kinds) + 1]
    law = PassiveLaw(k0=5, k1=1e6, alpha_deg=10)
    model = StructureModel(StructureParams(L=L, kinds=kinds, n_modes=2, passive=law))
    E = 12
    rng = np.random.default_rng(len(kinds))
    G = model.force_vector(rng.integers(1, len(L) + 1, E), rng.uniform(0.1, 0.9, E))
    amp, dur = rng.uniform(5, 50, E), rng.uniform(0.002, 0.02, E)
    numpy_core = LCPCore(model, 1e-4, E, actuator_tau=tau)
    kernel_core = LCPKernelCore(model, 1e-4, E, actuator_tau=tau)
    for core in (numpy_core, kernel_core):
        core.reset(np.arange(E), np.zeros((E, model.size)), G, amp, dur)
    stuck_seen = 0
    for _ in range(200):
        force = rng.uniform(0, 100, (E, numpy_core.nA)) * (rng.uniform(size=(E, 1)) < 0.7)
        a = numpy_core.advance(force, 10)
        b = kernel_core.advance(force, 10)
        np.testing.assert_array_equal(kernel_core.stuck, numpy_core.stuck)
        scale = np.abs(numpy_core.x).max()
        assert np.abs(kernel_core.x - numpy_core.x).max() <= 1e-12 * scale
        for key in ("integral", "work", "energy"):
            np.testing.assert_allclose(b[key], a[key], rtol=1e-9, atol=1e-12 * np.abs(a[key]).max())
        np.testing.assert_array_equal(b["stuck_steps"], a["stuck_steps"])
        np.testing.assert_allclose(b["moment_mean"], a["moment_mean"], rtol=0, atol=1e-10)
        stuck_seen += int(numpy_core.stuck.sum())
    assert stuck_seen > 0


def test_kernel_refuses_a_bad_buffer() -> None:
    model = StructureModel()
    core = LCPKernelCore(model, 1e-4, 2)
    with pytest.raises(ValueError, match="size"):
        core._kernel.advance_joints(core._consts, core._state, core.stuck, core.step_count, core._forcing,
                                    np.zeros((3, core.nA)), core._out, 1)
    with pytest.raises(ValueError, match="header"):
        core._kernel.advance_joints(core._consts[:-1], core._state, core.stuck, core.step_count,
                                    core._forcing, np.zeros((2, core.nA)), core._out, 1)


@pytest.mark.parametrize("substeps", [10, 37])
def test_kernel_composed_stuck_runs_equal_the_plain_steps(substeps: int) -> None:
    """Large forces hold every joint for many solver steps (the kernel then takes composed runs of
    up to KERNEL_RUN steps), small ones release them: the same as the numpy reference's plain steps,
    with a passive joint, an actuator lag and periods longer than one run."""
    law = PassiveLaw(k0=20, k1=1e6, alpha_deg=10)
    params = StructureParams(L=(1.0, 1.8, 1.0, 1.8), kinds=("active", "passive", "active"), passive=law)
    model = StructureModel(params)
    E = 6
    rng = np.random.default_rng(substeps)
    G = model.force_vector(rng.integers(1, 5, E), rng.uniform(0.1, 0.9, E))
    amp, dur = rng.uniform(5, 50, E), rng.uniform(0.002, 0.02, E)
    numpy_core = LCPCore(model, 1e-4, E, actuator_tau=0.002)
    kernel_core = LCPKernelCore(model, 1e-4, E, actuator_tau=0.002)
    for core in (numpy_core, kernel_core):
        core.reset(np.arange(E), np.zeros((E, model.size)), G, amp, dur)
    all_stuck = 0
    for period in range(60):
        force = np.full((E, 2), 400.0 if (period // 10) % 2 == 0 else 3.0)
        a = numpy_core.advance(force, substeps)
        b = kernel_core.advance(force, substeps)
        np.testing.assert_array_equal(kernel_core.stuck, numpy_core.stuck)
        assert np.abs(kernel_core.x - numpy_core.x).max() <= 1e-11 * np.abs(numpy_core.x).max()
        np.testing.assert_allclose(b["integral"], a["integral"], rtol=1e-10)
        np.testing.assert_array_equal(b["stuck_steps"], a["stuck_steps"])
        np.testing.assert_allclose(b["moment_mean"], a["moment_mean"], rtol=0, atol=1e-10)
        all_stuck += int(np.all(a["stuck_steps"] == substeps, axis=1).sum())
    assert all_stuck >= 20  # periods with every joint held throughout: composed runs were taken


@settings(max_examples=15, deadline=None, derandomize=True, suppress_health_check=[HealthCheck.too_slow])
@given(spans=st.integers(2, 7), modes=st.integers(1, 2), seed=st.integers(0, 10**6))
def test_kernel_equals_numpy_on_random_structures(spans: int, modes: int, seed: int) -> None:
    """Random structures up to 7 spans (up to 6 friction joints: 64 stuck sets, the 3^6 enumeration
    as the fallback), random kinds, pulses and forces: the kernel is the numpy reference."""
    rng = np.random.default_rng(seed)
    kinds = tuple(rng.choice(["active", "active", "passive", "locked", "free"], size=spans - 1))
    if "active" not in kinds:
        kinds = ("active", *kinds[1:])
    params = StructureParams(L=tuple(rng.uniform(0.6, 2.0, spans)), n_modes=modes, kinds=kinds,
                         passive=PassiveLaw(k0=5, k1=1e6, alpha_deg=10),
                         mu=tuple(rng.uniform(0.2, 0.8, spans - 1)))
    model = StructureModel(params)
    E = 4
    G = model.force_vector(rng.integers(1, spans + 1, E), rng.uniform(0.1, 0.9, E))
    amp, dur = rng.uniform(5, 50, E), rng.uniform(0.002, 0.02, E)
    cores = (LCPCore(model, 1e-4, E, actuator_tau=0.001),
             LCPKernelCore(model, 1e-4, E, actuator_tau=0.001))
    for core in cores:
        core.reset(np.arange(E), np.zeros((E, model.size)), G, amp, dur)
    for _ in range(40):
        force = rng.uniform(0, 150, (E, cores[0].nA)) * (rng.uniform(size=(E, 1)) < 0.8)
        a, b = (core.advance(force, 10) for core in cores)
        np.testing.assert_array_equal(cores[1].stuck, cores[0].stuck)
        assert np.abs(cores[1].x - cores[0].x).max() <= 1e-11 * np.abs(cores[0].x).max()
        np.testing.assert_allclose(b["integral"], a["integral"], rtol=1e-9)


@pytest.mark.parametrize(
    ("kinds", "L"),
    [(("active",), (1.0, 1.8)), (("free", "active", "free"), (1.0, 1.8, 1.2, 0.9)),
     (("active", "free"), (1.0, 1.8, 1.3))],
)
@pytest.mark.parametrize("tau", [0.0, 0.002])
def test_one_joint_specialisation_equals_the_lcp_path(kinds: tuple[str, ...], L: tuple[float, ...],
                                                      tau: float) -> None:
    """``structure_core`` takes a structure with one active joint (the others free) on the one-joint
    kernel; it gives the box-LCP path's states, stuck flags and results to round-off, through
    sticking, releases, the actuator lag and a friction coefficient per environment."""
    model = StructureModel(StructureParams(L=L, n_modes=2, kinds=kinds, zeta=0.003))
    E = 8
    rng = np.random.default_rng(1)
    G = model.force_vector(rng.integers(1, len(L) + 1, E), rng.uniform(0.1, 0.9, E))
    amp, dur = rng.uniform(5, 50, E), rng.uniform(0.002, 0.02, E)
    lcp, single = LCPKernelCore(model, 1e-4, E, tau), structure_core(model, 1e-4, E, tau)
    assert isinstance(single, SingleJointCore)
    mu = rng.uniform(0.3, 0.7, (E, 1))
    for core in (lcp, single):
        core.reset(np.arange(E), np.zeros((E, model.size)), G, amp, dur, mu)
    stuck_seen, released = 0, 0
    for _ in range(300):
        force = (rng.uniform(0, 100, E) * (rng.uniform(size=E) < 0.7))[:, None]
        was_stuck = lcp.stuck.copy()
        a, b = lcp.advance(force, 10), single.advance(force, 10)
        np.testing.assert_allclose(single.x, lcp.x, rtol=0, atol=1e-12 * np.abs(lcp.x).max())
        np.testing.assert_array_equal(single.stuck, lcp.stuck)
        for key in a:
            assert b[key].shape == a[key].shape, key
            np.testing.assert_allclose(b[key], a[key], rtol=1e-9, atol=1e-12, err_msg=key)
        stuck_seen += int(lcp.stuck.sum())
        released += int((was_stuck & ~lcp.stuck).sum())
    assert stuck_seen > 100 and released > 0


def test_one_joint_specialisation_resets_part_of_the_batch_as_the_lcp_path() -> None:
    """A partial reset from a nonzero state with the joint held stuck, one keeping its ``mu``
    (``mu=None``): the one-joint core's state views and the LCP path's arrays stay equal."""
    model = StructureModel(StructureParams(L=(1.0, 1.8, 1.3), n_modes=2, kinds=("free", "active")))
    E = 4
    rng = np.random.default_rng(5)
    G = model.force_vector(np.array([1, 2, 3, 1]), rng.uniform(0.1, 0.9, E))
    lcp, single = LCPKernelCore(model, 1e-4, E, 0.001), structure_core(model, 1e-4, E, 0.001)
    mu = np.array([[0.4], [0.5], [0.6], [0.7]])
    x0 = rng.normal(0.0, 1e-3, (2, model.size))
    for core in (lcp, single):
        core.reset(np.arange(E), np.zeros((E, model.size)), G, np.full(E, 20.0), np.full(E, 0.01), mu)
        core.advance(np.full((E, 1), 40.0), 30)
        stuck = np.array([[True], [False]])
        core.reset(np.array([1, 3]), x0, G[[1, 3]], np.zeros(2), np.zeros(2), None, stuck)
    for name in ("x", "mu", "applied", "stuck", "energy", "step_count"):
        np.testing.assert_allclose(getattr(single, name), getattr(lcp, name), rtol=1e-12, atol=1e-15,
                                   err_msg=name)
    np.testing.assert_array_equal(single.mu[:, 0], mu[:, 0])
    assert single.stuck[1, 0] and not single.stuck[3, 0]
    for _ in range(50):
        force = rng.uniform(0, 80, (E, 1))
        a, b = lcp.advance(force, 10), single.advance(force, 10)
        np.testing.assert_allclose(b["integral"], a["integral"], rtol=1e-9, atol=1e-15)
        np.testing.assert_array_equal(single.stuck, lcp.stuck)


def test_the_structure_core_takes_the_lcp_path_where_joints_interact() -> None:
    for kinds in (("active", "active"), ("active", "passive"), ("active", "locked")):
        model = StructureModel(StructureParams(L=(1.0, 1.8, 1.2), n_modes=1, kinds=kinds))
        assert isinstance(structure_core(model, 1e-4, 2), LCPKernelCore)
