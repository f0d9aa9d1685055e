"""The one rollout code path: a policy on the native vector environment, one env per scenario.

Every policy — classical law or trained network — is scored here, on the same batched core and
with the same metric. ``J`` is minus the episode return, which the environment integrates at
solver-step resolution (trapezoid per substep), so it equals what ``jointgym simulate`` gives for
the same law, pulse and solver step.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from jointgym.dynamics import validation as check
from jointgym.envs.config import with_observation
from jointgym.envs.reward import task_reward_settings
from jointgym.envs.task_env import is_several_joint, make_env
from jointgym.envs.tasks import task_settings
from jointgym.evaluation.metrics import Response, time_to_fraction
from jointgym.evaluation.scenarios import Scenario, drawn_scenarios, reset_seed

#: columns of episodes.csv after policy and scenario; the ``*_ratio`` columns compare the
#: episode's displacements and absolute accelerations at the y1, y2 points (0.25 L1, 0.75 L2) with
#: its twin's (the same plant, pulse and mu with the joint free): peak of the larger of the two,
#: and the RMS of both over the episode
RATIOS = ("peak_disp_ratio", "rms_disp_ratio", "peak_acc_ratio", "rms_acc_ratio")
METRICS = ("J", "t_1pct", "final_fraction", "peak_force", "mean_force", "stuck_fraction", *RATIOS)
#: the raw sizes the ratios divide, per episode
RESPONSE_SIZES = ("peak_disp", "rms_disp", "peak_acc", "rms_acc")


class PolicyMismatch(ValueError):
    """A policy that does not act on the environment it is bound to (its ``bind`` refused it)."""


@dataclass
class RolloutResult:
    """Per-scenario metrics (arrays in scenario order) and the traces asked for."""

    metrics: dict[str, np.ndarray]
    traces: dict[str, Response]


def with_twin_ratios(result: RolloutResult, twin: RolloutResult) -> RolloutResult:
    """``result`` with the ``*_ratio`` metrics against ``twin`` (the free joint's rollout of the
    same scenarios, seed and mu): 1 for the free joint itself."""
    metrics = dict(result.metrics)
    for ratio, size in zip(RATIOS, RESPONSE_SIZES, strict=True):
        metrics[ratio] = result.metrics[size] / twin.metrics[size]
    return RolloutResult(metrics, result.traces)


def _force_and_stuck(info: dict[str, np.ndarray], n: int) -> tuple[np.ndarray, np.ndarray]:
    """A step's applied normal forces and stuck fractions, (n, joints) each."""
    return (np.asarray(info["normal_force"]).reshape(n, -1),
            np.asarray(info["stuck_fraction"]).reshape(n, -1))


