"""Score a list of policies on a list of scenarios and write the report as it goes: one evaluator
for every task, one joint or several."""

from __future__ import annotations

import sys
from collections.abc import Sequence
from pathlib import Path
from typing import Any

from tqdm import tqdm

from jointgym.agents.provenance import check_policy_structure, check_policy_task
from jointgym.agents.specs import parse_policy
from jointgym.envs.task_env import is_several_joint, task_config
from jointgym.evaluation.report import EvaluationWriter
from jointgym.evaluation.rollout import PolicyMismatch, rollout, with_twin_ratios
from jointgym.evaluation.scenarios import Scenario
from jointgym.evaluation.seeds import add_seed_statistics, members

PAPER_SPEC = "paper"


def check_policies(
    specs: Sequence[str], scenarios: Sequence[Scenario], env_kwargs: dict[str, Any] | None = None,
    seed: int | None = None, mu: float | None = None, task: str | None = None, any_task: bool = False,
) -> None:
    """Build every policy and its environment and reset it on the scenarios, so that a bad spec,
    scenario or policy/environment mismatch fails (ValueError) before anything is written.

    :param task: the task scored, ``env_kwargs`` the settings its own are changed by
        (``task_settings``; None: ``TwoBeam-v0``'s structure, any policy's task);
        a learned policy trained for another task is refused unless ``any_task``, one trained on
        a structure with another number of joints always
    """
    for spec in specs:
        for name, policy in members(spec, parse_policy(spec, task)):
            if task is not None:
                check_policy_structure(name, policy, task)
            try:
                rollout(policy, scenarios, env_kwargs, seed, mu, steps=0, task=task)
                mismatch = None
            except PolicyMismatch as error:
                mismatch = f"policy {name} {error}"
            if task is not None and not any_task:  # --any-task is offered where the policy acts
                check_policy_task(name, policy, task, env_kwargs, acts=mismatch is None)
            if mismatch is not None:
                raise ValueError(mismatch)


def evaluate_policies(
    specs: Sequence[str],
    scenarios: Sequence[Scenario],
    out: Path,
    env_kwargs: dict[str, Any] | None = None,
    seed: int | None = None,
    mu: float | None = None,
    labels: dict[str, str] | None = None,
    header: str = "",
    show_progress: bool = True,
    shown: dict[str, str] | None = None,
    task: str | None = None,
) -> tuple[EvaluationWriter, str]:
    """Evaluate every spec (parsed up front, so a bad one fails before any run) on ``scenarios``.

    :param labels: a row's label by its name
    :param shown: the name a spec's rows carry in the tables, files and legends, where it is not
        the spec itself (``learned`` for the task's shipped policy, not the folder's path on this
        machine)
    :param task: the task scored, whose shipped policies bare file specs name, ``env_kwargs`` the
        settings its own are changed by (``task_settings``; None: ``TwoBeam-v0``'s structure)
    :returns: the writer (with ``summary``) and the markdown table it wrote to summary.md
    """
    shown = shown or {}
    policies = {shown.get(spec, spec): parse_policy(spec, task) for spec in specs}
    steps = task_config(env_kwargs, task).max_episode_steps
    need_reference = PAPER_SPEC not in policies
    total = steps * (sum(len(members(*item)) for item in policies.items()) + need_reference + 1)
    writer = EvaluationWriter(out, labels, is_several_joint(task))
    with tqdm(total=total, desc="evaluate", unit="step", file=sys.stderr, disable=not show_progress,
              leave=False) as bar:
        bar.set_postfix_str("free joint (twin)")
        twin = rollout(parse_policy("zero", task), scenarios, env_kwargs, seed, mu, (), bar.update, task=task)
        for spec, policy in policies.items():
            for name, member in members(spec, policy):  # a seeds folder: each seed
                bar.set_postfix_str(name[:30])
                try:
                    result = rollout(member, scenarios, env_kwargs, seed, mu, ("paper",), bar.update,
                                     task=task)
                except ValueError as error:
                    raise ValueError(f"policy {name}: {error}") from None
                if getattr(member, "oracle", False):  # bound to a task that does not observe the state
                    writer.labels[name] = f"{writer.labels.get(name, name)} (oracle, not realisable)"
                writer.add(name, scenarios, with_twin_ratios(result, twin))
        if need_reference:
            bar.set_postfix_str("paper (reference)")
            paper = parse_policy(PAPER_SPEC, task)
            reference = rollout(paper, scenarios, env_kwargs, seed, mu, (), bar.update, task=task)
            reference_J = float(reference.metrics["J"].mean())
        else:
            reference_J = writer.summary[PAPER_SPEC]["J_mean"]
    seeds_table = add_seed_statistics(writer, policies, (PAPER_SPEC, reference_J))
    table = writer.finish(reference_J, header, seeds_table)
    return writer, table
