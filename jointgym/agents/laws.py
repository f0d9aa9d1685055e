"""The paper's law and the simple baselines: K-law (Eq. 3), constant force, free joint, passive."""

from __future__ import annotations

from typing import Any

import numpy as np

from jointgym.agents.base import JointReadingPolicy
from jointgym.dynamics.joints import ActiveLaw, PassiveLaw


class KLawPolicy(JointReadingPolicy):
    """``N = K0 + K1 |x| + K2 |x_dot|`` with ``x = r theta`` (Eq. 3); the paper's best law is
    ``K2 = 6000 N/(m/s)``, ``K0 = K1 = 0`` (Fig. 11)."""

    def __init__(self, K0: float = 0.0, K1: float = 0.0, K2: float = 6000.0) -> None:
        super().__init__()
        self.law = ActiveLaw(K0=K0, K1=K1, K2=K2)

    def normal_force(self, theta: np.ndarray, theta_dot: np.ndarray) -> np.ndarray:
        return self.law.normal_force(theta, theta_dot, self.r)


class ConstantPolicy:
    """A constant normal force ``N`` [N] (classic dry friction); ``N = 0`` is the free joint. It
    reads nothing, so it acts on every task."""

    env_kwargs: dict[str, Any] = {}

    def __init__(self, N: float = 0.0) -> None:
        self.law = ActiveLaw(K0=N)
        self.force = self.law.K0
        self.N_max = np.inf

    def bind(self, env: Any) -> None:
        self.N_max = float(env.N_max)

    def predict(
        self,
        observation: np.ndarray,
        state: Any = None,
        episode_start: np.ndarray | None = None,
        deterministic: bool = True,
    ) -> tuple[np.ndarray, Any]:
        n = 1 if np.ndim(observation) == 1 else np.shape(observation)[0]
        action = np.full((n, 1), min(self.force, self.N_max), dtype=np.float32)
        return (action[0] if np.ndim(observation) == 1 else action), None


class PassivePolicy:
    """The passive joint of Eqs. 6-7: a different plant whose normal force follows the geometry.

    It takes no action; ``env_kwargs`` make the environment's plant the passive joint.
    """

    def __init__(self, k0: float = 0.0, k1: float = 200000.0, alpha: float = 10.0) -> None:
        self.law = PassiveLaw(k0=k0, k1=k1, alpha_deg=alpha)
        self.env_kwargs: dict[str, Any] = {
            "passive": {"k0": self.law.k0, "k1": self.law.k1, "alpha": self.law.alpha_deg}
        }

    def bind(self, env: Any) -> None:
        if getattr(env, "passive", None) is None:
            raise ValueError("PassivePolicy needs an environment made with passive={k0, k1, alpha}")

    def predict(
        self,
        observation: np.ndarray,
        state: Any = None,
        episode_start: np.ndarray | None = None,
        deterministic: bool = True,
    ) -> tuple[np.ndarray, Any]:
        n = 1 if np.ndim(observation) == 1 else np.shape(observation)[0]
        action = np.zeros((n, 1), dtype=np.float32)
        return (action[0] if np.ndim(observation) == 1 else action), None
