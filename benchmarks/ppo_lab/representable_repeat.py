"""The same ceiling for the residual with base 16 when one decision is held for several control periods.

Run: PYTHONPATH=. python benchmarks/ppo_lab/representable_repeat.py (a few seconds)."""

import numpy as np

from jointgym.agents.lqr import clipped_normal_force, lqr_gain
from jointgym.envs.two_beam import TwoBeamVectorEnv
from jointgym.evaluation.scenarios import parse_scenario

val = parse_scenario("random:16", 7)
n = len(val)
env = TwoBeamVectorEnv(num_envs=n)
S = env.system
g = lqr_gain(S)
opts = {
    "pulse": [{"beam": s.pulse.beam, "x": s.pulse.x, "amp": s.pulse.amp, "dur": s.pulse.dur} for s in val]
}
def paper(x):
    return 6000 * S.r * np.abs(x @ S.D2)
def lqr(x):
    return clipped_normal_force(x, g, S)


def run(rep, B):
    env.reset(seed=0, options=opts)
    J = np.zeros(n)
    m = None
    for k in range(1000):
        x = env.state
        if k % rep == 0:
            p = paper(x)
            m = np.clip(np.log(np.maximum(lqr(x), 1e-30) / np.maximum(p, 1e-30)) / np.log(B), -1, 1)
        N = paper(x) * B**m
        _, r, *_ = env.step(np.clip(N, 0, 500)[:, None].astype(np.float32))
        J -= r
    return J.mean()


P = run(1, 1.0000001) if False else None
env.reset(seed=0, options=opts)
J = np.zeros(n)
for _k in range(1000):
    _, r, *_ = env.step(np.clip(paper(env.state), 0, 500)[:, None].astype(np.float32))
    J -= r
P = J.mean()
for rep in [1, 2, 5, 10]:
    print("rep", rep, "res16 mimic J/paper", run(rep, 16) / P)
