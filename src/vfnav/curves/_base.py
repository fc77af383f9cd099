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

from .._validation import (
    as_bool,
    as_count,
    as_finite_array,
    as_finite_scalar,
    as_points,
    as_positive,
    expected,
)
from . import _segments

__all__ = ["Curve", "ClosestPoint", "DEFAULT_UNIQUE_RTOL"]

#: Relative tolerance on the distance under which two distinct local minimizers
#: count as equally close, so the point is reported as not unique (outside U,
#: Definition 4 of the thesis).
DEFAULT_UNIQUE_RTOL = 1e-6

#: Step of the central finite difference in time, relative to 1 s, used for
#: dr/dt when a time-varying curve gives no analytic time derivative.
_TIME_FD_STEP = 1e-5

#: The part of r'' orthogonal to r' below this fraction of |r''| is zero: the curve is
#: straight there (kappa = 0, N = 0); ``_TINY`` guards the division where r'' = 0.
_STRAIGHT_RTOL = 1e-14
_TINY = 1e-300

#: Arc lengths up to this fraction of the length outside ``[0, length]`` are accepted.
_LENGTH_RTOL = 1e-12

#: Parameter tolerance of the refinement of the largest curvature, relative to its bracket
#: (two samples): the curvature is flat at its maximum, so its value is exact to rounding.
_CURVATURE_XATOL = 1e-10

#: Newton refinement stops when the parameter step is below this fraction of the
#: sampling step (well below the 1e-9 relative accuracy target) or a few ulps of ``s``.
_NEWTON_STEP_TOL = 1e-13
_NEWTON_ULPS = 4.0
_NEWTON_MAX_ITER = 60

#: A branch whose minimizer lies beyond its bracket is followed downhill in brackets of
#: doubling width: 2^16 brackets of 3 samples cover any grid of the curve.
_MAX_EXPANSIONS = 16

#: Number of distinct minimizers reported in ``ClosestPoint.candidates``.
MAX_CANDIDATES = 4

#: Candidate branches asked of the polyline kernel and refined (more than reported, so
#: that among several nearly equally close branches the best one is always refined).
_KERNEL_CANDIDATES = 8

#: Relative slack of the polyline kernel's candidate branches, on top of the chord error.
_CANDIDATE_RTOL = 1e-9

#: Safety factor on the chord error measured at the middle of each sample interval (the
#: largest deviation of the curve from a short chord is there to leading order).
_SAGITTA_SAFETY = 1.5

#: Absolute distance slack, relative to the curve's size (rounding of distances).
_DISTANCE_ATOL = 1e-12

#: Samples of the pair grid of :meth:`Curve.reach` (an m x m matrix), the separation in
#: samples below which a pair is left to the curvature term, and the number of local
#: minima of the grid that are refined.
_REACH_SAMPLES = 1024
_REACH_MIN_SEPARATION = 2
_REACH_REFINE = 12
_REACH_ROWS = 128

#: Parameter tolerance of the refinement of a pair, relative to the interval. At a smooth
#: minimum of the ratio its error is quadratic in this; at a self-intersection linear.
_REACH_XATOL = 1e-10

#: A reach below this fraction of the curve's size is a self-intersection: zero. (Far
#: below what a curve sampled for the closest-point search resolves.)
_REACH_ZERO_RTOL = 1e-8


#: Arrays of at least this many rows have their short last axis summed column by column.
_COLUMN_SUM_ROWS = 32


def _row_sum(x: np.ndarray) -> np.ndarray:
    """``np.add.reduce(x, axis=-1)``, the same bits, faster for many rows.

    numpy adds a last axis of fewer than 8 entries in order, starting from 0.0 (pairwise
    summation starts there); adding the columns in that order gives the same values, in a few
    fast passes instead of a slow strided reduction.
    """
    n = x.shape[-1]
    if n >= 8 or x.size < _COLUMN_SUM_ROWS * n:
        return np.add.reduce(x, axis=-1)
    acc = 0.0 + x[..., 0]
    for k in range(1, n):
        acc += x[..., k]
    return acc


