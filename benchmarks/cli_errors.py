"""How fast a failing ``jointgym`` command answers, beside argparse's own error and a bare Python.

Each case is a command a user gets wrong (a bad policy spec, a bad task, a bad seed, a bad
config file); it must answer with one line and exit status 2 before the heavy libraries (torch,
stable-baselines3, scipy, matplotlib) load. Measured in one run, in turns, ``--rounds`` times:

* **python**: ``python -c pass`` (the interpreter's own start);
* **argparse**: ``jointgym evaluate --no-such-option`` (argparse's error: the parser alone);
* each case.

The script prints each case's median wall time and its ratio to argparse's. Target: every case
under 1 s on the 2-core machine.

Run: ``.venv/bin/python benchmarks/cli_errors.py [--rounds 5]``.
"""

from __future__ import annotations

import argparse
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

JOINTGYM = [sys.executable, "-m", "jointgym.cli"]


def cases(folder: Path) -> dict[str, list[str]]:
    """The commands timed, by name (``folder`` holds a file that is no config)."""
    (folder / "readme.txt").write_text("not a config\n")
    return {
        "python": [sys.executable, "-c", "pass"],
        "argparse": [*JOINTGYM, "evaluate", "--no-such-option"],
        "evaluate --policy bogus": [*JOINTGYM, "evaluate", "--policy", "bogus"],
        "evaluate --policy k-law:K0=-1": [*JOINTGYM, "evaluate", "--policy", "k-law:K0=-1"],
        "evaluate --task nope": [*JOINTGYM, "evaluate", "--policy", "paper", "--task", "nope"],
        "benchmark --task nope": [*JOINTGYM, "benchmark", "--task", "nope"],
        "train --seed -1": [*JOINTGYM, "train", "--seed", "-1"],
        "train --algo cma-es --config readme.txt": [*JOINTGYM, "train", "--algo", "cma-es", "--config",
                                                    str(folder / "readme.txt")],
        "simulate --modes 0": [*JOINTGYM, "simulate", "--modes", "0"],
    }


def wall(command: list[str]) -> float:
    """Seconds one run of ``command`` takes; it must fail with exit status 2 (or pass: python)."""
    started = time.perf_counter()
    result = subprocess.run(command, capture_output=True, text=True)
    seconds = time.perf_counter() - started
    expected = 0 if command[1:] == ["-c", "pass"] else 2
    if result.returncode != expected or (expected and result.stderr.count("\n") != 1):
        raise SystemExit(f"{' '.join(command)}: exit {result.returncode}, stderr {result.stderr!r}")
    return seconds


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--rounds", type=int, default=5)
    args = parser.parse_args()
    with tempfile.TemporaryDirectory() as tmp:
        commands = cases(Path(tmp))
        times: dict[str, list[float]] = {name: [] for name in commands}
        for _ in range(args.rounds):
            for name, command in commands.items():
                times[name].append(wall(command))
    reference = statistics.median(times["argparse"])
    print(f"{'case':44s} {'median [s]':>10s} {'/ argparse':>10s}")
    for name, values in times.items():
        median = statistics.median(values)
        print(f"{name:44s} {median:10.3f} {median / reference:10.2f}")
    slowest = max(statistics.median(v) for k, v in times.items() if k not in ("python", "argparse"))
    print(f"slowest failing command: {slowest:.3f} s (target < 1 s)")


if __name__ == "__main__":
    main()
