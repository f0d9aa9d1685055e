"""`jointgym train --seeds` and the evaluator's statistics over seeds (IQM, bootstrap, P(improvement))."""

from __future__ import annotations

import json
import os
import shutil
from pathlib import Path

import numpy as np
import pytest
import torch
import yaml
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy.stats import mannwhitneyu

from jointgym.cli import main
from jointgym.evaluation.seeds import iqm, iqm_interval, probability_lower
from tests.conftest import write_tiny_config

SCENARIOS = ["--scenario", "paper", "--scenario", "random:3"]


def two_cores() -> None:
    """Skip a test of ``--jobs 2``, which takes at most the machine's cores, on a 1-core machine."""
    if (os.cpu_count() or 1) < 2:
        pytest.skip("--jobs 2 needs 2 cores")


def weights(folder) -> dict:
    return torch.load(folder / "weights.pt", weights_only=True)


@pytest.fixture(scope="module")
def seeds_run(tmp_path_factory):
    two_cores()
    root = tmp_path_factory.mktemp("seeds")
    write_tiny_config(root / "tiny.yml", n_timesteps=512)
    out = root / "out"
    code = main(["train", "--config", str(root / "tiny.yml"), "--seeds", "0,1", "--jobs", "2",
                 "--out", str(out), "--eval-freq", "100000", "--no-progress"])
    assert code == 0
    return root, out


def test_seeds_give_one_run_per_seed_and_seeds_json(seeds_run) -> None:
    _, out = seeds_run
    summary = json.loads((out / "seeds.json").read_text())
    assert summary["seeds"] == [0, 1] and summary["env_id"] == "jointgym/TwoBeam-v0"
    for seed in (0, 1):
        meta = json.loads((out / f"seed_{seed}" / "policy.json").read_text())
        assert meta["seed"] == seed and meta["timesteps"] == 512 and meta["torch_threads"] == 1
        assert summary["runs"][str(seed)]["final_validation_J"] == meta["final_validation_J"]
    a, b = weights(out / "seed_0"), weights(out / "seed_1")
    assert any(not torch.equal(a[k], b[k]) for k in a)  # different seeds, different networks


def test_the_same_seed_gives_the_same_weights_in_a_worker_process_and_alone(seeds_run) -> None:
    root, out = seeds_run
    alone = root / "alone"
    assert main(["train", "--config", str(root / "tiny.yml"), "--seed", "1", "--out", str(alone),
                 "--eval-freq", "100000", "--no-progress"]) == 0
    a, b = weights(out / "seed_1"), weights(alone)
    assert a.keys() == b.keys() and all(torch.equal(a[k], b[k]) for k in a)


def test_a_seeds_folder_is_scored_seed_by_seed_with_iqm_and_interval(seeds_run, tmp_path) -> None:
    _, out = seeds_run
    spec = f"ppo:{out}"
    out_dir = str(tmp_path / "e")
    assert main(["evaluate", "--policy", spec, "--policy", "zero", *SCENARIOS, "--out", out_dir]) == 0
    summary = json.loads((tmp_path / "e" / "summary.json").read_text())
    entry = summary[spec]
    per_seed = [summary[f"{spec}#seed_{k}"]["J_mean"] for k in (0, 1)]
    assert entry["J_per_seed"] == {"0": per_seed[0], "1": per_seed[1]}
    assert entry["J_iqm"] == pytest.approx(np.mean(per_seed), rel=1e-12)  # IQM of two values: their mean
    low, high = entry["J_iqm_ci95"]
    assert min(per_seed) <= low <= entry["J_iqm"] <= high <= max(per_seed)
    assert set(entry["P_improvement"]) == {"zero", "paper"}
    assert entry["P_improvement"]["zero"] == 1.0  # any damping beats the free joint
    rows = (tmp_path / "e" / "episodes.csv").read_text().splitlines()
    assert sum(row.startswith(f"{spec}#seed_") for row in rows) == 2 * 4
    assert "J IQM" in (tmp_path / "e" / "summary.md").read_text()


