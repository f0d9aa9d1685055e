"""Placement study on ``jointgym/BeamChain-v0`` (issue 21): which of the 3 interior supports get the
active joints, the others passive (the paper's Fig. 9 joint: ``k0 = 5 N``, ``k1 = 2e5 N/m``,
``alpha = 10 deg``) or free, and what centralised control buys over the collocated law there.

For every placement (:func:`jointgym.evaluation.chain.placements`: 13 of them) and controller, ``J``
over the same ``--episodes`` pulses (drawn by ``reset(seed=0)``, every span, the task's pulse
distribution):

- ``paper law``: ``N_j = K2 r |theta_dot_j|`` at each active joint, ``K2 = 6000 N/(m/s)`` (decentralised);
- ``K-law (tuned)``: the same with ``K2`` the best of ``K2_GRID`` on ``--tune-episodes`` other pulses
  (``reset(seed=1)``), per placement (decentralised);
- ``clipped LQR``: the full-state LQR with the one-joint default ``R`` (not tuned here), each joint's
  force only where its desired moment dissipates (centralised, the oracle).

Writes ``placement.json`` and ``placement.png`` (mean ``J`` per placement and controller with the 95 %
bootstrap interval of the mean over episodes) in ``--out`` and prints the table.

Run: ``.venv/bin/python experiments/chain_placement.py [--episodes 64] [--tune-episodes 32]
[--out docs/tasks/beam-chain]``.
"""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path

import numpy as np

from jointgym.agents.chain import ChainClippedLQR, ChainLawPolicy
from jointgym.dynamics.joints import ActiveLaw
from jointgym.dynamics.paper_values import PAPER_K2
from jointgym.evaluation.chain import chain_scores, placements

#: the K2 values the tuned K-law chooses from [N/(m/s)]
K2_GRID = (750.0, 1500.0, 3000.0, 6000.0, 12000.0)
BOOTSTRAP_REPS = 2000


def mean_interval(values: np.ndarray, seed: int = 0) -> tuple[float, float]:
    """95 % percentile bootstrap interval of the mean of ``values``."""
    rng = np.random.default_rng(seed)
    means = rng.choice(values, size=(BOOTSTRAP_REPS, len(values))).mean(axis=1)
    low, high = np.percentile(means, [2.5, 97.5])
    return float(low), float(high)


def label(kinds: tuple[str, ...]) -> str:
    return " ".join({"active": "A", "passive": "P", "free": "F"}[k] for k in kinds)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--episodes", type=int, default=64)
    parser.add_argument("--tune-episodes", type=int, default=32)
    parser.add_argument("--out", type=Path, default=Path("docs/tasks/beam-chain"))
    args = parser.parse_args(argv)
    start = time.perf_counter()
    rows = []
    for kinds in placements(3):
        settings = {"kinds": kinds}
        tuning = {K2: float(chain_scores(ChainLawPolicy(ActiveLaw(K2=K2)), args.tune_episodes, seed=1,
                                         **settings).mean()) for K2 in K2_GRID}
        best_K2 = min(tuning, key=tuning.get)
        scores = {
            "paper law": chain_scores(ChainLawPolicy(ActiveLaw(K2=PAPER_K2)), args.episodes, seed=0,
                                      **settings),
            "K-law (tuned)": chain_scores(ChainLawPolicy(ActiveLaw(K2=best_K2)), args.episodes, seed=0,
                                          **settings),
            "clipped LQR": chain_scores(ChainClippedLQR(), args.episodes, seed=0, **settings),
        }
        row = {"kinds": list(kinds), "label": label(kinds), "n_active": kinds.count("active"),
               "tuned_K2": best_K2, "controllers": {}}
        for name, J in scores.items():
            low, high = mean_interval(J)
            row["controllers"][name] = {"mean_J": float(J.mean()), "interval": [low, high],
                                        "median_J": float(np.median(J))}
        rows.append(row)
        cells = "  ".join(f"{name} {v['mean_J']:.4f}" for name, v in row["controllers"].items())
        print(f"{row['label']}  (K2* = {best_K2:g})  {cells}", flush=True)
    args.out.mkdir(parents=True, exist_ok=True)
    result = {"task": "jointgym/BeamChain-v0", "episodes": args.episodes, "tune_episodes": args.tune_episodes,
              "K2_grid": list(K2_GRID), "seconds": round(time.perf_counter() - start, 1), "placements": rows}
    (args.out / "placement.json").write_text(json.dumps(result, indent=2) + "\n")
    plot(rows, args.out / "placement.png", args.episodes)
    print(f"wrote {args.out / 'placement.json'} and placement.png in {result['seconds']} s")
    return 0


def plot(rows: list[dict], path: Path, episodes: int) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    names = list(rows[0]["controllers"])
    fig, ax = plt.subplots(figsize=(11, 4.2))
    width = 0.8 / len(names)
    x = np.arange(len(rows))
    for i, name in enumerate(names):
        means = np.array([r["controllers"][name]["mean_J"] for r in rows])
        low = np.array([r["controllers"][name]["interval"][0] for r in rows])
        high = np.array([r["controllers"][name]["interval"][1] for r in rows])
        ax.bar(x + (i - (len(names) - 1) / 2) * width, means, width, yerr=[means - low, high - means],
               capsize=2, label=name)
    ax.set_xticks(x, [r["label"] for r in rows], rotation=0, fontsize=8)
    ax.set_ylabel("J (mean energy fraction, lower is better)")
    ax.set_xlabel("joint kinds at supports 1-3 (A active, P passive Fig. 9, F free)")
    ax.set_title(f"BeamChain-v0: J per placement and controller ({episodes} pulses, "
                 "95 % interval of the mean)")
    ax.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


if __name__ == "__main__":
    raise SystemExit(main())
