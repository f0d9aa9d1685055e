"""``jointgym evaluate``: score policies on the same disturbances with one metric."""

from __future__ import annotations

import argparse

from jointgym.commands.common import CLIError, check_out_dir, prepare_out_dir
from jointgym.dynamics import validation as check
from jointgym.dynamics.params import MAX_MODES
from jointgym.envs.tasks import TASK_IDS, task_kwargs, with_modes
from jointgym.evaluation.scenarios import SCENARIO_FORMS, check_scenarios, parse_scenario, standard_suite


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
    p.add_argument("--scenario", action="append", default=[], metavar="SPEC",
                   help=f"scenario spec (repeat): {SCENARIO_FORMS}")
    p.add_argument("--suite", choices=["standard"], help="the fixed standard suite (README results)")
    p.add_argument("--episodes", type=int, default=16,
                   help="random pulses when no --scenario/--suite is given (default 16)")
    p.add_argument("--seed", type=int, default=0, help="seed of random:N scenarios and the env (0)")
    p.add_argument("--task", default="jointgym/TwoBeam-v0",
                   help=f"the task (registered id): {', '.join(TASK_IDS)} (default jointgym/TwoBeam-v0)")
    p.add_argument("--modes", type=int, default=None, help="modes per beam (default: the task's)")
    p.add_argument("--mu", type=float, default=None,
                   help="friction coefficient of the plant (default 0.5; policies keep the nominal model)")
    p.add_argument("--any-task", action="store_true",
                   help="score learned policies on --task although they were trained for another task")
    p.add_argument("--out", default="out/evaluate", help="output folder (default out/evaluate)")
    p.add_argument("--force", action="store_true",
                   help="write into a folder that already holds results (same-named files are replaced)")
    p.set_defaults(func=run)


def env_kwargs_from_args(args: argparse.Namespace) -> dict:
    """The settings of ``--task`` with ``--modes`` (modes per beam, 1 to ``MAX_MODES``) on top."""
    env_kwargs = task_kwargs(args.task)
    if args.modes is not None:
        env_kwargs = with_modes(env_kwargs, check.positive_int("modes", args.modes, MAX_MODES))
    return env_kwargs


def scenarios_from_args(args: argparse.Namespace, n_modes: int = 1) -> list:
    """The scenarios of ``--scenario``/``--suite``/``--episodes``, each leaving enough energy for J
    (:func:`~jointgym.evaluation.scenarios.check_scenarios` on ``n_modes`` modes per beam)."""
    if args.seed < 0:
        raise CLIError(f"--seed must be >= 0, got {args.seed}")
    if args.suite and args.scenario:
        raise CLIError("give --scenario or --suite, not both")
    if args.suite == "standard":
        scenarios = standard_suite()
    else:
        specs = args.scenario or [f"random:{check.positive_int('episodes', args.episodes)}"]
        scenarios = [s for spec in specs for s in parse_scenario(spec, args.seed)]
    names = [s.name for s in scenarios]
    if len(set(names)) != len(names):
        raise CLIError("a scenario is given twice; each scenario spec must be unique")
    check_scenarios(scenarios, n_modes)
    return scenarios


def run(args: argparse.Namespace) -> int:
    from jointgym.dynamics.params import MU_MAX
    from jointgym.evaluation.evaluate import check_policies, evaluate_policies
    from jointgym.evaluation.report import OUTPUTS

    if len(set(args.policy)) != len(args.policy):
        raise CLIError("a policy is given twice; each --policy must be unique")
    from jointgym.agents.learned import task_policy_spec
    from jointgym.agents.tuned import tuned_spec

    env_kwargs = env_kwargs_from_args(args)
    try:
        runs = [tuned_spec(task_policy_spec(spec, args.task), args.task) for spec in args.policy]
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
    check_policies(args.policy, scenarios, env_kwargs, args.seed, mu, None if args.any_task else args.task)
    out = prepare_out_dir(args.out, args.force)
    _, table = evaluate_policies(args.policy, scenarios, out, env_kwargs, args.seed, mu, labels, notes)
    print(notes + ("\n" if notes else "") + table, end="")
    written = [name for name in OUTPUTS if (out / name).exists()]
    print(f"-> {out}/: {', '.join(written)}")
    return 0
