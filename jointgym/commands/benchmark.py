"""``jointgym benchmark``: every baseline (and the shipped PPO policy, when there is one) on the
standard suite, with the classical laws tuned first on a disjoint training set."""

from __future__ import annotations

import argparse
import json
import sys
import time

from jointgym.agents.specs import k_law_spec
from jointgym.commands.common import CLIError, prepare_out_dir
from jointgym.dynamics import validation as check
from jointgym.dynamics.paper_values import PAPER_K2
from jointgym.evaluation.report import OUTPUTS
from jointgym.evaluation.scenarios import STANDARD_PER_BEAM, STANDARD_SEED, standard_suite
from jointgym.evaluation.tuning import TUNING_SEED, TUNING_SPEC


def add_parser(subparsers: argparse._SubParsersAction, name: str) -> None:
    p = subparsers.add_parser(
        name,
        help="all baselines (and the shipped PPO policy) on the standard suite -> reports/",
        description="Tune the constant force, the K-law and pick the best of the paper's passive "
        f"joints on {TUNING_SPEC} (seed {TUNING_SEED}), then score zero, constant, passive, paper, "
        "k-law (tuned), clipped-lqr and the shipped PPO policy on the standard suite.",
    )
    p.add_argument("--out", default="reports", help="output folder (default reports)")
    p.add_argument("--force", action="store_true", help="write into a folder holding other files")
    p.add_argument("--modes", type=int, default=1, help="modes per beam (default 1)")
    p.add_argument("--tune-evaluations", type=int, default=80, help="K-law tuning budget (80)")
    p.add_argument("--no-ppo", action="store_true", help="leave the shipped PPO policy out")
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    from jointgym.agents.ppo import SHIPPED_POLICY_DIR
    from jointgym.evaluation.evaluate import check_policies, evaluate_policies
    from jointgym.evaluation.scenarios import parse_scenario
    from jointgym.evaluation.tuning import (
        best_paper_passive,
        tune_constant,
        tune_k_law,
        tuning_scenarios,
    )

    env_kwargs = {"n_modes": check.positive_int("modes", args.modes)}
    budget = check.positive_int("tune-evaluations", args.tune_evaluations)
    with_ppo = not args.no_ppo and SHIPPED_POLICY_DIR.exists()
    if with_ppo:
        try:
            check_policies(["ppo"], parse_scenario("paper"), env_kwargs)
        except ValueError as error:
            raise CLIError(f"{error}; pass --no-ppo to benchmark without it") from None
    out = prepare_out_dir(args.out, args.force, (*OUTPUTS, "tuning.json"))
    started = time.perf_counter()
    train = tuning_scenarios()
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
    (out / "tuning.json").write_text(json.dumps(tuning, indent=2) + "\n")
    labels = {
        "zero": "zero (free joint)",
        f"constant:N={best_force:.4g}": "constant (best)",
        f"passive:k0={k0:g},k1={k1:g},alpha={alpha:g}": f"passive (paper's best, {figure})",
        "paper": f"paper law (K2 = {PAPER_K2:g})",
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
