"""Tests of formula curves (``curves.Expression``) on the compiled path of ``VectorField.velocity``.

Oracles: the numpy path (``VectorField.evaluate``, whose closest point is ``Curve.closest``
on the numpy evaluation of the same trees), brute force for the closest point (dense
sampling of the formula with numpy, then bisection on the derivative of the squared
distance), and the named knot (5.2), the same curve from the library's own formulas.
Randomness is seeded.
"""

from __future__ import annotations

import numpy as np
import pytest

from vfnav import VectorField, curves, gains
from vfnav.curves import _kernels
from vfnav.field import _fast

#: The compiled path runs the numpy path's algorithm in the same order of operations, on the
#: same trees; they differ where the C library's sin/cos/atan and numpy's round differently
#: (an ulp), which moves s* by about an ulp over the curvature: far below 1e-9 of v_r.
VEL_ATOL = 1e-9
#: Closest point against brute force: both converge to the minimizer to about an ulp of s;
#: the distances agree to rounding, 1e-9 is the issue's bar.
CLOSEST_ATOL = 1e-9

SPEED = 2.0

KNOT = ["sin(s) + 2*sin(2*s)", "cos(s) - 2*cos(2*s)", "-sin(3*s)"]


def _knot() -> curves.Expression:
    return curves.Expression(KNOT, interval=(0, "2*pi"), closed=True)


def _ellipse() -> curves.Expression:
    return curves.Expression(["a*cos(s)", "b*sin(s)"], interval=(0, "2*pi"), closed=True,
                             params={"a": 2.0, "b": 1.2})


def _wobbly() -> curves.Expression:
    # A random-ish formula: every kind of operation the tape has that is smooth here.
    return curves.Expression(
        ["(2 + 0.3*cos(3*s))*cos(s) + 0.1*tanh(sin(2*s))",
         "(2 + 0.3*cos(3*s))*sin(s) - exp(0.2*cos(s))/3",
         "0.5*sin(2*s)^2 + sqrt(1.5 + sin(s)) - log(2 + cos(5*s))/4 + atan2(sin(s), 3)"],
        interval=(0, "2*pi"), closed=True)


CURVES = [("knot", _knot), ("ellipse", _ellipse), ("wobbly", _wobbly)]


def _queries(curve: curves.Expression, seed: int) -> np.ndarray:
    rng = np.random.default_rng(seed)
    pts = curve.sample(512)[1]
    lo, hi = pts.min(axis=0), pts.max(axis=0)
    return np.ascontiguousarray(np.concatenate([
        lo + rng.random((300, curve.dim)) * (hi - lo),     # in the box (inside the loops)
        pts[::4] + 0.05 * rng.normal(size=pts[::4].shape),  # near the curve
        pts[::9],                                          # on it
        lo + (rng.random((40, curve.dim)) * 5 - 2) * (hi - lo)]))  # far outside


def _brute_closest(curve: curves.Expression, q: np.ndarray, n: int = 20000) -> np.ndarray:
    """Distances from dense samples refined by bisection on d/ds |q - r(s)|^2 / 2."""
    s0, s1 = curve.interval
    s = np.linspace(s0, s1, n, endpoint=False)
    r = curve.derivatives(s, 0.0, 0)[0]
    out = np.empty(len(q))
    h = (s1 - s0) / n
    for i, x in enumerate(q):
        k = int(np.argmin(np.sum((r - x) ** 2, axis=1)))
        a, b = s[k] - h, s[k] + h
        for _ in range(80):  # bracket h / 2^80: below an ulp of s
            m = 0.5 * (a + b)
            r0, r1 = curve.derivatives(np.array([m]), 0.0, 1)
            if float(np.dot(r0[0] - x, r1[0])) > 0.0:
                b = m
            else:
                a = m
        out[i] = float(np.linalg.norm(curve.derivatives(np.array([0.5 * (a + b)]), 0.0, 0)[0][0]
                                      - x))
    return out


@pytest.mark.parametrize("name,make", CURVES, ids=[c[0] for c in CURVES])
@pytest.mark.parametrize("gain,reverse", [(gains.atan(1.0), False), (gains.rational(0.5), True)],
                         ids=["atan", "rational-rev"])
