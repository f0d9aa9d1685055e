"""What the chain learners' experiments share: the five-seed summary they write and print."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import numpy as np


def write_summary(runs: list[dict[str, Any]], settings: dict[str, Any], out: Path) -> dict[str, Any]:
    """``out``: the settings, every seed's run and the suite J's IQM, 95 % stratified bootstrap
    interval and worst seed (:mod:`jointgym.evaluation.seeds`); printed a line per seed."""
    from jointgym.evaluation.seeds import iqm, iqm_interval

    suite = np.array([[run["suite_J"]] for run in runs])
    low, high = iqm_interval(suite)
    result = {**settings, "suite_J_iqm": iqm(suite), "suite_J_iqm_ci95": [low, high],
              "suite_J_worst_seed": float(suite.max()), "runs": runs}
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_text(json.dumps(result, indent=1, default=str) + "\n")
    for run in runs:
        print(f"seed {run['seed']}: validation J {run['validation_J']:.4f}, suite J {run['suite_J']:.4f}, "
              f"{run['wall_time_s']:.0f} s")
    print(f"suite J: IQM {result['suite_J_iqm']:.4f} [{low:.4f}, {high:.4f}], worst seed "
          f"{result['suite_J_worst_seed']:.4f} -> {out}")
    return result
