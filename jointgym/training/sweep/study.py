"""Hyperparameter and design studies on Optuna: each trial trains ``seeds`` PPO runs and scores
their mean final validation J (lower is better).

A study lives in an Optuna storage (SQLite by default, PostgreSQL or any SQLAlchemy URL to share it
between machines). Its creator stores the sweep's definition (config, space, seeds, timesteps,
trials, evaluation and heartbeat periods) in the study and enqueues ``trials`` waiting trials,
one per budget slot; every worker, on any machine, claims waiting trials with the storage's atomic
state change (as Optuna's own queue does), so the workers together run exactly ``trials`` trials.
A worker's trial keeps a heartbeat; a trial whose worker died goes stale, is failed by the next
worker that looks and re-queued once by Optuna's ``RetryHeartbeatStaleTrialCallback``, keeping the
J of the seeds it finished. A worker returns when no trial is waiting or running.
"""

from __future__ import annotations

import math
import os
import socket
import sys
import time
import warnings
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import optuna
from optuna.distributions import BaseDistribution
from optuna.storages import RDBStorage
from optuna.trial import FrozenTrial, TrialState

from jointgym.training.sweep.space import space_to_json, suggest, trial_config
from jointgym.training.sweep.storage import (
    RETRY,
    SweepError,
    claim,
    heartbeat,
    open_storage,
)

DEFINITION_ATTR = "jointgym_sweep"
READY_ATTR = "jointgym_sweep_ready"
SLOT_ATTR = "slot"
WORKER_ATTR = "worker"
ERROR_ATTR = "error"
#: why a failed trial that recorded no error failed: Optuna failed it when its heartbeat stopped
STALE_ERROR = "no heartbeat: its worker stopped or lost the storage; the trial was re-queued"


def trial_error(trial: FrozenTrial) -> str | None:
    """Why a failed trial failed (the error its worker recorded or, with none, that its heartbeat
    stopped); None for a trial that did not fail, whatever the trial it retries recorded."""
    if trial.state != TrialState.FAIL:
        return None
    return trial.user_attrs.get(ERROR_ATTR) or STALE_ERROR
#: the paper law's J on the validation set of a trial's task (the reference of its J / paper law)
PAPER_J_ATTR = "paper_validation_J"
#: how long a joining worker waits for a new study's definition, and then for its trials
DEFINITION_WAIT_S = 10.0
JOIN_TIMEOUT_S = 120.0
#: the most trials a study may queue (each is a row written to the storage before any runs)
MAX_TRIALS = 10_000

optuna.logging.set_verbosity(optuna.logging.WARNING)
warnings.filterwarnings("ignore", category=optuna.exceptions.ExperimentalWarning)


def seed_J_attr(k: int) -> str:
    return f"J_seed_{k}"


def seed_run_attr(k: int) -> str:
    return f"run_seed_{k}"


@dataclass(frozen=True)
class SweepDefinition:
    """What a study measures; every worker of a study must agree on all of it."""

    env_id: str
    config: dict[str, Any]
    space: dict[str, BaseDistribution]
    seeds: int
    timesteps: int
    trials: int
    eval_freq: int
    heartbeat: int

    def to_json(self) -> dict[str, Any]:
        return {"env_id": self.env_id, "config": self.config, "space": space_to_json(self.space),
                "seeds": self.seeds, "timesteps": self.timesteps, "trials": self.trials,
                "eval_freq": self.eval_freq, "heartbeat": self.heartbeat}

    @classmethod
    def from_json(cls, data: dict[str, Any]) -> SweepDefinition:
        space = {k: optuna.distributions.json_to_distribution(v) for k, v in data["space"].items()}
        return cls(**{**data, "space": space})


def _definition(study: optuna.Study) -> SweepDefinition | None:
    data = study.user_attrs.get(DEFINITION_ATTR)
    return SweepDefinition.from_json(data) if data and study.user_attrs.get(READY_ATTR) else None


