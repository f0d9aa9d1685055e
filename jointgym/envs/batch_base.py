"""What every structure's batch does the same way: the task's settings as attributes, the reset
(the episode draw, ``E_ref`` and its floor, the records), the pulse record, the action check, the
reward of one control period, the pulse's overlap with the last solver step, the last observation,
and the nominal model a model-based controller may read. ``jointgym.envs.batched.JointBatch`` (one
friction joint) and ``jointgym.envs.structure_batch.ChainBatch`` (several) build on it."""

from __future__ import annotations

import contextlib
from collections.abc import Iterator, Mapping
from dataclasses import dataclass
from typing import Any

import numpy as np

from jointgym.dynamics import libm
from jointgym.dynamics import validation as check
from jointgym.dynamics.pulse import Pulse, check_reference_energy
from jointgym.envs.channel import ReadingChannel, checked_forces
from jointgym.envs.config import TaskSettings
from jointgym.envs.episodes import Episodes, draw_episodes

#: the most environments one batch holds: a reset of 2^16 Field environments takes about 8 s and
#: 2 GB here, and a wider batch gains no speed per environment on a CPU
MAX_NUM_ENVS = 2**16
#: the most ``num_envs * state_size^3`` of a batch (a reset's matrix exponentials grow with it):
#: every registered task at ``MAX_NUM_ENVS``; with many modes the widest batches take seconds to a
#: minute to reset
MAX_BATCH_WORK = MAX_NUM_ENVS * 24**3


#: ``log(E / E_ref)`` and the unit-energy direction of ``obs="normalized"`` use
#: ``max(E, ENERGY_FLOOR * E_ref)``
ENERGY_FLOOR = 1e-12


def unit_energy_view(scaled_state: np.ndarray, energy: np.ndarray, energy_ref: np.ndarray,
                     energy_scale: float) -> tuple[np.ndarray, np.ndarray]:
    """The parts of ``obs="normalized"``: the scaled state ``x / obs_scale`` (E, s) seen at the
    energy ``E_s = energy_scale`` [J] (times ``sqrt(E_s / E)``), and ``log(E / E_ref)`` (E,); ``E``
    floored at ``ENERGY_FLOOR * E_ref``."""
    safe = np.maximum(energy, ENERGY_FLOOR * energy_ref)
    return scaled_state * np.sqrt(energy_scale / safe)[:, None], libm.log(safe / energy_ref)


def check_batch_size(num_envs: int, state_size: int) -> None:
    """``ValueError`` if ``num_envs`` environments of ``state_size`` state entries are beyond
    ``MAX_BATCH_WORK``."""
    work = num_envs * state_size**3
    if work > MAX_BATCH_WORK:
        most = MAX_BATCH_WORK // state_size**3
        raise ValueError(f"num_envs x state size^3 must be at most {MAX_BATCH_WORK:.3g}: {num_envs} "
                         f"environments (one per episode in an evaluation) of {state_size} state "
                         f"entries take {work:.3g}; use at most {most} environments, or fewer modes")


def check_options(options: Any) -> None:
    """``ValueError`` unless ``reset``'s ``options`` is ``None`` or a mapping."""
    if options is not None and not isinstance(options, Mapping):
        raise ValueError(f"options must be a dict (keys pulse, x0, mu; reset_mask for a vector env), "
                         f"got {type(options).__name__}")


@contextlib.contextmanager
def unchanged_on_failure(env: Any) -> Iterator[None]:
    """An environment's generator as it was when its ``reset`` refuses (a bad seed, option or
    pulse): the refused call draws nothing from the episodes' stream."""
    generator, seed = getattr(env, "_np_random", None), getattr(env, "_np_random_seed", None)
    state = generator.bit_generator.state if generator is not None else None
    try:
        yield
    except BaseException:
        if generator is not None:
            generator.bit_generator.state = state
        env._np_random, env._np_random_seed = generator, seed
        raise


