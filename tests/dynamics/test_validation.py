"""Bad input to the physics: ``ValueError`` naming the parameter and its allowed range, raised
before any state changes; negative normal forces clipped to 0, NaN rejected."""

from __future__ import annotations

import time

import numpy as np
import pytest

from jointgym.dynamics import (
    PAPER_PULSE,
    ActiveLaw,
    JointCore,
    LinearJointSystem,
    PassiveLaw,
    Pulse,
    SDOFParams,
    TwoBeamModel,
    TwoBeamParams,
    ZOHStepper,
    clip_normal_force,
    reference_energy,
    simulate_sdof,
    simulate_two_beam,
)

NAN, INF = float("nan"), float("inf")

POSITIVE = ["m1", "m2", "L1", "L2", "EI1", "EI2", "r"]


@pytest.mark.parametrize("name", POSITIVE)
@pytest.mark.parametrize("value", [0.0, -1.0, NAN, INF, -INF])
def test_two_beam_positive_parameters(name, value):
    with pytest.raises(ValueError, match=rf"^{name} must be > 0"):
        TwoBeamParams(**{name: value})


@pytest.mark.parametrize("name", ["mu", "k_r"])
@pytest.mark.parametrize("value", [-0.1, NAN, INF])
def test_two_beam_nonnegative_parameters(name, value):
    with pytest.raises(ValueError, match=rf"^{name} must be >= 0"):
        TwoBeamParams(**{name: value})


@pytest.mark.parametrize("value", [-0.1, 1.0, NAN])
def test_zeta_range(value):
    with pytest.raises(ValueError, match=r"^zeta must be in \[0, 1\)"):
        TwoBeamParams(zeta=value)


@pytest.mark.parametrize("value", [0, -2, 1.5, NAN, "2", True])
def test_n_modes(value):
    with pytest.raises(ValueError, match=r"^n_modes must be an integer >= 1"):
        TwoBeamParams(n_modes=value)


def test_with_rejects_unknown_and_bad_values_leaving_the_original():
    params = TwoBeamParams()
    with pytest.raises(ValueError, match="unknown parameter 'EI3'"):
        params.with_(EI3=1.0)
    with pytest.raises(ValueError, match="^L2 must be > 0"):
        params.with_(L2=-1.0)
    assert params == TwoBeamParams()


@pytest.mark.parametrize("name", ["m", "k"])
def test_sdof_positive(name):
    for value in (0.0, -1.0, NAN):
        with pytest.raises(ValueError, match=rf"^{name} must be > 0"):
            SDOFParams(**{name: value})
    for name2 in ("c", "mu"):
        with pytest.raises(ValueError, match=rf"^{name2} must be >= 0"):
            SDOFParams(**{name2: -1.0})


@pytest.mark.parametrize("name", ["K0", "K1", "K2"])
@pytest.mark.parametrize("value", [-1.0, NAN, INF])
def test_active_gains(name, value):
    with pytest.raises(ValueError, match=rf"^{name} must be >= 0"):
        ActiveLaw(**{name: value})


@pytest.mark.parametrize("kwargs, pattern", [
    (dict(k0=-1.0), r"^k0 must be >= 0"),
    (dict(k1=-1.0), r"^k1 must be >= 0"),
    (dict(k1=NAN), r"^k1 must be >= 0"),
    (dict(alpha_deg=-1.0), r"^alpha must be in \[0, 90\)"),
    (dict(alpha_deg=90.0), r"^alpha must be in \[0, 90\)"),
    (dict(alpha_deg=INF), r"^alpha must be in \[0, 90\)"),
])
def test_passive_law(kwargs, pattern):
    with pytest.raises(ValueError, match=pattern):
        PassiveLaw(**kwargs)


@pytest.mark.parametrize("kwargs, pattern", [
    (dict(beam=9), "beam must be a span number in 1..8"),
    (dict(x=1.5), r"^x must be in \[0, 1\]"),
    (dict(amp=NAN), "^amp must be"),
    (dict(dur=-0.01), "^dur must be >= 0"),
])
def test_pulse(kwargs, pattern):
    with pytest.raises(ValueError, match=pattern):
        Pulse(**kwargs)
    with pytest.raises(ValueError, match="pulse: bad item"):
        Pulse.parse("beam=1,width=3")


@pytest.mark.parametrize("kwargs, pattern", [
    (dict(t_end=0.0), "^t_end must be > 0"),
    (dict(t_end=NAN), "^t_end must be > 0"),
    (dict(dt=-1e-3), "^dt must be > 0"),
    (dict(dt=INF), "^dt must be > 0"),
    (dict(x0=[0.0, NAN, 0.0, 0.0]), "^x0 must contain only finite numbers"),
    (dict(x0=[0.0, 0.0]), "x0"),
    (dict(control_period=-1.0), "^control_period must be > 0"),
    (dict(control_period=1.5e-4), "control_period must be a multiple of dt"),
])
def test_simulate_two_beam(kwargs, pattern):
    with pytest.raises(ValueError, match=pattern):
        simulate_two_beam(ActiveLaw(K0=25.0), PAPER_PULSE, **{"t_end": 0.01, **kwargs})


