"""The native vector environment of any task, one joint or several: the one place the
evaluator, the scenario draws and the experiments build a task's environment."""

from __future__ import annotations

from typing import Any


def is_several_joint(task: str | None) -> bool:
    """Whether ``task`` is a structure with several joints (a chain task)."""
    from jointgym.envs.tasks import CHAIN_TASK_IDS

    return task in CHAIN_TASK_IDS


def make_env(num_envs: int, env_kwargs: dict[str, Any], task: str | None = None) -> Any:
    """The native vector environment of ``num_envs`` episodes of ``task`` (a registered id; None:
    ``TwoBeam-v0``'s structure) made with ``task_settings``: the task's settings with
    ``env_kwargs`` on top, one joint or several; ``ValueError`` for a ``task`` that is not a
    registered id."""
    from jointgym.envs.tasks import task_settings

    settings = task_settings(env_kwargs, task)
    if is_several_joint(task):
        from jointgym.envs.chain import ChainVectorEnv

        return ChainVectorEnv(num_envs=num_envs, **settings)
    from jointgym.envs.two_beam import TwoBeamVectorEnv

    return TwoBeamVectorEnv(num_envs=num_envs, **settings)
