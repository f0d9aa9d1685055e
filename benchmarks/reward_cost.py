"""What the difference reward costs: each task's step time with ``reward="difference"`` (a shadow
plant under the reference law, default the tuned K-law) over its step time with the task's reward,
for the single environment (``gymnasium.make``) and the native vector environment (1024 envs),
measured in turns in one run. Target: at most about 2 (the shadow is a second plant).

``--agent random`` drives the agent's plant with uniform random forces (a pressed joint mostly
sticks, which the kernel steps cheaply, while the shadow's K-law slips); ``--agent k-law`` drives
it with the same law as the shadow, computed in the timed loop (what a learner near its start
costs): both plants then do the same work.

Run: ``.venv/bin/python benchmarks/reward_cost.py [--envs 1024] [--rounds 5] [--reference k-law]
[--agent random|k-law]``.
"""

from __future__ import annotations

import argparse
import time
from collections.abc import Callable

import gymnasium as gym
import numpy as np

import jointgym  # noqa: F401  (registers the ids)
from jointgym.agents.reference import reference_policy
from jointgym.envs.tasks import CHAIN_TASK_IDS, TASK_IDS


def stepper(task: str, n: int | None, agent: str, **kwargs) -> Callable[[], int]:
    """One call steps the env (a single one when ``n`` is None) 50 times under the ``agent``'s
    forces and returns the environment steps done; resets at each episode's end."""
    if n is None:
        env = gym.make(task, **kwargs)
    else:
        env = gym.make_vec(task, num_envs=n, vectorization_mode="vector_entry_point", **kwargs)
    observation, _ = env.reset(seed=0)
    rng = np.random.default_rng(0)
    actions = rng.uniform(0.0, 500.0, (50, *env.action_space.shape)).astype(np.float32)
    size = 1 if n is None else n
    law = None
    if agent == "k-law":
        law = reference_policy("k-law", env.unwrapped.batch)
        law.bind(env.unwrapped)
    state = {"obs": observation}

    def step() -> int:
        for action in actions:
            if law is not None:
                action, _ = law.predict(np.atleast_2d(state["obs"]))
                action = action[0] if n is None else action
            state["obs"], _, _, truncated, _ = env.step(action)
            if n is None and truncated:
                state["obs"], _ = env.reset()
        return 50 * size

    return step


def rate(step: Callable[[], int], seconds: float) -> float:
    done, started = 0, time.perf_counter()
    while time.perf_counter() - started < seconds:
        done += step()
    return done / (time.perf_counter() - started)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--envs", type=int, default=1024, help="vector environments (default 1024)")
    parser.add_argument("--seconds", type=float, default=0.4, help="time per measurement [s]")
    parser.add_argument("--rounds", type=int, default=5, help="measurements per environment")
    parser.add_argument("--reference", default="k-law", help="the reference law (default k-law)")
    parser.add_argument("--agent", choices=("random", "k-law"), default="random",
                        help="the agent's forces (module docstring; default random)")
    args = parser.parse_args(argv)
    print(f"reward='difference', reference={args.reference!r} against reward='task', agent {args.agent}; "
          f"{args.rounds} rounds of {args.seconds:g} s each, in turns")
    print(f"  {'task':24s} {'env':>8s} {'task reward':>16s} {'difference':>16s} {'cost ratio':>11s}")
    for task in (*TASK_IDS, *CHAIN_TASK_IDS):
        for n in (None, args.envs):
            plain = stepper(task, n, args.agent)
            shadowed = stepper(task, n, args.agent, reward="difference", reference=args.reference)
            ratios, best_plain, best_shadowed = [], 0.0, 0.0
            for _ in range(args.rounds):
                a, b = rate(plain, args.seconds), rate(shadowed, args.seconds)
                best_plain, best_shadowed = max(best_plain, a), max(best_shadowed, b)
                ratios.append(a / b)
            label = "single" if n is None else str(n)
            print(f"  {task.split('/')[1]:24s} {label:>8s} {best_plain:12,.0f} /s {best_shadowed:12,.0f} /s "
                  f"{np.median(ratios):10.2f}x")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
