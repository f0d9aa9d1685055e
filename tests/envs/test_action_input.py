"""Actions that are not real numbers (complex, strings, dates, objects) are refused by every
environment with one message, before anything changes; integers and bools are numbers."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest

import jointgym  # noqa: F401
from jointgym.envs.tasks import CHAIN_TASK_IDS

TASKS = ("jointgym/TwoBeam-v0", "jointgym/SDOFJoint-v0", *CHAIN_TASK_IDS)
BAD = [np.complex128(1 + 2j), "5", np.datetime64("2020-01-01"), object()]


@pytest.mark.parametrize("task", TASKS)
@pytest.mark.parametrize("value", BAD, ids=["complex", "string", "datetime64", "object"])
def test_an_action_that_is_not_real_numbers_is_refused_and_changes_nothing(task: str, value) -> None:
    env = gym.make(task)
    env.reset(seed=0)
    before = env.unwrapped.state.copy()
    shape = env.action_space.shape
    with pytest.raises(ValueError, match="action must hold real numbers"):
        env.step(np.full(shape, value))
    np.testing.assert_array_equal(env.unwrapped.state, before)
    vec = gym.make_vec(task, num_envs=2, vectorization_mode="vector_entry_point")
    vec.reset(seed=0)
    with pytest.raises(ValueError, match="action must hold real numbers"):
        vec.step(np.full((2, *shape), value))


@pytest.mark.parametrize("task", TASKS)
def test_integer_and_bool_actions_are_forces(task: str) -> None:
    env = gym.make(task)
    env.reset(seed=0)
    shape = env.action_space.shape
    env.step(np.full(shape, 3, dtype=np.int64))
    env.step(np.ones(shape, dtype=bool))


@pytest.mark.parametrize("task", ("jointgym/TwoBeam-v0", *CHAIN_TASK_IDS))
def test_a_pulse_range_of_zero_newtons_is_refused_when_the_env_is_made(task: str) -> None:
    with pytest.raises(ValueError, match=r"amp_range must not be \(0, 0\)"):
        gym.make(task, amp_range=(0.0, 0.0))


def test_the_chain_caps_a_reset_mu_as_its_parameters_do() -> None:
    env = gym.make("jointgym/BeamChain-v0")
    with pytest.raises(ValueError, match=r"options\['mu'\] must be a number in \[0, 10\]"):
        env.reset(seed=0, options={"mu": 1e308})
    env.reset(seed=0, options={"mu": 10.0})
