"""The single environments: API conformance, the paper's physics, the metric, validation."""

from __future__ import annotations

import math
import subprocess
import sys
import warnings

import gymnasium as gym
import numpy as np
import pytest

import jointgym  # noqa: F401  (registers the ids)
from jointgym.dynamics import PAPER_PULSE, ActiveLaw, SDOFParams, simulate_sdof, simulate_two_beam
from jointgym.dynamics.paper_values import PAPER_K2, PAPER_PASSIVE_JOINTS
from jointgym.envs.sdof import SDOFJointEnv
from jointgym.envs.two_beam import TwoBeamEnv
from jointgym.evaluation.metrics import energy_fraction_integral, final_stick_time

PAPER = {"pulse": {"beam": 1, "x": 0.25, "amp": 25.0, "dur": 0.01}}


def run_episode(env, policy, options=None, seed=0):
    """Roll out one episode; returns rewards, infos (reset's first) and observations."""
    obs, info = env.reset(seed=seed, options=options)
    rewards, infos, observations = [], [info], [obs]
    truncated = False
    while not truncated:
        obs, reward, terminated, truncated, info = env.step(policy(obs, info))
        assert not terminated
        rewards.append(reward)
        infos.append(info)
        observations.append(obs)
    return np.array(rewards), infos, np.array(observations)


def constant(force):
    return lambda obs, info: np.array([force], dtype=np.float32)


def simulator_J(trajectory) -> float:
    return float(energy_fraction_integral(trajectory.t, trajectory.energy[0], trajectory.energy_ref[0]))


@pytest.mark.parametrize("env_id", ["jointgym/TwoBeam-v0", "jointgym/SDOFJoint-v0"])
@pytest.mark.parametrize("obs", ["full", "normalized", "sensors"])
def test_gymnasium_and_sb3_env_checkers_pass(env_id: str, obs: str) -> None:
    from gymnasium.utils.env_checker import check_env
    from stable_baselines3.common.env_checker import check_env as sb3_check_env

    env = gym.make(env_id, obs=obs, render_mode="rgb_array" if obs == "full" else None)
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        check_env(env.unwrapped, skip_render_check=obs != "full")
        sb3_check_env(TwoBeamEnv(obs=obs) if "TwoBeam" in env_id else SDOFJointEnv(obs=obs), warn=True)
    relevant = [
        str(w.message)
        for w in caught
        if "symmetric and normalized" not in str(w.message)
        and "[-1, 1]" not in str(w.message)
        and "unbounded" not in str(w.message).lower()
    ]
    assert relevant == []


def test_step_types_and_info_keys() -> None:
    env = gym.make("jointgym/TwoBeam-v0")
    obs, info = env.reset(seed=3)
    obs, reward, terminated, truncated, info = env.step(np.array([10.0], dtype=np.float32))
    assert type(reward) is float and type(terminated) is bool and type(truncated) is bool
    assert obs.dtype == np.float32 and obs.shape == (4,)
    keys = {
        "t",
        "theta",
        "theta_dot",
        "y1",
        "y2",
        "energy",
        "energy_ref",
        "normal_force",
        "friction_moment",
        "stuck",
        "J",
        "stuck_fraction",
    }
    assert keys <= set(info)
    assert type(info["stuck"]) is bool
    assert all(type(v) is float for k, v in info.items() if k != "stuck")
    assert info["t"] == pytest.approx(1e-3)
    assert 0.0 <= info["stuck_fraction"] <= 1.0


def test_reset_with_a_seed_is_deterministic() -> None:
    env = gym.make("jointgym/TwoBeam-v0", mu_range=(0.2, 0.8), obs_noise=0.01)
    runs = []
    for _ in range(2):
        obs, info = env.reset(seed=123)
        trace = [obs]
        for k in range(50):
            obs, *_ = env.step(np.array([5.0 * k], dtype=np.float32))
            trace.append(obs)
        runs.append((np.array(trace), info))
    assert np.array_equal(runs[0][0], runs[1][0])
    assert runs[0][1] == runs[1][1]
    first = env.unwrapped.batch.pulse(0)
    env.reset(seed=124)
    assert env.unwrapped.batch.pulse(0) != first


