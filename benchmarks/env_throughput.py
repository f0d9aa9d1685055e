"""Environment steps per second of ``jointgym/TwoBeam-v0`` beside Gymnasium's CartPole, in one run.

* single environment: ``gymnasium.make("jointgym/TwoBeam-v0")`` against
  ``gymnasium.make("CartPole-v1")`` (both with Gymnasium's default wrappers), resetting at the
  end of each episode;
* vector environment: ``gymnasium.make_vec("jointgym/TwoBeam-v0", num_envs=1024)`` (the native
  batched version) against ``make_vec("CartPole-v1", num_envs=1024)`` (``CartPoleVectorEnv``),
  autoreset included;
* the SB3 adapter ``make_sb3_vec_env`` with the same number of environments;
* the realistic tasks' vector environments (``TwoBeamSensors-v0``: 3 modes per beam,
  ``TwoBeamField-v0``: 5 modes, lag, delay; target for Field: above 0.5 M steps/s);
* the several-joint tasks' vector environments (``BeamChain-v0``: 4 spans, 3 active joints, 2 modes
  per span, target above 3e5 steps/s at 1024 environments; ``BeamChainField-v0``: 3 modes per span,
  lag, delay, noise), with actions of three normal forces; ``--chain`` measures only these;
* ``BeamChain-v0`` on the paper's two spans with one active joint and one mode per span: the
  structure ``TwoBeam-v0`` is, on the solver ``structure_core`` picks for it (the one-joint kernel),
  as a ratio to ``TwoBeamVectorEnv`` in the same round (the same solver; the rest of the gap is
  the chain's environment batch, which builds its readings and infos in numpy every step).

TwoBeam-v0 runs with its defaults (one mode per beam, ``substeps = 10``). Actions are drawn in
advance (uniform in the action space, or ``--policy constant`` for a held 25 N), so the figures
are the environments' cost alone. The environments are measured in turns, ``--rounds`` times;
each round gives a ratio of TwoBeam to CartPole measured seconds apart, and the script prints
the median and range of those ratios (and the best round's rate of each environment).

Run: ``.venv/bin/python benchmarks/env_throughput.py [--envs 1024] [--seconds 0.5] [--rounds 7] [--chain]``.
"""

from __future__ import annotations

import argparse
import time
from collections.abc import Callable

import gymnasium as gym
import numpy as np

import jointgym  # noqa: F401  (registers the ids)
from jointgym.envs import make_sb3_vec_env


def steps_per_second(step: Callable[[int], int], seconds: float) -> float:
    """Call ``step(k)`` (which returns the env steps it took) for about ``seconds``."""
    done, k = 0, 0
    start = time.perf_counter()
    while True:
        for _ in range(20):
            done += step(k)
            k += 1
        elapsed = time.perf_counter() - start
        if elapsed >= seconds:
            return done / elapsed


def single(env_id: str, actions: np.ndarray, **kwargs) -> Callable[[int], int]:
    env = gym.make(env_id, **kwargs)
    env.reset(seed=0)

    def step(k: int) -> int:
        _, _, terminated, truncated, _ = env.step(actions[k % len(actions)])
        if terminated or truncated:
            env.reset()
        return 1

    return step


def vector(env_id: str, n: int, actions: np.ndarray, **kwargs) -> Callable[[int], int]:
    env = gym.make_vec(env_id, num_envs=n, vectorization_mode="vector_entry_point", **kwargs)
    env.reset(seed=0)

    def step(k: int) -> int:
        env.step(actions[k % len(actions)])
        return n

    return step


