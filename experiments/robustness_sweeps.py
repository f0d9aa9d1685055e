"""Robustness sweeps: the policies fixed, the plant or its readings varied.

    python experiments/robustness_sweeps.py --task jointgym/TwoBeamField-v0 --out DIR \
        --policy paper --policy clipped-lqg --policy learned:SEEDS_FOLDER [--sweep mu,delay,noise,pulses]

Every point is ``jointgym evaluate`` on the standard suite (``evaluate_policies``) with one
setting changed from the task's:

* ``mu``: the plant's friction coefficient fixed at 0.3 ... 0.7 (``--mu``: the policies keep the
  nominal model, and a task's ``mu_range`` is replaced by the value);
* ``delay``: the readings 0 ... 3 control periods late (``obs_delay``);
* ``noise``: the readings' noise 0 ... 0.05 of their scales (``obs_noise``);
* ``pulses``: the README's six pulses outside the training range (60-150 N, 25-100 ms), one
  point each.

Writes ``DIR/<sweep>.json`` (J and J / paper law per policy and value; for a seeds folder the
IQM, its 95 % interval and every seed's J), ``DIR/<sweep>.png`` (J against the swept value, one
line per policy, the interval as a band for a seeds folder) and ``DIR/<sweep>.md`` (the table).
"""

from __future__ import annotations

import argparse
import json
import tempfile
from pathlib import Path
from typing import Any

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402

from jointgym.agents.learned import run_algo, task_policy_spec  # noqa: E402
from jointgym.envs.tasks import task_kwargs, task_name  # noqa: E402
from jointgym.evaluation.evaluate import evaluate_policies  # noqa: E402
from jointgym.evaluation.scenarios import parse_scenario, standard_suite  # noqa: E402

OUT_OF_RANGE = (
    "pulse:beam=1,x=0.5,amp=100,dur=0.03", "pulse:beam=2,x=0.3,amp=80,dur=0.04",
    "pulse:beam=1,x=0.8,amp=150,dur=0.05", "pulse:beam=2,x=0.6,amp=120,dur=0.025",
    "pulse:beam=1,x=0.25,amp=25,dur=0.08", "pulse:beam=2,x=0.5,amp=60,dur=0.1",
)
TRAINER_LABELS = {"ppo": "PPO", "cma-es": "CMA-ES", "mixed": "learned"}
SWEEPS: dict[str, tuple[str, tuple[Any, ...]]] = {
    "mu": ("plant friction coefficient mu", (0.3, 0.4, 0.5, 0.6, 0.7)),
    "delay": ("measurement delay [control periods]", (0, 1, 2, 3)),
    "noise": ("reading noise [fraction of scale]", (0.0, 0.01, 0.02, 0.03, 0.05)),
    "pulses": ("pulse outside the training range", tuple(range(len(OUT_OF_RANGE)))),
}


def point(task: str, specs: list[str], sweep: str, value: Any) -> dict[str, Any]:
    """Every policy's J (and seed statistics) at one value of one sweep, paper law included."""
    env_kwargs = task_kwargs(task)
    mu = None
    scenarios = standard_suite()
    if sweep == "mu":
        env_kwargs.pop("mu_range", None)
        mu = float(value)
    elif sweep == "delay":
        env_kwargs["obs_delay"] = int(value)
    elif sweep == "noise":
        env_kwargs["obs_noise"] = float(value)
    else:
        scenarios = parse_scenario(OUT_OF_RANGE[int(value)])
    with tempfile.TemporaryDirectory() as out:
        writer, _ = evaluate_policies(specs, scenarios, Path(out), env_kwargs, 0, mu, show_progress=False)
        summary = writer.summary
    paper_J = summary["paper"]["J_mean"]
    result = {}
    for spec in specs:
        entry = summary[spec]
        J = entry.get("J_iqm", entry["J_mean"])
        row = {"J": J, "J_over_paper": J / paper_J}
        if "J_iqm" in entry:
            row |= {"ci95": entry["J_iqm_ci95"], "per_seed": entry["J_per_seed"],
                    "worst_seed": entry["J_worst_seed"]}
        result[spec] = row
    return result


def plot(task: str, sweep: str, values: tuple, rows: list[dict[str, Any]], labels: dict[str, str],
         path: Path) -> None:
    fig, ax = plt.subplots(figsize=(7, 4))
    for spec, label in labels.items():
        J = [row[spec]["J"] for row in rows]
        (line,) = ax.plot(values, J, marker="o", ms=4, label=label)
        if "ci95" in rows[0][spec]:
            low = [row[spec]["ci95"][0] for row in rows]
            high = [row[spec]["ci95"][1] for row in rows]
            ax.fill_between(values, low, high, color=line.get_color(), alpha=0.25, lw=0)
    ax.set_xlabel(SWEEPS[sweep][0])
    ax.set_ylabel("J (standard suite)" if sweep != "pulses" else "J")
    ax.set_yscale("log")
    ax.set_title(f"{task_name(task)}: {sweep} sweep (policies fixed)")
    ax.grid(alpha=0.3, which="both")
    ax.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(path, dpi=90)
    plt.close(fig)


def table(sweep: str, values: tuple, rows: list[dict[str, Any]], labels: dict[str, str]) -> str:
    head = "| " + SWEEPS[sweep][0] + " | " + " | ".join(labels.values()) + " |\n"
    head += "|---" + "|---:" * len(labels) + "|\n"
    body = []
    for value, row in zip(values, rows, strict=True):
        shown = OUT_OF_RANGE[value].removeprefix("pulse:") if sweep == "pulses" else str(value)
        cells = []
        for spec in labels:
            cell = f"{row[spec]['J']:.4f} ({row[spec]['J_over_paper']:.3f})"
            if "ci95" in row[spec]:
                low, high = row[spec]["ci95"]
                cell += f" [{low:.4f}, {high:.4f}]"
            cells.append(cell)
        body.append(f"| {shown} | " + " | ".join(cells) + " |")
    return head + "\n".join(body) + "\n"


def label_of(spec: str) -> str:
    """A learned policy: its trainer and folder name (``PPO seeds``, ``CMA-ES seeds``); others as given."""
    kind, _, path = spec.partition(":")
    if kind in ("ppo", "learned") and path:
        return f"{TRAINER_LABELS[run_algo(Path(path))]} {Path(path).name}"
    return spec


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--task", required=True)
    parser.add_argument("--policy", action="append", required=True)
    parser.add_argument("--sweep", default="mu,delay,noise,pulses")
    parser.add_argument("--out", type=Path, required=True)
    args = parser.parse_args()
    specs = [task_policy_spec(spec, args.task) for spec in args.policy]
    if "paper" not in specs:
        specs = ["paper", *specs]
    labels = {spec: label_of(spec) for spec in specs}
    args.out.mkdir(parents=True, exist_ok=True)
    for sweep in args.sweep.split(","):
        values = SWEEPS[sweep][1]
        rows = [point(args.task, specs, sweep, value) for value in values]
        (args.out / f"{sweep}.json").write_text(json.dumps(
            {"task": args.task, "sweep": sweep, "values": list(values), "rows": rows}, indent=2) + "\n")
        plot(args.task, sweep, values, rows, labels, args.out / f"{sweep}.png")
        (args.out / f"{sweep}.md").write_text(table(sweep, values, rows, labels))
        print(table(sweep, values, rows, labels))


if __name__ == "__main__":
    main()
