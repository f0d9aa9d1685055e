"""``jointgym sweep``: hyperparameter and design studies on Optuna, one machine or many."""

from __future__ import annotations

import argparse
import re
import shutil
import signal
import sys
from pathlib import Path

from jointgym.commands.common import CLIError, count, out_folder, processes
from jointgym.commands.train import _override
from jointgym.dynamics import validation as check

DEFAULT_STUDY = "sweep"
#: what a sweep folder may hold besides the report files
_OWN_ENTRY = re.compile(r"^(study\.db(-journal|-wal|-shm)?|trial_\d+)$")


def add_parser(subparsers: argparse._SubParsersAction, name: str) -> None:
    p = subparsers.add_parser(
        name,
        help="hyperparameter/design study on Optuna (several seeds per trial, many workers)",
        description="Search a jointgym train config's hyperparameters with Optuna: each trial trains "
        "--seeds runs and scores their mean final validation J (lower is better). Workers on many "
        "machines share one study through --storage; --trials is the study's total.",
    )
    p.add_argument("--config", default=None, help="jointgym train config (default: the shipped ppo.yml)")
    p.add_argument("--env", default=None, help="env id: the config entry to search (default: its only one)")
    p.add_argument("--space", default=None, help="YAML search space (learning_rate: {low, high, log}, ...)")
    p.add_argument("--trials", type=count, default=None,
                   help="the study's total number of trials (at most 10000)")
    p.add_argument("--out", type=out_folder, default=None,
                   help="folder of the runs (trial_<n>/seed_<k>/) and the report")
    p.add_argument("--seeds", type=count, default=2, help="seeds trained per trial (default 2)")
    p.add_argument("--timesteps", type=count, default=None, help="timesteps per seed (default: config)")
    p.add_argument("--eval-freq", type=count, default=None,
                   help="validation J (reported to the pruner) every N steps (default timesteps/5)")
    p.add_argument("--workers", type=count, default=1, help="local worker processes (default 1)")
    p.add_argument("--storage", default=None, help="Optuna storage URL (default sqlite:///OUT/study.db)")
    p.add_argument("--study", default=DEFAULT_STUDY, help=f"study name (default {DEFAULT_STUDY})")
    p.add_argument("--sampler", choices=("tpe", "random"), default="tpe", help="Optuna sampler (tpe)")
    p.add_argument("--seed", type=count, default=0, help="sampler seed (trial n samples with seed, n)")
    p.add_argument("--no-prune", action="store_true", help="no median pruning of hopeless trials")
    p.add_argument("--heartbeat", type=count, default=60,
                   help="trial heartbeat in s; a trial silent for 3 beats is failed and retried (60)")
    p.add_argument("--report", default=None, metavar="DIR",
                   help="only write the report of a study (its storage default sqlite:///DIR/study.db)")
    p.add_argument("--force", action="store_true",
                   help="use an --out holding other files (a new study deletes the trial_* runs there)")
    p.set_defaults(func=run)


def _check_out(out: Path, force: bool) -> None:
    from jointgym.training.sweep.report import REPORT_FILES

    if out.exists() and not out.is_dir():
        raise CLIError(f"--out {out}: exists and is not a folder")
    if out.is_dir() and not force:
        others = sorted(p.name for p in out.iterdir() if not _OWN_ENTRY.match(p.name)
                        and p.name not in REPORT_FILES)
        if others:
            raise CLIError(f"--out {out}: holds other files ({', '.join(others[:3])}); pass --force")
    try:
        out.mkdir(parents=True, exist_ok=True)
    except OSError as error:
        raise CLIError(f"--out {out}: cannot create ({error.strerror or error})") from None


def _report(args: argparse.Namespace) -> int:
    from jointgym.training.sweep.report import write_report
    from jointgym.training.sweep.storage import open_storage, sqlite_url, storage_errors
    from jointgym.training.sweep.study import load_sweep

    folder = Path(args.report)
    url = args.storage
    if url is None:
        if not (folder / "study.db").is_file():
            raise CLIError(f"--report {folder}: no study.db there (give --storage URL)")
        url = sqlite_url(folder)
    with storage_errors(url):
        study, definition = load_sweep(open_storage(url, must_exist=True), args.study)
        for line in write_report(study, definition, folder):
            print(f"{folder / line}")
    return 0


def _worker_process(url: str, name: str, options) -> None:  # noqa: ANN001 - spawned target
    from jointgym.training.sweep.study import run_worker

    try:
        run_worker(url, name, options)
    except KeyboardInterrupt:
        sys.exit(130)
    except ValueError as error:
        print(f"jointgym sweep: error: {str(error).splitlines()[0]}", file=sys.stderr)
        sys.exit(2)


