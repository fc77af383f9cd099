"""Open curves: the norm of the field (with the stop ramp, reversed, doubling back) and the end.

Oracle of the norm: with the stop ramp of :class:`vfnav.VectorField`, ``||Phi|| =
v_r sqrt(G^2 + (w H)^2)``, ``w = x (2 - x)``, ``x`` the remaining arc length over
``stop_distance`` clipped to [0, 1] (0 at the final end), computed here from the record's
``s`` (a polyline's parameter is its arc length) and ``G``, independently of the field's
ramp code.
"""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from vfnav import VectorField, curves

#: Relative tolerance of the norm: a few roundings of O(1) quantities (the brief's 1e-12).
NORM_RTOL = 1e-12


def _ramp_norm(field: VectorField, rec) -> np.ndarray:
    """``v_r sqrt(G^2 + (w H)^2)`` from the record's ``s`` and ``G`` (polylines only)."""
    L = field.curve.length()
    s = np.asarray(rec.s)
    rem = s if field.reverse else L - s
    x = np.clip(rem / field.stop_distance, 0.0, 1.0)
    x = np.where(np.abs(rem) <= 1e-12 * L, 0.0, x)   # at the final end (the field's _END_RTOL)
    w = x * (2.0 - x)
    G = np.asarray(rec.G)
    H = np.sqrt(np.maximum(1.0 - G * G, 0.0))
    return field.speed * np.sqrt(G * G + (w * H) ** 2)


def _hairpin() -> curves.Polyline:
    """The issue's curve: it doubles back at (10, 0), 0.5 before its final end (reversed)."""
    return curves.Polyline.from_points([[9.5, 0], [10, 0], [0, 0]], closed=False)


# ------------------------------------------------------------------ regressions of the norm
@pytest.mark.parametrize("p", [[12.0, 0.0], [12.0, 0.1], [11.0, 0.5], [10.2, 0.01]])
def test_reversed_hairpin_in_ramp_keeps_ramp_norm(p):
    # The reported points: norms 38.06, 4.95, 0.652 and 0.714 (up to 38 v_r) before the fix.
    f = VectorField(_hairpin(), speed=1.0, reverse=True)
    rec = f.evaluate(p)
    want = _ramp_norm(f, rec)
    assert want <= 1.0
    np.testing.assert_allclose(np.linalg.norm(rec.velocity), want, rtol=NORM_RTOL)
    # velocity() (the compiled path for polylines) gives the same (it defers here).
    np.testing.assert_allclose(f.velocity(p), rec.velocity, rtol=0, atol=1e-15)  # same code


@pytest.mark.parametrize("reverse", [True, False])
def test_hairpin_tangent_is_orthogonal_to_distance(reverse):
    # (3.13): the tangent of the rounded corner is orthogonal to D; at a doubling-back vertex
    # the mean of the two directions vanishes and the half circle gives it. 1e-15: rounding.
    f = VectorField(_hairpin(), speed=1.0, reverse=reverse)
    pts = np.array([[12.0, 0.0], [12.0, 0.1], [11.0, 0.5], [11.0, -0.3], [10.0, 3.0]])
    rec = f.evaluate(pts)
    assert np.allclose(rec.point, [10.0, 0.0], rtol=0, atol=1e-15)
    dot = np.sum(rec.tangent * rec.vector, axis=-1) / rec.distance
    np.testing.assert_allclose(dot, 0.0, atol=1e-15)
    np.testing.assert_allclose(np.linalg.norm(rec.tangent, axis=-1), 1.0, rtol=1e-15)


def test_reversed_hairpin_has_no_spurious_equilibrium():
    # With the plain formula (no ramp) the tangent used to be the segment's, along D beyond
    # the tip: reversed, Phi pushed the robot away from the tip up to where G = H and stopped
    # there. Now the field points towards the curve (Phi . grad D = -v_r G < 0) with norm v_r.
    f = VectorField(_hairpin(), speed=1.0, reverse=True, stop_distance=0.0)
    for x in np.linspace(10.1, 14.0, 40):
        rec = f.evaluate([x, 0.0])
        v = rec.velocity
        np.testing.assert_allclose(np.linalg.norm(v), 1.0, rtol=NORM_RTOL)
        assert v @ (rec.vector / rec.distance) == pytest.approx(-rec.G, rel=1e-12)  # rounding


