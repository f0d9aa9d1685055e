"""The batched logic shared by every jointgym environment.

``JointBatch`` holds one ``JointCore`` for ``num_envs``
environments on the plant a ``JointEnvConfig`` describes, and does what
an environment does apart from the Gymnasium/SB3 plumbing: it resets environments with episodes
drawn by ``draw_episodes``, advances them by one control period, and
turns the kernel's outputs into observations, rewards and infos (``JointBatch._settle`` is the
one place for both the batched and the one-environment path). The single environments are a batch
of one on this code (``JointBatch.step_one`` returns Python values) and the vector environment
and the SB3 adapter a batch of many (``JointBatch.step``); the compiled kernel advances each
environment on its own, so all three give the same trajectory for the same scenario and actions.

A ``Plant`` says what the batch simulates: the two-beam system or the SDOF joint, with the
active joint (the action is the normal force) or the paper's passive joint (actions ignored).
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numpy as np

from jointgym.dynamics import validation as check
from jointgym.dynamics.core import (
    OUT_APPLIED,
    OUT_ENERGY,
    OUT_FRICTION,
    OUT_INTEGRAL,
    OUT_MOMENT_SUM,
    OUT_ROWS,
    OUT_STUCK,
    JointCore,
    reference_energy,
)
from jointgym.dynamics.fixed_step import flow, row_products
from jointgym.dynamics.joints import PassiveLaw
from jointgym.dynamics.model import (
    LinearJointSystem,
    OneJointStructure,
    TwoBeamModel,
    sdof_force_vector,
    sdof_system,
)
from jointgym.dynamics.params import SDOFParams, TwoBeamParams
from jointgym.dynamics.pulse import PAPER_PULSE
from jointgym.envs.batch_base import NominalModel, StructureBatch, check_batch_size
from jointgym.envs.config import JointEnvConfig
from jointgym.envs.episodes import Episodes, pulse_arrays
from jointgym.envs.sensors import (
    OUTPUT_POINTS,
    SensorRows,
    energy_scales,
    free_response_scales,
    readings,
    sensor_rows,
)

#: keys of every info dict after ``t`` and the plant's outputs, in this order
INFO_KEYS = (
    "energy",
    "energy_ref",
    "normal_force",
    "normal_force_command",
    "friction_moment",
    "stuck",
    "J",
    "stuck_fraction",
    "mu",
)


@dataclass(frozen=True)
class Plant:
    """What a batch simulates.

    :param kind: ``"two-beam"`` or ``"sdof"``
    :param params: the physical parameters
    :param model: the two-beam model (``None`` for the SDOF joint)
    :param system: the linear model the solver steps, with the passive law's linear stiffness
    :param base_system: the model with the joint free, for ``E_ref``
    :param passive: the passive joint's law when the plant is the passive joint, else ``None``
    :param force_vector: ``G`` of unit forces ``(beams, fractions) -> (n, s)``
    :param output_rows: rows giving the plant's info outputs, (p, s)
    :param output_names: their names (``theta, theta_dot, y1, y2`` or ``x, x_dot``)
    """

    kind: str
    params: TwoBeamParams | SDOFParams
    model: TwoBeamModel | None
    system: LinearJointSystem
    base_system: LinearJointSystem
    passive: PassiveLaw | None
    force_vector: Callable[[np.ndarray, np.ndarray], np.ndarray]
    output_rows: np.ndarray
    output_names: tuple[str, ...]


def two_beam_plant(config: JointEnvConfig) -> Plant:
    """The paper's two-beam system of ``config.params`` (with its passive joint, if any)."""
    params = config.params
    law = config.passive
    model = TwoBeamModel(params)
    stiffness = law.linear_stiffness(params.r) if law is not None else 0.0
    system = model.system(stiffness)
    return Plant(
        kind="two-beam",
        params=params,
        model=model,
        system=system,
        base_system=model.system(),
        passive=law,
        force_vector=model.force_vector,
        output_rows=np.vstack([system.D1, system.D2, model.output_matrix()]),
        output_names=("theta", "theta_dot", "y1", "y2"),
    )


