"""PPO on the gain policy's weights: stable-baselines3's ``PPO`` deciding, once per episode, the
gain ``[w, u]`` of ``jointgym.agents.gain`` (``jointgym train --algo ppo-gain``).

Per-step PPO on the realistic tasks does not learn: one control period's action changes the
episode's ``J`` by far less than the disturbance does, so its per-step advantages are noise. Here
PPO's decision is the episode's gain, and the force is still recomputed from the readings every
control period by the gain law

    N = clip( G (w . z) sgn(u . z), 0, N_max ),     [w, u] = x0 + a                      [N]

with ``x0`` the K-law's weights (``K2 = K_REF``, ``jointgym.agents.gain.initial_weights``) and
``a`` PPO's action, drawn from its Gaussian policy at the episode's start (exploration in the
space of the law's parameters). The decision is taken before the first reading, so the actor's
input is a constant and its mean is a learned vector; it starts at zero, the K-law, exactly.

**Grouped episodes** (common random numbers inside one rollout): the ``n_envs`` episodes of a
rollout come in groups of ``group`` that share the pulse and the friction coefficient (the
readings' noise is drawn per episode, as the task draws it). ``GroupRolloutBuffer`` gives
each episode the advantage ``A_i = R_i - mean of R over the rest of its group`` (a leave-one-out
baseline: the others' actions do not depend on episode ``i``'s, so the policy gradient stays
unbiased), which cancels the disturbance out of the comparison; ``group: 1`` is SB3's own
``R - V`` with its critic. Each PPO update is SB3's clipped surrogate on these advantages.

The policy saved is the mean gain that scored best on the validation set (``random:<n>`` seed
7), in the gain policy's own ``policy.json`` (``algo: ppo``, ``law: gain``): evaluating it needs
neither torch nor stable-baselines3. Neither the training draws nor the validation set are the
standard suite.

On a several-joint task the action is every active joint's gain at once (a vector of
``2 x joints x frames x readings``), through ``jointgym.training.gain_task.GainProblem``.
"""

from __future__ import annotations

import sys
import time
from dataclasses import dataclass, replace
from functools import lru_cache
from importlib.metadata import version
from pathlib import Path
from typing import Any

import numpy as np
import yaml

from jointgym.agents.gain import GAIN_LAW, MAX_FRAMES
from jointgym.agents.trained import META_FILE
from jointgym.dynamics import libm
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

SHIPPED_PPO_GAIN_CONFIG = CONFIGS_DIR / "ppo-gain.yml"
#: ``algo`` of the policy file (the ``ppo`` spec loads it)
PPO_ALGO = "ppo"
#: the keys of a config entry and their allowed ranges (inclusive)
PPO_GAIN_RANGES: dict[str, tuple[type, float, float]] = {
    "frames": (int, 1, MAX_FRAMES),
    "n_envs": (int, 2, 16_384),
    "group": (int, 1, 1024),
    "updates": (int, 1, 100_000),
    "learning_rate": (float, 1e-8, 1.0),
    "n_epochs": (int, 1, 1000),
    "batch_size": (int, 2, 16_384),
    "clip_range": (float, 1e-6, 10.0),
    "target_kl": (float, 1e-8, 100.0),
    "log_std_init": (float, -20.0, 2.0),
    "eval_every": (int, 1, 100_000),
    "validation_episodes": (int, 1, 1024),
}
#: the columns of ``eval.csv``: environment steps, validation J, wall time [s], and the approximate KL
#: and clip fraction of the PPO update just before
EVAL_HEADER = "timesteps,validation_J,wall_s,approx_kl,clip_fraction\n"
#: the largest action entry (PPO's Box bound, in weight units; the start is 0)
ACTION_BOUND = 10.0


@dataclass(frozen=True)
class PPOGainConfig(GainTrainingConfig):
    """A validated ``ppo-gain`` config for one env id (keys of ``PPO_GAIN_RANGES``,
    ``observer``, ``learn_std``, and ``env_kwargs`` on top of those the id registers; no
    ``filters``)."""

    #: episodes per rollout (one PPO decision each), a multiple of ``group``
    n_envs: int = 1024
    #: episodes sharing one pulse and friction coefficient (1: none, the critic is the baseline)
    group: int = 2
    #: PPO updates (rollouts) of the run
    updates: int = 150
    learning_rate: float = 3e-3
    n_epochs: int = 5
    batch_size: int = 1024
    clip_range: float = 0.2
    target_kl: float | None = None
    #: log of the exploration's standard deviation at the start, per weight
    log_std_init: float = -1.6
    #: whether PPO learns that standard deviation (false: it stays at ``exp(log_std_init)``)
    learn_std: bool = True

    @property
    def timesteps(self) -> int:
        """Environment steps of the whole run (the validation rollouts not counted)."""
        return self.updates * self.n_envs * self.episode_steps


