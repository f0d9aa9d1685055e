"""The native vector environment of any task, one joint or several, and its settings: the one
place the evaluator, the trainers' episode draws and the experiments build a task's environment
(``make_env``) or read its settings without building one (``task_config``)."""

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


def task_config(env_kwargs: dict | None = None, task: str | None = None) -> Any:
    """The settings of the environment ``make_env`` builds of ``env_kwargs`` and ``task`` (its
    ``JointEnvConfig`` or ``ChainEnvConfig``; no solver is built)."""
    from jointgym.envs.config import chain_config, two_beam_config
    from jointgym.envs.reward import task_reward_settings
    from jointgym.envs.tasks import task_settings

    settings = task_reward_settings(task_settings(env_kwargs, task))
    return (chain_config if is_several_joint(task) else two_beam_config)(**settings)
