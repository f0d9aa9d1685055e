"""Each claim of the paper, as jointgym reproduces it (``jointgym paper``, reduced resolution).

Each test fails if the claim stopped holding in jointgym's physics. Where jointgym does not
reproduce a claim, the test asserts what the physics gives instead and says why:

* ``modes_similar`` (Sec. IV: one, two and five modes per beam give "very similar results"): they
  do not. The paper's pulse at 0.25 L1 sits at the antinode of beam 1's second mode, so with two
  modes per beam it puts about twice the energy in (``E_ref`` 0.075 -> 0.153 J), and the
  two-mode system at K2 = 6000 has a mode near 80 rad/s that the joint hardly damps (damping
  ratio 0.010 against 0.314 with one mode): ``J`` is several times higher.
* ``variable_beats_constant`` (Sec. V) holds only in part: with the paper's parameters the
  passive joints of Figs. 5 and 9 have a higher ``J`` than the constant 25 N of Fig. 8 (they
  leave less energy in the end, but dissipate it more slowly).
"""

from __future__ import annotations

import numpy as np
import pytest

from jointgym.dynamics import ActiveLaw, PassiveLaw, SDOFParams, simulate_sdof
from jointgym.paper.claims import evaluate_claims
from jointgym.paper.results import measure
from jointgym.paper.sdof_check import CASES
from jointgym.paper.studies import FAST, natural_frequencies

#: the verdict of every claim in the table
EXPECTED = {
    "fig5_exponential": "yes",
    "fig78_linear": "yes",
    "k0_faster_more_sticking": "yes",
    "fig8_permanent_stick": "yes",
    "fig8_after_stick": "yes",
    "k1_faster": "yes",
    "fig6_stick_slip": "yes",
    "break_loose": "yes",
    "fig9_mixed": "yes",
    "alpha_frequency_decay": "yes",
    "k2_optimum": "yes",
    "k_study": "yes",
    "modes_similar": "no",
    "sdof_conditions": "yes",
    "fig4_region": "yes",
    "stability": "yes",
    "variable_beats_constant": "partly",
}


@pytest.fixture(scope="module")
def results():
    return measure(FAST)


@pytest.fixture(scope="module")
def claims(results):
    return {claim.key: claim for claim in evaluate_claims(results)}


def test_every_claim_is_judged_as_documented(claims):
    assert {key: claim.verdict for key, claim in claims.items()} == EXPECTED


def test_design_numbers(results):
    """The facts docs/design.md gives: omega_11, omega_21, the viscous optimum, Fig. 8's stick time."""
    assert results.omega == pytest.approx([69.79, 21.54], abs=0.005)
    gain, ratio = results.k2_optimum
    assert 5900.0 < gain < 6050.0
    assert ratio == pytest.approx(0.314, abs=0.001)
    assert results.figures[8].final_stick_time == pytest.approx(0.25, abs=0.005)


def test_fig5_envelope_is_exponential(results):
    fit = results.figures[5].envelope
    assert fit.n_peaks >= 20
    assert fit.r2_exponential > 0.999 and fit.r2_linear < 0.9


def test_figs7_8_envelopes_are_linear(results):
    for number in (7, 8):
        fit = results.figures[number].envelope
        assert fit.n_peaks >= 5
        assert fit.r2_linear > 0.999 > fit.r2_exponential


def test_larger_k0_dies_out_faster_and_sticks_more(results):
    f7, f8 = results.figures[7], results.figures[8]
    assert f8.envelope.linear_slope < 3.0 * f7.envelope.linear_slope < 0.0
    assert f8.stuck_fraction > 2.0 * f7.stuck_fraction


def test_fig8_no_dissipation_after_permanent_stick(results):
    run = results.figures[8]
    after = run.t >= run.final_stick_time
    assert np.ptp(run.work_friction[after]) == 0.0
    assert np.ptp(run.energy[after]) < 1e-9 * run.energy_ref
    assert np.ptp(run.y1[after]) > 0.1 * np.abs(run.y1).max()  # the beams keep oscillating
    assert run.stuck[after].all()


def test_larger_k1_damps_faster_within_the_papers_range(results):
    J = {p.k1: p.J for p in results.k1_sweep}
    assert J[200_000.0] > J[500_000.0] > J[1_000_000.0]
    # beyond it stick-slip takes over and J rises again (not claimed by the paper)
    assert J[2_000_000.0] > J[1_000_000.0]


def test_stick_slip_grows_with_k1_and_the_joint_breaks_loose_by_itself(results):
    points = results.k1_sweep
    fractions = [p.stuck_fraction for p in points]
    assert all(b > a for a, b in zip(fractions, fractions[1:], strict=False))
    fig6 = next(p for p in points if p.k1 == 1_000_000.0)
    assert fig6.breakaways >= 5 and fig6.stuck_fraction > 0.2
    run = results.figures[6]  # the same run: unforced, from x(0) = [0.01, 0, 0, 0]
    assert run.stuck_fraction == pytest.approx(fig6.stuck_fraction)
    assert run.case.pulse.amp == 0.0


