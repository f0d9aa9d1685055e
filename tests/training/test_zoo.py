"""rl-baselines3-zoo trains and evaluates the shipped configs as they are."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import gymnasium as gym
import numpy as np
import pytest
import yaml

from jointgym.training.ppo.config import SHIPPED_CONFIG, load_config

pytest.importorskip("rl_zoo3")
CONFIGS = sorted([SHIPPED_CONFIG, *SHIPPED_CONFIG.parent.glob("variants/*.yml")])


def zoo_train(config: Path, env_id: str, out: Path, *extra: str) -> subprocess.CompletedProcess:
    command = [sys.executable, "-m", "rl_zoo3.train", "--algo", "ppo", "--env", env_id, "--gym-packages",
               "jointgym", "--conf-file", str(config), "-f", str(out), "--seed", "0", "--eval-episodes", "1",
               "--n-eval-envs", "1", "--no-optim-plots", *extra]
    environment = {**os.environ, "OMP_NUM_THREADS": "1", "MPLBACKEND": "Agg"}
    return subprocess.run(command, capture_output=True, text=True, timeout=600, env=environment)


@pytest.mark.parametrize("path", CONFIGS, ids=lambda p: p.stem)
def test_a_config_needs_no_env_kwargs_for_its_observation(path) -> None:
    """The zoo builds its evaluation env from the id alone: the id's defaults must already give
    the observation the config trains on."""
    (env_id,) = yaml.safe_load(path.read_text())
    config = load_config(path, env_id)
    obs = config.env_kwargs.get("obs", "full")
    assert gym.make(env_id).unwrapped.obs_mode == obs


def test_the_zoo_trains_the_shipped_config_with_evaluation_on(tmp_path) -> None:
    (env_id,) = yaml.safe_load(SHIPPED_CONFIG.read_text())
    result = zoo_train(SHIPPED_CONFIG, env_id, tmp_path, "-n", "4096", "--eval-freq", "2048")
    assert result.returncode == 0, result.stderr[-2000:]
    assert "Eval num_timesteps=2048" in result.stdout and "Eval num_timesteps=4096" in result.stdout
    (run,) = (tmp_path / "ppo").iterdir()
    evaluations = np.load(run / "evaluations.npz")
    assert evaluations["results"].shape == (2, 1) and np.all(evaluations["results"] < 0)


def test_the_zoo_trains_the_energy_scaled_variant(tmp_path) -> None:
    """The custom critic by its module path and 0.3 s training episodes, evaluated on full ones
    (sizes cut down with --hyperparams: 64 x 300 steps per rollout is minutes in the zoo's
    one-env-at-a-time vector env)."""
    path = SHIPPED_CONFIG.parent / "variants" / "residual16-mc.yml"
    (env_id,) = yaml.safe_load(path.read_text())
    result = zoo_train(path, env_id, tmp_path, "-n", "1200", "--eval-freq", "1200", "--hyperparams",
                       "n_envs:4", "n_steps:300", "batch_size:600")
    assert result.returncode == 0, result.stderr[-2000:]
    assert "Eval num_timesteps=1200" in result.stdout


def test_what_the_zoo_prints_is_the_task_reward_and_only_training_is_scaled() -> None:
    """rl-zoo3's ``enjoy`` wraps its env in the config's ``env_wrapper`` and nothing else: an
    episode's rewards there sum to ``-J``. The reward scale is the ``vec_env_wrapper``, which the
    zoo applies to its training envs only."""
    from rl_zoo3.utils import get_wrapper_class
    from stable_baselines3.common.vec_env import DummyVecEnv

    path = SHIPPED_CONFIG.parent / "realistic.yml"
    hyperparams = yaml.safe_load(path.read_text())["jointgym/TwoBeamSensors-v0"]
    env = get_wrapper_class(hyperparams)(gym.make("jointgym/TwoBeamSensors-v0", disturbance="paper"))
    env.reset(seed=0)
    total, done = 0.0, False
    while not done:
        _, reward, terminated, truncated, info = env.step(np.zeros(1, dtype=np.float32))
        total, done = total + reward, terminated or truncated
    assert total == pytest.approx(-info["J"], rel=1e-9)
    make = get_wrapper_class(hyperparams)
    training = get_wrapper_class(hyperparams, "vec_env_wrapper")(
        DummyVecEnv([lambda: make(gym.make("jointgym/TwoBeamSensors-v0", disturbance="paper"))]))
    training.seed(0)  # the next reset is the env's reset(seed=0)
    training.reset()
    _, scaled, _, _ = training.step(np.zeros((1, 1), dtype=np.float32))
    env.reset(seed=0)
    _, plain, *_ = env.step(np.zeros(1, dtype=np.float32))
    assert scaled[0] == pytest.approx(100 * plain, rel=1e-6)


def test_a_reward_scale_in_the_env_wrapper_is_refused_with_where_it_goes() -> None:
    from jointgym.training.entries import ConfigError
    from jointgym.training.ppo.action_wrappers import ActionParametrization
    from jointgym.training.ppo.config import WRAPPER_NAME, parse_config

    with pytest.raises(ValueError, match=r"vec_env_wrapper jointgym\.training\.ppo\.action_wrappers\.VecRew"):
        ActionParametrization(gym.make("jointgym/TwoBeam-v0"), kind="residual", reward_scale=100)
    entry = {"env_wrapper": [{WRAPPER_NAME: {"kind": "residual", "reward_scale": 100}}]}
    with pytest.raises(ConfigError, match="'env_wrapper.reward_scale' is a training detail"):
        parse_config({"jointgym/TwoBeam-v0": entry})
    with pytest.raises(ConfigError, match="'vec_env_wrapper.scale' must be > 0"):
        parse_config({"jointgym/TwoBeam-v0": {"vec_env_wrapper": [
            {"jointgym.training.ppo.action_wrappers.VecRewardScale": {"scale": -1}}]}})


def test_the_search_config_runs_the_zoo_optimiser(tmp_path) -> None:
    """``zoo-search.yml`` under rl-zoo3's ``-optimize`` (one trial of a cut budget here; the full
    10-trial search is timed in docs/commands.md)."""
    path = SHIPPED_CONFIG.parent / "zoo-search.yml"
    (env_id,) = yaml.safe_load(path.read_text())
    result = zoo_train(path, env_id, tmp_path, "-optimize", "--n-trials", "1", "--n-jobs", "1", "-n", "2048",
                       "--sampler", "random", "--pruner", "none", "--n-evaluations", "1")
    assert result.returncode == 0, result.stderr[-2000:]
    assert "Number of finished trials:  1" in result.stdout or "Number of finished trials: 1" in result.stdout


def test_the_zoo_trains_with_the_difference_reward_from_its_config(tmp_path) -> None:
    """``env_kwargs: {reward: difference}`` in a zoo config reaches the training envs; the zoo's
    evaluation env is built from the id alone and scores the task's reward, ``-J``."""
    (env_id, entry), = yaml.safe_load(SHIPPED_CONFIG.read_text()).items()
    entry = {**entry, "env_kwargs": {**(entry.get("env_kwargs") or {}), "reward": "difference"}}
    config = tmp_path / "difference.yml"
    config.write_text(yaml.safe_dump({env_id: entry}))
    result = zoo_train(config, env_id, tmp_path, "-n", "2048", "--eval-freq", "2048")
    assert result.returncode == 0, result.stderr[-2000:]
    (run,) = (tmp_path / "ppo").iterdir()
    saved = next(run.rglob("config.yml")).read_text()  # the hyperparameters the zoo ran with
    assert "difference" in saved
    evaluations = np.load(run / "evaluations.npz")
    assert np.all(evaluations["results"] < 0)  # -J: the difference reward never reaches the evaluation
    env = gym.make(env_id, **entry["env_kwargs"])
    env.reset(seed=0)
    assert "J_reference" in env.step(env.action_space.sample())[-1]


def test_the_docs_zoo_commands_name_a_config_entry_of_their_env() -> None:
    """Each ``rl_zoo3.train`` command of the README and the commands page names a config file
    of the repository and an env id that file has an entry for (the zoo's lookup)."""
    import re
    import shlex

    root = Path(__file__).resolve().parents[2]
    commands = []
    for page in (root / "README.md", root / "docs" / "commands.md"):
        text = page.read_text().replace("\\\n", " ")
        commands += re.findall(r"python -m rl_zoo3\.train[^`\n]*", text)
    assert len(commands) >= 3
    for command in commands:
        words = shlex.split(command)
        env_id, config = words[words.index("--env") + 1], root / words[words.index("--conf-file") + 1]
        assert config.is_file(), command
        assert env_id in yaml.safe_load(config.read_text()), command
