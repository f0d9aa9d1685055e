"""``jointgym evaluate`` on a several-joint task: the same episodes for every policy, the one-joint
evaluator's files, a bare k-law tuned as the benchmark tunes it, trained chain gains and their
seeds, and one-line errors that write nothing."""

from __future__ import annotations

import json

import numpy as np
import pytest
import yaml

from jointgym.agents.laws import KLawPolicy
from jointgym.agents.lqr import ClippedLQRPolicy
from jointgym.cli import main
from jointgym.evaluation.rollout import drawn_J

CHAIN = "jointgym/BeamChain-v0"
FIELD = "jointgym/BeamChainField-v0"
TINY_ES = {"frames": 1, "K2": 1500.0, "population": 4, "episodes": 2, "generations": 1, "eval_every": 1,
           "validation_episodes": 4}


@pytest.fixture(scope="module")
def seeds_run(tmp_path_factory):
    """Two seeds of a one-generation CMA-ES chain gain: each keeps its validated best."""
    root = tmp_path_factory.mktemp("chain_seeds")
    (root / "es.yml").write_text(yaml.safe_dump({CHAIN: TINY_ES}))
    assert main(["train", "--algo", "cma-es", "--config", str(root / "es.yml"), "--seeds", "0,1",
                 "--out", str(root / "seeds"), "--no-progress"]) == 0
    return root / "seeds"


def test_every_policy_meets_the_same_episodes(tmp_path, seeds_run, capsys):
    """Each row's J is what the policy scores alone on the episodes of reset(seed); a seeds
    folder gets a row per seed and its seed statistics."""
    out = tmp_path / "ev"
    assert main(["evaluate", "--task", CHAIN, "--policy", "paper", "--policy", "k-law:K2=1500",
                 "--policy", "clipped-lqr", "--policy", f"learned:{seeds_run}", "--episodes", "5",
                 "--seed", "11", "--out", str(out)]) == 0
    summary = json.loads((out / "summary.json").read_text())
    expected = {"paper": KLawPolicy(), "clipped-lqr": ClippedLQRPolicy(),
                "k-law:K2=1500": KLawPolicy(K2=1500.0)}
    for spec, policy in expected.items():
        assert summary[spec]["J_mean"] == pytest.approx(drawn_J(policy, 5, 11, CHAIN).mean(), rel=1e-12)
        assert summary[spec]["episodes"] == 5
    seeds = [f"learned:{seeds_run}#seed_{k}" for k in (0, 1)]
    assert all(name in summary for name in seeds) and "J_iqm" in summary[f"learned:{seeds_run}"]
    rows = (out / "episodes.csv").read_text().splitlines()
    assert rows[0].startswith("policy,scenario,J,") and len(rows) == 1 + 5 * 5
    table = (out / "summary.md").read_text()
    assert f"Task `{CHAIN}`: 5 episodes of reset(seed=11)" in table and "Seeds (J of a seed" in table
    assert (out / "J_per_policy.png").stat().st_size > 0
    assert "-> " in capsys.readouterr().out


def test_the_paper_pulse_and_mu_run_on_a_chain_as_on_one_joint(tmp_path):
    """``--scenario`` and ``--mu`` mean on a chain what they mean on one joint: the paper's pulse
    (span 1 at 0.25, 25 N for 10 ms) or a pulse on any span, every joint at ``mu``; a pulse
    scenario beside drawn episodes; the rows are the one rollout's (``rollout`` with the task)."""
    from jointgym.dynamics.pulse import PAPER_PULSE, Pulse
    from jointgym.evaluation.rollout import rollout
    from jointgym.evaluation.scenarios import Scenario

    out = tmp_path / "ev"
    assert main(["evaluate", "--task", FIELD, "--policy", "paper", "--policy", "zero", "--scenario", "paper",
                 "--scenario", "pulse:beam=4,x=0.5,amp=30,dur=0.005", "--scenario", "random:2", "--mu", "0.4",
                 "--seed", "3", "--out", str(out)]) == 0
    summary = json.loads((out / "summary.json").read_text())
    scenarios = [Scenario("paper", PAPER_PULSE), Scenario("b4", Pulse(4, 0.5, 30.0, 0.005)),
                 Scenario("d0", None), Scenario("d1", None)]
    J = rollout(KLawPolicy(), scenarios, {}, seed=3, mu=0.4, task=FIELD).metrics["J"]
    assert summary["paper"]["J_mean"] == pytest.approx(J.mean(), rel=1e-12)
    assert summary["paper"]["episodes"] == 4 and summary["zero"]["J_mean"] > 2 * summary["paper"]["J_mean"]
    rows = (out / "episodes.csv").read_text().splitlines()
    assert any(row.startswith("paper,paper,") for row in rows) and (out / "paper_response.png").exists()
    table = (out / "summary.md").read_text()
    assert f"Task `{FIELD}`, mu = 0.4 at every joint: 2 episodes of reset(seed=3), paper, pulse:" in table
    other = rollout(KLawPolicy(), scenarios, {}, seed=3, mu=0.6, task=FIELD).metrics["J"]
    assert not np.allclose(J, other)  # mu reaches the plant


