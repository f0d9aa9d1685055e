"""The benchmark of the several-joint tasks (``jointgym benchmark --task jointgym/BeamChain-v0`` or
``jointgym/BeamChainField-v0``): decentralised collocated laws against centralised clipped-optimal
control, on the task as registered and for every placement of active joints.

Protocol:

- **Episodes.** Every controller is scored on the same ``EPISODES`` pulses of the task
  (``reset(seed=STANDARD_SEED)`` of one native vector env, pulses on any span); the K-law's gain
  is tuned on ``TUNE_EPISODES`` others (``reset(seed=TUNING_SEED)``), from ``K2_GRID``.
- **Decentralised** (each active joint reads only its own encoder, noisy and late where the
  task's readings are): the paper's law and the tuned K-law (``jointgym.agents.laws.KLawPolicy``).
- **Centralised**: clipped-LQR on the full state (``ClippedLQRPolicy``; an oracle on the
  Field task, which does not observe the state) and, on a task with readings, clipped-LQG on
  them (``ClippedLQGPolicy``: a Kalman filter on the nominal model, delay and lag compensated).
- **Learned** (centralised, realisable): the task's shipped chain gain policies
  (``jointgym.agents.gain`` on several joints, trained by ``jointgym train --algo cma-es`` and
  ``--algo ppo-gain``), on the placement they were trained for, the task as registered.
- **Placements** (``placements``): ``k`` active joints among the 3
  supports, the others all passive (Fig. 9's joint) or all free; each scored with every designed
  controller.
"""

from __future__ import annotations

import itertools
from dataclasses import dataclass
from typing import Any

import numpy as np

from jointgym.agents.learned import shipped_policy_dir
from jointgym.agents.specs import parse_policy
from jointgym.envs.config import chain_config
from jointgym.envs.tasks import CHAIN_TASKS, settings_text
from jointgym.evaluation.report import bootstrap_mean_interval
from jointgym.evaluation.rollout import drawn_J
from jointgym.evaluation.scenarios import CHAIN_STANDARD_EPISODES, STANDARD_SEED, TUNING_SEED, drawn_scenarios
from jointgym.evaluation.tuning import tune_k_law

#: episodes each controller is scored on, and the K-law's tuning episodes
EPISODES = CHAIN_STANDARD_EPISODES
TUNE_EPISODES = 32
#: the K2 values the tuned K-law chooses from [N/(m/s)]
K2_GRID = (750.0, 1500.0, 3000.0, 6000.0, 12000.0)


@dataclass(frozen=True)
class Controller:
    """One controller of the chain benchmark: its label, whether it coordinates the joints,
    whether it reads only what the task gives (``realisable``), its policy spec (``k-law``: the
    K-law tuned on each placement) and, for a learned one, the spec of its shipped policy (scored
    on the placement it was trained for only)."""

    label: str
    centralised: bool
    realisable: bool
    spec: str
    learned: str | None = None

    def spec_at(self, K2: float) -> str:
        """The controller's policy spec, the K-law's gain ``K2`` [N/(m/s)] at full precision."""
        return f"k-law:K2={K2!r}" if self.spec == "k-law" else self.spec


#: the learned controllers: (spec of the shipped policy, label)
LEARNED = (("cma-es", "CMA-ES gain (learned)"), ("ppo", "PPO gain (learned)"))


def task_controllers(task: str, learned: bool = True) -> list[Controller]:
    """The controllers of ``task``'s benchmark: the designed ones and, with ``learned``, the
    learned policies shipped for it."""
    readings = CHAIN_TASKS[task].get("obs") == "sensors"
    rows = [Controller("paper law (own readings)", False, True, "paper"),
            Controller("K-law (tuned, own readings)", False, True, "k-law"),
            Controller("clipped-LQR (full state)", True, not readings, "clipped-lqr")]
    if readings:
        rows.append(Controller("clipped-LQG (readings)", True, True, "clipped-lqg"))
    for kind, label in LEARNED if learned else ():
        try:
            shipped_policy_dir(task, kind)
        except ValueError:  # none shipped for this task
            continue
        rows.append(Controller(label, True, True, kind, kind))
    return rows


def tune_K2(task: str, kinds: tuple[str, ...], settings: dict[str, Any] | None = None) -> float:
    """The K2 of ``K2_GRID`` with the lowest mean J of the collocated law on the tuning episodes
    (``tune_k_law`` on its grid) of ``task`` with ``settings`` (the ones it changes) and ``kinds``."""
    return tune_k_law(drawn_scenarios(TUNE_EPISODES), {**(settings or {}), "kinds": kinds},
                      seed=TUNING_SEED, task=task, K2_grid=K2_GRID).K2


def registered_kinds(task: str) -> tuple[str, ...]:
    """The joint kind at each support of ``task`` as registered."""
    return chain_config(**CHAIN_TASKS[task]).params.kinds


def placements(n_sites: int = 3) -> list[tuple[str, ...]]:
    """Every placement of ``k >= 1`` active joints among ``n_sites`` sites with the others all
    ``passive`` or all ``free`` (the all-active placement once)."""
    out: list[tuple[str, ...]] = []
    for k in range(1, n_sites + 1):
        for sites in itertools.combinations(range(n_sites), k):
            for other in (("passive", "free") if k < n_sites else ("free",)):
                out.append(tuple("active" if i in sites else other for i in range(n_sites)))
    return out


