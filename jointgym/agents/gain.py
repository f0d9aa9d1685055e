"""A learned semi-active gain on a task's recent readings (``jointgym train --algo cma-es``).

The policy reads the stack of the last ``frames`` observations of its task,
``y_t, y_{t-1}, ..., y_{t-k+1}`` (zeros before the episode's first reading), and, for each time
constant ``tau_j`` of ``filters`` [control periods], the readings low-passed since the episode began,

    f_j <- a_j f_j + (1 - a_j) y_t,    a_j = exp(-1 / tau_j),    f_j = 0 before the first reading

(a first-order filter bank, a memory slower than the frames: for a mode well above ``1 / tau_j``
it turns an accelerometer's reading into one nearly in phase with the mode's velocity; on Field it
did not lower the cost, ``docs/training/cma-es.md``) and, with an ``observer``, the nominal
model's Kalman estimate of the modal state propagated over the readings' delay,
``x_hat / observer_scale`` (``jointgym.agents.observer.KalmanObserver``, the filter of
clipped-LQG: fixed features of the readings' whole history, computed from the task's nominal
model, not learned; its weights start at zero). With ``z`` the frames, the filters' outputs and
the observer's features side by side, it sets

    N = clip( G (w . z) sgn(u . z), 0, N_max )                                    [N]

``w`` and ``u`` are learned from the episodes' cost alone (CMA-ES, ``jointgym.training.cma_es``);
no model of the plant is used to learn them (the observer's features, when present, are the only
model in the policy): ``u . z`` is the policy's own estimate of the joint's slip rate, whose
sign a friction moment must oppose, and ``w . z`` the size of the moment it wants. A friction
joint can only dissipate, and with ``N`` linear in the readings the closed loop is homogeneous
(the best action at twice the amplitude is twice the force; the observer's estimate scales with
the readings and the commands, so this holds with it too), so the law has the structure of the
collocated laws and of clipped-optimal control; what it computes from the readings is learned.

``G = K2 r |c|`` [N per observation unit] (``K2 = K_REF`` on one joint), with ``c`` the row that
gives the joint's slip rate ``theta_dot = c . y`` [rad/s] from one observation (the ``theta_dot``
reading's scale on a sensor task, ``D2`` times the state scales on a full-state task). The search
starts at ``w = u = c / |c|`` on the newest frame: ``N = K2 r |theta_dot|``, the K-law (Eq. 3 of
the paper), so the learned part is everything it moves from there.

On a structure with several active joints the law is written once per active joint ``j``,

    N_j = clip( G_j (w_j . z) sgn(u_j . z), 0, N_max ),    G_j = K2 r |c_j|

on the same memory ``z`` of the whole structure's observations (frames only), ``c_j`` the row of
joint ``j``'s own rate; the start ``w_j = u_j = c_j / |c_j|`` is the collocated K-law at every
joint, and the law is centralised as soon as ``w_j`` reads another joint's readings.

A policy is data: ``policy.json`` holds the weights with the description; nothing in it runs.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from jointgym.agents.base import as_action, chain_batch, observed_rate_rows, task_batch
from jointgym.agents.memory import push_frame
from jointgym.agents.observer import KalmanObserver
from jointgym.agents.provenance import check_trained_env
from jointgym.dynamics import validation as check
from jointgym.envs.task_env import is_several_joint
from jointgym.jsonio import read_json, whole_number

#: the K-law gain the search starts from [N/(m/s)]: the best K2 of 800-16000 on the tuning set
#: for both realistic tasks (``docs/training/ppo-per-step.md``)
K_REF = 2000.0
#: ``algo`` of a gain policy's ``policy.json`` written by CMA-ES (always a gain policy)
GAIN_ALGO = "cma-es"
#: ``law`` of a ``policy.json`` holding a gain policy whatever trained it (PPO's gain runs,
#: ``algo: ppo``); a CMA-ES file may omit it
GAIN_LAW = "gain"
#: the trainers that write gain policies
GAIN_TRAINERS = (GAIN_ALGO, "ppo")


#: ``law`` of the file of a gain policy of several joints (its weights nested per joint, with its ``K2``)
JOINTS_GAIN_LAW = "chain-gain"
#: the range of ``K2`` [N/(m/s)] a gain policy of several joints takes
K2_RANGE = (1.0, 1.0e6)
#: ``K2`` of the several-joint start when none is given (the tuned collocated K-law's on BeamChain-v0)
DEFAULT_JOINTS_K2 = 3000.0


def is_gain_file(meta: Any) -> bool:
    """Whether a parsed ``policy.json`` describes a gain policy (``law: gain``, ``law: chain-gain``
    on several joints, or ``algo: cma-es`` without a ``law``)."""
    if not isinstance(meta, dict):
        return False
    return (meta.get("law") in (GAIN_LAW, JOINTS_GAIN_LAW)
            or (meta.get("algo") == GAIN_ALGO and "law" not in meta))
#: the most stacked observations and readings of one observation a policy file may describe
MAX_FRAMES = 64
MAX_READINGS = 64
#: the most filters, and the range of their time constants [control periods]
MAX_FILTERS = 16
FILTER_RANGE = (0.5, 1.0e5)
#: ``observer`` kinds of a gain policy (``policy.json`` key ``observer.kind``, config key ``observer``)
OBSERVERS = ("kalman",)
#: the most observer features (the nominal model's state size) a policy file may describe
MAX_OBSERVER_STATES = 64


def slip_rate_row(env: Any) -> tuple[np.ndarray, tuple[str, ...]]:
    """``c`` with ``theta_dot = c . y`` [rad/s] for an observation ``y`` of a one-joint ``env``,
    and the names of the observation's entries; ``ValueError`` for an observation without the
    joint's rate."""
    if task_batch(env).system.kind != "two-beam":
        raise ValueError("a gain policy acts on the two-beam tasks")
    rows, names = observed_rate_rows(env, "a gain policy")
    return rows[0], names


