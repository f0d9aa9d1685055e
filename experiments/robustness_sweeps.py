"""Robustness sweeps: the shipped policies fixed, the plant or its readings varied.

    python experiments/robustness_sweeps.py --task jointgym/TwoBeamField-v0 \
        --out docs/results/training/robustness/TwoBeamField-v0 [--sweep mu,delay,noise,pulses]

The policies are the task's shipped ones, by the names ``jointgym evaluate --policy`` takes:
``paper``, ``k-law`` and ``clipped-lqg`` (the task's tuned baselines), ``cma-es`` (the CMA-ES
gain), ``ppo`` (the PPO gain) and ``per-step`` (per-step PPO), each where the task ships it;
``--policy NAME`` (repeated) chooses among them. Every JSON records the files each policy was read
from, relative to the repository, with their SHA-256, so that a test can tell a figure of a policy
that is no longer shipped.

Every point is ``jointgym evaluate`` on the standard suite (``evaluate_policies``) with one
setting changed from the task's, on a one-joint or a several-joint task:

* ``mu``: the plant's friction coefficient (every joint's) fixed at 0.3 ... 0.7 (``--mu``: the
  policies keep the nominal model, and a task's ``mu_range`` is replaced by the value);
* ``delay``: the readings 0 ... 3 control periods late (``obs_delay``);
* ``noise``: the readings' noise 0 ... 0.05 of their scales (``obs_noise``);
* ``pulses``: the README's six pulses outside the training range (60-150 N, 25-100 ms), one
  point each.

Writes ``DIR/<sweep>.json`` (J and J / paper law per policy and value, the command and the
policies' files), ``DIR/<sweep>.png`` (J / paper law against the swept value, one line per
policy) and ``DIR/<sweep>.md`` (the table, short names, the full specs below it).
"""

from __future__ import annotations

import hashlib
import json
import shlex
import sys
import tempfile
from pathlib import Path
from typing import Any

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402

from jointgym.agents.learned import shipped_policy_dir  # noqa: E402
from jointgym.agents.tuned import tuned_spec, tuning_path  # noqa: E402
from jointgym.argparsing import OneLineParser  # noqa: E402
from jointgym.envs.task_env import is_several_joint, make_env  # noqa: E402
from jointgym.envs.tasks import task_kwargs, task_name  # noqa: E402
from jointgym.evaluation.evaluate import evaluate_policies  # noqa: E402
from jointgym.evaluation.placements import resolve_k_law  # noqa: E402
from jointgym.evaluation.scenarios import STANDARD_SEED, parse_scenario, standard_suite  # noqa: E402

OUT_OF_RANGE = (
    "pulse:beam=1,x=0.5,amp=100,dur=0.03", "pulse:beam=2,x=0.3,amp=80,dur=0.04",
    "pulse:beam=1,x=0.8,amp=150,dur=0.05", "pulse:beam=2,x=0.6,amp=120,dur=0.025",
    "pulse:beam=1,x=0.25,amp=25,dur=0.08", "pulse:beam=2,x=0.5,amp=60,dur=0.1",
)
#: the shipped policies a sweep scores, by ``--policy`` name, and their short labels
POLICY_LABELS = {"paper": "paper law", "k-law": "K-law (tuned)", "clipped-lqg": "clipped-LQG (tuned)",
                 "cma-es": "CMA-ES gain", "ppo": "PPO gain", "per-step": "per-step PPO"}
REPOSITORY = Path(__file__).resolve().parent.parent
SWEEPS: dict[str, tuple[str, tuple[Any, ...]]] = {
    "mu": ("plant friction coefficient mu", (0.3, 0.4, 0.5, 0.6, 0.7)),
    "delay": ("measurement delay [control periods]", (0, 1, 2, 3)),
    "noise": ("reading noise [fraction of scale]", (0.0, 0.01, 0.02, 0.03, 0.05)),
    "pulses": ("pulse outside the training range", tuple(range(len(OUT_OF_RANGE)))),
}