def _run_workers(url: str, name: str, options, workers: int) -> None:  # noqa: ANN001
    """``workers`` local processes (one runs in this process); raises KeyboardInterrupt on Ctrl-C."""
    from jointgym.training.sweep.study import run_worker

    if workers == 1:
        run_worker(url, name, options)
        return
    import multiprocessing

    context = multiprocessing.get_context("spawn")
    processes = [context.Process(target=_worker_process, args=(url, name, options)) for _ in range(workers)]
    for process in processes:
        process.start()
    interrupted = False
    for process in processes:
        while True:
            try:
                process.join()
                break
            except KeyboardInterrupt:  # the workers got it too: wait for them to stop cleanly
                interrupted = True
    if interrupted or any(p.exitcode == 130 for p in processes):
        raise KeyboardInterrupt
    failed = [p.exitcode for p in processes if p.exitcode != 0]
    if failed:
        raise CLIError(f"{len(failed)} of {workers} workers failed (exit status {failed[0]})")


def run(args: argparse.Namespace) -> int:
    # Ctrl-C stops a worker cleanly even when its parent started it with SIGINT ignored (a
    # background job of a non-interactive shell), where Python would install no handler
    signal.signal(signal.SIGINT, signal.default_int_handler)
    if args.report is not None:
        return _report(args)
    from optuna.study import get_all_study_names

    from jointgym.training.ppo.config import ConfigError, load_config
    from jointgym.training.sweep.report import write_report
    from jointgym.training.sweep.space import check_space, load_space
    from jointgym.training.sweep.storage import open_storage, safe_url, sqlite_url, storage_errors
    from jointgym.training.sweep.study import (
        MAX_TRIALS,
        SweepDefinition,
        WorkerOptions,
        create_or_join,
        slots,
    )

    for option in ("space", "trials", "out"):
        if getattr(args, option) is None:
            raise CLIError(f"--{option} is required (or --report DIR)")
    from jointgym.training.records import MAX_SEED, MAX_SEEDS

    trials = check.positive_int("trials", args.trials, MAX_TRIALS)
    seeds = check.positive_int("seeds", args.seeds, MAX_SEEDS)
    if not 0 <= args.seed <= MAX_SEED:
        raise CLIError(f"--seed must be a whole number in [0, {MAX_SEED}], got {args.seed}")
    if not args.study.strip():
        raise CLIError("--study must be a name (a non-empty text), got an empty one")
    workers = processes("workers", args.workers, "; workers on other machines join with --storage")
    heartbeat = check.positive_int("heartbeat", args.heartbeat)
    try:
        config = load_config(args.config, args.env)
    except ConfigError as error:
        raise CLIError(str(error)) from None
    timesteps = config.n_timesteps if args.timesteps is None else _override("--timesteps", "n_timesteps",
                                                                             args.timesteps)
    eval_freq = max(timesteps // 5, 1) if args.eval_freq is None else args.eval_freq
    eval_freq = check.positive_int("eval-freq", eval_freq)
    space = load_space(args.space)
    check_space(space, config.raw, config.env_id)
    out = Path(args.out)
    _check_out(out, args.force)
    url = args.storage or sqlite_url(out)
    with storage_errors(url):
        storage = open_storage(url)
        is_new = args.study not in get_all_study_names(storage)
        if is_new and any(out.glob("trial_*")) and not args.force:
            raise CLIError(f"--out {out}: holds the runs of another study (trial_*); pass --force or "
                           "another --out")
        if args.force:
            for stale in out.glob("trial_*") if is_new else ():
                shutil.rmtree(stale)
        definition = SweepDefinition(env_id=config.env_id, config=config.raw, space=space, seeds=seeds,
                                     timesteps=timesteps, trials=trials, eval_freq=eval_freq,
                                     heartbeat=heartbeat)
        study, created = create_or_join(storage, args.study, definition)
        print(f"jointgym sweep: {'created' if created else 'joined'} study {args.study!r} ({trials} trials x "
              f"{seeds} seeds x {timesteps} steps) in {safe_url(url)}",
              file=sys.stderr)
        options = WorkerOptions(out=out, sampler=args.sampler, seed=args.seed, prune=not args.no_prune)
        _run_workers(url, args.study, options, workers)
        latest = slots(study)
        states = [t.state.name.lower() for t in latest.values()]
        counts = ", ".join(f"{states.count(s)} {s}" for s in ("complete", "pruned", "fail")
                           if states.count(s))
        for line in write_report(study, definition, out):
            print(f"jointgym sweep: {out / line}", file=sys.stderr)
        complete = [t for t in latest.values() if t.state.name == "COMPLETE"]
        best = min(complete, key=lambda t: t.value, default=None)
        best_text = ("no complete trial" if best is None
                     else f"best J = {best.value:.4g} (trial {best.number})")
        print(f"study {args.study}: {len(latest)} trials ({counts}); {best_text} -> {out}")
        return 0 if best is not None else 1  # every trial failed or was pruned: the sweep measured nothing
