"""Tests of the compiled fields (``vfnav.field._fast``) behind ``VectorField.velocity``.

Oracles: the numpy path (``VectorField.evaluate``), which the compiled kernels must reproduce,
brute force over all segments for a polyline's closest point, from which the field (3.30) is
built here with the rounded-corner tangent (3.13), and the field on a circle (the tangent times
v_r). Randomness is seeded.
"""

from __future__ import annotations

import zlib

import numpy as np
import pytest

from vfnav import VectorField, curves, gains
from vfnav.field import _fast
from vfnav.field._kernels import gain_slope, gain_value

#: The kernel does the numpy path's operations in the same order; they differ only where
#: the C library's atan and numpy's arctan round differently (an ulp of G), and in the
#: remaining arc length of the stop ramp (the kernel takes it exact, numpy integrates the
#: polyline's unit speed by Gauss-Legendre: 1e-16 relative). A few ulps of v_r.
VEL_ATOL = 1e-12
#: Brute-force field: the foot by the same projection formula, another order of operations.
BRUTE_ATOL = 1e-10

SPEED = 3.0


def _knot(n: int, scale: float = 1.0) -> np.ndarray:
    s = 2.0 * np.pi * np.arange(n) / n
    return scale * np.c_[np.sin(s) + 2 * np.sin(2 * s), np.cos(s) - 2 * np.cos(2 * s),
                         -np.sin(3 * s)]


def _ellipse(n: int, closed: bool = True) -> np.ndarray:
    s = (2.0 * np.pi * np.arange(n) / n) if closed else np.linspace(0.0, 1.5 * np.pi, n)
    return np.c_[2.0 * np.cos(s), np.sin(s)]


def _queries(v: np.ndarray, rng: np.random.Generator, m: int = 400) -> np.ndarray:
    lo, hi = v.min(axis=0), v.max(axis=0)
    ext = hi - lo
    k = rng.integers(0, len(v), size=m)
    parts = [v[k] + rng.normal(size=(m, v.shape[1])) * 0.05 * ext.max(),  # near the curve
             lo + rng.random((m, v.shape[1])) * ext,  # inside the box (inside the loops)
             lo + (rng.random((m, v.shape[1])) * 5 - 2) * ext,  # outside the grid too
             v[k[:50]],  # on vertices (D = 0, the corner tangent of the vertex itself)
             0.5 * (v[k[:50]] + v[(k[:50] + 1) % len(v)])]  # on segments
    return np.ascontiguousarray(np.concatenate(parts))


FIELDS = [
    ("knot", lambda: curves.Polyline.from_points(_knot(300), closed=True), gains.atan(1.5),
     False, None),
    ("knot reverse rational", lambda: curves.Polyline.from_points(_knot(300), closed=True),
     gains.rational(0.5), True, None),
    ("ellipse reach", lambda: curves.Polyline.from_points(_ellipse(200), closed=True),
     gains.reach_quadratic(0.4), False, None),
    ("open arc with ramp", lambda: curves.Polyline.from_points(_ellipse(150, False),
                                                               closed=False),
     gains.atan(2.0), False, None),
    ("open arc reverse ramp", lambda: curves.Polyline.from_points(_ellipse(150, False),
                                                                  closed=False),
     gains.atan(2.0), True, 0.8),
    ("open arc no ramp", lambda: curves.Polyline.from_points(_ellipse(150, False),
                                                             closed=False),
     gains.atan(2.0), False, 0.0),
    ("open 3D", lambda: curves.Polyline.from_points(_knot(200)[:120], closed=False),
     gains.atan(1.0), False, None),
    # More leaves than a grid serves: every block searches the tree.
    ("long knot without a grid", lambda: curves.Polyline.from_points(_knot(40_000),
                                                                     closed=True),
     gains.atan(1.5), False, None),
]


def test_the_long_knot_has_no_grid():
    # What the "long knot without a grid" case above is for.
    curve = FIELDS[-1][1]()
    assert curve.geometry.index.grid_i.size == 0 and curve.vertices.shape[0] > 32_768