def point(task: str, specs: list[str], sweep: str, value: Any) -> dict[str, Any]:
    """Every policy's J (and seed statistics) at one value of one sweep, paper law included. On a
    several-joint task the settings are those the sweep changes and the standard suite is the
    task's (``reset(seed=STANDARD_SEED)``), every joint at the swept ``mu``."""
    several = is_several_joint(task)
    env_kwargs, seed = ({}, STANDARD_SEED) if several else (task_kwargs(task), 0)
    mu = None
    scenarios = standard_suite(task)
    if sweep == "mu":
        if "mu_range" in env_kwargs:  # (a several-joint task's is not drawn when mu is given)
            env_kwargs["mu_range"] = None
        mu = float(value)
    elif sweep == "delay":
        env_kwargs["obs_delay"] = int(value)
    elif sweep == "noise":
        env_kwargs["obs_noise"] = float(value)
    else:
        n_spans = make_env(1, {}, task).batch.params.n_spans if several else None
        scenarios = parse_scenario(OUT_OF_RANGE[int(value)], n_spans=n_spans)
    with tempfile.TemporaryDirectory() as out:
        writer, _ = evaluate_policies(specs, scenarios, Path(out), env_kwargs, seed, mu, show_progress=False,
                                      task=task)
        summary = writer.summary
    paper_J = summary["paper"]["J_mean"]
    return {spec: {"J": summary[spec]["J_mean"], "J_over_paper": summary[spec]["J_mean"] / paper_J}
            for spec in specs}


def label_of(name: str, task: str) -> str:
    """The short label of a shipped policy (a several-joint task's clipped-LQG is its defaults)."""
    if name == "clipped-lqg" and is_several_joint(task):
        return "clipped-LQG (defaults)"
    return POLICY_LABELS[name]


def resolve(name: str, task: str) -> tuple[str, list[Path]]:
    """The spec ``evaluate`` runs for the shipped policy ``name`` on ``task`` and the files it reads
    (a several-joint task's K-law is tuned when it runs, from no file)."""
    if name == "paper":
        return "paper", []
    if is_several_joint(task) and name in ("k-law", "clipped-lqg"):
        return resolve_k_law(name, task, None)[0], []
    if name in ("k-law", "clipped-lqg"):
        return tuned_spec(name, task).spec, [tuning_path(task)]
    folder = shipped_policy_dir(task, name)
    return f"{name}:{folder}", sorted(p for p in folder.rglob("*") if p.is_file())


def shipped(task: str, names: list[str]) -> dict[str, str]:
    """``{name: spec}`` of the policies among ``names`` that ``task`` ships (paper law first)."""
    specs = {}
    for name in ["paper", *[n for n in names if n != "paper"]]:
        try:
            specs[name] = resolve(name, task)[0]
        except ValueError:
            print(f"{task}: no {name} policy is shipped; left out", file=sys.stderr)
    return specs


def inputs(task: str, names: list[str]) -> dict[str, dict[str, Any]]:
    """Per policy: its spec (shipped folders relative to the repository) and its files' SHA-256."""
    recorded = {}
    for name in names:
        spec, files = resolve(name, task)
        spec = spec.replace(str(REPOSITORY) + "/", "")
        digests = {str(path.relative_to(REPOSITORY)): hashlib.sha256(path.read_bytes()).hexdigest()
                   for path in files}
        recorded[name] = {"spec": spec, "files": digests}
    return recorded


def pulse_label(spec: str) -> str:
    """``beam 1 at 0.5 L`` over ``100 N, 30 ms``: a pulse of ``OUT_OF_RANGE`` on two short lines."""
    fields = dict(item.split("=") for item in spec.removeprefix("pulse:").split(","))
    return (f"beam {fields['beam']} at {fields['x']} L\n"
            f"{float(fields['amp']):g} N, {1000 * float(fields['dur']):g} ms")


