"""One run per seed: ``OUT/seed_<k>/`` for each seed, then ``OUT/seeds.json``.

The runs are independent calls of one trainer (``jointgym.training.ppo.train.train`` for PPO,
``jointgym.training.cma_es.train_es`` for CMA-ES), one after the other or
``jobs`` at once in separate processes (each with its own torch threads, one by default).
``seeds.json`` is written last, once every seed has finished (or, when the command is stopped or a
seed fails, listing the seeds that finished): ``jointgym evaluate --policy ppo:OUT`` scores the
seeds it lists, seed by seed (``jointgym.evaluation.seeds``).
"""

from __future__ import annotations

import multiprocessing
import os
import signal
import sys
import threading
import time
from collections.abc import Callable
from multiprocessing.connection import Connection, wait
from pathlib import Path
from typing import Any

from jointgym.agents.trained import SEEDS_FILE, seed_dir
from jointgym.outfiles import write_json
from jointgym.training.ppo.config import TrainConfig
from jointgym.training.ppo.train import train
from jointgym.training.records import start_run_folder

#: seconds the workers get to save their runs after the parent is told to stop, before they are killed
STOP_GRACE_S = 300.0


def _exit_with_parent(parent: int) -> None:
    """In a worker process: end it within a second of its parent ending, however the parent ended
    (Ctrl-C in a terminal reaches every process, a ``kill`` of the parent only the parent), so
    no run goes on training and writing unseen. SIGINT and SIGTERM end its run as Ctrl-C does."""

    def watch() -> None:
        while os.getppid() == parent:
            time.sleep(0.5)
        os._exit(1)

    threading.Thread(target=watch, name="exit-with-parent", daemon=True).start()
    for signum in (signal.SIGINT, signal.SIGTERM):
        signal.signal(signum, _interrupt)


def _interrupt(signum: int, frame: object) -> None:
    """The first SIGINT or SIGTERM in a worker ends its run as Ctrl-C does (the run is saved,
    marked interrupted); later ones are ignored, so that nothing breaks into the saving. They are
    ignored by a Python handler that does nothing, not ``SIG_IGN``: a signal that arrived before
    the switch is still delivered to the Python handler, and with ``SIG_IGN`` installed Python
    raises ``OSError: Signal 15 ignored due to race condition`` into whatever runs then."""
    for other in (signal.SIGINT, signal.SIGTERM):
        signal.signal(other, _ignore)
    raise KeyboardInterrupt


def _ignore(signum: int, frame: object) -> None:
    """A signal after the first: nothing to do (the run is already stopping)."""


def _train_one(trainer: Callable[..., dict[str, Any]], config: Any, run: Path, seed: int,
               options: dict[str, Any]) -> dict[str, Any]:
    return trainer(config, run, seed=seed, **options)


def _worker(trainer: Callable[..., dict[str, Any]], config: Any, run: Path, seed: int,
            options: dict[str, Any], parent: int, results: Connection) -> None:
    """A worker process: one seed's run, its outcome sent to the parent (``done`` and the run's
    description, ``interrupted``, or ``failed`` and the error)."""
    _exit_with_parent(parent)
    try:
        outcome: tuple[str, Any] = ("done", _train_one(trainer, config, run, seed, options))
    except KeyboardInterrupt:
        outcome = ("interrupted", None)
    except Exception as error:  # noqa: BLE001 - the parent reports it
        outcome = ("failed", error)
    try:
        results.send(outcome)
    except Exception:  # noqa: BLE001 - an error that does not pickle is sent as its line
        results.send(("failed", RuntimeError(f"{type(outcome[1]).__name__}: {str(outcome[1])[:200]}")))
    results.close()


def _announce(seed: int, outcome: tuple[str, Any], done: int, total: int) -> None:
    """One line on stderr as a worker's seed ends (the workers draw no progress bar)."""
    status, value = outcome
    if status == "done":
        best = value.get("best_validation_J")
        what = f"done in {value['wall_time_s']:.0f} s, best validation J " + (
            f"{best:.4g}" if isinstance(best, (int, float)) else "none")
    else:
        what = "stopped, its run saved" if status == "interrupted" else f"failed ({value})"
    print(f"seed {seed}: {what} ({done}/{total} seeds ended)", file=sys.stderr, flush=True)


