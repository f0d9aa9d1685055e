"""Per-step PPO with vector actions on ``jointgym/BeamChain-v0``: plain stable-baselines3 ``PPO``
choosing all three normal forces every control period, through the task's SB3 adapter
(``jointgym.envs.make_sb3_vec_env``), scored like the chain benchmark (its 64 pulses,
``reset(seed=2026)``) beside the chain gain that PPO learns once per episode.

Two action maps, ``a`` in ``[-1, 1]^3`` (SB3 clips its Gaussian's draw to the box):

- ``raw``: ``N_j = N_max (a_j + 1) / 2``, what an outside user's first PPO run does;
- ``residual``: ``N_j = clip(K2 r |theta_dot_j| + N_max a_j / 2, 0, N_max)`` on joint ``j``'s own
  slip rate (``K2 = 3000``, the tuned collocated K-law): PPO's zero-mean start is that K-law.

Observations and rewards go through SB3's ``VecNormalize`` (the policy scored with the frozen
statistics); the network is SB3's default 64 x 64 MLP; every ``--eval-every`` updates the policy's
mean action is scored on 32 validation pulses (``reset(seed=7)``) and the best is kept.

``--recipe one-joint`` trains instead with the recipe that learns on the one-joint tasks
(``jointgym/training/configs/per-step.yml``): ``N_j = K2 r |theta_dot_j| B^a_j`` on joint ``j``'s
own rate reading (``B = 8``, the task's tuned ``K2``), each decision held 4 periods (their rewards
summed, times 100), the last 8 readings stacked and made amplitude-free
(``jointgym.agents.memory``), 64 x 64 networks with ``log_std_init = -2``, Monte-Carlo advantages
(``gamma = GAE lambda = 1``) on whole episodes (``n_steps = 250`` decisions), batches of 4000, 10
epochs, no ``VecNormalize``; use it with ``--reward difference --n-envs 64``.

Run: ``.venv/bin/python experiments/chain_ppo_per_step.py --action residual --seeds 0,1,2
--timesteps 2e7 --out docs/results/beam-chain/BeamChain-v0/ppo-per-step-residual.json``.
"""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path

import numpy as np

TASK = "jointgym/BeamChain-v0"
K2 = 3000.0
VALIDATION_EPISODES, VALIDATION_SEED = 32, 7


def tuned_K2(task: str) -> float:
    """The task's tuned collocated K2 (``jointgym/policies/tuned/<task>.json``: 3000 on BeamChain-v0)."""
    from jointgym.agents.tuned import read_tuning

    return float(read_tuning(task)["k_law"]["K2"])


def make_wrapper(action: str, K2: float = K2):
    from gymnasium import spaces
    from stable_baselines3.common.vec_env import VecEnvWrapper

    class ForceMap(VecEnvWrapper):
        """PPO's ``a`` in [-1, 1]^3 to the normal forces (module docstring)."""

        def __init__(self, venv) -> None:
            from jointgym.agents.gain import slip_rate_rows

            super().__init__(venv, action_space=spaces.Box(-1.0, 1.0, venv.action_space.shape, np.float32))
            batch = venv.vector_env.batch
            self.N_max = float(batch.N_max)
            self.rows = slip_rate_rows(venv.vector_env)[0]
            self.gain = K2 * batch.model.params.r
            self.last = None

        def forces(self, a: np.ndarray, obs: np.ndarray) -> np.ndarray:
            a = np.clip(a, -1.0, 1.0)
            if action == "raw":
                return self.N_max * (a + 1.0) / 2.0
            return np.clip(self.gain * np.abs(obs @ self.rows.T) + self.N_max * a / 2.0, 0.0, self.N_max)

        def reset(self):
            self.last = self.venv.reset()
            return self.last

        def step_async(self, actions):
            self.venv.step_async(self.forces(actions, self.last).astype(np.float32))

        def step_wait(self):
            obs, rewards, dones, infos = self.venv.step_wait()
            self.last = obs
            return obs, rewards, dones, infos

    return ForceMap


