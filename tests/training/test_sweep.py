"""`jointgym sweep` on SQLite: the study's budget over local workers, seeds, pruning through the
validation hook, Ctrl-C, the report, and bad input (one line, exit 2, nothing changed)."""

from __future__ import annotations

import csv
import json
import signal
import subprocess

import numpy as np
import optuna
import pytest
import yaml
from hypothesis import given, settings
from hypothesis import strategies as st
from optuna.trial import TrialState

from jointgym.cli import main
from jointgym.training.ppo.config import WRAPPER_NAME
from jointgym.training.sweep.space import SpaceError, apply_params, check_space, parse_space, trial_config
from jointgym.training.sweep.storage import open_storage, sqlite_url
from jointgym.training.sweep.study import SweepDefinition, WorkerOptions, create_or_join, run_worker
from tests.conftest import TINY_CONFIG as TINY
from tests.conftest import TINY_ENV_ID as ENV_ID
from tests.training.sweep_support import (
    SPACE,
    created,
    running_with_seed_done,
    start,
    sweep_command,
    trials,
    wait_for,
    write_inputs,
)


@pytest.fixture(scope="module")
def swept(tmp_path_factory):
    """4 trials x 2 seeds x 2048 steps with 2 local worker processes."""
    root = tmp_path_factory.mktemp("sweep")
    config, space = write_inputs(root)
    out = root / "out"
    code = main(["sweep", "--config", config, "--space", space, "--trials", "4", "--seeds", "2",
                 "--timesteps", "2048", "--eval-freq", "1024", "--workers", "2", "--out", str(out),
                 "--sampler", "random", "--seed", "5", "--heartbeat", "10"])
    assert code == 0
    return root, out


def test_local_workers_complete_exactly_the_budget_each_trial_with_every_seed(swept) -> None:
    _, out = swept
    all_trials = trials(sqlite_url(out), "sweep")
    assert len(all_trials) == 4
    assert sorted(t.user_attrs["slot"] for t in all_trials) == [0, 1, 2, 3]
    assert {t.state for t in all_trials} == {TrialState.COMPLETE}
    workers = {t.user_attrs["worker"] for t in all_trials}
    assert len(workers) == 2, workers  # two processes shared the study
    for trial in all_trials:
        seeds = [trial.user_attrs["J_seed_0"], trial.user_attrs["J_seed_1"]]
        assert trial.value == pytest.approx(np.mean(seeds), rel=1e-12)
        assert seeds[0] != seeds[1]  # two trainings, not one counted twice
        for k, J in enumerate(seeds):
            meta = json.loads((out / f"trial_{trial.number}" / f"seed_{k}" / "policy.json").read_text())
            assert meta["seed"] == k and meta["timesteps"] >= 2048
            assert meta["final_validation_J"] == J
        # the validation J of each evaluation reached the pruner, as the running mean over seeds
        steps = sorted(trial.intermediate_values)
        assert steps[0] == 0 and steps[-1] == 2 * 2048 and 2048 in steps
        assert trial.intermediate_values[2048] == pytest.approx(seeds[0])
        assert trial.intermediate_values[2 * 2048] == pytest.approx(trial.value)
        # the config the trial trained is the space's draw applied to the config
        saved = yaml.safe_load((out / f"trial_{trial.number}" / "seed_0" / "config.yml").read_text())[ENV_ID]
        assert saved["learning_rate"] == trial.params["learning_rate"]
        assert saved["env_wrapper"][0][WRAPPER_NAME]["res_base"] \
            == trial.params["wrapper.res_base"]


