"""Action parametrisations on a task: the clipped-LQR a map builds on is the policy's (the task's
nominal ``mu``), and a reading action finds the joint's rate reading on every one-joint plant."""

from __future__ import annotations

import numpy as np
import pytest

from jointgym.agents.actions import action_map_for, theta_dot_row
from jointgym.agents.lqr import ClippedLQRPolicy
from jointgym.envs.sdof import SDOFJointVectorEnv
from jointgym.envs.task_env import make_env


def test_the_lqr_residual_at_zero_is_clipped_lqr_where_mu_range_is_not_centred_on_mu() -> None:
    """Both use the nominal ``mu`` (the middle of ``mu_range``, 0.3 here), not the plant's ``mu``
    setting (0.5), which no episode has."""
    venv = make_env(6, {"mu_range": (0.2, 0.4)})
    venv.reset(seed=3)
    venv.step(np.full((6, 1), 40.0, dtype=np.float32))  # a moving state
    x = venv.batch.core.x.copy()
    policy = ClippedLQRPolicy()
    policy.bind(venv)
    expected = np.minimum(policy.normal_force(x)[:, 0], venv.batch.N_max)
    action_map = action_map_for(venv, {"kind": "lqr-residual"})
    assert action_map.mu == pytest.approx(0.3)
    np.testing.assert_array_equal(action_map.to_newtons(np.zeros(6), x), expected)
    assert np.any(expected > 0)


def test_a_reading_action_reads_the_sdof_joints_rate() -> None:
    env = SDOFJointVectorEnv(2, obs="sensors")
    names = env.batch.readings.names
    row = theta_dot_row(env)
    assert np.flatnonzero(row).tolist() == [names.index("x_dot")]
    assert row[names.index("x_dot")] == env.batch.readings.scale[names.index("x_dot")]
    with pytest.raises(ValueError, match="needs the x_dot reading; the task reads moment"):
        theta_dot_row(SDOFJointVectorEnv(2, obs="sensors", sensors=("moment",)))
