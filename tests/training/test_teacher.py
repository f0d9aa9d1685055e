"""The teacher at training time (DAgger from the task's gain policy before PPO): its forces are the
action map's, it moves a per-step policy from the K-law to near the teacher on a small problem,
the same seed gives the same rounds, a bad option is one line, and the teacher's observer
follows the force another controller applied."""

from __future__ import annotations

import copy
import json
from pathlib import Path

import numpy as np
import pytest
import torch
import yaml

from jointgym.agents.actions import action_map_for
from jointgym.training.entries import ConfigError
from jointgym.training.ppo.config import SHIPPED_PER_STEP_CONFIG, parse_config
from jointgym.training.ppo.teacher import TEACHER_NAME, torch_newtons
from jointgym.training.ppo.train import train

TASK = "jointgym/TwoBeamSensors-v0"
SMALL = {"n_timesteps": 4000, "n_envs": 16, "n_steps": 250, "batch_size": 4000, "n_epochs": 1}


def entry(**teacher) -> dict:
    item = copy.deepcopy(yaml.safe_load(SHIPPED_PER_STEP_CONFIG.read_text())[TASK])
    item.update(SMALL)
    item["env_kwargs"] = {"reward": "difference"}
    item["callback"] = [{TEACHER_NAME: {"iterations": 4, "epochs": 20, **teacher}}]
    return item


@pytest.mark.parametrize("kind", ["reading-gain", "reading-residual"])
def test_the_fitted_forces_are_the_action_maps(kind: str) -> None:
    import gymnasium as gym

    env = gym.make_vec(TASK, num_envs=1, vectorization_mode="vector_entry_point")
    action_map = action_map_for(env, {"kind": kind, "res_base": 8.0, "res_gain": 2000.0})
    rng = np.random.default_rng(0)
    q = len(action_map.theta_dot_row)
    actions = rng.uniform(-1.3, 1.3, size=(50, action_map.action_size))
    readings = rng.normal(size=(50, 3, q))
    expected = np.stack([action_map.to_newtons(actions, readings[:, k]) for k in range(3)], axis=1)
    got = torch_newtons(action_map, torch.as_tensor(actions), torch.as_tensor(readings)).numpy()
    np.testing.assert_allclose(got, expected, rtol=1e-12, atol=1e-9)
    # the clip is exercised: forces at N_max, between, and (with the linear term) at zero
    assert (expected == action_map.N_max).any() and (expected < action_map.N_max).any()
    assert (expected == 0).any() == (kind == "reading-gain")


def validation_J(spec: str) -> float:
    from jointgym.agents.specs import parse_policy
    from jointgym.envs.tasks import task_kwargs
    from jointgym.evaluation.rollout import rollout
    from jointgym.evaluation.scenarios import parse_scenario
    from jointgym.training.records import VALIDATION_SEED, VALIDATION_SPEC

    scenarios = parse_scenario(VALIDATION_SPEC, VALIDATION_SEED)
    return float(rollout(parse_policy(spec), scenarios, task_kwargs(TASK)).metrics["J"].mean())


@pytest.fixture(scope="module")
def taught(tmp_path_factory) -> tuple[Path, Path]:
    root = tmp_path_factory.mktemp("teacher")
    runs = []
    for name in ("a", "b"):
        train(parse_config({TASK: entry()}), root / name, seed=3, eval_freq=10**9, progress_bar=False)
        runs.append(root / name)
    return runs[0], runs[1]


def test_the_teacher_brings_the_policy_from_the_k_law_toward_it(taught: tuple[Path, Path]) -> None:
    from jointgym.agents.learned import task_policy_spec

    run, _ = taught
    rounds = json.loads((run / "policy.json").read_text())["teacher"]["rounds"]
    assert [r["iteration"] for r in rounds] == [0, 1, 2, 3]
    k_law, teacher = validation_J("k-law:K2=2000"), validation_J(task_policy_spec("cma-es", TASK))
    student = rounds[-1]["validation_J"]
    assert teacher < k_law
    # the student has covered most of the way from its start (the K-law) to the teacher
    assert student < k_law - 0.5 * (k_law - teacher), (k_law, student, teacher)
    first_row = np.loadtxt(run / "eval.csv", delimiter=",", skiprows=1, ndmin=2)[0]
    # PPO starts there: the first validation, before its first update, scores the student
    assert first_row[0] == SMALL["n_envs"] and first_row[1] == pytest.approx(student, rel=1e-5)


def test_the_same_seed_gives_the_same_teaching(taught: tuple[Path, Path]) -> None:
    a, b = (json.loads((run / "policy.json").read_text())["teacher"]["rounds"] for run in taught)
    assert a == b
    assert (taught[0] / "weights.pt").read_bytes() == (taught[1] / "weights.pt").read_bytes()


def test_an_epoch_draws_at_most_epoch_decisions(taught: tuple[Path, Path], tmp_path: Path) -> None:
    """``epoch_decisions`` at or above the rounds' data is the full pass (the same weights as the
    default); below it, each epoch fits on a random draw of that many decisions (other weights)."""
    runs = {}
    for size in (10**6, 300):
        runs[size] = tmp_path / str(size)
        train(parse_config({TASK: entry(epoch_decisions=size)}), runs[size], seed=3, eval_freq=10**9,
              progress_bar=False)
    full = (taught[0] / "weights.pt").read_bytes()
    assert (runs[10**6] / "weights.pt").read_bytes() == full
    assert (runs[300] / "weights.pt").read_bytes() != full


