"""Validation J of clipped-LQR scaled by a constant, with other R, plus a viscous or constant term (how
flat J is around clipped-LQR).

Run: PYTHONPATH=. python experiments/ppo_lab/lqr_scale.py (a few seconds)."""

import numpy as np

from jointgym.agents.base import StateFeedbackPolicy
from jointgym.agents.lqr import clipped_normal_force, solve_lqr
from jointgym.agents.specs import parse_policy
from jointgym.evaluation.rollout import rollout
from jointgym.evaluation.scenarios import parse_scenario

val = parse_scenario("random:16", 7)


class P(StateFeedbackPolicy):
    def __init__(s, R=1e-4, scale=1.0, add=0.0, k2add=0.0):
        super().__init__()
        s.R = R
        s.scale = scale
        s.add = add
        s.k2add = k2add

    def on_bind(s):
        s.system = s.model.system
        s.g = solve_lqr(s.model, s.R).gain

    def normal_force(s, x):
        N = (
            clipped_normal_force(x, s.g, s.model.D2, s.system.mu * s.system.r)[:, 0] * s.scale
            + s.add
            + s.k2add * s.system.r * np.abs(x @ s.system.D2)
        )
        return np.clip(N, 0, s.N_max)


def J(p):
    return float(rollout(p, val).metrics["J"].mean())


paper = J(parse_policy("paper"))
base = J(P())
print("paper", paper, "lqr", base, base / paper)
for sc in [0.7, 0.85, 1.15, 1.3, 1.6, 2.0]:
    print("scale", sc, J(P(scale=sc)) / base)
for R in [3e-5, 3e-4, 1e-3]:
    print("R", R, J(P(R=R)) / base)
for k in [500, 1000, 2000]:
    print("k2add", k, J(P(k2add=k)) / base)
for a in [0.5, 2.0]:
    print("add", a, J(P(add=a)) / base)