def test_simulate_sdof_and_stepper():
    with pytest.raises(ValueError, match="^x0 must contain only finite numbers"):
        simulate_sdof(ActiveLaw(K0=1.0), [INF, 0.0])
    system = TwoBeamModel().system()
    for h in (0.0, -1e-3, NAN):
        with pytest.raises(ValueError, match="^h must be > 0"):
            ZOHStepper(system, h)
    with pytest.raises(ValueError, match="^n_envs must be an integer >= 1"):
        JointCore(system, 1e-4, 0)
    with pytest.raises(ValueError, match="^actuator_tau must be >= 0"):
        JointCore(system, 1e-4, 2, actuator_tau=-1.0)
    with pytest.raises(ValueError, match="^joint_stiffness must be >= 0"):
        TwoBeamModel().system(joint_stiffness=-1.0)
    # more modes than the kernel takes are refused when the parameters are made, before any
    # matrix is built (n_modes = 1000 used to take minutes and gigabytes before the kernel refused)
    for n_modes in (33, 1000, 10**9):
        start = time.perf_counter()
        with pytest.raises(ValueError, match=r"^n_modes must be in \[1, 32\]"):
            TwoBeamParams(n_modes=n_modes)
        assert time.perf_counter() - start < 2.0  # milliseconds when idle; minutes before
    from jointgym.dynamics import _kernel
    from jointgym.dynamics.params import MAX_MODES

    assert MAX_MODES == _kernel.MAX_STATE // 4
    big = TwoBeamModel(TwoBeamParams(n_modes=32)).system()
    pad = lambda v: np.pad(v, [(0, 4)] * v.ndim)  # noqa: E731  a 33-mode-sized state
    big = LinearJointSystem(pad(big.A) - np.pad(np.eye(4), [(128, 0)] * 2), pad(big.B), pad(big.D1),
                            pad(big.D2), pad(big.P) + np.pad(np.eye(4), [(128, 0)] * 2), pad(big.Q),
                            big.r, big.mu, big.kind)
    with pytest.raises(ValueError, match="n_modes at most 32 per beam"):
        JointCore(big, 1e-4, 2)


def test_clip_normal_force():
    np.testing.assert_array_equal(clip_normal_force([-3.0, 0.0, 2.5]), [0.0, 0.0, 2.5])
    for bad in ([NAN], [1.0, INF]):
        with pytest.raises(ValueError, match=r"normal_force must be finite.*\[0, inf\)"):
            clip_normal_force(bad)


def make_core(n_envs=3):
    model = TwoBeamModel()
    system = model.system()
    core = JointCore(system, 1e-4, n_envs)
    G = np.tile(model.force_vector(1, 0.25), (n_envs, 1))
    amp, dur = np.full(n_envs, 25.0), np.full(n_envs, 0.01)
    x0 = np.zeros((n_envs, 4))
    core.reset(np.arange(n_envs), x0, G, amp, dur, np.full(n_envs, 0.5),
               reference_energy(system, x0, G, amp, dur))
    return core


def test_core_negative_force_is_zero_and_nan_changes_nothing():
    """A joint cannot pull: a negative command acts as 0 N (it would otherwise make the friction
    bound negative and push the joint along its motion). NaN raises before any state changes."""
    negative, zero = make_core(), make_core()
    negative.advance(np.full(3, 10.0), 150)
    zero.advance(np.full(3, 10.0), 150)
    energy = negative.energy.copy()
    r_neg = negative.advance(np.array([-5.0, -1e6, 0.0]), 200)
    r_zero = zero.advance(np.zeros(3), 200)
    np.testing.assert_array_equal(negative.x, zero.x)
    np.testing.assert_array_equal(r_neg.normal_force, 0.0)
    assert np.all(r_neg.energy <= energy * (1 + 1e-12))  # no energy injected
    np.testing.assert_array_equal(r_neg.friction_work, r_zero.friction_work)
    before = (negative.x.copy(), negative.stuck.copy(), negative.step_count.copy(), negative.energy.copy())
    for bad in (np.array([1.0, NAN, 1.0]), np.array([INF, 0.0, 0.0])):
        with pytest.raises(ValueError, match="normal_force"):
            negative.advance(bad, 10)
    with pytest.raises(ValueError, match="substeps"):
        negative.advance(np.ones(3), 0)
    after = (negative.x, negative.stuck, negative.step_count, negative.energy)
    for b, a in zip(before, after, strict=True):
        np.testing.assert_array_equal(a, b)
