"""Loading learned policies: ``learned[:PATH]`` (any trainer's run or seeds folder, default the
task's learned policy), ``cma-es[:PATH]`` (CMA-ES runs only, default the task's shipped CMA-ES
gain), ``ppo[:PATH]`` (PPO runs, on the gain or per step; default the task's shipped PPO gain)
and ``per-step[:PATH]`` (per-step PPO or SAC runs, default the task's shipped per-step policy).

Shipped policies live under ``jointgym/policies/``:

* ``policies/<task name>/`` (for example ``policies/TwoBeamField-v0/``): the task's CMA-ES gain
  policy (``jointgym.agents.gain``), one seed of five chosen on the validation set;
* ``policies/ppo/<task name>/``: the task's PPO gain policy;
* ``policies/per-step/<task name>/``: the task's per-step PPO policy (one decision every few
  control periods from the readings);
* ``policies/learned.json``: which of a task's CMA-ES gain and per-step policy is its ``learned``
  one, with both candidates' mean J on the task's validation set
  (``jointgym.training.selection``); a task it does not name has its CMA-ES gain.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

from jointgym.agents.gain import is_gain_file
from jointgym.agents.trained import (
    META_FILE,
    SEEDS_FILE,
    load_policy,
    load_seed_set,
    policy_algo,
    read_seeds,
    run_folder,
    seed_dir,
)
from jointgym.envs.tasks import task_name
from jointgym.jsonio import read_json

#: where the policies shipped with the package live
POLICIES_DIR = Path(__file__).resolve().parent.parent / "policies"
#: the shipped PPO gain policies, one folder per task
PPO_DIR = POLICIES_DIR / "ppo"
#: the shipped per-step policies, one folder per task
PER_STEP_DIR = POLICIES_DIR / "per-step"
#: which shipped policy is each task's ``learned`` one (``jointgym.training.selection`` writes it)
SELECTION_FILE = POLICIES_DIR / "learned.json"
#: the task of a file spec given without a task (``evaluate`` without ``--task``)
DEFAULT_TASK = "jointgym/TwoBeam-v0"
#: spec name -> where its shipped policy of a task lives
_SHIPPED = {"cma-es": POLICIES_DIR, "ppo": PPO_DIR, "per-step": PER_STEP_DIR}
#: the kinds a task's ``learned`` policy is chosen among
LEARNED_CANDIDATES = ("cma-es", "per-step")


def learned_kind(task: str) -> str:
    """The kind of ``task``'s ``learned`` policy (``cma-es`` or ``per-step``), as ``SELECTION_FILE``
    records it (``cma-es`` for a task it does not name); ``ValueError`` naming the file when it is
    missing or not such a record."""
    name = task_name(task)
    remedy = "(python -m jointgym.training.selection --force writes it)"
    if not SELECTION_FILE.is_file():
        raise ValueError(f"{SELECTION_FILE}: missing {remedy}")
    selection = read_json(SELECTION_FILE)
    if not isinstance(selection, dict):
        raise ValueError(f"{SELECTION_FILE}: must map task names to their choice {remedy}")
    if name not in selection:
        return "cma-es"
    entry = selection[name]
    kind = entry.get("learned") if isinstance(entry, dict) else None
    if kind not in LEARNED_CANDIDATES:
        raise ValueError(f"{SELECTION_FILE}: {name}'s 'learned' must be one of "
                         f"{', '.join(LEARNED_CANDIDATES)}, got {kind!r} {remedy}")
    return kind


def learned_note(task: str) -> str:
    """What ``learned`` is on ``task``, in one line (no machine's path)."""
    kind = learned_kind(task)
    folder = shipped_policy_dir(task, kind).relative_to(POLICIES_DIR.parent.parent)
    name = {"cma-es": "CMA-ES gain", "per-step": "per-step policy"}[kind]
    return (f"learned: the task's shipped {name} (--policy {kind}, {folder.as_posix()}), the "
            "lower validation J of its CMA-ES gain and per-step policy (jointgym/policies/learned.json)")


def shipped_policy_dir(task: str, kind: str = "learned") -> Path:
    """The ``kind`` (``learned``, ``cma-es``, ``ppo`` or ``per-step``) policy shipped for ``task``
    (a registered id); ``ValueError`` when none is shipped."""
    shipped = learned_kind(task) if kind == "learned" else kind
    folder = _SHIPPED[shipped] / task_name(task)
    if (folder / "policy.json").is_file():
        return folder
    others = sorted(p.parent.name for p in _SHIPPED[shipped].glob("*/policy.json"))
    other = "cma-es" if shipped != "cma-es" else "ppo"
    raise ValueError(f"{kind}: no {shipped} policy is shipped for {task} "
                     f"(shipped for: {', '.join(others) or 'none'}); "
                     f"try --policy {other}, or train one and pass {kind}:PATH")


def task_policy_spec(spec: str, task: str) -> str:
    """``learned``, ``cma-es``, ``ppo`` or ``per-step`` (no path) on ``task`` is that task's
    shipped policy, ``<kind>:<folder>`` (``learned`` as the kind chosen for the task, so that one
    policy has one spec); any other spec is returned as it is."""
    kind = spec.strip()
    if kind == "learned":
        kind = learned_kind(task)
    elif kind not in _SHIPPED:
        return spec
    return f"{kind}:{shipped_policy_dir(task, kind)}"


def run_kind(folder: Path) -> str:
    """What a run folder holds, or every run of a seeds folder (``mixed`` if they differ): one of
    ``RUN_NAMES``' keys."""
    seeds = folder.is_dir() and (folder / SEEDS_FILE).is_file()
    kinds = set()
    for run in [seed_dir(folder, seed) for seed in read_seeds(folder)] if seeds else [folder]:
        if not run.exists():
            raise ValueError(f"{run}: missing" + (f" (listed in {folder / SEEDS_FILE})" if seeds else ""))
        algo = policy_algo(run)
        if algo == "ppo":
            gain = is_gain_file(read_json(run_folder(run) / META_FILE))
            kinds.add("ppo gain" if gain else "ppo per-step")
        else:
            kinds.add("sac per-step" if algo == "sac" else algo)
    return kinds.pop() if len(kinds) == 1 else "mixed"


#: what each run holds, and the runs each file spec takes
RUN_NAMES = {"cma-es": "CMA-ES gain", "ppo gain": "PPO gain", "ppo per-step": "per-step PPO",
             "sac per-step": "per-step SAC", "mixed": "mixed"}
_TAKES = {"cma-es": ("CMA-ES", {"cma-es"}), "ppo": ("PPO", {"ppo gain", "ppo per-step"}),
          "per-step": ("per-step (PPO or SAC)", {"ppo per-step", "sac per-step"})}


def load_learned_policy(path: str | None = None, kind: str = "learned") -> Any:
    """Load ``learned[:PATH]``, ``cma-es[:PATH]``, ``ppo[:PATH]`` or ``per-step[:PATH]``: a run
    folder (or its policy.json) or a folder of ``jointgym train --seeds`` (a ``SeedSet``);
    default the policy shipped for ``TwoBeam-v0``. ``cma-es`` takes CMA-ES runs, ``ppo`` PPO runs
    (gain or per step) and ``per-step`` per-step runs (PPO or SAC). Nothing in the folder runs code."""
    folder = Path(path) if path else shipped_policy_dir(DEFAULT_TASK, kind)
    if not folder.exists():
        raise ValueError(f"{kind}:{path}: no such file or folder")
    if kind in _TAKES and (found := run_kind(folder)) not in _TAKES[kind][1]:
        raise ValueError(f"{kind}:{path}: a {RUN_NAMES[found]} run, not a {_TAKES[kind][0]} one; "
                         f"pass learned:{path}")
    if folder.is_dir() and (folder / SEEDS_FILE).is_file():
        return load_seed_set(folder)
    return load_policy(folder)
