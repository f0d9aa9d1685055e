"""The difference reward (``reward="difference"``): its return is ``-(J - J_reference)``, its
shadow is a separate run of the reference controller on the same episode, the agent's trajectory
is the one it has without the option, seeds reproduce, and bad values are one message naming the
option."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

import jointgym  # noqa: F401
from jointgym.agents.reference import reference_policy
from jointgym.envs import make_sb3_vec_env
from jointgym.envs.registration import CHAIN_ENV_IDS, ENV_IDS
from jointgym.envs.reward import J_REFERENCE, task_reward_settings
from jointgym.envs.tasks import CHAIN_TASK_IDS, TASK_IDS

#: every task, with short episodes where a whole one is not needed
ALL_TASKS = (*TASK_IDS, *CHAIN_TASK_IDS)
SHORT = {"T": 0.2}


def forces(env: gym.Env, steps: int, seed: int) -> np.ndarray:
    """Piecewise-constant random forces in the action space (hold 1-20 steps)."""
    rng = np.random.default_rng(seed)
    shape = env.action_space.shape
    out = np.empty((steps, *shape), dtype=np.float32)
    k = 0
    while k < steps:
        hold = int(rng.integers(1, 20))
        out[k: k + hold] = rng.choice([0.0, 5.0, 40.0, 500.0], size=shape)
        k += hold
    return out


def run(env: gym.Env, seed: int, actions: np.ndarray) -> tuple[float, list, dict]:
    """Return, per-step (obs, info J) and the last info of one episode under ``actions``."""
    obs, info = env.reset(seed=seed)
    total, trace = 0.0, [obs.copy()]
    for action in actions:
        obs, reward, _, truncated, info = env.step(action)
        total += reward
        trace.append((obs.copy(), info["J"]))
        if truncated:
            break
    assert truncated
    return total, trace, info


@pytest.mark.parametrize("task", ALL_TASKS)
def test_the_return_is_minus_J_less_J_reference_and_the_agent_is_unchanged(task: str) -> None:
    plain = gym.make(task, **SHORT)
    shadowed = gym.make(task, reward="difference", **SHORT)
    actions = forces(plain, plain.unwrapped.max_episode_steps, 3)
    plain_return, plain_trace, plain_info = run(plain, 5, actions)
    total, trace, info = run(shadowed, 5, actions)
    assert plain_return == pytest.approx(-plain_info["J"], rel=1e-12)
    assert total == pytest.approx(-(info["J"] - info[J_REFERENCE]), abs=1e-12)
    assert info[J_REFERENCE] > 0.0 and info["J"] == plain_info["J"]
    for (obs, J), (plain_obs, plain_J) in zip(trace[1:], plain_trace[1:], strict=True):
        np.testing.assert_array_equal(obs, plain_obs)  # bit for bit: the agent's plant is untouched
        assert J == plain_J


@pytest.mark.parametrize(("task", "reference"), [
    ("jointgym/TwoBeamSensors-v0", "k-law"), ("jointgym/TwoBeamField-v0", "clipped-lqg"),
    ("jointgym/TwoBeam-v0", "zero"), ("jointgym/BeamChainField-v0", "k-law"),
    ("jointgym/BeamChainField-v0", "clipped-lqg"),
])
def test_the_shadow_is_a_separate_run_of_the_reference(task: str, reference: str) -> None:
    """The shadow's J at every step is what the reference controller gives on its own in the same
    episodes (same pulses, friction draws and reading noise: the same seed)."""
    n, seed = 4, 9
    shadowed = gym.make_vec(task, num_envs=n, vectorization_mode="vector_entry_point", reward="difference",
                            reference=reference, **SHORT)
    alone = gym.make_vec(task, num_envs=n, vectorization_mode="vector_entry_point", **SHORT)
    policy = reference_policy(reference, alone.unwrapped.batch)
    policy.bind(alone)
    obs_alone, _ = alone.reset(seed=seed)
    shadowed.reset(seed=seed)
    state, start = None, np.ones(n, dtype=bool)
    agent = np.zeros(shadowed.action_space.shape, dtype=np.float32)
    for _ in range(alone.unwrapped.max_episode_steps):
        action, state = policy.predict(obs_alone, state, start)
        start = np.zeros(n, dtype=bool)
        obs_alone, _, _, truncated, info_alone = alone.step(action)
        _, _, _, _, info = shadowed.step(agent)
        np.testing.assert_array_equal(info[J_REFERENCE], info_alone["J"])
    assert truncated.all()


def test_vector_autoreset_and_the_sb3_adapter_keep_the_identity_over_episodes() -> None:
    task, n = "jointgym/TwoBeamField-v0", 3
    venv = gym.make_vec(task, num_envs=n, vectorization_mode="vector_entry_point", reward="difference",
                        **SHORT)
    steps = venv.unwrapped.max_episode_steps
    venv.reset(seed=1)
    returns = np.zeros(n)
    rng = np.random.default_rng(0)
    for _episode in range(2):
        for _ in range(steps):
            _, reward, _, truncated, info = venv.step(rng.uniform(0, 100, (n, 1)).astype(np.float32))
            returns += reward
        assert truncated.all()
        np.testing.assert_allclose(returns, -(info["J"] - info[J_REFERENCE]), atol=1e-12)
        _, reward, _, _, info = venv.step(np.zeros((n, 1), np.float32))  # NEXT_STEP: the resets
        assert np.all(reward == 0.0) and np.all(info[J_REFERENCE] == 0.0)
        returns[:] = 0.0
    sb3 = make_sb3_vec_env(task, n, seed=2, reward="difference", **SHORT)
    sb3.reset()
    total = np.zeros(n)
    for _ in range(steps):
        _, reward, done, infos = sb3.step(np.full((n, 1), 30.0, np.float32))
        total += reward
    assert done.all()
    J = np.array([i["J"] for i in infos])
    J_ref = np.array([i[J_REFERENCE] for i in infos])
    np.testing.assert_allclose(total, -(J - J_ref), rtol=1e-5, atol=1e-7)  # SB3's rewards are float32


def test_the_same_seed_gives_the_same_rewards() -> None:
    def rewards() -> list[float]:
        env = gym.make("jointgym/TwoBeamField-v0", reward="difference", reference="clipped-lqg", **SHORT)
        env.reset(seed=4)
        return [env.step(np.array([50.0], np.float32))[1] for _ in range(50)]

    assert rewards() == rewards()


@settings(max_examples=15, deadline=None)
@given(seed=st.integers(0, 2**31 - 1), force=st.floats(0.0, 500.0))
def test_the_identity_holds_for_any_episode_and_force(seed: int, force: float) -> None:
    env = gym.make("jointgym/TwoBeamSensors-v0", reward="difference", T=0.05)
    env.reset(seed=seed)
    total, truncated = 0.0, False
    while not truncated:
        _, reward, _, truncated, info = env.step(np.array([force], np.float32))
        total += reward
    assert total == pytest.approx(info[J_REFERENCE] - info["J"], abs=1e-12)


@pytest.mark.parametrize(("kwargs", "words"), [
    ({"reward": "diff"}, ["reward must be one of", "task, difference", "'diff'"]),
    ({"reward": "difference", "reference": "learned"}, ["reference='learned'", "not a trained policy"]),
    ({"reward": "difference", "reference": "lqr"}, ["unknown reference 'lqr'", "k-law"]),
    ({"reference": "k-law"}, ["reference is used with reward='difference' only"]),
    ({"reward": "difference", "n_modes": 2}, ["bare k-law is the task's tuned baseline", "k-law:K2=2000"]),
    ({"reward": "difference", "reference": "k-law:K2=-1"}, ["K2"]),
    ({"reward": "difference", "reference": "x" * 5000}, ["..."]),
])
def test_bad_option_values_are_one_message_naming_the_option(kwargs: dict, words: list[str]) -> None:
    with pytest.raises(ValueError) as caught:
        gym.make("jointgym/TwoBeamSensors-v0", **kwargs)
    message = str(caught.value)
    assert "\n" not in message and len(message) < 600
    for word in words:
        assert word in message


@pytest.mark.parametrize(("task", "reference", "words"), [
    ("jointgym/TwoBeam-v0", "clipped-lqr", ["bare clipped-lqr", "TwoBeam-v0's shipped tuning has none"]),
    ("jointgym/BeamChain-v0", "constant", ["bare constant", "BeamChain-v0's shipped tuning has none"]),
    ("jointgym/SDOFJoint-v0", "k-law", ["bare k-law", "none of the tasks' with a shipped tuning",
                                        "jointgym/TwoBeam-v0", "k-law:K2=2000"]),
])
def test_a_bare_reference_without_a_tuning_says_why(task: str, reference: str, words: list[str]) -> None:
    """A bare law name needs the task's tuned numbers: where the task's tuning has none for that law,
    or the settings are no task's, the one-line message says which, and what to give instead."""
    with pytest.raises(ValueError) as caught:
        gym.make(task, reward="difference", reference=reference)
    message = str(caught.value)
    assert "\n" not in message and len(message) < 600 and all(word in message for word in words), message


def test_a_reference_with_numbers_runs_off_the_registered_tasks() -> None:
    env = gym.make("jointgym/TwoBeamSensors-v0", reward="difference", reference="k-law:K2=2000", n_modes=2,
                   T=0.05)
    env.reset(seed=0)
    env.step(np.array([10.0], np.float32))
    assert task_reward_settings({"reward": "difference", "reference": "zero", "T": 1.0}) == {"T": 1.0}


@pytest.mark.parametrize("task", (*ENV_IDS, *CHAIN_ENV_IDS))
def test_gymnasiums_checker_passes_with_the_difference_reward_and_renders_the_agents_plant(task: str) -> None:
    from gymnasium.utils.env_checker import check_env

    # the SDOF joint has no tuned K-law: its reference is named
    reference = {"reference": "k-law:K2=2000"} if "SDOF" in task else {}
    env = gym.make(task, reward="difference", T=0.05, render_mode="rgb_array", **reference)
    check_env(env.unwrapped)
    plain = gym.make(task, T=0.05, render_mode="rgb_array")
    for each in (env, plain):
        each.reset(seed=3)
        each.step(each.action_space.sample() * 0 + 10.0)
    np.testing.assert_array_equal(env.render(), plain.render())  # the same frame as the task's reward
