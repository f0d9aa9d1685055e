"""Per-step PPO on a several-joint task through ``jointgym train``: the action is one entry per
active joint whose zero is the tuned collocated K-law, the teacher's forces are the map's, a saved
run reloads and scores its recorded validation J, and ``jointgym evaluate`` scores it."""

from __future__ import annotations

import copy
import json
from pathlib import Path

import gymnasium as gym
import numpy as np
import pytest
import torch
import yaml

from jointgym.agents.actions import action_map_for
from jointgym.cli import main
from jointgym.training.entries import CONFIGS_DIR
from jointgym.training.ppo.config import SHIPPED_PER_STEP_CONFIG, parse_config
from jointgym.training.ppo.teacher import torch_newtons

TASK = "jointgym/BeamChainField-v0"
ACTION = {"kind": "reading-residual", "res_base": 8.0, "res_gain": 1500.0, "repeat": 4}


@pytest.fixture(scope="module")
def env():
    vector = gym.make_vec(TASK, num_envs=6, vectorization_mode="vector_entry_point")
    vector.reset(seed=3)
    for _ in range(20):
        vector.step(np.full((6, 3), 50.0, np.float32))
    yield vector
    vector.close()


def test_a_zero_action_is_the_tuned_k_law_at_every_joint(env) -> None:
    from jointgym.agents.specs import parse_policy

    action_map = action_map_for(env, ACTION)
    assert action_map.action_size == 3 and action_map.action_space.shape == (3,)
    readings = env.batch.current_observation()
    k_law = parse_policy("k-law:K2=1500", TASK)
    k_law.bind(env)
    expected, _ = k_law.predict(readings)
    forces = action_map.to_newtons(np.zeros((6, 3)), readings)
    assert forces.shape == (6, 3) and (forces > 0).any()
    np.testing.assert_allclose(forces, expected, rtol=1e-6)
    # each entry scales its own joint's force only, by 8^a
    tilted = action_map.to_newtons(np.array([[1.0, 0.0, -1.0]] * 6), readings)
    np.testing.assert_allclose(tilted, np.clip(forces * [8.0, 1.0, 1 / 8.0], 0, action_map.N_max), rtol=1e-12)


def test_the_teachers_forces_are_the_maps_on_several_joints(env) -> None:
    action_map = action_map_for(env, ACTION)
    rng = np.random.default_rng(1)
    actions = rng.uniform(-1.2, 1.2, size=(40, 3))
    readings = rng.normal(size=(40, 4, env.single_observation_space.shape[0])) * 5
    expected = np.stack([action_map.to_newtons(actions, readings[:, k]) for k in range(4)], axis=1)
    got = torch_newtons(action_map, torch.as_tensor(actions), torch.as_tensor(readings)).numpy()
    np.testing.assert_allclose(got, expected, rtol=1e-12, atol=1e-9)


def test_the_asymmetric_critic_is_refused_on_several_joints() -> None:
    from jointgym.training.entries import ConfigError

    entry = copy.deepcopy(yaml.safe_load(SHIPPED_PER_STEP_CONFIG.read_text())[TASK])
    entry["policy"] = "jointgym.agents.networks.AsymmetricCriticPolicy"
    with pytest.raises(ConfigError, match="policy.*several-joint tasks the policy is MlpPolicy"):
        parse_config({TASK: entry})


def test_a_one_joint_action_on_several_joints_is_refused(env) -> None:
    with pytest.raises(ValueError, match="several joints.*reading-residual"):
        action_map_for(env, {"kind": "reading-gain"})


@pytest.mark.parametrize("name", ["per-step.yml", "per-step-teacher.yml"])
@pytest.mark.parametrize("task", [TASK, "jointgym/BeamChain-v0"])
def test_the_shipped_configs_train_the_chain_tasks(name: str, task: str) -> None:
    config = parse_config(yaml.safe_load((CONFIGS_DIR / name).read_text()), task)
    assert config.action["kind"] == "reading-residual" and config.env_kwargs["reward"] == "difference"
    assert (config.teacher is not None) == (name == "per-step-teacher.yml")


@pytest.fixture(scope="module")
def chain_run(tmp_path_factory) -> Path:
    root = tmp_path_factory.mktemp("chain_per_step")
    entry = copy.deepcopy(yaml.safe_load(SHIPPED_PER_STEP_CONFIG.read_text())[TASK])
    entry.update({"n_timesteps": 2000, "n_envs": 8, "batch_size": 1000})
    (root / "config.yml").write_text(yaml.safe_dump({TASK: entry}))
    code = main(["train", "--config", str(root / "config.yml"), "--env", TASK, "--out", str(root / "run"),
                 "--seed", "2", "--eval-freq", "1000", "--no-progress"])
    assert code == 0
    return root / "run"


def test_a_saved_chain_policy_scores_its_recorded_validation_J(chain_run: Path) -> None:
    from jointgym.agents.specs import parse_policy
    from jointgym.training.records import validation_set

    meta = json.loads((chain_run / "policy.json").read_text())
    assert meta["env_id"] == TASK and meta["network"]["action_size"] == 3
    assert meta["validation_set"] == "16 episodes of reset(seed=7)"
    validation = validation_set(TASK)
    J = validation.J(parse_policy(f"per-step:{chain_run}", TASK), {}).mean()
    assert J == pytest.approx(meta["final_validation_J"], rel=1e-12)
    assert meta["paper_validation_J"] == pytest.approx(validation.paper_J({}), rel=1e-12)


def test_evaluate_scores_a_chain_per_step_run(chain_run: Path, tmp_path: Path, capsys) -> None:
    code = main(["evaluate", "--task", TASK, "--episodes", "4", "--policy", f"per-step:{chain_run}",
                 "--policy", "k-law", "--out", str(tmp_path / "out")])
    assert code == 0
    summary = json.loads((tmp_path / "out" / "summary.json").read_text())
    J = summary[f"per-step:{chain_run}"]["J_mean"]
    assert np.isfinite(J) and J > 0
