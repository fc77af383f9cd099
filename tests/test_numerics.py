"""Numerics of issue 16: huge points, singular points, the local search's recovery and
polylines far from the origin with tiny segments.

Oracles: a brute-force point-to-segment distance in extended precision (``np.longdouble``)
over every segment, finite differences of the velocity, the closed-form field far from a
curve, and the global query for the local search.
"""

from __future__ import annotations

import os
import subprocess
import sys
import warnings
from pathlib import Path

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from vfnav import VectorField, curves
from vfnav._validation import MAX_COORDINATE

EPS = np.finfo(np.float64).eps


def _brute_distance(vertices: np.ndarray, closed: bool, q: np.ndarray) -> float:
    """Distance from ``q`` to the polyline over every segment, in extended precision."""
    V = vertices.astype(np.longdouble)
    A = V if closed else V[:-1]
    B = np.roll(V, -1, axis=0) if closed else V[1:]
    x = q.astype(np.longdouble)
    d = B - A
    L2 = np.sum(d * d, axis=-1)
    u = np.clip(np.sum((x - A) * d, axis=-1) / L2, 0, 1)
    r = (x - A) - u[:, None] * d                 # (x - A: exact, not A + u d: rounded at |A|)
    return float(np.sqrt(np.min(np.sum(r * r, axis=-1))))


# ------------------------------------------------------------------ huge finite points
def _huge_cases():
    rng = np.random.default_rng(0)
    return [("circle", curves.named("circle", radius=1.0)), ("knot", curves.named("knot")),
            ("polyline-5d", curves.Polyline.from_points(rng.normal(size=(10, 5)), closed=True))]


@pytest.mark.parametrize("label,curve", _huge_cases(), ids=[c[0] for c in _huge_cases()])
@pytest.mark.parametrize("x", [1e154, 1e200, 1e300])
def test_points_whose_squares_overflow_are_refused_naming_p_not_a_silent_zero(label, curve, x):
    f = VectorField(curve, speed=1.0)
    p = np.full(curve.dim, x)
    calls = [lambda: f.velocity(p), lambda: f.velocity(p.tolist()),
             lambda: f.velocity(np.stack([p, p])), lambda: f.evaluate(p),
             lambda: f.jacobian(p), lambda: f.derivatives(p), lambda: curve.closest(p),
             lambda: f.evaluate_local(p, 0.0)]
    with warnings.catch_warnings():
        warnings.simplefilter("error")          # no numpy overflow warning on the way
        for call in calls:
            with pytest.raises(ValueError, match=r"Expected `p` to have coordinates of "
                                                 r"magnitude at most 1e\+150"):
                call()


@pytest.mark.parametrize("label,curve", _huge_cases(), ids=[c[0] for c in _huge_cases()])
def test_points_at_the_coordinate_limit_get_the_far_field_without_warnings(label, curve):
    # Far from the curve the field points straight at it: Phi = -v_r D/|D| up to H(D) ~ 1/D
    # (atan gain), so the direction of -p to rounding of O(1) quantities (1e-12).
    f = VectorField(curve, speed=2.0)
    p = np.full(curve.dim, MAX_COORDINATE)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        for v in (f.velocity(p), f.evaluate(p).velocity, f.velocity(np.stack([p, -p]))[0]):
            np.testing.assert_allclose(v, -2.0 * p / np.linalg.norm(p), rtol=0, atol=1e-12)
        assert np.all(np.isfinite(f.jacobian(p)))


def test_polyline_with_vertices_beyond_the_coordinate_limit_is_refused():
    with pytest.raises(ValueError, match="Expected `points` to have coordinates of magnitude"):
        curves.Polyline.from_points([[0.0, 0.0], [1e200, 0.0], [0.0, 1e200]], closed=True)


DIVERGING = """\
name: diverging-double-integrator
title: A gain far beyond the step's stability
description: k_v dt = 1e200, so the state grows by that factor each step
curve: {type: named, name: circle, params: {radius: 1.0}}
robot: {type: double_integrator, dim: 2}
field: {speed: 1.0}
controller: {type: acceleration, k_v: 1.0e+200}
initial: {position: [2.0, 0.0]}
time: {duration: 5.0, control_rate: 1, substeps: 1}
"""


def test_diverging_run_prints_no_numpy_warnings(tmp_path: Path):
    spec = tmp_path / "diverging.yaml"
    spec.write_text(DIVERGING)
    src = str(Path(__file__).resolve().parents[1] / "src")
    out = subprocess.run(
        [sys.executable, "-W", "default", "-c",
         "import sys; from vfnav.cli import main; sys.exit(main())", "run", str(spec),
         "--out", str(tmp_path / "out"), "--force"],
        capture_output=True, text=True, timeout=600,
        env=dict(os.environ, PYTHONPATH=src))
    text = out.stdout + out.stderr
    assert "diverged" in text, text[-2000:]
    assert "Warning" not in text, text[-2000:]
    assert "internal error" not in text, text[-2000:]


