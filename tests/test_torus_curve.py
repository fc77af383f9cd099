"""Tests of curves on the torus (vfnav.curves.Torus; thesis Appendix B, (B.1)-(B.6)).

Oracles: the replicated curve of (B.1) itself (every copy ``r(s) + k T`` for ``k`` in a box,
dense samples refined by bounded Brent on the plain Euclidean distance to that copy), the
representation of a point by any of its copies, and distances derived by hand for curves
whose closest points are known. Randomness is seeded.
"""

from __future__ import annotations

import itertools

import numpy as np
import pytest
from scipy.optimize import minimize_scalar

from vfnav import VectorField, curves
from vfnav.curves import Parametric, Polyline, Torus

TWO_PI = 2.0 * np.pi

#: Distances against the replicated brute force, relative to the period: the issue's target
#: for parametric curves (both sides are refined minimizers; they agree to rounding).
REPL_RTOL = 1e-9


def replicated_closest(r, interval, closed, periods, P, images=2, n_dense=40_000):
    """(B.1) literally: the closest point over the copies ``r(s) + k T``, ``|k_i| <= images``.

    Dense samples of every copy give, on each copy, the samples that are local minima of the
    distance within two sample steps of the best; each is refined by bounded Brent on the
    Euclidean distance to its copy. Returns distances and the closest points (in the copy's
    coordinates, the x* of (B.6)).
    """
    s0, s1 = interval
    s = np.linspace(s0, s1, n_dense, endpoint=not closed)
    ds = s[1] - s[0]
    R = r(s)
    n = R.shape[1]
    step = float(np.max(np.linalg.norm(np.diff(R, axis=0), axis=-1)))
    shifts = np.array(list(itertools.product(range(-images, images + 1), repeat=n))) * periods
    out_d, out_x = np.empty(len(P)), np.empty_like(P)
    for i, q in enumerate(P):
        d = np.linalg.norm(q[None, None, :] - R[None, :, :] - shifts[:, None, :], axis=-1)
        if closed:
            left, right = np.roll(d, 1, axis=1), np.roll(d, -1, axis=1)
        else:
            inf = np.full((len(shifts), 1), np.inf)
            left = np.concatenate([inf, d[:, :-1]], axis=1)
            right = np.concatenate([d[:, 1:], inf], axis=1)
        ok = (d <= left) & (d <= right) & (d <= d.min() + 2 * step)
        flat = np.flatnonzero(ok)
        flat = flat[np.argsort(d.ravel()[flat])][:12]
        best = (np.inf, None)
        for f_idx in flat:
            k, j = np.unravel_index(f_idx, d.shape)
            shift = shifts[k]

            def f(x, q=q, shift=shift):
                e = q - r(np.array([x]))[0] - shift
                return float(e @ e)

            lo, hi = s[j] - ds, s[j] + ds
            if not closed:
                lo, hi = max(lo, s0), min(hi, s1)
            res = minimize_scalar(f, bounds=(lo, hi), method="bounded", options={"xatol": 1e-13})
            for x in (res.x, lo, hi):
                fx = f(x)
                if fx < best[0]:
                    best = (fx, r(np.array([x]))[0] + shift)
        out_d[i], out_x[i] = np.sqrt(best[0]), best[1]
    return out_d, out_x


def winding_curve(n, seed, turn=TWO_PI):
    """A curve of angles whose first coordinate turns once: r(s1) - r(s0) = (turn, 0, ...)."""
    rng = np.random.default_rng(seed)
    A = rng.normal(size=(3, n)) * 0.4
    k = np.arange(1, 4)

    def r(s):
        s = np.asarray(s, dtype=float)
        out = np.sin(np.outer(s, k)) @ A + np.cos(np.outer(s, k)) @ (0.5 * A[::-1])
        out[:, 0] += s * (turn / TWO_PI)
        return out

    return r


# -------------------------------------------------------------- closest vs (B.1)
@pytest.mark.parametrize("n,periods", [(2, (TWO_PI, TWO_PI)), (2, (2 * TWO_PI, TWO_PI)),
                                       (3, (TWO_PI, TWO_PI, TWO_PI))])
