"""Loading a trained stable-baselines3 PPO policy with its normalisation statistics."""

from __future__ import annotations

from pathlib import Path
from typing import Any

#: where the policy shipped with the package lives
SHIPPED_POLICY_DIR = Path(__file__).resolve().parent.parent / "policies" / "ppo"


def load_ppo_policy(path: str | None = None) -> Any:
    """Load ``ppo[:PATH]``: a run folder or model zip; default the shipped policy."""
    folder = Path(path) if path else SHIPPED_POLICY_DIR
    if not folder.exists():
        if path:
            raise ValueError(f"ppo:{path}: no such file or folder")
        raise ValueError(
            "ppo: no PPO policy is shipped with this version of jointgym yet "
            f"({SHIPPED_POLICY_DIR} is missing); train one with `jointgym train` and pass ppo:PATH"
        )
    from jointgym.training.policy import TrainedPolicy

    return TrainedPolicy.load(folder)
