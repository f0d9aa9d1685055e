"""``jointgym/TwoBeam-v0``: two flexible beams joined by a semi-active friction joint.

## Description

Two pinned-pinned Euler-Bernoulli beams (spans ``L1 = 1 m`` and ``L2 = 1.8 m``) share a support
at which a revolute joint connects them (Fig. 3 of the paper, Eqs. 9-23). The joint transmits a
friction moment of at most ``mu r N``, ``N`` being the normal force pressed on its friction
interface, which the agent sets. A force pulse hits one beam at the start of each episode; the
task is to take the vibration energy out of the structure as fast as possible. A friction joint
can only dissipate: too little force lets the beams ring, too much locks the joint (a stuck joint
dissipates nothing). The paper's best law is ``N = K2 r |theta_dot|`` with ``K2 = 6000 N/(m/s)``.

The model has ``n_modes`` mass-normalised modes per beam; the state is
``x = [a_1..a_n, b_1..b_n, a_1'..a_n', b_1'..b_n']`` (Eq. 18). Sticking is exact (set-valued
friction, locked-joint dynamics of Eq. 31). Each control period ``dt`` is integrated with
``substeps`` steps of the batched zero-order-hold solver (``jointgym.dynamics``), the command held.

## Action Space

``Box(0, N_max, (1,), float32)``: the commanded normal force [N], default ``N_max = 500``.
Actions outside the box are clipped into it; NaN, inf or a shape other than ``(1,)`` raises
``ValueError`` and leaves the state unchanged. With ``actuator_tau > 0`` the applied force follows
the command through a first-order lag ``tau dN/dt = N_cmd - N`` (exact per solver step).

## Observation Space

``Box(-1000, 1000, float32)`` (readings are of order one; the bound only says finite). Scales come
from ``E_s``, the energy the paper's pulse leaves with the joint free (``energy_scale``, 0.0750 J
for the paper's parameters): a quantity ``c . x`` is divided by
``sqrt(2 E_s c^T P^-1 c)``, the largest value it can take at energy ``E_s`` (``P`` the energy
matrix), so readings are of order one for the default pulses (up to about 4 for the largest).

- ``obs="full"`` (default), shape ``(4 n,)``: ``x / obs_scale`` (``obs_scale`` is an attribute).
- ``obs="normalized"``, shape ``(4 n + 1,)``: ``(x / obs_scale) * sqrt(E_s / E)``, a direction of
  unit energy (every entry in [-1, 1]; the linear dynamics look the same at every amplitude),
  then ``log(E / E_ref)``. ``E`` is floored at ``1e-12 E_ref``.
- ``obs="sensors"``, shape ``(len(sensors),)``: physical readings (``sensors``), by default the
  collocated ``y1 = w1(0.25 L1)``, ``y2 = w2(0.75 L2)``, ``theta`` and their rates, each divided
  by a fixed scale: its peak after the paper's pulse with the joint free or locked
  (``jointgym.envs.sensors``).

``obs_noise`` adds zero-mean Gaussian noise of that standard deviation (observation units) to
every entry, drawn from the environment's ``np_random``.

## Rewards

Per step ``-(int E dt over the step) / (E_ref T) - force_penalty (N_cmd / N_max)^2 dt / T``,
the integral taken with the trapezoidal rule over the solver steps. With no penalty the return of
an episode is exactly ``-J``, the benchmark metric ``J = (1 / (E_ref T)) int_0^T E dt``
(docs/design.md; ``E`` the stored energy, ``E_ref`` the energy the same pulse leaves with the joint
free). Rewards lie in ``[-dt/T * E/E_ref, 0]``; a free joint scores about ``J = 1``.

``reward="difference"`` (``reference=`` a law, default the task's tuned ``k-law``) makes the reward
the difference to a shadow plant on the same episode under that law: the return is
``-(J - J_reference)`` and ``info["J_reference"]`` the shadow's ``J`` (``jointgym.envs.reward``).

## Starting State

At rest (``x = 0``, joint slipping-free) with a disturbance pulse starting at ``t = 0``: by
default drawn from ``np_random`` at every reset (a beam from ``spans``, location ``x_range``
fraction of the span, amplitude ``amp_range`` [N], duration ``dur_range`` [s]); with
``disturbance="paper"`` the paper's pulse (beam 1, ``0.25 L1``, 25 N, 10 ms) every episode.
``reset(options=...)`` overrides:

- ``{"pulse": {"beam": 1, "x": 0.25, "amp": 25, "dur": 0.01}}``: this pulse (missing keys take
  the paper's values; ``amp = 0`` means no pulse);
- ``{"x0": array (4 n,)}``: start from this modal state. With ``x0`` and no ``pulse`` there is
  **no pulse** (free decay from ``x0``); give both for both;
- ``{"mu": 0.3}``: the friction coefficient of this episode, in ``[0, 10]``, or one per
  environment of a vector env (``None`` entries drawn; else drawn from ``mu_range``, else the
  model's).

A scenario with no energy at all (no pulse and ``x0 = 0``) raises ``ValueError``.

## Episode End

No termination. Truncated when ``t`` reaches ``T`` (default 1 s), after ``max_episode_steps =
round(T / dt)`` steps (1000 by default); the environment does this itself, so it holds for any
``T`` and in the vector environment.  ``env.spec.max_episode_steps`` reports that number (for
Gymnasium's and sb3-contrib's time wrappers). A ``step`` after the truncating one raises
``gymnasium.error.ResetNeeded`` until ``reset``. The vector environment's ``autoreset_mode``
(``NEXT_STEP``, ``SAME_STEP``, ``DISABLED``) and its seeding are described in
``BatchedVectorEnv``.

## Info

Every ``reset`` and ``step``: ``t`` (end of the step) [s], ``theta`` [rad], ``theta_dot``
[rad/s], ``y1``, ``y2`` [m], ``energy`` [J], ``energy_ref`` [J], ``normal_force`` (applied over
the last solver step, after clipping and lag) [N], ``normal_force_command`` [N],
``friction_moment`` [N m], ``stuck`` (at the end of the step), ``J`` (so far), ``stuck_fraction``
(fraction of the step's solver steps that ended stuck), ``mu``. Python floats and bools here;
arrays (num_envs,) in the vector environment.

## Arguments

``gymnasium.make("jointgym/TwoBeam-v0", **kwargs)``; every argument is validated (``ValueError``
naming it and its allowed range):

- ``n_modes``: modes per beam (default 1, the paper's; ``None`` keeps ``params``'s);
- ``params``: a ``TwoBeamParams``; ``m1, m2`` [kg/m], ``L1, L2`` [m], ``EI1, EI2`` [N m^2],
  ``mu``, ``r`` [m], ``k_r`` [N m/rad], ``zeta`` override single fields (defaults: the paper's);
- ``N_max = 500`` [N]; ``dt = 1e-3`` [s]; ``substeps = 10`` solver steps per ``dt`` (0.1 ms: the
  trajectory error stays within 0.5 % of the peak for the paper's pulse under constant, K2-law,
  random and bang-bang forces; ``benchmarks/env_substeps.py``); ``T = 1`` [s];
- ``obs = "full" | "normalized" | "sensors"``; ``sensors``: the readings of ``obs="sensors"``
  from the catalogue of ``jointgym.envs.sensors`` (``theta``, ``theta_dot``, ``moment``,
  ``disp:B:X``, ``vel:B:X``, ``acc:B:X``); ``obs_noise = 0`` (at most 10); ``obs_delay = 0``
  (whole control periods; zeros until the episode has that many steps);
- ``model_modes``: modes per beam of ``env.unwrapped.nominal_model`` (default ``n_modes``);
- ``disturbance = "random" | "paper"``; ``spans = (1, 2)`` (or ``beams``, the same setting: the
  beams pulses hit, as on every structure); ``x_range = (0.1, 0.9)``;
  ``amp_range = (5, 50)`` [N]; ``dur_range = (0.002, 0.02)`` [s];
- ``mu_range = None``: a ``(low, high)`` pair draws the friction coefficient uniformly per episode
  (the paper's conclusion asks for control that adapts as friction varies);
- ``actuator_tau = 0`` [s]: first-order lag of the applied normal force;
- ``force_penalty = 0``: weight of the normal-force penalty in the reward;
- ``passive = None``: ``{"k0": N, "k1": N/m, "alpha": deg}`` makes the plant the paper's passive
  joint (Eqs. 6-7); actions are then ignored (and not penalised);
- ``render_mode = None | "rgb_array"``: the beams' deflected shape, the joint and the force.

## Version History

- v0: initial version. The realistic tasks ``jointgym/TwoBeamSensors-v0`` and
  ``jointgym/TwoBeamField-v0`` are this environment with the settings of
  ``jointgym.envs.tasks``; every setting is in ``env.unwrapped.config``.
"""