def _train_in_processes(trainer: Callable[..., dict[str, Any]], config: Any, runs: dict[int, Path],
                        jobs: int, options: dict[str, Any]
                        ) -> tuple[dict[int, dict[str, Any]], bool, BaseException | None]:
    """Each seed's run in a process of its own, ``jobs`` at once: ``(descriptions of the finished
    runs, whether the command was told to stop, the first failure)``, a line on stderr as each
    seed starts and ends. Any of SIGINT, SIGTERM or
    SIGHUP to this process stops it: no further seed starts, every running worker is sent SIGTERM
    (it saves its run as Ctrl-C does) and is waited for (killed after ``STOP_GRACE_S``)."""
    context = multiprocessing.get_context("spawn")  # a fresh interpreter: no forked torch state
    pending = list(runs.items())
    live: dict[int, tuple[Any, Connection]] = {}
    outcomes: dict[int, tuple[str, Any]] = {}
    stopped_at: float | None = None
    ended = 0

    def stop(signum: int, frame: object) -> None:
        raise KeyboardInterrupt

    main = threading.current_thread() is threading.main_thread()
    handled = [signum for signum in (signal.SIGTERM, signal.SIGHUP) if main]
    previous = {signum: signal.signal(signum, stop) for signum in handled}
    try:
        while pending or live:
            try:
                while stopped_at is None and pending and len(live) < jobs:
                    seed, run = pending.pop(0)
                    receive, send = context.Pipe(duplex=False)
                    process = context.Process(target=_worker, name=f"seed-{seed}",
                                              args=(trainer, config, run, seed, options, os.getpid(), send))
                    process.start()
                    send.close()
                    live[seed] = (process, receive)
                    print(f"seed {seed}: started ({len(runs) - len(pending)}/{len(runs)}, {jobs} at once)",
                          file=sys.stderr, flush=True)
                handles = [c for _, c in live.values()] + [p.sentinel for p, _ in live.values()]
                ready = wait(handles, timeout=0.5)
                for seed, (process, receive) in list(live.items()):
                    if receive in ready:
                        try:
                            outcomes[seed] = receive.recv()
                        except (EOFError, OSError):
                            pass
                    if process.sentinel in ready or not process.is_alive():
                        process.join()
                        if seed not in outcomes and receive.poll():
                            outcomes[seed] = receive.recv()
                        receive.close()
                        del live[seed]
                        outcomes.setdefault(seed, ("failed", RuntimeError(
                            f"the worker of seed {seed} ended with exit code {process.exitcode}")))
                        ended += 1
                        _announce(seed, outcomes[seed], ended, len(runs))
                if stopped_at is not None and time.monotonic() - stopped_at > STOP_GRACE_S:
                    for process, _ in live.values():
                        process.kill()
            except KeyboardInterrupt:
                if stopped_at is None:
                    stopped_at = time.monotonic()
                    pending.clear()
                    for process, _ in live.values():
                        if process.is_alive():
                            process.terminate()
    finally:
        for signum, handler in previous.items():
            signal.signal(signum, handler)
    metas = {seed: value for seed, (status, value) in sorted(outcomes.items()) if status == "done"}
    failures = [value for _, (status, value) in sorted(outcomes.items()) if status == "failed"]
    interrupted = stopped_at is not None or any(status == "interrupted" for status, _ in outcomes.values())
    return metas, interrupted, failures[0] if failures else None


def train_seeds(config: TrainConfig | Any, out: Path, seeds: list[int], jobs: int = 1,
                trainer: Callable[..., dict[str, Any]] = train, **options: Any) -> dict[str, Any]:
    """Train one run per seed into ``out/seed_<k>/`` and write ``out/seeds.json``.

    Interrupted (Ctrl-C, or SIGTERM or SIGHUP with ``jobs > 1``), every running seed saves its
    checkpoint, ``seeds.json`` lists the seeds that finished (``unfinished`` the others) and
    ``KeyboardInterrupt`` is raised; a seed that fails does the same with its error.

    :param jobs: runs at once (processes); 1 trains them in this process, one after the other
    :param trainer: ``train`` (PPO, a ``TrainConfig``) or ``train_es`` (an ``ESConfig``)
    :param options: passed to the trainer (for PPO ``eval_freq``, ``checkpoint_freq``,
        ``torch_threads``; ``progress_bar``, which is off with ``jobs > 1``)
    :returns: the contents of ``seeds.json``
    """
    started = time.perf_counter()
    runs = {seed: seed_dir(out, seed) for seed in seeds}
    metas: dict[int, dict[str, Any]] = {}
    interrupted, failure = False, None
    if jobs == 1:
        try:
            for seed, run in runs.items():
                metas[seed] = _train_one(trainer, config, run, seed, options)
        except KeyboardInterrupt:
            interrupted = True
        except Exception as error:  # noqa: BLE001 - re-raised once what finished is recorded
            failure = error
    else:
        metas, interrupted, failure = _train_in_processes(trainer, config, runs, jobs,
                                                          {**options, "progress_bar": False})
    finished = [seed for seed in seeds if seed in metas]
    summary = {
        "seeds": finished,
        "env_id": config.env_id,
        "algo": metas[finished[0]].get("algo", "ppo") if finished else None,
        "runs": {
            str(seed): {"folder": runs[seed].name, "timesteps": meta["timesteps"],
                        "wall_time_s": meta["wall_time_s"], "final_validation_J": meta["final_validation_J"],
                        "best_validation_J": meta["best_validation_J"]}
            for seed, meta in sorted(metas.items())
        },
        "jobs": jobs,
        "wall_time_s": time.perf_counter() - started,
        "config": config.raw,
    }
    if len(finished) < len(seeds):
        summary["unfinished"] = [seed for seed in seeds if seed not in metas]
    if finished:  # the seeds' summary replaces whatever run was in ``out`` before (not its seed_* runs)
        start_run_folder(out)
        write_json(out / SEEDS_FILE, summary)
    if failure is not None:
        raise failure
    if interrupted:
        raise KeyboardInterrupt
    return summary


def best_seed(summary: dict[str, Any]) -> int:
    """The seed whose run scored the lowest validation J (``seeds.json``'s ``best_validation_J``;
    the first such seed on a tie): the one to ship, chosen on the validation set."""
    return min(summary["seeds"], key=lambda seed: summary["runs"][str(seed)]["best_validation_J"])
