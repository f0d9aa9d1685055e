"""One run per seed: ``OUT/seed_<k>/`` for each seed, then ``OUT/seeds.json``.

The runs are independent calls of one trainer (:func:`jointgym.training.ppo.train.train` for PPO,
:func:`jointgym.training.cma_es.train_es` for CMA-ES), one after the other or
``jobs`` at once in separate processes (each with its own torch threads, one by default).
``seeds.json`` is written last, once every seed has finished: a folder holding it is a complete
set, which ``jointgym evaluate --policy ppo:OUT`` scores seed by seed
(:mod:`jointgym.evaluation.seeds`).
"""

from __future__ import annotations

import multiprocessing
import os
import signal
import threading
import time
from collections.abc import Callable
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path
from typing import Any

from jointgym.agents.trained import SEEDS_FILE, seed_dir
from jointgym.outfiles import write_json
from jointgym.training.ppo.config import TrainConfig
from jointgym.training.ppo.train import train


def _exit_with_parent(parent: int) -> None:
    """In a worker process: end it within a second of its parent ending, however the parent ended
    (Ctrl-C in a terminal reaches every process, a ``kill`` of the parent only the parent), so
    no run goes on training and writing unseen."""

    def watch() -> None:
        while os.getppid() == parent:
            time.sleep(0.5)
        os._exit(1)

    threading.Thread(target=watch, name="exit-with-parent", daemon=True).start()
    signal.signal(signal.SIGTERM, _interrupt)  # the parent's kill reaches its workers: saved as Ctrl-C


def _interrupt(signum: int, frame: object) -> None:
    """SIGTERM in a worker: end its run as Ctrl-C does (the run is saved, marked interrupted)."""
    raise KeyboardInterrupt


def _train_one(trainer: Callable[..., dict[str, Any]], config: Any, run: Path, seed: int,
               options: dict[str, Any]) -> dict[str, Any]:
    return trainer(config, run, seed=seed, **options)


def train_seeds(config: TrainConfig | Any, out: Path, seeds: list[int], jobs: int = 1,
                trainer: Callable[..., dict[str, Any]] = train, **options: Any) -> dict[str, Any]:
    """Train one run per seed into ``out/seed_<k>/`` and write ``out/seeds.json``.

    :param jobs: runs at once (processes); 1 trains them in this process, one after the other
    :param trainer: ``train`` (PPO, a :class:`TrainConfig`) or ``train_es`` (an ``ESConfig``)
    :param options: passed to the trainer (for PPO ``eval_freq``, ``checkpoint_freq``,
        ``torch_threads``; ``progress_bar``, which is off with ``jobs > 1``)
    :returns: the contents of ``seeds.json``
    """
    started = time.perf_counter()
    runs = {seed: seed_dir(out, seed) for seed in seeds}
    if jobs == 1:
        metas = {seed: _train_one(trainer, config, run, seed, options) for seed, run in runs.items()}
    else:
        options = {**options, "progress_bar": False}
        context = multiprocessing.get_context("spawn")  # a fresh interpreter: no forked torch state
        with ProcessPoolExecutor(max_workers=min(jobs, len(seeds)), mp_context=context,
                                 initializer=_exit_with_parent, initargs=(os.getpid(),)) as pool:
            futures = {seed: pool.submit(_train_one, trainer, config, run, seed, options)
                       for seed, run in runs.items()}
            metas = {seed: future.result() for seed, future in futures.items()}
    summary = {
        "seeds": list(seeds),
        "env_id": config.env_id,
        "algo": metas[seeds[0]].get("algo", "ppo"),
        "runs": {
            str(seed): {"folder": runs[seed].name, "timesteps": meta["timesteps"],
                        "wall_time_s": meta["wall_time_s"], "final_validation_J": meta["final_validation_J"],
                        "best_validation_J": meta["best_validation_J"]}
            for seed, meta in metas.items()
        },
        "jobs": jobs,
        "wall_time_s": time.perf_counter() - started,
        "config": config.raw,
    }
    write_json(out / SEEDS_FILE, summary)
    return summary


def best_seed(summary: dict[str, Any]) -> int:
    """The seed whose run scored the lowest validation J (``seeds.json``'s ``best_validation_J``;
    the first such seed on a tie): the one to ship, chosen on the validation set."""
    return min(summary["seeds"], key=lambda seed: summary["runs"][str(seed)]["best_validation_J"])