def _row_norm(x: np.ndarray, keepdims: bool = False) -> np.ndarray:
    """``np.linalg.norm(x, axis=-1)`` for real arrays, the same bits without its overhead."""
    out = np.sqrt(_row_sum(x * x))
    return out[..., None] if keepdims else out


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
        samples = as_count(samples, "samples", 8)
        self._dim = int(dim)
        self._interval = (float(interval[0]), float(interval[1]))
        self._closed = as_bool(closed, "closed")
        self._time_varying = as_bool(time_varying, "time_varying")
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

    def evaluate(self, s: Any, t: float = 0.0, order: int = 2) -> tuple[np.ndarray, ...]:
        """``r`` and its derivatives in ``s`` for parameters of any shape, wrapped first.

        The entry the field and the controllers use: :meth:`derivatives` on the flattened,
        wrapped parameters (:meth:`wrap`), reshaped to the shape of ``s``. It trusts its input
        (finite parameters, a finite time, ``order`` in 0..3), which the public queries check.

        Parameters
        ----------
        s : array_like, shape (...)
            Parameters (closed curves: any value; open curves: clipped to the interval).
        t : float
            Time, s.
        order : int
            Highest derivative wanted (0 to 3).

        Returns
        -------
        tuple of numpy.ndarray, each shape (..., n)
            ``(r, dr/ds, d2r/ds2, ...)`` up to ``order``, in the units of the curve (per unit
            of parameter for the derivatives).
        """
        s = np.asarray(s, dtype=np.float64)
        flat = self.wrap(s.reshape(-1))
        out = self.derivatives(flat, t, order)
        if s.ndim == 1:  # already (m, n)
            return tuple(out)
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
        return self.evaluate(s, t, 0)[0]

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
        d1 = self.evaluate(s, t, 1)[1]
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
        _, d1, d2 = self.evaluate(s, t, 2)
        speed = np.linalg.norm(d1, axis=-1)
        T = d1 / speed[..., None]
        perp = d2 - np.sum(d2 * T, axis=-1, keepdims=True) * T
        pn = np.linalg.norm(perp, axis=-1)
        kappa = pn / speed**2
        tiny = pn <= _STRAIGHT_RTOL * np.maximum(np.linalg.norm(d2, axis=-1), _TINY)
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

    @cached_property
    def _static_arc_table(self) -> tuple[np.ndarray, np.ndarray]:
        return self._build_arc_table(0.0)

    def _arc_table(self, t: float) -> tuple[np.ndarray, np.ndarray]:
        """Cumulative arc length at the grid nodes (built once for a static curve)."""
        return self._build_arc_table(t) if self._time_varying else self._static_arc_table

    def _build_arc_table(self, t: float) -> tuple[np.ndarray, np.ndarray]:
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
        if np.any(ell < -_LENGTH_RTOL * cum[-1]) or np.any(ell > cum[-1] * (1 + _LENGTH_RTOL)):
            raise expected("ell", f"lie in [0, {cum[-1]:.6g}]",
                           (float(ell.min()), float(ell.max())))
        s = np.interp(ell, cum, nodes)
        for _ in range(4):  # Newton on arc_length(s) - ell; arc length is smooth and monotone
            speed = np.linalg.norm(self.evaluate(s, t, 1)[1], axis=-1)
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
        if not self._closed:
            s_next, pts_next = s[1:], pts[1:]
            s_mid, chords = 0.5 * (s[:-1] + s_next), 0.5 * (pts[:-1] + pts_next)
        else:
            s_next = np.append(s[1:], s[0] + (self._interval[1] - self._interval[0]))
            pts_next = np.roll(pts, -1, axis=0)
            s_mid, chords = 0.5 * (s + s_next), 0.5 * (pts + pts_next)
        mids = self.derivatives(self.wrap(s_mid), t, 0)[0]
        sagitta = float(np.max(np.linalg.norm(mids - chords, axis=-1)))
        # A static curve's index is built once: it gets the grid of leaf lists too.
        index = _segments.build_index(np.ascontiguousarray(pts), self._closed,
                                      grid=not self._time_varying)
        return s, index, sagitta

    def _index_at(self, t: float) -> tuple[np.ndarray, _segments.SegmentIndex, float]:
        return self._build_index(t) if self._time_varying else self._static_index

    def _local_arguments(self, p: Any, s_previous: Any, t: Any, window: Any,
                         unique_rtol: Any) -> tuple[np.ndarray, np.ndarray, float, float,
                                                    float, tuple[int, ...]]:
        """The checked arguments of a local query (5.1), for every curve kind.

        Returns the query points flattened to ``(M, n)``, the previous parameters broadcast
        to the leading shape, ``t``, the half width of the window (1/20 of the parameter
        interval by default), ``unique_rtol`` and the leading shape of ``p``.
        """
        p = as_points(p, self._dim, "p")
        t = as_finite_scalar(t, "t")
        unique_rtol = as_positive(unique_rtol, "unique_rtol")
        lead = p.shape[:-1]
        q = np.ascontiguousarray(p.reshape(-1, self._dim))
        s_prev = _broadcast_parameter(s_previous, lead, "s_previous")
        s0, s1 = self._interval
        width = (s1 - s0) / 20.0 if window is None else as_positive(window, "window")
        return q, s_prev, t, width, unique_rtol, lead

    def grid_step(self, n_grid: int) -> float:
        """Parameter step of a grid of ``n_grid`` samples from :meth:`parameter_grid`.

        Parameters
        ----------
        n_grid : int
            Number of samples.

        Returns
        -------
        float
            ``(s1 - s0) / n_grid`` on a closed curve, ``(s1 - s0) / (n_grid - 1)`` on an open
            one, in units of the parameter.
        """
        s0, s1 = self._interval
        return (s1 - s0) / (n_grid if self._closed else n_grid - 1)

    def closest(self, p: Any, t: float = 0.0, *,
                unique_rtol: float = DEFAULT_UNIQUE_RTOL) -> ClosestPoint:
        """Global closest point (3.1)-(3.4) to each query point.

        Two stages, as in Section 5.1 but exact: the closest point on a dense polyline of the
        curve gives the candidate branches (every branch whose polyline distance is within
        twice the chord error of the best), then a safeguarded Newton iteration on the exact
        ``r(s)`` refines each candidate to machine precision (following the branch downhill
        when its minimizer lies beyond the segments found) and the best one is kept.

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
        return self.closest_unchecked(as_points(p, self._dim, "p"), as_finite_scalar(t, "t"),
                                      as_positive(unique_rtol, "unique_rtol"))

    def closest_unchecked(self, p: np.ndarray, t: float,
                          unique_rtol: float = DEFAULT_UNIQUE_RTOL) -> ClosestPoint:
        """:meth:`closest` on input checked by the caller's own public boundary.

        For the library's queries built on the closest point (the field's :meth:`evaluate
        <vfnav.VectorField.evaluate>` and its derivatives), which check their point and time
        once; nothing is checked again here. Subclasses override this method, not
        :meth:`closest`.

        Parameters
        ----------
        p : numpy.ndarray, shape (..., n)
            Query points: a ``float64`` array of finite values with ``n`` the curve's
            dimension (as :func:`vfnav._validation.as_points` returns it).
        t : float
            Time, s, finite.
        unique_rtol : float
            Relative tolerance under which a second minimizer makes the point non-unique,
            positive.

        Returns
        -------
        ClosestPoint
            Record with the leading shape of ``p``.
        """
        lead = p.shape[:-1]
        q = np.ascontiguousarray(p.reshape(-1, self._dim))
        s_grid, index, sagitta = self._index_at(t)
        res = _segments.closest(index, q, rtol=_CANDIDATE_RTOL,
                                atol=_candidate_atol(sagitta, self.extent),
                                max_candidates=_KERNEL_CANDIDATES)
        lim_lo, lim_hi = _global_limits(self, q.shape[0])
        return self._refine(q, t, s_grid, res, unique_rtol, lim_lo, lim_hi).reshape(lead)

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
        searched part is made of whole samples of the dense polyline: it covers
        ``[s_previous - window, s_previous + window]`` and at most two samples more on each side
        (clipped to the interval of an open curve; the whole curve when the window covers it).
        The result is the closest point on that part, which is an end of it when the distance
        still decreases there. The warm start is an explicit input; feed the returned ``s``
        back on the next call.

        Parameters
        ----------
        p : array_like, shape (..., n)
            Query points.
        s_previous : array_like, shape (...)
            Previous closest parameter for each query point (broadcast to the leading shape
            of ``p``).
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
        q, s_prev, t, width, unique_rtol, lead = self._local_arguments(
            p, s_previous, t, window, unique_rtol)
        s0 = self.interval[0]
        s_grid, index, sagitta = self._index_at(t)
        ds = self.grid_step(len(s_grid))
        nseg = index.n_segments
        center = np.clip(np.floor((self.wrap(s_prev) - s0) / ds).astype(np.int64), 0, nseg - 1)
        half = max(1, int(np.ceil(width / ds)))
        res = _segments.closest_window(index, q, center, half, rtol=_CANDIDATE_RTOL,
                                       atol=_candidate_atol(sagitta, self.extent),
                                       max_candidates=_KERNEL_CANDIDATES)
        lim_lo, lim_hi = _window_limits(self, s_grid, center, half, ds)
        return self._refine(q, t, s_grid, res, unique_rtol, lim_lo, lim_hi).reshape(lead)

    def closest_near(self, p: Any, s_guess: Any, t: float = 0.0, *, window: float | None = None
                     ) -> ClosestPoint:
        """Closest point on the branch through ``s_guess``: Newton from the guess, no global search.

        Used to differentiate the field while keeping the closest point on one branch.

        Parameters
        ----------
        p : array_like, shape (..., n)
            Query points.
        s_guess : array_like, shape (...)
            Parameters on the wanted branch (e.g. the current ``s*``), broadcast to the leading
            shape of ``p``.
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
        t = as_finite_scalar(t, "t")
        lead = p.shape[:-1]
        q = p.reshape(-1, self._dim)
        s_g = _broadcast_parameter(s_guess, lead, "s_guess")
        s0, s1 = self._interval
        ds = self.grid_step(self._samples)
        w = 2.0 * ds if window is None else as_positive(window, "window")
        lo, hi = s_g - w, s_g + w
        if not self._closed:
            lo, hi = np.maximum(lo, s0), np.minimum(hi, s1)
            s_g = np.clip(s_g, s0, s1)
        s = self.wrap(_newton_minimize(self, q, s_g, lo, hi, t, ds)[0])
        return _FlatClosest(self, q, t, s, np.ones(len(s), bool), s[:, None]).reshape(lead)

    def _segment_parameters(self, s_grid: np.ndarray, seg: np.ndarray, u: np.ndarray) -> np.ndarray:
        """Map (segment, u) of the dense polyline to the curve parameter."""
        s1 = self._interval[1]
        nxt = np.where(seg + 1 < len(s_grid), s_grid[np.minimum(seg + 1, len(s_grid) - 1)], s1)
        return s_grid[seg] + u * (nxt - s_grid[seg])

    def _refine(self, q, t, s_grid, res, unique_rtol, lim_lo, lim_hi) -> _FlatClosest:
        """Refine every candidate branch of the dense polyline and keep the best."""
        valid = res.cand_seg >= 0
        k_used = _used_columns(valid)  # (columns no query uses would be NaN throughout)
        valid = valid[:, :k_used]
        seg = np.where(valid, res.cand_seg[:, :k_used], 0)
        u = np.where(valid, res.cand_u[:, :k_used], 0.0)
        s_c = np.where(valid, self._segment_parameters(s_grid, seg, u), np.nan)
        ds = self.grid_step(len(s_grid))
        base = s_grid[seg]
        if self._closed:  # express the candidates in the frame of the limits (local windows)
            span = self._interval[1] - self._interval[0]
            # (half a sample below the window's start: its first vertex may round below it)
            ref = np.where(np.isfinite(lim_lo), lim_lo - 0.5 * ds, base[:, 0])[:, None]
            shift = span * np.floor((base - ref) / span)
            base, s_c = base - shift, s_c - shift
        # The minimizer of the branch is near the segment found: start with that segment and
        # its neighbours, and follow the branch beyond them if the distance still decreases.
        lo = base - ds
        hi = base + 2.0 * ds
        lo = np.maximum(lo, lim_lo[:, None])
        hi = np.minimum(hi, lim_hi[:, None])
        s_c = np.clip(s_c, lo, hi)
        return _refine_candidates(self, q, t, s_c, lo, hi, lim_lo, lim_hi, ds, unique_rtol)

    def _image(self, q: np.ndarray, r: np.ndarray, vector: np.ndarray) -> np.ndarray:
        """The closest point reported for a query ``q`` whose curve point is ``r``."""
        return r

    @cached_property
    def extent(self) -> float:
        """Diagonal of the bounding box of the curve at ``t = 0`` (256 samples), in the units
        of the points: the length scale that the queries' absolute tolerances are relative to."""
        pts = self.sample(256, 0.0)[1]
        return float(np.linalg.norm(pts.max(axis=0) - pts.min(axis=0)))

    # ------------------------------------------------------------------ reach
    def reach(self, t: float = 0.0) -> float:
        """Reach ``delta_0`` of the curve (see (3.46)-(3.47)).

        The smallest distance to the curve of a point with more than one closest point, from
        Federer's formula ``delta_0 = inf over x != y on the curve of |y - x|^2 /
        (2 dist(y - x, T_x))``, where ``dist(v, T_x)`` is the length of the part of ``v``
        orthogonal to the tangent at ``x``. As ``y -> x`` the ratio tends to the radius of
        curvature, so ``delta_0 = min(1 / kappa_max, inf over distant pairs)``; the distant
        pairs bring the double normals (half their length) and are zero at a
        self-intersection. Evaluated on a grid of sample pairs, refined at its local minima.
        For an ellipse with ``a > b`` it is ``b^2 / a``; for a circle, its radius.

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

    def _reach_frame(self, m: int, t: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Samples ``(s, r(s), T(s))`` on which the pair grid of :meth:`reach` is built."""
        s = self.parameter_grid(m)
        pts, d1 = self.evaluate(s, t, 1)
        return s, pts, d1 / np.linalg.norm(d1, axis=-1, keepdims=True)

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
        t = as_finite_scalar(t, "t")
        s = self.parameter_grid()
        k = self.curvature(s, t)
        i = int(np.argmax(k))
        ds = self.grid_step(len(s))
        from scipy.optimize import minimize_scalar

        lo, hi = s[i] - ds, s[i] + ds
        if not self._closed:
            lo, hi = max(lo, self._interval[0]), min(hi, self._interval[1])
        r = minimize_scalar(lambda x: -float(self.curvature(np.array([x]), t)[0]),
                            bounds=(lo, hi), method="bounded",
                            options={"xatol": _CURVATURE_XATOL * (hi - lo)})
        return float(max(k[i], -r.fun))