# ------------------------------------------------------------------ singular points
def test_jacobian_at_the_circle_centre_is_zero_and_the_record_flags_it():
    f = VectorField(curves.named("circle", radius=1.0), speed=1.0)
    rec, J, dt = f.derivatives([0.0, 0.0])
    assert not bool(rec.unique)
    np.testing.assert_array_equal(J, 0.0)        # was ~8e15 (1 / rounding of Omega)
    np.testing.assert_array_equal(f.jacobian([0.0, 0.0]), 0.0)


def test_jacobian_at_the_ellipse_centre_of_curvature_is_zero_not_nan():
    # (a - b^2/a, 0) is the centre of curvature of the vertex (a, 0): Omega = 0 there.
    f = VectorField(curves.named("ellipse"), speed=1.0)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        J = f.jacobian([2.0 - 1.2**2 / 2.0, 0.0])
    np.testing.assert_array_equal(J, 0.0)


@pytest.mark.parametrize("p", [[1e-3, 0.0], [0.3, -0.2], [2.0, 0.5]])
def test_jacobian_off_the_singular_points_still_matches_finite_differences(p):
    # Central differences, h = 1e-7: rounding ~ eps |Phi| / h ~ 2e-9 and truncation
    # h^2 |d3 Phi|, at most 1e-14 * 1e9 = 1e-5 against |J| ~ 1e3 at 1e-3 from the centre
    # (1e-8 relative): both far below the rtol of 1e-5 (atol 1e-6 of max |J|).
    f = VectorField(curves.named("circle", radius=1.0), speed=1.0)
    p = np.array(p)
    J = f.jacobian(p)
    h = 1e-7 * max(1.0, np.linalg.norm(p))
    fd = np.stack([(f.velocity(p + h * e) - f.velocity(p - h * e)) / (2 * h)
                   for e in np.eye(2)], axis=-1)
    np.testing.assert_allclose(J, fd, rtol=1e-5, atol=1e-6 * np.abs(J).max())
    assert np.abs(J).max() > 0


# ------------------------------------------------------------------ the local search
def test_local_search_recovers_the_global_point_after_a_jump_across_the_ellipse():
    e = curves.named("ellipse")                  # a = 2, b = 1.2
    f = VectorField(e, speed=1.0)
    s_before = float(f.evaluate([2.1, 0.0]).s)   # beside the vertex (2, 0)
    p = np.array([-2.2, 0.0])                    # jumped across: 0.2 from (-2, 0)
    plain = f.evaluate_local(p, s_before, fallback=False)
    assert float(plain.distance) > 4.0           # the thesis' search stays on its branch
    rec = f.evaluate_local(p, s_before)
    # The exact distance, 0.2, to rounding of O(1) values (1e-12); the same record as the
    # global query's.
    np.testing.assert_allclose(rec.distance, 0.2, rtol=1e-12)
    np.testing.assert_allclose(rec.velocity, f.evaluate(p).velocity, atol=1e-12)
    assert int(rec.choice) == 2


def test_local_search_with_a_stale_parameter_from_another_curve_gives_the_right_point():
    # An s from a long polyline (arc length 30) on a circle of period 2 pi: wrapped to a point
    # on the far side of the circle from p.
    f = VectorField(curves.named("circle", radius=3.0), speed=1.0)
    p = np.array([3.5, 0.0])
    rec = f.evaluate_local(p, 30.0 - 3 * np.pi)
    # The exact closest point (3, 0), to rounding of O(1) values.
    np.testing.assert_allclose(rec.point, [3.0, 0.0], atol=1e-12)
    np.testing.assert_allclose(rec.distance, 0.5, rtol=1e-12)


def test_local_search_at_its_window_edge_follows_the_branch():
    # The robot is on the ellipse at s = 1, the parameter given lags by 0.5 (more than the
    # default window, 2 pi / 20): the window is moved onto the branch, not left at its edge.
    e = curves.named("ellipse")
    f = VectorField(e, speed=1.0)
    p = e.point(np.array(1.0)) * 1.02
    plain = f.evaluate_local(p, 0.5, fallback=False)
    rec = f.evaluate_local(p, 0.5)
    g = f.evaluate(p)
    assert float(plain.distance) > float(g.distance) + 1e-3   # (the plain search stops short)
    # The branch's own minimizer is the global one here: equal to rounding.
    np.testing.assert_allclose(rec.distance, g.distance, rtol=1e-12)
    assert int(rec.choice) == 0                  # the branch followed, not the fallback


def test_local_search_keeps_its_branch_at_the_lemniscate_crossing():
    c = curves.named("lemniscate", a=4.0, b=1.5)
    f = VectorField(c, speed=1.0)
    s = c.parameter_grid(4096)
    pts = c.point(s)
    at_origin = np.nonzero(np.linalg.norm(pts, axis=-1) < 1e-9)[0]
    assert len(at_origin) == 2                   # the two branches through the crossing
    s_a, s_b = s[at_origin]
    # On branch B, 0.05 past the crossing: B is at distance 0, branch A (crossing B at 86.6
    # degrees) at about 0.05 sin(86.6 deg) = 0.0499, up to the curvature of both over 0.05.
    ds = 0.05 / np.linalg.norm(c.evaluate(np.array([s_b]), 0.0, 1)[1][0])
    p = c.point(np.array(s_b + ds))
    rec = f.evaluate_local(p, s_a)
    assert float(f.evaluate(p).distance) < 1e-9
    assert 0.045 < float(rec.distance) < 0.051   # still branch A
    # ... with its foot within about 0.05 of the crossing along A (|r'| ~ 1 there: 0.1 in s).
    assert abs(float(rec.s) - s_a) < 0.1 and int(rec.choice) == 0


