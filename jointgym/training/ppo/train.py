"""Train PPO on the batched SB3 adapter: observation normalisation, an action parametrisation,
validation ``J`` during training, checkpoints, TensorBoard, resume and clean Ctrl-C.

A run folder ``runs/<env>_<n>/`` holds ``config.yml`` (the hyperparameters used), ``policy.json``
(env id and kwargs, action parametrisation, network, seed, package version, git commit,
timesteps, wall time, validation J), ``weights.pt`` and ``obs_stats.npz`` (the policy as data,
``jointgym.agents.trained``: what the evaluator loads), SB3's own ``model.zip`` and
``vecnormalize.pkl`` (pickles, read only by ``--resume``, which trusts the folder), ``eval.csv``
(the learning curve), ``learning_curve.png``, ``checkpoints/``, ``best/`` and ``tb/``
(TensorBoard). Every checkpoint holds the same policy files.

Nothing is written before the environments and the model are built, so a config that SB3 or
the environment refuses leaves no folder behind; a run that fails while learning reports one
line (``TrainingError``).
"""

from __future__ import annotations

import csv
import json
import os
import sys
import time
from collections.abc import Callable
from dataclasses import asdict
from pathlib import Path
from typing import Any

import numpy as np
import yaml

from jointgym.agents.trained import (
    META_FILE,
    OBS_STATS_FILE,
    WEIGHTS_FILE,
    NetworkSpec,
    TrainedPolicy,
    write_obs_stats,
    write_weights,
)
from jointgym.jsonio import dumps
from jointgym.training.entries import ConfigError
from jointgym.training.ppo.config import TrainConfig
from jointgym.training.records import (
    MODEL_FILE,
    NORMALIZE_FILE,
    git_commit,
    plot_learning_curve,
    start_run_folder,
    validation_set,
)

#: the columns of ``eval.csv``: environment steps, validation J, wall time [s]
EVAL_HEADER = "timesteps,validation_J,wall_s\n"
#: torch threads while training unless told otherwise: torch's default (one per core) stalls
#: small-network PPO 5-10x on a 2-core machine
DEFAULT_TORCH_THREADS = 1


class TrainingError(RuntimeError):
    """Training failed after it started (one line: the step and the cause)."""


def next_run_dir(root: Path, env_id: str) -> Path:
    """``root/<env>_<n>`` with the first unused ``n`` (zoo's convention)."""
    name = env_id.split("/")[-1]
    n = 1
    while (root / f"{name}_{n}").exists():
        n += 1
    return root / f"{name}_{n}"


def build_env(config: TrainConfig, n_envs: int, seed: int) -> tuple[Any, Any]:
    """The SB3 VecEnv stack: batched adapter -> reading memory (with ``frame_stack``) -> action
    parametrisation (held for ``repeat`` periods) -> VecMonitor -> VecNormalize."""
    from stable_baselines3.common.vec_env import VecMonitor, VecNormalize

    from jointgym.agents.actions import action_map_for
    from jointgym.envs import make_sb3_vec_env
    from jointgym.training.ppo.action_wrappers import VecActionParametrization

    base = make_sb3_vec_env(config.env_id, n_envs, seed=seed, **config.env_kwargs)
    action_map = action_map_for(base, config.action)
    venv = base
    if config.frame_stack:  # under the action's repeat: the memory takes every period's readings
        from jointgym.agents.networks import ASYMMETRIC_NAME
        from jointgym.training.ppo.memory_wrappers import VecReadingMemory

        venv = VecReadingMemory(venv, base, config.frame_stack, config.policy == ASYMMETRIC_NAME)
    venv = VecMonitor(VecActionParametrization(venv, action_map, base, config.action.get("repeat", 1),
                                               config.action.get("reward_scale", 1.0),
                                               config.action.get("lqr_shaping", 0.0)))
    normalize = {"gamma": config.algo_kwargs.get("gamma", 0.99), **config.normalize}
    venv = VecNormalize(venv, **normalize)
    return venv, base


def policy_kwargs_of(config: TrainConfig, base: Any) -> dict[str, Any]:
    """The config's ``policy_kwargs``, with the asymmetric critic's count of privileged entries."""
    from jointgym.agents.networks import ASYMMETRIC_NAME
    from jointgym.training.ppo.memory_wrappers import privileged_size

    if config.policy == ASYMMETRIC_NAME:
        return {**config.policy_kwargs, "privileged": privileged_size(base)}
    return dict(config.policy_kwargs)