def test_closest_matches_the_replicated_curve(n, periods):
    T = np.array(periods)
    r = winding_curve(n, seed=n, turn=T[0])
    base = Parametric(r, (0.0, TWO_PI), False)  # open in R^n, closed on the torus (winds)
    torus = Torus(base, T)
    assert torus.closed
    rng = np.random.default_rng(40 + n)
    m = 40 if n == 2 else 20
    P = rng.uniform(-np.pi, 3 * np.pi, size=(m, n))
    cp = torus.closest(P)
    d_bf, x_bf = replicated_closest(r, (0.0, TWO_PI), False, T, P,
                                    n_dense=40_000 if n == 2 else 12_000)
    np.testing.assert_allclose(cp.distance, d_bf, rtol=0, atol=REPL_RTOL * T.max())
    # x* of (B.6), the nearest copy: equal to the brute force's wherever the minimizer is
    # well conditioned (all here but near-ties); D = p - x* exactly.
    np.testing.assert_allclose(cp.point + cp.vector, P, rtol=0, atol=1e-13 * T.max())
    close = np.linalg.norm(cp.point - x_bf, axis=-1) < 1e-6
    assert close.mean() > 0.9


def replicated_segments(V, closed, periods, P, images=2):
    """Exact distances from queries to every copy of a polyline (B.1): point to segment."""
    best = np.full(len(P), np.inf)
    for k in itertools.product(range(-images, images + 1), repeat=V.shape[1]):
        Vk = V + periods * np.array(k)
        A, B = (Vk, np.roll(Vk, -1, axis=0)) if closed else (Vk[:-1], Vk[1:])
        AP = P[:, None, :] - A[None]
        u = np.clip(np.sum(AP * (B - A)[None], -1) / np.sum((B - A) ** 2, -1), 0.0, 1.0)
        foot = A[None] + u[..., None] * (B - A)[None]
        best = np.minimum(best, np.linalg.norm(P[:, None, :] - foot, axis=-1).min(axis=1))
    return best


@pytest.mark.parametrize("radius", [1.2, 0.3])
def test_closest_polyline_on_torus_matches_the_replicated_curve(radius):
    # A polygon of angles crossing both seams; with the small one most queries are far on the
    # torus, where the wrapped difference along a segment changes copy.
    th = np.linspace(0.0, TWO_PI, 300, endpoint=False)
    V = np.c_[np.pi + radius * np.cos(th), 0.3 + 1.6 * radius * np.sin(th)]
    base = Polyline.from_points(V, closed=True)
    torus = Torus(base, TWO_PI)
    P = np.random.default_rng(3).uniform(-4.0, 7.0, size=(300, 2))
    cp = torus.closest(P)
    best = replicated_segments(base.vertices, True, TWO_PI, P)
    # Both exact: rounding of coordinates of size ~10.
    np.testing.assert_allclose(cp.distance, best, rtol=0, atol=1e-13)
    np.testing.assert_allclose(cp.point + cp.vector, P, atol=1e-13)
    # The local search in a window holding the global answer finds it again.
    loc = torus.closest_local(P, cp.s, window=0.2)
    np.testing.assert_allclose(loc.distance, cp.distance, rtol=0, atol=1e-13)


def test_polyline_segment_whose_wrapped_difference_changes_copy():
    # One segment (-0.2, 0) -> (0.2, 0) and the query (pi - 0.1, 0.1): seen from the segment's
    # start the query is at x1 - a1 = pi + 0.1 = -pi + 0.1 (wrapped), and along the segment
    # that difference passes -pi and jumps to the other copy. The true closest point is the
    # end (0.2, 0), at |x1 - b1| = pi - 0.3 (the start is at pi - 0.1).
    torus = Torus(Polyline.from_points([[-0.2, 0.0], [0.2, 0.0]], closed=False), TWO_PI)
    cp = torus.closest([np.pi - 0.1, 0.1])
    np.testing.assert_allclose(cp.distance, np.hypot(np.pi - 0.3, 0.1), rtol=1e-15)
    np.testing.assert_allclose(cp.point, [0.2, 0.0], atol=1e-15)
    np.testing.assert_allclose(cp.vector, [np.pi - 0.3, 0.1], atol=1e-15)
    # Midway between the copies of the segment's middle: both ends equally close.
    tie = torus.closest([np.pi, 0.1])
    np.testing.assert_allclose(tie.distance, np.hypot(np.pi - 0.2, 0.1), rtol=1e-15)
    assert not tie.unique
    with pytest.raises(ValueError, match="shorter than half a period"):
        Torus(Polyline.from_points([[0.0, 0.0], [3.5, 0.0]], closed=False), TWO_PI)


