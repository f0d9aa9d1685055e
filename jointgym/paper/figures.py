"""The PNGs of ``jointgym paper``: Fig. 4, Figs. 5-11, the K-study heat map and the modes study.

Small files (80 dpi): they are committed under ``docs/results/paper``.
"""

from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
from matplotlib.colors import LogNorm  # noqa: E402

from jointgym.dynamics.sticking import passive_sticking_limit  # noqa: E402
from jointgym.evaluation.metrics import stuck_intervals  # noqa: E402
from jointgym.outfiles import save_figure  # noqa: E402
from jointgym.paper.sdof_check import FIG4_LAW, FIG4_MU, Fig4Grid, band_edge  # noqa: E402
from jointgym.paper.studies import MODES, FigureRun, KStudy, ModesStudy  # noqa: E402

DPI = 80
STUCK_COLOR = "tab:orange"


def _save(fig: plt.Figure, path: str | Path) -> Path:
    return save_figure(fig, path, dpi=DPI)


def plot_figure(run: FigureRun, path: str | Path) -> Path:
    """One free response (Figs. 5-11): the signal with its decay-envelope peaks and fit, and the
    energy fraction ``E / E_ref`` on a log scale; stuck intervals shaded."""
    case = run.case
    scale, unit = (1e3, "y1 [mm]") if case.signal == "y1" else (1e3, "theta [mrad]")
    fig, (ax, ax_e) = plt.subplots(2, 1, figsize=(7.5, 5.2), sharex=True,
                                   gridspec_kw={"height_ratios": [2.2, 1]})
    ax.plot(run.t, scale * run.signal, lw=0.9, color="tab:blue")
    peaks, fit = run.peaks, run.envelope
    if len(peaks):
        ax.plot(peaks.t, scale * peaks.amplitude, ".", color="k", ms=4, label="peaks used for the envelope")
    if fit.kind != "undetermined":
        tt = np.linspace(fit.t_first, fit.t_last, 100)
        a_lin = np.polyval(np.polyfit(peaks.t, peaks.amplitude, 1), tt)
        a_exp = np.exp(np.polyval(np.polyfit(peaks.t, np.log(peaks.amplitude), 1), tt))
        ax.plot(tt, scale * a_lin, "--", lw=1, color="tab:green",
                label=f"linear fit, R² = {fit.r2_linear:.4f}")
        ax.plot(tt, scale * a_exp, ":", lw=1.4, color="tab:red",
                label=f"exponential fit, R² = {fit.r2_exponential:.4f}")
    energy = run.energy / run.energy_ref
    floor = max(float(energy.max()) * 1e-12, 1e-300)
    ax_e.semilogy(run.t, np.maximum(energy, floor), lw=0.9, color="tab:purple")
    intervals = stuck_intervals(run.t, run.stuck)
    for i, (start, end) in enumerate(intervals):
        for axis in (ax, ax_e):
            axis.axvspan(start, max(end, start + 1e-3), color=STUCK_COLOR, alpha=0.2, lw=0,
                         label="stuck" if (i == 0 and axis is ax) else None)
    ax.set_ylabel(unit)
    ax_e.set_ylabel("E / E_ref")
    ax_e.set_xlabel("time [s]")
    ax.legend(fontsize=7, loc="upper right")
    for axis in (ax, ax_e):
        axis.grid(alpha=0.3)
    ax.set_title(case.title(), fontsize=9)
    fig.tight_layout()
    return _save(fig, path)