def test_fig9_envelope_is_exponential_at_large_and_linear_at_small_amplitude(results):
    large, small = results.figures[9].halves
    assert large.r2_exponential > large.r2_linear
    assert small.r2_linear > small.r2_exponential


def test_larger_alpha_raises_frequency_and_decay_rate(results):
    f9, f10 = results.figures[9], results.figures[10]
    assert f10.frequency > 1.03 * f9.frequency
    assert f10.envelope.exponential_rate > 1.2 * f9.envelope.exponential_rate
    assert f10.J < f9.J
    # the measured frequencies are those of the linear model with the joint's r^2 k1 tan^2(alpha)
    for run in (f9, f10):
        linear = natural_frequencies(run.case.law.alpha_deg, run.case.law.k1)[-1]
        assert run.frequency == pytest.approx(linear, rel=0.015)


def test_k2_6000_is_the_viscous_optimum_and_near_optimal_for_J(results):
    study = results.k_study
    best, best_J = study.best_K2()
    assert 5000.0 <= best <= 8000.0
    assert study.J_at_K2(6000.0) < 1.03 * best_J


def test_nonzero_K0_K1_degrade_fig11(results):
    study = results.k_study
    assert study.J.shape == (len(FAST.K0), len(FAST.K1))
    others = np.delete(study.J.ravel(), 0)
    assert np.all(others > study.J_origin)
    assert np.all(np.diff(study.J, axis=0) > 0)  # every K0 step up is worse


def test_modes_do_not_give_similar_responses(results):
    """Documented disagreement: see the module docstring."""
    modes = results.modes
    fig11 = modes.cases[11]
    assert fig11.energy_ref[2] / fig11.energy_ref[1] == pytest.approx(2.04, abs=0.05)
    assert fig11.J_difference(2) > 2.0 and fig11.J_difference(5) > 2.0
    assert fig11.y1_difference(2) > 0.5
    assert modes.least_damped[1] == pytest.approx(0.314, abs=0.001)
    assert modes.least_damped[2] < 0.02 and modes.least_damped[5] < 0.02
    fig8 = modes.cases[8]
    assert fig8.y1_difference(2) > 0.2 and fig8.J_difference(2) > 0.2


def test_sdof_sticking_conditions_hold_in_simulation(results):
    for result in results.sdof:
        assert result.agree == result.judged == len(result.x0), result.case.name
        if np.isfinite(result.max_rest_ratio):
            assert result.max_rest_ratio <= (1e-3 if result.limit == 0.0 else 1.0), result.case.name
    assert {r.case.equation.split(",")[0] for r in results.sdof} >= {"Eq. 25", "Eq. 26", "Eq. 27"}


@pytest.mark.parametrize("case", [c for c in CASES if 0.0 < c.limit() < np.inf], ids=lambda c: c.name)
def test_sdof_stick_boundary_is_the_bound_of_eqs_25_26(case):
    """Released from rest just inside the bound the joint sticks, just outside it slips."""
    bound = case.limit()
    x0 = np.array([[0.999 * bound, 0.0], [1.001 * bound, 0.0], [-0.999 * bound, 0.0], [-1.001 * bound, 0.0]])
    tr = simulate_sdof(case.law, x0, SDOFParams(k=case.k, mu=case.mu), t_end=0.01, dt=1e-4)
    assert tr.stuck[:, 1:].all(axis=1).tolist() == [True, False, True, False]


def test_fig4_region_matches_simulation(results):
    grid = results.fig4
    assert grid.agreement == 1.0
    assert np.all(np.diff(grid.sticks.sum(axis=1)) <= 0)
    below = grid.k < 0.99 * 570.72
    assert grid.sticks[below].all()  # the band: sticks for all x


def test_active_joint_is_asymptotically_stable_passive_joints_stick(results):
    f11 = results.figures[11]
    assert f11.final_energy_fraction < 1e-12
    assert not np.isfinite(f11.final_stick_time) or f11.stuck_fraction < 0.01
    for number in (7, 8, 9, 10):
        run = results.figures[number]
        assert np.isfinite(run.final_stick_time) and run.final_energy_fraction > 1e-5


def test_variable_normal_force_only_partly_beats_constant(results):
    """Documented partial agreement: see the module docstring."""
    J = {n: run.J for n, run in results.figures.items()}
    constant = min(J[7], J[8])
    assert J[11] < 0.2 * constant and J[10] < constant
    assert J[5] > constant and J[9] > constant
    final = {n: run.final_energy_fraction for n, run in results.figures.items()}
    assert all(final[n] < final[8] for n in (5, 9, 10, 11))


def test_laws_of_the_figures_are_the_captions(results):
    laws = {n: run.case.law for n, run in results.figures.items()}
    assert laws[5] == PassiveLaw(0, 200_000, 10) and laws[6] == PassiveLaw(0, 1_000_000, 10)
    assert laws[7] == PassiveLaw(5, 0, 0) and laws[8] == PassiveLaw(25, 0, 0)
    assert laws[9] == PassiveLaw(5, 200_000, 10) and laws[10] == PassiveLaw(5, 200_000, 20)
    assert laws[11] == ActiveLaw(0, 0, 6000)
