"""Every setting of a jointgym environment, declared once: ``TaskSettings`` (what every structure
takes), ``JointEnvConfig`` (one joint: the two beams or the SDOF joint) and ``ChainEnvConfig``
(a structure of spans with several joints).

The single environment, the native vector environment and the SB3 adapter all hold one
(``env.unwrapped.config``); ``gymnasium.make(id, **kwargs)`` builds it from keyword arguments
(``two_beam_config``, ``sdof_config``, ``chain_config``). It is frozen and validated in ``__post_init__``:
a bad setting raises ``ValueError`` naming it and its allowed range before anything is built.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from numbers import Integral
from typing import Any, ClassVar

import numpy as np

from jointgym.dynamics import validation as check
from jointgym.dynamics.joints import PassiveLaw
from jointgym.dynamics.params import SDOFParams, TwoBeamParams
from jointgym.dynamics.pulse import AMP_MAX, DEFAULT_AMP_RANGE, DEFAULT_DUR_RANGE, DEFAULT_X_RANGE, DUR_MAX
from jointgym.dynamics.structure import StructureParams
from jointgym.dynamics.validation import closest_name
from jointgym.envs.sensors import (
    DEFAULT_SDOF_SENSORS,
    DEFAULT_TWO_BEAM_SENSORS,
    parse_sensor,
    structure_sensor_names,
)

OBS_MODES = ("full", "normalized", "sensors")
DISTURBANCES = ("random", "paper")
#: the settings random pulses are drawn from, in ``sample_pulse_arrays``' order
PULSE_SETTINGS = ("spans", "x_range", "amp_range", "dur_range")
#: solver steps per control period: 0.1 ms at the default dt (``benchmarks/env_substeps.py``)
DEFAULT_SUBSTEPS = 10
#: upper bounds that keep every setting's arithmetic finite (documented in the env docstrings)
MAX_N = 1e6  # N_max [N]
MAX_OBS_NOISE = 10.0  # observation units (readings are of order one)
MAX_DELAY = 1000  # control periods
MAX_STEPS = 10**7  # control periods per episode


def _pair(name: str, value: Any, low: float, high: float) -> tuple[float, float]:
    """A ``(low, high)`` range inside ``[low, high]`` with ``value[0] <= value[1]``."""
    try:
        a, b = value
    except (TypeError, ValueError):
        raise ValueError(
            f"{name} must be a (low, high) pair within [{low:g}, {high:g}], got {value!r}"
        ) from None
    a = check.in_range(f"{name}[0]", a, low, high)
    b = check.in_range(f"{name}[1]", b, low, high)
    if a > b:
        raise ValueError(f"{name} must have low <= high, got {value!r}")
    return a, b


def amplitude_range(value: Any, high: float) -> tuple[float, float]:
    """``amp_range``: a ``(low, high)`` pair of pulse amplitudes [N] within ``[-high, high]`` that is
    not ``(0, 0)``, whose pulses would leave no energy (every reset would fail)."""
    low_amp, high_amp = _pair("amp_range", value, -high, high)
    if low_amp == high_amp == 0.0:
        raise ValueError("amp_range must not be (0, 0): a pulse of 0 N leaves no energy in the structure; "
                         f"give amplitudes within [-{high:g}, {high:g}] N, e.g. (5, 50)")
    return low_amp, high_amp


def passive_law(passive: Mapping[str, float] | PassiveLaw | None) -> PassiveLaw | None:
    """The ``passive`` keyword (``{"k0", "k1", "alpha"}``) as a ``PassiveLaw``."""
    if passive is None or isinstance(passive, PassiveLaw):
        return passive
    if not isinstance(passive, Mapping):
        raise ValueError(f"passive must be None or a dict with keys k0, k1, alpha; got {passive!r}")
    unknown = set(passive) - {"k0", "k1", "alpha"}
    if unknown:
        raise ValueError(f"passive: unknown keys {sorted(unknown)}; allowed: k0 [N], k1 [N/m], alpha [deg]")
    return PassiveLaw(
        k0=passive.get("k0", 0.0), k1=passive.get("k1", 0.0), alpha_deg=passive.get("alpha", 0.0)
    )


@dataclass(frozen=True, kw_only=True)
class TaskSettings:
    """The settings every structure's environment takes, declared once (the one-joint
    ``JointEnvConfig`` and the several-joint ``ChainEnvConfig`` add their plant
    and the targets of the pulses).

    :param N_max: largest normal force [N], (0, 1e6]
    :param dt: control period [s], (0, 1]; ``substeps`` solver steps per period, [1, 10000];
        ``T`` episode length [s], a whole number of periods (at most ``MAX_STEPS``)
    :param obs: one of ``OBS_MODES``
    :param obs_noise: standard deviation of the Gaussian noise on every observation entry, [0, 10]
    :param obs_delay: whole control periods between a reading and its observation, [0, 1000]
    :param disturbance: ``"random"`` (pulses drawn from the ranges) or ``"paper"``
    :param x_range: where along its span a pulse acts (fractions inside (0, 1)); ``amp_range``
        its amplitude [N] (not (0, 0)); ``dur_range`` its duration [s] (not (0, 0))
    :param mu_range: ``(low, high)``: the friction coefficients drawn per episode, else ``None``
    :param actuator_tau: first-order lag of the applied normal force [s], [0, 1000]
    :param force_penalty: weight of the normal-force penalty in the reward, [0, 1e6]
    :param model_modes: modes per span of the nominal model handed to model-based controllers
        (default, and at most, the plant's)
    :param sensors: the readings of ``obs="sensors"``, each at most once, from the structure's
        catalogue (``jointgym.envs.sensors``); default the structure's own set
    :param spans: the spans random pulses hit (1-based; ``beams`` on the two beams); default every
        span
    """

    N_max: float = 500.0
    dt: float = 1e-3
    substeps: int = DEFAULT_SUBSTEPS
    T: float = 1.0
    obs: str = "full"
    obs_noise: float = 0.0
    obs_delay: int = 0
    disturbance: str = "random"
    x_range: tuple[float, float] = DEFAULT_X_RANGE
    amp_range: tuple[float, float] = DEFAULT_AMP_RANGE
    dur_range: tuple[float, float] = DEFAULT_DUR_RANGE
    mu_range: tuple[float, float] | None = None
    actuator_tau: float = 0.0
    force_penalty: float = 0.0
    model_modes: int | None = None
    sensors: tuple[str, ...] | None = None
    spans: tuple[int, ...] | None = None

    #: ``reset(options={"mu": [...]})``: one per environment (one joint) or one per friction joint
    mu_per_environment: ClassVar[bool] = False

    def __post_init__(self) -> None:
        raise TypeError("TaskSettings is the part every structure's config shares; build a JointEnvConfig "
                        "or a ChainEnvConfig")

    def check_settings(self, plant_modes: int) -> None:
        """Validate and normalise the shared settings (``ValueError`` naming the first bad one and
        its range); ``plant_modes``: the plant's modes per span, the bound of ``model_modes``."""
        put = object.__setattr__
        N_max = check.finite("N_max", self.N_max, f"in (0, {MAX_N:g}] N")
        if not 0.0 < N_max <= MAX_N:
            raise ValueError(f"N_max must be in (0, {MAX_N:g}] N, got {self.N_max!r}")
        put(self, "N_max", N_max)
        put(self, "dt", check.positive("dt", self.dt))
        if self.dt > 1.0:
            raise ValueError(f"dt must be in (0, 1] s, got {self.dt!r}")
        put(self, "substeps", check.positive_int("substeps", self.substeps))
        if self.substeps > 10_000:
            raise ValueError(f"substeps must be in [1, 10000], got {self.substeps!r}")
        put(self, "T", check.positive("T", self.T))
        if self.T > MAX_STEPS * self.dt:
            raise ValueError(
                f"T must be at most {MAX_STEPS * self.dt:g} s ({MAX_STEPS} control periods of dt = "
                f"{self.dt:g} s), got {self.T!r} s"
            )
        steps = round(self.T / self.dt)
        if steps < 1 or steps > MAX_STEPS or abs(steps * self.dt - self.T) > 1e-9 * self.T:
            raise ValueError(
                f"T must be a positive multiple of dt ({self.dt:g} s), at most {MAX_STEPS} periods; "
                f"got {self.T!r}"
            )
        if self.obs not in OBS_MODES:
            raise ValueError(f"obs must be one of {', '.join(OBS_MODES)}; got {self.obs!r}")
        put(self, "obs_noise", check.in_range("obs_noise", self.obs_noise, 0.0, MAX_OBS_NOISE))
        if isinstance(self.obs_delay, (bool, np.bool_)) or not isinstance(self.obs_delay, Integral):
            raise ValueError(
                f"obs_delay must be a whole number of control periods in [0, {MAX_DELAY}], "
                f"got {self.obs_delay!r}"
            )
        if not 0 <= self.obs_delay <= MAX_DELAY:
            raise ValueError(f"obs_delay must be in [0, {MAX_DELAY}] control periods, got {self.obs_delay!r}")
        put(self, "obs_delay", int(self.obs_delay))
        if self.disturbance not in DISTURBANCES:
            raise ValueError(
                f"disturbance must be one of {', '.join(DISTURBANCES)}; got {self.disturbance!r}"
            )
        put(self, "x_range", _pair("x_range", self.x_range, 0.0, 1.0))
        if self.x_range[0] == 0.0 or self.x_range[1] == 1.0:
            raise ValueError(f"x_range must lie inside (0, 1): a pulse at a pin (0 or 1) moves nothing, "
                             f"got {self.x_range!r}")
        put(self, "amp_range", amplitude_range(self.amp_range, AMP_MAX))
        put(self, "dur_range", _pair("dur_range", self.dur_range, 0.0, DUR_MAX))
        if self.dur_range[1] == 0.0:
            raise ValueError("dur_range must not be (0, 0): a pulse of no duration leaves no energy; give "
                             f"durations within [0, {DUR_MAX:g}] s, e.g. (0.002, 0.02)")
        if self.mu_range is not None:
            put(self, "mu_range", _pair("mu_range", self.mu_range, 0.0, 10.0))
        put(self, "actuator_tau", check.in_range("actuator_tau", self.actuator_tau, 0.0, 1e3))
        put(self, "force_penalty", check.in_range("force_penalty", self.force_penalty, 0.0, 1e6))
        if self.model_modes is None:
            put(self, "model_modes", plant_modes)
        else:
            modes = check.positive_int("model_modes", self.model_modes)
            if modes > plant_modes:
                raise ValueError(f"model_modes must be in [1, n_modes = {plant_modes}], got {modes}")
            put(self, "model_modes", modes)

    def check_sensors(self, check_name: Callable[[Any], Any]) -> None:
        """Validate ``sensors`` (``check_name`` raises ``ValueError`` for a name the structure's
        catalogue does not hold) and keep it as a tuple."""
        if self.sensors is None:
            return
        if self.obs != "sensors":
            raise ValueError(f"sensors are read with obs='sensors'; got obs={self.obs!r} (a task that reads "
                             "sensors, such as TwoBeamField-v0, names them: give sensors=None with "
                             f"obs={self.obs!r})")
        if isinstance(self.sensors, str) or not hasattr(self.sensors, "__iter__"):
            raise ValueError(f"sensors must be a non-empty tuple of sensor names, got {self.sensors!r}")
        names = tuple(self.sensors)
        if not names:
            raise ValueError("sensors must name at least one reading")
        for name in names:
            check_name(name)
        if len(set(names)) != len(names):
            raise ValueError(f"sensors: each reading at most once, got {names!r}")
        object.__setattr__(self, "sensors", names)

    def check_spans(self, n_spans: int) -> None:
        """Validate ``spans`` against the structure's ``n_spans`` spans (default: all of them)."""
        spans = tuple(range(1, n_spans + 1)) if self.spans is None else self.spans
        try:
            spans = tuple(spans)
        except TypeError:
            spans = ()
        if not spans or any(isinstance(s, bool) or s not in range(1, n_spans + 1) for s in spans):
            raise ValueError(f"spans (beams on the two beams) must be a non-empty sequence of span numbers "
                             f"in [1, {n_spans}], got {self.spans!r}")
        object.__setattr__(self, "spans", tuple(int(s) for s in spans))

    @property
    def pulse_ranges(self) -> tuple:
        """The ``PULSE_SETTINGS`` values, as ``sample_pulse_arrays`` takes them after ``n``."""
        return tuple(getattr(self, name) for name in PULSE_SETTINGS)

    @property
    def max_episode_steps(self) -> int:
        """Control periods per episode, ``round(T / dt)``."""
        return int(round(self.T / self.dt))

    def nominal_friction(self, plant_mu: float) -> float:
        """The friction coefficient of the nominal model: the middle of ``mu_range``, else the plant's."""
        if self.mu_range is None:
            return float(plant_mu)
        return 0.5 * (self.mu_range[0] + self.mu_range[1])

    def replace(self, **changes: Any) -> Any:
        """A copy with ``changes`` (validated again)."""
        return dataclasses.replace(self, **changes)


@dataclass(frozen=True, kw_only=True)
class JointEnvConfig(TaskSettings):
    """The settings of a one-joint environment (units and meaning in the environments' docstrings):
    ``TaskSettings`` and

    :param params: the plant's physical parameters (``TwoBeamParams``: two beams; ``SDOFParams``:
        the SDOF joint), including ``n_modes`` and ``zeta``
    :param passive: the passive joint's law (the plant is then the passive joint), else ``None``
    """

    params: TwoBeamParams | SDOFParams = field(default_factory=TwoBeamParams)
    passive: PassiveLaw | None = None

    mu_per_environment: ClassVar[bool] = True

    def __post_init__(self) -> None:
        put = object.__setattr__
        if not isinstance(self.params, (TwoBeamParams, SDOFParams)):
            raise ValueError(
                f"params must be a TwoBeamParams or an SDOFParams, got {type(self.params).__name__}"
            )
        put(self, "passive", passive_law(self.passive))
        self.check_settings(self.params.n_modes if isinstance(self.params, TwoBeamParams) else 1)
        self.check_sensors(lambda name: parse_sensor(name, self.plant_kind))
        self.check_spans(max(self.n_spans, 1))  # the SDOF mass: span 1, which its pulses name

    @property
    def plant_kind(self) -> str:
        """``"two-beam"`` or ``"sdof"``."""
        return "two-beam" if isinstance(self.params, TwoBeamParams) else "sdof"

    @property
    def n_spans(self) -> int:
        """The spans a pulse names (``beam``): the two beams, none on the SDOF mass."""
        return 2 if self.plant_kind == "two-beam" else 0

    @property
    def sensor_names(self) -> tuple[str, ...]:
        """The readings of ``obs="sensors"`` (the default tuple when ``sensors`` is not given)."""
        if self.sensors is not None:
            return self.sensors
        return DEFAULT_TWO_BEAM_SENSORS if self.plant_kind == "two-beam" else DEFAULT_SDOF_SENSORS

    @property
    def nominal_mu(self) -> float:
        """The friction coefficient of the nominal model: the middle of ``mu_range``, else the plant's."""
        return self.nominal_friction(self.params.mu)


@dataclass(frozen=True, kw_only=True)
class ChainEnvConfig(TaskSettings):
    """The settings of a chain environment (meaning and units in ``jointgym.envs.chain``'s docstring):
    ``jointgym.envs.config.TaskSettings`` (``mu_range`` drawn per joint and episode;
    ``model_modes`` per span, at most the plant's fewest; ``sensors`` from
    ``structure_sensor_names``, default all of them) and

    :param params: the structure
    """

    params: StructureParams = field(default_factory=StructureParams)

    def __post_init__(self) -> None:
        if not isinstance(self.params, StructureParams):
            raise ValueError(f"params must be a StructureParams, got {type(self.params).__name__}")
        if not any(kind == "active" for kind in self.params.kinds):
            raise ValueError("kinds must hold at least one 'active' joint (the action's entries)")
        self.check_settings(min(self.params.n_modes))
        catalogue = structure_sensor_names(self.params.kinds, self.params.n_spans)

        def check_name(name: Any) -> None:
            if name in catalogue:
                return
            kind, _, joint = str(name).partition(":")
            silent = [j + 1 for j, k in enumerate(self.params.kinds) if k in ("free", "locked")]
            why = (f" (joint {joint} is {self.params.kinds[int(joint) - 1]}: it has no readings)"
                   if kind in ("theta", "theta_dot", "moment") and joint.isdecimal() and int(joint) in silent
                   else "")
            raise ValueError(f"sensors: unknown sensor {name!r}{why}; this structure reads "
                             f"{', '.join(catalogue)}")

        self.check_sensors(check_name)
        self.check_spans(self.params.n_spans)

    @property
    def n_spans(self) -> int:
        return self.params.n_spans

    @property
    def sensor_names(self) -> tuple[str, ...]:
        """The readings of ``obs="sensors"`` (the whole catalogue when ``sensors`` is not given)."""
        if self.sensors is not None:
            return self.sensors
        return structure_sensor_names(self.params.kinds, self.params.n_spans)

    @property
    def nominal_mu(self) -> float:
        """The nominal model's friction coefficient: the middle of ``mu_range``, else joint 1's."""
        return self.nominal_friction(self.params.mu[0])


def with_observation(settings: Mapping[str, Any], obs: str) -> dict[str, Any]:
    """``settings`` observed through ``obs``: ``sensors`` (a task's readings) kept only with
    ``obs="sensors"``, which reads them (else ``None``, so that no task's readings come back)."""
    return {**settings, "obs": obs} if obs == "sensors" else {**settings, "sensors": None, "obs": obs}


class UnknownSettingError(TypeError, ValueError):
    """An environment setting that does not exist: a ``TypeError`` whose message holds Python's
    words for an unknown keyword argument (torchrl's ``GymEnv`` passes ``frameskip`` and retries
    without it when it gets one), and a ``ValueError``, as every other bad setting is."""


_SETTINGS = tuple(f.name for f in dataclasses.fields(JointEnvConfig) if f.name not in ("params", "passive"))
#: the settings every structure takes (``TaskSettings``)
TASK_SETTINGS = tuple(f.name for f in dataclasses.fields(TaskSettings))
#: defaults of the SDOF joint where they differ (``mu N_max = 50 N`` stops the largest default pulse)
_SDOF_DEFAULTS = {"N_max": 100.0, "x_range": (0.5, 0.5)}
#: the settings of a structure of spans, which the SDOF mass does not take
_SDOF_REFUSED = ("beams", "spans", "x_range", "model_modes")


def _split(kwargs: Mapping[str, Any], plant_fields: tuple[str, ...], env_id: str,
           settings: tuple[str, ...] = _SETTINGS, own: tuple[str, ...] = ("params", "passive")
           ) -> tuple[dict, dict]:
    """``gymnasium.make``'s keyword arguments split into the plant's fields and the settings
    (``None`` plant fields dropped); an unknown name raises ``UnknownSettingError`` listing the
    allowed (``own``: the config's own arguments, ``params`` first)."""
    unknown = set(kwargs) - set(plant_fields) - set(settings) - set(own)
    if unknown:
        from jointgym.envs.reward import REWARD_KEYS

        names = (own[0], *plant_fields, *own[1:], *settings)
        first = sorted(unknown)[0]  # Python's own words for it, which clients match on
        hint = closest_name(first, [*names, *REWARD_KEYS]) if first not in REWARD_KEYS else (
            " (reward and reference are the environment's options, gymnasium.make(id, reward=...), not its "
            "config's)")
        raise UnknownSettingError(f"{env_id}: unknown settings {sorted(unknown)} (got an unexpected keyword "
                                  f"argument {first!r}){hint}; allowed: {', '.join(names)}, and the "
                                  f"environment's {', '.join(REWARD_KEYS)}")
    plant = {k: v for k, v in kwargs.items() if k in plant_fields and v is not None}
    chosen = {k: v for k, v in kwargs.items() if k in settings}
    return plant, chosen


def _given_params(kwargs: Mapping[str, Any], kind: type) -> Any:
    """The ``params`` keyword if given (``ValueError`` unless it is a ``kind``), else ``kind()``."""
    params = kwargs.get("params")
    if params is not None and not isinstance(params, kind):
        article = "an" if kind is SDOFParams else "a"
        raise ValueError(f"params must be {article} {kind.__name__} or None, got {type(params).__name__}")
    return params if params is not None else kind()


def two_beam_config(**kwargs: Any) -> JointEnvConfig:
    """The config of ``jointgym/TwoBeam-v0`` from its keyword arguments: ``params`` (a
    ``TwoBeamParams``), single fields of it (``n_modes``, ``m1``...``zeta``; ``None`` keeps
    ``params``'s), ``passive`` and the ``JointEnvConfig`` settings (``beams``, the paper's word,
    is ``spans``)."""
    if "beams" in kwargs:
        if kwargs.get("spans") is not None:
            raise ValueError("give spans or beams (the two beams' name for it), not both")
        kwargs = {**{k: v for k, v in kwargs.items() if k != "beams"}, "spans": kwargs["beams"]}
    fields = ("n_modes", *(f.name for f in dataclasses.fields(TwoBeamParams) if f.name != "n_modes"))
    plant, settings = _split(kwargs, fields, "TwoBeam", own=("params", "passive", "beams"))
    params = _given_params(kwargs, TwoBeamParams)
    if plant:
        params = params.with_(**plant)
    return JointEnvConfig(params=params, passive=kwargs.get("passive"), **settings)


def sdof_config(**kwargs: Any) -> JointEnvConfig:
    """The config of ``jointgym/SDOFJoint-v0``: ``params`` (an ``SDOFParams``) or ``m, c, k, mu``,
    ``passive`` and the settings (no beams: the pulse acts on the mass)."""
    for name in _SDOF_REFUSED:
        if name in kwargs:
            raise ValueError(f"SDOFJoint: {name} does not apply to the SDOF joint")
    plant, settings = _split(kwargs, ("m", "c", "k", "mu"), "SDOFJoint",
                             tuple(name for name in _SETTINGS if name not in _SDOF_REFUSED))
    params = _given_params(kwargs, SDOFParams)
    if plant:
        fields = {"m": params.m, "c": params.c, "k": params.k, "mu": params.mu, **plant}
        params = SDOFParams(**fields)
    return JointEnvConfig(params=params, passive=kwargs.get("passive"), **{**_SDOF_DEFAULTS, **settings})


_STRUCTURE_FIELDS = tuple(f.name for f in dataclasses.fields(StructureParams))
_STRUCTURE_SETTINGS = tuple(f.name for f in dataclasses.fields(ChainEnvConfig) if f.name != "params")


#: the letters of the placement tables, taken for the joint kinds they name (``kinds=("A", "P", "F")``)
KIND_LETTERS = {"A": "active", "P": "passive", "L": "locked", "F": "free"}


def chain_config(**kwargs: Any) -> ChainEnvConfig:
    """The config of ``jointgym/BeamChain-v0`` from its keyword arguments: ``params`` (a
    ``StructureParams``) or its fields, and the ``ChainEnvConfig`` settings."""
    plant, settings = _split(kwargs, _STRUCTURE_FIELDS, "BeamChain", _STRUCTURE_SETTINGS, ("params",))
    if isinstance(plant.get("kinds"), (tuple, list)):
        plant["kinds"] = tuple(KIND_LETTERS.get(kind, kind) if isinstance(kind, str) else kind
                               for kind in plant["kinds"])
    laws = plant.get("passive")  # as on one joint: {"k0", "k1", "alpha"}, for all or one per joint
    if isinstance(laws, Mapping):
        plant["passive"] = passive_law(laws)
    elif isinstance(laws, (tuple, list)):
        plant["passive"] = tuple(passive_law(law) if isinstance(law, Mapping) else law for law in laws)
    params = _given_params(kwargs, StructureParams)
    if plant:
        params = params.with_(**plant)
    return ChainEnvConfig(params=params, **settings)
