"""A learned centralised gain law for the several-joint tasks: every active joint's force from
the recent observations of the whole structure,

    N_j = clip( G_j (w_j . z) sgn(u_j . z), 0, N_max )        (the gain law of jointgym.agents.gain,
                                                             once per active joint)

with ``z`` the last ``frames`` observations stacked (newest first). ``G_j = K2 r |e_j|``, ``e_j``
the observation row that gives joint ``j``'s slip rate (its own ``theta_dot`` reading, or the
modal state's), so ``w_j = u_j = e_j / |e_j|`` on the newest frame (``initial_weights``) is
the collocated K-law ``N_j = K2 r |theta_dot_j|``, the start of a search. Other weights couple
the joints: the law is centralised as soon as ``w_j`` reads another joint's readings.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np

from jointgym.agents.gain import GAIN_TRAINERS as CHAIN_GAIN_TRAINERS
from jointgym.agents.gain import MAX_FRAMES, read_policy_json
from jointgym.dynamics import validation as check

#: ``law`` of a chain gain policy's ``policy.json`` (its ``algo`` the trainer: cma-es or ppo)
CHAIN_GAIN_LAW = "chain-gain"
#: the range of ``K2`` [N/(m/s)] a chain gain policy takes (its frames: at most ``MAX_FRAMES``)
K2_RANGE = (1.0, 1.0e6)
#: ``K2`` of the start when none is given (the tuned collocated K-law's on BeamChain-v0)
DEFAULT_K2 = 3000.0


def rate_rows(env: Any) -> np.ndarray:
    """``e_j`` of every active joint, (nA, n_obs): ``theta_dot_j = obs @ e_j`` (the joint's encoder
    rate reading on ``obs="sensors"``, the modal state's rate on ``obs="full"``)."""
    from jointgym.agents.laws import KLawPolicy

    probe = KLawPolicy()
    probe.bind(env)
    return np.asarray(probe._joints[1], dtype=float).T


def initial_weights(rows: np.ndarray, frames: int) -> np.ndarray:
    """The collocated K-law's weights, (nA, 2, frames * n_obs): ``w_j = u_j`` the unit slip-rate
    row of joint ``j`` on the newest frame, zero elsewhere."""
    n_active, n_obs = rows.shape
    weights = np.zeros((n_active, 2, frames * n_obs))
    unit = rows / np.linalg.norm(rows, axis=1, keepdims=True)
    weights[:, 0, :n_obs] = unit
    weights[:, 1, :n_obs] = unit
    return weights


class ChainGainPolicy:
    """The law of the module docstring with fixed weights (one set, or one per environment).

    :param weights: (nA, 2, frames * n_obs), or (n_envs, nA, 2, frames * n_obs) for a batch of
        candidates scored at once
    :param frames: observations stacked in ``z``
    :param K2: the gain scale ``K2`` [N/(m/s)] of ``G_j = K2 r |e_j|``
    """

    env_kwargs: dict[str, Any] = {}

    def __init__(self, weights: np.ndarray, frames: int = 1, K2: float = DEFAULT_K2,
                 meta: dict[str, Any] | None = None) -> None:
        self.frames = check.positive_int("frames", frames, MAX_FRAMES)
        self.K2 = check.positive("K2", K2)
        if not K2_RANGE[0] <= self.K2 <= K2_RANGE[1]:
            raise ValueError(f"K2 must be in [{K2_RANGE[0]:g}, {K2_RANGE[1]:g}] N/(m/s), got {K2!r}")
        #: the ``policy.json`` it was loaded from, weights aside (None when built in code)
        self.meta = meta
        self.weights = np.asarray(weights, dtype=float)
        if self.weights.ndim not in (3, 4) or self.weights.shape[-2] != 2:
            raise ValueError(f"weights must be (nA, 2, n) or (n_envs, nA, 2, n), got {self.weights.shape}")
        if not np.all(np.isfinite(self.weights)):
            raise ValueError("weights must be finite")
        self.gain: np.ndarray | None = None
        self.N_max = np.inf
        self.oracle = False

    def bind(self, env: Any) -> None:
        batch = env.unwrapped.batch if hasattr(env, "unwrapped") else env.batch
        rows = rate_rows(env)
        n_active, n_obs = rows.shape
        if self.weights.shape[-3] != n_active or self.weights.shape[-1] != self.frames * n_obs:
            raise ValueError(f"weights {self.weights.shape} do not fit {n_active} active joints and "
                             f"{self.frames} frames of {n_obs} observations")
        self.gain = self.K2 * batch.model.params.r * np.linalg.norm(rows, axis=1)
        self.N_max = float(batch.N_max)

    def predict(self, observation: np.ndarray, state: Any = None, episode_start: np.ndarray | None = None,
                deterministic: bool = True) -> tuple[np.ndarray, Any]:
        """Forces (n_envs, nA) from observations (n_envs, n_obs); ``state`` the stacked frames."""
        if self.gain is None:
            raise RuntimeError(f"{type(self).__name__}.bind(env) must be called before predict")
        obs = np.atleast_2d(np.asarray(observation, dtype=float))
        if state is None:
            state = np.zeros((len(obs), self.frames * obs.shape[1]))
        if episode_start is not None and np.any(episode_start):
            state[np.asarray(episode_start, dtype=bool)] = 0.0
        state = np.concatenate((obs, state[:, : (self.frames - 1) * obs.shape[1]]), axis=1)
        weights = self.weights if self.weights.ndim == 4 else self.weights[None]
        ask = np.einsum("eajn,en->eaj", np.broadcast_to(weights, (len(obs), *weights.shape[1:])), state)
        force = self.gain * ask[..., 0] * np.sign(ask[..., 1])
        return np.clip(force, 0.0, self.N_max).astype(np.float32), state


def is_chain_gain_file(meta: Any) -> bool:
    """Whether a parsed ``policy.json`` describes a chain gain policy (``law: chain-gain``)."""
    return isinstance(meta, dict) and meta.get("law") == CHAIN_GAIN_LAW


def load_chain_gain_policy(folder: str | Path) -> ChainGainPolicy:
    """The chain gain policy of a run folder's ``policy.json``, every key it reads checked
    (``ValueError`` naming the key and what is allowed); nothing in the file runs. Whether the
    weights fit the task's joints and observations is checked when the policy is bound."""
    from jointgym.envs.chain_tasks import CHAIN_TASK_IDS

    path, meta = read_policy_json(folder)
    if not is_chain_gain_file(meta) or meta.get("algo") not in CHAIN_GAIN_TRAINERS:
        raise ValueError(f"{path}: not a chain gain policy (key 'law' must be {CHAIN_GAIN_LAW!r} and 'algo' "
                         f"one of {', '.join(CHAIN_GAIN_TRAINERS)})")
    if meta.get("env_id") not in CHAIN_TASK_IDS:
        raise ValueError(f"{path}: key 'env_id' must be one of {', '.join(CHAIN_TASK_IDS)}, "
                         f"got {meta.get('env_id')!r}")
    frames, K2 = meta.get("frames"), meta.get("K2")
    if isinstance(frames, bool) or not isinstance(frames, int) or not 1 <= frames <= MAX_FRAMES:
        raise ValueError(f"{path}: key 'frames' must be a whole number in 1..{MAX_FRAMES}, got {frames!r}")
    if not check.finite_number(K2) or not K2_RANGE[0] <= K2 <= K2_RANGE[1]:
        raise ValueError(f"{path}: key 'K2' must be a number in [{K2_RANGE[0]:g}, {K2_RANGE[1]:g}] "
                         f"N/(m/s), got {K2!r}")
    try:
        weights = np.array(meta.get("weights"), dtype=float)
    except (TypeError, ValueError):
        weights = np.zeros(0)
    if weights.ndim != 3 or weights.shape[1] != 2 or weights.size == 0 or not np.all(np.isfinite(weights)):
        raise ValueError(f"{path}: key 'weights' must be finite numbers nested as (active joints, 2, "
                         f"frames x observations)")
    return ChainGainPolicy(weights, frames, float(K2), {k: v for k, v in meta.items() if k != "weights"})
