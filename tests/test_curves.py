"""Tests of the curves and their closest points (vfnav.curves; thesis Sections 3.1, 5.1).

Oracles: brute force (200k dense samples refined by bounded Brent on the exact ``r``, or exact
point-to-segment distances over every segment of a polyline), formulas derived here by hand
(curvature of circle, ellipse and helix, ellipse length from scipy's ``ellipe``, reach of an
ellipse ``b^2 / a``), and scipy's ``quad`` for arc lengths. Randomness is seeded.
"""

from __future__ import annotations

import numpy as np
import pytest
from scipy.integrate import quad
from scipy.optimize import minimize_scalar
from scipy.special import ellipe

from vfnav import curves
from vfnav.curves import ClosestPoint, Parametric, Polyline, Spline

TWO_PI = 2.0 * np.pi

#: Closest distances of parametric curves against the brute force, relative to the curve's
#: size: the issue's target (1e-9). Both sides are minimizers refined to ~1e-13 in ``s``, so
#: the distances agree to rounding in practice; 1e-9 is what is promised.
PARAM_RTOL = 1e-9
#: Polyline distances against the exact segment brute force, relative to the size: both are
#: exact formulas differing in rounding only (a few ulps of the coordinates).
POLY_RTOL = 1e-13
#: Points on the curve: the record's point is r(s) up to the rounding of r (ulps).
ON_CURVE_ATOL = 1e-12


# ------------------------------------------------------------------------------ oracles
def fourier_curve(n: int, seed: int, harmonics: int = 5):
    """Random Fourier curve in R^n with decaying harmonics, and its analytic derivatives."""
    rng = np.random.default_rng(seed)
    k = np.arange(1, harmonics + 1)
    A = rng.normal(size=(harmonics, n)) / k[:, None] ** 1.5
    B = rng.normal(size=(harmonics, n)) / k[:, None] ** 1.5
    c = rng.normal(size=n)

    def deriv(s, order=0):
        ph = np.outer(np.asarray(s, dtype=float), k) + order * np.pi / 2
        out = (np.cos(ph) * k**order) @ A + (np.sin(ph) * k**order) @ B
        return out + (c if order == 0 else 0.0)

    return deriv


def brute_closest(r, interval, closed, P, n_dense=200_000, diff=None):
    """Brute-force global closest distance and parameter of each query.

    Dense samples of ``r`` give every sample that is a local minimum of the distance within
    two sample steps of the best; each is refined by bounded Brent on ``|q - r(s)|^2`` within
    one sample on both sides (ends of an open curve included).
    """
    diff = diff if diff is not None else (lambda a, b: a - b)
    s0, s1 = interval
    s = np.linspace(s0, s1, n_dense, endpoint=not closed)
    ds = s[1] - s[0]
    R = r(s)
    step = float(np.max(np.linalg.norm(diff(R[1:], R[:-1]), axis=-1)))
    out_d, out_s = np.empty(len(P)), np.empty(len(P))
    for i, q in enumerate(P):
        d = np.linalg.norm(diff(q[None, :], R), axis=-1)
        if closed:
            left, right = np.roll(d, 1), np.roll(d, -1)
        else:
            left, right = np.r_[np.inf, d[:-1]], np.r_[d[1:], np.inf]
        cand = np.nonzero((d <= left) & (d <= right) & (d <= d.min() + 2 * step))[0]
        cand = cand[np.argsort(d[cand])][:16]
        best = (np.inf, np.nan)

        def f(x, q=q):
            e = diff(q, r(np.array([x]))[0])
            return float(e @ e)

        for j in cand:
            lo, hi = s[j] - ds, s[j] + ds
            if not closed:
                lo, hi = max(lo, s0), min(hi, s1)
            res = minimize_scalar(f, bounds=(lo, hi), method="bounded", options={"xatol": 1e-13})
            for x in (res.x, lo, hi):
                fx = f(x)
                if fx < best[0]:
                    best = (fx, x)
        out_d[i], out_s[i] = np.sqrt(best[0]), best[1]
    return out_d, out_s


def segment_distances(V, closed, P):
    """Exact distance from each query to each segment, shape (m, n_segments)."""
    A = V
    B = np.roll(V, -1, axis=0) if closed else V[1:]
    A = A if closed else V[:-1]
    AB = B - A
    AP = P[:, None, :] - A[None, :, :]
    u = np.clip(np.sum(AP * AB, axis=-1) / np.sum(AB * AB, axis=-1), 0.0, 1.0)
    foot = A[None] + u[..., None] * AB[None]
    return np.linalg.norm(P[:, None, :] - foot, axis=-1)


def queries(curve, rng, n_box=40, n_near=12, n_far=6):
    """Query points anywhere: in the bounding box (inside and outside), near, and far."""
    pts = curve.sample(512)[1]
    lo, hi = pts.min(axis=0), pts.max(axis=0)
    ext = float(np.linalg.norm(hi - lo))
    n = curve.dim
    box = rng.uniform(lo - 0.25 * ext, hi + 0.25 * ext, size=(n_box, n))
    near = pts[rng.integers(0, len(pts), n_near)] + 1e-3 * ext * rng.normal(size=(n_near, n))
    far = rng.normal(size=(n_far, n)) * 100.0 * ext
    return np.vstack([box, near, far]), ext


def check_record(curve, cp: ClosestPoint, P, ext):
    """Internal consistency of a record: point on the curve, D = p - x*, |D|, unit T."""
    np.testing.assert_allclose(cp.point, curve.point(cp.s), rtol=0, atol=ON_CURVE_ATOL * ext)
    np.testing.assert_allclose(cp.vector, P - cp.point, rtol=0, atol=ON_CURVE_ATOL * ext)
    np.testing.assert_allclose(cp.distance, np.linalg.norm(cp.vector, axis=-1), rtol=1e-14)
    np.testing.assert_allclose(np.linalg.norm(cp.tangent, axis=-1), 1.0, rtol=1e-14)
    s0, s1 = curve.interval
    assert np.all((cp.s >= s0) & (cp.s <= s1))


