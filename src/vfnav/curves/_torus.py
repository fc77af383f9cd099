"""Curves on the torus of angles, with the distance of Appendix B (B.1)-(B.6).

A revolute joint angle ``theta`` and ``theta + 2 pi k`` are one configuration, so the joint
space of an arm is a torus. Rezende (2022), Appendix B, replicates the curve ``r(s)`` by every
shift ``k_i T_i`` of its coordinates (B.1) and measures the Euclidean distance to the copies;
the minimization over the integers ``k_i`` is done coordinate by coordinate (B.2)-(B.3), which
leaves a search over ``s`` alone with the wrapped difference (B.4):

    D(x)^2 = min over s of sum_i D_S(x_i - r_i(s), T_i)^2,

and the closest point of the copies is ``x*_i = r_i(s*) + T_i k*_S(x_i - r_i(s*), T_i)`` (B.6).
:class:`Torus` is a :class:`~vfnav.curves.Curve` whose :meth:`~Torus.difference` is that wrapped
difference, so its Newton refinement, tangent, curvature and field are those of the base curve
with ``D`` measured on the torus.
"""

from __future__ import annotations

from functools import cached_property
from typing import Any

import numpy as np

from .._validation import as_finite_array, as_points, expected
from ..kinematics.torus import torus_difference
from ._base import (
    _DISTANCE_ATOL,
    _KERNEL_CANDIDATES,
    DEFAULT_UNIQUE_RTOL,
    MAX_CANDIDATES,
    ClosestPoint,
    Curve,
    _FlatClosest,
    _global_limits,
    _refine_candidates,
    _window_limits,
)
from ._polyline import Polyline

__all__ = ["Torus"]

#: Relative tolerance (to the larger of the curve's extent and its largest period) under which
#: ``r(s1)`` and ``r(s0)`` are one point of the torus, making the curve closed there.
_CLOSURE_RTOL = 1e-6

#: The minimizer of a branch is within half an arc between samples of a sample, so that
#: sample's distance exceeds the branch's by at most half the arc; the arc between samples of
#: a curve fine enough for the search is within 10 % of its chord (a 10 % excess is a turn of
#: about 80 degrees between samples). Sample minima within this fraction of the largest chord
#: of the best one are candidate branches.
_SAMPLE_SLACK = 0.55

#: Size of the blocks of the brute-force search: query points times samples times dimension,
#: in float64 elements per temporary array (16 MiB).
_BLOCK_ELEMENTS = 1 << 21


def _wrap_in_place(d: np.ndarray, periods: np.ndarray) -> np.ndarray:
    """``d - T floor(d / T + 1/2)`` in place: the formula of
    :func:`vfnav.kinematics.torus.torus_difference` without its checks and temporaries, for
    the brute-force search over (queries x samples x n) blocks of trusted values."""
    k = d * (1.0 / periods)
    k += 0.5
    np.floor(k, out=k)
    k *= periods
    d -= k
    return d


