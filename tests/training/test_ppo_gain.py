"""PPO on the gain policy's weights (``jointgym train --algo ppo-gain``): its start, its grouped
advantages, its runs and files, and its config checks."""

from __future__ import annotations

import json

import numpy as np
import pytest
import yaml

from jointgym.agents.gain import GainPolicy
from jointgym.agents.specs import parse_policy
from jointgym.agents.trained import load_policy
from jointgym.cli import main
from jointgym.envs.tasks import task_kwargs
from jointgym.evaluation.rollout import rollout
from jointgym.evaluation.scenarios import parse_scenario, standard_suite
from jointgym.training.gain_task import GainProblem, training_episodes
from jointgym.training.ppo.config import ConfigError
from jointgym.training.ppo.gain import (
    build_model,
    gain_episodes_class,
    group_rollout_buffer_class,
    load_ppo_gain_config,
    mean_action,
    parse_ppo_gain_config,
)

TWO_BEAM = "jointgym/TwoBeam-v0"
SENSORS = "jointgym/TwoBeamSensors-v0"
FIELD = "jointgym/TwoBeamField-v0"
TINY = {"frames": 1, "n_envs": 64, "group": 2, "updates": 4, "batch_size": 64, "eval_every": 2,
        "learning_rate": 0.01}


@pytest.mark.parametrize(("task", "entry"), [
    (TWO_BEAM, {"frames": 1}), (SENSORS, {"frames": 8}), (FIELD, {"frames": 8, "observer": "kalman"})])
def test_the_policy_starts_at_the_k_law_on_every_episode_of_the_suite(task, entry):
    """The untrained PPO model's deterministic action is exactly zero, so its gain is the K-law
    with K2 = K_REF: the same J as ``k-law:K2=2000`` on each of the standard suite's episodes."""
    config = parse_ppo_gain_config({task: {**entry, "n_envs": 4, "batch_size": 4}})
    problem = GainProblem(config)
    template, x0 = problem.template, problem.x0
    model = build_model(config, gain_episodes_class()(problem, config.n_envs, config.group, seed=0), seed=0)
    assert np.array_equal(mean_action(model), np.zeros_like(x0))
    suite, kwargs = standard_suite(), task_kwargs(task)
    learned = rollout(GainPolicy(x0 + mean_action(model), config.frames, template.readings, {}, (),
                                 template.observer_scale), suite, kwargs, seed=3).metrics["J"]
    k_law = rollout(parse_policy("k-law:K2=2000"), suite, kwargs, seed=3).metrics["J"]
    assert len(learned) == len(suite)
    np.testing.assert_allclose(learned, k_law, rtol=1e-9)


def test_each_episodes_advantage_is_its_return_against_the_rest_of_its_group():
    """Leave-one-out: with group 3 and returns (1, 2, 6 | 0, 0, 3) the advantages are
    r_i - mean(others): (-3, -1.5, 4.5 | -1.5, -1.5, 3)."""
    import gymnasium as gym
    import torch

    buffer = group_rollout_buffer_class()(1, gym.spaces.Box(-1, 1, (1,)), gym.spaces.Box(-1, 1, (1,)),
                                   device="cpu", n_envs=6, group=3)
    rewards = np.array([1.0, 2.0, 6.0, 0.0, 0.0, 3.0])
    buffer.add(np.zeros((6, 1)), np.zeros((6, 1)), rewards, np.ones(6), torch.zeros(6), torch.zeros(6))
    buffer.compute_returns_and_advantage(torch.zeros(6), np.ones(6, dtype=bool))
    np.testing.assert_allclose(buffer.advantages[0], [-3.0, -1.5, 4.5, -1.5, -1.5, 3.0])
    np.testing.assert_allclose(buffer.returns[0], rewards)  # the critic's target is the return


