"""Loading ``ppo[:PATH]``: a trained policy folder, a seeds folder, or the shipped policy."""

from __future__ import annotations

from pathlib import Path

from jointgym.agents.trained import SEEDS_FILE, SeedSet, TrainedPolicy, load_seed_set

#: where the policy shipped with the package lives
SHIPPED_POLICY_DIR = Path(__file__).resolve().parent.parent / "policies" / "ppo"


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
