"""``jointgym benchmark``: every baseline and the task's shipped learned policies (the CMA-ES gain
policy, and PPO where one is shipped) on a task's standard suite, with the classical laws tuned
first on a disjoint training set; ``--task all`` does every task and draws one figure of
``J / paper law`` per task and policy."""

from __future__ import annotations

import argparse
import os
import sys
import time
from pathlib import Path
from typing import Any

from jointgym.commands.common import CLIError, check_out_dir, prepare_out_dir
from jointgym.dynamics import validation as check
from jointgym.dynamics.paper_values import PAPER_K2
from jointgym.dynamics.params import MAX_MODES
from jointgym.envs.tasks import TASK_IDS, task_kwargs, task_name, with_modes
from jointgym.evaluation.scenarios import STANDARD_PER_BEAM, STANDARD_SEED, TUNING_SEED, TUNING_SPEC

#: the default task
DEFAULT_TASK = "jointgym/TwoBeam-v0"
#: the shipped learned policies a benchmark scores, by spec name, and their labels
LEARNED_LABELS = {"learned": "CMA-ES gain (shipped)", "ppo": "PPO (shipped)"}


def add_parser(subparsers: argparse._SubParsersAction, name: str) -> None:
    p = subparsers.add_parser(
        name,
        help="all baselines and the shipped learned policies on a task's standard suite -> reports/",
        description="Tune the constant force, the K-law, clipped-LQG's R and pick the best of the "
        f"paper's passive joints on {TUNING_SPEC} (seed {TUNING_SEED}), then score zero, constant, "
        "passive, paper, k-law (tuned), clipped-lqr (the full-state oracle where the task does "
        "not observe the state), clipped-lqg (tasks with readings) and the task's shipped learned "
        "policies (the CMA-ES gain policy, and PPO where one is shipped) on the standard suite.",
    )
    p.add_argument("--task", default=DEFAULT_TASK,
                   help=f"a task id ({', '.join(TASK_IDS)}) or 'all' (default {DEFAULT_TASK})")
    p.add_argument("--out", default="reports", help="output folder (default reports)")
    p.add_argument("--force", action="store_true",
                   help="write into a folder that already holds results (same-named files are replaced)")
    p.add_argument("--modes", type=int, default=None, help="modes per beam (default: the task's)")
    p.add_argument("--tune-evaluations", type=int, default=80, help="K-law tuning budget (80)")
    p.add_argument("--no-learned", action="store_true", help="leave the shipped learned policies out")
    p.set_defaults(func=run)


def benchmark_task(task: str, out: Path, env_kwargs: dict[str, Any], budget: int,
                   learned: dict[str, str]) -> dict:
    """Tune on the training set, score every baseline on the standard suite, write into ``out``;
    ``learned`` maps the shipped learned policies' specs to their labels; returns
    ``{label: J / paper law}``."""
    from jointgym.agents.lqg import ClippedLQGPolicy
    from jointgym.agents.lqr import ClippedLQRPolicy
    from jointgym.agents.specs import k_law_spec
    from jointgym.evaluation.evaluate import evaluate_policies
    from jointgym.evaluation.scenarios import standard_suite
    from jointgym.evaluation.tuning import (
        best_paper_passive,
        tune_constant,
        tune_k_law,
        tune_weight,
        tuning_scenarios,
    )
    from jointgym.outfiles import write_json

    train = tuning_scenarios()
    print(f"{task}: tuning on {TUNING_SPEC} (seed {TUNING_SEED}) ...", file=sys.stderr)
    best_force, best_force_J = tune_constant(train, env_kwargs)
    figure, (k0, k1, alpha), passive_J = best_paper_passive(train, env_kwargs)
    tuned = tune_k_law(train, env_kwargs, max_evaluations=budget)
    tuning: dict[str, Any] = {
        "task": task,
        "training_set": f"{TUNING_SPEC} seed {TUNING_SEED}",
        "constant": {"N": best_force, "J": best_force_J},
        "passive": {"figure": figure, "k0": k0, "k1": k1, "alpha": alpha, "J": passive_J},
        "k_law": {"K0": tuned.K0, "K1": tuned.K1, "K2": tuned.K2, "J": tuned.J,
                  "paper_J": tuned.start_J, "evaluations": tuned.evaluations},
    }
    labels = {
        "zero": "zero (free joint)",
        f"constant:N={best_force:.4g}": "constant (best)",
        f"passive:k0={k0:g},k1={k1:g},alpha={alpha:g}": f"passive (paper's best, {figure})",
        "paper": f"paper law (K2 = {PAPER_K2:g})",
        k_law_spec(tuned.K0, tuned.K1, tuned.K2): "k-law (tuned)",
        "clipped-lqr": "clipped-lqr",
    }
    if env_kwargs.get("obs") == "sensors":
        # the oracle's R is tuned like clipped-LQG's, so the gap between them is the estimation's
        R, J = tune_weight(ClippedLQRPolicy, train, env_kwargs)
        tuning["clipped_lqr"] = {"R": R, "J": J}
        del labels["clipped-lqr"]
        labels[f"clipped-lqr:R={R:.4g}"] = "clipped-lqr"
        delayed_or_lagged = env_kwargs.get("actuator_tau") or env_kwargs.get("obs_delay")
        tuning["clipped_lqg"] = {}
        for compensate in ["lag+delay", "delay", "none"] if delayed_or_lagged else ["lag+delay"]:
            R, J = tune_weight(lambda R, c=compensate: ClippedLQGPolicy(R, c), train, env_kwargs)
            tuning["clipped_lqg"][compensate] = {"R": R, "J": J}
            label = "clipped-lqg" if compensate == "lag+delay" else f"clipped-lqg ({compensate})"
            labels[f"clipped-lqg:R={R:.4g},compensate={compensate}"] = label
    labels.update(learned)
    for name, value in (("constant J", best_force_J), ("passive J", passive_J), ("k-law J", tuned.J)):
        check.finite(f"tuning: {name}", value, "finite (a tuning run diverged)")
    write_json(out / "tuning.json", tuning)
    header = (
        f"Task `{task}`. Standard suite: the paper's pulse and {STANDARD_PER_BEAM} seeded pulses on "
        f"each beam (seed {STANDARD_SEED}). Classical laws tuned on {TUNING_SPEC} seed "
        f"{TUNING_SEED}.\n"
    )
    writer, table = evaluate_policies(list(labels), standard_suite(), out, env_kwargs, labels=labels,
                                      header=header)
    print(table, end="")
    reference = writer.summary["paper"]["J_mean"]
    return {labels[spec]: s["J_mean"] / reference for spec, s in writer.summary.items()}


