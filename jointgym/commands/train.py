"""``jointgym train``: PPO (a zoo-format config) or CMA-ES (the gain policy) on the batched
environments."""

from __future__ import annotations

import argparse
import contextlib
import signal
import threading
from collections.abc import Iterator
from pathlib import Path

from jointgym.commands.common import (
    UNFINISHED,
    CLIError,
    add_no_progress,
    count,
    holds_results,
    listing,
    out_folder,
    processes,
    unfinished_marker_text,
)
from jointgym.dynamics import validation as check


def _seeds(text: str) -> list[int]:
    """``0,1,2``: at most ``MAX_SEEDS`` distinct whole numbers >= 0."""
    from jointgym.training.records import MAX_SEEDS

    try:
        seeds = [int(part) for part in text.split(",")]
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected seeds like 0,1,2, got {check.quote(text)}") from None
    if any(seed < 0 for seed in seeds) or len(set(seeds)) != len(seeds):
        raise argparse.ArgumentTypeError(f"expected distinct seeds >= 0, got {check.quote(text)}")
    if len(seeds) > MAX_SEEDS:
        raise argparse.ArgumentTypeError(f"at most {MAX_SEEDS} seeds, got {len(seeds)}")
    return seeds


#: the most torch threads a run may take (the machine has 2 cores; more only stall it)
MAX_TORCH_THREADS = 64


def _torch_threads(value: int | None) -> int:
    """``--torch-threads`` (default one) in ``[1, MAX_TORCH_THREADS]``."""
    threads = 1 if value is None else value
    if not 1 <= threads <= MAX_TORCH_THREADS:
        raise CLIError(f"--torch-threads must be a whole number in [1, {MAX_TORCH_THREADS}], got {threads}")
    return threads


def _override(flag: str, key: str, value: int) -> int:
    """A command-line override of the PPO config key ``key``, through that key's own check
    (range included), the message naming the flag."""
    from jointgym.training.entries import ConfigError
    from jointgym.training.ppo.config import check_key

    try:
        return check_key(key, value, int)
    except ConfigError as error:
        raise CLIError(str(error).replace(f"config key {key!r}", flag)) from None


#: ``--algo`` values: PPO or SAC per step on a zoo-format config, and the two trainers of the gain policy
ALGOS = ("ppo", "sac", "cma-es", "ppo-gain")
#: the per-step learners (``jointgym.training.ppo.train``)
PER_STEP_ALGOS = ("ppo", "sac")


def add_parser(subparsers: argparse._SubParsersAction, name: str) -> None:
    p = subparsers.add_parser(
        name,
        help="train PPO (stable-baselines3) or a CMA-ES gain policy on the batched environments",
        description="Train PPO from an rl-baselines3-zoo format config (default: the shipped "
        "jointgym/training/configs/ppo.yml), or the learned gain policy with --algo cma-es (default "
        "config jointgym/training/configs/cma-es.yml) or with --algo ppo-gain (PPO deciding the "
        "episode's gain; configs/ppo-gain.yml), or SAC per step with --algo sac (configs/sac.yml), "
        "into runs/<env>_<n>/ (or --out). On the several-joint "
        "tasks (jointgym/BeamChain-v0, jointgym/BeamChainField-v0) the two gain trainers train the "
        "centralised chain gain of every active joint. "
        "The run folder holds the policy as data (policy.json, and for PPO weights.pt and, with "
        "norm_obs, obs_stats.npz: what evaluate loads, running no code); a PPO run also holds SB3's own "
        "model.zip and vecnormalize.pkl (pickles, for --resume).",
    )
    p.add_argument("--algo", choices=ALGOS, default="ppo", help="the trainer (default ppo)")
    p.add_argument("--config", default=None, help="YAML hyperparameters keyed by env id: a file, or a "
                   "shipped config by name (per-step, per-step-teacher.yml, variants/residual.yml)")
    p.add_argument("--env", default=None, help="env id: the config entry to train (default: the "
                   "config's only entry)")
    p.add_argument("--timesteps", type=count, default=None,
                   help="total timesteps, e.g. 2e5 (config); rounded up to whole rollouts, or generations")
    p.add_argument("--n-envs", type=count, default=None, help="parallel envs (default: config)")
    p.add_argument("--seed", type=count, default=None, help="seed of the trainer and the envs (default 0)")
    p.add_argument("--seeds", type=_seeds, default=None, metavar="K,K,..",
                   help="one run per seed into OUT/seed_<k>/, then OUT/seeds.json (instead of --seed)")
    p.add_argument("--jobs", type=count, default=1, help="with --seeds: runs at once, in processes (1)")
    p.add_argument("--torch-threads", type=count, default=None,
                   help="torch threads per run (default 1: more stall small-network PPO)")
    p.add_argument("--out", type=out_folder, default=None, help="run folder (default runs/<env>_<n>/)")
    p.add_argument("--resume", default=None, metavar="CHECKPOINT",
                   help="continue from a checkpoint folder. This unpickles its SB3 files (model.zip, "
                   "vecnormalize.pkl), which can run code: resume only from a folder you trust")
    p.add_argument("--force", action="store_true", help="train into a folder that already holds a run "
                   "(the old run's files are removed first)")
    p.add_argument("--eval-freq", type=count, default=None,
                   help="PPO: validation J every N steps (50000); CMA-ES: the config's eval_every")
    p.add_argument("--checkpoint-freq", type=count, default=None,
                   help="PPO: checkpoint every N steps (200000)")
    add_no_progress(p)
    p.set_defaults(func=run)