@pytest.mark.parametrize(("options", "names"), [
    ({"iterations": 0}, "iterations"),
    ({"epochs": 10**6}, "epochs"),
    ({"learning_rate": -1.0}, "learning_rate"),
    ({"rounds": 3}, "rounds"),
    ({"policy": ""}, "policy"),
    ({"policy": "learned"}, "policy': a bare 'learned'"),
    ({"critic_warmup": -5}, "critic_warmup"),
    ({"critic_warmup": 2.5}, "critic_warmup"),
    ({"epoch_decisions": -1}, "epoch_decisions"),
])
def test_a_bad_teacher_option_is_one_line_naming_it(options: dict, names: str) -> None:
    with pytest.raises(ConfigError, match=f"callback.*{names}"):
        parse_config({TASK: entry(**options)})


@pytest.mark.parametrize("task", ["jointgym/TwoBeam-v0", TASK, "jointgym/TwoBeamField-v0"])
def test_the_shipped_teacher_config_parses(task: str) -> None:
    from jointgym.agents.learned import task_policy_spec
    from jointgym.agents.specs import parse_policy
    from jointgym.training.entries import CONFIGS_DIR

    config = parse_config(yaml.safe_load((CONFIGS_DIR / "per-step-teacher.yml").read_text()), task)
    assert config.teacher is not None
    spec = config.teacher["policy"]  # a policy spec of the task (on Field the oracle, its R given)
    assert parse_policy(task_policy_spec(spec, task), task) is not None
    assert spec.split(":")[0] in ("cma-es", "ppo", "clipped-lqr")
    assert config.env_kwargs["reward"] == "difference" and config.action["kind"] == "reading-gain"


def test_a_teacher_needs_an_action_it_can_fit() -> None:
    item = entry()
    item["env_wrapper"] = [{"jointgym.training.ppo.action_wrappers.ActionParametrization": {"kind": "force"}}]
    with pytest.raises(ConfigError, match="callback.*reading-gain"):
        parse_config({TASK: item})


def test_a_teacher_that_does_not_act_on_the_task_writes_nothing(tmp_path: Path) -> None:
    config = parse_config({TASK: entry(policy="per-step:/nonexistent")})
    with pytest.raises(ConfigError, match="callback"):
        train(config, tmp_path / "run", seed=0, progress_bar=False)
    assert not (tmp_path / "run").exists()


def _queue(state):
    """The command queue of a teacher's memory: the filter's, or the gain policy's (stack, filter)."""
    return (state[1] if isinstance(state, tuple) else state)["commands"]


@pytest.mark.parametrize(("task", "spec"), [("jointgym/TwoBeamField-v0", "cma-es"),
                                             ("jointgym/BeamChainField-v0", "clipped-lqg")])
def test_a_teachers_observer_follows_the_force_applied(task: str, spec: str) -> None:
    """A teacher with a command queue (Field's gain policy, the chain's clipped-LQG): told the
    force it commanded, its memory is what ``predict`` left; told another, only the last command
    of its queue differs."""
    import gymnasium as gym

    from jointgym.agents.learned import task_policy_spec
    from jointgym.agents.specs import parse_policy

    env = gym.make_vec(task, num_envs=3, vectorization_mode="vector_entry_point")
    policy = parse_policy(task_policy_spec(spec, task), task)
    policy.bind(env)
    obs, _ = env.reset(seed=0)
    state = None
    for step in range(5):
        force, state = policy.predict(obs, state, np.full(3, step == 0))
        obs, *_ = env.step(force)
    applied = force.reshape(3, -1).squeeze(1) if force.shape[1] == 1 else force
    # (predict's own record keeps the force before its float32 cast)
    np.testing.assert_allclose(_queue(policy.commanded(state, applied)), _queue(state), rtol=1e-6)
    other = _queue(policy.commanded(state, applied + 1.0))
    np.testing.assert_array_equal(other[:, :-1], _queue(state)[:, :-1])
    np.testing.assert_allclose(other[:, -1].reshape(applied.shape), applied + 1.0, rtol=1e-6)
    assert not np.allclose(other[:, -1], _queue(state)[:, -1])  # the replacement is seen


def test_the_critics_warmup_holds_ppos_taught_actor(tmp_path: Path) -> None:
    """With ``critic_warmup`` of one rollout, PPO's first update moves only its value branch: the
    validation after it (at the end of the second rollout, before the second update) is the
    student's to the digit; the second update, the actor free, moves it."""
    rollout = SMALL["n_steps"] * SMALL["n_envs"]
    item = entry(critic_warmup=rollout)
    item["n_timesteps"] = 3 * rollout
    train(parse_config({TASK: item}), tmp_path / "run", seed=3, eval_freq=rollout, progress_bar=False)
    curve = np.loadtxt(tmp_path / "run" / "eval.csv", delimiter=",", skiprows=1, ndmin=2)
    rounds = json.loads((tmp_path / "run" / "policy.json").read_text())["teacher"]["rounds"]
    student = rounds[-1]["validation_J"]
    assert curve[0, 1] == pytest.approx(student, rel=1e-5)
    after_first_update = curve[curve[:, 0] == 2 * rollout, 1]
    assert len(after_first_update) == 1 and after_first_update[0] == curve[0, 1]
    assert curve[-1, 1] != curve[0, 1]  # the second update moved the actor
