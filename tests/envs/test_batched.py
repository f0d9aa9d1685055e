"""The native vector environment and the SB3 adapter agree with the single environment, the
composed solver steps agree with the substep loop, and PPO trains on the adapter."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest

import jointgym  # noqa: F401
from jointgym.dynamics import JointCore, TwoBeamModel, TwoBeamParams, reference_energy
from jointgym.dynamics.pulse import PAPER_PULSE, Pulse, sample_pulses
from jointgym.envs import make_sb3_vec_env
from jointgym.envs.two_beam import TwoBeamEnv, TwoBeamVectorEnv

N = 6


def scenarios() -> list[dict]:
    pulses = [PAPER_PULSE, *sample_pulses(np.random.default_rng(7), N - 1)]
    return [{"beam": p.beam, "x": p.x, "amp": p.amp, "dur": p.dur} for p in pulses]


def actions(steps: int) -> np.ndarray:
    """Piecewise-constant random forces (hold 1-30 steps): sticks, slips and switches."""
    rng = np.random.default_rng(11)
    out = np.empty((steps, N))
    for e in range(N):
        k = 0
        while k < steps:
            hold = int(rng.integers(1, 30))
            out[k : k + hold, e] = rng.choice([0.0, 5.0, 25.0, 80.0, 500.0])
            k += hold
    return out


@pytest.mark.parametrize(
    "kwargs", [{}, {"n_modes": 2, "actuator_tau": 0.002, "mu": 0.3}], ids=["default", "modes2-lag"]
)
def test_vector_env_sb3_adapter_and_single_env_agree(kwargs) -> None:
    steps = 1000
    pulses = scenarios()
    forces = actions(steps)
    single = []
    for e in range(N):
        env = TwoBeamEnv(**kwargs)
        obs, _ = env.reset(seed=0, options={"pulse": pulses[e]})
        trace, rewards = [obs], []
        for k in range(steps):
            obs, reward, _, truncated, info = env.step(forces[k, e : e + 1].astype(np.float32))
            trace.append(obs)
            rewards.append(reward)
        assert truncated
        single.append((np.array(trace), np.array(rewards), info))
    venv = gym.make_vec("jointgym/TwoBeam-v0", num_envs=N, **kwargs)
    assert isinstance(venv, TwoBeamVectorEnv)
    obs, info = venv.reset(seed=0, options={"pulse": pulses})
    vtrace, vrewards = [obs], []
    for k in range(steps):
        obs, reward, terminated, truncated, info = venv.step(forces[k][:, None].astype(np.float32))
        vtrace.append(obs)
        vrewards.append(reward)
        assert not terminated.any()
    assert truncated.all() and info["_J"].all()
    vtrace, vrewards = np.array(vtrace), np.array(vrewards)
    sb3 = make_sb3_vec_env("jointgym/TwoBeam-v0", N, seed=0, **kwargs)
    sb3.set_options([{"pulse": p} for p in pulses])
    sobs = sb3.reset()
    strace, srewards = [sobs], []
    for k in range(steps):
        sobs, reward, dones, infos = sb3.step(forces[k][:, None].astype(np.float32))
        strace.append(sobs)
        srewards.append(reward)
    assert dones.all() and all(i["TimeLimit.truncated"] for i in infos)
    for e in range(N):
        trace, rewards, last = single[e]
        # bit for bit: the kernel advances every environment on its own
        np.testing.assert_array_equal(vtrace[:, e], trace)
        np.testing.assert_array_equal(vrewards[:, e], rewards)
        np.testing.assert_array_equal(np.array(strace)[:-1, e], trace[:-1])
        np.testing.assert_allclose(np.array(srewards)[:, e], rewards, rtol=1e-6)
        assert infos[e]["terminal_observation"] == pytest.approx(trace[-1], rel=1e-6)
        assert infos[e]["J"] == pytest.approx(last["J"], rel=1e-9)
        assert info["J"][e] == pytest.approx(last["J"], rel=1e-9)
        assert -rewards.sum() == pytest.approx(last["J"], rel=1e-12)


def test_vector_env_autoresets_in_the_next_step() -> None:
    venv = TwoBeamVectorEnv(num_envs=3, T=0.005)
    venv.reset(seed=1)
    force = np.full((3, 1), 10.0, dtype=np.float32)
    for _ in range(4):
        _, _, _, truncated, _ = venv.step(force)
        assert not truncated.any()
    obs, reward, _, truncated, info = venv.step(force)
    assert truncated.all() and np.all(info["t"] == pytest.approx(0.005))
    obs, reward, terminated, truncated, info = venv.step(force)
    assert np.all(reward == 0.0) and not truncated.any() and not terminated.any()
    assert np.all(info["t"] == 0.0) and np.all(info["J"] == 0.0)
    assert np.allclose(obs, 0.0)  # a new pulse starts from rest
    venv.step(force)
    venv.reset(options={"reset_mask": np.array([True, False, True]), "pulse": PAPER_PULSE.__dict__})
    assert venv.batch.steps.tolist() == [0, 1, 0]


def test_sb3_adapter_resets_in_the_same_step_with_the_terminal_observation() -> None:
    venv = make_sb3_vec_env("jointgym/TwoBeam-v0", 2, seed=0, T=0.003)
    venv.reset()
    for _ in range(3):
        obs, rewards, dones, infos = venv.step(np.full((2, 1), 5.0))
    assert dones.all() and rewards.dtype == np.float32
    assert np.allclose(obs, 0.0) and infos[0]["terminal_observation"].shape == (4,)
    assert venv.get_attr("N_max") == [500.0, 500.0] and venv.system is venv.vector_env.system
    assert venv.state.shape == (2, 4)


def test_ppo_trains_on_the_sb3_adapter() -> None:
    from stable_baselines3 import PPO
    from stable_baselines3.common.vec_env import VecMonitor

    venv = VecMonitor(make_sb3_vec_env("jointgym/TwoBeam-v0", 8, seed=0, T=0.05))
    model = PPO("MlpPolicy", venv, n_steps=32, batch_size=64, n_epochs=1, seed=0, device="cpu")
    model.learn(total_timesteps=512)
    assert len(model.ep_info_buffer) >= 8
    assert all(np.isfinite(e["r"]) and e["l"] == 50 for e in model.ep_info_buffer)


def test_vector_and_single_env_agree_with_three_modes_and_a_long_pulse() -> None:
    """Beside a long pulse (whose reset terms take the exponentials), each environment of a
    vector env gets the numbers it gets alone, bit for bit: E_ref, rewards, observations."""
    pulses = [PAPER_PULSE, Pulse(beam=2, x=0.6, amp=20.0, dur=0.2), Pulse(beam=1, x=0.8, amp=9.0, dur=0.003)]
    options = {"pulse": [{"beam": p.beam, "x": p.x, "amp": p.amp, "dur": p.dur} for p in pulses]}
    venv = TwoBeamVectorEnv(num_envs=3, n_modes=3, T=0.1)
    vobs, vinfo = venv.reset(seed=1, options=options)
    forces = np.random.default_rng(4).uniform(0.0, 120.0, (100, 3, 1)).astype(np.float32)
    vtrace = [venv.step(a) for a in forces[:-1]]
    for e in range(3):
        env = TwoBeamEnv(n_modes=3, T=0.1)
        obs, info = env.reset(seed=1, options={"pulse": options["pulse"][e]})
        assert info["energy_ref"] == vinfo["energy_ref"][e]
        np.testing.assert_array_equal(obs, vobs[e])
        for k, a in enumerate(forces[:-1]):
            obs, reward, *_ = env.step(a[e])
            np.testing.assert_array_equal(obs, vtrace[k][0][e])
            assert reward == vtrace[k][1][e]


@pytest.mark.parametrize("tau", [0.0, 0.003])
@pytest.mark.parametrize("n_modes", [1, 3])
def test_composed_substeps_equal_the_substep_loop(tau: float, n_modes: int) -> None:
    """JointCore.advance(N, m) (composed maps between switches) equals m single steps."""
    model = TwoBeamModel(TwoBeamParams(n_modes=n_modes))
    system = model.system()
    E = 8
    pulses = [PAPER_PULSE, *sample_pulses(np.random.default_rng(3), E - 1)]
    G = model.force_vector(np.array([p.beam for p in pulses]), np.array([p.x for p in pulses]))
    amp = np.array([p.amp for p in pulses])
    dur = np.array([p.dur for p in pulses])
    x0 = np.zeros((E, system.size))
    cores = [JointCore(system, 1e-4, E, actuator_tau=tau) for _ in range(2)]
    for core in cores:
        core.reset(np.arange(E), x0, G, amp, dur, np.full(E, 0.5), reference_energy(system, x0, G, amp, dur))
    composed, loop = cores
    forces = actions(300)[:, :6]
    forces = np.concatenate([forces, forces[:, :2]], axis=1)
    total = np.zeros((2, E))
    for k in range(300):
        a = composed.advance(forces[k], 10)
        parts = [loop.advance(forces[k], 1) for _ in range(10)]
        total[0] += a.energy_integral
        total[1] += sum(p.energy_integral for p in parts)
        np.testing.assert_array_equal(composed.stuck, loop.stuck)
        np.testing.assert_allclose(composed.x, loop.x, rtol=0, atol=1e-11 * np.abs(loop.x).max())
        assert np.array_equal(a.stuck_steps, sum(p.stuck_steps for p in parts))
        np.testing.assert_allclose(a.friction_moment, parts[-1].friction_moment, rtol=1e-7, atol=1e-12)
        np.testing.assert_allclose(
            a.friction_work, sum(p.friction_work for p in parts), rtol=1e-7, atol=1e-14
        )
        np.testing.assert_allclose(a.normal_force, parts[-1].normal_force, rtol=1e-12)
    np.testing.assert_allclose(total[0], total[1], rtol=1e-10)


#: a pulse on span 1 lasting about a period of the mode it excites most (E_ref 4.4 % of the pulse's
#: peak energy on the two beams), one of half that length, and the same on span 2 with the first
#: support locked (4.9 %)
SELF_CANCELLING = (
    ("jointgym/TwoBeam-v0", {}, {"beam": 1, "x": 0.5, "amp": 25.0, "dur": 0.084}),
    ("jointgym/BeamChain-v0", {"L": (1.0, 1.8), "kinds": ("active",), "n_modes": 1},
     {"beam": 1, "x": 0.5, "amp": 25.0, "dur": 0.084}),
    ("jointgym/BeamChain-v0", {}, {"beam": 1, "x": 0.5, "amp": 25.0, "dur": 0.084}),
    ("jointgym/BeamChain-v0", {"kinds": ("locked", "active", "passive")},
     {"beam": 2, "x": 0.5, "amp": 25.0, "dur": 0.1965}),
)


@pytest.mark.parametrize(("env_id", "settings", "pulse"), SELF_CANCELLING)
def test_every_structure_refuses_a_given_pulse_that_cancels_its_own_response(env_id, settings, pulse) -> None:
    """The floor on ``E_ref`` (``check_reference_energy``) holds at every structure's reset, and a
    refused reset changes nothing; half the pulse's length passes."""
    env = gym.make(env_id, **settings)
    env.reset(seed=0)
    batch = env.unwrapped.batch
    state, pulse_before = batch.state, batch.pulse(0)
    refused = r"of the .* J the free structure holds during the pulse .* the floor is 5 %"
    with pytest.raises(ValueError, match=refused):
        env.reset(options={"pulse": pulse})
    np.testing.assert_array_equal(batch.state, state)
    assert batch.pulse(0) == pulse_before
    _, info = env.reset(options={"pulse": {**pulse, "dur": pulse["dur"] / 2}})
    assert info["energy_ref"] > 0.0


