"""Train a learned gain policy (``jointgym.agents.gain``) with CMA-ES, from episode costs alone.

Each generation, the ``cmaes`` library's CMA-ES (Hansen's covariance matrix adaptation, as
Optuna's ``CmaEsSampler`` uses it) proposes ``population`` weight vectors; every one of them is
scored on the *same* ``episodes`` fresh episodes (pulses and friction coefficients drawn from the
task's distribution with the run's seed: common random numbers, so the ranking compares policies
on the same disturbances; the readings' noise is drawn per environment, so it differs between
candidates) by the evaluator's own rollout, all ``population x episodes`` environments in one
native vector environment. A candidate's cost is its mean ``J``. Every ``eval_every`` generations,
and at the end of each of ``restarts`` independent searches, the search mean is scored on the
validation set (``random:<validation_episodes>`` seed 7; 16 episodes is the set PPO uses); the
policy saved is the mean that scored best there. Neither set is the standard suite.

A run folder holds ``policy.json`` (the policy's weights and description: env id and kwargs,
readings, frames, filters, observer (kind and feature scales), seed, config, generations,
timesteps, wall time, validation J, whether it was interrupted), ``config.yml``, ``eval.csv``
(timesteps, validation J) and ``learning_curve.png``. With ``observer: kalman`` the features'
scales are measured first, under the start policy on ``SCALE_SET``.

On a several-joint task (``jointgym/BeamChain-v0``, ``BeamChainField-v0``) the same search trains the
centralised chain gain of every active joint (``jointgym.training.gain_task.GainProblem``: the chain's
episodes, its validation set ``reset(seed=7)`` and its ``policy.json``, ``law: chain-gain``).
"""

from __future__ import annotations

import sys
import time
from collections.abc import Callable
from dataclasses import dataclass, replace
from importlib.metadata import version
from pathlib import Path
from typing import Any

import numpy as np
import yaml

from jointgym.agents.gain import GAIN_ALGO, MAX_FRAMES, check_filters
from jointgym.agents.trained import META_FILE
from jointgym.envs.tasks import CHAIN_TASK_IDS
from jointgym.outfiles import write_json
from jointgym.training.entries import CONFIGS_DIR, ConfigError, check_number, config_entry, read_yaml
from jointgym.training.gain_task import (
    GainTrainingConfig,
    TrainingCurve,
    check_gain_key,
    gain_problem,
    task_settings,
)
from jointgym.training.records import git_commit, plot_learning_curve, start_run_folder

SHIPPED_ES_CONFIG = CONFIGS_DIR / "cma-es.yml"
#: the columns of ``eval.csv``: environment steps, validation J of the search mean, wall time [s]
EVAL_HEADER = "timesteps,validation_J,wall_s\n"
#: the keys of a CMA-ES config entry and their allowed ranges (inclusive)
ES_RANGES: dict[str, tuple[type, float, float]] = {
    "frames": (int, 1, MAX_FRAMES),
    "population": (int, 4, 1024),
    "episodes": (int, 1, 1024),
    "sigma": (float, 1e-6, 10.0),
    "generations": (int, 1, 100_000),
    "eval_every": (int, 1, 100_000),
    "restarts": (int, 1, 100),
    "validation_episodes": (int, 1, 1024),
}
#: the most environments one generation runs at once (population x episodes)
MAX_BATCH = 16_384


@dataclass(frozen=True)
class ESConfig(GainTrainingConfig):
    """A validated CMA-ES config for one env id (keys of ``ES_RANGES``, ``filters``,
    ``common_noise``, and ``env_kwargs`` on top of those the id registers)."""

    population: int = 32
    episodes: int = 32
    sigma: float = 0.3
    generations: int = 300
    #: independent searches from the start, one after another (search r from generation
    #: ``floor(r G / R)``; at most ``generations``); the run keeps the best validated mean of all
    restarts: int = 1
    #: the readings' noise drawn once per episode and step and shared by every candidate (the
    #: same statistics as the task's; the environment itself draws it per environment)
    common_noise: bool = False

    @property
    def timesteps(self) -> int:
        """Environment steps of the whole search (the validation rollouts not counted)."""
        return self.generations * self.population * self.episodes * self.episode_steps


def parse_es_config(data: Any, env_id: str | None = None) -> ESConfig:
    """The entry of ``env_id`` (default the only one) of a parsed YAML config, checked key by key
    (``ConfigError`` naming the key)."""

    env_id, entry = config_entry(data, env_id)
    values: dict[str, Any] = {}
    for key, value in entry.items():
        if key in ("env_kwargs", "observer"):
            values[key] = check_gain_key(key, value)
            continue
        if key == "common_noise":
            if not isinstance(value, bool):
                raise ConfigError(f"config key {key!r} must be true or false, got {value!r}")
            values[key] = value
            continue
        if key == "filters":
            try:
                values[key] = check_filters(value)
            except ValueError as error:
                raise ConfigError(f"config key {error}") from None
            continue
        if key == "K2":
            values[key] = value  # a several-joint task's key, checked with the task
            continue
        if key not in ES_RANGES:
            task_keys = "K2" if env_id in CHAIN_TASK_IDS else "common_noise, filters, observer"
            raise ConfigError(f"config key {key!r} is unknown; allowed: env_kwargs, {task_keys}, "
                              f"{', '.join(ES_RANGES)}")
        values[key] = check_number(key, value, *ES_RANGES[key])
    config = ESConfig(env_id=env_id, raw=dict(entry), **task_settings(env_id, entry, values), **values)
    if config.observer and config.common_noise:
        raise ConfigError("config keys 'observer' and 'common_noise' cannot be combined: with "
                          "common_noise the candidates read a noise-free environment, for which the "
                          "observer's filter would be designed, not for the task's noise")
    if config.restarts > config.generations:
        raise ConfigError(f"config key 'restarts' ({config.restarts}) must be at most 'generations' "
                          f"({config.generations})")
    if config.population * config.episodes > MAX_BATCH:
        raise ConfigError(f"config keys 'population' x 'episodes' = {config.population * config.episodes} "
                          f"environments at once; at most {MAX_BATCH}")
    return config