# ------------------------------------------------------------------- global closest
@pytest.mark.parametrize("n", [2, 3, 5])
@pytest.mark.parametrize("closed", [True, False])
def test_closest_parametric_matches_brute_force(n, closed):
    rng = np.random.default_rng(100 + 10 * n + closed)
    r = fourier_curve(n, seed=n + 7 * closed)
    interval = (0.0, TWO_PI) if closed else (0.4, 4.1)
    c = Parametric(lambda s: r(s), interval, closed)  # no derivatives: finite differences
    P, ext = queries(c, rng)
    cp = c.closest(P)
    d_bf, _ = brute_closest(r, interval, closed, P)
    np.testing.assert_allclose(cp.distance, d_bf, rtol=0, atol=PARAM_RTOL * ext)
    check_record(c, cp, P, ext)
    # Lemma 2 (3.13): T* is orthogonal to D at an interior closest point. The tangent comes from
    # the finite-difference r' (relative error ~1e-13) and s* from Newton: |T.D| ~ 1e-12 D.
    s0, s1 = interval
    interior = (cp.s > s0 + 1e-9) & (cp.s < s1 - 1e-9) if not closed else np.ones(len(P), bool)
    dot = np.abs(np.sum(cp.tangent * cp.vector, axis=-1))
    assert np.all(dot[interior] <= 1e-9 * np.maximum(cp.distance[interior], ext))


def test_closest_parametric_with_analytic_derivatives_matches_brute_force():
    rng = np.random.default_rng(3)
    r = fourier_curve(3, seed=42, harmonics=8)
    c = Parametric(lambda s: r(s), (0.0, TWO_PI), True, dr=lambda s: r(s, 1),
                   d2r=lambda s: r(s, 2), d3r=lambda s: r(s, 3))
    P, ext = queries(c, rng)
    d_bf, _ = brute_closest(r, (0.0, TWO_PI), True, P)
    np.testing.assert_allclose(c.closest(P).distance, d_bf, rtol=0, atol=PARAM_RTOL * ext)


@pytest.mark.parametrize("closed", [True, False])
@pytest.mark.parametrize("n", [2, 3])
def test_closest_spline_matches_brute_force(closed, n):
    rng = np.random.default_rng(7 + n + 3 * closed)
    W = rng.uniform(-2.0, 2.0, size=(9, n))
    c = Spline.through(W, closed)
    P, ext = queries(c, rng)
    cp = c.closest(P)
    d_bf, _ = brute_closest(lambda s: c.point(s), c.interval, closed, P)
    np.testing.assert_allclose(cp.distance, d_bf, rtol=0, atol=PARAM_RTOL * ext)
    check_record(c, cp, P, ext)


@pytest.mark.parametrize("closed", [True, False])
@pytest.mark.parametrize("n", [2, 3])
def test_closest_polyline_exact(closed, n):
    rng = np.random.default_rng(11 + n + 5 * closed)
    V = np.cumsum(rng.normal(size=(60, n)), axis=0)
    c = Polyline.from_points(V, closed)
    P, ext = queries(c, rng, n_box=200)
    cp = c.closest(P)
    D = segment_distances(c.vertices, closed, P)
    np.testing.assert_allclose(cp.distance, D.min(axis=1), rtol=0, atol=POLY_RTOL * ext)
    check_record(c, cp, P, ext)


def test_closest_ellipse_inside_near_the_evolute():
    # Points near the centres of curvature, where the distance is flattest along the curve
    # (f'' = |r'|^2 (1 - kappa D) -> 0): the polyline stage's candidate can be far from the
    # minimizer, which the refinement must still reach.
    rng = np.random.default_rng(5)
    e = curves.named("ellipse", a=3.0, b=1.0)
    s = rng.uniform(0.0, TWO_PI, 150)
    _, N, kappa = e.frenet(s)
    P = e.point(s) + N / kappa[:, None] * rng.uniform(0.95, 1.05, (150, 1))
    P = np.vstack([P, rng.uniform([-3.0, -1.0], [3.0, 1.0], (50, 2))])
    d_bf, _ = brute_closest(lambda x: np.c_[3.0 * np.cos(x), np.sin(x)], (0.0, TWO_PI), True, P)
    np.testing.assert_allclose(e.closest(P).distance, d_bf, rtol=0, atol=PARAM_RTOL * 6.3)


def test_circle_centre_has_many_minimizers():
    R, n_vert = 1.7, 400
    th = np.linspace(0.0, TWO_PI, n_vert, endpoint=False)
    # Circle: every point is at R. Polyline through n points of it: every segment's midpoint
    # is at the inscribed radius R cos(pi / n). Both to rounding.
    cases = ((curves.named("circle", radius=R), R),
             (Polyline.from_points(R * np.c_[np.cos(th), np.sin(th)], True),
              R * np.cos(np.pi / n_vert)))
    for c, dist in cases:
        cp = c.closest([0.0, 0.0])
        assert not cp.unique
        np.testing.assert_allclose(cp.distance, dist, rtol=1e-12)
        cand = cp.candidates[np.isfinite(cp.candidates)]
        assert len(cand) >= 2
        # The candidates are minimizers: each is at that distance from the centre.
        np.testing.assert_allclose(np.linalg.norm(c.point(cand), axis=-1), dist, rtol=1e-12)