def test_reversed_hairpin_4d_keeps_ramp_norm():
    # The same curve embedded in 4-D (the issue: 4-D curves agreed with the 2-D numbers).
    pts = np.zeros((3, 4))
    pts[:, 0] = [9.5, 10.0, 0.0]
    f = VectorField(curves.Polyline.from_points(pts, closed=False), speed=1.0, reverse=True)
    q = np.array([[12.0, 0, 0, 0], [12.0, 0.1, 0.0, 0.2], [11.0, 0.0, 0.0, 0.5]])
    rec = f.evaluate(q)
    np.testing.assert_allclose(np.linalg.norm(rec.velocity, axis=-1), _ramp_norm(f, rec),
                               rtol=NORM_RTOL)


def test_closed_hairpin_keeps_norm():
    # A closed polyline that doubles back at both ends (a segment traversed both ways).
    c = curves.Polyline.from_points([[0.0, 0.0], [4.0, 0.0], [8.0, 0.0]], closed=True)
    for reverse in (False, True):
        f = VectorField(c, speed=2.0, reverse=reverse)
        q = np.array([[9.0, 0.0], [10.0, 0.3], [-1.0, 0.0], [-2.0, -1.0]])
        np.testing.assert_allclose(np.linalg.norm(f.velocity(q), axis=-1), 2.0,
                                   rtol=NORM_RTOL)


def test_short_curve_ramp_reaches_first_end():
    # stop_distance longer than the curve: the ramp covers the whole curve, first end
    # included (x = L / stop_distance there), before it too (where T* is not orthogonal to D).
    c = curves.Polyline.from_points([[0.0, 0.0], [1.0, 0.0]], closed=False)
    for reverse in (False, True):
        f = VectorField(c, speed=1.0, reverse=reverse, stop_distance=4.0)
        start = [1.0, 0.0] if reverse else [0.0, 0.0]
        q = np.array(start) + np.array([[-0.5, 0.2], [0.5, 0.3], [0.0, 1.0], [-2.0, -1.0],
                                        [2.0, 0.0]]) * (-1.0 if reverse else 1.0)
        rec = f.evaluate(q)
        want = _ramp_norm(f, rec)
        np.testing.assert_allclose(np.linalg.norm(rec.velocity, axis=-1), want,
                                   rtol=NORM_RTOL)
        np.testing.assert_allclose(f.velocity(q), rec.velocity, rtol=0, atol=1e-15)  # same code


# ------------------------------------------------------------------ property
@st.composite
def _open_polylines(draw):
    """Open polylines in 2-4 dimensions, some doubling back exactly at a vertex."""
    n = draw(st.integers(2, 4))
    k = draw(st.integers(2, 6))
    coord = st.floats(-5.0, 5.0, allow_nan=False, allow_infinity=False)
    pts = [np.array([draw(coord) for _ in range(n)]) for _ in range(k)]
    if draw(st.booleans()):
        # Double back at vertex i: the next point on the line of the incoming segment.
        i = draw(st.integers(1, k - 1))
        back = draw(st.floats(0.1, 3.0))
        d = pts[i] - pts[i - 1]
        new = pts[i] - back * d
        pts = pts[:i + 1] + [new] + pts[i + 1:]
    pts = np.array(pts)
    steps = np.linalg.norm(np.diff(pts, axis=0), axis=-1)
    if np.any(steps < 1e-3):  # nearly repeated points: a polyline, but not this test's subject
        pts = pts[np.concatenate([[True], steps >= 1e-3])]
    if len(pts) < 2:
        pts = np.array([np.zeros(n), np.ones(n)])
    return pts