@pytest.mark.parametrize("name,make,gain,reverse,stop", FIELDS, ids=[f[0] for f in FIELDS])
def test_compiled_velocity_is_the_numpy_field(name, make, gain, reverse, stop):
    curve = make()
    field = VectorField(curve, speed=SPEED, gain=gain, reverse=reverse, stop_distance=stop)
    assert field._fast is not None
    rng = np.random.default_rng(zlib.crc32(name.encode()))   # the same points in every process
    q = _queries(curve.vertices, rng)
    want = field.evaluate(q).velocity
    got = field.velocity(q)  # a batch, in parallel (more than _PARALLEL_MIN_QUERIES)
    assert len(q) >= _fast._PARALLEL_MIN_QUERIES
    np.testing.assert_allclose(got, want, rtol=0.0, atol=VEL_ATOL)
    small = field.velocity(q[:40])  # a serial batch
    np.testing.assert_allclose(small, want[:40], rtol=0.0, atol=VEL_ATOL)
    ones = np.array([field.velocity(x) for x in q[::7]])  # one point per call
    np.testing.assert_allclose(ones, want[::7], rtol=0.0, atol=VEL_ATOL)
    # Leading axes are kept.
    np.testing.assert_allclose(field.velocity(q[:60].reshape(3, 20, -1)),
                               want[:60].reshape(3, 20, -1), rtol=0.0, atol=VEL_ATOL)


def test_compiled_velocity_against_brute_force():
    # An independent oracle: every segment's foot, the rounded-corner tangent at a vertex
    # (3.13), and (3.30) for a static curve.
    rng = np.random.default_rng(5)
    v = _knot(257, 1.3)
    curve = curves.Polyline.from_points(v, closed=True)
    field = VectorField(curve, speed=SPEED, gain=gains.atan(1.0))
    q = rng.uniform(v.min(axis=0) - 1, v.max(axis=0) + 1, size=(500, 3))
    a, b = v, np.roll(v, -1, axis=0)
    d = b - a
    u = np.clip(np.einsum("mkn,kn->mk", q[:, None] - a[None], d) / np.sum(d * d, axis=1), 0, 1)
    foot = a[None] + u[..., None] * d[None]
    dist = np.linalg.norm(q[:, None] - foot, axis=-1)
    order = np.sort(dist, axis=1)
    # Compared only where the nearest segment is clear and its foot interior: a margin of
    # 1e-9 (far above the ~1e-15 rounding of either side) keeps ties and vertex feet, whose
    # tangent is the rounded corner's, out of this oracle.
    ok = order[:, 1] - order[:, 0] > 1e-9
    k = np.argmin(dist, axis=1)
    uk = u[np.arange(len(q)), k]
    ok &= (uk > 1e-9) & (uk < 1 - 1e-9)
    assert ok.mean() > 0.8
    D = q - foot[np.arange(len(q)), k]
    Dn = np.linalg.norm(D, axis=1)
    T = d[k] / np.linalg.norm(d[k], axis=1)[:, None]
    G = (2 / np.pi) * np.arctan(Dn)
    raw = -G[:, None] * D / Dn[:, None] + np.sqrt(1 - G * G)[:, None] * T
    want = SPEED * raw / np.linalg.norm(raw, axis=1)[:, None]
    np.testing.assert_allclose(field.velocity(q)[ok], want[ok], rtol=0.0, atol=BRUTE_ATOL)


def test_points_with_several_closest_points_take_the_global_querys_one():
    # The centre of a regular polygon is at the same distance from every segment; there, and
    # at points with two nearest segments, the kernel takes the numpy path's choice (the
    # first minimizer of the search), with the norm v_r.
    th = 2 * np.pi * np.arange(12) / 12
    curve = curves.Polyline.from_points(np.c_[np.cos(th), np.sin(th)], closed=True)
    field = VectorField(curve, speed=SPEED)
    for x in (np.zeros(2), np.array([0.0, 0.3]), np.array([0.3, 0.0])):
        np.testing.assert_allclose(field.velocity(x), field.evaluate(x).velocity, rtol=0.0,
                                   atol=VEL_ATOL)
        assert abs(np.linalg.norm(field.velocity(x)) - SPEED) <= VEL_ATOL


