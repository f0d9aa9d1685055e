"""``jointgym evaluate``: score policies on the same disturbances with one metric."""

from __future__ import annotations

import argparse

from jointgym.commands.arguments import add_task_arguments, scenarios_from_args, task_arguments
from jointgym.commands.common import CLIError, add_no_progress, check_out_dir, out_folder, prepare_out_dir
from jointgym.dynamics import validation as check
from jointgym.evaluation.scenarios import SCENARIO_FORMS


def add_parser(subparsers: argparse._SubParsersAction, name: str) -> None:
    p = subparsers.add_parser(
        name,
        help="score policies on scenarios: episodes.csv, summary.json, summary.md, plots",
        description="Score each --policy on the same scenarios with J (mean energy fraction). "
        "Policy specs: paper, k-law:K0=..,K1=..,K2=.., constant:N=.., zero, clipped-lqr[:R=..], "
        "clipped-lqg[:R=..,compensate=lag+delay|delay|none], "
        "passive:k0=..,k1=..,alpha=.., learned[:PATH], cma-es[:PATH], ppo[:PATH], per-step[:PATH], "
        "sb3:PATH[,algo=..][,vecnormalize=FILE.npz] (a model.zip of plain stable-baselines3, read "
        "without unpickling). A law named without numbers (k-law, clipped-lqg, ...) is the task's tuned "
        f"baseline. Scenario specs: {SCENARIO_FORMS}.",
    )
    p.add_argument("--policy", action="append", required=True, metavar="SPEC",
                   help="policy spec (repeat): a classical law (paper, k-law:.., clipped-lqg, ...), "
                   "learned[:PATH], cma-es[:PATH], ppo[:PATH] or per-step[:PATH] (a run or seeds folder; "
                   "without PATH the task's shipped policy: learned is the better of its CMA-ES gain and "
                   "per-step policy on the validation set), sb3:PATH (a model.zip of plain SB3); a bad "
                   "spec is answered with every form")
    add_task_arguments(p, "scenario spec (repeat)", episodes=16, seed=0,
                       seed_help="seed of random:N scenarios and the env")
    p.add_argument("--mu", type=float, default=None,
                   help="the plant's friction coefficient at every joint in every episode (default: the "
                   "task's, 0.5 or drawn per episode from its mu_range; policies keep the nominal model)")
    p.add_argument("--any-task", action="store_true",
                   help="score learned policies on --task although they were trained for another task or "
                        "plant (--modes, --kinds)")
    p.add_argument("--out", type=out_folder, default="out/evaluate",
                   help="output folder (default out/evaluate)")
    p.add_argument("--force", action="store_true",
                   help="write into a folder that already holds results (same-named files are replaced)")
    add_no_progress(p)
    p.set_defaults(func=run)


def _resolve(spec: str, task: str, settings: dict) -> tuple[str, str | None]:
    """The spec ``spec`` runs on ``task`` with ``settings`` (a bare law name is the task's tuned
    baseline, a bare ``learned``/``cma-es``/``ppo``/``per-step`` its shipped policy) and the note
    of a tuned law (else None). A several-joint task with other settings (``kinds``, ``n_modes``)
    than its shipped tuning's has its bare ``k-law`` tuned for them, as its benchmark tunes it."""
    from jointgym.agents.learned import task_policy_spec
    from jointgym.agents.tuned import tuned_spec
    from jointgym.envs.task_env import is_several_joint

    spec = task_policy_spec(spec, task)
    if is_several_joint(task) and settings:
        from jointgym.evaluation.placements import resolve_k_law

        return resolve_k_law(spec, task, settings)

    run = tuned_spec(spec, task)
    return run.spec, run.note() if run.tuned else None


def run(args: argparse.Namespace) -> int:
    from jointgym.dynamics.params import MU_MAX

    if len(set(args.policy)) != len(args.policy):
        raise CLIError("a policy is given twice; each --policy must be unique")
    task = task_arguments(args)
    several, settings, kinds = task.several, task.settings, task.kinds
    typed = list(args.policy)
    try:
        resolved = [_resolve(spec, args.task, settings) for spec in typed]
        specs = [spec for spec, _ in resolved]
        from jointgym.agents.specs import parse_policy

        for spec in specs:  # a bad spec is answered before the evaluator's libraries load
            parse_policy(spec, args.task)
    except ValueError as error:
        raise CLIError(str(error)) from None
    if len(set(specs)) != len(specs):  # the first spec that runs an earlier one's law or policy
        again = next(i for i, spec in enumerate(specs) if specs.index(spec) != i)
        first = specs.index(specs[again])
        why = f"both run {specs[first]}"
        if resolved[first][1] or resolved[again][1]:
            why += ": a bare law name is the task's tuned baseline"
        if "learned" in (typed[first].strip(), typed[again].strip()):
            from jointgym.agents.learned import learned_kind

            why = f"learned on this task is {learned_kind(args.task)}"
        raise CLIError(f"--policy {typed[first]} and --policy {typed[again]} run the same law or policy "
                       f"({why}); give each once")
    labels = {spec: f"{given} (tuned for this {'structure' if several and settings else 'task'})"
              for given, (spec, note) in zip(typed, resolved, strict=True) if note}
    notes = "".join(f"{note}\n" for _, note in resolved if note)
    if "learned" in (given.strip() for given in typed):
        from jointgym.agents.learned import learned_note

        notes += learned_note(args.task) + "\n"
    # learned, cma-es, ppo, per-step: the task's shipped policy, shown by the name typed (no machine's path)
    shown = {spec: given for given, (spec, note) in zip(typed, resolved, strict=True)
             if spec != given and not note}
    mu = None if args.mu is None else check.nonnegative("mu", args.mu, MU_MAX)
    scenarios = scenarios_from_args(args, task)
    check_out_dir(args.out, args.force)  # after every argument's own check
    # what the numbers are of, on every task: its structure's changes, mu, the episodes, the seed
    drawn = sum(s.pulse is None for s in scenarios)
    given = [s.name for s in scenarios if s.pulse is not None]
    where = [f"{drawn} episodes of reset(seed={args.seed})"] if drawn else []
    if several:
        where += given
    else:
        spec = args.suite or ", ".join(args.scenario) or f"random:{len(given)}"
        where += [f"{len(given)} pulse{'s' * (len(given) != 1)} ({spec})"]
    if not drawn:  # the given pulses' noise and friction draws
        where += [f"any noise and friction from reset(seed={args.seed})"]
    modes = f", {args.modes} modes per {'span' if several else 'beam'}" if args.modes is not None else ""
    header = (f"Task `{args.task}`" + (f", joints {','.join(kinds)}" if kinds else "") + modes
              + (f", mu = {mu:g}" + " at every joint" * several if mu is not None else "")
              + f": {', '.join(where)}.\n" + notes)
    from jointgym.evaluation.evaluate import check_policies, evaluate_policies
    from jointgym.evaluation.report import OUTPUTS

    try:
        check_policies(specs, scenarios, settings, args.seed, mu, args.task, args.any_task)
    except ValueError as error:
        raise CLIError(str(error)) from None
    out = prepare_out_dir(args.out, args.force)
    _, table = evaluate_policies(specs, scenarios, out, settings, args.seed, mu, labels, header,
                                 show_progress=not args.no_progress, shown=shown, task=args.task)
    print(notes + ("\n" if notes else "") + table, end="")
    written = [name for name in OUTPUTS if (out / name).exists()]
    print(f"-> {out}/: {', '.join(written)}")
    return 0