def rollout(
    policy: Any,
    scenarios: Sequence[Scenario],
    env_kwargs: dict[str, Any] | None = None,
    seed: int | None = None,
    mu: float | np.ndarray | None = None,
    trace_names: Sequence[str] = (),
    progress: Callable[[int], None] | None = None,
    steps: int | None = None,
    task: str | None = None,
    only_J: bool = False,
) -> RolloutResult:
    """Run ``policy`` for one episode on each scenario, all in one vector environment, on any
    structure: per step, the applied forces and stuck fractions of every joint and the
    displacement and acceleration at the structure's response points (``batch.point_responses``).

    :param env_kwargs: the settings ``task``'s own are changed by (``task_settings``; the
        policy's own ``env_kwargs`` are applied on top): a task's whole settings give that task
        only on top of its own (another task's on top of them give a mix of the two)
    :param task: the task, one joint or several (None: ``TwoBeam-v0``'s structure)
    :param only_J: the metrics hold ``J`` alone (no per-step figures are kept: faster)
    :param seed: seed of the environment's reset (observation noise, friction draws, the episodes
        it draws); None: the one the scenarios are defined by, else 0 (``reset_seed``)
    :param mu: friction coefficient of the plant (every joint) in every episode (default the
        task's), or on a several-joint task one per episode and friction joint; the policy still
        sees the nominal model
    :param trace_names: scenarios whose time responses to keep
    :param progress: called with the number of control steps done after each step
    :param steps: control steps to run (default the whole episode; 0 only binds and resets)
    """
    if not is_several_joint(task) and any(s.pulse is None and s.seed is not None for s in scenarios):
        raise ValueError("these scenarios are episodes of a several-joint task's environment (its standard "
                         "suite or random:N); give that task= to roll them out")
    kwargs = task_reward_settings(task_settings({**(env_kwargs or {}), **getattr(policy, "env_kwargs", {})},
                                                task))
    if kwargs.get("obs") == "normalized" and getattr(policy, "reads_physical", False):
        kwargs["obs"] = "full"  # the normalized view is a learner's device; a law reads the plant
    kwargs = with_observation(kwargs, kwargs["obs"]) if "obs" in kwargs else kwargs
    kwargs["force_penalty"] = 0.0  # J, whatever reward trained the policy
    base_env = make_env(len(scenarios), kwargs, task)
    env = base_env
    try:
        try:
            policy.bind(base_env)
        except (ValueError, TypeError, AttributeError) as error:
            raise PolicyMismatch(f"does not act on {task or 'this task'}: {error}") from None
        if hasattr(policy, "wrap_env"):
            env = policy.wrap_env(base_env)
        options: dict[str, Any] = {"pulse": [s.pulse for s in scenarios], "mu": mu}
        observation, info = env.reset(seed=reset_seed(scenarios, seed), options=options)
        steps = int(base_env.max_episode_steps) if steps is None else steps
        if steps == 0:
            return RolloutResult({}, {})
        n = len(scenarios)
        energy_ref = np.asarray(info["energy_ref"], dtype=float)
        batch = base_env.batch
        returns = np.zeros(n)
        t = np.zeros(steps + 1)
        energy = np.zeros((n, steps + 1))
        force0, stuck0 = _force_and_stuck(info, n)
        force = np.zeros((n, steps, force0.shape[1]))
        stuck_fraction = np.zeros((n, steps, stuck0.shape[1]))
        theta = np.zeros((n, steps + 1))
        stuck = np.zeros((n, steps + 1), dtype=bool)
        disp0, _ = batch.point_responses(info)
        disp = np.zeros((n, steps + 1, disp0.shape[1]))
        acc = np.zeros_like(disp)
        energy[:, 0] = info["energy"]
        state = None
        episode_start = np.ones(n, dtype=bool)
        for k in range(steps):
            with np.errstate(over="ignore", invalid="ignore"):  # a non-finite action is refused by the env
                action, state = policy.predict(observation, state, episode_start, deterministic=True)
            observation, reward, terminated, truncated, info = env.step(action)
            episode_start = np.zeros(n, dtype=bool)
            returns += reward
            if progress is not None:
                progress(1)
            if only_J:
                continue
            t[k + 1] = info["t"][0]
            energy[:, k + 1] = info["energy"]
            force[:, k], stuck_fraction[:, k] = _force_and_stuck(info, n)
            disp[:, k + 1], acc[:, k + 1] = batch.point_responses(info)
            theta[:, k + 1] = np.asarray(info["theta"]).reshape(n, -1)[:, 0]
            stuck[:, k + 1] = np.asarray(info["stuck"]).reshape(n, -1)[:, 0]
    finally:
        env.close()
    if only_J:
        return RolloutResult({"J": -returns}, {})
    trace_force = force[:, :, 0]
    force, stuck_fraction = force.reshape(n, -1), stuck_fraction.reshape(n, -1)  # (n, steps x joints)
    metrics = {
        "J": -returns,
        "t_1pct": time_to_fraction(t, energy, energy_ref),
        "final_fraction": energy[:, -1] / energy_ref,
        "peak_force": force.max(axis=1),
        "mean_force": force.mean(axis=1),
        "stuck_fraction": stuck_fraction.mean(axis=1),
        "peak_disp": np.abs(disp).max(axis=(1, 2)),
        "rms_disp": np.sqrt((disp[:, 1:] ** 2).sum(axis=2).mean(axis=1)),
        "peak_acc": np.abs(acc).max(axis=(1, 2)),
        "rms_acc": np.sqrt((acc[:, 1:] ** 2).sum(axis=2).mean(axis=1)),
    }
    traces = {}
    for i, scenario in enumerate(scenarios):
        if scenario.name in trace_names:
            held = np.append(trace_force[i], trace_force[i, -1])  # the last step's force held at its end
            traces[scenario.name] = Response(scenario.name, t, disp[i, :, 0], theta[i], held, energy[i],
                                             stuck[i])
    return RolloutResult(metrics, traces)


def drawn_J(policy: Any, n_episodes: int = 32, seed: int = 0, task: str = "jointgym/BeamChain-v0",
            **settings: Any) -> np.ndarray:
    """``J`` of ``policy`` on ``n_episodes`` episodes of the several-joint ``task`` (with
    ``settings``) that its environment draws from ``reset(seed=seed)``, (n_episodes,): the
    rollout's, with no per-step figures kept."""
    scenarios = drawn_scenarios(check.positive_int("n_episodes", n_episodes))
    return rollout(policy, scenarios, settings, seed, task=task, only_J=True).metrics["J"]