def test_a_two_span_chain_takes_the_two_beams_e_ref_check() -> None:
    """The two-span chain with one active joint is ``TwoBeam-v0``: the same E_ref at a reset."""
    pulse = {"beam": 2, "x": 0.3, "amp": 20.0, "dur": 0.02}
    _, one = gym.make("jointgym/TwoBeam-v0").reset(seed=0, options={"pulse": pulse})
    _, two = gym.make("jointgym/BeamChain-v0", L=(1.0, 1.8), kinds=("active",), n_modes=1).reset(
        seed=0, options={"pulse": pulse})
    assert two["energy_ref"] == pytest.approx(one["energy_ref"], rel=1e-12)


@pytest.mark.parametrize("bad", [float("nan"), -5, "a", True, 1.5])
def test_the_sb3_adapter_refuses_a_bad_seed_naming_it(bad) -> None:
    with pytest.raises(ValueError, match=r"^seed must be a whole number >= 0 or None, got "):
        make_sb3_vec_env("jointgym/TwoBeam-v0", 2, seed=bad)
    venv = make_sb3_vec_env("jointgym/TwoBeam-v0", 2, seed=3)
    first = venv.reset()
    with pytest.raises(ValueError, match=r"^seed must be a whole number >= 0 or None"):
        venv.seed(bad)
    assert venv.seed(3) == [3, 4]
    np.testing.assert_array_equal(venv.reset(), first)  # the refused seed changed nothing


@pytest.mark.parametrize("env_id", ["jointgym/TwoBeamField-v0", "jointgym/BeamChainField-v0"])
def test_a_reset_of_no_environment_changes_nothing(env_id) -> None:
    """A ``reset_mask`` of all False (no environment to restart) on a task whose readings have
    moment and pulse terms: nothing restarts, nothing raises."""
    venv = gym.make_vec(env_id, num_envs=2, vectorization_mode="vector_entry_point")
    first, _ = venv.reset(seed=0)
    obs, _ = venv.reset(options={"reset_mask": np.array([False, False])})
    np.testing.assert_array_equal(obs, first)
