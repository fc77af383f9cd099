"""The Jacobian of a polyline's field, on the branch of the segment (or vertex) of s*.

Oracles: central finite differences of the global field ``velocity`` at points whose whole
stencil keeps one closest segment or vertex (there the field is smooth and the branch's
Jacobian is its Jacobian), and the bound ``v_r (3 G'(0) + 2 / r_c)`` of
:meth:`vfnav.VectorField._polyline_branch` at points 1e-7 from an inner corner's bisector
(where the closest point jumps between two segments) and near vertices. Randomness is seeded.
"""

from __future__ import annotations

import functools

import numpy as np
import pytest

from vfnav import VectorField, curves, gains
from vfnav.field._field import _CORNER_RADIUS_RTOL

RNG_SEED = 20261219
SPEED = 2.0
K_F = 1.5
#: Central-difference step of the oracle. At |D| >= 0.05 the field's third derivative is at
#: most about v_r / |D|^3 = 1.6e4 (the vertex wedge's turning tangent), so the truncation
#: h^2 |Phi'''| / 6 is about 3e-7; rounding eps v_r / h ~ 4e-11 and the closest point's
#: noise (~1e-14) / h ~ 1e-9 are below it.
FD_H = 1e-5
FD_ATOL = 1e-6
#: The compiled kernels run the numpy path's formulas one point at a time, with the same
#: closest point (the same search, tested bit for bit elsewhere) and operations in another
#: order: a few ulps of |J| ~ 1-10, far below 1e-9.
COMPILED_ATOL = 1e-9


def _random_polyline(rng: np.random.Generator, dim: int, n: int) -> curves.Polyline:
    """A closed polyline through n points of a wobbly star-shaped loop (no hairpins)."""
    ang = np.sort(rng.uniform(0.0, 2 * np.pi, n))
    ang = np.linspace(0.0, 2 * np.pi, n, endpoint=False) + 0.3 * (ang - ang.mean()) / n
    rad = 1.0 + 0.25 * rng.uniform(-1.0, 1.0, n)
    pts = np.c_[rad * np.cos(ang), rad * np.sin(ang)]
    if dim == 3:
        pts = np.c_[pts, 0.3 * rng.uniform(-1.0, 1.0, n)]
    return curves.Polyline.from_points(pts, closed=True)


def _branch(curve: curves.Polyline, s: np.ndarray) -> np.ndarray:
    """An integer per closest parameter: 2 k + 1 inside segment k, 2 k at vertex k."""
    cum = curve.geometry.cumulative
    k = np.clip(np.searchsorted(cum, s, side="right") - 1, 0, len(cum) - 2)
    # A vertex's parameter is cum[k] up to the rounding of cum[k - 1] + 1 * length.
    tol = 1e-12 * cum[-1]
    at_start = np.abs(s - cum[k]) <= tol
    at_end = np.abs(s - cum[k + 1]) <= tol
    vertex = np.where(at_end, (k + 1) % (len(cum) - 1), k)
    return np.where(at_start | at_end, 2 * vertex, 2 * k + 1)


