"""Training configs in rl-baselines3-zoo's hyperparameter format, keyed by env id.

A file maps env ids to hyperparameters; besides PPO's own arguments it takes the zoo's
``n_timesteps``, ``policy``, ``n_envs``, ``normalize``, ``env_kwargs``, ``env_wrapper`` and
``policy_kwargs`` (a Python ``dict(...)`` expression, as in the zoo). The action parametrisation is
the zoo-style ``env_wrapper`` ``jointgym.training.actions.ActionParametrization`` with a ``kind``.
"""

from __future__ import annotations

import ast
import inspect
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import yaml
from stable_baselines3 import PPO

from jointgym.training.actions import ACTION_KINDS
from jointgym.training.networks import POLICY_NAME as ENERGY_POLICY

SHIPPED_CONFIG = Path(__file__).resolve().parent / "configs" / "ppo.yml"
WRAPPER_NAME = "jointgym.training.actions.ActionParametrization"

_PPO_KEYS = {
    name: param for name, param in inspect.signature(PPO.__init__).parameters.items()
    if name not in ("self", "policy", "env", "verbose", "seed", "device", "tensorboard_log",
                    "_init_setup_model", "policy_kwargs")
}
_ZOO_KEYS = {"n_timesteps", "policy", "n_envs", "normalize", "env_kwargs", "env_wrapper", "policy_kwargs"}
_FLOAT_KEYS = {"learning_rate", "gamma", "gae_lambda", "ent_coef", "vf_coef", "max_grad_norm", "target_kl",
               "clip_range", "clip_range_vf"}
_INT_KEYS = {"n_steps", "batch_size", "n_epochs", "sde_sample_freq", "stats_window_size"}
_BOOL_KEYS = {"use_sde", "normalize_advantage"}


_SCHEDULE_KEYS = {"learning_rate", "clip_range"}


@dataclass(frozen=True)
class LinearSchedule:
    """rl-baselines3-zoo's ``lin_<value>``: ``value * progress_remaining`` (1 -> 0 over training)."""

    initial: float

    def __call__(self, progress_remaining: float) -> float:
        return progress_remaining * self.initial


class ConfigError(ValueError):
    """A config problem, reported as one line naming the key."""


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
    ppo_kwargs: dict[str, Any] = field(default_factory=dict)
    raw: dict[str, Any] = field(default_factory=dict)


def _number(key: str, value: Any, kind: type) -> Any:
    if kind is bool:
        if not isinstance(value, bool):
            raise ConfigError(f"config key {key!r} must be true or false, got {value!r}")
        return value
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise ConfigError(f"config key {key!r} must be a number, got {value!r}")
    if kind is int:
        if float(value) != int(value):
            raise ConfigError(f"config key {key!r} must be an integer, got {value!r}")
        return int(value)
    return float(value)


def _parse_normalize(value: Any) -> dict[str, Any]:
    if isinstance(value, bool):
        return {"norm_obs": value, "norm_reward": value}
    if isinstance(value, str):
        try:
            value = ast.literal_eval(value)
        except (ValueError, SyntaxError):
            raise ConfigError(f"config key 'normalize' must be a bool or a dict, got {value!r}") from None
    if not isinstance(value, dict):
        raise ConfigError(f"config key 'normalize' must be a bool or a dict, got {value!r}")
    allowed = {"norm_obs", "norm_reward", "gamma", "clip_obs", "clip_reward", "epsilon"}
    for key in value:
        if key not in allowed:
            raise _unknown(f"normalize.{key}", allowed)
    return dict(value)


def _parse_policy_kwargs(value: Any) -> dict[str, Any]:
    if value is None:
        return {}
    if isinstance(value, dict):
        return dict(value)
    if not isinstance(value, str):
        raise ConfigError(f"config key 'policy_kwargs' must be a dict(...) string, got {value!r}")
    try:
        tree = ast.parse(value, mode="eval")
    except SyntaxError:
        raise ConfigError(f"config key 'policy_kwargs' is not a Python expression: {value!r}") from None
    allowed_names = {"dict", "list", "True", "False", "None"}
    for node in ast.walk(tree):
        if isinstance(node, ast.Name) and node.id not in allowed_names:
            raise ConfigError(
                f"config key 'policy_kwargs' may only use dict(...) and literals, found {node.id!r}"
            )
        if isinstance(node, ast.Attribute):
            raise ConfigError("config key 'policy_kwargs' may only use dict(...) and literals")
    code = compile(tree, "<policy_kwargs>", "eval")
    result = eval(code, {"__builtins__": {}}, {"dict": dict, "list": list})  # noqa: S307
    if not isinstance(result, dict):
        raise ConfigError("config key 'policy_kwargs' must evaluate to a dict")
    allowed = {"net_arch", "log_std_init", "ortho_init", "squash_output", "full_std", "use_expln",
               "activation_fn_name"}
    for key in result:
        if key not in allowed:
            raise _unknown(f"policy_kwargs.{key}", allowed)
    return result


