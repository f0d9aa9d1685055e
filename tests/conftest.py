"""What the tests share: the tiny PPO training config (a run of a few seconds), the reader of
an evaluation table, and the commands' one BLAS thread for every test (so that a test computes
the bits a command computes, as the generated pages were)."""

from __future__ import annotations

import copy
import re
from pathlib import Path
from typing import Any

import yaml
from threadpoolctl import threadpool_limits

from jointgym.training.ppo.config import WRAPPER_NAME

threadpool_limits(limits=1, user_api="blas")  # as jointgym.cli.one_blas_thread, for every test

#: the env id of the tiny config
TINY_ENV_ID = "jointgym/TwoBeam-v0"
#: a PPO config that trains in seconds: 0.2 s episodes, 4 envs, a 16x16 network, 1024 steps
TINY_CONFIG: dict[str, dict[str, Any]] = {
    TINY_ENV_ID: {
        "n_timesteps": 1024,
        "policy": "MlpPolicy",
        "n_envs": 4,
        "normalize": "{'norm_obs': True, 'norm_reward': True}",
        "env_kwargs": {"obs": "normalized", "T": 0.2},
        "env_wrapper": [{WRAPPER_NAME: {"kind": "residual"}}],
        "policy_kwargs": "dict(net_arch=[16, 16])",
        "n_steps": 64,
        "batch_size": 128,
        "n_epochs": 2,
    }
}


def tiny_config(**changes: Any) -> dict[str, dict[str, Any]]:
    """A copy of :data:`TINY_CONFIG` with ``changes`` to its entry."""
    data = copy.deepcopy(TINY_CONFIG)
    data[TINY_ENV_ID].update(changes)
    return data


def write_tiny_config(path: Path, **changes: Any) -> str:
    """Write :func:`tiny_config` with ``changes`` to ``path``; returns the path as a string."""
    Path(path).write_text(yaml.safe_dump(tiny_config(**changes)))
    return str(path)



#: a policy row of a ``summary.md``: its label if any, the spec in backticks, then J mean
_ROW = re.compile(r"^\| (?:[^`]*\()?`(?P<spec>[^`]+)`\)? \| (?P<J>[0-9.]+) \|")


def table_rows(summary_md: Path) -> dict[str, float]:
    """``{spec: J mean}`` of each policy row of an evaluation's ``summary.md`` (its first table;
    the seeds table after it holds seed counts, not J)."""
    rows = {}
    for line in Path(summary_md).read_text().split("\nSeeds (")[0].splitlines():
        match = _ROW.match(line)
        if match:
            rows[match["spec"]] = float(match["J"])
    return rows
