"""What every trainer of the gain policy (``jointgym.agents.gain``) shares: the task, memory and
validation settings of its config, the episodes it draws, its K-law start and its training curve.

The trainers are CMA-ES (``jointgym.training.cma_es``) and PPO on the gain
(``jointgym.training.ppo.gain``). They see the task through a *gain problem*
(``GainProblem``): the gain law, on one joint or centralised over several. A problem gives
the K-law start ``x0`` (a flat weight vector), scores batches of weights on episodes it draws,
validates one weight vector, and writes the law's keys of ``policy.json``.
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace
from typing import Any

import numpy as np

from jointgym.agents.gain import OBSERVERS, GainPolicy, initial_weights, slip_rate_row, slip_rate_rows
from jointgym.dynamics.pulse import Pulse, sample_pulses
from jointgym.envs.task_env import is_several_joint, make_env, task_config
from jointgym.evaluation.scenarios import Scenario
from jointgym.training.entries import ConfigError, check_number, registered_kwargs
from jointgym.training.records import validation_set


@dataclass(frozen=True)
class GainTrainingConfig:
    """What every trainer of the gain policy reads: the task, the policy's memory (``frames``,
    ``filters``, ``observer``) and the validation, with the entry as written (``raw``)."""

    env_id: str
    env_kwargs: dict[str, Any]
    frames: int = 8
    #: the policy's filter bank, time constants [control periods] (``jointgym.agents.gain``)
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
    #: the several-joint tasks' gain scale ``K2`` [N/(m/s)] of the start, the collocated K-law
    #: (``jointgym.agents.gain``); None on the two-beam tasks (their start is ``K_REF``)
    K2: float | None = None

    @property
    def is_chain(self) -> bool:
        """Whether the task has several joints (the chain gain law is trained)."""
        from jointgym.envs.tasks import CHAIN_TASK_IDS

        return self.env_id in CHAIN_TASK_IDS

def check_gain_key(key: str, value: Any) -> Any:
    """The keys every gain policy trainer's config takes: ``env_kwargs`` (a mapping) and
    ``observer`` (one of ``OBSERVERS`` or null); ``ConfigError``
    naming the key otherwise."""
    if key == "env_kwargs" and not isinstance(value, dict):
        raise ConfigError(f"config key 'env_kwargs' must be a mapping, got {value!r}")
    if key == "observer" and value not in (*OBSERVERS, None):
        raise ConfigError(f"config key 'observer' must be one of {', '.join(OBSERVERS)} or null, "
                          f"got {value!r}")
    return value

#: config keys only a one-joint task takes, and only a several-joint task takes
ONE_JOINT_KEYS = ("filters", "observer", "common_noise")
CHAIN_KEYS = ("K2",)


def task_settings(env_id: str, entry: dict[str, Any], values: dict[str, Any]) -> dict[str, Any]:
    """The task part of a gain trainer's config: ``env_kwargs`` (the id's registered ones with
    the entry's on top), ``episode_steps`` and, on a several-joint task, ``K2``; ``ConfigError``
    for a key the task does not take (``filters``, ``observer``, ``common_noise`` are one-joint
    keys, ``K2`` a several-joint key)."""
    from jointgym.envs.tasks import CHAIN_TASK_IDS

    chain = env_id in CHAIN_TASK_IDS
    refused = [key for key in (ONE_JOINT_KEYS if chain else CHAIN_KEYS) if key in entry]
    if refused:
        kind = "one-joint (two-beam)" if chain else "several-joint (BeamChain)"
        raise ConfigError(f"config key {refused[0]!r} is for the {kind} tasks, not {env_id}")
    env_kwargs = {**registered_kwargs(env_id), **values.pop("env_kwargs", {})}
    if not chain:
        return {"env_kwargs": env_kwargs, "episode_steps": episode_steps(env_kwargs, values.get("observer"))}
    import gymnasium as gym

    from jointgym.agents.gain import DEFAULT_JOINTS_K2, K2_RANGE

    try:  # the native vector env the trainers play the episodes in
        probe = gym.make_vec(env_id, num_envs=1, vectorization_mode="vector_entry_point",
                             **entry.get("env_kwargs", {}))
    except (TypeError, ValueError) as error:
        raise ConfigError(f"config env_kwargs: {error}") from None
    steps = int(probe.batch.max_episode_steps)
    probe.close()
    return {"env_kwargs": env_kwargs, "episode_steps": steps,
            "K2": check_number("K2", values.pop("K2", DEFAULT_JOINTS_K2), float, *K2_RANGE)}


def episode_steps(env_kwargs: dict[str, Any], observer: str | None = None) -> int:
    """Control steps of an episode of the environment ``env_kwargs`` make; ``ConfigError`` naming
    the problem if the environment refuses them, its observation has no slip rate to read, or it
    has no readings for the ``observer`` to filter."""
    from jointgym.agents.observer import KalmanObserver
    try:
        probe = make_env(1, env_kwargs)
        slip_rate_row(probe)
        if observer is not None:
            KalmanObserver().bind(probe)
        probe.close()
    except (TypeError, ValueError) as error:
        raise ConfigError(f"config env_kwargs: {error}") from None
    return int(probe.max_episode_steps)

#: the scenarios on which an observer's feature scales are measured (neither the validation set nor the suite)
SCALE_SET = ("random:16", 3)


def observer_scale(template: GainPolicy, env_kwargs: dict[str, Any]) -> np.ndarray:
    """Each observer feature's scale: the rms of the estimated modal state under ``template``
    (its start, with zero weight on the features) on ``SCALE_SET``, over the rms of the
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


