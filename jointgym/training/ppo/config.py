"""Training configs in rl-baselines3-zoo's hyperparameter format, keyed by env id.

A file maps env ids to hyperparameters; besides PPO's own arguments it takes the zoo's
``n_timesteps``, ``policy``, ``n_envs``, ``normalize``, ``env_kwargs``, ``env_wrapper`` and
``policy_kwargs`` (a Python ``dict(...)`` expression, as in the zoo). The action parametrisation is
the zoo-style ``env_wrapper`` ``jointgym.training.ppo.action_wrappers.ActionParametrization`` with a ``kind``.
``env_kwargs`` are applied on top of the defaults the env id registers (so an entry for
``jointgym/TwoBeam-normalized-v0`` needs none for its observation). Every value is checked here,
before anything is built: a problem is one ``ConfigError`` naming the key.
"""

from __future__ import annotations

import inspect
import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from stable_baselines3 import PPO, SAC

from jointgym.agents.actions import ACTION_KINDS, ACTION_OPTIONS
from jointgym.agents.networks import ASYMMETRIC_NAME as ASYMMETRIC_POLICY
from jointgym.agents.networks import NETWORK_CLASSES, check_policy_kwargs
from jointgym.agents.networks import POLICY_NAME as ENERGY_POLICY
from jointgym.dynamics.validation import quote
from jointgym.training.entries import (
    CONFIGS_DIR,
    ConfigError,
    check_number,
    config_entry,
    entry_id,
    python_literal,
    read_yaml,
    registered_kwargs,
)
from jointgym.training.ppo.action_wrappers import REWARD_SCALE_NAME

SHIPPED_CONFIG = CONFIGS_DIR / "ppo.yml"
#: per-step PPO on the readings with the difference reward (the realistic tasks)
SHIPPED_PER_STEP_CONFIG = CONFIGS_DIR / "per-step.yml"
#: SAC per step on the readings with the difference reward
SHIPPED_SAC_CONFIG = CONFIGS_DIR / "sac.yml"
WRAPPER_NAME = "jointgym.training.ppo.action_wrappers.ActionParametrization"
#: the wrapper's name before the PPO trainer had a package of its own, still accepted in configs
LEGACY_WRAPPER_NAME = "jointgym.training.actions.ActionParametrization"

_NOT_CONFIG = ("self", "policy", "env", "verbose", "seed", "device", "tensorboard_log", "_init_setup_model",
               "policy_kwargs", "replay_buffer_class", "replay_buffer_kwargs", "action_noise")
#: the per-step learners ``jointgym train`` runs on a zoo-format config: PPO, and SAC off-policy
ALGORITHMS = {"ppo": PPO, "sac": SAC}
#: each learner's own arguments a config may give
_ALGO_KEYS = {
    algo: {name for name in inspect.signature(cls.__init__).parameters if name not in _NOT_CONFIG}
    for algo, cls in ALGORITHMS.items()
}
_ZOO_KEYS = {"n_timesteps", "policy", "n_envs", "normalize", "env_kwargs", "env_wrapper", "policy_kwargs",
             "frame_stack", "vec_env_wrapper", "callback"}
#: the most readings a policy's memory may stack (``frame_stack``)
MAX_FRAMES = 64
_FLOAT_KEYS = {"learning_rate", "gamma", "gae_lambda", "ent_coef", "vf_coef", "max_grad_norm", "target_kl",
               "clip_range", "clip_range_vf", "tau"}
_INT_KEYS = {"n_steps", "batch_size", "n_epochs", "sde_sample_freq", "stats_window_size", "buffer_size",
             "learning_starts", "train_freq", "gradient_steps", "target_update_interval"}
_BOOL_KEYS = {"use_sde", "normalize_advantage", "use_sde_at_warmup", "optimize_memory_usage"}
#: SAC's keys that take ``auto`` (or ``auto_<initial value>`` for ``ent_coef``) besides a number
_AUTO_KEYS = {"ent_coef", "target_entropy"}