def test_constant_25N_on_the_paper_pulse_reproduces_fig_8() -> None:
    """Constant 25 N (the passive joint with k0 = 25, alpha = 0 of Fig. 8) sticks for good near
    t = 0.25 s, as the simulator and the paper say; the env's return is -J of the simulator."""
    env = TwoBeamEnv(disturbance="paper")
    rewards, infos, _ = run_episode(env, constant(25.0))
    t = np.array([i["t"] for i in infos])
    stuck = np.array([i["stuck"] for i in infos])
    trajectory = simulate_two_beam(ActiveLaw(K0=25.0), PAPER_PULSE, dt=env.dt / env.substeps)
    t_sim = final_stick_time(trajectory.t, trajectory.stuck[0])
    t_env = final_stick_time(t, stuck)
    assert 0.24 < t_sim < 0.26
    assert abs(t_env - t_sim) <= env.dt
    assert -rewards.sum() == pytest.approx(simulator_J(trajectory), rel=1e-9)
    assert infos[-1]["J"] == pytest.approx(-rewards.sum(), rel=1e-12)


def test_return_is_minus_J_for_a_feedback_law_sampled_every_control_period() -> None:
    env = TwoBeamEnv()
    K2, r = PAPER_K2, env.system.r
    rewards, infos, _ = run_episode(
        env, lambda obs, info: np.array([K2 * r * abs(info["theta_dot"])]), options=PAPER
    )
    trajectory = simulate_two_beam(
        ActiveLaw(K2=K2), PAPER_PULSE, dt=env.dt / env.substeps, control_period=env.dt
    )
    assert -rewards.sum() == pytest.approx(simulator_J(trajectory), rel=1e-9)
    y1_env = np.array([i["y1"] for i in infos])
    y1_sim = trajectory.outputs[0, :: env.substeps, 0]
    assert np.abs(y1_env - y1_sim).max() <= 1e-9 * np.abs(y1_sim).max()


def test_full_observation_is_the_state_over_obs_scale_and_sensors_read_the_outputs() -> None:
    full = TwoBeamEnv(n_modes=2)
    sensors = TwoBeamEnv(n_modes=2, obs="sensors")
    normalized = TwoBeamEnv(n_modes=2, obs="normalized")
    for env in (full, sensors, normalized):
        env.reset(seed=5, options=PAPER)
    for k in range(30):
        a = np.array([20.0 * (k % 3)], dtype=np.float32)
        of, *_ = full.step(a)
        os_, _, _, _, info = sensors.step(a)
        on, _, _, _, info_n = normalized.step(a)
    x = full.state
    assert np.array_equal(of, (x / full.obs_scale).astype(np.float32))
    scale = sensors.batch.readings.scale
    assert os_[0] * scale[0] == pytest.approx(info["y1"], rel=1e-6)
    assert os_[2] * scale[2] == pytest.approx(info["theta"], rel=1e-6)
    assert os_[5] * scale[5] == pytest.approx(info["theta_dot"], rel=1e-6, abs=1e-9)
    assert np.all(np.abs(on[:-1]) <= 1.0 + 1e-6)
    assert on[-1] == pytest.approx(math.log(info_n["energy"] / info_n["energy_ref"]), rel=1e-5)


def test_actions_are_clipped_and_bad_actions_raise_without_changing_the_state() -> None:
    env = TwoBeamEnv(disturbance="paper")
    env.reset(seed=0)
    *_, info = env.step(np.array([1e4], dtype=np.float32))
    assert info["normal_force"] == env.N_max
    *_, info = env.step(np.array([-5.0], dtype=np.float32))
    assert info["normal_force"] == 0.0
    before = env.state
    for bad in (np.array([np.nan]), np.array([np.inf]), np.array([1.0, 2.0]), np.array(3.0)):
        with pytest.raises(ValueError, match="action"):
            env.step(bad)
    assert np.array_equal(env.state, before)
    assert env.batch.steps[0] == 2


