"""Plots shared by ``jointgym simulate``, ``paper``, ``evaluate`` and ``benchmark``: time responses,
the benchmark's ``J / paper law`` per task and the placement study's J per placement."""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path
from typing import Any

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from jointgym.envs.tasks import settings_text, task_kwargs, task_name  # noqa: E402
from jointgym.evaluation.metrics import Response, stuck_intervals  # noqa: E402
from jointgym.outfiles import save_figure  # noqa: E402


def plot_responses(responses: Sequence[Response], path: str | Path, title: str = "") -> Path:
    """y1, theta, normal force and energy (log scale) against time, runs overlaid; stuck
    intervals shaded when there is a single run."""
    rows = -(-len(responses) // 2) if len(responses) > 1 else 0  # legend rows, two runs a row
    legend_height = 0.25 + 0.17 * rows if rows else 0.0  # [inches]
    fig, axes = plt.subplots(4, 1, figsize=(8, 9 + legend_height), sharex=True)
    peak_energy = max(float(np.max(r.energy)) for r in responses)
    floor = peak_energy * 1e-10 if peak_energy > 0 else 1e-300
    colors = plt.get_cmap("tab20" if len(responses) > 10 else "tab10")
    for k, response in enumerate(responses):
        style = {"lw": 1, "color": colors(k % colors.N)}
        axes[0].plot(response.t, 1e3 * response.y1, label=response.label, **style)
        axes[1].plot(response.t, 1e3 * response.theta, **style)
        axes[2].plot(response.t, response.normal_force, **style)
        axes[3].semilogy(response.t, np.maximum(response.energy, floor), **style)
    if len(responses) == 1 and responses[0].stuck is not None:
        for start, end in stuck_intervals(responses[0].t, responses[0].stuck):
            for ax in axes:
                ax.axvspan(start, end, color="tab:orange", alpha=0.15, lw=0)
    for ax, label in zip(axes, ("y1 [mm]", "theta [mrad]", "normal force [N]", "energy [J]"), strict=True):
        ax.set_ylabel(label)
        ax.grid(alpha=0.3)
    axes[3].set_ylim(bottom=floor)
    axes[3].set_xlabel("time [s]")
    if title:
        fig.suptitle(title)
    fig.tight_layout()
    if rows:  # below the axes, off the curves
        fig.subplots_adjust(bottom=(legend_height + 0.5) / (9 + legend_height))
        fig.legend(*axes[0].get_legend_handles_labels(), loc="lower center", ncol=2, fontsize=8,
                   frameon=False)
    return save_figure(fig, path, dpi=90)


#: the order of a benchmark's controllers in its figures, by the start of their labels
_ROW_ORDER = ("zero", "constant", "passive", "paper", "k-law", "clipped-lqg", "clipped-lqr", "CMA-ES", "PPO")


def _row_rank(label: str) -> tuple[int, str]:
    """Where ``label`` goes in ``_ROW_ORDER`` (unknown labels last), then by name."""
    ranks = [k for k, start in enumerate(_ROW_ORDER) if label.startswith(start)]
    return (ranks[0] if ranks else len(_ROW_ORDER), label)


def plot_tasks(ratios: dict[str, dict[str, float]], path: Path,
               intervals: dict[str, dict[str, tuple[float, float]]] | None = None, cap: float = 1.3) -> None:
    """One panel per task, one horizontal bar per policy: its ``J / paper law`` on a linear axis
    that ends at ``cap`` (a policy beyond it, the free joint say, is a short bar marked with its
    value), the paper law's 1 as a dashed line, ``intervals[task][label]`` (the 95 % interval of a
    learned row's seeds) as error bars, clipped-LQR hatched where it is the full-state oracle (on
    the tasks that observe readings)."""
    intervals = intervals or {}
    policies = sorted(dict.fromkeys(label for task in ratios.values() for label in task), key=_row_rank)
    rows = np.arange(len(policies))[::-1]
    fig, axes = plt.subplots(1, len(ratios), figsize=(3.6 * len(ratios) + 2.2, 0.32 * len(policies) + 1.6),
                             sharey=True, squeeze=False)
    colors = plt.get_cmap("tab20" if len(policies) > 10 else "tab10")
    for ax, task in zip(axes[0], ratios, strict=True):
        oracle = task_kwargs(task).get("obs") == "sensors"
        for row, (k, label) in zip(rows, enumerate(policies), strict=True):
            value = ratios[task].get(label, np.nan)
            if not np.isfinite(value):
                ax.text(0.02, row, "-", va="center", fontsize=8, color="0.4")
                continue
            beyond = value > cap
            ax.barh(row, min(value, cap), color=colors(k % colors.N), alpha=0.35 if beyond else 1.0,
                          hatch="//" if oracle and label.lower().startswith("clipped-lqr") else None)
            low_high = intervals.get(task, {}).get(label)
            if low_high is not None:
                low, high = low_high
                ax.errorbar(value, row, xerr=[[value - low], [high - value]], color="k", capsize=2, lw=1)
            text = f"{value:.2f} \u2192" if beyond else f"{value:.3f}"
            x = cap - 0.02 if beyond else (low_high[1] if low_high else value) + 0.02
            ax.text(x, row, text, va="center", ha="right" if beyond else "left", fontsize=7)
        ax.axvline(1.0, color="k", lw=0.8, ls="--")
        ax.set_xlim(0.0, cap)
        ax.set_title(task_name(task), fontsize=10)
        ax.set_xlabel("J / paper law (lower is better)", fontsize=8)
        ax.grid(axis="x", alpha=0.3)
    axes[0][0].set_yticks(rows, policies, fontsize=8)
    fig.suptitle("J / paper law on the standard suite (hatched: the full-state oracle; bars with an "
                 "arrow run off the axis)", fontsize=9)
    fig.tight_layout()
    save_figure(fig, path, dpi=120)


def plot_placements(result: dict[str, Any], path: Path) -> None:
    """J per placement and controller, with the 95 % interval of the mean."""
    rows, controllers = result["placements"], result["controllers"]
    fig, ax = plt.subplots(figsize=(11, 4.6))
    width = 0.8 / len(controllers)
    x = np.arange(len(rows))
    for i, controller in enumerate(controllers):
        scored = [row["controllers"].get(controller["label"]) for row in rows]  # None: not on that placement
        cells = [[np.nan] * 3 if cell is None else [cell["J_mean"], *cell["J_ci95"]] for cell in scored]
        means, low, high = np.array(cells).T
        label = controller["label"] + ("" if controller["realisable"] else " (oracle)")
        ax.bar(x + (i - (len(controllers) - 1) / 2) * width, means, width, yerr=[means - low, high - means],
               capsize=2, label=label, hatch="" if controller["realisable"] else "//")
    ax.axhline(result["free_J"], color="k", ls="--", lw=0.8, label="free structure")
    ax.set_xticks(x, [row["label"] for row in rows], fontsize=8)
    ax.set_xlabel("joint kinds at supports 1-3 (A active, P passive Fig. 9, F free)")
    ax.set_ylabel("J (mean energy fraction, lower is better)")
    changed = f", {settings_text(result['settings'])}" if result.get("settings") else ""
    ax.set_title(f"{result['task']}{changed}: J per placement and controller ({result['episodes']} pulses, "
                 "95 % interval of the mean)")
    ax.legend(fontsize=8, loc="upper left", bbox_to_anchor=(1.01, 1.0), frameon=False)
    fig.tight_layout()
    save_figure(fig, path, dpi=110)