def _check_resume(checkpoint: Path, config) -> None:
    from jointgym.training.ppo.train import META_FILE, MODEL_FILE, NORMALIZE_FILE

    meta_path = checkpoint / META_FILE
    needed = (META_FILE, MODEL_FILE, NORMALIZE_FILE)
    if not all((checkpoint / name).is_file() for name in needed):
        raise CLIError(f"--resume {checkpoint}: not a checkpoint (needs {', '.join(needed)})")
    from jointgym.jsonio import read_json

    try:
        meta = read_json(meta_path)
    except ValueError:
        raise CLIError(f"--resume {checkpoint}: policy.json is corrupt") from None
    if not isinstance(meta, dict) or not isinstance(meta.get("env_kwargs", {}), dict):
        raise CLIError(f"--resume {checkpoint}: policy.json is corrupt (not a run's description)")
    if meta.get("env_id") != config.env_id:
        raise CLIError(f"--resume {checkpoint}: checkpoint is for env {meta.get('env_id')!r}, "
                       f"config is for {config.env_id!r}")
    for key in ("obs", "n_modes"):
        ours, theirs = config.env_kwargs.get(key), meta.get("env_kwargs", {}).get(key)
        if ours != theirs:
            raise CLIError(f"--resume {checkpoint}: checkpoint has env_kwargs {key}={theirs!r}, "
                           f"config has {key}={ours!r}")
    if meta.get("action") != config.action:
        raise CLIError(f"--resume {checkpoint}: checkpoint action parametrisation {meta.get('action')} "
                       f"differs from the config's {config.action}")


def _checkpoint_config(checkpoint: Path) -> dict | None:
    """``{env_id: config}`` the checkpoint was trained with, from its ``policy.json`` (None if it
    records none: ``--config`` is then the shipped default)."""
    from jointgym.jsonio import read_json

    try:
        meta = read_json(checkpoint / "policy.json")
    except (OSError, ValueError):
        return None  # _check_resume says what is wrong with the folder
    if not isinstance(meta, dict) or not isinstance(meta.get("config"), dict) or "env_id" not in meta:
        return None
    from jointgym.training.ppo.teacher import as_recorded

    return {meta["env_id"]: as_recorded(meta["config"])}


def _checkpoint_run(checkpoint: Path) -> Path:
    """The run folder a checkpoint belongs to: ``RUN/checkpoints/<name>``, ``RUN/best`` or ``RUN``."""
    if checkpoint.parent.name == "checkpoints":
        return checkpoint.parents[1]
    if checkpoint.name == "best":
        return checkpoint.parent
    return checkpoint


def _out_dir(args: argparse.Namespace, config, resume: Path | None) -> Path:
    """The run folder (or seeds folder), refused if it holds a run that is not being resumed."""
    from jointgym.agents.trained import seed_dir
    from jointgym.training.ppo.train import next_run_dir
    from jointgym.training.records import RUN_ENTRIES, RUN_MARKERS

    default_run = None if resume is None else _checkpoint_run(resume)
    if args.out:
        run_dir = Path(args.out)
    elif default_run is not None:
        run_dir = default_run
    else:
        run_dir = next_run_dir(Path("runs"), config.env_id)
    if run_dir.exists() and not run_dir.is_dir():
        raise CLIError(f"--out {run_dir}: exists and is not a folder")
    folders = [run_dir] if args.seeds is None else [run_dir, *(seed_dir(run_dir, k) for k in args.seeds)]
    holds_run = any(folder.is_dir() and any((folder / m).exists() for m in RUN_MARKERS) for folder in folders)
    own_run = default_run is not None and run_dir.resolve() == default_run.resolve()
    if holds_run and not own_run and not args.force:
        if resume is not None:
            hint = "it is not the checkpoint's own run"
        elif getattr(args, "algo", "ppo") in PER_STEP_ALGOS:
            hint = "pass --resume CHECKPOINT to continue it"
        else:
            hint = f"a {args.algo} run cannot be resumed"
        raise CLIError(f"--out {run_dir}: already holds a run ({hint}); pass --force to train into it")
    held = holds_results(run_dir)
    own = {*RUN_ENTRIES, UNFINISHED, *(seed_dir(run_dir, k).name for k in args.seeds or ())}
    failed_run = UNFINISHED in held and all(name in own for name in held)
    if held and not holds_run and not failed_run and not args.force:
        raise CLIError(f"--out {run_dir}: already holds files that are not a run's ({listing(held)}); pass "
                       "--force to train into it (files of a run's names are replaced, the others stay)")
    return run_dir


