"""The arguments ``evaluate`` and ``tune-law`` share: the task, its modes (and a several-joint
task's joint kinds), and the scenarios."""

from __future__ import annotations

import argparse
from dataclasses import dataclass

from jointgym.commands.common import CLIError, count
from jointgym.dynamics import validation as check
from jointgym.dynamics.params import MAX_MODES
from jointgym.dynamics.pulse import PAPER_PULSE
from jointgym.envs.tasks import TASK_IDS, task_id, task_kwargs, with_modes
from jointgym.evaluation.scenarios import (
    MAX_RANDOM,
    SCENARIO_FORMS,
    STANDARD_SEED,
    check_scenarios,
    parse_scenario,
    standard_suite,
)

#: the task of a command given no ``--task``
DEFAULT_TASK = "jointgym/TwoBeam-v0"


def add_task_arguments(p: argparse.ArgumentParser, scenario_help: str, episodes: int, seed: int,
                       seed_help: str) -> None:
    """``--scenario``, ``--suite``, ``--episodes``, ``--seed``, ``--task``, ``--modes`` and
    ``--kinds`` (every task: the one-joint ones and the several-joint ones)."""
    p.add_argument("--scenario", action="append", default=[], metavar="SPEC",
                   help=f"{scenario_help}: {SCENARIO_FORMS} (a pulse's keys left out are the paper "
                   f"pulse's: {PAPER_PULSE.spec()})")
    p.add_argument("--suite", choices=["standard"], help="the fixed standard suite (README results)")
    p.add_argument("--episodes", type=count, default=None,
                   help=f"random pulses (several joints: episodes the env draws) when no --scenario/--suite "
                   f"is given (default {episodes})")
    p.set_defaults(default_episodes=episodes)
    p.add_argument("--seed", type=count, default=None,
                   help=f"{seed_help} (default {seed}; with --suite standard on several joints the suite's "
                   f"own, {STANDARD_SEED})")
    p.set_defaults(default_seed=seed)
    several = " or a several-joint task (jointgym/BeamChain-v0, jointgym/BeamChainField-v0)"
    p.add_argument("--task", default=DEFAULT_TASK,
                   help=f"the task (registered id): {', '.join(TASK_IDS)}{several} (default {DEFAULT_TASK})")
    p.add_argument("--modes", type=count, default=None,
                   help="modes per beam (per span on several joints; default: the task's)")
    p.add_argument("--kinds", default=None, metavar="K,K,K",
                   help="several-joint tasks: the joint at each support, active, passive, locked or free "
                   "(or A, P, L, F; default the task's: all active)")


@dataclass(frozen=True)
class TaskArguments:
    """What ``--task``, ``--modes`` and ``--kinds`` give: the environment settings on top of the
    task's own (``task_settings``: a one-joint task's whole settings with ``--modes``, the changes
    of ``--kinds`` and ``--modes`` on a several-joint one), the joint kinds (None: the
    task's), and the structure's spans on several joints (None on one joint). ``args.task``
    becomes the registered id."""

    settings: dict
    kinds: tuple[str, ...] | None
    n_spans: int | None

    @property
    def several(self) -> bool:
        return self.n_spans is not None


def task_arguments(args: argparse.Namespace) -> TaskArguments:
    """``TaskArguments`` of ``args``; ``CLIError`` for ``--kinds`` on one joint, or a ``--kinds``
    or ``--modes`` the several-joint task refuses (its own message)."""
    from jointgym.envs.task_env import is_several_joint
    from jointgym.envs.tasks import CHAIN_TASK_IDS

    args.task = task_id(args.task)  # a bare name or a jointgym: prefix: the registered id
    if not is_several_joint(args.task):
        if args.kinds is not None:
            raise CLIError(f"--kinds is an option of the several-joint tasks ({', '.join(CHAIN_TASK_IDS)})")
        return TaskArguments(env_kwargs_from_args(args), None, None)
    from jointgym.envs.config import KIND_LETTERS

    kinds = None if args.kinds is None else tuple(
        KIND_LETTERS.get(part.strip(), part.strip()) for part in args.kinds.split(","))
    settings, n_spans = several_joint_settings(args.task, kinds, args.modes)
    return TaskArguments(settings, kinds, n_spans)


