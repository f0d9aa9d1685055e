"""The realistic tasks: readings instead of states, delay, uncertain friction, the nominal model."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest

import jointgym  # noqa: F401
from jointgym.envs.config import JointEnvConfig, two_beam_config
from jointgym.envs.tasks import FIELD_READINGS, TASK_IDS, task_kwargs
from jointgym.envs.two_beam import TwoBeamEnv, TwoBeamVectorEnv

PAPER = {"pulse": {"beam": 1, "x": 0.25, "amp": 25.0, "dur": 0.01}}


def test_every_task_is_registered_with_its_settings_and_a_vector_version() -> None:
    for task in TASK_IDS:
        env = gym.make(task)
        vec = gym.make_vec(task, num_envs=3)
        assert env.unwrapped.config == vec.config
        for key, value in task_kwargs(task).items():
            if key == "n_modes":
                assert env.unwrapped.config.params.n_modes == value
            elif key == "zeta":
                assert env.unwrapped.config.params.zeta == value
            else:
                assert getattr(env.unwrapped.config, key) == value
    field = gym.make("jointgym/TwoBeamField-v0").unwrapped
    assert field.config.params.n_modes == 5 and field.nominal_model.model.n == 3
    assert field.nominal_model.mu == 0.5 and field.nominal_model.system.Q.max() == 0.0
    with pytest.raises(ValueError, match="unknown task .*jointgym/TwoBeam-v0.*jointgym/BeamChainField-v0"):
        task_kwargs("jointgym/Nope-v0")
    from jointgym.envs.tasks import CHAIN_TASKS, task_settings

    # a several-joint task's settings make it only with its id (without, the two-beam structure)
    with pytest.raises(ValueError, match="BeamChainField-v0 is a several-joint task: .*task="):
        task_kwargs("BeamChainField-v0")
    assert task_settings(None, "jointgym/BeamChainField-v0") == CHAIN_TASKS["jointgym/BeamChainField-v0"]
    for name in ("BeamChainField-v0", "jointgym/Nope-v0", "jointgym/SDOFJoint-v0"):
        with pytest.raises(ValueError, match=f"task must be a registered id, one of .*; got {name!r}"):
            task_settings({}, name)
    for name in ("jointgym/SDOFJoint-v0", "SDOFJoint-v0"):
        with pytest.raises(ValueError, match="SDOFJoint-v0 is an environment, not a task"):
            task_kwargs(name)


def test_sensors_observation_is_a_function_of_the_readings_alone() -> None:
    """Two states with the same readings give the same observation: move the state along the
    null space of the reading rows (no modal coordinate appears in the observation)."""
    env = TwoBeamEnv(**{**task_kwargs("jointgym/TwoBeamSensors-v0"), "obs_noise": 0.0})
    rows = env.batch.readings
    assert rows.names == FIELD_READINGS
    null = np.linalg.svd(rows.C)[2][len(rows.names) :]
    assert null.shape[0] == rows.C.shape[1] - len(rows.names)
    rng = np.random.default_rng(0)
    x0 = rng.normal(0.0, 1e-3, rows.C.shape[1])
    other = x0 + null.T @ rng.normal(0.0, 1e-3, null.shape[0])
    assert not np.allclose(x0, other)
    obs = []
    for start in (x0, other):
        observation, _ = env.reset(seed=0, options={"x0": start})  # no moment, no pulse yet
        obs.append(observation)
    np.testing.assert_allclose(obs[0], obs[1], rtol=1e-5, atol=1e-7)
    assert np.abs(obs[0]).max() > 1e-3


def test_delay_shifts_the_readings_by_whole_periods() -> None:
    kwargs = {**task_kwargs("jointgym/TwoBeamSensors-v0"), "obs_noise": 0.0}
    late = TwoBeamVectorEnv(num_envs=2, **{**kwargs, "obs_delay": 3})
    now = TwoBeamVectorEnv(num_envs=2, **kwargs)
    seen_late, seen_now = [], []
    for env, seen in ((late, seen_late), (now, seen_now)):
        obs, _ = env.reset(seed=4)
        seen.append(obs)
        for k in range(12):
            obs, *_ = env.step(np.full((2, 1), 10.0 * (k % 4), dtype=np.float32))
            seen.append(obs)
    for k in range(3):
        assert np.all(seen_late[k] == 0.0)  # the readings at rest
    for k in range(3, 13):
        np.testing.assert_array_equal(seen_late[k], seen_now[k - 3])


def test_field_draws_mu_per_episode_within_its_range_and_the_twin_is_free() -> None:
    env = gym.make_vec("jointgym/TwoBeamField-v0", num_envs=64)
    _, info = env.reset(seed=1)
    assert np.all((info["mu"] >= 0.35) & (info["mu"] <= 0.65)) and np.ptp(info["mu"]) > 0.1
    assert env.nominal_model.system.size == 12 and env.system.size == 20


def test_accelerations_are_the_derivative_of_the_velocities_to_first_order() -> None:
    """acc at a point equals the backward difference of vel there, with an error O(h)."""
    errors = []
    for dt in (2e-4, 1e-4, 5e-5):
        sensors = ("vel:1:0.25", "acc:1:0.25")
        env = TwoBeamEnv(n_modes=2, obs="sensors", sensors=sensors, dt=dt, substeps=1, T=0.02)
        env.reset(options={"pulse": {"beam": 1, "x": 0.3, "amp": 20.0, "dur": 0.004}})
        scale = env.batch.readings.scale
        previous = None
        worst = 0.0
        for k in range(int(0.01 / dt)):
            obs, *_ = env.step(np.array([40.0], dtype=np.float32))
            vel, acc = float(obs[0]) * scale[0], float(obs[1]) * scale[1]
            if previous is not None and 0.005 < (k + 1) * dt:  # after the pulse
                worst = max(worst, abs((vel - previous) / dt - acc))
            previous = vel
        errors.append(worst)
    order = np.log2(errors[0] / errors[1]), np.log2(errors[1] / errors[2])
    assert min(order) > 0.7, (errors, order)


@pytest.mark.parametrize(
    "kwargs, match",
    [
        ({"obs": "sensors", "sensors": ("strain",)}, "unknown sensor"),
        ({"obs": "sensors", "sensors": ("acc:3:0.5",)}, "beam must be 1 or 2"),
        ({"obs": "sensors", "sensors": ("acc:1:1.0",)}, "span fraction"),
        ({"obs": "sensors", "sensors": ("disp:1:0",)}, "span fraction"),
        ({"obs_delay": -1}, "obs_delay"),
        ({"obs_delay": 1.5}, "obs_delay"),
        ({"n_modes": 2, "model_modes": 3}, "model_modes"),
        ({"zeta": 1.0}, "zeta"),
        ({"zeta": -0.1}, "zeta"),
        ({"obs_noise": 1e300}, "obs_noise"),
        ({"sensors": ("theta",)}, "obs='sensors'"),
        ({"bogus": 1}, "unknown settings"),
    ],
)
def test_bad_task_settings_are_refused_by_name(kwargs: dict, match: str) -> None:
    with pytest.raises(ValueError, match=match):
        two_beam_config(**kwargs)


def test_config_is_the_same_object_shape_on_single_vector_and_sb3_envs() -> None:
    from jointgym.envs.sb3 import make_sb3_vec_env

    kwargs = task_kwargs("jointgym/TwoBeamField-v0")
    single = gym.make("jointgym/TwoBeamField-v0").unwrapped.config
    vector = gym.make_vec("jointgym/TwoBeamField-v0", num_envs=2).config
    sb3 = make_sb3_vec_env("jointgym/TwoBeamField-v0", 2).config
    assert isinstance(single, JointEnvConfig) and single == vector == sb3 == two_beam_config(**kwargs)


def test_the_free_joint_scores_one_on_every_ratio_against_its_twin_and_a_law_below() -> None:
    from jointgym.agents.specs import parse_policy
    from jointgym.evaluation.rollout import RATIOS, rollout, with_twin_ratios
    from jointgym.evaluation.scenarios import parse_scenario

    kwargs = task_kwargs("jointgym/TwoBeamField-v0")
    scenarios = parse_scenario("random:4", seed=3)
    twin = rollout(parse_policy("zero"), scenarios, kwargs, seed=2)
    free = with_twin_ratios(rollout(parse_policy("zero"), scenarios, kwargs, seed=2), twin)
    law = with_twin_ratios(rollout(parse_policy("paper"), scenarios, kwargs, seed=2), twin)
    for ratio in RATIOS:
        np.testing.assert_allclose(free.metrics[ratio], 1.0, rtol=1e-12)
    assert np.all(law.metrics["rms_disp_ratio"] < 1.0)


@pytest.mark.parametrize("task", ["jointgym/TwoBeamSensors-v0", "jointgym/TwoBeamField-v0"])
def test_single_vector_and_sb3_envs_agree_bit_for_bit_on_the_tasks(task: str) -> None:
    from jointgym.envs.sb3 import make_sb3_vec_env

    single = gym.make(task).unwrapped
    vector = gym.make_vec(task, num_envs=1)
    sb3 = make_sb3_vec_env(task, 1, seed=9)
    seen = {
        "single": [single.reset(seed=9)[0]],
        "vector": [vector.reset(seed=9)[0][0]],
        "sb3": [sb3.reset()[0]],
    }
    rng = np.random.default_rng(0)
    for _ in range(60):
        action = rng.uniform(0.0, 200.0, (1,)).astype(np.float32)
        obs, reward, *_ = single.step(action)
        seen["single"].append(np.append(obs, reward))
        obs, reward, *_ = vector.step(action[None])
        seen["vector"].append(np.append(obs[0], reward[0]))
        obs, reward, *_ = sb3.step(action[None])
        seen["sb3"].append(np.append(obs[0], np.float64(reward[0])))
    for k in range(1, 61):
        assert np.array_equal(seen["single"][k][:-1], seen["vector"][k][:-1])
        assert seen["single"][k][-1] == seen["vector"][k][-1]
        assert np.array_equal(seen["single"][k][:-1], seen["sb3"][k][:-1])
        assert np.float32(seen["single"][k][-1]) == seen["sb3"][k][-1]


def test_reading_scales_are_the_peaks_of_the_free_and_the_locked_response() -> None:
    """Brute force: the free and the locked (Eq. 31) responses to the paper's pulse, at the control
    period, with each reading computed from its physics (the locked accelerometer carries the
    holding moment's direct term), against the env's scales."""
    from scipy.linalg import expm

    from jointgym.dynamics.fixed_step import flow

    env = TwoBeamEnv(**task_kwargs("jointgym/TwoBeamSensors-v0"))
    batch = env.batch
    free = batch.plant.base_system
    G = batch.plant.force_vector(np.array([1]), np.array([0.25]))
    x_start = flow(free.A, np.array([0.01]), None, 25.0 * G)[0]
    holding = -(free.D2 @ free.A) / free.slip_gain
    n = batch.model.n
    def velocity(beam: int, fraction: float) -> np.ndarray:
        return np.concatenate([np.zeros(2 * n), batch.model.structure.point_row(beam - 1, fraction)])

    peaks = np.zeros(5)
    for locked in (False, True):
        A = free.A + np.outer(free.B, holding) if locked else free.A
        step, x = expm(A * 1e-3), x_start.copy()
        for _ in range(1000):
            moment = holding @ x
            acc1 = velocity(1, 0.25) @ (A @ x)
            acc2 = velocity(2, 0.75) @ (A @ x)
            values = [free.D1 @ x, free.D2 @ x, moment, acc1, acc2]
            peaks = np.maximum(peaks, np.abs(values))
            x = step @ x
    np.testing.assert_allclose(batch.readings.scale, peaks, rtol=1e-9)


def test_delay_restarts_at_rest_for_the_environments_a_partial_reset_restarts() -> None:
    """With ``obs_delay = 2``, resetting only environment 0 gives it two periods of readings at
    rest and then its new episode's readings two periods late, while environment 1 keeps reading
    its own episode two periods late, unbroken (compared with the same envs on time)."""
    kwargs = {**task_kwargs("jointgym/TwoBeamSensors-v0"), "obs_noise": 0.0}
    late = TwoBeamVectorEnv(num_envs=2, **{**kwargs, "obs_delay": 2})
    now = TwoBeamVectorEnv(num_envs=2, **kwargs)
    seen: dict[int, list[np.ndarray]] = {2: [], 0: []}
    for delay, env in ((2, late), (0, now)):
        obs, _ = env.reset(seed=8)
        seen[delay].append(obs)
        for k in range(14):
            if k == 6:
                obs, _ = env.reset(options={"reset_mask": np.array([True, False]),
                                            "pulse": {"beam": 2, "x": 0.6, "amp": 30.0, "dur": 0.004}})
            else:
                obs, *_ = env.step(np.full((2, 1), 15.0 * (k % 3), dtype=np.float32))
            seen[delay].append(obs)
    late_obs, now_obs = np.array(seen[2]), np.array(seen[0])
    reset_at = 7  # the observation the partial reset returned
    assert np.abs(now_obs[reset_at + 1:-2, 0]).min(axis=1).max() > 0  # the new episode is read
    np.testing.assert_array_equal(late_obs[reset_at:reset_at + 2, 0], 0.0)  # at rest
    np.testing.assert_array_equal(late_obs[reset_at + 2:, 0], now_obs[reset_at:-2, 0])
    # environment 1, never reset after the start: the reset is not a period for it (it returns
    # its last reading again), and over its periods it reads two late throughout, across the reset
    for obs in (late_obs, now_obs):
        np.testing.assert_array_equal(obs[reset_at, 1], obs[reset_at - 1, 1])
    periods = [k for k in range(len(late_obs)) if k != reset_at]
    late_1, now_1 = late_obs[periods, 1], now_obs[periods, 1]
    np.testing.assert_array_equal(late_1[2:], now_1[:-2])
    np.testing.assert_array_equal(late_1[:2], 0.0)
    assert np.abs(now_1).max() > 0


@pytest.mark.parametrize("name", ["BeamChain-v0", "jointgym:jointgym/BeamChainField-v0", "TwoBeamField-v0"])
def test_a_task_env_is_built_from_its_registered_id_only(name: str) -> None:
    """``make_env`` of a bare or prefixed name would pick the two-beam env: it is refused with the id;
    ``task_id`` gives the id, and that builds the task's own structure."""
    from jointgym.envs.task_env import make_env, task_config
    from jointgym.envs.tasks import task_id, task_settings

    with pytest.raises(ValueError, match=f"got {name!r} \\(the registered id is {task_id(name)!r}\\)"):
        make_env(1, {}, name)
    for settings in ({}, task_settings(None, task_id(name))):  # its own settings on top change nothing
        env = make_env(1, settings, task_id(name))
        assert (env.batch.config.n_spans == 4) == ("Chain" in name)
        assert env.batch.config == task_config(None, task_id(name)) == task_config(settings, task_id(name))
        env.close()


def test_every_task_is_scored_on_its_own_settings_given_by_its_id_alone() -> None:
    """``rollout(..., task=id)`` runs the task's plant, one joint or several: a one-joint id alone
    is the task, not ``TwoBeam-v0``; ``env_kwargs`` change it and ``None`` restores a default."""
    from jointgym.agents.specs import parse_policy
    from jointgym.envs.task_env import task_config
    from jointgym.evaluation.rollout import rollout
    from jointgym.evaluation.scenarios import parse_scenario

    scenarios = parse_scenario("random:3", 5)
    J = {name: rollout(parse_policy("paper"), scenarios, settings, task=task, only_J=True).metrics["J"]
         for name, settings, task in (("id", None, "jointgym/TwoBeamField-v0"),
                                      ("whole", task_kwargs("TwoBeamField-v0"), "jointgym/TwoBeamField-v0"),
                                      ("settings", task_kwargs("TwoBeamField-v0"), None),
                                      ("no lag", {"actuator_tau": 0.0}, "jointgym/TwoBeamField-v0"),
                                      ("paper", None, None))}
    assert np.array_equal(J["id"], J["whole"]) and np.array_equal(J["id"], J["settings"])
    assert not np.allclose(J["id"], J["paper"]) and not np.allclose(J["id"], J["no lag"])
    config = task_config({"mu_range": None, "sensors": None, "obs": "full"}, "jointgym/TwoBeamField-v0")
    assert config.mu_range is None and config.obs == "full" and config.params.n_modes == 5