def parse_ppo_gain_config(data: Any, env_id: str | None = None) -> PPOGainConfig:
    """The entry of ``env_id`` (default the only one) of a parsed YAML config, checked key by key
    (``ConfigError`` naming the key)."""

    env_id, entry = config_entry(data, env_id)
    values: dict[str, Any] = {}
    for key, value in entry.items():
        if key in ("env_kwargs", "observer"):
            values[key] = check_gain_key(key, value)
        elif key == "learn_std":
            if not isinstance(value, bool):
                raise ConfigError(f"config key 'learn_std' must be true or false, got {value!r}")
            values[key] = value
        elif key == "target_kl" and value is None:
            values[key] = None
        elif key in PPO_GAIN_RANGES:
            values[key] = check_number(key, value, *PPO_GAIN_RANGES[key])
        elif key == "K2":
            values[key] = value  # a several-joint task's key, checked with the task
        else:
            task_keys = "learn_std, K2" if env_id in CHAIN_TASK_IDS else "observer, learn_std"
            raise ConfigError(f"config key {key!r} is unknown; allowed: env_kwargs, {task_keys}, "
                              f"{', '.join(PPO_GAIN_RANGES)}")
    config = PPOGainConfig(env_id=env_id, raw=dict(entry), **task_settings(env_id, entry, values), **values)
    if config.n_envs % config.group:
        raise ConfigError(f"config key 'n_envs' ({config.n_envs}) must be a multiple of 'group' "
                          f"({config.group})")
    if config.batch_size > config.n_envs:
        raise ConfigError(f"config key 'batch_size' ({config.batch_size}) must be at most 'n_envs' "
                          f"({config.n_envs}): one rollout holds n_envs decisions")
    return config


def load_ppo_gain_config(path: str | Path | None, env_id: str | None = None) -> PPOGainConfig:
    """Read and validate a ``ppo-gain`` YAML config (default: the shipped ``configs/ppo-gain.yml``)."""
    return parse_ppo_gain_config(read_yaml(Path(path) if path is not None else SHIPPED_PPO_GAIN_CONFIG),
                                 env_id)


def with_timesteps(config: PPOGainConfig, timesteps: int) -> PPOGainConfig:
    """``config`` with as many whole updates as come nearest ``timesteps`` environment steps (at
    least one; ``ConfigError`` beyond the ``updates`` range), recorded in ``raw``."""
    updates = max(1, round(timesteps / (config.n_envs * config.episode_steps)))
    high = PPO_GAIN_RANGES["updates"][2]
    if updates > high:
        raise ConfigError(f"--timesteps {timesteps} is {updates} PPO updates; at most {high:g}")
    return replace(config, updates=updates, raw={**config.raw, "updates": updates})


