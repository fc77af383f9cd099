"""Exact closest points on polylines in ``R^n``, over a bounding-volume hierarchy.

This is the first stage of the two-stage method of Section 5.1 of Rezende (2022), done exactly
for a polyline: the global minimizer of ``||x - r(s)||`` (3.1) over all segments, and the local
search (5.1) restricted to a window of segments around a warm start.

The spatial index is a bounding-volume hierarchy: a binary tree of axis-aligned boxes whose
leaves are runs of ``leaf_size`` consecutive segments. The tree is built top down by median
splits of the leaf centres along the widest axis, and stored in depth-first order (the left
child of node ``k`` is ``k + 1``). Each leaf also carries a capsule (its chord and a radius):
a run along a smooth curve is nearly straight, so the capsule bounds it much more tightly than
its box. A query is a branch-and-bound traversal with an explicit stack that opens the nearer
child first and skips every box or capsule farther than the best distance so far (plus the
minimizer tolerance). Unlike a k-d tree over vertices it stays fast for points far from every
vertex, such as points inside a closed curve. The window search (5.1) is the same traversal,
restricted to the segments of the window.

A static polyline in two or three dimensions also gets a grid of cells over its bounding box
(slightly enlarged). Each cell lists, nearest first, the leaves that can hold a minimizer for
some point of the cell: with ``c`` the cell's centre and ``h`` its half diagonal, every point
``x`` of the cell has ``D(x) <= D(c) + h``, and a leaf whose capsule is farther than
``(D(c) + h)(1 + rtol) + atol + h`` from ``c`` is farther than the pruning radius from every
such ``x``. A query inside the grid scans its cell's list with the same leaf tests instead of
descending the tree: for points far from the curve the descent was most of the cost. Each cell
also keeps a seed, the segment closest to its centre: in :func:`closest` its distance from the
query starts the pruning radius close to the final one, so that few minima enter the buffer.
A field needs only the global minimizer; :func:`nearest_rows` finds it over the cell's list
without the buffer of minima that :func:`closest` keeps for the other minimizers (the same
minimizer, bit for bit). It needs no seed: the first leaf of the list, the nearest to the
cell's centre, sets its radius, and how many leaves it tests depends on the list's stopping
rule (the query's distance from the centre), hardly on the starting radius. It reads the
segments of a leaf from a second copy laid out in lanes (:attr:`SegmentIndex.lanes`), where
one loop computes their distances in vector registers.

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

All kernels are compiled with numba with ``fastmath`` off (plain IEEE arithmetic, nothing
reassociated), so a distance is the one of its formula to the last rounding; they trust their
input, which is checked once at the public boundary.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from .._jit import njit, plain_tag, run_rows
from .._validation import expected

__all__ = ["SegmentIndex", "ClosestSegments", "build_index", "closest", "closest_window"]

#: Relative slack on the squared pruning radius. The foot ``a + u (b - a)`` of a segment can
#: round to just outside the segment's box, so a box is opened while its lower bound is within
#: a few ulps of the radius.
_PRUNE_SLACK = 16.0 * np.finfo(np.float64).eps

#: Relative inflation of a leaf capsule's radius, and of the query's size, covering the
#: rounding of the distance from the query to the capsule's chord.
_CAPSULE_SLACK = 64.0 * np.finfo(np.float64).eps

#: Local minima kept per query for each requested minimizer. An accepted minimizer lies on at
#: most two segments; the minima merged into it lie on those segments or their neighbours (four
#: segments, five vertices), at most 8 besides itself. Keeping the ``1 + 8`` smallest minima per
#: requested minimizer makes the first ``max_candidates`` accepted ones exact.
_BUFFER_PER_CANDIDATE = 9

#: Batches from this many queries on run on threads (:func:`vfnav._jit.run_rows`) in blocks of
#: at least ``_CHUNK`` queries; smaller batches run serially, without the hand-off cost.
_PARALLEL_MIN_QUERIES = 256
_CHUNK = 128

#: Default number of consecutive segments per leaf (see ``benchmarks/bench_segments.py``).
DEFAULT_LEAF_SIZE = 8
#: Segments per block of :attr:`SegmentIndex.lanes`. A compile-time constant, so that the
#: offsets of a block's rows are constants: the compiler then vectorizes the loop over a
#: block's lanes from 8 lanes on (with rows a run-time stride apart it did from 12, more than
#: a leaf). It matches the default leaf size, so a leaf is one block.
LANES = 8

#: Grid of leaf lists: about this many cells per leaf, between the two bounds; polylines of
#: more leaves than ``_GRID_MAX_LEAVES`` (cells much larger than leaves: long lists) or of
#: other dimensions than 2 and 3 use the tree alone.
_GRID_CELLS_PER_LEAF = 64
_GRID_MIN_CELLS, _GRID_MAX_CELLS = 1024, 65536
_GRID_MAX_LEAVES = 4096
#: The grid covers the bounding box enlarged by this fraction of its largest extent per side.
_GRID_MARGIN = 0.1
#: Largest ``rtol`` and ``atol`` (relative to the polyline's extent) a grid serves; queries
#: with larger tolerances descend the tree.
_GRID_RTOL = 1e-3
_GRID_ATOL_REL = 1e-6
#: Relative inflation of the half diagonal and of the list radius, covering the rounding of a
#: query's cell index and of the distances (generous: it only adds a few entries).
_GRID_SLACK = 1e-6
#: A list entry of the grid is one int64: the leaf's node in the low ``_GRID_NODE_BITS`` bits
#: (a grid has at most ``2 * _GRID_MAX_LEAVES - 1`` nodes), above them the lower bound of the
#: leaf's distance from the cell's centre as a whole number of a power-of-two quantum, rounded
#: down (``_GRID_BOUND_BITS`` bits at most). Node and bound in one value halve the grid's memory
#: and put both in the same cache line; scaling by a power of two and rounding down keeps the
#: decoded bound exact and never above the true one.
_GRID_NODE_BITS = 16
_GRID_BOUND_BITS = 46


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
    node_box : numpy.ndarray, shape (K, 2 n)
        Lower (``[:, :n]``) and upper (``[:, n:]``) corners of each node's box, ``K = 2 L - 1``
        nodes for ``L`` leaves, in depth-first order (the left child of node ``k`` is ``k + 1``).
    node_right : numpy.ndarray, shape (K,)
        Right child of each internal node, ``-1`` for a leaf.
    node_segments : numpy.ndarray, shape (K, 2)
        Segments ``[start, stop)`` of a leaf node; for an internal node the smallest start and
        largest stop below it.
    depth : int
        Number of levels of the tree (a root leaf has depth 1).
    seg_data : numpy.ndarray, shape (S + 1, 2 n + 1)
        Row ``i < S`` is segment ``i``: start vertex ``a``, direction ``d = b - a`` and
        ``|d|^2``. Row ``S`` holds the end vertex of the last segment, so that the end vertex of
        segment ``i`` is always ``seg_data[i + 1, :n]``.
    node_capsule : numpy.ndarray, shape (K, 2 n + 2)
        For a leaf: the chord ``a``, ``d`` and ``|d|^2`` from its first to its last vertex, and
        a radius that covers the run (a capsule, a tighter bound than the box for a run along a
        smooth curve). Zero for internal nodes.
    dim_tag : tuple
        ``n`` zeros; its length selects the kernel compiled for dimension ``n``.
    grid_i : numpy.ndarray of int64
        The grid of leaf lists (see the module docstring): the cells per axis (``n`` values),
        the start of each cell's list (``C + 1`` positions in ``grid_i`` for ``C`` cells,
        row-major), the seed of each cell (the segment closest to its centre: ``C`` values),
        then the lists. An entry of a list is one value: the leaf's node and the lower bound
        of its distance from the cell's centre, rounded down to a whole number of a quantum
        (``_GRID_NODE_BITS``; :func:`_grid_entry` decodes it). The lists are sorted by the
        bound, so a scan stops at the first leaf beyond the pruning radius plus the query's
        distance from the centre. Empty without a grid.
    grid_f : numpy.ndarray of float64, shape (3 n + 4,)
        The grid's lower corner, the inverse cell size per axis, the largest ``rtol`` and
        ``atol`` it serves, the half diagonal ``h`` of a cell, the cell size per axis (the
        centre of cell ``k`` is ``lower + (k + 1/2) size``) and the quantum of the bounds (a
        power of two). Empty without a grid.
    lanes : numpy.ndarray, shape (G (3 n + 1) LANES,)
        With the grid, the segments in lanes for :func:`nearest_rows`: block ``g`` of
        ``(3 n + 1) LANES`` values (``LANES = 8``) holds segments ``g LANES`` to
        ``(g + 1) LANES - 1``, as rows of ``LANES`` values: the start vertex ``a`` (``n``
        rows), the direction ``d`` (``n``), ``|d|^2`` (one) and the end vertex ``b`` (``n``),
        zeros past the last segment. Laid out this way, one loop computes the distances of
        the segments of a leaf in vector registers. Empty without a grid.
    """

    vertices: np.ndarray
    closed: bool
    leaf_size: int
    node_box: np.ndarray
    node_right: np.ndarray
    node_segments: np.ndarray
    depth: int
    seg_data: np.ndarray
    node_capsule: np.ndarray
    dim_tag: tuple
    grid_f: np.ndarray = field(default_factory=lambda: np.zeros(0))
    grid_i: np.ndarray = field(default_factory=lambda: np.zeros(0, dtype=np.int64))
    lanes: np.ndarray = field(default_factory=lambda: np.zeros(0))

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
def _heap_sort(keys, items, start, stop):
    """Sort ``keys[start:stop]`` in place, increasing, moving ``items[start:stop]`` with them.

    A heap sort in plain loops: numba's ``argsort`` and fancy indexing would add seconds of
    compiling (its quicksort, and the shape checks of an indexed assignment) to every cold
    start. The order of equal keys is unspecified, as with ``argsort``; the tree and grid
    built with it do not depend on it for their results.
    """
    n = stop - start
    for root in range(n // 2 - 1, -1, -1):
        _sift_down(keys, items, start, root, n)
    for end in range(n - 1, 0, -1):
        keys[start], keys[start + end] = keys[start + end], keys[start]
        items[start], items[start + end] = items[start + end], items[start]
        _sift_down(keys, items, start, np.int64(0), end)


@njit(cache=True)
def _sift_down(keys, items, start, root, n):
    """Move the entry at ``start + root`` down the max-heap of ``n`` entries at ``start``."""
    while True:
        child = 2 * root + 1
        if child >= n:
            return
        if child + 1 < n and keys[start + child + 1] > keys[start + child]:
            child += 1
        if not keys[start + child] > keys[start + root]:
            return
        a, b = start + root, start + child
        keys[a], keys[b] = keys[b], keys[a]
        items[a], items[b] = items[b], items[a]
        root = child


@njit(cache=True)
def _build_kernel(vertices, closed, leaf_size):
    """Leaf boxes and the tree of :class:`SegmentIndex` (see there for the arrays)."""
    n_vert, n = vertices.shape
    nseg = n_vert if closed else n_vert - 1
    n_leaf = (nseg + leaf_size - 1) // leaf_size
    leaf_box = np.empty((n_leaf, 2 * n))
    centre = np.empty((n_leaf, n))
    for j in range(n_leaf):
        s0 = j * leaf_size
        s1 = min(s0 + leaf_size, nseg)
        for a in range(n):
            leaf_box[j, a] = vertices[s0, a]
            leaf_box[j, n + a] = vertices[s0, a]
        for v in range(s0 + 1, s1 + 1):  # the end vertex of the run is ``s1`` (mod N)
            vv = v if v < n_vert else 0
            for a in range(n):
                c = vertices[vv, a]
                if c < leaf_box[j, a]:
                    leaf_box[j, a] = c
                elif c > leaf_box[j, n + a]:
                    leaf_box[j, n + a] = c
        for a in range(n):
            centre[j, a] = 0.5 * (leaf_box[j, a] + leaf_box[j, n + a])

    n_node = 2 * n_leaf - 1
    node_box = np.empty((n_node, 2 * n))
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
    keys = np.empty(n_leaf)
    while n_task > 0:
        n_task -= 1
        node, start, stop, dep = t_node[n_task], t_start[n_task], t_stop[n_task], t_depth[n_task]
        depth = max(depth, dep)
        if stop - start == 1:
            j = perm[start]
            node_right[node] = -1
            node_segments[node, 0] = j * leaf_size
            node_segments[node, 1] = min((j + 1) * leaf_size, nseg)
            for a in range(2 * n):
                node_box[node, a] = leaf_box[j, a]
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
        for k in range(start, stop):
            keys[k] = centre[perm[k], axis]
        _heap_sort(keys, perm, start, stop)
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
            node_box[node, a] = min(node_box[left, a], node_box[right, a])
            node_box[node, n + a] = max(node_box[left, n + a], node_box[right, n + a])
        node_segments[node, 0] = min(node_segments[left, 0], node_segments[right, 0])
        node_segments[node, 1] = max(node_segments[left, 1], node_segments[right, 1])
    seg_data = np.zeros((nseg + 1, 2 * n + 1))
    for i in range(nseg + 1):
        for a in range(n):
            seg_data[i, a] = vertices[i if i < n_vert else 0, a]
    for i in range(nseg):
        l2 = 0.0
        for a in range(n):
            d = seg_data[i + 1, a] - seg_data[i, a]
            seg_data[i, n + a] = d
            l2 += d * d
        seg_data[i, 2 * n] = l2
    # Capsule of each leaf: the chord from its first to its last vertex, and the largest
    # distance of the run's vertices from it, inflated to cover rounding.
    node_capsule = np.zeros((n_node, 2 * n + 2))
    for node in range(n_node):
        if node_right[node] >= 0:
            continue
        s0 = node_segments[node, 0]
        s1 = node_segments[node, 1]
        l2 = 0.0
        size = 0.0
        for a in range(n):
            node_capsule[node, a] = seg_data[s0, a]
            d = seg_data[s1, a] - seg_data[s0, a]
            node_capsule[node, n + a] = d
            l2 += d * d
            size = max(size, abs(seg_data[s0, a]), abs(d))
        node_capsule[node, 2 * n] = l2
        r2 = 0.0
        for v in range(s0 + 1, s1):
            tn = 0.0
            for a in range(n):
                tn += (seg_data[v, a] - seg_data[s0, a]) * node_capsule[node, n + a]
            u = min(max(tn / l2 if l2 > 0.0 else 0.0, 0.0), 1.0)
            e2 = 0.0
            for a in range(n):
                e = seg_data[v, a] - (seg_data[s0, a] + u * node_capsule[node, n + a])
                e2 += e * e
            r2 = max(r2, e2)
        r = math.sqrt(r2)
        node_capsule[node, 2 * n + 1] = r * (1.0 + _CAPSULE_SLACK) + _CAPSULE_SLACK * (
            math.sqrt(n) * size + r)
    return node_box, node_right, node_segments, depth, seg_data, node_capsule


def build_index(vertices: np.ndarray, closed: bool, leaf_size: int = DEFAULT_LEAF_SIZE,
                grid: bool = False) -> SegmentIndex:
    """Build the bounding-volume hierarchy of a polyline, and optionally its grid.

    Fast enough to rebuild at every call for a time-varying curve: about 0.15 ms for
    ``N = 2000`` and 11 ms for ``N = 100000`` (``O(N log^2 N)``; see
    ``benchmarks/bench_segments.py``). The leaves are the runs of ``leaf_size`` consecutive
    segments; the tree over them is built by median splits of the leaf centres along the
    widest axis. The grid of leaf lists (module docstring) costs a query per cell, a few
    milliseconds to tens of milliseconds: worth it for a static polyline.

    Parameters
    ----------
    vertices : numpy.ndarray, shape (N, n)
        ``float64`` vertices, ``N >= 2``, ``n >= 1``, already validated, without consecutive
        duplicates (a zero-length segment is tolerated but never reported as interior).
    closed : bool
        Whether segment ``N - 1 -> 0`` closes the polyline.
    leaf_size : int
        Consecutive segments per leaf of the tree, ``>= 1``.
    grid : bool
        Also build the grid of leaf lists (in 2 and 3 dimensions, up to
        ``_GRID_MAX_LEAVES`` leaves; otherwise none is built).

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
    node_box, node_right, node_segments, depth, seg_data, node_capsule = _build_kernel(
        v, closed, leaf_size)
    index = SegmentIndex(v, closed, leaf_size, node_box, node_right, node_segments, int(depth),
                         seg_data, node_capsule, (0,) * v.shape[1])
    n_leaf = (node_right.shape[0] + 1) // 2
    if grid and v.shape[1] in (2, 3) and n_leaf <= _GRID_MAX_LEAVES:
        index = _with_grid(index, n_leaf)
    return index


def _with_grid(index: SegmentIndex, n_leaf: int) -> SegmentIndex:
    """The index with its grid of leaf lists (see the module docstring)."""
    v = index.vertices
    n = v.shape[1]
    lo, hi = v.min(axis=0), v.max(axis=0)
    margin = _GRID_MARGIN * float(np.max(hi - lo))
    lo, hi = lo - margin, hi + margin
    ext = hi - lo
    cells = min(max(_GRID_CELLS_PER_LEAF * n_leaf, _GRID_MIN_CELLS), _GRID_MAX_CELLS)
    edge = float(np.prod(ext)) ** (1.0 / n) / cells ** (1.0 / n)
    res = np.maximum(np.ceil(ext / edge), 1).astype(np.int64)
    cell = ext / res
    scale = float(np.max(np.abs(np.concatenate([lo, hi]))))
    # Half diagonal, inflated for the rounding of the cell index of a query near a cell wall.
    h = 0.5 * float(np.sqrt(np.sum(cell * cell))) * (1.0 + _GRID_SLACK) + (
        64.0 * np.finfo(np.float64).eps * math.sqrt(n) * scale)
    atol = _GRID_ATOL_REL * float(np.max(ext))
    starts, seeds, nodes, bounds = _build_grid(index.seg_data, index.closed, index.node_box,
                                               index.node_right, index.node_segments,
                                               index.node_capsule, index.depth, index.dim_tag,
                                               lo, cell, res, h, _GRID_RTOL, atol)
    if index.node_right.shape[0] > 1 << _GRID_NODE_BITS:
        raise AssertionError("too many nodes for the grid's list entries")
    head = n + len(starts) + len(seeds)
    quantum = _bound_quantum(float(bounds.max()) if len(bounds) else 0.0)
    grid_i = np.concatenate([res, starts + head, seeds,
                             nodes | (np.floor(bounds / quantum).astype(np.int64)
                                      << _GRID_NODE_BITS)])
    grid_f = np.concatenate([lo, 1.0 / cell, [_GRID_RTOL, atol, h], cell, [quantum]])
    return SegmentIndex(index.vertices, index.closed, index.leaf_size, index.node_box,
                        index.node_right, index.node_segments, index.depth, index.seg_data,
                        index.node_capsule, index.dim_tag, grid_f, grid_i,
                        _lanes(index.seg_data, n))


def _bound_quantum(largest: float) -> float:
    """The power of two that the grid's bounds are whole multiples of: the largest bound is
    below ``2 ** _GRID_BOUND_BITS`` of them (a relative resolution of about ``1e-14``)."""
    if not largest > 0.0:
        return 1.0
    return math.ldexp(1.0, math.frexp(largest)[1] - _GRID_BOUND_BITS)


def _lanes(seg_data: np.ndarray, n: int) -> np.ndarray:
    """The segments in lanes (:attr:`SegmentIndex.lanes`)."""
    nseg = seg_data.shape[0] - 1
    n_block = -(-nseg // LANES)
    rows = np.zeros((n_block * LANES, 3 * n + 1))
    rows[:nseg, :2 * n + 1] = seg_data[:nseg, :2 * n + 1]
    rows[:nseg, 2 * n + 1:] = seg_data[1:, :n]  # the end vertex of segment i is row i + 1
    return np.ascontiguousarray(rows.reshape(n_block, LANES, 3 * n + 1).transpose(0, 2, 1)).ravel()


@njit(cache=True)
def _build_grid(seg_data, closed, node_box, node_right, node_segments, node_capsule, depth,
                dim_tag, lo, cell, res, h, rtol, atol):
    """Each cell's list of leaves, nearest first: the offsets (``C + 1``), the seed segments
    (the closest to each cell's centre), the leaf nodes and the lower bounds of their distances
    from the cell's centre.

    A leaf enters the list of the cell of centre ``c`` when a lower bound of its distance
    from ``c`` (the larger of the distances to its box and to its capsule) is within
    ``R = ((D(c) + h)(1 + rtol) + atol + h)(1 + _GRID_SLACK)``, ``h`` the half diagonal.
    """
    dim = len(dim_tag)
    n_cells = 1
    for a in range(dim):
        n_cells *= res[a]
    centres = np.empty((n_cells, dim))
    for c in range(n_cells):
        rem = c
        for a in range(dim - 1, -1, -1):
            k = rem % res[a]
            rem //= res[a]
            centres[c, a] = lo[a] + (k + 0.5) * cell[a]
    out_seg, out_dist = _nearest_segments(centres, seg_data, node_box, node_right,
                                          node_segments, depth, dim)
    n_node = node_right.shape[0]
    starts = np.empty(n_cells + 1, dtype=np.int64)
    nodes = np.empty(16 * n_cells, dtype=np.int64)
    bounds = np.empty(16 * n_cells)
    found = np.empty(n_node, dtype=np.int64)
    found_lb = np.empty(n_node)
    stack = np.empty(depth + 1, dtype=np.int64)
    total = 0
    for c in range(n_cells):
        starts[c] = total
        reach = ((out_dist[c] + h) * (1.0 + rtol) + atol + h) * (1.0 + _GRID_SLACK)
        reach2 = reach * reach
        n_found = 0
        stack[0] = 0
        sp = 1
        while sp > 0:
            sp -= 1
            node = stack[sp]
            b2 = 0.0
            for a in range(dim):
                t = max(node_box[node, a] - centres[c, a],
                        centres[c, a] - node_box[node, dim + a], 0.0)
                b2 += t * t
            if b2 > reach2:
                continue
            if node_right[node] >= 0:
                stack[sp] = node + 1
                stack[sp + 1] = node_right[node]
                sp += 2
                continue
            c2 = _chord_d2(centres, c, node_capsule, node, dim)
            lb = max(math.sqrt(b2), math.sqrt(c2) - node_capsule[node, 2 * dim + 1])
            if lb > reach:
                continue
            found[n_found] = node
            found_lb[n_found] = lb
            n_found += 1
        if total + n_found > nodes.shape[0]:
            grown = np.empty(2 * nodes.shape[0] + n_found, dtype=np.int64)
            grown_b = np.empty(grown.shape[0])
            for k in range(total):
                grown[k] = nodes[k]
                grown_b[k] = bounds[k]
            nodes = grown
            bounds = grown_b
        _heap_sort(found_lb, found, np.int64(0), n_found)
        for k in range(n_found):
            nodes[total + k] = found[k]
            bounds[total + k] = found_lb[k]
        total += n_found
    starts[n_cells] = total
    return starts, out_seg, nodes[:total].copy(), bounds[:total].copy()


@njit(cache=True, error_model="numpy")
def _nearest_segments(points, seg_data, node_box, node_right, node_segments, depth, dim):
    """The segment nearest to each point (the smallest ``(D^2, segment)``) and its distance:
    the global minimum of the search, by a plain branch and bound over the tree (nearest box
    first), for the grid's cell centres. The same squared distances (:func:`_segment_d2`) as
    the search, and boxes are opened within ``_PRUNE_SLACK`` of the best (a foot can round to
    just outside its box), so the same minimum distance to the last bit; the segment is a
    seed, any minimizer serves."""
    m = points.shape[0]
    out_seg = np.empty(m, dtype=np.int64)
    out_dist = np.empty(m)
    stack = np.empty(depth + 1, dtype=np.int64)
    stack_lb = np.empty(depth + 1)
    for q in range(m):
        x = points[q]
        best_d2 = np.inf
        best_seg = 0
        stack[0] = 0
        stack_lb[0] = 0.0
        sp = 1
        while sp > 0:
            sp -= 1
            if stack_lb[sp] > best_d2 * (1.0 + _PRUNE_SLACK):
                continue
            node = stack[sp]
            while node_right[node] >= 0:
                left = node + 1
                right = node_right[node]
                d_left = 0.0
                d_right = 0.0
                for a in range(dim):
                    t = max(node_box[left, a] - x[a], x[a] - node_box[left, dim + a], 0.0)
                    d_left += t * t
                    t = max(node_box[right, a] - x[a], x[a] - node_box[right, dim + a], 0.0)
                    d_right += t * t
                if d_right < d_left:
                    near, d_near, far, d_far = right, d_right, left, d_left
                else:
                    near, d_near, far, d_far = left, d_left, right, d_right
                if d_far <= best_d2 * (1.0 + _PRUNE_SLACK):
                    stack[sp] = far
                    stack_lb[sp] = d_far
                    sp += 1
                if d_near > best_d2 * (1.0 + _PRUNE_SLACK):
                    node = -1
                    break
                node = near
            if node < 0:
                continue
            for i in range(node_segments[node, 0], node_segments[node, 1]):
                d2 = _segment_d2(x, seg_data, i, dim)[0]
                if d2 < best_d2:
                    best_d2 = d2
                    best_seg = i
        out_seg[q] = best_seg
        out_dist[q] = math.sqrt(best_d2)
    return out_seg, out_dist


# --------------------------------------------------------------------------------- kernels
# The query kernel is one function on purpose: numba reference-counts the arrays passed to a
# function that it does not inline, which costs more than the geometry of a leaf. Only scalar
# helpers are inlined into it. It is compiled on its own, not inlined into its callers
# (``_query_block``, which the batch kernels call, and the tree part of the one-point field
# kernel of ``vfnav.field._fast``): each is called once per block or per query outside the
# grid, and numba's IR inlining of a body this size doubled its compile time.


@njit(cache=True, error_model="numpy", inline="always")
def _segment_d2(x, seg_data, i, dim):
    """Squared distance from ``x`` to segment ``i``, its projection ``u`` and the clamped
    ``u`` of the foot (the end vertex itself at ``u >= 1``)."""
    tn = 0.0
    for a in range(dim):
        tn += (x[a] - seg_data[i, a]) * seg_data[i, dim + a]
    l2 = seg_data[i, 2 * dim]
    u = tn / l2 if l2 > 0.0 else 0.0
    # Foot without branches: a + u d, clamped; the end vertex itself at u >= 1.
    uc = min(max(u, 0.0), 1.0)
    d2 = 0.0
    for a in range(dim):
        f = seg_data[i, a] + uc * seg_data[i, dim + a]
        r = x[a] - (seg_data[i + 1, a] if uc >= 1.0 else f)
        d2 += r * r
    return d2, u, uc


@njit(cache=True, error_model="numpy", inline="always")
def _clamps_to_end(x, seg_data, i, dim):
    """Whether the projection of ``x`` on segment ``i`` clamps to its end vertex (``u >= 1``)."""
    tn = 0.0
    for a in range(dim):
        tn += (x[a] - seg_data[i, a]) * seg_data[i, dim + a]
    l2 = seg_data[i, 2 * dim]
    return l2 > 0.0 and tn / l2 >= 1.0


@njit(cache=True, error_model="numpy", inline="always")
def _chord_d2(points, q, node_capsule, node, dim):
    """Squared distance from ``points[q]`` to the chord of a leaf's capsule (its radius is
    ``node_capsule[node, 2 n + 1]``)."""
    tn = 0.0
    for a in range(dim):
        tn += (points[q, a] - node_capsule[node, a]) * node_capsule[node, dim + a]
    l2 = node_capsule[node, 2 * dim]
    u = min(max(tn / l2 if l2 > 0.0 else 0.0, 0.0), 1.0)
    c2 = 0.0
    for a in range(dim):
        r = points[q, a] - (node_capsule[node, a] + u * node_capsule[node, dim + a])
        c2 += r * r
    return c2


@njit(cache=True, inline="always")
def _grid_serves(grid_f, grid_i, rtol, atol, dim):
    """Whether there is a grid and it serves the tolerances ``rtol`` and ``atol``."""
    return grid_i.shape[0] > 0 and rtol <= grid_f[2 * dim] and atol <= grid_f[2 * dim + 1]


@njit(cache=True, inline="always")
def _grid_entry(grid_f, grid_i, pos, dim):
    """The list entry at ``grid_i[pos]``: the lower bound of its leaf's distance from the
    cell's centre, and the leaf's node (see ``_GRID_NODE_BITS``)."""
    v = grid_i[pos]
    return (v >> _GRID_NODE_BITS) * grid_f[3 * dim + 3], v & ((1 << _GRID_NODE_BITS) - 1)


@njit(cache=True, error_model="numpy", inline="always")
def _grid_cell_of(x, grid_f, grid_i, dim):
    """The cell of ``x`` in the grid (row-major index) and the distance of ``x`` from its
    centre; ``(-1, 0)`` when ``x`` is outside the grid."""
    cell = 0
    e2 = 0.0
    for a in range(dim):
        k = math.floor((x[a] - grid_f[a]) * grid_f[dim + a])
        if not 0 <= k < grid_i[a]:
            return -1, 0.0
        cell = cell * grid_i[a] + int(k)
        e = x[a] - (grid_f[a] + (k + 0.5) * grid_f[2 * dim + 3 + a])  # from the centre
        e2 += e * e
    return cell, math.sqrt(e2)


@njit(cache=True, error_model="numpy", inline="always")
def _grid_cell(x, grid_f, grid_i, dim):
    """The cell of ``x`` in the grid: the positions ``[start, stop)`` of its list of leaves in
    ``grid_i``, its seed segment and the distance of ``x`` from its centre; ``(0, -1, -1, 0)``
    when ``x`` is outside the grid."""
    cell, from_centre = _grid_cell_of(x, grid_f, grid_i, dim)
    if cell < 0:
        return 0, -1, -1, 0.0
    n_cells = (grid_i[dim] - dim - 1) // 2  # the lists start after C + 1 starts and C seeds
    return (grid_i[dim + cell], grid_i[dim + cell + 1], grid_i[dim + n_cells + 1 + cell],
            from_centre)


@njit(cache=True, error_model="numpy", inline="always")
def _lanes_d2(x, block, count, dim, d2_out, u_out):
    """:func:`_segment_d2` of the first ``count`` lanes of a block of :attr:`SegmentIndex.lanes`,
    in 2 or 3 dimensions (those of the grid): their squared distances into ``d2_out`` and
    their projections ``u`` into ``u_out`` (at the same positions).

    The same operations in the same order as :func:`_segment_d2`, lane by lane, so the same
    values to the last bit. Over lanes the loop compiles to vector instructions (IEEE
    arithmetic in each lane, nothing reassociated), which the row-per-segment layout does not
    allow, nor this loop when it reads the query from an array inside it.
    """
    x0 = x[0]
    x1 = x[1]
    x2 = x[2] if dim == 3 else 0.0
    w = LANES
    for k in range(count):  # from 0: a known non-negative index, as vectorizing needs
        tn = 0.0
        tn += (x0 - block[k]) * block[dim * w + k]
        tn += (x1 - block[w + k]) * block[(dim + 1) * w + k]
        if dim == 3:
            tn += (x2 - block[2 * w + k]) * block[(dim + 2) * w + k]
        l2 = block[2 * dim * w + k]
        u = tn / l2 if l2 > 0.0 else 0.0
        uc = min(max(u, 0.0), 1.0)
        end = uc >= 1.0
        d2 = 0.0
        r = x0 - (block[(2 * dim + 1) * w + k] if end else block[k] + uc * block[dim * w + k])
        d2 += r * r
        r = x1 - (block[(2 * dim + 2) * w + k] if end else
                  block[w + k] + uc * block[(dim + 1) * w + k])
        d2 += r * r
        if dim == 3:
            r = x2 - (block[(2 * dim + 3) * w + k] if end else
                      block[2 * w + k] + uc * block[(dim + 2) * w + k])
            d2 += r * r
        d2_out[k] = d2
        u_out[k] = u


@njit(cache=True, error_model="numpy")
def nearest_rows(q0, q1, points, seg_data, closed, node_capsule, node_segments, lanes,
                 dim_tag, rtol, atol, grid_f, grid_i, work, out_seg, out_u):
    """The global minimizers ``(segment, u)`` of queries ``[q0, q1)`` from their cells' lists.

    What :func:`closest` reports as the global minimizer, bit for bit, without the other
    minimizers: the smallest ``(D^2, segment)`` among the local minima, with the same pruning
    radius. It keeps one best minimum instead of a sorted buffer, starts with no radius (the
    first leaf of the list sets it), screens a leaf's segments with the best distance alone
    and computes their distances together (:func:`_lanes_d2`), so it does less per
    candidate: for a field, which needs the global minimizer only. A
    query outside the grid gets segment ``-1`` (all of them when there is no grid or the
    tolerances are beyond what it serves); the caller searches those with
    :func:`_query_rows`. ``lanes`` is :attr:`SegmentIndex.lanes`; ``work`` is float scratch
    of ``n + 2 LANES`` values.

    The loops over the queries are inside on purpose: inlined into a caller's loop one query
    at a time, the same code runs about 30 % slower. The cells of all the queries come first,
    in a loop of their own, 3-8 % faster than the cell of each query just before its scan.
    """
    dim = len(dim_tag)
    nseg = seg_data.shape[0] - 1
    served = _grid_serves(grid_f, grid_i, rtol, atol, dim)
    x = work[:dim]
    lane_d2 = work[dim:dim + LANES]
    lane_u = work[dim + LANES:dim + 2 * LANES]
    block_size = (3 * dim + 1) * LANES
    if not served:
        for q in range(q0, q1):
            out_seg[q] = -1
        return
    # First the cells of all the queries (kept in the outputs until the second loop reads
    # them): a loop without unpredictable branches, which overlaps from query to query.
    for q in range(q0, q1):
        out_seg[q], out_u[q] = _grid_cell_of(points[q], grid_f, grid_i, dim)
    for q in range(q0, q1):
        cell = out_seg[q]
        if cell < 0:
            continue
        c_pos = grid_i[dim + cell]
        c_end = grid_i[dim + cell + 1]
        from_centre = out_u[q]
        x_size = 0.0
        for a in range(dim):
            x[a] = points[q, a]
            x_size = max(x_size, abs(x[a]))
        slack = _CAPSULE_SLACK * math.sqrt(dim) * x_size
        # No radius yet: the first leaf of the list, the nearest to the cell's centre, sets it.
        radius = np.inf
        best_d2 = np.inf
        best_seg = -1
        best_u = 0.0
        while c_pos < c_end:
            bound, node = _grid_entry(grid_f, grid_i, c_pos, dim)
            if bound > (radius + from_centre) * (1.0 + _GRID_SLACK):
                break  # the rest of the list is beyond the radius
            c_pos += 1
            reach = radius + node_capsule[node, 2 * dim + 1] + slack
            if _chord_d2(points, q, node_capsule, node, dim) > reach * reach:
                continue
            # The leaf's segments, block by block (one block for the default leaf size). A
            # segment farther than the best one cannot win, and the best is within the radius,
            # so the best distance alone screens the lanes; the radius follows once per leaf.
            moved = False
            s0 = node_segments[node, 0]
            s1 = node_segments[node, 1]
            for g in range(s0 // LANES, (s1 - 1) // LANES + 1):
                k0 = max(s0 - g * LANES, 0)
                k1 = min(s1 - g * LANES, LANES)
                _lanes_d2(x, lanes[g * block_size:(g + 1) * block_size], k1, dim, lane_d2, lane_u)
                for k in range(k0, k1):
                    d2 = lane_d2[k]
                    i = g * LANES + k
                    if d2 > best_d2 or (d2 == best_d2 and i > best_seg):
                        continue
                    # A local minimum along the polyline (as in _query_rows, without a window)?
                    u = lane_u[k]
                    if not 0.0 < u < 1.0:
                        if u <= 0.0:
                            if (closed or i > 0) and not _clamps_to_end(
                                    x, seg_data, i - 1 if i > 0 else nseg - 1, dim):
                                continue
                        elif closed or i < nseg - 1:
                            continue
                    best_d2 = d2
                    best_seg = i
                    best_u = min(max(u, 0.0), 1.0)
                    moved = True
            if moved:
                radius = _radius(best_d2, rtol, atol)
        out_seg[q] = best_seg
        out_u[q] = best_u


@njit(cache=True)
def _radius(d2, rtol, atol):
    """Pruning radius ``D + atol + rtol D`` for the best distance ``D = sqrt(d2)``."""
    d = math.sqrt(d2)
    return d + atol + rtol * d


@njit(cache=True)
def _window(center, half, nseg, closed):
    """Searched segments ``(lo, width, wrap)`` of a window (5.1) of half width ``half``.

    The window is segments ``lo, lo + 1, ..., lo + width - 1`` modulo ``nseg``; ``wrap`` is
    True when it is a whole closed polyline (no end vertices).
    """
    h = max(half, 0)
    if closed:
        if 2 * h + 1 >= nseg:
            return 0, nseg, True
        return (center - h) % nseg, 2 * h + 1, False
    c = min(max(center, 0), nseg - 1)
    lo = max(c - h, 0)
    return lo, min(c + h, nseg - 1) - lo + 1, False


@njit(cache=True)
def _adjacent(f1, c1, f2, c2, nseg, cyclic):
    """Whether the segment sets ``{f1, f1 + 1}[:c1]`` and ``{f2, f2 + 1}[:c2]`` touch.

    They touch when they share a segment or hold neighbouring ones (cyclically on a closed
    polyline): their minimizers are then on one branch.
    """
    for a in range(c1):
        s1 = (f1 + a) % nseg
        for b in range(c2):
            s2 = (f2 + b) % nseg
            d = abs(s1 - s2)
            if cyclic and nseg - d < d:
                d = nseg - d
            if d <= 1:
                return True
    return False


@njit(cache=True, error_model="numpy")
def _query_rows(q0, q1, points, seg_data, closed, node_box, node_right, node_segments,
                node_capsule, depth, dim_tag, windowed, center_seg, half_width, rtol, atol,
                out_seg, out_u, out_dist, out_nmin, out_cseg, out_cu, work_f, work_i,
                work_rows, grid_f, grid_i):
    """Closest points of queries ``[q0, q1)`` by branch and bound over the tree.

    Each query searches the segments ``lo, ..., lo + width - 1`` (modulo ``nseg``): all of them,
    or with ``windowed`` the window of ``center_seg[q] +- half_width[q]`` (5.1). Nodes are
    visited nearest box first; a node is skipped when its box is beyond the pruning radius
    (the best distance plus the minimizer tolerance) or, for windows, when its segment hull
    misses the window, and a leaf when its capsule is beyond the radius. Every local minimum
    within the radius goes into a buffer sorted by distance, and the buffer is merged into
    distinct minimizers at the end.

    ``dim_tag`` is a tuple of length ``n``: its length is a compile-time constant, so the loops
    over coordinates are unrolled (one compiled specialization per dimension). ``work_f``,
    ``work_i`` and ``work_rows`` are the scratch arrays of :func:`_work_sizes` (the caller
    allocates them once, so that a one-point query allocates nothing; ``work_rows`` may have
    more columns than it uses, ``out_cu`` as many as ``out_cseg`` or more). ``grid_f`` and
    ``grid_i`` are the grid of :class:`SegmentIndex` (empty: none): a global query inside it
    whose tolerances it serves scans its cell's leaves instead of descending the tree.
    """
    dim = len(dim_tag)
    nseg = seg_data.shape[0] - 1
    n_cand = out_cseg.shape[1]
    size = _BUFFER_PER_CANDIDATE * n_cand
    stack_lb = work_f[:depth + 1]
    buf_d2 = work_f[depth + 1:depth + 1 + size]
    buf_u = work_f[depth + 1 + size:depth + 1 + 2 * size]
    x = work_f[depth + 1 + 2 * size:depth + 1 + 2 * size + dim]
    stack_node = work_i[:depth + 1]
    # segment, first segment of the set, set size
    buf_int = work_rows[:size]
    accepted = work_rows[size:size + n_cand]
    for q in range(q0, q1):
        x_size = 0.0
        for a in range(dim):
            x[a] = points[q, a]
            x_size = max(x_size, abs(x[a]))
        slack = _CAPSULE_SLACK * math.sqrt(dim) * x_size
        if windowed:
            lo, width, wrap = _window(center_seg[q], half_width[q], nseg, closed)
        else:
            lo, width, wrap = 0, nseg, closed
        hi = min(lo + width, nseg)  # the window is [lo, hi) and, past the end, [0, wrap_stop)
        wrap_stop = lo + width - nseg
        best_d2 = np.inf
        radius = np.inf
        radius2 = np.inf
        best_seg = 0
        best_u = 0.0
        # The cell's list of leaves [c_pos, c_end) when the query is inside the grid.
        c_pos, c_end, seed, from_centre = 0, -1, -1, 0.0
        if not windowed and _grid_serves(grid_f, grid_i, rtol, atol, dim):
            c_pos, c_end, seed, from_centre = _grid_cell(x, grid_f, grid_i, dim)
        if seed < 0 and q > q0 and not windowed:
            seed = out_seg[q - 1]
        if seed >= 0:
            # Warm start: the cell's seed, else the previous query's segment (consecutive
            # points of a trajectory are close), bounds the distance. Only the radius starts
            # lower, never below the final one, so every minimum within the final radius is
            # still collected.
            best_seg = seed
            best_d2, u, best_u = _segment_d2(x, seg_data, best_seg, dim)
            radius = _radius(best_d2, rtol, atol)
            radius2 = radius * radius * (1.0 + _PRUNE_SLACK)
        n_buf = 0
        stack_node[0] = 0
        stack_lb[0] = 0.0
        sp = 1
        while True:
            if c_end >= 0:
                # The rest of the list is beyond the radius: a leaf at least ``lb`` from the
                # centre is at least ``lb - |x - centre|`` from the query.
                if c_pos == c_end:
                    break
                bound, node = _grid_entry(grid_f, grid_i, c_pos, dim)
                if bound > (radius + from_centre) * (1.0 + _GRID_SLACK):
                    break
                c_pos += 1
            elif sp == 0:
                break
            else:
                sp -= 1
                if stack_lb[sp] > radius2:
                    continue
                node = stack_node[sp]
            # Descend to a leaf through the nearer children, pushing the farther ones.
            while node >= 0 and node_right[node] >= 0:
                left = node + 1
                right = node_right[node]
                d_left = 0.0
                d_right = 0.0
                for a in range(dim):
                    t = max(node_box[left, a] - x[a], x[a] - node_box[left, dim + a], 0.0)
                    d_left += t * t
                    t = max(node_box[right, a] - x[a], x[a] - node_box[right, dim + a], 0.0)
                    d_right += t * t
                if windowed:  # skip subtrees whose segments all lie outside the window
                    if not (node_segments[left, 1] > lo and node_segments[left, 0] < hi
                            or node_segments[left, 0] < wrap_stop):
                        d_left = np.inf
                    if not (node_segments[right, 1] > lo and node_segments[right, 0] < hi
                            or node_segments[right, 0] < wrap_stop):
                        d_right = np.inf
                if d_right < d_left:
                    near, d_near, far, d_far = right, d_right, left, d_left
                else:
                    near, d_near, far, d_far = left, d_left, right, d_right
                if d_far <= radius2:
                    stack_node[sp] = far
                    stack_lb[sp] = d_far
                    sp += 1
                node = near if d_near <= radius2 else -1
            if node < 0:
                continue
            # Skip the leaf when its capsule is beyond the radius.
            reach = radius + node_capsule[node, 2 * dim + 1] + slack
            if _chord_d2(points, q, node_capsule, node, dim) > reach * reach:
                continue
            # Leaf: its run of segments within the window (two parts when the window wraps).
            for part in range(2):
                if part == 0:
                    i0 = max(node_segments[node, 0], lo)
                    i1 = min(node_segments[node, 1], hi)
                else:
                    i0 = node_segments[node, 0]
                    i1 = min(node_segments[node, 1], wrap_stop)
                for i in range(i0, i1):
                    d2, u, uc = _segment_d2(x, seg_data, i, dim)
                    if d2 > radius2:
                        continue
                    if d2 < best_d2:
                        best_d2 = d2
                        radius = _radius(d2, rtol, atol)
                        radius2 = radius * radius * (1.0 + _PRUNE_SLACK)
                        best_seg = i
                        best_u = uc
                    # Is it a local minimum along the polyline, and on which segments?
                    pos = i - lo if i >= lo else i - lo + nseg
                    if 0.0 < u < 1.0:  # interior foot: always
                        set_first, set_count = i, 1
                    elif u <= 0.0:  # start vertex: if the previous segment clamps to it too
                        if wrap or pos > 0:
                            p = i - 1 if i > 0 else nseg - 1
                            if not _clamps_to_end(x, seg_data, p, dim):
                                continue
                            set_first, set_count = p, 2
                        else:
                            set_first, set_count = i, 1
                    else:  # end vertex: counted by the next segment unless it ends the search
                        if wrap or pos < width - 1:
                            continue
                        set_first, set_count = i, 1
                    # Insert into the buffer sorted by (d2, segment), keeping the smallest.
                    if n_buf == size:
                        k = size - 1
                        if d2 > buf_d2[k] or (d2 == buf_d2[k] and i >= buf_int[k, 0]):
                            continue
                    else:
                        k = n_buf
                        n_buf += 1
                    while k > 0 and (buf_d2[k - 1] > d2 or (buf_d2[k - 1] == d2
                                                            and buf_int[k - 1, 0] > i)):
                        buf_d2[k] = buf_d2[k - 1]
                        buf_u[k] = buf_u[k - 1]
                        buf_int[k, 0] = buf_int[k - 1, 0]
                        buf_int[k, 1] = buf_int[k - 1, 1]
                        buf_int[k, 2] = buf_int[k - 1, 2]
                        k -= 1
                    buf_d2[k] = d2
                    buf_u[k] = uc
                    buf_int[k, 0] = i
                    buf_int[k, 1] = set_first
                    buf_int[k, 2] = set_count
        # Distinct minimizers: the buffered minima within the tolerance, in increasing
        # distance, each merged into an accepted one on the same or a neighbouring segment.
        for k in range(n_cand):
            out_cseg[q, k] = -1
            out_cu[q, k] = np.nan
        if n_buf == 0:  # cannot happen in exact arithmetic; keep the best segment
            out_seg[q] = best_seg
            out_u[q] = best_u
            out_dist[q] = math.sqrt(best_d2)
            out_nmin[q] = 1
            out_cseg[q, 0] = best_seg
            out_cu[q, 0] = best_u
            continue
        d = math.sqrt(best_d2)
        limit = d + atol + rtol * d
        n_acc = 0
        for e in range(n_buf):
            if e > 0 and math.sqrt(buf_d2[e]) > limit:
                break
            merged = False
            for k in range(n_acc):
                if _adjacent(accepted[k, 0], accepted[k, 1], buf_int[e, 1], buf_int[e, 2],
                             nseg, closed):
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
def _work_sizes(depth, n_cand, dim):
    """Lengths of the float and int scratch arrays of :func:`_query_rows`, and the rows of
    its scratch table (``_WORK_COLUMNS`` int64 columns)."""
    size = _BUFFER_PER_CANDIDATE * n_cand
    return depth + 1 + 2 * size + dim, depth + 1, size + n_cand


#: Columns of the int scratch table of :func:`_query_rows` (a minimum's segment, the first
#: segment of its set and the set's size).
_WORK_COLUMNS = 3


@njit(cache=True)
def _work(depth, n_cand, dim):
    """Fresh scratch arrays of :func:`_query_rows`."""
    nf, ni, rows = _work_sizes(depth, n_cand, dim)
    return np.empty(nf), np.empty(ni, dtype=np.int64), np.empty((rows, _WORK_COLUMNS),
                                                                 dtype=np.int64)


@njit(cache=True, error_model="numpy", nogil=True)
def _query_block(q0, q1, points, seg_data, closed, node_box, node_right, node_segments,
                 node_capsule, depth, dim_tag, windowed, center_seg, half_width, rtol, atol,
                 out_seg, out_u, out_dist, out_nmin, out_cseg, out_cu, grid_f, grid_i):
    """Queries ``[q0, q1)`` of :func:`_query_rows` with fresh scratch.

    Not inlined: the batch kernels call it (one call per block costs nothing per query), so
    the search is compiled once per argument types here rather than into each of them. It
    releases the GIL: :func:`_run` runs blocks of a large batch on threads.
    """
    work_f, work_i, work_rows = _work(depth, out_cseg.shape[1], len(dim_tag))
    _query_rows(q0, q1, points, seg_data, closed, node_box, node_right, node_segments,
                node_capsule, depth, dim_tag, windowed, center_seg, half_width, rtol, atol,
                out_seg, out_u, out_dist, out_nmin, out_cseg, out_cu, work_f, work_i,
                work_rows, grid_f, grid_i)


@njit(cache=True, inline="always")
def search(q0, q1, points, seg_data, closed, node_box, node_right, node_segments, node_capsule,
           depth, dim_tag, windowed, center_seg, half_width, rtol, atol, out_seg, out_u,
           out_dist, out_nmin, out_cseg, out_cu, grid_f, grid_i):
    """:func:`_query_block` for compiled callers, with its arguments of plain types.

    Inlined into its caller: it only converts the indices, flags and tag that a caller may
    pass as constants (literal types) to ``int64``, ``bool`` and :func:`vfnav._jit.plain_tag`,
    so that every caller, and the Python entry points, share one compiled search per
    dimension and array types (each specialization of the search costs seconds of compiling).
    """
    _query_block(np.int64(q0), np.int64(q1), points, seg_data, np.bool_(closed), node_box,
                 node_right, node_segments, node_capsule, np.int64(depth), plain_tag(dim_tag),
                 np.bool_(windowed), center_seg, half_width, np.float64(rtol),
                 np.float64(atol), out_seg, out_u, out_dist, out_nmin, out_cseg, out_cu, grid_f,
                 grid_i)


@njit(cache=True)
def _query_serial(points, seg_data, closed, node_box, node_right, node_segments, node_capsule,
                  depth, dim_tag, windowed, center_seg, half_width, rtol, atol, out_seg, out_u,
                  out_dist, out_nmin, out_cseg, out_cu, grid_f, grid_i):
    """All queries on the calling thread."""
    search(0, points.shape[0], points, seg_data, closed, node_box, node_right, node_segments,
           node_capsule, depth, dim_tag, windowed, center_seg, half_width, rtol, atol, out_seg,
           out_u, out_dist, out_nmin, out_cseg, out_cu, grid_f, grid_i)


# ------------------------------------------------------------------------------ interface


_NO_WINDOW = np.zeros(0, dtype=np.int64)


def _outputs(m: int, max_candidates: int) -> tuple[np.ndarray, ...]:
    """Uninitialised output arrays of :class:`ClosestSegments` for ``m`` queries."""
    return (np.empty(m, dtype=np.int64), np.empty(m), np.empty(m), np.empty(m, dtype=np.int64),
            np.empty((m, max_candidates), dtype=np.int64), np.empty((m, max_candidates)))


#: :func:`_outputs` for compiled callers.
outputs = njit(cache=True)(_outputs)


def _run(m: int, *args: Any) -> None:
    """The serial kernel, or from ``_PARALLEL_MIN_QUERIES`` queries blocks of at least
    ``_CHUNK`` queries on threads (:func:`vfnav._jit.run_rows`)."""
    if m >= _PARALLEL_MIN_QUERIES:
        def block(r0: int, r1: int) -> int:
            _query_block(r0, r1, *args)
            return 0

        run_rows(block, m, _CHUNK)
    else:
        _query_serial(*args)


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

    A local minimum of the distance along the polyline within ``atol + rtol * D`` of the global
    distance ``D`` is a minimizer; minimizers on the same or adjacent segments are one branch
    (see the module docstring). Batches of ``_PARALLEL_MIN_QUERIES`` points or more run on all
    numba threads.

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
    _run(points.shape[0], points, index.seg_data, index.closed, index.node_box,
         index.node_right, index.node_segments, index.node_capsule, index.depth, index.dim_tag,
         False, _NO_WINDOW, _NO_WINDOW, float(rtol), float(atol), *out, index.grid_f,
         index.grid_i)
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
    center = np.empty(m, dtype=np.int64)  # fresh writable copies: one compiled signature
    center[...] = center_seg
    half = np.empty(m, dtype=np.int64)
    half[...] = half_width
    out = _outputs(m, k)
    _run(m, points, index.seg_data, index.closed, index.node_box, index.node_right,
         index.node_segments, index.node_capsule, index.depth, index.dim_tag, True, center,
         half, float(rtol), float(atol), *out, index.grid_f, index.grid_i)
    return ClosestSegments(*out)
