"""The benchmark's tasks: registered ids and their fixed settings (the README's task table).

Each task keeps the 1 ms control period, the 1 s episode, the 500 N limit and the pulse
distribution of ``TwoBeam-v0``; ``E_ref`` is the energy the episode's pulse leaves, at its end,
with the joint free in that episode's plant, so the return is still ``-J``.

- ``jointgym/TwoBeam-v0``: the paper's idealisation, one mode per beam, the modal state observed.
- ``jointgym/TwoBeamSensors-v0``: three modes per beam; the joint's encoder, its torque sensor and
  two accelerometers, 1 % noise; the nominal model is the plant.
- ``jointgym/TwoBeamField-v0``: five modes per beam, 0.5 % modal damping, ``mu`` uniform in
  [0.35, 0.65] per episode, a 2 ms actuator lag; the same readings with 2 % noise, one control
  period late; the nominal model has three modes per beam, ``mu = 0.5``, ``zeta = 0``.

The tasks of several joints (``CHAIN_TASKS``), on top of the chain environment's defaults
(``jointgym.envs.chain``):

- ``jointgym/BeamChain-v0``: 4 spans, 3 active joints, 2 modes per span, the modal state observed.
- ``jointgym/BeamChainField-v0``: 3 modes per span in the plant and 2 in the nominal model, 0.5 %
  modal damping, ``mu`` uniform in [0.35, 0.65] per joint and episode, a 2 ms actuator lag; per
  friction joint ``theta``, ``theta_dot``, ``moment`` and one accelerometer per span, 2 % noise,
  one control period late (the settings of ``TwoBeamField-v0`` for several joints).

Registering the ids reads these tables only: no solver is loaded.
"""

from __future__ import annotations

from typing import Any

#: what a real joint measures: encoder, torque sensor, accelerometers near each beam's antinode
FIELD_READINGS = ("theta", "theta_dot", "moment", "acc:1:0.25", "acc:2:0.75")

#: id -> the keyword arguments that make the task (on top of ``TwoBeam-v0``'s defaults)
TASKS: dict[str, dict[str, Any]] = {
    "jointgym/TwoBeam-v0": {},
    "jointgym/TwoBeamSensors-v0": {
        "n_modes": 3,
        "obs": "sensors",
        "sensors": FIELD_READINGS,
        "obs_noise": 0.01,
    },
    "jointgym/TwoBeamField-v0": {
        "n_modes": 5,
        "zeta": 0.005,
        "mu_range": (0.35, 0.65),
        "actuator_tau": 0.002,
        "obs": "sensors",
        "sensors": FIELD_READINGS,
        "obs_noise": 0.02,
        "obs_delay": 1,
        "model_modes": 3,
    },
}
TASK_IDS = tuple(TASKS)

#: id -> the settings of a task of several joints (on top of the chain environment's defaults)
CHAIN_TASKS: dict[str, dict[str, Any]] = {
    "jointgym/BeamChain-v0": {},
    "jointgym/BeamChainField-v0": {
        "n_modes": 3,
        "zeta": 0.005,
        "mu_range": (0.35, 0.65),
        "actuator_tau": 0.002,
        "obs": "sensors",
        "obs_noise": 0.02,
        "obs_delay": 1,
        "model_modes": 2,
    },
}
CHAIN_TASK_IDS = tuple(CHAIN_TASKS)


def settings_text(settings: dict[str, Any]) -> str:
    """``n_modes = 1, model_modes = 1``: the settings a run changes, as its tables and titles
    name them (empty for none)."""
    return ", ".join(f"{key} = {value}" for key, value in settings.items())


def with_modes(kwargs: dict[str, Any], n_modes: int) -> dict[str, Any]:
    """A task's settings with the plant at ``n_modes`` per beam (the nominal model keeps its modes,
    at most the plant's)."""
    changed = {**kwargs, "n_modes": n_modes}
    if "model_modes" in changed:
        changed["model_modes"] = min(changed["model_modes"], n_modes)
    return changed


def task_id(task: str) -> str:
    """The registered id ``task`` names (a ``jointgym:`` prefix or the bare name such as
    ``TwoBeamField-v0`` is accepted, for the one-joint and the several-joint tasks); ``task``
    itself when it names none."""
    name = task.split(":", 1)[1] if task.startswith("jointgym:") else task
    if "/" not in name:
        name = f"jointgym/{name}"
    return name if name in TASKS or name in CHAIN_TASK_IDS else task


def task_kwargs(task: str) -> dict[str, Any]:
    """The settings of the one-joint ``task`` (a registered id; a ``jointgym:`` prefix or the bare
    name such as ``TwoBeamField-v0`` is accepted), which make it without its id; ``ValueError``
    listing the ids otherwise. A several-joint task's settings make it only with its id
    (``task_settings``)."""
    if not isinstance(task, str):
        raise ValueError(f"task must be a registered id such as {TASK_IDS[-1]!r}, got {task!r}")
    name = task_id(task)
    if name not in TASKS:
        if name in CHAIN_TASKS:
            raise ValueError(f"{task} is a several-joint task: its settings make it only with its id "
                             f"(rollout(policy, scenarios, task={name!r}), task_settings(None, {name!r})); "
                             f"this takes the one-joint tasks ({', '.join(TASK_IDS)})")
        from gymnasium.envs.registration import registry

        tasks = ", ".join(TASK_IDS + CHAIN_TASK_IDS)
        if name in registry or f"jointgym/{name.rsplit(':', 1)[-1]}" in registry:
            raise ValueError(f"{task} is an environment, not a task (it has no standard suite or tuned "
                             f"baselines); tasks: {tasks}")
        raise ValueError(f"unknown task {task!r}; tasks: {tasks}")
    return dict(TASKS[name])


def task_settings(env_kwargs: dict[str, Any] | None = None, task: str | None = None) -> dict[str, Any]:
    """The settings an environment of ``task`` is made with: the task's own (none for ``None``,
    ``TwoBeam-v0``'s structure and defaults) with ``env_kwargs``, the settings it changes, on top,
    one joint or several. A task's whole settings on top of its own give the task itself;
    ``mu_range=None`` and ``sensors=None`` take a task's friction spread and readings away.
    ``ValueError`` for a ``task`` that is not a registered id (a bare name would otherwise be
    taken for the two-beam structure)."""
    if task is not None and task not in TASKS and task not in CHAIN_TASKS:
        hint = f" (the registered id is {task_id(task)!r})" if task_id(task) != task else ""
        raise ValueError(f"task must be a registered id, one of {', '.join((*TASK_IDS, *CHAIN_TASK_IDS))}; "
                         f"got {task!r}{hint}")
    own = {} if task is None else TASKS.get(task, CHAIN_TASKS.get(task, {}))
    return {**own, **(env_kwargs or {})}


def task_name(task: str) -> str:
    """The id's name without the namespace (``TwoBeamField-v0``), for folder names."""
    name = task.split(":", 1)[1] if task.startswith("jointgym:") else task
    return name.split("/", 1)[-1]
