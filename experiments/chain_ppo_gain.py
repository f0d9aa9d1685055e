"""PPO on the centralised gain law of the several-joint tasks, five seeds: stable-baselines3's ``PPO``
deciding, once per episode, every joint's gain ``[w_j, u_j] = x0 + a`` of
:mod:`jointgym.agents.chain_gain` (vector actions), as ``jointgym train --algo ppo-gain`` does for one
joint (:mod:`jointgym.training.ppo.gain`: its actor starting at exactly the collocated K-law, its
leave-one-out advantages over pairs of episodes sharing pulse and friction).

Each update plays ``--n-envs`` episodes of the task in one native vector env, the force recomputed
every control period by the gain law; every ``--eval-every`` updates the policy's mean gain is
scored on 32 validation pulses (``reset(seed=7)``) and the best is kept; that gain is scored on the
chain benchmark's 64 pulses (``reset(seed=2026)``).

Run: ``.venv/bin/python experiments/chain_ppo_gain.py --task jointgym/BeamChain-v0 [--frames 1]
[--updates 150] [--seeds 0,1,2,3,4] [--jobs 2] --out docs/results/beam-chain/<task>/ppo-gain.json``.
"""

from __future__ import annotations

import argparse
import time
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path
from types import SimpleNamespace

import numpy as np

VALIDATION_EPISODES, VALIDATION_SEED = 32, 7
ACTION_BOUND = 10.0


def train_seed(task: str, seed: int, frames: int, K2: float, n_envs: int, group: int, updates: int,
               learning_rate: float, learn_std: bool, eval_every: int) -> dict:
    import gymnasium as gym
    import torch
    from gymnasium import spaces
    from stable_baselines3.common.callbacks import BaseCallback
    from stable_baselines3.common.vec_env import VecEnv

    import jointgym  # noqa: F401  (registers the ids)
    from jointgym.agents.chain_gain import ChainGainPolicy, initial_weights, rate_rows
    from jointgym.evaluation.chain import chain_scores, draw_episodes
    from jointgym.evaluation.chain_benchmark import EPISODES
    from jointgym.evaluation.scenarios import STANDARD_SEED
    from jointgym.training.ppo.gain import build_model, mean_action

    torch.set_num_threads(1)
    env = gym.make(task)
    start = initial_weights(rate_rows(env), frames)
    env.close()
    shape, x0 = start.shape, start.ravel()

    class ChainGainEpisodes(VecEnv):
        """Each step one whole episode per env under the gain ``x0 + action``; reward ``-J``."""

        def __init__(self) -> None:
            self.rng = np.random.default_rng(seed)
            self.render_mode = None
            super().__init__(n_envs, spaces.Box(-1.0, 1.0, (1,), np.float32),
                             spaces.Box(-ACTION_BOUND, ACTION_BOUND, (len(x0),), np.float32))
            self._actions = np.zeros((n_envs, len(x0)))

        def reset(self) -> np.ndarray:
            return np.zeros((n_envs, 1), dtype=np.float32)

        def step_async(self, actions: np.ndarray) -> None:
            self._actions = np.asarray(actions, dtype=float)

        def step_wait(self):
            rng = self.rng
            drawn = draw_episodes(task, n_envs // group, rng)  # each pair of envs shares one
            options = {"pulse": [pulse for pulse in drawn["pulse"] for _ in range(group)]}
            if "mu" in drawn:
                options["mu"] = np.repeat(drawn["mu"], group, axis=0)
            policy = ChainGainPolicy((x0 + self._actions).reshape(n_envs, *shape), frames, K2)
            J = chain_scores(policy, n_envs, int(rng.integers(2**31)), task, options=options)
            if not np.all(np.isfinite(J)):
                raise ValueError("an episode's J is not finite")
            done = self.reset()
            infos = [{"terminal_observation": done[i]} for i in range(n_envs)]
            return done, (-J).astype(np.float32), np.ones(n_envs, dtype=bool), infos

        def close(self) -> None:
            pass

        def get_attr(self, attr_name, indices=None):
            return [getattr(self, attr_name)] * len(self._get_indices(indices))

        def set_attr(self, attr_name, value, indices=None):
            setattr(self, attr_name, value)

        def env_method(self, method_name, *args, indices=None, **kwargs):
            raise AttributeError(method_name)

        def env_is_wrapped(self, wrapper_class, indices=None):
            return [False] * len(self._get_indices(indices))

    def validate(gain: np.ndarray) -> float:
        return float(chain_scores(ChainGainPolicy(gain.reshape(shape), frames, K2), VALIDATION_EPISODES,
                                  VALIDATION_SEED, task).mean())

    settings = SimpleNamespace(batch_size=n_envs, n_epochs=5, learning_rate=learning_rate, clip_range=0.2,
                               target_kl=None, group=group, log_std_init=-1.6, learn_std=learn_std)
    model = build_model(settings, ChainGainEpisodes(), seed)
    started = time.perf_counter()
    best = [validate(x0), x0.copy()]
    curve = [(0, best[0])]

    class Validation(BaseCallback):
        def __init__(self) -> None:
            super().__init__()
            self.rollouts = 0

        def _on_step(self) -> bool:
            return True

        def _on_rollout_start(self) -> None:
            self.rollouts += 1
            done = self.rollouts - 1  # updates finished before this rollout
            if done and (done % eval_every == 0):
                gain = x0 + mean_action(model)
                J = validate(gain)
                curve.append((done, J))
                if J < best[0]:
                    best[:] = [J, gain]

    model.learn(total_timesteps=updates * n_envs + n_envs, callback=Validation())
    gain = best[1].reshape(shape)
    suite = chain_scores(ChainGainPolicy(gain, frames, K2), EPISODES, STANDARD_SEED, task)
    return {"seed": seed, "validation_J": best[0], "curve": curve, "suite_J": float(suite.mean()),
            "weights": gain.tolist(), "wall_time_s": time.perf_counter() - started}


def main(argv: list[str] | None = None) -> int:
    from chain_seeds import write_summary

    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--task", default="jointgym/BeamChain-v0")
    parser.add_argument("--frames", type=int, default=1)
    parser.add_argument("--K2", type=float, default=3000.0, help="the start's K2 (the tuned K-law's)")
    parser.add_argument("--n-envs", type=int, default=512)
    parser.add_argument("--group", type=int, default=2)
    parser.add_argument("--updates", type=int, default=150)
    parser.add_argument("--learning-rate", type=float, default=0.01)
    parser.add_argument("--learn-std", action="store_true")
    parser.add_argument("--eval-every", type=int, default=5)
    parser.add_argument("--seeds", default="0,1,2,3,4")
    parser.add_argument("--jobs", type=int, default=2)
    parser.add_argument("--out", type=Path, required=True)
    args = parser.parse_args(argv)
    seeds = [int(s) for s in args.seeds.split(",")]
    settings = (args.frames, args.K2, args.n_envs, args.group, args.updates, args.learning_rate,
                args.learn_std, args.eval_every)
    with ProcessPoolExecutor(max_workers=args.jobs) as pool:
        runs = list(pool.map(train_seed, [args.task] * len(seeds), seeds,
                             *([value] * len(seeds) for value in settings)))
    settings_of = {key: value for key, value in vars(args).items() if key not in ("out", "jobs")}
    write_summary(runs, settings_of, args.out)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