def test_report_files_and_best_config_trains(swept, tmp_path) -> None:
    _, out = swept
    rows = list(csv.DictReader((out / "trials.csv").open()))
    assert [int(r["number"]) for r in rows] == [0, 1, 2, 3]
    assert {r["state"] for r in rows} == {"COMPLETE"}
    assert all(float(r["J_seed_0"]) > 0 and float(r["J_seed_1"]) > 0 and float(r["wall_time_s"]) > 0
               for r in rows)
    best = min(rows, key=lambda r: float(r["value"]))
    for name in ("history.png", "importances.png", "parallel_coordinates.png"):
        assert (out / name).stat().st_size > 10_000, name
    config = yaml.safe_load((out / "best.yml").read_text())
    assert config[ENV_ID]["learning_rate"] == float(best["param.learning_rate"])
    assert config[ENV_ID]["n_epochs"] == int(best["param.n_epochs"])
    run = tmp_path / "best_run"
    assert main(["train", "--config", str(out / "best.yml"), "--timesteps", "512", "--out", str(run),
                 "--no-progress", "--eval-freq", "512"]) == 0
    assert json.loads((run / "policy.json").read_text())["final_validation_J"] > 0
    # --report rewrites the report from the storage alone
    (out / "trials.csv").unlink()
    assert main(["sweep", "--report", str(out)]) == 0
    assert len(list(csv.DictReader((out / "trials.csv").open()))) == 4


def _definition(**changes) -> SweepDefinition:
    base = dict(env_id=ENV_ID, config=TINY[ENV_ID], space=parse_space(SPACE), seeds=2, timesteps=1024,
                trials=1, eval_freq=256, heartbeat=2)
    return SweepDefinition(**{**base, **changes})


def test_median_pruner_stops_a_hopeless_trial_through_the_validation_hook(tmp_path) -> None:
    """Five finished trials that scored 1e-6 at every evaluation: the next one is pruned at its
    first prunable evaluation, its training stopped there and its second seed never trained."""
    url = sqlite_url(tmp_path)
    storage = open_storage(url)
    definition = _definition()
    study, _ = create_or_join(storage, "prune", definition)
    for _ in range(5):
        study.add_trial(optuna.create_trial(
            state=TrialState.COMPLETE, value=1e-6, params={}, distributions={},
            intermediate_values={step: 1e-6 for step in range(0, 2049, 256)}))
    assert run_worker(url, "prune", WorkerOptions(out=tmp_path, sampler="random")) == 1
    trial = [t for t in trials(url, "prune") if "slot" in t.user_attrs][0]
    assert trial.state == TrialState.PRUNED
    assert sorted(trial.intermediate_values) == [0, 256]
    meta = json.loads((tmp_path / f"trial_{trial.number}" / "seed_0" / "policy.json").read_text())
    assert meta["timesteps"] < 1024
    assert not (tmp_path / f"trial_{trial.number}" / "seed_1").exists()


def test_ctrl_c_stops_a_worker_cleanly_and_the_trial_resumes_without_its_finished_seed(tmp_path) -> None:
    config, space = write_inputs(tmp_path)
    out = tmp_path / "out"
    # seeds long enough (32768 steps, several seconds on an idle machine) that seed 1 is still training
    # when the test, polling every 0.5 s, sees seed 0 done and sends Ctrl-C
    command = sweep_command(config, space, out, "--trials", "1", "--seeds", "2", "--timesteps", "32768",
                            "--heartbeat", "2", "--no-prune")
    url = sqlite_url(out)
    worker = start(command, tmp_path / "first.log")
    try:
        wait_for(lambda: created(tmp_path / "first.log"), 120, "the worker to create its study")
        wait_for(lambda: running_with_seed_done(url, "sweep", worker.pid), 120, "seed 0 to finish")
        worker.send_signal(signal.SIGINT)
        assert worker.wait(60) == 130
    finally:
        worker.kill()
    assert (tmp_path / "first.log").read_text().strip().splitlines()[-1] == "jointgym sweep: interrupted"
    failed, waiting = trials(url, "sweep")
    assert failed.state == TrialState.FAIL and waiting.state == TrialState.WAITING
    assert waiting.params == failed.params
    assert waiting.user_attrs["J_seed_0"] == failed.user_attrs["J_seed_0"]
    # the same command again: joins the study and trains only the unfinished seed
    result = subprocess.run(command, capture_output=True, text=True, timeout=300)
    assert result.returncode == 0, result.stderr
    done = trials(url, "sweep")
    assert [t.state for t in done] == [TrialState.FAIL, TrialState.COMPLETE]
    assert done[1].user_attrs["J_seed_0"] == failed.user_attrs["J_seed_0"]
    assert not (out / "trial_1" / "seed_0").exists() and (out / "trial_1" / "seed_1" / "model.zip").is_file()
    assert "sweep: trial 1 complete" in result.stderr