def test_circle_exact_closest_point_and_uniqueness_near_centre():
    # Analytic oracle: x* = R p / |p|, D = R - |p| inside, |p| - R outside, unique off the centre.
    R = 2.0
    c = curves.named("circle", radius=R)
    rng = np.random.default_rng(9)
    ang = rng.uniform(0.0, TWO_PI, 300)
    rad = np.concatenate([np.geomspace(1e-7, 1.9, 150), np.geomspace(2.1, 1e7, 150)])
    P = rad[:, None] * np.c_[np.cos(ang), np.sin(ang)]
    cp = c.closest(P)
    # Distances to rounding of |p| (relative 1e-15, 1e7 at most far away).
    np.testing.assert_allclose(cp.distance, np.abs(rad - R), rtol=1e-12, atol=1e-12)
    # The angle of s*: f' = -r'.(p - r) carries rounding ~eps R^2 and f'' = R |p|, so the
    # angle is known to ~eps R / |p| (4e-16 / |p|; 1.6e-9 measured at |p| = 1e-7): 1e-13 / |p|
    # leaves a margin of ~100.
    err = np.abs(np.angle(np.exp(1j * (cp.s - ang))))
    assert np.all(err <= 1e-13 / np.minimum(rad, 1.0) + 1e-13)
    assert np.all(cp.unique)


def test_ellipse_major_axis_inside_has_two_minimizers():
    # On the major axis between the centre and the evolute's cusp (a - b^2/a), the two points
    # symmetric about the axis are equally close; off the axis, one is closer.
    a, b = 2.0, 1.0
    e = curves.named("ellipse", a=a, b=b)
    x = np.linspace(-0.6, 0.6, 7) * (a - b * b / a)
    cp = e.closest(np.c_[x, np.zeros_like(x)])
    assert not np.any(cp.unique)
    s1, s2 = cp.candidates[:, 0], cp.candidates[:, 1]
    # Symmetric pair s and 2 pi - s; Newton gives each to ~1e-12.
    np.testing.assert_allclose(np.mod(s1 + s2, TWO_PI) * np.mod(-(s1 + s2), TWO_PI), 0.0,
                               atol=1e-9)
    off = e.closest(np.c_[x, np.full_like(x, 1e-3)])
    assert np.all(off.unique)


# ------------------------------------------------------------ local geometry (frenet)
def test_frenet_circle_ellipse_helix_match_formulas():
    s = np.linspace(0.0, TWO_PI, 37)
    # Circle of radius R: kappa = 1/R, T = (-sin, cos), N = -(cos, sin).
    R = 2.5
    T, N, k = curves.named("circle", radius=R).frenet(s)
    np.testing.assert_allclose(k, 1.0 / R, rtol=1e-13)  # analytic derivatives: rounding
    np.testing.assert_allclose(T, np.c_[-np.sin(s), np.cos(s)], atol=1e-14)
    np.testing.assert_allclose(N, -np.c_[np.cos(s), np.sin(s)], atol=1e-14)
    # Ellipse [a cos, b sin]: kappa = ab / (a^2 sin^2 + b^2 cos^2)^(3/2).
    a, b = 3.0, 1.2
    T, N, k = curves.named("ellipse", a=a, b=b).frenet(s)
    np.testing.assert_allclose(k, a * b / (a**2 * np.sin(s) ** 2 + b**2 * np.cos(s) ** 2) ** 1.5,
                               rtol=1e-12)
    # Helix [R cos, R sin, c s] given without derivatives (finite differences): kappa =
    # R / (R^2 + c^2), T = (-R sin, R cos, c) / sqrt(R^2 + c^2), N = -(cos, sin, 0). The
    # second-derivative stencil is accurate to ~1e-11 relative on such a curve.
    R, cz = 1.5, 0.4
    helix = Parametric(lambda x: np.c_[R * np.cos(x), R * np.sin(x), cz * x], (0.0, 12.0), False)
    T, N, k = helix.frenet(s)
    np.testing.assert_allclose(k, R / (R**2 + cz**2), rtol=1e-9)
    np.testing.assert_allclose(T, np.c_[-R * np.sin(s), R * np.cos(s), np.full_like(s, cz)]
                               / np.hypot(R, cz), atol=1e-11)
    np.testing.assert_allclose(N, -np.c_[np.cos(s), np.sin(s), np.zeros_like(s)], atol=1e-9)


@pytest.mark.parametrize("name", ["knot", "ripple_circle", "eight", "lemniscate", "trefoil"])
def test_frenet_named_curves_match_cross_product_formula(name):
    # kappa = |r' x r''| / |r'|^3 (via the Gram determinant in any dimension), with r', r''
    # from central differences of r at a step of 1e-4 (error ~1e-8 relative), independent of
    # the library's derivatives.
    c = curves.named(name)
    s = np.linspace(0.1, TWO_PI - 0.1, 53)
    h = 1e-4
    r = c.point
    d1 = (r(s + h) - r(s - h)) / (2 * h)
    d2 = (r(s + h) - 2 * r(s) + r(s - h)) / h**2
    gram = np.sum(d1 * d1, -1) * np.sum(d2 * d2, -1) - np.sum(d1 * d2, -1) ** 2
    kappa = np.sqrt(np.maximum(gram, 0.0)) / np.sum(d1 * d1, -1) ** 1.5
    T, N, k = c.frenet(s)
    np.testing.assert_allclose(k, kappa, rtol=1e-5, atol=1e-8)  # FD h^2 error on r''
    np.testing.assert_allclose(np.sum(T * N, -1), 0.0, atol=1e-12)  # N is made orthogonal
    np.testing.assert_allclose(T, d1 / np.linalg.norm(d1, axis=-1, keepdims=True), atol=1e-7)


