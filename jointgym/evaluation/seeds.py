"""Seeds folders in the evaluator: every seed scored on the same scenarios, then statistics over
seeds by the protocol of rliable (Agarwal et al., "Deep RL at the edge of the statistical
precipice", NeurIPS 2021).

A run's score on a task is its mean over the evaluation episodes: here a seed's ``J`` is its mean
J over the scenarios, and the scenarios form one task. Over the seeds:

* ``J_iqm``: the interquartile mean (25 % trimmed mean, ``scipy.stats.trim_mean``) of the seeds' J;
* ``J_iqm_ci95``: the 95 % percentile interval of the IQM under the stratified bootstrap (runs
  resampled with replacement within each task; with one task, the seeds), ``BOOTSTRAP_REPS``
  replications from a fixed generator (``BOOTSTRAP_SEED``), so the interval is reproducible;
* ``P_improvement[baseline]``: ``P(J_policy < J_baseline)``, the Mann-Whitney statistic over all
  (seed, baseline run) pairs, ties counting one half, averaged over tasks. rliable scores higher
  as better; with ``score = -J`` its ``P(X > Y)`` is this. A classical baseline is one run.

rliable itself is not used: version 1.2.0 fails at import beside this environment's pandas 3.1
(its dependency ``arch`` 7.2 calls ``pandas.util.deprecate_kwarg`` with the old signature), so the
three statistics are written here with numpy and scipy, as rliable defines them.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

import numpy as np

from jointgym.agents.trained import SeedSet

BOOTSTRAP_REPS = 50_000
BOOTSTRAP_SEED = 0
#: how a seed's rows are named in episodes.csv and summary.json: ``<spec>#seed_<k>``
SEED_SUFFIX = "#seed_{seed}"


def members(spec: str, policy: Any) -> list[tuple[str, Any]]:
    """The policies a spec stands for, by name: one per seed for a ``SeedSet``."""
    if isinstance(policy, SeedSet):
        return [(spec + SEED_SUFFIX.format(seed=seed), member)
                for seed, member in zip(policy.seeds, policy.policies, strict=True)]
    return [(spec, policy)]


def iqm(scores: np.ndarray) -> float:
    """Interquartile mean over every run and task of ``scores`` (runs, tasks)."""
    from scipy.stats import trim_mean  # (scipy: not at the commands' start)

    return float(trim_mean(np.asarray(scores, dtype=float), proportiontocut=0.25, axis=None))


def iqm_interval(scores: np.ndarray, reps: int = BOOTSTRAP_REPS, seed: int = BOOTSTRAP_SEED,
                 size: float = 0.95) -> tuple[float, float]:
    """Percentile interval of the IQM under the stratified bootstrap of ``scores`` (runs, tasks)."""
    from scipy.stats import trim_mean

    scores = np.asarray(scores, dtype=float)
    runs, tasks = scores.shape
    rng = np.random.default_rng(seed)
    picks = rng.integers(0, runs, size=(reps, runs, tasks))  # runs drawn within each task
    resampled = np.take_along_axis(np.broadcast_to(scores, (reps, runs, tasks)), picks, axis=1)
    values = trim_mean(resampled.reshape(reps, -1), proportiontocut=0.25, axis=1)
    tail = 100 * (1 - size) / 2
    low, high = np.percentile(values, [tail, 100 - tail])
    return float(low), float(high)


def probability_lower(J_x: np.ndarray, J_y: np.ndarray) -> float:
    """``P(J_x < J_y)`` over run pairs (ties one half), averaged over tasks; (runs, tasks) each."""
    J_x, J_y = np.asarray(J_x, dtype=float), np.asarray(J_y, dtype=float)
    below = (J_x[:, None, :] < J_y[None, :, :]) + 0.5 * (J_x[:, None, :] == J_y[None, :, :])
    return float(below.mean(axis=(0, 1)).mean())


def seed_statistics(per_seed_J: Mapping[int, float], baselines: Mapping[str, np.ndarray]) -> dict[str, Any]:
    """The summary.json entries of a seeds folder.

    :param per_seed_J: each seed's mean J over the scenarios
    :param baselines: each baseline spec's runs' mean J (one entry for a classical policy)
    """
    J = np.array(list(per_seed_J.values()), dtype=float)[:, None]
    low, high = iqm_interval(J)
    return {
        "J_iqm": iqm(J),
        "J_iqm_ci95": [low, high],
        "J_per_seed": {str(seed): float(value) for seed, value in per_seed_J.items()},
        "J_worst_seed": float(J.max()),
        "P_improvement": {spec: probability_lower(J, np.asarray(runs, dtype=float).reshape(-1, 1))
                          for spec, runs in baselines.items()},
        "bootstrap": f"stratified, {BOOTSTRAP_REPS} replications, generator seed {BOOTSTRAP_SEED}",
    }


def add_seed_statistics(writer: Any, policies: Mapping[str, Any], reference: tuple[str, float]) -> str:
    """Add the seed statistics of every seeds folder to the writer's summary (summary.json) and
    return their markdown table (empty without seeds folders).

    :param writer: the ``jointgym.evaluation.report.EvaluationWriter`` holding every member's
        summary (``<spec>#seed_<k>`` for a seed)
    :param reference: the paper law's spec and mean J (a baseline even when not scored itself)
    """
    runs = {spec: [writer.summary[name]["J_mean"] for name, _ in members(spec, policy)]
            for spec, policy in policies.items()}
    runs.setdefault(reference[0], [reference[1]])
    lines = []
    for spec, policy in policies.items():
        if not isinstance(policy, SeedSet):
            continue
        per_seed = dict(zip(policy.seeds, runs[spec], strict=True))
        others = {other: values for other, values in runs.items() if other != spec}
        stats = seed_statistics(per_seed, others)
        writer.add_aggregate(spec, [name for name, _ in members(spec, policy)], stats)
        improvement = ", ".join(f"`{k}` {v:.2f}" for k, v in stats["P_improvement"].items())
        low, high = stats["J_iqm_ci95"]
        lines.append(f"| `{spec}` | {len(per_seed)} | {stats['J_iqm']:.4f} | [{low:.4f}, {high:.4f}] | "
                     f"{stats['J_worst_seed']:.4f} | {improvement} |")
    if not lines:
        return ""
    return ("\nSeeds (J of a seed: its mean over the scenarios; IQM and its 95 % stratified bootstrap "
            "interval over seeds; P = P(J_policy < J_baseline)):\n\n"
            "| policy | seeds | J IQM | 95 % interval | worst seed | P(J < baseline) |\n"
            "|---|---:|---:|---|---:|---|\n" + "\n".join(lines) + "\n")
