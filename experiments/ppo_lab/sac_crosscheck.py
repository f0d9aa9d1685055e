"""SAC cross-check on jointgym's training stack (same env, action map, reward scale/shaping, validation)."""

import json
import sys
import time
from pathlib import Path

import numpy as np
import torch
from stable_baselines3 import SAC

from jointgym.agents.actions import ActionMap, VectorActionParametrization, map_params
from jointgym.agents.specs import parse_policy
from jointgym.evaluation.rollout import rollout
from jointgym.evaluation.scenarios import parse_scenario, standard_suite
from jointgym.training.ppo.config import load_config
from jointgym.training.ppo.train import build_env
from jointgym.training.records import VALIDATION_SEED, VALIDATION_SPEC

torch.set_num_threads(1)
cfg_path, out, steps = sys.argv[1], Path(sys.argv[2]), int(float(sys.argv[3]))
config = load_config(cfg_path, "jointgym/TwoBeam-v0")
venv, base = build_env(config, config.n_envs, 0)


class Pol:
    def __init__(self, model):
        self.model = model
        self.env_kwargs = {"obs": config.env_kwargs["obs"]}

    def bind(self, env):
        pass

    def wrap_env(self, env):
        return VectorActionParametrization(
            env, ActionMap(config.action["kind"], env.system, env.N_max, env.dt, **map_params(config.action))
        )

    def predict(self, obs, state=None, episode_start=None, deterministic=True):
        return self.model.predict(obs, deterministic=True)[0], None


val = parse_scenario(VALIDATION_SPEC, VALIDATION_SEED)
paper_val = rollout(parse_policy("paper"), val, config.env_kwargs).metrics["J"].mean()
model = SAC(
    "MlpPolicy",
    venv,
    seed=0,
    device="cpu",
    learning_rate=3e-4,
    buffer_size=300_000,
    batch_size=256,
    gamma=float(config.algo_kwargs.get("gamma", 0.995))
    if config.algo_kwargs.get("gamma", 0.995) < 1
    else 0.998,
    train_freq=1,
    gradient_steps=2,
    learning_starts=3000,
    policy_kwargs=dict(net_arch=[64, 64]),
    ent_coef="auto_0.01",
    target_entropy=-3.0,
)
out.mkdir(parents=True, exist_ok=True)
best = (np.inf, None)
t0 = time.time()
curve = []
chunk = min(50_000, steps)
done = 0
while done < steps:
    model.learn(chunk, reset_num_timesteps=False)
    done += chunk
    J = rollout(Pol(model), val, config.env_kwargs).metrics["J"].mean()
    curve.append((model.num_timesteps, J, time.time() - t0))
    print(curve[-1], J / paper_val, flush=True)
    if J < best[0]:
        best = (J, model.num_timesteps)
        model.save(out / "best_model.zip")
model.save(out / "model.zip")
suite = standard_suite()
paper_s = rollout(parse_policy("paper"), suite).metrics["J"].mean()
lqr_s = rollout(parse_policy("clipped-lqr"), suite).metrics["J"].mean()
final_s = rollout(Pol(model), suite).metrics["J"].mean()
bm = SAC.load(out / "best_model.zip", device="cpu")
best_s = rollout(Pol(bm), suite).metrics["J"].mean()
res = dict(
    final=final_s / paper_s,
    best=best_s / paper_s,
    best_step=best[1],
    lqr=lqr_s / paper_s,
    paper_J=paper_s,
    wall=time.time() - t0,
    curve=curve,
)
(out / "result.json").write_text(json.dumps(res, indent=1, default=float))
print(res)