def test_compiled_velocity_of_a_formula_curve_is_the_numpy_field(name, make, gain, reverse):
    curve = make()
    field = VectorField(curve, speed=SPEED, gain=gain, reverse=reverse)
    assert field.backend == "compiled"
    assert isinstance(field._fast, _fast.NamedKernel)
    q = _queries(curve, len(name))
    want = field.evaluate(q).velocity
    assert len(q) >= _fast._PARALLEL_MIN_QUERIES
    np.testing.assert_allclose(field.velocity(q), want, rtol=0.0, atol=VEL_ATOL)  # parallel
    np.testing.assert_allclose(field.velocity(q[:40]), want[:40], rtol=0.0, atol=VEL_ATOL)
    ones = np.array([field.velocity(x) for x in q[::11]])
    np.testing.assert_allclose(ones, want[::11], rtol=0.0, atol=VEL_ATOL)


def test_the_formula_knot_is_the_named_knot():
    # The same curve (5.2) from a tape and from the library's formulas: the same closest
    # parameter and field, to the rounding of the two evaluations (a few ulps).
    field = VectorField(_knot(), speed=SPEED)
    named = VectorField(curves.named("knot"), speed=SPEED)
    q = _queries(_knot(), 7)
    np.testing.assert_allclose(field.velocity(q), named.velocity(q), rtol=0.0, atol=VEL_ATOL)


@pytest.mark.parametrize("name,make", CURVES, ids=[c[0] for c in CURVES])
def test_compiled_closest_point_against_brute_force(name, make):
    # closest_global on the packed tape, the kernel of the compiled field, for one point at a
    # time, against dense sampling and bisection (another algorithm, numpy evaluation).
    # Without the tape's views the kernel knows the named formulas only (NaN for a tape).
    curve = make()
    setup = _kernels.search_setup(curve)
    assert setup.code == _kernels.FORMULA_TAPE
    index = setup.index
    q = _queries(curve, 3 + len(name))[::7]
    f = setup.floats()
    tape = _kernels.tape_views(setup.code, setup.values)
    got = np.empty(len(q))
    for i, x in enumerate(q):
        s, _ = _kernels.closest_global(
            x, setup.code, setup.values, f[0], f[1], f[2], setup.s_grid, index.seg_data,
            index.node_box, index.node_right, index.node_segments, index.node_capsule,
            index.depth, index.grid_f, index.grid_i, (0,) * curve.dim, f[3], f[4], f[5], f[6],
            setup.n_candidates, tape)
        got[i] = np.linalg.norm(curve.point(s) - x)
    np.testing.assert_allclose(got, _brute_closest(curve, q), rtol=0.0, atol=CLOSEST_ATOL)


@pytest.mark.parametrize("name,make", CURVES, ids=[c[0] for c in CURVES])
def test_compiled_derivatives_are_the_numpy_ones(name, make):
    # The tape run by the compiled interpreter (curve_derivatives on the packed tape) against
    # the numpy evaluation of the same trees: an ulp or two of the largest value.
    curve = make()
    code, prm = _kernels.compiled_formula(curve)
    s = np.linspace(*curve.interval, 37)
    want = np.stack(curve.derivatives(s, 0.0, 3), axis=1)
    out = np.empty((4, curve.dim))
    for i, si in enumerate(s):
        _kernels.curve_derivatives(code, si, prm, 3, out)
        np.testing.assert_allclose(out, want[i], rtol=0.0, atol=1e-12 * np.abs(want).max())


def test_named_kernels_without_the_tape_refuse_a_tape():
    # The named curves' kernels (the quadcopter's too) are compiled without the interpreter:
    # a tape's code gives NaN there, never another curve's formula; covers() without
    # tape=True, their predicate, leaves formula curves out.
    curve = _knot()
    code, prm = _kernels.compiled_formula(curve)
    out = np.zeros((3, 3))
    _kernels._derivatives(code, 0.5, prm, None, 2, out)
    assert np.isnan(out).all()
    assert not _kernels.covers(curve) and _kernels.covers(curve, tape=True)
    assert _kernels.covers(curves.named("knot"))


def test_formula_curves_the_kernel_does_not_cover_use_numpy():
    # Open and time-varying formula curves keep the numpy path, and say so.
    open_curve = curves.Expression(["cos(s)", "sin(s)"], interval=(0, 3), closed=False)
    moving = curves.Expression(["cos(s) + t", "sin(s)"], interval=(0, "2*pi"), closed=True)
    custom = gains.custom(lambda D: np.tanh(D), name="tanh")
    assert VectorField(open_curve, speed=1.0).backend == "numpy"
    assert VectorField(moving, speed=1.0).backend == "numpy"
    assert VectorField(_ellipse(), speed=1.0, gain=custom).backend == "numpy"
    assert VectorField(curves.named("knot"), speed=1.0).backend == "compiled"