class Scored:
    """The PPO model as a chain policy for ``drawn_J``: its mean action on the frozen
    normalisation of the observation, mapped to forces as in training."""

    def __init__(self, model, normalize, wrapper_class, action: str, K2: float = K2) -> None:
        self.model, self.normalize, self.action, self.K2 = model, normalize, action, K2
        self.wrapper_class = wrapper_class

    def bind(self, env) -> None:
        from jointgym.agents.gain import slip_rate_rows

        batch = env.unwrapped.batch if hasattr(env, "unwrapped") else env.batch
        self.N_max, self.rows = float(batch.N_max), slip_rate_rows(env)[0]
        self.gain = self.K2 * batch.model.params.r

    def predict(self, observation, state=None, episode_start=None, deterministic=True):
        obs = np.asarray(observation, dtype=np.float32)
        a, _ = self.model.predict(self.normalize.normalize_obs(obs), deterministic=True)
        a = np.clip(a, -1.0, 1.0)
        if self.action == "raw":
            return (self.N_max * (a + 1.0) / 2.0).astype(np.float32), None
        forces = self.gain * np.abs(obs @ self.rows.T) + self.N_max * a / 2.0
        return np.clip(forces, 0.0, self.N_max).astype(np.float32), None


#: the one-joint recipe's settings (module docstring)
RECIPE = {"res_base": 8.0, "repeat": 4, "frames": 8, "reward_scale": 100.0}


def recipe_forces(gain: float, rows: np.ndarray, readings: np.ndarray, a: np.ndarray,
                  N_max: float) -> np.ndarray:
    """``N_j = gain |theta_dot_j| B^a_j`` from the raw readings (E, q), clipped to ``[0, N_max]``."""
    from jointgym.dynamics import libm

    scale = libm.power(RECIPE["res_base"], np.clip(np.asarray(a, dtype=float), -1.0, 1.0))
    return np.clip(gain * np.abs(readings @ rows.T) * scale, 0.0, N_max)


def make_recipe_env(task: str, n_envs: int, seed: int, reward: str, K2: float):
    """The one-joint recipe's VecEnv on a chain task: adapter -> memory -> held residual."""
    from gymnasium import spaces
    from stable_baselines3.common.vec_env import VecEnvWrapper

    from jointgym.agents.gain import slip_rate_rows
    from jointgym.envs import make_sb3_vec_env
    from jointgym.training.ppo.memory_wrappers import VecReadingMemory

    base = make_sb3_vec_env(task, n_envs, seed=seed, reward=reward)
    batch = base.vector_env.batch
    rows, gain, N_max = slip_rate_rows(base.vector_env)[0], K2 * batch.model.params.r, float(batch.N_max)

    class HeldResidual(VecEnvWrapper):
        def __init__(self, venv) -> None:
            super().__init__(venv, action_space=spaces.Box(-1.0, 1.0, (len(rows),), np.float32))

        def reset(self):
            return self.venv.reset()

        def step_async(self, actions) -> None:
            self.actions = np.asarray(actions)

        def step_wait(self):
            total = np.zeros(self.num_envs)
            for _ in range(RECIPE["repeat"]):
                forces = recipe_forces(gain, rows, batch.current_observation(), self.actions, N_max)
                self.venv.step_async(forces.astype(np.float32))
                obs, rewards, dones, infos = self.venv.step_wait()
                total += rewards
                if dones.any():  # every episode lasts a multiple of the hold and ends together
                    break
            return obs, (RECIPE["reward_scale"] * total).astype(np.float32), dones, infos

    return HeldResidual(VecReadingMemory(base, base, RECIPE["frames"], False))


class RecipeScored:
    """A recipe-trained model as a chain policy: the memory and the hold of training."""

    def __init__(self, model, K2: float) -> None:
        self.model, self.K2 = model, K2

    def bind(self, env) -> None:
        from jointgym.agents.gain import slip_rate_rows
        from jointgym.agents.memory import ObservationMemory

        batch = env.unwrapped.batch if hasattr(env, "unwrapped") else env.batch
        self.N_max, self.rows = float(batch.N_max), slip_rate_rows(env)[0]
        self.gain = self.K2 * batch.model.params.r
        self.memory = ObservationMemory(RECIPE["frames"], batch.obs_size)
        self.age, self.held = RECIPE["repeat"], None

    def predict(self, observation, state=None, episode_start=None, deterministic=True):
        obs = np.atleast_2d(np.asarray(observation, dtype=float))
        features = self.memory.push(obs, episode_start)
        if episode_start is not None and np.any(episode_start):
            self.age = RECIPE["repeat"]
        if self.age >= RECIPE["repeat"]:
            self.held, _ = self.model.predict(features, deterministic=True)
            self.age = 0
        self.age += 1
        return recipe_forces(self.gain, self.rows, obs, self.held, self.N_max).astype(np.float32), None


