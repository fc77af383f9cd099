"""Exact closest points on polylines in ``R^n``, over a bounding-volume hierarchy.

This is the first stage of the two-stage method of Section 5.1 of Rezende (2022), done exactly
for a polyline: the global minimizer of ``||x - r(s)||`` (3.1) over all segments, and the local
search (5.1) restricted to a window of segments around a warm start.

The spatial index is a bounding-volume hierarchy: a binary tree of axis-aligned boxes whose
leaves are runs of ``leaf_size`` consecutive segments. The tree is built top down by median
splits of the leaf centres along the widest axis, and stored in depth-first order (the left
child of node ``k`` is ``k + 1``). A query is a branch-and-bound traversal with an explicit
stack that opens the nearer child first and skips every box farther than the best distance so
far (plus the minimizer tolerance). Unlike a k-d tree over vertices it stays fast for points
far from every vertex, such as points inside a closed curve.

Local minima and distinct minimizers
------------------------------------
Along the polyline the distance has a local minimum at every interior foot of a perpendicular
(``0 < u < 1``), and at a vertex where the projections on both segments through it clamp to
it (at an end vertex of an open polyline, or of a window, when the projection clamps there).
A *distinct minimizer* is such a local minimum within ``atol + rtol * D`` of the global
distance ``D``. A polyline is treated as samples of a smooth curve, so minima on adjacent
segments (segments sharing a vertex) are one branch: the minima are taken in increasing
distance and each one adjacent to an already accepted minimizer is merged into it. The centre
of a circle polyline thus has many distinct minimizers, a point on the inner side of a bend near
its vertex only one.

All kernels are compiled with numba (``fastmath`` off, so the arithmetic is IEEE exact to the
last rounding); they trust their input, which is checked once at the public boundary.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from .._validation import expected

try:
    from numba import njit, prange
except ImportError:  # pragma: no cover - numba is the optional "fast" extra

    def njit(*args, **kwargs):
        """Stand-in for :func:`numba.njit` without numba: the plain Python function."""
        if len(args) == 1 and callable(args[0]) and not kwargs:
            return args[0]
        return lambda f: f

    prange = range

__all__ = ["SegmentIndex", "ClosestSegments", "build_index", "closest", "closest_window"]

#: Relative slack on the squared pruning radius. The foot ``a + u (b - a)`` of a segment can
#: round to just outside the segment's box, so a box is opened while its lower bound is within
#: a few ulps of the current radius.
_PRUNE_SLACK = 16.0 * np.finfo(np.float64).eps

#: Local minima kept per query for each requested minimizer. An accepted minimizer lies on at
#: most two segments; the minima merged into it lie on those segments or their neighbours (four
#: segments, five vertices), at most 8 besides itself. Keeping the ``1 + 8`` smallest minima per
#: requested minimizer makes the first ``max_candidates`` accepted ones exact.
_BUFFER_PER_CANDIDATE = 9

#: Batches from this many queries on run in parallel (numba ``prange``) over chunks of
#: ``_CHUNK`` queries; smaller batches run serially, without the thread start-up cost.
_PARALLEL_MIN_QUERIES = 64
_CHUNK = 64

#: Default number of consecutive segments per leaf (see ``benchmarks/bench_segments.py``).
DEFAULT_LEAF_SIZE = 8


@dataclass(frozen=True, eq=False)
class SegmentIndex:
    """A polyline and its bounding-volume hierarchy over runs of consecutive segments.

    Build it with :func:`build_index`. Segment ``i`` joins ``vertices[i]`` to
    ``vertices[i + 1]``; a closed polyline has the extra segment ``N - 1 -> 0``.

    Attributes
    ----------
    vertices : numpy.ndarray, shape (N, n)
        Vertices, ``float64``, C-contiguous, without consecutive duplicates.
    closed : bool
        Whether the last vertex joins the first.
    leaf_size : int
        Segments per leaf: leaf ``j`` holds segments ``[j * leaf_size, (j + 1) * leaf_size)``.
    node_box : numpy.ndarray, shape (K, 2, n)
        Lower (``[:, 0]``) and upper (``[:, 1]``) corners of each node's box, ``K = 2 L - 1``
        nodes for ``L`` leaves, in depth-first order (the left child of node ``k`` is ``k + 1``).
    node_right : numpy.ndarray, shape (K,)
        Right child of each internal node, ``-1`` for a leaf.
    node_segments : numpy.ndarray, shape (K, 2)
        Segments ``[start, stop)`` of a leaf node; for an internal node the smallest start and
        largest stop below it.
    leaf_box : numpy.ndarray, shape (L, 2, n)
        Box of leaf ``j`` in segment order (used by the window search).
    depth : int
        Number of levels of the tree (a root leaf has depth 1).
    """

    vertices: np.ndarray
    closed: bool
    leaf_size: int
    node_box: np.ndarray
    node_right: np.ndarray
    node_segments: np.ndarray
    leaf_box: np.ndarray
    depth: int

    @property
    def n_segments(self) -> int:
        """Number of segments: ``N`` if closed, ``N - 1`` if open."""
        n = self.vertices.shape[0]
        return n if self.closed else n - 1

    @property
    def dim(self) -> int:
        """Dimension ``n`` of the space."""
        return self.vertices.shape[1]


@dataclass(frozen=True, eq=False)
class ClosestSegments:
    """Closest points of ``M`` query points on a polyline.

    The closest point of query ``i`` is ``v[seg[i]] + u[i] * (v[seg[i] + 1] - v[seg[i]])``,
    with the vertex index taken modulo ``N`` for a closed polyline. A vertex minimizer is
    reported on the segment that starts at it (``u = 0``), except the last vertex of an open
    polyline (or window), which is ``u = 1`` on the last segment.

    Attributes
    ----------
    seg : numpy.ndarray of int64, shape (M,)
        Segment of the global minimizer.
    u : numpy.ndarray of float64, shape (M,)
        Position of the global minimizer on its segment, in ``[0, 1]``.
    distance : numpy.ndarray of float64, shape (M,)
        Euclidean distance ``D`` from the query to the polyline (3.2).
    n_minimizers : numpy.ndarray of int64, shape (M,)
        Number of distinct minimizers found, ``>= 1``, capped at ``max_candidates``.
    cand_seg : numpy.ndarray of int64, shape (M, max_candidates)
        Segments of the distinct minimizers in increasing distance (the global one first),
        padded with ``-1``.
    cand_u : numpy.ndarray of float64, shape (M, max_candidates)
        Their positions on those segments, padded with NaN.
    """

    seg: np.ndarray
    u: np.ndarray
    distance: np.ndarray
    n_minimizers: np.ndarray
    cand_seg: np.ndarray
    cand_u: np.ndarray


# ---------------------------------------------------------------------------------- build


@njit(cache=True)
def _build_kernel(vertices, closed, leaf_size):
    """Leaf boxes and the tree of :class:`SegmentIndex` (see there for the arrays)."""
    n_vert, n = vertices.shape
    nseg = n_vert if closed else n_vert - 1
    n_leaf = (nseg + leaf_size - 1) // leaf_size
    leaf_box = np.empty((n_leaf, 2, n))
    centre = np.empty((n_leaf, n))
    for j in range(n_leaf):
        s0 = j * leaf_size
        s1 = min(s0 + leaf_size, nseg)
        for a in range(n):
            leaf_box[j, 0, a] = vertices[s0, a]
            leaf_box[j, 1, a] = vertices[s0, a]
        for v in range(s0 + 1, s1 + 1):  # the end vertex of the run is ``s1`` (mod N)
            vv = v if v < n_vert else 0
            for a in range(n):
                c = vertices[vv, a]
                if c < leaf_box[j, 0, a]:
                    leaf_box[j, 0, a] = c
                elif c > leaf_box[j, 1, a]:
                    leaf_box[j, 1, a] = c
        for a in range(n):
            centre[j, a] = 0.5 * (leaf_box[j, 0, a] + leaf_box[j, 1, a])

    n_node = 2 * n_leaf - 1
    node_box = np.empty((n_node, 2, n))
    node_right = np.empty(n_node, dtype=np.int64)
    node_segments = np.empty((n_node, 2), dtype=np.int64)
    perm = np.arange(n_leaf)
    # Top-down median split; a subtree of m leaves has 2 m - 1 nodes, so node ids follow.
    t_node = np.empty(n_node, dtype=np.int64)
    t_start = np.empty(n_node, dtype=np.int64)
    t_stop = np.empty(n_node, dtype=np.int64)
    t_depth = np.empty(n_node, dtype=np.int64)
    t_node[0], t_start[0], t_stop[0], t_depth[0] = 0, 0, n_leaf, 1
    n_task = 1
    depth = 1
    lo = np.empty(n)
    hi = np.empty(n)
    while n_task > 0:
        n_task -= 1
        node, start, stop, dep = t_node[n_task], t_start[n_task], t_stop[n_task], t_depth[n_task]
        depth = max(depth, dep)
        if stop - start == 1:
            j = perm[start]
            node_right[node] = -1
            node_segments[node, 0] = j * leaf_size
            node_segments[node, 1] = min((j + 1) * leaf_size, nseg)
            node_box[node] = leaf_box[j]
            continue
        for a in range(n):
            lo[a] = np.inf
            hi[a] = -np.inf
        for k in range(start, stop):
            for a in range(n):
                c = centre[perm[k], a]
                lo[a] = min(lo[a], c)
                hi[a] = max(hi[a], c)
        axis = 0
        for a in range(1, n):
            if hi[a] - lo[a] > hi[axis] - lo[axis]:
                axis = a
        keys = np.empty(stop - start)
        for k in range(start, stop):
            keys[k - start] = centre[perm[k], axis]
        perm[start:stop] = perm[start:stop][np.argsort(keys)]
        mid = start + (stop - start) // 2
        right = node + 2 * (mid - start)
        node_right[node] = right
        t_node[n_task], t_start[n_task], t_stop[n_task], t_depth[n_task] = right, mid, stop, dep + 1
        t_node[n_task + 1], t_start[n_task + 1], t_stop[n_task + 1] = node + 1, start, mid
        t_depth[n_task + 1] = dep + 1
        n_task += 2
    # Internal boxes and segment hulls bottom up: children come after their parent.
    for node in range(n_node - 1, -1, -1):
        right = node_right[node]
        if right < 0:
            continue
        left = node + 1
        for a in range(n):
            node_box[node, 0, a] = min(node_box[left, 0, a], node_box[right, 0, a])
            node_box[node, 1, a] = max(node_box[left, 1, a], node_box[right, 1, a])
        node_segments[node, 0] = min(node_segments[left, 0], node_segments[right, 0])
        node_segments[node, 1] = max(node_segments[left, 1], node_segments[right, 1])
    return leaf_box, node_box, node_right, node_segments, depth


def build_index(vertices: np.ndarray, closed: bool, leaf_size: int = DEFAULT_LEAF_SIZE
                ) -> SegmentIndex:
    """Build the bounding-volume hierarchy of a polyline.

    Fast enough to rebuild at every call for a time-varying curve (about 0.1 ms for
    ``N = 2000``).

    Parameters
    ----------
    vertices : numpy.ndarray, shape (N, n)
        ``float64`` vertices, ``N >= 2``, ``n >= 1``, already validated, without consecutive
        duplicates (a zero-length segment is tolerated but never reported as interior).
    closed : bool
        Whether segment ``N - 1 -> 0`` closes the polyline.
    leaf_size : int
        Consecutive segments per leaf of the tree, ``>= 1``.

    Returns
    -------
    SegmentIndex
        The polyline and its tree.
    """
    v = np.ascontiguousarray(vertices, dtype=np.float64)
    if v.ndim != 2 or v.shape[0] < 2 or v.shape[1] < 1:
        raise expected("vertices", "have shape (N, n) with N >= 2", v.shape)
    leaf_size = int(leaf_size)
    if leaf_size < 1:
        raise expected("leaf_size", "be >= 1", leaf_size)
    closed = bool(closed)
    leaf_box, node_box, node_right, node_segments, depth = _build_kernel(v, closed, leaf_size)
    return SegmentIndex(v, closed, leaf_size, node_box, node_right, node_segments, leaf_box,
                        int(depth))


# --------------------------------------------------------------------------------- kernels


@njit(cache=True)
def _box_d2(points, q, box, k):
    """Squared distance from ``points[q]`` to box ``k`` of ``box`` (zero inside)."""
    s = 0.0
    for a in range(points.shape[1]):
        xa = points[q, a]
        lo = box[k, 0, a]
        if xa < lo:
            t = lo - xa
            s += t * t
        else:
            hi = box[k, 1, a]
            if xa > hi:
                t = xa - hi
                s += t * t
    return s


@njit(cache=True)
def _projection(points, q, vertices, i, j):
    """Numerator ``(x - a) . (b - a)`` and denominator ``|b - a|^2`` of the projection.

    The segment is ``a = vertices[i]`` to ``b = vertices[j]``. Every test of whether a
    projection clamps uses this one expression, so the tests on both sides of a vertex agree.
    """
    tn = 0.0
    l2 = 0.0
    for a in range(points.shape[1]):
        va = vertices[i, a]
        d = vertices[j, a] - va
        tn += (points[q, a] - va) * d
        l2 += d * d
    return tn, l2


@njit(cache=True)
def _vertex_d2(points, q, vertices, i):
    """Squared distance from ``points[q]`` to ``vertices[i]``."""
    s = 0.0
    for a in range(points.shape[1]):
        t = points[q, a] - vertices[i, a]
        s += t * t
    return s


@njit(cache=True)
def _foot_d2(points, q, vertices, i, j, u):
    """Squared distance from ``points[q]`` to ``a + u (b - a)``, ``a, b = vertices[i], vertices[j]``."""
    s = 0.0
    for a in range(points.shape[1]):
        va = vertices[i, a]
        t = points[q, a] - (va + u * (vertices[j, a] - va))
        s += t * t
    return s


@njit(cache=True)
def _radius2(d2, rtol, atol):
    """Squared pruning radius ``(D + atol + rtol D)^2`` with the rounding slack."""
    d = math.sqrt(d2)
    r = d + atol + rtol * d
    return r * r * (1.0 + _PRUNE_SLACK)


@njit(cache=True)
def _insert(buf_d2, buf_u, buf_int, n_buf, d2, u, seg, set_first, set_count):
    """Insert a local minimum into the buffer sorted by ``(d2, seg)``; keep the smallest."""
    size = buf_d2.shape[0]
    if n_buf == size:
        last = size - 1
        if d2 > buf_d2[last] or (d2 == buf_d2[last] and seg >= buf_int[last, 0]):
            return n_buf
        k = last
    else:
        k = n_buf
        n_buf += 1
    while k > 0 and (buf_d2[k - 1] > d2 or (buf_d2[k - 1] == d2 and buf_int[k - 1, 0] > seg)):
        buf_d2[k] = buf_d2[k - 1]
        buf_u[k] = buf_u[k - 1]
        buf_int[k, 0] = buf_int[k - 1, 0]
        buf_int[k, 1] = buf_int[k - 1, 1]
        buf_int[k, 2] = buf_int[k - 1, 2]
        k -= 1
    buf_d2[k] = d2
    buf_u[k] = u
    buf_int[k, 0] = seg
    buf_int[k, 1] = set_first
    buf_int[k, 2] = set_count
    return n_buf


@njit(cache=True)
def _scan(points, q, vertices, s0, s1, nseg, lo, width, wrap, rtol, atol, best, buf_d2, buf_u,
          buf_int, n_buf):
    """Evaluate segments ``[s0, s1)`` and record their local minima.

    The searched part of the polyline is segments ``lo, lo + 1, ..., lo + width - 1`` (modulo
    ``nseg``); ``wrap`` says it is a whole closed polyline, without end vertices. ``best``
    holds ``[best d2, pruning radius^2, best segment, best u]`` and is updated in place.
    Returns the new buffer length.
    """
    n_vert = vertices.shape[0]
    for i in range(s0, s1):
        j = i + 1
        if j == n_vert:
            j = 0
        tn, l2 = _projection(points, q, vertices, i, j)
        if tn <= 0.0:
            state = 0
            u = 0.0
            d2 = _vertex_d2(points, q, vertices, i)
        elif tn >= l2:
            state = 2
            u = 1.0
            d2 = _vertex_d2(points, q, vertices, j)
        else:
            state = 1
            u = tn / l2
            d2 = _foot_d2(points, q, vertices, i, j, u)
        if d2 < best[0]:
            best[0] = d2
            best[1] = _radius2(d2, rtol, atol)
            best[2] = i
            best[3] = u
        if d2 > best[1]:
            continue
        pos = i - lo
        if pos < 0:
            pos += nseg
        if state == 1:  # interior foot: always a local minimum
            set_first, set_count = i, 1
        elif state == 0:  # start vertex: a minimum if the previous segment clamps to it too
            if wrap or pos > 0:
                p = i - 1 if i > 0 else nseg - 1
                tp, lp = _projection(points, q, vertices, p, i)
                if not (tp > 0.0 and tp >= lp):
                    continue
                set_first, set_count = p, 2
            else:
                set_first, set_count = i, 1
        else:  # end vertex: counted by the next segment, unless it ends the searched part
            if wrap or pos < width - 1:
                continue
            set_first, set_count = i, 1
        n_buf = _insert(buf_d2, buf_u, buf_int, n_buf, d2, u, i, set_first, set_count)
    return n_buf


@njit(cache=True)
def _adjacent(f1, c1, f2, c2, nseg, cyclic):
    """Whether two segment sets ``{f, f + 1}[:c]`` share or neighbour a segment."""
    for a in range(c1):
        s1 = f1 + a
        if s1 >= nseg:
            s1 -= nseg
        for b in range(c2):
            s2 = f2 + b
            if s2 >= nseg:
                s2 -= nseg
            d = abs(s1 - s2)
            if cyclic and nseg - d < d:
                d = nseg - d
            if d <= 1:
                return True
    return False


@njit(cache=True)
def _finish(q, best, buf_d2, buf_u, buf_int, n_buf, nseg, cyclic, rtol, atol, accepted,
            out_seg, out_u, out_dist, out_nmin, out_cseg, out_cu):
    """Merge the buffered minima into distinct minimizers and write row ``q`` of the output."""
    n_cand = out_cseg.shape[1]
    for k in range(n_cand):
        out_cseg[q, k] = -1
        out_cu[q, k] = np.nan
    if n_buf == 0:  # cannot happen in exact arithmetic; keep the best segment
        out_seg[q] = np.int64(best[2])
        out_u[q] = best[3]
        out_dist[q] = math.sqrt(best[0])
        out_nmin[q] = 1
        out_cseg[q, 0] = out_seg[q]
        out_cu[q, 0] = best[3]
        return
    d = math.sqrt(best[0])
    limit = d + atol + rtol * d
    n_acc = 0
    for e in range(n_buf):
        if e > 0 and math.sqrt(buf_d2[e]) > limit:
            break
        merged = False
        for k in range(n_acc):
            if _adjacent(accepted[k, 0], accepted[k, 1], buf_int[e, 1], buf_int[e, 2], nseg,
                         cyclic):
                merged = True
                break
        if merged:
            continue
        accepted[n_acc, 0] = buf_int[e, 1]
        accepted[n_acc, 1] = buf_int[e, 2]
        out_cseg[q, n_acc] = buf_int[e, 0]
        out_cu[q, n_acc] = buf_u[e]
        n_acc += 1
        if n_acc == n_cand:
            break
    out_seg[q] = buf_int[0, 0]
    out_u[q] = buf_u[0]
    out_dist[q] = math.sqrt(buf_d2[0])
    out_nmin[q] = n_acc


@njit(cache=True)
def _closest_rows(q0, q1, points, vertices, closed, node_box, node_right, node_segments, depth,
                  rtol, atol, out_seg, out_u, out_dist, out_nmin, out_cseg, out_cu):
    """Global closest points of queries ``[q0, q1)`` by branch and bound over the tree."""
    n_vert = vertices.shape[0]
    nseg = n_vert if closed else n_vert - 1
    n_cand = out_cseg.shape[1]
    stack_node = np.empty(depth + 2, dtype=np.int64)
    stack_lb = np.empty(depth + 2)
    size = _BUFFER_PER_CANDIDATE * n_cand
    buf_d2 = np.empty(size)
    buf_u = np.empty(size)
    buf_int = np.empty((size, 3), dtype=np.int64)
    accepted = np.empty((n_cand, 2), dtype=np.int64)
    best = np.empty(4)
    for q in range(q0, q1):
        best[0] = np.inf
        best[1] = np.inf
        best[2] = 0.0
        best[3] = 0.0
        n_buf = 0
        stack_node[0] = 0
        stack_lb[0] = 0.0
        sp = 1
        while sp > 0:
            sp -= 1
            if stack_lb[sp] > best[1]:
                continue
            node = stack_node[sp]
            while True:  # descend into the nearer child, push the farther one
                right = node_right[node]
                if right < 0:
                    n_buf = _scan(points, q, vertices, node_segments[node, 0], node_segments[node, 1],
                                  nseg, 0, nseg, closed, rtol, atol, best, buf_d2, buf_u,
                                  buf_int, n_buf)
                    break
                left = node + 1
                d_left = _box_d2(points, q, node_box, left)
                d_right = _box_d2(points, q, node_box, right)
                if d_right < d_left:
                    near, d_near, far, d_far = right, d_right, left, d_left
                else:
                    near, d_near, far, d_far = left, d_left, right, d_right
                if d_far <= best[1]:
                    stack_node[sp] = far
                    stack_lb[sp] = d_far
                    sp += 1
                if d_near > best[1]:
                    break
                node = near
        _finish(q, best, buf_d2, buf_u, buf_int, n_buf, nseg, closed, rtol, atol, accepted,
                out_seg, out_u, out_dist, out_nmin, out_cseg, out_cu)


@njit(cache=True)
def _closest_serial(points, vertices, closed, node_box, node_right, node_segments, depth, rtol,
                    atol, out_seg, out_u, out_dist, out_nmin, out_cseg, out_cu):
    """All queries on the calling thread."""
    _closest_rows(0, points.shape[0], points, vertices, closed, node_box, node_right,
                  node_segments, depth, rtol, atol, out_seg, out_u, out_dist, out_nmin, out_cseg,
                  out_cu)


@njit(cache=True, parallel=True)
def _closest_parallel(points, vertices, closed, node_box, node_right, node_segments, depth,
                      rtol, atol, out_seg, out_u, out_dist, out_nmin, out_cseg, out_cu):
    """Queries in chunks of ``_CHUNK``, the chunks spread over threads."""
    m = points.shape[0]
    n_chunk = (m + _CHUNK - 1) // _CHUNK
    for c in prange(n_chunk):
        _closest_rows(c * _CHUNK, min(m, (c + 1) * _CHUNK), points, vertices, closed, node_box,
                      node_right, node_segments, depth, rtol, atol, out_seg, out_u, out_dist,
                      out_nmin, out_cseg, out_cu)


@njit(cache=True)
def _window_rows(q0, q1, points, vertices, closed, leaf_size, leaf_box, center_seg, half_width,
                 rtol, atol, out_seg, out_u, out_dist, out_nmin, out_cseg, out_cu):
    """Closest points of queries ``[q0, q1)`` within their windows of segments (5.1).

    The pieces of the window (its intersections with the leaves) are searched from the centre
    outwards, each skipped when its leaf box is beyond the pruning radius.
    """
    n_vert = vertices.shape[0]
    nseg = n_vert if closed else n_vert - 1
    n_leaf = leaf_box.shape[0]
    n_cand = out_cseg.shape[1]
    size = _BUFFER_PER_CANDIDATE * n_cand
    buf_d2 = np.empty(size)
    buf_u = np.empty(size)
    buf_int = np.empty((size, 3), dtype=np.int64)
    accepted = np.empty((n_cand, 2), dtype=np.int64)
    best = np.empty(4)
    piece = np.empty((n_leaf + 2, 2), dtype=np.int64)
    for q in range(q0, q1):
        h = max(half_width[q], 0)
        c = center_seg[q]
        if closed:
            c %= nseg
            if 2 * h + 1 >= nseg:
                lo, width, wrap = 0, nseg, True
            else:
                lo, width, wrap = (c - h) % nseg, 2 * h + 1, False
        else:
            c = min(max(c, 0), nseg - 1)
            lo = max(c - h, 0)
            width = min(c + h, nseg - 1) - lo + 1
            wrap = False
        # Split the window into pieces [start, stop) that lie in one leaf each, in window order.
        n_piece = 0
        centre_piece = 0
        start = lo
        remaining = width
        while remaining > 0:
            stop = min(nseg, start + remaining, (start // leaf_size + 1) * leaf_size)
            if start <= c < stop:
                centre_piece = n_piece
            piece[n_piece, 0] = start
            piece[n_piece, 1] = stop
            n_piece += 1
            remaining -= stop - start
            start = stop if stop < nseg else 0
        best[0] = np.inf
        best[1] = np.inf
        best[2] = 0.0
        best[3] = 0.0
        n_buf = 0
        p_right = centre_piece
        p_left = centre_piece - 1
        for _ in range(n_piece):  # centre, centre + 1, centre - 1, centre + 2, ...
            if p_left < 0 or (p_right < n_piece and p_right + p_left <= 2 * centre_piece):
                p = p_right
                p_right += 1
            else:
                p = p_left
                p_left -= 1
            s0 = piece[p, 0]
            if _box_d2(points, q, leaf_box, s0 // leaf_size) > best[1]:
                continue
            n_buf = _scan(points, q, vertices, s0, piece[p, 1], nseg, lo, width, wrap, rtol, atol, best,
                          buf_d2, buf_u, buf_int, n_buf)
        _finish(q, best, buf_d2, buf_u, buf_int, n_buf, nseg, closed, rtol, atol, accepted,
                out_seg, out_u, out_dist, out_nmin, out_cseg, out_cu)


@njit(cache=True)
def _window_serial(points, vertices, closed, leaf_size, leaf_box, center_seg, half_width, rtol,
                   atol, out_seg, out_u, out_dist, out_nmin, out_cseg, out_cu):
    """All window queries on the calling thread."""
    _window_rows(0, points.shape[0], points, vertices, closed, leaf_size, leaf_box, center_seg,
                 half_width, rtol, atol, out_seg, out_u, out_dist, out_nmin, out_cseg, out_cu)


@njit(cache=True, parallel=True)
def _window_parallel(points, vertices, closed, leaf_size, leaf_box, center_seg, half_width,
                     rtol, atol, out_seg, out_u, out_dist, out_nmin, out_cseg, out_cu):
    """Window queries in chunks of ``_CHUNK``, the chunks spread over threads."""
    m = points.shape[0]
    n_chunk = (m + _CHUNK - 1) // _CHUNK
    for c in prange(n_chunk):
        _window_rows(c * _CHUNK, min(m, (c + 1) * _CHUNK), points, vertices, closed, leaf_size,
                     leaf_box, center_seg, half_width, rtol, atol, out_seg, out_u, out_dist,
                     out_nmin, out_cseg, out_cu)


# ------------------------------------------------------------------------------ interface


def _outputs(m: int, max_candidates: int) -> tuple[np.ndarray, ...]:
    """Uninitialised output arrays of :class:`ClosestSegments` for ``m`` queries."""
    return (np.empty(m, dtype=np.int64), np.empty(m), np.empty(m), np.empty(m, dtype=np.int64),
            np.empty((m, max_candidates), dtype=np.int64), np.empty((m, max_candidates)))


def _check_query(index: SegmentIndex, points: np.ndarray, max_candidates: int) -> int:
    """Cheap shape checks that keep the compiled kernels in bounds; returns ``max_candidates``."""
    if points.ndim != 2 or points.shape[1] != index.vertices.shape[1]:
        raise expected("points", f"have shape (M, {index.vertices.shape[1]})", points.shape)
    k = int(max_candidates)
    if k < 1:
        raise expected("max_candidates", "be >= 1", max_candidates)
    return k


def closest(index: SegmentIndex, points: np.ndarray, rtol: float = 1e-9, atol: float = 1e-12,
            max_candidates: int = 4) -> ClosestSegments:
    """Exact global closest points on the polyline (3.1)-(3.2), with their distinct minimizers.

    Parameters
    ----------
    index : SegmentIndex
        The polyline, from :func:`build_index`.
    points : numpy.ndarray, shape (M, n)
        ``float64`` C-contiguous query points (leading axes flattened by the caller).
    rtol, atol : float
        A local minimum within ``atol + rtol * D`` of the global distance ``D`` is a minimizer.
    max_candidates : int
        Number of distinct minimizers reported per query, ``>= 1``.

    Returns
    -------
    ClosestSegments
        The global minimizer, its distance and up to ``max_candidates`` distinct minimizers.
    """
    k = _check_query(index, points, max_candidates)
    out = _outputs(points.shape[0], k)
    kernel = _closest_parallel if points.shape[0] >= _PARALLEL_MIN_QUERIES else _closest_serial
    kernel(points, index.vertices, index.closed, index.node_box, index.node_right,
           index.node_segments, index.depth, float(rtol), float(atol), *out)
    return ClosestSegments(*out)


def closest_window(index: SegmentIndex, points: np.ndarray, center_seg: np.ndarray,
                   half_width: int | np.ndarray, rtol: float = 1e-9, atol: float = 1e-12,
                   max_candidates: int = 4) -> ClosestSegments:
    """Exact closest points within a window of segments around a warm start (Section 5.1, (5.1)).

    Query ``i`` searches only the segments ``center_seg[i] - half_width[i], ...,
    center_seg[i] + half_width[i]``, taken modulo the number of segments on a closed polyline
    (the whole polyline when the window covers it) and clipped to the polyline on an open one.
    The window is searched as an open polyline of its own: a projection that clamps to its first
    or last vertex is a minimizer, and ``n_minimizers`` counts the minimizers in the window.
    This keeps a robot on its branch at a self-intersection.

    Parameters
    ----------
    index : SegmentIndex
        The polyline, from :func:`build_index`.
    points : numpy.ndarray, shape (M, n)
        ``float64`` C-contiguous query points.
    center_seg : numpy.ndarray of int64, shape (M,)
        Segment of the warm start of each query (reduced modulo the number of segments on a
        closed polyline, clipped on an open one).
    half_width : int or numpy.ndarray of int64, shape (M,)
        Half width of each window in segments, ``>= 0`` (negative values count as 0).
    rtol, atol : float
        A local minimum within ``atol + rtol * D`` of the window's distance ``D`` is a minimizer.
    max_candidates : int
        Number of distinct minimizers reported per query, ``>= 1``.

    Returns
    -------
    ClosestSegments
        As :func:`closest`, restricted to each query's window.
    """
    k = _check_query(index, points, max_candidates)
    m = points.shape[0]
    center = np.ascontiguousarray(np.broadcast_to(np.asarray(center_seg, dtype=np.int64), (m,)))
    half = np.ascontiguousarray(np.broadcast_to(np.asarray(half_width, dtype=np.int64), (m,)))
    out = _outputs(m, k)
    kernel = _window_parallel if m >= _PARALLEL_MIN_QUERIES else _window_serial
    kernel(points, index.vertices, index.closed, index.leaf_size, index.leaf_box, center, half,
           float(rtol), float(atol), *out)
    return ClosestSegments(*out)