def _differences(ours: SweepDefinition, theirs: SweepDefinition) -> list[str]:
    a, b = ours.to_json(), theirs.to_json()
    diffs = [k for k in a if k != "space" and a[k] != b[k]]
    space_keys = sorted(set(a["space"]) | set(b["space"]))
    diffs += [f"space {k}" for k in space_keys if a["space"].get(k) != b["space"].get(k)]
    return diffs


def _join(study: optuna.Study, definition: SweepDefinition) -> None:
    """Check that an existing study measures what ``definition`` does."""
    name = study.study_name
    if len(study.directions) != 1 or study.direction != optuna.study.StudyDirection.MINIMIZE:
        directions = ", ".join(d.name.lower() for d in study.directions)
        raise SweepError(f"--study {name}: exists with direction {directions}; jointgym sweep "
                         "minimises J (choose another --study)")
    # its creator may still be writing the definition (at once) or enqueuing the trials
    started = time.monotonic()
    theirs = _definition(study)
    while theirs is None and time.monotonic() - started < (
            JOIN_TIMEOUT_S if DEFINITION_ATTR in study.user_attrs else DEFINITION_WAIT_S):
        time.sleep(0.2)
        theirs = _definition(study)
    if theirs is None and DEFINITION_ATTR in study.user_attrs:
        raise SweepError(f"--study {name}: its creation did not finish (stopped while it queued its "
                         f"trials, or still at it after {JOIN_TIMEOUT_S:.0f} s); choose another --study, "
                         "or another --out for the default storage")
    if theirs is None:
        raise SweepError(f"--study {name}: exists but was not created by jointgym sweep "
                         "(choose another --study)")
    diffs = _differences(definition, theirs)
    if diffs:
        raise SweepError(f"--study {name}: exists with another definition ({', '.join(diffs)} "
                         "differ); nothing was changed (choose another --study or the same options)")


def create_or_join(storage: RDBStorage, name: str, definition: SweepDefinition) -> tuple[optuna.Study, bool]:
    """The study ``name``: created with its budget of waiting trials, or joined if it exists with the
    same definition. Returns ``(study, created)``; a study with another direction or definition is a
    ``SweepError`` and is left as it is."""
    try:
        study = optuna.create_study(storage=storage, study_name=name, direction="minimize")
    except optuna.exceptions.DuplicatedStudyError:
        study = optuna.load_study(study_name=name, storage=storage)
        _join(study, definition)
        return study, False
    study.set_user_attr(DEFINITION_ATTR, definition.to_json())
    for slot in range(definition.trials):
        study.enqueue_trial({}, user_attrs={SLOT_ATTR: slot})
    study.set_user_attr(READY_ATTR, True)
    return study, True


def load_sweep(storage: RDBStorage, name: str) -> tuple[optuna.Study, SweepDefinition]:
    """An existing sweep study and its definition."""
    try:
        study = optuna.load_study(study_name=name, storage=storage)
    except KeyError:
        names = ", ".join(s.study_name for s in optuna.get_all_study_summaries(storage)) or "none"
        raise SweepError(f"--study {name}: no such study in the storage (studies: {names})") from None
    definition = _definition(study)
    if definition is None:
        raise SweepError(f"--study {name}: not a jointgym sweep study")
    return study, definition


def slots(study: optuna.Study) -> dict[int, FrozenTrial]:
    """Each budget slot's latest trial (a retried trial is superseded by its retry)."""
    latest: dict[int, FrozenTrial] = {}
    for trial in study.get_trials(deepcopy=False):
        slot = trial.user_attrs.get(SLOT_ATTR)
        if slot is not None and (slot not in latest or trial.number > latest[slot].number):
            latest[slot] = trial
    return latest


