"""The gain law on the several-joint tasks, centralised over the joints: its start is the
collocated K-law, each environment of a batch can carry its own weights, and bad weights are
refused."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest

import jointgym  # noqa: F401  (registers the ids)
from jointgym.agents.gain import GainPolicy, initial_weights, slip_rate_rows
from jointgym.agents.laws import KLawPolicy
from jointgym.evaluation.rollout import drawn_J


def joints_gain(weights: np.ndarray, frames: int = 1, K2: float = 3000.0) -> GainPolicy:
    """The gain law of nested weights (joints, 2, m), or one set per environment."""
    return GainPolicy(weights, frames, None, {}, K2=K2)


def start_of(env, frames: int) -> np.ndarray:
    rows = slip_rate_rows(env)[0]
    return initial_weights(rows, frames).reshape(len(rows), 2, -1)


@pytest.mark.parametrize(("task", "frames"),
                         [("jointgym/BeamChain-v0", 1), ("jointgym/BeamChainField-v0", 4)])
def test_the_start_is_the_collocated_k_law(task: str, frames: int) -> None:
    env = gym.make(task)
    start = start_of(env, frames)
    env.close()
    J = drawn_J(joints_gain(start, frames), 8, 5, task)
    expected = drawn_J(KLawPolicy(K2=3000.0), 8, 5, task)
    np.testing.assert_allclose(J, expected, rtol=1e-12)


def test_each_environment_of_a_batch_acts_with_its_own_weights() -> None:
    env = gym.make_vec("jointgym/BeamChain-v0", num_envs=2, vectorization_mode="vector_entry_point")
    start = start_of(env, 1)
    coupled = start.copy()
    coupled[0, 0] = start[1, 0]  # joint 1 asks joint 2's moment
    batch = joints_gain(np.stack([start, coupled]))
    batch.bind(env)
    pulse = {"beam": 2, "x": 0.3, "amp": 25.0, "dur": 0.01}  # the same on both: the same states
    obs, _ = env.reset(seed=3, options={"pulse": pulse})
    for _ in range(15):  # into the pulse's response
        obs, *_ = env.step(np.zeros((2, 3), dtype=np.float32))
    forces, _ = batch.predict(obs)
    for k, weights in enumerate((start, coupled)):
        alone = joints_gain(weights)
        alone.bind(env)
        np.testing.assert_array_equal(forces[k], alone.predict(obs[k:k + 1])[0][0])
    assert forces[0, 0] != forces[1, 0] and forces[0, 1] == forces[1, 1]  # only joint 1's law differs
    env.close()


def test_weights_that_do_not_fit_are_refused() -> None:
    env = gym.make("jointgym/BeamChain-v0")
    with pytest.raises(ValueError, match="do not fit 3 active joints"):
        joints_gain(np.zeros((2, 2, 16))).bind(env)
    with pytest.raises(ValueError, match="finite"):
        joints_gain(np.full((3, 2, 16), np.nan))
    env.close()


def test_a_one_joint_gain_policy_is_refused_on_several_joints_and_the_other_way() -> None:
    from jointgym.agents.learned import task_policy_spec
    from jointgym.agents.specs import parse_policy

    one = parse_policy(task_policy_spec("cma-es", "jointgym/TwoBeamField-v0"), "jointgym/TwoBeamField-v0")
    with pytest.raises(ValueError, match="this environment has several joints"):
        one.bind(gym.make("jointgym/BeamChainField-v0"))
    assert one.gain is None  # left unbound
    chain = "jointgym/BeamChainField-v0"
    several = parse_policy(task_policy_spec("cma-es", chain), chain)
    with pytest.raises(ValueError, match="do not fit 1 active joints"):
        several.bind(gym.make("jointgym/TwoBeamField-v0"))
