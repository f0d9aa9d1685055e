"""``jointgym benchmark``: every baseline and the task's shipped learned policies (the CMA-ES gain
policy, and the PPO gain and per-step policies where they are shipped) on a task's standard suite,
with the classical laws tuned first on a disjoint training set; ``--task all`` does every task
and draws one figure of ``J / paper law`` per task and policy."""

from __future__ import annotations

import argparse
import time

from jointgym.commands.common import (
    CLIError,
    add_no_progress,
    check_out_dir,
    count,
    out_folder,
    prepare_out_dir,
)
from jointgym.dynamics import validation as check
from jointgym.dynamics.params import MAX_MODES
from jointgym.envs.tasks import TASK_IDS, settings_text, task_id, task_kwargs, task_name, with_modes
from jointgym.evaluation.scenarios import TUNING_SEED, TUNING_SPEC

#: the default task
DEFAULT_TASK = "jointgym/TwoBeam-v0"


def add_parser(subparsers: argparse._SubParsersAction, name: str) -> None:
    p = subparsers.add_parser(
        name,
        help="all baselines and the shipped learned policies on a task's standard suite -> reports/",
        description="Tune the constant force, the K-law, clipped-LQG's R and pick the best of the "
        f"paper's passive joints on {TUNING_SPEC} (seed {TUNING_SEED}), then score zero, constant, "
        "passive, paper, k-law (tuned), clipped-lqr (the full-state oracle where the task does "
        "not observe the state), clipped-lqg (on a full-state task, behind a filter on the state) and "
        "the task's shipped learned policies (the CMA-ES gain policy, and the PPO gain and per-step "
        "policies where they are shipped) "
        "on the standard suite. On a several-joint task: the K-law's K2 tuned on a grid for every "
        "placement of the active joints, each placement scored by every designed controller "
        "(placements.md), then the task as registered scored like any other.",
    )
    p.add_argument("--task", default=DEFAULT_TASK,
                   help=f"a task id ({', '.join(TASK_IDS)}), 'all' of those, or a several-joint task "
                   f"(jointgym/BeamChain-v0, jointgym/BeamChainField-v0: every placement) "
                   f"(default {DEFAULT_TASK})")
    p.add_argument("--out", type=out_folder, default="reports", help="output folder (default reports)")
    p.add_argument("--force", action="store_true",
                   help="write into a folder that already holds results (same-named files are replaced)")
    p.add_argument("--modes", type=count, default=None,
                   help="modes per beam (per span on several joints; default: the task's)")
    p.add_argument("--tune-evaluations", "--max-evaluations", type=count, default=None,
                   help="K-law tuning budget of the one-joint tasks (80; the chain tasks tune K2 on a grid); "
                        "--max-evaluations as in tune-law")
    p.add_argument("--no-learned", action="store_true", help="leave the shipped learned policies out")
    add_no_progress(p)
    p.set_defaults(func=run)


def _shipped_learned(task: str, settings: dict, scenarios: list, seed: int = 0) -> dict[str, str]:
    """The labels of ``task``'s shipped learned policies by their spec names (``cma-es``, ``ppo``,
    ``per-step``: ``LEARNED_LABELS``); ``CLIError`` for one that does not act on ``task`` with
    ``settings`` (on top of the task's own: ``task_settings``)."""
    from jointgym.agents.learned import task_policy_spec
    from jointgym.envs.task_env import is_several_joint
    from jointgym.evaluation.benchmark import LEARNED_LABELS
    from jointgym.evaluation.evaluate import check_policies

    several, shipped = is_several_joint(task), {}
    for kind, label in LEARNED_LABELS.items():
        try:
            spec = task_policy_spec(kind, task)
        except ValueError:  # none shipped for this task
            continue
        try:
            check_policies([spec], scenarios, settings, seed, task=task)
        except ValueError as error:
            from jointgym.agents.provenance import ANY_TASK_HINT

            why = str(error).replace(ANY_TASK_HINT, "")  # the benchmark scores its task's policies only
            if several:
                why = (f"its shipped {kind} policy acts on the task as registered, not with "
                       f"{settings_text(settings)}")
            raise CLIError(f"{task}: {why}; pass --no-learned to benchmark without "
                           "the learned policies") from None
        shipped[kind] = label
    return shipped