def make_sampler(kind: str, seed: int) -> optuna.samplers.BaseSampler:
    if kind == "tpe":
        return optuna.samplers.TPESampler(seed=seed, constant_liar=True)
    if kind == "random":
        return optuna.samplers.RandomSampler(seed=seed)
    raise ValueError(f"sampler must be tpe or random, got {kind!r}")


@dataclass(frozen=True)
class WorkerOptions:
    """How one worker runs trials (not part of the study's definition); ``ValueError`` naming a
    bad value before any trial is claimed."""

    out: Path
    sampler: str = "tpe"
    seed: int = 0
    prune: bool = True

    def __post_init__(self) -> None:
        from jointgym.training.records import MAX_SEED

        if isinstance(self.seed, bool) or not isinstance(self.seed, int) or not 0 <= self.seed <= MAX_SEED:
            raise ValueError(f"seed must be a whole number in [0, {MAX_SEED}], got {self.seed!r}")


class _Reporter:
    """Reports a trial's running mean validation J to Optuna after each evaluation of seed ``k``.

    The step is the nominal number of timesteps over the trial's seeds (``k T`` plus the
    evaluation's scheduled timestep), so trials are compared at the same points; the end of a seed
    is reported once, with the J of its saved policy (``finish``)."""

    def __init__(self, trial: optuna.Trial, definition: SweepDefinition, k: int, done: list[float],
                 prune: bool) -> None:
        self.trial, self.definition, self.k, self.done, self.prune = trial, definition, k, done, prune
        self.last_step = max(trial.storage.get_trial(trial._trial_id).intermediate_values, default=-1)
        self.pruned = False

    def _report(self, step: int, J: float, prunable: bool = True) -> None:
        if step > self.last_step and not self.pruned:
            self.trial.report((sum(self.done) + J) / (len(self.done) + 1), step)
            self.last_step = step
            self.pruned = prunable and self.prune and self.trial.should_prune()

    def __call__(self, timesteps: int, J: float) -> bool:
        d = self.definition
        nominal = timesteps // d.eval_freq * d.eval_freq
        if nominal < d.timesteps:
            self._report(self.k * d.timesteps + nominal, J)
        return not self.pruned

    def finish(self, J: float) -> None:
        """The seed's final J (the trial's last seed is never pruned: it is complete)."""
        d = self.definition
        self._report((self.k + 1) * d.timesteps, J, prunable=self.k + 1 < d.seeds)


def objective(trial: optuna.Trial, definition: SweepDefinition, options: WorkerOptions) -> float:
    """Train the trial's seeds (those a retried trial has not finished) and return their mean J."""
    from jointgym.training.ppo.train import train

    config = trial_config(definition.config, definition.env_id, suggest(trial, definition.space))
    config.n_timesteps = definition.timesteps
    Js: list[float] = []
    for k in range(definition.seeds):
        finished = trial.user_attrs.get(seed_J_attr(k))
        if finished is not None:
            Js.append(float(finished))
            continue
        run = options.out / f"trial_{trial.number}" / f"seed_{k}"
        reporter = _Reporter(trial, definition, k, Js, options.prune)
        meta = train(config, run, seed=k, eval_freq=definition.eval_freq,
                     checkpoint_freq=definition.timesteps, progress_bar=False, on_validation=reporter)
        if reporter.pruned:
            raise optuna.TrialPruned(f"pruned during seed {k} at {meta['timesteps']} steps")
        J = float(meta["final_validation_J"])
        if not math.isfinite(J):
            raise ValueError(f"seed {k}: validation J is {J}")
        trial.set_user_attr(seed_J_attr(k), J)
        trial.set_user_attr(seed_run_attr(k), str(run))
        trial.set_user_attr(PAPER_J_ATTR, float(meta["paper_validation_J"]))
        reporter.finish(J)
        Js.append(J)
        if reporter.pruned:
            raise optuna.TrialPruned(f"pruned after seed {k}")
    return sum(Js) / len(Js)