def test_seeds_that_agree_give_an_interval_holding_every_seed(seeds_run, tmp_path) -> None:
    """Three seeds that are the same policy: IQM = each seed's J, the interval [J, J]."""
    _, out = seeds_run
    same = tmp_path / "same"
    for seed in (3, 4, 5):
        shutil.copytree(out / "seed_0", same / f"seed_{seed}")
    (same / "seeds.json").write_text(json.dumps({"seeds": [3, 4, 5]}))
    spec = f"ppo:{same}"
    assert main(["evaluate", "--policy", spec, *SCENARIOS, "--out", str(tmp_path / "e")]) == 0
    entry = json.loads((tmp_path / "e" / "summary.json").read_text())[spec]
    values = list(entry["J_per_seed"].values())
    assert len(set(values)) == 1
    low, high = entry["J_iqm_ci95"]
    assert low <= min(values) <= max(values) <= high and entry["J_iqm"] == values[0]


def test_a_bad_seeds_json_is_one_line(seeds_run, tmp_path, capsys) -> None:
    _, out = seeds_run
    bad = tmp_path / "bad"
    shutil.copytree(out, bad)
    for content, needle in (('{"seeds": [0, "1"]}', "'seeds'"), ('{"seeds": [0, 7]}', "seed_7: missing"),
                            ("[0, 1]", "'seeds'"), ("{", "seeds.json: corrupt")):
        (bad / "seeds.json").write_text(content)
        assert main(["evaluate", "--policy", f"ppo:{bad}", "--scenario", "paper", "--out",
                     str(tmp_path / "e")]) == 2
        err = capsys.readouterr().err.strip().splitlines()
        assert len(err) == 1 and needle in err[0], err


def test_seeds_refuse_a_folder_holding_a_seed_run(seeds_run, capsys) -> None:
    root, out = seeds_run
    assert main(["train", "--config", str(root / "tiny.yml"), "--seeds", "1,2", "--out", str(out)]) == 2
    assert "already holds a run" in capsys.readouterr().err


def test_iqm_is_the_25_percent_trimmed_mean() -> None:
    assert iqm(np.array([[1.0], [2.0], [3.0], [4.0], [100.0]])) == pytest.approx(3.0)
    assert iqm(np.arange(8.0)[:, None]) == pytest.approx(np.mean([2, 3, 4, 5]))


def test_bootstrap_interval_is_reproducible_and_stratified() -> None:
    rng = np.random.default_rng(3)
    scores = rng.normal(size=(10, 1))
    low, high = iqm_interval(scores)
    assert (low, high) == iqm_interval(scores) and low < iqm(scores) < high
    assert iqm_interval(np.full((5, 1), 0.04)) == (0.04, 0.04)
    # stratified: each replication draws runs within each task, so a task's column keeps its own
    # values; with two tasks far apart, every replication's IQM mixes both and stays between them
    two = np.column_stack([rng.normal(0.0, 0.01, 8), rng.normal(10.0, 0.01, 8)])
    low, high = iqm_interval(two, reps=2000)
    assert 4.0 < low < high < 6.0


def test_probability_of_improvement_is_mann_whitney() -> None:
    x, y = np.array([0.1, 0.2, 0.3, 0.35]), np.array([0.15, 0.3, 0.4])
    expected = mannwhitneyu(-x, -y, alternative="greater").statistic / (len(x) * len(y))
    assert probability_lower(x[:, None], y[:, None]) == pytest.approx(expected)
    assert probability_lower(np.array([[1.0], [1.0]]), np.array([[1.0]])) == 0.5
    assert probability_lower(np.array([[0.5]]), np.array([[1.0]])) == 1.0


@settings(max_examples=60, deadline=None)
@given(x=st.lists(st.floats(1e-4, 10.0), min_size=1, max_size=7),
       y=st.lists(st.floats(1e-4, 10.0), min_size=1, max_size=4))
def test_seed_statistics_invariants(x, y) -> None:
    """IQM and its interval lie within the seeds' range, the interval holds the IQM, and
    P(x < y) + P(y < x) = 1 (ties split)."""
    X, Y = np.array(x)[:, None], np.array(y)[:, None]
    value = iqm(X)
    low, high = iqm_interval(X, reps=500)
    slack = 1e-12 * max(x)
    assert min(x) - slack <= low <= value + slack and value - slack <= high <= max(x) + slack
    p, q = probability_lower(X, Y), probability_lower(Y, X)
    assert 0.0 <= p <= 1.0 and p + q == pytest.approx(1.0)



def _stat(pid: int | str) -> list[str] | None:
    """The fields of ``/proc/<pid>/stat`` after the command name (state, parent pid, ...), None
    once the process is gone."""
    try:
        return Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()
    except (OSError, IndexError):
        return None


