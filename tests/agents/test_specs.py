"""Every spec parser of the CLIs driven with arbitrary text and numbers: the outcome is
a one-line ``ValueError`` (exit status 2 at the CLI) or something whose results are finite --
never another exception, never a NaN."""

from __future__ import annotations

import contextlib
import io
import math
import re
import tempfile
from pathlib import Path
from unittest import mock

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from jointgym import cli
from jointgym.agents.specs import parse_policy
from jointgym.dynamics import ActiveLaw, Pulse, simulate_two_beam
from jointgym.envs.tasks import task_kwargs
from jointgym.evaluation.metrics import energy_fraction_integral
from jointgym.evaluation.rollout import rollout
from jointgym.evaluation.scenarios import Scenario, check_scenarios, parse_scenario
from jointgym.jsonio import loads_strict

SETTINGS = settings(max_examples=60, deadline=None, derandomize=True,
                    suppress_health_check=[HealthCheck.too_slow])

#: numbers as a user types them, the extreme and the malformed included
number_text = st.one_of(
    st.floats(allow_nan=True, allow_infinity=True).map(repr),
    st.floats(min_value=-1e4, max_value=1e4).map(lambda v: f"{v:g}"),
    st.integers(min_value=-10**400, max_value=10**400).map(str),
    st.sampled_from(["nan", "inf", "-inf", "1e309", "-0", "0", "1e-320", "0x10", "", " ", "1_0",
                     "abc", "1,5", "=", "5e-3"]),
)


def items(keys: list[str]) -> st.SearchStrategy[str]:
    """Comma-separated ``key=value`` items: known, unknown, repeated and empty keys."""
    item = st.one_of(
        st.tuples(st.sampled_from([*keys, "bogus", "", " "]), number_text).map(lambda kv: f"{kv[0]}={kv[1]}"),
        st.sampled_from(["", "novalue", "=="]),
    )
    return st.lists(item, min_size=0, max_size=4).map(",".join)


def one_line_or(call, names: tuple[str, ...] = ()):
    """``call()``, or None if it raised a ValueError with a one-line message naming one of
    ``names`` (when given); anything else fails."""
    try:
        return call()
    except ValueError as error:
        message = str(error)
        assert message and "\n" not in message, repr(message)
        assert not names or any(name in message for name in names), message
        return None


def assert_finite_metrics(metrics: dict[str, np.ndarray]) -> None:
    for name, values in metrics.items():
        if name != "t_1pct":  # NaN by definition when 1 % is never reached
            assert np.all(np.isfinite(values)), (name, values)


POLICY_KEYS = {"paper": [], "zero": [], "k-law": ["K0", "K1", "K2"], "constant": ["N"],
               "clipped-lqr": ["R"], "clipped-lqg": ["R", "compensate"], "passive": ["k0", "k1", "alpha"],
               "bogus": ["x"]}
SHORT_EPISODE = {"T": 0.01}
#: the task a policy is rolled out on: clipped-lqg reads sensors
ROLLOUT_KWARGS = {"clipped-lqg": {**task_kwargs("jointgym/TwoBeamSensors-v0"), **SHORT_EPISODE}}


@st.composite
def policy_specs(draw) -> str:
    name = draw(st.sampled_from(sorted(POLICY_KEYS)))
    colon = draw(st.booleans())
    return name + (":" + draw(items(POLICY_KEYS[name] or ["N"])) if colon else "")


@SETTINGS
@given(spec=policy_specs())
def test_policy_specs(spec: str) -> None:
    name = spec.partition(":")[0]
    policy = one_line_or(lambda: parse_policy(spec), ("policy spec", *POLICY_KEYS[name]))
    if policy is None:
        return
    kwargs = ROLLOUT_KWARGS.get(name, SHORT_EPISODE)
    result = one_line_or(lambda: rollout(policy, [Scenario("paper", Pulse())], kwargs),
                         tuple(POLICY_KEYS[name]))
    if result is not None:
        assert_finite_metrics(result.metrics)


PULSE_KEYS = ["beam", "x", "amp", "dur"]


def finite_pulse_run(pulse: Pulse) -> None:
    check_scenarios([Scenario("fuzz", pulse)])
    trajectory = simulate_two_beam(ActiveLaw(K2=6000.0), pulse, t_end=0.01, dt=1e-3)
    assert np.all(np.isfinite(trajectory.energy)) and np.all(np.isfinite(trajectory.x))
    J = energy_fraction_integral(trajectory.t, trajectory.energy[0], trajectory.energy_ref[0])
    assert math.isfinite(float(J))