def test_a_bare_k_law_is_the_k2_the_chain_benchmark_tunes(tmp_path, capsys):
    from jointgym.evaluation.placements import tune_K2

    out = tmp_path / "ev"
    kinds = ("active", "passive", "active")
    assert main(["evaluate", "--task", CHAIN, "--policy", "k-law", "--kinds", "A,P,A",  # the tables' letters
                 "--episodes", "3", "--out", str(out)]) == 0
    K2 = tune_K2(CHAIN, kinds)
    assert f"k-law: K2 = {K2:g} N/(m/s), tuned on" in capsys.readouterr().out
    summary = json.loads((out / "summary.json").read_text())
    J = drawn_J(KLawPolicy(K2=K2), 3, 0, CHAIN, kinds=kinds).mean()
    assert summary[f"k-law:K2={K2!r}"]["J_mean"] == pytest.approx(J, rel=1e-12)
    assert "joints active,passive,active" in (out / "summary.md").read_text()


def test_tune_law_tunes_the_collocated_law_on_a_chain_and_its_j_re_scores(capsys):
    assert main(["tune-law", "--task", CHAIN, "--kinds", "active,free,active", "--episodes", "3",
                 "--max-evaluations", "30"]) == 0
    out = capsys.readouterr().out
    J_tuned = float(out.split("mean J = ")[1].split()[0])
    J_paper = float(out.split("paper's law: ")[1].split(";")[0])
    assert J_tuned <= J_paper and "on 3 scenarios" in out
    gains = dict(part.split("=") for part in out.split("policy spec: k-law:")[1].split()[0].split(","))
    law = KLawPolicy(*(float(gains[k]) for k in ("K0", "K1", "K2")))
    # the episodes the env draws from --seed (default 1), the law at each active joint
    J = drawn_J(law, 3, 1, CHAIN, kinds=("active", "free", "active")).mean()
    assert J == pytest.approx(J_tuned, rel=1e-4)  # the printed J has 5 decimals


def test_the_standard_suite_is_the_chain_benchmarks_episodes(tmp_path):
    from jointgym.evaluation.placements import EPISODES
    from jointgym.evaluation.scenarios import STANDARD_SEED

    out = tmp_path / "ev"
    assert main(["evaluate", "--task", CHAIN, "--policy", "zero", "--suite", "standard",
                 "--out", str(out)]) == 0
    summary = json.loads((out / "summary.json").read_text())
    assert summary["zero"]["episodes"] == EPISODES
    assert f"{EPISODES} episodes of reset(seed={STANDARD_SEED})" in (out / "summary.md").read_text()