def test_open_polyline_closed_on_the_torus():
    # Joint-space samples that wind once in x1 (as the arm adapter builds them): the last
    # vertex is the first shifted by 2 pi; on the torus the polyline is closed.
    th = np.linspace(0.0, TWO_PI, 200)
    V = np.c_[th, 0.8 * np.sin(th) + 0.3 * np.cos(2 * th)]
    base = Polyline.from_points(V, closed=False)
    torus = Torus(base, TWO_PI)
    assert torus.closed
    P = np.random.default_rng(8).uniform(-3.0, 9.0, size=(200, 2))
    cp = torus.closest(P)
    best = replicated_segments(base.vertices, False, TWO_PI, P)
    np.testing.assert_allclose(cp.distance, best, rtol=0, atol=1e-13)  # exact, rounding
    # A window across the seam (s near 0 and near the length) is searched on both sides.
    seam = torus.closest_local(np.array([[0.05, 0.3], [TWO_PI - 0.05, 0.3]]), [0.0, 0.0],
                               window=0.5)
    np.testing.assert_allclose(seam.distance, replicated_segments(
        base.vertices, False, TWO_PI, np.array([[0.05, 0.3], [TWO_PI - 0.05, 0.3]])),
        atol=1e-13)


# --------------------------------------------------------------- the wrapped record
def test_vector_is_the_wrapped_D_and_point_the_nearest_copy():
    base = curves.named("ellipse", a=1.5, b=0.8, center_x=np.pi, center_y=-2.5)
    T = np.array([TWO_PI, TWO_PI])
    torus = Torus(base, T)
    P = np.random.default_rng(5).uniform(-30.0, 30.0, size=(400, 2))
    cp = torus.closest(P)
    # (B.4): every coordinate of D in [-T/2, T/2), |D| the distance.
    assert np.all(cp.vector >= -T / 2) and np.all(cp.vector < T / 2)
    np.testing.assert_allclose(cp.distance, np.linalg.norm(cp.vector, axis=-1), rtol=1e-15)
    # (B.6): x* = r(s*) + k T with integer k, and p - x* = D (to the rounding of |p| <= 30).
    k = (cp.point - base.point(cp.s)) / T
    np.testing.assert_allclose(k, np.rint(k), atol=1e-12)
    np.testing.assert_allclose(cp.point + cp.vector, P, atol=1e-13)
    # Any copy of p has the same closest point on the torus.
    shifted = torus.closest(P + np.array([3.0, -2.0]) * T)
    np.testing.assert_allclose(shifted.vector, cp.vector, atol=1e-12)
    np.testing.assert_allclose(shifted.s, cp.s, atol=1e-10)
    # The field of the library uses `vector`: it is the wrapped one, not the Euclidean one.
    euclid = base.closest(P)
    assert np.max(euclid.distance - cp.distance) > 1.0


def test_wrap_point_is_the_fundamental_copy():
    torus = Torus(curves.named("circle"), [TWO_PI, 4 * np.pi])
    x = np.random.default_rng(1).uniform(-50.0, 50.0, size=(100, 2))
    w = torus.wrap_point(x)
    T = torus.periods
    assert np.all(w >= -T / 2) and np.all(w < T / 2)
    k = (x - w) / T
    np.testing.assert_allclose(k, np.rint(k), atol=1e-12)


def test_D_is_continuous_across_the_seam():
    # A closed circle of angles centred on the seam x1 = pi: the query walks across the seam
    # (x1 from pi - 0.6 to pi + 0.6, i.e. to -pi + 0.6 in the fundamental domain).
    base = curves.named("circle", radius=0.5, center_x=np.pi, center_y=0.0)
    torus = Torus(base, TWO_PI)
    x1 = np.pi + np.linspace(-0.6, 0.6, 241)
    P = np.c_[x1, np.full_like(x1, 0.9)]
    wrapped = torus.wrap_point(P)
    assert np.any(wrapped[:, 0] < 0) and np.any(wrapped[:, 0] > 0)  # it crosses the seam
    for Q in (P, wrapped):
        D = torus.closest(Q).vector
        step = np.linalg.norm(np.diff(D, axis=0), axis=-1)
        # D is 1-Lipschitz in p away from the non-unique set (it is the gradient flow of a
        # distance): steps of 0.005 move it by at most that.
        assert step.max() <= 0.005 + 1e-12
    np.testing.assert_allclose(torus.closest(wrapped).vector, torus.closest(P).vector,
                               atol=1e-12)
    # Without the wrap, the Euclidean D of the base jumps where the wrapped query crosses.
    assert np.max(np.linalg.norm(np.diff(base.closest(wrapped).vector, axis=0), axis=-1)) > 1.0


