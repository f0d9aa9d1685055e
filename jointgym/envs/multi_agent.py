"""A multi-agent view of the several-joint tasks: a PettingZoo ``ParallelEnv`` in which each active
joint is an agent that reads its own joint and sets its own normal force.

- Agents: ``joint_j`` for each active joint ``j`` (1-based joint numbers).
- Observation of ``joint_j``: ``Box(-1000, 1000, (3,), float32)``, its joint's ``theta``,
  ``theta_dot`` and ``moment`` readings (the mean friction moment over the period), scaled as in
  ``obs="sensors"`` (``jointgym.envs.sensors.structure_readings``), with the task's noise and delay.
- Action of ``joint_j``: ``Box(0, N_max, (1,), float32)``, its normal force [N].
- Reward: the shared reward of the task (every agent gets the same number; the return is ``-J``).
- Episodes truncate at ``T`` for every agent at once; no termination.

``ChainAgentsEnv(task="jointgym/BeamChain-v0", render_mode=None, **settings)``; the settings are
the task's (``jointgym.envs.chain``), except ``obs``, which this view sets to the readings;
``render_mode="rgb_array"`` draws the whole structure (the chain env's frame).
"""

from __future__ import annotations

from typing import Any

import numpy as np
from gymnasium import spaces
from pettingzoo import ParallelEnv

from jointgym.envs.base import OBS_BOUND
from jointgym.envs.batch_base import check_options
from jointgym.envs.chain import ChainEnv
from jointgym.envs.tasks import CHAIN_TASKS


class ChainAgentsEnv(ParallelEnv):
    """Each active joint of a chain task an agent (module docstring)."""

    metadata = {"name": "jointgym_beam_chain_agents_v0", "render_modes": ["rgb_array"]}

    def __init__(self, task: str = "jointgym/BeamChain-v0", render_mode: str | None = None,
                 **settings: Any) -> None:
        if task not in CHAIN_TASKS:
            raise ValueError(f"task must be one of {', '.join(CHAIN_TASKS)}, got {task!r}")
        for name in ("obs", "sensors"):
            if name in settings:
                raise ValueError(f"{name} is set by the multi-agent view (each agent reads its own joint's "
                                 "theta, theta_dot and moment)")
        self.env = ChainEnv(render_mode=render_mode, **{**CHAIN_TASKS[task], **settings, "obs": "sensors"})
        self.render_mode = render_mode
        batch = self.env.batch
        model = batch.model
        names = batch.readings.names
        self.possible_agents = [f"joint_{j + 1}" for j in model.active]
        self.agents: list[str] = []
        #: the observation entries of each agent's joint
        self._columns = {
            agent: np.array([names.index(f"{kind}:{j + 1}") for kind in ("theta", "theta_dot", "moment")])
            for agent, j in zip(self.possible_agents, model.active, strict=True)
        }
        self._observation_space = spaces.Box(-OBS_BOUND, OBS_BOUND, shape=(3,), dtype=np.float32)
        self._action_space = spaces.Box(0.0, batch.N_max, shape=(1,), dtype=np.float32)

    def observation_space(self, agent: str) -> spaces.Box:
        return self._observation_space

    def action_space(self, agent: str) -> spaces.Box:
        return self._action_space

    def _split(self, obs: np.ndarray) -> dict[str, np.ndarray]:
        return {agent: obs[self._columns[agent]] for agent in self.possible_agents}

    def reset(self, seed: int | None = None, options: dict[str, Any] | None = None):
        """``options``: ``pulse``, ``x0``, ``mu`` as the task takes them; other keys are not the task's
        and are left out (PettingZoo's API test passes one of its own)."""
        check_options(options)
        known = {k: v for k, v in (options or {}).items() if k in ("pulse", "x0", "mu")}
        obs, info = self.env.reset(seed=seed, options=known or None)
        self.agents = list(self.possible_agents)
        return self._split(obs), {agent: dict(info) for agent in self.agents}

    def step(self, actions: dict[str, Any]):
        """``actions``: one normal force (shape (1,)) per live agent; a missing agent's force is 0."""
        unknown = set(actions) - set(self.agents)
        if unknown:
            raise ValueError(f"actions for agents that are not live: {sorted(unknown)}; live: {self.agents}")
        force = np.zeros(len(self.possible_agents), dtype=np.float64)
        for i, agent in enumerate(self.possible_agents):
            if agent in actions:
                value = np.asarray(actions[agent], dtype=np.float64).reshape(-1)
                if value.shape != (1,):
                    raise ValueError(f"the action of {agent} must have shape (1,) (normal force [N]), "
                                     f"got {np.shape(actions[agent])}")
                force[i] = value[0]
        obs, reward, terminated, truncated, info = self.env.step(force)
        agents = list(self.agents)
        observations = self._split(obs)
        rewards = {agent: float(reward) for agent in agents}
        terminations = {agent: bool(terminated) for agent in agents}
        truncations = {agent: bool(truncated) for agent in agents}
        infos = {agent: dict(info) for agent in agents}
        if terminated or truncated:
            self.agents = []
        return observations, rewards, terminations, truncations, infos

    def render(self) -> np.ndarray | None:
        """The structure's frame (``render_mode="rgb_array"``; ``jointgym.envs.render``), else None."""
        return self.env.render() if self.render_mode is not None else None

    def close(self) -> None:
        self.env.close()

    @property
    def state_space(self) -> spaces.Box:
        """The full modal state (for centralised critics), as ``obs="full"`` scales it."""
        return spaces.Box(-OBS_BOUND, OBS_BOUND, shape=(self.env.batch.state_size,), dtype=np.float32)

    def state(self) -> np.ndarray:
        batch = self.env.batch
        return (batch.core.x[0] / batch.obs_scale).astype(np.float32)
