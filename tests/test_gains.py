"""Tests of the G-type gains (Definition 10, (3.45), (3.47)) in vfnav.field.gains."""

from __future__ import annotations

import math

import numpy as np
import pytest

from vfnav import gains

#: Central-difference step for dG; truncation h^2/6 |G'''| (|G'''| <= 2 k^3 / pi * 3 ~ 50 for
#: k = 3) ~ 1e-9 and rounding eps / h ~ 2e-11, both below FD_ATOL.
FD_STEP = 1e-5
#: Absolute tolerance of a central difference against an analytic derivative (see FD_STEP).
FD_ATOL = 1e-8
#: inverse(G(D)) = D: the inverses are closed-form or a 60-step bisection, accurate to a few
#: ulps of G; divided by G' (>= 1e-3 on the distances used) that is ~1e-12 relative.
INV_RTOL = 1e-9
#: G^2 + H^2 = 1 holds to rounding of the square root.
UNIT_ATOL = 1e-14

D = np.concatenate([[0.0], np.geomspace(1e-4, 30.0, 60)])

GAINS = {
    "atan(0.5)": gains.atan(0.5),
    "atan(3)": gains.atan(3.0),
    "rational(0.2)": gains.rational(0.2),
    "rational(4)": gains.rational(4.0),
    "reach_quadratic(0.72)": gains.reach_quadratic(0.72),
    "custom tanh": gains.custom(np.tanh, name="tanh"),
    "custom tanh + dG + inverse": gains.custom(np.tanh, dG=lambda d: 1.0 / np.cosh(d) ** 2,
                                               inverse=np.arctanh),
}


@pytest.mark.parametrize("name", sorted(GAINS))
def test_g_type_properties(name):
    g = GAINS[name]
    val = g(D)
    assert val[0] == 0.0
    assert np.all((val >= 0) & (val <= 1))
    below = val[:-1] < 1.0
    assert np.all(np.diff(val)[below] > 0)      # strictly increasing while below 1


@pytest.mark.parametrize("name", sorted(GAINS))
def test_dG_matches_central_differences(name):
    g = GAINS[name]
    d = D[D > 2 * FD_STEP]
    if name.startswith("reach"):
        d = d[np.abs(d - 0.72) > 2 * FD_STEP]       # the kink of (3.47) at delta_0
    fd = (g(d + FD_STEP) - g(d - FD_STEP)) / (2 * FD_STEP)
    np.testing.assert_allclose(g.dG(d), fd, rtol=0, atol=FD_ATOL)


@pytest.mark.parametrize("name", sorted(GAINS))
def test_inverse_undoes_G(name):
    g = GAINS[name]
    val = g(D)
    ok = val < 1.0 - 1e-6          # the inverse is only defined below sup G
    if name.startswith("reach"):
        ok &= D < 0.72
    np.testing.assert_allclose(g.inverse(val[ok]), D[ok], rtol=INV_RTOL, atol=1e-15)
    with np.errstate(divide="ignore"):      # the user's arctanh warns at 1
        assert np.isinf(g.inverse(np.array(1.0)))


@pytest.mark.parametrize("name", sorted(GAINS))
def test_H_completes_G_to_unit(name):
    g = GAINS[name]
    np.testing.assert_allclose(g(D) ** 2 + g.H(D) ** 2, 1.0, rtol=0, atol=UNIT_ATOL)
    d = D[D > 2 * FD_STEP]
    if name.startswith("reach"):
        d = d[np.abs(d - 0.72) > 2 * FD_STEP]
    # dH = -G G'/H, where H > 0 (its slope grows like 1/H near H = 0: keep H > 0.05).
    d = d[g.H(d) > 0.05]
    fd = (g.H(d + FD_STEP) - g.H(d - FD_STEP)) / (2 * FD_STEP)
    np.testing.assert_allclose(g.dH(d), fd, rtol=0, atol=1e3 * FD_ATOL)  # |H'''| ~ 1/H^5


def test_closed_forms():
    d = np.array([0.1, 0.5, 2.0])
    np.testing.assert_allclose(gains.atan(2.0)(d), 2 / np.pi * np.arctan(2 * d), rtol=1e-15)
    np.testing.assert_allclose(gains.rational(3.0)(d), d / np.sqrt(d**2 + 3), rtol=1e-15)
    np.testing.assert_allclose(gains.reach_quadratic(0.72)(d),
                               [2 * 0.1 / 0.72 - 0.1**2 / 0.72**2,
                                2 * 0.5 / 0.72 - 0.5**2 / 0.72**2, 1.0], rtol=1e-15)


