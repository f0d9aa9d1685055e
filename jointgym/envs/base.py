"""Gymnasium shells around :class:`~jointgym.envs.batched.JointBatch`: a single environment (a
batch of one) and a native vector environment (a batch of ``num_envs``), with the attributes the
evaluator and the training code read. The physics and the bookkeeping live in the batch."""

from __future__ import annotations

from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium import spaces
from gymnasium.vector import AutoresetMode, VectorEnv
from gymnasium.vector.utils import batch_space

from jointgym.envs.batched import JointBatch

RENDER_MODES = ("rgb_array",)
#: a vector environment renders at most this many of its environments
RENDER_MAX_ENVS = 16
#: observations are of order one; the space is declared as [-OBS_BOUND, OBS_BOUND] in every entry
OBS_BOUND = 1e3


def _check_render_mode(render_mode: str | None) -> str | None:
    if render_mode is not None and render_mode not in RENDER_MODES:
        raise ValueError(f"render_mode must be None or one of {', '.join(RENDER_MODES)}; got {render_mode!r}")
    return render_mode


def _spaces(batch: JointBatch) -> tuple[spaces.Box, spaces.Box]:
    action = spaces.Box(0.0, batch.N_max, shape=(1,), dtype=np.float32)
    observation = spaces.Box(-OBS_BOUND, OBS_BOUND, shape=(batch.obs_size,), dtype=np.float32)
    return action, observation


class _BatchAttributes:
    """Attributes shared by the single and the vector environment (read from the batch)."""

    batch: JointBatch

    @property
    def config(self) -> Any:
        """The :class:`~jointgym.envs.config.JointEnvConfig` of every setting."""
        return self.batch.config

    @property
    def nominal_model(self) -> Any:
        """The :class:`~jointgym.envs.batched.NominalModel` a model-based controller may use."""
        return self.batch.nominal_model

    @property
    def model(self) -> Any:
        """The :class:`~jointgym.dynamics.model.TwoBeamModel` (``None`` for the SDOF joint)."""
        return self.batch.model

    @property
    def system(self) -> Any:
        """The :class:`~jointgym.dynamics.model.LinearJointSystem` the solver steps."""
        return self.batch.system

    @property
    def params(self) -> Any:
        return self.batch.plant.params

    @property
    def passive(self) -> Any:
        """The passive joint's law when the plant is the passive joint, else ``None``."""
        return self.batch.passive

    @property
    def obs_scale(self) -> np.ndarray:
        """With ``obs="full"`` the observation is ``x / obs_scale`` (before noise)."""
        return self.batch.obs_scale

    @property
    def obs_mode(self) -> str:
        return self.batch.obs_mode

    @property
    def dt(self) -> float:
        return self.batch.dt

    @property
    def substeps(self) -> int:
        return self.batch.substeps

    @property
    def T(self) -> float:
        return self.batch.T

    @property
    def N_max(self) -> float:
        return self.batch.N_max

    @property
    def max_episode_steps(self) -> int:
        return self.batch.max_episode_steps


class BatchedSingleEnv(_BatchAttributes, gym.Env):
    """A single environment: a batch of one. Infos hold Python floats and bools."""

    metadata = {"render_modes": list(RENDER_MODES), "render_fps": 50}

    def __init__(self, batch: JointBatch, render_mode: str | None = None) -> None:
        self.render_mode = _check_render_mode(render_mode)
        self.batch = batch
        self.action_space, self.observation_space = _spaces(batch)
        self._index = np.zeros(1, dtype=np.int64)
        self._shape = (1,)
        self._started = False
        self._renderer: Any = None

    @property
    def state(self) -> np.ndarray:
        """The modal state ``x`` (s,) (Eq. 18), a copy."""
        return self.batch.core.x[0].copy()

    @staticmethod
    def _python(info: dict[str, np.ndarray]) -> dict[str, Any]:
        """The batch-of-one info as Python floats (bools for ``stuck``), in one conversion."""
        keys = [key for key, value in info.items() if value.dtype != bool]
        out: dict[str, Any] = dict(zip(keys, np.concatenate([info[k] for k in keys]).tolist(), strict=True))
        for key, value in info.items():
            if value.dtype == bool:
                out[key] = bool(value[0])
        return out

    def reset(self, *, seed: int | None = None, options: dict[str, Any] | None = None):
        super().reset(seed=seed)
        obs, info = self.batch.reset(self._index, self.np_random, options)
        self._started = True
        return obs[0], self._python(info)

    def step(self, action: Any):
        if not self._started:
            raise RuntimeError("call reset() before step()")
        force = self.batch.normal_force_one(action)
        obs, reward, truncated, info = self.batch.step_one(force, self.np_random)
        return obs, reward, False, truncated, info

    def render(self) -> np.ndarray | None:
        if self.render_mode is None:
            gym.logger.warn(
                "render() called without a render_mode; make the env with render_mode='rgb_array'"
            )
            return None
        from jointgym.envs.render import Renderer

        if self._renderer is None:
            self._renderer = Renderer(self.batch)
        return self._renderer.frame(0)

    def close(self) -> None:
        if self._renderer is not None:
            self._renderer.close()
            self._renderer = None