def test_other_inputs_take_the_numpy_path_or_convert():
    curve = curves.Polyline.from_points(_knot(100), closed=True)
    field = VectorField(curve, speed=SPEED)
    x = np.array([0.5, -1.0, 0.25])  # exact in float32 too
    want = field.evaluate(x).velocity
    for p in (x.tolist(), tuple(x), x.astype(np.float32).astype(np.float64),
              np.asarray(x, dtype=">f8"), np.repeat(x, 2)[::2]):
        np.testing.assert_allclose(field.velocity(p), want, rtol=0.0, atol=VEL_ATOL)
    for t in (1, np.float64(2.0), 3.5):
        np.testing.assert_allclose(field.velocity(x, t), want, rtol=0.0, atol=VEL_ATOL)
    batch = np.tile(x, (300, 1)).astype(np.float32)
    np.testing.assert_allclose(field.velocity(batch), field.evaluate(batch).velocity, rtol=0.0,
                               atol=VEL_ATOL)
    assert field.velocity(np.zeros((0, 3))).shape == (0, 3)
    # Integers and objects are never read as float64 bits: they take the numpy path.
    ints = np.array([1, -1, 0])
    want = field.evaluate(ints.astype(np.float64)).velocity
    for p in (ints, ints.astype(object)):
        np.testing.assert_allclose(field.velocity(p), want, rtol=0.0, atol=VEL_ATOL)


def test_the_one_point_handle_outlives_the_callers_references():
    # The one-point kernel reads its tables through their addresses; the field keeps the
    # kernel object, which owns them, alive however the curve and kernel names are dropped.
    import gc

    curve = curves.Polyline.from_points(_knot(100), closed=True)
    field = VectorField(curve, speed=SPEED)
    x = np.array([0.5, -1.0, 0.25])
    want = field.evaluate(x).velocity
    first = field.velocity(x)
    kernel = field._fast
    assert kernel.handle[0] == kernel.table.ctypes.data
    del curve, kernel
    for _ in range(3):
        gc.collect()
        junk = [np.random.default_rng(0).random(1000) for _ in range(200)]  # reuse memory
        np.testing.assert_array_equal(field.velocity(x), first)
        del junk
    np.testing.assert_allclose(first, want, rtol=0.0, atol=VEL_ATOL)


@pytest.mark.parametrize("kind", ["polyline", "named"])
def test_copies_use_their_own_tables(kind):
    # A deep copy gets its own arrays at other addresses: it must not inherit the handle of
    # the original's, which are freed with the original. (Fields do not pickle: their gains
    # are closures.)
    import copy
    import gc

    curve = (curves.Polyline.from_points(_knot(100), closed=True) if kind == "polyline"
             else curves.named("knot"))
    field = VectorField(curve, speed=SPEED)
    x = np.array([0.5, -1.0, 0.25])
    first = field.velocity(x)
    copies = [copy.deepcopy(field), copy.copy(field)]
    del field
    gc.collect()
    junk = [np.random.default_rng(1).random(1000) for _ in range(200)]  # reuse the memory
    for clone in copies:
        assert clone._fast_one is None  # not inherited: made again by the first call
        np.testing.assert_array_equal(clone.velocity(x), first)
        assert clone._fast_one[3][0] == clone._fast.table.ctypes.data
    del junk


NAMED = [(name, gain, reverse) for name in ("circle", "ellipse", "knot", "ripple_circle",
                                             "eight", "espcopter", "trefoil", "lemniscate")
         for gain, reverse in ((gains.atan(1.0), False), (gains.rational(0.5), True))]


@pytest.mark.parametrize("name,gain,reverse", NAMED,
                         ids=[f"{n}-{g.name}-{'rev' if r else 'fwd'}" for n, g, r in NAMED])
def test_compiled_velocity_of_a_named_curve_is_the_numpy_field(name, gain, reverse):
    # The named-curve kernel: the exact closest parameter (closest_global, the algorithm of
    # Curve.closest), then (3.30) with r'/|r'|, against evaluate(): in the box (inside the
    # loops), near the curve and on it, as a parallel batch, a serial one and point by point.
    curve = curves.named(name)
    field = VectorField(curve, speed=SPEED, gain=gain, reverse=reverse)
    assert isinstance(field._fast, _fast.NamedKernel)
    rng = np.random.default_rng(zlib.crc32(name.encode()))
    pts = curve.sample(512)[1]
    lo, hi = pts.min(axis=0), pts.max(axis=0)
    q = np.ascontiguousarray(np.concatenate([
        lo + rng.random((300, curve.dim)) * (hi - lo),
        pts[::4] + 0.05 * rng.normal(size=pts[::4].shape),
        pts[::9]]))
    want = field.evaluate(q).velocity
    assert len(q) >= _fast._PARALLEL_MIN_QUERIES
    np.testing.assert_allclose(field.velocity(q), want, rtol=0.0, atol=VEL_ATOL)
    np.testing.assert_allclose(field.velocity(q[:40]), want[:40], rtol=0.0, atol=VEL_ATOL)
    ones = np.array([field.velocity(x) for x in q[::11]])
    np.testing.assert_allclose(ones, want[::11], rtol=0.0, atol=VEL_ATOL)


