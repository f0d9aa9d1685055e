"""``jointgym simulate``: one run of the two-beam system with a joint law, to CSV and PNG."""

from __future__ import annotations

import argparse
from typing import Any

import numpy as np

from jointgym.commands.common import CLIError, check_out_dir, count, out_folder, prepare_out_dir
from jointgym.dynamics import validation as check
from jointgym.dynamics.joints import ACTIVE_GAIN_MAX, ActiveLaw, PassiveLaw
from jointgym.dynamics.paper_values import PAPER_K2, PAPER_PASSIVE_JOINTS
from jointgym.dynamics.params import TwoBeamParams
from jointgym.dynamics.pulse import PAPER_PULSE, Pulse

OUTPUTS = ("trajectory.csv", "response.png", "summary.json")
HEADER = "t,y1,y2,theta,theta_dot,normal_force,friction_moment,stuck,energy"
#: defaults: the paper's system, Fig. 5's passive joint, Fig. 8's constant force
_SYSTEM, _FIG5, _FIG8 = TwoBeamParams(), PAPER_PASSIVE_JOINTS[5], PAPER_PASSIVE_JOINTS[8]


def add_parser(subparsers: argparse._SubParsersAction, name: str) -> None:
    p = subparsers.add_parser(
        name,
        help="simulate one run and write trajectory.csv, response.png and summary.json",
        description="Simulate the two-beam system with an active, passive, constant or free joint "
        "and write DIR/trajectory.csv, DIR/response.png and DIR/summary.json.",
    )
    p.add_argument("--law", choices=["active", "passive", "constant", "none"], default="active",
                   help="the joint: the active law N = K0 + K1|x| + K2|x'|, x = r theta (default, "
                   "the paper's Fig. 11 law), the passive joint (--k0, --k1, --alpha), a constant "
                   "--normal-force, or none (the free joint)")
    # each law's options default to None so that one given to another law is refused (LAW_OPTIONS)
    p.add_argument("--K0", type=float, default=None, help="active law K0 [N] (default 0)")
    p.add_argument("--K1", type=float, default=None, help="active law K1 [N/m] (default 0)")
    p.add_argument("--K2", type=float, default=None, help=f"active law K2 [N/(m/s)] (default {PAPER_K2:g})")
    p.add_argument("--k0", type=float, default=None, help=f"passive preload k0 [N] (default {_FIG5.k0:g})")
    p.add_argument("--k1", type=float, default=None, help=f"passive spring k1 [N/m] (default {_FIG5.k1:g})")
    p.add_argument("--alpha", type=float, default=None,
                   help=f"passive contour angle [deg], [0, 90) (default {_FIG5.alpha_deg:g})")
    p.add_argument("--normal-force", type=float, default=None,
                   help=f"constant normal force [N] (default {_FIG8.k0:g})")
    p.add_argument("--modes", type=count, default=_SYSTEM.n_modes,
                   help="modes per beam (default %(default)d)")
    p.add_argument("--kr", type=float, default=_SYSTEM.k_r, help="joint spring k_r [N m/rad]")
    p.add_argument("--zeta", type=float, default=_SYSTEM.zeta, help="modal damping ratio, [0, 1)")
    p.add_argument("--mu", type=float, default=_SYSTEM.mu, help="friction coefficient (default %(default)g)")
    p.add_argument(
        "--pulse", default=PAPER_PULSE.spec(),
        help="disturbance 'beam=1,x=0.25,amp=25,dur=0.01' (x a fraction of the span; amp=0 for "
        "none); default the paper's",
    )
    p.add_argument("--x0", default=None, help="initial modal state, 4*modes comma-separated numbers")
    p.add_argument("--t-end", type=float, default=1.0, help="simulated time [s] (default 1)")
    p.add_argument("--dt", type=float, default=1e-4, help="solver step and sampling [s] (1e-4)")
    p.add_argument(
        "--control-period", type=float, default=None,
        help="sample the active law every this many seconds and hold it (a multiple of --dt)",
    )
    p.add_argument("--exact", action="store_true", help="use the event-driven reference solver")
    p.add_argument("--out", type=out_folder, default="out/simulate",
                   help="output folder (default out/simulate)")
    p.add_argument("--force", action="store_true",
                   help="write into a folder that already holds results (same-named files are replaced)")
    p.set_defaults(func=run)


