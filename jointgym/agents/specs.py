"""Policy specs as the CLIs take them: ``paper``, ``k-law:K0=..,K1=..,K2=..``, ``constant:N=..``,
``zero``, ``clipped-lqr[:R=..]``, ``passive:k0=..,k1=..,alpha=..``, ``learned[:PATH]``,
``cma-es[:PATH]``, ``ppo[:PATH]``, ``per-step[:PATH]``,
``sb3:PATH[,algo=..][,vecnormalize=FILE.npz][,action=KIND,..]``.

On a several-joint task the same names, each law at every active joint: ``paper`` and ``k-law``
(the one-joint laws) at each active joint from its own readings (collocated), ``constant`` and
``zero`` the same force at every active joint, ``clipped-lqr`` on the full state (an oracle on a
task with readings), ``clipped-lqg`` on the readings (on a task that observes the state, on the
state), ``learned``/``cma-es``/``ppo``/``per-step`` the policy of several joints of a run or seeds
folder (default the task's shipped one) and ``sb3``.

A law named without numbers (``k-law``, ``constant``, ``passive``, ``clipped-lqr``, ``clipped-lqg``)
is the task's tuned baseline where its shipped tuning has one (``jointgym.agents.tuned``, as
``jointgym evaluate`` runs it; ``TwoBeam-normalized-v0`` takes ``TwoBeam-v0``'s); a bare ``k-law``
with no tuning is refused. On a several-joint task with other joint kinds or modes ``jointgym
evaluate`` tunes a bare ``k-law`` on the structure it runs, as the chain benchmark tunes it
(``jointgym.evaluation.placements.resolve_k_law``)."""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

from jointgym.agents.laws import ConstantPolicy, KLawPolicy, PassivePolicy
from jointgym.agents.lqg import ClippedLQGPolicy
from jointgym.agents.lqr import ClippedLQRPolicy
from jointgym.agents.spec_grammar import (
    CHAIN_LAWS,
    CHAIN_POLICY_FORMS,
    FILE_SPECS,
    POLICY_FORMS,
    law_settings,
)
from jointgym.agents.tuned import tuned_spec
from jointgym.dynamics.paper_values import PAPER_K2
from jointgym.dynamics.validation import closest_name
from jointgym.envs.registration import CHAIN_ENV_IDS, ENV_IDS, task_of_id
from jointgym.envs.tasks import task_id

_FACTORIES: dict[str, Callable[..., Any]] = {
    "paper": lambda: KLawPolicy(0.0, 0.0, PAPER_K2),
    "k-law": lambda **kw: KLawPolicy(**{"K0": 0.0, "K1": 0.0, "K2": 0.0, **kw}),
    "constant": lambda **kw: ConstantPolicy(**kw),
    "zero": lambda: ConstantPolicy(0.0),
    "clipped-lqr": lambda **kw: ClippedLQRPolicy(**kw),
    "clipped-lqg": lambda **kw: ClippedLQGPolicy(**kw),
    "passive": lambda **kw: PassivePolicy(**kw),
}


def parse_policy(spec: str, task: str | None = None) -> Any:
    """Build the policy a spec names; ``ValueError`` listing the valid forms if it is malformed.

    A colon must be followed by arguments (``k-law:`` is refused), each key given once; every
    value is range-checked by the policy it builds (a message naming the parameter).

    :param task: the task whose shipped policy a bare ``learned``, ``cma-es``, ``ppo`` or
        ``per-step`` names, and whose tuned baselines the bare law names are (None: ``TwoBeam-v0``'s); on
        a several-joint task the spec names that task's policies (module docstring)
    """
    task = task_id(task) if isinstance(task, str) else task  # a bare name or a jointgym: prefix
    if task is not None and task not in (*ENV_IDS, *CHAIN_ENV_IDS):
        raise ValueError(f"task must be None or a jointgym id ({', '.join((*ENV_IDS, *CHAIN_ENV_IDS))}), "
                         f"got {task!r}")
    several = task in CHAIN_ENV_IDS
    forms = CHAIN_POLICY_FORMS if several else POLICY_FORMS
    if not isinstance(spec, str):
        raise ValueError(f"a policy spec is a text ({forms}), got {type(spec).__name__} {spec!r}")
    name, colon, argument = spec.strip().partition(":")
    name = name.strip()
    if name in FILE_SPECS:
        if colon and not argument.strip():
            raise ValueError(f"policy spec {spec!r}: nothing after the colon; valid forms: {forms}")
        if name == "sb3":
            from jointgym.agents.sb3_zip import load_sb3_policy

            return load_sb3_policy(argument.strip())
        from jointgym.agents.learned import load_learned_policy, shipped_policy_dir

        if task is not None and not argument.strip():
            argument = str(shipped_policy_dir(task, name))
        return load_learned_policy(argument.strip() or None, name)
    if several and name not in CHAIN_LAWS:
        passive = " (there a passive joint is a joint kind: --kinds or kinds= with P)" * (name == "passive")
        raise ValueError(f"policy spec {spec!r} is not a policy of the several-joint tasks"
                         f"{closest_name(name, [*CHAIN_LAWS, *FILE_SPECS])}{passive}; valid forms: {forms}")
    name, values = law_settings(spec, forms)
    tuned = tuned_spec(spec, task_of_id(task or "jointgym/TwoBeam-v0") or task)  # numbers given: as is
    if name == "k-law" and not values and not tuned.tuned:
        raise ValueError(f"policy spec k-law: a bare k-law is the task's tuned K-law, and {task} ships no "
                         "tuning; give its gains (k-law:K0=<N>,K1=<N/m>,K2=<N/(m/s)>) or use paper")
    name, values = law_settings(tuned.spec, forms)
    factory = _FACTORIES[name]
    if name == "constant" and "N" not in values:
        raise ValueError(f"policy spec constant needs N=<newtons>, got {spec!r}; valid forms: {forms}")
    try:
        return factory(**values)
    except ValueError as error:
        raise ValueError(f"policy spec {name}: {error}") from None


def k_law_spec(K0: float, K1: float, K2: float) -> str:
    """The spec of a K-law, round-tripping through ``parse_policy``."""
    return f"k-law:K0={float(K0)!r},K1={float(K1)!r},K2={float(K2)!r}"
