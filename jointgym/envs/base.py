"""Gymnasium shells around a ``StructureBatch`` (one joint or several): a single environment (a
batch of one) and a native vector environment (a batch of ``num_envs``), with the attributes the
evaluator and the training code read. The physics and the bookkeeping live in the batch.

What outside clients read, and where it comes from:

- the episode length: ``env.spec.max_episode_steps`` is ``round(T / dt)`` once ``gymnasium.make``
  has assigned the spec (Gymnasium's ``TimeAwareObservation`` and sb3-contrib's
  ``TimeFeatureWrapper`` read it); nothing is registered, so ``gymnasium.make`` adds no
  ``TimeLimit`` (the environments truncate themselves at ``T``);
- ``autoreset_mode`` (``gymnasium.vector.AutoresetMode``): ``NEXT_STEP`` (default), ``SAME_STEP``
  (torchrl's ``GymWrapper``) or ``DISABLED``, as an attribute and in ``metadata``;
- ``metadata["render_fps"]``: per instance from ``dt`` (see ``playback``).

Stepping an episode that reached ``T`` raises ``gymnasium.error.ResetNeeded``, as Gymnasium's
order enforcing does for a step before the first reset (the single environment, and the vector
environment with ``autoreset_mode=DISABLED`` for environments not reset since).
"""

from __future__ import annotations

import dataclasses
from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium import spaces
from gymnasium.envs.registration import EnvSpec
from gymnasium.error import ResetNeeded
from gymnasium.vector import AutoresetMode, VectorEnv
from gymnasium.vector.utils import batch_space

from jointgym.envs.batch_base import StructureBatch, check_options, python_info, unchanged_on_failure
from jointgym.envs.render import playback

RENDER_MODES = ("rgb_array",)
_ENDED = (
    "Cannot call step() after the episode ended (truncated at t = T = {T:g} s, step {steps}); "
    "call {what} first"
)
#: a vector environment renders at most this many of its environments
RENDER_MAX_ENVS = 16
#: observations are of order one; the space is declared as [-OBS_BOUND, OBS_BOUND] in every entry
OBS_BOUND = 1e3


def _check_render_mode(render_mode: str | None) -> str | None:
    if render_mode is not None and render_mode not in RENDER_MODES:
        raise ValueError(f"render_mode must be None or one of {', '.join(RENDER_MODES)}; got {render_mode!r}")
    return render_mode


def _render_metadata(cls_metadata: dict[str, Any], batch: StructureBatch) -> dict[str, Any]:
    """The class's metadata with this instance's ``render_fps`` and ``render_slow_motion``."""
    fps, slow_motion = playback(batch.dt)
    return {**cls_metadata, "render_fps": fps, "render_slow_motion": slow_motion}


def autoreset_mode_of(value: str | AutoresetMode) -> AutoresetMode:
    """``value`` as an ``AutoresetMode`` (an enum member or its value, such
    as ``"SameStep"``); ``ValueError`` naming the allowed ones otherwise."""
    if isinstance(value, AutoresetMode):
        return value
    try:
        return AutoresetMode(value)
    except ValueError:
        allowed = ", ".join(f"AutoresetMode.{m.name} ({m.value!r})" for m in AutoresetMode)
        raise ValueError(f"autoreset_mode must be one of {allowed}; got {value!r}") from None


def _spaces(batch: StructureBatch) -> tuple[spaces.Box, spaces.Box]:
    """The action space (one normal force per active joint [N]) and the observation space."""
    action = spaces.Box(0.0, batch.N_max, shape=(batch.n_active,), dtype=np.float32)
    observation = spaces.Box(-OBS_BOUND, OBS_BOUND, shape=(batch.obs_size,), dtype=np.float32)
    return action, observation


