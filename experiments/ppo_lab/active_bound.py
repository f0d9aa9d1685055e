"""Headroom bound on validation (random:16 seed 7): clipped-LQR's J split into the pulse phase and
after, against the cost-to-go of an unconstrained (active) LQR with R -> 0 from the same post-pulse
state.

Run: PYTHONPATH=. python experiments/ppo_lab/active_bound.py (a few seconds)."""

import numpy as np
from scipy.linalg import solve_continuous_are

from jointgym.agents.lqr import clipped_normal_force, solve_lqr
from jointgym.dynamics.model import OneJointStructure
from jointgym.envs.two_beam import TwoBeamVectorEnv
from jointgym.evaluation.scenarios import parse_scenario

val = parse_scenario("random:16", 7)
n = len(val)
env = TwoBeamVectorEnv(num_envs=n)
opts = {
    "pulse": [{"beam": s.pulse.beam, "x": s.pulse.x, "amp": s.pulse.amp, "dur": s.pulse.dur} for s in val]
}
obs, info = env.reset(seed=0, options=opts)
S = env.system
g = solve_lqr(OneJointStructure(S)).gain
Eref = np.asarray(info["energy_ref"])
X = solve_continuous_are(S.A, S.B[:, None], S.P, np.array([[1e-9]]))
kend = np.array([int(np.ceil(s.pulse.dur / 1e-3)) + 1 for s in val])
Jc = np.zeros(n)
at = np.zeros(n)
bnd = np.zeros(n)
Eend = np.zeros(n)
for k in range(1000):
    if k in set(kend):
        m = kend == k
        x = env.state
        at[m] = Jc[m]
        bnd[m] = np.einsum("ei,ij,ej->e", x, X, x)[m] / 2 / Eref[m]
        Eend[m] = S.linear_energy(x)[m] / Eref[m]
    N = np.clip(clipped_normal_force(env.state, g, S.D2[None], S.mu * S.r)[..., 0], 0, 500)
    obs, r, *_, info = env.step(N[:, None].astype(np.float32))
    Jc -= r
b2 = np.array([s.pulse.beam == 2 for s in val])
for name, m in [("beam1", ~b2), ("beam2", b2)]:
    print(
        name,
        "J",
        Jc[m].mean().round(5),
        "J during pulse",
        at[m].mean().round(5),
        "E_end/Eref",
        Eend[m].mean().round(3),
        "realized after",
        (Jc - at)[m].mean().round(5),
        "active bound after",
        bnd[m].mean().round(5),
    )
