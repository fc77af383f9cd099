"""Tests of the exact polyline closest-point kernel ``vfnav.curves._segments``.

Every result is compared with a pure-numpy brute force over all segments (the oracle below,
which lives only here). The oracle evaluates each segment with the same formulas as the kernel
(``u = (x - a) . (b - a) / |b - a|^2``, clamped to ``[0, 1]``, and the distance to the end
vertex itself at ``u >= 1``, to ``a + u (b - a)`` otherwise), so the two differ only by the
order of floating-point operations.
"""

from __future__ import annotations

import zlib

import numpy as np
import pytest

from vfnav.curves import _segments as S

# Distances: the kernel and the oracle use the same formulas, so they agree to a few ulps;
# 1e-12 relative is the bound the kernel promises (the brief's exactness requirement).
RTOL_DISTANCE = 1e-12
# Rebuilding the closest point as a + u (b - a) rounds each coordinate by about one ulp of the
# polyline's extent, so the distance to the rebuilt point carries that absolute error too.
ULPS_POINT = 8.0 * np.finfo(np.float64).eps
# Two minimizers closer in distance than this (relative) may swap by rounding, so seg/u are
# compared with the oracle only when the second-best distinct point is farther than this.
RTOL_UNIQUE = 1e-10
# u is computed by the same division in both, so it agrees to rounding of that division.
ATOL_U = 1e-12


# ------------------------------------------------------------------------------ oracle


def _segments_of(v: np.ndarray, closed: bool) -> tuple[np.ndarray, np.ndarray]:
    a = v
    b = np.roll(v, -1, axis=0)
    return (a, b) if closed else (a[:-1], b[:-1])


