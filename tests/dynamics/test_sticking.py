"""Sticking regions of the SDOF joint (Eqs. 24-27, corrected in docs/design.md) against simulation.

For each parameter set the SDOF joint is released from rest at a sweep of displacements with both
solvers; it must stay stuck (and not move at all) exactly where the formula says it sticks.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from jointgym.dynamics import ActiveLaw, PassiveLaw, SDOFParams, simulate_sdof
from jointgym.dynamics.sticking import active_sticking_limit, passive_sticking_limit

K = 1000.0  # spring constant of Eq. 1 [N/m]

CASES = [
    # (law, mu, expected limit, description)
    (ActiveLaw(K0=20.0, K1=400.0), 0.5, 20 * 0.5 / (K - 0.5 * 400), "active, Eq. 25"),
    (ActiveLaw(K0=20.0, K1=2500.0, K2=50.0), 0.5, math.inf, "active, mu K1 >= k"),
    (ActiveLaw(K0=0.0, K1=400.0, K2=50.0), 0.5, 0.0, "active, K0 = 0"),
    (PassiveLaw(k0=20.0, k1=2000.0, alpha_deg=10.0), 0.5, None, "passive, Eq. 26"),
    (PassiveLaw(k0=20.0, k1=30_000.0, alpha_deg=10.0), 0.5, math.inf, "passive, k <= (mu - tan a) k1 tan a"),
    (PassiveLaw(k0=0.0, k1=2000.0, alpha_deg=10.0), 0.5, 0.0, "passive, k0 = 0"),
    (PassiveLaw(k0=20.0, k1=2000.0, alpha_deg=30.0), 0.5, 0.0, "passive, mu < tan a (Eq. 27)"),
]


def limit_of(law, mu):
    if isinstance(law, ActiveLaw):
        return active_sticking_limit(law.K0, law.K1, K, mu)
    return passive_sticking_limit(law.k0, law.k1, law.alpha_deg, K, mu)


def test_formulas_by_hand():
    t = math.tan(math.radians(10.0))
    expected = (0.5 - t) * 20.0 / (K - (0.5 - t) * 2000.0 * t)
    assert passive_sticking_limit(20.0, 2000.0, 10.0, K, 0.5) == pytest.approx(expected, rel=1e-14)
    for law, mu, limit, _ in CASES:
        if limit is not None:
            assert limit_of(law, mu) == limit
    # alpha = 0: the passive joint is a constant normal force k0, i.e. the active joint K0 = k0
    same = active_sticking_limit(7.0, 0.0, K, 0.3)
    assert passive_sticking_limit(7.0, 1e5, 0.0, K, 0.3) == pytest.approx(same)
    # Fig. 4: the region shrinks as k grows, and "sticks for all x" below k1 tan a (mu - tan a)
    ks = [100.0, 2000.0, 5000.0, 20_000.0]
    limits = [passive_sticking_limit(5.0, 2e4, 10.0, k, 0.5) for k in ks]
    threshold = 2e4 * t * (0.5 - t)
    assert limits[0] == math.inf and ks[0] < threshold
    assert all(a > b for a, b in zip(limits[1:], limits[2:], strict=False))
    assert passive_sticking_limit(5.0, 2e4, 10.0, threshold * 1.0001, 0.5) > 1.0


def test_formulas_reject_bad_input():
    with pytest.raises(ValueError, match="k must be > 0"):
        active_sticking_limit(1.0, 1.0, 0.0, 0.5)
    with pytest.raises(ValueError, match="mu must be >= 0"):
        active_sticking_limit(1.0, 1.0, 1.0, -0.1)
    with pytest.raises(ValueError, match=r"alpha must be in \[0, 90\)"):
        passive_sticking_limit(1.0, 1.0, 90.0, 1.0, 0.5)
    with pytest.raises(ValueError, match="K0"):
        active_sticking_limit(float("nan"), 1.0, 1.0, 0.5)


@pytest.mark.parametrize("exact", [False, True], ids=["fixed-step", "event-driven"])
@pytest.mark.parametrize("case", CASES, ids=[c[3] for c in CASES])
def test_simulated_sticking_matches_formula(case, exact):
    law, mu, _, _ = case
    limit = limit_of(law, mu)
    if math.isinf(limit):
        x0 = np.array([1e-3, 0.1, 10.0])
    elif limit == 0.0:
        x0 = np.array([1e-3, 0.01, 0.1])
    else:
        x0 = limit * np.array([0.2, 0.6, 0.9, 1.1, 1.6, 4.0])
    x0 = np.concatenate([x0, -x0])
    states = np.column_stack([x0, np.zeros_like(x0)])
    run = simulate_sdof(law, states, SDOFParams(m=1.0, c=0.0, k=K, mu=mu), t_end=0.02, dt=1e-4, exact=exact)
    moved = np.abs(run.x[:, :, 0] - x0[:, None]).max(axis=1)
    stays = run.stuck[:, 1:].all(axis=1) & (moved <= 1e-12 * np.abs(x0))
    np.testing.assert_array_equal(stays, np.abs(x0) < limit)
    # a joint that does not stick must really slip (not merely be flagged)
    assert np.all(moved[~stays] > 1e-6 * np.abs(x0[~stays]))


def test_eq27_rest_at_the_vertex():
    """mu < tan(alpha), k0 > 0: the joint never sticks at x != 0, but the V-shaped contour
    potential ``k0 tan(a) |x|`` is stronger than the friction there, so the crossings of x = 0
    accumulate and the event-driven solver finds rest exactly at the vertex in finite time (the
    fixed-step solver ends in a chatter of O(h^2) amplitude around it)."""
    law = PassiveLaw(k0=20.0, k1=2000.0, alpha_deg=30.0)
    params = SDOFParams(m=1.0, c=0.0, k=K, mu=0.5)
    exact = simulate_sdof(law, [0.01, 0.0], params, t_end=0.3, dt=1e-4, exact=True)
    x = exact.x[0, :, 0]
    assert exact.stuck[0, -1] and x[-1] == 0.0 and exact.energy[0, -1] == 0.0
    assert np.all(x[exact.stuck[0]] == 0.0)  # never stuck away from the vertex
    fixed = simulate_sdof(law, [0.01, 0.0], params, t_end=0.3, dt=1e-4)
    tail = np.abs(fixed.x[0, -500:, 0]).max()
    assert tail < 1e-4 * 0.01  # a chatter far below the release displacement
    assert fixed.energy[0, -1] < 1e-4 * fixed.energy[0, 0]
