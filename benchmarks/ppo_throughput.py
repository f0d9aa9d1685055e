"""PPO's training throughput on ``jointgym/TwoBeamField-v0`` beside the environment's own stepping
rate, measured in one run.

* **train**: ``jointgym train --algo ppo-gain`` on Field with the shipped config (1024 episodes a
  rollout, the Kalman observer features) for ``--updates`` PPO updates: environment steps per
  second of the whole run, collection (the gain law computed every control period, the readings'
  filter, the evaluator's rollout), PPO's updates and the validations together;
* **env**: the native vector environment at the same 1024 envs, stepped with a held 25 N force
  (``gymnasium.make_vec("jointgym/TwoBeamField-v0", num_envs=1024)``), the cost of the physics alone.

* **per-step**: ``jointgym train`` with the shipped per-step config
  (``jointgym/training/configs/per-step.yml``: the difference reward's shadow plant, the readings'
  memory, the asymmetric critic, one decision every 4 periods) on ``TwoBeamSensors-v0`` at 1024
  envs for ``--per-step-updates`` PPO updates: environment steps (control periods) per second of
  the whole run, collection and updates together.

The three are measured in turns, ``--rounds`` times; the script prints each round's rates and ratio
and the median ratio. Targets: ``train`` at least 1e5 steps/s and ``per-step`` at least 5e4
steps/s on the 2-core machine.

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
PER_STEP_TASK = "jointgym/TwoBeamSensors-v0"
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


def per_step_rate(updates: int) -> float:
    """Environment steps (control periods) per second of a per-step PPO run of ``updates`` updates
    on Sensors with the shipped per-step config at 1024 envs (wall time of the whole call)."""
    from jointgym.training.ppo.config import SHIPPED_PER_STEP_CONFIG, load_config
    from jointgym.training.ppo.train import train

    config = load_config(SHIPPED_PER_STEP_CONFIG, PER_STEP_TASK)
    n_steps = int(config.algo_kwargs["n_steps"])
    decisions = updates * ENVS * n_steps
    config = replace(config, n_envs=ENVS, n_timesteps=decisions,
                     algo_kwargs={**config.algo_kwargs, "batch_size": ENVS * n_steps // 8})
    with tempfile.TemporaryDirectory() as folder:
        started = time.perf_counter()
        meta = train(config, Path(folder) / "run", seed=0, eval_freq=10 * decisions, progress_bar=False)
        wall = time.perf_counter() - started
    return meta["timesteps"] * int(config.action.get("repeat", 1)) / wall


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
    parser.add_argument("--per-step-updates", type=int, default=2, help="per-step PPO updates per round (2)")
    args = parser.parse_args()
    ratios, per_step_ratios, per_step = [], [], []
    for k in range(args.rounds):
        train, env = train_rate(args.updates), env_rate(args.seconds)
        step = per_step_rate(args.per_step_updates)
        ratios.append(train / env)
        per_step_ratios.append(step / env)
        per_step.append(step)
        print(f"round {k + 1}: train {train / 1e3:.0f} k steps/s, env {env / 1e3:.0f} k steps/s, "
              f"train / env {train / env:.3f}, per-step {step / 1e3:.0f} k steps/s")
    print(f"{TASK}, {ENVS} envs: train / env median {statistics.median(ratios):.3f} "
          f"(range {min(ratios):.3f}-{max(ratios):.3f}); target train >= 100 k steps/s")
    print(f"per-step PPO, {PER_STEP_TASK}, {ENVS} envs: median {statistics.median(per_step):,.0f} steps/s "
          f"(range {min(per_step):,.0f}-{max(per_step):,.0f}; per-step / env median "
          f"{statistics.median(per_step_ratios):.3f}); target >= 50,000 steps/s")


if __name__ == "__main__":
    main()