class _FlatClosest:
    """Flat closest-point result, turned into a ClosestPoint with any leading shape."""

    def __init__(self, curve: Curve, q, t, s, unique, cand, r_d1=None) -> None:
        self.curve, self.q, self.t, self.s, self.unique, self.cand = curve, q, t, s, unique, cand
        # ``(r, dr/ds)`` at ``s`` when already evaluated (the same values ``evaluate`` gives).
        self.r_d1 = r_d1

    def reshape(self, lead: tuple[int, ...]) -> ClosestPoint:
        r, d1 = self.curve.evaluate(self.s, self.t, 1) if self.r_d1 is None else self.r_d1
        vec = self.curve.difference(self.q, r)
        tan = d1 / _row_norm(d1, keepdims=True)
        n = self.curve.dim
        return ClosestPoint(
            s=self.s.reshape(lead),
            point=self.curve._image(self.q, r, vec).reshape(lead + (n,)),
            vector=vec.reshape(lead + (n,)),
            distance=_row_norm(vec).reshape(lead),
            tangent=tan.reshape(lead + (n,)),
            unique=self.unique.reshape(lead),
            candidates=self.cand.reshape(lead + (self.cand.shape[-1],)),
        )


def _candidate_atol(sagitta: float, scale: float) -> float:
    """Distance slack under which a branch of the dense polyline is a candidate.

    The curve lies within the chord error of its polyline, so the polyline distance of the
    best branch exceeds the true distance by at most one chord error, and that of any other
    branch falls short of its own by at most one: every branch within twice the chord error
    of the best is refined (with ``_SAGITTA_SAFETY`` on the midpoint estimate).
    """
    return 2.0 * _SAGITTA_SAFETY * sagitta + _DISTANCE_ATOL * max(1.0, scale)


