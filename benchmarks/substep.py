"""Speed of one batched solver substep: the numpy reference ``LCPCore.step`` and ``JointCore.advance``.

1024 environments of the paper's two-beam model (one mode per beam), each hit by a random pulse
(the environments' default distribution) and given a random normal force, advanced until some
joints stick and others slip. The script then times

* ``LCPCore.step`` (the numpy reference of the scheme, on the system's ``OneJointStructure``) on
  that batch (the same inputs every call, so the stuck/slipping mix stays fixed), and
* ``JointCore.advance(normal_force, substeps)`` per substep (energies and friction work included),
  with the compiled kernel, for 1 substep per call and for 10 (the environments' default),
  from the same starting state each run,

and prints microseconds per substep and the ratio to a reference measured in the same run: one
``(1024, 4) @ (4, 4)`` numpy matmul, so the figure can be compared across machines.

Run: ``.venv/bin/python benchmarks/substep.py [--envs 1024] [--repeat 7]``.
"""

from __future__ import annotations

import argparse
import timeit

import numpy as np

from jointgym.dynamics import JointCore, TwoBeamModel, TwoBeamParams, reference_energy
from jointgym.dynamics.lcp_step import LCPCore
from jointgym.dynamics.model import OneJointStructure
from jointgym.dynamics.pulse import sample_pulses


def best_time(func, number: int, repeat: int, setup=None) -> float:
    """Best of ``repeat`` runs of ``number`` calls, per call [s] (``setup`` before each run)."""
    return min(timeit.repeat(func, setup=setup or (lambda: None), number=number, repeat=repeat)) / number


def build_cores(n_envs: int, h: float, seed: int) -> tuple[JointCore, LCPCore, np.ndarray]:
    """The kernel's core of ``n_envs`` environments mid-run with a mix of stuck and slipping
    joints, its numpy reference in the same state, and the normal forces."""
    rng = np.random.default_rng(seed)
    model = TwoBeamModel(TwoBeamParams(n_modes=1))
    system = model.system()
    core = JointCore(system, h, n_envs)
    pulses = sample_pulses(rng, n_envs)
    G = model.force_vector(np.array([p.beam for p in pulses]), np.array([p.x for p in pulses]))
    amp = np.array([p.amp for p in pulses])
    dur = np.array([p.dur for p in pulses])
    x0 = np.zeros((n_envs, system.size))
    core.reset(np.arange(n_envs), x0, G, amp, dur, np.full(n_envs, system.mu),
               reference_energy(system, x0, G, amp, dur))
    normal_force = rng.uniform(0.0, 100.0, n_envs)
    core.advance(normal_force, int(round(0.2 / h)))
    reference = LCPCore(OneJointStructure(system), h, n_envs)
    reference.reset(np.arange(n_envs), core.x, G, amp, dur, core.mu[:, None], core.stuck[:, None])
    reference.step_count[:] = core.step_count
    reference.applied[:, 0] = normal_force
    return core, reference, normal_force


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--envs", type=int, default=1024)
    parser.add_argument("--h", type=float, default=1e-4, help="solver step [s]")
    parser.add_argument("--repeat", type=int, default=7)
    parser.add_argument("--seed", type=int, default=0)
    args = parser.parse_args()

    core, reference, normal_force = build_cores(args.envs, args.h, args.seed)
    bound = reference.bounds(normal_force[:, None])
    stuck = core.stuck.copy()
    _, stuck_after, _, _ = reference.step(bound)
    print(f"{args.envs} environments, one mode per beam, h = {args.h:g} s: "
          f"{100 * stuck.mean():.0f} % stuck at the start of the timed step, "
          f"{100 * stuck_after.mean():.0f} % at its end")

    a = np.random.default_rng(1).standard_normal((args.envs, 4))
    b = np.random.default_rng(2).standard_normal((4, 4))
    ref = best_time(lambda: a @ b, 2000, args.repeat)
    step = best_time(lambda: reference.step(bound), 500, args.repeat)

    snapshot = (core.x.copy(), core.stuck.copy(), core.step_count.copy(), core.energy.copy(),
                core.applied_force.copy())

    def restore() -> None:
        core.x[:], core.stuck[:], core.step_count[:], core.energy[:], core.applied_force[:] = snapshot

    advance = {}
    for substeps in (1, 10):
        calls = max(1, 200 // substeps)
        advance[substeps] = best_time(lambda m=substeps: core.advance(normal_force, m), calls, args.repeat,
                                      setup=restore) / substeps
    print(f"{'reference (E,4)@(4,4) matmul:':44s} {1e6 * ref:8.2f} us")
    print(f"{'LCPCore.step (numpy) per substep:':44s} {1e6 * step:8.2f} us  ({step / ref:6.1f} x reference)")
    for substeps, per in advance.items():
        label = f"JointCore.advance({substeps:2d} substeps) per substep:"
        print(f"{label:44s} {1e6 * per:8.2f} us  ({per / ref:6.1f} x reference)")


if __name__ == "__main__":
    main()