def test_finite_difference_derivatives_match_analytic():
    # The stencils of Parametric (8th, 10th, 6th order) against the analytic derivatives of a
    # Fourier curve with 8 harmonics: measured errors 1e-13, 5e-12, 1e-8 relative to the
    # largest value; the tolerances leave a factor ~10-100.
    r = fourier_curve(3, seed=1, harmonics=8)
    c = Parametric(lambda s: r(s), (0.0, TWO_PI), True)
    s = np.linspace(0.0, TWO_PI, 211)
    out = c.derivatives(s, 0.0, 3)
    for k, tol in ((1, 1e-11), (2, 1e-9), (3, 1e-6)):
        exact = r(s, k)
        err = np.max(np.abs(out[k] - exact)) / np.max(np.abs(exact))
        assert err <= tol, (k, err)


def test_tangent_orthogonal_to_distance_vector_on_named_curves():
    # Lemma 2, (3.13): T* . D = 0 at the closest point (interior minimizer of a closed curve).
    rng = np.random.default_rng(21)
    for name in ("knot", "ripple_circle", "saddle", "espcopter"):
        c = curves.named(name)
        P, ext = queries(c, rng)
        for t in (0.0, 13.0):
            cp = c.closest(P, t)
            # Newton converges to |f'| at rounding: |T.D| <= ~1e-14 ext; 1e-10 leaves margin.
            assert np.max(np.abs(np.sum(cp.tangent * cp.vector, -1))) <= 1e-10 * ext


def test_polyline_vertex_tangent_is_orthogonal_to_D_and_ends_keep_the_segment():
    V = np.array([[0.0, 0.0], [1.0, 0.0], [1.0, 1.0], [0.0, 1.0]])
    c = Polyline.from_points(V, closed=False)
    # Outside the convex corner at (1, 0): the closest point is the vertex, the tangent is the
    # rounded corner's, orthogonal to D (bisecting the two directions).
    cp = c.closest([1.5, -0.5])
    np.testing.assert_allclose(cp.point, [1.0, 0.0], atol=1e-15)
    np.testing.assert_allclose(cp.tangent, [np.sqrt(0.5), np.sqrt(0.5)], atol=1e-15)
    assert abs(float(cp.tangent @ cp.vector)) <= 1e-15
    # Beyond the open start (0, 0): the closest point is the end, the tangent the first
    # segment's direction (not made orthogonal to D, which points away from the end).
    cp = c.closest([-1.0, -2.0])
    np.testing.assert_allclose(cp.point, [0.0, 0.0], atol=1e-15)
    np.testing.assert_allclose(cp.tangent, [1.0, 0.0], atol=1e-15)
    cp = c.closest([-1.0, 3.0])  # beyond the end (0, 1): the last segment's direction
    np.testing.assert_allclose(cp.tangent, [-1.0, 0.0], atol=1e-15)
    # Exactly on a corner vertex: the mean direction.
    np.testing.assert_allclose(c.closest([1.0, 1.0]).tangent, [-np.sqrt(0.5), np.sqrt(0.5)],
                               atol=1e-15)


# ----------------------------------------------------------------------------- reach
@pytest.mark.parametrize("a,b", [(2.0, 1.2), (3.0, 1.0), (1.5, 1.4), (5.0, 0.5), (1.0, 2.0)])
def test_reach_ellipse(a, b):
    # Reach of an ellipse with semi-axes a, b: the smallest radius of curvature min(a, b)^2 /
    # max(a, b) (its double normals, the axes, are longer than twice that). The largest
    # curvature is refined by Brent to 1e-12 in s, where kappa is flat: rounding remains.
    e = curves.named("ellipse", a=a, b=b)
    lo, hi = min(a, b), max(a, b)
    np.testing.assert_allclose(e.reach(), lo * lo / hi, rtol=1e-10)


def test_reach_circle_trefoil_eight_and_polyline_circle():
    # Circle: every pair gives Federer's ratio R; rounding of the pair refinement ~1e-11.
    np.testing.assert_allclose(curves.named("circle", radius=2.5).reach(), 2.5, rtol=1e-9)
    # Self-intersecting curves: reach 0.
    assert curves.named("trefoil").reach() == 0.0
    assert curves.named("lemniscate").reach() == 0.0
    # The 3D eight [c1 cos, c2 sin 2s, h0 + c3 sin]: its strands cross in the xy projection at
    # s = pi/2, 3 pi/2, with z = h0 +- c3: a double normal of length 2 c3, shorter than twice
    # the smallest radius of curvature (1.299 with the defaults), so the reach is c3.
    for c3 in (1.0, 0.6):
        eight = curves.named("eight", c3=c3)
        assert 1.0 / eight.max_curvature() > c3
        np.testing.assert_allclose(eight.reach(), c3, rtol=1e-9)
    # A polyline through 500 points of a circle: the smooth curve it samples has reach R; the
    # discrete curvature and the vertex tangents are exact for equally spaced circle points.
    th = np.linspace(0.0, TWO_PI, 500, endpoint=False)
    poly = Polyline.from_points(2.0 * np.c_[np.cos(th), np.sin(th)], True)
    np.testing.assert_allclose(poly.reach(), 2.0, rtol=1e-3)  # chord vs arc, (pi/500)^2 / 6


def test_reach_bottleneck_of_a_waisted_curve():
    # An ellipse-like curve pinched at x = 0 by a smooth bump: r = (3 cos s, sin s (1 - 0.7
    # exp(-(x / 0.8)^2))). By symmetry its narrowest double normal joins (0, +-0.3), half
    # length 0.3, while its radii of curvature stay above that: the bottleneck (a local
    # minimum of the pair distance, not the curvature) sets the reach.
    def r(s):
        s = np.asarray(s, dtype=float)
        x = 3.0 * np.cos(s)
        y = np.sin(s) * (1.0 - 0.7 * np.exp(-((x / 0.8) ** 2)))
        return np.c_[x, y]

    c = Parametric(r, (0.0, TWO_PI), True)
    assert 1.0 / c.max_curvature() > 0.3
    np.testing.assert_allclose(c.reach(), 0.3, rtol=1e-8)  # Nelder-Mead on the pair, 1e-10 in s