def slip_rate_rows(env: Any) -> tuple[np.ndarray, tuple[str, ...] | None, float, float]:
    """``c_j`` of every active joint, (joints, q): ``theta_dot_j = c_j . y`` [rad/s] for an
    observation ``y`` of ``env``; the names of the observation's entries (None on several joints,
    whose policies are checked by shape); the joints' lever ``r`` [m]; the largest force [N]."""
    batch = task_batch(env)
    several = chain_batch(env) is not None
    rows, names = observed_rate_rows(env, "a gain policy") if several else slip_rate_row(env)
    r, N_max = float(batch.structure.params.r), float(batch.N_max)
    return np.atleast_2d(rows), None if several else names, r, N_max


def check_filters(filters: Any) -> tuple[float, ...]:
    """The filters' time constants [control periods] as a tuple; ``ValueError`` naming the allowed
    count and range otherwise."""
    low, high = FILTER_RANGE
    if (not isinstance(filters, (list, tuple)) or len(filters) > MAX_FILTERS
            or not all(not isinstance(tau, bool) and isinstance(tau, (int, float)) and low <= tau <= high
                       for tau in filters)):
        raise ValueError(f"'filters' must be a list of at most {MAX_FILTERS} time constants in "
                         f"[{low:g}, {high:g}] control periods, got {filters!r}")
    return tuple(float(tau) for tau in filters)


def initial_weights(row: np.ndarray, frames: int, filters: int = 0, observer_states: int = 0) -> np.ndarray:
    """``[w, u]`` of the K-law: ``c / |c|`` on the newest frame, twice (zero on the older frames,
    on the ``filters`` filters' outputs and on the ``observer_states`` observer features), flat;
    for the rows (joints, q) of several joints, ``[w_j, u_j]`` of each joint one after the other."""
    rows = np.atleast_2d(np.asarray(row, dtype=float))
    n_joints, q = rows.shape
    weights = np.zeros((n_joints, 2, (frames + filters) * q + observer_states))
    unit = rows / row_norms(rows)[:, None]
    weights[:, 0, :q] = unit
    weights[:, 1, :q] = unit
    return weights.ravel()


def row_norms(rows: np.ndarray) -> np.ndarray:
    """``|c_j|`` of each row (joints, q): one row's as a vector norm, several rows' along the rows
    (the sums each structure's policies were trained with)."""
    return np.array([np.linalg.norm(rows[0])]) if len(rows) == 1 else np.linalg.norm(rows, axis=1)