def _parse_wrapper(value: Any) -> dict[str, Any]:
    if value is None:
        return {"kind": "force"}
    items = value if isinstance(value, list) else [value]
    if len(items) != 1:
        raise ConfigError(f"config key 'env_wrapper' takes one wrapper, {WRAPPER_NAME}")
    item = items[0]
    name, kwargs = (item, {}) if isinstance(item, str) else next(iter(item.items()))
    if name != WRAPPER_NAME or not isinstance(kwargs, dict):
        raise ConfigError(f"config key 'env_wrapper' must be {WRAPPER_NAME} with kind=..., got {item!r}")
    allowed = {"kind", "c_max", "f_max", "add_frac", "res_base", "repeat", "reward_scale", "lqr_shaping"}
    for key in kwargs:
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
    return action


def parse_config(data: dict[str, Any], env_id: str) -> TrainConfig:
    """Validate the hyperparameters of ``env_id`` in a zoo-format mapping."""
    if not isinstance(data, dict) or env_id not in data:
        known = ", ".join(data) if isinstance(data, dict) else "none"
        raise ConfigError(f"config has no entry for env {env_id!r} (entries: {known})")
    entry = data[env_id]
    if not isinstance(entry, dict):
        raise ConfigError(f"config entry {env_id!r} must be a mapping of hyperparameters")
    ppo_kwargs: dict[str, Any] = {}
    for key, value in entry.items():
        if key in _ZOO_KEYS:
            continue
        if key not in _PPO_KEYS:
            raise ConfigError(f"config key {key!r} is unknown (not a PPO argument nor a zoo key)")
        if key in _SCHEDULE_KEYS and isinstance(value, str) and value.startswith("lin_"):
            try:
                ppo_kwargs[key] = LinearSchedule(float(value[4:]))
            except ValueError:
                raise ConfigError(
                    f"config key {key!r} must be a number or lin_<number>, got {value!r}"
                ) from None
        elif key in _FLOAT_KEYS:
            ppo_kwargs[key] = _number(key, value, float)
        elif key in _INT_KEYS:
            ppo_kwargs[key] = _number(key, value, int)
        elif key in _BOOL_KEYS:
            ppo_kwargs[key] = _number(key, value, bool)
        else:
            raise ConfigError(f"config key {key!r} is not supported by jointgym train")
    n_timesteps = _number("n_timesteps", entry.get("n_timesteps", 1_000_000), int)
    n_envs = _number("n_envs", entry.get("n_envs", 8), int)
    if n_timesteps < 1 or n_envs < 1:
        raise ConfigError("config keys 'n_timesteps' and 'n_envs' must be >= 1")
    policy = entry.get("policy", "MlpPolicy")
    if policy not in ("MlpPolicy", ENERGY_POLICY):
        raise ConfigError(f"config key 'policy' must be 'MlpPolicy' or {ENERGY_POLICY!r}, got {policy!r}")
    env_kwargs = entry.get("env_kwargs") or {}
    if not isinstance(env_kwargs, dict):
        raise ConfigError("config key 'env_kwargs' must be a mapping")
    if policy == ENERGY_POLICY and env_kwargs.get("obs") != "normalized":
        raise ConfigError(f"config key 'policy' {ENERGY_POLICY!r} needs env_kwargs obs: normalized")
    return TrainConfig(
        env_id=env_id, n_timesteps=n_timesteps, n_envs=n_envs, policy=policy,
        normalize=_parse_normalize(entry.get("normalize", False)), env_kwargs=dict(env_kwargs),
        action=_parse_wrapper(entry.get("env_wrapper")),
        policy_kwargs=_parse_policy_kwargs(entry.get("policy_kwargs")), ppo_kwargs=ppo_kwargs,
        raw=dict(entry),
    )


def load_config(path: str | Path | None, env_id: str) -> TrainConfig:
    """Read and validate a YAML config (default: the shipped ``configs/ppo.yml``)."""
    path = Path(path) if path is not None else SHIPPED_CONFIG
    try:
        text = path.read_text()
    except OSError as error:
        raise ConfigError(f"--config {path}: cannot read ({error.strerror or error})") from None
    try:
        data = yaml.safe_load(text)
    except yaml.YAMLError as error:
        raise ConfigError(f"--config {path}: not valid YAML ({str(error).splitlines()[0]})") from None
    return parse_config(data, env_id)
