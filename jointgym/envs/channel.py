"""What passes between a batch and its policy, for every structure: the readings on their way to
the policy (a delay of ``obs_delay`` control periods, a ring of the last ``obs_delay + 1``
noise-free readings with zeros until an episode's first delayed reading arrives, and Gaussian
noise of standard deviation ``obs_noise`` in observation units on every entry), and the normal
forces on their way back (``checked_forces``)."""

from __future__ import annotations

from typing import Any

import numpy as np

from jointgym.dynamics import validation as check


def checked_forces(action: Any, shape: tuple[int, ...], N_max: float) -> np.ndarray:
    """The commanded normal forces of an action of ``shape`` [N], as an array (not yet clipped);
    a wrong shape or a NaN/inf raises ``ValueError`` naming the allowed range (nothing changes)."""
    array = action if type(action) is np.ndarray and action.dtype.kind == "f" else check.real_array(
        "action", action, f"normal forces in [0, {N_max:g}] N")
    if array.shape != shape:
        raise ValueError(f"action must have shape {shape} (normal forces [N]), got shape {array.shape}")
    if not np.isfinite(array).all():
        raise ValueError(f"action must be finite (no NaN or inf); allowed range [0, {N_max:g}] N")
    return array


class ReadingChannel:
    """Delay and noise of the readings of ``num_envs`` environments with ``size`` entries each.

    The ring's row ``k`` holds every environment's readings of the batch step with
    ``clock = k mod (delay + 1)``; ``tick`` advances the clock once per batch step.
    """

    def __init__(self, delay: int, noise: float, num_envs: int, size: int) -> None:
        self.delay, self.noise, self.num_envs = delay, noise, num_envs
        self.clock = 0
        self._ring = np.zeros((delay + 1, num_envs, size)) if delay else None

    def tick(self) -> None:
        """One batch step done."""
        self.clock += 1

    def observe(self, readings: np.ndarray, index: np.ndarray, steps: np.ndarray,
                rng: np.random.Generator | None) -> np.ndarray:
        """What the environments ``index`` observe, float32, given their readings now (n, size) and
        their steps into the episode (n,); no noise without ``rng``."""
        if self._ring is not None:
            d = self.delay
            now, then = self.clock % (d + 1), (self.clock - d) % (d + 1)
            if len(index) == self.num_envs:
                self._ring[now] = readings
                readings = self._ring[then].copy()
            else:
                self._ring[now, index] = readings
                readings = self._ring[then, index]
            readings[steps < d] = 0.0  # the readings at rest
        if self.noise and rng is not None:
            readings = readings + rng.normal(0.0, self.noise, size=readings.shape)
        return readings.astype(np.float32)
