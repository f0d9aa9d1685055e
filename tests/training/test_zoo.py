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
