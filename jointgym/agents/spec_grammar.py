"""The grammar of policy specs (``NAME[:KEY=VALUE,..]``): the laws' names and keys, the file
specs, and parsing and writing a law's settings: light enough for the CLI's parser.
``jointgym.agents.specs`` builds the policies; ``jointgym.agents.tuned`` fills a bare law with a
task's tuned numbers."""

from __future__ import annotations

from typing import Any

from jointgym.dynamics import validation as check
from jointgym.dynamics.validation import closest_name

#: the algorithms whose plain stable-baselines3 models ``sb3:PATH`` loads (``jointgym.agents.sb3_zip``)
SB3_ALGOS = ("PPO", "A2C", "SAC", "TD3", "RecurrentPPO", "TQC")
SB3_FORM = (f"sb3:PATH[,algo={'|'.join(SB3_ALGOS)}][,vecnormalize=FILE.npz][,obs=full|normalized|sensors]"
            "[,action=KIND,res_base=..,res_gain=..,repeat=..]")

_LQ_FORMS = "clipped-lqr[:R=<weight>], clipped-lqg[:R=<weight>,compensate=lag+delay|delay|none]"
_FILE_FORMS = f"learned[:PATH], cma-es[:PATH], ppo[:PATH], per-step[:PATH], {SB3_FORM}"
POLICY_FORMS = (f"paper, k-law:K0=<N>,K1=<N/m>,K2=<N/(m/s)>, constant:N=<N>, zero, {_LQ_FORMS}, "
                f"passive:k0=<N>,k1=<N/m>,alpha=<deg>, {_FILE_FORMS}")
CHAIN_POLICY_FORMS = (f"paper, k-law[:K0=<N>,K1=<N/m>,K2=<N/(m/s)>], constant:N=<N>, zero, {_LQ_FORMS}, "
                      f"{_FILE_FORMS}")


#: spec keys whose values are words, not numbers
TEXT_KEYS = ("compensate",)

#: each law's settings, by name
LAW_KEYS: dict[str, tuple[str, ...]] = {
    "paper": (),
    "k-law": ("K0", "K1", "K2"),
    "constant": ("N",),
    "zero": (),
    "clipped-lqr": ("R",),
    "clipped-lqg": ("R", "compensate"),
    "passive": ("k0", "k1", "alpha"),
}


#: spec names that load a policy from files (``NAME[:PATH]``), not a law with settings
FILE_SPECS = ("learned", "cma-es", "ppo", "per-step", "sb3")
#: the laws of the several-joint tasks (every file spec is theirs too) and the laws a reward's
#: reference may be: every law but ``passive``, which changes the plant
CHAIN_LAWS = ("paper", "k-law", "constant", "zero", "clipped-lqr", "clipped-lqg")


def law_settings(spec: str, forms: str = POLICY_FORMS) -> tuple[str, dict[str, Any]]:
    """The law a spec names and the settings it gives (``{}`` for a bare name), keys and numbers
    checked as ``parse_policy`` checks them (ranges are the law's); ``ValueError`` listing the
    valid forms. Not for the specs of ``FILE_SPECS``."""
    name, colon, argument = spec.strip().partition(":")
    name = name.strip()
    if colon and not argument.strip():
        raise ValueError(f"policy spec {spec!r}: nothing after the colon; valid forms: {forms}")
    if name not in LAW_KEYS:
        raise ValueError(f"unknown policy spec {spec!r}{closest_name(name, [*LAW_KEYS, *FILE_SPECS])}; "
                         f"valid forms: {forms}")
    keys = LAW_KEYS[name]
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
