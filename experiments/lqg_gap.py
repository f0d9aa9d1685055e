"""Where clipped-LQG's gap to the full-state oracle comes from: J split over the episode.

Runs ``paper``, ``clipped-lqr`` (the full-state oracle) and ``clipped-lqg`` (R as given) on a
task's standard suite and splits each episode's ``J`` (the sum of the per-step costs, the negated
rewards) into the first ``--early`` seconds and the rest, so the part of the gap made while the
estimate starts at rest and the unknown pulse acts is seen apart from the rest.

Run: ``.venv/bin/python experiments/lqg_gap.py [--task jointgym/TwoBeamSensors-v0] [--R 1e-4]
[--early 0.02]``.
"""

from __future__ import annotations

import argparse

import numpy as np

from jointgym.agents.specs import parse_policy
from jointgym.envs.tasks import task_kwargs
from jointgym.envs.two_beam import TwoBeamVectorEnv
from jointgym.evaluation.scenarios import standard_suite


def costs(spec: str, kwargs: dict, seed: int = 0) -> np.ndarray:
    """Per-step costs (episodes, steps) of ``spec`` on the standard suite."""
    scenarios = standard_suite()
    env = TwoBeamVectorEnv(num_envs=len(scenarios), **kwargs)
    policy = parse_policy(spec)
    policy.bind(env)
    pulses = [
        {"beam": s.pulse.beam, "x": s.pulse.x, "amp": s.pulse.amp, "dur": s.pulse.dur} for s in scenarios
    ]
    obs, _ = env.reset(seed=seed, options={"pulse": pulses})
    state, start = None, np.ones(len(scenarios), dtype=bool)
    out = []
    for _ in range(env.max_episode_steps):
        action, state = policy.predict(obs, state, start)
        obs, reward, _, _, _ = env.step(action)
        start[:] = False
        out.append(-reward)
    return np.array(out).T


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--task", default="jointgym/TwoBeamSensors-v0")
    parser.add_argument("--R", type=float, default=None, help="clipped-LQG's R (default its default)")
    parser.add_argument("--early", type=float, default=0.02, help="the early window [s] (0.02)")
    parser.add_argument("--set", action="append", default=[], metavar="KEY=VALUE",
                        help="change a numeric task setting (e.g. obs_noise=0, substeps=1)")
    args = parser.parse_args()
    kwargs = task_kwargs(args.task)
    for item in args.set:
        key, _, value = item.partition("=")
        kwargs[key] = type(kwargs.get(key, 0.0))(float(value)) if key in kwargs else float(value)
    lqg = "clipped-lqg" if args.R is None else f"clipped-lqg:R={args.R:g}"
    k = int(round(args.early / kwargs.get("dt", 1e-3)))
    rows = {spec: costs(spec, kwargs) for spec in ("paper", "clipped-lqr", lqg)}
    print(f"{args.task}: J split at t = {args.early:g} s (mean over the standard suite)")
    print(f"{'policy':28s} {'J':>8s} {'J early':>9s} {'J rest':>8s}")
    for spec, c in rows.items():
        print(
            f"{spec:28s} {c.sum(1).mean():8.4f} {c[:, :k].sum(1).mean():9.4f} {c[:, k:].sum(1).mean():8.4f}"
        )
    gap = rows[lqg].sum(1).mean() - rows["clipped-lqr"].sum(1).mean()
    early = rows[lqg][:, :k].sum(1).mean() - rows["clipped-lqr"][:, :k].sum(1).mean()
    share = 100 * early / gap
    window = f"the first {args.early:g} s"
    print(f"clipped-LQG - oracle: {gap:.4f}, of which {early:.4f} ({share:.0f} %) in {window}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
