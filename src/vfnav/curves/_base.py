"""The curve protocol, its closest-point record and the defaults every curve inherits.

A curve is anything that can evaluate ``r(s, t)`` and its derivatives in ``s``
(the one required method, :meth:`Curve.derivatives`). Everything else here
(unit tangent, normal, curvature (3.5)-(3.8), length, reach, global and local
closest points (3.1)-(3.4)) is built on that method.
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from dataclasses import dataclass
from functools import cached_property
from typing import Any

import numpy as np

from .._validation import as_finite_scalar, as_points, as_positive, expected
from . import _segments

__all__ = ["Curve", "ClosestPoint", "DEFAULT_UNIQUE_RTOL"]

#: Relative tolerance on the distance under which two distinct local minimizers
#: count as equally close, so the point is reported as not unique (outside U,
#: Definition 4 of the thesis).
DEFAULT_UNIQUE_RTOL = 1e-6

#: Step of the central finite difference in time, relative to 1 s, used for
#: dr/dt when a time-varying curve gives no analytic time derivative.
_TIME_FD_STEP = 1e-5

#: Newton refinement stops when the parameter step is below this fraction of
#: the sampling step (well below the 1e-9 relative accuracy target).
_NEWTON_STEP_TOL = 1e-13
_NEWTON_MAX_ITER = 40

#: Maximum number of minimizer candidates carried through the refinement.
MAX_CANDIDATES = 4


@dataclass(frozen=True)
class ClosestPoint:
    """The closest point on a curve to query points (Definitions 1-3, (3.1)-(3.4)).

    Every field has the leading shape ``...`` of the query points ``p``.

    Attributes
    ----------
    s : numpy.ndarray, shape (...)
        Parameter ``s*`` of the closest point (3.1), in the curve's own parameter.
    point : numpy.ndarray, shape (..., n)
        Closest point ``x* = r(s*)`` (3.2).
    vector : numpy.ndarray, shape (..., n)
        Distance vector ``D = p - x*`` (3.3).
    distance : numpy.ndarray, shape (...)
        Distance ``D = ||D||`` (3.4), in the units of the curve.
    tangent : numpy.ndarray, shape (..., n)
        Unit tangent ``T*`` at the closest point (3.6), in the direction of increasing ``s``.
    unique : numpy.ndarray of bool, shape (...)
        False where another minimizer lies within the uniqueness tolerance (the point is
        outside the set U of Definition 4).
    candidates : numpy.ndarray, shape (..., K)
        Parameters of the distinct minimizers found, best first, NaN padded (``K`` small).
    """

    s: np.ndarray
    point: np.ndarray
    vector: np.ndarray
    distance: np.ndarray
    tangent: np.ndarray
    unique: np.ndarray
    candidates: np.ndarray


class Curve(ABC):
    """Base of every curve: ``r(s, t)`` in ``R^n``, closed or open, static or time-varying.

    Subclasses implement :meth:`derivatives`; everything else has a default built on it.

    Parameters
    ----------
    dim : int
        Dimension ``n >= 2`` of the space the curve lives in.
    interval : tuple of float
        Parameter interval ``(s0, s1)`` with ``s0 < s1``.
    closed : bool
        True when ``r(s0) = r(s1)`` and the curve is periodic in ``s``.
    time_varying : bool
        True when ``r`` depends on time.
    samples : int
        Number of samples of the dense polyline that gives the global candidate of a
        closest-point query (the first stage of the two-stage method of Section 5.1).
    """

    def __init__(
        self,
        dim: int,
        interval: tuple[float, float],
        closed: bool,
        time_varying: bool = False,
        samples: int = 2048,
    ) -> None:
        if int(dim) != dim or dim < 2:
            raise expected("dim", "be an integer >= 2", dim)
        if int(samples) != samples or samples < 8:
            raise expected("samples", "be an integer >= 8", samples)
        self._dim = int(dim)
        self._interval = (float(interval[0]), float(interval[1]))
        self._closed = bool(closed)
        self._time_varying = bool(time_varying)
        self._samples = int(samples)

    # ------------------------------------------------------------------ protocol
    @abstractmethod
    def derivatives(self, s: np.ndarray, t: float = 0.0, order: int = 2) -> tuple[np.ndarray, ...]:
        """Evaluate ``r`` and its derivatives in ``s``.

        Parameters
        ----------
        s : numpy.ndarray, shape (m,)
            Parameters inside the interval (closed curves may pass any value: they are
            wrapped into the interval first).
        t : float
            Time, s.
        order : int
            Highest derivative wanted (0 to 3).

        Returns
        -------
        tuple of numpy.ndarray, each shape (m, n)
            ``(r, dr/ds, d2r/ds2, ...)`` up to ``order``.
        """

    def dr_dt(self, s: np.ndarray, t: float = 0.0) -> np.ndarray:
        """Partial derivative of ``r(s, t)`` in time, the motion of the curve's points.

        The default is zero for static curves and a central finite difference otherwise;
        curves with analytic time derivatives override it.

        Parameters
        ----------
        s : numpy.ndarray, shape (m,)
            Parameters.
        t : float
            Time, s.

        Returns
        -------
        numpy.ndarray, shape (m, n)
            ``dr/dt`` at fixed ``s``, in units per second.
        """
        s = np.asarray(s, dtype=np.float64)
        if not self._time_varying:
            return np.zeros((s.shape[0], self._dim))
        h = _TIME_FD_STEP * max(1.0, abs(t))
        return (self.derivatives(s, t + h, 0)[0] - self.derivatives(s, t - h, 0)[0]) / (2 * h)

    # ------------------------------------------------------------------ properties
    @property
    def dim(self) -> int:
        """Dimension ``n`` of the space."""
        return self._dim

    @property
    def closed(self) -> bool:
        """Whether the curve is closed (periodic in ``s``)."""
        return self._closed

    @property
    def interval(self) -> tuple[float, float]:
        """Parameter interval ``(s0, s1)``."""
        return self._interval

    @property
    def time_varying(self) -> bool:
        """Whether ``r`` depends on time."""
        return self._time_varying

    @property
    def samples(self) -> int:
        """Number of samples of the dense polyline used by global queries."""
        return self._samples

    # ------------------------------------------------------------------ local geometry
    def wrap(self, s: Any) -> np.ndarray:
        """Map parameters into the interval: modulo its length when closed, clipped when open.

        Parameters
        ----------
        s : array_like
            Parameters, any shape.

        Returns
        -------
        numpy.ndarray
            Parameters inside ``[s0, s1]`` (``[s0, s1)`` for closed curves).
        """
        s0, s1 = self._interval
        s = np.asarray(s, dtype=np.float64)
        if self._closed:
            return s0 + np.mod(s - s0, s1 - s0)
        return np.clip(s, s0, s1)

    def difference(self, p: np.ndarray, x: np.ndarray) -> np.ndarray:
        """Difference ``p - x`` of points in the curve's space (wrapped on a torus).

        Parameters
        ----------
        p : numpy.ndarray, shape (..., n)
            Points.
        x : numpy.ndarray, shape (..., n)
            Points.

        Returns
        -------
        numpy.ndarray, shape (..., n)
            ``p - x``.
        """
        return p - x

    @property
    def smooth(self) -> bool:
        """Whether ``r`` is at least C2 in ``s``, so the field has an analytic Jacobian."""
        return True

    def _eval(self, s: Any, t: float, order: int) -> tuple[np.ndarray, ...]:
        s = np.asarray(s, dtype=np.float64)
        flat = self.wrap(s.reshape(-1))
        out = self.derivatives(flat, t, order)
        return tuple(o.reshape(s.shape + (self._dim,)) for o in out)

    def point(self, s: Any, t: float = 0.0) -> np.ndarray:
        """Points ``r(s, t)``.

        Parameters
        ----------
        s : array_like, shape (...)
            Parameters.
        t : float
            Time, s.

        Returns
        -------
        numpy.ndarray, shape (..., n)
            Points on the curve.
        """
        return self._eval(s, t, 0)[0]

    def tangent(self, s: Any, t: float = 0.0) -> np.ndarray:
        """Unit tangent ``T`` (3.5) normalized, since ``s`` need not be the arc length.

        Parameters
        ----------
        s : array_like, shape (...)
            Parameters.
        t : float
            Time, s.

        Returns
        -------
        numpy.ndarray, shape (..., n)
            Unit tangent in the direction of increasing ``s``.
        """
        d1 = self._eval(s, t, 1)[1]
        return d1 / np.linalg.norm(d1, axis=-1, keepdims=True)

    def frenet(self, s: Any, t: float = 0.0) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Unit tangent, unit normal and curvature, (3.5)-(3.8) for any regular parameter.

        With ``r'`` and ``r''`` the derivatives in ``s``, the curvature is
        ``kappa = ||r''_perp|| / ||r'||^2`` and ``N = r''_perp / ||r''_perp||``, where
        ``r''_perp`` is the part of ``r''`` orthogonal to ``r'``. This reduces to (3.7)-(3.8)
        when ``s`` is the arc length. Where ``kappa = 0`` (straight pieces, inflections) the
        normal is undefined and returned as zeros (Remark 6: ``Omega`` is then 1 whatever ``N``).

        Parameters
        ----------
        s : array_like, shape (...)
            Parameters.
        t : float
            Time, s.

        Returns
        -------
        T : numpy.ndarray, shape (..., n)
            Unit tangent.
        N : numpy.ndarray, shape (..., n)
            Unit normal (zeros where the curvature vanishes).
        kappa : numpy.ndarray, shape (...)
            Curvature, 1/units.
        """
        _, d1, d2 = self._eval(s, t, 2)
        speed = np.linalg.norm(d1, axis=-1)
        T = d1 / speed[..., None]
        perp = d2 - np.sum(d2 * T, axis=-1, keepdims=True) * T
        pn = np.linalg.norm(perp, axis=-1)
        kappa = pn / speed**2
        tiny = pn <= 1e-14 * np.maximum(np.linalg.norm(d2, axis=-1), 1e-300)
        N = np.where(tiny[..., None], 0.0, perp / np.where(tiny, 1.0, pn)[..., None])
        kappa = np.where(tiny, 0.0, kappa)
        return T, N, kappa

    def normal(self, s: Any, t: float = 0.0) -> np.ndarray:
        """Unit normal ``N`` (3.7); zeros where the curvature vanishes.

        Parameters
        ----------
        s : array_like, shape (...)
            Parameters.
        t : float
            Time, s.

        Returns
        -------
        numpy.ndarray, shape (..., n)
            Unit normal.
        """
        return self.frenet(s, t)[1]

    def curvature(self, s: Any, t: float = 0.0) -> np.ndarray:
        """Curvature ``kappa`` (3.8).

        Parameters
        ----------
        s : array_like, shape (...)
            Parameters.
        t : float
            Time, s.

        Returns
        -------
        numpy.ndarray, shape (...)
            Curvature, 1/units.
        """
        return self.frenet(s, t)[2]

    # ------------------------------------------------------------------ sampling, length
    def parameter_grid(self, m: int | None = None) -> np.ndarray:
        """Equally spaced parameters over the interval (the endpoint left out when closed).

        Parameters
        ----------
        m : int, optional
            Number of samples; defaults to :attr:`samples`.

        Returns
        -------
        numpy.ndarray, shape (m,)
            Parameters.
        """
        m = self._samples if m is None else int(m)
        s0, s1 = self._interval
        return np.linspace(s0, s1, m, endpoint=not self._closed)

    def sample(self, m: int | None = None, t: float = 0.0) -> tuple[np.ndarray, np.ndarray]:
        """Equally spaced samples of the curve in its parameter.

        Parameters
        ----------
        m : int, optional
            Number of samples; defaults to :attr:`samples`.
        t : float
            Time, s.

        Returns
        -------
        s : numpy.ndarray, shape (m,)
            Parameters.
        points : numpy.ndarray, shape (m, n)
            Points ``r(s, t)``.
        """
        s = self.parameter_grid(m)
        return s, self.derivatives(s, t, 0)[0]

    def _arc_table(self, t: float) -> tuple[np.ndarray, np.ndarray]:
        """Cumulative arc length at the grid nodes, by 5-point Gauss-Legendre per interval."""
        s0, s1 = self._interval
        nodes = np.linspace(s0, s1, self._samples + 1)
        x, w = np.polynomial.legendre.leggauss(5)
        half = 0.5 * (nodes[1:] - nodes[:-1])
        mid = 0.5 * (nodes[1:] + nodes[:-1])
        ss = (mid[:, None] + half[:, None] * x[None, :]).reshape(-1)
        speed = np.linalg.norm(self.derivatives(self.wrap(ss), t, 1)[1], axis=-1)
        pieces = (speed.reshape(-1, 5) * w[None, :]).sum(axis=1) * half
        return nodes, np.concatenate([[0.0], np.cumsum(pieces)])

    def length(self, t: float = 0.0) -> float:
        """Length of the curve over its interval.

        Parameters
        ----------
        t : float
            Time, s.

        Returns
        -------
        float
            Length, in the units of the curve.
        """
        return float(self._arc_table(as_finite_scalar(t, "t"))[1][-1])

    def arc_length(self, s: Any, t: float = 0.0) -> np.ndarray:
        """Arc length from ``s0`` to ``s``.

        Parameters
        ----------
        s : array_like, shape (...)
            Parameters inside the interval.
        t : float
            Time, s.

        Returns
        -------
        numpy.ndarray, shape (...)
            Arc length, in the units of the curve.
        """
        s = np.asarray(s, dtype=np.float64)
        nodes, cum = self._arc_table(as_finite_scalar(t, "t"))
        flat = np.clip(s.reshape(-1), nodes[0], nodes[-1])
        k = np.clip(np.searchsorted(nodes, flat, side="right") - 1, 0, len(nodes) - 2)
        # Integrate exactly enough from the node to s with Gauss-Legendre.
        x, w = np.polynomial.legendre.leggauss(5)
        half = 0.5 * (flat - nodes[k])
        ss = (nodes[k] + half)[:, None] + half[:, None] * x[None, :]
        speed = np.linalg.norm(self.derivatives(self.wrap(ss.reshape(-1)), t, 1)[1], axis=-1)
        part = (speed.reshape(-1, 5) * w).sum(axis=1) * half
        return (cum[k] + part).reshape(s.shape)

    def parameter_at_length(self, ell: Any, t: float = 0.0) -> np.ndarray:
        """Inverse of :meth:`arc_length`: the parameter at a given arc length.

        This is the arc-length reparametrization: ``r(parameter_at_length(l))`` moves at unit
        speed in ``l``.

        Parameters
        ----------
        ell : array_like, shape (...)
            Arc lengths in ``[0, length]``.
        t : float
            Time, s.

        Returns
        -------
        numpy.ndarray, shape (...)
            Parameters ``s`` with ``arc_length(s) = ell``.
        """
        ell = np.asarray(ell, dtype=np.float64)
        nodes, cum = self._arc_table(as_finite_scalar(t, "t"))
        if np.any(ell < -1e-12 * cum[-1]) or np.any(ell > cum[-1] * (1 + 1e-12)):
            raise expected("ell", f"lie in [0, {cum[-1]:.6g}]", (float(ell.min()), float(ell.max())))
        s = np.interp(ell, cum, nodes)
        for _ in range(4):  # Newton on arc_length(s) - ell; arc length is smooth and monotone
            speed = np.linalg.norm(self._eval(s, t, 1)[1], axis=-1)
            s = np.clip(s - (self.arc_length(s, t) - ell) / speed, nodes[0], nodes[-1])
        return s

    # ------------------------------------------------------------------ closest point
    @cached_property
    def _static_index(self) -> tuple[np.ndarray, _segments.SegmentIndex, float]:
        return self._build_index(0.0)

    def _build_index(self, t: float) -> tuple[np.ndarray, _segments.SegmentIndex, float]:
        """Dense polyline of the curve, its segment index and its chord error bound."""
        s, pts = self.sample(None, t)
        # Chord error: distance from each chord midpoint to the curve point between them.
        s_next = np.append(s[1:], s[0] + (self._interval[1] - self._interval[0]))
        if not self._closed:
            s_next, pts_next = s[1:], pts[1:]
            s_mid, chords = 0.5 * (s[:-1] + s_next), 0.5 * (pts[:-1] + pts_next)
        else:
            pts_next = np.roll(pts, -1, axis=0)
            s_mid, chords = 0.5 * (s + s_next), 0.5 * (pts + pts_next)
        mids = self.derivatives(self.wrap(s_mid), t, 0)[0]
        sagitta = float(np.max(np.linalg.norm(mids - chords, axis=-1)))
        index = _segments.build_index(np.ascontiguousarray(pts), self._closed)
        return s, index, sagitta

    def _index_at(self, t: float) -> tuple[np.ndarray, _segments.SegmentIndex, float]:
        return self._build_index(t) if self._time_varying else self._static_index

    def closest(self, p: Any, t: float = 0.0, *, unique_rtol: float = DEFAULT_UNIQUE_RTOL) -> ClosestPoint:
        """Global closest point (3.1)-(3.4) to each query point.

        Two stages, as in Section 5.1 but exact: the closest point on a dense polyline of the
        curve gives the candidate branches (every branch whose polyline distance is within the
        chord error of the best), then a safeguarded Newton iteration on the exact ``r(s)``
        refines each candidate to machine precision and the best one is kept.

        Parameters
        ----------
        p : array_like, shape (..., n)
            Query points.
        t : float
            Time, s.
        unique_rtol : float
            Relative tolerance under which a second minimizer makes the point non-unique.

        Returns
        -------
        ClosestPoint
            Record with the leading shape of ``p``.
        """
        p = as_points(p, self._dim, "p")
        t = as_finite_scalar(t, "t")
        as_positive(unique_rtol, "unique_rtol")
        lead = p.shape[:-1]
        q = np.ascontiguousarray(p.reshape(-1, self._dim))
        s_grid, index, sagitta = self._index_at(t)
        res = _segments.closest(index, q, rtol=1e-9, atol=2.0 * sagitta + 1e-12,
                                max_candidates=MAX_CANDIDATES)
        return self._refine(q, t, s_grid, res, unique_rtol).reshape(lead)

    def closest_local(
        self,
        p: Any,
        s_previous: Any,
        t: float = 0.0,
        *,
        window: float | None = None,
        unique_rtol: float = DEFAULT_UNIQUE_RTOL,
    ) -> ClosestPoint:
        """Local closest point, warm-started from a previous parameter (Section 5.1, (5.1)).

        Only the part of the curve within ``window`` (in parameter units) of ``s_previous`` is
        searched, so a robot on a self-intersecting curve keeps its branch at a crossing. The
        warm start is an explicit input; feed the returned ``s`` back on the next call.

        Parameters
        ----------
        p : array_like, shape (..., n)
            Query points.
        s_previous : array_like, shape (...)
            Previous closest parameter for each query point.
        t : float
            Time, s.
        window : float, optional
            Half width of the searched window in parameter units; defaults to 1/20 of the interval.
        unique_rtol : float
            Relative tolerance under which a second minimizer makes the point non-unique.

        Returns
        -------
        ClosestPoint
            Record with the leading shape of ``p``.
        """
        p = as_points(p, self._dim, "p")
        t = as_finite_scalar(t, "t")
        lead = p.shape[:-1]
        q = np.ascontiguousarray(p.reshape(-1, self._dim))
        s_prev = np.broadcast_to(
            np.asarray(s_previous, dtype=np.float64), lead).reshape(-1)
        if not np.all(np.isfinite(s_prev)):
            raise expected("s_previous", "contain only finite values", "NaN or infinite value(s)")
        s0, s1 = self._interval
        width = (s1 - s0) / 20.0 if window is None else as_positive(window, "window")
        s_grid, index, sagitta = self._index_at(t)
        ds = (s1 - s0) / (len(s_grid) if self._closed else len(s_grid) - 1)
        center = np.clip(np.floor((self.wrap(s_prev) - s0) / ds).astype(np.int64), 0,
                         index.n_segments - 1)
        half = max(1, int(np.ceil(width / ds)))
        res = _segments.closest_window(index, q, center, half)
        return self._refine(q, t, s_grid, res, unique_rtol).reshape(lead)

    def closest_near(self, p: Any, s_guess: Any, t: float = 0.0, *, window: float | None = None
                     ) -> ClosestPoint:
        """Closest point on the branch through ``s_guess``: Newton from the guess, no global search.

        Used to differentiate the field while keeping the closest point on one branch.

        Parameters
        ----------
        p : array_like, shape (..., n)
            Query points.
        s_guess : array_like, shape (...)
            Parameters on the wanted branch (e.g. the current ``s*``).
        t : float
            Time, s.
        window : float, optional
            Half width of the search interval around the guess, in parameter units; defaults to
            two samples of the dense polyline.

        Returns
        -------
        ClosestPoint
            Record with the leading shape of ``p`` (``unique`` is True, ``candidates`` the
            result alone).
        """
        p = as_points(p, self._dim, "p")
        lead = p.shape[:-1]
        q = p.reshape(-1, self._dim)
        s_g = np.broadcast_to(np.asarray(s_guess, dtype=np.float64), lead).reshape(-1)
        s0, s1 = self._interval
        ds = (s1 - s0) / self._samples
        w = 2.0 * ds if window is None else float(window)
        lo, hi = s_g - w, s_g + w
        if not self._closed:
            lo, hi = np.maximum(lo, s0), np.minimum(hi, s1)
        s = self.wrap(_newton_minimize(self, q, s_g, lo, hi, t, ds))
        return _FlatClosest(self, q, t, s, np.ones(len(s), bool), s[:, None]).reshape(lead)

    def _segment_parameters(self, s_grid: np.ndarray, seg: np.ndarray, u: np.ndarray) -> np.ndarray:
        """Map (segment, u) of the dense polyline to the curve parameter."""
        s0, s1 = self._interval
        nxt = np.where(seg + 1 < len(s_grid), s_grid[np.minimum(seg + 1, len(s_grid) - 1)], s1)
        return s_grid[seg] + u * (nxt - s_grid[seg])

    def _refine(self, q, t, s_grid, res, unique_rtol) -> _FlatClosest:
        """Refine every candidate branch with safeguarded Newton and keep the best."""
        m, K = res.cand_seg.shape
        valid = res.cand_seg >= 0
        seg = np.where(valid, res.cand_seg, 0)
        u = np.where(valid, res.cand_u, 0.0)
        s_c = self._segment_parameters(s_grid, seg, u)
        s0, s1 = self._interval
        ds = (s1 - s0) / (len(s_grid) if self._closed else len(s_grid) - 1)
        # The exact minimizer of a branch lies within the segment found or a neighbour.
        lo = s_grid[seg] - ds
        hi = s_grid[seg] + 2.0 * ds
        if not self._closed:
            lo, hi = np.maximum(lo, s0), np.minimum(hi, s1)
        # Refine only the real candidates (most points have a single one).
        qi, ki = np.nonzero(valid)
        s_one = _newton_minimize(self, q[qi], s_c[qi, ki], lo[qi, ki], hi[qi, ki], t, ds)
        s_ref = np.full((m, K), np.nan)
        d_ref = np.full((m, K), np.inf)
        s_ref[qi, ki] = self.wrap(s_one)
        d_ref[qi, ki] = np.linalg.norm(self.difference(q[qi], self._eval(s_one, t, 0)[0]),
                                       axis=-1)
        order = np.argsort(d_ref, axis=1, kind="stable")
        d_sorted = np.take_along_axis(d_ref, order, axis=1)
        s_sorted = np.take_along_axis(s_ref, order, axis=1)
        best_s = s_sorted[:, 0]
        best_d = d_sorted[:, 0]
        # Distinct minimizers: close in distance but apart in parameter (wrap-aware).
        tol = unique_rtol * best_d + 1e-12 * max(1.0, self._scale)
        gap = np.abs(s_sorted - best_s[:, None])
        if self._closed:
            gap = np.minimum(gap, (s1 - s0) - gap)
        distinct = (d_sorted - best_d[:, None] <= tol[:, None]) & (gap > 0.5 * ds)
        distinct[:, 0] = False
        unique = ~np.any(distinct, axis=1)
        # res.n_minimizers > K means more branches than carried: all equally close.
        cand = np.where(np.isfinite(d_sorted), s_sorted, np.nan)
        return _FlatClosest(self, q, t, best_s, unique, cand)

    @cached_property
    def _scale(self) -> float:
        pts = self.sample(256, 0.0)[1]
        return float(np.linalg.norm(pts.max(axis=0) - pts.min(axis=0)))

    # ------------------------------------------------------------------ reach
    def reach(self, t: float = 0.0) -> float:
        """Reach ``delta_0`` of the curve (see (3.46)-(3.47)).

        The smallest distance to the curve of a point with more than one closest point:
        ``min(1 / kappa_max, b / 2)``, where ``kappa_max`` is the largest curvature and ``b``
        the length of the shortest double normal (a chord orthogonal to the curve at both
        ends, found as a local minimum of the distance between two points of the curve).
        Zero for self-intersecting curves. For an ellipse with ``a > b`` it is ``b^2 / a``.

        Parameters
        ----------
        t : float
            Time, s.

        Returns
        -------
        float
            Reach, in the units of the curve.
        """
        t = as_finite_scalar(t, "t")
        return _reach(self, t)

    def max_curvature(self, t: float = 0.0) -> float:
        """Largest curvature over the curve, refined around the densest sample maximum.

        Parameters
        ----------
        t : float
            Time, s.

        Returns
        -------
        float
            ``kappa_max``, 1/units.
        """
        s = self.parameter_grid()
        k = self.curvature(s, t)
        i = int(np.argmax(k))
        ds = s[1] - s[0]
        from scipy.optimize import minimize_scalar

        lo, hi = s[i] - ds, s[i] + ds
        if not self._closed:
            lo, hi = max(lo, self._interval[0]), min(hi, self._interval[1])
        r = minimize_scalar(lambda x: -float(self.curvature(np.array([x]), t)[0]),
                            bounds=(lo, hi), method="bounded", options={"xatol": 1e-12})
        return float(max(k[i], -r.fun))


