"""Loading ``ppo[:PATH]``: a trained policy folder, a seeds folder, or the shipped policy."""

from __future__ import annotations

from pathlib import Path

from jointgym.agents.trained import SEEDS_FILE, SeedSet, TrainedPolicy, load_seed_set

#: where the policies shipped with the package live
POLICIES_DIR = Path(__file__).resolve().parent.parent / "policies"
#: the policy shipped for ``TwoBeam-v0`` (``ppo`` without a path)
SHIPPED_POLICY_DIR = POLICIES_DIR / "ppo"


def shipped_policy_dir(task: str) -> Path:
    """The policy shipped for ``task`` (a registered id): ``policies/<task name>/`` (for example
    ``policies/TwoBeamField-v0/``), else, for ``TwoBeam-v0``, :data:`SHIPPED_POLICY_DIR`;
    ``ValueError`` when none is shipped for that task."""
    from jointgym.envs.tasks import task_name

    folder = POLICIES_DIR / task_name(task)
    if folder.is_dir():
        return folder
    if task_name(task) == "TwoBeam-v0" and SHIPPED_POLICY_DIR.is_dir():
        return SHIPPED_POLICY_DIR
    raise ValueError(f"ppo: no PPO policy is shipped for {task}; train one and pass ppo:PATH")


def task_policy_spec(spec: str, task: str) -> str:
    """``ppo`` (no path) on ``task`` is that task's shipped policy, ``ppo:<folder>``; any other
    spec is returned as it is."""
    if spec.strip() != "ppo":
        return spec
    return f"ppo:{shipped_policy_dir(task)}"


def load_ppo_policy(path: str | None = None) -> TrainedPolicy | SeedSet:
    """Load ``ppo[:PATH]``: a run folder (or a file in one), or a folder of ``jointgym train --seeds``
    (a :class:`SeedSet`); default the shipped policy. Nothing in the folder runs code."""
    folder = Path(path) if path else SHIPPED_POLICY_DIR
    if not folder.exists():
        if path:
            raise ValueError(f"ppo:{path}: no such file or folder")
        raise ValueError(
            "ppo: no PPO policy is shipped with this version of jointgym yet "
            f"({SHIPPED_POLICY_DIR} is missing); train one with `jointgym train` and pass ppo:PATH"
        )
    if folder.is_dir() and (folder / SEEDS_FILE).is_file():
        return load_seed_set(folder)
    return TrainedPolicy.load(folder)