@pytest.mark.parametrize(
    ("kwargs", "name"),
    [
        ({"N_max": 0.0}, "N_max"),
        ({"dt": -1e-3}, "dt"),
        ({"substeps": 0}, "substeps"),
        ({"T": 0.0}, "T"),
        ({"T": 0.0015}, "T"),
        ({"obs": "pixels"}, "obs"),
        ({"obs_noise": -0.1}, "obs_noise"),
        ({"disturbance": "storm"}, "disturbance"),
        ({"beams": (3,)}, "beams"),
        ({"x_range": (0.2, 1.5)}, "x_range"),
        ({"x_range": (0.8, 0.2)}, "x_range"),
        ({"amp_range": (5.0, math.inf)}, "amp_range"),
        ({"dur_range": (-0.1, 0.01)}, "dur_range"),
        ({"mu_range": (-0.1, 0.5)}, "mu_range"),
        ({"actuator_tau": -1.0}, "actuator_tau"),
        ({"force_penalty": -1.0}, "force_penalty"),
        ({"passive": {"k0": 1.0, "beta": 2.0}}, "passive"),
        ({"passive": {"alpha": 95.0}}, "alpha"),
        ({"n_modes": 0}, "n_modes"),
        ({"EI1": -1.0}, "EI1"),
        ({"zeta": 1.0}, "zeta"),
        ({"k_r": -1.0}, "k_r"),
        ({"render_mode": "human"}, "render_mode"),
    ],
)
def test_invalid_arguments_raise_naming_the_argument(kwargs, name) -> None:
    with pytest.raises(ValueError, match=name):
        TwoBeamEnv(**kwargs)


def test_reset_options_are_validated_before_any_state_changes() -> None:
    env = TwoBeamEnv()
    env.reset(seed=0, options=PAPER)
    env.step(np.array([10.0]))
    before = env.state
    for options in (
        {"pulse": {"beam": 3}},
        {"pulse": {"x": 1.2}},
        {"pulse": {"where": 1}},
        {"x0": [1.0, 2.0]},
        {"mu": -1.0},
        {"x0": np.zeros(4)},
        {"colour": 1},
    ):
        with pytest.raises(ValueError):
            env.reset(options=options)
    assert np.array_equal(env.state, before)
    # a start state beyond any small-deflection motion (its observations would be infinite)
    with pytest.raises(ValueError, match=r"options\['x0'\] must have every entry in \[-1000, 1000\]"):
        env.reset(options={"x0": np.full(env.state.shape, 1e38)})
    assert np.array_equal(env.state, before)


def test_random_pulses_follow_the_ranges_and_options_override_them() -> None:
    env = TwoBeamEnv(beams=(2,), x_range=(0.3, 0.4), amp_range=(10.0, 11.0), dur_range=(0.005, 0.006))
    for seed in range(5):
        env.reset(seed=seed)
        p = env.batch.pulse(0)
        assert p.beam == 2 and 0.3 <= p.x <= 0.4 and 10.0 <= p.amp <= 11.0 and 0.005 <= p.dur <= 0.006
    env.reset(options={"pulse": {"beam": 1, "x": 0.5, "amp": 3.0, "dur": 0.001}})
    assert (env.batch.pulse(0).beam, env.batch.pulse(0).amp) == (1, 3.0)
    x0 = np.array([0.001, 0.0, 0.0, 0.0])
    obs, info = env.reset(options={"x0": x0})
    assert env.batch.pulse(0).amp == 0.0  # x0 without a pulse: free decay from x0
    assert info["energy"] == pytest.approx(info["energy_ref"])
    assert np.array_equal(env.state, x0)
    paper = TwoBeamEnv(disturbance="paper")
    paper.reset(seed=9)
    assert paper.batch.pulse(0) == PAPER_PULSE


def test_friction_randomization_draws_mu_per_episode_and_sets_the_friction_bound() -> None:
    env = TwoBeamEnv(mu_range=(0.1, 0.9), disturbance="paper")
    mus = []
    for seed in range(6):
        _, info = env.reset(seed=seed)
        mus.append(info["mu"])
    assert all(0.1 <= m <= 0.9 for m in mus) and len(set(mus)) == 6
    # a degenerate range is the same plant as the friction coefficient set directly
    ranged = TwoBeamEnv(mu_range=(0.3, 0.3), disturbance="paper")
    direct = TwoBeamEnv(mu=0.3, disturbance="paper")
    r1, i1, _ = run_episode(ranged, constant(40.0))
    r2, i2, _ = run_episode(direct, constant(40.0))
    assert np.array_equal(r1, r2)
    r3, _, _ = run_episode(TwoBeamEnv(disturbance="paper"), constant(40.0))
    assert r3.sum() != pytest.approx(r1.sum(), rel=1e-3)
    # the friction moment never exceeds mu r N
    bound = np.array([i["mu"] * env.system.r * i["normal_force"] for i in i1])
    moment = np.array([i["friction_moment"] for i in i1])
    assert np.all(np.abs(moment) <= bound * (1 + 1e-9) + 1e-15)
    _, info = direct.reset(options={**PAPER, "mu": 0.7})
    assert info["mu"] == 0.7


