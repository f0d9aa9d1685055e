"""A stable-baselines3 ``VecEnv`` over the same batched core as the native vector environment.

SB3 does not take Gymnasium vector environments; ``make_sb3_vec_env`` gives it the batch
directly, so PPO steps ``n_envs`` environments with one numpy call per step and no per-env Python
loop over the physics. SB3's conventions apply: a finished episode is reset in the same step, its
last observation is ``infos[i]["terminal_observation"]`` and ``infos[i]["TimeLimit.truncated"]``
is True (episodes only truncate), rewards are float32. To keep the per-step cost flat, the
per-environment info dicts are empty except at the end of an episode, where they also hold the
final step's info (``t``, ``J``, ``energy``, ...); the batched info of the last step is
``last_info`` (dict of arrays) on the adapter.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium.envs.registration import load_env_creator
from gymnasium.utils import seeding
from stable_baselines3.common.vec_env.base_vec_env import VecEnv, VecEnvIndices

from jointgym.dynamics import validation as check
from jointgym.envs.base import BatchedVectorEnv
from jointgym.envs.registration import register_envs


class JointSB3VecEnv(VecEnv):
    """SB3 ``VecEnv`` driving the batch of a jointgym vector environment ``vector_env``.

    Attributes the training code reads (``system``, ``N_max``, ``dt``, ``obs_scale``, ``state``,
    ...) are those of ``vector_env``.
    """

    def __init__(self, vector_env: BatchedVectorEnv) -> None:
        self.vector_env = vector_env
        self.batch = vector_env.batch
        self._actions: np.ndarray | None = None
        self.last_info: dict[str, np.ndarray] = {}
        super().__init__(
            vector_env.num_envs, vector_env.single_observation_space, vector_env.single_action_space
        )

    def __getattr__(self, name: str) -> Any:
        if name.startswith("_") or "vector_env" not in self.__dict__:
            raise AttributeError(name)
        return getattr(self.__dict__["vector_env"], name)

    # -- VecEnv API -------------------------------------------------------------------------------
    def seed(self, seed: int | None = None) -> list[int | None]:
        """Seed the next reset (SB3's ``VecEnv.seed``); ``ValueError`` naming ``seed`` unless it
        is ``None`` or a whole number >= 0."""
        return list(super().seed(check.seed("seed", seed)))

    def reset(self) -> np.ndarray:
        seed = self._seeds[0]
        if seed is not None:  # the batch has one generator: the first env's seed seeds it
            self.vector_env.np_random, _ = seeding.np_random(seed)
        options = _merge_options(self._options, self.num_envs)
        obs, info = self.batch.reset(np.arange(self.num_envs), self.vector_env.np_random, options)
        self.vector_env._started = True
        self.last_info = info
        self._reset_seeds()
        self._reset_options()
        return obs

    def step_async(self, actions: np.ndarray) -> None:
        self._actions = actions

    def step_wait(self) -> tuple[np.ndarray, np.ndarray, np.ndarray, list[dict[str, Any]]]:
        actions = np.asarray(self._actions)
        if actions.ndim == 1:
            actions = actions[:, None]
        batch = self.batch
        force = batch.normal_force(actions, self.vector_env._shape)  # (n_envs, entries of the action)
        rng = self.vector_env.np_random
        obs, rewards, dones, info = batch.step(force, rng)
        self.last_info = info
        infos: list[dict[str, Any]] = [{} for _ in range(self.num_envs)]
        if dones.any():
            index = np.flatnonzero(dones)
            final = {key: value[index] for key, value in info.items()}
            terminal = obs[index]
            reset_obs, _ = batch.reset(index, rng, None)
            obs[index] = reset_obs
            for k, i in enumerate(index):
                entry = {key: value[k].tolist() for key, value in final.items()}  # per-joint entries: lists
                entry["terminal_observation"] = terminal[k]
                entry["TimeLimit.truncated"] = True
                infos[i] = entry
        return obs, rewards.astype(np.float32), dones.copy(), infos

    def close(self) -> None:
        self.vector_env.close()

    def get_attr(self, attr_name: str, indices: VecEnvIndices = None) -> list[Any]:
        value = getattr(self.vector_env, attr_name)
        return [value for _ in self._get_indices(indices)]

    def set_attr(self, attr_name: str, value: Any, indices: VecEnvIndices = None) -> None:
        setattr(self.vector_env, attr_name, value)

    def env_method(
        self, method_name: str, *method_args, indices: VecEnvIndices = None, **method_kwargs
    ) -> list[Any]:
        result = getattr(self.vector_env, method_name)(*method_args, **method_kwargs)
        return [result for _ in self._get_indices(indices)]

    def env_is_wrapped(self, wrapper_class: type[gym.Wrapper], indices: VecEnvIndices = None) -> list[bool]:
        return [False for _ in self._get_indices(indices)]

    def get_images(self) -> Sequence[np.ndarray | None]:
        frames = self.vector_env.render()
        return list(frames) if frames is not None else [None]


def _merge_options(options: list[dict[str, Any]], n: int) -> dict[str, Any] | None:
    """SB3's per-env reset options as the batch's: a key set for some envs becomes a list
    (``None`` where unset: drawn as usual)."""
    keys = sorted({key for entry in options for key in entry})
    if not keys:
        return None
    merged: dict[str, Any] = {}
    for key in keys:
        values = [entry.get(key) for entry in options]
        if key == "x0":
            if any(v is None for v in values):
                raise ValueError("set_options: 'x0' must be given for every environment or none")
            merged[key] = np.stack([np.asarray(v, dtype=float) for v in values])
        else:
            merged[key] = values
    return merged


def make_sb3_vec_env(env_id: str, n_envs: int, seed: int | None = None, **kwargs: Any) -> JointSB3VecEnv:
    """A stable-baselines3 ``VecEnv`` of ``n_envs`` jointgym environments on one batched core.

    :param env_id: any jointgym id (``"jointgym/TwoBeamField-v0"``, ``"jointgym/BeamChain-v0"``, ...;
        a ``"jointgym:"`` prefix is accepted)
    :param n_envs: number of environments
    :param seed: seed of the first reset (the batch has one generator), default random
    :param kwargs: environment arguments, as for ``gymnasium.make``
    """
    register_envs()
    check.seed("seed", seed)
    name = env_id.split(":", 1)[1] if ":" in env_id else env_id
    try:
        spec = gym.spec(name)
    except gym.error.Error as error:
        raise ValueError(f"unknown environment {env_id!r}: {error}") from None
    if spec.vector_entry_point is None:
        from jointgym.envs.registration import CHAIN_ENV_IDS, ENV_IDS

        raise ValueError(f"{env_id!r} has no native vector environment; jointgym ids: "
                         f"{', '.join((*ENV_IDS, *CHAIN_ENV_IDS))}")
    creator = spec.vector_entry_point
    creator = load_env_creator(creator) if isinstance(creator, str) else creator
    vector_env = creator(num_envs=n_envs, **{**spec.kwargs, **kwargs})
    venv = JointSB3VecEnv(vector_env)
    if seed is not None:
        venv.seed(seed)
    return venv
