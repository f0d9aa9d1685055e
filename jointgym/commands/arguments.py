"""The arguments ``evaluate`` and ``tune-law`` share: the task, its modes, and the scenarios."""

from __future__ import annotations

import argparse

from jointgym.commands.common import CLIError, count
from jointgym.dynamics import validation as check
from jointgym.dynamics.params import MAX_MODES
from jointgym.envs.tasks import TASK_IDS, task_kwargs, with_modes
from jointgym.evaluation.scenarios import (
    MAX_RANDOM,
    SCENARIO_FORMS,
    check_scenarios,
    parse_scenario,
    standard_suite,
)

#: the task of a command given no ``--task``
DEFAULT_TASK = "jointgym/TwoBeam-v0"


def add_task_arguments(p: argparse.ArgumentParser, scenario_help: str, episodes: int, seed: int,
                       seed_help: str, several_joint: bool = True) -> None:
    """``--scenario``, ``--suite``, ``--episodes``, ``--seed``, ``--task`` and ``--modes``
    (``several_joint``: the command takes the several-joint tasks too)."""
    p.add_argument("--scenario", action="append", default=[], metavar="SPEC",
                   help=f"{scenario_help}: {SCENARIO_FORMS}")
    p.add_argument("--suite", choices=["standard"], help="the fixed standard suite (README results)")
    p.add_argument("--episodes", type=count, default=None,
                   help=f"random pulses when no --scenario/--suite is given (default {episodes})")
    p.set_defaults(default_episodes=episodes)
    p.add_argument("--seed", type=count, default=seed, help=f"{seed_help} (default {seed})")
    several = (" or a several-joint task (jointgym/BeamChain-v0, jointgym/BeamChainField-v0)"
               if several_joint else "")
    p.add_argument("--task", default=DEFAULT_TASK,
                   help=f"the task (registered id): {', '.join(TASK_IDS)}{several} (default {DEFAULT_TASK})")
    p.add_argument("--modes", type=count, default=None, help="modes per beam (default: the task's)")


def env_kwargs_from_args(args: argparse.Namespace) -> dict:
    """The settings of ``--task`` with ``--modes`` (modes per beam, 1 to ``MAX_MODES``) on top."""
    env_kwargs = task_kwargs(args.task)
    if args.modes is not None:
        env_kwargs = with_modes(env_kwargs, check.positive_int("modes", args.modes, MAX_MODES))
    return env_kwargs


def scenarios_from_args(args: argparse.Namespace, n_modes: int = 1, n_spans: int | None = None) -> list:
    """The scenarios of ``--scenario``/``--suite``/``--episodes``: on one joint each leaving enough
    energy for J (``check_scenarios`` on ``n_modes`` modes per beam); on a structure of ``n_spans``
    spans (several joints) the episodes the env draws and the pulses on its spans, which its reset
    checks."""
    if args.seed < 0:
        raise CLIError(f"--seed must be >= 0, got {args.seed}")
    if args.suite and args.scenario:
        raise CLIError("give --scenario or --suite, not both")
    if args.episodes is not None and (args.suite or args.scenario):
        raise CLIError("--episodes is the number of random pulses when no --scenario or --suite is given; "
                       "give random:N as a --scenario instead")
    if args.suite == "standard":
        scenarios = standard_suite(several_joint=n_spans is not None)
    else:
        episodes = args.default_episodes if args.episodes is None else args.episodes
        specs = args.scenario or [f"random:{check.positive_int('episodes', episodes, MAX_RANDOM)}"]
        scenarios = [s for spec in specs for s in parse_scenario(spec, args.seed, n_spans)]
    names = [s.name for s in scenarios]
    if len(set(names)) != len(names):
        raise CLIError("a scenario is given twice; each scenario spec must be unique")
    if n_spans is None:
        check_scenarios(scenarios, n_modes)
    return scenarios