def test_concurrent_claims_on_sqlite_take_each_waiting_trial_once(tmp_path) -> None:
    """Three processes claim 45 waiting trials at the same instant: 45 claims, all distinct (plain
    pysqlite reads outside a transaction, and two processes could both take one trial)."""
    import multiprocessing

    from tests.training.sweep_support import claim_all

    url = sqlite_url(tmp_path)
    study = optuna.create_study(study_name="race", storage=open_storage(url))
    for _ in range(45):
        study.enqueue_trial({})
    context = multiprocessing.get_context("spawn")
    results, barrier = context.Queue(), context.Barrier(3)
    processes = [context.Process(target=claim_all, args=(url, "race", barrier, results)) for _ in range(3)]
    for process in processes:
        process.start()
    claimed = [results.get(timeout=120) for _ in processes]
    for process in processes:
        process.join(30)
    everything = sum(claimed, [])
    assert len(everything) == 45 and len(set(everything)) == 45
    assert {t.state for t in study.get_trials()} == {TrialState.RUNNING}


def _run_cli(args: list[str], capsys) -> tuple[int, list[str]]:
    code = main(args)
    return code, capsys.readouterr().err.strip().splitlines()


@pytest.mark.parametrize("space, needle", [
    ({"lerning_rate": {"low": 1e-4, "high": 1e-3}}, "'lerning_rate'"),
    ({"learning_rate": {"low": 1e-3, "high": 1e-4}}, "'learning_rate': low"),
    ({"learning_rate": {"low": 0.0, "high": 1e-3, "log": True}}, "log needs low > 0"),
    ({"learning_rate": {"low": 1e-4, "high": 1e-3, "step": 1}}, "fields"),
    ({"n_epochs": {"low": 1.5, "high": 3.0}}, "'n_epochs' = 1.5"),
    ({"wrapper.kind": {"choices": ["residual", "nope"]}}, "'wrapper.kind' = 'nope'"),
    ({"wrapper.nope": {"low": 1, "high": 2}}, "'wrapper.nope'"),
    ({"env.nope": {"low": 1, "high": 2}}, "'env.nope'"),
    ({"env.T": {"low": -1.0, "high": 1.0}}, "'env.T' = -1.0"),
    ({"n_timesteps": {"low": 1, "high": 2}}, "'n_timesteps' cannot be searched"),
])
def test_bad_space_exits_2_with_one_line_before_anything(tmp_path, capsys, space, needle) -> None:
    config, space_file = write_inputs(tmp_path, space)
    code, err = _run_cli(["sweep", "--config", config, "--space", space_file, "--trials", "2",
                          "--out", str(tmp_path / "out")], capsys)
    assert code == 2 and len(err) == 1 and needle in err[0], err
    assert not (tmp_path / "out").exists()


def test_unreachable_storage_exits_2_with_one_line(tmp_path, capsys) -> None:
    import socket

    with socket.socket() as probe:
        probe.bind(("127.0.0.1", 0))
        port = probe.getsockname()[1]
    config, space = write_inputs(tmp_path)
    for url in (f"postgresql://nobody:secret@127.0.0.1:{port}/nothing", "nosuchdb://x/y"):
        code, err = _run_cli(["sweep", "--config", config, "--space", space, "--trials", "2",
                              "--out", str(tmp_path / "out"), "--storage", url], capsys)
        assert code == 2 and len(err) == 1 and "cannot open" in err[0], err
        assert "secret" not in err[0]


@pytest.mark.parametrize("url", ["sqlite:///:memory:", "sqlite://"])
def test_an_in_memory_storage_is_refused_before_anything(url, tmp_path, capsys) -> None:
    config, space = write_inputs(tmp_path)
    code, err = _run_cli(["sweep", "--config", config, "--space", space, "--trials", "2",
                          "--out", str(tmp_path / "out"), "--storage", url], capsys)
    assert code == 2 and len(err) == 1 and "in-memory SQLite database" in err[0], err
    assert not (tmp_path / "out").exists() or not any((tmp_path / "out").iterdir())


