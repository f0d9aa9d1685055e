"""Validation J of the best an action parametrisation can do if it imitates clipped-LQR inside its
range (residual on the paper law with base B, damping gain up to c_max).

Also with the residual's decision held for several control periods.

Run: PYTHONPATH=. python experiments/ppo_lab/representable.py (a few seconds)."""

import numpy as np

from jointgym.agents.lqr import clipped_normal_force, solve_lqr
from jointgym.dynamics.model import OneJointStructure
from jointgym.dynamics.paper_values import PAPER_K2
from jointgym.envs.two_beam import TwoBeamVectorEnv
from jointgym.evaluation.scenarios import parse_scenario

val = parse_scenario("random:16", 7)
n = len(val)
env = TwoBeamVectorEnv(num_envs=n)
S = env.system
g = solve_lqr(OneJointStructure(S)).gain
opts = {
    "pulse": [{"beam": s.pulse.beam, "x": s.pulse.x, "amp": s.pulse.amp, "dur": s.pulse.dur} for s in val]
}


def run(f):
    env.reset(seed=0, options=opts)
    J = np.zeros(n)
    for _k in range(1000):
        x = env.state
        N = f(x)
        _, r, *_ = env.step(np.clip(N, 0, 500)[:, None].astype(np.float32))
        J -= r
    return J.mean()


def paper(x):
    return PAPER_K2 * S.r * np.abs(x @ S.D2)
def lqr(x):
    return clipped_normal_force(x, g, S.D2[None], S.mu * S.r)[..., 0]
P = run(paper)
L = run(lqr)
print("paper", P, "lqr/paper", L / P)
print(
    "residual-representable (clip lqr to [p/4,4p])",
    run(lambda x: np.clip(lqr(x), paper(x) / 4, 4 * paper(x))) / P,
)
print(
    "damping-gain representable (c<=16000)",
    run(lambda x: np.minimum(lqr(x), 16000 * S.r * np.abs(x @ S.D2))) / P,
)
print("damping-gain c<=32000", run(lambda x: np.minimum(lqr(x), 32000 * S.r * np.abs(x @ S.D2))) / P)
for k in [3000, 8000, 12000]:
    print("paper K2", k, run(lambda x, k=k: k * S.r * np.abs(x @ S.D2)) / P)
for B in [8, 16, 64]:
    print("residual base", B, run(lambda x, B=B: np.clip(lqr(x), paper(x) / B, B * paper(x))) / P)


def held_residual(rep: int, B: float):
    """The residual on the paper law with base B imitating clipped-LQR, its exponent chosen every
    ``rep`` control periods and held in between (the paper's force itself follows the state)."""
    held = {"k": 0, "m": None}

    def f(x):
        if held["k"] % rep == 0:
            ratio = np.maximum(lqr(x), 1e-30) / np.maximum(paper(x), 1e-30)
            held["m"] = np.clip(np.log(ratio) / np.log(B), -1, 1)
        held["k"] += 1
        return paper(x) * B ** held["m"]

    return f


for rep in [1, 2, 5, 10]:
    print("residual base 16, decision held", rep, "periods", run(held_residual(rep, 16)) / P)
