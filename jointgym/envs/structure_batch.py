"""The batch of a structure of spans whose friction joints interact (``jointgym/BeamChain-v0`` and
``jointgym/BeamChainField-v0``, ``jointgym.envs.chain``): what ``jointgym.envs.batched.JointBatch``
is for one joint, on the structure's solver (``jointgym.dynamics.lcp_step.structure_core``), with
the same interface to the Gymnasium shells."""

from __future__ import annotations

import dataclasses
from collections.abc import Callable, Mapping
from dataclasses import dataclass
from typing import Any

import numpy as np

from jointgym.dynamics.fixed_step import flow, row_products
from jointgym.dynamics.lcp_step import conservative_moments, structure_core, theta_scales
from jointgym.dynamics.pulse import PAPER_PULSE
from jointgym.dynamics.structure import StructureModel
from jointgym.envs.batch_base import NominalModel, StructureBatch, check_batch_size
from jointgym.envs.config import ChainEnvConfig, chain_config
from jointgym.envs.episodes import Episodes
from jointgym.envs.sensors import ACCELEROMETER_AT, SensorRows, energy_scales, readings, structure_readings


@dataclass(frozen=True)
class FreeResponse:
    """The structure with its active and passive joints free and its locked joints held, as
    ``check_reference_energy`` reads a system: ``x' = A x + G F``, energy ``linear_energy(x)`` [J]."""

    A: np.ndarray
    linear_energy: Callable[[np.ndarray], np.ndarray]


