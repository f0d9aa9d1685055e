"""Train PPO on the batched SB3 adapter: observation normalisation, an action parametrisation,
validation ``J`` during training, checkpoints, TensorBoard, resume and clean Ctrl-C.

A run folder ``runs/<env>_<n>/`` holds ``config.yml`` (the hyperparameters used), ``policy.json``
(env id and kwargs, action parametrisation, seed, package version, git commit, timesteps, wall
time, validation J), ``model.zip``, ``vecnormalize.pkl``, ``eval.csv`` (the learning curve),
``learning_curve.png``, ``checkpoints/`` and ``tb/`` (TensorBoard).
"""

from __future__ import annotations

import csv
import json
import os
import subprocess
import sys
import time
from collections.abc import Callable
from dataclasses import asdict
from pathlib import Path
from typing import Any

import numpy as np
import yaml

from jointgym.dynamics.paper_values import PAPER_K2
from jointgym.training.config import ConfigError, TrainConfig
from jointgym.training.policy import META_FILE, MODEL_FILE, NORMALIZE_FILE, TrainedPolicy

VALIDATION_SPEC = "random:16"
VALIDATION_SEED = 7


def git_commit() -> str | None:
    try:
        return subprocess.run(
            ["git", "rev-parse", "HEAD"], capture_output=True, text=True, check=True,
            cwd=Path(__file__).resolve().parent,
        ).stdout.strip()
    except (OSError, subprocess.CalledProcessError):
        return None


def next_run_dir(root: Path, env_id: str) -> Path:
    """``root/<env>_<n>`` with the first unused ``n`` (zoo's convention)."""
    name = env_id.split("/")[-1]
    n = 1
    while (root / f"{name}_{n}").exists():
        n += 1
    return root / f"{name}_{n}"


def build_env(config: TrainConfig, n_envs: int, seed: int) -> tuple[Any, Any]:
    """The SB3 VecEnv stack: batched adapter -> action parametrisation -> VecNormalize."""
    from stable_baselines3.common.vec_env import VecMonitor, VecNormalize

    from jointgym.envs import make_sb3_vec_env
    from jointgym.training.actions import ActionMap, VecActionParametrization, map_params

    base = make_sb3_vec_env(config.env_id, n_envs, seed=seed, **config.env_kwargs)
    action_map = ActionMap(
        config.action["kind"], base.system, base.N_max, base.dt, **map_params(config.action)
    )
    venv = VecMonitor(VecActionParametrization(base, action_map, base, config.action.get("repeat", 1),
                                               config.action.get("reward_scale", 1.0),
                                               config.action.get("lqr_shaping", 0.0)))
    normalize = {"gamma": config.ppo_kwargs.get("gamma", 0.99), **config.normalize}
    venv = VecNormalize(venv, **normalize)
    return venv, base


def _meta(config: TrainConfig, seed: int, extra: dict[str, Any]) -> dict[str, Any]:
    from jointgym import __version__

    return {
        "env_id": config.env_id,
        "env_kwargs": config.env_kwargs,
        "action": config.action,
        "normalize": {"norm_obs": config.normalize.get("norm_obs", False)},
        "seed": seed,
        "config": config.raw,
        "jointgym_version": __version__,
        "git_commit": git_commit(),
        **extra,
    }


def save_run(folder: Path, model: Any, venv: Any, meta: dict[str, Any]) -> None:
    """Model, normalisation statistics and metadata, written to a temporary name then moved."""
    folder.mkdir(parents=True, exist_ok=True)
    model.save(folder / ("tmp-" + MODEL_FILE))
    os.replace(folder / ("tmp-" + MODEL_FILE), folder / MODEL_FILE)
    venv.save(str(folder / ("tmp-" + NORMALIZE_FILE)))
    os.replace(folder / ("tmp-" + NORMALIZE_FILE), folder / NORMALIZE_FILE)
    (folder / META_FILE).write_text(json.dumps(meta, indent=2, default=str) + "\n")


#: called after each validation with (timesteps, validation J); returning False stops training
ValidationHook = Callable[[int, float], bool]


def make_callback(run: Path, config: TrainConfig, venv: Any, meta_base: dict[str, Any], eval_freq: int,
                  checkpoint_freq: int, validation: list, paper_J: float, started: float,
                  on_validation: ValidationHook | None = None):
    from stable_baselines3.common.callbacks import BaseCallback

    from jointgym.evaluation.rollout import rollout

    class JointgymCallback(BaseCallback):
        """Validation J every ``eval_freq`` steps (logged, eval.csv, best model), checkpoints."""

        def __init__(self) -> None:
            super().__init__()
            self.best_J = np.inf
            if (run / "best" / META_FILE).is_file():
                self.best_J = json.loads((run / "best" / META_FILE).read_text()).get("validation_J", np.inf)
            self.last_J = np.nan
            self._next_eval = 0
            self._next_checkpoint = checkpoint_freq

        def _on_training_start(self) -> None:
            self._next_eval = self.num_timesteps
            self._next_checkpoint = self.num_timesteps + checkpoint_freq

        def validate(self) -> float:
            stats = None
            if venv.norm_obs:
                stats = (venv.obs_rms.mean.copy(), venv.obs_rms.var.copy(), venv.clip_obs, venv.epsilon)
            policy = TrainedPolicy(self.model, dict(meta_base), stats)
            J = float(rollout(policy, validation, config.env_kwargs).metrics["J"].mean())
            self.logger.record("eval/J", J)
            self.logger.record("eval/J_over_paper", J / paper_J)
            with open(run / "eval.csv", "a", newline="") as handle:
                wall = time.perf_counter() - started
                csv.writer(handle).writerow([self.num_timesteps, f"{J:.6g}", f"{wall:.1f}"])
            if J < self.best_J:
                self.best_J = J
                save_run(run / "best", self.model, venv,
                         {**meta_base, "timesteps": self.num_timesteps, "validation_J": J})
            self.last_J = J
            self.keep_going = on_validation is None or on_validation(self.num_timesteps, J)
            return J

        def _on_step(self) -> bool:
            if self.num_timesteps >= self._next_eval:
                self.validate()
                self._next_eval += eval_freq
                if not self.keep_going:
                    return False
            if self.num_timesteps >= self._next_checkpoint:
                save_run(run / "checkpoints" / f"step_{self.num_timesteps}", self.model, venv,
                         {**meta_base, "timesteps": self.num_timesteps})
                self._next_checkpoint += checkpoint_freq
            return True

    return JointgymCallback()


