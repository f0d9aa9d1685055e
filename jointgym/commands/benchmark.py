"""``jointgym benchmark``: every baseline (and the shipped PPO policy, when there is one) on the
standard suite, with the classical laws tuned first on a disjoint training set."""

from __future__ import annotations

import argparse
import sys
import time

from jointgym.commands.common import CLIError, check_out_dir, prepare_out_dir
from jointgym.dynamics import validation as check
from jointgym.dynamics.params import MAX_MODES
from jointgym.evaluation.scenarios import STANDARD_PER_BEAM, STANDARD_SEED, TUNING_SEED, TUNING_SPEC


def add_parser(subparsers: argparse._SubParsersAction, name: str) -> None:
    p = subparsers.add_parser(
        name,
        help="all baselines (and the shipped PPO policy) on the standard suite -> reports/",
        description="Tune the constant force, the K-law and pick the best of the paper's passive "
        f"joints on {TUNING_SPEC} (seed {TUNING_SEED}), then score zero, constant, passive, paper, "
        "k-law (tuned), clipped-lqr and the shipped PPO policy on the standard suite.",
    )
    p.add_argument("--out", default="reports", help="output folder (default reports)")
    p.add_argument("--force", action="store_true",
                   help="write into a folder that already holds results (same-named files are replaced)")
    p.add_argument("--modes", type=int, default=1, help="modes per beam (default 1)")
    p.add_argument("--tune-evaluations", type=int, default=80, help="K-law tuning budget (80)")
    p.add_argument("--no-ppo", action="store_true", help="leave the shipped PPO policy out")
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    from jointgym.agents.ppo import SHIPPED_POLICY_DIR
    from jointgym.agents.specs import k_law_spec
    from jointgym.evaluation.evaluate import check_policies, evaluate_policies
    from jointgym.evaluation.scenarios import check_scenarios, parse_scenario, standard_suite
    from jointgym.evaluation.tuning import (
        best_paper_passive,
        tune_constant,
        tune_k_law,
        tuning_scenarios,
    )
    from jointgym.outfiles import write_json

    env_kwargs = {"n_modes": check.positive_int("modes", args.modes, MAX_MODES)}
    budget = check.positive_int("tune-evaluations", args.tune_evaluations)
    with_ppo = not args.no_ppo and SHIPPED_POLICY_DIR.exists()
    if with_ppo:
        try:
            check_policies(["ppo"], parse_scenario("paper"), env_kwargs)
        except ValueError as error:
            raise CLIError(f"{error}; pass --no-ppo to benchmark without it") from None
    check_out_dir(args.out, args.force)
    train = tuning_scenarios()
    check_scenarios([*train, *standard_suite()], env_kwargs["n_modes"])
    out = prepare_out_dir(args.out, args.force)
    started = time.perf_counter()
    print(f"tuning on {TUNING_SPEC} (seed {TUNING_SEED}) ...", file=sys.stderr)
    best_force, best_force_J = tune_constant(train, env_kwargs)
    figure, (k0, k1, alpha), passive_J = best_paper_passive(train, env_kwargs)
    tuned = tune_k_law(train, env_kwargs, max_evaluations=budget)
    tuning = {
        "training_set": f"{TUNING_SPEC} seed {TUNING_SEED}",
        "constant": {"N": best_force, "J": best_force_J},
        "passive": {"figure": figure, "k0": k0, "k1": k1, "alpha": alpha, "J": passive_J},
        "k_law": {"K0": tuned.K0, "K1": tuned.K1, "K2": tuned.K2, "J": tuned.J,
                  "paper_J": tuned.start_J, "evaluations": tuned.evaluations},
    }
    for name, value in (("constant J", best_force_J), ("passive J", passive_J), ("k-law J", tuned.J)):
        check.finite(f"tuning: {name}", value, "finite (a tuning run diverged)")
    write_json(out / "tuning.json", tuning)
    labels = {
        "zero": "zero (free joint)",
        f"constant:N={best_force:.4g}": "constant (best)",
        f"passive:k0={k0:g},k1={k1:g},alpha={alpha:g}": f"passive (paper's best, {figure})",
        "paper": "paper law (K2 = 6000)",
        k_law_spec(tuned.K0, tuned.K1, tuned.K2): "k-law (tuned)",
        "clipped-lqr": "clipped-lqr",
    }
    if with_ppo:
        labels["ppo"] = "PPO (shipped)"
    header = (
        f"Standard suite: the paper's pulse and {STANDARD_PER_BEAM} seeded pulses on each beam "
        f"(seed {STANDARD_SEED}); {args.modes} mode(s) per beam. Classical laws tuned on "
        f"{TUNING_SPEC} seed {TUNING_SEED}.\n"
    )
    _, table = evaluate_policies(list(labels), standard_suite(), out, env_kwargs, labels=labels,
                                 header=header)
    print(table, end="")
    print(f"benchmark done in {time.perf_counter() - started:.0f} s -> {out}/summary.md")
    return 0