# ------------------------------------------------------------------------ lengths
def test_length_circle_ellipse_and_arc_length_round_trip():
    R = 1.3
    # Gauss-Legendre (5 points) on 2048 intervals of a smooth periodic integrand: rounding.
    np.testing.assert_allclose(curves.named("circle", radius=R).length(), TWO_PI * R, rtol=1e-13)
    for a, b in ((2.0, 1.2), (1.0, 3.0), (8.0, 12.0)):
        big, small = max(a, b), min(a, b)
        exact = 4.0 * big * ellipe(1.0 - (small / big) ** 2)
        np.testing.assert_allclose(curves.named("ellipse", a=a, b=b).length(), exact, rtol=1e-12)
    knot = curves.named("knot")
    s = np.linspace(0.0, TWO_PI, 23)

    def speed(x):
        return float(np.linalg.norm(knot.derivatives(np.array([x]), 0.0, 1)[1][0]))

    ref = np.array([quad(speed, 0.0, x, epsabs=1e-13, epsrel=1e-13, limit=200)[0] for x in s])
    np.testing.assert_allclose(knot.arc_length(s), ref, rtol=1e-11, atol=1e-11)  # quad's
    ell = np.linspace(0.0, knot.length(), 41)
    s_of = knot.parameter_at_length(ell)
    np.testing.assert_allclose(knot.arc_length(s_of), ell, rtol=0, atol=1e-10)  # Newton
    # Arc-length reparametrization: unit speed in ell (central difference, h^2 error ~1e-9).
    h = 1e-4
    mid = ell[1:-1]
    v = (knot.point(knot.parameter_at_length(mid + h)) -
         knot.point(knot.parameter_at_length(mid - h))) / (2 * h)
    np.testing.assert_allclose(np.linalg.norm(v, axis=-1), 1.0, atol=1e-7)
    with pytest.raises(ValueError, match="`ell`"):
        knot.parameter_at_length(knot.length() * 1.01)


def test_polyline_length_is_exact():
    rng = np.random.default_rng(2)
    V = rng.normal(size=(30, 3))
    for closed in (True, False):
        c = Polyline.from_points(V, closed)
        edges = np.diff(np.vstack([V, V[:1]]) if closed else V, axis=0)
        np.testing.assert_allclose(c.length(), np.linalg.norm(edges, axis=-1).sum(), rtol=1e-14)
        np.testing.assert_allclose(c.parameter_at_length([0.0, 1.0]), [0.0, 1.0])


# ------------------------------------------------------------------ local queries
@pytest.mark.parametrize("name,s_cross", [("lemniscate", np.pi / 2), ("trefoil", np.pi)])
def test_closest_local_keeps_the_branch_at_a_self_intersection(name, s_cross):
    c = curves.named(name)
    s_path = s_cross + np.linspace(-0.3, 0.3, 61)
    _, N, _ = c.frenet(s_path)
    P = c.point(s_path) + 0.02 * N  # a robot slightly off the branch, crossing the junction
    s = s_path[0]
    got = []
    for p in P:
        cp = c.closest_local(p, s)
        s = float(cp.s)
        got.append(s)
    got = np.array(got)
    # The warm start stays on the branch: s follows the path parameter (offset 0.02 along the
    # normal moves s* by O(0.02 kappa') at most).
    assert np.max(np.abs(got - s_path)) < 0.05
    # The global search leaves the branch near the crossing (so the test can fail).
    glob = c.closest(P).s
    assert np.max(np.abs(np.angle(np.exp(1j * (glob - s_path))))) > 0.5


def window_distance(c, kind, r, window, p):
    """Brute-force distance from ``p`` to the part of ``c`` with ``s`` in ``window``."""
    if kind == "parametric":
        return float(brute_closest(r, window, False, p[None, :], n_dense=20_000)[0][0])
    # Polyline: the vertices inside the window and its two end points, exact segments.
    a, b = window
    L = c.length()
    cum = np.concatenate([[0.0], np.cumsum(np.linalg.norm(
        np.diff(np.vstack([c.vertices, c.vertices[:1]]), axis=0), axis=-1))])[:-1]
    inside = np.concatenate([cum + k * L for k in (-1, 0, 1)])
    inside = np.sort(inside[(inside > a) & (inside < b)])
    V = c.point(np.concatenate([[a], inside, [b]]))
    return float(segment_distances(V, False, p[None, :]).min())


@pytest.mark.parametrize("kind", ["parametric", "polyline"])
def test_closest_local_matches_brute_force_in_the_window(kind):
    rng = np.random.default_rng(31)
    if kind == "parametric":
        c = curves.named("trefoil")
        r = c.point
        atol = PARAM_RTOL * 4.0
    else:
        th = np.linspace(0.0, TWO_PI, 700, endpoint=False)
        c = Polyline.from_points(np.c_[np.cos(th) + np.cos(2 * th), np.sin(th) - np.sin(2 * th)],
                                 True)
        r = c.point
        atol = 1e-12
    span = c.interval[1] - c.interval[0]
    w = 0.4 if kind == "parametric" else 0.4 * span / TWO_PI
    P = rng.uniform(-2.2, 2.2, size=(30, 2))
    s_prev = rng.uniform(*c.interval, size=30)
    cp = c.closest_local(P, s_prev, window=w)
    # The search covers the window, made of whole samples (parametric) or segments (polyline):
    # at most two more on each side.
    if kind == "parametric":
        ds = span / c.samples
    else:
        V = np.vstack([c.vertices, c.vertices[:1]])
        ds = float(np.max(np.linalg.norm(np.diff(V, axis=0), axis=-1)))
    for i in range(len(P)):
        # Brute force over the nominal window and over it widened by those extra pieces: the
        # result lies between the two.
        inner = (s_prev[i] - w, s_prev[i] + w)
        outer = (s_prev[i] - w - 2 * ds, s_prev[i] + w + 2 * ds)
        d_in, d_out = (window_distance(c, kind, r, win, P[i]) for win in (inner, outer))
        assert d_out - atol <= cp.distance[i] <= d_in + atol
        gap = np.abs(np.angle(np.exp(1j * (cp.s[i] - s_prev[i]) * TWO_PI / span))) * span / TWO_PI
        assert gap <= w + 2 * ds


