"""The chain controllers: the paper's law at each joint from its own slip, the clipped LQR only
where its moment dissipates, and what each does to J on the same pulses."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest

import jointgym  # noqa: F401
from jointgym.agents.laws import ConstantPolicy, KLawPolicy, StateKLawPolicy
from jointgym.agents.lqr import ClippedLQRPolicy
from jointgym.dynamics.joints import ActiveLaw
from jointgym.evaluation.placements import placements
from jointgym.evaluation.rollout import drawn_J


def test_paper_law_reads_each_joints_own_slip() -> None:
    env = gym.make("jointgym/BeamChain-v0")
    policy = StateKLawPolicy(ActiveLaw(K0=1.0, K1=10.0, K2=6000.0))
    policy.bind(env)
    obs, _ = env.reset(seed=0)
    for _ in range(20):
        obs, _, _, _, info = env.step(np.full(3, 5.0, dtype=np.float32))
    force, _ = policy.predict(obs)
    r = env.unwrapped.batch.params.r
    expected = 1.0 + 10.0 * r * np.abs(info["theta"]) + 6000.0 * r * np.abs(info["theta_dot"])
    np.testing.assert_allclose(force, expected, rtol=1e-5)


def test_clipped_lqr_presses_only_where_its_moment_dissipates() -> None:
    env = gym.make("jointgym/BeamChain-v0")
    policy = ClippedLQRPolicy()
    policy.bind(env)
    rng = np.random.default_rng(0)
    x = rng.normal(size=(200, env.unwrapped.batch.state_size)) * 0.01
    force, _ = policy.predict(x / policy.obs_scale)
    desired = -(x @ policy.gain.T)
    theta_dot = x @ policy.model.D2.T
    pressing = force > 0
    assert pressing.any() and (~pressing).any()
    assert np.all(desired[pressing] * theta_dot[pressing] > 0)
    with pytest.raises(ValueError, match="locked"):
        ClippedLQRPolicy().bind(gym.make("jointgym/BeamChain-v0", kinds=("active", "locked", "active")))


def test_friction_laws_beat_a_free_structure_and_lqr_beats_the_paper_law() -> None:
    """Same 16 pulses for each: a free structure keeps J near 1; the paper's law takes most energy
    out; the centralised clipped LQR (an oracle reading the full state) takes out more."""
    J = {name: drawn_J(policy, 16, seed=4).mean() for name, policy in (
        ("free", ConstantPolicy(0.0)), ("paper", StateKLawPolicy()), ("lqr", ClippedLQRPolicy()))}
    assert J["free"] > 0.95
    assert J["paper"] < 0.3
    assert J["lqr"] < J["paper"]


def test_placements_enumerate_13() -> None:
    kinds = placements(3)
    assert len(kinds) == len(set(kinds)) == 13
    assert all(k.count("active") >= 1 for k in kinds)


def test_reading_law_equals_the_state_law_and_reads_the_field_encoders() -> None:
    env = gym.make("jointgym/BeamChain-v0")
    by_state, by_reading = StateKLawPolicy(), KLawPolicy()
    by_state.bind(env)
    by_reading.bind(env)
    obs, _ = env.reset(seed=2)
    for _ in range(30):
        obs, *_ = env.step(np.full(3, 10.0, dtype=np.float32))
    np.testing.assert_allclose(by_reading.predict(obs)[0], by_state.predict(obs)[0], rtol=1e-5)
    field = gym.make("jointgym/BeamChainField-v0", obs_noise=0.0, obs_delay=0)
    law = KLawPolicy()
    law.bind(field)
    obs, _ = field.reset(seed=2)
    for _ in range(30):
        obs, _, _, _, info = field.step(np.full(3, 10.0, dtype=np.float32))
    r = field.unwrapped.batch.params.r
    np.testing.assert_allclose(law.predict(obs)[0], 6000.0 * r * np.abs(info["theta_dot"]), rtol=1e-5)
    oracle = StateKLawPolicy()
    oracle.bind(field)
    assert oracle.oracle


def test_rollout_figures_and_twin_criteria() -> None:
    """The one rollout on a chain: per-episode figures over every joint and span, the twin
    ratios 1 for the free structure itself, J its info's."""
    from jointgym.evaluation.rollout import rollout, with_twin_ratios
    from jointgym.evaluation.scenarios import Scenario

    drawn = [Scenario(f"e{i}", None) for i in range(8)]
    free_run = rollout(ConstantPolicy(0.0), drawn, {}, seed=3, task="jointgym/BeamChain-v0")
    free = with_twin_ratios(free_run, free_run).metrics
    for ratio in ("peak_disp_ratio", "rms_disp_ratio", "peak_acc_ratio", "rms_acc_ratio"):
        np.testing.assert_array_equal(free[ratio], 1.0)
    assert np.all(np.isnan(free["t_1pct"])) and np.all(free["peak_force"] == 0.0)
    law = with_twin_ratios(rollout(StateKLawPolicy(), drawn, {}, seed=3, task="jointgym/BeamChain-v0"),
                           free_run).metrics
    np.testing.assert_allclose(law["J"], drawn_J(StateKLawPolicy(), 8, seed=3), rtol=1e-12)
    assert np.all(law["rms_disp_ratio"] < 1.0) and np.all(law["rms_acc_ratio"] < 1.0)
    assert np.all(law["peak_force"] <= 500.0) and np.all(law["final_fraction"] < 0.2)


@pytest.mark.parametrize("make", [lambda: KLawPolicy(K2=1500.0), lambda: ConstantPolicy(20.0),
                                  lambda: ClippedLQRPolicy()], ids=["k-law", "constant", "clipped-lqr"])
def test_the_one_joint_laws_act_at_every_joint_also_beside_the_difference_reward_s_shadow(make) -> None:
    """Bound to a several-joint task with and without ``reward="difference"`` (whose batch is the
    shadow's wrapper), a law gives one force per active joint, the same for the same readings."""
    task = "jointgym/BeamChainField-v0"
    plain, shadowed = (gym.make_vec(task, num_envs=3, **kwargs) for kwargs in ({}, {"reward": "difference"}))
    forces = []
    for env in (plain, shadowed):
        policy = make()
        policy.bind(env)
        obs, _ = env.reset(seed=5)
        for _ in range(40):
            obs, *_ = env.step(np.full((3, 3), 10.0, dtype=np.float32))
        forces.append(policy.predict(obs)[0])
        env.close()
    assert forces[0].shape == (3, 3) and forces[0].dtype == np.float32
    np.testing.assert_array_equal(forces[0], forces[1])


def test_the_state_k_law_on_one_joint_is_the_k_law_on_the_modal_state() -> None:
    """On TwoBeam-v0 (the modal state observed) the state K-law and the reading K-law are one law."""
    env = gym.make_vec("jointgym/TwoBeam-v0", num_envs=4)
    by_state, by_reading = StateKLawPolicy(ActiveLaw(K0=2.0, K2=4000.0)), KLawPolicy(K0=2.0, K2=4000.0)
    by_state.bind(env)
    by_reading.bind(env)
    obs, _ = env.reset(seed=1)
    for _ in range(25):
        obs, *_ = env.step(np.full((4, 1), 15.0, dtype=np.float32))
    np.testing.assert_allclose(by_state.predict(obs)[0], by_reading.predict(obs)[0], rtol=1e-12)
    assert by_state.predict(obs)[0].shape == (4, 1)
