"""Config files of every trainer: reading one, picking an env id's entry and checking a value.

A config maps env ids to settings (rl-baselines3-zoo's layout). Each trainer declares its own keys
and ranges (``jointgym.training.ppo.config``, ``jointgym.training.cma_es``,
``jointgym.training.ppo.gain``); reading the file, picking the entry and the one-line messages
for a bad value are here, once.
"""

from __future__ import annotations

import ast
import math
from pathlib import Path
from typing import Any

import yaml

from jointgym.dynamics.validation import finite_number, quote

#: the shipped configs (``ppo.yml``, ``cma-es.yml``, ``ppo-gain.yml``, ``spaces/``, ``variants/``)
CONFIGS_DIR = Path(__file__).resolve().parent / "configs"


class ConfigError(ValueError):
    """A config problem, reported as one line naming the key."""


#: the most nodes a YAML file may hold once its aliases are expanded (each use of an anchor counts
#: its nodes again): a config holds a few hundred; a file of nested aliases could expand to billions
MAX_YAML_NODES = 20_000
#: the deepest a YAML file may nest
MAX_YAML_DEPTH = 40
#: the longest Python-literal string a config key may hold (``policy_kwargs``, ``normalize``)
MAX_LITERAL_CHARS = 2_000
#: the most entries of one list or dict in such a literal, and its deepest nesting
MAX_LITERAL_ITEMS, MAX_LITERAL_DEPTH = 256, 16
#: the largest integer such a literal may hold
MAX_LITERAL_INT = 10**9


def load_yaml(text: str, what: str, error: type[ValueError] = ConfigError) -> Any:
    """``yaml.safe_load(text)``, refusing a file that nests deeper than ``MAX_YAML_DEPTH`` or
    expands past ``MAX_YAML_NODES`` nodes before anything is built from it; ``error`` (one
    line starting with ``what``) for a file that is not YAML or is refused."""
    loader = yaml.SafeLoader(text)
    try:
        node = loader.get_single_node()
        if node is None:
            return None
        _check_expansion(node, what, error)
        return loader.construct_document(node)
    except yaml.YAMLError as problem:
        first = str(problem).strip().splitlines()[0] if str(problem).strip() else type(problem).__name__
        raise error(f"{what}: not valid YAML ({first[:200]})") from None
    except RecursionError:
        raise error(f"{what}: nested too deeply (at most {MAX_YAML_DEPTH} levels)") from None
    finally:
        loader.dispose()


def _check_expansion(root: yaml.Node, what: str, error: type[ValueError]) -> None:
    """Count the nodes of ``root`` with every alias expanded, without building anything."""
    stack, count = [(root, 1)], 0
    while stack:
        node, depth = stack.pop()
        count += 1
        if count > MAX_YAML_NODES:
            raise error(f"{what}: expands to more than {MAX_YAML_NODES} values (aliases included); "
                        "a config holds a few hundred")
        if depth > MAX_YAML_DEPTH:
            raise error(f"{what}: nested too deeply (at most {MAX_YAML_DEPTH} levels)")
        if isinstance(node, yaml.SequenceNode):
            stack.extend((child, depth + 1) for child in node.value)
        elif isinstance(node, yaml.MappingNode):
            for key, value in node.value:
                stack.extend(((key, depth + 1), (value, depth + 1)))


def python_literal(key: str, text: str) -> Any:
    """The value of a config key written as a Python literal (rl-baselines3-zoo's
    ``"dict(net_arch=[64, 64])"``): numbers, strings, True/False/None, lists, tuples, dicts and
    ``dict(...)`` with keyword arguments, nothing else (no operators, names or calls), each size
    bounded (``MAX_LITERAL_CHARS``, ``MAX_LITERAL_ITEMS``, ``MAX_LITERAL_DEPTH``,
    ``MAX_LITERAL_INT``); ``ConfigError`` naming the key otherwise. Nothing is evaluated."""
    if len(text) > MAX_LITERAL_CHARS:
        raise ConfigError(f"config key {key!r} holds {len(text)} characters; at most {MAX_LITERAL_CHARS}")
    try:
        tree = ast.parse(text.strip(), mode="eval")
    except (SyntaxError, ValueError, RecursionError, MemoryError):
        raise ConfigError(f"config key {key!r} is not a Python literal: {quote(text)}") from None
    return _literal(tree.body, key, 0)