def _state(pid: int) -> str | None:
    """The process's state letter (``Z`` a zombie), None once it is gone."""
    fields = _stat(pid)
    return fields[0] if fields else None


def _children(parent: int) -> list[int]:
    """The live processes whose parent is ``parent``."""
    found = []
    for entry in Path("/proc").glob("[0-9]*"):
        fields = _stat(entry.name)
        if fields and int(fields[1]) == parent and fields[0] != "Z":
            found.append(int(entry.name))
    return found


def _long_cma_es_seeds(tmp_path: Path, stderr=None):
    """``train --algo cma-es --seeds 0,1 --jobs 2`` on a budget it will not finish, started in a
    process of its own (output to ``tmp_path / "out"``; its stderr to ``stderr``, default none)."""
    two_cores()
    import subprocess
    import sys

    (tmp_path / "long.yml").write_text(yaml.safe_dump({"jointgym/TwoBeam-v0": {
        "frames": 1, "population": 4, "episodes": 4, "generations": 100_000, "eval_every": 100_000}}))
    return subprocess.Popen([sys.executable, "-m", "jointgym.cli", "train", "--algo", "cma-es", "--config",
                             str(tmp_path / "long.yml"), "--seeds", "0,1", "--jobs", "2",
                             "--out", str(tmp_path / "out")],
                            stderr=subprocess.DEVNULL if stderr is None else stderr,
                            stdout=subprocess.DEVNULL)


def _kill_all(parent, workers: list[int]) -> None:
    """Kill the command and any of its workers still alive (a test's cleanup)."""
    import os
    import signal

    if parent.poll() is None:
        parent.kill()
    for pid in workers:
        if _state(pid) not in (None, "Z"):
            os.kill(pid, signal.SIGKILL)


def _workers_of(parent) -> list[int]:
    """The parent's worker processes, once at least two run (within a minute)."""
    import time

    deadline = time.monotonic() + 60
    while len(workers := _children(parent.pid)) < 2 and time.monotonic() < deadline:
        time.sleep(0.2)
    assert len(workers) >= 2, "the workers did not start"
    return workers


@pytest.mark.skipif(not Path("/proc/self").is_dir(), reason="reads /proc")
def test_the_workers_of_jobs_end_when_their_parent_is_killed(tmp_path) -> None:
    """``kill`` of ``train --seeds --jobs 2`` (SIGTERM, which only the parent gets) leaves no
    worker training on: each ends within seconds of its parent."""
    import os
    import signal
    import time

    parent = _long_cma_es_seeds(tmp_path)
    workers: list[int] = []
    try:
        deadline = time.monotonic() + 60
        workers = _workers_of(parent)
        time.sleep(2.0)  # the workers are searching
        os.kill(parent.pid, signal.SIGTERM)
        parent.wait(timeout=30)
        deadline = time.monotonic() + 20
        def running() -> list[int]:
            return [pid for pid in workers if _state(pid) not in (None, "Z")]

        while (alive := running()) and time.monotonic() < deadline:
            time.sleep(0.2)
        assert not alive, f"workers {alive} outlived their parent"
    finally:
        _kill_all(parent, workers)


@pytest.mark.skipif(not Path("/proc/self").is_dir(), reason="reads /proc")
@pytest.mark.parametrize("signals", [("SIGINT", "SIGTERM"), ("SIGHUP",)], ids=["int-then-term", "hup"])
def test_signals_to_the_parent_alone_end_every_worker_with_its_run_saved(tmp_path, signals) -> None:
    """``train --seeds 0,1 --jobs 2``: signals sent to the parent only (not its process group)
    stop the command: each worker saves its run (``policy.json`` marked interrupted), the parent
    exits 130 and nothing is left running."""
    import json
    import os
    import signal
    import time

    parent = _long_cma_es_seeds(tmp_path)
    workers: list[int] = []
    try:
        deadline = time.monotonic() + 60
        workers = _workers_of(parent)
        curves = [tmp_path / "out" / f"seed_{seed}" / "eval.csv" for seed in (0, 1)]
        while not all(curve.is_file() for curve in curves) and time.monotonic() < deadline + 60:
            time.sleep(0.2)  # both workers are searching once their learning curves exist
        time.sleep(1.0)
        for name in signals:
            os.kill(parent.pid, getattr(signal, name))
            time.sleep(0.1)
        # 130 (interrupted), or ended by a later signal that came once every run was saved
        assert parent.wait(timeout=60) in (130, -signal.SIGTERM)
        deadline = time.monotonic() + 20  # multiprocessing's resource tracker ends on its own
        def running() -> list[int]:
            return [pid for pid in workers if _state(pid) not in (None, "Z")]

        while (alive := running()) and time.monotonic() < deadline:
            time.sleep(0.2)
        assert not alive
        for seed in (0, 1):
            meta = json.loads((tmp_path / "out" / f"seed_{seed}" / "policy.json").read_text())
            assert meta["interrupted"] is True
        assert not (tmp_path / "out" / "seeds.json").exists()  # no seed finished
    finally:
        _kill_all(parent, workers)