class _BatchAttributes:
    """Attributes shared by the single and the vector environment (read from the batch)."""

    batch: StructureBatch

    @property
    def config(self) -> Any:
        """The ``JointEnvConfig`` of every setting."""
        return self.batch.config

    @property
    def nominal_model(self) -> Any:
        """The ``NominalModel`` a model-based controller may use."""
        return self.batch.nominal_model

    @property
    def model(self) -> Any:
        """The ``TwoBeamModel`` (``None`` for the SDOF joint)."""
        return self.batch.model

    @property
    def system(self) -> Any:
        """The ``LinearJointSystem`` the solver steps."""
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
    """A single environment: a batch of one. Infos hold Python floats and bools.

    ``spec.max_episode_steps`` is ``round(T / dt)`` (filled in when ``gymnasium.make`` assigns
    the spec; ``None`` spec when the class is built directly, as for any Gymnasium env). A
    ``step`` after the step that truncated the episode raises ``gymnasium.error.ResetNeeded``
    (nothing changes; ``reset`` starts the next episode).
    """

    metadata = {"render_modes": list(RENDER_MODES), "render_fps": 50}

    def __init__(self, batch: StructureBatch, render_mode: str | None = None) -> None:
        self.render_mode = _check_render_mode(render_mode)
        self.batch = batch
        self.metadata = _render_metadata(type(self).metadata, batch)
        self.action_space, self.observation_space = _spaces(batch)
        self._index = np.zeros(1, dtype=np.int64)
        self._started = False
        self._ended = False
        self._spec: EnvSpec | None = None
        self._renderer: Any = None

    @property
    def spec(self) -> EnvSpec | None:
        """The spec ``gymnasium.make`` assigned, with ``max_episode_steps = round(T / dt)``."""
        return self._spec

    @spec.setter
    def spec(self, value: EnvSpec | None) -> None:
        if value is not None and value.max_episode_steps != self.max_episode_steps:
            value = dataclasses.replace(value, max_episode_steps=self.max_episode_steps)
        self._spec = value

    @property
    def state(self) -> np.ndarray:
        """The modal state ``x`` (s,) (Eq. 18), a copy."""
        return self.batch.core.x[0].copy()

    def reset(self, *, seed: int | None = None, options: dict[str, Any] | None = None):
        with unchanged_on_failure(self):
            super().reset(seed=seed)
            obs, info = self.batch.reset(self._index, self.np_random, options)
        self._started = True
        self._ended = False
        return obs[0], python_info(info)

    def step(self, action: Any):
        if not self._started:
            raise ResetNeeded("Cannot call env.step() before calling env.reset()")
        if self._ended:
            raise ResetNeeded(_ENDED.format(T=self.T, steps=self.max_episode_steps, what="env.reset()"))
        force = self.batch.normal_force_one(action)
        obs, reward, truncated, info = self.batch.step_one(force, self.np_random)
        self._ended = truncated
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
    """A native vector environment over one batch.

    ``autoreset_mode`` (``gymnasium.vector.AutoresetMode`` or its value, as Gymnasium's
    ``SyncVectorEnv`` takes it; also ``self.autoreset_mode`` and ``metadata["autoreset_mode"]``):

    - ``NEXT_STEP`` (default): in the step after an episode ends, that environment is reset: its
      observation and info are the reset's, its reward 0 and its flags False, and its action is
      ignored.
    - ``SAME_STEP``: an environment whose episode ends is reset in the same step; the step's
      reward and flags are returned, the observation and info are the reset's, and the final
      ones are in ``info["final_obs"]`` (an object array, ``None`` for the others) and
      ``info["final_info"]`` (a dict of arrays, zero for the others, with its own ``_key``
      masks), flagged by ``info["_final_obs"]`` and ``info["_final_info"]``, as in Gymnasium
      1.x's ``SyncVectorEnv``.
    - ``DISABLED``: never resets by itself; reset the ended environments with
      ``reset(options={"reset_mask": truncated})``. Stepping while one is not reset raises
      ``gymnasium.error.ResetNeeded`` (Gymnasium's ``SyncVectorEnv`` asserts).

    Infos are dicts of arrays (num_envs,) with Gymnasium's ``_key`` masks (all True: every key is
    set for every environment at every step, and after a partial reset too).

    Seeding: ``reset(seed=s)`` seeds **one** generator for the whole batch (``self.np_random``);
    the pulses (and ``mu`` draws, noise) of all environments come from it, so the same seed and
    ``num_envs`` give the same episodes here, but not the episodes of Gymnasium's ``sync`` or
    ``async`` vector envs of the same id, which seed environment ``i`` with ``s + i`` (equal to a
    single env's ``reset(seed=s + i)``). Pass the pulses as ``reset(options={"pulse": [...]})``
    to run the same episodes in both.
    """

    metadata = {
        "render_modes": list(RENDER_MODES),
        "render_fps": 50,
        "autoreset_mode": AutoresetMode.NEXT_STEP,
    }

    def __init__(
        self,
        batch: StructureBatch,
        render_mode: str | None = None,
        autoreset_mode: str | AutoresetMode = AutoresetMode.NEXT_STEP,
    ) -> None:
        self.render_mode = _check_render_mode(render_mode)
        self.autoreset_mode = autoreset_mode_of(autoreset_mode)
        self.batch = batch
        self.metadata = {
            **_render_metadata(type(self).metadata, batch),
            "autoreset_mode": self.autoreset_mode,
        }
        self.num_envs = batch.num_envs
        self.single_action_space, self.single_observation_space = _spaces(batch)
        self.action_space = batch_space(self.single_action_space, self.num_envs)
        self.observation_space = batch_space(self.single_observation_space, self.num_envs)
        self._shape = (self.num_envs, batch.n_active)
        self._all = np.arange(self.num_envs)
        # ended and not reset since (NEXT_STEP: reset in the next step; DISABLED: awaits reset())
        self._autoreset = np.zeros(self.num_envs, dtype=bool)
        self._started = False
        self._renderer: Any = None
        mask = np.ones(self.num_envs, dtype=bool)
        mask.flags.writeable = False
        self._mask = mask
        self._masks: dict[str, np.ndarray] | None = None
        self._restart = "none"  # which environments are in _autoreset: "none", "some", "all"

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
        with unchanged_on_failure(self):
            check_options(options)
            super().reset(seed=seed)
            options = dict(options or {})
            mask = options.pop("reset_mask", None)
            if mask is not None:
                mask = np.asarray(mask)
                if mask.shape != (self.num_envs,) or mask.dtype != bool:
                    raise ValueError(f"options['reset_mask'] must be a bool array of shape "
                                     f"({self.num_envs},)")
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

    def _reset_into(self, index: np.ndarray, obs: np.ndarray, info: dict[str, np.ndarray]) -> None:
        """Reset the environments ``index`` (drawn episodes) and write their observations and
        infos into a step's ``obs`` and ``info``."""
        reset_obs, reset_info = self.batch.reset(index, self.np_random, None)
        obs[index] = reset_obs
        for key, value in reset_info.items():
            info[key][index] = value

    def step(self, actions: Any):
        if not self._started:
            raise ResetNeeded("Cannot call env.step() before calling env.reset()")
        batch = self.batch
        force = batch.normal_force(actions, self._shape)
        mode = self.autoreset_mode
        final: dict[str, Any] | None = None
        if mode is AutoresetMode.NEXT_STEP:
            if self._restart == "all":
                obs, info = batch.reset(self._all, self.np_random, None)
                rewards = np.zeros(self.num_envs)
                truncated = np.zeros(self.num_envs, dtype=bool)
            else:
                obs, rewards, truncated, info = batch.step(force, self.np_random)
                if self._restart == "some":
                    index = np.flatnonzero(self._autoreset)
                    self._reset_into(index, obs, info)
                    rewards[index] = 0.0
                    truncated[index] = False
        else:
            if self._restart != "none":
                ended = np.flatnonzero(self._autoreset).tolist()
                what = f"reset(options={{'reset_mask': ...}}) for environments {ended}"
                raise ResetNeeded(_ENDED.format(T=self.T, steps=self.max_episode_steps, what=what))
            obs, rewards, truncated, info = batch.step(force, self.np_random)
            if mode is AutoresetMode.SAME_STEP and truncated.any():
                final = _final_entries(obs, truncated, info)
                self._reset_into(np.flatnonzero(truncated), obs, info)
        if mode is not AutoresetMode.SAME_STEP:
            self._autoreset = truncated.copy()
            self._restart = "none" if not truncated.any() else "all" if truncated.all() else "some"
        terminated = np.zeros(self.num_envs, dtype=bool)
        info = self._with_masks(info)
        if final is not None:
            info.update(final)
        return obs, rewards, terminated, truncated, info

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


