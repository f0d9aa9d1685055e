"""``jointgym evaluate``: score policies on the same disturbances with one metric."""

from __future__ import annotations

import argparse

from jointgym.commands.arguments import add_task_arguments, env_kwargs_from_args, scenarios_from_args
from jointgym.commands.common import CLIError, check_out_dir, prepare_out_dir
from jointgym.dynamics import validation as check
from jointgym.evaluation.scenarios import SCENARIO_FORMS


def add_parser(subparsers: argparse._SubParsersAction, name: str) -> None:
    p = subparsers.add_parser(
        name,
        help="score policies on scenarios: episodes.csv, summary.json, summary.md, plots",
        description="Score each --policy on the same scenarios with J (mean energy fraction). "
        "Policy specs: paper, k-law:K0=..,K1=..,K2=.., constant:N=.., zero, clipped-lqr[:R=..], "
        "clipped-lqg[:R=..,compensate=lag+delay|delay|none], "
        "passive:k0=..,k1=..,alpha=.., learned[:PATH], ppo[:PATH], "
        "sb3:PATH[,algo=..][,vecnormalize=FILE.npz] (a model.zip of plain stable-baselines3, read "
        "without unpickling). A law named without numbers (k-law, clipped-lqg, ...) is the task's tuned "
        f"baseline. Scenario specs: {SCENARIO_FORMS}.",
    )
    p.add_argument("--policy", action="append", required=True, metavar="SPEC",
                   help="policy spec (repeat): a classical law (paper, k-law:.., clipped-lqg, ...), "
                   "learned[:PATH] or ppo[:PATH] (a run or seeds folder; without PATH the task's "
                   "shipped policy), sb3:PATH (a model.zip of plain SB3); a bad spec is answered with "
                   "every form")
    add_task_arguments(p, "scenario spec (repeat)", episodes=16, seed=0,
                       seed_help="seed of random:N scenarios and the env")
    p.add_argument("--mu", type=float, default=None,
                   help="friction coefficient of the plant (default 0.5; policies keep the nominal model)")
    p.add_argument("--any-task", action="store_true",
                   help="score learned policies on --task although they were trained for another task")
    p.add_argument("--out", default="out/evaluate", help="output folder (default out/evaluate)")
    p.add_argument("--force", action="store_true",
                   help="write into a folder that already holds results (same-named files are replaced)")
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    from jointgym.agents.learned import task_policy_spec
    from jointgym.agents.specs import parse_policy
    from jointgym.agents.tuned import tuned_spec
    from jointgym.dynamics.params import MU_MAX

    if len(set(args.policy)) != len(args.policy):
        raise CLIError("a policy is given twice; each --policy must be unique")
    typed = list(args.policy)
    env_kwargs = env_kwargs_from_args(args)
    try:
        runs = [tuned_spec(task_policy_spec(spec, args.task), args.task) for spec in args.policy]
        for run in runs:  # a bad spec is answered before the evaluator's libraries load
            parse_policy(run.spec)
    except ValueError as error:
        raise CLIError(str(error)) from None
    args.policy = [run.spec for run in runs]
    if len(set(args.policy)) != len(args.policy):
        raise CLIError("two --policy specs run the same law (a bare name is the task's tuned baseline: "
                       + "; ".join(run.note() for run in runs if run.tuned) + ")")
    labels = {run.spec: f"{run.given} (tuned for this task)" for run in runs if run.tuned}
    notes = "".join(f"{run.note()}\n" for run in runs if run.tuned)
    mu = None if args.mu is None else check.nonnegative("mu", args.mu, MU_MAX)
    check_out_dir(args.out, args.force)
    scenarios = scenarios_from_args(args, env_kwargs.get("n_modes", 1))
    from jointgym.evaluation.evaluate import check_policies, evaluate_policies
    from jointgym.evaluation.report import OUTPUTS

    # learned, ppo: the task's shipped policy, shown by the name typed (no machine's path)
    shown = {run.spec: given for given, run in zip(typed, runs, strict=True)
             if run.spec != given and not run.tuned}
    check_policies(args.policy, scenarios, env_kwargs, args.seed, mu, None if args.any_task else args.task)
    out = prepare_out_dir(args.out, args.force)
    _, table = evaluate_policies(args.policy, scenarios, out, env_kwargs, args.seed, mu, labels, notes,
                                 shown=shown)
    print(notes + ("\n" if notes else "") + table, end="")
    written = [name for name in OUTPUTS if (out / name).exists()]
    print(f"-> {out}/: {', '.join(written)}")
    return 0
