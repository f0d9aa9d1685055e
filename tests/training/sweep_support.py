"""What the sweep tests share: a tiny config and space, worker processes, polling the storage."""

from __future__ import annotations

import functools
import os
import subprocess
import sys
import time
from collections.abc import Callable
from pathlib import Path

import optuna
import yaml

from tests.conftest import TINY_CONFIG as TINY

SPACE = {
    "learning_rate": {"low": 1.0e-4, "high": 1.0e-3, "log": True},
    "n_epochs": {"choices": [1, 2]},
    "wrapper.res_base": {"low": 4, "high": 16, "log": True},
}


def write_inputs(folder: Path, space: dict | None = None) -> tuple[str, str]:
    """The tiny config and a space file (default :data:`SPACE`) in ``folder``."""
    folder.mkdir(parents=True, exist_ok=True)
    (folder / "tiny.yml").write_text(yaml.safe_dump(TINY))
    (folder / "space.yml").write_text(yaml.safe_dump(SPACE if space is None else space))
    return str(folder / "tiny.yml"), str(folder / "space.yml")


def sweep_command(config: str, space: str, out: Path, *options: str) -> list[str]:
    return [sys.executable, "-m", "jointgym.cli", "sweep", "--config", config, "--space", space,
            "--out", str(out), *options]


def start(command: list[str], log: Path) -> subprocess.Popen:
    """A worker process (as on another machine), its stderr and stdout in ``log``."""
    env = {**os.environ, "OMP_NUM_THREADS": "1"}
    return subprocess.Popen(command, stdout=log.open("w"), stderr=subprocess.STDOUT, env=env)


def wait_for(condition: Callable[[], object], timeout: float, what: str, interval: float = 0.5) -> object:
    """``condition()``'s first true result, looked at every ``interval`` seconds for ``timeout``."""
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        result = condition()
        if result:
            return result
        time.sleep(interval)
    raise AssertionError(f"timed out after {timeout} s waiting for {what}")


@functools.cache
def storage(url: str) -> optuna.storages.RDBStorage:
    """One connection pool per URL for the test's polling (not one per look)."""
    return optuna.storages.RDBStorage(url)


def trials(url: str, study: str) -> list[optuna.trial.FrozenTrial]:
    return optuna.load_study(study_name=study, storage=storage(url)).get_trials()


def created(log: Path) -> bool:
    """Whether the worker writing ``log`` has created its study (before that, the test keeps off the
    storage: it would race the worker creating Optuna's tables)."""
    return log.is_file() and "created study" in log.read_text()


def running_with_seed_done(url: str, study: str, pid: int) -> optuna.trial.FrozenTrial | None:
    """A trial worker ``pid`` is running whose seed 0 is finished (so it is mid-trial, in seed 1)."""
    for trial in trials(url, study):
        if (trial.state == optuna.trial.TrialState.RUNNING and "J_seed_0" in trial.user_attrs
                and trial.user_attrs.get("worker", "").endswith(f":{pid}")):
            return trial
    return None


def claim_all(url: str, study: str, barrier, results) -> None:  # noqa: ANN001 - multiprocessing objects
    """Claim waiting trials, all claimers starting together, until none is left; put their ids."""
    from jointgym.training.sweep.storage import claim, open_storage

    loaded = optuna.load_study(study_name=study, storage=open_storage(url))
    barrier.wait(120)
    claimed = []
    while (trial_id := claim(loaded)) is not None:
        claimed.append(trial_id)
    results.put(claimed)
