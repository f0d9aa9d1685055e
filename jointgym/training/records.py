"""What every trainer records beside its policy: the validation set it selects on, where the code
came from, and the learning-curve plot of its ``eval.csv``."""

from __future__ import annotations

import shutil
import subprocess
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from jointgym.agents.trained import META_FILE, OBS_STATS_FILE, SEEDS_FILE, WEIGHTS_FILE
from jointgym.dynamics.paper_values import PAPER_K2
from jointgym.outfiles import save_figure

#: the largest seed of every trainer (numpy's legacy seeding in SB3, the ``cmaes`` library)
MAX_SEED = 2**32 - 1
#: the most seeds one ``train --seeds`` or one sweep trial runs
MAX_SEEDS = 100
#: stable-baselines3's own files of a run: the full training state that ``--resume`` reads (pickles)
MODEL_FILE = "model.zip"
NORMALIZE_FILE = "vecnormalize.pkl"
#: what makes a folder hold a run: its policy, weights, checkpoints or seeds (a train that failed
#: before saving one leaves none of them, and its retry writes beside what it left)
RUN_MARKERS = (META_FILE, WEIGHTS_FILE, MODEL_FILE, "checkpoints", "best", SEEDS_FILE)
#: every entry a trainer writes in its run folder, whichever the learner (the files SB3, the gain
#: learners and ``--seeds`` write, and the folders ``best``, ``checkpoints``, ``tb``)
RUN_ENTRIES = (*RUN_MARKERS, NORMALIZE_FILE, OBS_STATS_FILE, "config.yml", "eval.csv", "learning_curve.png",
               "tb")


def start_run_folder(run: Path) -> None:
    """Create the folder of a fresh run. If it holds a run (``RUN_MARKERS``: only with ``--force``
    does ``jointgym train`` get here then), every entry a run writes (``RUN_ENTRIES``, nothing
    else) is removed first, so the new run's files never stand beside another run's."""
    run = Path(run)
    if not any((run / name).exists() for name in RUN_MARKERS):
        run.mkdir(parents=True, exist_ok=True)
        return
    for name in RUN_ENTRIES:
        entry = run / name
        if entry.is_dir() and not entry.is_symlink():
            shutil.rmtree(entry)
        elif entry.exists() or entry.is_symlink():
            entry.unlink()
    run.mkdir(parents=True, exist_ok=True)


#: the validation set every trainer selects on (``random:16`` seed 7): neither a training
#: episode nor the standard suite
VALIDATION_SPEC = "random:16"
VALIDATION_SEED = 7


@dataclass(frozen=True)
class ValidationSet:
    """The episodes a trainer selects on: on a one-joint task the pulses of ``random:<n>`` seed 7,
    on a several-joint task the ``n`` episodes its environment draws from ``reset(seed=7)``."""

    #: the episodes' scenarios (``jointgym.evaluation.scenarios.Scenario``)
    scenarios: list
    #: the environment's seed at the reset
    seed: int
    #: the several-joint task, None for one joint
    task: str | None
    #: what ``policy.json`` records as its ``validation_set``
    description: str

    def J(self, policy: Any, env_kwargs: dict[str, Any]) -> np.ndarray:
        """``J`` of ``policy`` on every episode (n,)."""
        from jointgym.evaluation.rollout import rollout

        result = rollout(policy, self.scenarios, env_kwargs, seed=self.seed, task=self.task, only_J=True)
        return result.metrics["J"]

    def paper_J(self, env_kwargs: dict[str, Any]) -> float:
        """The paper's law's mean ``J`` (at every active joint, from its own readings)."""
        from jointgym.agents.specs import parse_policy

        return float(self.J(parse_policy("paper", self.task), env_kwargs).mean())


def validation_set(env_id: str, n: int = 16, env_kwargs: dict[str, Any] | None = None) -> ValidationSet:
    """The validation set of ``env_id`` with ``n`` episodes (16: ``VALIDATION_SPEC``): on one
    joint ``random:n`` seed ``VALIDATION_SEED`` of the distribution of ``env_kwargs`` (the
    trained settings, default the id's; the default distribution on every registered id)."""
    from jointgym.dynamics.pulse import sample_pulses
    from jointgym.envs.config import PULSE_SETTINGS
    from jointgym.envs.registration import registered_kwargs
    from jointgym.envs.task_env import is_several_joint, task_config
    from jointgym.evaluation.scenarios import Scenario, drawn_scenarios

    if is_several_joint(env_id):
        return ValidationSet(drawn_scenarios(n), VALIDATION_SEED, env_id,
                             f"{n} episodes of reset(seed={VALIDATION_SEED})")
    spec = f"random:{n}"
    config = task_config(registered_kwargs(env_id) if env_kwargs is None else env_kwargs)
    pulses = sample_pulses(np.random.default_rng(VALIDATION_SEED), n, *config.pulse_ranges)
    pairs = zip(PULSE_SETTINGS, config.pulse_ranges, task_config().pulse_ranges, strict=True)
    changed = [(name, value) for name, value, default in pairs if value != default]
    drawn = f" of {', '.join(f'{name} = {value}' for name, value in changed)}" if changed else ""
    return ValidationSet([Scenario(f"{spec}#{i}", p) for i, p in enumerate(pulses)], 0, None,
                         f"{spec}{drawn} seed {VALIDATION_SEED}")


def git_commit() -> str | None:
    """The commit of the checkout jointgym runs from (None outside a git checkout)."""
    try:
        return subprocess.run(
            ["git", "rev-parse", "HEAD"], capture_output=True, text=True, check=True,
            cwd=Path(__file__).resolve().parent,
        ).stdout.strip()
    except (OSError, subprocess.CalledProcessError):
        return None


def plot_learning_curve(run: Path, paper_J: float, label: str = "PPO (validation set)") -> None:
    """``run/learning_curve.png``: validation J of ``run/eval.csv`` against timesteps, beside the
    paper law's ``paper_J``."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    first = (run / "eval.csv").read_text().split("\n", 1)[0]
    rows = np.loadtxt(run / "eval.csv", delimiter=",", ndmin=2, skiprows=0 if first[:1].isdigit() else 1,
                      usecols=(0, 1))  # steps, validation J (later columns may be empty)
    fig, ax = plt.subplots(figsize=(7, 4))
    ax.plot(rows[:, 0], rows[:, 1], marker="o", ms=3, label=label)
    ax.axhline(paper_J, color="k", ls="--", label=f"paper law K2 = {PAPER_K2:g}")
    ax.set_xlabel("timesteps")
    ax.set_ylabel("validation J (mean energy fraction)")
    ax.set_yscale("log")
    ax.grid(alpha=0.3, which="both")
    ax.legend()
    fig.tight_layout()
    save_figure(fig, run / "learning_curve.png", dpi=90)