def law_weights(weights: np.ndarray, joints: int) -> np.ndarray:
    """Weights as the law reads them, (1 or n, joints, 2, m): flat ``[w_1, u_1, w_2, ...]`` (d,)
    or one such row per environment (n, d), or already nested (joints, 2, m) or (n, joints, 2, m)."""
    weights = np.asarray(weights, dtype=float)
    if weights.ndim in (3, 4):
        return weights if weights.ndim == 4 else weights[None]
    rows = weights if weights.ndim == 2 else weights[None]
    return rows.reshape(len(rows), joints, 2, -1)


def gain_forces(memory: np.ndarray, weights: np.ndarray, gain: np.ndarray, N_max: float) -> np.ndarray:
    """The law of the module docstring for a batch: ``memory`` (n, m) the flattened memory (frames
    newest first, then filters, then observer features), ``weights`` (1 or n, joints, 2, m)
    (``law_weights``), ``gain`` ``G_j`` (joints,); the forces (n, joints) [N]."""
    law = np.broadcast_to(weights, (len(memory), *weights.shape[1:]))
    ask = np.einsum("eajn,en->eaj", law, memory)
    return np.clip(gain * ask[..., 0] * np.sign(ask[..., 1]), 0.0, N_max)


@dataclass
class GainPolicy:
    """A learned gain policy (module docstring): recurrent, its ``state`` the stack of readings
    (with an observer, the pair of the stack and the observer's filter state).

    :param weights: ``[w, u]`` of each joint, flat (2 joints m,) or nested (joints, 2, m); or one
        such set per environment, as the search scores a population in one batch
    :param frames: observations stacked (>= 1)
    :param readings: the names of the observation's entries it was trained on (None on several
        joints: the weights' shape is checked against the task when bound)
    :param meta: the run's ``policy.json`` without its weights (env id, config, seed, ...)
    :param filters: the filter bank's time constants [control periods] (none: frames only)
    :param observer_scale: with a Kalman observer, the scale of each of its features (the nominal
        model's modal state units per feature unit, all > 0); None: no observer
    :param K2: the gain scale ``K2`` [N/(m/s)] of ``G_j = K2 r |c_j|``, in ``K2_RANGE``
    :param joints: active joints the flat ``weights`` describe (nested ones say it themselves)
    """

    weights: np.ndarray
    frames: int
    readings: tuple[str, ...] | None
    meta: dict[str, Any]
    filters: tuple[float, ...] = ()
    observer_scale: np.ndarray | None = None
    K2: float = K_REF
    joints: int = 1

    def __post_init__(self) -> None:
        if self.readings is not None and not self.readings:
            raise ValueError("readings must name at least one observation entry")
        self.frames = check.positive_int("frames", self.frames, MAX_FRAMES)
        self.filters = check_filters(self.filters)
        self.K2 = check.positive("K2", self.K2, *K2_RANGE)
        self.weights = check.finite_array("weights", self.weights)
        if self.weights.ndim in (3, 4):
            if self.weights.shape[-2] != 2:
                raise ValueError(f"nested weights must be (joints, 2, n) or (n_envs, joints, 2, n), got "
                                 f"{self.weights.shape}")
            self.joints = self.weights.shape[-3]
        elif self.weights.ndim not in (1, 2):
            raise ValueError(f"weights must be flat, or nested (joints, 2, n), got shape "
                             f"{self.weights.shape}")
        self.joints = check.positive_int("joints", self.joints)
        states = 0
        if self.observer_scale is not None:
            self.observer_scale = check.finite_array("observer_scale", self.observer_scale)
            if self.observer_scale.ndim != 1 or not np.all(self.observer_scale > 0):
                raise ValueError("observer_scale must be a list of positive numbers, one per modal state")
            states = len(self.observer_scale)
        if self.readings is not None:
            size = 2 * self.joints * ((self.frames + len(self.filters)) * len(self.readings) + states)
            if self.weights.shape[-1] * (2 * self.joints if self.weights.ndim > 2 else 1) != size:
                raise ValueError(f"weights must have 2 ((frames + filters) readings + observer states) = "
                                 f"{size} entries (or one such row per environment), got shape "
                                 f"{self.weights.shape}")
        elif self.weights.ndim <= 2 and self.weights.shape[-1] % (2 * self.joints):
            raise ValueError(f"weights of {self.joints} joints must have a multiple of {2 * self.joints} "
                             f"entries (per environment), got shape {self.weights.shape}")
        self.env_kwargs: dict[str, Any] = {} if self.readings is None else {
            "obs": "full" if self.readings[0].startswith("x[") else "sensors"}
        self.gain: np.ndarray | None = None
        self.N_max = np.inf
        self.observer: KalmanObserver | None = None

    @property
    def _law(self) -> np.ndarray:
        return law_weights(self.weights, self.joints)

    def bind(self, env: Any) -> None:
        """Bind to ``env`` (``ValueError`` if it gives other readings or joints, or its nominal
        model has another number of states than the observer's; the policy is left unbound then)."""
        rows, names, r, N_max = slip_rate_rows(env)
        if self.readings is not None and names != self.readings:
            given = "has several joints" if names is None else f"gives {', '.join(names)}"
            raise ValueError(f"the gain policy was trained on the readings {', '.join(self.readings)} of "
                             f"one joint; this environment {given}")
        n_joints, q = rows.shape
        if self.readings is None and (self._law.shape[-3] != n_joints
                                      or self._law.shape[-1] != (self.frames + len(self.filters)) * q):
            raise ValueError(f"weights {self.weights.shape} do not fit {n_joints} active joints and "
                             f"{self.frames} frames of {q} observations")
        observer = None
        if self.observer_scale is not None:
            observer = KalmanObserver(compensate_delay=True)
            observer.bind(env)
            if observer.size != len(self.observer_scale):
                states = len(self.observer_scale)
                raise ValueError(f"the gain policy's observer (key 'observer') has {states} states; "
                                 f"this task's nominal model has {observer.size}")
        self.observer = observer
        self.gain = self.K2 * r * row_norms(rows)
        self.N_max = N_max

    def predict(
        self,
        observation: np.ndarray,
        state: Any = None,
        episode_start: np.ndarray | None = None,
        deterministic: bool = True,
    ) -> tuple[np.ndarray, Any]:
        """Normal forces [N] (n_envs, joints) float32 and the new memory: the stack of readings,
        or with an observer ``(stack, filter state)``."""
        if self.gain is None:
            raise RuntimeError("GainPolicy.bind(env) must be called before predict")
        single = np.ndim(observation) == 1
        observation = np.atleast_2d(np.asarray(observation, dtype=float))
        if self.readings is not None and observation.shape[1] != len(self.readings):
            raise ValueError(f"observation has {observation.shape[1]} entries, the policy reads "
                             f"{len(self.readings)}")
        if self.observer is None:
            stack = push_frame(state, observation, self.frames, episode_start, self.filters)
            force = gain_forces(stack.reshape(len(stack), -1), self._law, self.gain, self.N_max)
            return as_action(force, single), stack
        stack, filtered = (None, None) if state is None else state
        stack = push_frame(stack, observation, self.frames, episode_start, self.filters)
        filtered = self.observer.update(observation, filtered, episode_start)
        features = self.observer_features(filtered)
        memory = np.concatenate((stack.reshape(len(stack), -1), features), axis=1)
        force = gain_forces(memory, self._law, self.gain, self.N_max)[:, 0]
        return as_action(force, single), (stack, self.observer.sent(filtered, force))

    def commanded(self, state: Any, force: np.ndarray) -> Any:
        """The memory after ``predict`` when the force [N] (n,) applied was another's (the
        observer's command queue holds it; the stack of readings does not depend on it)."""
        if self.observer is None:
            return state
        stack, filtered = state
        return stack, self.observer.resent(filtered, force)

    def observer_features(self, filtered: dict[str, np.ndarray]) -> np.ndarray:
        """The observer's features (n, s): its estimate propagated over the delay, scaled."""
        assert self.observer is not None and self.observer_scale is not None
        return self.observer.ahead(filtered)[0] / self.observer_scale