class Torus(Curve):
    """A curve on the torus: coordinates taken modulo periods ``T_i`` (Appendix B).

    ``Torus(curve, periods)`` wraps a curve whose coordinates are angles (a joint-space
    curve). It is a curve itself: :meth:`point`, the tangent and the curvature are the base
    curve's, and the distance is the one of the replicated curve (B.1), computed with the
    wrapped difference (B.4). The closest-point record follows (B.6): ``vector`` is the wrapped
    ``D``, in ``[-T_i / 2, T_i / 2)`` per coordinate, and ``point = p - vector`` is the copy
    ``r(s*) + k T`` of the closest point nearest ``p``.

    A base curve that is open in ``R^n`` but comes back to its start modulo the periods
    (``r(s1) - r(s0) = k T``, a joint that turns ``k`` times) is closed on the torus.

    Parameters
    ----------
    curve : Curve
        The base curve in ``R^n`` (any kind but a Torus), coordinates in the units of the
        periods (rad for joint angles).
    periods : float or array_like, shape (n,)
        Period ``T_i > 0`` of each coordinate, e.g. ``2 pi`` for a revolute joint; a scalar
        applies to every coordinate.
    closed : bool, optional
        Whether the curve is closed on the torus. Inferred when not given: closed when the base
        curve is, or when ``r(s1) = r(s0)`` modulo the periods. ``True`` is refused for a curve
        that does not come back to its start.
    samples : int, optional
        Number of samples of the brute-force global search; defaults to the base curve's.

    Examples
    --------
    >>> import numpy as np
    >>> from vfnav import curves
    >>> line = curves.Parametric(lambda s: np.c_[s, 0.5 * np.sin(s)], (0, 2 * np.pi), False)
    >>> ring = curves.Torus(line, 2 * np.pi)      # x1 turns once: closed on the torus
    >>> ring.closed
    True
    >>> float(ring.closest([2 * np.pi + 0.1, 0.0]).distance) < 0.1
    True
    """

    def __init__(self, curve: Curve, periods: Any, *, closed: bool | None = None,
                 samples: int | None = None) -> None:
        if not isinstance(curve, Curve) or isinstance(curve, Torus):
            raise TypeError(f"Expected `curve` to be a vfnav.curves.Curve in R^n (not a Torus), "
                            f"got {type(curve).__name__}")
        T = as_finite_array(periods, "periods")
        if T.ndim == 0:
            T = np.full(curve.dim, float(T))
        if T.shape != (curve.dim,):
            raise expected("periods", f"be a scalar or have shape ({curve.dim},)", T.shape)
        if np.any(T <= 0.0):
            raise expected("periods", "be > 0 for every coordinate", T)
        T = T.copy()
        T.flags.writeable = False
        self._base = curve
        self._periods = T
        s0, s1 = curve.interval
        ends = curve.derivatives(np.array([s0, s1]), 0.0, 0)[0]
        gap = float(np.linalg.norm(torus_difference(ends[1], ends[0], T)))
        comes_back = curve.closed or gap <= _CLOSURE_RTOL * max(curve.extent, float(T.max()))
        if closed is None:
            closed = comes_back
        elif bool(closed) and not comes_back:
            raise expected("closed", "be False for a curve with r(s1) != r(s0) modulo `periods`",
                           f"True with a gap of {gap:.3g}")
        if isinstance(curve, Polyline):
            long = np.abs(curve._directions * curve._lengths[:, None]) >= 0.5 * T
            if np.any(long):
                raise expected("curve", "have segments shorter than half a period in every "
                               "coordinate", f"{int(np.any(long, axis=1).sum())} longer ones")
        samples = curve.samples if samples is None else samples
        super().__init__(curve.dim, curve.interval, bool(closed), curve.time_varying, samples)

    # ------------------------------------------------------------------ protocol
    def derivatives(self, s: np.ndarray, t: float = 0.0, order: int = 2) -> tuple[np.ndarray, ...]:
        """Evaluate the base curve and its derivatives in ``s``.

        Parameters
        ----------
        s : numpy.ndarray, shape (m,)
            Parameters.
        t : float
            Time, s.
        order : int
            Highest derivative wanted (0 to 3).

        Returns
        -------
        tuple of numpy.ndarray, each shape (m, n)
            ``(r, dr/ds, ...)`` of the base curve (points not wrapped).
        """
        return self._base.derivatives(s, t, order)

    def dr_dt(self, s: np.ndarray, t: float = 0.0) -> np.ndarray:
        """Time derivative of the base curve's points.

        Parameters
        ----------
        s : numpy.ndarray, shape (m,)
            Parameters.
        t : float
            Time, s.

        Returns
        -------
        numpy.ndarray, shape (m, n)
            ``dr/dt`` at fixed ``s``.
        """
        return self._base.dr_dt(self.wrap(s), t)

    # ------------------------------------------------------------------ properties
    @property
    def base(self) -> Curve:
        """The wrapped curve in ``R^n``."""
        return self._base

    @property
    def periods(self) -> np.ndarray:
        """Periods ``T_i`` of the coordinates, shape (n,) (read-only)."""
        return self._periods

    @property
    def smooth(self) -> bool:
        """Whether the base curve is smooth."""
        return self._base.smooth

    # ------------------------------------------------------------------ torus geometry
    def difference(self, p: np.ndarray, x: np.ndarray) -> np.ndarray:
        """Wrapped difference ``p - x`` on the torus (B.3)-(B.5), per coordinate.

        Parameters
        ----------
        p : numpy.ndarray, shape (..., n)
            Points.
        x : numpy.ndarray, shape (..., n)
            Points.

        Returns
        -------
        numpy.ndarray, shape (..., n)
            ``p_i - x_i - k_i T_i`` with the integer ``k_i`` that puts it in
            ``[-T_i / 2, T_i / 2)``: its norm is the distance on the torus, term of (B.4).
        """
        return torus_difference(p, x, self._periods)

    def wrap_point(self, x: Any) -> np.ndarray:
        """The copy of points in the fundamental domain ``[-T_i / 2, T_i / 2)`` of the torus.

        Parameters
        ----------
        x : array_like, shape (..., n)
            Points (e.g. joint angles, rad).

        Returns
        -------
        numpy.ndarray, shape (..., n)
            ``x - k T`` in ``[-T_i / 2, T_i / 2)`` per coordinate.
        """
        x = as_points(x, self.dim, "x")
        return torus_difference(x, 0.0, self._periods)

    def _image(self, q: np.ndarray, r: np.ndarray, vector: np.ndarray) -> np.ndarray:
        """The copy ``r + k T`` of the closest point nearest ``q`` (B.6)."""
        k = np.rint((q - r - vector) / self._periods)
        return r + k * self._periods

    def max_curvature(self, t: float = 0.0) -> float:
        """Largest curvature, the base curve's (the torus is flat).

        Parameters
        ----------
        t : float
            Time, s.

        Returns
        -------
        float
            ``kappa_max``, 1/units.
        """
        return self._base.max_curvature(t)

    def _reach_frame(self, m: int, t: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        if self._base.smooth:
            return super()._reach_frame(m, t)
        s, pts, T = self._base._reach_frame(m, t)
        if self.closed and not self._base.closed:  # the last vertex is the first one again
            d = np.linalg.norm(self.difference(pts[-1], pts[0]))
            if d <= _CLOSURE_RTOL * max(self.extent, float(self._periods.max())):
                s, pts, T = s[:-1], pts[:-1], T[:-1]
        return s, pts, T

    # ------------------------------------------------------------------ closest point
    @cached_property
    def _static_grid(self) -> tuple[np.ndarray, np.ndarray, float]:
        return self._grid(0.0)

    def _grid(self, t: float) -> tuple[np.ndarray, np.ndarray, float]:
        """Samples of the curve and the distance slack of their candidate branches."""
        s, pts = self.sample(None, t)
        if self.closed:
            chords = self.difference(np.roll(pts, -1, axis=0), pts)
        else:
            chords = self.difference(pts[1:], pts[:-1])
        step = float(np.max(np.linalg.norm(chords, axis=-1)))
        slack = _SAMPLE_SLACK * step + _DISTANCE_ATOL * max(1.0, self.extent)
        return s, pts, slack

    def _grid_at(self, t: float) -> tuple[np.ndarray, np.ndarray, float]:
        return self._grid(t) if self.time_varying else self._static_grid

    def _sample_candidates(self, q: np.ndarray, pts: np.ndarray, idx: np.ndarray | None,
                           valid: np.ndarray | None, cyclic: bool, slack: float) -> np.ndarray:
        """Positions of the sample minima of the torus distance that are candidate branches.

        Brute force over the samples ``pts[idx[i]]`` of each query ``i`` (all samples when
        ``idx`` is None), in blocks. A sample is a minimum when no neighbour in the sequence is
        closer (the sequence is cyclic for a whole closed curve; otherwise its ends count with
        their one neighbour), and a candidate when within ``slack`` of the closest sample.

        Returns
        -------
        numpy.ndarray of int64, shape (m, _KERNEL_CANDIDATES)
            Positions in the sequence, best first, ``-1`` padded.
        """
        m = q.shape[0]
        width = pts.shape[0] if idx is None else idx.shape[1]
        K = min(_KERNEL_CANDIDATES, width)
        out = np.full((m, _KERNEL_CANDIDATES), -1, dtype=np.int64)
        rows = max(1, _BLOCK_ELEMENTS // (width * self.dim))
        for a in range(0, m, rows):
            b = min(m, a + rows)
            sample = pts[None, :, :] if idx is None else pts[idx[a:b]]
            e = _wrap_in_place(q[a:b, None, :] - sample, self._periods)
            d2 = e[..., 0] * e[..., 0]
            for j in range(1, self.dim):  # elementwise: the same bits in any batch
                d2 += e[..., j] * e[..., j]
            d = np.sqrt(d2)
            if valid is not None:
                d = np.where(valid[a:b], d, np.inf)
            if cyclic:
                left, right = np.roll(d, 1, axis=1), np.roll(d, -1, axis=1)
            else:
                inf = np.full((b - a, 1), np.inf)
                left = np.concatenate([inf, d[:, :-1]], axis=1)
                right = np.concatenate([d[:, 1:], inf], axis=1)
            best = d.min(axis=1, keepdims=True)
            ok = (d <= left) & (d <= right) & (d <= best + slack)
            score = np.where(ok, d, np.inf)
            if K < width:
                part = np.argpartition(score, K - 1, axis=1)[:, :K]
            else:
                part = np.broadcast_to(np.arange(width), (b - a, width))
            order = np.argsort(np.take_along_axis(score, part, axis=1), axis=1, kind="stable")
            pick = np.take_along_axis(part, order, axis=1)
            finite = np.isfinite(np.take_along_axis(score, pick, axis=1))
            out[a:b, :K] = np.where(finite, pick, -1)
        return out

    def closest(self, p: Any, t: float = 0.0, *,
                unique_rtol: float = DEFAULT_UNIQUE_RTOL) -> ClosestPoint:
        """Global closest point on the torus (B.4)-(B.6) to each query point.

        The sample minima of the wrapped distance (a vectorized brute force over the dense
        samples of the curve) give the candidate branches; each is refined by the safeguarded
        Newton iteration of every curve, on the wrapped difference, and the best is kept.
        A point is not unique when two branches are equally close, or when a coordinate of
        ``D`` is at half its period (two copies equally close, the second case after (B.6)).

        Parameters
        ----------
        p : array_like, shape (..., n)
            Query points (any copy: coordinates need not be wrapped).
        t : float
            Time, s.
        unique_rtol : float
            Relative tolerance under which a second minimizer makes the point non-unique.

        Returns
        -------
        ClosestPoint
            Record with the leading shape of ``p``; ``vector`` is the wrapped ``D`` and
            ``point = p - vector`` (B.6).
        """
        return Curve.closest(self, p, t, unique_rtol=unique_rtol)

    def closest_unchecked(self, p: np.ndarray, t: float,
                          unique_rtol: float = DEFAULT_UNIQUE_RTOL) -> ClosestPoint:
        lead = p.shape[:-1]
        q = np.ascontiguousarray(p.reshape(-1, self.dim))
        if isinstance(self._base, Polyline):
            return self._polyline_closest(q, None, None, self.closed, unique_rtol, lead)
        s_grid, pts, slack = self._grid_at(t)
        pos = self._sample_candidates(q, pts, None, None, self.closed, slack)
        s_c = np.where(pos >= 0, s_grid[np.maximum(pos, 0)], np.nan)
        lim_lo, lim_hi = _global_limits(self, q.shape[0])
        return self._finish(q, t, s_c, lim_lo, lim_hi, unique_rtol, len(s_grid)).reshape(lead)

    def closest_local(
        self,
        p: Any,
        s_previous: Any,
        t: float = 0.0,
        *,
        window: float | None = None,
        unique_rtol: float = DEFAULT_UNIQUE_RTOL,
    ) -> ClosestPoint:
        """Local closest point on the torus, warm-started from a previous parameter (5.1).

        As :meth:`Curve.closest_local`: the samples within ``window`` of ``s_previous`` (and
        at most one more on each side) are searched by brute force, then refined within them.

        Parameters
        ----------
        p : array_like, shape (..., n)
            Query points.
        s_previous : array_like, shape (...)
            Previous closest parameter for each query point.
        t : float
            Time, s.
        window : float, optional
            Half width of the searched window in parameter units; defaults to 1/20 of the
            interval.
        unique_rtol : float
            Relative tolerance under which a second minimizer makes the point non-unique.

        Returns
        -------
        ClosestPoint
            Record with the leading shape of ``p``.
        """
        q, s_prev, t, width, unique_rtol, lead = self._local_arguments(
            p, s_previous, t, window, unique_rtol)
        s0 = self.interval[0]
        if isinstance(self._base, Polyline):
            return self._polyline_local(q, s_prev, width, unique_rtol, lead)
        s_grid, pts, slack = self._grid_at(t)
        n_grid = len(s_grid)
        ds = self.grid_step(n_grid)
        n_seg = n_grid if self.closed else n_grid - 1
        center = np.clip(np.floor((self.wrap(s_prev) - s0) / ds).astype(np.int64), 0, n_seg - 1)
        half = max(1, int(np.ceil(width / ds)))
        lim_lo, lim_hi = _window_limits(self, s_grid, center, half, ds)
        if self.closed and 2 * half + 1 >= n_grid:  # the window is the whole curve
            pos = self._sample_candidates(q, pts, None, None, True, slack)
            s_c = np.where(pos >= 0, s_grid[np.maximum(pos, 0)], np.nan)
        else:
            offs = np.arange(-half, half + 2)  # the samples of segments center +- half
            raw = center[:, None] + offs[None, :]
            if self.closed:
                idx, valid = raw % n_grid, np.ones(raw.shape, dtype=bool)
                s_win = s_grid[center][:, None] + offs[None, :] * ds  # unwrapped, in the window
            else:
                valid = (raw >= 0) & (raw < n_grid)
                idx = np.clip(raw, 0, n_grid - 1)
                s_win = s_grid[idx]
            pos = self._sample_candidates(q, pts, idx, valid, False, slack)
            s_c = np.where(pos >= 0, np.take_along_axis(s_win, np.maximum(pos, 0), axis=1),
                           np.nan)
        return self._finish(q, t, s_c, lim_lo, lim_hi, unique_rtol, n_grid).reshape(lead)

    def closest_near(self, p: Any, s_guess: Any, t: float = 0.0, *, window: float | None = None
                     ) -> ClosestPoint:
        """Closest point on the branch through ``s_guess`` (no global search).

        Newton from the guess on a smooth base curve (as :meth:`Curve.closest_near`); on a
        polyline, the exact search of the segments within ``window`` of the guess.

        Parameters
        ----------
        p : array_like, shape (..., n)
            Query points.
        s_guess : array_like, shape (...)
            Parameters on the wanted branch.
        t : float
            Time, s.
        window : float, optional
            Half width of the search interval around the guess, in parameter units; defaults
            to two samples (two mean segment lengths for a polyline).

        Returns
        -------
        ClosestPoint
            Record with the leading shape of ``p``.
        """
        if isinstance(self._base, Polyline):
            w = 2.0 * float(np.mean(self._base._lengths)) if window is None else window
            return self.closest_local(p, s_guess, t, window=w)
        return super().closest_near(p, s_guess, t, window=window)

    # ------------------------------------------------------------------ polyline base
    def _polyline_local(self, q, s_prev, width, unique_rtol, lead) -> ClosestPoint:
        base = self._base
        nseg = len(base._lengths)
        center, half = base._window_segments(s_prev, width)
        if self.closed and not base.closed and 2.0 * width < base.length():
            # An open polyline closed on the torus: its windows wrap around like a closed one's.
            lo = np.mod(s_prev - width, base.length())
            k_lo, _ = base._locate(lo)
            k_hi, _ = base._locate(np.mod(s_prev + width, base.length()))
            count = np.mod(k_hi - k_lo, nseg)
            half = np.maximum((count + 1) // 2, 1)
            center = k_lo + count // 2
        if self.closed and np.all(2 * half + 1 >= nseg):
            return self._polyline_closest(q, None, None, True, unique_rtol, lead)
        offs = np.arange(-int(half.max()), int(half.max()) + 1)
        raw = center[:, None] + offs[None, :]
        valid = np.abs(offs)[None, :] <= half[:, None]
        if self.closed:
            segs = np.mod(raw, nseg)
        else:
            valid &= (raw >= 0) & (raw < nseg)
            segs = np.clip(raw, 0, nseg - 1)
        return self._polyline_closest(q, segs, valid, False, unique_rtol, lead)

    def _polyline_closest(self, q, segs, valid, cyclic, unique_rtol, lead) -> ClosestPoint:
        """Exact closest points on a polyline base, over all its segments or windows of them.

        For each segment ``a + u e``, the copy of the query nearest ``a`` is taken; since a
        segment is shorter than half a period in every coordinate, the wrapped difference
        along it changes copy at most once per coordinate, so the distance is piecewise
        quadratic in ``u`` with at most ``n`` breaks, and each piece is minimized exactly.
        Minima on segments that share a vertex are one branch (as for a :class:`Polyline`).
        """
        base = self._base
        T = self._periods
        V = base._vertices
        E = base._directions * base._lengths[:, None]
        m = q.shape[0]
        width = len(base._lengths) if segs is None else segs.shape[1]
        n = self.dim
        best_seg = np.zeros(m, dtype=np.int64)
        best_u = np.zeros(m)
        best_d = np.full(m, np.inf)
        K = _KERNEL_CANDIDATES
        cand_pos = np.full((m, K), -1, dtype=np.int64)
        cand_d = np.full((m, K), np.inf)
        cand_u = np.zeros((m, K))
        cand_seg = np.zeros((m, K), dtype=np.int64)
        alt_d = np.full(m, np.inf)
        alt_u = np.zeros(m)
        rows = max(1, _BLOCK_ELEMENTS // (width * n))
        for a in range(0, m, rows):
            b = min(m, a + rows)
            idx = np.broadcast_to(np.arange(width), (b - a, width)) if segs is None else segs[a:b]
            A, Ed = V[idx], E[idx]
            e0 = _wrap_in_place(q[a:b, None, :] - A, T)
            d2, u, d2_alt, u_alt = _segment_torus_distance(e0, Ed, T)
            if valid is not None:
                d2 = np.where(valid[a:b], d2, np.inf)
            d = np.sqrt(d2)
            k = np.argmin(d, axis=1)
            rr = np.arange(b - a)
            best_seg[a:b] = idx[rr, k]
            best_u[a:b] = u[rr, k]
            best_d[a:b] = d[rr, k]
            alt_d[a:b] = np.sqrt(d2_alt[rr, k])
            alt_u[a:b] = u_alt[rr, k]
            # Local minima of the distance along the segments (ends of a window or of an open
            # polyline count with their one neighbour), the best K.
            if cyclic:
                left, right = np.roll(d, 1, axis=1), np.roll(d, -1, axis=1)
            else:
                inf = np.full((b - a, 1), np.inf)
                left = np.concatenate([inf, d[:, :-1]], axis=1)
                right = np.concatenate([d[:, 1:], inf], axis=1)
            score = np.where((d <= left) & (d <= right), d, np.inf)
            kk = min(K, width)
            part = np.argsort(score, axis=1, kind="stable")[:, :kk]
            cand_pos[a:b, :kk] = part
            cand_d[a:b, :kk] = np.take_along_axis(score, part, axis=1)
            cand_u[a:b, :kk] = np.take_along_axis(u, part, axis=1)
            cand_seg[a:b, :kk] = np.take_along_axis(idx, part, axis=1)
        # Distinct minimizers: within the tolerance, not on a segment next to a better one.
        tol = unique_rtol * best_d + _DISTANCE_ATOL * max(1.0, float(base.length()))
        nseg = len(base._lengths)
        keep = np.zeros((m, K), dtype=bool)
        within = np.isfinite(cand_d) & (cand_d - best_d[:, None] <= tol[:, None])
        wrap_seg = self.closed
        for k in range(K):
            apart = np.ones(m, dtype=bool)
            for j in range(k):
                gap = np.abs(cand_seg[:, k] - cand_seg[:, j])
                if wrap_seg:
                    gap = np.minimum(gap, nseg - gap)
                apart &= ~keep[:, j] | (gap > 1)
            keep[:, k] = within[:, k] & apart
        # A second minimum on the best segment itself (where the copy changes along it).
        alt = alt_d - best_d <= tol
        keep = np.concatenate([keep, alt[:, None]], axis=1)
        cand_seg = np.concatenate([cand_seg, best_seg[:, None]], axis=1)
        cand_u = np.concatenate([cand_u, alt_u[:, None]], axis=1)
        n_min = keep.sum(axis=1)
        L = float(base.length())
        cand_s = np.where(keep, base._cum[cand_seg] + cand_u * base._lengths[cand_seg], np.nan)
        cand_s = np.where(cand_s >= L, cand_s - L, cand_s) if self.closed else cand_s
        rank = np.argsort(~keep, axis=1, kind="stable")
        cand_s = np.take_along_axis(cand_s, rank, axis=1)[:, :MAX_CANDIDATES]
        r = V[best_seg] + best_u[:, None] * E[best_seg]
        vec = self.difference(q, r)
        dist = np.linalg.norm(vec, axis=-1)
        tan = base._corner_tangent(best_seg, best_u, vec, dist, cyclic=self.closed)
        s = base._cum[best_seg] + best_u * base._lengths[best_seg]
        if self.closed:
            s = np.where(s >= L, s - L, s)
        unique = (n_min <= 1) & ~_copy_tie(vec, T, unique_rtol, base.length())
        return ClosestPoint(
            s=s.reshape(lead), point=self._image(q, r, vec).reshape(lead + (n,)),
            vector=vec.reshape(lead + (n,)), distance=dist.reshape(lead),
            tangent=tan.reshape(lead + (n,)), unique=unique.reshape(lead),
            candidates=cand_s.reshape(lead + (cand_s.shape[-1],)))

    def _finish(self, q, t, s_c, lim_lo, lim_hi, unique_rtol, n_grid) -> _FlatClosest:
        """Refine the candidates and add the ties between copies to the uniqueness test."""
        ds = self.grid_step(n_grid)
        lo = np.maximum(s_c - ds, lim_lo[:, None])
        hi = np.minimum(s_c + ds, lim_hi[:, None])
        flat = _refine_candidates(self, q, t, s_c, lo, hi, lim_lo, lim_hi, ds, unique_rtol)
        vec = self.difference(q, self.evaluate(flat.s, t, 0)[0])
        flat.unique = flat.unique & ~_copy_tie(vec, self._periods, unique_rtol, self.extent)
        return flat


def _copy_tie(vec: np.ndarray, T: np.ndarray, unique_rtol: float, scale: float) -> np.ndarray:
    """Where a coordinate of ``D`` is at half its period, within the tolerance.

    The copy of the closest point shifted by ``T_i`` is then as close (the second source of
    points outside U after (B.6)): its distance is ``sqrt(D^2 + T_i (T_i - 2 |D_i|))``.
    """
    D2 = np.sum(vec * vec, axis=-1)
    D = np.sqrt(D2)
    alt = np.sqrt(np.maximum(D2[:, None] + T * (T - 2.0 * np.abs(vec)), 0.0))
    tol = unique_rtol * D + _DISTANCE_ATOL * max(1.0, scale)
    return np.any(alt - D[:, None] <= tol[:, None], axis=1)


def _segment_torus_distance(e0: np.ndarray, E: np.ndarray, T: np.ndarray
                            ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Exact squared torus distance from queries to segments, and its position ``u``.

    ``e0`` is the wrapped difference from each segment's start to the query, ``E`` the segment
    (shape (..., n) both, ``|E_i| < T_i / 2``). Along the segment the difference is
    ``e0 - u E``; coordinate ``i`` leaves ``[-T_i / 2, T_i / 2)`` at most once, where it jumps
    by ``T_i``. Pairs where no coordinate can leave (nearly all) take the plain projection.
    Where it changes copy, the distance is the minimum of one quadratic per piece, and it can
    have a second local minimum on the segment (a change of copy is a concave kink, never a
    minimum): returned as ``(d2_alt, u_alt)`` (``inf`` where there is none).
    """
    l2 = np.sum(E * E, axis=-1)
    u = np.clip(np.sum(e0 * E, axis=-1) / l2, 0.0, 1.0)
    diff = e0 - u[..., None] * E
    d2 = np.sum(diff * diff, axis=-1)
    d2_alt = np.full(d2.shape, np.inf)
    u_alt = np.zeros(d2.shape)
    near = np.any(np.abs(e0) > 0.5 * T - np.abs(E), axis=-1)
    if not np.any(near):
        return d2, u, d2_alt, u_alt
    ee, Ei, li = e0[near], E[near], l2[near]
    with np.errstate(divide="ignore", invalid="ignore"):
        cross = np.where(Ei > 0, (ee + 0.5 * T) / Ei, (ee - 0.5 * T) / Ei)
    cross = np.where((Ei != 0) & (cross > 0) & (cross < 1), cross, np.inf)
    jump = np.where(Ei > 0, T, -T) * np.ones_like(ee)
    breaks = np.sort(cross, axis=-1)
    k = ee.shape[0]
    best = np.full((2, k), np.inf)  # the two smallest local minima on the segment
    best_u = np.zeros((2, k))
    lo = np.zeros(k)
    for p in range(ee.shape[1] + 1):  # pieces [0, b1], [b1, b2], ..., [bn, 1]
        hi = np.minimum(breaks[:, p], 1.0) if p < ee.shape[1] else np.ones(k)
        hi = np.maximum(lo, hi)
        shift = np.where(cross <= lo[:, None], jump, 0.0)
        ep = ee + shift
        up = np.clip(np.sum(ep * Ei, axis=-1) / li, lo, hi)
        dp = ep - up[:, None] * Ei
        d2p = np.sum(dp * dp, axis=-1)
        # A minimum clipped to a change of copy is not a local minimum of the segment.
        clipped = ((up == lo) & (lo > 0.0)) | ((up == hi) & (hi < 1.0))
        real = (hi > lo) & ~clipped | ((p == 0) & (hi == 0.0))
        d2p = np.where(real, d2p, np.inf)
        first = d2p < best[0]
        second = ~first & (d2p < best[1])
        best[1] = np.where(first, best[0], np.where(second, d2p, best[1]))
        best_u[1] = np.where(first, best_u[0], np.where(second, up, best_u[1]))
        best[0] = np.where(first, d2p, best[0])
        best_u[0] = np.where(first, up, best_u[0])
        lo = hi
    d2, u = d2.copy(), u.copy()
    d2[near], u[near] = best[0], best_u[0]
    d2_alt[near], u_alt[near] = best[1], best_u[1]
    return d2, u, d2_alt, u_alt