class _FlatClosest:
    """Flat closest-point result, turned into a ClosestPoint with any leading shape."""

    def __init__(self, curve: Curve, q, t, s, unique, cand) -> None:
        self.curve, self.q, self.t, self.s, self.unique, self.cand = curve, q, t, s, unique, cand

    def reshape(self, lead: tuple[int, ...]) -> ClosestPoint:
        r, d1 = self.curve._eval(self.s, self.t, 1)
        vec = self.curve.difference(self.q, r)
        tan = d1 / np.linalg.norm(d1, axis=-1, keepdims=True)
        n = self.curve.dim
        return ClosestPoint(
            s=self.s.reshape(lead),
            point=r.reshape(lead + (n,)),
            vector=vec.reshape(lead + (n,)),
            distance=np.linalg.norm(vec, axis=-1).reshape(lead),
            tangent=tan.reshape(lead + (n,)),
            unique=self.unique.reshape(lead),
            candidates=self.cand.reshape(lead + (self.cand.shape[-1],)),
        )


def _newton_minimize(curve: Curve, q, s, lo, hi, t, ds) -> np.ndarray:
    """Minimize ``f(s) = |q - r(s)|^2 / 2`` on ``[lo, hi]``, vectorized.

    Newton steps on ``f'(s) = -r'.(q - r)`` with ``f'' = |r'|^2 - r''.(q - r)``, safeguarded by
    bisection on the sign of ``f'`` whenever Newton leaves the bracket or ``f'' <= 0``. The
    bracket ends are candidates too (open-curve ends).
    """
    s = np.clip(s.copy(), lo, hi)
    lo = lo.copy()
    hi = hi.copy()
    done = np.zeros(s.shape, dtype=bool)
    for _ in range(_NEWTON_MAX_ITER):
        r, d1, d2 = curve._eval(s, t, 2)
        e = curve.difference(q, r)
        g = -np.sum(d1 * e, axis=-1)
        h = np.sum(d1 * d1, axis=-1) - np.sum(d2 * e, axis=-1)
        # Shrink the bracket with the sign of the derivative.
        hi = np.where(g > 0, s, hi)
        lo = np.where(g < 0, s, lo)
        newton = s - g / np.where(h > 0, h, 1.0)
        ok = (h > 0) & (newton >= lo) & (newton <= hi)
        s_new = np.where(ok, newton, 0.5 * (lo + hi))
        s_new = np.where(done, s, s_new)
        step = np.abs(s_new - s)
        s = s_new
        # Converged when the step is below the tolerance or at the rounding level of s.
        done |= step <= _NEWTON_STEP_TOL * ds + 8.0 * np.finfo(float).eps * (1.0 + np.abs(s))
        if np.all(done):
            break
    # Compare with the bracket ends (a minimizer may sit at an open curve's end).
    best = s
    d_best = np.sum(curve.difference(q, curve._eval(s, t, 0)[0]) ** 2, axis=-1)
    for end in (lo, hi):
        d_end = np.sum(curve.difference(q, curve._eval(end, t, 0)[0]) ** 2, axis=-1)
        better = d_end < d_best
        best = np.where(better, end, best)
        d_best = np.where(better, d_end, d_best)
    return best