def _checked_frames(meta: dict[str, Any], where: str) -> int:
    frames = meta.get("frames")
    if not whole_number(frames, 1, MAX_FRAMES):
        raise ValueError(f"{where}key 'frames' must be a whole number in 1..{MAX_FRAMES}, got {frames!r}")
    return frames


def _load_joints_gain(meta: dict[str, Any], where: str) -> GainPolicy:
    """The several-joint form of the file (``law: chain-gain``): nested weights and ``K2``."""
    frames, K2 = _checked_frames(meta, where), meta.get("K2")
    if not check.finite_number(K2) or not K2_RANGE[0] <= K2 <= K2_RANGE[1]:
        raise ValueError(f"{where}key 'K2' must be a number in [{K2_RANGE[0]:g}, {K2_RANGE[1]:g}] "
                         f"N/(m/s), got {K2!r}")
    try:
        weights = np.array(meta.get("weights"), dtype=float)
    except (TypeError, ValueError):
        weights = np.zeros(0)
    if weights.ndim != 3 or weights.shape[1] != 2 or weights.size == 0 or not np.all(np.isfinite(weights)):
        raise ValueError(f"{where}key 'weights' must be finite numbers nested as (active joints, 2, "
                         f"frames x observations)")
    return GainPolicy(weights, frames, None, {k: v for k, v in meta.items() if k != "weights"}, K2=float(K2))


