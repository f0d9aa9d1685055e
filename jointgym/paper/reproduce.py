"""``jointgym paper``: measure everything, judge the claims, write the figures and the reports."""

from __future__ import annotations

import sys
import time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
from tqdm import tqdm

from jointgym.dynamics import TwoBeamModel, TwoBeamParams
from jointgym.dynamics.linear import optimal_viscous_gain
from jointgym.jsonio import to_json
from jointgym.outfiles import write_json, write_text
from jointgym.paper import figures, sdof_check, studies
from jointgym.paper.cases import FIGURES
from jointgym.paper.claims import Claim, claims_table, evaluate_claims
from jointgym.paper.studies import Resolution

FIGURE_NAMES = ("fig4.png",) + tuple(f"{case.name}.png" for case in FIGURES)
OUTPUT_NAMES = FIGURE_NAMES + ("k_study.png", "modes.png", "summary.json", "report.md", "claims.md")


@dataclass
class Results:
    """Everything ``jointgym paper`` measures."""

    resolution: Resolution
    omega: np.ndarray
    k2_optimum: tuple[float, float]
    figures: dict[int, studies.FigureRun]
    k_study: studies.KStudy
    k1_sweep: list[studies.StickSlipPoint]
    modes: studies.ModesStudy
    sdof: list[sdof_check.SDOFResult]
    fig4: sdof_check.Fig4Grid
    seconds: float = field(default=0.0)


def task_count(resolution: Resolution) -> int:
    """Units of work :func:`measure` reports to its progress callback."""
    return (len(FIGURES) + 2 + len(resolution.k1_sweep) + 2 * len(studies.MODES)
            + len(sdof_check.CASES) + 1)


def measure(resolution: Resolution, progress: studies.Progress | None = None) -> Results:
    """Run every simulation of the reproduction at ``resolution``."""
    tick = progress if progress is not None else (lambda _: None)
    start = time.perf_counter()
    model = TwoBeamModel(TwoBeamParams())
    omega = np.array([model.omega1[0], model.omega2[0]])
    optimum = optimal_viscous_gain(TwoBeamParams())
    runs = studies.run_figures(resolution, tick)
    k_study = studies.k_study(resolution, tick)
    sweep = studies.k1_sweep(resolution, tick)
    modes = studies.modes_study(resolution, tick)
    sdof = sdof_check.check_all(resolution.sdof_points, resolution.sdof_dt, tick)
    fig4 = sdof_check.fig4_grid(resolution.fig4_k, resolution.fig4_x, dt=resolution.sdof_dt, progress=tick)
    return Results(resolution, omega, optimum, runs, k_study, sweep, modes, sdof, fig4,
                   time.perf_counter() - start)


def summary(results: Results, claims: list[Claim]) -> dict[str, object]:
    """The content of ``summary.json``."""
    res = results.resolution
    fig8 = results.figures[8]
    study = results.k_study
    best_K2, best_J = study.best_K2()
    modes = results.modes
    data: dict[str, object] = {
        "resolution": {"name": res.name, "dt": res.dt, "t_end": res.t_end, "modes_dt": res.modes_dt},
        "omega_11": float(results.omega[0]),
        "omega_21": float(results.omega[1]),
        "k2_optimum": results.k2_optimum[0],
        "k2_optimum_min_damping_ratio": results.k2_optimum[1],
        "fig8_permanent_stick_time": fig8.final_stick_time,
        "figures": {f"fig{n}": run.metrics() for n, run in results.figures.items()},
        "k_study": {
            "K2": study.K2_fixed,
            "K0": study.K0.tolist(),
            "K1": study.K1.tolist(),
            "J": study.J.tolist(),
            "final_energy_fraction": study.final.tolist(),
            "J_at_K0_K1_zero": study.J_origin,
            "K2_sweep": study.K2.tolist(),
            "J_K2_sweep": study.J_K2.tolist(),
            "final_energy_fraction_K2_sweep": study.final_K2.tolist(),
            "K2_lowest_J": best_K2,
            "lowest_J": best_J,
        },
        "k1_sweep": [point.__dict__ for point in results.k1_sweep],
        "modes": {
            f"fig{number}": {
                f"{n}": {
                    "J": case.J[n], "energy_ref": case.energy_ref[n], "final_energy_fraction": case.final[n],
                    "final_stick_time": case.stick_time[n],
                    "y1_max_difference_over_peak": case.y1_difference(n),
                    "J_relative_difference": case.J_difference(n),
                }
                for n in studies.MODES
            }
            for number, case in modes.cases.items()
        },
        "modes_linear": {
            f"{n}": {"least_damped_ratio_at_K2_6000": modes.least_damped[n],
                     "k2_optimum": modes.optimum[n][0], "k2_optimum_min_damping_ratio": modes.optimum[n][1]}
            for n in studies.MODES
        },
        "sdof_sticking": [
            {"case": r.case.name, "equation": r.case.equation, "bound_m": r.limit, "releases": len(r.x0),
             "judged": r.judged, "agree": r.agree, "came_to_rest": r.came_to_rest,
             "max_rest_ratio": r.max_rest_ratio}
            for r in results.sdof
        ],
        "fig4_grid_agreement": results.fig4.agreement,
        "claims": [claim.as_dict() for claim in claims],
        "seconds": results.seconds,
    }
    return to_json(data)  # type: ignore[no-any-return]


