"""Search spaces of ``jointgym sweep``: Optuna distributions over the keys of a ``jointgym train`` config.

A space file is YAML mapping each key to one distribution::

    learning_rate: {low: 1.0e-5, high: 1.0e-3, log: true}   # float (log-uniform)
    n_epochs: {choices: [5, 10, 20]}                         # categorical
    wrapper.res_base: {low: 4, high: 64, log: true}          # integer: both bounds integers

A plain key is a hyperparameter of the config entry (a PPO argument or a zoo key such as
``n_envs``), ``wrapper.<name>`` an option of the action parametrisation (``env_wrapper``) and
``env.<name>`` an environment argument (``env_kwargs``). Every value a key can take is checked
against the config (and, for wrapper and env keys, by building one environment) before any trial.
"""

from __future__ import annotations

import copy
from pathlib import Path
from typing import Any

import optuna
from optuna.distributions import (
    BaseDistribution,
    CategoricalDistribution,
    FloatDistribution,
    IntDistribution,
)

from jointgym.training.entries import CONFIGS_DIR, ConfigError, load_yaml, shipped_config
from jointgym.training.ppo.config import WRAPPER_NAME, TrainConfig, parse_config

SHIPPED_SPACES = CONFIGS_DIR / "spaces"
WRAPPER_PREFIX = "wrapper."
ENV_PREFIX = "env."
#: plain keys a space may not search: set by --timesteps, or searched through their prefixed keys
RESERVED_KEYS = ("n_timesteps", "env_kwargs", "env_wrapper")


class SpaceError(ValueError):
    """A search-space problem, reported as one line naming the key."""


def _distribution(key: str, spec: Any) -> BaseDistribution:
    if not isinstance(spec, dict):
        raise SpaceError(f"space key {key!r} must be {{low, high[, log]}} or {{choices}}, got {spec!r}")
    fields = set(spec)
    try:
        if fields == {"choices"}:
            choices = spec["choices"]
            if not isinstance(choices, list) or not choices:
                raise SpaceError(f"space key {key!r}: choices must be a non-empty list, got {choices!r}")
            return CategoricalDistribution(choices)
        if fields in ({"low", "high"}, {"low", "high", "log"}):
            low, high, log = spec["low"], spec["high"], spec.get("log", False)
            if not isinstance(log, bool):
                raise SpaceError(f"space key {key!r}: log must be true or false, got {log!r}")
            for name, value in (("low", low), ("high", high)):
                if isinstance(value, bool) or not isinstance(value, (int, float)):
                    raise SpaceError(f"space key {key!r}: {name} must be a number, got {value!r}")
            if low > high:
                raise SpaceError(f"space key {key!r}: low {low} is above high {high}")
            if log and low <= 0:
                raise SpaceError(f"space key {key!r}: log needs low > 0, got {low}")
            if isinstance(low, int) and isinstance(high, int):
                return IntDistribution(low, high, log=log)
            return FloatDistribution(float(low), float(high), log=log)
    except ValueError as error:  # Optuna's own checks (e.g. choices of mixed types)
        raise SpaceError(f"space key {key!r}: {error}") from None
    raise SpaceError(f"space key {key!r} takes low/high[/log] or choices, got fields {sorted(fields)}")


def parse_space(data: Any) -> dict[str, BaseDistribution]:
    """The distributions of a space mapping (not yet checked against a config)."""
    if not isinstance(data, dict) or not data:
        raise SpaceError("space file must map at least one key to a distribution")
    space = {}
    for key, spec in data.items():
        if not isinstance(key, str):
            raise SpaceError(f"space key {key!r} must be a string")
        if key in RESERVED_KEYS:
            raise SpaceError(f"space key {key!r} cannot be searched (use --timesteps, wrapper.<name> or "
                             "env.<name>)")
        space[key] = _distribution(key, spec)
    return space


