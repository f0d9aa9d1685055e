"""Rollout (one policy-improvement step) over clipped-LQR: every D ms until LAST ms pick, among
candidate force rules held for D ms, the one whose continuation with clipped-LQR for H ms stores
the least energy; the remaining pulse is a pulse of the remaining duration.

Run: PYTHONPATH=. python experiments/ppo_lab/rollout_improvement.py D H LAST [SPEC] [--post-pulse]
(SPEC defaults to random:16, seed 7). From t = 0, pulse included, with 10 rules; ``--post-pulse``
decides from 25 ms on (after every pulse) with the 8 rules that are not low constant forces."""

import sys
import time

import numpy as np

from jointgym.agents.lqr import clipped_normal_force, solve_lqr
from jointgym.dynamics.core import JointCore
from jointgym.dynamics.model import OneJointStructure
from jointgym.envs.two_beam import TwoBeamVectorEnv
from jointgym.evaluation.scenarios import parse_scenario

post_pulse = "--post-pulse" in sys.argv
args = [a for a in sys.argv[1:] if a != "--post-pulse"]
D = int(args[0])
H = int(args[1])
LAST = int(args[2])
spec = args[3] if len(args) > 3 else "random:16"
START = 25 if post_pulse else 0
val = parse_scenario(spec, 7)
n = len(val)
env = TwoBeamVectorEnv(num_envs=n)
S = env.system
g = solve_lqr(OneJointStructure(S)).gain
gn = np.sqrt(g[0] @ np.linalg.solve(S.P, g[0]))
opts = {
    "pulse": [{"beam": s.pulse.beam, "x": s.pulse.x, "amp": s.pulse.amp, "dur": s.pulse.dur} for s in val]
}
core = env.batch.core
beam = np.array([s.pulse.beam for s in val])
frac = np.array([s.pulse.x for s in val])
amp = np.array([s.pulse.amp for s in val])
dur = np.array([s.pulse.dur for s in val])
G = env.batch.plant.force_vector(beam, frac)


def lqr(x):
    return np.clip(clipped_normal_force(x, g, S.D2[None], S.mu * S.r)[..., 0], 0, 500)


def top(x):
    return gn * np.sqrt(2 * S.linear_energy(x)) / (S.mu * S.r)


rules = [
    lambda x: 0 * lqr(x),
    lambda x: 0.5 * lqr(x),
    lqr,
    lambda x: 2 * lqr(x),
    lambda x: 4 * lqr(x),
    lambda x: lqr(x) + 0.02 * top(x),
    lambda x: lqr(x) + 0.05 * top(x),
    lambda x: np.full(len(x), 500.0),
]
if not post_pulse:
    rules += [lambda x: np.full(len(x), 100.0), lambda x: np.full(len(x), 20.0)]
C = len(rules)
sim = JointCore(S, core.h, n * C)
b2 = beam == 2


def episode(improve):
    env.reset(seed=0, options=opts)
    J = np.zeros(n)
    chosen = []
    k = 0
    while k < 1000:
        if improve and START <= k < LAST and (k - START) % D == 0:
            x = np.repeat(env.state, C, axis=0)
            st = np.repeat(core.stuck, C)
            rem = np.repeat(np.maximum(dur - k * 1e-3, 0.0), C)
            on = rem > 0
            sim.reset(
                np.arange(n * C),
                x,
                np.repeat(G, C, axis=0),
                np.where(on, np.repeat(amp, C), 0.0),
                np.where(on, rem, 1e-3),
                np.full(n * C, S.mu),
                np.ones(n * C),
            )
            sim.stuck[:] = st
            cost = np.zeros(n * C)
            for j in range(D + H):
                if j < D:
                    N = np.empty(n * C)
                    for c in range(C):
                        N[c::C] = rules[c](sim.x[c::C])
                else:
                    N = lqr(sim.x)
                cost += sim.advance(np.clip(N, 0, 500), 10).energy_integral
            best = cost.reshape(n, C).argmin(1)
            chosen.append(best)
            for _ in range(D):
                x = env.state
                N = np.array([rules[best[i]](x[i : i + 1])[0] for i in range(n)])
                _, r, *_ = env.step(np.clip(N, 0, 500)[:, None].astype(np.float32))
                J -= r
                k += 1
            continue
        _, r, *_ = env.step(lqr(env.state)[:, None].astype(np.float32))
        J -= r
        k += 1
    return J, chosen


t0 = time.time()
J0, _ = episode(False)
J1, ch = episode(True)
print(
    f"{spec}{' post-pulse' if post_pulse else ''} D={D} H={H} last={LAST}:"
    f" lqr {J0.mean():.6f} improved {J1.mean():.6f}"
    f" ratio {J1.mean() / J0.mean():.5f} beam1 {J1[~b2].mean() / J0[~b2].mean():.5f}"
    f" beam2 {J1[b2].mean() / J0[b2].mean():.5f}  ({time.time() - t0:.0f}s)"
)
ch = np.array(ch)
print("rule choice counts", np.bincount(ch.ravel(), minlength=C))
print("first decisions", ch[:5])