def _final_entries(
    obs: np.ndarray, ended: np.ndarray, info: dict[str, np.ndarray]
) -> dict[str, Any]:
    """``final_obs``, ``final_info`` and their masks for the environments ``ended`` (a bool
    array), laid out as Gymnasium 1.x's ``SyncVectorEnv`` does in ``SAME_STEP`` mode."""
    index = np.flatnonzero(ended)
    final_obs = np.full(len(ended), None, dtype=object)
    for i in index:
        final_obs[i] = obs[i].copy()
    final_info: dict[str, np.ndarray] = {}
    for key, value in info.items():
        entry = np.zeros_like(value)
        entry[index] = value[index]
        final_info[key] = entry
        final_info["_" + key] = ended.copy()
    return {
        "final_obs": final_obs,
        "_final_obs": ended.copy(),
        "final_info": final_info,
        "_final_info": ended.copy(),
    }


def _select(key: str, value: Any, mask: np.ndarray, n: int) -> Any:
    """The entries of a per-environment reset option for the environments being reset."""
    if key == "x0" and value is not None and np.ndim(value) == 2:
        return np.asarray(value)[mask] if len(value) == n else value
    if key in ("pulse", "mu") and isinstance(value, (list, tuple, np.ndarray)) and len(value) == n:
        return [v for v, keep in zip(value, mask, strict=True) if keep]
    return value