def plot_tasks(ratios: dict[str, dict[str, float]], path: Path) -> None:
    """One group of bars per task: each policy's ``J / paper law`` (clipped-LQR hatched where it is
    the full-state oracle: on the tasks that observe readings)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    import numpy as np

    from jointgym.outfiles import save_figure

    policies = list(dict.fromkeys(label for task in ratios.values() for label in task))
    fig, ax = plt.subplots(figsize=(10, 5.2))
    width = 0.8 / len(policies)
    for k, label in enumerate(policies):
        values = [ratios[task].get(label, np.nan) for task in ratios]
        offset = (k - len(policies) / 2 + 0.5) * width
        color = plt.get_cmap("tab20")(k % 20)  # more policies than the default cycle's 10 colours
        bars = ax.bar(np.arange(len(ratios)) + offset, values, width, label=label, color=color)
        if label.startswith("clipped-lqr"):
            for bar, task in zip(bars, ratios, strict=True):
                if task_kwargs(task).get("obs") == "sensors":
                    bar.set_hatch("//")
    ax.axhline(1.0, color="k", lw=0.8, ls="--")
    ax.set_xticks(np.arange(len(ratios)), [task_name(task) for task in ratios])
    ax.set_yscale("log")
    ax.set_ylabel("J / paper law (lower is better)")
    ax.legend(fontsize=8, ncol=5, loc="upper center", bbox_to_anchor=(0.5, -0.08), frameon=False)
    ax.set_title("Standard suite of each task (hatched: the full-state oracle, not realisable)")
    fig.tight_layout()
    save_figure(fig, path, dpi=120)
    plt.close(fig)


def run(args: argparse.Namespace) -> int:
    from jointgym.agents.learned import task_policy_spec
    from jointgym.evaluation.evaluate import check_policies
    from jointgym.evaluation.scenarios import check_scenarios, parse_scenario, standard_suite
    from jointgym.evaluation.tuning import tuning_scenarios

    tasks = list(TASK_IDS) if args.task == "all" else [args.task]
    kwargs_of = {}
    for task in tasks:
        try:
            kwargs_of[task] = task_kwargs(task)
        except ValueError as error:
            raise CLIError(f"{error} (or 'all')") from None
        if args.modes is not None:
            kwargs_of[task] = with_modes(kwargs_of[task], check.positive_int("modes", args.modes, MAX_MODES))
    budget = check.positive_int("tune-evaluations", args.tune_evaluations)
    # each task's shipped learned policies (policies/<task name>/, policies/ppo/<task name>/)
    learned_of: dict[str, dict[str, str]] = {task: {} for task in tasks}
    for task in [] if args.no_learned else tasks:
        for kind, label in LEARNED_LABELS.items():
            try:
                spec = task_policy_spec(kind, task)
            except ValueError:
                continue
            # the default task's is the plain name; the others' folders relative to here when inside it
            folder = Path(spec.split(":", 1)[1])
            shown = os.path.relpath(folder) if folder.is_relative_to(Path.cwd()) else str(folder)
            spec = kind if task == DEFAULT_TASK else f"{kind}:{shown}"
            try:
                check_policies([spec], parse_scenario("paper"), kwargs_of[task])
            except ValueError as error:
                raise CLIError(f"{task}: {error}; pass --no-learned to benchmark without it") from None
            learned_of[task][spec] = label
    check_out_dir(args.out, args.force)
    for modes in sorted({kwargs.get("n_modes", 1) for kwargs in kwargs_of.values()}):
        check_scenarios([*tuning_scenarios(), *standard_suite()], modes)
    out = prepare_out_dir(args.out, args.force)
    if len(tasks) == 1:
        folders = {tasks[0]: out}
    else:
        folders = {task: prepare_out_dir(out / task_name(task), args.force, inside=True) for task in tasks}
    started = time.perf_counter()
    ratios = {
        task: benchmark_task(task, folders[task], kwargs_of[task], budget, learned_of[task])
        for task in tasks
    }
    if len(tasks) > 1:
        plot_tasks(ratios, out / "J_by_task.png")
    print(f"benchmark done in {time.perf_counter() - started:.0f} s -> {out}/")
    return 0