def python_info(info: dict[str, np.ndarray]) -> dict[str, Any]:
    """A batch-of-one info as Python floats (bools for ``stuck``), the floats in one conversion;
    an entry per joint (several joints) as its own array."""
    keys = [key for key, value in info.items() if value.dtype != bool and value.ndim == 1]
    out: dict[str, Any] = dict(zip(keys, np.concatenate([info[k] for k in keys]).tolist(), strict=True))
    for key, value in info.items():
        if value.ndim > 1:
            out[key] = value[0].copy()
        elif value.dtype == bool:
            out[key] = bool(value[0])
    return out


@dataclass(frozen=True)
class NominalModel:
    """What a model-based controller may know of a task (never the episode's true ``mu`` or state).

    :param system: the linear model with ``model_modes`` per beam or span, the nominal ``mu`` (the
        middle of ``mu_range``) and ``zeta = 0``: a ``LinearJointSystem`` on one joint, a
        ``StructureModel`` on several
    :param model: its structure (a ``TwoBeamModel`` or the ``StructureModel``; ``None`` for the
        SDOF joint)
    :param readings: the task's readings as maps on the nominal state, with the task's scales
        (``None`` when the observation is the plant's state: ``x = obs * obs_scale``)
    :param obs_scale: the divisors of ``obs="full"``
    :param config: the task's settings (its period, substeps, delay, lag, noise level, ``N_max``)
    """

    system: Any
    model: Any
    readings: Any
    obs_scale: np.ndarray
    config: TaskSettings

    @property
    def mu(self) -> float:
        """The nominal friction coefficient."""
        return self.config.nominal_mu

    @property
    def structure(self) -> Any:
        """The nominal model as a controller reads a structure (``StructureBatch.structure``)."""
        from jointgym.dynamics.model import OneJointStructure

        return self.system if self.system is self.model else OneJointStructure(self.system)