def with_timesteps(config: ESConfig, timesteps: int) -> ESConfig:
    """``config`` with as many whole generations as come nearest ``timesteps`` environment steps
    (at least one; ``ConfigError`` beyond the ``generations`` range), recorded in ``raw``."""
    generations = max(1, round(timesteps / (config.population * config.episodes * config.episode_steps)))
    high = ES_RANGES["generations"][2]
    if generations > high:
        raise ConfigError(f"--timesteps {timesteps} is {generations} generations; at most {high:g}")
    if generations < config.restarts:
        raise ConfigError(f"--timesteps {timesteps} is {generations} generations, fewer than the config's "
                          f"{config.restarts} restarts")
    return replace(config, generations=generations, raw={**config.raw, "generations": generations})


def load_es_config(path: str | Path | None, env_id: str | None = None) -> ESConfig:
    """Read and validate a CMA-ES YAML config (default: the shipped ``configs/cma-es.yml``)."""
    return parse_es_config(read_yaml(Path(path) if path is not None else SHIPPED_ES_CONFIG), env_id)


def train_es(config: ESConfig, run: Path, seed: int = 0, progress_bar: bool = True,
             on_validation: Callable[[int, float], bool] | None = None) -> dict[str, Any]:
    """Run the search of the module docstring into ``run``; returns the policy's metadata.

    :param on_validation: called with (timesteps, validation J) after each validation; returning
        False stops the search early (the run is saved as usual)

    Ctrl-C (``KeyboardInterrupt``) saves the run as it stands (the best mean validated so far,
    ``interrupted: true`` in ``policy.json``) and is raised again; a search cannot be resumed.
    """
    from cmaes import CMA
    from tqdm import tqdm

    problem = gain_problem(config)
    x0 = problem.x0
    paper_J = problem.reference_J()
    rng = np.random.default_rng(seed)
    # restart r begins at generation floor(r G / R) with a fresh search (restart 0 seeded by seed)
    restart_at = {config.generations * r // config.restarts: r for r in range(config.restarts)}
    restart_ends = {start - 1 for start in restart_at if start > 0} | {config.generations - 1}
    curve = TrainingCurve()
    started = time.perf_counter()
    curve.record(0, problem.validate(x0), x0)
    walls = [0.0]  # seconds from the start to each validation of the curve
    per_generation = config.population * config.episodes * config.episode_steps
    generations = 0
    interrupted = False
    try:
        with tqdm(total=config.generations, desc=f"cma-es seed {seed}", unit="gen", file=sys.stderr,
                  disable=not progress_bar, leave=False) as bar:
            for generation in range(config.generations):
                if generation in restart_at:
                    r = restart_at[generation]
                    restart_seed = seed if r == 0 else int(np.random.default_rng([seed, r]).integers(2**32))
                    search = CMA(mean=x0, sigma=config.sigma, population_size=config.population,
                                 seed=restart_seed)
                candidates = np.array([search.ask() for _ in range(search.population_size)])
                costs = problem.costs(candidates, config.episodes, rng, config.common_noise)
                if not np.all(np.isfinite(costs)):
                    raise ValueError(f"generation {generation}: a candidate's J is not finite")
                search.tell(list(zip(candidates, costs, strict=True)))
                generations += 1
                bar.update(1)
                stop = False
                if generations % config.eval_every == 0 or generation in restart_ends:
                    J = problem.validate(search.mean)
                    walls.append(time.perf_counter() - started)  # before the row: a Ctrl-C between
                    curve.record(generations * per_generation, J, search.mean)  # leaves no row short
                    stop = on_validation is not None and not on_validation(generations * per_generation, J)
                # the best validation so far: the figure the run saves and reports if it ends here
                bar.set_postfix_str(f"J {costs.mean():.4f}, best validation {curve.best_J:.4f}")
                if stop:
                    break
    except KeyboardInterrupt:  # the run so far is saved in the run folder itself, marked interrupted
        interrupted = True
    wall = time.perf_counter() - started
    meta = {
        "algo": GAIN_ALGO,
        "env_id": config.env_id,
        "env_kwargs": config.env_kwargs,
        **problem.policy_fields(curve.best_weights),
        "seed": seed,
        "config": config.raw,
        "jointgym_version": version("jointgym"),
        "git_commit": git_commit(),
        "generations": generations,
        "timesteps": generations * per_generation,
        "wall_time_s": wall,
        "steps_per_second": generations * per_generation / wall if wall > 0 else None,
        "validation_set": problem.validation_set,
        "paper_validation_J": paper_J,
        "validation_J": curve.best_J,
        "final_validation_J": curve.rows[-1][1],
        "best_validation_J": curve.best_J,
        "interrupted": interrupted,
    }
    start_run_folder(run)
    (run / "config.yml").write_text(yaml.safe_dump({config.env_id: config.raw}, sort_keys=False))
    rows = "".join(f"{steps},{J!r},{wall:.1f}\n" for (steps, J), wall in zip(curve.rows, walls, strict=False))
    (run / "eval.csv").write_text(EVAL_HEADER + rows)
    write_json(run / META_FILE, meta)
    plot_learning_curve(run, paper_J, label="CMA-ES search mean (validation set)")
    if interrupted:
        print(f"interrupted after {generations} generations: the best validated mean so far saved to {run}",
              file=sys.stderr)
        raise KeyboardInterrupt
    return meta
