"""Validation J of clipped-LQR under simple perturbations: full force during the first steps or the
pulse, Gaussian noise on the lqr-additive action, a constant additive action.

Run: PYTHONPATH=. python experiments/ppo_lab/lqr_perturbations.py (a few seconds)."""

import numpy as np

from jointgym.agents.lqr import clipped_normal_force, solve_lqr
from jointgym.dynamics.model import OneJointStructure
from jointgym.envs.two_beam import TwoBeamVectorEnv
from jointgym.evaluation.scenarios import parse_scenario

val = parse_scenario("random:16", 7)
n = len(val)
b2 = np.array([s.pulse.beam == 2 for s in val])


def run(lock_steps=0, noise=0.0, seed=0, add=0.0):
    env = TwoBeamVectorEnv(num_envs=n)
    opts = {
        "pulse": [{"beam": s.pulse.beam, "x": s.pulse.x, "amp": s.pulse.amp, "dur": s.pulse.dur} for s in val]
    }
    env.reset(seed=0, options=opts)
    S = env.system
    g = solve_lqr(OneJointStructure(S)).gain
    rng = np.random.default_rng(seed)
    J = np.zeros(n)
    dur = np.array([s.pulse.dur for s in val])
    gn = np.sqrt(g[0] @ np.linalg.solve(S.P, g[0]))
    for k in range(1000):
        x = env.state
        N = clipped_normal_force(x, g, S.D2[None], S.mu * S.r)[..., 0]
        top = gn * np.sqrt(2 * S.linear_energy(x)) / (S.mu * S.r)
        N = N + (rng.normal(size=n) * noise + add) * 0.5 * top
        if lock_steps == "pulse":
            N = np.where(k * 1e-3 < dur, 500, N)
        elif k < lock_steps:
            N[:] = 500
        _, r, *_ = env.step(np.clip(N, 0, 500)[:, None].astype(np.float32))
        J -= r
    return J.mean(), J[~b2].mean(), J[b2].mean()


print("lqr", run())
for L in [2, 5, 10, "pulse"]:
    print("lock", L, run(L))
for s in [0.02, 0.05, 0.135]:
    print("additive noise", s, run(noise=s))
for a in [-0.1, -0.03, 0.03, 0.1]:
    print("additive const", a, run(add=a))
