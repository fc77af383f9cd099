"""Tests of splines and of a user's Parametric callables on the compiled path of
``VectorField.velocity`` (``vfnav.curves._user_kernels``; their compiled ``evaluate`` and
``jacobian`` are tested with the other curves' in test_polyline_jacobian).

Oracles: the numpy path (``VectorField.evaluate``: scipy's B-splines, the user's callable
run by numpy), scipy's ``BSpline`` for the compiled spline evaluation, and the analytic
derivatives of the knot (5.2) for the compiled finite differences. Randomness is seeded.
"""

from __future__ import annotations

import copy
import warnings

import numpy as np
import pytest

from vfnav import VectorField, curves
from vfnav.curves import _user_kernels

#: The compiled path runs the numpy path's closest-point algorithm and field in the same
#: order of operations; they differ where numba's (the C library's) sin/cos and scipy's or
#: numpy's round differently (an ulp), which moves s* by about an ulp over the curvature:
#: far below 1e-9 of v_r, the issue's bar.
VEL_ATOL = 1e-9

#: The racing scenario's gates (quad-racing.yaml): a 150 m closed quintic.
GATES = [[0.0, 0.0, 2.0], [20.0, -5.0, 3.0], [38.0, 5.0, 4.0], [40.0, 22.0, 5.0],
         [22.0, 30.0, 4.0], [2.0, 26.0, 3.0], [-14.0, 18.0, 3.5], [-14.0, 4.0, 2.5]]


def _queries(curve: curves.Curve, seed: int, m: int = 300) -> np.ndarray:
    """Points in the curve's box, near it and on it."""
    rng = np.random.default_rng(seed)
    pts = curve.sample(256)[1]
    lo, hi = pts.min(axis=0), pts.max(axis=0)
    return np.ascontiguousarray(np.concatenate([
        lo + rng.random((m, curve.dim)) * (hi - lo),
        pts[::3] + 0.02 * (hi - lo).max() * rng.normal(size=pts[::3].shape),
        pts[::7]]))


def _check_against_numpy(field: VectorField, pts: np.ndarray) -> None:
    want = field.evaluate(pts).velocity
    got = field.velocity(pts)
    assert field.backend == "compiled"
    np.testing.assert_allclose(got, want, rtol=0, atol=VEL_ATOL * field.speed)
    one = np.array([field.velocity(p) for p in pts[::5]])
    np.testing.assert_allclose(one, want[::5], rtol=0, atol=VEL_ATOL * field.speed)


# ------------------------------------------------------------------ splines

@pytest.mark.parametrize("degree", [4, 5])
def test_spline_packed_evaluation_is_scipys(degree: int) -> None:
    """The compiled Cox-de Boor evaluation of the spline and its three derivatives against
    scipy's BSpline at random parameters and at the knots (the span ends)."""
    sp = curves.Spline.through(GATES, closed=True, degree=degree)
    code, prm = sp._compiled_formula()
    s0, s1 = sp.interval
    s = np.concatenate([np.random.default_rng(3).uniform(s0, s1, 200), sp.breakpoints,
                        [s0, np.nextafter(s1, s0)]])
    got = _user_kernels.packed_derivatives(code, s, prm, 3)
    for k, want in enumerate(sp.derivatives(s, order=3)):
        # Both sum the same k + 1 polynomial pieces' terms in their own order: rounding of
        # values of size max|r^(k)|.
        scale = np.max(np.abs(want))
        np.testing.assert_allclose(got[k], want, rtol=0, atol=1e-12 * scale)


@pytest.mark.parametrize("dim", [2, 3])
def test_closed_spline_velocity_is_compiled_and_matches_numpy(dim: int) -> None:
    sp = curves.Spline.through(np.array(GATES)[:, :dim], closed=True)
    field = VectorField(sp, speed=7.0)
    _check_against_numpy(field, _queries(sp, 10 + dim))


def test_reversed_spline_field_matches_numpy() -> None:
    sp = curves.Spline.through(GATES, closed=True, degree=4)
    _check_against_numpy(VectorField(sp, speed=2.0, reverse=True), _queries(sp, 5, 100))


# ------------------------------------------------------------------ a user's callable

def _knot_tuple(s: np.ndarray) -> np.ndarray:
    """The knot (5.2) in plain numpy that numba compiles (np.stack of a tuple)."""
    return np.stack((np.sin(s) + 2 * np.sin(2 * s), np.cos(s) - 2 * np.cos(2 * s),
                     -np.sin(3 * s)), axis=-1)


def _knot_derivatives(s: np.ndarray) -> list[np.ndarray]:
    """The knot's derivatives by hand."""
    return [_knot_tuple(s), _knot_dr(s),
            np.stack((-np.sin(s) - 8 * np.sin(2 * s), -np.cos(s) + 8 * np.cos(2 * s),
                      9 * np.sin(3 * s)), axis=-1)]


@pytest.fixture(scope="module")
def knot_field() -> VectorField:
    """One compiled Parametric knot for the module (numba compiles each curve's callable)."""
    curve = curves.Parametric(_knot_tuple, (0.0, 2 * np.pi), closed=True)
    field = VectorField(curve, speed=1.5)
    with warnings.catch_warnings():
        warnings.simplefilter("error", curves.NotCompiledWarning)
        field.velocity(np.zeros(3) + 0.5)
    return field