def test_named_curve_parameters_reach_the_kernel():
    curve = curves.named("circle", radius=2.5, center_x=1.0)
    field = VectorField(curve, speed=SPEED)
    assert isinstance(field._fast, _fast.NamedKernel)
    q = np.array([[1.0, 0.1], [4.0, 0.0], [0.0, 3.0]])
    np.testing.assert_allclose(field.velocity(q), field.evaluate(q).velocity, rtol=0.0,
                               atol=VEL_ATOL)
    # On the circle of radius 2.5 about (1, 0) the field is the tangent times v_r. Newton
    # finds s* = 0 to about an ulp of the curve's size; cos and sin of it round to 1e-16, so
    # 1e-12 of v_r = 3 is generous and still far below any wrong tangent or gain.
    np.testing.assert_allclose(field.velocity(np.array([3.5, 0.0])), [0.0, SPEED], rtol=0.0,
                               atol=1e-12)


@pytest.mark.parametrize("bad,match", [
    (np.array([np.nan, 0.0, 0.0]), "finite"),
    (np.array([np.inf, 0.0, 0.0]), "finite"),
    (np.array([[0.0, 0.0, 0.0], [np.nan, 0.0, 0.0]]), "finite"),
    (np.zeros(2), "shape"),
    (np.zeros((4, 2)), "shape"),
    ("abc", "p"),
])
@pytest.mark.parametrize("kind", ["polyline", "named"])
def test_bad_input_gets_the_numpy_paths_error(bad, match, kind):
    curve = (curves.Polyline.from_points(_knot(50), closed=True) if kind == "polyline"
             else curves.named("knot"))
    field = VectorField(curve, speed=SPEED)
    assert field._fast is not None
    with pytest.raises((ValueError, TypeError), match=match):
        field.velocity(bad)
    with pytest.raises(ValueError, match="t"):
        field.velocity(np.zeros(3), np.inf)


def test_fields_the_kernel_does_not_cover_use_numpy():
    poly = curves.Polyline.from_points(_knot(50), closed=True)
    custom = gains.custom(lambda D: np.tanh(D), name="tanh")
    assert VectorField(poly, speed=1.0, gain=custom)._fast is None
    assert VectorField(curves.named("knot"), speed=1.0, gain=custom)._fast is None
    assert VectorField(curves.named("saddle"), speed=1.0)._fast is None  # time-varying
    four = curves.Polyline.from_points(np.c_[_knot(50), np.arange(50.0) % 3], closed=True)
    assert VectorField(four, speed=1.0)._fast is None
    assert VectorField(poly, speed=1.0, gain=gains.singular_aware(),
                       singular_set=np.zeros((1, 3)))._fast is None



@pytest.mark.parametrize("gain", [gains.atan(0.7), gains.rational(2.0),
                                  gains.reach_quadratic(0.5)], ids=lambda g: g.name)
def test_compiled_gain_formulas_are_the_numpy_ones(gain):
    # The same source functions, compiled: equal to the last ulp or one (libm against numpy).
    code, param = gain.kernel
    D = np.concatenate([[0.0], np.geomspace(1e-8, 1e4, 200), [0.5 - 1e-12, 0.5, 0.5 + 1e-12]])
    G = np.array([gain_value(code, param, d) for d in D])
    dG = np.array([gain_slope(code, param, d) for d in D])
    np.testing.assert_allclose(G, gain(D), rtol=4e-16, atol=0.0)
    np.testing.assert_allclose(dG, gain.dG(D), rtol=4e-16, atol=0.0)


@pytest.mark.parametrize("reverse", [False, True])
def test_open_polyline_point_as_far_from_both_ends_gets_the_numpy_paths_first_end(reverse):
    # (1, -0.5) is as far from the arc's first vertex (2, 0) as from its last (0, -1): the
    # numpy path starts the traversal there (it prefers the first end); the compiled path
    # must give the same field, not the final end's stop.
    curve = curves.Polyline.from_points(_ellipse(150, False), closed=False)
    field = VectorField(curve, speed=SPEED, gain=gains.atan(2.0), reverse=reverse,
                        stop_distance=0.8)
    assert field._fast is not None
    p = np.array([1.0, -0.5])
    want = field.evaluate(p).velocity
    np.testing.assert_allclose(field.velocity(p), want, rtol=0.0, atol=VEL_ATOL)
    batch = np.tile(p, (600, 1))      # a batch above the parallel threshold, all ties
    np.testing.assert_allclose(field.velocity(batch), np.tile(want, (600, 1)), rtol=0.0,
                               atol=VEL_ATOL)
    assert np.linalg.norm(want) > 0.5 * SPEED       # it moves: not the final end's stop