def _global_limits(curve: Curve, m: int) -> tuple[np.ndarray, np.ndarray]:
    """Limits of a global search: the interval of an open curve, none on a closed one."""
    if curve.closed:
        return np.full(m, -np.inf), np.full(m, np.inf)
    s0, s1 = curve.interval
    return np.full(m, s0), np.full(m, s1)


def _broadcast_parameter(s: Any, lead: tuple[int, ...], name: str) -> np.ndarray:
    """Check parameters of shape broadcastable to ``lead`` and flatten them."""
    a = as_finite_array(s, name)
    try:
        return np.broadcast_to(a, lead).reshape(-1)
    except ValueError as exc:
        raise expected(name, f"broadcast to the leading shape {lead} of `p`", a.shape) from exc


def _window_limits(curve: Curve, s_grid: np.ndarray, center: np.ndarray, half: int,
                   ds: float) -> tuple[np.ndarray, np.ndarray]:
    """Parameter range of the window of samples ``center - half .. center + half + 1``."""
    n_grid = len(s_grid)
    s0, s1 = curve.interval
    m = center.shape[0]
    if curve.closed:
        if 2 * half + 1 >= n_grid:
            return np.full(m, -np.inf), np.full(m, np.inf)
        return s_grid[center] - half * ds, s_grid[center] + (half + 1) * ds
    n_seg = n_grid - 1
    lo = np.maximum(center - half, 0)
    hi = np.minimum(center + half, n_seg - 1) + 1
    return s_grid[lo], np.where(hi >= n_grid - 1, s1, s_grid[np.minimum(hi, n_grid - 1)])