def _fd_jacobian(field: VectorField, P: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Central differences of the global field, and whether each stencil kept the branch."""
    n = P.shape[-1]
    J = np.zeros(P.shape + (n,))
    same = np.ones(len(P), dtype=bool)
    b0 = _branch(field.curve, field.evaluate(P).s)
    for j in range(n):
        e = np.zeros(n)
        e[j] = FD_H
        plus, minus = field.evaluate(P + e), field.evaluate(P - e)
        same &= (_branch(field.curve, plus.s) == b0) & (_branch(field.curve, minus.s) == b0)
        J[:, :, j] = (plus.velocity - minus.velocity) / (2 * FD_H)
    return J, same


@pytest.mark.parametrize("dim", [2, 3])
def test_jacobian_matches_finite_differences_of_the_field(dim):
    rng = np.random.default_rng(RNG_SEED + dim)
    c = _random_polyline(rng, dim, 40)
    f = VectorField(c, speed=SPEED, gain=gains.atan(K_F))
    # Points around the curve at distances 0.05-0.6: inside segments' slabs and in the
    # vertices' wedges (on the convex side of a corner) alike.
    s = rng.uniform(0.0, c.length(), 600)
    off = rng.normal(size=(600, dim))
    off /= np.linalg.norm(off, axis=-1, keepdims=True)
    P = c.point(s) + off * rng.uniform(0.05, 0.6, (600, 1))
    rec = f.evaluate(P)
    J_fd, same = _fd_jacobian(f, P)
    keep = same & rec.unique & (rec.distance >= 0.05)
    b = _branch(c, rec.s[keep])
    # Both kinds of branch are exercised.
    assert np.sum(b % 2 == 0) >= 20 and np.sum(b % 2 == 1) >= 100
    J = f.jacobian(P[keep])
    scale = max(1.0, float(np.abs(J).max()))
    np.testing.assert_allclose(J, J_fd[keep], rtol=0, atol=FD_ATOL * scale)
    # derivatives() (the numpy path) gives the compiled jacobian()'s numbers to rounding
    # (see COMPILED_ATOL).
    _, J2, _ = f.derivatives(P[keep])
    np.testing.assert_allclose(J2, J, rtol=0, atol=COMPILED_ATOL)


def _bound(f: VectorField) -> float:
    """v_r (3 G'(0) + 2 / r_c): the bound documented in VectorField._polyline_branch."""
    r_c = _CORNER_RADIUS_RTOL * max(1.0, f.curve.extent)
    return f.speed * (3.0 * float(f.gain.dG(np.zeros(1))[0]) + 2.0 / r_c)


@pytest.mark.parametrize("dim", [2, 3])
def test_jacobian_bounded_near_corner_bisectors_and_vertices(dim):
    rng = np.random.default_rng(RNG_SEED + 10 + dim)
    c = _random_polyline(rng, dim, 30)
    f = VectorField(c, speed=SPEED, gain=gains.atan(K_F))
    v = c.vertices
    d_in = v - np.roll(v, 1, axis=0)
    d_out = np.roll(v, -1, axis=0) - v
    d_in /= np.linalg.norm(d_in, axis=-1, keepdims=True)
    d_out /= np.linalg.norm(d_out, axis=-1, keepdims=True)
    turn = d_out - d_in                       # towards the inner side of the corner
    turn /= np.linalg.norm(turn, axis=-1, keepdims=True)
    along = d_out + d_in                      # normal to the bisector, in the corner's plane
    along /= np.linalg.norm(along, axis=-1, keepdims=True)
    seg = min(np.linalg.norm(d, axis=-1).min() for d in (v - np.roll(v, 1, axis=0),))
    depth = 0.1 * seg
    inner = [v + depth * turn + sgn * off * along for off in (1e-7, 1e-9) for sgn in (1, -1)]
    outer = [v - r * turn for r in (1e-7, 1e-5, 1e-3, 0.1 * seg)]
    P = np.concatenate(inner + outer)
    rec = f.evaluate(P)
    # The inner points are where the closest point jumps between the two segments: their
    # two sides of the bisector have different closest segments.
    b = _branch(c, rec.s)
    n_v = len(v)
    assert np.all(b[:n_v] % 2 == 1) and np.all(b[n_v:2 * n_v] % 2 == 1)
    assert np.all(b[:n_v] != b[n_v:2 * n_v])
    J = f.jacobian(P)
    norms = np.linalg.norm(J, ord=2, axis=(-2, -1))
    assert np.all(np.isfinite(norms))
    assert norms.max() <= _bound(f)
    # Near the bisector the Jacobian is that of its side's segment: the field of that segment
    # alone (an open two-point polyline without stop ramp, whose closest point there is the
    # same interior foot) has no switch there, so its central differences are the oracle.
    # Step 1e-6: at |D| ~ depth ~ 0.02 the truncation h^2 v_r G'(0) / |D|^2 / 6 is ~1e-8 and
    # the rounding eps v_r / h ~ 4e-10.
    cum = c.geometry.cumulative
    h = 1e-6
    for row in range(2 * n_v):
        k = b[row] // 2
        single = curves.Polyline.from_points(c.point(np.array([cum[k], cum[k + 1]])),
                                             closed=False)
        g = VectorField(single, speed=SPEED, gain=gains.atan(K_F), stop_distance=0.0)
        x = P[row]
        assert np.isclose(g.evaluate(x).distance, rec.distance[row], rtol=0, atol=1e-12)
        ref = np.stack([(g.velocity(x + e) - g.velocity(x - e)) / (2 * h)
                        for e in h * np.eye(dim)], axis=-1)
        np.testing.assert_allclose(J[row], ref, rtol=0, atol=FD_ATOL)


# ------------------------------------------------------------------ the compiled Jacobian

KNOT = ["sin(s) + 2*sin(2*s)", "cos(s) - 2*cos(2*s)", "-sin(3*s)"]


def _numpy_field(curve, **kw):
    f = VectorField(curve, **kw)
    f._fast_jac = False           # the numpy path, forced
    return f


@functools.cache
def _compiled_cases():
    """The curves of the compiled-kernel tests, built once per process (a Parametric's
    callable is compiled per curve, for seconds)."""
    rng = np.random.default_rng(RNG_SEED + 20)
    knot = curves.named("knot")
    s = np.linspace(0.0, 2 * np.pi, 1000, endpoint=False)
    return {
        "polyline-3d": curves.Polyline.from_points(knot.point(s), closed=True),
        "polyline-2d": _random_polyline(rng, 2, 50),
        "knot": knot,
        "expression-knot": curves.Expression(KNOT, interval=(0, "2*pi"), closed=True),
        "spline-knot": curves.Spline.through(knot.point(s[::25]), closed=True),
        "parametric-knot": curves.Parametric(_knot_stack, (0.0, 2 * np.pi), closed=True),
    }


def _knot_stack(s):
    """The knot (5.2) as a user's numpy callable that numba compiles."""
    return np.stack((np.sin(s) + 2 * np.sin(2 * s), np.cos(s) - 2 * np.cos(2 * s),
                     -np.sin(3 * s)), axis=-1)


COMPILED_CASES = ["polyline-3d", "polyline-2d", "knot", "expression-knot", "spline-knot",
                  "parametric-knot"]


@pytest.mark.parametrize("name", COMPILED_CASES)
@pytest.mark.parametrize("reverse", [False, True])
def test_compiled_jacobian_matches_numpy_path(name, reverse):
    c = _compiled_cases()[name]
    kw = dict(speed=SPEED, gain=gains.atan(K_F), reverse=reverse)
    f, ref = VectorField(c, **kw), _numpy_field(c, **kw)
    assert f.backend == "compiled"
    rng = np.random.default_rng(RNG_SEED + 30)
    lo, hi = c.interval
    P = c.point(rng.uniform(lo, hi, 400)) + rng.normal(scale=0.3, size=(400, c.dim))
    if name.startswith("polyline"):
        # Near vertices too, inside r_c (the clamped turning) and outside it.
        v = c.vertices[:40]
        P = np.concatenate([P, v + 1e-6 * rng.normal(size=v.shape),
                            v + 1e-2 * rng.normal(size=v.shape), v])
    J = f.jacobian(P)
    assert f._fast_jac                       # the compiled kernels served it
    J_ref = ref.jacobian(P)
    np.testing.assert_allclose(J, J_ref, rtol=0, atol=COMPILED_ATOL)
    # One point per call: the same numbers as the batch, bit for bit.
    for x, Jx in zip(P[:20], J[:20], strict=True):
        np.testing.assert_array_equal(f.jacobian(x), Jx)
    # Leading shapes are kept.
    assert f.jacobian(P[:6].reshape(2, 3, -1)).shape == (2, 3, c.dim, c.dim)


@pytest.mark.parametrize("dim", [2, 3])
def test_compiled_jacobian_is_zero_where_the_closest_point_is_not_unique(dim):
    """On the axis of a regular 12-gon the 12 edges' midpoints are as close: the field jumps
    between their fields there, and the Jacobian is 0 (VectorField.jacobian's documented
    value), on the compiled path as on the numpy path; just off the axis it is not."""
    s = np.linspace(0.0, 2 * np.pi, 12, endpoint=False)
    ring = np.c_[np.cos(s), np.sin(s), np.zeros(12)][:, :dim]
    c = curves.Polyline(ring, closed=True)
    kw = dict(speed=SPEED, gain=gains.atan(K_F))
    f, ref = VectorField(c, **kw), _numpy_field(c, **kw)
    axis = np.zeros((3, dim))
    axis[1, 0] = 1e-12                 # within the uniqueness tolerance of the centre
    if dim == 3:
        axis[2, 2] = 0.7               # on the axis, above the plane
    off = np.full(dim, 0.0)
    off[0] = 0.3
    for x in axis:
        assert not bool(f.evaluate(x).unique)
        np.testing.assert_array_equal(f.jacobian(x), np.zeros((dim, dim)))
        np.testing.assert_array_equal(ref.jacobian(x), np.zeros((dim, dim)))
    np.testing.assert_array_equal(f.jacobian(axis), np.zeros((3, dim, dim)))   # the batch
    assert f._fast_jac                       # the compiled kernels served it
    assert np.abs(f.jacobian(off)).max() > 0.1
    np.testing.assert_allclose(f.jacobian(off), ref.jacobian(off), rtol=0, atol=COMPILED_ATOL)


def test_compiled_jacobian_refuses_bad_points_like_the_numpy_path():
    c = _compiled_cases()["polyline-2d"]
    f = VectorField(c, speed=SPEED)
    f.jacobian(np.zeros(2))                  # compiles / loads the kernels
    with pytest.raises(ValueError, match="p"):
        f.jacobian(np.array([np.nan, 0.0]))
    with pytest.raises(ValueError, match="p"):
        f.jacobian(np.zeros(3))


def test_open_polyline_jacobian_takes_the_numpy_path():
    c = curves.Polyline.from_points(np.array([[0.0, 0.0], [1.0, 0.0], [1.0, 1.0]]),
                                    closed=False)
    f = VectorField(c, speed=SPEED, gain=gains.atan(K_F))
    # Inside the first segment (before the stop ramp, which starts 0.2 before the end) and
    # in the vertex's wedge: the numpy branch Jacobian, against central differences.
    P = np.array([[0.5, 0.2], [0.3, -0.4], [1.2, -0.3]])
    J = f.jacobian(P)
    assert f._fast_jac is False
    J_fd, same = _fd_jacobian(f, P)
    assert np.all(same)
    np.testing.assert_allclose(J, J_fd, rtol=0, atol=FD_ATOL * max(1.0, np.abs(J).max()))


# ------------------------------------------------------------------ the compiled record
@pytest.mark.parametrize("name", COMPILED_CASES)
@pytest.mark.parametrize("reverse", [False, True])
def test_compiled_record_matches_numpy_path(name, reverse):
    c = _compiled_cases()[name]
    kw = dict(speed=SPEED, gain=gains.atan(K_F), reverse=reverse)
    f, ref = VectorField(c, **kw), VectorField(c, **kw)
    ref._fast_rec = False                    # the numpy path, forced
    rng = np.random.default_rng(RNG_SEED + 40)
    lo, hi = c.interval
    P = c.point(rng.uniform(lo, hi, 150)) + rng.normal(scale=0.3, size=(150, c.dim))
    if name.startswith("polyline"):
        v = c.vertices[:30]
        # On inner-corner bisectors (two closest points on adjacent segments: one branch, so
        # unique), near and on vertices, on segments.
        d_in = v - c.vertices[np.arange(-1, 29)]
        d_out = c.vertices[1:31] - v
        d_in /= np.linalg.norm(d_in, axis=-1, keepdims=True)
        d_out /= np.linalg.norm(d_out, axis=-1, keepdims=True)
        turn = (d_out - d_in) / np.linalg.norm(d_out - d_in, axis=-1, keepdims=True)
        short = np.linalg.norm(np.diff(c.vertices, axis=0), axis=-1).min()
        P = np.concatenate([P, v + 0.1 * short * turn, v + 1e-6 * rng.normal(size=v.shape), v,
                            0.5 * (v + c.vertices[1:31])])
    n_unique = 0
    for x in P:
        got, want = f.evaluate(x), ref.evaluate(x)
        assert f._fast_rec                   # the compiled kernel served it
        for field in ("velocity", "distance", "vector", "point", "tangent", "convergent",
                      "traversal", "feedforward", "eta", "G"):
            a, b = getattr(got, field), getattr(want, field)
            assert a.shape == b.shape and a.dtype == b.dtype, field
            np.testing.assert_allclose(a, b, rtol=0, atol=COMPILED_ATOL, err_msg=field)
        # s* of a closed curve: equal up to the wrap of the period (where s* = 0).
        period = hi - lo
        ds = abs(float(got.s) - float(want.s))
        assert min(ds, period - ds) <= COMPILED_ATOL
        for field in ("unique", "choice", "speed_ok"):
            a, b = getattr(got, field), getattr(want, field)
            assert a.shape == b.shape and a.dtype == b.dtype and a == b, field
        n_unique += bool(got.unique)
    assert n_unique > 0
    # Non-finite points are refused as on the numpy path.
    with pytest.raises(ValueError, match="p"):
        f.evaluate(np.full(c.dim, np.nan))


def test_compiled_record_flags_several_closest_points():
    # The centre of a square has four closest points (distinct branches): not unique.
    sq = curves.Polyline.from_points(np.array([[-1.0, -1.0], [1.0, -1.0], [1.0, 1.0],
                                               [-1.0, 1.0]]), closed=True)
    f, ref = VectorField(sq, speed=SPEED), VectorField(sq, speed=SPEED)
    ref._fast_rec = False
    x = np.zeros(2)
    got, want = f.evaluate(x), ref.evaluate(x)
    assert f._fast_rec and not bool(got.unique) and not bool(want.unique)
    np.testing.assert_allclose(got.velocity, want.velocity, rtol=0, atol=COMPILED_ATOL)
    np.testing.assert_allclose(got.distance, 1.0, rtol=0, atol=COMPILED_ATOL)
