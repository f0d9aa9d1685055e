"""SAC per step through ``jointgym train --algo sac``: the shipped config parses, a saved run reloads
and scores its recorded validation J, the same seed gives the same weights, a teacher fits SAC's
actor and its critic's warm-up holds it, and what SAC cannot take is refused in one line before
anything is written."""

from __future__ import annotations

import copy
import json
from pathlib import Path

import numpy as np
import pytest
import yaml

from jointgym.cli import main
from jointgym.training.entries import ConfigError
from jointgym.training.ppo.config import SHIPPED_SAC_CONFIG, parse_config

TASK = "jointgym/TwoBeamSensors-v0"
SMALL = {"n_timesteps": 1600, "n_envs": 8, "learning_starts": 400, "batch_size": 64, "gradient_steps": 1,
         "buffer_size": 10_000}


def entry(**changes) -> dict:
    item = copy.deepcopy(yaml.safe_load(SHIPPED_SAC_CONFIG.read_text())[TASK])
    item.update({**SMALL, **changes})
    return item


TASKS = ("jointgym/TwoBeam-v0", TASK, "jointgym/TwoBeamField-v0", "jointgym/BeamChain-v0",
         "jointgym/BeamChainField-v0")


@pytest.mark.parametrize("task", TASKS)
def test_the_shipped_sac_config_has_every_task_and_its_entropy_target(task: str) -> None:
    import gymnasium as gym

    from jointgym.agents.actions import action_map_for

    config = parse_config(yaml.safe_load(SHIPPED_SAC_CONFIG.read_text()), task, "sac")
    assert config.algo == "sac" and config.env_kwargs["reward"] == "difference"
    assert config.algo_kwargs["ent_coef"] == "auto_0.01" and config.frame_stack == 8
    env = gym.make_vec(task, num_envs=1, vectorization_mode="vector_entry_point")
    action_size = action_map_for(env, config.action).action_size
    assert config.algo_kwargs["target_entropy"] == -2.0 * action_size  # 2 per action entry


@pytest.mark.parametrize("task", ["jointgym/TwoBeam-v0", "jointgym/BeamChainField-v0"])
def test_sac_trains_on_a_task_of_its_config(task: str, tmp_path: Path) -> None:
    item = copy.deepcopy(yaml.safe_load(SHIPPED_SAC_CONFIG.read_text())[task])
    item.update({**SMALL, "n_timesteps": 800})
    (tmp_path / "config.yml").write_text(yaml.safe_dump({task: item}))
    code = main(["train", "--algo", "sac", "--config", str(tmp_path / "config.yml"), "--env", task,
                 "--out", str(tmp_path / "run"), "--seed", "0", "--eval-freq", "400", "--no-progress"])
    assert code == 0
    meta = json.loads((tmp_path / "run" / "policy.json").read_text())
    assert meta["algo"] == "sac" and np.isfinite(meta["final_validation_J"])


@pytest.fixture(scope="module")
def sac_runs(tmp_path_factory) -> tuple[Path, Path]:
    root = tmp_path_factory.mktemp("sac")
    (root / "config.yml").write_text(yaml.safe_dump({TASK: entry()}))
    runs = []
    for name in ("a", "b"):
        code = main(["train", "--algo", "sac", "--config", str(root / "config.yml"), "--env", TASK,
                     "--out", str(root / name), "--seed", "4", "--eval-freq", "800", "--no-progress"])
        assert code == 0
        runs.append(root / name)
    return runs[0], runs[1]


def test_a_saved_sac_run_scores_its_recorded_validation_J(sac_runs: tuple[Path, Path]) -> None:
    from jointgym.agents.specs import parse_policy
    from jointgym.training.records import validation_set

    run, _ = sac_runs
    meta = json.loads((run / "policy.json").read_text())
    assert meta["algo"] == "sac" and meta["network"]["algo"] == "sac"
    J = validation_set(TASK).J(parse_policy(f"per-step:{run}"), meta["env_kwargs"]).mean()
    assert J == pytest.approx(meta["final_validation_J"], rel=1e-12)


def test_the_same_seed_gives_the_same_sac_weights(sac_runs: tuple[Path, Path]) -> None:
    a, b = sac_runs
    assert (a / "weights.pt").read_bytes() == (b / "weights.pt").read_bytes()
    assert (a / "eval.csv").read_text().split("\n")[1].split(",")[:2] == \
        (b / "eval.csv").read_text().split("\n")[1].split(",")[:2]