def validation_callback(validate, snapshot, curve: list, best: list, eval_every: int, started: float,
                        minutes: float, label: str | None = None):
    """SB3's callback of a seed: every ``eval_every`` rollouts ``validate()`` appends
    ``(steps, J)`` to ``curve`` and keeps ``[J, snapshot()]`` in ``best`` when ``J`` is the lowest
    yet (printed with ``label``); training stops ``minutes`` after ``started``."""
    from stable_baselines3.common.callbacks import BaseCallback

    class Validation(BaseCallback):
        def __init__(self) -> None:
            super().__init__()
            self.rollouts = 0

        def _on_step(self) -> bool:
            return time.perf_counter() - started < 60 * minutes

        def _on_rollout_start(self) -> None:
            done = self.rollouts
            self.rollouts += 1
            if done % eval_every == 0:
                J = validate()
                curve.append((self.num_timesteps, J))
                if label is not None:
                    print(f"{label}: {self.num_timesteps:>9d} decisions  validation J {J:.4f}  "
                          f"{time.perf_counter() - started:.0f} s", flush=True)
                if J < best[0]:
                    best[:] = [J, snapshot()]

    return Validation()


def train_recipe_seed(seed: int, timesteps: int, n_envs: int, eval_every: int, task: str, reward: str,
                      minutes: float) -> dict:
    """One seed of the one-joint recipe (module docstring); ``timesteps`` counts decisions."""
    import torch
    from stable_baselines3 import PPO

    from jointgym.evaluation.placements import EPISODES
    from jointgym.evaluation.rollout import drawn_J
    from jointgym.evaluation.scenarios import STANDARD_SEED

    torch.set_num_threads(1)
    K2_task = tuned_K2(task)
    venv = make_recipe_env(task, n_envs, seed, reward, K2_task)
    model = PPO("MlpPolicy", venv, n_steps=250, batch_size=4000, n_epochs=10, learning_rate=3e-4, gamma=1.0,
                gae_lambda=1.0, ent_coef=0.0, clip_range=0.2, seed=seed, device="cpu", verbose=0,
                policy_kwargs={"net_arch": {"pi": [64, 64], "vf": [64, 64]}, "log_std_init": -2.0})
    curve, best = [], [np.inf, None]

    def validate() -> float:
        return float(drawn_J(RecipeScored(model, K2_task), VALIDATION_EPISODES, VALIDATION_SEED, task).mean())

    def snapshot() -> dict:
        return {key: value.clone() for key, value in model.policy.state_dict().items()}

    started = time.perf_counter()
    model.learn(timesteps, callback=validation_callback(validate, snapshot, curve, best, eval_every, started,
                                                        minutes, f"seed {seed}"))
    J = validate()
    curve.append((model.num_timesteps, J))
    if J < best[0]:
        best[:] = [J, snapshot()]
    model.policy.load_state_dict(best[1])
    suite = drawn_J(RecipeScored(model, K2_task), EPISODES, STANDARD_SEED, task)
    return {"seed": seed, "validation_J": best[0], "suite_J": float(suite.mean()), "curve": curve,
            "timesteps": int(model.num_timesteps), "wall_time_s": time.perf_counter() - started}