def test_custom_checks_the_derivative_default_by_finite_differences():
    g = gains.custom(lambda d: 1 - np.exp(-d))
    d = np.array([0.0, 0.3, 2.0])
    # One-sided at 0 (error h/2 |G''| = 5e-7), central elsewhere.
    np.testing.assert_allclose(g.dG(d), np.exp(-d), rtol=0, atol=1e-6)


@pytest.mark.parametrize("fn, match", [
    (lambda d: np.arctan(d) / np.pi + 0.5, "zero at D = 0"),
    (lambda d: d * np.exp(-d), "strictly increasing"),     # rises to 1/e, then falls
    (lambda d: 2 * np.tanh(d), r"values in \[0, 1\]"),
    (lambda d: -np.tanh(d), r"values in \[0, 1\]"),
    (math.atan, "vectorized"),
    (lambda d: 0.5, "vectorized"),
    (lambda d: np.where(d > 1, np.nan, d / 2), "finite"),
])
def test_custom_rejects_non_g_type(fn, match):
    with pytest.raises(ValueError, match=match) as err:
        gains.custom(fn)
    assert "Expected `G`" in str(err.value)


def test_custom_rejects_bad_arguments():
    with pytest.raises(ValueError, match="Expected `G` to be callable"):
        gains.custom(0.5)
    with pytest.raises(ValueError, match="`dG`"):
        gains.custom(np.tanh, dG=3.0)
    with pytest.raises(ValueError, match="`scale`"):
        gains.custom(np.tanh, scale=0.0)


@pytest.mark.parametrize("factory, arg", [(gains.atan, "k_f"), (gains.rational, "k_f"),
                                          (gains.reach_quadratic, "delta_0")])
@pytest.mark.parametrize("bad", [0.0, -1.0, float("nan")])
def test_gain_parameters_must_be_positive(factory, arg, bad):
    with pytest.raises(ValueError, match=f"`{arg}`"):
        factory(bad)


# ----------------------------------------------------------------------------- (3.45)
def test_singular_aware_is_3_45():
    g = gains.singular_aware()
    rng = np.random.default_rng(3)
    d, e = rng.uniform(0.01, 5, 50), rng.uniform(0.01, 5, 50)
    literal = (np.exp(d) - 1) * np.exp(e) / (np.exp(d) * np.exp(e) - 1)
    np.testing.assert_allclose(g(d, e), literal, rtol=1e-12)   # two forms of one formula
    # (i)-(iii) of Section 3.3.1: null iff D = 0, one where E = 0.
    assert np.all(g(np.zeros(3), [0.1, 1.0, 5.0]) == 0.0)
    np.testing.assert_allclose(g([0.1, 1.0, 5.0], np.zeros(3)), 1.0, rtol=1e-15)
    assert np.all((g(d, e) > 0) & (g(d, e) < 1))


def test_singular_aware_no_overflow_far_away():
    g = gains.singular_aware()
    val = g([800.0, 3.0, 1e4], [3.0, 800.0, 1e4])
    assert np.all(np.isfinite(val))
    np.testing.assert_allclose(val[[0, 2]], 1.0, rtol=1e-15)
    np.testing.assert_allclose(val[1], np.expm1(3.0) / np.exp(3.0), rtol=1e-12)  # e^-E ~ 0
    dD, dE = g.partials([800.0, 3.0], [3.0, 800.0])
    assert np.all(np.isfinite(dD)) and np.all(np.isfinite(dE))


def test_singular_aware_partials_match_central_differences():
    g = gains.singular_aware()
    rng = np.random.default_rng(4)
    d, e = rng.uniform(0.05, 4, 40), rng.uniform(0.05, 4, 40)
    dD, dE = g.partials(d, e)
    fdD = (g(d + FD_STEP, e) - g(d - FD_STEP, e)) / (2 * FD_STEP)
    fdE = (g(d, e + FD_STEP) - g(d, e - FD_STEP)) / (2 * FD_STEP)
    np.testing.assert_allclose(dD, fdD, rtol=0, atol=FD_ATOL)
    np.testing.assert_allclose(dE, fdE, rtol=0, atol=FD_ATOL)
