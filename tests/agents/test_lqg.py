"""Clipped-LQG: the filter, its delay and lag compensation, against the full-state oracle."""

from __future__ import annotations

import numpy as np
import pytest

from jointgym.agents.lqg import ClippedLQGPolicy
from jointgym.agents.lqr import ClippedLQRPolicy
from jointgym.agents.specs import parse_policy
from jointgym.envs.tasks import task_kwargs
from jointgym.envs.two_beam import TwoBeamVectorEnv


def _free_decay_env(**extra) -> tuple[TwoBeamVectorEnv, np.ndarray]:
    kwargs = {**task_kwargs("jointgym/TwoBeamSensors-v0"), "obs_noise": 0.0, **extra}
    env = TwoBeamVectorEnv(num_envs=4, **kwargs)
    rng = np.random.default_rng(3)
    x0 = rng.normal(0.0, 1.0, (4, env.system.size)) * env.obs_scale * 0.3
    return env, x0


def test_with_no_noise_and_the_true_start_its_forces_are_clipped_lqr_s() -> None:
    """With one solver step per period a slipping joint's moment is constant over each period, so
    the filter's zero-order-hold model is exact: until a joint first sticks (the locked joint's
    holding moment varies within a period) the estimate is the state and the forces are
    clipped-LQR's. (With the task's 10 substeps and sticking, the held-mean model is inexact at
    the high modes and the readings' correction closes the gap: the suite's J shows by how much.)"""
    env, x0 = _free_decay_env(substeps=1)
    lqg, lqr = ClippedLQGPolicy(R=1e-2), ClippedLQRPolicy(R=1e-2)
    lqg.bind(env)
    lqr.bind(env)  # an oracle here: it reads the plant's state
    assert lqr.oracle
    obs, _ = env.reset(seed=0, options={"x0": x0})
    state = lqg.initial_state(4, x0)
    slipping = np.ones(4, dtype=bool)
    compared = 0
    for _ in range(100):
        force_lqr, _ = lqr.predict(obs)
        force_lqg, state = lqg.predict(obs, state)
        np.testing.assert_allclose(force_lqg[slipping], force_lqr[slipping], rtol=1e-5, atol=1e-3)
        compared += int((slipping & (force_lqr[:, 0] > 0)).sum())
        obs, _, _, _, info = env.step(force_lqg)
        slipping &= info["stuck_fraction"] == 0.0
    assert compared >= 20  # the law acted on slipping joints


def test_from_zero_the_estimation_error_decays() -> None:
    env, x0 = _free_decay_env(obs_noise=0.01)
    lqg = ClippedLQGPolicy()
    lqg.bind(env)
    obs, _ = env.reset(seed=0, options={"x0": x0})
    state = lqg.initial_state(4)
    errors = []
    for _ in range(200):
        _, state = lqg.predict(obs, state)
        errors.append(np.linalg.norm((state["x"] - env.state) / env.obs_scale, axis=1).mean())
        obs, *_ = env.step(np.full((4, 1), 20.0, dtype=np.float32))  # a slipping, coupled joint
    # measured: 1.31 -> 0.20 in 100 ms (an e-fold in about 50 ms), then a floor set by the noise
    start, end = errors[0], np.mean(errors[150:])
    assert end < 0.25 * start, (start, end)


def test_compensation_variants_and_bad_settings() -> None:
    env = TwoBeamVectorEnv(num_envs=2, **task_kwargs("jointgym/TwoBeamField-v0"))
    for spec in ("clipped-lqg", "clipped-lqg:compensate=delay", "clipped-lqg:R=1e-3,compensate=none"):
        policy = parse_policy(spec)
        policy.bind(env)
        obs, _ = env.reset(seed=0)
        action, state = policy.predict(obs, None, np.ones(2, dtype=bool))
        assert action.shape == (2, 1) and np.all(action >= 0)
        assert set(state) == {"x", "applied", "commands", "fresh"}
    with pytest.raises(ValueError, match="compensate"):
        ClippedLQGPolicy(compensate="both")
    with pytest.raises(ValueError, match="R"):
        ClippedLQGPolicy(R=-1.0)
    with pytest.raises(ValueError, match="not obs='normalized'"):
        ClippedLQGPolicy().bind(TwoBeamVectorEnv(num_envs=1, obs="normalized"))
    with pytest.raises(ValueError, match="theta"):
        parse_policy("paper").bind(TwoBeamVectorEnv(num_envs=1, obs="sensors", sensors=("acc:1:0.25",)))


def test_delay_compensation_pays_on_a_late_exact_model() -> None:
    """Readings two periods late on the exact 3-mode model: propagating the estimate over the
    delay with the commands sent (compensate=delay) beats acting on the stale estimate (none)."""
    from jointgym.evaluation.rollout import rollout
    from jointgym.evaluation.scenarios import parse_scenario

    kwargs = {**task_kwargs("jointgym/TwoBeamSensors-v0"), "obs_delay": 2}
    scenarios = parse_scenario("random:8", seed=5)
    J = {
        c: rollout(ClippedLQGPolicy(compensate=c), scenarios, kwargs).metrics["J"].mean()
        for c in ("delay", "none")
    }
    assert J["delay"] < 0.95 * J["none"], J
