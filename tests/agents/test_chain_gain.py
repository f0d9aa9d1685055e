"""The centralised gain law of the several-joint tasks: its start is the collocated K-law, each
environment of a batch can carry its own weights, and bad weights are refused."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest

import jointgym  # noqa: F401  (registers the ids)
from jointgym.agents.chain_gain import ChainGainPolicy, initial_weights, rate_rows
from jointgym.agents.laws import KLawPolicy
from jointgym.evaluation.rollout import drawn_J


@pytest.mark.parametrize(("task", "frames"),
                         [("jointgym/BeamChain-v0", 1), ("jointgym/BeamChainField-v0", 4)])
def test_the_start_is_the_collocated_k_law(task: str, frames: int) -> None:
    env = gym.make(task)
    start = initial_weights(rate_rows(env), frames)
    env.close()
    J = drawn_J(ChainGainPolicy(start, frames, K2=3000.0), 8, 5, task)
    expected = drawn_J(KLawPolicy(K2=3000.0), 8, 5, task)
    np.testing.assert_allclose(J, expected, rtol=1e-12)


def test_each_environment_of_a_batch_acts_with_its_own_weights() -> None:
    env = gym.make_vec("jointgym/BeamChain-v0", num_envs=2, vectorization_mode="vector_entry_point")
    start = initial_weights(rate_rows(env), 1)
    coupled = start.copy()
    coupled[0, 0] = start[1, 0]  # joint 1 asks joint 2's moment
    batch = ChainGainPolicy(np.stack([start, coupled]))
    batch.bind(env)
    pulse = {"beam": 2, "x": 0.3, "amp": 25.0, "dur": 0.01}  # the same on both: the same states
    obs, _ = env.reset(seed=3, options={"pulse": pulse})
    for _ in range(15):  # into the pulse's response
        obs, *_ = env.step(np.zeros((2, 3), dtype=np.float32))
    forces, _ = batch.predict(obs)
    for k, weights in enumerate((start, coupled)):
        alone = ChainGainPolicy(weights)
        alone.bind(env)
        np.testing.assert_array_equal(forces[k], alone.predict(obs[k:k + 1])[0][0])
    assert forces[0, 0] != forces[1, 0] and forces[0, 1] == forces[1, 1]  # only joint 1's law differs
    env.close()


def test_weights_that_do_not_fit_are_refused() -> None:
    env = gym.make("jointgym/BeamChain-v0")
    with pytest.raises(ValueError, match="do not fit 3 active joints"):
        ChainGainPolicy(np.zeros((2, 2, 16))).bind(env)
    with pytest.raises(ValueError, match="finite"):
        ChainGainPolicy(np.full((3, 2, 16), np.nan))
    env.close()