def test_compiled_callable_matches_numpy_path(knot_field: VectorField) -> None:
    _check_against_numpy(knot_field, _queries(knot_field.curve, 21))


def test_compiled_callable_differences_are_the_numpy_paths(knot_field: VectorField) -> None:
    """The compiled callback's r, r', r'' against the numpy path's finite differences (the
    same maths: to rounding) and against the analytic derivatives (the differences' own
    accuracy, 1e-13 and 5e-12 of the scale by the Parametric stencils' design, so 1e-10)."""
    curve = knot_field.curve
    code, prm = curve._compiled_formula()
    s = np.random.default_rng(4).uniform(0, 2 * np.pi, 100)
    got = _user_kernels.packed_derivatives(code, s, prm, 2)
    numpy_path = curve.derivatives(s, 0.0, 2)
    exact = _knot_derivatives(s)
    for k in range(3):
        scale = np.max(np.abs(exact[k]))
        # An ulp of r amplified by sum|w| / h^k of the stencil: 1e-13 of the scale for k <= 2.
        np.testing.assert_allclose(got[k], numpy_path[k], rtol=0, atol=1e-12 * scale)
        np.testing.assert_allclose(got[k], exact[k], rtol=0, atol=1e-10 * scale)


def test_compiled_callable_survives_a_copy(knot_field: VectorField) -> None:
    """A copy's kernel holds its own callback's address (made again), not the original's."""
    clone = copy.deepcopy(knot_field)
    pts = _queries(knot_field.curve, 8, 40)
    np.testing.assert_array_equal(clone.velocity(pts), knot_field.velocity(pts))
    assert clone.curve._callback is not knot_field.curve._callback


def _knot_dr(s: np.ndarray) -> np.ndarray:
    return np.stack((np.cos(s) + 4 * np.cos(2 * s), -np.sin(s) + 4 * np.sin(2 * s),
                     -3 * np.cos(3 * s)), axis=-1)


def test_given_derivative_is_compiled_too() -> None:
    curve = curves.Parametric(_knot_tuple, (0.0, 2 * np.pi), closed=True, dr=_knot_dr)
    field = VectorField(curve, speed=1.0)
    with warnings.catch_warnings():
        warnings.simplefilter("error", curves.NotCompiledWarning)
        _check_against_numpy(field, _queries(curve, 30, 60))


def _np_c_knot(s: np.ndarray) -> np.ndarray:
    return np.c_[np.sin(s) + 2 * np.sin(2 * s), np.cos(s) - 2 * np.cos(2 * s), -np.sin(3 * s)]


CALLS: list[int] = []


def _knot_with_side_effect(s: np.ndarray) -> np.ndarray:
    CALLS.append(len(s))   # a side effect on a Python object: numba cannot compile it
    return _knot_tuple(s)


@pytest.mark.parametrize("fn", [_np_c_knot, _knot_with_side_effect],
                         ids=["np.c_", "side effect"])
def test_uncompilable_callable_warns_once_and_takes_numpy_path(fn) -> None:
    curve = curves.Parametric(fn, (0.0, 2 * np.pi), closed=True)
    field = VectorField(curve, speed=1.0)
    pts = _queries(curve, 2, 30)
    with pytest.warns(curves.NotCompiledWarning) as record:
        got = field.velocity(pts)
        one = field.velocity(pts[0])
        field.velocity(pts[:3])
        VectorField(curve, speed=2.0).velocity(pts[1])   # the same curve in another field
    assert len(record) == 1
    message = str(record[0].message)
    assert fn.__name__ in message and "`r`" in message
    assert record[0].filename == __file__   # it points at the velocity call
    assert field.backend == "numpy"
    np.testing.assert_array_equal(got, field.evaluate(pts).velocity)
    np.testing.assert_array_equal(one, got[0])
    if fn is _knot_with_side_effect:
        assert CALLS   # the numpy path ran the Python callable, side effect included


@pytest.mark.parametrize("first", ["evaluate", "jacobian"])
def test_uncompilable_callable_as_first_query_of_a_record_or_jacobian(first: str) -> None:
    """The record and Jacobian kernels, not only velocity's, meet a callable numba cannot
    compile: the first query warns once and every query then takes the numpy path."""
    curve = curves.Parametric(_np_c_knot, (0.0, 2 * np.pi), closed=True)
    field = VectorField(curve, speed=1.0)
    x = _queries(curve, 4, 1)[0]
    with pytest.warns(curves.NotCompiledWarning) as record:
        getattr(field, first)(x)
        rec, J = field.evaluate(x), field.jacobian(x)
        v = field.velocity(x)
    assert len(record) == 1
    assert field.backend == "numpy"
    np.testing.assert_array_equal(v, rec.velocity)
    assert J.shape == (3, 3) and np.all(np.isfinite(J))


def test_time_varying_callable_is_not_compiled() -> None:
    """No compiled kernel serves a time-varying curve: nothing is compiled, nothing warned."""
    curve = curves.Parametric(lambda s, t: np.stack((np.cos(s), np.sin(s) + 0.1 * t), axis=-1),
                              (0.0, 2 * np.pi), closed=True)
    field = VectorField(curve, speed=1.0)
    with warnings.catch_warnings():
        warnings.simplefilter("error", curves.NotCompiledWarning)
        field.velocity(np.array([0.5, 0.2]), t=1.0)
    assert field.backend == "numpy"
    assert curve._compiled_formula() is None