def several_joint_settings(task: str, kinds: tuple[str, ...] | None,
                           modes: int | None) -> tuple[dict, int]:
    """The settings ``--kinds`` and ``--modes`` (modes per span) change on the several-joint
    ``task`` (a value equal to the task's is no change; the nominal model keeps its modes, at most
    the plant's, as ``with_modes`` keeps them on one joint), and its structure's spans;
    ``CLIError`` for values the task refuses (its own message)."""
    from jointgym.envs.task_env import make_env

    settings: dict = {} if kinds is None else {"kinds": kinds}
    try:
        if modes is not None:
            from jointgym.dynamics.structure import DEFAULT_SPANS, MAX_TOTAL_MODES
            from jointgym.envs.config import chain_config
            from jointgym.envs.tasks import CHAIN_TASKS

            registered = CHAIN_TASKS[task]
            spans = len(kinds) + 1 if kinds else len(registered.get("L", DEFAULT_SPANS))
            per_span = min(MAX_MODES, MAX_TOTAL_MODES // spans)
            modes = check.positive_int("modes", modes, per_span)
            if set(chain_config(**registered).params.n_modes) != {modes}:  # modes per span
                settings["n_modes"] = modes
                if registered.get("model_modes", modes) > modes:
                    settings["model_modes"] = modes
        probe = make_env(1, settings, task)  # a bad --kinds or --modes is refused here
    except ValueError as error:
        raise CLIError(str(error)) from None
    n_spans = probe.batch.params.n_spans
    probe.close()
    from jointgym.evaluation.placements import registered_kinds

    if "kinds" in settings and probe.batch.params.kinds == registered_kinds(task):
        del settings["kinds"]
    return settings, n_spans


def env_kwargs_from_args(args: argparse.Namespace) -> dict:
    """The settings of ``--task`` with ``--modes`` (modes per beam, 1 to ``MAX_MODES``) on top."""
    env_kwargs = task_kwargs(args.task)
    if args.modes is not None:
        env_kwargs = with_modes(env_kwargs, check.positive_int("modes", args.modes, MAX_MODES))
    return env_kwargs


def scenarios_from_args(args: argparse.Namespace, task: TaskArguments) -> list:
    """The scenarios of ``--scenario``/``--suite``/``--episodes``, each given pulse leaving enough
    energy for J on the task's structure (``check_scenarios``); on several joints ``random:N`` and
    the standard suite are episodes the env draws (the standard suite's from ``STANDARD_SEED``,
    which becomes ``args.seed``: another ``--seed`` is refused)."""
    given, args.seed = args.seed, args.default_seed if args.seed is None else args.seed
    if args.seed < 0:
        raise CLIError(f"--seed must be >= 0, got {args.seed}")
    if args.suite and args.scenario:
        raise CLIError("give --scenario or --suite, not both")
    if args.episodes is not None and (args.suite or args.scenario):
        raise CLIError("--episodes is the number of random pulses when no --scenario or --suite is given; "
                       "give random:N as a --scenario instead")
    if args.suite == "standard":
        scenarios = standard_suite(args.task)
        if task.several:
            if given not in (None, STANDARD_SEED):
                raise CLIError(f"--seed {given}: the standard suite of a several-joint task is the episodes "
                               f"of reset(seed={STANDARD_SEED}); drop --seed, or give --scenario random:N")
            args.seed = STANDARD_SEED
    else:
        episodes = args.default_episodes if args.episodes is None else args.episodes
        specs = args.scenario or [f"random:{check.positive_int('episodes', episodes, MAX_RANDOM)}"]
        scenarios = [s for spec in specs for s in parse_scenario(spec, args.seed, task.n_spans)]
    names = [s.name for s in scenarios]
    if len(set(names)) != len(names):
        raise CLIError("a scenario is given twice; each scenario spec must be unique")
    check_scenarios(scenarios, task.settings, args.task)
    return scenarios