def network_spec(config: TrainConfig, observation_shape: tuple[int, ...], policy_kwargs: dict[str, Any],
                 action_size: int = 1) -> NetworkSpec:
    """The network a config builds, as the policy description records it."""
    return NetworkSpec(config.policy, policy_kwargs, bool(config.algo_kwargs.get("use_sde", False)),
                       tuple(int(n) for n in observation_shape), int(action_size), config.algo)


def _meta(config: TrainConfig, seed: int, network: NetworkSpec, extra: dict[str, Any]) -> dict[str, Any]:
    from importlib.metadata import version

    return {
        **({"algo": config.algo} if config.algo != "ppo" else {}),
        "env_id": config.env_id,
        "env_kwargs": config.env_kwargs,
        "action": config.action,
        "memory": {"frames": config.frame_stack, "privileged": network.policy_kwargs.get("privileged", 0)},
        "normalize": {"norm_obs": config.normalize.get("norm_obs", False)},
        "network": network.to_json(),
        "seed": seed,
        "config": config.raw,
        "jointgym_version": version("jointgym"),
        "git_commit": git_commit(),
        **extra,
    }


def _replace(path: Path, write: Any) -> None:
    """``write(tmp)``, then move ``tmp`` onto ``path``: a reader never sees half a file. If the
    writing fails (a full disk), the partial ``tmp`` is removed and ``TrainingError`` names
    ``path``."""
    tmp = path.with_name("tmp-" + path.name)
    try:
        write(tmp)
        os.replace(tmp, path)
    except OSError as error:
        tmp.unlink(missing_ok=True)
        raise TrainingError(f"{path}: cannot write ({error.strerror or error})") from None


def save_policy(folder: Path, network: Any, obs_stats: tuple | None, meta: dict[str, Any]) -> None:
    """The policy as data (``jointgym.agents.trained``): weights, statistics, description."""
    folder.mkdir(parents=True, exist_ok=True)
    _replace(folder / WEIGHTS_FILE, lambda path: write_weights(path, network))
    if obs_stats is not None:
        _replace(folder / OBS_STATS_FILE, lambda path: write_obs_stats(path, *obs_stats))
    _replace(folder / META_FILE, lambda path: path.write_text(dumps(meta)))


def obs_stats_of(venv: Any) -> tuple | None:
    """``(mean, var, clip_obs, epsilon)`` of a VecNormalize that normalises observations."""
    if not venv.norm_obs:
        return None
    return venv.obs_rms.mean.copy(), venv.obs_rms.var.copy(), float(venv.clip_obs), float(venv.epsilon)


def save_run(folder: Path, model: Any, venv: Any, meta: dict[str, Any]) -> None:
    """SB3's model and normalisation (for ``--resume``) and the policy as data beside them. A
    failed save leaves no folder it created empty (a retry is not refused for it)."""
    created = not folder.exists()
    folder.mkdir(parents=True, exist_ok=True)
    try:
        _replace(folder / MODEL_FILE, model.save)
        _replace(folder / NORMALIZE_FILE, lambda path: venv.save(str(path)))
        save_policy(folder, model.policy, obs_stats_of(venv), meta)
    except TrainingError:
        if created and not any(folder.iterdir()):
            folder.rmdir()
        raise


#: called after each validation with (timesteps, validation J); returning False stops training
ValidationHook = Callable[[int, float], bool]


#: SB3 SAC's own default of ``learning_starts``
SAC_LEARNING_STARTS = 100


def check_budget(config: TrainConfig) -> None:
    """``ConfigError`` for a budget the learner would not learn in: SAC's ``n_timesteps`` within
    its ``learning_starts`` (random actions only, no update)."""
    if config.algo != "sac":
        return
    starts = int(config.algo_kwargs.get("learning_starts", SAC_LEARNING_STARTS))
    if config.n_timesteps <= starts:
        raise ConfigError(f"n_timesteps {config.n_timesteps} is not above SAC's learning_starts {starts}: "
                          "SAC would never update its networks (more timesteps, or fewer learning_starts)")


