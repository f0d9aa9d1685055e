"""Trajectory error of ``jointgym/TwoBeam-v0`` against the number of solver substeps per control step.

The same scenarios and actions are run through ``TwoBeamVectorEnv`` with ``substeps = m`` and with
a fine reference (``--reference``, default 200 substeps: 5 us solver steps; the solver converges
at first order). The error of a run is ``max_t |y(t) - y_ref(t)| / max_t |y_ref(t)|`` over the
control instants, for ``y1`` and ``y2`` (the larger), in percent of the peak. Policies (the
command held over each 1 ms control period):

* ``const25``: 25 N, the paper's Fig. 8 case;
* ``K2``: the paper's law ``N = 6000 r |theta_dot|`` sampled every control period;
* ``random``: uniform in [0, 500] N, drawn afresh every step (an untrained policy);
* ``bang``: 0 or 500 N at random every step (the harshest switching).

Scenarios: the paper's pulse and ``--random`` pulses from the environments' distribution.
The default ``substeps`` is the smallest count that keeps every policy within 0.5 % of the peak
on the paper's pulse.

Run: ``.venv/bin/python benchmarks/env_substeps.py [--random 9] [--reference 200]``.
"""

from __future__ import annotations

import argparse

import numpy as np

from jointgym.dynamics.paper_values import PAPER_K2
from jointgym.dynamics.pulse import PAPER_PULSE, sample_pulses
from jointgym.envs.two_beam import TwoBeamVectorEnv

POLICIES = ("const25", "K2", "random", "bang")


def run(substeps: int, pulses: list, steps: int, seed: int) -> np.ndarray:
    """y1, y2 at the control instants, (steps + 1, policies * pulses, 2)."""
    n = len(POLICIES) * len(pulses)
    env = TwoBeamVectorEnv(num_envs=n, substeps=substeps)
    options = {
        "pulse": [{"beam": p.beam, "x": p.x, "amp": p.amp, "dur": p.dur} for p in pulses] * len(POLICIES)
    }
    _, info = env.reset(seed=0, options=options)
    policy = np.repeat(np.arange(len(POLICIES)), len(pulses))
    rng = np.random.default_rng(seed)
    r = env.system.r
    outputs = [np.stack([info["y1"], info["y2"]], axis=1)]
    for _ in range(steps):
        uniform = rng.uniform(0.0, 500.0, n)
        bang = np.where(rng.random(n) < 0.5, 0.0, 500.0)
        paper = PAPER_K2 * r * np.abs(info["theta_dot"])
        command = np.choose(policy, [np.full(n, 25.0), paper, uniform, bang])
        _, _, _, _, info = env.step(command[:, None].astype(np.float32))
        outputs.append(np.stack([info["y1"], info["y2"]], axis=1))
    return np.array(outputs)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--random", type=int, default=9, help="random pulses besides the paper's")
    parser.add_argument("--reference", type=int, default=200, help="substeps of the reference run")
    parser.add_argument("--substeps", default="1,2,5,10,20", help="counts to measure")
    parser.add_argument("--seed", type=int, default=2026)
    args = parser.parse_args(argv)
    pulses = [PAPER_PULSE, *sample_pulses(np.random.default_rng(args.seed), args.random)]
    steps = 1000
    reference = run(args.reference, pulses, steps, args.seed)
    peak = np.abs(reference).max(axis=0)
    print(f"error in % of the peak (max over y1, y2); reference {args.reference} substeps")
    print(f"{'substeps':>8s}  " + "  ".join(f"{p + ' paper':>13s} {p + ' all':>11s}" for p in POLICIES))
    chosen = None
    for m in (int(v) for v in args.substeps.split(",")):
        y = run(m, pulses, steps, args.seed)
        error = 100.0 * (np.abs(y - reference).max(axis=0) / peak).max(axis=1)
        error = error.reshape(len(POLICIES), len(pulses))
        row = "  ".join(f"{e[0]:13.3f} {e.max():11.3f}" for e in error)
        print(f"{m:8d}  {row}")
        if chosen is None and error[:, 0].max() <= 0.5:
            chosen = m
    print(f"smallest substeps with every policy within 0.5 % on the paper's pulse: {chosen}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
