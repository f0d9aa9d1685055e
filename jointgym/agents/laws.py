"""The paper's law and the simple baselines: K-law (Eq. 3) on the joint's readings or on the
plant's state, constant force, free joint, passive."""

from __future__ import annotations

from typing import Any

import numpy as np

from jointgym.agents.base import ForcePolicy, JointReadingPolicy, StateFeedbackPolicy, task_batch
from jointgym.dynamics import validation as check
from jointgym.dynamics.joints import ACTIVE_GAIN_MAX, ActiveLaw, PassiveLaw
from jointgym.dynamics.paper_values import PAPER_ACTIVE_LAW, PAPER_K2, PAPER_PASSIVE_JOINTS

_FIG5 = PAPER_PASSIVE_JOINTS[5]


class KLawPolicy(JointReadingPolicy):
    """``N = K0 + K1 |x| + K2 |x_dot|`` with ``x = r theta`` (Eq. 3); the paper's best law is
    ``K2 = 6000 N/(m/s)``, ``K0 = K1 = 0`` (Fig. 11). On a several-joint task it acts at every
    active joint from that joint's own readings (decentralised and collocated)."""

    def __init__(self, K0: float = 0.0, K1: float = 0.0, K2: float = PAPER_K2) -> None:
        super().__init__()
        self.law = ActiveLaw(K0=K0, K1=K1, K2=K2)

    def normal_force(self, theta: np.ndarray, theta_dot: np.ndarray) -> np.ndarray:
        return self.law.normal_force(theta, theta_dot, self.r)


class StateKLawPolicy(StateFeedbackPolicy):
    """The K-law, Eq. 3, on the plant's modal state: ``N = K0 + K1 r |theta| + K2 r |theta_dot|``
    with ``theta = D1 x``, at every active joint from its own joint's state on a several-joint
    task (decentralised and collocated). On a task with readings it is an oracle (it reads the
    plant's true state), beside ``KLawPolicy``, which reads the joint's encoder.

    :param law: the gains (default the paper's Fig. 11 law, ``K2 = 6000 N/(m/s)``)
    """

    def __init__(self, law: ActiveLaw = PAPER_ACTIVE_LAW) -> None:
        super().__init__()
        if not isinstance(law, ActiveLaw):
            raise ValueError(f"law must be an ActiveLaw, got {type(law).__name__}")
        self.law = law

    def normal_force(self, x: np.ndarray) -> np.ndarray:
        return self.law.normal_force(*self.joint_state(x), self.model.params.r)


class ConstantPolicy(ForcePolicy):
    """A constant normal force ``N`` [N] (classic dry friction); ``N = 0`` is the free joint. It
    reads nothing, so it acts on every task; on a several-joint task every active joint presses
    ``N``."""

    def __init__(self, N: float = 0.0) -> None:
        self.law = ActiveLaw(K0=check.nonnegative("N", N, ACTIVE_GAIN_MAX["K0"], " N"))
        self.force = self.law.K0
        self.joints = 1  # the task's active joints

    def bind(self, env: Any) -> None:
        """``ValueError`` for a force above the task's ``N_max`` (it would be clipped unseen)."""
        batch = task_batch(env)
        N_max = float(batch.N_max)
        if self.force > N_max:
            raise ValueError(f"constant: N = {self.force:g} N is above the task's largest normal force; "
                             f"allowed 0 <= N <= N_max = {N_max:g} N")
        self.N_max = N_max
        self.joints = len(batch.structure.active)

    def forces(self, observation: np.ndarray) -> np.ndarray:
        return np.full((len(observation), self.joints), self.force)


class PassivePolicy(ForcePolicy):
    """The passive joint of Eqs. 6-7: a different plant whose normal force follows the geometry.

    It takes no action; ``env_kwargs`` make the environment's plant the passive joint. The
    defaults are Fig. 5's joint.
    """

    def __init__(self, k0: float = _FIG5.k0, k1: float = _FIG5.k1, alpha: float = _FIG5.alpha_deg) -> None:
        self.law = PassiveLaw(k0=k0, k1=k1, alpha_deg=alpha)
        self.env_kwargs: dict[str, Any] = {
            "passive": {"k0": self.law.k0, "k1": self.law.k1, "alpha": self.law.alpha_deg}
        }

    def bind(self, env: Any) -> None:
        if getattr(env, "passive", None) is None:
            raise ValueError("PassivePolicy needs an environment made with passive={k0, k1, alpha}")

    def forces(self, observation: np.ndarray) -> np.ndarray:
        return np.zeros(len(observation))