def sdof_plant(config: JointEnvConfig) -> Plant:
    """The SDOF joint of Eqs. 1 and 5 with ``config.params`` (with its passive joint, if any)."""
    params = config.params
    law = config.passive
    stiffness = law.linear_stiffness(1.0) if law is not None else 0.0
    G = sdof_force_vector(params)

    def force_vector(beam: np.ndarray, fraction: np.ndarray) -> np.ndarray:
        return np.tile(G, (np.size(beam), 1))

    return Plant(
        kind="sdof",
        params=params,
        model=None,
        system=sdof_system(params, stiffness),
        base_system=sdof_system(params),
        passive=law,
        force_vector=force_vector,
        output_rows=np.eye(2),
        output_names=("x", "x_dot"),
    )


def build_plant(config: JointEnvConfig) -> Plant:
    """The plant ``config`` describes."""
    return two_beam_plant(config) if config.plant_kind == "two-beam" else sdof_plant(config)


class JointBatch(StructureBatch):
    """``num_envs`` environments of one ``JointEnvConfig``, as arrays (settings documented in
    the environments' docstrings; the config validated them)."""

    def __init__(self, config: JointEnvConfig, num_envs: int) -> None:
        if not isinstance(config, JointEnvConfig):
            raise ValueError(f"config must be a JointEnvConfig, got {type(config).__name__}")
        super().__init__(config, num_envs)
        E = self.num_envs
        self.plant = plant = build_plant(config)
        check_batch_size(self.num_envs, plant.system.size)  # before the solver is built
        self.force_shape = (E,)
        self.n_active = 1
        self.system, self.model, self.passive = plant.system, plant.model, plant.passive
        # as the controllers see it: the joint active (a passive plant ignores their commands)
        self.structure = OneJointStructure(plant.system)
        self.encoder_names = (("theta", "theta_dot") if plant.kind == "two-beam" else ("x", "x_dot"),)
        self.state_size = s = plant.system.size
        # Scales: the largest value a coordinate (or reading) can take while the system holds the
        # energy E_s that the paper's pulse leaves with the joint free: sqrt(2 E_s c P^-1 c).
        paper = pulse_arrays([PAPER_PULSE])
        G = plant.force_vector(paper[0], paper[1])
        self.energy_scale = float(
            reference_energy(plant.base_system, np.zeros((1, s)), G, paper[2], paper[3])[0]
        )
        self.obs_scale = energy_scales(self.energy_scale, plant.system.P)
        #: the scale of each of the plant's outputs (``theta, theta_dot, y1, y2`` or ``x, x_dot``)
        self.output_scale = energy_scales(self.energy_scale, plant.system.P, plant.output_rows)
        self.readings: SensorRows | None = None
        if config.obs == "sensors":
            names = config.sensor_names
            unscaled = sensor_rows(names, plant.kind, plant.system, plant.model)
            x_start = flow(plant.base_system.A, paper[3], None, paper[2][:, None] * G)[0]
            steps = self.max_episode_steps
            scale = free_response_scales(unscaled, plant.base_system, x_start, self.dt, steps)
            self.readings = sensor_rows(names, plant.kind, plant.system, plant.model, scale)
            self._sensor_matrix = np.ascontiguousarray((self.readings.C / self.readings.scale[:, None]).T)
        self._readings_need_step = self.readings is not None and not self.readings.state_linear
        # the kernel writes the observation itself when it is linear in x, noise-free and on time
        self._plain_obs = (
            (config.obs == "full" or (self.readings is not None and not self._readings_need_step))
            and not self.obs_noise
            and not self._delay
        )
        if self._plain_obs:
            full = config.obs == "full"
            obs_rows = np.eye(s) if full else self.readings.C
            obs_divisors = self.obs_scale if full else self.readings.scale
        else:
            obs_rows = obs_divisors = None
        # readings with moment or pulse terms: the kernel gives their state part as output rows
        output_rows = plant.output_rows
        n_plant = len(plant.output_names)
        self._reading_rows = slice(OUT_ROWS + n_plant, OUT_ROWS + n_plant)
        if self._readings_need_step:
            output_rows = np.vstack([output_rows, self.readings.C])
            self._reading_rows = slice(OUT_ROWS + n_plant, OUT_ROWS + n_plant + len(self.readings.names))
        self.core = JointCore(
            plant.system,
            self.dt / self.substeps,
            E,
            passive=plant.passive,
            actuator_tau=config.actuator_tau,
            output_rows=output_rows,
            obs_rows=obs_rows,
            obs_divisors=obs_divisors,
        )
        self._no_command = np.zeros(E)
        self._output_matrix = np.ascontiguousarray(plant.output_rows.T)
        self._n_outputs = len(plant.output_names)
        self.info_keys = ("t", *plant.output_names, *INFO_KEYS)
        self.command = np.zeros(E)
        self._command_one = np.zeros(1)
        self._mu = self.core.mu.copy()  # contiguous; changes only at reset
        # the pulse's direct term on each reading (acc) at full amplitude, per environment
        self._pulse_readings = np.zeros((E, len(self.readings.names) if self.readings else 0))
        self._accelerometers = None
        if plant.kind == "two-beam":
            names = tuple(f"acc:{beam}:{fraction}" for beam, fraction in OUTPUT_POINTS)
            self._accelerometers = sensor_rows(names, plant.kind, plant.system, plant.model)
            self._pulse_accel = np.zeros((E, 2))
        self._start_channel()

    @property
    def nominal_model(self) -> NominalModel:
        """The model a model-based controller may use (``NominalModel``)."""
        if self._nominal is None:
            config, plant = self.config, self.plant
            stiffness = plant.passive.linear_stiffness(plant.system.r) if plant.passive is not None else 0.0
            if plant.kind == "two-beam":
                params = config.params.with_(n_modes=config.model_modes, mu=config.nominal_mu, zeta=0.0)
                model = TwoBeamModel(params)
                system = model.system(stiffness)
            else:
                p = config.params
                model = None
                system = sdof_system(SDOFParams(m=p.m, c=p.c, k=p.k, mu=config.nominal_mu), stiffness)
            rows = None
            if self.readings is not None:
                rows = sensor_rows(self.readings.names, plant.kind, system, model, self.readings.scale)
            self._nominal = NominalModel(system, model, rows, self.obs_scale, config)
        return self._nominal

    # -- actions ----------------------------------------------------------------------------------
    def normal_force_one(self, action: Any) -> float:
        """``normal_force`` for a batch of one, as a Python float (the same checks and clip)."""
        if type(action) is np.ndarray and action.shape == (1,) and action.dtype.kind == "f":
            value = float(action[0])
        else:
            array = check.real_array("action", action, f"a normal force in [0, {self.N_max:g}] N")
            if array.shape != (1,):
                raise ValueError(f"action must have shape (1,) (normal force [N]), got shape {array.shape}")
            value = float(array[0])
        if not math.isfinite(value):
            raise ValueError(f"action must be finite (no NaN or inf); allowed range [0, {self.N_max:g}] N")
        return min(max(value, 0.0), self.N_max)

    # -- reset ------------------------------------------------------------------------------------
    def force_vectors(self, beam: np.ndarray, fraction: np.ndarray) -> np.ndarray:
        return self.plant.force_vector(beam, fraction)

    def reference_energy(self, x0: np.ndarray, G: np.ndarray, amp: np.ndarray, dur: np.ndarray) -> np.ndarray:
        return reference_energy(self.plant.base_system, x0, G, amp, dur)

    @property
    def free_system(self) -> LinearJointSystem:
        return self.plant.base_system

    def _start(self, index: np.ndarray, episodes: Episodes, G: np.ndarray, energy_ref: np.ndarray) -> None:
        mu = episodes.mu[:, 0]
        self.core.reset(index, episodes.x0, G, episodes.amp, episodes.dur, mu, energy_ref)
        self._mu[index] = mu
        if self._readings_need_step:
            self._pulse_readings[index] = episodes.amp[:, None] * row_products(G, self.readings.pulse_rows.T)
        if self._accelerometers is not None:
            self._pulse_accel[index] = episodes.amp[:, None] * row_products(
                G, self._accelerometers.pulse_rows.T
            )

    def _reset_observation(self, index: np.ndarray, rng: np.random.Generator) -> np.ndarray:
        zeros = np.zeros(len(index))
        x = self.core.x[index]
        values = row_products(x, self.readings.C.T) if self._readings_need_step else None
        core = self.core
        terms = (zeros, zeros, zeros)
        return self._observe(index, x, core.energy[index], core.energy_ref[index], terms, rng, values)

    # -- step -------------------------------------------------------------------------------------
    def step(
        self, normal_force: np.ndarray, rng: np.random.Generator
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray, dict[str, np.ndarray]]:
        """Advance every environment by one control period ``dt`` holding ``normal_force`` (E,),
        already validated and clipped (a new array the batch may keep). Returns observations,
        rewards, truncation flags, infos (new arrays every step)."""
        core = self.core
        command = normal_force if self.passive is None else self._no_command.copy()
        obs = np.empty((self.num_envs, self.obs_size), dtype=np.float32) if self._plain_obs else None
        out = core.advance_into(command, self.substeps, obs)
        self.steps += 1
        self._channel.tick()
        self.command = command
        reward, J, values = self._settle(
            out, command, self.J, core.energy_ref.copy(), self._mu.copy(), core.stuck.copy(), self.steps
        )
        self.J = J.copy()
        if obs is None:
            obs = self._observe(
                self._all,
                core.x,
                out[OUT_ENERGY],
                core.energy_ref,
                self._step_terms(out),
                rng,
                out[self._reading_rows].T,
            )
        self._last_obs = obs
        return (
            obs,
            reward,
            self.steps >= self.max_episode_steps,
            dict(zip(self.info_keys, values, strict=True)),
        )

    def step_one(self, normal_force: float, rng: np.random.Generator) -> tuple[np.ndarray, float, bool, dict]:
        """``step`` for a batch of one, with a Python float force and Python values out: the
        same kernel call and the same arithmetic (``_settle``), so the same numbers as in any batch."""
        core = self.core
        command = self._command_one
        command[0] = normal_force if self.passive is None else 0.0
        obs = np.empty((1, self.obs_size), dtype=np.float32) if self._plain_obs else None
        out = core.advance_into(command, self.substeps, obs)
        steps = int(self.steps[0]) + 1
        self.steps[0] = steps
        self._channel.tick()
        self.command[0] = command[0]
        reward, J, values = self._settle(
            out[:, 0].tolist(),
            float(command[0]),
            float(self.J[0]),
            float(core.energy_ref[0]),
            float(self._mu[0]),
            bool(core.stuck[0]),
            steps,
        )
        self.J[0] = J
        if obs is None:
            obs = self._observe(
                self._all,
                core.x,
                core.energy,
                core.energy_ref,
                self._step_terms(out),
                rng,
                out[self._reading_rows].T,
            )
        self._last_obs = obs
        return (
            obs[0],
            float(reward),
            steps >= self.max_episode_steps,
            dict(zip(self.info_keys, values, strict=True)),
        )

    def _settle(
        self, out: Any, command: Any, J_before: Any, energy_ref: Any, mu: Any, stuck: Any, steps: Any
    ) -> tuple[Any, Any, tuple]:
        """The reward, the new ``J`` and the info values (in ``info_keys`` order) from the
        kernel's outputs ``out`` (rows ``OUT_*``: arrays for a batch, Python floats for one
        environment; the same arithmetic either way)."""
        cost = out[OUT_INTEGRAL] / (energy_ref * self.T)  # J = int E dt / (E_ref T)
        J = J_before + cost
        pressed = self.force_penalty and self.passive is None
        reward = self.period_reward(cost, (command / self.N_max) ** 2 if pressed else 0.0)
        outputs = out[OUT_ROWS : OUT_ROWS + self._n_outputs]
        values = (
            steps * self.dt,
            *outputs,
            out[OUT_ENERGY],
            energy_ref,
            out[OUT_APPLIED],
            command,
            out[OUT_FRICTION],
            stuck,
            J,
            out[OUT_STUCK] / self.substeps,
            mu,
        )
        return reward, J, values

    # -- observations and infos -------------------------------------------------------------------
    def _joint_moment(self, friction: np.ndarray) -> np.ndarray:
        """The joint moment over the last solver step: friction plus the passive joint's
        ``Sgn(theta)`` term [N m]."""
        if self.passive is None:
            return friction
        return friction + self.passive.conservative_moment(self.core.x @ self.system.D1, self.system.r)

    def _step_terms(self, out: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """The last solver step's joint moment, the period's mean friction moment and the pulse
        overlap, for readings that are not linear in the state."""
        if not self._readings_need_step:
            return self._no_command, self._no_command, self._no_command
        last = self._joint_moment(out[OUT_FRICTION])
        return last, out[OUT_MOMENT_SUM] / self.substeps, self._pulse_overlap()

    def _observe(
        self,
        index: np.ndarray,
        x: np.ndarray,
        energy: np.ndarray,
        energy_ref: np.ndarray,
        terms: tuple[np.ndarray, np.ndarray, np.ndarray],
        rng: np.random.Generator,
        reading_values: np.ndarray | None = None,
    ) -> np.ndarray:
        """The observations of the environments ``index`` (their states ``x``; ``reading_values``
        the readings' state part ``C x`` where some reading is not linear in the state; ``terms`` the
        last step's moments and pulse overlap): readings, delayed by ``obs_delay`` periods, plus
        noise, as float32."""
        mode = self.obs_mode
        if mode == "sensors":
            if self._readings_need_step:
                last_moment, mean_moment, pulse_overlap = terms
                pulse_term = self._pulse_readings[index] * pulse_overlap[:, None]
                obs = readings(self.readings, reading_values, last_moment, mean_moment, pulse_term)
            else:
                obs = row_products(x, self._sensor_matrix)
        else:
            obs = x / self.obs_scale
            if mode == "normalized":
                obs = self._normalized(obs, energy, energy_ref)
        return self._channel.observe(obs, index, self.steps[index], rng)

    def current_info(self, index: np.ndarray | None = None) -> dict[str, np.ndarray]:
        """The info of the environments ``index`` (default all) as they stand: each entry its own
        array; ``friction_moment`` and ``stuck_fraction`` are 0 (they describe a step)."""
        rows = self._all if index is None else np.asarray(index, dtype=np.int64)
        core = self.core
        outputs = row_products(core.x[rows], self._output_matrix)
        zeros = np.zeros(len(rows))
        values = (
            self.steps[rows] * self.dt,
            *outputs.T,
            core.energy[rows],
            core.energy_ref[rows],
            core.applied_force[rows],
            self.command[rows],
            zeros,
            core.stuck[rows],
            self.J[rows],
            zeros.copy(),
            core.mu[rows],
        )
        return self._info(values)

    def accelerations(self, friction_moment: np.ndarray) -> np.ndarray:
        """Absolute accelerations [m/s^2] at the ``y1, y2`` points (0.25 L1, 0.75 L2) at the end of
        the last step, (E, 2), given that step's ``info["friction_moment"]`` (Eq. 20: the joint
        moment's and the pulse's direct terms included). Two-beam plants only."""
        if self._accelerometers is None:
            raise ValueError("accelerations are defined for the two-beam plant only")
        pulse_term = self._pulse_accel * self._pulse_overlap()[:, None]
        moment = self._joint_moment(np.asarray(friction_moment, dtype=float))
        values = row_products(self.core.x, self._accelerometers.C.T)
        return readings(self._accelerometers, values, moment, self._no_command, pulse_term)

    def point_responses(self, info: dict[str, np.ndarray]) -> tuple[np.ndarray, np.ndarray]:
        """Displacement [m] and absolute acceleration [m/s^2] at the ``y1, y2`` points at the end
        of the last step, (E, 2) each, from that step's ``info``: the response points of the twin
        criteria. Two-beam plants only."""
        return np.stack((info["y1"], info["y2"]), axis=1), self.accelerations(info["friction_moment"])