def resolve_k_law(spec: str, task: str, settings: dict[str, Any] | None = None) -> tuple[str, str | None]:
    """``spec``, with a bare ``k-law`` made the collocated K-law tuned on ``task`` with
    ``settings`` (those it changes: ``kinds``, ``n_modes``) at full precision, and the note that
    says so (None for any other spec)."""
    if spec.strip() != "k-law":
        return spec, None
    settings = settings or {}
    K2 = tune_K2(task, settings.get("kinds") or registered_kinds(task), settings)
    return (f"k-law:K2={K2!r}", f"k-law: K2 = {K2:g} N/(m/s), tuned on {TUNE_EPISODES} episodes of "
            f"reset(seed={TUNING_SEED}) as the chain benchmark tunes it")


def registered_specs(result: dict[str, Any]) -> dict[str, str]:
    """The labels of the designed controllers ``benchmark_chain``'s ``result`` scored on the task
    as registered, by their specs there (the K-law at the K2 tuned for it; the free structure
    first)."""
    task, registered = result["task"], list(registered_kinds(result["task"]))
    (row,) = [row for row in result["placements"] if row["kinds"] == registered]
    designed = {c.spec_at(row["tuned_K2"]): c.label for c in task_controllers(task, learned=False)}
    return {"zero": "zero (free structure)", **designed}


def placement_label(kinds: tuple[str, ...]) -> str:
    """``A P F``: the joint kind at each support (active, passive, free)."""
    return " ".join({"active": "A", "passive": "P", "free": "F"}[k] for k in kinds)


def benchmark_chain(task: str, progress: Any = None, learned: bool = True,
                    settings: dict[str, Any] | None = None) -> dict[str, Any]:
    """Every controller on every placement of ``task`` (the first placement is all active, the
    task as registered), and the free structure there; ``progress(label)`` is called after each
    placement. Returns the rows: per placement its kinds, tuned K2 and each controller's J (mean,
    95 % bootstrap interval; the learned ones on the registered placement only), and the gain of
    coordination (best designed centralised realisable over best decentralised J).

    :param learned: score the task's shipped learned policies too
    :param settings: the settings of ``task`` changed (``n_modes``: modes per span), recorded in
        the result when given
    """
    settings = dict(settings or {})
    controllers = task_controllers(task, learned)
    registered = registered_kinds(task)
    layouts = sorted(placements(3), key=lambda kinds: -kinds.count("active"))  # all active first
    rows = []
    for kinds in layouts:
        K2 = tune_K2(task, kinds, settings)
        scores = {}
        for controller in controllers:
            if controller.learned is not None and kinds != registered:
                continue
            placed = {**settings, "kinds": kinds}
            J = drawn_J(parse_policy(controller.spec_at(K2), task), EPISODES, STANDARD_SEED, task, **placed)
            if not np.all(np.isfinite(J)):
                raise ValueError(f"{task} {placement_label(kinds)}: {controller.label} gave a J that is "
                                 "not finite")
            low, high = bootstrap_mean_interval(J)
            scores[controller.label] = {"J_mean": float(J.mean()), "J_ci95": [low, high]}
        decentralised = min(scores[c.label]["J_mean"] for c in controllers if not c.centralised)
        centralised = [scores[c.label]["J_mean"] for c in controllers
                       if c.centralised and c.realisable and c.learned is None]
        rows.append({"kinds": list(kinds), "label": placement_label(kinds), "tuned_K2": K2,
                     "controllers": scores,
                     "coordination_gain": min(centralised) / decentralised if centralised else None})
        if progress is not None:
            progress(placement_label(kinds))
    free = drawn_J(parse_policy("zero", task), EPISODES, STANDARD_SEED, task, **settings)
    return {"task": task, **({"settings": settings} if settings else {}), "episodes": EPISODES,
            "episodes_seed": STANDARD_SEED,
            "tune_episodes": TUNE_EPISODES, "tune_seed": TUNING_SEED, "K2_grid": list(K2_GRID),
            "free_J": float(free.mean()),
            "controllers": [{"label": c.label, "centralised": c.centralised, "realisable": c.realisable,
                             "learned": c.learned} for c in controllers],
            "placements": rows}


def chain_table(result: dict[str, Any]) -> str:
    """The markdown of ``benchmark_chain``'s result: one row per placement, J per controller
    (oracles marked) and what coordination buys."""
    labels = [c["label"] + ("" if c["realisable"] else " (oracle)") for c in result["controllers"]]
    changed = settings_text(result.get("settings", {}))
    task = f"`{result['task']}`" + (f" ({changed})" if changed else "")
    lines = [f"Task {task}: J (mean over {result['episodes']} pulses, "
             f"seed {result['episodes_seed']}; "
             f"the K-law's K2 tuned on {result['tune_episodes']} others, seed {result['tune_seed']}). "
             f"The free structure scores J = {result['free_J']:.4f}. Placement: the joint at supports 1-3, "
             "A active, P passive (Fig. 9), F free. 'coordination' is the best realisable designed "
             "centralised J over the best decentralised one (below 1: coordinating the joints pays)."
             + (" The learned policies (shipped, one seed chosen on validation episodes) are scored on "
                "the placement they were trained for." if any(c["learned"] for c in result["controllers"])
                else "") + "\n",
             "| placement | K2 tuned | " + " | ".join(labels) + " | coordination |",
             "|---|---:|" + "---:|" * len(labels) + "---:|"]
    for row in result["placements"]:
        scored = row["controllers"]
        cells = [f"{scored[c['label']]['J_mean']:.4f}" if c["label"] in scored else "-"
                 for c in result["controllers"]]
        gain = "-" if row["coordination_gain"] is None else f"{row['coordination_gain']:.3f}"
        lines.append(f"| {row['label']} | {row['tuned_K2']:g} | " + " | ".join(cells) + f" | {gain} |")
    return "\n".join(lines) + "\n"
