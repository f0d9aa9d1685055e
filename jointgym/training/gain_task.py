"""What every trainer of the gain policy (:mod:`jointgym.agents.gain`) shares: the task, memory and
validation settings of its config, the episodes it draws, its K-law start and its training curve.

The trainers are CMA-ES (:mod:`jointgym.training.cma_es`) and PPO on the gain
(:mod:`jointgym.training.ppo.gain`).
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace
from typing import Any

import numpy as np

from jointgym.agents.gain import OBSERVERS, GainPolicy, initial_weights, slip_rate_row
from jointgym.training.entries import ConfigError


@dataclass(frozen=True)
class GainTrainingConfig:
    """What every trainer of the gain policy reads: the task, the policy's memory (``frames``,
    ``filters``, ``observer``) and the validation, with the entry as written (``raw``)."""

    env_id: str
    env_kwargs: dict[str, Any]
    frames: int = 8
    #: the policy's filter bank, time constants [control periods] (:mod:`jointgym.agents.gain`)
    filters: tuple[float, ...] = ()
    #: the policy's observer features (``"kalman"``: the nominal model's Kalman estimate), or None
    observer: str | None = None
    #: validate every this many generations or updates
    eval_every: int = 10
    #: episodes of the validation set (``random:<n>`` seed 7; 16 is PPO's validation set)
    validation_episodes: int = 16
    raw: dict[str, Any] = field(default_factory=dict)
    #: control steps of one episode (``T / dt`` of the environment ``env_kwargs`` make)
    episode_steps: int = 1000

def check_gain_key(key: str, value: Any) -> Any:
    """The keys every gain policy trainer's config takes: ``env_kwargs`` (a mapping) and
    ``observer`` (one of :data:`~jointgym.agents.gain.OBSERVERS` or null); ``ConfigError``
    naming the key otherwise."""
    if key == "env_kwargs" and not isinstance(value, dict):
        raise ConfigError(f"config key 'env_kwargs' must be a mapping, got {value!r}")
    if key == "observer" and value not in (*OBSERVERS, None):
        raise ConfigError(f"config key 'observer' must be one of {', '.join(OBSERVERS)} or null, "
                          f"got {value!r}")
    return value

def episode_steps(env_kwargs: dict[str, Any], observer: str | None = None) -> int:
    """Control steps of an episode of the environment ``env_kwargs`` make; ``ConfigError`` naming
    the problem if the environment refuses them, its observation has no slip rate to read, or it
    has no readings for the ``observer`` to filter."""
    from jointgym.agents.observer import KalmanObserver
    from jointgym.evaluation.rollout import make_env
    try:
        probe = make_env(1, env_kwargs)
        slip_rate_row(probe)
        if observer is not None:
            KalmanObserver().bind(probe)
        probe.close()
    except (TypeError, ValueError) as error:
        raise ConfigError(f"config env_kwargs: {error}") from None
    return int(probe.max_episode_steps)

def draw_episodes(env_kwargs: dict[str, Any], n: int, rng: np.random.Generator
                  ) -> tuple[list, list[float] | None]:
    """``n`` scenarios drawn from the task's pulse distribution and, on a task with a
    ``mu_range``, their friction coefficients (None otherwise)."""
    from jointgym.dynamics.pulse import sample_pulses
    from jointgym.evaluation.scenarios import Scenario

    pulses = sample_pulses(rng, n)
    scenarios = [Scenario(f"generation#{i}", p) for i, p in enumerate(pulses)]
    mu_range = env_kwargs.get("mu_range")
    mu = None if mu_range is None else list(rng.uniform(mu_range[0], mu_range[1], n))
    return scenarios, mu

#: the scenarios on which an observer's feature scales are measured (neither the validation set nor the suite)
SCALE_SET = ("random:16", 3)


def observer_scale(template: GainPolicy, env_kwargs: dict[str, Any]) -> np.ndarray:
    """Each observer feature's scale: the rms of the estimated modal state under ``template``
    (its start, with zero weight on the features) on :data:`SCALE_SET`, over the rms of the
    slip-rate reading there, so that each feature varies as much as the rate reading does."""
    from jointgym.evaluation.rollout import rollout
    from jointgym.evaluation.scenarios import parse_scenario

    assert template.observer_scale is not None
    recorder = _FeatureRecorder(replace(template, observer_scale=np.ones_like(template.observer_scale)))
    rollout(recorder, parse_scenario(*SCALE_SET), env_kwargs)
    features, readings = np.concatenate(recorder.features), np.concatenate(recorder.readings)
    rate = readings @ recorder.rate_row / np.linalg.norm(recorder.rate_row)
    scale = np.sqrt(np.mean(features**2, axis=0)) / np.sqrt(np.mean(rate**2))
    if not np.all(np.isfinite(scale) & (scale > 0)):
        raise ValueError(f"an observer feature does not vary on the scale set: scales {scale}")
    return scale


class _FeatureRecorder:
    """A gain policy that records its observer features and its readings at every step."""

    def __init__(self, policy: GainPolicy) -> None:
        self.policy, self.env_kwargs = policy, policy.env_kwargs
        self.features: list[np.ndarray] = []
        self.readings: list[np.ndarray] = []

    def bind(self, env: Any) -> None:
        self.policy.bind(env)
        self.rate_row = slip_rate_row(env)[0]

    def predict(self, observation: np.ndarray, state: Any = None, episode_start: np.ndarray | None = None,
                deterministic: bool = True) -> tuple[np.ndarray, Any]:
        action, state = self.policy.predict(observation, state, episode_start, deterministic)
        self.readings.append(np.asarray(observation, dtype=float))
        self.features.append(self.policy.observer_features(state[1]))
        return action, state

class TrainingCurve:
    """The validation J of the search mean over training, and the best weights so far."""

    def __init__(self) -> None:
        self.rows: list[tuple[int, float]] = []
        self.best_J = np.inf
        self.best_weights: np.ndarray | None = None

    def record(self, timesteps: int, J: float, weights: np.ndarray) -> None:
        if not np.isfinite(J):
            raise ValueError(f"validation J is {J} at {timesteps} steps")
        self.rows.append((timesteps, J))
        if J < self.best_J:
            self.best_J, self.best_weights = J, weights.copy()


def start_policy(config: Any) -> tuple[GainPolicy, np.ndarray]:
    """The gain policy template of a config with ``env_kwargs``, ``frames``, ``filters`` and
    ``observer`` (with an observer, its feature scales measured under the start), and its K-law
    start ``x0`` (:func:`jointgym.agents.gain.initial_weights`)."""
    from jointgym.evaluation.rollout import make_env

    probe = make_env(1, config.env_kwargs)  # the kwargs were checked with the config
    row, readings = slip_rate_row(probe)
    states = probe.nominal_model.system.size if config.observer else 0
    probe.close()
    x0 = initial_weights(row, config.frames, len(config.filters), states)
    template = GainPolicy(x0, config.frames, readings, {}, config.filters,
                          np.ones(states) if config.observer else None)
    if config.observer:
        template = replace(template, observer_scale=observer_scale(template, config.env_kwargs))
    return template, x0