def sb3(n: int, actions: np.ndarray) -> Callable[[int], int]:
    env = make_sb3_vec_env("jointgym/TwoBeam-v0", n, seed=0)
    env.reset()

    def step(k: int) -> int:
        env.step(actions[k % len(actions)])
        return n

    return step


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--envs", type=int, default=1024, help="vector environments (default 1024)")
    parser.add_argument("--seconds", type=float, default=0.5, help="time per measurement [s]")
    parser.add_argument("--rounds", type=int, default=7, help="measurements per environment")
    parser.add_argument("--policy", choices=["random", "constant"], default="random")
    parser.add_argument("--chain", action="store_true", help="only the several-joint tasks (and CartPole)")
    args = parser.parse_args(argv)
    n = args.envs
    rng = np.random.default_rng(0)
    if args.policy == "random":
        beam_single = rng.uniform(0.0, 500.0, (4000, 1)).astype(np.float32)
        beam_vector = rng.uniform(0.0, 500.0, (200, n, 1)).astype(np.float32)
        chain_vector = rng.uniform(0.0, 500.0, (200, n, 3)).astype(np.float32)
    else:
        chain_vector = np.full((1, n, 3), 25.0, dtype=np.float32)
        beam_single = np.full((1, 1), 25.0, dtype=np.float32)
        beam_vector = np.full((1, n, 1), 25.0, dtype=np.float32)
    cart_single = rng.integers(0, 2, 4000)
    cart_vector = rng.integers(0, 2, (200, n))
    runs = {
        "CartPole-v1 (make)": single("CartPole-v1", cart_single),
        "TwoBeam-v0 (make)": single("jointgym/TwoBeam-v0", beam_single),
        f"CartPoleVectorEnv ({n})": vector("CartPole-v1", n, cart_vector),
        f"TwoBeamVectorEnv ({n})": vector("jointgym/TwoBeam-v0", n, beam_vector),
        f"TwoBeam SB3 adapter ({n})": sb3(n, beam_vector),
        f"TwoBeamSensors-v0 ({n})": vector("jointgym/TwoBeamSensors-v0", n, beam_vector),
        f"TwoBeamField-v0 ({n})": vector("jointgym/TwoBeamField-v0", n, beam_vector),
        f"BeamChain-v0 ({n})": vector("jointgym/BeamChain-v0", n, chain_vector),
        f"BeamChain-v0, two spans ({n})": vector("jointgym/BeamChain-v0", n, beam_vector, L=(1.0, 1.8),
                                                 kinds=("active",), n_modes=1),
        f"BeamChainField-v0 ({n})": vector("jointgym/BeamChainField-v0", n, chain_vector),
    }
    pairs = {
        "single env ratio TwoBeam-v0 / CartPole-v1:": ("TwoBeam-v0 (make)", "CartPole-v1 (make)", 0.7),
        "vector env ratio TwoBeamVectorEnv / CartPoleVectorEnv:": (
            f"TwoBeamVectorEnv ({n})", f"CartPoleVectorEnv ({n})", 1.0
        ),
        "SB3 adapter / CartPoleVectorEnv:": (f"TwoBeam SB3 adapter ({n})", f"CartPoleVectorEnv ({n})", None),
        "TwoBeamSensors-v0 / CartPoleVectorEnv:": (
            f"TwoBeamSensors-v0 ({n})", f"CartPoleVectorEnv ({n})", None
        ),
        "TwoBeamField-v0 / CartPoleVectorEnv:": (f"TwoBeamField-v0 ({n})", f"CartPoleVectorEnv ({n})", None),
        "BeamChain-v0 / CartPoleVectorEnv:": (f"BeamChain-v0 ({n})", f"CartPoleVectorEnv ({n})", None),
        "BeamChain-v0 on two spans / TwoBeamVectorEnv:": (
            f"BeamChain-v0, two spans ({n})", f"TwoBeamVectorEnv ({n})", None
        ),
    }
    if args.chain:
        keep = [name for name in runs
                if "Chain" in name or name.startswith(("CartPoleVector", "TwoBeamVector"))]
        runs = {name: runs[name] for name in keep}
        pairs = {label: pair for label, pair in pairs.items() if pair[0] in runs and pair[1] in runs}
    best = {name: 0.0 for name in runs}
    ratios: dict[str, list[float]] = {label: [] for label in pairs}
    for _ in range(args.rounds):
        rates = {name: steps_per_second(step, args.seconds) for name, step in runs.items()}
        for name, rate in rates.items():
            best[name] = max(best[name], rate)
        for label, (subject, reference, _) in pairs.items():
            ratios[label].append(rates[subject] / rates[reference])
    print(f"policy: {args.policy}; {args.rounds} rounds of {args.seconds:g} s per environment, in turns")
    for name, rate in best.items():
        print(f"  {name:33s} {rate:14,.0f} env steps/s (best round)")
    print("  ratios within each round (a machine's load moves both sides of a round alike):")
    for label, (_, _, target) in pairs.items():
        values = np.array(ratios[label])
        goal = f" (target >= {target:g})" if target is not None else ""
        spread = f"range {values.min():.2f}-{values.max():.2f}"
        print(f"  {label:56s} median {np.median(values):.2f}, {spread}{goal}")
    chain = f"BeamChain-v0 ({n})"
    if chain in best:
        print(f"  {chain}: best round {best[chain]:,.0f} env steps/s (target >= 300,000 at 1024 envs)")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
