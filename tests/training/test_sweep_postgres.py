"""`jointgym sweep` against a real PostgreSQL server, as workers on two machines would use it: two
worker processes share one study (exactly its trials, none duplicated, none lost), and a worker
killed with SIGKILL mid-trial loses only its unfinished seed (the trial is failed through the
heartbeat and retried once). The server is started here with initdb/pg_ctl in a temporary folder
on a free port; the tests are skipped only where no PostgreSQL server is installed."""

from __future__ import annotations

import glob
import os
import pwd
import shutil
import socket
import subprocess
import tempfile
from pathlib import Path

import pytest
from optuna.trial import TrialState

from tests.training.sweep_support import (
    created,
    running_with_seed_done,
    start,
    sweep_command,
    trials,
    wait_for,
    write_inputs,
)


def _pg_bin() -> Path | None:
    found = shutil.which("pg_ctl")
    if found:
        return Path(found).resolve().parent
    candidates = sorted(glob.glob("/usr/lib/postgresql/*/bin/pg_ctl"))
    return Path(candidates[-1]).parent if candidates else None


def _free_port() -> int:
    with socket.socket() as probe:
        probe.bind(("127.0.0.1", 0))
        return probe.getsockname()[1]


@pytest.fixture(scope="module")
def postgres_url():
    """A throwaway PostgreSQL server (trust authentication on 127.0.0.1) and its URL."""
    bin_dir = _pg_bin()
    if bin_dir is None:
        pytest.skip("no PostgreSQL server installed (Debian: apt-get install postgresql; .ci/run does)")
    # PostgreSQL refuses to run as root: run it as the postgres user then
    as_user: list[str] = []
    user = pwd.getpwuid(os.getuid()).pw_name
    if os.getuid() == 0:
        try:
            user = pwd.getpwnam("postgres").pw_name
        except KeyError:
            pytest.skip("running as root and there is no postgres user to run the server")
        as_user = ["runuser", "-u", user, "--"]
    folder = Path(tempfile.mkdtemp(prefix="jointgym-pg-"))
    data = folder / "data"
    shutil.chown(folder, user)
    port = _free_port()
    subprocess.run([*as_user, str(bin_dir / "initdb"), "-D", str(data), "-U", "postgres", "--auth=trust",
                    "-E", "UTF8", "--no-sync"], check=True, capture_output=True)
    subprocess.run([*as_user, str(bin_dir / "pg_ctl"), "-D", str(data), "-l", str(folder / "server.log"),
                    "-w", "-o", f"-p {port} -k {folder} -c listen_addresses=127.0.0.1 -c fsync=off",
                    "start"], check=True, capture_output=True)
    try:
        subprocess.run([str(bin_dir / "createdb"), "-h", "127.0.0.1", "-p", str(port), "-U", "postgres",
                        "sweeps"], check=True, capture_output=True)
        yield f"postgresql://postgres@127.0.0.1:{port}/sweeps"
    finally:
        subprocess.run([*as_user, str(bin_dir / "pg_ctl"), "-D", str(data), "-m", "immediate", "stop"],
                       capture_output=True)
        shutil.rmtree(folder, ignore_errors=True)


def _machine(tmp_path: Path, name: str, url: str, study: str, *options: str) -> tuple[list[str], Path]:
    """A worker command with its own folder, as on its own machine."""
    config, space = write_inputs(tmp_path / name)
    out = tmp_path / name / "out"
    return sweep_command(config, space, out, "--storage", url, "--study", study, "--heartbeat", "3",
                         *options), out


def test_two_workers_share_one_study_exactly(postgres_url, tmp_path) -> None:
    options = ("--trials", "4", "--seeds", "1", "--timesteps", "1024", "--eval-freq", "512", "--no-prune")
    commands = [_machine(tmp_path, name, postgres_url, "two", *options) for name in ("a", "b")]
    workers = [start(command, tmp_path / f"{i}.log") for i, (command, _) in enumerate(commands)]
    try:
        codes = [w.wait(300) for w in workers]
    finally:
        for w in workers:
            w.kill()
    logs = [(tmp_path / f"{i}.log").read_text() for i in range(2)]
    assert codes == [0, 0], logs
    assert sorted("created study" in log for log in logs) == [False, True]  # one created, one joined
    all_trials = trials(postgres_url, "two")
    assert len(all_trials) == 4
    assert {t.state for t in all_trials} == {TrialState.COMPLETE}
    assert sorted(t.user_attrs["slot"] for t in all_trials) == [0, 1, 2, 3]
    # each trial ran on one machine only: its runs are in exactly one of the two folders
    ran = [{int(p.name.split("_")[1]) for p in out.glob("trial_*")} for _, out in commands]
    assert not ran[0] & ran[1] and ran[0] | ran[1] == {t.number for t in all_trials}
    assert all(f"trial {n} complete" in logs[i] for i in (0, 1) for n in ran[i])


def test_a_worker_killed_mid_trial_loses_only_its_unfinished_seed(postgres_url, tmp_path) -> None:
    # the kill must land inside the trial's second seed (about 1.5 s here): the storage is looked at
    # every 50 ms, so that on a loaded machine the look's delay does not outlast the seed
    options = ("--trials", "2", "--seeds", "2", "--timesteps", "1024", "--eval-freq", "512", "--no-prune")
    (command_a, out_a), (command_b, out_b) = (_machine(tmp_path, n, postgres_url, "kill", *options)
                                              for n in ("a", "b"))
    victim = start(command_a, tmp_path / "a.log")
    survivor = None
    try:
        wait_for(lambda: created(tmp_path / "a.log"), 120, "worker a to create the study")
        survivor = start(command_b, tmp_path / "b.log")
        killed = wait_for(lambda: running_with_seed_done(postgres_url, "kill", victim.pid), 180,
                          "worker a to be in its trial's second seed", interval=0.05)
        victim.kill()  # SIGKILL
        victim.wait(30)
        assert survivor.wait(300) == 0, (tmp_path / "b.log").read_text()
    finally:
        victim.kill()
        if survivor is not None:
            survivor.kill()
    all_trials = trials(postgres_url, "kill")
    by_number = {t.number: t for t in all_trials}
    assert by_number[killed.number].state == TrialState.FAIL
    retries = [t for t in all_trials if t.system_attrs.get("retry_history") == [killed.number]]
    assert len(retries) == 1
    retry = retries[0]
    assert retry.state == TrialState.COMPLETE and retry.params == killed.params
    assert retry.user_attrs["slot"] == killed.user_attrs["slot"]
    # the finished seed was kept, only the unfinished one retrained (by the survivor)
    assert retry.user_attrs["J_seed_0"] == killed.user_attrs["J_seed_0"]
    assert retry.value == pytest.approx((retry.user_attrs["J_seed_0"] + retry.user_attrs["J_seed_1"]) / 2)
    assert (out_a / f"trial_{killed.number}" / "seed_0" / "model.zip").is_file()
    assert not (out_b / f"trial_{retry.number}" / "seed_0").exists()
    assert (out_b / f"trial_{retry.number}" / "seed_1" / "model.zip").is_file()
    # the study still holds each of its 2 slots once, finished; the one failure is the killed trial
    finished = [t for t in all_trials if t.state == TrialState.COMPLETE]
    assert sorted(t.user_attrs["slot"] for t in finished) == [0, 1]
    assert [t.number for t in all_trials if t.state == TrialState.FAIL] == [killed.number]
    assert len(all_trials) == 3
