"""Evaluation outputs: episodes.csv (written row by row), summary.json, summary.md and plots."""

from __future__ import annotations

import csv
import dataclasses
from collections.abc import Sequence
from pathlib import Path

import matplotlib.pyplot as plt  # (the Agg backend: jointgym.evaluation.plots, imported below, sets it)
import numpy as np

from jointgym.dynamics.paper_values import PAPER_K2
from jointgym.dynamics.pulse import PAPER_PULSE
from jointgym.evaluation.plots import Response, plot_responses
from jointgym.evaluation.rollout import METRICS, RATIOS, RolloutResult
from jointgym.evaluation.scenarios import Scenario
from jointgym.evaluation.seeds import BOOTSTRAP_SEED
from jointgym.outfiles import csv_number, open_output, save_figure, write_json, write_text

OUTPUTS = ("episodes.csv", "summary.json", "summary.md", "J_per_policy.png", "paper_response.png")


def summarize(metrics: dict[str, np.ndarray]) -> dict[str, float | int | None]:
    """The summary.json entry of one policy (``t_1pct_mean`` is None when no episode got there)."""
    J = metrics["J"]
    reached = metrics["t_1pct"][np.isfinite(metrics["t_1pct"])]
    return {
        "J_mean": float(J.mean()),
        "J_std": float(J.std()),
        "J_median": float(np.median(J)),
        "t_1pct_mean": float(reached.mean()) if len(reached) else None,
        "t_1pct_reached": int(len(reached)),
        "final_fraction_mean": float(metrics["final_fraction"].mean()),
        "peak_force_max": float(metrics["peak_force"].max()),
        "mean_force_mean": float(metrics["mean_force"].mean()),
        "stuck_fraction_mean": float(metrics["stuck_fraction"].mean()),
        "episodes": int(len(J)),
        "J_p95": float(np.percentile(J, 95)),
        "J_ci95": list(bootstrap_mean_interval(J)),
        **{f"{ratio}_mean": float(metrics[ratio].mean()) for ratio in RATIOS if ratio in metrics},
    }


def check_finite(spec: str, scenarios: Sequence[Scenario], metrics: dict[str, np.ndarray]) -> None:
    """``ValueError`` naming the first episode with a metric that is not finite (``t_1pct`` is NaN
    by definition when the energy never falls below 1 % of ``E_ref``)."""
    for name in METRICS:
        if name == "t_1pct" or name not in metrics:
            continue
        bad = np.flatnonzero(~np.isfinite(np.asarray(metrics[name], dtype=float)))
        if len(bad):
            raise ValueError(f"policy {spec} on scenario {scenarios[bad[0]].name}: {name} is not finite "
                             "(the run diverged); its rows were not written")


def bootstrap_mean_interval(
    values: np.ndarray, level: float = 0.95, resamples: int = 2000
) -> tuple[float, float]:
    """A percentile-bootstrap interval of the mean of ``values`` (scipy.stats.bootstrap, seeded
    with ``BOOTSTRAP_SEED``: the same command gives the same interval)."""
    from scipy.stats import bootstrap  # (scipy: not at the commands' start)

    values = np.asarray(values, dtype=float)
    if len(values) < 2 or np.ptp(values) == 0.0:
        return float(values.mean()), float(values.mean())
    result = bootstrap(
        (values,), np.mean, confidence_level=level, n_resamples=resamples, method="percentile",
        random_state=np.random.default_rng(BOOTSTRAP_SEED),
    )
    return float(result.confidence_interval.low), float(result.confidence_interval.high)


