"""``jointgym paper``: reproduce the paper's figures and judge its claims (see jointgym/paper)."""

from __future__ import annotations

import argparse
import sys
import time

from jointgym.commands.common import add_no_progress, out_folder, prepare_out_dir


def add_parser(subparsers: argparse._SubParsersAction, name: str) -> None:
    p = subparsers.add_parser(
        name,
        help="reproduce the paper's figures and check its claims",
        description="Simulate Figs. 4-11 of the paper, the K study and the modes study, and write "
        "DIR/fig4.png ... DIR/fig11.png, DIR/k_study.png, DIR/modes.png, DIR/summary.json, "
        "DIR/report.md and DIR/claims.md (the claims table). "
        "`jointgym paper --out docs/results/paper --force` regenerates the committed copy.",
    )
    p.add_argument("--out", type=out_folder, default="out/paper", help="output folder (default out/paper)")
    p.add_argument("--fast", action="store_true",
                   help="reduced resolution (a coarser solver step and K grid, jointgym.paper.studies.FAST) "
                   "for tests; default: full (FULL)")
    p.add_argument("--force", action="store_true",
                   help="write into a folder that already holds results (same-named files are replaced)")
    add_no_progress(p, "--quiet")
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    from jointgym.paper.reproduce import reproduce
    from jointgym.paper.studies import FAST, FULL

    out = prepare_out_dir(args.out, args.force)
    resolution = FAST if args.fast else FULL
    command = "jointgym paper --out DIR" + (" --fast" if args.fast else "")
    start = time.perf_counter()
    _, claims = reproduce(out, resolution, command, show_progress=not args.no_progress)
    counts = {v: sum(c.verdict == v for c in claims) for v in ("yes", "partly", "no")}
    print(f"jointgym paper ({resolution.name} resolution): {len(claims)} claims, {counts['yes']} agree, "
          f"{counts['partly']} partly, {counts['no']} do not; {time.perf_counter() - start:.0f} s "
          f"-> {out}/report.md", file=sys.stdout)
    return 0