# ------------------------------------------------------------------ far-from-origin polylines
def _closest_tolerance(extent: float, D: float) -> float:
    """1e-9 of the extent (the brief) plus the rounding of a distance of size D (a few ulps:
    the query's difference from the curve is a float of that size)."""
    return 1e-9 * extent + 8 * EPS * D


def test_polyline_far_from_the_origin_with_tiny_segments_gives_exact_closest_points():
    # The case that was off by 6e-3 of the extent: offset 8e4, segments of 1.6e-10.
    rng = np.random.default_rng(7)
    V = 7.9e4 * np.array([0.6, -0.8]) + np.cumsum(rng.normal(size=(9, 2)) * 1.6e-10, axis=0)
    c = curves.Polyline.from_points(V, closed=True)
    f = VectorField(c, speed=1.0)
    for k in range(20):
        q = V[k % 9] + rng.normal(size=2) * 1.6e-10 * (0.1, 1.0, 10.0)[k % 3]
        rec = f.evaluate(q)
        ref = _brute_distance(c.vertices, True, q)
        assert abs(float(rec.distance) - ref) <= _closest_tolerance(c.extent, ref)
        # unit tangent and |Phi| = v_r to 1e-12 (the brief; rounding is ~1e-16)
        assert abs(np.linalg.norm(rec.tangent) - 1.0) <= 1e-12
        assert abs(np.linalg.norm(f.velocity(q)) - 1.0) <= 1e-12


@st.composite
def _far_polylines(draw):
    """Points in R^n (n = 2..6) about an offset of 1e2..1e6, steps of 1e-10..1e-3 (several
    scales in one curve), some repeated."""
    n = draw(st.integers(2, 6))
    N = draw(st.integers(3, 12))
    seed = draw(st.integers(0, 2**32 - 1))
    rng = np.random.default_rng(seed)
    offset = 10.0 ** draw(st.floats(2, 6)) * rng.normal(size=n)
    scales = 10.0 ** rng.uniform(-10, -3, size=(N, 1)) if draw(st.booleans()) else \
        np.full((N, 1), 10.0 ** draw(st.floats(-10, -3)))
    steps = rng.normal(size=(N, n)) * scales
    steps[rng.random(N) < 0.2] = 0.0             # repeated points
    return offset + np.cumsum(steps, axis=0), draw(st.booleans()), seed


@settings(max_examples=100, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(case=_far_polylines())
def test_property_far_and_degenerate_polylines_closest_norm_and_batch(case):
    V, closed, seed = case
    try:
        c = curves.Polyline.from_points(V, closed=closed)
    except ValueError as exc:                    # only the library's own clear errors
        assert str(exc).startswith("Expected `points` to"), str(exc)
        return
    rng = np.random.default_rng(seed + 1)
    n = c.dim
    size = float(np.linalg.norm(np.ptp(c.vertices, axis=0)))
    base = c.vertices[rng.integers(0, len(c.vertices), size=6)]
    q = base + rng.normal(size=(6, n)) * size * rng.choice([1e-3, 0.3, 3.0], size=(6, 1))
    f = VectorField(c, speed=1.5)
    rec = f.evaluate(q)
    for i in range(len(q)):
        ref = _brute_distance(c.vertices, closed, q[i])
        assert abs(float(rec.distance[i]) - ref) <= _closest_tolerance(c.extent, ref)
    # Unit tangents and |Phi| = v_r to 1e-12 (the brief; rounding of O(1) values is ~1e-16).
    np.testing.assert_allclose(np.linalg.norm(rec.tangent, axis=-1), 1.0, rtol=0, atol=1e-12)
    speed = np.linalg.norm(rec.velocity, axis=-1)
    if closed:
        np.testing.assert_allclose(speed, 1.5, rtol=1e-12)
    else:
        # The stop ramp slows the field near the final end only (remaining arc length below
        # stop_distance); elsewhere |Phi| = v_r, and nowhere above it.
        assert np.all(speed <= 1.5 * (1 + 1e-12))
        away = c.length() - np.asarray(rec.s) > f.stop_distance * (1 + 1e-9)
        np.testing.assert_allclose(speed[away], 1.5, rtol=1e-12)
    # Batch, single calls and the numpy record agree to rounding of O(v_r) values (1e-12 of
    # v_r = 1.5): the compiled path and numpy compute the same formulas.
    batch = f.velocity(q)
    single = np.stack([f.velocity(x) for x in q])
    np.testing.assert_allclose(batch, single, rtol=0, atol=1.5e-12)
    np.testing.assert_allclose(batch, rec.velocity, rtol=0, atol=1.5e-12)