def test_closest_near_stays_on_branch():
    c = curves.named("lemniscate")
    p = np.array([0.02, 0.05])  # near the crossing (s = pi/2, 3 pi/2): both branches close
    found = []
    for s_guess in (np.pi / 2 + 0.01, 3 * np.pi / 2 - 0.01):
        cp = c.closest_near(p, s_guess, window=0.1)
        assert abs(float(cp.s) - s_guess) < 0.05
        # A minimizer of the branch: T . D = 0 (Lemma 2) to Newton's rounding.
        assert abs(float(cp.tangent @ cp.vector)) < 1e-12
        found.append(float(cp.distance))
    d_bf, _ = brute_closest(c.point, (0.0, TWO_PI), True, p[None, :])
    np.testing.assert_allclose(min(found), d_bf[0], atol=1e-12)  # one branch is the global
    assert max(found) > d_bf[0] + 1e-3  # the other is not: each call kept its branch
    # The default window is two samples: the result is the best point within it.
    cp = c.closest_near(p, np.pi / 2 + 0.01)
    ds = TWO_PI / c.samples
    assert abs(float(cp.s) - (np.pi / 2 + 0.01)) <= 2 * ds + 1e-15


# ------------------------------------------------------------------------- splines
@pytest.mark.parametrize("closed", [True, False])
@pytest.mark.parametrize("degree", [4, 5])
def test_spline_through_waypoints_and_continuity(closed, degree):
    rng = np.random.default_rng(50 + degree + closed)
    W = rng.uniform(-3.0, 3.0, size=(8, 3))
    c = Spline.through(W, closed, degree=degree)
    # Passes through the waypoints (interpolation solve: rounding of ~1e-13).
    np.testing.assert_allclose(c.point(c.sites), W, atol=1e-11)
    assert np.all(np.diff(c.sites) > 0)
    np.testing.assert_allclose(c.closest(W).distance, 0.0, atol=1e-9)
    # C^(degree - 1): derivatives up to 3 agree from left and right at every interior knot;
    # the next one (degree 4 for a quintic) from one-sided difference quotients of d3.
    assert c.degree == degree
    knots = c.breakpoints
    assert len(knots) >= len(W) - 2
    e = 1e-9
    for k in range(4):
        left = c.derivatives(knots - e, 0.0, 3)[k]
        right = c.derivatives(knots + e, 0.0, 3)[k]
        scale = np.max(np.abs(c.derivatives(c.parameter_grid(400), 0.0, 3)[k]))
        # A jump would be O(scale); continuity leaves the derivative's slope times 2e.
        np.testing.assert_allclose(left, right, atol=1e-6 * scale)
    h = 1e-5
    d3 = lambda x: c.derivatives(x, 0.0, 3)[3]  # noqa: E731
    slope_l = (d3(knots - e) - d3(knots - h)) / (h - e)
    slope_r = (d3(knots + h) - d3(knots + e)) / (h - e)
    d4_scale = np.max(np.abs(slope_l))
    if degree == 5:  # C4: d4 continuous, so the slopes differ by O(h d5)
        np.testing.assert_allclose(slope_l, slope_r, atol=1e-3 * d4_scale)
    else:  # a quartic is only C3: d4 jumps at the knots (so the check above can fail)
        assert np.max(np.abs(slope_l - slope_r)) > 1e-2 * d4_scale
    if closed:  # periodic closure: r and its derivatives agree at both ends
        s0, s1 = c.interval
        a = c.derivatives(np.array([s0]), 0.0, 3)
        b = c.derivatives(np.array([s1 - 1e-12]), 0.0, 3)
        for k in range(4):
            np.testing.assert_allclose(a[k], b[k], atol=1e-8 * max(1.0, np.abs(a[k]).max()))


def test_spline_two_waypoints_is_the_segment():
    c = Spline.through([[0.0, 0.0], [3.0, 4.0]], closed=False)
    np.testing.assert_allclose(c.length(), 5.0, rtol=1e-12)
    np.testing.assert_allclose(c.curvature(c.parameter_grid(50)), 0.0, atol=1e-9)


# ---------------------------------------------------------------- polyline building
def test_polyline_from_points_cleans_densifies_and_smooths():
    P = np.array([[0.0, 0.0], [0.0, 0.0], [1.0, 0.0], [1.0, 0.0], [1.0, 1.0], [0.0, 0.0]])
    open_ = Polyline.from_points(P, closed=False)
    np.testing.assert_array_equal(open_.vertices, P[[0, 2, 4, 5]])  # repeats removed
    closed = Polyline.from_points(P, closed=True)
    np.testing.assert_array_equal(closed.vertices, P[[0, 2, 4]])  # and the closing repeat
    dense = Polyline.from_points(P, closed=True, densify=0.1)
    seg = np.linalg.norm(np.diff(np.vstack([dense.vertices, dense.vertices[:1]]), axis=0),
                         axis=-1)
    assert seg.max() <= 0.1 + 1e-15
    np.testing.assert_allclose(dense.length(), closed.length(), rtol=1e-14)  # same shape
    np.testing.assert_allclose(dense.closest(closed.vertices).distance, 0.0, atol=1e-15)
    smooth_open = Polyline.from_points(P, closed=False, densify=0.05, smooth=20)
    np.testing.assert_array_equal(smooth_open.vertices[[0, -1]], P[[0, 5]])  # ends stay
    assert smooth_open.length() < open_.length()  # a smoothed corner is a shortcut
    smooth = Polyline.from_points(P, closed=True, densify=0.05, smooth=80)
    fine = Polyline.from_points(P, closed=True, densify=0.05)
    assert smooth.max_curvature() < 0.5 * fine.max_curvature()  # corners rounded


