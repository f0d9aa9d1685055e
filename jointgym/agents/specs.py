"""Policy specs as the CLIs take them: ``paper``, ``k-law:K0=..,K1=..,K2=..``, ``constant:N=..``,
``zero``, ``clipped-lqr[:R=..]``, ``passive:k0=..,k1=..,alpha=..``, ``learned[:PATH]``,
``ppo[:PATH]``."""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

from jointgym.agents.laws import ConstantPolicy, KLawPolicy, PassivePolicy
from jointgym.agents.lqg import ClippedLQGPolicy
from jointgym.agents.lqr import ClippedLQRPolicy
from jointgym.dynamics import validation as check
from jointgym.dynamics.paper_values import PAPER_K2

POLICY_FORMS = (
    "paper, k-law:K0=<N>,K1=<N/m>,K2=<N/(m/s)>, constant:N=<N>, zero, clipped-lqr[:R=<weight>], "
    "clipped-lqg[:R=<weight>,compensate=lag+delay|delay|none], "
    "passive:k0=<N>,k1=<N/m>,alpha=<deg>, learned[:PATH], ppo[:PATH]"
)


#: spec keys whose values are words, not numbers
TEXT_KEYS = ("compensate",)


def _learned(argument: str, kind: str) -> Any:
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


def parse_policy(spec: str) -> Any:
    """Build the policy a spec names; ``ValueError`` listing the valid forms if it is malformed.

    A colon must be followed by arguments (``k-law:`` is refused), each key given once; every
    value is range-checked by the policy it builds (a message naming the parameter).
    """
    name, colon, argument = spec.strip().partition(":")
    name = name.strip()
    if colon and not argument.strip():
        raise ValueError(f"policy spec {spec!r}: nothing after the colon; valid forms: {POLICY_FORMS}")
    if name in ("learned", "ppo"):
        return _learned(argument.strip(), name)
    if name not in _FACTORIES:
        raise ValueError(f"unknown policy spec {spec!r}; valid forms: {POLICY_FORMS}")
    keys, factory = _FACTORIES[name]
    if not keys:
        if colon:
            raise ValueError(
                f"policy spec {name} takes no arguments, got {spec!r}; valid forms: {POLICY_FORMS}"
            )
        return factory()
    values = check.key_values(f"policy spec {name}", argument, keys, f"valid forms: {POLICY_FORMS}",
                              TEXT_KEYS) if colon else {}
    if name == "constant" and "N" not in values:
        raise ValueError(f"policy spec constant needs N=<newtons>, got {spec!r}; valid forms: {POLICY_FORMS}")
    try:
        return factory(**values)
    except ValueError as error:
        raise ValueError(f"policy spec {name}: {error}") from None


def k_law_spec(K0: float, K1: float, K2: float) -> str:
    """The spec of a K-law, round-tripping through :func:`parse_policy`."""
    return f"k-law:K0={float(K0)!r},K1={float(K1)!r},K2={float(K2)!r}"
