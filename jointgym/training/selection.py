"""Each task's ``learned`` policy, chosen on the validation set: of the task's shipped CMA-ES gain
(``cma-es``) and per-step policy (``per-step``), the one with the lower mean J on the episodes
every trainer selects on (``records.validation_set``: never a training episode, never the
standard suite). Writes ``jointgym/policies/learned.json``, which ``jointgym.agents.learned``
reads. Run ``python -m jointgym.training.selection --force`` after a shipped policy is replaced
(without ``--force`` an existing record is kept)."""

from __future__ import annotations

import sys
from typing import Any

from jointgym.agents.learned import LEARNED_CANDIDATES, SELECTION_FILE, shipped_policy_dir
from jointgym.training.records import validation_set


def validation_kwargs(task: str) -> dict[str, Any]:
    """The settings a validation rollout of ``task`` starts from: a one-joint task's whole
    settings, none on a several-joint task (its environment is the task's)."""
    from jointgym.envs.task_env import is_several_joint
    from jointgym.envs.tasks import task_kwargs

    return {} if is_several_joint(task) else task_kwargs(task)


def score_candidates(task: str) -> dict[str, Any]:
    """The record of ``task``: each shipped candidate's mean J on the validation set, the paper
    law's, and the candidate with the lowest mean J as ``learned``."""
    from jointgym.agents.specs import parse_policy

    validation = validation_set(task)
    kwargs = validation_kwargs(task)
    scores: dict[str, float] = {}
    for kind in LEARNED_CANDIDATES:
        try:
            folder = shipped_policy_dir(task, kind)
        except ValueError:  # none shipped for this task
            continue
        scores[kind] = float(validation.J(parse_policy(f"{kind}:{folder}", task), kwargs).mean())
    if not scores:
        raise ValueError(f"{task}: none of {', '.join(LEARNED_CANDIDATES)} is shipped")
    return {"learned": min(scores, key=scores.__getitem__), "validation_set": validation.description,
            "validation_J": scores, "paper_validation_J": validation.paper_J(kwargs)}


def select(tasks: list[str]) -> dict[str, Any]:
    """The record of every task in ``tasks``, keyed by the task's name (``TwoBeamField-v0``)."""
    from jointgym.envs.tasks import task_name

    record = {}
    for task in tasks:
        record[task_name(task)] = entry = score_candidates(task)
        scores = ", ".join(f"{kind} {J:.5f}" for kind, J in entry["validation_J"].items())
        print(f"{task}: validation J {scores} -> learned = {entry['learned']}", file=sys.stderr)
    return record


def main(argv: list[str] | None = None) -> int:
    from jointgym.argparsing import OneLineParser
    from jointgym.envs.tasks import CHAIN_TASK_IDS, TASK_IDS
    from jointgym.outfiles import write_json

    parser = OneLineParser(
        prog="python -m jointgym.training.selection",
        description="Score each task's shipped CMA-ES gain and per-step policy on the validation set "
        f"and record the lower-J one as the task's learned policy in {SELECTION_FILE}.")
    parser.add_argument("--force", action="store_true", help=f"replace {SELECTION_FILE.name} if it exists")
    args = parser.parse_args(argv)
    if SELECTION_FILE.exists() and not args.force:
        print(f"error: {SELECTION_FILE} exists; pass --force to replace it", file=sys.stderr)
        return 2
    record = select([*TASK_IDS, *CHAIN_TASK_IDS])
    write_json(SELECTION_FILE, record)
    print(f"-> {SELECTION_FILE}", file=sys.stderr)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