def brute(v: np.ndarray, closed: bool, x: np.ndarray):
    """Per-segment squared distance, position and clamp state, shape (M, S) each.

    State 0: clamped to the start vertex, 1: interior foot, 2: clamped to the end vertex.
    """
    a, b = _segments_of(v, closed)
    d = b - a
    out_d2, out_u, out_state = [], [], []
    for xs in np.array_split(x, max(1, len(x) * len(a) // 200_000)):
        w = xs[:, None, :] - a[None]
        tn = np.sum(w * d[None], axis=-1)
        l2 = np.sum(d * d, axis=-1)[None]
        u_raw = np.where(l2 > 0, tn / np.where(l2 > 0, l2, 1.0), 0.0)
        state = np.where(u_raw <= 0, 0, np.where(u_raw >= 1, 2, 1))
        u = np.clip(u_raw, 0.0, 1.0)
        foot = np.where((state == 0)[..., None], a[None],
                        np.where((state == 2)[..., None], b[None], a[None] + u[..., None] * d))
        out_d2.append(np.sum((xs[:, None, :] - foot) ** 2, axis=-1))
        out_u.append(u)
        out_state.append(state)
    return np.concatenate(out_d2), np.concatenate(out_u), np.concatenate(out_state)


def brute_minimizers(v, closed, x, rtol=1e-9, atol=1e-12, k=4):
    """Distinct minimizers of one point by the documented rule, as [(seg, u, d)], best first."""
    d2, u, state = (arr[0] for arr in brute(v, closed, x[None]))
    nseg = len(d2)
    minima = []  # (d2, seg, u, segment set)
    for i in range(nseg):
        if state[i] == 1:
            minima.append((d2[i], i, u[i], {i}))
        elif state[i] == 0:
            if closed or i > 0:
                p = (i - 1) % nseg
                if state[p] == 2:
                    minima.append((d2[i], i, 0.0, {p, i}))
            else:
                minima.append((d2[i], i, 0.0, {i}))
        elif not closed and i == nseg - 1:
            minima.append((d2[i], i, 1.0, {i}))
    minima.sort(key=lambda m: (m[0], m[1]))
    dmin = np.sqrt(d2.min())
    limit = dmin + atol + rtol * dmin

    def adjacent(s1, s2):
        for p in s1:
            for q in s2:
                g = abs(p - q)
                if closed:
                    g = min(g, nseg - g)
                if g <= 1:
                    return True
        return False

    accepted = []
    for e, (dd, seg, uu, sset) in enumerate(minima):
        if e > 0 and np.sqrt(dd) > limit:
            break
        if any(adjacent(sset, a[3]) for a in accepted):
            continue
        accepted.append((dd, seg, uu, sset))
        if len(accepted) == k:
            break
    return [(seg, uu, np.sqrt(dd)) for dd, seg, uu, _ in accepted]


def point_on(v, closed, seg, u):
    nxt = (seg + 1) % len(v) if closed else seg + 1
    return v[seg] + u[..., None] * (v[nxt] - v[seg])


def check_against_brute(v, closed, x, res, seg_ids=None, bf=None):
    """Distances, rebuilt points and (for unique minimizers) seg/u against the oracle.

    ``seg_ids`` maps the oracle's segment numbers to the kernel's (for windows); ``bf`` is a
    precomputed ``brute(v, closed, x)``.
    """
    d2, u, state = brute(v, closed, x) if bf is None else bf
    nseg = d2.shape[1]
    best = np.argmin(d2, axis=1)
    rows = np.arange(len(x))
    d_bf = np.sqrt(d2[rows, best])
    np.testing.assert_allclose(res.distance, d_bf, rtol=RTOL_DISTANCE, atol=0.0)
    scale = np.max(np.abs(v)) + np.max(np.abs(x))
    pts_bf = point_on(v, closed, best, u[rows, best])
    # The kernel's point, rebuilt in the oracle's numbering.
    local = res.seg
    if seg_ids is not None:
        inverse = np.full(seg_ids.max() + 1, -1)
        inverse[seg_ids] = np.arange(len(seg_ids))
        local = inverse[res.seg]
        assert np.all(local >= 0)  # every reported segment lies in the window
    pts = point_on(v, closed, local, res.u)
    np.testing.assert_allclose(np.linalg.norm(x - pts, axis=1), res.distance,
                               rtol=RTOL_DISTANCE, atol=ULPS_POINT * scale)
    assert np.all((res.u >= 0.0) & (res.u <= 1.0))
    assert np.all(res.n_minimizers >= 1)
    # Unique minimizer: every segment whose closest point differs from the best one is farther
    # by more than RTOL_UNIQUE.
    a, b = _segments_of(v, closed)
    foot = np.where((state == 0)[..., None], a[None],
                    np.where((state == 2)[..., None], b[None],
                             a[None] + u[..., None] * (b - a)[None]))
    same = np.linalg.norm(foot - pts_bf[:, None, :], axis=-1) <= ULPS_POINT * scale
    d_other = np.where(same, np.inf, np.sqrt(d2)).min(axis=1)
    unique = d_other > d_bf * (1 + RTOL_UNIQUE) + ULPS_POINT * scale
    # Canonical oracle answer: a vertex is reported at u = 0 of the segment starting there.
    seg_bf, u_bf = best.copy(), u[rows, best].copy()
    move = (u_bf == 1.0) & (closed | (seg_bf < nseg - 1))
    seg_bf[move] = (seg_bf[move] + 1) % nseg
    u_bf[move] = 0.0
    if seg_ids is not None:
        seg_bf = seg_ids[seg_bf]
    np.testing.assert_array_equal(res.seg[unique], seg_bf[unique])
    np.testing.assert_allclose(res.u[unique], u_bf[unique], rtol=0.0, atol=ATOL_U)
    return unique


# ------------------------------------------------------------------------------ curves


def make_curve(kind: str, n_vert: int, dim: int, rng: np.random.Generator) -> np.ndarray:
    if kind == "walk":
        v = np.cumsum(rng.normal(size=(n_vert, dim)), axis=0)
    elif kind == "circle":
        th = 2 * np.pi * np.arange(n_vert) / n_vert
        q, _ = np.linalg.qr(rng.normal(size=(dim, 2)))  # a random plane through the origin
        v = 3.0 * (np.cos(th)[:, None] * q[:, 0] + np.sin(th)[:, None] * q[:, 1]) + 0.5
    elif kind == "elongated":
        v = np.cumsum(rng.normal(size=(n_vert, dim)), axis=0)
        v *= np.logspace(3, -3, dim)  # aspect ratio 1e6 between the first and last axes
    elif kind == "clustered":
        steps = rng.normal(size=(n_vert, dim)) * 1e-4
        jumps = rng.random(n_vert) < 0.02
        steps[jumps] *= 1e5
        v = np.cumsum(steps, axis=0)
    else:
        raise AssertionError(kind)
    keep = np.r_[True, np.any(v[1:] != v[:-1], axis=1)]
    return np.ascontiguousarray(v[keep])


def make_queries(v: np.ndarray, closed: bool, rng: np.random.Generator, m: int = 120):
    n_vert, dim = v.shape
    lo, hi = v.min(axis=0), v.max(axis=0)
    ext = np.maximum(hi - lo, 1e-9)
    size = float(np.max(ext))
    k = rng.integers(0, n_vert, size=m)
    a, b = _segments_of(v, closed)
    s = rng.integers(0, len(a), size=m)
    t = rng.random(m)[:, None]
    parts = [
        v[k] + rng.normal(size=(m, dim)) * 1e-3 * ext,  # near the curve
        lo + rng.random((m, dim)) * ext,  # inside the bounding box (inside closed curves)
        lo + (rng.random((m, dim)) * 3 - 1) * ext,  # around it
        v.mean(axis=0) + rng.normal(size=(m // 4, dim)) * 10 * size,  # far away
        v[k[: m // 4]],  # exactly on vertices
        a[s] + t * (b[s] - a[s]),  # on segments
        v.mean(axis=0)[None],  # the centroid (a circle's centre)
    ]
    return np.ascontiguousarray(np.concatenate(parts))


CASES = [
    (kind, n_vert, dim, closed)
    for kind in ("walk", "circle", "elongated", "clustered")
    for n_vert in (2, 3, 7, 64, 1000, 5000)
    for dim in (2, 3, 5)
    for closed in (False, True)
    if not (n_vert >= 1000 and dim == 5 and kind != "walk")  # keep the run short
]


@pytest.mark.parametrize("kind,n_vert,dim,closed", CASES)
def test_closest_matches_brute_force(kind, n_vert, dim, closed):
    rng = np.random.default_rng(zlib.crc32(f"{kind}-{n_vert}-{dim}-{closed}".encode()))
    v = make_curve(kind, n_vert, dim, rng)
    if len(v) < 2:
        pytest.skip("degenerate curve")
    x = make_queries(v, closed, rng)
    bf = brute(v, closed, x)
    for leaf_size in (1, 3, 8, 32):
        index = S.build_index(v, closed, leaf_size)
        res = S.closest(index, x)
        unique = check_against_brute(v, closed, x, res, bf=bf)
        assert unique.mean() > 0.5  # the comparison of seg/u is not vacuous


def test_parallel_and_serial_agree():
    rng = np.random.default_rng(1)
    v = make_curve("walk", 3000, 3, rng)
    index = S.build_index(v, True)
    x = make_queries(v, True, rng, m=120)
    assert len(x) >= S._PARALLEL_MIN_QUERIES
    batch = S.closest(index, x)
    ones = [S.closest(index, x[i:i + 1]) for i in range(len(x))]
    for name in ("seg", "u", "distance", "n_minimizers", "cand_seg"):
        np.testing.assert_array_equal(getattr(batch, name),
                                      np.concatenate([getattr(o, name) for o in ones]))
    check_against_brute(v, True, x, batch)


@pytest.mark.parametrize("closed", [False, True])
@pytest.mark.parametrize("dim", [2, 3])
def test_minimizers_match_oracle_with_loose_tolerance(closed, dim):
    # A loose rtol makes many points have several minimizers, which exercises the merging rule.
    rng = np.random.default_rng(7 + dim + 10 * closed)
    for kind in ("walk", "circle"):
        v = make_curve(kind, 200, dim, rng)
        index = S.build_index(v, closed, 4)
        x = make_queries(v, closed, rng, m=40)
        for rtol, k in ((0.05, 3), (0.3, 6), (1e-9, 4)):
            res = S.closest(index, x, rtol=rtol, atol=0.0, max_candidates=k)
            for i in range(len(x)):
                want = brute_minimizers(v, closed, x[i], rtol=rtol, atol=0.0, k=k)
                assert res.n_minimizers[i] == len(want)
                np.testing.assert_array_equal(res.cand_seg[i, :len(want)], [w[0] for w in want])
                np.testing.assert_allclose(res.cand_u[i, :len(want)], [w[1] for w in want],
                                           rtol=0.0, atol=ATOL_U)
                assert np.all(res.cand_seg[i, len(want):] == -1)
                assert np.all(np.isnan(res.cand_u[i, len(want):]))


# ------------------------------------------------------------------ minimizer counting


def circle(n_vert, radius=1.0):
    th = 2 * np.pi * np.arange(n_vert) / n_vert
    return np.ascontiguousarray(radius * np.c_[np.cos(th), np.sin(th)])


def test_circle_centre_has_many_minimizers():
    v = circle(500)
    index = S.build_index(v, True)
    for k in (2, 4, 7):
        res = S.closest(index, np.zeros((1, 2)), max_candidates=k)
        assert res.n_minimizers[0] == k  # capped at max_candidates
        assert np.all(res.cand_seg[0] >= 0)
        segs = np.sort(res.cand_seg[0])
        gaps = np.diff(np.r_[segs, segs[0] + 500])
        assert np.all(gaps >= 2)  # no two reported minimizers on adjacent segments
    res = S.closest(index, np.zeros((1, 2)), max_candidates=1)
    assert res.n_minimizers[0] == 1
    np.testing.assert_allclose(res.distance, np.cos(np.pi / 500), rtol=RTOL_DISTANCE)


def test_point_inside_near_vertex_has_one_minimizer():
    v = circle(64)
    index = S.build_index(v, True)
    # On the inner bisector of vertex 5 (two equal interior feet on adjacent segments), and a bit
    # off it; and near a segment's middle.
    x = np.array([0.999 * v[5], 0.999 * v[5] + [1e-5, 0.0], 0.99 * (v[7] + v[8]) / 2, 0.999 * v[0]])
    res = S.closest(index, x)
    np.testing.assert_array_equal(res.n_minimizers, 1)
    check_against_brute(v, True, x, res)
    # Outside a vertex the vertex itself is the minimizer, reported at u = 0.
    res = S.closest(index, 1.01 * v[[5, 0]])
    np.testing.assert_array_equal(res.seg, [5, 0])
    np.testing.assert_array_equal(res.u, [0.0, 0.0])
    np.testing.assert_array_equal(res.n_minimizers, 1)


def test_ellipse_medial_axis_has_two_minimizers():
    a, b, half = 2.0, 1.0, 300
    th = np.pi * np.arange(half + 1) / half
    upper = np.c_[a * np.cos(th), b * np.sin(th)]
    lower = upper[-2:0:-1] * [1.0, -1.0]  # exact mirror images
    v = np.ascontiguousarray(np.r_[upper, lower])
    index = S.build_index(v, True)
    centre = a - b * b / a  # centre of curvature at the end of the major axis: 1.5
    xs = np.array([0.0, 0.7, -1.2, 1.4, -1.45])
    x = np.c_[xs, np.zeros_like(xs)]
    res = S.closest(index, x)
    np.testing.assert_array_equal(res.n_minimizers, 2)
    for i in range(len(x)):
        p = point_on(v, True, res.cand_seg[i, :2], res.cand_u[i, :2])
        # One foot on each half; at x = 0 both halves have two equal feet on adjacent segments
        # (merged), and rounding picks either, so the mirror is matched to one segment length.
        assert p[0, 1] * p[1, 1] < 0
        np.testing.assert_allclose(p[0], p[1] * [1.0, -1.0], atol=np.pi * a / half)
        np.testing.assert_allclose(np.linalg.norm(p - x[i], axis=1), res.distance[i],
                                   rtol=RTOL_DISTANCE)
    # Beyond the centre of curvature the closest point is the end of the axis, unique.
    x = np.array([[centre + 0.2, 0.0], [-(centre + 0.3), 0.0], [0.0, 0.3]])
    res = S.closest(index, x)
    np.testing.assert_array_equal(res.n_minimizers, 1)
    check_against_brute(v, True, x, res)


def test_open_polyline_end_vertices():
    v = np.array([[0.0, 0.0], [1.0, 0.0], [2.0, 0.0]])
    index = S.build_index(v, False)
    res = S.closest(index, np.array([[-1.0, 0.5], [3.0, -1.0], [1.5, 2.0], [1.0, -1.0]]))
    np.testing.assert_array_equal(res.seg, [0, 1, 1, 1])
    np.testing.assert_allclose(res.u, [0.0, 1.0, 0.5, 0.0], atol=ATOL_U)
    np.testing.assert_allclose(res.distance, [np.sqrt(1.25), np.sqrt(2.0), 2.0, 1.0],
                               rtol=RTOL_DISTANCE)
    np.testing.assert_array_equal(res.n_minimizers, 1)
    # A semicircle seen from below: both end vertices are (equally close) minimizers.
    th = np.linspace(0.0, np.pi, 101)
    arc = np.c_[np.cos(th), np.sin(th)]
    arc[-1] = [-1.0, 0.0]
    arc[50] = [0.0, 1.0]
    arc[51:] = arc[49::-1] * [-1.0, 1.0]  # exact mirror
    index = S.build_index(np.ascontiguousarray(arc), False)
    res = S.closest(index, np.array([[0.0, -5.0]]))
    assert res.n_minimizers[0] == 2
    assert {(int(s), float(u)) for s, u in zip(res.cand_seg[0, :2], res.cand_u[0, :2],
                                                strict=True)} == {(0, 0.0), (99, 1.0)}
    np.testing.assert_allclose(res.distance, np.hypot(1.0, 5.0), rtol=RTOL_DISTANCE)


def test_single_segment_and_triangle():
    v = np.array([[0.0, 0.0, 0.0], [2.0, 0.0, 0.0]])
    index = S.build_index(v, False)
    assert index.n_segments == 1
    assert index.node_box.shape == (1, 6) and index.depth == 1
    x = np.array([[1.0, 1.0, 0.0], [-1.0, 0.0, 0.0], [5.0, 0.0, 4.0], [0.5, 0.0, 0.0]])
    res = S.closest(index, x)
    np.testing.assert_array_equal(res.seg, 0)
    np.testing.assert_allclose(res.u, [0.5, 0.0, 1.0, 0.25], atol=ATOL_U)
    np.testing.assert_allclose(res.distance, [1.0, 1.0, 5.0, 0.0], rtol=RTOL_DISTANCE)
    np.testing.assert_array_equal(res.n_minimizers, 1)

    tri = np.array([[0.0, 0.0], [4.0, 0.0], [0.0, 3.0]])
    index = S.build_index(tri, True)
    assert index.n_segments == 3
    x = np.array([[2.0, -1.0], [3.0, 3.0], [-1.0, 1.5], [0.5, 0.5], [5.0, -1.0], [0.0, 0.0]])
    res = S.closest(index, x)
    np.testing.assert_array_equal(res.seg, [0, 1, 2, 0, 1, 0])
    np.testing.assert_allclose(res.distance, [1.0, 1.8, 1.0, 0.5, np.sqrt(2.0), 0.0],
                               rtol=RTOL_DISTANCE)
    check_against_brute(tri, True, x, res)
    # Incentre: equidistant from the three sides, which are pairwise adjacent: one branch.
    r = 1.0  # inradius of the 3-4-5 triangle
    res = S.closest(index, np.array([[r, r]]))
    assert res.n_minimizers[0] == 1
    np.testing.assert_allclose(res.distance, r, rtol=RTOL_DISTANCE)


def test_tree_invariants():
    rng = np.random.default_rng(3)
    v = make_curve("walk", 1001, 3, rng)
    n = v.shape[1]
    for closed in (False, True):
        for leaf_size in (1, 5, 8, 2000):
            index = S.build_index(v, closed, leaf_size)
            nseg = index.n_segments
            leaves = np.flatnonzero(index.node_right < 0)
            n_leaf = -(-nseg // leaf_size)
            assert len(leaves) == n_leaf and len(index.node_right) == 2 * n_leaf - 1
            runs = np.sort(index.node_segments[leaves], axis=0)
            np.testing.assert_array_equal(runs[:, 0], np.arange(n_leaf) * leaf_size)
            np.testing.assert_array_equal(runs[:, 1], np.minimum(runs[:, 0] + leaf_size, nseg))
            a, b = _segments_of(v, closed)
            for node in leaves:
                s0, s1 = index.node_segments[node]
                pts = np.r_[a[s0:s1], b[s0:s1]]
                np.testing.assert_array_equal(index.node_box[node, :n], pts.min(axis=0))
                np.testing.assert_array_equal(index.node_box[node, n:], pts.max(axis=0))
            for node in np.flatnonzero(index.node_right >= 0):
                for child in (node + 1, index.node_right[node]):
                    assert np.all(index.node_box[node, :n] <= index.node_box[child, :n])
                    assert np.all(index.node_box[node, n:] >= index.node_box[child, n:])
            assert index.depth <= int(np.ceil(np.log2(n_leaf))) + 1
            # Segment table: start, direction, squared length; the last row ends the last one.
            np.testing.assert_array_equal(index.seg_data[:-1, :n], a)
            np.testing.assert_array_equal(index.seg_data[1:, :n], b)
            np.testing.assert_array_equal(index.seg_data[:-1, n:2 * n], b - a)
            # Capsules hold every vertex of their run (at distance <= radius from the chord).
            cap = index.node_capsule
            for node in leaves:
                s0, s1 = index.node_segments[node]
                pts = np.r_[a[s0:s1], b[s1 - 1:s1]]
                ca, cd = cap[node, :n], cap[node, n:2 * n]
                l2 = cd @ cd  # zero for a closed run that ends where it starts
                t = np.clip((pts - ca) @ cd / l2, 0.0, 1.0) if l2 > 0 else np.zeros(len(pts))
                dist = np.linalg.norm(pts - (ca + t[:, None] * cd), axis=1)
                assert np.all(dist <= cap[node, 2 * n + 1])


def test_pure_python_kernel_matches_compiled():
    # The kernel source runs unchanged as plain Python (numba's py_func): the compiled code is
    # the source's arithmetic.
    rng = np.random.default_rng(9)
    v = make_curve("walk", 40, 3, rng)
    index = S.build_index(v, True, 4)
    x = make_queries(v, True, rng, m=6)
    for windowed in (False, True):
        c = rng.integers(0, 40, size=len(x))
        h = np.full(len(x), 5)
        out = S._outputs(len(x), 3)
        S._query_rows.py_func(0, len(x), x, index.seg_data, True, index.node_box,
                              index.node_right, index.node_segments, index.node_capsule,
                              index.depth, index.dim_tag, windowed, c, h, 1e-9, 1e-12, *out,
                              *S._work.py_func(index.depth, 3, 3), index.grid_f,
                              index.grid_i)
        ref = (S.closest_window(index, x, c, h, max_candidates=3) if windowed
               else S.closest(index, x, max_candidates=3))
        for got, want in zip(out, (ref.seg, ref.u, ref.distance, ref.n_minimizers,
                                   ref.cand_seg, ref.cand_u), strict=True):
            np.testing.assert_array_equal(got, want)


def test_empty_batch_and_bad_shapes():
    index = S.build_index(circle(10), True)
    res = S.closest(index, np.empty((0, 2)))
    assert res.seg.shape == (0,) and res.cand_seg.shape == (0, 4)
    with pytest.raises(ValueError, match="Expected `points` to have shape"):
        S.closest(index, np.zeros((3, 3)))
    with pytest.raises(ValueError, match="Expected `max_candidates` to be >= 1"):
        S.closest(index, np.zeros((3, 2)), max_candidates=0)
    with pytest.raises(ValueError, match="Expected `vertices` to have shape"):
        S.build_index(np.zeros((1, 2)), False)
    with pytest.raises(ValueError, match="Expected `leaf_size` to be >= 1"):
        S.build_index(np.zeros((3, 2)) + np.arange(3)[:, None], False, 0)


# ------------------------------------------------------------------------------ windows


def window_segments(nseg, closed, c, h):
    if closed:
        c %= nseg
        if 2 * h + 1 >= nseg:
            return np.arange(nseg), True
        return (c - h + np.arange(2 * h + 1)) % nseg, False
    c = min(max(c, 0), nseg - 1)
    return np.arange(max(c - h, 0), min(c + h, nseg - 1) + 1), False


def window_vertices(v, closed, segs, whole):
    if whole:
        return v, closed
    return np.ascontiguousarray(v[np.r_[segs, segs[-1] + 1] % len(v)]), False


@pytest.mark.parametrize("closed", [False, True])
@pytest.mark.parametrize("dim", [2, 3])
def test_window_matches_brute_force_on_window(closed, dim):
    rng = np.random.default_rng(11 + dim + 10 * closed)
    for kind in ("walk", "circle"):
        v = make_curve(kind, 300, dim, rng)
        nseg = len(v) if closed else len(v) - 1
        x = make_queries(v, closed, rng, m=8)
        for leaf_size in (1, 8):
            index = S.build_index(v, closed, leaf_size)
            # Centres near both ends (wrap-around), in the middle, out of range; widths from a
            # single segment to more than the whole curve.
            for c in (0, 1, nseg - 1, nseg // 2, nseg + 3, -2):
                for h in (0, 1, 5, 40, nseg // 2, nseg):
                    res = S.closest_window(index, x, np.full(len(x), c), h)
                    segs, whole = window_segments(nseg, closed, c, h)
                    wv, wclosed = window_vertices(v, closed, segs, whole)
                    assert np.all(np.isin(res.seg, segs))
                    check_against_brute(wv, wclosed, x, res, seg_ids=segs)
                    for i in range(0, len(x), 7):  # minimizers of the window's own polyline
                        want = brute_minimizers(wv, wclosed, x[i])
                        assert res.n_minimizers[i] == len(want)
                        np.testing.assert_array_equal(res.cand_seg[i, :len(want)],
                                                      segs[[w[0] for w in want]])


def test_window_per_query_centres_and_parallel():
    rng = np.random.default_rng(5)
    v = make_curve("walk", 2000, 3, rng)
    index = S.build_index(v, True)
    x = make_queries(v, True, rng, m=80)
    assert len(x) >= S._PARALLEL_MIN_QUERIES  # the batch runs in parallel
    c = rng.integers(-100, 2100, size=len(x))
    h = rng.integers(0, 300, size=len(x))
    res = S.closest_window(index, x, c, h)
    for i in range(len(x)):
        one = S.closest_window(index, x[i:i + 1], c[i:i + 1], h[i:i + 1])
        assert one.seg[0] == res.seg[i] and one.distance[0] == res.distance[i]
        segs, whole = window_segments(len(v), True, int(c[i]), int(h[i]))
        wv, wclosed = window_vertices(v, True, segs, whole)
        check_against_brute(wv, wclosed, x[i:i + 1], one, seg_ids=segs)


def test_window_end_vertices_are_minimizers():
    n_vert, h = 40, 3
    v = circle(n_vert)
    index = S.build_index(v, True)
    # Window of segments -3..3 spans vertices -3..4, symmetric about the angle of half a segment.
    phi = np.pi / n_vert
    x = -5.0 * np.array([[np.cos(phi), np.sin(phi)]])
    res = S.closest_window(index, x, np.array([0]), h)
    assert res.n_minimizers[0] == 2
    got = {(int(s), float(u)) for s, u in zip(res.cand_seg[0, :2], res.cand_u[0, :2],
                                              strict=True)}
    assert got == {(n_vert - h, 0.0), (h, 1.0)}
    # The same point seen by the whole curve: one minimizer on the far side.
    res = S.closest(index, x)
    assert res.n_minimizers[0] == 1


def test_window_keeps_branch_at_self_intersection():
    # Lemniscate of Gerono: crosses itself at the origin.
    th = 2 * np.pi * np.arange(400) / 400
    v = np.ascontiguousarray(np.c_[np.sin(th), np.sin(th) * np.cos(th)])
    index = S.build_index(v, True)
    x = np.array([[0.0, 0.01]])
    near0 = S.closest_window(index, x, np.array([2]), 20)  # branch through s = 0 (slope +1)
    near200 = S.closest_window(index, x, np.array([198]), 20)  # branch through s = pi (slope -1)
    p0 = point_on(v, True, near0.seg, near0.u)[0]
    p200 = point_on(v, True, near200.seg, near200.u)[0]
    assert p0[0] > 0 > p200[0]  # feet on y = x and on y = -x
    np.testing.assert_allclose(near0.distance, near200.distance, rtol=1e-6)  # mirror branches
    glob = S.closest(index, x)
    assert glob.distance[0] <= min(near0.distance[0], near200.distance[0])


# ------------------------------------------------------------------------------ grid


GRID_CASES = [(kind, n_vert, dim, closed) for kind in ("walk", "circle", "elongated", "clustered")
              for n_vert in (3, 64, 1000) for dim in (2, 3) for closed in (False, True)]


def _grid_cells(index):
    n = index.dim
    res = index.grid_i[:n]
    return res, int(np.prod(res))


def _same_results(a, b):
    for name in ("seg", "u", "distance", "n_minimizers", "cand_seg", "cand_u"):
        np.testing.assert_array_equal(getattr(a, name), getattr(b, name), err_msg=name)


@pytest.mark.parametrize("kind,n_vert,dim,closed", GRID_CASES)
def test_grid_gives_the_tree_results(kind, n_vert, dim, closed):
    # The cell lists hold every leaf that can hold a minimizer within the pruning radius, so
    # the search over them keeps the same local minima as the tree: identical results, bit for
    # bit (the buffer keeps the smallest minima within the radius whatever the visiting order).
    rng = np.random.default_rng(zlib.crc32(f"grid-{kind}-{n_vert}-{dim}-{closed}".encode()))
    v = make_curve(kind, n_vert, dim, rng)
    x = make_queries(v, closed, rng)
    tree = S.build_index(v, closed)
    grid = S.build_index(v, closed, grid=True)
    assert tree.grid_i.size == 0 and grid.grid_i.size > 0
    # Points on the cell walls and corners, where the cell index of a query may round either
    # way: the half diagonal's slack covers both neighbours.
    res, _ = _grid_cells(grid)
    lo, inv = grid.grid_f[:dim], grid.grid_f[dim:2 * dim]
    k = rng.integers(0, res + 1, size=(60, dim))
    walls = lo + k / inv
    walls[:30, 0] += rng.random(30) / inv[0]  # on a wall of axis 0 only
    x = np.ascontiguousarray(np.concatenate([x, walls]))
    for rtol, atol, cand in ((1e-9, 1e-12, 4), (1e-3, 0.0, 6), (0.3, 0.0, 6)):
        # rtol 0.3 is beyond what the grid serves: the tree is searched, the same results.
        _same_results(S.closest(grid, x, rtol=rtol, atol=atol, max_candidates=cand),
                      S.closest(tree, x, rtol=rtol, atol=atol, max_candidates=cand))
    check_against_brute(v, closed, x, S.closest(grid, x))
    # Windows (5.1) always descend the tree.
    c = rng.integers(0, max(1, len(v) - 1), size=len(x))
    _same_results(S.closest_window(grid, x, c, 3), S.closest_window(tree, x, c, 3))


def _nearest_rows(index, x, rtol=1e-9, atol=1e-12):
    seg = np.empty(len(x), dtype=np.int64)
    u = np.empty(len(x))
    S.nearest_rows(0, len(x), x, index.seg_data, index.closed, index.node_capsule,
                   index.node_segments, index.lanes, index.dim_tag, rtol, atol, index.grid_f,
                   index.grid_i, np.empty(index.dim + 2 * S.LANES), seg, u)
    return seg, u


@pytest.mark.parametrize("kind,n_vert,dim,closed", GRID_CASES)
def test_nearest_rows_is_the_global_minimizer_of_closest(kind, n_vert, dim, closed):
    # The nearest-only search keeps the smallest (D^2, segment) among the local minima: what
    # closest() reports first, bit for bit, at random points, on cell walls, at the vertices
    # and midpoints (distance 0, ties between segments) and outside the grid (segment -1).
    rng = np.random.default_rng(zlib.crc32(f"nearest-{kind}-{n_vert}-{dim}-{closed}".encode()))
    v = make_curve(kind, n_vert, dim, rng)
    index = S.build_index(v, closed, grid=True)
    res, _ = _grid_cells(index)
    lo, inv = index.grid_f[:dim], index.grid_f[dim:2 * dim]
    walls = lo + rng.integers(0, res + 1, size=(60, dim)) / inv
    far = v.mean(axis=0) + 10.0 * (v.max(axis=0) - v.min(axis=0)) * rng.normal(size=(20, dim))
    x = np.ascontiguousarray(np.concatenate([make_queries(v, closed, rng), walls, v,
                                             0.5 * (v[1:] + v[:-1]), far]))
    seg, u = _nearest_rows(index, x)
    ref = S.closest(index, x)
    k = np.floor((x - lo) * inv)  # the cell index as the kernel computes it
    inside = np.all((k >= 0) & (k < res), axis=1)
    assert np.all(seg[~inside] == -1) and np.all(seg[inside] >= 0)
    assert inside.sum() >= 2 * len(v) - 1  # the vertices and midpoints at least
    np.testing.assert_array_equal(seg[inside], ref.seg[inside])
    np.testing.assert_array_equal(u[inside], ref.u[inside])
    # Tolerances beyond what the grid serves, or no grid: every query is left to the tree.
    assert np.all(_nearest_rows(index, x, rtol=0.3)[0] == -1)
    assert np.all(_nearest_rows(S.build_index(v, closed), x)[0] == -1)


@pytest.mark.parametrize("leaf_size", [1, 3, 8, 13, 20])
@pytest.mark.parametrize("dim,closed", [(2, False), (3, True)])
def test_nearest_rows_with_other_leaf_sizes(leaf_size, dim, closed):
    # Leaves that start inside a block of lanes or span two or three blocks (the default leaf
    # size is one whole block): the same minimizer as closest(), bit for bit.
    rng = np.random.default_rng(zlib.crc32(f"leaf-{leaf_size}-{dim}-{closed}".encode()))
    v = make_curve("walk", 150, dim, rng)
    index = S.build_index(v, closed, leaf_size, grid=True)
    x = np.ascontiguousarray(np.concatenate([make_queries(v, closed, rng), v,
                                             0.5 * (v[1:] + v[:-1])]))
    seg, u = _nearest_rows(index, x)
    ref = S.closest(index, x)
    inside = seg >= 0  # outside the grid: left to the tree (the test above)
    assert inside.sum() >= 2 * len(v) - 1  # the vertices and midpoints at least
    np.testing.assert_array_equal(seg[inside], ref.seg[inside])
    np.testing.assert_array_equal(u[inside], ref.u[inside])


@pytest.mark.parametrize("dim,closed", [(2, True), (3, False)])
def test_lanes_hold_the_segments(dim, closed):
    # Block g, row r, lane k of the lanes is coordinate r of (a, d, |d|^2, b) of segment
    # 8 g + k, zeros past the last segment; no grid, no lanes.
    rng = np.random.default_rng(dim)
    v = make_curve("walk", 30, dim, rng)
    index = S.build_index(v, closed, grid=True)
    nseg = len(v) if closed else len(v) - 1
    blocks = index.lanes.reshape(-1, 3 * dim + 1, S.LANES)
    assert blocks.shape[0] == -(-nseg // S.LANES)
    lane = blocks.transpose(0, 2, 1).reshape(-1, 3 * dim + 1)
    end = np.roll(v, -1, axis=0)[:nseg]
    expected = np.c_[v[:nseg], end - v[:nseg], np.sum((end - v[:nseg]) ** 2, axis=1), end]
    np.testing.assert_array_equal(lane[:nseg], expected)
    assert np.all(lane[nseg:] == 0.0)
    assert S.build_index(v, closed).lanes.size == 0


def test_grid_seeds_are_the_closest_segments_to_the_centres():
    rng = np.random.default_rng(12)
    v = make_curve("walk", 300, 3, rng)
    index = S.build_index(v, False, grid=True)
    res, n_cells = _grid_cells(index)
    lo, size = index.grid_f[:3], index.grid_f[9:12]
    seeds = index.grid_i[3 + n_cells + 1:3 + 2 * n_cells + 1]
    centres = lo + (np.indices(res).reshape(3, -1).T + 0.5) * size
    # Against brute force: the seed's distance is the smallest (ties may pick either segment).
    d2 = brute(v, False, centres)[0]
    np.testing.assert_allclose(d2[np.arange(len(centres)), seeds], d2.min(axis=1),
                               rtol=RTOL_DISTANCE)


def test_grid_lists_are_complete_and_sorted():
    # The invariant the exactness rests on, checked directly: for random points of random
    # cells, the leaf holding the brute-force minimizer is in the cell's list.
    rng = np.random.default_rng(11)
    v = make_curve("walk", 800, 3, rng)
    index = S.build_index(v, True, grid=True)
    res, n_cells = _grid_cells(index)
    lo, inv = index.grid_f[:3], index.grid_f[3:6]
    starts = index.grid_i[3:3 + n_cells + 1]
    for cell in rng.integers(0, n_cells, size=200):
        k = np.array(np.unravel_index(cell, tuple(res)))
        x = lo + (k + rng.random((20, 3))) / inv
        inside = np.all(np.floor((x - lo) * inv) == k, axis=1)
        x = np.ascontiguousarray(x[inside])
        # The entries as the searches decode them.
        entries = [S._grid_entry.py_func(index.grid_f, index.grid_i, pos, 3)
                   for pos in range(starts[cell], starts[cell + 1])]
        bounds = np.array([bd for bd, _ in entries])
        nodes = [nd for _, nd in entries]
        assert np.all(np.diff(bounds) >= 0)
        # Each decoded bound is a lower bound of its leaf's distance from the cell's centre,
        # the brute-force minimum over the leaf's segments. Margin: the brute-force distance
        # rounds by a few ulps of the coordinates (~1e-16 relative); 1e-12 of them is far above
        # that and far below any bound worth keeping.
        centre = lo + (k + 0.5) / inv
        d_leaf = np.sqrt(brute(v, True, centre[None])[0][0])
        for nd, bd in zip(nodes, bounds, strict=True):
            a, b = index.node_segments[nd]
            assert bd <= d_leaf[a:b].min() + 1e-12 * (1.0 + np.abs(centre).max())
        if len(x) == 0:
            continue
        best = np.argmin(brute(v, True, x)[0], axis=1)
        runs = [tuple(index.node_segments[nd]) for nd in nodes]
        for s in best:
            assert any(a <= s < b for a, b in runs)


def test_no_grid_where_it_does_not_pay():
    rng = np.random.default_rng(3)
    assert S.build_index(make_curve("walk", 50, 5, rng), True, grid=True).grid_i.size == 0
    assert S.build_index(make_curve("walk", 50, 1, rng), True, grid=True).grid_i.size == 0
    many = make_curve("walk", S._GRID_MAX_LEAVES * S.DEFAULT_LEAF_SIZE + 10, 2, rng)
    assert S.build_index(many, True, grid=True).grid_i.size == 0