@pytest.mark.parametrize(("argv", "message"), [
    (["--task", CHAIN, "--policy", "passive:k0=1,k1=1,alpha=10"],
     "not a policy of the several-joint tasks (there a passive joint is a joint kind"),
    (["--task", CHAIN, "--policy", "k-law:K9=1"], "bad item 'K9=1', allowed keys K0, K1, K2; valid forms"),
    (["--task", CHAIN, "--policy", "paper", "--kinds", "active,glued,active"],
     "kinds[1] must be one of active, passive, locked, free, got 'glued'"),
    (["--task", CHAIN, "--policy", "learned", "--kinds", "active,free,active"],
     "was trained with the settings {}, not {'kinds': ['active', 'free', 'active']}"),
    (["--task", CHAIN, "--policy", "learned:jointgym/policies/TwoBeam-v0", "--any-task"],
     "is a one-joint policy"),
    (["--task", "jointgym/TwoBeam-v0", "--policy", "learned:jointgym/policies/BeamChain-v0", "--any-task"],
     "is a several-joint policy, trained for jointgym/BeamChain-v0; score it with --task"),
    (["--task", "jointgym/TwoBeam-v0", "--policy", "paper", "--kinds", "active"], "--kinds is an option of"),
    (["--task", CHAIN, "--policy", "learned:jointgym/policies/TwoBeam-v0"], "is a one-joint policy"),
    (["--task", CHAIN, "--policy", "constant"], "constant needs N=<newtons>"),
    (["--task", CHAIN, "--policy", "paper", "--scenario", "pulse:beam=5"], "beam must be a span in 1..4"),
    (["--task", CHAIN, "--policy", "paper", "--mu", "11"], "mu must be"),
    (["--task", CHAIN, "--policy", "paper", "--modes", "17"], r"modes must be an integer >= 1 and <= 16"),
    (["--task", CHAIN, "--policy", "paper", "--scenario", "pulse:amp=0"], "leaves no energy"),
])
def test_a_bad_chain_evaluation_is_one_line_and_writes_nothing(argv, message, tmp_path, capsys):
    out = tmp_path / "ev"
    episodes = [] if "--scenario" in argv else ["--episodes", "2"]
    assert main(["evaluate", *argv, *episodes, "--out", str(out)]) == 2
    err = capsys.readouterr().err.strip()
    assert message in err and len(err.splitlines()) == 1 and "Traceback" not in err
    assert not out.exists()


def test_the_standard_suite_of_a_chain_is_its_seed_and_refuses_another(tmp_path, capsys):
    """``--suite standard`` on several joints is the episodes of ``reset(seed=STANDARD_SEED)``:
    another ``--seed`` is refused in one line; in Python the suite carries its seed, a chain's
    ``random:N`` its own, and a one-joint rollout refuses episodes a chain's environment draws."""
    from jointgym.agents.specs import parse_policy
    from jointgym.evaluation.rollout import rollout
    from jointgym.evaluation.scenarios import STANDARD_SEED, parse_scenario, standard_suite

    out = tmp_path / "ev"
    assert main(["evaluate", "--task", CHAIN, "--policy", "zero", "--suite", "standard", "--seed", "5",
                 "--out", str(out)]) == 2
    err = capsys.readouterr().err.strip()
    assert f"the standard suite of a several-joint task is the episodes of reset(seed={STANDARD_SEED})" in err
    assert len(err.splitlines()) == 1 and not out.exists()
    paper = parse_policy("paper", CHAIN)
    J = {seed: rollout(paper, parse_scenario("random:3", seed, n_spans=4), task=CHAIN,
                       only_J=True).metrics["J"] for seed in (3, 7)}
    assert not np.allclose(J[3], J[7])  # the episodes of reset(seed=3) and of reset(seed=7)
    assert np.array_equal(J[3], rollout(paper, parse_scenario("random:3", 3, n_spans=4), seed=3, task=CHAIN,
                                        only_J=True).metrics["J"])
    with pytest.raises(ValueError, match="episodes of a several-joint task's environment"):
        rollout(parse_policy("paper"), standard_suite(task=CHAIN)[:2], task="jointgym/TwoBeam-v0")
    for name in ("BeamChain-v0", "jointgym/Nope-v0"):
        with pytest.raises(ValueError, match="task must be a registered id"):
            standard_suite(task=name)


@pytest.mark.parametrize(("argv", "message"), [
    (["--task", CHAIN, "--kinds", "active,glued,active"], "kinds[1] must be one of active, passive"),
    (["--task", CHAIN, "--modes", "17"], r"modes must be an integer >= 1 and <= 16"),
    (["--task", "jointgym/TwoBeam-v0", "--kinds", "active"], "--kinds is an option of"),
    (["--task", CHAIN, "--scenario", "pulse:beam=5"], "beam must be a span in 1..4"),
])
def test_a_bad_chain_tuning_is_one_line(argv, message, capsys):
    assert main(["tune-law", *argv, "--max-evaluations", "1"]) == 2
    err = capsys.readouterr().err.strip()
    assert message in err and len(err.splitlines()) == 1 and "Traceback" not in err


