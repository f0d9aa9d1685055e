"""Policy specs as the CLIs take them: ``paper``, ``k-law:K0=..,K1=..,K2=..``, ``constant:N=..``,
``zero``, ``clipped-lqr[:R=..]``, ``passive:k0=..,k1=..,alpha=..``, ``learned[:PATH]``,
``cma-es[:PATH]``, ``ppo[:PATH]``, ``per-step[:PATH]``,
``sb3:PATH[,algo=..][,vecnormalize=FILE.npz][,action=KIND,..]``.

On a several-joint task the same names, each law at every active joint: ``paper`` and ``k-law``
(the one-joint laws) at each active joint from its own readings (collocated), ``constant`` and
``zero`` the same force at every active joint, ``clipped-lqr`` on the full state (an oracle on a
task with readings), ``clipped-lqg`` on the readings (on a task that observes the state, on the
state), ``learned``/``cma-es``/``ppo``/``per-step`` the policy of several joints of a run or seeds
folder (default the task's shipped one) and ``sb3``. A bare ``k-law`` there is the K-law the chain benchmark
tunes, which the evaluator resolves before parsing
(``jointgym.evaluation.placements.resolve_k_law``)."""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

from jointgym.agents.laws import ConstantPolicy, KLawPolicy, PassivePolicy
from jointgym.agents.lqg import ClippedLQGPolicy
from jointgym.agents.lqr import ClippedLQRPolicy
from jointgym.agents.sb3_form import SB3_FORM
from jointgym.dynamics import validation as check
from jointgym.dynamics.paper_values import PAPER_K2

POLICY_FORMS = (
    "paper, k-law:K0=<N>,K1=<N/m>,K2=<N/(m/s)>, constant:N=<N>, zero, clipped-lqr[:R=<weight>], "
    "clipped-lqg[:R=<weight>,compensate=lag+delay|delay|none], "
    "passive:k0=<N>,k1=<N/m>,alpha=<deg>, learned[:PATH], cma-es[:PATH], ppo[:PATH], per-step[:PATH], "
    f"{SB3_FORM}"
)


CHAIN_POLICY_FORMS = ("paper, k-law[:K0=<N>,K1=<N/m>,K2=<N/(m/s)>], constant:N=<N>, zero, "
                      "clipped-lqr[:R=<weight>], clipped-lqg[:R=<weight>,compensate=lag+delay|delay|none], "
                      f"learned[:PATH], cma-es[:PATH], ppo[:PATH], per-step[:PATH], {SB3_FORM}")


#: spec keys whose values are words, not numbers
TEXT_KEYS = ("compensate",)


def _from_files(argument: str, kind: str) -> Any:
    if kind == "sb3":
        from jointgym.agents.sb3_zip import load_sb3_policy

        return load_sb3_policy(argument)
    from jointgym.agents.learned import load_learned_policy

    return load_learned_policy(argument or None, kind)


_FACTORIES: dict[str, tuple[tuple[str, ...], Callable[..., Any]]] = {
    "paper": ((), lambda: KLawPolicy(0.0, 0.0, PAPER_K2)),
    "k-law": (("K0", "K1", "K2"), lambda **kw: KLawPolicy(**{"K0": 0.0, "K1": 0.0, "K2": 0.0, **kw})),
    "constant": (("N",), lambda **kw: ConstantPolicy(**kw)),
    "zero": ((), lambda: ConstantPolicy(0.0)),
    "clipped-lqr": (("R",), lambda **kw: ClippedLQRPolicy(**kw)),
    "clipped-lqg": (("R", "compensate"), lambda **kw: ClippedLQGPolicy(**kw)),
    "passive": (("k0", "k1", "alpha"), lambda **kw: PassivePolicy(**kw)),
}


#: spec names that load a policy from files (``NAME[:PATH]``), not a law with settings
FILE_SPECS = ("learned", "cma-es", "ppo", "per-step", "sb3")
#: the laws of the several-joint tasks (every file spec is theirs too)
CHAIN_LAWS = ("paper", "k-law", "constant", "zero", "clipped-lqr", "clipped-lqg")


