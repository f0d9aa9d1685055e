"""``jointgym tune-law``: the best K0, K1, K2 of the paper's law for a scenario set, on any task."""

from __future__ import annotations

import argparse
import math
import sys

from jointgym.commands.arguments import add_task_arguments, scenarios_from_args, task_arguments
from jointgym.commands.common import CLIError, add_no_progress, count
from jointgym.dynamics import validation as check
from jointgym.dynamics.paper_values import PAPER_K2
from jointgym.evaluation.scenarios import TUNING_SEED, TUNING_SPEC


def add_parser(subparsers: argparse._SubParsersAction, name: str) -> None:
    p = subparsers.add_parser(
        name,
        help="optimise K0, K1, K2 of N = K0 + K1|x| + K2|x_dot| for a scenario set",
        description="Minimise the mean J of the paper's law over K0, K1, K2 >= 0 (bounded Powell "
        f"from the paper's K2 = {PAPER_K2:g}) on a scenario set (default {TUNING_SPEC} with seed "
        f"{TUNING_SEED}, disjoint from the standard suite), and print the gains with their J. On a "
        "several-joint task the law acts at every active joint from its own readings and random:N is N "
        "episodes the env draws from --seed (the default, random:32 with seed 1, is the episodes the "
        "benchmark of those tasks tunes on, where it tunes K2 alone on a grid; here K0, K1, K2 by Powell).",
    )
    add_task_arguments(p, "scenario spec to tune on (repeat)", episodes=32, seed=TUNING_SEED,
                       seed_help="seed of random:N scenarios (several joints: of the episodes the env draws)")
    p.add_argument("--max-evaluations", type=count, default=120,
                   help="Powell's objective evaluations after the start's (120)")
    add_no_progress(p)
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    from tqdm import tqdm

    from jointgym.agents.specs import k_law_spec
    from jointgym.evaluation.tuning import tune_k_law

    task = task_arguments(args)
    scenarios = scenarios_from_args(args, task)
    budget = check.positive_int("max-evaluations", args.max_evaluations)
    # one joint: the scenarios carry the pulses and the env keeps seed 0 (noise, friction draws);
    # several joints: the env draws the episodes from --seed
    where = {"seed": args.seed, "task": args.task} if task.several else {}
    # the start (the paper's law) is scored first, then Powell's budget
    with tqdm(total=budget + 1, desc="tune-law", unit="eval", file=sys.stderr, leave=False,
              disable=args.no_progress) as bar:

        best = math.inf

        def report(count: int, value: float) -> None:
            nonlocal best
            best = min(best, value)
            bar.update(1)
            bar.set_postfix_str(f"best J={best:.4f}")

        tuned = tune_k_law(scenarios, task.settings, max_evaluations=budget, callback=report, **where)
    values = (tuned.J, tuned.start_J, tuned.K0, tuned.K1, tuned.K2)
    if not all(math.isfinite(v) for v in values):
        raise CLIError(f"the tuning produced a number that is not finite (mean J = {tuned.J:g}, "
                       f"paper's law {tuned.start_J:g}); no spec is printed")
    print(f"K0 = {tuned.K0:.4g} N, K1 = {tuned.K1:.4g} N/m, K2 = {tuned.K2:.4g} N/(m/s): mean J = "
          f"{tuned.J:.5f} on {len(scenarios)} scenarios (paper's law: {tuned.start_J:.5f}; "
          f"{tuned.evaluations} evaluations)")
    print(f"policy spec: {k_law_spec(tuned.K0, tuned.K1, tuned.K2)}")
    return 0