def _refine_candidates(curve: Curve, q, t, s_c, lo, hi, lim_lo, lim_hi, ds,
                       unique_rtol) -> _FlatClosest:
    """Refine candidate parameters ``s_c`` (m, K; NaN = none) and keep the best minimizer.

    Each candidate is refined on its bracket ``[lo, hi]`` and followed downhill up to the
    limits ``[lim_lo, lim_hi]`` of its query. The distinct minimizers (apart in parameter by
    more than half a sample, within ``unique_rtol`` of the best distance) make a point
    non-unique and are returned as ``candidates``, best first.
    """
    finite = np.isfinite(s_c)
    k_used = _used_columns(finite)  # all-NaN columns change nothing below: leave them out
    if k_used < s_c.shape[1]:
        s_c, lo, hi, finite = s_c[:, :k_used], lo[:, :k_used], hi[:, :k_used], finite[:, :k_used]
    m, K = s_c.shape
    s0, s1 = curve.interval
    span = s1 - s0
    qi, ki = np.nonzero(finite)
    s_ref = np.full((m, K), np.nan)
    d_ref = np.full((m, K), np.inf)
    r_one = d1_one = None
    if qi.size:
        s_one = _follow_branch(curve, q[qi], s_c[qi, ki], lo[qi, ki], hi[qi, ki], lim_lo[qi],
                               lim_hi[qi], t, ds)
        s_ref[qi, ki] = curve.wrap(s_one)
        r_one, d1_one = curve.evaluate(s_one, t, 1)
        d_ref[qi, ki] = _row_norm(curve.difference(q[qi], r_one))
    order = np.argsort(d_ref, axis=1, kind="stable")
    rows = np.arange(m)[:, None]  # (indexing by rows and order: np.take_along_axis's result)
    d_sorted = d_ref[rows, order]
    s_sorted = s_ref[rows, order]
    best_s = s_sorted[:, 0]
    best_d = d_sorted[:, 0]
    tol = unique_rtol * best_d + _DISTANCE_ATOL * max(1.0, curve.extent)
    # Keep the minimizers within the tolerance that are apart from every better one.
    keep = np.zeros((m, K), dtype=bool)
    keep[:, 0] = True
    for k in range(1, K):
        gap = np.abs(s_sorted[:, :k] - s_sorted[:, k:k + 1])
        if curve.closed:
            gap = np.minimum(gap, span - gap)
        apart = np.all(~keep[:, :k] | (gap > 0.5 * ds), axis=1)
        keep[:, k] = np.isfinite(d_sorted[:, k]) & (d_sorted[:, k] - best_d <= tol) & apart
    unique = ~np.any(keep[:, 1:], axis=1)
    # Stable compaction: kept minimizers first, best first, NaN padded, MAX_CANDIDATES wide.
    rank = np.argsort(~keep, axis=1, kind="stable")
    cand = np.where(keep[rows, rank], s_sorted[rows, rank], np.nan)[:, :MAX_CANDIDATES]
    if cand.shape[1] < MAX_CANDIDATES:
        cand = np.concatenate([cand, np.full((m, MAX_CANDIDATES - cand.shape[1]), np.nan)], axis=1)
    # r and r' at the best minimizers, as evaluated above, where evaluating them again at the
    # wrapped parameter would give the same values (wrapping it again leaves it unchanged).
    r_d1 = None
    if r_one is not None:
        at = np.full((m, K), -1)
        at[qi, ki] = np.arange(qi.size)
        pick = at[np.arange(m), order[:, 0]]
        if np.all(pick >= 0) and np.array_equal(curve.wrap(best_s), best_s):
            r_d1 = (r_one[pick], d1_one[pick])
    return _FlatClosest(curve, q, t, best_s, unique, cand, r_d1)