def plot(task: str, sweep: str, values: tuple, rows: list[dict[str, Any]], labels: dict[str, str],
         path: Path) -> None:
    fig, ax = plt.subplots(figsize=(8, 4.2))
    for spec, label in labels.items():
        ax.plot(values, [row[spec]["J_over_paper"] for row in rows], marker="o", ms=4, label=label)
    if sweep == "pulses":
        ax.set_xticks(values, [pulse_label(OUT_OF_RANGE[v]) for v in values], fontsize=7)
    ax.set_xlabel(SWEEPS[sweep][0])
    ax.set_ylabel("J / paper law (standard suite)" if sweep != "pulses" else "J / paper law")
    ax.axhline(1.0, color="0.5", lw=0.8, ls=":")
    ax.set_title(f"{task_name(task)}: {sweep} sweep (the shipped policies, fixed)")
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(path, dpi=90)
    plt.close(fig)


def table(sweep: str, values: tuple, rows: list[dict[str, Any]], labels: dict[str, str],
          specs: dict[str, str]) -> str:
    """The sweep's table: J (J / paper law) per policy name and value, the full specs below it."""
    head = "| " + SWEEPS[sweep][0] + " | " + " | ".join(labels.values()) + " |\n"
    head += "|---" + "|---:" * len(labels) + "|\n"
    body = []
    for value, row in zip(values, rows, strict=True):
        shown = OUT_OF_RANGE[value].removeprefix("pulse:") if sweep == "pulses" else str(value)
        cells = [f"{row[spec]['J']:.4f} ({row[spec]['J_over_paper']:.3f})" for spec in labels]
        body.append(f"| {shown} | " + " | ".join(cells) + " |")
    notes = "\n".join(f"- {labels[name]}: `{specs[name]}`" for name in labels)
    legend = "\n\nJ (J / paper law) on the standard suite. Policies:\n\n"
    return head + "\n".join(body) + legend + notes + "\n"


def main(argv: list[str] | None = None) -> None:
    parser = OneLineParser(description=__doc__.splitlines()[0])
    parser.add_argument("--task", required=True)
    parser.add_argument("--policy", action="append", choices=tuple(POLICY_LABELS), default=None,
                        help="a shipped policy (default: all the task ships)")
    parser.add_argument("--sweep", default=",".join(SWEEPS),
                        help=f"the sweeps, comma-separated, of {', '.join(SWEEPS)} (default all)")
    parser.add_argument("--out", type=Path, required=True)
    args = parser.parse_args(argv)
    unknown = [name for name in args.sweep.split(",") if name not in SWEEPS]
    if unknown:
        parser.error(f"--sweep: unknown sweep {unknown[0]!r}; allowed: {', '.join(SWEEPS)}")
    names = shipped(args.task, args.policy or list(POLICY_LABELS))
    specs = list(names.values())
    recorded = inputs(args.task, list(names))
    shown = {name: entry["spec"] for name, entry in recorded.items()}
    command = "python experiments/robustness_sweeps.py " + shlex.join(
        sys.argv[1:] if argv is None else argv)
    args.out.mkdir(parents=True, exist_ok=True)
    for sweep in args.sweep.split(","):
        values = SWEEPS[sweep][1]
        rows = [point(args.task, specs, sweep, value) for value in values]
        rows = [{name: row[names[name]] for name in names} for row in rows]
        by_name = {name: label_of(name, args.task) for name in names}
        (args.out / f"{sweep}.json").write_text(json.dumps(
            {"task": args.task, "sweep": sweep, "command": command, "policies": recorded,
             "values": list(values), "rows": rows}, indent=2) + "\n")
        plot(args.task, sweep, values, rows, by_name, args.out / f"{sweep}.png")
        (args.out / f"{sweep}.md").write_text(table(sweep, values, rows, by_name, shown))
        print(table(sweep, values, rows, by_name, shown))


if __name__ == "__main__":
    main()
