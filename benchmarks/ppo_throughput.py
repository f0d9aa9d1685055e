"""PPO's training throughput on ``jointgym/TwoBeamField-v0`` beside the environment's own stepping
rate, measured in one run.

* **train**: ``jointgym train --algo ppo-gain`` on Field with the shipped config (1024 episodes a
  rollout, the Kalman observer features) for ``--updates`` PPO updates: environment steps per
  second of the whole run, collection (the gain law computed every control period, the readings'
  filter, the evaluator's rollout), PPO's updates and the validations together;
* **env**: the native vector environment at the same 1024 envs, stepped with a held 25 N force
  (``gymnasium.make_vec("jointgym/TwoBeamField-v0", num_envs=1024)``), the cost of the physics alone.

The two are measured in turns, ``--rounds`` times; the script prints each round's rates and ratio
and the median ratio. Target for ``train``: at least 1e5 steps/s on the 2-core machine.

Run: ``.venv/bin/python benchmarks/ppo_throughput.py [--updates 4] [--rounds 3]``.
"""

from __future__ import annotations

import argparse
import statistics
import tempfile
import time
from dataclasses import replace
from pathlib import Path

import gymnasium as gym
import numpy as np

import jointgym  # noqa: F401  (registers the ids)
from jointgym.training.ppo.gain import load_ppo_gain_config, train_ppo_gain

TASK = "jointgym/TwoBeamField-v0"
ENVS = 1024


def train_rate(updates: int) -> float:
    """Environment steps per second of a ``ppo-gain`` run of ``updates`` updates (wall time of
    the whole call, the run's set-up included)."""
    config = load_ppo_gain_config(None, TASK)
    config = replace(config, n_envs=ENVS, updates=updates, eval_every=updates)
    with tempfile.TemporaryDirectory() as folder:
        started = time.perf_counter()
        meta = train_ppo_gain(config, Path(folder) / "run", seed=0, progress_bar=False)
        return meta["timesteps"] / (time.perf_counter() - started)


def env_rate(seconds: float) -> float:
    """Steps per second of the native vector environment under a held 25 N."""
    env = gym.make_vec(TASK, num_envs=ENVS)
    env.reset(seed=0)
    action = np.full((ENVS, 1), 25.0, dtype=np.float32)
    done = 0
    started = time.perf_counter()
    while time.perf_counter() - started < seconds:
        for _ in range(50):
            env.step(action)
        done += 50 * ENVS
    rate = done / (time.perf_counter() - started)
    env.close()
    return rate


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--updates", type=int, default=4, help="PPO updates per round (4)")
    parser.add_argument("--rounds", type=int, default=3, help="rounds of both measurements (3)")
    parser.add_argument("--seconds", type=float, default=3.0, help="seconds of env stepping per round")
    args = parser.parse_args()
    ratios = []
    for k in range(args.rounds):
        train, env = train_rate(args.updates), env_rate(args.seconds)
        ratios.append(train / env)
        print(f"round {k + 1}: train {train / 1e3:.0f} k steps/s, env {env / 1e3:.0f} k steps/s, "
              f"train / env {train / env:.3f}")
    print(f"{TASK}, {ENVS} envs: train / env median {statistics.median(ratios):.3f} "
          f"(range {min(ratios):.3f}-{max(ratios):.3f}); target train >= 100 k steps/s")


if __name__ == "__main__":
    main()
