"""Memory for a policy that reads only a task's readings: the last ``frames`` observations,
stacked and made amplitude-free.

The plant is linear and the friction bound scales with the normal force, so with a force that
scales with the readings (``reading-residual``) the best action depends on the *shape* of the
recent readings, not on their size, which decays over decades in an episode. The features are
therefore the stack ``S = [y_t, y_{t-1}, ..., y_{t-k+1}]`` (zeros before the episode's first
reading) divided by its Euclidean norm ``n = |S|``, followed by ``log n``:

    features = [S / max(n, FLOOR), log max(n, FLOOR)]        (k q + 1 entries)

The same code builds them while training (``jointgym.training.ppo.memory_wrappers``) and when the
evaluator runs the policy (``jointgym.agents.trained.TrainedPolicy``), so both see the same
numbers for the same readings; the gain policy (``jointgym.agents.gain``) keeps its stack of
readings with the same ``push_frame``.
"""

from __future__ import annotations

from functools import lru_cache

import numpy as np

from jointgym.dynamics import libm
from jointgym.dynamics import validation as check

#: the smallest stack norm used (readings are O(1) after the default pulses; noise is >= 1e-3)
FLOOR = 1e-8


class ObservationMemory:
    """The last ``frames`` observations of each of a batch's environments, as features.

    :param frames: observations kept (>= 1)
    :param readings: entries of one observation
    """

    def __init__(self, frames: int, readings: int) -> None:
        self.frames = check.positive_int("frames", frames)
        self.readings = check.positive_int("readings", readings)
        self._stack: np.ndarray | None = None

    @property
    def size(self) -> int:
        return self.frames * self.readings + 1

    def reset(self, n_envs: int) -> None:
        """Forget every environment's past (a new batch of ``n_envs`` episodes)."""
        self._stack = np.zeros((n_envs, self.frames, self.readings))

    def push(self, observation: np.ndarray, episode_start: np.ndarray | None = None) -> np.ndarray:
        """Add each environment's newest observation (E, q) and return the features (E, k q + 1),
        float32; rows with ``episode_start`` forget their past first."""
        observation = np.atleast_2d(np.asarray(observation, dtype=float))
        if observation.shape[1] != self.readings:
            raise ValueError(f"observation must have {self.readings} entries, got {observation.shape[1]}")
        self._stack = push_frame(self._stack, observation, self.frames, episode_start)
        return _features(self._stack)

    def peek(self, observation: np.ndarray, rows: np.ndarray) -> np.ndarray:
        """The features the environments ``rows`` would have after ``observation`` (len(rows), q),
        their memory left as it is (SB3's terminal observations)."""
        if self._stack is None:
            raise RuntimeError("ObservationMemory.peek before any push")
        observation = np.atleast_2d(np.asarray(observation, dtype=float))
        return _features(push_frame(self._stack[rows], observation, self.frames))


@lru_cache(maxsize=64)
def filter_decays(filters: tuple[float, ...]) -> np.ndarray:
    """``a_j = exp(-1 / tau_j)`` of the filters, shaped (1, m, 1) to update a memory (n, m, q);
    computed once per filter bank, not at every control step."""
    decays = libm.exp(-1.0 / np.asarray(filters, dtype=float))[None, :, None]
    decays.flags.writeable = False
    return decays


def push_frame(stack: np.ndarray | None, observation: np.ndarray, frames: int,
               episode_start: np.ndarray | None = None, filters: tuple[float, ...] = ()) -> np.ndarray:
    """The new memory (n, k + m, q): the ``k = frames`` newest observations, ``observation`` (n, q)
    first, then the ``m`` filters' outputs (``jointgym.agents.gain``) updated with it; rows with
    ``episode_start`` forget their past first (``stack`` None: every row starts)."""
    n, q = observation.shape
    rows = frames + len(filters)
    if stack is None or stack.shape != (n, rows, q):
        stack = np.zeros((n, rows, q))
    else:
        stack = stack.copy()
        if episode_start is not None:
            stack[np.asarray(episode_start, dtype=bool)] = 0.0
    stack[:, 1:frames] = stack[:, : frames - 1].copy()
    stack[:, 0] = observation
    if filters:
        keep = filter_decays(tuple(filters))
        stack[:, frames:] = keep * stack[:, frames:] + (1.0 - keep) * observation[:, None, :]
    return stack


def _features(stack: np.ndarray) -> np.ndarray:
    """``[S / n, log n]`` of stacks (E, k, q), float32 (module docstring)."""
    flat = stack.reshape(len(stack), -1)
    norm = np.maximum(np.sqrt(np.einsum("ei,ei->e", flat, flat)), FLOOR)
    return np.concatenate((flat / norm[:, None], libm.log(norm)[:, None]), axis=1).astype(np.float32)
