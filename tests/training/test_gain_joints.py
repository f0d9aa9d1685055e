"""``jointgym train --algo cma-es | ppo-gain`` on the several-joint tasks: the gain law, centralised
over the joints, as a gain problem, its runs and files, and its config checks."""

from __future__ import annotations

import json

import numpy as np
import pytest
import yaml

from jointgym.agents.gain import GainPolicy
from jointgym.agents.laws import KLawPolicy
from jointgym.agents.trained import load_policy
from jointgym.cli import main
from jointgym.evaluation.rollout import drawn_J, rollout
from jointgym.training.cma_es import parse_es_config
from jointgym.training.entries import ConfigError
from jointgym.training.gain_task import GainProblem, training_episodes
from jointgym.training.ppo.gain import parse_ppo_gain_config

CHAIN = "jointgym/BeamChain-v0"
FIELD = "jointgym/BeamChainField-v0"
TINY_ES = {"frames": 1, "K2": 1500.0, "population": 4, "episodes": 2, "generations": 2, "eval_every": 1,
           "validation_episodes": 4}
TINY_PPO = {"frames": 1, "K2": 1500.0, "n_envs": 8, "group": 2, "batch_size": 8, "updates": 2,
            "eval_every": 1, "validation_episodes": 4, "learning_rate": 0.01}


@pytest.fixture(scope="module")
def runs(tmp_path_factory):
    root = tmp_path_factory.mktemp("chain_gain")
    (root / "es.yml").write_text(yaml.safe_dump({CHAIN: TINY_ES}))
    (root / "ppo.yml").write_text(yaml.safe_dump({FIELD: {**TINY_PPO, "frames": 2}}))
    for algo, config, seed, name in (("cma-es", "es.yml", 0, "es"), ("cma-es", "es.yml", 0, "es_again"),
                                     ("cma-es", "es.yml", 1, "es_other"), ("ppo-gain", "ppo.yml", 3, "ppo")):
        assert main(["train", "--algo", algo, "--config", str(root / config), "--seed", str(seed),
                     "--out", str(root / name), "--no-progress"]) == 0
    return root


@pytest.mark.parametrize(("task", "frames"), [(CHAIN, 1), (FIELD, 3)])
def test_the_problem_starts_at_the_collocated_k_law_with_its_K2(task, frames):
    """The problem's start, validated, is the collocated K-law with the config's K2 on the same
    episodes (to round-off), and its reference is the paper's law at every joint."""
    config = parse_es_config({task: {**TINY_ES, "frames": frames}})
    problem = GainProblem(config)
    k_law = drawn_J(KLawPolicy(K2=1500.0), 4, 7, task).mean()
    assert problem.validate(problem.x0) == pytest.approx(k_law, rel=1e-9)
    paper = drawn_J(KLawPolicy(), 4, 7, task).mean()
    assert problem.reference_J() == pytest.approx(paper, rel=1e-12) and paper != pytest.approx(k_law)


def test_a_generation_scores_each_candidate_on_the_same_episodes():
    """Candidate-major batch: on the noise-free chain each candidate's cost is its own mean J on
    the generation's drawn episodes, to round-off."""
    problem = GainProblem(parse_es_config({CHAIN: {**TINY_ES, "episodes": 3}}))
    candidates = problem.x0 + 0.2 * np.random.default_rng(1).normal(size=(3, problem.x0.size))
    costs = problem.costs(candidates, 3, np.random.default_rng(9))
    rng = np.random.default_rng(9)
    scenarios, mu = training_episodes(3, rng, CHAIN)
    seed = int(rng.integers(2**31))
    assert len(set(np.round(costs, 12))) == 3
    for cost, candidate in zip(costs, candidates, strict=True):
        result = rollout(problem.policy(candidate), scenarios, {}, seed, mu, task=CHAIN, only_J=True)
        own = result.metrics["J"].mean()
        assert cost == pytest.approx(own, rel=1e-9)


def test_field_draws_every_joints_friction_per_episode():
    scenarios, mu = training_episodes(5, np.random.default_rng(0), FIELD)
    assert mu.shape == (5, 3) and np.all((0.35 <= mu) & (mu <= 0.65))
    assert {s.pulse.beam for s in scenarios} <= {1, 2, 3, 4}


def test_a_group_shares_its_episode_and_groups_differ():
    """On the noise-free chain, the rows of one group with equal weights score the same J, and
    the next group (another drawn pulse) another."""
    problem = GainProblem(parse_ppo_gain_config({CHAIN: TINY_PPO}))
    J = problem.grouped_J(np.repeat(problem.x0[None], 4, axis=0), 2, np.random.default_rng(0))
    assert J[0] == J[1] and J[2] == J[3] and J[0] != J[2]