class EvaluationWriter:
    """Writes results as each policy finishes, so an interrupted run keeps what it did."""

    def __init__(self, out: Path, labels: dict[str, str] | None = None, several: bool = False) -> None:
        self.out = Path(out)
        self.labels = labels or {}
        self.several = several  # the task has several joints (its E_ref: the friction joints free)
        self.summary: dict[str, dict] = {}
        self.metrics: dict[str, dict[str, np.ndarray]] = {}
        self.traces: dict[str, Response] = {}
        for name in OUTPUTS:  # a file of an earlier run (kept only with --force) must not pass for this one's
            path = self.out / name
            if path.is_symlink() or path.is_file():
                path.unlink()
        self.rows: list[list[str]] = [["policy", "scenario", *METRICS]]
        self.write_episodes()

    def write_episodes(self) -> None:
        """episodes.csv with every row so far (rewritten whole, as each file is, atomically)."""
        with open_output(self.out / "episodes.csv", newline="") as handle:
            csv.writer(handle).writerows(self.rows)

    def add(self, spec: str, scenarios: Sequence[Scenario], result: RolloutResult) -> None:
        check_finite(spec, scenarios, result.metrics)
        for i, scenario in enumerate(scenarios):
            cells = (csv_number(float(result.metrics[m][i])) for m in METRICS)
            self.rows.append([spec, scenario.name, *cells])
        self.write_episodes()
        self.summary[spec] = summarize(result.metrics)
        self.metrics[spec] = result.metrics
        if "paper" in result.traces:
            self.traces[spec] = result.traces["paper"]
        write_json(self.out / "summary.json", self.summary)

    def add_aggregate(self, spec: str, names: Sequence[str], extra: dict) -> None:
        """One entry over the episodes of several added policies (the seeds of a folder), plus ``extra``."""
        pooled = {m: np.concatenate([self.metrics[name][m] for name in names]) for m in METRICS}
        summary = summarize(pooled)
        # the seeds repeat the same scenarios: the interval of the mean is over scenarios (each the
        # mean of its seeds), not over the pooled episodes as if they were independent
        per_scenario = np.mean([self.metrics[name]["J"] for name in names], axis=0)
        summary["J_ci95"] = list(bootstrap_mean_interval(per_scenario))
        self.summary[spec] = {**summary, **extra}
        self.metrics[spec] = pooled
        write_json(self.out / "summary.json", self.summary)

    def table(self, reference_J: float | None) -> str:
        """Markdown table: one row per policy, J relative to the paper law."""
        lines = [
            "| policy | J mean | J median | J / paper law | t to 1 % [s] | final E/E_ref | "
            "peak N [N] | mean N [N] | stuck | episodes |",
            "|---|---:|---:|---:|---:|---:|---:|---:|---:|---:|",
        ]
        for spec, s in self.summary.items():
            label = self.labels.get(spec, spec)
            label = f"`{spec}`" if label == spec else f"{label} (`{spec}`)"
            ratio = f"{s['J_mean'] / reference_J:.3f}" if reference_J and s["J_mean"] is not None else "-"
            t1 = f"{s['t_1pct_mean']:.3f}" if s["t_1pct_mean"] is not None else "never"
            if s["t_1pct_mean"] is not None and s["t_1pct_reached"] < s["episodes"]:
                t1 += f" ({s['t_1pct_reached']}/{s['episodes']})"
            lines.append(
                f"| {label} | {s['J_mean']:.4f} | {s['J_median']:.4f} | {ratio} | {t1} | "
                f"{s['final_fraction_mean']:.2e} | {s['peak_force_max']:.1f} | "
                f"{s['mean_force_mean']:.1f} | {100 * s['stuck_fraction_mean']:.1f} % | {s['episodes']} |"
            )
        return "\n".join(lines) + "\n"

    def finish(self, reference_J: float | None, header: str = "", footer: str = "") -> str:
        """Write summary.md and the plots; return the table (and ``footer``, after it)."""
        table = self.table(reference_J) + footer
        free = "the active and passive joints free, locked ones held" if self.several else "the joint free"
        note = (
            "J = mean stored energy over the episode as a fraction of E_ref (the energy the same "
            f"pulse leaves with {free}); lower is better. 'J / paper law' divides by the "
            f"mean J of the paper's law (K2 = {PAPER_K2:g} N/(m/s)) on the same scenarios.\n"
        )
        write_text(self.out / "summary.md", (header + "\n" if header else "") + table + "\n" + note)
        self.plot_J()
        if self.traces:
            responses = [dataclasses.replace(trace, label=self.labels.get(spec, spec), stuck=None)
                         for spec, trace in self.traces.items()]
            p = PAPER_PULSE
            title = (f"Every policy's response to the paper's pulse ({p.amp:g} N, {1e3 * p.dur:g} ms at "
                     f"{p.x:g} L{p.beam})")
            plot_responses(responses, self.out / "paper_response.png", title)
        return table

    def plot_J(self) -> None:
        specs = list(self.metrics)
        fig, ax = plt.subplots(figsize=(max(6, 1.3 * len(specs)), 4.5))
        rng = np.random.default_rng(0)
        for i, spec in enumerate(specs):
            values = self.metrics[spec]["J"]
            jitter = rng.uniform(-0.15, 0.15, size=len(values))
            ax.scatter(i + jitter, values, s=12, alpha=0.6)
            ax.hlines(values.mean(), i - 0.3, i + 0.3, color="k", lw=2)
        ax.set_xticks(range(len(specs)))
        ax.set_xticklabels([self.labels.get(s, s) for s in specs], rotation=20, ha="right", fontsize=8)
        ax.set_yscale("log")
        ax.set_xlabel("policy")
        ax.set_ylabel("J (mean energy fraction), log scale")
        ax.set_title("J of each policy on every scenario (dots; bar: the mean)")
        ax.grid(alpha=0.3, which="both", axis="y")
        fig.tight_layout()
        save_figure(fig, self.out / "J_per_policy.png", dpi=90)