def report_markdown(results: Results, claims: list[Claim], command: str) -> str:
    """``report.md``: how it was run, the model facts, the claims table and per-figure numbers."""
    res = results.resolution
    lines = [
        "# jointgym: reproduction of the paper's numerical results",
        "",
        f"Generated by `{command}` ({res.name} resolution: solver step {res.dt:g} s, "
        f"{res.t_end:g} s per run; modes study at {res.modes_dt:g} s) in {results.seconds:.0f} s "
        "of simulation.",
        "",
        f"Model: omega_11 = {results.omega[0]:.2f} rad/s, omega_21 = {results.omega[1]:.2f} rad/s (Eq. 17). "
        f"Viscous-joint optimum (eigen-analysis): K2 = {results.k2_optimum[0]:.1f} N/(m/s), least-damped "
        f"ratio {results.k2_optimum[1]:.4f}.",
        "",
        "## Claims",
        "",
        claims_table(claims),
        "",
        "## Figures 5-11",
        "",
        "J = mean of E/E_ref over the run (lower is better); envelope = successive half-cycle peaks of the "
        "plotted signal over the decaying part, R² of a linear and of an exponential fit in amplitude space "
        "(see `jointgym/paper/envelopes.py`).",
        "",
        "| figure | parameters | J | final E/E_ref | stuck | final stick [s] | peaks | R² linear "
        "| R² exponential | envelope | omega [rad/s] |",
        "|---|---|---|---|---|---|---|---|---|---|---|",
    ]
    for number, run in results.figures.items():
        fit = run.envelope
        stick = run.final_stick_time
        lines.append(
            f"| {number} | {run.case.parameters()}; {run.case.excitation()} | {run.J:.4f} | "
            f"{run.final_energy_fraction:.2e} | {100 * run.stuck_fraction:.1f} % | "
            f"{'-' if not np.isfinite(stick) else f'{stick:.4f}'} | {fit.n_peaks} | "
            f"{fit.r2_linear:.4f} | {fit.r2_exponential:.4f} | {fit.kind} | {run.frequency:.1f} |"
        )
    lines += ["", "Figures: " + ", ".join(f"[{name}]({name})" for name in FIGURE_NAMES)
              + ", [k_study.png](k_study.png), [modes.png](modes.png).", ""]
    return "\n".join(lines)


def write_outputs(results: Results, out: Path, command: str,
                  progress: studies.Progress | None = None) -> list[Path]:
    """Write the PNGs, ``summary.json``, ``report.md`` and ``claims.md`` into ``out``."""
    tick = progress if progress is not None else (lambda _: None)
    claims = evaluate_claims(results)
    written = [figures.plot_fig4(results.fig4, out / "fig4.png")]
    for number, run in results.figures.items():
        written.append(figures.plot_figure(run, out / f"fig{number}.png"))
    written.append(figures.plot_k_study(results.k_study, out / "k_study.png", results.k2_optimum[0]))
    written.append(figures.plot_modes(results.modes, out / "modes.png"))
    tick("figures")
    write_json(out / "summary.json", summary(results, claims))
    write_text(out / "report.md", report_markdown(results, claims, command))
    write_text(out / "claims.md", claims_table(claims) + "\n")
    written += [out / "summary.json", out / "report.md", out / "claims.md"]
    return written


def reproduce(out: Path, resolution: Resolution, command: str, show_progress: bool = True) -> Results:
    """Measure at ``resolution`` and write every output into ``out`` (which must exist),
    with a progress bar on stderr."""
    with tqdm(total=task_count(resolution) + 1, desc="jointgym paper", unit="task", file=sys.stderr,
              disable=not show_progress, leave=False) as bar:

        def tick(label: str) -> None:
            bar.set_postfix_str(label, refresh=False)
            bar.update()

        results = measure(resolution, tick)
        write_outputs(results, out, command, tick)
    return results
