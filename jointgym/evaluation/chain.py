"""Evaluation on the several-joint tasks: ``J`` of a policy over a set of drawn episodes, and the
placement study (which sites get the active joints)."""

from __future__ import annotations

import itertools
from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium.vector import AutoresetMode

import jointgym.envs  # noqa: F401  (registers the ids)
from jointgym.dynamics import validation as check


def chain_scores(policy: Any, n_episodes: int = 32, seed: int = 0, task: str = "jointgym/BeamChain-v0",
                 **settings: Any) -> np.ndarray:
    """``J`` of ``policy`` (``bind`` / ``predict(obs, state, episode_start)``, recurrent or not) on
    ``n_episodes`` episodes of ``task`` whose pulses are drawn from ``reset(seed=seed)`` of one native
    vector environment, (n_episodes,)."""
    n = check.positive_int("n_episodes", n_episodes)
    env = gym.make_vec(task, num_envs=n, vectorization_mode="vector_entry_point",
                       autoreset_mode=AutoresetMode.DISABLED, **settings)
    policy.bind(env)
    obs, _ = env.reset(seed=seed)
    truncated = np.zeros(n, dtype=bool)
    info: dict[str, np.ndarray] = {}
    state, start = None, np.ones(n, dtype=bool)  # a recurrent policy's state (a filter), as SB3's
    while not truncated.all():
        action, state = policy.predict(obs, state, start)
        start = np.zeros(n, dtype=bool)
        obs, _, _, truncated, info = env.step(action)
    env.close()
    return np.asarray(info["J"], dtype=float)


def placements(n_sites: int = 3) -> list[tuple[str, ...]]:
    """Every placement of ``k >= 1`` active joints among ``n_sites`` sites with the others all
    ``passive`` or all ``free`` (the all-active placement once)."""
    out: list[tuple[str, ...]] = []
    for k in range(1, n_sites + 1):
        for sites in itertools.combinations(range(n_sites), k):
            for other in (("passive", "free") if k < n_sites else ("free",)):
                out.append(tuple("active" if i in sites else other for i in range(n_sites)))
    return out
