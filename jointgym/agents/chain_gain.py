"""A learned centralised gain law for the several-joint tasks: every active joint's force from
the recent observations of the whole structure,

    N_j = clip( G_j (w_j . z) sgn(u_j . z), 0, N_max )        (the gain law of jointgym.agents.gain,
                                                             once per active joint)

with ``z`` the last ``frames`` observations stacked (newest first). ``G_j = K2 r |e_j|``, ``e_j``
the observation row that gives joint ``j``'s slip rate (its own ``theta_dot`` reading, or the
modal state's), so ``w_j = u_j = e_j / |e_j|`` on the newest frame (:func:`initial_weights`) is
the collocated K-law ``N_j = K2 r |theta_dot_j|``, the start of a search. Other weights couple
the joints: the law is centralised as soon as ``w_j`` reads another joint's readings.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from jointgym.dynamics import validation as check


def rate_rows(env: Any) -> np.ndarray:
    """``e_j`` of every active joint, (nA, n_obs): ``theta_dot_j = obs @ e_j`` (the joint's encoder
    rate reading on ``obs="sensors"``, the modal state's rate on ``obs="full"``)."""
    from jointgym.agents.chain import ChainReadingLawPolicy

    probe = ChainReadingLawPolicy()
    probe.bind(env)
    return np.asarray(probe._rate, dtype=float).T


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

    def __init__(self, weights: np.ndarray, frames: int = 1, K2: float = 3000.0) -> None:
        self.frames = check.positive_int("frames", frames, 64)
        self.K2 = check.positive("K2", K2)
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