def test_actuator_lag_is_first_order_with_time_constant_tau() -> None:
    tau = 0.004
    env = TwoBeamEnv(actuator_tau=tau, disturbance="paper")
    env.reset(seed=0)
    forces = []
    for _ in range(5):
        *_, info = env.step(np.array([100.0]))
        forces.append(info["normal_force"])
    t = env.dt * np.arange(1, 6)
    assert np.allclose(forces, 100.0 * (1.0 - np.exp(-t / tau)), rtol=1e-12)
    lagged, _, _ = run_episode(TwoBeamEnv(actuator_tau=tau), constant(100.0), options=PAPER)
    prompt, _, _ = run_episode(TwoBeamEnv(), constant(100.0), options=PAPER)
    assert lagged.sum() != pytest.approx(prompt.sum(), rel=1e-3)


def test_force_penalty_is_the_documented_term() -> None:
    plain, _, _ = run_episode(TwoBeamEnv(), constant(250.0), options=PAPER)
    penal, _, _ = run_episode(TwoBeamEnv(force_penalty=0.2), constant(250.0), options=PAPER)
    assert (plain - penal).sum() == pytest.approx(0.2 * 0.5**2, rel=1e-9)


def test_passive_plant_matches_the_simulator_and_ignores_actions() -> None:
    law = PAPER_PASSIVE_JOINTS[5]
    env = TwoBeamEnv(passive={"k0": law.k0, "k1": law.k1, "alpha": law.alpha_deg})
    rewards, infos, _ = run_episode(env, constant(123.0), options=PAPER)
    trajectory = simulate_two_beam(law, PAPER_PULSE, dt=env.dt / env.substeps)
    assert -rewards.sum() == pytest.approx(simulator_J(trajectory), rel=1e-9)
    assert infos[5]["normal_force"] != 123.0


def test_sdof_env_return_is_minus_J_of_the_simulator() -> None:
    env = SDOFJointEnv(disturbance="paper")
    rewards, _, _ = run_episode(env, constant(10.0))
    trajectory = simulate_sdof(
        ActiveLaw(K0=10.0), [0.0, 0.0], SDOFParams(), force=(25.0, 0.01), dt=env.dt / env.substeps
    )
    assert -rewards.sum() == pytest.approx(simulator_J(trajectory), rel=1e-9)
    assert env.observation_space.shape == (2,)


def test_render_draws_an_rgb_picture() -> None:
    for env in (TwoBeamEnv(render_mode="rgb_array"), SDOFJointEnv(render_mode="rgb_array")):
        env.reset(seed=0)
        env.step(np.array([30.0]))
        frame = env.render()
        assert frame.dtype == np.uint8 and frame.ndim == 3 and frame.shape[2] == 3
        assert frame.std() > 5.0
        env.close()


def test_import_registers_and_make_with_module_prefix_needs_no_import() -> None:
    import importlib

    importlib.import_module("jointgym")  # what rl-baselines3-zoo's --gym-packages does
    assert {"jointgym/TwoBeam-v0", "jointgym/SDOFJoint-v0"} <= set(gym.registry)
    code = (
        "import gymnasium, sys; env = gymnasium.make('jointgym:jointgym/TwoBeam-v0'); "
        "env.reset(seed=0); venv = gymnasium.make_vec('jointgym:jointgym/SDOFJoint-v0', num_envs=3); "
        "print(type(env.unwrapped).__name__, type(venv).__name__)"
    )
    out = subprocess.run(
        [sys.executable, "-c", code], capture_output=True, text=True, timeout=120, check=True
    )
    assert out.stdout.split() == ["TwoBeamEnv", "SDOFJointVectorEnv"]


def test_mu_option_is_checked_against_its_range_and_per_environment() -> None:
    venv = gym.make_vec("jointgym/TwoBeam-v0", num_envs=2, vectorization_mode="vector_entry_point")
    venv.reset(seed=0)
    state = venv.unwrapped.batch.state
    with pytest.raises(ValueError, match=r"options\['mu'\] must be in \[0, 10\]"):
        venv.reset(options={"mu": 12.0})
    np.testing.assert_array_equal(venv.unwrapped.batch.state, state)
    _, info = venv.reset(seed=0, options={"mu": [0.3, None]})
    assert info["mu"][0] == 0.3 and info["mu"][1] == 0.5  # None: the model's
    _, info = venv.reset(seed=0, options={"mu": np.array(0.4)})
    np.testing.assert_array_equal(info["mu"], [0.4, 0.4])