from __future__ import annotations

from typing import Any

from gymnasium.vector import AutoresetMode

from jointgym.envs.base import BatchedSingleEnv, BatchedVectorEnv
from jointgym.envs.batched import JointBatch
from jointgym.envs.config import DEFAULT_SUBSTEPS, two_beam_config
from jointgym.envs.reward import make_batch

__all__ = ["DEFAULT_SUBSTEPS", "TwoBeamEnv", "TwoBeamVectorEnv", "make_two_beam_batch"]


def make_two_beam_batch(num_envs: int, **kwargs: Any) -> JointBatch:
    """The batch behind both two-beam environments (arguments as in the module docstring)."""
    return JointBatch(two_beam_config(**kwargs), num_envs)


class TwoBeamEnv(BatchedSingleEnv):
    """``jointgym/TwoBeam-v0`` (see the module docstring for spaces, reward and arguments)."""

    def __init__(self, render_mode: str | None = None, **kwargs: Any) -> None:
        super().__init__(make_batch(make_two_beam_batch, 1, kwargs), render_mode=render_mode)


class TwoBeamVectorEnv(BatchedVectorEnv):
    """``num_envs`` copies of ``jointgym/TwoBeam-v0`` as one batched numpy implementation;
    ``gymnasium.make_vec("jointgym/TwoBeam-v0", num_envs=1024)`` returns it. Same arguments as
    ``TwoBeamEnv``; ``reset`` options may give one ``pulse`` dict per environment (a list,
    ``None`` entries drawn), ``x0`` as ``(num_envs, s)``, ``mu`` per environment, and
    ``reset_mask`` (bool array) to reset only some environments. ``autoreset_mode``
    (``gymnasium.vector.AutoresetMode``, default ``NEXT_STEP``): see
    ``BatchedVectorEnv``."""

    def __init__(self, num_envs: int = 1, render_mode: str | None = None, **kwargs: Any) -> None:
        mode = kwargs.pop("autoreset_mode", AutoresetMode.NEXT_STEP)
        super().__init__(make_batch(make_two_beam_batch, num_envs, kwargs), render_mode, autoreset_mode=mode)