def _literal(node: ast.AST, key: str, depth: int) -> Any:
    allowed = "numbers, strings, True/False/None, lists, tuples, dicts and dict(name=value, ...)"
    if depth > MAX_LITERAL_DEPTH:
        raise ConfigError(f"config key {key!r} nests deeper than {MAX_LITERAL_DEPTH} levels")
    if isinstance(node, ast.Constant):
        value = node.value
        if value is None or isinstance(value, bool):
            return value
        if isinstance(value, int):
            if abs(value) > MAX_LITERAL_INT:
                raise ConfigError(f"config key {key!r}: integers are at most {MAX_LITERAL_INT:.0e} in size")
            return value
        if isinstance(value, float):
            if not math.isfinite(value):
                raise ConfigError(f"config key {key!r}: numbers must be finite, got {value!r}")
            return value
        if isinstance(value, str) and len(value) <= 200:
            return value
        raise ConfigError(f"config key {key!r} may hold only {allowed}; found {quote(value, 40)}")
    if (isinstance(node, ast.UnaryOp) and isinstance(node.op, (ast.USub, ast.UAdd))
            and isinstance(node.operand, ast.Constant) and type(node.operand.value) in (int, float)):
        value = _literal(node.operand, key, depth + 1)
        return -value if isinstance(node.op, ast.USub) else value
    if isinstance(node, (ast.List, ast.Tuple)):
        if len(node.elts) > MAX_LITERAL_ITEMS:
            raise ConfigError(f"config key {key!r}: a list holds at most {MAX_LITERAL_ITEMS} entries")
        items = [_literal(item, key, depth + 1) for item in node.elts]
        return items if isinstance(node, ast.List) else tuple(items)
    if isinstance(node, ast.Dict):
        if len(node.keys) > MAX_LITERAL_ITEMS or any(k is None for k in node.keys):
            raise ConfigError(f"config key {key!r}: a dict holds at most {MAX_LITERAL_ITEMS} plain "
                              "entries")
        pairs = zip(node.keys, node.values, strict=True)
        return {_literal(k, key, depth + 1): _literal(v, key, depth + 1) for k, v in pairs}
    if (isinstance(node, ast.Call) and isinstance(node.func, ast.Name) and node.func.id == "dict"
            and not node.args and all(k.arg is not None for k in node.keywords)):
        if len(node.keywords) > MAX_LITERAL_ITEMS:
            raise ConfigError(f"config key {key!r}: a dict holds at most {MAX_LITERAL_ITEMS} entries")
        return {k.arg: _literal(k.value, key, depth + 1) for k in node.keywords}
    named = isinstance(node, ast.Call) and isinstance(node.func, ast.Name)
    found = node.func.id if named else type(node).__name__
    raise ConfigError(f"config key {key!r} may hold only {allowed}; found {found}")


def shipped_config(path: Path) -> Path:
    """``path``, or where it is not a file, the shipped config it names: ``per-step.yml``,
    ``per-step``, ``variants/residual.yml`` or ``jointgym/training/configs/per-step.yml`` from any
    working folder."""
    path = Path(path)
    if path.is_file():
        return path
    parts = path.parts
    rest = Path(*parts[len(parts) - parts[::-1].index("configs"):]) if "configs" in parts else path
    for candidate in (rest, rest.with_name(rest.name + ".yml")):
        if str(candidate) not in ("", ".") and (CONFIGS_DIR / candidate).is_file():
            return CONFIGS_DIR / candidate
    return path


def read_yaml(path: Path) -> dict[str, Any]:
    """The parsed YAML of a config file (``ConfigError`` if unreadable, not YAML, or not a
    mapping of env ids)."""
    path = shipped_config(path)
    try:
        text = path.read_text()
    except OSError as error:
        shipped = ", ".join(str(p.relative_to(CONFIGS_DIR)) for p in sorted(CONFIGS_DIR.rglob("*.yml"))
                            if p.parent.name != "spaces")
        raise ConfigError(f"--config {path}: cannot read ({error.strerror or error}); the shipped configs "
                          f"are taken by name from any folder: {shipped}") from None
    data = load_yaml(text, f"--config {path}")
    if not isinstance(data, dict):
        held = "nothing" if data is None else type(data).__name__
        raise ConfigError(f"--config {path}: not a YAML or JSON config (a config maps env ids to "
                          f"hyperparameters; this file holds {held})")
    return data


def entry_id(data: dict[str, Any], env_id: str) -> str:
    """``env_id`` as the config names it: a task's bare name (``TwoBeam-v0``) is its
    ``jointgym/`` id when the config has that entry and not the bare one."""
    if env_id not in data and "/" not in env_id and f"jointgym/{env_id}" in data:
        return f"jointgym/{env_id}"
    return env_id


def config_entry(data: Any, env_id: str | None) -> tuple[str, dict[str, Any]]:
    """``(env_id, entry)`` of a parsed config keyed by env id (``env_id`` None: its only entry);
    ``ConfigError`` naming what is missing."""
    if not isinstance(data, dict) or not data:
        raise ConfigError("config: a mapping of env ids to hyperparameters is expected")
    if env_id is None:
        if len(data) != 1:
            raise ConfigError(f"config has entries {', '.join(map(str, data))}: pick one with --env")
        env_id = next(iter(data))
    env_id = entry_id(data, env_id)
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
            raise ConfigError(f"config key {key!r} must be true or false, got {quote(value)}")
        return value
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise ConfigError(f"config key {key!r} must be a number, got {quote(value)}")
    if not finite_number(value):
        raise ConfigError(f"config key {key!r} must be a finite number, got {quote(value)}")
    if kind is int and float(value) != int(value):
        raise ConfigError(f"config key {key!r} must be an integer, got {quote(value)}")
    if not low <= value <= high:
        raise ConfigError(f"config key {key!r} must be in [{low:g}, {high:g}], got {quote(value)}")
    return kind(value)


def registered_kwargs(env_id: str) -> dict[str, Any]:
    """The default kwargs the env id registers (``ConfigError`` for an unknown id)."""
    import gymnasium as gym  # the ids are registered: importing jointgym ran jointgym/__init__

    try:
        return dict(gym.spec(env_id).kwargs)
    except gym.error.Error as error:
        raise ConfigError(f"config entry {env_id!r}: not a registered env id ({error})") from None