# --------------------------------------------------------------------- bad inputs
def test_bad_query_points():
    c = curves.named("circle")
    with pytest.raises(ValueError, match=r"Expected `p` to have shape \(\.\.\., 2\), got \(3,\)"):
        c.closest([1.0, 2.0, 3.0])
    for bad in (np.nan, np.inf, -np.inf):
        with pytest.raises(ValueError, match="Expected `p` to contain only finite values"):
            c.closest([[1.0, bad], [0.0, 0.0]])
    with pytest.raises(ValueError, match="`p`"):
        Polyline.from_points([[0, 0], [1, 0]], False).closest([1.0, np.nan])
    with pytest.raises(ValueError, match="`s_previous`"):
        c.closest_local([1.0, 2.0], np.nan)
    with pytest.raises(ValueError, match="`s_previous`"):
        c.closest_local(np.zeros((4, 2)), np.zeros(3))
    with pytest.raises(ValueError, match="`t`"):
        c.closest([1.0, 2.0], t=np.nan)
    with pytest.raises(ValueError, match="`unique_rtol`"):
        c.closest([1.0, 2.0], unique_rtol=-1.0)


def test_bad_polyline_points():
    with pytest.raises(ValueError, match="Expected `points` to contain at least 2 distinct"):
        Polyline.from_points([[1.0, 1.0], [1.0, 1.0]], False)
    with pytest.raises(ValueError, match="Expected `points` to contain at least 2 distinct"):
        Polyline.from_points(np.ones((5, 3)), True)  # a closed polyline whose points coincide
    with pytest.raises(ValueError, match="at least 3 distinct points for a closed"):
        Polyline.from_points([[0.0, 0.0], [1.0, 0.0], [0.0, 0.0]], True)
    with pytest.raises(ValueError, match="Expected `points` to have shape"):
        Polyline.from_points([[0.0], [1.0]], False)
    with pytest.raises(ValueError, match="Expected `points` to contain only finite"):
        Polyline.from_points([[0.0, 0.0], [np.nan, 1.0]], False)
    with pytest.raises(ValueError, match="`densify`"):
        Polyline.from_points([[0.0, 0.0], [1.0, 1.0]], False, densify=0.0)
    with pytest.raises(ValueError, match="`smooth`"):
        Polyline.from_points([[0.0, 0.0], [1.0, 1.0]], False, smooth=-1)


def test_bad_parametric():
    circle = lambda s: np.c_[np.cos(s), np.sin(s)]  # noqa: E731
    with pytest.raises(ValueError, match=r"Expected `interval` to have start < end"):
        Parametric(circle, (1.0, 1.0), False)
    with pytest.raises(ValueError, match=r"Expected `interval` to have start < end"):
        Parametric(circle, (2.0, 1.0), False)
    with pytest.raises(ValueError, match=r"Expected `r` to satisfy r\(s0\) = r\(s1\)"):
        Parametric(circle, (0.0, 3.0), True)
    with pytest.raises(ValueError, match=r"Expected `r` to map s of shape \(m,\)"):
        Parametric(lambda s: np.cos(s), (0.0, 1.0), False)  # (m,) instead of (m, n)
    with pytest.raises(ValueError, match=r"Expected `r` to map s of shape \(m,\)"):
        Parametric(lambda s: np.vstack([np.cos(s), np.sin(s)]), (0.0, 1.0), False)  # (n, m)
    with pytest.raises(ValueError, match="Expected `r` to return points of dimension n >= 2"):
        Parametric(lambda s: s[:, None], (0.0, 1.0), False)
    with pytest.raises(ValueError, match="Expected `r` to return finite values"):
        Parametric(lambda s: np.c_[np.where(s > 0.5, np.nan, s), s], (0.0, 1.0), False)
    with pytest.raises(ValueError, match=r"Expected `dr` to map s of shape \(m,\) to an array "
                                         r"of shape \(m, 2\)"):
        Parametric(circle, (0.0, TWO_PI), True, dr=lambda s: np.c_[s, s, s])
    with pytest.raises(ValueError, match="Expected `r` to be a callable"):
        Parametric(3.0, (0.0, 1.0), False)
    with pytest.raises(ValueError, match="Expected `r` to describe a curve of non-zero length"):
        Parametric(lambda s: np.zeros((len(s), 2)), (0.0, 1.0), False)


def test_bad_named_and_spline():
    with pytest.raises(TypeError, match="circel"):
        curves.named("circel")
    with pytest.raises(TypeError, match="`radios`"):
        curves.named("circle", radios=2.0)
    with pytest.raises(TypeError, match="`size`"):
        curves.named("letter_U", size=2.0)
    with pytest.raises(ValueError, match="radius"):
        curves.named("circle", radius=-1.0)
    with pytest.raises(ValueError, match="`waypoints`"):
        Spline.through([[0.0, 0.0], [1.0, np.inf], [2.0, 0.0]], False)
    with pytest.raises(ValueError, match="Expected `waypoints` to contain at least 3 distinct"):
        Spline.through([[0.0, 0.0], [1.0, 1.0]], True)
    with pytest.raises(TypeError, match="'chordal'"):
        Spline.through([[0.0, 0.0], [1.0, 1.0], [2.0, 0.0]], False, parametrization="chordal")
    with pytest.raises(ValueError, match="`degree`"):
        Spline.through([[0.0, 0.0], [1.0, 1.0], [2.0, 0.0]], False, degree=3)
    assert "5.2" in curves.describe("knot") and "scale=1" in curves.describe("knot")


