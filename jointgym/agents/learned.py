"""Loading learned policies: ``learned[:PATH]`` (any trainer's run or seeds folder, default the
task's shipped learned policy), ``ppo[:PATH]`` (PPO runs only, default the task's shipped PPO
gain) and ``per-step[:PATH]`` (PPO runs only, default the task's shipped per-step PPO policy).

Shipped policies live under ``jointgym/policies/``:

* ``policies/<task name>/`` (for example ``policies/TwoBeamField-v0/``): the task's learned
  controller, the CMA-ES gain policy (``jointgym.agents.gain``), one seed of five chosen on
  the validation set;
* ``policies/ppo/<task name>/``: the task's PPO policy, where one is shipped;
* ``policies/per-step/<task name>/``: the task's per-step PPO policy (one decision every few
  control periods from the readings), where one is shipped.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

from jointgym.agents.trained import SEEDS_FILE, load_policy, load_seed_set, policy_algo, read_seeds, seed_dir

#: where the policies shipped with the package live
POLICIES_DIR = Path(__file__).resolve().parent.parent / "policies"
#: the shipped PPO policies, one folder per task
PPO_DIR = POLICIES_DIR / "ppo"
#: the shipped per-step policies, one folder per task
PER_STEP_DIR = POLICIES_DIR / "per-step"
#: the task of ``learned`` or ``ppo`` given without a task (``evaluate`` without ``--task``)
DEFAULT_TASK = "jointgym/TwoBeam-v0"
#: spec name -> where its shipped policy of a task lives
_SHIPPED = {"learned": POLICIES_DIR, "ppo": PPO_DIR, "per-step": PER_STEP_DIR}
#: spec names that take PPO runs only
_PPO_ONLY = ("ppo", "per-step")


def shipped_policy_dir(task: str, kind: str = "learned") -> Path:
    """The ``kind`` (``learned``, ``ppo`` or ``per-step``) policy shipped for ``task`` (a registered id);
    ``ValueError`` when none is shipped."""
    from jointgym.envs.tasks import task_name

    folder = _SHIPPED[kind] / task_name(task)
    if (folder / "policy.json").is_file():
        return folder
    others = sorted(p.parent.name for p in _SHIPPED[kind].glob("*/policy.json"))
    other = "learned" if kind != "learned" else "ppo"
    raise ValueError(f"{kind}: no {kind} policy is shipped for {task} "
                     f"(shipped for: {', '.join(others) or 'none'}); "
                     f"try --policy {other}, or train one and pass {kind}:PATH")


def task_policy_spec(spec: str, task: str) -> str:
    """``learned``, ``ppo`` or ``per-step`` (no path) on ``task`` is that task's shipped policy,
    ``<kind>:<folder>``; any other spec is returned as it is."""
    kind = spec.strip()
    if kind not in _SHIPPED:
        return spec
    return f"{kind}:{shipped_policy_dir(task, kind)}"


def run_algo(folder: Path) -> str:
    """The trainer of a run folder, or of every run of a seeds folder (``mixed`` if they differ)."""
    if folder.is_dir() and (folder / SEEDS_FILE).is_file():
        runs = [seed_dir(folder, seed) for seed in read_seeds(folder)]
        for run in runs:
            if not run.is_dir():
                raise ValueError(f"{run}: missing (listed in {folder / SEEDS_FILE})")
        algos = {policy_algo(run) for run in runs}
        return algos.pop() if len(algos) == 1 else "mixed"
    return policy_algo(folder)


def load_learned_policy(path: str | None = None, kind: str = "learned") -> Any:
    """Load ``learned[:PATH]``, ``ppo[:PATH]`` or ``per-step[:PATH]``: a run folder (or a file in
    one) or a folder of ``jointgym train --seeds`` (a ``SeedSet``);
    default the policy shipped for ``TwoBeam-v0``. ``ppo`` and ``per-step`` refuse a run of
    another trainer. Nothing in the folder runs code."""
    folder = Path(path) if path else shipped_policy_dir(DEFAULT_TASK, kind)
    if not folder.exists():
        raise ValueError(f"{kind}:{path}: no such file or folder")
    allowed = ("ppo", "sac") if kind == "per-step" else ("ppo",)
    if kind in _PPO_ONLY and (algo := run_algo(folder)) not in allowed:
        raise ValueError(f"{kind}:{path}: a {algo} run, not a {' or '.join(a.upper() for a in allowed)} one; "
                         f"pass learned:{path}")
    if folder.is_dir() and (folder / SEEDS_FILE).is_file():
        return load_seed_set(folder)
    return load_policy(folder)
