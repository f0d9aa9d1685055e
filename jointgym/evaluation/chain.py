"""Evaluation on the several-joint tasks: the episodes of a task's distribution, ``J`` of a policy
over a set of them, and the placement study (which sites get the active joints)."""

from __future__ import annotations

import itertools
from typing import Any

import gymnasium as gym
import numpy as np

import jointgym.envs  # noqa: F401  (registers the ids)
from jointgym.dynamics import validation as check


def registered_kinds(task: str) -> tuple[str, ...]:
    """The joint kind at each support of ``task`` as registered."""
    env = gym.make(task)
    kinds = tuple(env.unwrapped.batch.model.params.kinds)
    env.close()
    return kinds


def draw_episodes(task: str, n: int, rng: np.random.Generator, **settings: Any) -> dict[str, Any]:
    """``reset`` options of ``n`` episodes drawn from ``task``'s distribution with ``rng``: a pulse
    each and, on a task with a ``mu_range``, every friction joint's coefficient. Given to several
    policies, they see the same disturbances (common random numbers)."""
    env = gym.make(task, **settings)
    batch = env.unwrapped.batch
    config, n_friction = batch.config, len(batch.model.friction)
    env.close()
    options: dict[str, Any] = {"pulse": [
        {"beam": int(rng.choice(config.spans)), "x": float(rng.uniform(*config.x_range)),
         "amp": float(rng.uniform(*config.amp_range)), "dur": float(rng.uniform(*config.dur_range))}
        for _ in range(n)]}
    if config.mu_range is not None:
        options["mu"] = rng.uniform(*config.mu_range, size=(n, n_friction))
    return options


def chain_scores(policy: Any, n_episodes: int = 32, seed: int = 0, task: str = "jointgym/BeamChain-v0",
                 options: dict[str, Any] | None = None, **settings: Any) -> np.ndarray:
    """``J`` of ``policy`` (``bind`` / ``predict(obs, state, episode_start)``, recurrent or not) on
    ``n_episodes`` episodes of ``task`` whose pulses are drawn from ``reset(seed=seed)`` of one native
    vector environment, or given by ``options`` (``draw_episodes``), (n_episodes,): the one
    rollout's (``jointgym.evaluation.rollout.rollout``)."""
    from jointgym.dynamics.pulse import Pulse
    from jointgym.evaluation.rollout import rollout
    from jointgym.evaluation.scenarios import Scenario

    n = check.positive_int("n_episodes", n_episodes)
    pulses = (options or {}).get("pulse") or [None] * n
    if len(pulses) != n:
        raise ValueError(f"options['pulse'] must have one entry per episode ({n}), got {len(pulses)}")
    scenarios = [Scenario(f"episode#{i}", None if p is None else Pulse(**p)) for i, p in enumerate(pulses)]
    mu = (options or {}).get("mu")
    return rollout(policy, scenarios, settings, seed, mu, task=task, only_J=True).metrics["J"]


def placements(n_sites: int = 3) -> list[tuple[str, ...]]:
    """Every placement of ``k >= 1`` active joints among ``n_sites`` sites with the others all
    ``passive`` or all ``free`` (the all-active placement once)."""
    out: list[tuple[str, ...]] = []
    for k in range(1, n_sites + 1):
        for sites in itertools.combinations(range(n_sites), k):
            for other in (("passive", "free") if k < n_sites else ("free",)):
                out.append(tuple("active" if i in sites else other for i in range(n_sites)))
    return out