@SETTINGS
@given(text=items(PULSE_KEYS))
def test_pulse_specs(text: str) -> None:
    pulse = one_line_or(lambda: Pulse.parse(text), ("pulse", *PULSE_KEYS))
    if pulse is not None:
        one_line_or(lambda: finite_pulse_run(pulse), ("scenario",))


@SETTINGS
@given(text=st.one_of(
    items(PULSE_KEYS).map(lambda t: "pulse:" + t),
    number_text.map(lambda t: "random:" + t),
    st.sampled_from(["paper", "paper:", "random:", "standard", ""]),
    st.text(max_size=12),
), seed=st.integers(min_value=0, max_value=2**32))
def test_scenario_specs(text: str, seed: int) -> None:
    scenarios = one_line_or(lambda: parse_scenario(text, seed), ("scenario",))
    if scenarios is not None and len(scenarios) <= 50:
        one_line_or(lambda: check_scenarios(scenarios), ("scenario",))
        for scenario in scenarios[:2]:
            one_line_or(lambda s=scenario: finite_pulse_run(s.pulse), ("scenario",))


#: the law and plant options of ``jointgym simulate``, as numbers typed on the command line
SIMULATE_OPTIONS = ["--K0", "--K1", "--K2", "--k0", "--k1", "--alpha", "--normal-force", "--mu", "--kr",
                    "--zeta"]


@SETTINGS
@given(
    law=st.sampled_from(["active", "passive", "constant", "none"]),
    options=st.dictionaries(st.sampled_from(SIMULATE_OPTIONS), number_text.filter(lambda t: t.strip() != ""),
                            max_size=4),
    modes=st.sampled_from(["1", "2", "4", "0", "33", "1000", "-1", "1.5"]),
    x0=st.one_of(st.none(), st.lists(number_text, min_size=1, max_size=5).map(",".join)),
)
def test_simulate_options(law: str, options: dict[str, str], modes: str, x0: str | None) -> None:
    argv = ["simulate", "--law", law, "--modes", modes, "--t-end", "0.01", "--dt", "0.001", "--force"]
    for flag, value in options.items():
        argv += [f"{flag}={value}"]  # "=" form: a value may start with "-"
    if x0 is not None:
        argv += [f"--x0={x0}"]
    err = io.StringIO()
    with tempfile.TemporaryDirectory() as tmp, \
            mock.patch("jointgym.evaluation.plots.plot_responses"), \
            contextlib.redirect_stderr(err), contextlib.redirect_stdout(io.StringIO()):
        out = Path(tmp) / "run"
        try:
            code = cli.main([*argv, "--out", str(out)])
        except SystemExit as exit_:  # argparse: a value that is not a float
            code = exit_.code
        assert code in (0, 2), err.getvalue()
        if code == 2:
            assert err.getvalue().count("\n") == 1 and "Traceback" not in err.getvalue(), err.getvalue()
        else:
            summary = loads_strict((out / "summary.json").read_text())
            for key in ("J", "energy_ref", "final_energy_fraction", "peak_normal_force"):
                assert summary[key] is not None and math.isfinite(summary[key]), (key, summary)


@pytest.mark.parametrize(("spec", "task", "needle"), [
    (5, "jointgym/TwoBeam-v0", "a policy spec is a text"),
    (None, None, "a policy spec is a text"),
    ("paper", "jointgym/Foo-v0", "task must be None or a jointgym id (jointgym/TwoBeam-v0"),
    ("paper", "Foo-v0", "task must be None or a jointgym id"),
])
def test_a_spec_that_is_no_text_or_an_unknown_task_is_refused_by_name(spec, task, needle) -> None:
    with pytest.raises(ValueError, match=re.escape(needle)):
        parse_policy(spec, task)


def test_a_task_is_named_as_everywhere_by_its_id_its_bare_name_or_a_jointgym_prefix() -> None:
    for name in ("jointgym/TwoBeamField-v0", "TwoBeamField-v0", "jointgym:TwoBeamField-v0"):
        assert parse_policy("k-law", name).law == parse_policy("k-law", "jointgym/TwoBeamField-v0").law
    assert parse_policy("cma-es", "BeamChain-v0").meta["env_id"] == "jointgym/BeamChain-v0"  # the chain's
