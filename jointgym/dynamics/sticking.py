"""Sticking regions of the unforced SDOF joint (Eqs. 24-27, with the errata of docs/design.md).

At rest (``x_dot = 0``, ``F = 0``) the joint stays stuck when the friction capacity covers the
force the rest of the system applies to it:

* active joint (Eq. 5): ``k |x| <= mu (K0 + K1 |x|)``, so it sticks for every ``x`` if
  ``mu K1 >= k`` and otherwise for ``|x| <= mu K0 / (k - mu K1)`` (Eq. 25, ``K`` read as ``k``);
* passive joint (Eq. 8): ``(k + k1 tan^2 a) |x| + k0 tan a <= mu (k0 + k1 tan a |x|)``, i.e.
  ``(k - (mu - tan a) k1 tan a) |x| <= (mu - tan a) k0``. With ``mu > tan a`` it sticks for every
  ``x`` if ``k <= (mu - tan a) k1 tan a`` and otherwise for
  ``|x| < (mu - tan a) k0 / (k - (mu - tan a) k1 tan a)`` (Eq. 26, ``(mu tan a)`` and
  ``(mu - mu tan a)`` read as ``(mu - tan a)``). With ``mu <= tan a`` (Eq. 27) the right side is
  ``<= 0`` and the left side ``> 0`` for ``x != 0``: it never sticks away from ``x = 0``.

  The physics adds one thing the paper does not say: for ``mu < tan a`` and ``k0 > 0`` the
  conservative force ``k0 tan a Sgn(x)`` is a V-shaped potential well stronger than the friction
  ``mu k0`` near ``x = 0``; each swing through the vertex shrinks the amplitude by at most
  ``(tan a - mu) / (tan a + mu)`` while its duration shrinks like ``sqrt(amplitude)``, so the
  motion reaches rest *at the vertex* ``x = 0`` in finite time (a Zeno accumulation of
  crossings). It does not stick anywhere else, so Eq. 27 holds in the sense "no sticking at
  ``x != 0``"; the functions below return 0 there.

Both functions return the bound on ``|x|`` [m]: ``inf`` for "sticks for all x", ``0`` for "never
sticks (away from x = 0)". They are pure functions of scalars, used by the tests and for Fig. 4.
"""

from __future__ import annotations

import math

from jointgym.dynamics import validation as check


def active_sticking_limit(K0: float, K1: float, k: float, mu: float) -> float:
    """Largest ``|x|`` [m] at which the unforced active SDOF joint sticks at rest (Eq. 25).

    :param K0: constant part of the normal force [N], >= 0
    :param K1: displacement gain [N/m], >= 0
    :param k: spring constant of Eq. 1 [N/m], > 0
    :param mu: friction coefficient [-], >= 0
    :returns: ``mu K0 / (k - mu K1)``, or ``inf`` if ``mu K1 >= k``
    """
    K0 = check.nonnegative("K0", K0)
    K1 = check.nonnegative("K1", K1)
    k = check.positive("k", k)
    mu = check.nonnegative("mu", mu)
    denominator = k - mu * K1
    if denominator <= 0.0:
        return math.inf
    return mu * K0 / denominator


def passive_sticking_limit(k0: float, k1: float, alpha_deg: float, k: float, mu: float) -> float:
    """Bound on ``|x|`` [m] below which the unforced passive SDOF joint sticks at rest (Eq. 26).

    :param k0: preload [N], >= 0
    :param k1: transverse spring [N/m], >= 0
    :param alpha_deg: contour angle [deg], in [0, 90)
    :param k: spring constant of Eq. 1 [N/m], > 0
    :param mu: friction coefficient [-], >= 0
    :returns: ``(mu - tan a) k0 / (k - (mu - tan a) k1 tan a)``; ``inf`` if ``mu > tan a`` and
        ``k <= (mu - tan a) k1 tan a``; ``0`` if ``mu <= tan a`` (Eq. 27)
    """
    k0 = check.nonnegative("k0", k0)
    k1 = check.nonnegative("k1", k1)
    alpha = check.in_range("alpha", alpha_deg, 0.0, 90.0, high_open=True)
    k = check.positive("k", k)
    mu = check.nonnegative("mu", mu)
    tan_a = math.tan(math.radians(alpha))
    margin = mu - tan_a
    if margin <= 0.0:
        return 0.0
    denominator = k - margin * k1 * tan_a
    if denominator <= 0.0:
        return math.inf
    return margin * k0 / denominator