_SCHEDULE_KEYS = {"learning_rate", "clip_range"}
#: the largest PPO budget [environment steps]: about a day at this machine's 1e5 steps/s
MAX_TIMESTEPS = 10**10
#: allowed ranges (inclusive) of the numeric PPO keys; a key not listed takes any finite value
_RANGES = {
    "learning_rate": (1e-12, 1.0), "gamma": (0.0, 1.0), "gae_lambda": (0.0, 1.0), "ent_coef": (0.0, 1e3),
    "vf_coef": (0.0, 1e3), "max_grad_norm": (1e-12, 1e12), "target_kl": (1e-12, 1e3),
    "clip_range": (1e-12, 1e3), "clip_range_vf": (1e-12, 1e3), "n_steps": (1, 1_000_000),
    "batch_size": (2, 10_000_000), "n_epochs": (1, 10_000), "sde_sample_freq": (-1, 1_000_000),
    "stats_window_size": (1, 1_000_000), "n_timesteps": (1, MAX_TIMESTEPS), "n_envs": (1, 16384),
    "tau": (0.0, 1.0), "buffer_size": (1, 2_000_000), "learning_starts": (0, 10**9),
    "train_freq": (1, 1_000_000), "gradient_steps": (1, 10_000), "target_update_interval": (1, 1_000_000),
}
#: the largest rollout buffer, n_envs * n_steps transitions (memory and minutes beyond it)
MAX_ROLLOUT = 10_000_000
#: the old module path of the energy-scaled policy, still accepted in configs
_LEGACY_POLICY_NAMES = {"jointgym.training.networks.EnergyScaledValuePolicy": ENERGY_POLICY}


@dataclass(frozen=True)
class LinearSchedule:
    """rl-baselines3-zoo's ``lin_<value>``: ``value * progress_remaining`` (1 -> 0 over training)."""

    initial: float

    def __call__(self, progress_remaining: float) -> float:
        return progress_remaining * self.initial


def _unknown(key: str, allowed: set[str]) -> ConfigError:
    return ConfigError(f"config key {key!r} is unknown; allowed: {', '.join(sorted(allowed))}")


@dataclass
class TrainConfig:
    """A validated config for one env id."""

    env_id: str
    n_timesteps: int
    n_envs: int
    policy: str
    normalize: dict[str, Any]
    env_kwargs: dict[str, Any]
    action: dict[str, Any]
    policy_kwargs: dict[str, Any]
    algo_kwargs: dict[str, Any] = field(default_factory=dict)
    raw: dict[str, Any] = field(default_factory=dict)
    #: readings the policy's memory stacks (0: no memory, the observation as it is)
    frame_stack: int = 0
    #: the options of a teacher before PPO learns (``callback`` ``TeacherCallback``), or None
    teacher: dict[str, Any] | None = None
    #: the learner (``ALGORITHMS``); ``algo_kwargs`` are its own arguments
    algo: str = "ppo"


def _number(key: str, value: Any, kind: type) -> Any:
    """``value`` as ``kind`` (bool, int or float), finite and in ``_RANGES[key]`` if listed."""
    return check_number(key, value, kind, *_RANGES.get(key, (-math.inf, math.inf)))


def check_key(key: str, value: Any, kind: type) -> Any:
    """``value`` of the config key ``key`` as ``kind``, through the key's own check and range
    (``_RANGES``): what a command-line override of the key must pass too."""
    return _number(key, value, kind)


def _parse_normalize(value: Any) -> dict[str, Any]:
    if isinstance(value, bool):
        return {"norm_obs": value, "norm_reward": value}
    if isinstance(value, str):
        value = python_literal("normalize", value)
    if not isinstance(value, dict):
        raise ConfigError(f"config key 'normalize' must be a bool or a dict, got {quote(value)}")
    kinds = {"norm_obs": bool, "norm_reward": bool, "gamma": float, "clip_obs": float, "clip_reward": float,
             "epsilon": float}
    checked: dict[str, Any] = {}
    for key, item in value.items():
        if key not in kinds:
            raise _unknown(f"normalize.{key}", set(kinds))
        checked[key] = _number(f"normalize.{key}", item, kinds[key])
        if kinds[key] is float and not (0.0 <= checked[key] <= 1.0 if key == "gamma" else checked[key] > 0):
            raise ConfigError(f"config key 'normalize.{key}' must be "
                              f"{'in [0, 1]' if key == 'gamma' else '> 0'}, got {item!r}")
    return checked


def _parse_policy_kwargs(value: Any) -> dict[str, Any]:
    if value is None:
        return {}
    if isinstance(value, dict):
        return _checked_policy_kwargs(value)
    if not isinstance(value, str):
        raise ConfigError(f"config key 'policy_kwargs' must be a dict(...) string, got {quote(value)}")
    return _checked_policy_kwargs(python_literal("policy_kwargs", value))


def _checked_policy_kwargs(value: Any) -> dict[str, Any]:
    try:
        return check_policy_kwargs(value, "config ")
    except ValueError as error:
        raise ConfigError(str(error)) from None


