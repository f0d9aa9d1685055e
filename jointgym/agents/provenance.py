"""What a policy file says it was trained on, checked as a training config is: ``env_id`` a
registered jointgym id, ``env_kwargs`` settings that id accepts, each in range (the
environment's own checks; the training reward's option too); and the task that makes it, so
that a policy is scored only on the task it was trained for unless the user asks otherwise
(``jointgym evaluate --any-task``)."""

from __future__ import annotations

import dataclasses
import json
from typing import Any

from jointgym.envs.config import chain_config, sdof_config, two_beam_config
from jointgym.envs.registration import CHAIN_ENV_IDS as CHAIN_TASK_IDS
from jointgym.envs.registration import ENV_IDS, registered_kwargs
from jointgym.envs.reward import RewardOption, task_reward_settings
from jointgym.envs.tasks import CHAIN_TASKS, TASKS, task_name, task_settings

#: how a refusal of a policy trained for another task or plant ends (``jointgym evaluate``'s option)
ANY_TASK_HINT = "; pass --any-task to score it here anyway"
#: its end where the policy cannot act on the evaluation's plant (``--any-task`` would not help)
NO_FIT = "; its observation or action does not fit this one"
#: the env id of the SDOF joint (not a task of the benchmark)
SDOF_ID = "jointgym/SDOFJoint-v0"


def check_trained_env(meta: dict[str, Any], where: str) -> tuple[str, dict[str, Any]]:
    """``env_id`` and ``env_kwargs`` of a parsed ``policy.json``, checked; ``ValueError`` naming the
    key and what is allowed (``where`` prefixes the message: the file)."""
    env_id = meta.get("env_id")
    if env_id not in (*ENV_IDS, *CHAIN_TASK_IDS):
        raise ValueError(f"{where}key 'env_id' must be one of {', '.join((*ENV_IDS, *CHAIN_TASK_IDS))}, "
                         f"got {env_id!r}")
    env_kwargs = meta.get("env_kwargs", {})
    if not isinstance(env_kwargs, dict):
        raise ValueError(f"{where}key 'env_kwargs' must be a mapping, got {env_kwargs!r}")
    settings = {**registered_kwargs(env_id), **env_kwargs}
    try:
        RewardOption.pop(dict(settings))  # the training reward's option, checked and left out
        if env_id in CHAIN_TASK_IDS:
            chain_config(**task_reward_settings(settings))
        else:
            (sdof_config if env_id == SDOF_ID else two_beam_config)(**task_reward_settings(settings))
    except (TypeError, ValueError) as error:
        reason = str(error).strip().splitlines()[0] if str(error).strip() else type(error).__name__
        raise ValueError(f"{where}key 'env_kwargs': {reason}") from None
    return env_id, env_kwargs


def trained_task(env_id: str) -> str | None:
    """The task an env id is: the task with its settings, the observation aside
    (``TwoBeam-normalized-v0`` is ``TwoBeam-v0`` seen at unit energy); None for an id that is no task."""
    if env_id == SDOF_ID:
        return None
    settings = {k: v for k, v in registered_kwargs(env_id).items() if k != "obs"}
    for task, own in TASKS.items():
        if {k: v for k, v in own.items() if k != "obs"} == settings:
            return task
    return None


def policy_env_id(policy: Any) -> str | None:
    """The env id a loaded policy records (its ``policy.json``'s), or None for a law."""
    meta = getattr(policy, "meta", None)
    return meta.get("env_id") if isinstance(meta, dict) else None


def check_policy_structure(spec: str, policy: Any, task: str) -> None:
    """``ValueError`` if ``policy`` (of ``spec``) was trained on a structure with another number
    of joints than ``task``'s, whatever ``--any-task`` says: its action would not fit."""
    trained = policy_env_id(policy)
    if trained is None or (trained in CHAIN_TASK_IDS) == (task in CHAIN_TASK_IDS):
        return
    if task in CHAIN_TASK_IDS:
        own = trained_task(trained)
        raise ValueError(f"policy {spec} is a one-joint policy, trained for {trained}; the several-joint "
                         "tasks take chain policies" + (f" (--task {own} scores it)" if own else ""))
    raise ValueError(f"policy {spec} is a several-joint policy, trained for {trained}; score it with "
                     f"--task {trained}")


def _chain_settings(settings: dict[str, Any], task: str) -> dict[str, Any]:
    """A chain task's settings as JSON records them (tuples as lists), the task's own joint kinds
    and the training reward's option left out."""
    out = json.loads(json.dumps(task_reward_settings(settings)))
    if tuple(out.get("kinds", ())) == chain_config(**CHAIN_TASKS[task]).params.kinds:
        out.pop("kinds")
    return out


def _plant_changes(recorded: dict[str, Any], evaluated: dict[str, Any] | None) -> str:
    """The one-joint plant settings (``TwoBeamParams``' fields and ``model_modes``) in which the
    ``evaluated`` settings differ from the ``recorded`` ones, as ``name = trained (here evaluated)``
    (empty when they agree or ``evaluated`` is None)."""
    if evaluated is None:
        return ""
    trained, scored = (two_beam_config(**task_reward_settings(s)) for s in (recorded, evaluated))
    pairs = {**{f.name: (getattr(trained.params, f.name), getattr(scored.params, f.name))
                for f in dataclasses.fields(trained.params)},
             "model_modes": (trained.model_modes, scored.model_modes)}
    return ", ".join(f"{name} = {a!r} (here {b!r})" for name, (a, b) in pairs.items() if a != b)


def check_policy_task(spec: str, policy: Any, task: str, settings: dict[str, Any] | None = None,
                      acts: bool = True) -> None:
    """``ValueError`` if ``policy`` (of ``spec``) was trained on another task than ``task``,
    naming the task it was trained for, or with other ``settings`` than the evaluation's (those
    on top of the task's own, ``task_settings``: on a several-joint task every one, its joint
    kinds included; on one joint the plant's); laws and policies without a record pass. Unless
    the policy ``acts`` on the evaluation's environment, the message offers no ``--any-task``."""
    env_id = policy_env_id(policy)
    if env_id is None:
        return
    if task in CHAIN_TASK_IDS:
        if env_id != task:
            raise ValueError(f"policy {spec} was trained for {env_id}, not {task}; pass --task {env_id} to "
                             "score it on its own task, or --any-task to score it here anyway")
        recorded = _chain_settings(policy.meta.get("env_kwargs", {}), task)
        evaluated = _chain_settings(task_settings(settings, task), task)
        if recorded != evaluated:
            raise ValueError(f"policy {spec} was trained with the settings {recorded}, not {evaluated} "
                             f"(--kinds and --modes included){ANY_TASK_HINT if acts else NO_FIT}")
        return
    task = f"jointgym/{task_name(task)}"
    trained = trained_task(env_id)
    if trained == task:
        changed = _plant_changes({**registered_kwargs(env_id), **policy.meta.get("env_kwargs", {})},
                                 None if settings is None else task_settings(settings, task))
        if changed:
            raise ValueError(f"policy {spec} was trained on another plant than this evaluation's ({changed}; "
                             f"--modes included){ANY_TASK_HINT if acts else NO_FIT}")
        return
    what = trained if trained is not None else f"{env_id} (not a task of the benchmark)"
    own = f"--task {trained} to score it on its own task, or " if trained is not None else ""
    raise ValueError(f"policy {spec} was trained for {what}, not {task}; pass {own}--any-task to score it "
                     "here anyway")