def test_a_database_whose_tables_are_not_optunas_is_one_line_and_unchanged(tmp_path, capsys) -> None:
    import sqlite3

    database = tmp_path / "theirs.db"
    with sqlite3.connect(database) as connection:
        connection.execute("create table studies (name text)")
        connection.execute("insert into studies values ('kept')")
    before = database.read_bytes()
    config, space = write_inputs(tmp_path)
    url = f"sqlite:///{database}"
    for argv in (["--config", config, "--space", space, "--trials", "2", "--out", str(tmp_path / "out")],
                 ["--report", str(tmp_path / "out")]):
        code, err = _run_cli(["sweep", *argv, "--storage", url], capsys)
        assert code == 2 and len(err) == 1 and "Optuna's" in err[0] and "Traceback" not in err[0], err
    with sqlite3.connect(database) as connection:
        assert connection.execute("select name from studies").fetchall() == [("kept",)]
    assert database.read_bytes() == before


def test_a_report_on_a_missing_database_creates_none(tmp_path, capsys) -> None:
    missing = tmp_path / "missing.db"
    code, err = _run_cli(["sweep", "--report", str(tmp_path), "--storage", f"sqlite:///{missing}"], capsys)
    assert code == 2 and len(err) == 1 and "no such database file" in err[0], err
    assert not missing.exists()


def test_an_existing_study_with_another_direction_or_space_is_refused_unchanged(tmp_path, capsys) -> None:
    out = tmp_path / "out"
    out.mkdir()
    url = sqlite_url(out)
    storage = open_storage(url)
    create_or_join(storage, "mine", _definition(space=parse_space({"n_epochs": {"choices": [1, 2]}})))
    optuna.create_study(storage=storage, study_name="theirs", direction="maximize")
    config, space = write_inputs(tmp_path)
    before = {name: (s.user_attrs, len(s.trials)) for name in ("mine", "theirs")
              for s in [optuna.load_study(study_name=name, storage=url)]}
    for study, needle in (("mine", "another definition (space learning_rate, space wrapper.res_base"),
                          ("theirs", "direction maximize")):
        code, err = _run_cli(["sweep", "--config", config, "--space", space, "--trials", "1", "--seeds", "2",
                              "--timesteps", "1024", "--eval-freq", "256", "--heartbeat", "2",
                              "--out", str(out), "--study", study], capsys)
        assert code == 2 and len(err) == 1 and needle in err[0], err
    after = {name: (s.user_attrs, len(s.trials)) for name in ("mine", "theirs")
             for s in [optuna.load_study(study_name=name, storage=url)]}
    assert after == before
    assert not list(out.glob("trial_*"))


def test_an_out_folder_holding_other_files_is_refused(tmp_path, capsys) -> None:
    out = tmp_path / "out"
    out.mkdir()
    (out / "notes.txt").write_text("mine")
    config, space = write_inputs(tmp_path)
    code, err = _run_cli(["sweep", "--config", config, "--space", space, "--trials", "1", "--out", str(out)],
                         capsys)
    assert code == 2 and len(err) == 1 and "notes.txt" in err[0]
    assert sorted(p.name for p in out.iterdir()) == ["notes.txt"]
    code, err = _run_cli(["sweep", "--report", str(out)], capsys)
    assert code == 2 and len(err) == 1 and "no study.db" in err[0]


@settings(max_examples=40, deadline=None)
@given(lr=st.floats(1e-6, 1e-2), res_base=st.integers(2, 64), T=st.floats(0.05, 2.0),
       epochs=st.integers(1, 30))
def test_applied_params_reach_the_parsed_config_and_leave_the_rest(lr, res_base, T, epochs) -> None:
    entry = TINY[ENV_ID]
    params = {"learning_rate": lr, "wrapper.res_base": res_base, "env.T": T, "n_epochs": epochs}
    config = trial_config(entry, ENV_ID, params)
    assert config.algo_kwargs["learning_rate"] == lr and config.algo_kwargs["n_epochs"] == epochs
    assert config.action == {"kind": "residual", "res_base": float(res_base)}
    assert config.env_kwargs == {"obs": "normalized", "T": T}
    assert config.algo_kwargs["batch_size"] == entry["batch_size"] and config.n_envs == entry["n_envs"]
    assert apply_params(entry, {}) == entry and entry == TINY[ENV_ID]  # the config itself untouched