@lru_cache(maxsize=1)
def gain_episodes_class() -> type:
    """``GainEpisodes``, built on first use (stable-baselines3 is imported then, not when this
    module is: a config error answers before torch loads)."""
    from gymnasium import spaces
    from stable_baselines3.common.vec_env import VecEnv

    class GainEpisodes(VecEnv):
        """An SB3 VecEnv whose step is one whole episode per env under the gain ``x0 + action``:
        the observation is a constant (the decision is taken before the first reading), the
        reward the episode's ``-J``, every step ends the episode. Episodes come in groups of
        ``group`` that share their pulse and friction; the gain problem plays them
        (``grouped_J``)."""

        def __init__(self, problem: Any, n_envs: int, group: int, seed: int) -> None:
            self.problem, self.group = problem, group
            self.rng = np.random.default_rng(seed)
            self.render_mode = None
            observation = spaces.Box(-1.0, 1.0, (1,), np.float32)
            action = spaces.Box(-ACTION_BOUND, ACTION_BOUND, (len(problem.x0),), np.float32)
            super().__init__(n_envs, observation, action)
            self._actions: np.ndarray | None = None

        def reset(self) -> np.ndarray:
            return np.zeros((self.num_envs, 1), dtype=np.float32)

        def step_async(self, actions: np.ndarray) -> None:
            self._actions = np.asarray(actions, dtype=float)

        def step_wait(self):
            J = self.problem.grouped_J(self.problem.x0 + self._actions, self.group, self.rng)
            if not np.all(np.isfinite(J)):
                raise ValueError("an episode's J is not finite")
            obs = self.reset()
            infos = [{"terminal_observation": obs[i], "J": float(J[i])} for i in range(self.num_envs)]
            return obs, (-J).astype(np.float32), np.ones(self.num_envs, dtype=bool), infos

        def close(self) -> None:
            pass

        def get_attr(self, attr_name: str, indices: Any = None) -> list[Any]:
            return [getattr(self, attr_name)] * len(self._get_indices(indices))

        def set_attr(self, attr_name: str, value: Any, indices: Any = None) -> None:
            setattr(self, attr_name, value)

        def env_method(self, method_name: str, *args: Any, indices: Any = None, **kwargs: Any) -> list[Any]:
            raise AttributeError(f"GainEpisodes has no per-env method {method_name!r}")

        def env_is_wrapped(self, wrapper_class: type, indices: Any = None) -> list[bool]:
            return [False] * len(self._get_indices(indices))

    return GainEpisodes


@lru_cache(maxsize=1)
def group_rollout_buffer_class() -> type:
    """``GroupRolloutBuffer``, built on first use (as ``gain_episodes_class``)."""
    from stable_baselines3.common.buffers import RolloutBuffer

    class GroupRolloutBuffer(RolloutBuffer):
        """SB3's rollout buffer with leave-one-out group advantages (module docstring): envs
        ``g k .. g k + g - 1`` share one disturbance; ``group = 1`` keeps SB3's GAE."""

        def __init__(self, *args: Any, group: int = 1, **kwargs: Any) -> None:
            super().__init__(*args, **kwargs)
            self.group = group

        def compute_returns_and_advantage(self, last_values: Any, dones: np.ndarray) -> None:
            super().compute_returns_and_advantage(last_values, dones)
            if self.group == 1:
                return
            rewards = self.rewards.reshape(self.buffer_size, -1, self.group)
            others = (rewards.sum(axis=2, keepdims=True) - rewards) / (self.group - 1)
            self.advantages = (rewards - others).reshape(self.buffer_size, -1).astype(np.float32)

    return GroupRolloutBuffer


def mean_action(model: Any) -> np.ndarray:
    """The policy's deterministic action (its Gaussian's mean) at the constant observation,
    clipped to the action box as SB3 clips the actions the episodes are played with."""
    import torch

    obs = torch.zeros((1, 1), dtype=torch.float32)
    with torch.no_grad():
        mean = model.policy.get_distribution(obs).mode().numpy()[0].astype(float)
    return np.clip(mean, -ACTION_BOUND, ACTION_BOUND)


def build_model(config: PPOGainConfig, venv: Any, seed: int) -> Any:
    """SB3's PPO on the gain episodes: a linear actor on the constant input (its mean a learned
    vector, zero at the start), one decision per episode, gamma 1."""
    from stable_baselines3 import PPO

    model = PPO(
        "MlpPolicy", venv, n_steps=1, batch_size=config.batch_size, n_epochs=config.n_epochs,
        learning_rate=config.learning_rate, clip_range=config.clip_range, target_kl=config.target_kl,
        gamma=1.0, gae_lambda=1.0, ent_coef=0.0, seed=seed, device="cpu", verbose=0,
        rollout_buffer_class=group_rollout_buffer_class(), rollout_buffer_kwargs={"group": config.group},
        policy_kwargs={"net_arch": {"pi": [], "vf": []}, "log_std_init": config.log_std_init},
    )
    import torch

    with torch.no_grad():  # the K-law start exactly: a zero mean whatever the input
        model.policy.action_net.weight.zero_()
        model.policy.action_net.bias.zero_()
    model.policy.log_std.requires_grad_(config.learn_std)
    return model