def load_gain_policy(folder: str | Path) -> GainPolicy:
    """The gain policy of a run folder's ``policy.json`` (``is_gain_file``), every key it reads
    checked (``ValueError`` naming the key and what is allowed); nothing in the file runs. On
    several joints, whether the weights fit the task's joints and observations is checked when
    the policy is bound."""
    path = Path(folder) / "policy.json"
    meta = read_json(path)
    where = f"{path}: "
    if not is_gain_file(meta) or meta.get("algo") not in GAIN_TRAINERS:
        raise ValueError(f"{where}not a gain policy (key 'algo' must be {GAIN_ALGO!r}, or key 'law' "
                         f"{GAIN_LAW!r} or {JOINTS_GAIN_LAW!r} with 'algo' one of "
                         f"{', '.join(GAIN_TRAINERS)})")
    env_id, _ = check_trained_env(meta, where)
    if (meta.get("law") == JOINTS_GAIN_LAW) != is_several_joint(env_id):
        raise ValueError(f"{where}key 'law' {meta.get('law')!r} does not describe the task {env_id} "
                         f"({JOINTS_GAIN_LAW!r} is the law of the several-joint tasks, {GAIN_LAW!r} "
                         "of the others)")
    if meta.get("law") == JOINTS_GAIN_LAW:
        return _load_joints_gain(meta, where)
    readings = meta.get("readings")
    if (not isinstance(readings, list) or not 1 <= len(readings) <= MAX_READINGS
            or not all(isinstance(name, str) and name for name in readings)):
        raise ValueError(f"{where}key 'readings' must be a list of 1 to {MAX_READINGS} names, "
                         f"got {readings!r}")
    frames = _checked_frames(meta, where)
    try:
        filters = check_filters(meta.get("filters", []))
    except ValueError as error:
        raise ValueError(f"{where}key {error}") from None
    observer = meta.get("observer")
    scale = None
    if observer is not None:
        scale = observer.get("scale") if isinstance(observer, dict) else None
        if (not isinstance(observer, dict) or set(observer) != {"kind", "scale"}
                or observer.get("kind") not in OBSERVERS or not isinstance(scale, list)
                or not 1 <= len(scale) <= MAX_OBSERVER_STATES
                or not all(check.finite_number(v) and v > 0 for v in scale)):
            raise ValueError(f"{where}key 'observer' must be null or {{kind: {' | '.join(OBSERVERS)}, scale: "
                             f"a list of 1 to {MAX_OBSERVER_STATES} positive numbers}}, got {observer!r}")
    weights = meta.get("weights")
    size = 2 * ((frames + len(filters)) * len(readings) + (0 if scale is None else len(scale)))
    if (not isinstance(weights, list) or len(weights) != size
            or not all(check.finite_number(v) for v in weights)):
        raise ValueError(f"{where}key 'weights' must be a list of {size} finite numbers "
                         f"(2 x ((frames + filters) x readings + observer states))")
    body = {key: value for key, value in meta.items() if key != "weights"}
    return GainPolicy(np.array(weights, dtype=float), frames, tuple(readings), body, filters,
                      None if scale is None else np.array(scale, dtype=float))