def test_winding_curve_is_smooth_across_its_seam():
    # r(s) = (s, 0.5 sin s) on [-pi, pi]: open in R^2, closed on the torus (x1 turns once).
    base = Parametric(lambda s: np.c_[s, 0.5 * np.sin(s)], (-np.pi, np.pi), False)
    torus = Torus(base, TWO_PI)
    assert torus.closed and not base.closed
    x1 = np.linspace(np.pi - 0.3, np.pi + 0.3, 121)
    cp = torus.closest(np.c_[x1, np.full_like(x1, 0.2)])
    step = np.linalg.norm(np.diff(cp.vector, axis=0), axis=-1)
    assert step.max() <= 0.005 + 1e-12  # 1-Lipschitz, steps of 0.005
    np.testing.assert_allclose(np.linalg.norm(np.diff(cp.tangent, axis=0), axis=-1).max(), 0.0,
                               atol=0.01)  # T continuous through the seam s = +-pi
    # The parameter jumps from near pi to near -pi (one point of the torus).
    assert cp.s.min() < -np.pi + 0.4 and cp.s.max() > np.pi - 0.4


def test_two_copies_equally_close_are_not_unique():
    # The loop x2 = 0 (x1 turning once): a query at x2 = pi is at distance pi from the copies
    # x2 = 0 and x2 = 2 pi alike (the second case after (B.6)); just off it, one is closer.
    base = Parametric(lambda s: np.c_[s, np.zeros_like(s)], (0.0, TWO_PI), False)
    torus = Torus(base, TWO_PI)
    cp = torus.closest([[1.0, np.pi], [1.0, -np.pi], [1.0, np.pi - 0.01], [1.0, 0.3]])
    np.testing.assert_allclose(cp.distance, [np.pi, np.pi, np.pi - 0.01, 0.3], atol=1e-14)
    np.testing.assert_array_equal(cp.unique, [False, False, True, True])


def test_circle_centre_on_torus_is_not_unique():
    torus = Torus(curves.named("circle", radius=1.0, center_x=0.5, center_y=-0.5), TWO_PI)
    cp = torus.closest([0.5, -0.5])
    np.testing.assert_allclose(cp.distance, 1.0, rtol=1e-12)
    assert not cp.unique


# ------------------------------------------------------------------- local search
def test_closest_local_and_near_on_torus():
    r = winding_curve(2, seed=9)
    base = Parametric(r, (0.0, TWO_PI), False)
    torus = Torus(base, TWO_PI)
    rng = np.random.default_rng(12)
    s_true = rng.uniform(0.0, TWO_PI, 50)
    _, N, _ = torus.frenet(s_true)
    P = torus.point(s_true) + 0.05 * N + np.array([TWO_PI, -TWO_PI])  # a copy, near the curve
    glob = torus.closest(P)
    # Warm-started from the global answer, the local search finds it again.
    loc = torus.closest_local(P, glob.s, window=0.3)
    np.testing.assert_allclose(loc.distance, glob.distance, rtol=0, atol=1e-13)
    # Warm-started elsewhere, it stays in its window: the result is the best point there.
    far = torus.closest_local(P, glob.s + np.pi, window=0.3)
    T = np.full(2, TWO_PI)
    ds = TWO_PI / torus.samples
    for i in range(0, 50, 5):
        lo, hi = glob.s[i] + np.pi - 0.3, glob.s[i] + np.pi + 0.3
        d_in, _ = replicated_closest(torus.point, (lo, hi), False, T, P[i:i + 1], n_dense=4000)
        d_out, _ = replicated_closest(torus.point, (lo - 2 * ds, hi + 2 * ds), False, T,
                                      P[i:i + 1], n_dense=4000)
        # The window and at most two samples more on each side are searched.
        assert d_out[0] - 1e-9 <= far.distance[i] <= d_in[0] + 1e-9
    # closest_near: Newton on the branch of the guess, a stationary point (Lemma 2).
    near = torus.closest_near(P, glob.s + 1e-3)
    np.testing.assert_allclose(near.distance, glob.distance, rtol=1e-12)
    assert np.max(np.abs(np.sum(near.tangent * near.vector, axis=-1))) < 1e-12