def start_policy(config: Any, task: str | None = None) -> tuple[GainPolicy, np.ndarray]:
    """The gain policy template of a config with ``env_kwargs``, ``frames``, ``filters`` and
    ``observer`` (with an observer, its feature scales measured under the start) and, on the
    several-joint ``task``, ``K2``; and its K-law start ``x0``
    (``jointgym.agents.gain.initial_weights``, flat)."""
    probe = make_env(1, config.env_kwargs, task)  # the kwargs were checked with the config
    if task is not None:
        rows = slip_rate_rows(probe)[0]
        probe.close()
        x0 = initial_weights(rows, config.frames)
        return GainPolicy(x0, config.frames, None, {}, K2=config.K2, joints=len(rows)), x0
    row, readings = slip_rate_row(probe)
    states = probe.nominal_model.system.size if config.observer else 0
    probe.close()
    x0 = initial_weights(row, config.frames, len(config.filters), states)
    template = GainPolicy(x0, config.frames, readings, {}, config.filters,
                          np.ones(states) if config.observer else None)
    if config.observer:
        template = replace(template, observer_scale=observer_scale(template, config.env_kwargs))
    return template, x0


def training_episodes(n: int, rng: np.random.Generator, task: str | None = None,
                      env_kwargs: dict | None = None) -> tuple[list[Scenario], np.ndarray | None]:
    """``n`` episodes of a task's distribution drawn with ``rng``, and their friction coefficients
    (None on a task with no ``mu_range``): given to several policies they meet the same
    disturbances (common random numbers).

    ``env_kwargs`` on top of ``task``'s settings (``task_settings``). On one joint the pulses of
    its ranges (``sample_pulses``) and ``mu`` (n,); on a several-joint ``task`` a pulse on one of
    its ``spans`` each and every friction joint's ``mu`` (n, joints)."""
    config = task_config(env_kwargs, task)
    several = is_several_joint(task)
    if several:
        pulses = [Pulse(int(rng.choice(config.spans)), float(rng.uniform(*config.x_range)),
                        float(rng.uniform(*config.amp_range)), float(rng.uniform(*config.dur_range)))
                  for _ in range(n)]
        size: Any = (n, sum(kind in ("active", "passive") for kind in config.params.kinds))
    else:
        pulses, size = sample_pulses(rng, n, *config.pulse_ranges), n
    mu = None if config.mu_range is None else rng.uniform(*config.mu_range, size=size)
    return [Scenario(f"{'episode' if several else 'generation'}#{i}", p) for i, p in enumerate(pulses)], mu