@contextlib.contextmanager
def _marked_if_failed(run_dir: Path) -> Iterator[None]:
    """A train that fails after making ``run_dir`` leaves ``UNFINISHED`` there, so that its retry
    trains into the folder; one that ends with a saved run (done, or interrupted and saved)
    leaves none."""
    marker = run_dir / UNFINISHED
    try:
        yield
    except KeyboardInterrupt:
        marker.unlink(missing_ok=True)
        raise
    except BaseException:
        if run_dir.is_dir():
            marker.write_text(unfinished_marker_text())
        raise
    marker.unlink(missing_ok=True)


def _print_seeds(summary: dict, run_dir: Path, validation_key: str) -> None:
    """One line per seed of a ``seeds.json`` summary (its ``validation_key`` J), then the total."""
    for seed in summary["seeds"]:
        entry = summary["runs"][str(seed)]
        print(f"seed {seed}: {entry['timesteps']} steps in {entry['wall_time_s']:.0f} s, "
              f"validation J = {entry[validation_key]:.4f}")
    print(f"trained {len(summary['seeds'])} seeds in {summary['wall_time_s']:.0f} s -> {run_dir}/seeds.json")


def _interrupt(signum: int, frame: object) -> None:
    """SIGTERM (``kill PID``) ends a run as Ctrl-C does: saved, with a message. The workers of
    ``--jobs`` get it too, and each saves its own run before the command ends."""
    import multiprocessing

    for child in multiprocessing.active_children():
        child.terminate()
    raise KeyboardInterrupt


def run(args: argparse.Namespace) -> int:
    if threading.current_thread() is not threading.main_thread():
        return _run(args)
    previous = signal.signal(signal.SIGTERM, _interrupt)
    try:
        return _run(args)
    finally:
        signal.signal(signal.SIGTERM, previous)


def _run(args: argparse.Namespace) -> int:
    _check_seeds(args)
    if args.algo not in PER_STEP_ALGOS:
        return run_gain(args)
    from jointgym.training.entries import ConfigError
    from jointgym.training.ppo.config import check_rollout, load_config, parse_config
    from jointgym.training.ppo.train import TrainingError, check_budget, train
    resume = Path(args.resume) if args.resume else None
    try:
        own = _checkpoint_config(resume) if resume is not None and args.config is None else None
        # a resume continues the checkpoint's own config and budget (what it recorded, not the
        # run's config.yml, which a later resume of the same run may have rewritten)
        config = (load_config(args.config, args.env, args.algo) if own is None
                  else parse_config(own, args.env, args.algo))
        if args.timesteps is not None:
            config.n_timesteps = _override("--timesteps", "n_timesteps", args.timesteps)
        if args.n_envs is not None:
            config.n_envs = _override("--n-envs", "n_envs", args.n_envs)
            if config.algo == "ppo":
                check_rollout(config.n_envs, config.algo_kwargs.get("n_steps", 2048))
        check_budget(config)  # before a --seeds folder is made
    except ConfigError as error:
        raise CLIError(str(error)) from None
    # the run's config.yml and policy.json record the budget and envs used, overrides included
    config.raw = {**config.raw, "n_timesteps": config.n_timesteps, "n_envs": config.n_envs}
    eval_freq = check.positive_int("eval-freq", 50_000 if args.eval_freq is None else args.eval_freq)
    checkpoint_freq = check.positive_int("checkpoint-freq", 200_000 if args.checkpoint_freq is None
                                         else args.checkpoint_freq)
    torch_threads = _torch_threads(args.torch_threads)
    jobs = processes("jobs", args.jobs)
    if args.seeds is not None and args.resume:
        raise CLIError("--seeds trains fresh runs; resume each seed's run with --resume on its own")
    if jobs > 1 and args.seeds is None:
        raise CLIError("--jobs needs --seeds (one process per seed)")
    if resume is not None:
        _check_resume(resume, config)
    run_dir = _out_dir(args, config, resume)
    options = {"eval_freq": eval_freq, "checkpoint_freq": checkpoint_freq, "torch_threads": torch_threads,
               "progress_bar": not args.no_progress}
    try:
        with _marked_if_failed(run_dir):
            if args.seeds is not None:
                from jointgym.training.seeds import train_seeds

                run_dir.mkdir(parents=True, exist_ok=True)
                summary = train_seeds(config, run_dir, args.seeds, jobs, **options)
                _print_seeds(summary, run_dir, "final_validation_J")
                return 0
            meta = train(config, run_dir, seed=args.seed, resume=resume, **options)
    except (ConfigError, TrainingError) as error:
        raise CLIError(str(error)) from None
    except KeyboardInterrupt:
        return 130
    print(f"trained {meta['timesteps']} steps in {meta['wall_time_s']:.0f} s "
          f"({meta['steps_per_second']:.0f} steps/s): validation J = {meta['final_validation_J']:.4f} "
          f"(paper law {meta['paper_validation_J']:.4f}) -> {run_dir}")
    return 0


