"""Reading-only learned policies: memory features, the reading residual, the asymmetric critic,
training and evaluation agreeing, and the shipped task policies."""

from __future__ import annotations

import json
from pathlib import Path

import gymnasium as gym
import numpy as np
import pytest
import torch
import yaml
from hypothesis import given, settings
from hypothesis import strategies as st

from jointgym.agents.actions import READING_KINDS, action_map_for
from jointgym.agents.gain import K_REF, is_gain_file, slip_rate_row, slip_rate_rows
from jointgym.agents.learned import PER_STEP_DIR, POLICIES_DIR, PPO_DIR, shipped_policy_dir, task_policy_spec
from jointgym.agents.memory import ObservationMemory
from jointgym.agents.networks import ASYMMETRIC_NAME, build_network
from jointgym.agents.observer import KalmanObserver
from jointgym.agents.specs import parse_policy
from jointgym.agents.trained import TrainedPolicy, load_policy
from jointgym.cli import main
from jointgym.envs.task_env import make_env
from jointgym.envs.tasks import CHAIN_TASK_IDS, TASK_IDS, task_kwargs, task_name
from jointgym.evaluation.rollout import rollout
from jointgym.evaluation.scenarios import parse_scenario

FIELD = "jointgym/TwoBeamField-v0"
SENSORS = "jointgym/TwoBeamSensors-v0"


@settings(max_examples=40, deadline=None)
@given(st.integers(1, 6), st.integers(1, 4), st.floats(1e-3, 1e3), st.integers(0, 2**31 - 1))
def test_memory_features_do_not_depend_on_the_amplitude(frames, steps, scale, seed):
    """Scaling every reading by c leaves the stacked direction as it is and shifts log |S| by log c."""
    rng = np.random.default_rng(seed)
    readings = rng.normal(size=(steps, 3, 5))
    plain, scaled = ObservationMemory(frames, 5), ObservationMemory(frames, 5)
    for k, y in enumerate(readings):
        start = np.full(3, k == 0)
        a, b = plain.push(y, start), scaled.push(scale * y, start)
    np.testing.assert_allclose(b[:, :-1], a[:, :-1], atol=1e-6)
    np.testing.assert_allclose(b[:, -1] - a[:, -1], np.log(scale), atol=1e-5)
    flat = readings[::-1][:frames].transpose(1, 0, 2).reshape(3, -1)
    np.testing.assert_allclose(np.exp(a[:, -1]), np.linalg.norm(flat, axis=1), rtol=1e-5)


def test_memory_forgets_at_episode_start_and_peek_leaves_it():
    memory = ObservationMemory(3, 2)
    memory.push(np.ones((2, 2)))
    peeked = memory.peek(np.full((1, 2), 5.0), np.array([1]))
    again = memory.push(np.full((2, 2), 5.0), np.array([True, False]))
    np.testing.assert_array_equal(peeked[0], again[1])
    fresh = ObservationMemory(3, 2).push(np.full((1, 2), 5.0))
    np.testing.assert_array_equal(again[0], fresh[0])  # env 0 started over: its past is gone


@pytest.mark.parametrize("task", [SENSORS, FIELD])
def test_reading_residual_at_zero_is_the_paper_law_on_the_readings(task):
    """a = 0 gives the force the paper's law computes from the same (noisy, late) readings."""
    env = gym.make_vec(task, num_envs=6)
    obs, _ = env.reset(seed=3)
    paper = parse_policy("paper")
    paper.bind(env.unwrapped)
    action_map = action_map_for(env.unwrapped, {"kind": "reading-residual", "res_base": 16.0})
    assert action_map.reads_observation and "reading-residual" in READING_KINDS
    for _ in range(30):
        obs, *_ = env.step(paper.predict(obs)[0])
    expected = paper.predict(obs)[0][:, 0]
    np.testing.assert_allclose(action_map.to_newtons(np.zeros(6), obs), expected, rtol=1e-6)
    high = action_map.to_newtons(np.ones(6), obs)
    np.testing.assert_allclose(high, np.minimum(16 * expected, 500), rtol=1e-6)


def test_reading_residual_refuses_a_task_without_theta_dot():
    env = gym.make_vec("jointgym/TwoBeam-v0", num_envs=1, obs="normalized")
    with pytest.raises(ValueError, match="theta_dot"):
        action_map_for(env.unwrapped, {"kind": "reading-residual"})