def plot_fig4(grid: Fig4Grid, path: str | Path) -> Path:
    """Fig. 4: the passive joint's sticking region in the ``(k, x)`` plane (Eq. 26, corrected),
    with the simulated releases from rest on top."""
    law, mu = FIG4_LAW, FIG4_MU
    edge = band_edge()
    k_max = float(grid.k.max()) * 1.02
    x_max = float(np.abs(grid.x0).max()) * 1.05
    k = np.linspace(edge * 1.0005, k_max, 400)
    bound = np.array([passive_sticking_limit(law.k0, law.k1, law.alpha_deg, float(v), mu) for v in k])
    bound = np.minimum(bound, x_max)
    fig, ax = plt.subplots(figsize=(7, 4.6))
    ax.axvspan(0, edge, color="tab:blue", alpha=0.2, lw=0)
    ax.fill_between(k, -1e3 * bound, 1e3 * bound, color="tab:blue", alpha=0.2, lw=0,
                    label="sticks (Eq. 26)")
    ax.plot(k, 1e3 * bound, color="tab:blue", lw=1)
    ax.plot(k, -1e3 * bound, color="tab:blue", lw=1)
    ax.axvline(edge, color="k", lw=0.8, ls="--")
    ax.text(edge * 0.5, 0.0, "sticks for\nall x", ha="center", va="center", fontsize=8)
    kk, xx = np.meshgrid(grid.k, grid.x0, indexing="ij")
    ax.plot(kk[grid.sticks], 1e3 * xx[grid.sticks], "o", ms=3.5, color="tab:blue",
            label="simulated: stays stuck")
    ax.plot(kk[~grid.sticks], 1e3 * xx[~grid.sticks], "x", ms=3.5, color="tab:red",
            label="simulated: slips")
    ax.set_xlim(0, k_max)
    ax.set_ylim(-1e3 * x_max, 1e3 * x_max)
    ax.set_xlabel("spring constant k [N/m]")
    ax.set_ylabel("x at rest [mm]")
    ax.set_title(
        f"Fig. 4: passive SDOF joint sticking region, k0 = {law.k0:g} N, k1 = {law.k1:g} N/m, "
        f"alpha = {law.alpha_deg:g} deg, mu = {mu:g}\nband k < k1 tan(a) (mu - tan(a)) = {edge:.1f} N/m; "
        f"simulated agreement {100 * grid.agreement:.0f} %", fontsize=9,
    )
    ax.legend(fontsize=7, loc="upper right")
    ax.grid(alpha=0.3)
    fig.tight_layout()
    return _save(fig, path)


def plot_k_study(study: KStudy, path: str | Path, k2_optimum: float) -> Path:
    """The K study: ``J`` over ``K0 x K1`` at ``K2 = 6000`` (heat map) and ``J`` against ``K2``."""
    fig, (ax, ax2) = plt.subplots(1, 2, figsize=(10, 4.2), gridspec_kw={"width_ratios": [1.25, 1]})
    dk0 = (study.K0[1] - study.K0[0]) / 2 if len(study.K0) > 1 else 1.0
    dk1 = (study.K1[1] - study.K1[0]) / 2 if len(study.K1) > 1 else 1.0
    extent = (study.K1[0] - dk1, study.K1[-1] + dk1, study.K0[0] - dk0, study.K0[-1] + dk0)
    image = ax.imshow(study.J, origin="lower", aspect="auto", extent=extent, cmap="viridis",
                      norm=LogNorm(vmin=float(study.J.min()), vmax=float(study.J.max())))
    fig.colorbar(image, ax=ax, label="J (lower is better)")
    ax.plot([0.0], [0.0], "r*", ms=12, label=f"K0 = K1 = 0: J = {study.J_origin:.4f}")
    ax.set_xlabel("K1 [N/m]")
    ax.set_ylabel("K0 [N]")
    ax.set_title(f"active joint, K2 = {study.K2_fixed:g} N/(m/s)", fontsize=9)
    ax.legend(fontsize=7, loc="upper right")
    best, best_J = study.best_K2()
    ax2.semilogy(study.K2, study.J_K2, ".-", lw=1, ms=3)
    ax2.axvline(k2_optimum, color="tab:red", lw=0.8, ls="--",
                label=f"eigen-analysis optimum {k2_optimum:.0f}")
    ax2.plot([best], [best_J], "k*", ms=9, label=f"lowest J in the sweep: K2 = {best:g}")
    ax2.set_xlabel("K2 [N/(m/s)] (K0 = K1 = 0)")
    ax2.set_ylabel("J")
    ax2.set_title("viscous gain sweep", fontsize=9)
    ax2.legend(fontsize=7)
    ax2.grid(alpha=0.3, which="both")
    fig.suptitle("K study: performance J = mean E/E_ref over the run, paper's pulse", fontsize=10)
    fig.tight_layout()
    return _save(fig, path)


def plot_modes(study: ModesStudy, path: str | Path) -> Path:
    """``y1`` of Figs. 11 and 8 with 1, 2 and 5 modes per beam, overlaid."""
    fig, axes = plt.subplots(2, 1, figsize=(7.5, 5.2), sharex=True)
    for ax, number in zip(axes, (11, 8), strict=True):
        case = study.cases[number]
        for n in MODES:
            label = f"{n} mode{'s' if n > 1 else ''}/beam, J = {case.J[n]:.4f}"
            ax.plot(case.t, 1e3 * case.y1[n], lw=0.8, label=label)
        ax.set_ylabel("y1 [mm]")
        ax.set_title(f"Fig. {number} law", fontsize=9)
        ax.legend(fontsize=7, loc="upper right")
        ax.grid(alpha=0.3)
    axes[-1].set_xlabel("time [s]")
    fig.suptitle("modes per beam: the paper says 1, 2 and 5 give very similar results", fontsize=10)
    fig.tight_layout()
    return _save(fig, path)