@settings(max_examples=150, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(pts=_open_polylines(), reverse=st.booleans(),
       stop=st.one_of(st.none(), st.floats(0.05, 3.0)), seed=st.integers(0, 2**31 - 1))
def test_open_polyline_norm_is_speed_or_ramp(pts, reverse, stop, seed):
    c = curves.Polyline.from_points(pts, closed=False)
    stop_distance = None if stop is None else stop * c.length()  # up to 3 L: ramp at the start
    f = VectorField(c, speed=1.5, reverse=reverse, stop_distance=stop_distance)
    rng = np.random.default_rng(seed)
    lo, hi = pts.min(axis=0) - 2.0, pts.max(axis=0) + 2.0
    q = rng.uniform(lo, hi, size=(32, pts.shape[1]))
    # Points beyond each vertex along its incoming direction (on a doubling-back axis).
    d = np.diff(pts, axis=0)
    q = np.vstack([q, pts[1:] + 0.7 * d / np.linalg.norm(d, axis=-1)[:, None]])
    rec = f.evaluate(q)
    np.testing.assert_allclose(np.linalg.norm(rec.velocity, axis=-1), _ramp_norm(f, rec),
                               rtol=NORM_RTOL)


# ------------------------------------------------------------------ the ends
def _loop() -> curves.Polyline:
    """An open polyline that ends where it starts, at the origin (out along x, back along
    the diagonal)."""
    return curves.Polyline.from_points([[0, 0], [5, 0], [5, 5], [0, 0]], closed=False)


@pytest.mark.parametrize("reverse", [False, True])
def test_coinciding_ends_robot_at_shared_point_starts(reverse):
    # At the shared point the final end ties with the first end: the first end is used, so
    # the field there is v_r along the first leg of the traversal (was 0 with reverse=True).
    f = VectorField(_loop(), speed=1.0, reverse=reverse)
    want = np.array([1.0, 1.0]) / np.sqrt(2.0) if reverse else np.array([1.0, 0.0])
    rec = f.evaluate([0.0, 0.0])
    np.testing.assert_allclose(rec.velocity, want, atol=1e-15)  # exact unit directions
    np.testing.assert_allclose(f.velocity([0.0, 0.0]), want, atol=1e-15)  # same code
    np.testing.assert_allclose(f.velocity(np.zeros((3, 2))), np.tile(want, (3, 1)), atol=1e-15)
    assert not f.finished(rec, 1e-3)


@pytest.mark.parametrize("reverse", [False, True])
@pytest.mark.parametrize("double", [False, True])
def test_open_curve_robot_stops_at_final_end(reverse, double):
    # Start at the shared point of the loop; the robot runs the whole curve (17.07 m at
    # 1 m/s) and the policy stops the simulation within `settle` of the end point.
    from vfnav import sim
    from vfnav.control import DoubleIntegrator, SingleIntegrator

    settle = 1e-3
    f = VectorField(_loop(), speed=1.0, reverse=reverse)
    if double:
        model, x0 = sim.DoubleIntegrator(2), np.zeros(4)
        policy = DoubleIntegrator(f, k_v=3.0).policy(settle=settle)
    else:
        model, x0 = sim.SingleIntegrator(2), np.zeros(2)
        policy = SingleIntegrator(f).policy(settle=settle)
    res = sim.simulate(model, policy, x0, 60.0, dt=0.01)
    assert res.reason is sim.StopReason.STOPPED_BY_POLICY
    assert res.signals["finished"][-1] == 1.0
    assert np.all(res.signals["finished"][:-1] == 0.0)
    assert np.linalg.norm(res.x[-1, :2]) <= settle       # at the end point, within settle
    # It went round: the travelled path is at least the curve's length less the settle.
    path = np.sum(np.linalg.norm(np.diff(res.x[:, :2], axis=0), axis=-1))
    assert path >= _loop().length() - settle
    assert res.t[-1] < 40.0   # 17 m plus the ramp's exponential settling, well within 60 s


def test_finished_is_false_on_closed_curves_and_checks_input():
    c = curves.Polyline.from_points([[0, 0], [1, 0], [1, 1]], closed=True)
    f = VectorField(c, speed=1.0)
    rec = f.evaluate(np.array([[0.0, 0.0], [1.0, 1.0]]))
    assert not np.any(f.finished(rec, 1.0))
    with pytest.raises(ValueError, match="tolerance"):
        f.finished(rec, 0.0)
    with pytest.raises(ValueError, match="record"):
        f.finished("x", 1.0)


def test_finished_near_final_end_of_straight_segment():
    # Distance plus remaining arc length within the tolerance, shapes follow the record.
    c = curves.Polyline.from_points([[0, 0], [10, 0]], closed=False)
    f = VectorField(c, speed=1.0)
    q = np.array([[9.9995, 0.0], [10.0, 0.0005], [9.99, 0.0], [10.1, 0.0]])
    got = f.finished(f.evaluate(q), 1e-3)
    assert got.tolist() == [True, True, False, False]
    got_rev = VectorField(c, speed=1.0, reverse=True).finished(
        VectorField(c, speed=1.0, reverse=True).evaluate(q * [-1, 1] + [10, 0]), 1e-3)
    assert got_rev.tolist() == [True, True, False, False]