@pytest.mark.parametrize("settings", [{}, {"n_modes": 3, "model_modes": 2}])
def test_on_the_modal_state_the_rate_reading_is_the_joint_rate(settings):
    """``obs="full"`` is the plant's state over its scales: the row reads ``theta_dot = D2 x`` (to
    float32), also where the nominal model has fewer modes than the plant."""
    from jointgym.agents.actions import theta_dot_row

    env = gym.make_vec("jointgym/TwoBeam-v0", num_envs=1, **settings)
    obs, _ = env.reset(seed=0)
    for _ in range(100):
        obs, *_ = env.step(np.zeros((1, 1), dtype=np.float32))
    base = env.unwrapped
    exact = base.state @ base.system.D2
    assert np.abs(exact).max() > 1e-3  # the pulse has set the joint moving
    np.testing.assert_allclose(obs.astype(float) @ theta_dot_row(base), exact, rtol=1e-5)


def test_asymmetric_actor_ignores_the_privileged_inputs_and_the_critic_reads_them():
    space = gym.spaces.Box(-np.inf, np.inf, (9,), np.float32)
    net = build_network(ASYMMETRIC_NAME, space, gym.spaces.Box(-1, 1, (1,), np.float32),
                        {"privileged": 3, "net_arch": {"pi": [8], "vf": [8]}})
    torch.manual_seed(0)
    obs = torch.randn(5, 9)
    other = obs.clone()
    other[:, -3:] = torch.randn(5, 3)
    with torch.no_grad():
        np.testing.assert_array_equal(net._predict(obs, True).numpy(), net._predict(other, True).numpy())
        assert not torch.allclose(net.predict_values(obs), net.predict_values(other))
        # the critic is energy-scaled: V = exp(obs[-1]) MLP(obs)
        shifted = obs.clone()
        shifted[:, -1] += 1.0
        np.testing.assert_allclose(net.predict_values(shifted[:, :]).numpy() / np.e,
                                   _unscaled(net, shifted).numpy() * np.exp(obs[:, -1:].numpy()), rtol=1e-5)


def _unscaled(net, obs):
    from stable_baselines3.common.policies import ActorCriticPolicy

    return ActorCriticPolicy.predict_values(net, obs)


TINY_FIELD = {
    FIELD: {
        "n_timesteps": 512, "policy": ASYMMETRIC_NAME, "n_envs": 4, "frame_stack": 4,
        "env_kwargs": {"T": 0.1},
        "env_wrapper": [{"jointgym.training.ppo.action_wrappers.ActionParametrization":
                         {"kind": "reading-residual", "res_base": 16}}],
        "vec_env_wrapper": [{"jointgym.training.ppo.action_wrappers.VecRewardScale": {"scale": 100}}],
        "policy_kwargs": "dict(net_arch=dict(pi=[8], vf=[8]))", "n_steps": 64, "batch_size": 128,
        "n_epochs": 1, "gamma": 1.0, "gae_lambda": 1.0,
    }
}


@pytest.fixture(scope="module")
def field_run(tmp_path_factory) -> Path:
    root = tmp_path_factory.mktemp("field_run")
    (root / "tiny.yml").write_text(yaml.safe_dump(TINY_FIELD))
    assert main(["train", "--config", str(root / "tiny.yml"), "--out", str(root / "run"),
                 "--eval-freq", "256", "--no-progress"]) == 0
    return root / "run"


def test_training_and_the_evaluator_see_the_same_policy(field_run):
    """The validation J training recorded for its best checkpoint is what the evaluator measures
    for that folder: the memory and the zeroed privileged inputs are built the same way."""
    meta = json.loads((field_run / "best" / "policy.json").read_text())
    assert meta["memory"]["frames"] == 4 and meta["memory"]["privileged"] > 0
    policy = TrainedPolicy.load(field_run / "best")
    scenarios = parse_scenario("random:16", 7)
    J = rollout(policy, scenarios, {**meta["env_kwargs"]}).metrics["J"].mean()
    assert J == pytest.approx(meta["validation_J"], rel=1e-9)