@pytest.mark.parametrize(("changes", "message"), [
    ({"policy": "jointgym.agents.networks.AsymmetricCriticPolicy"}, "policy' of SAC must be MlpPolicy"),
    ({"ent_coef": "auto_x"}, "ent_coef"),
    ({"n_epochs": 3}, "'n_epochs' is unknown .not a SAC argument"),
    ({"buffer_size": 10**8}, "buffer_size"),
    ({"policy_kwargs": "dict(net_arch=[64], ortho_init=False)"}, "policy_kwargs' of SAC"),
])
def test_what_sac_cannot_take_is_one_line(changes: dict, message: str) -> None:
    with pytest.raises(ConfigError, match=message):
        parse_config({TASK: entry(**changes)}, TASK, "sac")


def test_a_ppo_only_key_through_the_cli_exits_2_and_writes_nothing(tmp_path: Path, capsys) -> None:
    (tmp_path / "config.yml").write_text(yaml.safe_dump({TASK: entry(clip_range=0.2)}))
    code = main(["train", "--algo", "sac", "--config", str(tmp_path / "config.yml"), "--env", TASK,
                 "--out", str(tmp_path / "run")])
    assert code == 2 and "clip_range" in capsys.readouterr().err and not (tmp_path / "run").exists()


def test_a_teacher_fits_sacs_actor_and_the_critics_warmup_holds_it(tmp_path: Path) -> None:
    """DAgger from the PPO gain brings SAC's actor most of the way from the K-law to the teacher;
    for ``critic_warmup`` decisions after the rounds the actor is held (its validation J is the
    student's to the digit), then SAC moves it."""
    from jointgym.agents.learned import task_policy_spec
    from jointgym.training.ppo.teacher import TEACHER_NAME
    from tests.training.test_teacher import validation_J

    warmup = 1600
    item = entry(n_timesteps=2400, n_envs=16, learning_starts=400,
                 callback=[{TEACHER_NAME: {"policy": "ppo", "iterations": 4, "epochs": 20,
                                           "critic_warmup": warmup}}])
    (tmp_path / "config.yml").write_text(yaml.safe_dump({TASK: item}))
    code = main(["train", "--algo", "sac", "--config", str(tmp_path / "config.yml"), "--env", TASK,
                 "--out", str(tmp_path / "run"), "--seed", "2", "--eval-freq", "400", "--no-progress"])
    assert code == 0
    rounds = json.loads((tmp_path / "run" / "policy.json").read_text())["teacher"]["rounds"]
    k_law, teacher = validation_J("k-law:K2=2000"), validation_J(task_policy_spec("ppo", TASK))
    student = rounds[-1]["validation_J"]
    assert student < k_law - 0.5 * (k_law - teacher), (k_law, student, teacher)
    curve = np.loadtxt(tmp_path / "run" / "eval.csv", delimiter=",", skiprows=1, ndmin=2)
    held = curve[curve[:, 0] < warmup, 1]
    assert len(held) >= 3 and (held == held[0]).all() and held[0] == pytest.approx(student, rel=1e-5)
    assert curve[-1, 1] != held[0]  # SAC moves the actor after the warm-up


def test_a_budget_sac_would_not_learn_in_is_one_line(tmp_path: Path, capsys) -> None:
    (tmp_path / "config.yml").write_text(yaml.safe_dump({TASK: entry()}))
    code = main(["train", "--algo", "sac", "--config", str(tmp_path / "config.yml"), "--env", TASK,
                 "--timesteps", "300", "--out", str(tmp_path / "run"), "--no-progress"])
    err = capsys.readouterr().err
    assert code == 2 and "not above SAC's learning_starts 400" in err and err.count("\n") == 1
    assert not (tmp_path / "run").exists()
    code = main(["train", "--algo", "sac", "--config", str(tmp_path / "config.yml"), "--env", TASK,
                 "--timesteps", "300", "--seeds", "0,1", "--out", str(tmp_path / "seeds"), "--no-progress"])
    assert code == 2 and "learning_starts" in capsys.readouterr().err and not (tmp_path / "seeds").exists()
