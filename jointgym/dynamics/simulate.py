"""Run a joint law on a model with either solver and record the trajectory.

This is what ``jointgym simulate`` and ``jointgym paper`` call; the environments and the
evaluator step the same ``JointCore``.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from jointgym.dynamics import validation as check
from jointgym.dynamics.core import JointCore, reference_energy
from jointgym.dynamics.event_driven import simulate_exact
from jointgym.dynamics.joints import JointLaw, PassiveLaw
from jointgym.dynamics.model import (
    LinearJointSystem,
    TwoBeamModel,
    sdof_force_vector,
    sdof_system,
)
from jointgym.dynamics.paper_values import PAPER_ACTIVE_LAW
from jointgym.dynamics.params import SDOFParams, TwoBeamParams
from jointgym.dynamics.pulse import PAPER_PULSE, Pulse


@dataclass
class Trajectory:
    """Samples of one or a batch of runs on the grid ``t`` (one sample per solver step).

    Arrays are (E, K) for E runs and K samples (``x`` is (E, K, s)). ``normal_force`` and
    ``friction_moment`` at sample k are the values applied from ``t_k`` on (the last sample repeats
    the last step's). ``outputs`` holds ``y1, y2`` [m] for the two-beam model, ``x`` for the SDOF
    joint. ``energy_ref`` is ``E_ref`` of each run [J].
    """

    t: np.ndarray
    x: np.ndarray
    outputs: np.ndarray
    theta: np.ndarray
    theta_dot: np.ndarray
    normal_force: np.ndarray
    friction_moment: np.ndarray
    stuck: np.ndarray
    energy: np.ndarray
    energy_ref: np.ndarray
    work_friction: np.ndarray


def _run_fixed_step(
    system: LinearJointSystem,
    laws: Sequence[JointLaw],
    G: np.ndarray,
    amp: np.ndarray,
    dur: np.ndarray,
    x0: np.ndarray,
    n_steps: int,
    h: float,
    control_every: int,
    energy_ref: np.ndarray,
) -> dict[str, np.ndarray]:
    E, s = x0.shape
    passive = laws[0] if isinstance(laws[0], PassiveLaw) else None
    core = JointCore(system, h, E, passive=passive)
    core.reset(np.arange(E), x0, G, amp, dur, np.full(E, system.mu), energy_ref)
    gains = np.array([[law.K0, law.K1, law.K2] for law in laws]) if passive is None else None
    r = system.r
    xs = np.empty((E, n_steps + 1, s))
    stuck = np.zeros((E, n_steps + 1), dtype=bool)
    normal_force = np.zeros((E, n_steps + 1))
    friction = np.zeros((E, n_steps + 1))
    work = np.zeros((E, n_steps + 1))
    xs[:, 0] = core.x
    command = np.zeros(E)
    for k in range(n_steps):
        if gains is not None and k % control_every == 0:
            theta, theta_dot = core.joint_state()
            command = gains[:, 0] + r * (gains[:, 1] * np.abs(theta) + gains[:, 2] * np.abs(theta_dot))
        result = core.advance(command, 1)
        xs[:, k + 1] = core.x
        stuck[:, k + 1] = core.stuck
        normal_force[:, k] = result.normal_force
        friction[:, k] = result.friction_moment
        work[:, k + 1] = work[:, k] + result.friction_work
    normal_force[:, -1] = normal_force[:, -2] if n_steps else 0.0
    friction[:, -1] = friction[:, -2] if n_steps else 0.0
    energy = core.stored_energy(xs)
    return dict(x=xs, stuck=stuck, normal_force=normal_force, friction_moment=friction,
                energy=energy, work_friction=work)


#: the most solver steps of one run, and the most recorded state entries of a batch (runs x samples
#: x state size, 400 MB of float64): beyond, a run takes hours or the memory of the machine
MAX_STEPS = 10_000_000
MAX_SAMPLE_ENTRIES = 50_000_000
#: the most work of one run, solver steps x (STEP_OVERHEAD + state size^2): about two minutes here
#: (a step costs about 40 us plus 0.27 us per squared state entry)
MAX_WORK = 4e8
STEP_OVERHEAD = 150


def time_grid(t_end: float, dt: float, control_period: float | None = None,
              state_size: int | None = None) -> tuple[int, int]:
    """Validate the time grid of a run: the number of solver steps ``round(t_end / dt)`` and the
    steps per control period; ``ValueError`` naming the bad value otherwise.

    :param t_end: simulated time [s], > 0 and >= dt, at most ``MAX_STEPS`` steps of ``dt``
    :param dt: solver step [s], > 0
    :param control_period: sampling period of an active law [s], a multiple of ``dt`` (or None)
    :param state_size: the model's state entries ``s``: the steps times ``STEP_OVERHEAD + s^2``
        are at most ``MAX_WORK`` (a run of minutes, not hours)
    """
    t_end = check.positive("t_end", t_end)
    dt = check.positive("dt", dt)
    steps = t_end / dt
    if steps > MAX_STEPS:
        raise ValueError(f"t_end / dt must be at most {MAX_STEPS:g} steps, got t_end={t_end:g} s and "
                         f"dt={dt:g} s ({steps:.3g} steps)")
    if state_size is not None and steps * (STEP_OVERHEAD + state_size**2) > MAX_WORK:
        most = MAX_WORK / (STEP_OVERHEAD + state_size**2)
        raise ValueError(f"t_end / dt must be at most {most:.3g} steps with a state of {state_size} entries "
                         f"(a run of minutes), got t_end={t_end:g} s and dt={dt:g} s ({steps:.3g} steps): "
                         "shorten t_end, coarsen dt or take fewer modes")
    n_steps = int(round(steps))
    if n_steps < 1:
        raise ValueError(f"t_end must be at least dt ({dt:g} s), got {t_end:g}")
    control_every = 1
    if control_period is not None:
        control_period = check.positive("control_period", control_period, dt, t_end, " s (dt to t_end)")
        control_every = int(round(control_period / dt))
        if control_every < 1 or abs(control_every * dt - control_period) > 1e-9 * control_period:
            raise ValueError(f"control_period must be a multiple of dt ({dt:g} s), got {control_period:g}")
    return n_steps, control_every


def run_law(
    system: LinearJointSystem,
    base_system: LinearJointSystem,
    laws: Sequence[JointLaw],
    G: np.ndarray,
    amp: np.ndarray,
    dur: np.ndarray,
    x0: np.ndarray,
    outputs: np.ndarray,
    t_end: float,
    dt: float,
    exact: bool = False,
    control_period: float | None = None,
) -> Trajectory:
    """Simulate a batch of runs of one linear model, one joint law per run.

    :param system: the model including the laws' linear stiffness (the same for every run)
    :param base_system: the model with the joint free, for ``E_ref``
    :param laws: one law per run; active laws are evaluated every ``control_period`` and held,
        passive laws every solver step (they are the plant)
    :param G, amp, dur: force vectors (E, s), amplitudes [N] and durations [s] of the pulses
    :param x0: initial states (E, s)
    :param outputs: output matrix, rows map a state to a measured output
    :param t_end: simulated time [s]
    :param dt: solver step and sampling interval [s]
    :param exact: use the event-driven solver (sampled every ``dt``) instead
    :param control_period: sampling period of an active law [s], a multiple of ``dt`` (default dt)
    """
    n_steps, control_every = time_grid(t_end, dt, control_period)
    x0 = np.atleast_2d(np.asarray(x0, dtype=float))
    entries = x0.shape[0] * (n_steps + 1) * x0.shape[1]
    if entries > MAX_SAMPLE_ENTRIES:
        raise ValueError(f"runs x samples x state size must be at most {MAX_SAMPLE_ENTRIES:g}, got "
                         f"{entries:g}: shorten t_end, raise dt or run fewer modes")
    G = np.atleast_2d(G)
    amp = np.atleast_1d(np.asarray(amp, dtype=float))
    dur = np.atleast_1d(np.asarray(dur, dtype=float))
    energy_ref = reference_energy(base_system, x0, G, amp, dur)
    t = np.arange(n_steps + 1) * dt
    if exact:
        if control_every != 1:
            raise ValueError("control_period applies to the fixed-step solver only (not --exact)")
        runs = [
            simulate_exact(system, law, G[e], float(amp[e]), float(dur[e]), x0[e], t[-1], t)
            for e, law in enumerate(laws)
        ]
        fields = dict(
            x=np.stack([run.x for run in runs]),
            stuck=np.stack([run.stuck for run in runs]),
            normal_force=np.stack([run.normal_force for run in runs]),
            friction_moment=np.stack([run.friction_moment for run in runs]),
            energy=np.stack([run.energy for run in runs]),
            work_friction=np.stack([run.work_friction for run in runs]),
        )
    else:
        fields = _run_fixed_step(system, laws, G, amp, dur, x0, n_steps, dt, control_every,
                                 energy_ref)
    x = fields["x"]
    return Trajectory(
        t=t, outputs=x @ outputs.T, theta=x @ system.D1, theta_dot=x @ system.D2,
        energy_ref=energy_ref, **fields,
    )


def _initial_states(x0: np.ndarray, n_runs: int, size: int) -> np.ndarray:
    """``x0`` as (n_runs, size): one state for every run or one per run; ValueError otherwise."""
    x0 = check.finite_array("x0", x0, bound=check.STATE_MAX)
    if x0.shape not in ((size,), (1, size), (n_runs, size)):
        raise ValueError(f"x0 must have shape ({size},) or ({n_runs}, {size}), got {x0.shape}")
    return np.array(np.broadcast_to(x0, (n_runs, size)))


def _joint_stiffness(laws: Sequence[JointLaw], r: float) -> float:
    stiffness = {law.linear_stiffness(r) for law in laws}
    kinds = {type(law) for law in laws}
    if len(kinds) > 1 or (PassiveLaw in kinds and len(set(laws)) > 1):
        raise ValueError("a batch of runs must share one law type (and one passive law)")
    return stiffness.pop()


def simulate_two_beam(
    law: JointLaw | Sequence[JointLaw] | None = None,
    pulse: Pulse | Sequence[Pulse] = PAPER_PULSE,
    params: TwoBeamParams | None = None,
    x0: np.ndarray | None = None,
    t_end: float = 1.0,
    dt: float = 1e-4,
    exact: bool = False,
    control_period: float | None = None,
) -> Trajectory:
    """Simulate the two-beam system (Eqs. 9-23); a sequence of laws or pulses runs as a batch.

    ``x0`` is the initial modal state (Eq. 18) [m sqrt(kg), m sqrt(kg)/s], default zero; the
    default law is the paper's best active law, ``K2 = 6000 N/(m/s)`` (Fig. 11).
    """
    law = PAPER_ACTIVE_LAW if law is None else law
    model = TwoBeamModel(params)
    laws = list(law) if isinstance(law, Sequence) else [law]
    pulses = list(pulse) if isinstance(pulse, Sequence) else [pulse]
    E = max(len(laws), len(pulses))
    if len(laws) == 1:
        laws = laws * E
    if len(pulses) == 1:
        pulses = pulses * E
    if len(laws) != E or len(pulses) != E:
        raise ValueError("law and pulse sequences must have the same length (or length 1)")
    s = 4 * model.n
    if x0 is None:
        x0 = np.zeros((E, s))
    x0 = _initial_states(x0, E, s)
    system = model.system(_joint_stiffness(laws, model.params.r))
    G = model.force_vector(np.array([p.beam for p in pulses]), np.array([p.x for p in pulses]))
    return run_law(
        system, model.system(), laws, G, np.array([p.amp for p in pulses]),
        np.array([p.dur for p in pulses]), x0, model.output_matrix(), t_end, dt, exact,
        control_period,
    )


def simulate_sdof(
    law: JointLaw | Sequence[JointLaw],
    x0: Sequence[float] | np.ndarray,
    params: SDOFParams | None = None,
    force: tuple[float, float] = (0.0, 0.0),
    t_end: float = 1.0,
    dt: float = 1e-4,
    exact: bool = False,
) -> Trajectory:
    """Simulate the SDOF joint (Eq. 1) from ``x0 = [x, x_dot]`` (or a batch (E, 2)).

    :param force: a force pulse ``(amplitude [N], duration [s])`` on the mass
    """
    params = params if params is not None else SDOFParams()
    laws = list(law) if isinstance(law, Sequence) else [law]
    x0 = check.finite_array("x0", np.atleast_2d(np.asarray(x0, dtype=float)))
    if len(laws) == 1:
        laws = laws * len(x0)
    E = len(laws)
    x0 = _initial_states(x0, E, 2)
    system = sdof_system(params, _joint_stiffness(laws, 1.0))
    G = np.tile(sdof_force_vector(params), (E, 1))
    return run_law(
        system, sdof_system(params), laws, G, np.full(E, force[0]), np.full(E, force[1]), x0,
        np.array([[1.0, 0.0]]), t_end, dt, exact,
    )
