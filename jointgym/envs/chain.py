"""``jointgym/BeamChain-v0`` and ``jointgym/BeamChainField-v0``: a beam over several spans with a
friction joint at every interior support, several of them semi-active.

## Description

The structure of ``jointgym.dynamics.structure``: ``S`` pinned-pinned spans, joint ``j`` between
spans ``j`` and ``j + 1``, each joint ``active`` (its normal force is one entry of the action),
``passive`` (the paper's Eqs. 6-7), ``locked`` or ``free``. A force pulse hits one span at the
start of each episode; the task is to take the vibration energy out as fast as possible with the
active joints' normal forces. Sticking is exact for all joints at once (the box LCP of
``jointgym.dynamics.lcp_step``).

- ``jointgym/BeamChain-v0``: 4 spans (the paper's ``L1, L2, L1, L2``), 3 active joints, 2 modes per
  span, the modal state observed.
- ``jointgym/BeamChainField-v0``: the same structure with 3 modes per span, 0.5 % modal damping,
  ``mu`` drawn per joint and episode in [0.35, 0.65], a 2 ms actuator lag; it observes per friction
  joint ``theta``, ``theta_dot`` and ``moment`` (the mean friction moment over the period) and one
  accelerometer per span (at 0.25 of the span), with 2 % noise, one control period late; the
  nominal model has 2 modes per span, ``mu = 0.5`` and ``zeta = 0``.

## Action Space

``Box(0, N_max, (n_active,), float32)``: the commanded normal force of each active joint [N], in
joint order; default ``N_max = 500``. Actions outside the box are clipped into it; NaN, inf or a
wrong shape raises ``ValueError`` and changes nothing.

## Observation Space

``Box(-1000, 1000, float32)``. ``obs="full"``: ``x / obs_scale`` (shape ``(2 m,)``, ``m`` the modes
in total), ``obs_scale = sqrt(2 E_s diag(P^-1))`` with ``E_s`` the energy the paper's pulse (25 N
for 10 ms at 0.25 of span 1) leaves with the friction joints free. ``obs="normalized"``, shape
``(2 m + 1,)``: that state seen at the energy ``E_s`` (times ``sqrt(E_s / E)``), then
``log(E / E_ref)``, as on one joint. ``obs="sensors"``: the readings ``sensors`` names, by default
every one: ``theta:j, theta_dot:j, moment:j`` for each friction joint ``j``, then ``acc:s`` for
each span ``s`` (``jointgym.envs.sensors.structure_sensor_names``), each divided by a fixed scale
(``sqrt(2 E_s c P^-1 c)`` for a reading ``c . x``; ``mu r N_max`` for a moment).

## Rewards

Per step ``-(int E dt over the step) / (E_ref T) - force_penalty mean_j (N_j / N_max)^2 dt / T``; with
no penalty the return is ``-J``, ``J = (1 / (E_ref T)) int_0^T E dt`` (docs/design.md), ``E_ref`` the
energy the episode's pulse leaves at its end with the active and passive joints free (locked ones
stay locked). ``reward="difference"`` (``reference=`` a law, default the tuned collocated
``k-law``): the difference to a shadow plant on the same episode, return ``-(J - J_reference)``
(``jointgym.envs.reward``).

## Starting State

At rest with a pulse drawn from ``np_random``: a span from ``spans`` (default all), location
``x_range`` fraction of it, amplitude ``amp_range`` [N], duration ``dur_range`` [s]; or
``disturbance="paper"``. ``reset(options={"pulse": {"beam": s, "x": .., "amp": .., "dur": ..}})``
gives the pulse (``beam`` the span number), ``{"x0": array}`` a start state (no pulse unless
given), ``{"mu": value or per-joint list}`` the friction coefficients.

## Episode End

No termination; truncated when ``t`` reaches ``T`` (default 1 s).

## Info

``t`` [s], ``energy``, ``energy_ref`` [J], ``J``; per joint ``theta`` [rad], ``theta_dot`` [rad/s]
(J,); per active joint ``normal_force`` (applied) and ``normal_force_command`` [N] (nA,); per
friction joint ``friction_moment`` [N m], ``stuck``, ``stuck_fraction``, ``mu`` (nF,).

## Arguments

``params`` (a ``StructureParams``) or its fields (``L``, ``m``, ``EI``,
``n_modes``, ``kinds`` (names or the letters ``A P L F``), ``mu``, ``r``, ``k_r``, ``zeta``,
``passive``: a ``PassiveLaw`` or ``{"k0", "k1", "alpha"}`` as on one joint, for every passive
joint or one each) and the settings of
``ChainEnvConfig``; every one validated (``ValueError`` naming it and its range).
``render_mode = None | "rgb_array"``: the spans' deflected shape, each joint (an active one sized by
its normal force, coloured by stick or slip) and the pulse (``jointgym.envs.render``).
"""

from __future__ import annotations

from typing import Any

from gymnasium.vector import AutoresetMode

from jointgym.envs.base import BatchedSingleEnv, BatchedVectorEnv
from jointgym.envs.reward import make_batch
from jointgym.envs.structure_batch import make_chain_batch


class ChainEnv(BatchedSingleEnv):
    """``jointgym/BeamChain-v0`` (module docstring); infos hold Python floats and, per joint,
    float arrays."""

    def __init__(self, render_mode: str | None = None, **kwargs: Any) -> None:
        super().__init__(make_batch(make_chain_batch, 1, kwargs), render_mode=render_mode)


class ChainVectorEnv(BatchedVectorEnv):
    """``num_envs`` chain environments as one batched numpy implementation
    (``gymnasium.make_vec("jointgym/BeamChain-v0", num_envs=1024)``)."""

    def __init__(self, num_envs: int = 1, render_mode: str | None = None, **kwargs: Any) -> None:
        mode = kwargs.pop("autoreset_mode", AutoresetMode.NEXT_STEP)
        super().__init__(make_batch(make_chain_batch, num_envs, kwargs), render_mode, autoreset_mode=mode)