# --------------------------------------------------------------------- batch rule
def _curves_for_batch():
    th = np.linspace(0.0, TWO_PI, 100, endpoint=False)
    return [
        curves.named("knot"),
        Polyline.from_points(np.c_[np.cos(th), np.sin(2 * th), 0.3 * th], False),
        Spline.through(np.random.default_rng(0).normal(size=(6, 3)), True),
    ]


@pytest.mark.parametrize("curve", _curves_for_batch(), ids=["parametric", "polyline", "spline"])
def test_batch_rule(curve):
    rng = np.random.default_rng(8)
    P = rng.uniform(-3.0, 3.0, size=(2, 3, 3))
    batch = curve.closest(P)
    assert batch.s.shape == (2, 3) and batch.point.shape == (2, 3, 3)
    assert batch.unique.shape == (2, 3) and batch.candidates.shape[:2] == (2, 3)
    one = curve.closest(P[1, 2])
    for f in ("s", "distance", "unique"):
        assert np.shape(getattr(one, f)) == ()
    assert one.point.shape == (3,) and one.tangent.shape == (3,)
    for i in range(2):
        for j in range(3):
            single = curve.closest(P[i, j])
            for f in ("s", "point", "vector", "distance", "tangent", "unique"):
                np.testing.assert_array_equal(getattr(single, f), getattr(batch, f)[i, j])
    local = curve.closest_local(P, batch.s)  # s_previous of shape (2, 3)
    assert local.s.shape == (2, 3)
    np.testing.assert_allclose(curve.closest_local(P[0, 0], float(batch.s[0, 0])).s,
                               local.s[0, 0], rtol=0, atol=0)
    near = curve.closest_near(P, batch.s)
    assert near.distance.shape == (2, 3)
    np.testing.assert_allclose(near.distance, batch.distance, rtol=1e-12)  # same minimizer
    empty = curve.closest(np.zeros((0, 3)))
    assert empty.s.shape == (0,) and empty.point.shape == (0, 3)


# ------------------------------------------------------------------ the public protocol
def test_named_curves_carry_their_spec_and_parameters():
    from vfnav.curves._library import CURVES

    c = curves.named("knot", scale=2.0)
    assert isinstance(c, curves.NamedCurve) and isinstance(c, Parametric)
    assert c.name == "knot" and c.spec is CURVES["knot"]
    assert dict(c.params) == {**CURVES["knot"].defaults, "scale": 2.0}
    code, values = c.formula
    assert code == CURVES["knot"].code and values == CURVES["knot"].values({"scale": 2.0})
    # Its derivatives are the spec's formulas with these parameters (the same function: the
    # same bits).
    s = np.linspace(0.0, 2.0 * np.pi, 11)
    for got, want in zip(c.derivatives(s, 0.0, 3), (CURVES["knot"].r(s, 0.0, c.params),
                                                    CURVES["knot"].dr(s, 0.0, c.params),
                                                    CURVES["knot"].d2r(s, 0.0, c.params),
                                                    CURVES["knot"].d3r(s, 0.0, c.params)),
                         strict=True):
        np.testing.assert_array_equal(got, want)
    with pytest.raises(TypeError, match="`radius`"):
        curves.named("knot", radius=1.0)


def test_evaluate_is_derivatives_on_wrapped_parameters_of_any_shape():
    c = curves.named("knot")
    s = np.array([[-1.0, 0.5, 7.0], [2.0, 3.0, 12.0]])
    out = c.evaluate(s, 0.0, 2)
    flat = c.derivatives(c.wrap(s.reshape(-1)), 0.0, 2)
    assert len(out) == 3
    for got, want in zip(out, flat, strict=True):
        assert got.shape == (2, 3, 3)
        np.testing.assert_array_equal(got.reshape(-1, 3), want)


def test_polyline_geometry_is_a_frozen_record_of_its_arrays():
    import dataclasses

    pts = np.c_[np.cos(np.linspace(0, 6, 40)), np.sin(np.linspace(0, 6, 40))]
    c = Polyline.from_points(pts, closed=False)
    g = c.geometry
    with pytest.raises(dataclasses.FrozenInstanceError):
        g.lengths = g.lengths
    np.testing.assert_array_equal(g.vertices, c.vertices)
    assert g.cumulative[0] == 0.0 and g.cumulative[-1] == c.length()
    # The running sum rounds at the scale of the total length (a few ulps of it).
    np.testing.assert_allclose(np.diff(g.cumulative), g.lengths, rtol=0,
                               atol=4 * np.finfo(float).eps * g.cumulative[-1])
    np.testing.assert_allclose(np.linalg.norm(g.directions, axis=-1), 1.0, rtol=4e-16)  # ulps
    assert g.index.n_segments == len(g.lengths) and g.atol > 0


@pytest.mark.parametrize("kind", ["named", "polyline"])
def test_closest_unchecked_is_closest_on_checked_input(kind):
    c = curves.named("knot")
    if kind == "polyline":
        c = Polyline.from_points(c.sample(300)[1], closed=True)
    p = np.random.default_rng(3).normal(size=(4, 5, 3))
    a, b = c.closest(p), c.closest_unchecked(p, 0.0)
    for name in ("s", "point", "vector", "distance", "tangent", "unique"):
        np.testing.assert_array_equal(getattr(a, name), getattr(b, name))
    assert a.s.shape == (4, 5)