def train_ppo_gain(config: PPOGainConfig, run: Path, seed: int = 0, progress_bar: bool = True,
                   torch_threads: int = 1, on_validation: Any = None) -> dict[str, Any]:
    """Train into ``run`` (module docstring); returns the policy's metadata.

    ``policy.json`` is the gain policy's file with ``algo: ppo`` and the run's record; beside it
    ``config.yml``, ``eval.csv`` (``EVAL_HEADER``, a row per validation, written as the run
    goes) and ``learning_curve.png``. Ctrl-C saves the best
    validated mean so far (``interrupted: true``) and is raised again.
    """
    import torch
    from stable_baselines3.common.callbacks import BaseCallback
    from tqdm import tqdm

    torch.set_num_threads(torch_threads)
    problem = gain_problem(config)
    x0 = problem.x0
    validate = problem.validate
    paper_J = problem.reference_J()
    venv = gain_episodes_class()(problem, config.n_envs, config.group, seed)
    model = build_model(config, venv, seed)
    per_update = config.n_envs * config.episode_steps
    curve = TrainingCurve()
    start_run_folder(run)
    (run / "eval.csv").write_text(EVAL_HEADER)

    def record(steps: int, weights: np.ndarray, wall: float, kl: float, clip: float) -> float:
        J = validate(weights)
        curve.record(steps, J, weights)
        with open(run / "eval.csv", "a") as handle:  # a row per validation: the run can be watched
            handle.write(f"{steps},{J!r},{wall:.1f},{kl:.4g},{clip:.4g}\n")  # nan: no update yet
        return J

    record(0, x0, 0.0, np.nan, np.nan)
    started = time.perf_counter()
    bar = tqdm(total=config.updates, desc=f"ppo-gain seed {seed}", unit="update", file=sys.stderr,
               disable=not progress_bar, leave=False)

    class Validation(BaseCallback):
        """After every update: the bar; every ``eval_every`` updates, the mean gain's validation J."""

        def __init__(self) -> None:
            super().__init__()
            self.rollouts = 0
            self.updates = 0
            self.keep_going = True

        def _on_step(self) -> bool:
            return self.keep_going

        def _on_rollout_start(self) -> None:
            self.rollouts += 1
            if self.rollouts > 1:  # SB3 updates after each rollout: the first has none before it
                self.after_update(self.rollouts - 1)

        def after_update(self, updates: int) -> None:
            self.updates = updates
            bar.update(1)
            if updates % config.eval_every == 0 or updates == config.updates:
                self.validate()

        def validate(self) -> None:
            steps = self.updates * per_update
            logs = self.model.logger.name_to_value  # the last update's statistics
            kl, clip = (float(logs.get(f"train/{key}", np.nan)) for key in ("approx_kl", "clip_fraction"))
            J = record(steps, x0 + mean_action(self.model), time.perf_counter() - started, kl, clip)
            bar.set_postfix_str(f"validation J {J:.4f} (best {curve.best_J:.4f})")
            if on_validation is not None and not on_validation(steps, J):
                self.keep_going = False

    callback = Validation()
    interrupted = False
    try:
        # SB3 counts decisions: one per episode; the last update's validation runs after learn
        model.learn(config.updates * config.n_envs, callback=callback)
        if callback.keep_going:
            callback.after_update(config.updates)
    except KeyboardInterrupt:
        interrupted = True
    finally:
        bar.close()
    wall = time.perf_counter() - started
    updates = callback.updates
    meta = {
        "algo": PPO_ALGO,
        "law": GAIN_LAW,
        "env_id": config.env_id,
        "env_kwargs": config.env_kwargs,
        **problem.policy_fields(curve.best_weights),
        "seed": seed,
        "config": config.raw,
        "jointgym_version": version("jointgym"),
        "stable_baselines3_version": version("stable-baselines3"),
        "git_commit": git_commit(),
        "updates": updates,
        "timesteps": updates * per_update,
        "wall_time_s": wall,
        "steps_per_second": updates * per_update / wall if wall > 0 else None,
        "torch_threads": torch.get_num_threads(),
        "validation_set": problem.validation_set,
        "paper_validation_J": paper_J,
        "validation_J": curve.best_J,
        "final_validation_J": curve.rows[-1][1],
        "best_validation_J": curve.best_J,
        "final_std": float(libm.exp(model.policy.log_std.detach().numpy()).mean()),
        "interrupted": interrupted,
    }
    (run / "config.yml").write_text(yaml.safe_dump({config.env_id: config.raw}, sort_keys=False))
    write_json(run / META_FILE, meta)
    plot_learning_curve(run, paper_J, label="PPO mean gain (validation set)")
    if interrupted:
        print(f"interrupted after {updates} updates: the best validated mean so far saved to {run}",
              file=sys.stderr)
        raise KeyboardInterrupt
    return meta