def trim_curve(path: Path, timesteps: int) -> None:
    """Keep the rows of the learning curve ``path`` up to ``timesteps`` (a resumed checkpoint's)."""
    lines = path.read_text().splitlines()
    kept = [line for line in lines[1:] if line[:1].isdigit() and int(line.split(",")[0]) <= timesteps]
    _replace(path, lambda tmp: tmp.write_text("\n".join([EVAL_HEADER.strip(), *kept]) + "\n"))


def make_callback(run: Path, config: TrainConfig, venv: Any, meta_base: dict[str, Any], eval_freq: int,
                  checkpoint_freq: int, validation: Any, paper_J: float, started: float, resumed: bool,
                  on_validation: ValidationHook | None = None):
    from stable_baselines3.common.callbacks import BaseCallback

    class JointgymCallback(BaseCallback):
        """Validation J every ``eval_freq`` steps (logged, eval.csv, best model), checkpoints."""

        def __init__(self) -> None:
            super().__init__()
            self.best_J = np.inf
            if resumed and (run / "best" / META_FILE).is_file():
                self.best_J = json.loads((run / "best" / META_FILE).read_text()).get("validation_J", np.inf)
            self.last_J = np.nan
            self._next_eval = 0
            self._next_checkpoint = checkpoint_freq

        def _on_training_start(self) -> None:
            self._next_eval = self.num_timesteps
            self._next_checkpoint = self.num_timesteps + checkpoint_freq

        def validate(self) -> float:
            policy = TrainedPolicy(self.model, dict(meta_base), obs_stats_of(venv))
            J = float(validation.J(policy, config.env_kwargs).mean())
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


def build_model(config: TrainConfig, venv: Any, seed: int, run: Path, resume: Path | None,
                policy_kwargs: dict[str, Any]) -> Any:
    """The PPO (or SAC) model (resumed from SB3's files, which that trusts); ``ConfigError`` if SB3
    refuses the config."""
    from jointgym.training.ppo.config import ALGORITHMS

    learner = ALGORITHMS[config.algo]
    if resume is not None:
        try:
            return learner.load(resume / MODEL_FILE, env=venv, device="cpu", tensorboard_log=str(run / "tb"))
        except Exception as error:  # noqa: BLE001 - any failure to read it is a corrupt checkpoint
            raise ConfigError(f"--resume {resume}: SB3 cannot load {MODEL_FILE} "
                              f"({type(error).__name__})") from None
    from jointgym.agents.networks import network_class

    network = network_class(config.policy) if config.algo == "ppo" else config.policy
    try:
        return learner(network, venv, seed=seed, device="cpu", verbose=0, tensorboard_log=str(run / "tb"),
                       policy_kwargs=dict(policy_kwargs), **config.algo_kwargs)
    except (TypeError, ValueError, AssertionError) as error:
        message = str(error).strip().splitlines()[0] if str(error).strip() else type(error).__name__
        raise ConfigError(f"config: {config.algo.upper()} refuses the hyperparameters ({message})") from None