class StructureBatch:
    """``num_envs`` environments of one task, as arrays: the part every structure shares.

    Subclasses set ``core`` (the solver, with ``x`` and ``h``), ``state_size``, ``info_keys``,
    ``command`` and ``force_shape`` (the commanded forces' array: (E,) on one joint, (E, n_active)
    on several), then call ``_start_channel``; they give the structure's pulse shapes
    (``force_vectors``), ``E_ref`` (``reference_energy``) and its free response (``free_system``,
    ``free_forcing``), and start their own records and observations (``_start``,
    ``_reset_observation``)."""

    core: Any
    obs_size: int
    #: the keys of every info dict, in order
    info_keys: tuple[str, ...]
    state_size: int
    command: np.ndarray
    force_shape: tuple[int, ...]
    #: the structure as a controller reads it: a ``StructureModel``, or a ``OneJointStructure``
    #: (``active``, ``friction``, ``D1``, ``D2``, ``matrices``, ``params.r``)
    structure: Any
    #: the names of the ``theta`` and ``theta_dot`` readings of each active joint
    encoder_names: tuple[tuple[str, str], ...]
    #: the friction joints' coefficients where the task draws none (None: the plant's one ``mu``)
    joint_mu: np.ndarray | None = None

    def __init__(self, config: TaskSettings, num_envs: int) -> None:
        self.config = config
        self.num_envs = E = check.positive_int("num_envs", num_envs, MAX_NUM_ENVS)
        # the settings the step reads, as attributes
        self.N_max, self.dt, self.substeps, self.T = config.N_max, config.dt, config.substeps, config.T
        self.max_episode_steps = config.max_episode_steps
        self.obs_mode, self.obs_noise, self.force_penalty = config.obs, config.obs_noise, config.force_penalty
        self.steps = np.zeros(E, dtype=np.int64)
        self.J = np.zeros(E)
        self._all = np.arange(E)
        # each environment's pulse: span (beam), location (fraction of the span), amplitude [N], duration [s]
        self._pulses = np.zeros((4, E))
        self._delay = config.obs_delay

    def _start_channel(self) -> None:
        """The observation's size, the reading channel (delay and noise), the last observation and
        the nominal model's cache, once ``state_size`` is known."""
        s, readings = self.state_size, len(self.config.sensor_names)
        self.obs_size = {"full": s, "normalized": s + 1, "sensors": readings}[self.obs_mode]
        self._nominal: NominalModel | None = None
        self._channel = ReadingChannel(self._delay, self.obs_noise, self.num_envs, self.obs_size)
        self._last_obs = np.zeros((self.num_envs, self.obs_size), dtype=np.float32)

    # -- reset ------------------------------------------------------------------------------------
    def reset(
        self, index: np.ndarray, rng: np.random.Generator, options: Mapping[str, Any] | None = None
    ) -> tuple[np.ndarray, dict[str, np.ndarray]]:
        """Start the environments ``index`` and return their observations and infos.

        ``options``: ``pulse`` (a dict, or one per environment, ``None`` entries drawn), ``x0``
        (initial modal state, (s,) or one per environment), ``mu`` (a number, or one per
        environment, or per friction joint). Everything is validated before any state changes.
        """
        check_options(options)
        index = np.asarray(index, dtype=np.int64)
        episodes = draw_episodes(self.config, self.state_size, len(index), rng, options, self.joint_mu)
        G = self.force_vectors(episodes.beam, episodes.fraction)
        energy_ref = self.reference_energy(episodes.x0, G, episodes.amp, episodes.dur)
        if np.any(energy_ref <= 0.0):
            raise ValueError(
                "the scenario leaves no energy in the system (E_ref = 0): give a pulse with amp != 0 and "
                "dur > 0 away from the pins (0 < x < 1), or a nonzero options['x0']"
            )
        if options and (options.get("pulse") is not None or options.get("x0") is not None):
            # J divides by E_ref: a given pulse that cancels its own response (lasting about a
            # period) is refused; drawn pulses come from the configured ranges (the default ones
            # keep E_ref above 87 % of the pulse's peak energy)
            self.checked_reference_energy(episodes.x0, G, episodes.amp, episodes.dur, energy_ref)
        self._start(index, episodes, G, energy_ref)
        self.steps[index] = 0
        self.J[index] = 0.0
        self.command[index] = 0.0
        self._pulses[:, index] = episodes.beam, episodes.fraction, episodes.amp, episodes.dur
        obs = self._reset_observation(index, rng)
        last = self._last_obs.copy()  # the array the last step returned is the caller's now
        last[index] = obs
        self._last_obs = last
        return obs, self.current_info(index)

    def checked_reference_energy(self, x0: np.ndarray, G: np.ndarray, amp: np.ndarray, dur: np.ndarray,
                                 energy_ref: np.ndarray | None = None,
                                 names: list[str] | None = None) -> np.ndarray:
        """``E_ref`` [J] of given pulses (``reference_energy``'s arguments; ``energy_ref`` if known),
        ``ValueError`` (naming ``names[i]``) for one below ``check_reference_energy``'s floor."""
        if energy_ref is None:
            energy_ref = self.reference_energy(x0, G, amp, dur)
        return check_reference_energy(self.free_system, x0, self.free_forcing(G), amp, dur, energy_ref,
                                      names=names)

    def force_vectors(self, beam: np.ndarray, fraction: np.ndarray) -> np.ndarray:
        """``G`` of unit pulses on the spans ``beam`` (1-based) at ``fraction`` of them, (n, s)."""
        raise NotImplementedError

    def reference_energy(self, x0: np.ndarray, G: np.ndarray, amp: np.ndarray, dur: np.ndarray) -> np.ndarray:
        """``E_ref`` [J] (n,): the energy each pulse leaves at its end with the active and passive
        joints free."""
        raise NotImplementedError

    @property
    def free_system(self) -> Any:
        """The free response ``E_ref`` is taken on, as ``check_reference_energy`` reads a system
        (``A``, ``linear_energy``)."""
        raise NotImplementedError

    def free_forcing(self, G: np.ndarray) -> np.ndarray:
        """The pulse shapes ``G`` as they act on ``free_system``."""
        return G

    def _start(self, index: np.ndarray, episodes: Episodes, G: np.ndarray, energy_ref: np.ndarray) -> None:
        """Start the solver and the subclass's own records of the environments ``index``."""
        raise NotImplementedError

    def _reset_observation(self, index: np.ndarray, rng: np.random.Generator) -> np.ndarray:
        """The observations of the environments ``index`` just started."""
        raise NotImplementedError

    def pulse(self, i: int) -> Pulse:
        """The pulse environment ``i`` was last reset with."""
        beam, x, amp, dur = self._pulses[:, i]
        return Pulse(int(beam), float(x), float(amp), float(dur))

    def normal_force(self, action: Any, shape: tuple[int, ...]) -> np.ndarray:
        """The commanded normal forces (``force_shape``) from an action of ``shape``, clipped into
        ``[0, N_max]``; a wrong shape or a NaN/inf raises
        ``ValueError`` (nothing changes). Returns a new array."""
        array = checked_forces(action, shape, self.N_max)
        return np.clip(array.reshape(self.force_shape), 0.0, self.N_max, dtype=np.float64)

    def normal_force_one(self, action: Any) -> Any:
        """``normal_force`` for a batch of one (the shape of one environment's action)."""
        return self.normal_force(action, self.force_shape[1:])

    def step(
        self, normal_force: np.ndarray, rng: np.random.Generator
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray, dict[str, np.ndarray]]:
        """Advance every environment by one control period ``dt`` holding ``normal_force``
        (``force_shape``) [N], validated and clipped; returns observations, rewards, truncation
        flags and infos."""
        raise NotImplementedError

    def step_one(self, normal_force: Any, rng: np.random.Generator) -> tuple[np.ndarray, float, bool, dict]:
        """``step`` for a batch of one, with Python values in the info."""
        obs, reward, truncated, info = self.step(normal_force, rng)
        return obs[0], float(reward[0]), bool(truncated[0]), python_info(info)

    def period_reward(self, cost: Any, effort: Any) -> Any:
        """The reward of one control period: ``-cost`` (its share of ``J``) less the force penalty
        ``force_penalty * effort * dt / T``, ``effort`` the mean of ``(N / N_max)^2`` over the
        active joints (arrays or Python floats)."""
        reward = -cost
        if self.force_penalty:
            reward = reward - self.force_penalty * effort * (self.dt / self.T)
        return reward

    def _pulse_overlap(self, index: np.ndarray | None = None) -> np.ndarray:
        """The fraction of the last solver step the pulse acted in, per environment."""
        rows = slice(None) if index is None else index
        h = self.core.h
        start = self.steps[rows] * self.dt - h
        return np.clip((self._pulses[3, rows] - start) / h, 0.0, 1.0)

    def _normalized(self, scaled_state: np.ndarray, energy: np.ndarray, energy_ref: np.ndarray) -> np.ndarray:
        """``obs="normalized"`` from ``x / obs_scale`` and the energies (``unit_energy_view``):
        the direction then ``log(E / E_ref)``, (E, s + 1)."""
        direction, log_energy = unit_energy_view(scaled_state, energy, energy_ref, self.energy_scale)
        return np.concatenate((direction, log_energy[:, None]), axis=1)

    def _info(self, values: tuple) -> dict[str, np.ndarray]:
        """An info dict of ``values`` in ``info_keys`` order, each entry its own array."""
        return {key: np.array(value) for key, value in zip(self.info_keys, values, strict=True)}

    def current_observation(self) -> np.ndarray:
        """The observation each environment last returned, (E, obs_size) float32 (a copy)."""
        return self._last_obs.copy()

    @property
    def state(self) -> np.ndarray:
        """The modal states, (E, s) (a copy)."""
        return self.core.x.copy()