def test_a_description_whose_memory_disagrees_with_its_network_is_refused(field_run, tmp_path):
    import shutil

    folder = tmp_path / "bad"
    shutil.copytree(field_run, folder, ignore=shutil.ignore_patterns("checkpoints", "best", "tb"))
    meta = json.loads((folder / "policy.json").read_text())
    meta["memory"]["privileged"] += 1
    (folder / "policy.json").write_text(json.dumps(meta))
    with pytest.raises(ValueError, match="memory.privileged"):
        TrainedPolicy.load(folder)


def test_cma_es_ppo_and_per_step_on_a_task_name_that_tasks_folders():
    assert task_policy_spec("paper", FIELD) == "paper"
    for task in (*TASK_IDS, *CHAIN_TASK_IDS):
        for kind, root in (("cma-es", POLICIES_DIR), ("ppo", PPO_DIR), ("per-step", PER_STEP_DIR)):
            folder = root / task_name(task)
            if (folder / "policy.json").is_file():
                assert task_policy_spec(kind, task) == f"{kind}:{folder}"
                assert shipped_policy_dir(task, kind) == folder
            else:
                with pytest.raises(ValueError, match=f"no {kind} policy is shipped for {task}"):
                    task_policy_spec(kind, task)


def _one_joint(path: Path) -> bool:
    return f"jointgym/{path.parent.name}" in TASK_IDS


SHIPPED = sorted([*POLICIES_DIR.glob("*-v0/policy.json"), *PPO_DIR.glob("*-v0/policy.json")])
SHIPPED_TASK_POLICIES = [path for path in SHIPPED if _one_joint(path)]
SHIPPED_CHAIN_POLICIES = [path for path in SHIPPED if not _one_joint(path)]


def test_a_learned_policy_is_shipped_for_every_task():
    shipped = {p.parent.name for p in POLICIES_DIR.glob("*-v0/policy.json")}
    assert shipped == {task_name(t) for t in (*TASK_IDS, *CHAIN_TASK_IDS)}
    assert {p.parent.name for p in SHIPPED_CHAIN_POLICIES} == {task_name(t) for t in CHAIN_TASK_IDS}


@pytest.mark.parametrize("path", SHIPPED_CHAIN_POLICIES,
                         ids=lambda p: f"{p.parent.parent.name}/{p.parent.name}")
def test_shipped_chain_policies_are_the_gain_law_of_their_weights(path):
    """A shipped chain gain's forces are ``clip(G_j (w_j . z) sgn(u_j . z), 0, N_max)`` of its
    file's weights on the stacked observations, recomputed here over 40 steps, and nothing else
    (no model, no control gain); its file records how it was trained."""
    meta = json.loads(path.read_text())
    assert meta["law"] == "chain-gain" and meta["env_id"] == f"jointgym/{path.parent.name}"
    policy = load_policy(path.parent)
    env = gym.make_vec(meta["env_id"], num_envs=3, vectorization_mode="vector_entry_point")
    policy.bind(env)
    batch = env.unwrapped.batch if hasattr(env, "unwrapped") else env.batch
    weights, frames = np.array(meta["weights"]), meta["frames"]
    gain = meta["K2"] * batch.model.params.r * np.linalg.norm(slip_rate_rows(env)[0], axis=1)
    observation, _ = env.reset(seed=4)
    state, stacked, forces = None, np.zeros((3, weights.shape[2])), []
    for step in range(40):
        action, state = policy.predict(observation, state, np.full(3, step == 0))
        stacked = np.concatenate((observation, stacked[:, : (frames - 1) * observation.shape[1]]), axis=1)
        ask = np.einsum("ajn,en->eaj", weights, stacked)
        expected = np.clip(gain * ask[..., 0] * np.sign(ask[..., 1]), 0.0, batch.N_max)
        np.testing.assert_allclose(action, expected, rtol=1e-5, atol=1e-6)
        forces.append(action)
        observation, *_ = env.step(action)
    env.close()
    assert np.ptp(forces) > 0
    for key in ("config", "seed", "timesteps", "wall_time_s", "validation_J", "K2", "frames"):
        assert key in meta, key


@pytest.mark.parametrize("path", SHIPPED_TASK_POLICIES,
                         ids=lambda p: f"{p.parent.parent.name}/{p.parent.name}")