def _used_columns(valid: np.ndarray) -> int:
    """Number of leading columns of ``valid`` (m, K) that hold every True (at least 1)."""
    cols = np.flatnonzero(np.any(valid, axis=0))
    return int(cols[-1]) + 1 if cols.size else 1


def _slope(curve: Curve, q, s, t, want_f: bool = True
           ) -> tuple[np.ndarray | None, np.ndarray, np.ndarray]:
    """``f = |e|^2 / 2`` (None unless ``want_f``), ``f'`` and ``f''`` in ``s``, with
    ``e = difference(q, r(s))``."""
    r, d1, d2 = curve.evaluate(s, t, 2)
    e = curve.difference(q, r)
    f = 0.5 * _row_sum(e * e) if want_f else None
    g = -_row_sum(d1 * e)
    h = _row_sum(d1 * d1) - _row_sum(d2 * e)
    return f, g, h


def _newton_minimize(curve: Curve, q, s, lo, hi, t, ds) -> tuple[np.ndarray, np.ndarray]:
    """Minimize ``f(s) = |q - r(s)|^2 / 2`` on ``[lo, hi]``, vectorized.

    Where ``f' < 0`` at ``lo`` and ``f' > 0`` at ``hi`` a minimizer is bracketed, and Newton
    steps on ``f' = -r'.(q - r)`` with ``f'' = |r'|^2 - r''.(q - r)`` find it, safeguarded by
    bisection on the sign of ``f'`` whenever a step leaves the bracket or ``f'' <= 0``. Where
    not, the better end with ``f`` increasing into the bracket is the minimizer.

    Returns
    -------
    s : numpy.ndarray, shape (m,)
        Minimizers in ``[lo, hi]``.
    side : numpy.ndarray of int, shape (m,)
        -1 where ``s = lo`` and ``f`` still decreases below ``lo``, +1 where ``s = hi`` and
        ``f`` still decreases above ``hi``, 0 otherwise.
    """
    m = s.shape[0]
    lo = np.asarray(lo, dtype=np.float64).copy()
    hi = np.asarray(hi, dtype=np.float64).copy()
    # The first iterate of every query, evaluated with the bracket ends in one call (the
    # values are elementwise, the same as evaluating the bracketed queries alone).
    x0 = np.clip(s, lo, hi)
    x0 = np.where((x0 > lo) & (x0 < hi), x0, 0.5 * (lo + hi))
    f_e, g_e, h_e = _slope(curve, np.concatenate([q, q, q]), np.concatenate([lo, hi, x0]), t)
    f_lo, f_hi, g_lo, g_hi = f_e[:m], f_e[m:2 * m], g_e[:m], g_e[m:2 * m]
    ends = ~((g_lo < 0) & (g_hi > 0))
    use_lo = (g_lo >= 0) & ((g_hi > 0) | (f_lo <= f_hi))
    out = np.where(use_lo, lo, hi)
    side = np.where(ends & use_lo & (g_lo > 0), -1, np.where(ends & ~use_lo & (g_hi < 0), 1, 0))
    act = np.nonzero(~ends)[0]
    if act.size == 0:
        return out, side
    x = x0[act]
    a, b = lo[act], hi[act]
    qa = q[act]
    g, h = g_e[2 * m:][act], h_e[2 * m:][act]
    for it in range(_NEWTON_MAX_ITER):
        if it:
            _, g, h = _slope(curve, qa, x, t, want_f=False)
        b = np.where(g > 0, x, b)
        a = np.where(g < 0, x, a)
        newton = x - g / np.where(h > 0, h, 1.0)
        # Non-strict: a converged Newton step may land on the bracket end it just moved.
        # A step inside the bracket, or one too small to move x (converged to rounding, where
        # x may sit on the bracket end it just moved); never a jump onto a far bracket end.
        ok = (h > 0) & (((newton > a) & (newton < b)) | (newton == x))
        x_new = np.where(g == 0, x, np.where(ok, newton, 0.5 * (a + b)))
        step = np.abs(x_new - x)
        x = x_new
        conv = (step <= _NEWTON_STEP_TOL * ds + _NEWTON_ULPS * np.spacing(np.abs(x))) | (
            b - a <= _NEWTON_STEP_TOL * ds)
        if np.all(conv):
            break
        # Carry on with the unconverged queries only.
        done = np.nonzero(conv)[0]
        if done.size:
            out[act[done]] = x[done]
            keep = np.nonzero(~conv)[0]
            act, x, a, b, qa = act[keep], x[keep], a[keep], b[keep], qa[keep]
    out[act] = x
    return out, side