def _check_seeds(args: argparse.Namespace) -> None:
    """``--seed`` (default 0) or each of ``--seeds`` in ``[0, MAX_SEED]``, not both."""
    if args.seed is not None and args.seeds is not None:
        raise CLIError("--seed and --seeds: give one (--seeds K,K,.. trains one run per seed)")
    from jointgym.training.records import MAX_SEED

    if args.seed is None:
        args.seed = 0
    for seed in [args.seed] if args.seeds is None else args.seeds:
        if not 0 <= seed <= MAX_SEED:
            raise CLIError(f"--seed must be a whole number in [0, {MAX_SEED}], got {seed}")


def _gain_trainer(algo: str) -> tuple:
    """``(load_config, with_timesteps, trainer, options)`` of a gain policy's trainer: the CMA-ES
    search or PPO on the episode's gain; ``options`` the flags it takes beyond the common ones."""
    if algo == "cma-es":
        from jointgym.training import cma_es

        return cma_es.load_es_config, cma_es.with_timesteps, cma_es.train_es, ()
    from jointgym.training.ppo import gain as ppo_gain

    return ppo_gain.load_ppo_gain_config, ppo_gain.with_timesteps, ppo_gain.train_ppo_gain, ("torch_threads",)


def run_gain(args: argparse.Namespace) -> int:
    """``--algo cma-es`` or ``ppo-gain``: a gain policy's trainer (``jointgym.training.cma_es``,
    ``jointgym.training.ppo.gain``), one run or one per seed; the options of the zoo-format
    PPO trainer are refused by name."""
    from jointgym.training.entries import ConfigError

    load_config, with_timesteps, trainer, takes = _gain_trainer(args.algo)
    sets = "population, episodes, eval_every" if args.algo == "cma-es" else "n_envs, updates, eval_every"
    ppo_only = (("--n-envs", args.n_envs), ("--resume", args.resume), ("--eval-freq", args.eval_freq),
                ("--checkpoint-freq", args.checkpoint_freq),
                *((("--torch-threads", args.torch_threads),) if "torch_threads" not in takes else ()))
    for flag, value in ppo_only:
        if value is not None:
            raise CLIError(f"{flag} is an option of --algo ppo; a {args.algo} config sets {sets}")
    options: dict = {"progress_bar": not args.no_progress}
    if "torch_threads" in takes:
        options["torch_threads"] = _torch_threads(args.torch_threads)
    try:
        config = load_config(args.config, args.env)
        if args.timesteps is not None:
            config = with_timesteps(config, check.positive_int("timesteps", args.timesteps))
    except ConfigError as error:
        raise CLIError(str(error)) from None
    jobs = processes("jobs", args.jobs)
    if jobs > 1 and args.seeds is None:
        raise CLIError("--jobs needs --seeds (one process per seed)")
    run_dir = _out_dir(args, config, None)
    try:
        with _marked_if_failed(run_dir):
            if args.seeds is not None:
                from jointgym.training.seeds import train_seeds

                run_dir.mkdir(parents=True, exist_ok=True)
                summary = train_seeds(config, run_dir, args.seeds, jobs, trainer=trainer, **options)
                _print_seeds(summary, run_dir, "best_validation_J")  # the saved policy is the best one
                return 0
            meta = trainer(config, run_dir, seed=args.seed, **options)
    except (ConfigError, ValueError) as error:
        raise CLIError(str(error)) from None
    except KeyboardInterrupt:
        return 130
    rounds = f"{meta['generations']} generations" if args.algo == "cma-es" else f"{meta['updates']} updates"
    print(f"trained {rounds} ({meta['timesteps']} steps) in {meta['wall_time_s']:.0f} s: validation J = "
          f"{meta['validation_J']:.4f} (paper law {meta['paper_validation_J']:.4f}) -> {run_dir}")
    return 0
