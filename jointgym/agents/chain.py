"""The paper's law at every active joint of a several-joint task from its own joint's true
state (``ChainLawPolicy``: on a task with readings an oracle, beside the realisable
``jointgym.agents.laws.KLawPolicy`` that reads each joint's encoder). The other controllers of the
several-joint tasks are the one-joint ones, which act at every active joint: ``KLawPolicy``,
``ConstantPolicy``, ``ClippedLQRPolicy`` (centralised), and ``ChainClippedLQG``."""

from __future__ import annotations

import numpy as np

from jointgym.agents.base import StateFeedbackPolicy
from jointgym.dynamics.joints import ActiveLaw
from jointgym.dynamics.paper_values import PAPER_ACTIVE_LAW


class ChainLawPolicy(StateFeedbackPolicy):
    """The paper's law, Eq. 3, at every active joint from its own joint's slip:
    ``N_j = K0 + K1 r |theta_j| + K2 r |theta_dot_j|`` (decentralised and collocated), on the
    modal state (an oracle on a task with readings).

    :param law: the gains (default the paper's Fig. 11 law, ``K2 = 6000 N/(m/s)``)
    """

    def __init__(self, law: ActiveLaw = PAPER_ACTIVE_LAW) -> None:
        super().__init__()
        if not isinstance(law, ActiveLaw):
            raise ValueError(f"law must be an ActiveLaw, got {type(law).__name__}")
        self.law = law

    def on_bind(self) -> None:
        if self.model is None:
            raise ValueError("ChainLawPolicy acts on a several-joint task; on one joint use KLawPolicy")

    def normal_force(self, x: np.ndarray) -> np.ndarray:
        model = self.model
        theta = x @ model.D1[model.active].T
        theta_dot = x @ model.D2[model.active].T
        return self.law.normal_force(theta, theta_dot, model.params.r)
