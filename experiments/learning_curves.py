"""Learning curves that compare learners: validation J / paper law against environment steps and
against wall time, one figure per task, every learner's seeds as a band.

Each ``--learner LABEL=SEEDS_FOLDER`` is a ``jointgym train --seeds`` folder (CMA-ES, the PPO
gain or per-step PPO, whose steps are its decisions times the action's repeat). A
seed's curve is its ``eval.csv`` (validation J on ``random:16`` seed 7 at each validation),
divided by the paper law's J on the same set (``paper_validation_J`` of its ``policy.json``).
Wall time: PPO's ``eval.csv`` records it per row; CMA-ES's has steps and J only, so its rows are
placed at ``wall_time_s * steps / timesteps`` (each generation costs the same). The line is the
median over seeds at each validation, the band the lowest to the highest seed.

Run: ``.venv/bin/python experiments/learning_curves.py --task jointgym/TwoBeamSensors-v0
--learner CMA-ES=docs/results/training/cma-es/TwoBeamSensors-v0
--learner PPO=docs/results/training/ppo/TwoBeamSensors-v0
--out docs/results/training/curves/TwoBeamSensors-v0.png``
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import numpy as np


def teacher_steps(meta: dict) -> int:
    """The control periods a run's teacher stepped before PPO: one episode of every env a round."""
    if "teacher" not in meta:
        return 0
    import gymnasium as gym

    import jointgym  # noqa: F401 - registers the ids

    env = gym.make_vec(meta["env_id"], num_envs=1, vectorization_mode="vector_entry_point",
                       **meta["env_kwargs"])
    episode = int(env.max_episode_steps)
    env.close()
    return len(meta["teacher"]["rounds"]) * int(meta["hyperparameters"]["n_envs"]) * episode


def seed_curve(run: Path) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """``(steps, wall seconds, J / paper law)`` of one seed's run folder; a per-step PPO run's
    ``timesteps`` count its decisions, each held for the action's ``repeat`` control periods, after
    the periods its teacher stepped, if it had one (whose wall time the first row holds): its rounds'
    validation J come first."""
    meta = json.loads((run / "policy.json").read_text())
    text = (run / "eval.csv").read_text()
    header = not text[:1].isdigit()
    rows = np.loadtxt(run / "eval.csv", delimiter=",", ndmin=2, skiprows=int(header))
    repeat = int((meta.get("action") or {}).get("repeat", 1))
    taught = teacher_steps(meta)
    steps, J = rows[:, 0] * repeat + taught, rows[:, 1]
    wall = rows[:, 2] if header else meta["wall_time_s"] * steps / max(meta["timesteps"], 1)
    if taught:  # the teacher's rounds, placed evenly over the steps and the wall time before PPO's first row
        rounds = meta["teacher"]["rounds"]
        share = np.arange(1, len(rounds) + 1) / len(rounds)
        steps = np.concatenate((taught * share, steps))
        wall = np.concatenate((wall[0] * share, wall))
        J = np.concatenate(([r["validation_J"] for r in rounds], J))
    return steps, wall, J / meta["paper_validation_J"]


def learner_curves(folder: Path) -> list[tuple[np.ndarray, np.ndarray, np.ndarray]]:
    summary = json.loads((folder / "seeds.json").read_text())
    return [seed_curve(folder / summary["runs"][str(seed)]["folder"]) for seed in summary["seeds"]]


def validation_set(folder: Path) -> str:
    """The validation set the seeds of ``folder`` were scored on (their first run's record)."""
    summary = json.loads((folder / "seeds.json").read_text())
    first = folder / summary["runs"][str(summary["seeds"][0])]["folder"] / "policy.json"
    return str(json.loads(first.read_text()).get("validation_set", "random:16 seed 7"))


def band(curves: list, column: int) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """``(x, median, low, high)`` over seeds, on the rows all seeds have (x: the median seed's)."""
    n = min(len(c[0]) for c in curves)
    x = np.median([c[column][:n] for c in curves], axis=0)
    y = np.array([c[2][:n] for c in curves])
    return x, np.median(y, axis=0), y.min(axis=0), y.max(axis=0)


def main() -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--task", required=True, help="the task id, for the title")
    parser.add_argument("--learner", action="append", required=True, metavar="LABEL=FOLDER")
    parser.add_argument("--out", required=True, help="the PNG to write")
    args = parser.parse_args()
    fig, axes = plt.subplots(1, 2, figsize=(11, 4.2 + 0.45 * len(args.learner)), sharey=True)
    for entry in args.learner:
        label, _, folder = entry.partition("=")
        curves = learner_curves(Path(folder))
        validated_on = validation_set(Path(folder))
        for ax, column in zip(axes, (0, 1), strict=True):
            x, median, low, high = band(curves, column)
            scale = 1e6 if column == 0 else 60.0
            (line,) = ax.plot(x / scale, median,
                              label=f"{label} (median of {len(curves)} seeds; validation: {validated_on})")
            ax.fill_between(x / scale, low, high, color=line.get_color(), alpha=0.2, lw=0)
    axes[0].set_xlabel("environment steps [millions]")
    axes[1].set_xlabel("wall time [min] (two seeds training at once on 2 cores)")
    axes[0].set_ylabel("validation J / paper law")
    for ax in axes:
        ax.grid(alpha=0.3)
    fig.suptitle(f"{args.task}: validation J of each learner on its validation set; "
                 "band: lowest to highest seed")
    handles, labels = axes[0].get_legend_handles_labels()
    fig.legend(handles, labels, loc="lower center", ncol=1, frameon=False)
    fig.tight_layout(rect=(0, 0.05 + 0.035 * len(labels), 1, 0.95))
    Path(args.out).parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(args.out, dpi=90)
    print(f"wrote {args.out}")


if __name__ == "__main__":
    main()