def _parse_wrapper(value: Any) -> dict[str, Any]:
    if value is None:
        return {"kind": "force"}
    items = value if isinstance(value, list) else [value]
    if len(items) != 1:
        raise ConfigError(f"config key 'env_wrapper' takes one wrapper, {WRAPPER_NAME}")
    item = items[0]
    name, kwargs = (item, {}) if isinstance(item, str) else next(iter(item.items()))
    if name not in (WRAPPER_NAME, LEGACY_WRAPPER_NAME) or not isinstance(kwargs, dict):
        raise ConfigError(f"config key 'env_wrapper' must be {WRAPPER_NAME} with kind=..., got {item!r}")
    allowed = {"kind", *ACTION_OPTIONS} - {"reward_scale"}
    for key in kwargs:
        if key == "reward_scale":
            raise ConfigError(f"config key 'env_wrapper.reward_scale' is a training detail: give it as "
                              f"vec_env_wrapper {REWARD_SCALE_NAME} with scale=...")
        if key not in allowed:
            raise _unknown(f"env_wrapper.{key}", allowed)
    kind = kwargs.get("kind", "force")
    if kind not in ACTION_KINDS:
        raise ConfigError(
            f"config key 'env_wrapper.kind' must be one of {', '.join(ACTION_KINDS)}, got {kind!r}"
        )
    action: dict[str, Any] = {"kind": kind}
    for key, value in kwargs.items():
        if key == "repeat":
            action[key] = _number("env_wrapper.repeat", value, int)
            if action[key] < 1:
                raise ConfigError("config key 'env_wrapper.repeat' must be >= 1")
        elif key != "kind":
            action[key] = _number(f"env_wrapper.{key}", value, float)
    try:  # the map's own checks (res_base > 1, positive gains, ...), named by their config key
        from jointgym.agents.actions import ActionMap, map_params

        ActionMap.check_params(**map_params(action))
    except ValueError as error:
        raise ConfigError(f"config key 'env_wrapper': {error}") from None
    return action


def _parse_callback(value: Any, action: dict[str, Any]) -> dict[str, Any] | None:
    """The teacher's options of a ``callback`` entry (``TEACHER_NAME`` only), None without one."""
    from jointgym.training.ppo.teacher import TEACHER_KINDS, TEACHER_NAME, check_teacher_options

    if value is None:
        return None
    items = value if isinstance(value, list) else [value]
    options: Any = None
    if len(items) == 1 and items[0] == TEACHER_NAME:
        options = {}
    elif len(items) == 1 and isinstance(items[0], dict) and list(items[0]) == [TEACHER_NAME]:
        options = items[0][TEACHER_NAME] or {}
    if not isinstance(options, dict):
        raise ConfigError(f"config key 'callback' must be {TEACHER_NAME} with its options, got {value!r}")
    try:
        options = check_teacher_options(options)
    except ValueError as error:
        raise ConfigError(f"config key 'callback': {error}") from None
    if action["kind"] not in TEACHER_KINDS:
        raise ConfigError(f"config key 'callback': a teacher fits the actions {', '.join(TEACHER_KINDS)}; "
                          f"env_wrapper.kind is {action['kind']!r}")
    return options


def migrate_entry(entry: dict[str, Any]) -> dict[str, Any]:
    """A config entry written for an earlier jointgym, in today's form: the wrapper's former dotted
    name (``LEGACY_WRAPPER_NAME``) replaced, and an ``env_wrapper`` reward scale moved to
    ``vec_env_wrapper`` (``REWARD_SCALE_NAME``). Anything else is returned as it is."""
    wrappers = entry.get("env_wrapper")
    if not isinstance(wrappers, list) or len(wrappers) != 1 or not isinstance(wrappers[0], dict):
        return entry
    ((name, kwargs),) = wrappers[0].items() if len(wrappers[0]) == 1 else ((None, None),)
    if name not in (WRAPPER_NAME, LEGACY_WRAPPER_NAME) or not isinstance(kwargs, dict):
        return entry
    kwargs = dict(kwargs)
    migrated = {**entry, "env_wrapper": [{WRAPPER_NAME: kwargs}]}
    scale = kwargs.pop("reward_scale", None)
    if scale is not None and "vec_env_wrapper" not in entry:
        migrated["vec_env_wrapper"] = [{REWARD_SCALE_NAME: {"scale": scale}}]
    elif scale is not None:
        kwargs["reward_scale"] = scale  # both given: left for the parser to refuse
    return migrated