class BatchedVectorEnv(_BatchAttributes, VectorEnv):
    """A native vector environment over one batch, autoreset mode ``NEXT_STEP``.

    Infos are dicts of arrays (num_envs,) with Gymnasium's ``_key`` masks (all True: every key is
    set for every environment at every step). In the step after an episode ends, that
    environment is reset: its observation and info are the reset's, its reward 0 and its flags
    False, and its action is ignored.
    """

    metadata = {
        "render_modes": list(RENDER_MODES),
        "render_fps": 50,
        "autoreset_mode": AutoresetMode.NEXT_STEP,
    }

    def __init__(self, batch: JointBatch, render_mode: str | None = None) -> None:
        self.render_mode = _check_render_mode(render_mode)
        self.batch = batch
        self.num_envs = batch.num_envs
        self.single_action_space, self.single_observation_space = _spaces(batch)
        self.action_space = batch_space(self.single_action_space, self.num_envs)
        self.observation_space = batch_space(self.single_observation_space, self.num_envs)
        self._shape = (self.num_envs, 1)
        self._all = np.arange(self.num_envs)
        self._autoreset = np.zeros(self.num_envs, dtype=bool)
        self._started = False
        self._renderer: Any = None
        mask = np.ones(self.num_envs, dtype=bool)
        mask.flags.writeable = False
        self._mask = mask
        self._masks: dict[str, np.ndarray] | None = None
        self._restart = "none"  # which environments reset in the next step: "none", "some", "all"

    @property
    def state(self) -> np.ndarray:
        """The modal states ``x`` (num_envs, s) (Eq. 18), a copy."""
        return self.batch.state

    def _with_masks(self, info: dict[str, np.ndarray]) -> dict[str, np.ndarray]:
        masks = self._masks
        if masks is None or len(masks) != len(info):
            masks = self._masks = {"_" + key: self._mask for key in info}
        info.update(masks)
        return info

    def reset(self, *, seed: int | None = None, options: dict[str, Any] | None = None):
        """Reset every environment (or those of ``options["reset_mask"]``, a bool array)."""
        super().reset(seed=seed)
        options = dict(options or {})
        mask = options.pop("reset_mask", None)
        if mask is not None:
            mask = np.asarray(mask)
            if mask.shape != (self.num_envs,) or mask.dtype != bool:
                raise ValueError(f"options['reset_mask'] must be a bool array of shape ({self.num_envs},)")
            index = np.flatnonzero(mask)
            if not self._started and len(index) != self.num_envs:
                raise ValueError("the first reset must reset every environment (no reset_mask)")
            per_env = {k: _select(k, v, mask, self.num_envs) for k, v in options.items()}
        else:
            index = self._all
            per_env = options
        obs, info = self.batch.reset(index, self.np_random, per_env)
        self._started = True
        self._autoreset[index] = False
        self._restart = "none" if not self._autoreset.any() else "all" if self._autoreset.all() else "some"
        if len(index) != self.num_envs:
            full_obs, full_info = self._current()
            full_obs[index] = obs
            for key, value in info.items():
                full_info[key][index] = value
            obs, info = full_obs, full_info
        return obs, self._with_masks(info)

    def _current(self) -> tuple[np.ndarray, dict[str, np.ndarray]]:
        """Observations and infos of every environment as they stand (for partial resets)."""
        return self.batch.current_observation(), self.batch.current_info()

    def step(self, actions: Any):
        if not self._started:
            raise RuntimeError("call reset() before step()")
        batch = self.batch
        force = batch.normal_force(actions, self._shape)
        restart = self._autoreset
        if self._restart == "all":
            obs, info = batch.reset(self._all, self.np_random, None)
            rewards = np.zeros(self.num_envs)
            truncated = np.zeros(self.num_envs, dtype=bool)
        else:
            obs, rewards, truncated, info = batch.step(force, self.np_random)
            if self._restart == "some":
                index = np.flatnonzero(restart)
                reset_obs, reset_info = batch.reset(index, self.np_random, None)
                obs[index] = reset_obs
                rewards[index] = 0.0
                truncated[index] = False
                for key, value in reset_info.items():
                    info[key][index] = value
        self._autoreset = truncated.copy()
        self._restart = "none" if not truncated.any() else "all" if truncated.all() else "some"
        terminated = np.zeros(self.num_envs, dtype=bool)
        return obs, rewards, terminated, truncated, self._with_masks(info)

    def render(self) -> tuple[np.ndarray, ...] | None:
        """Frames of the first ``min(num_envs, 16)`` environments."""
        if self.render_mode is None:
            gym.logger.warn(
                "render() called without a render_mode; make the env with render_mode='rgb_array'"
            )
            return None
        from jointgym.envs.render import Renderer

        if self._renderer is None:
            self._renderer = Renderer(self.batch)
        return tuple(self._renderer.frame(i) for i in range(min(self.num_envs, RENDER_MAX_ENVS)))

    def close_extras(self, **kwargs: Any) -> None:
        if self._renderer is not None:
            self._renderer.close()
            self._renderer = None


def _select(key: str, value: Any, mask: np.ndarray, n: int) -> Any:
    """The entries of a per-environment reset option for the environments being reset."""
    if key == "x0" and value is not None and np.ndim(value) == 2:
        return np.asarray(value)[mask] if len(value) == n else value
    if key in ("pulse", "mu") and isinstance(value, (list, tuple, np.ndarray)) and len(value) == n:
        return [v for v, keep in zip(value, mask, strict=True) if keep]
    return value