def load_space(path: str | Path) -> dict[str, BaseDistribution]:
    """Read a space YAML file: ``path``, or where it is not a file, the shipped space it names
    (``actions``, ``spaces/actions.yml`` or ``jointgym/training/configs/spaces/actions.yml`` from
    any working folder)."""
    given = path = Path(path)
    if not path.is_file():
        # a path under the shipped configs, or a bare name of a shipped space; a path of the
        # user's own that does not exist stays theirs (and is not found)
        named = shipped_config(path)
        if not named.is_file() and len(path.parts) == 1:
            named = shipped_config(Path("spaces") / path.name)
        path = named if named.is_file() and (len(path.parts) == 1 or "configs" in path.parts) else given
    try:
        text = path.read_text()
    except (OSError, UnicodeDecodeError) as error:
        reason = getattr(error, "strerror", None) or error
        shipped = ", ".join(p.stem for p in sorted((CONFIGS_DIR / "spaces").glob("*.yml")))
        raise SpaceError(f"--space {path}: cannot read ({reason}); the shipped spaces are taken by name "
                         f"from any folder: {shipped}") from None
    return parse_space(load_yaml(text, f"--space {path}", SpaceError))


def apply_params(entry: dict[str, Any], params: dict[str, Any]) -> dict[str, Any]:
    """A copy of the config ``entry`` with ``params`` (space keys -> values) substituted."""
    entry = copy.deepcopy(entry)
    for key, value in params.items():
        if key.startswith(WRAPPER_PREFIX):
            wrapper = entry.get("env_wrapper") or [WRAPPER_NAME]
            item = wrapper[0] if isinstance(wrapper, list) and wrapper else wrapper
            name, kwargs = (item, {}) if isinstance(item, str) else next(iter(item.items()))
            entry["env_wrapper"] = [{name: {**(kwargs or {}), key[len(WRAPPER_PREFIX):]: value}}]
        elif key.startswith(ENV_PREFIX):
            entry["env_kwargs"] = {**(entry.get("env_kwargs") or {}), key[len(ENV_PREFIX):]: value}
        else:
            entry[key] = value
    return entry


def trial_config(entry: dict[str, Any], env_id: str, params: dict[str, Any]) -> TrainConfig:
    """The validated training config of one trial."""
    return parse_config({env_id: apply_params(entry, params)}, env_id)


def _extremes(distribution: BaseDistribution) -> list[Any]:
    if isinstance(distribution, CategoricalDistribution):
        return list(distribution.choices)
    return [distribution.low, distribution.high]


def check_space(space: dict[str, BaseDistribution], entry: dict[str, Any], env_id: str) -> None:
    """Raise ``SpaceError`` naming the first key the config cannot take at one of its values.

    Each key is set alone to its bounds (or each choice) on the config; wrapper and env keys also
    build one environment, which checks the environment's own arguments.
    """
    from jointgym.training.ppo.train import build_env

    for key, distribution in space.items():
        for value in _extremes(distribution):
            try:
                config = trial_config(entry, env_id, {key: value})
                if key.startswith((WRAPPER_PREFIX, ENV_PREFIX)):
                    build_env(config, 1, 0)[0].close()
            except (ConfigError, TypeError, ValueError) as error:
                message = str(error).splitlines()[0] if str(error) else type(error).__name__
                raise SpaceError(f"space key {key!r} = {value!r}: {message}") from None


def suggest(trial: optuna.Trial, space: dict[str, BaseDistribution]) -> dict[str, Any]:
    """Sample (or, in a retried trial, read back) every key of ``space``."""
    params: dict[str, Any] = {}
    for key, d in space.items():
        if isinstance(d, CategoricalDistribution):
            params[key] = trial.suggest_categorical(key, d.choices)
        elif isinstance(d, IntDistribution):
            params[key] = trial.suggest_int(key, d.low, d.high, log=d.log)
        else:
            params[key] = trial.suggest_float(key, d.low, d.high, log=d.log)
    return params


def space_to_json(space: dict[str, BaseDistribution]) -> dict[str, str]:
    """A comparable, storable form of ``space`` (Optuna's distribution JSON)."""
    return {key: optuna.distributions.distribution_to_json(d) for key, d in space.items()}