def train_seed(seed: int, action: str, timesteps: int, n_envs: int, n_steps: int, eval_every: int,
               task: str = TASK, reward: str = "task", minutes: float = float("inf"),
               recipe: str = "plain") -> dict:
    if recipe == "one-joint":
        return train_recipe_seed(seed, timesteps, n_envs, eval_every, task, reward, minutes)
    import torch
    from stable_baselines3 import PPO
    from stable_baselines3.common.vec_env import VecNormalize

    from jointgym.envs import make_sb3_vec_env
    from jointgym.evaluation.placements import EPISODES
    from jointgym.evaluation.rollout import drawn_J
    from jointgym.evaluation.scenarios import STANDARD_SEED

    torch.set_num_threads(1)
    K2_task = tuned_K2(task)
    wrapper = make_wrapper(action, K2_task)
    venv = VecNormalize(wrapper(make_sb3_vec_env(task, n_envs, seed=seed, reward=reward)), gamma=0.99)
    model = PPO("MlpPolicy", venv, n_steps=n_steps, batch_size=n_envs * n_steps // 8, n_epochs=5,
                learning_rate=3e-4, gamma=0.99, seed=seed, device="cpu", verbose=0,
                policy_kwargs={"log_std_init": -1.0})
    curve, best = [], [np.inf, None]

    def snapshot() -> tuple:
        """The policy's weights and the normalisation's statistics, as they are now."""
        state = {key: value.clone() for key, value in model.policy.state_dict().items()}
        return state, venv.obs_rms.mean.copy(), venv.obs_rms.var.copy()

    def validate() -> float:
        venv.training = False
        scored = Scored(model, venv, wrapper, action, K2_task)
        J = float(drawn_J(scored, VALIDATION_EPISODES, VALIDATION_SEED, task).mean())
        venv.training = True
        return J

    started = time.perf_counter()
    model.learn(timesteps, callback=validation_callback(validate, snapshot, curve, best, eval_every, started,
                                                        minutes))
    J = validate()
    curve.append((model.num_timesteps, J))
    if J < best[0]:
        best[:] = [J, snapshot()]
    weights, mean, var = best[1]
    model.policy.load_state_dict(weights)
    venv.obs_rms.mean, venv.obs_rms.var = mean, var
    venv.training = False
    suite = drawn_J(Scored(model, venv, wrapper, action, K2_task), EPISODES, STANDARD_SEED, task)
    return {"seed": seed, "validation_J": best[0], "suite_J": float(suite.mean()), "curve": curve,
            "timesteps": int(model.num_timesteps), "wall_time_s": time.perf_counter() - started}


def main(argv: list[str] | None = None) -> int:
    from concurrent.futures import ProcessPoolExecutor

    from jointgym.evaluation.seeds import iqm, iqm_interval

    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--action", choices=("raw", "residual"), default="residual")
    parser.add_argument("--recipe", choices=("plain", "one-joint"), default="plain",
                        help="plain SB3 PPO, or the one-joint tasks' per-step recipe (module docstring)")
    parser.add_argument("--task", default=TASK, help="a chain task (default %(default)s)")
    parser.add_argument("--reward", choices=("task", "difference"), default="task",
                        help="the task's reward, or its difference to the tuned K-law's shadow plant")
    parser.add_argument("--minutes", type=float, default=float("inf"), help="stop each seed after this long")
    parser.add_argument("--timesteps", type=float, default=2e7)
    parser.add_argument("--n-envs", type=int, default=1024)
    parser.add_argument("--n-steps", type=int, default=64)
    parser.add_argument("--eval-every", type=int, default=20)
    parser.add_argument("--seeds", default="0,1,2")
    parser.add_argument("--jobs", type=int, default=1)
    parser.add_argument("--out", type=Path, required=True)
    args = parser.parse_args(argv)
    seeds = [int(s) for s in args.seeds.split(",")]
    with ProcessPoolExecutor(max_workers=args.jobs) as pool:
        settings = (args.action, int(args.timesteps), args.n_envs, args.n_steps, args.eval_every, args.task,
                    args.reward, args.minutes, args.recipe)
        runs = list(pool.map(train_seed, seeds, *([value] * len(seeds) for value in settings)))
    suite = np.array([[run["suite_J"]] for run in runs])
    low, high = iqm_interval(suite)
    result = {"task": args.task, "reward": args.reward, "action": args.action, "recipe": args.recipe,
              "timesteps": int(args.timesteps), "n_envs": args.n_envs, "n_steps": args.n_steps,
              "seeds": seeds, "suite_J_iqm": iqm(suite),
              "suite_J_iqm_ci95": [low, high], "suite_J_worst_seed": float(suite.max()), "runs": runs}
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_text(json.dumps(result, indent=1) + "\n")
    for run in runs:
        print(f"seed {run['seed']}: validation J {run['validation_J']:.4f}, suite J {run['suite_J']:.4f}, "
              f"{run['wall_time_s']:.0f} s")
    print(f"suite J: IQM {result['suite_J_iqm']:.4f} [{low:.4f}, {high:.4f}], worst seed "
          f"{result['suite_J_worst_seed']:.4f} -> {args.out}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