class ChainBatch(StructureBatch):
    """``num_envs`` chain environments of one ``ChainEnvConfig`` as arrays: what
    ``JointBatch`` is for one joint (the same interface to the
    Gymnasium shells)."""

    def __init__(self, config: ChainEnvConfig, num_envs: int) -> None:
        if not isinstance(config, ChainEnvConfig):
            raise ValueError(f"config must be a ChainEnvConfig, got {type(config).__name__}")
        super().__init__(config, num_envs)
        E = self.num_envs
        params = config.params
        self.model = model = StructureModel(params)
        check_batch_size(self.num_envs, model.size)  # before the solver is built
        self.plant = self  # the shells read ``plant.params``
        self.params = params
        self.system = self.structure = model
        self.encoder_names = tuple((f"theta:{j + 1}", f"theta_dot:{j + 1}") for j in model.active)
        self.passive = None
        base_kinds = tuple("free" if kind == "passive" else kind for kind in params.kinds)
        base = params.with_(kinds=base_kinds)
        self.base_model = model if base_kinds == params.kinds else StructureModel(base)
        self._base_A, self._base_Pr, _ = self.base_model.constrained(self.base_model.locked)
        self.joint_mu = np.array(params.mu)[model.friction]
        self.core = structure_core(model, self.dt / self.substeps, E, actuator_tau=config.actuator_tau)
        self._D1F = model.D1[model.friction]
        self.n_active, self.n_friction = len(model.active), len(model.friction)
        self.force_shape = (E, self.n_active)
        self.n_joints = params.n_joints
        self.state_size = s = model.size
        paper = model.force_vector(PAPER_PULSE.beam, PAPER_PULSE.x)
        self.energy_scale = float(self.reference_energy(np.zeros((1, s)), paper, np.array([PAPER_PULSE.amp]),
                                                        np.array([PAPER_PULSE.dur]))[0])
        self.obs_scale = energy_scales(self.energy_scale, model.matrices[2])
        self.readings: SensorRows | None = None
        moment_scale = config.nominal_mu * params.r * self.N_max
        every_reading = structure_readings(model, self.energy_scale, moment_scale)
        if config.obs == "sensors":
            self.readings = every_reading.subset(config.sensor_names)
        # the response points (one per span, where its accelerometer is): displacement and
        # acceleration, in physical units
        acc = np.array([name.startswith("acc:") for name in every_reading.names])
        rd = every_reading
        self._points = SensorRows(tuple(np.array(rd.names)[acc]), rd.C[acc], rd.last_moment[acc],
                                  rd.mean_moment[acc], rd.pulse_rows[acc], np.ones(int(acc.sum())))
        zeros = np.zeros(model.n)
        self._disp_rows = np.array([np.concatenate([model.point_row(span, ACCELEROMETER_AT), zeros])
                                    for span in range(params.n_spans)])
        self.info_keys = ("t", "theta", "theta_dot", "energy", "energy_ref", "normal_force",
                          "normal_force_command", "friction_moment", "stuck", "J", "stuck_fraction", "mu")
        self.energy_ref = np.ones(E)
        self.command = np.zeros((E, self.n_active))
        self._AG = np.zeros((E, s))
        self._last_moment = np.zeros((E, self.n_friction))
        self._mean_moment = np.zeros((E, self.n_friction))
        self._last_stuck_fraction = np.zeros((E, self.n_friction))
        self._start_channel()

    # -- E_ref --------------------------------------------------------------------------------------
    def reference_energy(self, x0: np.ndarray, G: np.ndarray, amp: np.ndarray, dur: np.ndarray) -> np.ndarray:
        """``E_ref`` [J] (E,): the energy each pulse leaves at its end ``t = dur`` with the active
        and passive joints free (the locked ones locked), exactly (the response is linear)."""
        force = np.atleast_1d(amp)[:, None] * np.atleast_2d(G)
        x0 = np.broadcast_to(np.atleast_2d(x0), force.shape)
        if len(self.base_model.locked):
            force = row_products(force, self._base_Pr.T)
        return self.base_model.stored_energy(flow(self._base_A, np.atleast_1d(dur), x0, force))

    @property
    def free_system(self) -> FreeResponse:
        return FreeResponse(self._base_A, self.base_model.stored_energy)

    @property
    def nominal_model(self) -> NominalModel:
        if self._nominal is None:
            config = self.config
            params = config.params.with_(n_modes=config.model_modes, mu=config.nominal_mu, zeta=0.0)
            model = StructureModel(params)
            readings = None
            if self.readings is not None:
                moment_scale = config.nominal_mu * params.r * self.N_max
                every = structure_readings(model, self.energy_scale, moment_scale)
                readings = dataclasses.replace(every.subset(self.readings.names), scale=self.readings.scale)
            obs_scale = energy_scales(self.energy_scale, model.matrices[2])
            self._nominal = NominalModel(model, model, readings, obs_scale, config)
        return self._nominal

    # -- reset ------------------------------------------------------------------------------------
    def force_vectors(self, beam: np.ndarray, fraction: np.ndarray) -> np.ndarray:
        return self.model.force_vector(beam, fraction)

    def free_forcing(self, G: np.ndarray) -> np.ndarray:
        return row_products(np.atleast_2d(G), self._base_Pr.T) if len(self.base_model.locked) else G

    def _start(self, index: np.ndarray, episodes: Episodes, G: np.ndarray, energy_ref: np.ndarray) -> None:
        self.core.reset(index, episodes.x0, G, episodes.amp, episodes.dur, episodes.mu)
        self.energy_ref[index] = energy_ref
        self._AG[index] = episodes.amp[:, None] * G
        self._last_moment[index] = 0.0
        self._mean_moment[index] = 0.0
        self._last_stuck_fraction[index] = 0.0

    def _reset_observation(self, index: np.ndarray, rng: np.random.Generator) -> np.ndarray:
        return self._observe(index)

    # -- step -------------------------------------------------------------------------------------
    def step(self, normal_force: np.ndarray, rng: np.random.Generator):
        """Advance every environment by ``dt`` holding ``normal_force`` (E, nA) [N] (validated);
        returns observations, rewards, truncation flags and infos."""
        out = self.core.advance(normal_force, self.substeps)
        self.steps += 1
        self._channel.tick()
        self.command = normal_force
        cost = out["integral"] / (self.energy_ref * self.T)
        self.J = self.J + cost
        effort = np.mean((normal_force / self.N_max) ** 2, axis=1) if self.force_penalty else 0.0
        reward = self.period_reward(cost, effort)
        self._last_moment = out["moment"]
        self._mean_moment = out["moment_mean"]
        self._last_stuck_fraction = out["stuck_steps"] / self.substeps
        obs = self._observe(self._all, rng)
        self._last_obs = obs
        return obs, reward, self.steps >= self.max_episode_steps, self.current_info()

    def _observe(self, index: np.ndarray, rng: np.random.Generator | None = None) -> np.ndarray:
        x = self.core.x[index]
        if self.readings is not None:
            obs = self._readings(self.readings, x, index)
        elif self.obs_mode == "normalized":
            obs = self._normalized(x / self.obs_scale, self.core.energy[index], self.energy_ref[index])
        else:
            obs = x / self.obs_scale
        return self._channel.observe(obs, index, self.steps[index], rng)

    def _readings(self, rows: SensorRows, x: np.ndarray, index: np.ndarray) -> np.ndarray:
        """``rows``' readings of the environments ``index`` at the end of the last step: the joint
        moments of its last solver step (friction plus the passive joints' conservative term), the
        period's mean friction moments and the pulse's direct term over its last solver step (none
        at a reset: the readings at rest)."""
        theta = row_products(x, self._D1F.T)
        cons = conservative_moments(self.model.conservative_gain, theta, theta_scales(x, self._D1F))
        overlap = np.where(self.steps[index] > 0, self._pulse_overlap(index), 0.0)
        pulse = row_products(self._AG[index], rows.pulse_rows.T) * overlap[:, None]
        return readings(rows, row_products(x, rows.C.T), self._last_moment[index] + cons,
                        self._mean_moment[index], pulse)

    def point_responses(self, info: Mapping[str, Any] | None = None) -> tuple[np.ndarray, np.ndarray]:
        """Displacement [m] and absolute acceleration [m/s^2] at 0.25 of every span at the end of
        the last step (the acceleration with the joints' moments and the pulse of that solver step),
        (E, S) each: the response points of the twin criteria (``info``, the step's, is not needed:
        the batch keeps the step's moments)."""
        x = self.core.x
        return row_products(x, self._disp_rows.T), self._readings(self._points, x, self._all)

    def current_info(self, index: np.ndarray | None = None) -> dict[str, np.ndarray]:
        rows = self._all if index is None else np.asarray(index, dtype=np.int64)
        core, model = self.core, self.model
        x = core.x[rows]
        values = (
            self.steps[rows] * self.dt, row_products(x, model.D1.T), row_products(x, model.D2.T),
            core.energy[rows], self.energy_ref[rows], core.applied[rows], self.command[rows],
            self._last_moment[rows], core.stuck[rows], self.J[rows], self._last_stuck_fraction[rows],
            core.mu[rows],
        )
        return self._info(values)


def make_chain_batch(num_envs: int, **kwargs: Any) -> ChainBatch:
    """The batch behind both chain environments (arguments as in the module docstring)."""
    return ChainBatch(chain_config(**kwargs), num_envs)
