"""Scenario specs: ``paper``, ``pulse:beam=..,x=..,amp=..,dur=..``, ``random:N``, and the fixed
``standard`` suite the README's results use, on any structure.

On one joint ``random:N`` and the standard suite are pulses drawn here from the environments'
distribution (``beam`` 1 or 2). On a several-joint task they are episodes the environment draws
itself from ``reset(seed=...)`` (a pulse on any span and, on a task with a ``mu_range``, every
joint's friction coefficient): ``Scenario.pulse`` is None. Its standard suite is
``CHAIN_STANDARD_EPISODES`` episodes of ``reset(seed=STANDARD_SEED)``, the seed of the rollout."""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from jointgym.dynamics.pulse import PAPER_PULSE, Pulse, sample_pulses
from jointgym.envs.task_env import is_several_joint, make_env
from jointgym.envs.tasks import task_settings

SCENARIO_FORMS = ("paper, pulse:beam=<span: 1|2 on one joint>,x=<fraction of span>,amp=<N>,dur=<s>, "
                  "random:<N>")

#: the standard suite: the paper's pulse plus this many seeded pulses on each beam
STANDARD_PER_BEAM = 12
STANDARD_SEED = 2026
#: the training set of the tuned baselines: seeded random pulses, disjoint from the standard suite
TUNING_SPEC = "random:32"
TUNING_SEED = 1
#: the most pulses one ``random:N`` spec draws
MAX_RANDOM = 10_000
#: the standard suite of a several-joint task: this many episodes of ``reset(seed=STANDARD_SEED)``
CHAIN_STANDARD_EPISODES = 64


@dataclass(frozen=True)
class Scenario:
    """One disturbance: ``name`` is the spec as given (``random:N`` episodes get ``#i``);
    ``pulse`` None on a several-joint task is an episode the environment draws, from the
    rollout's ``reset(seed=...)``: ``seed`` the one it is defined by (the several-joint standard
    suite's ``STANDARD_SEED``), else None."""

    name: str
    pulse: Pulse | None
    seed: int | None = None


def drawn_scenarios(n: int, name: str = "episode", seed: int | None = None) -> list[Scenario]:
    """``n`` episodes a several-joint environment draws itself, named ``<name>#i`` (of the reset
    ``seed`` when they are defined by one)."""
    return [Scenario(f"{name}#{i}", None, seed) for i in range(n)]


def parse_scenario(spec: str, seed: int = 0, n_spans: int | None = None) -> list[Scenario]:
    """The scenarios one spec stands for; ``ValueError`` listing the valid forms if malformed.

    ``random:N`` draws ``N`` pulses from the environments' pulse distribution with ``seed``; on a
    several-joint structure (``n_spans`` spans) it is ``N`` episodes the environment draws from
    ``reset(seed=seed)`` (``Scenario.seed``).
    """
    text = spec.strip()
    name, _, argument = text.partition(":")
    if text == "paper":
        return [Scenario("paper", PAPER_PULSE)]
    if name == "pulse" and argument:
        try:
            return [Scenario(text, Pulse.parse(argument, n_spans or 2))]
        except ValueError as error:
            raise ValueError(f"scenario {spec!r}: {error}; valid forms: {SCENARIO_FORMS}") from None
    if name == "random":
        count = int(argument) if argument.isdecimal() else 0
        if not 1 <= count <= MAX_RANDOM:
            raise ValueError(f"scenario {spec!r}: N must be an integer in [1, {MAX_RANDOM}]; "
                             f"valid forms: {SCENARIO_FORMS}")
        if n_spans is not None:
            return drawn_scenarios(count, text, seed)
        pulses = sample_pulses(np.random.default_rng(seed), count)
        return [Scenario(f"{text}#{i}", p) for i, p in enumerate(pulses)]
    raise ValueError(f"unknown scenario spec {spec!r}; valid forms: {SCENARIO_FORMS}")


def standard_suite(task: str | None = None) -> list[Scenario]:
    """The standard suite of ``task`` (a registered id; None: ``TwoBeam-v0``). On one joint the
    paper's pulse and ``STANDARD_PER_BEAM`` pulses on each beam drawn with ``STANDARD_SEED`` from
    the environments' distribution (location 0.1-0.9 of the span, 5-50 N, 2-20 ms), fixed: it
    does not depend on ``--seed``. On several joints ``CHAIN_STANDARD_EPISODES`` episodes the
    environment draws from ``reset(seed=STANDARD_SEED)`` (``Scenario.seed``)."""
    task_settings(None, task)  # a bare name or an unknown id is refused, not taken for one joint
    if is_several_joint(task):
        return drawn_scenarios(CHAIN_STANDARD_EPISODES, seed=STANDARD_SEED)
    rng = np.random.default_rng(STANDARD_SEED)
    scenarios = [Scenario("paper", PAPER_PULSE)]
    for beam in (1, 2):
        pulses = sample_pulses(rng, STANDARD_PER_BEAM, beams=(beam,))
        scenarios += [Scenario(f"standard:beam{beam}#{i}", p) for i, p in enumerate(pulses)]
    return scenarios


def reset_seed(scenarios: Sequence[Scenario], seed: int | None = None) -> int:
    """The seed a rollout of ``scenarios`` resets with: ``seed``, else the one they are defined
    by (``Scenario.seed``), else 0; ``ValueError`` when they are defined by another (or by two)."""
    needed = sorted({s.seed for s in scenarios if s.seed is not None})
    if len(needed) > 1:
        raise ValueError(f"these scenarios are episodes of the resets {needed}: roll each set out on its own")
    if needed and seed not in (None, needed[0]):
        raise ValueError(f"these scenarios are the episodes of reset(seed={needed[0]}) (the standard suite's "
                         f"on several joints); give seed={needed[0]} or none, not {seed}")
    return seed if seed is not None else (needed[0] if needed else 0)


def check_scenarios(scenarios: Sequence[Scenario], env_kwargs: dict | None = None,
                    task: str | None = None) -> None:
    """``ValueError`` if the task's batch would refuse ``len(scenarios)`` environments, or naming
    the first given pulse whose ``E_ref`` is below the floor of ``check_reference_energy`` on the
    task's free structure (``make_env``'s ``env_kwargs`` and ``task``: the plant every policy is
    scored on); an episode the environment draws comes from its ranges and is not checked here."""
    from jointgym.envs.batch_base import check_batch_size  # (scipy: not at the commands' start)

    env = make_env(1, env_kwargs or {}, task)
    env.close()
    batch = env.batch
    check_batch_size(len(scenarios), batch.state_size)
    given = [s for s in scenarios if s.pulse is not None]
    if not given:
        return
    beam, x, amp, dur = (np.array([getattr(s.pulse, key) for s in given])
                         for key in ("beam", "x", "amp", "dur"))
    G = batch.force_vectors(beam, x)
    batch.checked_reference_energy(np.zeros(G.shape[1]), G, amp, dur, names=[s.name for s in given])