def _closest(name: str, names: list[str]) -> str:
    """`` (did you mean X?)`` for the name of ``names`` closest to a misspelt ``name``, else ``""``."""
    import difflib

    close = difflib.get_close_matches(name, names, n=1, cutoff=0.6)
    return f" (did you mean {close[0]}?)" if close else ""


def law_settings(spec: str, forms: str = POLICY_FORMS) -> tuple[str, dict[str, Any]]:
    """The law a spec names and the settings it gives (``{}`` for a bare name), keys and numbers
    checked as ``parse_policy`` checks them (ranges are the law's); ``ValueError`` listing the
    valid forms. Not for the specs of ``FILE_SPECS``."""
    name, colon, argument = spec.strip().partition(":")
    name = name.strip()
    if colon and not argument.strip():
        raise ValueError(f"policy spec {spec!r}: nothing after the colon; valid forms: {forms}")
    if name not in _FACTORIES:
        raise ValueError(f"unknown policy spec {spec!r}{_closest(name, [*_FACTORIES, *FILE_SPECS])}; "
                         f"valid forms: {forms}")
    keys = _FACTORIES[name][0]
    if not keys and colon:
        raise ValueError(f"policy spec {name} takes no arguments, got {spec!r}; valid forms: {forms}")
    values = check.key_values(f"policy spec {name}", argument, keys, f"valid forms: {forms}",
                              TEXT_KEYS) if colon else {}
    return name, values


def law_spec(name: str, settings: dict[str, Any]) -> str:
    """The spec of the law ``name`` with ``settings``, numbers at full precision (``repr``), so
    that ``parse_policy`` builds exactly that law."""
    if not settings:
        return name
    items = (f"{key}={value if key in TEXT_KEYS else repr(float(value))}" for key, value in settings.items())
    return f"{name}:{','.join(items)}"


def parse_policy(spec: str, task: str | None = None) -> Any:
    """Build the policy a spec names; ``ValueError`` listing the valid forms if it is malformed.

    A colon must be followed by arguments (``k-law:`` is refused), each key given once; every
    value is range-checked by the policy it builds (a message naming the parameter).

    :param task: the task whose shipped policy a bare ``learned``, ``cma-es``, ``ppo`` or
        ``per-step`` names (None: ``TwoBeam-v0``'s); on a several-joint task the spec names that
        task's policies (module docstring)
    """
    from jointgym.envs.chain_tasks import CHAIN_TASK_IDS

    several = task in CHAIN_TASK_IDS
    forms = CHAIN_POLICY_FORMS if several else POLICY_FORMS
    name, colon, argument = spec.strip().partition(":")
    name = name.strip()
    if name in FILE_SPECS:
        if colon and not argument.strip():
            raise ValueError(f"policy spec {spec!r}: nothing after the colon; valid forms: {forms}")
        if task is not None and name != "sb3" and not argument.strip():
            from jointgym.agents.learned import shipped_policy_dir

            argument = str(shipped_policy_dir(task, name))
        return _from_files(argument.strip(), name)
    if several and name not in CHAIN_LAWS:
        raise ValueError(f"policy spec {spec!r} is not one of the several-joint tasks'"
                         f"{_closest(name, [*CHAIN_LAWS, *FILE_SPECS])}; valid forms: {forms}")
    name, values = law_settings(spec, forms)
    factory = _FACTORIES[name][1]
    if name == "constant" and "N" not in values:
        raise ValueError(f"policy spec constant needs N=<newtons>, got {spec!r}; valid forms: {forms}")
    try:
        return factory(**values)
    except ValueError as error:
        raise ValueError(f"policy spec {name}: {error}") from None


def k_law_spec(K0: float, K1: float, K2: float) -> str:
    """The spec of a K-law, round-tripping through ``parse_policy``."""
    return f"k-law:K0={float(K0)!r},K1={float(K1)!r},K2={float(K2)!r}"
