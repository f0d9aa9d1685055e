"""The tasks' tuned baselines: on a task with a shipped tuning, a law named without numbers
(``k-law``, ``constant``, ``passive``, ``clipped-lqr``, ``clipped-lqg``,
``clipped-lqg:compensate=none``) is the law with the numbers tuned for that task; a bare
``clipped-lqg`` is its best variant on the training set (the ``compensate`` whose tuned ``J`` is
lowest).

The tunings are what ``jointgym benchmark`` writes as ``tuning.json`` (the constant force, the
K-law's gains, the best of the paper's passive joints and, on the tasks with readings, the
clipped-optimal laws' ``R``, each tuned on the training set ``random:32`` seed 1), shipped as
``jointgym/policies/tuned/<task name>.json``: the same files as
``docs/results/tasks/<task name>/tuning.json``.
A spec that gives a number is taken as it is (explicit settings win); ``paper`` and ``zero`` have
nothing to tune.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Any

from jointgym import jsonio
from jointgym.agents.lqg import DEFAULT_COMPENSATION
from jointgym.agents.spec_grammar import FILE_SPECS, TEXT_KEYS, law_settings, law_spec
from jointgym.dynamics import validation as check
from jointgym.envs.tasks import task_name

#: where the shipped tunings live, one ``<task name>.json`` per task
TUNINGS_DIR = Path(__file__).resolve().parent.parent / "policies" / "tuned"


@dataclass(frozen=True)
class TunedLaw:
    """Where a law's tuned numbers are in a tuning: the entry at ``path`` (each part formatted
    with the spec's word settings, ``defaults`` where not given) holds the numbers ``keys``."""

    path: tuple[str, ...]
    keys: tuple[str, ...]
    defaults: tuple[tuple[str, str], ...] = ()

    def entry(self, tuning: dict[str, Any], words: dict[str, str]) -> Any:
        entry: Any = tuning
        for part in self.path:
            entry = entry.get(part.format(**words)) if isinstance(entry, dict) else None
        return entry


#: the laws with tuned numbers (clipped-LQG's ``R`` is tuned per compensation)
TUNED_LAWS: dict[str, TunedLaw] = {
    "constant": TunedLaw(("constant",), ("N",)),
    "k-law": TunedLaw(("k_law",), ("K0", "K1", "K2")),
    "passive": TunedLaw(("passive",), ("k0", "k1", "alpha")),
    "clipped-lqr": TunedLaw(("clipped_lqr",), ("R",)),
    "clipped-lqg": TunedLaw(("clipped_lqg", "{compensate}"), ("R",), (("compensate", DEFAULT_COMPENSATION),)),
}


@dataclass(frozen=True)
class TunedSpec:
    """What a spec runs on a task: ``spec`` (the given one, or the tuned law's at full precision)
    and, when tuned, ``source`` (the tuning file) and ``training_set``."""

    given: str
    spec: str
    source: Path | None = None
    training_set: str = ""

    @property
    def tuned(self) -> bool:
        return self.source is not None

    def note(self) -> str:
        """One line saying what a bare name became (empty when it was run as given)."""
        if not self.tuned:
            return ""
        shipped = self.source.relative_to(TUNINGS_DIR.parent.parent.parent).as_posix()
        return (f"{self.given}: the task's tuned baseline, {self.spec} (tuned on {self.training_set}; "
                f"{shipped})")


def tuning_path(task: str) -> Path:
    """Where the tuning of ``task`` (a registered id) is shipped."""
    return TUNINGS_DIR / f"{task_name(task)}.json"


def read_tuning(task: str) -> dict[str, Any] | None:
    """The shipped tuning of ``task``, or None when none is shipped; ``ValueError`` naming the file
    if it is not a JSON object."""
    path = tuning_path(task)
    if not path.is_file():
        return None
    try:
        tuning = jsonio.loads_strict(path.read_text())
    except (OSError, UnicodeDecodeError, ValueError) as error:
        raise ValueError(f"{path}: corrupt ({type(error).__name__}: {error})") from None
    if not isinstance(tuning, dict):
        raise ValueError(f"{path}: corrupt (a JSON object is expected)")
    return tuning


def best_variant(law: TunedLaw, given: dict[str, Any], tuning: dict[str, Any] | None) -> dict[str, str]:
    """The word settings a spec leaves out (``compensate`` of a bare ``clipped-lqg``) set to the
    variant the tuning scored best on its training set (lowest ``J``); empty when the tuning
    scores no variant."""
    open_words = [key for key, _ in law.defaults if key not in given]
    variants = tuning.get(law.path[0]) if isinstance(tuning, dict) and open_words else None
    if not isinstance(variants, dict):
        return {}
    scored = {variant: entry["J"] for variant, entry in variants.items()
              if isinstance(entry, dict) and check.finite_number(entry.get("J"))}
    return {open_words[0]: min(scored, key=scored.get)} if scored else {}


def tuned_spec(spec: str, task: str) -> TunedSpec:
    """The spec ``spec`` runs on ``task``: a law named without numbers takes the task's tuned
    numbers where the shipped tuning has them (module docstring); anything else is run as given.
    ``ValueError`` for a malformed law spec (as ``parse_policy``) or a
    tuning entry that is not numbers."""
    name = spec.strip().partition(":")[0].strip()
    if name in FILE_SPECS or name not in TUNED_LAWS:
        return TunedSpec(spec, spec)
    name, given = law_settings(spec)
    if any(key not in TEXT_KEYS for key in given):  # a number is given: explicit settings win
        return TunedSpec(spec, spec)
    tuning = read_tuning(task)
    law = TUNED_LAWS[name]
    words = {**dict(law.defaults), **given, **best_variant(law, given, tuning)}
    entry = law.entry(tuning, words) if tuning is not None else None
    if not isinstance(entry, dict):
        return TunedSpec(spec, spec)
    path = tuning_path(task)
    for key in law.keys:
        if not check.finite_number(entry.get(key)):
            raise ValueError(f"{path}: the tuned {name}'s {key} must be a finite number, "
                             f"got {entry.get(key)!r}")
    settings = {**{key: float(entry[key]) for key in law.keys}, **words}
    return TunedSpec(spec, law_spec(name, settings), path, str(tuning.get("training_set", "")))
