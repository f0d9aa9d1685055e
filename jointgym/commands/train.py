"""``jointgym train``: PPO on the batched environments from a zoo-format config."""

from __future__ import annotations

import argparse
import json
from pathlib import Path

from jointgym.commands.common import CLIError
from jointgym.dynamics import validation as check

DEFAULT_ENV = "jointgym/TwoBeam-v0"
RUN_MARKERS = ("policy.json", "model.zip", "config.yml", "eval.csv")


def _count(text: str) -> int:
    """An integer count, also written like 2e5."""
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a whole number, got {text!r}") from None
    if not value.is_integer():
        raise argparse.ArgumentTypeError(f"expected a whole number, got {text!r}")
    return int(value)


def add_parser(subparsers: argparse._SubParsersAction, name: str) -> None:
    p = subparsers.add_parser(
        name,
        help="train PPO (stable-baselines3) on the batched environments",
        description="Train PPO from an rl-baselines3-zoo format config (default: the shipped "
        "jointgym/training/configs/ppo.yml) into runs/<env>_<n>/ (or --out).",
    )
    p.add_argument("--config", default=None, help="YAML hyperparameters keyed by env id")
    p.add_argument("--env", default=DEFAULT_ENV, help=f"env id (default {DEFAULT_ENV})")
    p.add_argument("--timesteps", type=_count, default=None, help="total timesteps, e.g. 2e5 (config)")
    p.add_argument("--n-envs", type=int, default=None, help="parallel envs (default: config)")
    p.add_argument("--seed", type=int, default=0, help="seed of PPO and the envs (default 0)")
    p.add_argument("--out", default=None, help="run folder (default runs/<env>_<n>/)")
    p.add_argument("--resume", default=None, metavar="CHECKPOINT", help="continue from a checkpoint folder")
    p.add_argument("--force", action="store_true", help="train into a folder that already holds a run")
    p.add_argument("--eval-freq", type=int, default=50_000, help="validation J every N steps (50000)")
    p.add_argument("--checkpoint-freq", type=int, default=200_000, help="checkpoint every N steps (200000)")
    p.add_argument("--no-progress", action="store_true", help="no progress bar")
    p.set_defaults(func=run)


def _check_resume(checkpoint: Path, config) -> None:
    meta_path = checkpoint / "policy.json"
    needed = ("policy.json", "model.zip", "vecnormalize.pkl")
    if not all((checkpoint / name).is_file() for name in needed):
        raise CLIError(f"--resume {checkpoint}: not a checkpoint (needs {', '.join(needed)})")
    try:
        meta = json.loads(meta_path.read_text())
    except json.JSONDecodeError:
        raise CLIError(f"--resume {checkpoint}: policy.json is corrupt") from None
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


def run(args: argparse.Namespace) -> int:
    from jointgym.training.config import ConfigError, load_config
    from jointgym.training.train import next_run_dir, train

    try:
        config = load_config(args.config, args.env)
    except ConfigError as error:
        raise CLIError(str(error)) from None
    if args.timesteps is not None:
        config.n_timesteps = check.positive_int("timesteps", args.timesteps)
    if args.n_envs is not None:
        config.n_envs = check.positive_int("n-envs", args.n_envs)
    eval_freq = check.positive_int("eval-freq", args.eval_freq)
    checkpoint_freq = check.positive_int("checkpoint-freq", args.checkpoint_freq)
    resume = Path(args.resume) if args.resume else None
    if resume is not None:
        _check_resume(resume, config)
        if resume.parent.name == "checkpoints":
            default_run = resume.parents[1]
        elif resume.name == "best":
            default_run = resume.parent
        else:
            default_run = resume
    if args.out:
        run_dir = Path(args.out)
    elif resume is not None:
        run_dir = default_run
    else:
        run_dir = next_run_dir(Path("runs"), config.env_id)
    if run_dir.exists() and not run_dir.is_dir():
        raise CLIError(f"--out {run_dir}: exists and is not a folder")
    holds_run = run_dir.is_dir() and any((run_dir / m).exists() for m in RUN_MARKERS)
    own_run = resume is not None and run_dir.resolve() == default_run.resolve()
    if holds_run and not own_run and not args.force:
        hint = "it is not the checkpoint's own run" if resume is not None else "pass --resume CHECKPOINT"
        raise CLIError(f"--out {run_dir}: already holds a run ({hint}); pass --force to train into it")
    try:
        meta = train(config, run_dir, seed=args.seed, resume=resume, eval_freq=eval_freq,
                     checkpoint_freq=checkpoint_freq, progress_bar=not args.no_progress)
    except ConfigError as error:
        raise CLIError(str(error)) from None
    except KeyboardInterrupt:
        return 130
    print(f"trained {meta['timesteps']} steps in {meta['wall_time_s']:.0f} s "
          f"({meta['steps_per_second']:.0f} steps/s): validation J = {meta['final_validation_J']:.4f} "
          f"(paper law {meta['paper_validation_J']:.4f}) -> {run_dir}")
    return 0
