"""CMA-ES on the centralised gain law of the several-joint tasks (:mod:`jointgym.agents.chain_gain`),
five seeds, scored like the chain benchmark (:mod:`jointgym.evaluation.chain_benchmark`).

Each seed starts at the collocated K-law (``K2`` the benchmark's tuned value for all three joints
active) and searches every joint's ``w_j, u_j`` on the stacked observations of the whole
structure with the ``cmaes`` library: each generation scores ``--population`` candidates on the same
``--episodes`` fresh pulses (``reset(seed)`` drawn from the run's generator: common random numbers),
validates the search mean every ``--eval-every`` generations on 32 pulses (``reset(seed=7)``,
neither the tuning nor the benchmark's pulses) and keeps the best validated mean. That policy is
then scored on the benchmark's 64 pulses (``reset(seed=2026)``), beside the benchmark's rows.

Run: ``.venv/bin/python experiments/chain_cma_es.py --task jointgym/BeamChain-v0 [--frames 1]
[--generations 60] [--seeds 0,1,2,3,4] [--jobs 2] --out docs/results/beam-chain/<task>/cma-es.json``.
"""

from __future__ import annotations

import argparse
import time
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

import numpy as np

VALIDATION_EPISODES, VALIDATION_SEED = 32, 7


def train_seed(task: str, seed: int, frames: int, K2: float, population: int, episodes: int,
               generations: int, eval_every: int, sigma: float) -> dict:
    from cmaes import CMA

    from jointgym.agents.chain_gain import ChainGainPolicy, initial_weights
    from jointgym.evaluation.chain import chain_scores, draw_episodes
    from jointgym.evaluation.chain_benchmark import EPISODES
    from jointgym.evaluation.scenarios import STANDARD_SEED

    start = initial_weights(_rows(task), frames)
    shape, x0 = start.shape, start.ravel()

    def J(weights: np.ndarray, n: int, reset_seed: int) -> float:
        return float(chain_scores(ChainGainPolicy(weights.reshape(shape), frames, K2), n, reset_seed,
                                  task).mean())

    def costs(candidates: list[np.ndarray], rng: np.random.Generator) -> list[float]:
        """Each candidate's mean J on the same ``episodes`` pulses (and friction coefficients)."""
        drawn = draw_episodes(task, episodes, rng)
        options = {"pulse": drawn["pulse"] * len(candidates)}
        if "mu" in drawn:
            options["mu"] = np.tile(drawn["mu"], (len(candidates), 1))
        weights = np.repeat(np.array([c.reshape(shape) for c in candidates]), episodes, axis=0)
        J = chain_scores(ChainGainPolicy(weights, frames, K2), len(weights), int(rng.integers(2**31)), task,
                         options=options)
        return list(J.reshape(len(candidates), episodes).mean(axis=1))

    rng = np.random.default_rng(seed)
    search = CMA(mean=x0, sigma=sigma, population_size=population, seed=seed)
    started = time.perf_counter()
    best = (J(x0, VALIDATION_EPISODES, VALIDATION_SEED), x0.copy())
    curve = [(0, best[0])]
    for generation in range(1, generations + 1):
        candidates = [search.ask() for _ in range(search.population_size)]
        search.tell(list(zip(candidates, costs(candidates, rng), strict=True)))
        if generation % eval_every == 0 or generation == generations:
            validation = J(search.mean, VALIDATION_EPISODES, VALIDATION_SEED)
            curve.append((generation, validation))
            if validation < best[0]:
                best = (validation, search.mean.copy())
    weights = best[1].reshape(shape)
    suite = chain_scores(ChainGainPolicy(weights, frames, K2), EPISODES, STANDARD_SEED, task)
    return {"seed": seed, "validation_J": best[0], "curve": curve, "suite_J": float(suite.mean()),
            "suite_J_per_episode": [float(v) for v in suite], "weights": weights.tolist(),
            "wall_time_s": time.perf_counter() - started}


def _rows(task: str) -> np.ndarray:
    import gymnasium as gym

    import jointgym  # noqa: F401
    from jointgym.agents.chain_gain import rate_rows

    env = gym.make(task)
    rows = rate_rows(env)
    env.close()
    return rows


def main(argv: list[str] | None = None) -> int:
    from chain_seeds import write_summary

    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--task", default="jointgym/BeamChain-v0")
    parser.add_argument("--frames", type=int, default=1)
    parser.add_argument("--K2", type=float, default=3000.0, help="the start's K2 (the tuned K-law's)")
    parser.add_argument("--population", type=int, default=16)
    parser.add_argument("--episodes", type=int, default=16)
    parser.add_argument("--generations", type=int, default=60)
    parser.add_argument("--eval-every", type=int, default=10)
    parser.add_argument("--sigma", type=float, default=0.3)
    parser.add_argument("--seeds", default="0,1,2,3,4")
    parser.add_argument("--jobs", type=int, default=2)
    parser.add_argument("--out", type=Path, required=True)
    args = parser.parse_args(argv)
    seeds = [int(s) for s in args.seeds.split(",")]
    settings = (args.frames, args.K2, args.population, args.episodes, args.generations, args.eval_every,
                args.sigma)
    with ProcessPoolExecutor(max_workers=args.jobs) as pool:
        runs = list(pool.map(train_seed, [args.task] * len(seeds), seeds,
                             *([value] * len(seeds) for value in settings)))
    settings_of = {"task": args.task, "frames": args.frames, "K2": args.K2, "population": args.population,
                   "episodes": args.episodes, "generations": args.generations, "seeds": seeds}
    write_summary(runs, settings_of, args.out)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