class GainProblem:
    """The gain law on one task, as its trainers see it (the module docstring): the K-law start
    ``x0``, batched scores by the evaluator's rollout on episodes drawn from the task
    (``training_episodes``), the validation set and the policy file's
    law keys.

    On a two-beam task the validation set is ``random:<validation_episodes>`` seed 7; on a
    several-joint task the law is centralised (the collocated K-law ``N_j = K2 r |theta_dot_j|``
    at every active joint to start, the weights coupling the joints) and the validation set the
    task's episodes of ``reset(seed=7)`` (the benchmark scores on ``reset(seed=2026)``, the K-law
    tunes on ``seed=1``).
    """

    def __init__(self, config: GainTrainingConfig) -> None:
        self.config = config
        validation = validation_set(config.env_id, config.validation_episodes, config.env_kwargs)
        self.task: str | None = validation.task
        self.template, self.x0 = start_policy(config, self.task)
        self._validation = validation
        self.validation = validation.scenarios
        self.validation_seed = validation.seed
        self.validation_set = validation.description

    def policy(self, weights: np.ndarray) -> GainPolicy:
        """The gain policy of flat ``weights`` (d,), or of one row per env (n, d)."""
        return replace(self.template, weights=np.asarray(weights, dtype=float))

    def _J(self, policy: Any, scenarios: list, seed: int = 0, mu: np.ndarray | None = None,
           env_kwargs: dict[str, Any] | None = None) -> np.ndarray:
        from jointgym.evaluation.rollout import rollout

        env_kwargs = self.config.env_kwargs if env_kwargs is None else env_kwargs
        result = rollout(policy, scenarios, env_kwargs, seed=seed, mu=mu, task=self.task, only_J=True)
        return result.metrics["J"]

    def _draw(self, n: int, rng: np.random.Generator) -> tuple[list, np.ndarray | None]:
        return training_episodes(n, rng, self.task, self.config.env_kwargs)

    def validate(self, weights: np.ndarray) -> float:
        """Mean J of ``weights`` on the validation set."""
        return float(self._J(self.policy(weights), self.validation, self.validation_seed).mean())

    def reference_J(self) -> float:
        """The paper's law's (at every active joint, from its own readings) mean J on the
        validation set."""
        return self._validation.paper_J(self.config.env_kwargs)

    def costs(self, candidates: np.ndarray, episodes: int, rng: np.random.Generator,
              common_noise: bool = False) -> np.ndarray:
        """Mean J of each candidate (population, d) on the same ``episodes`` episodes drawn with
        ``rng`` (with ``common_noise``, on one joint, the readings' noise too: ``CommonNoise``)."""
        scenarios, mu = self._draw(episodes, rng)
        n = len(candidates)
        batch: Any = self.policy(np.repeat(candidates, episodes, axis=0))
        env_kwargs = self.config.env_kwargs
        noise = float(env_kwargs.get("obs_noise", 0.0))
        if common_noise and noise:
            batch = CommonNoise(batch, noise, episodes, np.random.default_rng(int(rng.integers(2**31))))
            env_kwargs = {**env_kwargs, "obs_noise": 0.0}
        mu = None if mu is None else np.concatenate([mu] * n)
        J = self._J(batch, scenarios * n, int(rng.integers(2**31)), mu, env_kwargs)
        return J.reshape(n, episodes).mean(axis=1)

    def grouped_J(self, weights: np.ndarray, group: int, rng: np.random.Generator) -> np.ndarray:
        """J of each row of ``weights`` (n, d), the rows in groups of ``group`` next to each other
        sharing one drawn episode (the readings' noise drawn per episode)."""
        scenarios, mu = self._draw(len(weights) // group, rng)
        scenarios = [s for s in scenarios for _ in range(group)]
        mu = None if mu is None else np.repeat(mu, group, axis=0)
        return self._J(self.policy(weights), scenarios, int(rng.integers(2**31)), mu)

    def policy_fields(self, weights: np.ndarray) -> dict[str, Any]:
        """The keys of ``policy.json`` that describe the law with ``weights``."""
        if self.task is not None:
            from jointgym.agents.gain import JOINTS_GAIN_LAW, law_weights

            return {"law": JOINTS_GAIN_LAW, "frames": self.config.frames, "K2": self.config.K2,
                    "weights": law_weights(weights, self.template.joints)[0].tolist()}
        observer = self.template.observer_scale
        return {"readings": list(self.template.readings), "frames": self.config.frames,
                "filters": list(self.config.filters),
                "observer": None if observer is None else {
                    "kind": self.config.observer, "scale": [float(v) for v in observer]},
                "weights": [float(v) for v in weights]}


class CommonNoise:
    """Training only: a population's policy reading a noise-free environment, with the task's
    reading noise (Gaussian, ``noise`` in observation units, as the environment adds it) drawn
    once per episode and step and added to every candidate's copy of that episode."""

    def __init__(self, policy: Any, noise: float, episodes: int, rng: np.random.Generator) -> None:
        self.policy, self.noise, self.episodes, self.rng = policy, noise, episodes, rng
        self.env_kwargs = policy.env_kwargs

    def bind(self, env: Any) -> None:
        self.policy.bind(env)

    def predict(self, observation: np.ndarray, state: Any = None, episode_start: np.ndarray | None = None,
                deterministic: bool = True) -> tuple[np.ndarray, Any]:
        draw = self.rng.normal(0.0, self.noise, size=(self.episodes, observation.shape[1]))
        noisy = (observation + np.tile(draw, (len(observation) // self.episodes, 1))).astype(np.float32)
        return self.policy.predict(noisy, state, episode_start, deterministic)


def gain_problem(config: GainTrainingConfig) -> GainProblem:
    """The gain problem of ``config``'s task (``GainProblem``: one joint or several)."""
    return GainProblem(config)