def run_chain(args: argparse.Namespace) -> int:
    """A several-joint task: every controller on every placement
    (``jointgym.evaluation.placements``), ``--modes`` per span."""
    from jointgym.commands.arguments import several_joint_settings

    if args.tune_evaluations is not None:
        from jointgym.evaluation.placements import K2_GRID

        raise CLIError(f"--task {args.task}: --tune-evaluations (--max-evaluations) is an option of the "
                       f"one-joint tasks (the chain benchmark tunes K2 on a grid of {len(K2_GRID)} values)")
    from jointgym.evaluation.scenarios import CHAIN_STANDARD_EPISODES, STANDARD_SEED, standard_suite

    settings, _ = several_joint_settings(args.task, None, args.modes)
    learned = {} if args.no_learned else _shipped_learned(args.task, settings, standard_suite(args.task)[:1],
                                                          STANDARD_SEED)
    check_out_dir(args.out, args.force)
    from tqdm import tqdm

    from jointgym.evaluation.benchmark import score_suite
    from jointgym.evaluation.placements import benchmark_chain, chain_table, placements, registered_specs
    from jointgym.evaluation.plots import plot_placements
    from jointgym.outfiles import write_json, write_text

    out = prepare_out_dir(args.out, args.force)
    started = time.perf_counter()
    with tqdm(total=len(placements(3)), desc="placements", unit="placement", leave=False,
              disable=args.no_progress) as bar:
        result = benchmark_chain(args.task, learned=not args.no_learned, settings=settings,
                                 progress=lambda label: (bar.update(1), bar.set_postfix_str(label)))
    write_json(out / "placements.json", result)
    table = chain_table(result)
    write_text(out / "placements.md", table)
    plot_placements(result, out / "placement.png")
    print(table)
    # the task's joints as registered, scored as every task is: the evaluator's files, the twin criteria
    changed = f", {settings_text(settings)}" if settings else ""
    header = (f"Task `{args.task}`{changed}, its joints as registered. Standard suite: "
              f"{CHAIN_STANDARD_EPISODES} episodes of reset(seed={STANDARD_SEED}). The K-law's K2 tuned as "
              "in placements.md, where every placement of the active joints is scored.\n")
    score_suite(args.task, out, registered_specs(result), learned, header, settings,
                show_progress=not args.no_progress)
    print(f"benchmark done in {time.perf_counter() - started:.0f} s -> {out}/: the evaluator's files "
          "(summary.md, summary.json, episodes.csv, J_per_policy.png) and placements.md, placements.json, "
          "placement.png")
    return 0


def run(args: argparse.Namespace) -> int:
    from jointgym.envs.task_env import is_several_joint

    if args.task != "all":
        args.task = task_id(args.task)  # a bare name or a jointgym: prefix: the registered id
    if is_several_joint(args.task):
        return run_chain(args)
    tasks = list(TASK_IDS) if args.task == "all" else [args.task]
    kwargs_of = {}
    for task in tasks:
        try:
            kwargs_of[task] = task_kwargs(task)
        except ValueError as error:
            raise CLIError(f"{error} (or 'all')") from None
        if args.modes is not None:
            kwargs_of[task] = with_modes(kwargs_of[task], check.positive_int("modes", args.modes, MAX_MODES))
    budget = 80 if args.tune_evaluations is None else args.tune_evaluations
    budget = check.positive_int("tune-evaluations", budget)
    check_out_dir(args.out, args.force)
    from jointgym.evaluation.benchmark import benchmark_task
    from jointgym.evaluation.plots import plot_tasks
    from jointgym.evaluation.scenarios import check_scenarios, parse_scenario, standard_suite

    # each task's shipped learned policies (policies/<task name>/, policies/ppo/<task name>/,
    # policies/per-step/<task name>/), by the spec a user types on that task: `cma-es`, `ppo`, `per-step`
    paper = parse_scenario("paper")
    learned_of = {task: {} if args.no_learned else _shipped_learned(task, kwargs_of[task], paper)
                  for task in tasks}
    for task in tasks:
        scenarios = [*parse_scenario(TUNING_SPEC, TUNING_SEED), *standard_suite(task)]
        check_scenarios(scenarios, kwargs_of[task], task)
    out = prepare_out_dir(args.out, args.force)
    if len(tasks) == 1:
        folders = {tasks[0]: out}
    else:
        folders = {task: prepare_out_dir(out / task_name(task), args.force, inside=True) for task in tasks}
    started = time.perf_counter()
    ratios = {
        task: benchmark_task(task, folders[task], kwargs_of[task], budget, learned_of[task],
                             not args.no_progress)
        for task in tasks
    }
    if len(tasks) > 1:
        plot_tasks(ratios, out / "J_by_task.png")
    print(f"benchmark done in {time.perf_counter() - started:.0f} s -> {out}/")
    return 0