# ---------------------------------------------------------------------------- reach
def test_reach_on_torus_sees_the_copies():
    # A circle of radius R on the torus of period 2 pi: its copies are 2 pi - 2 R apart, so
    # reach = min(R, pi - R) (the double normal between neighbouring copies).
    for R in (1.0, 2.5):
        torus = Torus(curves.named("circle", radius=R), TWO_PI)
        np.testing.assert_allclose(torus.reach(), min(R, np.pi - R), rtol=1e-9)
    assert np.isclose(curves.named("circle", radius=2.5).reach(), 2.5)  # in R^2: its radius


def test_length_and_frenet_are_the_base_curves():
    base = curves.named("ellipse", a=2.0, b=1.0)
    torus = Torus(base, TWO_PI)
    np.testing.assert_allclose(torus.length(), base.length(), rtol=1e-15)
    s = np.linspace(0.0, TWO_PI, 13)
    for a, b in zip(torus.frenet(s), base.frenet(s), strict=True):
        np.testing.assert_array_equal(a, b)


# ------------------------------------------------------------- field on the torus
def test_field_on_torus_is_periodic_and_continuous_at_the_seam():
    base = curves.named("circle", radius=0.8, center_x=np.pi, center_y=0.0)
    field = VectorField(Torus(base, TWO_PI), speed=1.0)
    p = np.array([[np.pi + 0.05, 1.2], [-np.pi + 0.05, 1.2], [np.pi - 0.05, 1.2]])
    v = field.velocity(p)
    np.testing.assert_allclose(v[0], v[1], atol=1e-12)  # one point of the torus
    assert np.linalg.norm(v[0] - v[2]) < 0.2  # 0.1 apart across the seam: nearly equal
    np.testing.assert_allclose(np.linalg.norm(v, axis=-1), 1.0, rtol=1e-12)  # |Phi| = v_r


# ------------------------------------------------------------------ batch and errors
@pytest.mark.parametrize("kind", ["parametric", "polyline"])
def test_batch_rule_on_torus(kind):
    r = winding_curve(3, seed=2)
    if kind == "parametric":
        base = Parametric(r, (0.0, TWO_PI), False)
    else:
        base = Polyline.from_points(r(np.linspace(0.0, TWO_PI, 150)), False)
    torus = Torus(base, TWO_PI)
    P = np.random.default_rng(4).uniform(-4.0, 10.0, size=(2, 3, 3))
    batch = torus.closest(P)
    assert batch.s.shape == (2, 3) and batch.vector.shape == (2, 3, 3)
    one = torus.closest(P[1, 2])
    assert np.shape(one.s) == () and np.shape(one.unique) == () and one.point.shape == (3,)
    for i, j in itertools.product(range(2), range(3)):
        single = torus.closest(P[i, j])
        for f in ("s", "point", "vector", "distance", "tangent", "unique"):
            np.testing.assert_array_equal(getattr(single, f), getattr(batch, f)[i, j])
    assert torus.closest_local(P, batch.s).s.shape == (2, 3)
    assert torus.closest_near(P, batch.s).s.shape == (2, 3)


def test_bad_torus_inputs():
    circle = curves.named("circle")
    with pytest.raises(ValueError, match=r"Expected `periods` to be a scalar or have shape \(2,\)"):
        Torus(circle, [1.0, 2.0, 3.0])
    with pytest.raises(ValueError, match="Expected `periods` to be > 0"):
        Torus(circle, [TWO_PI, -1.0])
    with pytest.raises(ValueError, match="Expected `periods` to contain only finite"):
        Torus(circle, np.nan)
    with pytest.raises(TypeError, match="Expected `curve`"):
        Torus(np.zeros((10, 2)), TWO_PI)
    with pytest.raises(TypeError, match="not a Torus"):
        Torus(Torus(circle, TWO_PI), TWO_PI)
    arc = Parametric(lambda s: np.c_[s, np.sin(s)], (0.0, 3.0), False)
    assert not Torus(arc, TWO_PI).closed
    with pytest.raises(ValueError, match="Expected `closed` to be False"):
        Torus(arc, TWO_PI, closed=True)
    torus = Torus(circle, TWO_PI)
    with pytest.raises(ValueError, match=r"Expected `p` to have shape \(\.\.\., 2\), got \(3,\)"):
        torus.closest([1.0, 2.0, 3.0])
    with pytest.raises(ValueError, match="Expected `p` to contain only finite values"):
        torus.closest([1.0, np.inf])
    with pytest.raises(ValueError, match="`s_previous`"):
        torus.closest_local([1.0, 2.0], [0.0, 1.0, 2.0])