def plot_learning_curve(run: Path, paper_J: float) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    rows = np.loadtxt(run / "eval.csv", delimiter=",", ndmin=2)
    fig, ax = plt.subplots(figsize=(7, 4))
    ax.plot(rows[:, 0], rows[:, 1], marker="o", ms=3, label="PPO (validation set)")
    ax.axhline(paper_J, color="k", ls="--", label=f"paper law K2 = {PAPER_K2:g}")
    ax.set_xlabel("timesteps")
    ax.set_ylabel("validation J (mean energy fraction)")
    ax.set_yscale("log")
    ax.grid(alpha=0.3, which="both")
    ax.legend()
    fig.tight_layout()
    fig.savefig(run / "learning_curve.png", dpi=90)
    plt.close(fig)


def train(
    config: TrainConfig,
    run: Path,
    seed: int = 0,
    resume: Path | None = None,
    eval_freq: int = 50_000,
    checkpoint_freq: int = 200_000,
    progress_bar: bool = True,
    on_validation: ValidationHook | None = None,
) -> dict[str, Any]:
    """Train (or resume) a run; returns its metadata. Ctrl-C saves a checkpoint and re-raises.

    :param on_validation: called after each validation J (``jointgym sweep`` reports it to Optuna);
        returning False stops training early (a pruned trial), the run is saved as usual
    """
    import torch
    from stable_baselines3 import PPO
    from stable_baselines3.common.vec_env import VecNormalize

    from jointgym.agents.specs import parse_policy
    from jointgym.evaluation.rollout import rollout
    from jointgym.evaluation.scenarios import parse_scenario

    torch.set_num_threads(1)
    try:
        venv, _ = build_env(config, config.n_envs, seed)
    except (TypeError, ValueError) as error:
        raise ConfigError(f"config env_kwargs {config.env_kwargs}: {error}") from None
    run.mkdir(parents=True, exist_ok=True)
    (run / "config.yml").write_text(yaml.safe_dump({config.env_id: config.raw}, sort_keys=False))
    validation = parse_scenario(VALIDATION_SPEC, VALIDATION_SEED)
    paper_J = float(rollout(parse_policy("paper"), validation, config.env_kwargs).metrics["J"].mean())
    done_before = 0
    if resume is not None:
        venv = VecNormalize.load(str(resume / NORMALIZE_FILE), venv.venv)
        model = PPO.load(resume / MODEL_FILE, env=venv, device="cpu",
                         tensorboard_log=str(run / "tb"))
        done_before = int(model.num_timesteps)
    else:
        from jointgym.training.networks import POLICY_NAME, EnergyScaledValuePolicy

        policy = EnergyScaledValuePolicy if config.policy == POLICY_NAME else config.policy
        model = PPO(
            policy, venv, seed=seed, device="cpu", verbose=0, tensorboard_log=str(run / "tb"),
            policy_kwargs=config.policy_kwargs, **config.ppo_kwargs,
        )
    meta_base = _meta(config, seed, {"validation_set": f"{VALIDATION_SPEC} seed {VALIDATION_SEED}",
                                     "paper_validation_J": paper_J})
    started = time.perf_counter()
    if not (run / "eval.csv").exists():
        (run / "eval.csv").write_text("")
    callback = make_callback(run, config, venv, meta_base, eval_freq, checkpoint_freq, validation,
                             paper_J, started, on_validation)
    remaining = max(config.n_timesteps - done_before, 0)
    interrupted = False
    try:
        model.learn(remaining, callback=callback, reset_num_timesteps=resume is None,
                    progress_bar=progress_bar, tb_log_name="ppo")
    except KeyboardInterrupt:
        interrupted = True
    wall = time.perf_counter() - started
    steps_done = int(model.num_timesteps) - done_before
    final_J = callback.validate() if not interrupted else callback.last_J
    meta = {**meta_base, "timesteps": int(model.num_timesteps), "wall_time_s": wall,
            "steps_per_second": steps_done / wall if wall > 0 else None,
            "final_validation_J": final_J, "best_validation_J": callback.best_J,
            "interrupted": interrupted, "hyperparameters": asdict(config) | {"raw": None}}
    target = run / "checkpoints" / f"interrupted_{model.num_timesteps}" if interrupted else run
    save_run(target, model, venv, meta)
    if (run / "eval.csv").stat().st_size:
        plot_learning_curve(run, paper_J)
    venv.close()
    if interrupted:
        print(f"interrupted: checkpoint saved to {target} (resume with --resume {target})", file=sys.stderr)
        raise KeyboardInterrupt
    return meta
