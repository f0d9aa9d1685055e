"""The reference controllers of the difference reward (``jointgym.envs.reward``): a law spec
turned into a policy for the environment's task.

A bare ``k-law``, ``clipped-lqg``, ``clipped-lqr`` or ``constant`` is the task's tuned baseline
(``jointgym.agents.tuned``: the settings must be a task's whose shipped tuning has its numbers);
``zero`` (the free joint) and ``paper`` have nothing to tune; a spec with numbers is taken as it
is. On the several-joint tasks each law acts at every active joint
(``jointgym.agents.specs``). Trained policies are not references: the shadow plant must
not depend on anything that learns.
"""

from __future__ import annotations

from typing import Any

from jointgym.agents.spec_grammar import CHAIN_LAWS, FILE_SPECS, TEXT_KEYS, law_settings
from jointgym.agents.specs import parse_policy
from jointgym.agents.tuned import TUNED_LAWS, tuned_spec
from jointgym.envs.config import ChainEnvConfig
from jointgym.envs.registration import registered_task
from jointgym.envs.reward import REFERENCE_NAMES
from jointgym.envs.tasks import CHAIN_TASK_IDS, TASK_IDS

#: the chain tasks' stand-in for their tuned laws' names
_CHAIN_DEFAULT_TASK = "jointgym/BeamChain-v0"


def reference_policy(spec: str, batch: Any) -> Any:
    """The reference controller ``spec`` names for the environment of ``batch`` (module
    docstring); ``ValueError`` saying what is allowed otherwise."""
    name = spec.partition(":")[0].strip()
    allowed = f"{', '.join(REFERENCE_NAMES)}, or a law with numbers such as 'k-law:K2=2000'"
    if name in FILE_SPECS:
        raise ValueError(f"a reference is a fixed law ({allowed}), not a trained policy")
    if name not in CHAIN_LAWS:  # (passive changes the plant: it is no reference)
        raise ValueError(f"unknown reference {name[:40]!r}; allowed: {allowed}")
    config = batch.config
    chain = isinstance(config, ChainEnvConfig)
    task = registered_task(config)
    if name in TUNED_LAWS and (name in ("k-law", "constant") or not chain):
        _, given = law_settings(spec)
        if all(key in TEXT_KEYS for key in given):  # a bare name: the task's tuned numbers
            resolved = tuned_spec(spec, task) if task is not None else None
            if resolved is None or not resolved.tuned:
                tasks = ", ".join(TASK_IDS + CHAIN_TASK_IDS)
                where = (f"{task}'s shipped tuning has none" if task is not None else
                         f"these settings are none of the tasks' with a shipped tuning ({tasks})")
                raise ValueError(f"a bare {name} is the task's tuned baseline, and {where}; give its "
                                 f"numbers ({allowed})")
            spec = resolved.spec
    return parse_policy(spec, task or (_CHAIN_DEFAULT_TASK if chain else None))
