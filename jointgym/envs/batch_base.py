"""What every structure's batch does the same way: the task's settings as attributes, the pulse
record, the action check, the reward of one control period, the pulse's overlap with the last
solver step, and the last observation. ``jointgym.envs.batched.JointBatch`` (one friction joint)
and ``jointgym.envs.chain.ChainBatch`` (several) build on it."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from jointgym.dynamics import validation as check
from jointgym.dynamics.pulse import Pulse
from jointgym.envs.channel import ReadingChannel, checked_forces
from jointgym.envs.config import TaskSettings

#: the most environments one batch holds: a reset of 2^16 Field environments takes about 8 s and
#: 2 GB here, and a wider batch gains no speed per environment on a CPU
MAX_NUM_ENVS = 2**16


@dataclass(frozen=True)
class NominalModel:
    """What a model-based controller may know of a task (never the episode's true ``mu`` or state).

    :param system: the linear model with ``model_modes`` per beam or span, the nominal ``mu`` (the
        middle of ``mu_range``) and ``zeta = 0``: a ``LinearJointSystem`` on one joint, a
        ``StructureModel`` on several
    :param model: its structure (a ``TwoBeamModel`` or the ``StructureModel``; ``None`` for the
        SDOF joint)
    :param readings: the task's readings as maps on the nominal state, with the task's scales
        (``None`` when the observation is the plant's state: ``x = obs * obs_scale``)
    :param obs_scale: the divisors of ``obs="full"``
    :param config: the task's settings (its period, substeps, delay, lag, noise level, ``N_max``)
    """

    system: Any
    model: Any
    readings: Any
    obs_scale: np.ndarray
    config: TaskSettings

    @property
    def mu(self) -> float:
        """The nominal friction coefficient."""
        return self.config.nominal_mu


class StructureBatch:
    """``num_envs`` environments of one task, as arrays: the part every structure shares.

    Subclasses set ``core`` (the solver, with ``x`` and ``h``), ``obs_size`` and ``force_shape``
    (the commanded forces' array: (E,) on one joint, (E, n_active) on several), then call
    ``_start_channel``."""

    core: Any
    obs_size: int
    force_shape: tuple[int, ...]

    def __init__(self, config: TaskSettings, num_envs: int) -> None:
        self.config = config
        self.num_envs = E = check.positive_int("num_envs", num_envs, MAX_NUM_ENVS)
        # the settings the step reads, as attributes
        self.N_max, self.dt, self.substeps, self.T = config.N_max, config.dt, config.substeps, config.T
        self.max_episode_steps = config.max_episode_steps
        self.obs_mode, self.obs_noise, self.force_penalty = config.obs, config.obs_noise, config.force_penalty
        self.steps = np.zeros(E, dtype=np.int64)
        self.J = np.zeros(E)
        self._all = np.arange(E)
        # each environment's pulse: span (beam), location (fraction of the span), amplitude [N], duration [s]
        self._pulses = np.zeros((4, E))
        self._delay = config.obs_delay

    def _start_channel(self) -> None:
        """The reading channel (delay and noise) and the last observation, once ``obs_size`` is known."""
        self._channel = ReadingChannel(self._delay, self.obs_noise, self.num_envs, self.obs_size)
        self._last_obs = np.zeros((self.num_envs, self.obs_size), dtype=np.float32)

    def pulse(self, i: int) -> Pulse:
        """The pulse environment ``i`` was last reset with."""
        beam, x, amp, dur = self._pulses[:, i]
        return Pulse(int(beam), float(x), float(amp), float(dur))

    def normal_force(self, action: Any, shape: tuple[int, ...]) -> np.ndarray:
        """The commanded normal forces (``force_shape``) from an action of ``shape``, clipped into
        ``[0, N_max]``; a wrong shape or a NaN/inf raises
        ``ValueError`` (nothing changes). Returns a new array."""
        array = checked_forces(action, shape, self.N_max)
        return np.clip(array.reshape(self.force_shape), 0.0, self.N_max, dtype=np.float64)

    def period_reward(self, cost: Any, effort: Any) -> Any:
        """The reward of one control period: ``-cost`` (its share of ``J``) less the force penalty
        ``force_penalty * effort * dt / T``, ``effort`` the mean of ``(N / N_max)^2`` over the
        active joints (arrays or Python floats)."""
        reward = -cost
        if self.force_penalty:
            reward = reward - self.force_penalty * effort * (self.dt / self.T)
        return reward

    def _pulse_overlap(self, index: np.ndarray | None = None) -> np.ndarray:
        """The fraction of the last solver step the pulse acted in, per environment."""
        rows = slice(None) if index is None else index
        h = self.core.h
        start = self.steps[rows] * self.dt - h
        return np.clip((self._pulses[3, rows] - start) / h, 0.0, 1.0)

    def current_observation(self) -> np.ndarray:
        """The observation each environment last returned, (E, obs_size) float32 (a copy)."""
        return self._last_obs.copy()

    @property
    def state(self) -> np.ndarray:
        """The modal states, (E, s) (a copy)."""
        return self.core.x.copy()