def _follow_branch(curve: Curve, q, s, lo, hi, lim_lo, lim_hi, t, ds) -> np.ndarray:
    """Minimize on ``[lo, hi]``; while the minimizer is an end beyond which ``f`` decreases,
    search the next bracket that way (doubling its width, up to ``[lim_lo, lim_hi]``).

    The best point met is returned, so following a branch never makes a candidate worse.
    """
    s, side = _newton_minimize(curve, q, s, lo, hi, t, ds)
    if not np.any(side):
        return s
    f_best = _half_square(curve, q, s, t)
    lo, hi = lo.copy(), hi.copy()
    width = hi - lo
    period = curve.interval[1] - curve.interval[0]
    for _ in range(_MAX_EXPANSIONS):
        move = np.nonzero(((side < 0) & (lo > lim_lo)) | ((side > 0) & (hi < lim_hi)))[0]
        if move.size == 0:
            break
        left = side[move] < 0
        width[move] *= 2.0
        new_lo = np.where(left, np.maximum(lo[move] - width[move], lim_lo[move]), hi[move])
        new_hi = np.where(left, lo[move], np.minimum(hi[move] + width[move], lim_hi[move]))
        lo[move], hi[move] = new_lo, new_hi
        s_m, side_m = _newton_minimize(curve, q[move], 0.5 * (new_lo + new_hi), new_lo, new_hi,
                                       t, ds)
        f_m = _half_square(curve, q[move], s_m, t)
        better = f_m < f_best[move]
        s[move[better]] = s_m[better]
        f_best[move[better]] = f_m[better]
        # Stop where the way got worse, or after a whole turn of a closed curve.
        side[move] = np.where(better & (width[move] <= 2.0 * period), side_m, 0)
    return s


def _half_square(curve: Curve, q, s, t) -> np.ndarray:
    """``|difference(q, r(s))|^2 / 2``."""
    e = curve.difference(q, curve.evaluate(s, t, 0)[0])
    return 0.5 * np.sum(e * e, axis=-1)