# ---------------------------------------------------------------------------------------------
# the compiled queries of a time-varying named curve (the saddle (5.6), vfnav.field._tv)
# ---------------------------------------------------------------------------------------------

_TV_RECORD = ("velocity", "distance", "vector", "s", "point", "tangent", "convergent",
              "traversal", "feedforward", "eta", "G")


def _saddle_pair(**kw):
    from vfnav import curves as _curves

    curve = _curves.named("saddle", w1=0.3, w2=0.5)
    fast = VectorField(curve, **({"speed": 3.0} | kw))
    slow = VectorField(curve, **({"speed": 3.0} | kw))
    slow._tv = None          # the numpy path (the oracle)
    return curve, fast, slow


@pytest.mark.parametrize("t", [0.0, 3.0, 55.5, -8.25])
def test_time_varying_queries_equal_numpy(t):
    """evaluate, velocity, jacobian, time_derivative and derivatives of the compiled path
    against the numpy path, for batches and single points, at several times."""
    curve, fast, slow = _saddle_pair()
    assert fast.backend == "compiled" and slow.backend == "numpy"
    rng = np.random.default_rng(int(abs(t) * 4) + 1)
    P = curve.point(rng.uniform(0, 2 * np.pi, 40), t) + rng.normal(scale=1.0, size=(40, 3))
    for pts in (P, P[7], P[:6].reshape(2, 3, 3)):
        a, b = fast.evaluate(pts, t), slow.evaluate(pts, t)
        for name in _TV_RECORD:
            x, y = getattr(a, name), getattr(b, name)
            assert np.shape(x) == np.shape(y) and np.asarray(x).dtype == np.asarray(y).dtype
            # The same operations on the same terms: ulps of values of size <= 10 (measured
            # 0); the same closest parameter (a Newton root of the same iterates).
            np.testing.assert_allclose(x, y, rtol=0, atol=1e-12, err_msg=name)
        for name in ("unique", "choice", "speed_ok"):
            x, y = getattr(a, name), getattr(b, name)
            assert np.shape(x) == np.shape(y) and np.asarray(x).dtype == np.asarray(y).dtype
            np.testing.assert_array_equal(x, y, err_msg=name)
        np.testing.assert_allclose(fast.velocity(pts, t), b.velocity, rtol=0, atol=1e-12)
        # Both paths take d(dr/dt)/dt by a central difference of step 1e-5 max(1, |t|), which
        # multiplies the ulps of dr/dt by up to 5e4: 1e-9 (measured <= 5e-16).
        np.testing.assert_allclose(fast.jacobian(pts, t), slow.jacobian(pts, t), rtol=0,
                                   atol=1e-9)
        dt = slow.time_derivative(pts, t)
        np.testing.assert_allclose(fast.time_derivative(pts, t), dt, rtol=0, atol=1e-9)
        _, J, dphi = fast.derivatives(pts, t)
        np.testing.assert_allclose(J, slow.jacobian(pts, t), rtol=0, atol=1e-9)
        np.testing.assert_allclose(dphi, dt, rtol=0, atol=1e-9)
    assert np.abs(slow.time_derivative(P, t)).max() > 1e-3     # the time terms matter here


def test_time_varying_queries_refuse_as_the_numpy_path():
    from vfnav import SpeedAssumptionError

    curve, fast, slow = _saddle_pair(speed=0.2)       # outrun by its curve: strict raises
    p = curve.point(0.3, 2.0) + 0.1
    for f in (fast, slow):
        with pytest.raises(SpeedAssumptionError):
            f.velocity(p, 2.0)
        with pytest.raises(ValueError, match="p"):
            f.evaluate(np.array([0.0, np.nan, 1.0]), 2.0)
    curve, fast, slow = _saddle_pair(speed=0.2, strict=False)
    a, b = fast.evaluate(p, 2.0), slow.evaluate(p, 2.0)
    assert not bool(a.speed_ok) and not bool(b.speed_ok)
    np.testing.assert_allclose(a.velocity, b.velocity, rtol=0, atol=1e-12)
    np.testing.assert_allclose(fast.jacobian(p, 2.0), slow.jacobian(p, 2.0), rtol=0, atol=1e-9)