def test_episodes_of_a_group_share_their_pulse_and_friction_and_groups_differ(monkeypatch):
    """The grouped episodes are the draws of the rollout's generator, each repeated ``group`` times
    next to itself: what the rollout is given shows it."""
    from jointgym.evaluation import rollout as rollout_module

    config = parse_ppo_gain_config({FIELD: {"n_envs": 8, "group": 4, "batch_size": 8}})
    problem = GainProblem(config)
    given = {}
    played = rollout_module.rollout

    def recorded(policy, scenarios, env_kwargs, seed=0, mu=None, **kwargs):
        given.update(scenarios=scenarios, mu=mu)
        return played(policy, scenarios, env_kwargs, seed=seed, mu=mu, **kwargs)

    monkeypatch.setattr(rollout_module, "rollout", recorded)
    J = problem.grouped_J(np.repeat(problem.x0[None], 8, axis=0), 4, np.random.default_rng(0))
    scenarios, mu = training_episodes(2, np.random.default_rng(0), env_kwargs=config.env_kwargs)
    pulses = [s.pulse for s in given["scenarios"]]
    assert pulses == [scenarios[0].pulse] * 4 + [scenarios[1].pulse] * 4 and pulses[0] != pulses[4]
    assert list(given["mu"]) == [mu[0]] * 4 + [mu[1]] * 4 and mu[0] != mu[1]
    assert J.shape == (8,) and np.all(np.isfinite(J))


@pytest.fixture(scope="module")
def runs(tmp_path_factory):
    root = tmp_path_factory.mktemp("ppo_gain")
    (root / "tiny.yml").write_text(yaml.safe_dump({TWO_BEAM: TINY}))
    for seed, name in ((0, "a"), (0, "b"), (1, "c")):
        assert main(["train", "--algo", "ppo-gain", "--config", str(root / "tiny.yml"), "--seed", str(seed),
                     "--out", str(root / name), "--no-progress"]) == 0
    return root


def test_a_short_run_learns_on_two_beam(runs):
    """Four updates of 64 episodes move the gain away from its K-law start (K2 = 2000, poor on
    the one-mode plant): the best validation J is over a tenth below the start's."""
    rows = np.loadtxt(runs / "a" / "eval.csv", delimiter=",", skiprows=1, ndmin=2)
    meta = json.loads((runs / "a" / "policy.json").read_text())
    assert list(rows[:, 0]) == [0, 2 * 64 * 1000, 4 * 64 * 1000]
    assert meta["validation_J"] == rows[:, 1].min() < 0.9 * rows[0, 1]
    assert meta["algo"] == "ppo" and meta["law"] == "gain" and meta["timesteps"] == 4 * 64 * 1000
    assert (runs / "a" / "learning_curve.png").stat().st_size > 0


def test_the_same_seed_gives_the_same_weights_and_another_seed_others(runs):
    a, b, c = (json.loads((runs / name / "policy.json").read_text())["weights"] for name in "abc")
    assert a == b and a != c


def test_the_saved_policy_reloads_as_the_gain_it_validated(runs):
    """The run's file is a gain policy the evaluator loads without torch; its J on the validation
    set is the one training recorded, and the ``ppo`` spec takes the run."""
    meta = json.loads((runs / "a" / "policy.json").read_text())
    policy = load_policy(runs / "a")
    assert isinstance(policy, GainPolicy) and list(policy.weights) == meta["weights"]
    J = rollout(policy, parse_scenario("random:16", 7), task_kwargs(TWO_BEAM)).metrics["J"].mean()
    assert J == pytest.approx(meta["validation_J"], rel=1e-12)
    spec = parse_policy(f"ppo:{runs / 'a'}")
    np.testing.assert_array_equal(spec.weights, policy.weights)


@pytest.mark.parametrize(("entry", "message"), [
    ({"lr": 1}, "config key 'lr' is unknown; allowed: env_kwargs, observer, learn_std, frames"),
    ({"learn_std": 1}, "config key 'learn_std' must be true or false"),
    ({"n_envs": 10, "group": 4}, "'n_envs' (10) must be a multiple of 'group' (4)"),
    ({"n_envs": 64, "batch_size": 128}, "'batch_size' (128) must be at most 'n_envs' (64)"),
    ({"group": 0}, "'group' must be in [1, 1024]"),
    ({"learning_rate": float("nan")}, "'learning_rate' must be a finite number"),
    ({"updates": 2.5}, "'updates' must be an integer"),
    ({"observer": "luenberger"}, "'observer' must be one of kalman or null"),
    ({"frames": True}, "'frames' must be a number"),
])
def test_a_bad_config_is_one_line_naming_the_key(entry, message):
    with pytest.raises(ConfigError) as raised:
        parse_ppo_gain_config({TWO_BEAM: entry})
    assert message in str(raised.value) and len(str(raised.value).splitlines()) == 1