def progress_line(study: optuna.Study, trial: FrozenTrial, definition: SweepDefinition) -> str:
    latest = slots(study)
    finished = sum(t.state.is_finished() for t in latest.values())
    seeds = [trial.user_attrs.get(seed_J_attr(k)) for k in range(definition.seeds)]
    seeds_text = ", ".join(f"{J:.4g}" for J in seeds if J is not None) or "none"
    value = f"J = {trial.value:.4g}" if trial.value is not None else trial.state.name.lower()
    wall = (trial.datetime_complete - trial.datetime_start).total_seconds() \
        if trial.datetime_complete and trial.datetime_start else float("nan")
    complete = [t for t in latest.values() if t.state == TrialState.COMPLETE]
    best = min(complete, key=lambda t: t.value, default=None)
    best_text = f"; best J = {best.value:.4g} (trial {best.number})" if best is not None else ""
    error = trial_error(trial)
    extra = f" ({error})" if error else ""
    return (f"sweep: trial {trial.number} {trial.state.name.lower()}{extra}: {value}, seeds [{seeds_text}], "
            f"{wall:.0f} s [{finished}/{definition.trials} finished{best_text}]")


def _run_trial(study: optuna.Study, trial_id: int, definition: SweepDefinition,
               options: WorkerOptions) -> FrozenTrial:
    storage = study._storage
    number = storage.get_trial(trial_id).number
    # a sampler seeded by (seed, trial number): reproducible, and never the same draws on two workers
    study.sampler = make_sampler(options.sampler, int(np.random.SeedSequence([options.seed, number])
                                                      .generate_state(1)[0]))
    with heartbeat(storage, trial_id, definition.heartbeat):
        trial = optuna.Trial(study, trial_id)
        trial.set_user_attr(WORKER_ATTR, f"{socket.gethostname()}:{os.getpid()}")
        try:
            value = objective(trial, definition, options)
        except optuna.TrialPruned:
            return study.tell(trial, state=TrialState.PRUNED, skip_if_finished=True)
        except KeyboardInterrupt:
            trial.set_user_attr(ERROR_ATTR, "interrupted (Ctrl-C or SIGTERM); re-queued")
            frozen = study.tell(trial, state=TrialState.FAIL, skip_if_finished=True)
            RETRY(study, frozen)
            raise
        except optuna.exceptions.UpdateFinishedTrialError:
            # another worker failed it as stale (its heartbeat was late) and re-queued it
            return storage.get_trial(trial_id)
        except Exception as error:  # noqa: BLE001 - a failed trial is recorded, the worker goes on
            message = str(error).splitlines()[0] if str(error) else ""
            trial.set_user_attr(ERROR_ATTR, f"{type(error).__name__}: {message}")
            return study.tell(trial, state=TrialState.FAIL, skip_if_finished=True)
        return study.tell(trial, value, skip_if_finished=True)


def run_worker(url: str, name: str, options: WorkerOptions) -> int:
    """Run trials of study ``name`` until none is waiting or running; returns how many it ran.

    Ctrl-C fails and re-queues the running trial (its finished seeds kept), then re-raises."""
    _, definition = load_sweep(open_storage(url), name)
    storage = open_storage(url, heartbeat=definition.heartbeat)
    pruner = (optuna.pruners.MedianPruner(n_startup_trials=5, n_warmup_steps=definition.eval_freq)
              if options.prune else optuna.pruners.NopPruner())
    study = optuna.load_study(study_name=name, storage=storage, pruner=pruner)
    ran = 0
    while True:
        optuna.storages.fail_stale_trials(study)
        trial_id = claim(study)
        if trial_id is None:
            if not study.get_trials(deepcopy=False, states=(TrialState.RUNNING,)):
                return ran
            time.sleep(min(definition.heartbeat, 5))  # another worker's trial may go stale
            continue
        frozen = _run_trial(study, trial_id, definition, options)
        ran += 1
        print(progress_line(study, frozen, definition), file=sys.stderr, flush=True)