def _parse_reward_scale(value: Any) -> float:
    """The ``scale`` of a ``vec_env_wrapper`` entry (``REWARD_SCALE_NAME`` only), 1 without one."""
    if value is None:
        return 1.0
    items = value if isinstance(value, list) else [value]
    kwargs: Any = None
    if len(items) == 1 and items[0] == REWARD_SCALE_NAME:
        kwargs = {}
    elif len(items) == 1 and isinstance(items[0], dict) and list(items[0]) == [REWARD_SCALE_NAME]:
        kwargs = items[0][REWARD_SCALE_NAME]
    if not isinstance(kwargs, dict) or set(kwargs) - {"scale"}:
        raise ConfigError(f"config key 'vec_env_wrapper' must be {REWARD_SCALE_NAME} with scale=..., "
                          f"got {value!r}")
    scale = _number("vec_env_wrapper.scale", kwargs.get("scale", 1.0), float)
    if scale <= 0:
        raise ConfigError(f"config key 'vec_env_wrapper.scale' must be > 0, got {scale!r}")
    return scale


def _auto_or_number(key: str, value: Any) -> Any:
    """SAC's ``ent_coef`` (``auto``, ``auto_<number>`` or a number > 0) or ``target_entropy``
    (``auto`` or a number)."""
    if value == "auto":
        return value
    if key == "ent_coef" and isinstance(value, str) and value.startswith("auto_"):
        try:
            if float(value[5:]) > 0 and math.isfinite(float(value[5:])):
                return value
        except ValueError:
            pass
        raise ConfigError(f"config key 'ent_coef' must be a number, auto or auto_<number > 0>, got {value!r}")
    return _number(key, value, float)


def parse_config(data: dict[str, Any], env_id: str | None = None, algo: str = "ppo") -> TrainConfig:
    """Validate the hyperparameters of ``env_id`` in a zoo-format mapping (``None``: its only entry)
    for the learner ``algo`` (``ALGORITHMS``)."""
    if algo not in ALGORITHMS:
        raise ConfigError(f"algo must be one of {', '.join(ALGORITHMS)}, got {algo!r}")
    env_id, entry = config_entry(data, env_id)
    algo_kwargs: dict[str, Any] = {}
    for key, value in entry.items():
        if key in _ZOO_KEYS:
            continue
        if key not in _ALGO_KEYS[algo]:
            raise ConfigError(f"config key {key!r} is unknown (not a {algo.upper()} argument nor a zoo key)")
        if algo == "sac" and key in _AUTO_KEYS:
            algo_kwargs[key] = _auto_or_number(key, value)
        elif key in _SCHEDULE_KEYS and isinstance(value, str) and value.startswith("lin_"):
            try:
                algo_kwargs[key] = LinearSchedule(float(value[4:]))
            except ValueError:
                raise ConfigError(
                    f"config key {key!r} must be a number or lin_<number>, got {value!r}"
                ) from None
        elif key in _FLOAT_KEYS:
            algo_kwargs[key] = _number(key, value, float)
        elif key in _INT_KEYS:
            algo_kwargs[key] = _number(key, value, int)
        elif key in _BOOL_KEYS:
            algo_kwargs[key] = _number(key, value, bool)
        else:
            raise ConfigError(f"config key {key!r} is not supported by jointgym train")
    n_timesteps = _number("n_timesteps", entry.get("n_timesteps", 1_000_000), int)
    n_envs = _number("n_envs", entry.get("n_envs", 8), int)
    if algo == "ppo":
        check_rollout(n_envs, algo_kwargs.get("n_steps", 2048))
    policy = entry.get("policy", "MlpPolicy")
    policy = _LEGACY_POLICY_NAMES.get(policy, policy) if isinstance(policy, str) else policy
    if algo == "sac" and policy != "MlpPolicy":
        raise ConfigError(f"config key 'policy' of SAC must be MlpPolicy (SAC's own actor and critics), "
                          f"got {policy!r}")
    if policy not in NETWORK_CLASSES:
        raise ConfigError(f"config key 'policy' must be one of {', '.join(NETWORK_CLASSES)}, got {policy!r}")
    env_kwargs = entry.get("env_kwargs") or {}
    if not isinstance(env_kwargs, dict):
        raise ConfigError("config key 'env_kwargs' must be a mapping")
    env_kwargs = {**registered_kwargs(env_id), **env_kwargs}
    if policy == ENERGY_POLICY and env_kwargs.get("obs") != "normalized":
        raise ConfigError(f"config key 'policy' {ENERGY_POLICY!r} needs env_kwargs obs: normalized")
    frame_stack = _number("frame_stack", entry.get("frame_stack", 0), int)
    if not 0 <= frame_stack <= MAX_FRAMES:
        raise ConfigError(f"config key 'frame_stack' must be in [0, {MAX_FRAMES}], got {frame_stack}")
    action = _parse_wrapper(entry.get("env_wrapper"))
    scale = _parse_reward_scale(entry.get("vec_env_wrapper"))
    if scale != 1.0:
        action["reward_scale"] = scale
    if policy == ASYMMETRIC_POLICY and not frame_stack:
        raise ConfigError(f"config key 'policy' {ASYMMETRIC_POLICY!r} needs frame_stack >= 1")
    from jointgym.envs.task_env import is_several_joint

    if policy == ASYMMETRIC_POLICY and is_several_joint(env_id):
        raise ConfigError(f"config key 'policy' {ASYMMETRIC_POLICY!r}: its critic reads one joint's plant; "
                          "on the several-joint tasks the policy is MlpPolicy")
    policy_kwargs = _parse_policy_kwargs(entry.get("policy_kwargs"))
    if "privileged" in policy_kwargs:
        raise ConfigError("config key 'policy_kwargs.privileged' is set by jointgym train, not the config")
    if algo == "sac":
        extra = sorted(set(policy_kwargs) - {"net_arch", "log_std_init", "use_expln"})
        if extra or isinstance(policy_kwargs.get("net_arch"), dict):
            raise ConfigError(f"config key 'policy_kwargs' of SAC takes net_arch (a list of layer sizes, "
                              f"shared by the actor and the critics), log_std_init and use_expln; got "
                              f"{', '.join(extra) or 'net_arch as a mapping'}")
    if policy_kwargs.get("squash_output") and not algo_kwargs.get("use_sde", False):
        raise ConfigError("config key 'policy_kwargs.squash_output' needs use_sde: true")
    return TrainConfig(
        env_id=env_id, n_timesteps=n_timesteps, n_envs=n_envs, policy=policy,
        normalize=_parse_normalize(entry.get("normalize", False)), env_kwargs=env_kwargs,
        action=action,
        policy_kwargs=policy_kwargs, algo_kwargs=algo_kwargs,
        raw=dict(entry), frame_stack=frame_stack,
        teacher=_parse_callback(entry.get("callback"), action), algo=algo,
    )