def test_an_interrupted_run_of_seeds_lists_the_seeds_that_finished(tmp_path, monkeypatch) -> None:
    from jointgym.training import seeds as seeds_module

    def trainer(config, run, seed, **options):
        if seed == 2:
            raise KeyboardInterrupt
        run.mkdir(parents=True)
        return {"timesteps": 10, "wall_time_s": 1.0, "final_validation_J": 0.5, "best_validation_J": 0.4}

    class Config:
        env_id, raw = "jointgym/TwoBeam-v0", {}

    with pytest.raises(KeyboardInterrupt):
        seeds_module.train_seeds(Config(), tmp_path, [0, 1, 2, 3], trainer=trainer)
    import json

    summary = json.loads((tmp_path / "seeds.json").read_text())
    assert summary["seeds"] == [0, 1] and summary["unfinished"] == [2, 3]


@pytest.mark.skipif(not Path("/proc/self").is_dir(), reason="reads /proc")
def test_two_signals_at_once_in_a_worker_stop_it_without_a_traceback(tmp_path) -> None:
    """Ctrl-C reaches every process and the parent then sends its workers SIGTERM: a worker can get
    both before its handler runs. The second is ignored by a Python handler (``SIG_IGN`` would make
    Python raise ``OSError: Signal 15 ignored due to race condition`` into the saving); each run is
    saved, the command exits 130 and prints no traceback."""
    import json
    import os
    import signal
    import time

    log = tmp_path / "stderr.txt"
    with open(log, "w") as handle:
        parent = _long_cma_es_seeds(tmp_path, stderr=handle)
        workers: list[int] = []
        try:
            workers = _workers_of(parent)
            curves = [tmp_path / "out" / f"seed_{seed}" / "eval.csv" for seed in (0, 1)]
            deadline = time.monotonic() + 120
            while not all(curve.is_file() for curve in curves) and time.monotonic() < deadline:
                time.sleep(0.2)
            time.sleep(1.0)
            for pid in workers:
                os.kill(pid, signal.SIGINT)
                os.kill(pid, signal.SIGTERM)
            os.kill(parent.pid, signal.SIGINT)
            assert parent.wait(timeout=60) == 130
        finally:
            _kill_all(parent, workers)
    err = log.read_text()
    assert "Traceback" not in err and "race condition" not in err, err
    for seed in (0, 1):
        meta = json.loads((tmp_path / "out" / f"seed_{seed}" / "policy.json").read_text())
        assert meta["interrupted"] is True


def test_seeds_in_processes_say_as_each_starts_and_ends(tmp_path, capsys) -> None:
    """The workers draw no progress bar: the command says on stderr as each seed starts and ends,
    counting the seeds that ended."""
    two_cores()
    write_tiny_config(tmp_path / "tiny.yml", n_timesteps=256)
    code = main(["train", "--config", str(tmp_path / "tiny.yml"), "--seeds", "0,1", "--jobs", "2",
                 "--out", str(tmp_path / "out"), "--eval-freq", "100000"])
    assert code == 0
    err = capsys.readouterr().err
    for seed in (0, 1):
        assert f"seed {seed}: started (" in err and f"seed {seed}: done in " in err, err
        assert err.index(f"seed {seed}: started") < err.index(f"seed {seed}: done in")
    assert err.count("(1/2 seeds ended)") == 1 and err.count("(2/2 seeds ended)") == 1, err
    assert err.index("(1/2 seeds ended)") < err.index("(2/2 seeds ended)")