#: each law's options and their defaults (the paper's law, Fig. 5's passive joint, Fig. 8's force)
LAW_OPTIONS = {
    "active": {"K0": 0.0, "K1": 0.0, "K2": PAPER_K2},
    "passive": {"k0": _FIG5.k0, "k1": _FIG5.k1, "alpha": _FIG5.alpha_deg},
    "constant": {"normal_force": _FIG8.k0},
    "none": {},
}


def law_from_args(args: argparse.Namespace) -> ActiveLaw | PassiveLaw:
    """The joint's law of ``--law`` and its options; an option of another law is refused."""
    for law, options in LAW_OPTIONS.items():
        given = [name for name in options if getattr(args, name) is not None]
        if given and law != args.law:
            flag = "--" + given[0].replace("_", "-")
            raise CLIError(f"{flag} is an option of --law {law}, not of --law {args.law}")
    value = {name: default if getattr(args, name) is None else getattr(args, name)
             for name, default in LAW_OPTIONS[args.law].items()}
    if args.law == "active":
        return ActiveLaw(K0=value["K0"], K1=value["K1"], K2=value["K2"])
    if args.law == "passive":
        return PassiveLaw(k0=value["k0"], k1=value["k1"], alpha_deg=value["alpha"])
    if args.law == "constant":
        force = check.nonnegative("normal-force", value["normal_force"], ACTIVE_GAIN_MAX["K0"], " N")
        return ActiveLaw(K0=force)
    return ActiveLaw()


def describe(law: ActiveLaw | PassiveLaw) -> str:
    if isinstance(law, PassiveLaw):
        return f"passive joint k0={law.k0:g} N, k1={law.k1:g} N/m, alpha={law.alpha_deg:g} deg"
    if law.K1 == 0.0 and law.K2 == 0.0:
        return f"constant normal force {law.K0:g} N" if law.K0 else "free joint (N = 0)"
    return f"active joint K0={law.K0:g} N, K1={law.K1:g} N/m, K2={law.K2:g} N/(m/s)"


def initial_state(text: str | None, n_modes: int) -> np.ndarray | None:
    """``--x0``: ``4 * n_modes`` comma-separated numbers, each within ``check.STATE_MAX``."""
    if text is None:
        return None
    try:
        values = [float(v) for v in text.split(",")]
    except ValueError:
        raise CLIError(f"--x0: expected {4 * n_modes} comma-separated numbers") from None
    if len(values) != 4 * n_modes:
        raise CLIError(f"--x0: expected {4 * n_modes} numbers (4 per mode), got {len(values)}")
    return check.finite_array("x0", values, bound=check.STATE_MAX)


def check_disturbance(params: TwoBeamParams, pulse: Pulse, x0: np.ndarray | None) -> None:
    """Refuse a pulse and initial state that leave too little energy for J (ValueError)."""
    from jointgym.dynamics.model import TwoBeamModel
    from jointgym.dynamics.pulse import check_reference_energy

    model = TwoBeamModel(params)
    G = model.force_vector(pulse.beam, pulse.x)
    state = np.zeros(G.shape[-1]) if x0 is None else x0
    check_reference_energy(model.system(), state, G, pulse.amp, pulse.dur)


#: the solver step is at most this fraction of the shorter of the two beams' fundamental periods
MAX_STEP_FRACTION = 0.05


def check_step(params: TwoBeamParams, dt: float) -> None:
    """Refuse a solver step ``dt`` [s] above ``MAX_STEP_FRACTION`` of the shorter fundamental
    period of the two beams: the modes' flow is exact at any step, but a coarser step does not
    resolve the joint's stick-slip, and its J means nothing."""
    from jointgym.dynamics.model import TwoBeamModel

    dt = check.positive("dt", dt)
    model = TwoBeamModel(params)
    period = 2.0 * np.pi / max(float(model.omega1[0]), float(model.omega2[0]))
    if dt > MAX_STEP_FRACTION * period:
        raise ValueError(f"dt must be at most {MAX_STEP_FRACTION:g} of the beams' shorter fundamental period "
                         f"({period:.3g} s): at most {MAX_STEP_FRACTION * period:.3g} s, got {dt:g}")


