"""The multi-agent view of the chain tasks: PettingZoo's parallel API test, the shared reward, each
agent's own joint readings."""

from __future__ import annotations

import numpy as np
import pytest
from pettingzoo.test import parallel_api_test

from jointgym.envs.multi_agent import ChainAgentsEnv
from jointgym.envs.tasks import CHAIN_TASK_IDS


@pytest.mark.parametrize("task", CHAIN_TASK_IDS)
def test_parallel_api_test_passes(task: str) -> None:
    parallel_api_test(ChainAgentsEnv(task, T=0.05), num_cycles=60)


def test_agents_read_their_own_joint_and_share_the_reward() -> None:
    env = ChainAgentsEnv("jointgym/BeamChain-v0", T=0.01)
    assert env.possible_agents == ["joint_1", "joint_2", "joint_3"]
    obs, _ = env.reset(seed=0, options={"pulse": {"beam": 2, "x": 0.3, "amp": 30.0, "dur": 0.005}})
    total = 0.0
    while env.agents:
        actions = {agent: np.array([15.0], dtype=np.float32) for agent in env.agents}
        obs, rewards, _, truncations, infos = env.step(actions)
        assert len(set(rewards.values())) == 1
        total += rewards["joint_1"]
        batch = env.env.batch
        for j, agent in enumerate(env.possible_agents):
            theta = infos[agent]["theta"][j]
            np.testing.assert_allclose(obs[agent][0] * batch.readings.scale[3 * j], theta, rtol=1e-6)
    assert all(truncations.values())
    assert total == pytest.approx(-infos["joint_1"]["J"], rel=1e-12)
    with pytest.raises(ValueError, match="obs"):
        ChainAgentsEnv(obs="full")
    with pytest.raises(ValueError, match="sensors is set by the multi-agent view"):
        ChainAgentsEnv(sensors=("theta:1",))