def _reach(curve: Curve, t: float) -> float:
    """min(1/kappa_max, shortest double normal / 2), see :meth:`Curve.reach`."""
    kmax = curve.max_curvature(t)
    local = np.inf if kmax <= 0 else 1.0 / kmax
    m = min(curve.samples, 1024)
    s, pts = curve.sample(m, t)
    d = np.linalg.norm(pts[:, None, :] - pts[None, :, :], axis=-1)
    idx = np.arange(m)
    sep = np.abs(idx[:, None] - idx[None, :])
    if curve.closed:
        sep = np.minimum(sep, m - sep)
    # Strict local minima of the pairwise distance over the grid, away from the diagonal.
    pad = np.pad(d, 1, mode="wrap" if curve.closed else "edge")
    center = pad[1:-1, 1:-1]
    is_min = np.ones_like(d, dtype=bool)
    for di in (-1, 0, 1):
        for dj in (-1, 0, 1):
            if di == 0 and dj == 0:
                continue
            nb = pad[1 + di: 1 + di + m, 1 + dj: 1 + dj + m]
            is_min &= center <= nb
    is_min &= sep > 2
    if not curve.closed:
        is_min[[0, -1], :] = False
        is_min[:, [0, -1]] = False
    ii, jj = np.nonzero(np.triu(is_min))
    if len(ii) == 0:
        return float(local)
    order = np.argsort(d[ii, jj])[:16]
    from scipy.optimize import minimize

    best = np.inf
    span = curve.interval[1] - curve.interval[0]
    ds = span / m
    for k in order:
        x0 = np.array([s[ii[k]], s[jj[k]]])

        def f(x: np.ndarray) -> float:
            a = curve.point(x[:1], t)[0] - curve.point(x[1:], t)[0]
            return float(a @ a)

        sol = minimize(f, x0, method="Nelder-Mead",
                       options={"xatol": 1e-12 * span, "fatol": 1e-30, "maxiter": 2000,
                                "initial_simplex": np.array([x0, x0 + [ds, 0], x0 + [0, ds]])})
        gap = abs(sol.x[0] - sol.x[1])
        if curve.closed:
            gap = min(gap % span, span - gap % span)
        if gap > 2 * ds:
            best = min(best, np.sqrt(max(sol.fun, 0.0)))
    return float(min(local, 0.5 * best))
