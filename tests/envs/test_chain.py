"""The several-joint environments: Gymnasium's checker, the return is -J, the vector and single
environments agree, bad settings and actions are refused, the SB3 adapter, the Field readings."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

import jointgym  # noqa: F401  (registers the ids)
from jointgym.envs import make_sb3_vec_env
from jointgym.envs.tasks import CHAIN_TASK_IDS

PULSE = {"beam": 3, "x": 0.4, "amp": 30.0, "dur": 0.008}


@pytest.mark.parametrize("env_id", CHAIN_TASK_IDS)
def test_gymnasium_checker_passes(env_id: str) -> None:
    env = gym.make(env_id, render_mode="rgb_array")
    check_env(env.unwrapped)
    assert env.action_space.shape == (3,)
    assert env.spec.max_episode_steps == 1000


def test_render_draws_the_chain_and_its_joints() -> None:
    """A frame of each environment of a vector env: the picture moves with the pulse's response,
    and environments pressed differently are drawn differently; ``human`` is refused."""
    env = gym.make_vec("jointgym/BeamChain-v0", num_envs=2, vectorization_mode="vector_entry_point",
                       render_mode="rgb_array", kinds=("active", "passive", "free"))
    env.reset(seed=0, options={"pulse": PULSE})
    at_rest = env.render()
    for _ in range(20):
        env.step(np.array([[0.0], [400.0]], dtype=np.float32))
    frames = env.render()
    assert len(frames) == 2 and all(f.shape == (320, 640, 3) and f.dtype == np.uint8 for f in frames)
    assert frames[0].std() > 5.0
    assert np.abs(frames[0].astype(int) - at_rest[0]).sum() > 0  # the response moved the spans
    assert np.abs(frames[0].astype(int) - frames[1]).sum() > 0  # a free joint against a pressed one
    env.close()
    from jointgym.envs.chain import ChainEnv

    with pytest.raises(ValueError, match="render_mode"):
        ChainEnv(render_mode="human")  # (gymnasium.make wraps an rgb_array env in HumanRendering)


def test_return_is_minus_J_and_zero_force_scores_about_one() -> None:
    env = gym.make("jointgym/BeamChain-v0", T=0.2)
    rng = np.random.default_rng(0)
    for forces in (lambda: rng.uniform(0, 200, 3), lambda: np.zeros(3)):
        _, info = env.reset(seed=1, options={"pulse": PULSE})
        total, truncated = 0.0, False
        while not truncated:
            _, reward, _, truncated, info = env.step(forces().astype(np.float32))
            total += reward
        assert total == pytest.approx(-info["J"], rel=1e-12)
    # with every joint free the pulse's energy stays: J is just under 1 (the pulse's own rise)
    assert 0.95 < info["J"] < 1.0
    assert info["energy"] == pytest.approx(info["energy_ref"], rel=1e-9)


def test_friction_takes_energy_out() -> None:
    env = gym.make("jointgym/BeamChain-v0", T=0.3)
    env.reset(seed=0, options={"pulse": PULSE})
    for _ in range(300):
        _, _, _, _, info = env.step(np.full(3, 30.0, dtype=np.float32))
    assert info["J"] < 0.8
    assert info["energy"] < 0.5 * info["energy_ref"]


def test_vector_env_equals_single_env() -> None:
    n = 3
    pulses = [PULSE, {"beam": 1, "x": 0.25, "amp": 25.0, "dur": 0.01},
              {"beam": 4, "x": 0.7, "amp": -15.0, "dur": 0.004}]
    venv = gym.make_vec("jointgym/BeamChain-v0", num_envs=n, vectorization_mode="vector_entry_point")
    obs_v, _ = venv.reset(seed=0, options={"pulse": pulses})
    rng = np.random.default_rng(2)
    actions = rng.uniform(0, 100, (50, n, 3)).astype(np.float32)
    singles = [gym.make("jointgym/BeamChain-v0") for _ in range(n)]
    obs_s = [env.reset(options={"pulse": p})[0] for env, p in zip(singles, pulses, strict=True)]
    np.testing.assert_array_equal(obs_v, np.array(obs_s))
    for action in actions:
        obs_v, reward_v, _, _, info_v = venv.step(action)
        for i, env in enumerate(singles):
            obs, reward, _, _, info = env.step(action[i])
            np.testing.assert_array_equal(obs_v[i], obs)
            assert reward_v[i] == reward
            np.testing.assert_array_equal(info_v["theta"][i], info["theta"])


def test_bad_actions_and_settings_are_refused() -> None:
    env = gym.make("jointgym/BeamChain-v0")
    env.reset(seed=0)
    state = env.unwrapped.state
    for action in (np.zeros(2), np.array([1.0, np.nan, 2.0]), np.zeros((1, 3))):
        with pytest.raises(ValueError, match="action"):
            env.step(action)
    np.testing.assert_array_equal(env.unwrapped.state, state)
    for kwargs, named in (
        ({"kinds": ("passive", "locked", "free")}, "active"),
        ({"spans": (0, 2)}, "spans"),
        ({"N_max": -1.0}, "N_max"),
        ({"model_modes": 5}, "model_modes"),
        ({"mu_range": (0.6, 0.4)}, "mu_range"),
        ({"L": (1.0, 2.0)}, "kinds must have 1"),
        ({"colour": "red"}, "unknown settings"),
    ):
        with pytest.raises(ValueError, match=named):
            gym.make("jointgym/BeamChain-v0", **kwargs)
    for options, named in (
        ({"pulse": {"beam": 5}}, r"beam must be a span in 1\.\.4"),
        ({"mu": [0.5, 0.5]}, r"one per friction joint \(3,\)"),
        ({"mu": 11.0}, r"\[0, 10\]"),
        ({"mu": [-0.1, 0.5, 0.5]}, r"must be a number in \[0, 10\] at every entry"),
        ({"pulse": {"x": 1.5}}, r"options\['pulse'\]: x must be in \[0, 1\]"),
        ({"x0": np.zeros(3)}, "x0"),
        ({"x0": np.full(env.unwrapped.state.shape[-1], 1e38)}, r"options\['x0'\] must have every entry"),
        ({"seed": 1}, "unknown keys"),
    ):
        with pytest.raises(ValueError, match=named):
            env.reset(options=options)
        np.testing.assert_array_equal(env.unwrapped.state, state)
    _, info = env.reset(options={"mu": [0.3, 0.4, 0.5], "pulse": {"beam": 4, "x": 0.5}})
    np.testing.assert_array_equal(info["mu"], [0.3, 0.4, 0.5])


def test_kinds_and_placement_settings_change_the_action() -> None:
    env = gym.make("jointgym/BeamChain-v0", kinds=("active", "passive", "free"))
    assert env.action_space.shape == (1,)
    lettered = gym.make("jointgym/BeamChain-v0", kinds=["A", "P", "F"])  # the placement tables' letters
    assert lettered.unwrapped.config == env.unwrapped.config
    from jointgym.dynamics.joints import PassiveLaw

    law = {"k0": 0.0, "k1": 1e6, "alpha": 10.0}  # the passive setting as the one-joint tasks take it
    for given in (law, [law] * 3):
        config = gym.make("jointgym/BeamChain-v0", kinds=("A", "P", "F"), passive=given).unwrapped.config
        assert config.params.passive == (PassiveLaw(0.0, 1e6, 10.0),) * 3
    with pytest.raises(ValueError, match=r"passive: unknown keys \['k9'\]"):
        gym.make("jointgym/BeamChain-v0", passive={"k9": 1.0})
    env.reset(seed=0)
    _, _, _, _, info = env.step(np.array([20.0], dtype=np.float32))
    assert info["stuck"].shape == (2,) and info["theta"].shape == (3,)


def test_sb3_adapter_steps_and_resets() -> None:
    venv = make_sb3_vec_env("jointgym/BeamChain-v0", 4, seed=0, T=0.005)
    obs = venv.reset()
    assert obs.shape == (4, 16)
    for _ in range(5):
        obs, rewards, dones, infos = venv.step(np.full((4, 3), 20.0, dtype=np.float32))
    assert dones.all() and infos[0]["TimeLimit.truncated"] and len(infos[0]["theta"]) == 3
    assert rewards.dtype == np.float32


def test_field_readings_and_delay() -> None:
    env = gym.make("jointgym/BeamChainField-v0")
    names = env.unwrapped.batch.readings.names
    assert names[:3] == ("theta:1", "theta_dot:1", "moment:1")
    assert names[-4:] == ("acc:1", "acc:2", "acc:3", "acc:4")
    obs, _ = env.reset(seed=0, options={"pulse": PULSE})
    assert obs.shape == (13,)
    # one period late: the first step shows the readings at rest, plus noise only
    first, *_ = env.step(np.full(3, 20.0, dtype=np.float32))
    assert np.abs(first).max() < 0.15
    # without noise or delay: theta and the moment reading are the state's and the mean moment's
    clean = gym.make("jointgym/BeamChainField-v0", obs_noise=0.0, obs_delay=0)
    clean.reset(seed=0, options={"pulse": PULSE})
    for _ in range(20):
        obs, _, _, _, info = clean.step(np.full(3, 20.0, dtype=np.float32))
    batch = clean.unwrapped.batch
    scale = batch.readings.scale
    np.testing.assert_allclose(obs[0] * scale[0], info["theta"][0], rtol=1e-6)
    np.testing.assert_allclose(obs[2] * scale[2], batch._mean_moment[0, 0], rtol=1e-6)
    assert clean.unwrapped.nominal_model.model.params.n_modes == (2, 2, 2, 2)


def test_sensors_choose_the_readings_from_the_structures_catalogue() -> None:
    """``sensors`` on a structure of spans: the observation holds those readings of the whole set,
    in that order, and so does the nominal model's; a collocated law that finds its encoder in
    them scores the same J, one that does not is refused; a name outside the catalogue, or
    ``sensors`` without ``obs="sensors"``, is refused naming what is allowed."""
    from jointgym.agents.laws import KLawPolicy
    from jointgym.evaluation.rollout import drawn_J

    chosen = ("acc:4", "theta:2", "theta_dot:1", "theta:1", "moment:3", "theta_dot:2", "theta:3",
              "theta_dot:3")
    clean = {"obs_noise": 0.0, "obs_delay": 0}
    every = gym.make("jointgym/BeamChainField-v0", **clean)
    some = gym.make("jointgym/BeamChainField-v0", **clean, sensors=chosen)
    names = every.unwrapped.batch.readings.names
    columns = [names.index(name) for name in chosen]
    a, _ = every.reset(seed=4)
    b, _ = some.reset(seed=4)
    for k in range(30):
        force = np.array([40.0 * (k % 3), 100.0, 0.0], dtype=np.float32)
        a, *_ = every.step(force)
        b, *_ = some.step(force)
    assert some.observation_space.shape == (len(chosen),)
    assert np.array_equal(a[columns], b)
    assert some.unwrapped.nominal_model.readings.names == chosen
    np.testing.assert_array_equal(some.unwrapped.nominal_model.readings.C,
                                  every.unwrapped.nominal_model.readings.C[columns])
    settings = {**clean, "obs": "sensors"}
    J_every = drawn_J(KLawPolicy(), 3, 5, "jointgym/BeamChainField-v0", **settings)
    J_some = drawn_J(KLawPolicy(), 3, 5, "jointgym/BeamChainField-v0", **settings, sensors=chosen)
    np.testing.assert_array_equal(J_some, J_every)
    with pytest.raises(ValueError, match="theta_dot:3 missing from the task's observation"):
        drawn_J(KLawPolicy(), 1, 0, "jointgym/BeamChainField-v0", sensors=chosen[:-1])
    fewer = ("acc:4", "theta_dot:1", "theta:1", "theta_dot:2")
    with pytest.raises(ValueError, match="theta:2, theta:3, theta_dot:3 missing"):  # every one named
        drawn_J(KLawPolicy(), 1, 0, "jointgym/BeamChainField-v0", sensors=fewer)
    with pytest.raises(ValueError, match=r"unknown sensor 'acc:5'; this structure reads theta:1, .*acc:4"):
        gym.make("jointgym/BeamChainField-v0", sensors=("acc:5",))
    with pytest.raises(ValueError, match=r"unknown sensor 'theta:2' \(joint 2 is free: it has no readings\)"):
        gym.make("jointgym/BeamChain-v0", obs="sensors", kinds=("active", "free", "active"),
                 sensors=("theta:2",))
    with pytest.raises(ValueError, match="sensors are read with obs='sensors'"):
        gym.make("jointgym/BeamChain-v0", sensors=("acc:1",))


def test_the_catalogue_is_the_readings_order_for_every_placement() -> None:
    """``structure_sensor_names`` (from the joint kinds alone) names the readings the structure's
    model builds, in their order (the active joints, then the passive ones), for every placement
    of kinds on three supports: the default ``sensors`` observes what it always observed."""
    import itertools

    from jointgym.dynamics.structure import StructureModel, StructureParams
    from jointgym.envs.sensors import structure_readings, structure_sensor_names

    for kinds in itertools.product(("active", "passive", "locked", "free"), repeat=3):
        if "active" in kinds:
            model = StructureModel(StructureParams(kinds=kinds, n_modes=1))
            assert structure_readings(model, 1.0, 1.0).names == structure_sensor_names(kinds, 4), kinds


def test_normalized_observation_is_the_state_at_unit_energy() -> None:
    """``obs="normalized"`` on several joints, as on one: the full observation times
    ``sqrt(E_s / E)``, then ``log(E / E_ref)``; the paper's law reads the plant's encoders
    through it and scores what it scores on the full state."""
    from jointgym.agents.laws import KLawPolicy
    from jointgym.envs.task_env import make_env
    from jointgym.evaluation.rollout import drawn_J

    full = gym.make("jointgym/BeamChain-v0")
    normalized = gym.make("jointgym/BeamChain-v0", obs="normalized")
    check_env(normalized.unwrapped)
    for env in (full, normalized):
        env.reset(seed=2, options={"pulse": PULSE})
    for _ in range(25):
        f, *_ = full.step(np.full(3, 30.0, dtype=np.float32))
        n, _, _, _, info = normalized.step(np.full(3, 30.0, dtype=np.float32))
    batch = normalized.unwrapped.batch
    assert n.shape == (batch.state_size + 1,)
    np.testing.assert_allclose(n[:-1], f * np.sqrt(batch.energy_scale / info["energy"]), rtol=1e-6)
    assert np.abs(n[:-1]).max() <= 1.0 + 1e-6
    assert n[-1] == pytest.approx(np.log(info["energy"] / info["energy_ref"]), rel=1e-6)
    # bound to the normalized env itself (the evaluator would show the law the full state)
    env = make_env(3, {"obs": "normalized"}, "jointgym/BeamChain-v0")
    law = KLawPolicy()
    law.bind(env)
    obs, _ = env.reset(seed=1, options={"pulse": [None] * 3})
    returns = np.zeros(3)
    for _ in range(env.batch.max_episode_steps):
        obs, reward, *_ = env.step(law.predict(obs)[0])
        returns += reward
    np.testing.assert_allclose(-returns, drawn_J(KLawPolicy(), 3, 1), rtol=1e-6)  # the full: float32 readings


def test_mu_is_drawn_per_joint_in_field() -> None:
    env = gym.make("jointgym/BeamChainField-v0")
    _, info = env.reset(seed=3)
    assert info["mu"].shape == (3,) and len(set(info["mu"].tolist())) == 3
    assert np.all((info["mu"] >= 0.35) & (info["mu"] <= 0.65))


@pytest.mark.parametrize("n_modes", [1, 3])
def test_two_spans_one_joint_is_TwoBeam(n_modes: int) -> None:
    """A chain of the paper's two spans with one active joint is ``TwoBeam-v0``: one model (the
    two beams are the two-span structure) on one solver path, so the same rewards, stuck flags,
    ``E_ref`` and ``J`` bit for bit for the same pulse and forces."""
    pulse = {"beam": 2, "x": 0.6, "amp": 20.0, "dur": 0.007}
    chain = gym.make("jointgym/BeamChain-v0", L=(1.0, 1.8), kinds=("active",), n_modes=n_modes, T=0.3)
    two = gym.make("jointgym/TwoBeam-v0", n_modes=n_modes, T=0.3)
    _, info_c = chain.reset(seed=0, options={"pulse": pulse})
    _, info_t = two.reset(seed=0, options={"pulse": pulse})
    assert info_c["energy_ref"] == info_t["energy_ref"]
    rng = np.random.default_rng(7)
    stuck = 0
    for _ in range(300):
        force = np.array([rng.uniform(0, 60) * (rng.uniform() < 0.7)], dtype=np.float32)
        _, reward_c, _, _, info_c = chain.step(force)
        _, reward_t, _, _, info_t = two.step(force)
        assert reward_c == reward_t
        assert bool(info_c["stuck"][0]) == info_t["stuck"]
        np.testing.assert_array_equal(chain.unwrapped.state, two.unwrapped.state)
        stuck += info_t["stuck"]
    assert info_c["J"] == info_t["J"]
    assert stuck > 0


def test_ppo_learns_on_the_sb3_adapter_with_vector_actions() -> None:
    """A smoke test: stable-baselines3's PPO trains a few updates on BeamChain-v0 through the SB3
    adapter, its actions of three normal forces, and predicts in the action box."""
    from stable_baselines3 import PPO

    venv = make_sb3_vec_env("jointgym/BeamChain-v0", 8, seed=0, T=0.05)
    model = PPO("MlpPolicy", venv, n_steps=32, batch_size=64, n_epochs=1, seed=0, device="cpu")
    model.learn(total_timesteps=512)
    action, _ = model.predict(venv.reset(), deterministic=True)
    assert action.shape == (8, 3)


def test_chain_batch_records_each_pulse_as_the_one_joint_batch_does() -> None:
    venv = gym.make_vec("jointgym/BeamChain-v0", num_envs=3, vectorization_mode="vector_entry_point")
    pulses = [{"beam": 4, "x": 0.5, "amp": 10.0, "dur": 0.004}, None, PULSE]
    venv.reset(seed=0, options={"pulse": pulses})
    batch = venv.unwrapped.batch
    first = batch.pulse(0)
    assert (first.beam, first.x, first.amp, first.dur) == (4, 0.5, 10.0, 0.004)
    assert batch.pulse(1).beam in (1, 2, 3, 4) and 5.0 <= batch.pulse(1).amp <= 50.0  # drawn
    assert batch.pulse(2).beam == PULSE["beam"] and batch.pulse(2).amp == PULSE["amp"]


def test_mu_option_on_a_chain_with_one_friction_joint_is_per_joint() -> None:
    """The chain's ``mu`` option takes one number, one per friction joint or one row per
    environment whatever the number of friction joints (one here)."""
    venv = gym.make_vec("jointgym/BeamChain-v0", num_envs=3, vectorization_mode="vector_entry_point",
                        kinds=("active", "free", "locked"))
    for value, expected in ((np.array(0.2), [[0.2]] * 3), ([0.3], [[0.3]] * 3),
                            (np.array([[0.3], [0.4], [0.5]]), [[0.3], [0.4], [0.5]])):
        _, info = venv.reset(seed=0, options={"mu": value})
        np.testing.assert_array_equal(info["mu"], expected)
    with pytest.raises(ValueError, match=r"one per friction joint \(1,\)"):
        venv.reset(options={"mu": [0.3, 0.4]})
