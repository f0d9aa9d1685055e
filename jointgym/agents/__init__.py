"""Policies with the ``predict(obs, state=None, episode_start=None, deterministic=True)`` shape of
stable-baselines3 models, so the evaluator treats a trained network and a classical law alike."""

from jointgym.agents.base import Policy, StateFeedbackPolicy
from jointgym.agents.laws import ConstantPolicy, KLawPolicy, PassivePolicy
from jointgym.agents.lqr import ClippedLQRPolicy
from jointgym.agents.spec_grammar import POLICY_FORMS
from jointgym.agents.specs import parse_policy

__all__ = [
    "ClippedLQRPolicy", "ConstantPolicy", "KLawPolicy", "POLICY_FORMS", "PassivePolicy", "Policy",
    "StateFeedbackPolicy", "parse_policy",
]