@pytest.mark.parametrize("command", ["tune-law", "evaluate"])
def test_a_bare_chain_task_name_is_the_registered_id(command, tmp_path, capsys):
    outputs = []
    for i, task in enumerate(("BeamChain-v0", f"jointgym:{CHAIN}", CHAIN)):
        tail = (["--max-evaluations", "1"] if command == "tune-law"
                else ["--policy", "paper", "--out", str(tmp_path / f"e{i}")])
        assert main([command, "--task", task, "--episodes", "2", *tail]) == 0
        outputs.append(capsys.readouterr().out)
    number = "mean J = " if command == "tune-law" else "| `paper` | "
    assert len({out.split(number)[1].split()[0] for out in outputs}) == 1


def test_a_chain_gain_of_another_task_is_refused_and_does_not_fit(seeds_run, tmp_path, capsys):
    """A BeamChain-v0 gain on Field: refused by its record; with --any-task, by its shape (13
    readings per frame on Field, 16 state entries on the idealised chain)."""
    run = seeds_run / "seed_0"
    out = tmp_path / "ev"
    assert main(["evaluate", "--task", FIELD, "--policy", f"learned:{run}", "--out", str(out)]) == 2
    assert f"was trained for {CHAIN}, not {FIELD}" in capsys.readouterr().err
    assert main(["evaluate", "--task", FIELD, "--policy", f"learned:{run}", "--any-task",
                 "--out", str(out)]) == 2
    err = capsys.readouterr().err
    assert "does not act on" in err and "do not fit 3 active joints and 1 frames of 13 observations" in err
    assert not out.exists()


def test_a_chain_gain_policy_file_is_checked_key_by_key(seeds_run, tmp_path, capsys):
    meta = json.loads((seeds_run / "seed_0" / "policy.json").read_text())
    for key, value, message in (("K2", -1, "key 'K2' must be a number in [1, 1e+06]"),
                                ("frames", 0, "key 'frames' must be a whole number in 1..64"),
                                ("weights", [[1.0]], "key 'weights' must be finite numbers nested as"),
                                ("env_id", "jointgym/TwoBeam-v0",
                                 "key 'law' 'chain-gain' does not describe the task jointgym/TwoBeam-v0"),
                                ("env_id", "jointgym/Nope-v0", "key 'env_id' must be one of")):
        run = tmp_path / f"{key}_{len(message)}"
        run.mkdir()
        (run / "policy.json").write_text(json.dumps({**meta, key: value}))
        out = tmp_path / "o"
        assert main(["evaluate", "--task", CHAIN, "--policy", f"learned:{run}", "--out", str(out)]) == 2
        assert message in capsys.readouterr().err


def test_a_plain_sb3_model_of_a_chain_task_is_scored_as_it_acts(tmp_path):
    """A PPO model trained with plain stable-baselines3 on the chain's SB3 adapter (vector
    actions) and saved as a zip: ``sb3:PATH`` scores what the model itself does, its mean action
    clipped to the force box, on the same episodes."""
    from stable_baselines3 import PPO

    from jointgym.envs import make_sb3_vec_env

    model = PPO("MlpPolicy", make_sb3_vec_env(CHAIN, 8, seed=0), n_steps=16, batch_size=64, n_epochs=1,
                seed=0, device="cpu")
    model.learn(128)
    model.save(tmp_path / "model.zip")

    class Own:
        def bind(self, env):
            self.high = env.single_action_space.high

        def predict(self, observation, state=None, episode_start=None, deterministic=True):
            action, _ = model.predict(observation, deterministic=True)
            return np.clip(action, 0.0, self.high), None

    out = tmp_path / "ev"
    assert main(["evaluate", "--task", CHAIN, "--policy", f"sb3:{tmp_path / 'model.zip'}", "--episodes", "3",
                 "--out", str(out)]) == 0
    J = json.loads((out / "summary.json").read_text())[f"sb3:{tmp_path / 'model.zip'}"]["J_mean"]
    assert J == pytest.approx(drawn_J(Own(), 3, 0, CHAIN).mean(), rel=1e-6)
