"""The policy interface and the base of the classical state-feedback laws."""

from __future__ import annotations

from typing import Any, Protocol

import numpy as np


class Policy(Protocol):
    """What the evaluator needs of a policy.

    ``env_kwargs`` are the environment settings the policy needs (its observation layout, or the
    passive plant); ``bind`` hands it the environment it will act in, before the first ``predict``.
    """

    env_kwargs: dict[str, Any]

    def bind(self, env: Any) -> None: ...

    def predict(
        self,
        observation: np.ndarray,
        state: Any = None,
        episode_start: np.ndarray | None = None,
        deterministic: bool = True,
    ) -> tuple[np.ndarray, Any]: ...


class StateFeedbackPolicy:
    """A law ``N = f(x)`` on the modal state, read back from the full observation
    (``obs = x / obs_scale``). Subclasses implement :meth:`normal_force`.

    After :meth:`bind` it knows the model (``system``: ``D1``, ``D2``, ``r``, nominal ``mu``) and
    ``N_max``; the commanded force is clipped to ``[0, N_max]`` as the environment would.
    """

    env_kwargs: dict[str, Any] = {"obs": "full"}

    def __init__(self) -> None:
        self.system = None
        self.obs_scale: np.ndarray | None = None
        self.N_max = np.inf

    def bind(self, env: Any) -> None:
        if getattr(env, "obs_mode", "full") != "full":
            raise ValueError(
                f"{type(self).__name__} needs the full-state observation (obs='full'), "
                f"got obs={env.obs_mode!r}"
            )
        self.system = env.system
        self.obs_scale = np.asarray(env.obs_scale, dtype=float)
        self.N_max = float(env.N_max)
        self.on_bind()

    def on_bind(self) -> None:
        """Hook for laws that precompute from the model."""

    def state_from_obs(self, observation: np.ndarray) -> np.ndarray:
        if self.obs_scale is None:
            raise RuntimeError(f"{type(self).__name__}.bind(env) must be called before predict")
        observation = np.atleast_2d(np.asarray(observation, dtype=float))
        if observation.shape[-1] != self.obs_scale.shape[0]:
            raise ValueError(
                f"{type(self).__name__}: observation has {observation.shape[-1]} entries, the "
                f"environment's full state has {self.obs_scale.shape[0]}"
            )
        return observation * self.obs_scale

    def normal_force(self, x: np.ndarray) -> np.ndarray:
        raise NotImplementedError

    def predict(
        self,
        observation: np.ndarray,
        state: Any = None,
        episode_start: np.ndarray | None = None,
        deterministic: bool = True,
    ) -> tuple[np.ndarray, Any]:
        """Normal force [N], shape (n_envs, 1) float32, and no recurrent state."""
        single = np.ndim(observation) == 1
        force = np.clip(self.normal_force(self.state_from_obs(observation)), 0.0, self.N_max)
        action = force.astype(np.float32)[:, None]
        return (action[0] if single else action), None