def train(
    config: TrainConfig,
    run: Path,
    seed: int = 0,
    resume: Path | None = None,
    eval_freq: int = 50_000,
    checkpoint_freq: int = 200_000,
    progress_bar: bool = True,
    torch_threads: int = DEFAULT_TORCH_THREADS,
    on_validation: ValidationHook | None = None,
) -> dict[str, Any]:
    """Train (or resume) a run; returns its metadata. Ctrl-C saves a checkpoint and re-raises.

    :param torch_threads: torch's intra-op threads while training (default one)
    :param on_validation: called after each validation J (``jointgym sweep`` reports it to Optuna);
        returning False stops training early (a pruned trial), the run is saved as usual
    :raises ConfigError: before anything is written, if the env or SB3 refuses the config
    :raises TrainingError: if learning fails (after the run folder was created)
    """
    import torch
    from stable_baselines3.common.callbacks import CallbackList
    from stable_baselines3.common.vec_env import VecNormalize

    from jointgym.training.ppo.teacher import TeacherCallback

    check_budget(config)
    torch.set_num_threads(torch_threads)
    try:
        venv, base = build_env(config, config.n_envs, seed)
    except (TypeError, ValueError) as error:
        raise ConfigError(f"config env_kwargs {config.env_kwargs}: {error}") from None
    if resume is not None:
        try:
            venv = VecNormalize.load(str(resume / NORMALIZE_FILE), venv.venv)
        except Exception as error:  # noqa: BLE001
            raise ConfigError(f"--resume {resume}: SB3 cannot load {NORMALIZE_FILE} "
                              f"({type(error).__name__})") from None
    policy_kwargs = policy_kwargs_of(config, base)
    model = build_model(config, venv, seed, run, resume, policy_kwargs)
    done_before = int(model.num_timesteps) if resume is not None else 0
    if resume is not None and done_before >= config.n_timesteps:
        raise ConfigError(f"--resume {resume}: the run is at {done_before} steps, its budget is "
                          f"{config.n_timesteps}: nothing to train (give --timesteps above {done_before})")
    validation = validation_set(config.env_id, env_kwargs=config.env_kwargs)
    paper_J = validation.paper_J(config.env_kwargs)
    meta_base: dict[str, Any] = {}
    teacher = None
    if config.teacher is not None and resume is None:  # a resumed run has had its teacher
        def validate_student() -> float:
            policy = TrainedPolicy(model, dict(meta_base), obs_stats_of(venv))
            return float(validation.J(policy, config.env_kwargs).mean())

        teacher = TeacherCallback(config.env_id, validate_student, **config.teacher)
        try:
            teacher.prepare(venv)
        except ValueError as error:
            raise ConfigError(f"config key 'callback': {error}") from None
    if resume is None:
        start_run_folder(run)
    else:
        run.mkdir(parents=True, exist_ok=True)
    (run / "config.yml").write_text(yaml.safe_dump({config.env_id: config.raw}, sort_keys=False))
    network = network_spec(config, venv.observation_space.shape, policy_kwargs, venv.action_space.shape[0])
    meta_base.update(_meta(config, seed, network,
                           {"validation_set": validation.description,
                            "paper_validation_J": paper_J}))
    started = time.perf_counter()
    if resume is None or not (run / "eval.csv").exists():
        (run / "eval.csv").write_text(EVAL_HEADER)  # a fresh run's learning curve: its header only
    else:  # the curve up to the checkpoint: a second resume from it does not repeat rows
        trim_curve(run / "eval.csv", done_before)
    callback = make_callback(run, config, venv, meta_base, eval_freq, checkpoint_freq, validation,
                             paper_J, started, resume is not None, on_validation)
    remaining = max(config.n_timesteps - done_before, 0)
    callbacks: Any = callback if teacher is None else CallbackList([teacher, callback])
    interrupted = False
    try:
        model.learn(remaining, callback=callbacks, reset_num_timesteps=resume is None,
                    progress_bar=progress_bar, tb_log_name=config.algo)
    except KeyboardInterrupt:
        interrupted = True
    except Exception as error:  # noqa: BLE001 - reported as one line, the run folder kept
        reason = str(error).strip().splitlines()[0][:200] if str(error).strip() else ""
        venv.close()
        raise TrainingError(f"training failed at step {model.num_timesteps} ({type(error).__name__}"
                            f"{': ' + reason if reason else ''}); {run} holds what it wrote") from None
    wall = time.perf_counter() - started
    steps_done = int(model.num_timesteps) - done_before
    final_J = callback.validate() if not interrupted else callback.last_J
    meta = {**meta_base, "timesteps": int(model.num_timesteps), "wall_time_s": wall,
            "steps_per_second": steps_done / wall if wall > 0 else None,
            "torch_threads": torch.get_num_threads(),
            "final_validation_J": final_J, "best_validation_J": callback.best_J,
            "interrupted": interrupted, "hyperparameters": asdict(config) | {"raw": None}}
    if teacher is not None:
        meta["teacher"] = {"options": teacher.options, "rounds": teacher.history}
    target = run / "checkpoints" / f"interrupted_{model.num_timesteps}" if interrupted else run
    save_run(target, model, venv, meta)
    if any(line[:1].isdigit() for line in (run / "eval.csv").read_text().splitlines()):
        plot_learning_curve(run, paper_J)
    venv.close()
    if interrupted:
        print(f"interrupted: checkpoint saved to {target} (resume with --resume {target})", file=sys.stderr)
        raise KeyboardInterrupt
    return meta