def test_the_shipped_configs_have_every_task():
    for task in (TWO_BEAM, SENSORS, FIELD):
        assert load_ppo_gain_config(None, task).env_id == task
    assert load_ppo_gain_config(None, FIELD).observer == "kalman"


@pytest.mark.parametrize("flag", [["--n-envs", "8"], ["--eval-freq", "10"], ["--resume", "x"]])
def test_options_of_the_zoo_ppo_trainer_are_refused_by_name(flag, tmp_path, capsys):
    code = main(["train", "--algo", "ppo-gain", "--env", TWO_BEAM, *flag, "--out", str(tmp_path / "r")])
    assert code == 2 and f"{flag[0]} is an option of --algo ppo" in capsys.readouterr().err
    assert not (tmp_path / "r").exists()


def test_timesteps_become_whole_updates_and_a_huge_budget_is_refused(tmp_path, capsys):
    (tmp_path / "tiny.yml").write_text(yaml.safe_dump({TWO_BEAM: {**TINY, "updates": 1, "eval_every": 1}}))
    args = ["train", "--algo", "ppo-gain", "--config", str(tmp_path / "tiny.yml"), "--no-progress"]
    assert main([*args, "--timesteps", "1.3e5", "--out", str(tmp_path / "run")]) == 0  # 64000 a update
    meta = json.loads((tmp_path / "run" / "policy.json").read_text())
    assert meta["updates"] == 2 and meta["timesteps"] == 128_000 and meta["config"]["updates"] == 2
    assert main([*args, "--timesteps", "1e30", "--out", str(tmp_path / "huge")]) == 2
    assert "PPO updates; at most" in capsys.readouterr().err and not (tmp_path / "huge").exists()


def test_a_bad_config_file_exits_2_with_one_line_and_writes_nothing(tmp_path, capsys):
    (tmp_path / "bad.yml").write_text(yaml.safe_dump({TWO_BEAM: {**TINY, "clip_range": -1}}))
    code = main(["train", "--algo", "ppo-gain", "--config", str(tmp_path / "bad.yml"),
                 "--out", str(tmp_path / "run")])
    err = capsys.readouterr().err.strip()
    assert code == 2 and "'clip_range' must be in [1e-06, 10]" in err and len(err.splitlines()) == 1
    assert not (tmp_path / "run").exists()


def test_a_file_that_is_not_a_config_is_named_as_such(tmp_path, capsys):
    (tmp_path / "readme.txt").write_text("Train with jointgym.\n")
    code = main(["train", "--algo", "ppo-gain", "--config", str(tmp_path / "readme.txt"),
                 "--out", str(tmp_path / "run")])
    err = capsys.readouterr().err.strip()
    assert code == 2 and "readme.txt: not a YAML or JSON config" in err and "holds str" in err


def test_ctrl_c_saves_the_best_validated_gain_so_far(tmp_path):
    """A KeyboardInterrupt during training (here at the second validation) writes the run as it
    stands, marked interrupted, and is raised again."""
    from jointgym.training.ppo.gain import train_ppo_gain

    config = parse_ppo_gain_config({TWO_BEAM: {**TINY, "eval_every": 1}})
    calls = []

    def interrupt(steps, J):
        calls.append((steps, J))
        if len(calls) == 2:
            raise KeyboardInterrupt
        return True

    with pytest.raises(KeyboardInterrupt):
        train_ppo_gain(config, tmp_path / "run", progress_bar=False, on_validation=interrupt)
    meta = json.loads((tmp_path / "run" / "policy.json").read_text())
    rows = np.loadtxt(tmp_path / "run" / "eval.csv", delimiter=",", skiprows=1, ndmin=2)
    assert meta["interrupted"] is True and meta["updates"] == 2 and len(rows) == 3
    assert meta["validation_J"] == rows[:, 1].min()