def check_rollout(n_envs: int, n_steps: int) -> None:
    """Refuse a rollout buffer beyond ``MAX_ROLLOUT`` transitions (``n_envs`` x ``n_steps``)."""
    if n_envs * n_steps > MAX_ROLLOUT:
        raise ConfigError(f"config keys 'n_envs' x 'n_steps' = {n_envs} x {n_steps} = {n_envs * n_steps} "
                          f"transitions per rollout; at most {MAX_ROLLOUT}")


def shipped_configs_with(env_id: str) -> list[Path]:
    """The shipped per-step configs (``configs/*.yml``, PPO's and SAC's) with an entry for ``env_id``
    (an id, or a task's bare name as ``entry_id`` reads it)."""
    found = []
    for path in sorted(CONFIGS_DIR.glob("*.yml")):
        try:
            data = read_yaml(path)
        except ConfigError:
            continue
        if isinstance(data, dict) and entry_id(data, env_id) in data and path.name not in ("cma-es.yml",
                                                                                          "ppo-gain.yml"):
            found.append(path)
    return found


def load_config(path: str | Path | None, env_id: str | None = None, algo: str = "ppo") -> TrainConfig:
    """Read and validate a YAML config (default: the shipped ``configs/ppo.yml``, for SAC
    ``configs/sac.yml``); without a path and an entry for ``env_id`` there, the error names the
    shipped configs that have one."""
    default = SHIPPED_SAC_CONFIG if algo == "sac" else SHIPPED_CONFIG
    data = read_yaml(Path(path) if path is not None else default)
    if path is None and env_id is not None and isinstance(data, dict) and entry_id(data, env_id) not in data:
        others = [f"jointgym/training/configs/{p.name}" for p in shipped_configs_with(env_id)]
        where = (f"shipped configs with one: {', '.join(others)} (pass --config)" if others
                 else "no shipped config has one")
        raise ConfigError(f"the default config ({default.name}) has no entry {env_id!r}; {where}; "
                          "or train the gain law with --algo cma-es or --algo ppo-gain")
    return parse_config(data, env_id, algo)
