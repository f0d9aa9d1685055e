"""Registration of the jointgym environments with Gymnasium.

``import jointgym`` calls ``register_envs``, so ``gymnasium.make("jointgym/TwoBeam-v0")``
works after the import, ``gymnasium.make("jointgym:jointgym/TwoBeam-v0")`` works without one
(Gymnasium imports the module named before the colon), and rl-baselines3-zoo's
``--gym-packages jointgym`` finds the ids. Gymnasium 1.x no longer loads ``gymnasium.envs``
entry-point plugins, so nothing relies on one.

``jointgym/TwoBeam-normalized-v0`` is ``TwoBeam-v0`` with ``obs="normalized"`` by default (the
naming of Atari's ``-ram`` observation variants): a training config keyed by it needs no
``env_kwargs`` to get the observation its policy is built for, which matters under
rl-baselines3-zoo, whose evaluation env does not receive the config's ``env_kwargs``.

No ``max_episode_steps`` is registered: the environments truncate themselves when ``t`` reaches
``T`` (a ``TimeLimit`` of a fixed step count would disagree with a non-default ``T`` or ``dt``,
and ``make_vec`` would pass it to the native vector env). The single environment fills
``max_episode_steps = round(T / dt)`` into the spec ``gymnasium.make`` assigns it
(``BatchedSingleEnv``), where Gymnasium's wrappers read it.
"""

from __future__ import annotations

from typing import Any

from gymnasium.envs.registration import register, registry

from jointgym.envs.tasks import CHAIN_TASKS, TASKS

#: the several-joint tasks, registered beside ENV_IDS (whose clients assume one joint)
_CHAIN = ("jointgym.envs.chain:ChainEnv", "jointgym.envs.chain:ChainVectorEnv")

_TWO_BEAM = ("jointgym.envs.two_beam:TwoBeamEnv", "jointgym.envs.two_beam:TwoBeamVectorEnv")
_ENTRY_POINTS = {
    **{task: (*_TWO_BEAM, settings) for task, settings in TASKS.items()},
    # not a task: TwoBeam-v0 observed through obs="normalized" by default (module docstring)
    "jointgym/TwoBeam-normalized-v0": (*_TWO_BEAM, {"obs": "normalized"}),
    "jointgym/SDOFJoint-v0": ("jointgym.envs.sdof:SDOFJointEnv", "jointgym.envs.sdof:SDOFJointVectorEnv", {}),
}
ENV_IDS = tuple(_ENTRY_POINTS)

_CHAIN_ENTRY_POINTS = {task: (*_CHAIN, settings) for task, settings in CHAIN_TASKS.items()}
CHAIN_ENV_IDS = tuple(_CHAIN_ENTRY_POINTS)


def register_envs() -> None:
    """Register every jointgym environment once (later calls do nothing)."""
    for env_id, (entry_point, vector_entry_point, kwargs) in {**_ENTRY_POINTS, **_CHAIN_ENTRY_POINTS}.items():
        if env_id not in registry:
            register(id=env_id, entry_point=entry_point, vector_entry_point=vector_entry_point, kwargs=kwargs)


def registered_kwargs(env_id: str) -> dict:
    """The settings ``env_id`` registers (a copy); ``ValueError`` listing the ids for another id."""
    entry = _ENTRY_POINTS.get(env_id) or _CHAIN_ENTRY_POINTS.get(env_id)
    if entry is None:
        raise ValueError(f"unknown env id {env_id!r}; jointgym ids: {', '.join((*ENV_IDS, *CHAIN_ENV_IDS))}")
    return dict(entry[2])


#: settings of the episode or of the observation's layout, not of the plant, its sensors' noise and
#: delay or its actuator: a task's tuned law still applies when they differ (a shorter ``T`` to
#: train on, other pulses, a force penalty, ``obs="normalized"``)
TUNING_FREE_SETTINGS = ("T", "force_penalty", "disturbance", "spans", "x_range", "amp_range",
                        "dur_range", "obs", "sensors")


def task_of_id(env_id: str) -> str | None:
    """The registered task whose plant, readings and actuator ``env_id``'s registered settings
    have (``registered_task``: ``TwoBeam-normalized-v0`` is ``TwoBeam-v0``'s), or None (an id that
    is no jointgym id, or no task's: ``SDOFJoint-v0``)."""
    from jointgym.envs.config import chain_config, two_beam_config

    try:
        settings = registered_kwargs(env_id)
    except ValueError:
        return None
    if env_id in _CHAIN_ENTRY_POINTS:
        return registered_task(chain_config(**settings))
    return registered_task(two_beam_config(**settings)) if env_id != "jointgym/SDOFJoint-v0" else None


def registered_task(config: Any) -> str | None:
    """The registered task whose plant, readings and actuator are those of ``config`` (a
    ``JointEnvConfig`` or ``ChainEnvConfig``;
    ``TUNING_FREE_SETTINGS`` may differ), or None: what a task's tuned baseline is looked up by."""
    import dataclasses

    from jointgym.envs.config import ChainEnvConfig, chain_config, two_beam_config

    if isinstance(config, ChainEnvConfig):
        candidates = {task: chain_config(**settings) for task, settings in CHAIN_TASKS.items()}
    else:
        candidates = {task: two_beam_config(**settings) for task, settings in TASKS.items()}
    names = [f.name for f in dataclasses.fields(config) if f.name in TUNING_FREE_SETTINGS]
    for task, candidate in candidates.items():
        if dataclasses.replace(candidate, **{name: getattr(config, name) for name in names}) == config:
            return task
    return None
