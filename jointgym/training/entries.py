"""Config files of every trainer: reading one, picking an env id's entry and checking a value.

A config maps env ids to settings (rl-baselines3-zoo's layout). Each trainer declares its own keys
and ranges (:mod:`jointgym.training.ppo.config`, :mod:`jointgym.training.cma_es`,
:mod:`jointgym.training.ppo.gain`); reading the file, picking the entry and the one-line messages
for a bad value are here, once.
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any

import yaml

from jointgym.dynamics.validation import finite_number

#: the shipped configs (``ppo.yml``, ``cma-es.yml``, ``ppo-gain.yml``, ``spaces/``, ``variants/``)
CONFIGS_DIR = Path(__file__).resolve().parent / "configs"


class ConfigError(ValueError):
    """A config problem, reported as one line naming the key."""


def read_yaml(path: Path) -> dict[str, Any]:
    """The parsed YAML of a config file (``ConfigError`` if unreadable, not YAML, or not a
    mapping of env ids)."""
    try:
        text = path.read_text()
    except OSError as error:
        raise ConfigError(f"--config {path}: cannot read ({error.strerror or error})") from None
    try:
        data = yaml.safe_load(text)
    except yaml.YAMLError as error:
        raise ConfigError(f"--config {path}: not valid YAML ({str(error).splitlines()[0]})") from None
    if not isinstance(data, dict):
        held = "nothing" if data is None else type(data).__name__
        raise ConfigError(f"--config {path}: not a YAML or JSON config (a config maps env ids to "
                          f"hyperparameters; this file holds {held})")
    return data


def config_entry(data: Any, env_id: str | None) -> tuple[str, dict[str, Any]]:
    """``(env_id, entry)`` of a parsed config keyed by env id (``env_id`` None: its only entry);
    ``ConfigError`` naming what is missing."""
    if not isinstance(data, dict) or not data:
        raise ConfigError("config: a mapping of env ids to hyperparameters is expected")
    if env_id is None:
        if len(data) != 1:
            raise ConfigError(f"config has entries {', '.join(map(str, data))}: pick one with --env")
        env_id = next(iter(data))
    if env_id not in data:
        raise ConfigError(f"config has no entry {env_id!r}; entries: {', '.join(map(str, data))}")
    entry = data[env_id]
    if not isinstance(entry, dict):
        raise ConfigError(f"config entry {env_id!r} must be a mapping, got {entry!r}")
    return str(env_id), entry


def check_number(key: str, value: Any, kind: type, low: float = -math.inf, high: float = math.inf) -> Any:
    """``value`` of config key ``key`` as ``kind`` (bool, int or float), finite and in
    ``[low, high]``; ``ConfigError`` naming the key and what it takes otherwise."""
    if kind is bool:
        if not isinstance(value, bool):
            raise ConfigError(f"config key {key!r} must be true or false, got {value!r}")
        return value
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise ConfigError(f"config key {key!r} must be a number, got {value!r}")
    if not finite_number(value):
        raise ConfigError(f"config key {key!r} must be a finite number, got {value!r}")
    if kind is int and float(value) != int(value):
        raise ConfigError(f"config key {key!r} must be an integer, got {value!r}")
    if not low <= value <= high:
        raise ConfigError(f"config key {key!r} must be in [{low:g}, {high:g}], got {value!r}")
    return kind(value)


def registered_kwargs(env_id: str) -> dict[str, Any]:
    """The default kwargs the env id registers (``ConfigError`` for an unknown id)."""
    import gymnasium as gym  # the ids are registered: importing jointgym ran jointgym/__init__

    try:
        return dict(gym.spec(env_id).kwargs)
    except gym.error.Error as error:
        raise ConfigError(f"config entry {env_id!r}: not a registered env id ({error})") from None