def test_a_cma_es_run_writes_a_chain_gain_that_reloads_as_validated(runs):
    meta = json.loads((runs / "es" / "policy.json").read_text())
    assert meta["algo"] == "cma-es" and meta["law"] == "chain-gain" and meta["env_id"] == CHAIN
    assert meta["generations"] == 2 and meta["timesteps"] == 2 * 4 * 2 * 1000
    rows = np.loadtxt(runs / "es" / "eval.csv", delimiter=",", skiprows=1, ndmin=2)
    assert list(rows[:, 0]) == [0, 8000, 16000] and meta["validation_J"] == rows[:, 1].min()
    policy = load_policy(runs / "es")
    assert isinstance(policy, GainPolicy) and policy.weights.shape == (3, 2, 16) and policy.K2 == 1500.0
    assert drawn_J(policy, 4, 7, CHAIN).mean() == pytest.approx(meta["validation_J"], rel=1e-12)
    assert (runs / "es" / "learning_curve.png").stat().st_size > 0


def test_the_same_seed_gives_the_same_search_and_another_seed_another(runs):
    """The searches move off the start (each validation a new J) and repeat exactly with the same seed."""
    curves = {name: np.loadtxt(runs / name / "eval.csv", delimiter=",", skiprows=1, ndmin=2)[:, 1]
              for name in ("es", "es_again", "es_other")}
    assert len(set(curves["es"])) == 3 and len(set(curves["es_other"])) == 3
    assert list(curves["es"]) == list(curves["es_again"]) and list(curves["es"]) != list(curves["es_other"])
    a, b = (json.loads((runs / name / "policy.json").read_text())["weights"] for name in ("es", "es_again"))
    assert a == b


def test_a_ppo_gain_run_moves_the_vector_action_and_reloads(runs):
    """PPO's action is every joint's gain at once (3 joints x 2 x 2 frames x 13 readings); the
    run's best mean gain reloads and scores its validation J."""
    meta = json.loads((runs / "ppo" / "policy.json").read_text())
    assert meta["algo"] == "ppo" and meta["law"] == "chain-gain" and meta["updates"] == 2
    rows = np.loadtxt(runs / "ppo" / "eval.csv", delimiter=",", skiprows=1, ndmin=2)
    assert len(set(rows[:, 1])) == 3  # each update moved the mean gain: each validation a new J
    policy = load_policy(runs / "ppo")
    assert policy.weights.shape == (3, 2, 2 * 13)
    assert drawn_J(policy, 4, 7, FIELD).mean() == pytest.approx(meta["validation_J"], rel=1e-12)


@pytest.mark.parametrize(("parse", "task", "entry", "message"), [
    (parse_es_config, CHAIN, {"filters": [4.0]}, "config key 'filters' is for the one-joint (two-beam)"),
    (parse_es_config, CHAIN, {"common_noise": True}, "config key 'common_noise' is for the one-joint"),
    (parse_ppo_gain_config, CHAIN, {"observer": "kalman"}, "config key 'observer' is for the one-joint"),
    (parse_es_config, CHAIN, {"K2": 0.5}, "'K2' must be in [1, 1e+06]"),
    (parse_ppo_gain_config, CHAIN, {"K2": "big"}, "'K2' must be"),
    (parse_es_config, CHAIN, {"lr": 1}, "'lr' is unknown; allowed: env_kwargs, K2, frames"),
    (parse_ppo_gain_config, CHAIN, {"lr": 1}, "'lr' is unknown; allowed: env_kwargs, learn_std, K2, frames"),
    (parse_es_config, CHAIN, {"env_kwargs": {"kinds": ["passive"] * 3}},
     "config env_kwargs: kinds must hold at least one"),
    (parse_es_config, "jointgym/TwoBeam-v0", {"K2": 1000.0},
     "config key 'K2' is for the several-joint (BeamChain) tasks"),
    (parse_ppo_gain_config, "jointgym/TwoBeam-v0", {"K2": 1e3}, "config key 'K2' is for the several-joint"),
])
def test_a_bad_chain_config_is_one_error_naming_the_key(parse, task, entry, message):
    with pytest.raises(ConfigError) as raised:
        parse({task: entry})
    assert message in str(raised.value)


def test_the_shipped_configs_train_both_chain_tasks():
    for task in (CHAIN, FIELD):
        es = parse_es_config(yaml.safe_load(open_config("cma-es.yml")), task)
        ppo = parse_ppo_gain_config(yaml.safe_load(open_config("ppo-gain.yml")), task)
        assert es.is_chain and ppo.is_chain and es.validation_episodes == ppo.validation_episodes == 32


def open_config(name: str) -> str:
    from jointgym.training.entries import CONFIGS_DIR

    return (CONFIGS_DIR / name).read_text()


def test_ppo_without_a_config_for_a_chain_task_points_to_the_shipped_ones(tmp_path, capsys):
    assert main(["train", "--env", CHAIN, "--out", str(tmp_path / "r")]) == 2
    err = capsys.readouterr().err
    assert "configs/per-step.yml" in err and "configs/per-step-teacher.yml" in err
    assert "--algo ppo-gain" in err and "--algo cma-es" in err and not (tmp_path / "r").exists()
