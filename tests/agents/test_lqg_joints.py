"""Clipped-LQG on the chain's readings: the filter converges to the plant's state on ideal
readings, the controller comes near the true-state clipped LQR there, and bad uses are refused."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest

import jointgym  # noqa: F401
from jointgym.agents.laws import KLawPolicy
from jointgym.agents.lqg import ClippedLQGPolicy
from jointgym.agents.lqr import ClippedLQRPolicy
from jointgym.evaluation.rollout import drawn_J

#: readings without noise, delay or lag, the nominal model the plant (3 modes, mu and zeta known)
IDEAL = {"obs_noise": 0.0, "obs_delay": 0, "actuator_tau": 0.0, "model_modes": 3, "mu_range": None,
         "zeta": 0.0}
PAPER = {"beam": 1, "x": 0.25, "amp": 25.0, "dur": 0.01}


def test_filter_converges_on_ideal_readings_without_friction() -> None:
    env = gym.make("jointgym/BeamChainField-v0", **IDEAL)
    policy = ClippedLQGPolicy()
    policy.bind(env)
    obs, _ = env.reset(seed=0, options={"pulse": PAPER})
    state, start, errors = None, np.array([True]), []
    for _ in range(300):
        x = env.unwrapped.state  # the state the readings describe (no delay)
        _, state = policy.predict(obs[None], state, start)
        start = np.array([False])
        errors.append(np.abs(state["x"][0] - x).max() / np.abs(x).max())
        obs, *_ = env.step(np.zeros(3, dtype=np.float32))
    assert errors[1] > 1.0  # the pulse is unknown to the filter at first
    assert max(errors[-50:]) < 0.01


def test_lqg_on_ideal_readings_comes_near_the_true_state_lqr() -> None:
    """Between the collocated K-law and the true-state LQR: measured 1.31 x LQR's J, the K-law
    1.60 x (the filter takes the period's mean friction moment as its input, which stick-slip
    within a period makes inexact)."""
    task = "jointgym/BeamChainField-v0"
    lqg = drawn_J(ClippedLQGPolicy(), 32, seed=0, task=task, **IDEAL).mean()
    lqr = drawn_J(ClippedLQRPolicy(), 32, seed=0, task=task, **IDEAL).mean()
    k_law = drawn_J(KLawPolicy(K2=1500.0), 32, seed=0, task=task, **IDEAL).mean()
    assert lqr < lqg < 1.4 * lqr and lqg < k_law


def test_on_a_state_task_lqg_filters_the_state_and_comes_near_the_lqr() -> None:
    """On ``BeamChain-v0`` (the modal state observed) the filter's readings are the state itself,
    with no moment reading (the moments predicted by the box LCP): measured 1.09 x the true-state
    LQR's J on 16 pulses, the K-law 1.75 x."""
    task = "jointgym/BeamChain-v0"
    lqg = drawn_J(ClippedLQGPolicy(), 16, seed=3, task=task).mean()
    lqr = drawn_J(ClippedLQRPolicy(), 16, seed=3, task=task).mean()
    k_law = drawn_J(KLawPolicy(K2=3000.0), 16, seed=3, task=task).mean()
    assert lqr < lqg < 1.2 * lqr and lqg < 0.7 * k_law


def test_lqg_refuses_locked_joints_and_bad_settings() -> None:
    with pytest.raises(ValueError, match="no locked joints"):
        ClippedLQGPolicy().bind(gym.make("jointgym/BeamChainField-v0", kinds=("active", "locked", "active")))
    with pytest.raises(ValueError, match="compensate"):
        ClippedLQGPolicy(compensate="magic")


def test_every_compensation_the_spec_lists_is_accepted_and_none_ignores_the_delay() -> None:
    """``compensate=none`` acts on the estimate of the delayed period as it is: on ideal readings
    (no delay, no lag) every compensation is the same controller; with the task's delay and lag
    compensating both is best, compensating none worst (16 pulses)."""
    from jointgym.agents.specs import parse_policy

    task = "jointgym/BeamChainField-v0"
    ideal = {c: drawn_J(ClippedLQGPolicy(compensate=c), 8, seed=0, task=task, **IDEAL)
             for c in ("lag+delay", "delay", "none")}
    assert np.array_equal(ideal["none"], ideal["delay"]) and np.array_equal(ideal["none"], ideal["lag+delay"])
    real = {c: drawn_J(parse_policy(f"clipped-lqg:compensate={c}", task), 16, seed=0,
                            task=task).mean() for c in ("lag+delay", "delay", "none")}
    assert real["lag+delay"] < real["delay"] < real["none"]
