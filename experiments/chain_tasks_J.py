"""``J`` of the chain controllers on ``jointgym/BeamChain-v0`` and ``jointgym/BeamChainField-v0``,
over the same 64 pulses of each task (``reset(seed=0)``): no force, the paper's law at
each joint from its own encoder readings (realisable), the same law on the plant's true state and
the centralised clipped LQR (``R = 1e-4``, the one-joint default; designed on the plant's model with
the nominal ``mu``); on the Field task also the clipped LQG on the readings (a Kalman filter on the
2-mode nominal model, delay and lag compensated; :mod:`jointgym.agents.lqg`). On the Field task
the true-state laws are oracles, not realisable.

``--criteria`` prints instead the benchmark's figures beside ``J`` (means over the episodes; the
``*_ratio`` columns against the same episodes with the friction joints free, at 0.25 of every span).
``--field-ablation`` also runs the two true-state laws on the Field task without the actuator lag,
without the ``mu`` spread, and without both.

Run: ``.venv/bin/python experiments/chain_tasks_J.py [--episodes 64] [--criteria] [--field-ablation]``.
"""

from __future__ import annotations

import argparse

import numpy as np

from jointgym.agents.laws import ConstantPolicy, KLawPolicy, StateKLawPolicy
from jointgym.agents.lqg import ClippedLQGPolicy
from jointgym.agents.lqr import ClippedLQRPolicy
from jointgym.envs.tasks import CHAIN_TASK_IDS
from jointgym.evaluation.rollout import drawn_J, rollout, with_twin_ratios
from jointgym.evaluation.scenarios import Scenario


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--episodes", type=int, default=64)
    parser.add_argument("--field-ablation", action="store_true")
    parser.add_argument("--criteria", action="store_true")
    args = parser.parse_args(argv)
    if args.criteria:
        return criteria(args.episodes)
    print("| task | controller | oracle | J mean | J median |")
    print("|---|---|---|---:|---:|")
    for task in CHAIN_TASK_IDS:
        for name, policy in (("zero force", ConstantPolicy(0.0)),
                             ("paper law, own readings", KLawPolicy()),
                             ("paper law, true state", StateKLawPolicy()),
                             ("clipped LQR, true state", ClippedLQRPolicy()),
                             *((("clipped LQG, readings", ClippedLQGPolicy()),) if "Field" in task else ())):
            J = drawn_J(policy, args.episodes, seed=0, task=task)
            oracle = "yes" if getattr(policy, "oracle", False) else "no"
            print(f"| {task} | {name} | {oracle} | {J.mean():.4f} | {np.median(J):.4f} |", flush=True)
    if args.field_ablation:
        print("\n| BeamChainField-v0 with | paper law, true state | clipped LQR, true state |")
        print("|---|---:|---:|")
        for label, changes in (("the task's settings", {}), ("no actuator lag", {"actuator_tau": 0.0}),
                               ("no mu spread", {"mu_range": None}),
                               ("neither", {"actuator_tau": 0.0, "mu_range": None})):
            law, lqr = (drawn_J(policy, args.episodes, seed=0, task="jointgym/BeamChainField-v0",
                                     **changes).mean() for policy in (StateKLawPolicy(), ClippedLQRPolicy()))
            print(f"| {label} | {law:.4f} | {lqr:.4f} |", flush=True)
    return 0


def criteria(episodes: int) -> int:
    keys = ("J", "t_1pct", "final_fraction", "peak_force", "mean_force", "stuck_fraction", "peak_disp_ratio",
            "rms_disp_ratio", "peak_acc_ratio", "rms_acc_ratio")
    print("| task | controller | " + " | ".join(keys) + " |")
    print("|---|---|" + "---:|" * len(keys))
    for task in CHAIN_TASK_IDS:
        for name, policy in (("paper law, own readings", KLawPolicy()),
                             ("clipped LQR, true state", ClippedLQRPolicy()),
                             *((("clipped LQG, readings", ClippedLQGPolicy()),) if "Field" in task else ())):
            drawn = [Scenario(f"e{i}", None) for i in range(episodes)]
            free = rollout(ConstantPolicy(0.0), drawn, {}, seed=0, task=task)
            m = with_twin_ratios(rollout(policy, drawn, {}, seed=0, task=task), free).metrics
            reached = np.isfinite(m["t_1pct"])
            cells = []
            for key in keys:
                if key == "t_1pct":
                    mean = np.mean(m[key][reached]) if reached.any() else float("nan")
                    cells.append(f"{mean:.3f} ({reached.sum()}/{len(reached)})")
                else:
                    cells.append(f"{np.mean(m[key]):.4g}")
            print(f"| {task.split('/')[1]} | {name} | " + " | ".join(cells) + " |", flush=True)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