def summarize(trajectory: Any, law: ActiveLaw | PassiveLaw, pulse: Pulse, args: argparse.Namespace
              ) -> dict[str, Any]:
    """The content of summary.json; ``ValueError`` if the run produced a number that is not finite."""
    from jointgym.evaluation.metrics import energy_fraction_integral, final_stick_time, time_to_fraction

    t, energy = trajectory.t, trajectory.energy[0]
    energy_ref = float(trajectory.energy_ref[0])
    for name, values in (("energy", energy), ("normal force", trajectory.normal_force[0]),
                         ("state", trajectory.x[0])):
        if not np.all(np.isfinite(values)):
            raise ValueError(f"the run's {name} is not finite (the solver diverged); nothing was written")
    return {
        "law": describe(law),
        "pulse": pulse.spec(),
        "solver": "event-driven" if args.exact else "fixed-step",
        "dt": args.dt,
        "t_end": float(t[-1]),
        "energy_ref": energy_ref,
        "J": float(energy_fraction_integral(t, energy, energy_ref)),
        "final_energy_fraction": float(energy[-1] / energy_ref),
        "t_1pct": float(time_to_fraction(t, energy, energy_ref)),  # NaN (null): never reached
        "stuck_fraction": float(trajectory.stuck[0].mean()),
        "final_stick_time": final_stick_time(t, trajectory.stuck[0]),  # NaN (null): not stuck at the end
        "peak_normal_force": float(trajectory.normal_force[0].max()),
    }


def run(args: argparse.Namespace) -> int:
    params = TwoBeamParams(n_modes=args.modes, k_r=args.kr, zeta=args.zeta, mu=args.mu)
    law = law_from_args(args)
    pulse = Pulse.parse(args.pulse)
    x0 = initial_state(args.x0, args.modes)
    # the solvers and the plots load once the settings are known good: a bad one answers at once
    from jointgym.dynamics.simulate import simulate_two_beam, time_grid
    from jointgym.evaluation.plots import Response, plot_responses
    from jointgym.outfiles import open_output, write_json

    if pulse.amp == 0.0 and (x0 is None or not np.any(x0)):
        raise CLIError("nothing to simulate: the pulse has amp=0 and --x0 is zero")
    check_disturbance(params, pulse, x0)
    check_step(params, args.dt)
    time_grid(args.t_end, args.dt, args.control_period, state_size=4 * params.n_modes)
    check_out_dir(args.out, args.force)  # before the run; created once the run is known good
    trajectory = simulate_two_beam(
        law, pulse, params, x0=x0, t_end=args.t_end, dt=args.dt, exact=args.exact,
        control_period=args.control_period,
    )
    summary = summarize(trajectory, law, pulse, args)
    out = prepare_out_dir(args.out, args.force)
    t = trajectory.t
    columns = np.column_stack([
        t, trajectory.outputs[0, :, 0], trajectory.outputs[0, :, 1], trajectory.theta[0],
        trajectory.theta_dot[0], trajectory.normal_force[0], trajectory.friction_moment[0],
        trajectory.stuck[0].astype(float), trajectory.energy[0],
    ])
    fmt = ["%.6g", "%.9e", "%.9e", "%.9e", "%.9e", "%.9e", "%.9e", "%d", "%.9e"]
    with open_output(out / "trajectory.csv") as handle:
        np.savetxt(handle, columns, delimiter=",", header=HEADER, comments="", fmt=fmt)
    title = describe(law) + (" (event-driven)" if args.exact else f" (dt={args.dt:g} s)")
    plot_responses(
        [Response("", t, trajectory.outputs[0, :, 0], trajectory.theta[0],
                  trajectory.normal_force[0], trajectory.energy[0], trajectory.stuck[0])],
        out / "response.png", title,
    )
    write_json(out / "summary.json", summary)
    print(f"{title}: J = {summary['J']:.4f}, final energy fraction "
          f"{summary['final_energy_fraction']:.3g}, stuck {100 * summary['stuck_fraction']:.1f} % "
          f"of the time -> {', '.join(f'{out}/{name}' for name in OUTPUTS)}")
    return 0