def test_space_distributions_follow_the_bounds() -> None:
    space = parse_space(SPACE)
    assert isinstance(space["learning_rate"], optuna.distributions.FloatDistribution)
    assert space["learning_rate"].log
    assert isinstance(space["wrapper.res_base"], optuna.distributions.IntDistribution)
    assert space["n_epochs"].choices == (1, 2)
    check_space(space, TINY[ENV_ID], ENV_ID)  # every bound and choice is a valid config
    with pytest.raises(SpaceError, match="at least one key"):
        parse_space({})


def test_the_shipped_space_fits_the_shipped_config() -> None:
    from jointgym.training.ppo.config import load_config
    from jointgym.training.sweep.space import SHIPPED_SPACES, load_space

    config = load_config(None)  # the shipped config's only entry
    check_space(load_space(SHIPPED_SPACES / "actions.yml"), config.raw, config.env_id)


def test_a_failed_trial_always_says_why_in_the_report() -> None:
    """A trial its worker failed records its error; one Optuna failed when its heartbeat stopped
    records none, and the report says that instead of leaving the column empty."""
    from jointgym.training.sweep.report import trial_rows
    from jointgym.training.sweep.study import ERROR_ATTR, STALE_ERROR

    study = optuna.create_study()
    stale = study.ask()
    study.tell(stale, state=TrialState.FAIL)
    failed = study.ask()
    failed.set_user_attr(ERROR_ATTR, "ValueError: seed 0: validation J is nan")
    study.tell(failed, state=TrialState.FAIL)
    study.tell(study.ask(), 0.5)
    retried = study.ask()  # a retry that completes carries its failed trial's error: not reported
    retried.set_user_attr(ERROR_ATTR, "interrupted (Ctrl-C or SIGTERM); re-queued")
    study.tell(retried, 0.4)
    errors = [row["error"] for row in trial_rows(study, _definition())]
    assert errors == [STALE_ERROR, "ValueError: seed 0: validation J is nan", None, None]


@pytest.mark.parametrize("extra, needle", [
    (["--seed", "-1"], "--seed must be a whole number in [0, 4294967295], got -1"),
    (["--seeds", "1000000"], "seeds must be"),
    (["--study", " "], "--study must be a name"),
])
def test_a_bad_seed_or_study_name_is_refused_before_a_study_exists(tmp_path, capsys, extra, needle) -> None:
    config, space = write_inputs(tmp_path)
    out = tmp_path / "out"
    code, err = _run_cli(["sweep", "--config", config, "--space", space, "--trials", "1", "--out", str(out),
                          *extra], capsys)
    assert code == 2 and len(err) == 1 and needle in err[0], err
    assert not (out / "study.db").exists()
    with pytest.raises(ValueError, match=r"seed must be a whole number in \[0, 4294967295\]"):
        WorkerOptions(out=out, seed=-1)


def test_a_claimed_trial_whose_worker_never_beats_goes_stale_and_is_failed(tmp_path) -> None:
    """A claim records the trial's first heartbeat: a worker that dies between the claim and its
    heartbeat thread leaves a trial that goes stale (Optuna fails it), not one that runs forever."""
    import time

    from jointgym.training.sweep.storage import GRACE_BEATS, claim

    url = sqlite_url(tmp_path)
    study = optuna.create_study(study_name="lost", storage=open_storage(url, heartbeat=1))
    study.enqueue_trial({})
    trial_id = claim(study)
    assert trial_id is not None and study.get_trials()[0].state == TrialState.RUNNING
    time.sleep(GRACE_BEATS + 1.5)  # past the grace period (GRACE_BEATS beats of 1 s)
    optuna.storages.fail_stale_trials(study)
    assert study.get_trials()[0].state == TrialState.FAIL
