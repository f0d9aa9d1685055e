"""Convergence of the several-joint fixed-step solver to the event-driven reference.

Three spans (1.0, 1.8, 1.2 m), two active joints at constant normal forces (20 N and 8 N), two modes
per span, the paper's pulse on span 1 at 0.3 of its length; both joints stick and slip several
times in the 0.1 s. The error is the largest state difference on the 1 ms grid over the largest
state entry of the reference; the order is the least-squares slope of log error against log h.

A second case replaces joint 2 by a steep passive joint (``k1 = 1e6 N/m``, ``alpha = 10 deg``,
``k0 = 0``) with joint 1 at 10 N; a third by the paper's Fig. 9 joint (``k0 = 5 N``, ``k1 = 2e5 N/m``,
``alpha = 10 deg``), held at its vertex from the start until it breaks away.

Run: ``.venv/bin/python experiments/chain_convergence.py``.
"""

from __future__ import annotations

import numpy as np

from jointgym.dynamics.event_driven import simulate_structure_exact
from jointgym.dynamics.joints import PassiveLaw
from jointgym.dynamics.lcp_step import LCPKernelCore
from jointgym.dynamics.structure import StructureModel, StructureParams

STEPS = (2e-4, 1e-4, 5e-5, 2.5e-5, 1.25e-5, 6.25e-6)


def measure(model: StructureModel, force: np.ndarray) -> None:
    G = model.force_vector(1, 0.3)[0]
    exact = simulate_structure_exact(model, force, 0.1, G=G, amp=25.0, dur=0.01)
    events = [(round(t, 5), kind, joint + 1) for t, kind, joint in exact.events if kind != "pulse"]
    print(f"reference: {len(exact.phases)} phases; events (t [s], kind, joint): {events}")
    times = np.arange(1, 101) * 1e-3
    reference = exact.states(times)
    errors = []
    for h in STEPS:
        core = LCPKernelCore(model, h, 1)
        core.reset([0], np.zeros((1, model.size)), G[None], 25.0, 0.01)
        states = []
        for _ in times:
            core.advance(force[None], int(round(1e-3 / h)))
            states.append(core.x[0].copy())
        errors.append(np.abs(np.array(states) - reference).max() / np.abs(reference).max())
        print(f"h = {h:.3e} s: relative error {errors[-1]:.3e}")
    order = np.polyfit(np.log(STEPS), np.log(errors), 1)[0]
    print(f"least-squares order: {order:.2f}")


def main() -> int:
    spans = (1.0, 1.8, 1.2)
    print("two active joints, 20 N and 8 N")
    two_active = StructureParams(L=spans, n_modes=2, kinds=("active", "active"))
    measure(StructureModel(two_active), np.array([20.0, 8.0]))
    print("an active joint at 10 N and a steep passive joint")
    law = PassiveLaw(k0=0.0, k1=1_000_000.0, alpha_deg=10.0)
    measure(StructureModel(StructureParams(L=spans, n_modes=2, kinds=("active", "passive"), passive=law)),
            np.array([10.0]))
    print("an active joint at 10 N and the Fig. 9 passive joint")
    law = PassiveLaw(k0=5.0, k1=200_000.0, alpha_deg=10.0)
    measure(StructureModel(StructureParams(L=spans, n_modes=2, kinds=("active", "passive"), passive=law)),
            np.array([10.0]))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
