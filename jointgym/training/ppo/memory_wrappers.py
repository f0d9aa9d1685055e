"""The training side of a reading-only policy's memory and of the asymmetric critic.

``VecReadingMemory`` replaces each observation by the features of
``jointgym.agents.memory.ObservationMemory`` (the last ``frames`` readings, amplitude-free)
and, for ``jointgym.agents.networks.AsymmetricCriticPolicy``, appends what only the critic
may see while training (``privileged_features``): the plant's true state in the energy-free
form of ``obs="normalized"``, the episode's friction coefficient, the fraction of the episode
gone and, last, ``log(E / E_ref)``.
"""

from __future__ import annotations

import math
from typing import Any

import gymnasium as gym
import numpy as np
from stable_baselines3.common.vec_env import VecEnv, VecEnvWrapper

from jointgym.agents.memory import ObservationMemory
from jointgym.envs.batch_base import ENERGY_FLOOR, unit_energy_view

#: the friction coefficient's offset and scale in the privileged features
_MU_CENTRE, _MU_SCALE = 0.5, 10.0


def privileged_size(base: Any) -> int:
    """Entries of ``privileged_features`` for the jointgym SB3 adapter ``base``."""
    return int(base.state.shape[1]) + 3


def privileged_features(base: Any) -> np.ndarray:
    """``[x / obs_scale * sqrt(E_scale / E), 10 (mu - 0.5), t / T, log(E / E_ref)]`` of every env
    (E, s + 3): the state's direction at unit energy, the friction coefficient, the time gone and
    the stored energy."""
    batch = base.batch
    core = batch.core
    direction, log_energy = unit_energy_view(core.x / batch.obs_scale, core.energy, core.energy_ref,
                                             batch.energy_scale)
    mu = _MU_SCALE * (core.mu - _MU_CENTRE)
    gone = batch.steps * batch.dt / batch.T
    return np.concatenate((direction, mu[:, None], gone[:, None], log_energy[:, None]), axis=1)


class VecReadingMemory(VecEnvWrapper):
    """Observations -> memory features (+ privileged features when ``privileged``).

    :param venv: the wrapped VecEnv (its observations are the task's readings)
    :param base: the jointgym SB3 adapter under it (for the privileged features)
    :param frames: readings kept
    :param privileged: append ``privileged_features``
    """

    def __init__(self, venv: VecEnv, base: Any, frames: int, privileged: bool) -> None:
        self.memory = ObservationMemory(frames, int(venv.observation_space.shape[0]))
        self.base = base
        self.privileged = privileged
        size = self.memory.size + (privileged_size(base) if privileged else 0)
        space = gym.spaces.Box(-np.inf, np.inf, (size,), np.float32)
        super().__init__(venv, observation_space=space)

    def _features(self, obs: np.ndarray, starts: np.ndarray | None) -> np.ndarray:
        features = self.memory.push(obs, starts)
        if self.privileged:
            features = np.concatenate((features, privileged_features(self.base).astype(np.float32)), axis=1)
        return features

    def reset(self) -> np.ndarray:
        obs = self.venv.reset()
        self.memory.reset(self.num_envs)
        return self._features(obs, None)

    def step_wait(self) -> tuple[np.ndarray, np.ndarray, np.ndarray, list[dict[str, Any]]]:
        obs, rewards, dones, infos = self.venv.step_wait()
        for i in np.flatnonzero(dones):  # SB3 bootstraps truncated episodes from these
            info = infos[i]
            if "terminal_observation" in info:
                info["terminal_observation"] = self._terminal_features(info, i)
        return self._features(obs, dones), rewards, dones, infos

    def _terminal_features(self, info: dict[str, Any], i: int) -> np.ndarray:
        """An ended episode's last features; its privileged state direction is unknown after the
        reset (zeros), its ``mu`` and energy come from the final info."""
        features = self.memory.peek(info["terminal_observation"], np.array([i]))[0]
        if not self.privileged:
            return features
        extra = np.zeros(privileged_size(self.base), dtype=np.float32)
        energy_ref = float(info["energy_ref"])
        extra[-3] = _MU_SCALE * (float(info["mu"]) - _MU_CENTRE)
        extra[-2] = 1.0
        extra[-1] = math.log(max(float(info["energy"]), ENERGY_FLOOR * energy_ref) / energy_ref)
        return np.concatenate((features, extra))