def _pair_ratio(curve: Curve, sa: np.ndarray, sb: np.ndarray, t: float) -> np.ndarray:
    """Federer's ratio ``|y - x|^2 / (2 dist(y - x, T_x))`` for ``x = r(sa)``, ``y = r(sb)``."""
    m = sa.shape[0]
    pts, d1 = curve.evaluate(np.concatenate([sa, sb]), t, 1)
    x, y = pts[:m], pts[m:]
    v = curve.difference(y, x)
    T = d1[:m] / np.linalg.norm(d1[:m], axis=-1, keepdims=True)
    perp = v - np.sum(v * T, axis=-1, keepdims=True) * T
    num = np.sum(v * v, axis=-1)
    den = 2.0 * np.linalg.norm(perp, axis=-1)
    with np.errstate(divide="ignore", invalid="ignore"):
        return np.where(den > 0, num / den, np.where(num > 0, np.inf, 0.0))


def _reach(curve: Curve, t: float) -> float:
    """Federer's reach, see :meth:`Curve.reach`."""
    kmax = curve.max_curvature(t)
    local = np.inf if kmax <= 0 else 1.0 / kmax
    s, pts, T = curve._reach_frame(min(curve.samples, _REACH_SAMPLES), t)
    m = len(s)
    ratio = np.empty((m, m))
    for a in range(0, m, _REACH_ROWS):  # rows in blocks: the (rows, m, n) differences
        b = min(m, a + _REACH_ROWS)
        v = curve.difference(pts[None, :, :], pts[a:b, None, :])  # v[i, j] = r_j - r_i
        along = np.einsum("ijk,ik->ij", v, T[a:b])
        num = np.einsum("ijk,ijk->ij", v, v)
        perp = np.sqrt(np.maximum(num - along**2, 0.0))
        with np.errstate(divide="ignore", invalid="ignore"):
            ratio[a:b] = np.where(perp > 0, num / (2.0 * perp), np.where(num > 0, np.inf, 0.0))
    idx = np.arange(m)
    sep = np.abs(idx[:, None] - idx[None, :])
    if curve.closed:
        sep = np.minimum(sep, m - sep)
    # Pairs a few samples apart tend to the radius of curvature, which kappa_max covers; the
    # grid ratio of a distant pair is itself an upper bound of the reach (Federer).
    far = sep > _REACH_MIN_SEPARATION
    ratio = np.where(far, ratio, np.inf)
    best = float(np.min(ratio))
    if not np.isfinite(best) or not curve.smooth:
        return float(max(0.0, min(local, best)))
    # Refine the smallest local minima of the grid ratio on the exact curve.
    # (Interior minima only: the pairs next to the excluded band slide towards the diagonal.)
    if curve.closed:
        pad, pad_far = np.pad(ratio, 1, mode="wrap"), np.pad(far, 1, mode="wrap")
    else:
        pad = np.pad(ratio, 1, mode="constant", constant_values=np.inf)
        pad_far = np.pad(far, 1, mode="constant", constant_values=False)
    is_min = np.isfinite(ratio)
    for di in (-1, 0, 1):
        for dj in (-1, 0, 1):
            if di or dj:
                nb = (slice(1 + di, 1 + di + m), slice(1 + dj, 1 + dj + m))
                is_min &= (ratio <= pad[nb]) & pad_far[nb]
    ii, jj = np.nonzero(is_min)
    order = np.argsort(ratio[ii, jj], kind="stable")[:_REACH_REFINE]
    from scipy.optimize import minimize

    ds = curve.grid_step(m)
    s0, s1 = curve.interval
    span = s1 - s0
    fatol = _DISTANCE_ATOL * max(1.0, curve.extent)

    def f(x: np.ndarray) -> float:
        # Pairs stay at least a sample apart (closer, the ratio is the curvature term's, and
        # 0/0 in floating point), and inside the interval of an open curve.
        gap = abs(x[0] - x[1])
        if curve.closed:
            gap = min(gap % span, span - gap % span)
        elif min(x) < s0 or max(x) > s1:
            return np.inf
        if gap < ds:
            return np.inf
        return float(_pair_ratio(curve, x[:1], x[1:], t)[0])

    for k in order:
        x0 = np.array([s[ii[k]], s[jj[k]]])
        sol = minimize(f, x0, method="Nelder-Mead",
                       options={"xatol": _REACH_XATOL * span, "fatol": fatol, "maxiter": 400,
                                "initial_simplex": np.array([x0, x0 + [ds, 0], x0 + [0, ds]])})
        if np.isfinite(sol.fun):
            best = min(best, float(sol.fun))
    reach = min(local, best)
    return 0.0 if reach <= _REACH_ZERO_RTOL * curve.extent else float(reach)