def test_shipped_task_policies_learn_without_lqr_or_lqg(path):
    """No shipped learned policy's action contains a clipped-LQR or clipped-LQG term (a PPO
    action kind naming either is refused; a CMA-ES gain policy's force is its weights' law on its
    memory, which with an observer holds a Kalman filter's estimate but no control gain), and each
    description records its config, seed, timesteps, wall time and validation J."""
    meta = json.loads(path.read_text())
    if is_gain_file(meta):
        # its action is the gain law of its weights on its memory and nothing else, recomputed
        # here over 40 steps of an episode: the stacked readings and, with an observer, a Kalman
        # filter's estimate (a filter, no control gain) run beside it on the same commands
        policy = load_policy(path.parent)
        env = make_env(3, task_kwargs(meta["env_id"]))
        policy.bind(env)
        row, _ = slip_rate_row(env)
        observer = None
        if meta.get("observer") is not None:
            observer = KalmanObserver(compensate_delay=True)
            observer.bind(env)
        observation, _ = env.reset(seed=4)
        state, filtered, forces = None, None, []
        for step in range(40):
            action, state = policy.predict(observation, state, np.full(3, step == 0))
            memory = (state if observer is None else state[0]).reshape(3, -1)
            if observer is not None:
                filtered = observer.update(observation, filtered)
                features = observer.ahead(filtered)[0] / np.array(meta["observer"]["scale"])
                memory = np.concatenate((memory, features), axis=1)
            w = np.array(meta["weights"])
            moment, rate = memory @ w[: len(w) // 2], memory @ w[len(w) // 2:]
            G = K_REF * env.system.r * np.linalg.norm(row)
            expected = np.clip(G * moment * np.sign(rate), 0.0, env.N_max)
            np.testing.assert_allclose(action[:, 0], expected, rtol=1e-6, atol=1e-9)
            if observer is not None:
                filtered = observer.sent(filtered, action[:, 0].astype(float))
            forces.append(action[:, 0])
            observation, *_ = env.step(action)
        env.close()
        assert np.ptp(forces) > 0  # the law acted
        assert "action" not in meta
    else:
        kind = meta["action"]["kind"]
        assert "lqr" not in kind.lower() and "lqg" not in kind.lower(), kind
        assert not meta["action"].get("lqr_shaping", 0.0)
    for key in ("config", "seed", "timesteps", "wall_time_s", "validation_J"):
        assert key in meta, key
    assert meta["env_id"] == f"jointgym/{path.parent.name}"
    load_policy(path.parent)  # loads as data


@pytest.mark.parametrize(("task", "trainer", "root"), [
    *((task, "cma-es", POLICIES_DIR) for task in (*TASK_IDS, *CHAIN_TASK_IDS)),
    *((task, "ppo", PPO_DIR) for task in (*TASK_IDS, *CHAIN_TASK_IDS))])
def test_the_shipped_learned_policy_is_the_seed_best_on_validation(task, trainer, root):
    """Of the five seeds kept in docs/results/training/<trainer>/<task>/, the one shipped is the seed with
    the lowest validation J (never chosen on the standard suite)."""
    from jointgym.training.seeds import best_seed

    results = Path(__file__).resolve().parents[2] / "docs" / "results"
    seeds = results / "training" / trainer / task_name(task)
    summary = json.loads((seeds / "seeds.json").read_text())
    assert len(summary["seeds"]) == 5 and summary["algo"] == trainer
    shipped = json.loads((root / task_name(task) / "policy.json").read_text())
    chosen = json.loads((seeds / f"seed_{best_seed(summary)}" / "policy.json").read_text())
    assert shipped == chosen
    assert shipped["validation_J"] == min(run["best_validation_J"] for run in summary["runs"].values())


def test_privileged_features_hold_the_true_energy_mu_and_time():
    from jointgym.envs import make_sb3_vec_env
    from jointgym.training.ppo.memory_wrappers import privileged_features, privileged_size

    base = make_sb3_vec_env(FIELD, 3, seed=2)
    base.reset()
    for _ in range(40):
        base.step(np.full((3, 1), 20.0, np.float32))
    features = privileged_features(base)
    info = base.last_info
    assert features.shape == (3, privileged_size(base))
    np.testing.assert_allclose(np.exp(features[:, -1]), info["energy"] / info["energy_ref"], rtol=1e-9)
    np.testing.assert_allclose(features[:, -2], 40 * base.dt / base.T)
    np.testing.assert_allclose(features[:, -3], 10 * (info["mu"] - 0.5))
    assert np.all((0.35 <= info["mu"]) & (info["mu"] <= 0.65))
