"""Curves given as a sequence of points, with exact point-to-segment geometry."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from .._validation import (
    MAX_POINTS,
    as_bool,
    as_finite_array,
    as_finite_scalar,
    as_points,
    as_positive,
    expected,
)
from . import _segments
from ._base import (
    _DISTANCE_ATOL,
    DEFAULT_UNIQUE_RTOL,
    MAX_CANDIDATES,
    ClosestPoint,
    Curve,
    _row_norm,
    _row_sum,
)

__all__ = ["Polyline", "PolylineGeometry"]

#: Two consecutive points closer than this fraction of the curve's extent are one point.
_REPEAT_RTOL = 1e-12

#: A polyline whose largest coordinate exceeds this multiple of its extent is computed about
#: its first vertex (:attr:`PolylineGeometry.origin`): the rounding of its geometry is then
#: relative to the extent, not to the coordinates (1e3 keeps it within ~1e-13 of the extent).
_LOCAL_ORIGIN_RATIO = 1e3

#: A corner tangent made orthogonal to ``D`` shorter than this is degenerate (``D`` along the
#: mean direction): the segment's direction is kept.
_TANGENT_EPS = 1e-12


def _hairpin_normal(d: np.ndarray) -> np.ndarray:
    """A unit normal ``e`` of unit directions ``d``, shape (m, n), fixed by ``d`` alone.

    In 2-D the left normal (the half circle of a doubling-back corner turns left); in more
    dimensions the coordinate axis least aligned with ``d``, made orthogonal to it.
    """
    if d.shape[-1] == 2:
        return np.stack([-d[:, 1], d[:, 0]], axis=-1)
    k = np.argmin(np.abs(d), axis=-1)
    e = -d[np.arange(len(d)), k][:, None] * d
    e[np.arange(len(d)), k] += 1.0
    return e / _row_norm(e)[:, None]


def _clean_points(points: np.ndarray, closed: bool, name: str = "points") -> np.ndarray:
    """Drop consecutive repeated points (and a closing repeat of the first point)."""
    extent = float(np.linalg.norm(points.max(axis=0) - points.min(axis=0)))
    if extent == 0.0:
        raise expected(name, "contain at least 2 distinct points", "all points equal")
    step = np.linalg.norm(np.diff(points, axis=0), axis=-1)
    keep = np.concatenate([[True], step > _REPEAT_RTOL * extent])
    pts = points[keep]
    if closed and len(pts) > 1 and np.linalg.norm(pts[-1] - pts[0]) <= _REPEAT_RTOL * extent:
        pts = pts[:-1]
    need = 3 if closed else 2
    if len(pts) < need:
        raise expected(name, f"contain at least {need} distinct points for a "
                       f"{'closed' if closed else 'open'} curve", f"{len(pts)}")
    return np.ascontiguousarray(pts)


def _smooth(points: np.ndarray, closed: bool, passes: int) -> np.ndarray:
    """Moving average (1/4, 1/2, 1/4) applied ``passes`` times; open ends stay fixed."""
    p = points.copy()
    for _ in range(passes):
        if closed:
            p = 0.25 * np.roll(p, 1, axis=0) + 0.5 * p + 0.25 * np.roll(p, -1, axis=0)
        else:
            p[1:-1] = 0.25 * p[:-2] + 0.5 * p[1:-1] + 0.25 * p[2:]
    return p


def _densify(points: np.ndarray, closed: bool, max_length: float) -> np.ndarray:
    """Insert points so that no segment is longer than ``max_length`` (refused when that takes
    more than :data:`vfnav._validation.MAX_POINTS` points, before any is made)."""
    nxt = np.roll(points, -1, axis=0) if closed else points[1:]
    base = points if closed else points[:-1]
    lengths = np.linalg.norm(nxt - base, axis=-1)
    pieces_f = np.maximum(1.0, np.ceil(lengths / max_length))
    total = float(np.sum(pieces_f))
    if total > MAX_POINTS:
        raise expected("densify", f"give at most {MAX_POINTS} points (the limit of a polyline); "
                       f"densify={max_length:g} on a length of {float(lengths.sum()):g} would give",
                       f"{total:.3g}")
    pieces = pieces_f.astype(int)
    out = [base[i] + (nxt[i] - base[i]) * (np.arange(k)[:, None] / k)
           for i, k in enumerate(pieces)]
    if not closed:
        out.append(points[-1:])
    return np.concatenate(out)


@dataclass(frozen=True, eq=False)
class PolylineGeometry:
    """The arrays a polyline is made of, for compiled kernels that take them as they are.

    The arrays are the polyline's own (not copies): read them, never write them.

    Attributes
    ----------
    vertices : numpy.ndarray, shape (N, n)
        Vertices minus :attr:`origin`, in the units of the points (the index is built on them).
    lengths : numpy.ndarray, shape (N_seg,)
        Segment lengths (``N_seg = N`` closed, ``N - 1`` open).
    cumulative : numpy.ndarray, shape (N_seg + 1,)
        Arc length at the start of each segment, then the total length: the parameter ``s``
        of the vertices.
    directions : numpy.ndarray, shape (N_seg, n)
        Unit direction of each segment.
    index : vfnav.curves._segments.SegmentIndex
        The segment index (bounding-volume tree and grid) of the exact closest-point search.
    atol : float
        Absolute distance slack under which two minimizers are one distance (rounding,
        relative to the length), in the units of the points.
    origin : numpy.ndarray, shape (n,), or None
        The local origin of a polyline far from the origin (its first vertex), None for the
        others: a kernel subtracts it from the query points before searching the index.
    """

    vertices: np.ndarray
    lengths: np.ndarray
    cumulative: np.ndarray
    directions: np.ndarray
    index: _segments.SegmentIndex
    atol: float
    origin: np.ndarray | None = None


class Polyline(Curve):
    """A closed or open polyline in ``R^n``, parametrized by arc length.

    Closest points are exact (point-to-segment geometry over a tree of segment boxes). The
    curve's parameter ``s`` is the arc length from the first point. A polyline is treated as
    samples of a smooth curve: minimizers on adjacent segments are one branch, and the
    tangent at a vertex minimizer is the one of the rounded corner (orthogonal to ``D``).

    A polyline far from the origin (coordinates beyond ``1e3`` times its extent, such as a
    map frame's) is computed about its first vertex, so that its closest points are exact
    relative to its extent, not to its coordinates; points and vertices stay in the frame
    they were given in.

    Use :meth:`from_points` to build one.

    Parameters
    ----------
    vertices : numpy.ndarray, shape (N, n)
        Distinct consecutive vertices (already cleaned by :meth:`from_points`).
    closed : bool
        Whether the last vertex joins the first.
    """

    def __init__(self, vertices: np.ndarray, closed: bool) -> None:
        self._vertices = np.ascontiguousarray(vertices, dtype=np.float64)
        # Far from the origin (coordinates beyond _LOCAL_ORIGIN_RATIO times the extent), the
        # geometry is computed about the first vertex: differences of nearby coordinates are
        # exact there, whereas products of large ones lose the small segments' digits.
        box = self._vertices.max(axis=0) - self._vertices.min(axis=0)
        size = float(np.sqrt(np.sum(box * box)))
        far = float(np.abs(self._vertices).max()) > _LOCAL_ORIGIN_RATIO * size
        self._origin = self._vertices[0].copy() if far else None
        local = self._vertices - self._origin if far else self._vertices
        self._local = local
        self._index = _segments.build_index(local, bool(closed), grid=True)
        nxt = np.roll(local, -1, axis=0) if closed else local[1:]
        base = local if closed else local[:-1]
        edges = nxt - base
        self._lengths = np.linalg.norm(edges, axis=-1)
        self._directions = edges / self._lengths[:, None]
        self._cum = np.concatenate([[0.0], np.cumsum(self._lengths)])
        self._atol = _DISTANCE_ATOL * max(1.0, float(self._cum[-1]))
        super().__init__(self._vertices.shape[1], (0.0, float(self._cum[-1])), closed, False,
                         samples=max(8, len(self._lengths)))
        self._geometry = PolylineGeometry(local, self._lengths, self._cum, self._directions,
                                          self._index, self._atol, self._origin)

    @classmethod
    def from_points(
        cls,
        points: Any,
        closed: bool,
        *,
        densify: float | None = None,
        smooth: int = 0,
    ) -> Polyline:
        """Build a polyline from a sequence of points.

        Consecutive repeated points are removed (and, for a closed curve, a last point equal
        to the first).

        Parameters
        ----------
        points : array_like, shape (N, n)
            Points in order along the curve, ``n >= 2``.
        closed : bool
            Whether the last point joins the first.
        densify : float, optional
            Maximum segment length: longer segments are split into equal pieces.
        smooth : int
            Passes of a (1/4, 1/2, 1/4) moving average over the points, applied after the
            densification (the ends of an open curve stay fixed).

        Returns
        -------
        Polyline
            The curve.
        """
        closed = as_bool(closed, "closed")
        pts = as_points(points, None, "points")
        if pts.ndim != 2 or pts.shape[1] < 2 or len(pts) == 0:
            raise expected("points", "have shape (N, n) with N >= 2 and n >= 2", pts.shape)
        if len(pts) > MAX_POINTS:
            raise expected("points", f"hold at most {MAX_POINTS} points", len(pts))
        pts = _clean_points(pts, bool(closed))
        if densify is not None:
            pts = _densify(pts, bool(closed), as_positive(densify, "densify"))
        if int(smooth) != smooth or smooth < 0:
            raise expected("smooth", "be an integer >= 0", smooth)
        if smooth:
            pts = _clean_points(_smooth(pts, bool(closed), int(smooth)), bool(closed))
        return cls(pts, bool(closed))

    @property
    def smooth(self) -> bool:
        """False: a polyline's tangent jumps at its vertices."""
        return False

    def closest_near(self, p: Any, s_guess: Any, t: float = 0.0, *, window: float | None = None
                     ) -> ClosestPoint:
        """Closest point within a few segments of ``s_guess`` (the branch of the guess).

        Parameters
        ----------
        p : array_like, shape (..., n)
            Query points.
        s_guess : array_like, shape (...)
            Arc lengths on the wanted branch.
        t : float
            Time, s (unused).
        window : float, optional
            Half width in arc length; defaults to two mean segment lengths.

        Returns
        -------
        ClosestPoint
            Record with the leading shape of ``p``.
        """
        w = 2.0 * float(np.mean(self._lengths)) if window is None else window
        return self.closest_local(p, s_guess, t, window=w)

    @property
    def vertices(self) -> np.ndarray:
        """Vertices, shape (N, n)."""
        return self._vertices

    @property
    def geometry(self) -> PolylineGeometry:
        """The polyline's arrays and segment index (:class:`PolylineGeometry`)."""
        return self._geometry

    # ------------------------------------------------------------------ evaluation
    def _locate(self, s: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        k = np.clip(np.searchsorted(self._cum, s, side="right") - 1, 0, len(self._lengths) - 1)
        return k, s - self._cum[k]

    def derivatives(self, s: np.ndarray, t: float = 0.0, order: int = 2) -> tuple[np.ndarray, ...]:
        """Evaluate the polyline and its derivatives in arc length.

        Parameters
        ----------
        s : numpy.ndarray, shape (m,)
            Arc lengths.
        t : float
            Time, s (unused: polylines are static).
        order : int
            Highest derivative wanted (0 to 3). Derivatives of order 2 and 3 are zero.

        Returns
        -------
        tuple of numpy.ndarray, each shape (m, n)
            ``(r, dr/ds, ...)``.
        """
        k, local = self._locate(self.wrap(np.asarray(s, dtype=np.float64)))
        r = self._local[k] + local[:, None] * self._directions[k]
        out = [r if self._origin is None else r + self._origin]
        if order >= 1:
            out.append(self._directions[k].copy())
        for _ in range(2, order + 1):
            out.append(np.zeros_like(out[0]))
        return tuple(out)

    def max_curvature(self, t: float = 0.0) -> float:
        """Largest discrete (Menger) curvature at the vertices.

        The curvature of the circle through each vertex and its two neighbours, which is the
        curvature of the smooth curve the vertices sample.

        Parameters
        ----------
        t : float
            Time, s (unused).

        Returns
        -------
        float
            ``kappa_max``, 1/units.
        """
        v = self._local
        if self.closed:
            a, b, c = np.roll(v, 1, axis=0), v, np.roll(v, -1, axis=0)
        else:
            if len(v) < 3:
                return 0.0
            a, b, c = v[:-2], v[1:-1], v[2:]
        u, w = b - a, c - b
        la, lb, lc = (np.linalg.norm(x, axis=-1) for x in (u, w, c - a))
        cross2 = np.maximum((la * lb) ** 2 - np.sum(u * w, axis=-1) ** 2, 0.0)
        return float(np.max(2.0 * np.sqrt(cross2) / (la * lb * lc)))

    def _corner_tangent(self, seg: np.ndarray, u: np.ndarray, vec: np.ndarray,
                        dist: np.ndarray, cyclic: bool | None = None) -> np.ndarray:
        """Unit tangent at closest points ``(seg, u)`` with distance vectors ``vec``.

        Inside a segment, its direction. At a vertex joining two segments, the tangent of the
        rounded corner: the mean of the two directions, made orthogonal to ``D`` (Lemma 2,
        (3.13)); on the vertex itself (``D = 0``) the mean alone. At the end vertex of an open
        polyline, the direction of its one segment (a closest point there is not a critical
        point, and ``D`` need not be orthogonal to the curve). ``cyclic`` (default:
        :attr:`closed`) says whether the last segment joins the first (on a torus, an open
        polyline may).

        At a vertex where the polyline doubles back (the two directions opposite, so their mean
        vanishes), the corner is rounded by a half circle in the plane of the incoming
        direction ``d`` and a fixed unit normal ``e`` of it (:func:`_hairpin_normal`), and the
        tangent is that half circle's at the angle of ``D``: with ``a = D.d`` and ``b = D.e``,
        ``T* = (a e - b d) / sqrt(a^2 + b^2)``, orthogonal to ``D`` as (3.13) asks, so the
        field keeps its norm (Lemma 7) and turns the robot round the tip. Where ``D`` is
        orthogonal to that plane (3-D and up, ``a = b = 0``), ``d`` itself, orthogonal to ``D``
        too.
        """
        nseg = len(self._lengths)
        tan = self._directions[seg]  # (a gather: a new array)
        at_start, at_end = u <= 0.0, u >= 1.0
        cyc = self.closed if cyclic is None else cyclic
        if cyc:
            corner = at_start | at_end
        else:
            corner = (at_start & (seg > 0)) | (at_end & (seg < nseg - 1))
        # Only the corners change: work on them alone (most closest points are inside segments).
        idx = np.flatnonzero(corner)
        if idx.size == 0:
            return tan
        seg_c, start_c = seg[idx], at_start[idx]
        if cyc:
            other = np.where(start_c, (seg_c - 1) % nseg, (seg_c + 1) % nseg)
        else:
            other = np.clip(np.where(start_c, seg_c - 1, seg_c + 1), 0, nseg - 1)
        tan_c = tan[idx]
        dist_c = dist[idx]
        avg = tan_c + self._directions[other]
        dhat = vec[idx] / np.where(dist_c > 0, dist_c, 1.0)[:, None]
        proj = avg - _row_sum(avg * dhat)[:, None] * dhat
        pn = _row_norm(proj)
        an = _row_norm(avg)
        off = (dist_c > 0) & (pn > _TANGENT_EPS * np.maximum(an, 1.0))
        on = (dist_c == 0) & (an > _TANGENT_EPS)
        pin = (dist_c > 0) & ~off
        d_in = np.where(start_c[:, None], self._directions[other], tan_c)[pin]
        tan_c = np.where(off[:, None], proj / np.where(off, pn, 1.0)[:, None], tan_c)
        if np.any(pin):
            # A vertex where the polyline doubles back: the tangent of the rounding half circle.
            e = _hairpin_normal(d_in)
            a = _row_sum(dhat[pin] * d_in)
            b = _row_sum(dhat[pin] * e)
            r = np.hypot(a, b)
            ok = r > _TANGENT_EPS
            hp = (a[:, None] * e - b[:, None] * d_in) / np.where(ok, r, 1.0)[:, None]
            tan_c[pin] = np.where(ok[:, None], hp, d_in)
        tan[idx] = np.where(on[:, None], avg / np.where(on, an, 1.0)[:, None], tan_c)
        return tan

    # ------------------------------------------------------------------ length
    def length(self, t: float = 0.0) -> float:
        """Length of the polyline, the sum of its segment lengths.

        Parameters
        ----------
        t : float
            Time, s (unused).

        Returns
        -------
        float
            Length, in the units of the points.
        """
        as_finite_scalar(t, "t")
        return float(self._cum[-1])

    def arc_length(self, s: Any, t: float = 0.0) -> np.ndarray:
        """Arc length from the first point to ``s``, which is ``s`` itself (clipped).

        Parameters
        ----------
        s : array_like, shape (...)
            Parameters inside the interval.
        t : float
            Time, s (unused).

        Returns
        -------
        numpy.ndarray, shape (...)
            Arc length, in the units of the points.
        """
        as_finite_scalar(t, "t")
        return np.clip(np.asarray(s, dtype=np.float64), 0.0, self._cum[-1])

    def parameter_at_length(self, ell: Any, t: float = 0.0) -> np.ndarray:
        """Inverse of :meth:`arc_length`: the parameter is the arc length already.

        Parameters
        ----------
        ell : array_like, shape (...)
            Arc lengths in ``[0, length]``.
        t : float
            Time, s (unused).

        Returns
        -------
        numpy.ndarray, shape (...)
            Parameters ``s = ell``.
        """
        as_finite_scalar(t, "t")
        ell = as_finite_array(ell, "ell")
        total = self._cum[-1]
        if ell.size and (ell.min() < 0.0 or ell.max() > total):
            raise expected("ell", f"lie in [0, {total:.6g}]", (float(ell.min()), float(ell.max())))
        return ell.copy()

    def _reach_frame(self, m: int, t: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Vertices (at most ``m``, evenly picked) and the tangents of the rounded corners."""
        v = self._vertices
        d = self._directions
        if self.closed:
            T = d + np.roll(d, 1, axis=0)
        else:
            T = np.vstack([d[:1], d[:-1] + d[1:], d[-1:]])
        T /= np.linalg.norm(T, axis=-1, keepdims=True)
        idx = np.unique(np.linspace(0, len(v) - 1, min(m, len(v))).round().astype(np.int64))
        return self._cum[idx], v[idx], T[idx]

    # ------------------------------------------------------------------ closest point
    def closest(self, p: Any, t: float = 0.0, *,
                unique_rtol: float = DEFAULT_UNIQUE_RTOL) -> ClosestPoint:
        """Exact global closest point (3.1)-(3.4) to each query point.

        Parameters
        ----------
        p : array_like, shape (..., n)
            Query points.
        t : float
            Time, s (unused: polylines are static).
        unique_rtol : float
            Relative tolerance under which a second minimizer makes the point non-unique.

        Returns
        -------
        ClosestPoint
            Record with the leading shape of ``p``.
        """
        return Curve.closest(self, p, t, unique_rtol=unique_rtol)

    def closest_unchecked(self, p: np.ndarray, t: float,
                          unique_rtol: float = DEFAULT_UNIQUE_RTOL) -> ClosestPoint:
        q = self._to_local(p.reshape(-1, self.dim))
        res = _segments.closest(self._index, q, rtol=unique_rtol, atol=self._atol,
                                max_candidates=MAX_CANDIDATES)
        return self._record(q, res, p.shape[:-1])

    def closest_local(
        self,
        p: Any,
        s_previous: Any,
        t: float = 0.0,
        *,
        window: float | None = None,
        unique_rtol: float = DEFAULT_UNIQUE_RTOL,
    ) -> ClosestPoint:
        """Exact closest point within an arc-length window around a previous parameter (5.1).

        Parameters
        ----------
        p : array_like, shape (..., n)
            Query points.
        s_previous : array_like, shape (...)
            Previous closest arc length for each query point (the explicit warm start).
        t : float
            Time, s (unused).
        window : float, optional
            Half width of the searched window, in arc length; defaults to 1/20 of the length.
            The searched segments cover ``[s_previous - window, s_previous + window]``, and at
            most two segments more on each side.
        unique_rtol : float
            Relative tolerance under which a second minimizer makes the point non-unique.

        Returns
        -------
        ClosestPoint
            Record with the leading shape of ``p``.
        """
        q, s_prev, t, width, unique_rtol, lead = self._local_arguments(
            p, s_previous, t, window, unique_rtol)
        q = self._to_local(q)
        center, half = self._window_segments(s_prev, width)
        res = _segments.closest_window(self._index, q, center, half,
                                       rtol=unique_rtol, atol=self._atol,
                                       max_candidates=MAX_CANDIDATES)
        return self._record(q, res, lead)

    def _window_segments(self, s_prev: np.ndarray, width: float
                         ) -> tuple[np.ndarray, np.ndarray]:
        """Centre and half width, in segments, of windows covering ``s_prev +- width``.

        The segments holding both ends of the arc-length window are found; the centre is
        the middle segment between them, so the window covers them with at most one segment
        more (segments need not be of equal length).
        """
        nseg = len(self._lengths)
        total = self._cum[-1]
        if self.closed:
            k_lo, _ = self._locate(self.wrap(s_prev - width))
            k_hi, _ = self._locate(self.wrap(s_prev + width))
            count = np.mod(k_hi - k_lo, nseg)
            count = np.where(2.0 * width >= total, nseg, count)
        else:
            k_lo, _ = self._locate(np.clip(s_prev - width, 0.0, total))
            k_hi, _ = self._locate(np.clip(s_prev + width, 0.0, total))
            count = k_hi - k_lo
        half = np.maximum((count + 1) // 2, 1)
        return (k_lo + count // 2).astype(np.int64), half.astype(np.int64)

    def _to_local(self, q: np.ndarray) -> np.ndarray:
        """Query points ``(m, n)`` relative to the local origin, C-contiguous."""
        return np.ascontiguousarray(q if self._origin is None else q - self._origin)

    def _record(self, q: np.ndarray, res: Any, lead: tuple[int, ...]) -> ClosestPoint:
        """The closest-point record of local queries ``q`` from a segment search's result."""
        seg, u = res.seg, res.u
        n = self.dim
        lengths = self._lengths[seg]
        point = self._local[seg] + (u * lengths)[:, None] * self._directions[seg]
        vec = q - point
        if self._origin is not None:
            point = point + self._origin
        dist = _row_norm(vec)
        tan = self._corner_tangent(seg, u, vec, dist)
        # Padding: segment -1 and u NaN, so the arc length is NaN there too.
        cs = np.maximum(res.cand_seg, 0)
        cand = self._cum[cs] + res.cand_u * self._lengths[cs]
        s = self._cum[seg] + u * lengths
        if self.closed:
            s = np.where(s >= self._cum[-1], s - self._cum[-1], s)
            cand = np.where(cand >= self._cum[-1], cand - self._cum[-1], cand)
        return ClosestPoint(
            s=s.reshape(lead),
            point=point.reshape(lead + (n,)),
            vector=vec.reshape(lead + (n,)),
            distance=dist.reshape(lead),
            tangent=tan.reshape(lead + (n,)),
            unique=(res.n_minimizers <= 1).reshape(lead),
            candidates=cand.reshape(lead + (cand.shape[-1],)),
        )
