"""A trained PPO policy as the evaluator uses it: SB3 model, observation statistics, action map."""

from __future__ import annotations

import json
import pickle
from pathlib import Path
from typing import Any

import numpy as np

from jointgym.training.actions import ActionMap, VectorActionParametrization, map_params

MODEL_FILE = "model.zip"
NORMALIZE_FILE = "vecnormalize.pkl"
META_FILE = "policy.json"


class TrainedPolicy:
    """``predict`` maps observations through the training's running mean and variance to the
    network, whose action in [-1, 1] the wrapped environment turns into newtons.

    :param model: a stable-baselines3 PPO model
    :param meta: the run's ``policy.json`` (env id, env kwargs, action parametrisation, ...)
    :param obs_stats: ``(mean, var, clip, epsilon)`` of the observation normalisation, or None
    """

    def __init__(self, model: Any, meta: dict[str, Any], obs_stats: tuple | None) -> None:
        self.model = model
        self.meta = meta
        self.obs_stats = obs_stats
        self.action = dict(meta["action"])
        self.repeat = int(self.action.get("repeat", 1))
        self._held: np.ndarray | None = None
        self._age = 0
        # only the observation layout comes from training: the evaluation sets everything else
        # (T, dt, N_max, modes, ...), the same for every policy it scores
        trained_with = meta.get("env_kwargs", {})
        self.env_kwargs: dict[str, Any] = {"obs": trained_with.get("obs", "full")}

    @classmethod
    def load(cls, folder: str | Path) -> TrainedPolicy:
        """Load a run folder or checkpoint holding model.zip, policy.json (and vecnormalize.pkl)."""
        import torch
        from stable_baselines3 import PPO

        # a 64x64 MLP on a few dozen observations: one thread is fastest (more only contend)
        torch.set_num_threads(1)
        folder = Path(folder)
        if folder.is_file():
            folder = folder.parent
        for name in (MODEL_FILE, META_FILE):
            if not (folder / name).is_file():
                raise ValueError(f"{folder / name}: missing (a jointgym PPO run folder holds "
                                 f"{MODEL_FILE}, {META_FILE} and {NORMALIZE_FILE})")
        try:
            meta = json.loads((folder / META_FILE).read_text())
            meta["action"]["kind"]
        except (json.JSONDecodeError, KeyError, TypeError) as error:
            raise ValueError(f"{folder / META_FILE}: corrupt ({type(error).__name__}: {error})") from None
        try:
            model = PPO.load(folder / MODEL_FILE, device="cpu")
        except Exception as error:  # noqa: BLE001 - any failure to read the zip is a corrupt file
            raise ValueError(
                f"{folder / MODEL_FILE}: not a readable SB3 model ({type(error).__name__})"
            ) from None
        stats = None
        if meta.get("normalize", {}).get("norm_obs", False):
            if not (folder / NORMALIZE_FILE).is_file():
                raise ValueError(f"{folder / NORMALIZE_FILE}: missing (the policy was trained on "
                                 "normalised observations)")
            stats = load_obs_stats(folder / NORMALIZE_FILE)
        return cls(model, meta, stats)

    def bind(self, env: Any) -> None:
        expected = tuple(self.model.observation_space.shape)
        got = tuple(env.single_observation_space.shape)
        if expected != got:
            raise ValueError(
                f"PPO policy observation shape {expected} does not match the environment's {got} "
                f"(trained with env_kwargs {self.env_kwargs})"
            )
        mode = getattr(env, "obs_mode", None)
        if mode is not None and mode != self.env_kwargs.get("obs", "full"):
            raise ValueError(f"PPO policy was trained with obs={self.env_kwargs.get('obs', 'full')!r}, "
                             f"environment has obs={mode!r}")

    def wrap_env(self, env: Any) -> Any:
        action_map = ActionMap(self.action["kind"], env.system, env.N_max, env.dt, **map_params(self.action))
        return VectorActionParametrization(env, action_map)

    def normalize(self, observation: np.ndarray) -> np.ndarray:
        if self.obs_stats is None:
            return observation
        mean, var, clip, epsilon = self.obs_stats
        return np.clip((observation - mean) / np.sqrt(var + epsilon), -clip, clip).astype(np.float32)

    def predict(
        self,
        observation: np.ndarray,
        state: Any = None,
        episode_start: np.ndarray | None = None,
        deterministic: bool = True,
    ) -> tuple[np.ndarray, Any]:
        """The network's action in [-1, 1], held for ``repeat`` calls as in training."""
        restart = episode_start is not None and bool(np.any(episode_start))
        if self._held is None or restart or self._age >= self.repeat:
            self._held, _ = self.model.predict(self.normalize(observation), deterministic=deterministic)
            self._age = 0
        self._age += 1
        return self._held, None


def load_obs_stats(path: Path) -> tuple[np.ndarray, np.ndarray, float, float]:
    """Observation statistics from a pickled SB3 VecNormalize (no environment needed)."""
    try:
        with open(path, "rb") as handle:
            normalizer = pickle.load(handle)  # noqa: S301 - files written by jointgym train
        return (np.asarray(normalizer.obs_rms.mean), np.asarray(normalizer.obs_rms.var),
                float(normalizer.clip_obs), float(normalizer.epsilon))
    except Exception as error:  # noqa: BLE001
        raise ValueError(f"{path}: corrupt normalisation statistics ({type(error).__name__})") from None
