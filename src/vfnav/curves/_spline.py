"""Smooth splines through waypoints, closed (periodic) or open."""

from __future__ import annotations

from typing import Any

import numpy as np
from scipy.interpolate import BSpline, CubicHermiteSpline, PPoly, make_interp_spline

from .._validation import as_points, expected
from ._base import Curve
from ._polyline import _clean_points

__all__ = ["Spline"]

_PARAMETRIZATIONS = {"chord": 1.0, "centripetal": 0.5, "uniform": 0.0}


def _sites(waypoints: Any, closed: bool, parametrization: str, samples: int
           ) -> tuple[np.ndarray, np.ndarray]:
    """Checked waypoints (the first again at the end when closed) and their parameters,
    scaled so that the interval has the polygon's length."""
    pts = as_points(waypoints, None, "waypoints")
    if pts.ndim != 2 or pts.shape[1] < 2:
        raise expected("waypoints", "have shape (N, n) with n >= 2", pts.shape)
    if parametrization not in _PARAMETRIZATIONS:
        raise TypeError(f"Unknown parametrization {parametrization!r}; expected one of "
                        f"{sorted(_PARAMETRIZATIONS)}")
    pts = _clean_points(pts, bool(closed), "waypoints")
    if int(samples) != samples or samples < 8:
        raise expected("samples", "be an integer >= 8", samples)
    if closed:
        pts = np.vstack([pts, pts[:1]])
    elif len(pts) == 2:
        # Two waypoints leave the end conditions one degree of freedom: the midpoint fixes
        # it, and the spline is the straight segment at uniform speed.
        pts = np.vstack([pts[0], 0.5 * (pts[0] + pts[1]), pts[1]])
    steps = np.linalg.norm(np.diff(pts, axis=0), axis=-1)
    alpha = _PARAMETRIZATIONS[parametrization]
    sites = np.concatenate([[0.0], np.cumsum(steps**alpha)])
    sites *= steps.sum() / sites[-1]
    return pts, sites


class Spline(Curve):
    """A quintic spline (C4, so the field and its first two derivatives are smooth).

    A quadcopter controller differentiates the field twice (the body-rate reference (4.15)
    needs the derivative of the acceleration reference), so racing paths need a curve at
    least C3; the thesis' concatenation of polynomials was only C1. Build with :meth:`through`.

    Parameters
    ----------
    spline : scipy.interpolate.BSpline or scipy.interpolate.PPoly
        Vector-valued B-spline, or piecewise polynomial (values along axis 0), in ``s``.
    closed : bool
        Whether the spline is periodic.
    samples : int
        Number of samples of the dense polyline used by global queries.
    sites : numpy.ndarray, shape (N,), optional
        Parameters of the interpolated waypoints (set by :meth:`through`).
    """

    def __init__(self, spline: BSpline | PPoly, closed: bool, samples: int = 2048,
                 sites: np.ndarray | None = None) -> None:
        self._spl = [spline] + [spline.derivative(k) for k in (1, 2, 3)]
        self._sites = None if sites is None else np.array(sites, dtype=np.float64)
        self._packed: np.ndarray | None = None   # compiled_formula's, made on first use
        if isinstance(spline, PPoly):
            self._degree = spline.c.shape[0] - 1
            self._joins = np.asarray(spline.x[1:-1], dtype=np.float64)
            dim, interval = spline.c.shape[2], (float(spline.x[0]), float(spline.x[-1]))
        else:
            t, k = spline.t, spline.k
            self._degree = int(k)
            self._joins = np.asarray(t[k:-k], dtype=np.float64)
            dim, interval = spline.c.shape[1], (float(t[k]), float(t[-k - 1]))
        super().__init__(dim, interval, closed, False, samples)

    @classmethod
    def through(
        cls,
        waypoints: Any,
        closed: bool,
        *,
        degree: int = 5,
        parametrization: str = "centripetal",
        samples: int = 2048,
    ) -> Spline:
        """Interpolating spline through waypoints.

        Parameters
        ----------
        waypoints : array_like, shape (N, n)
            Points the curve passes through, in order; ``N >= 3`` when closed, ``N >= 2`` open.
        closed : bool
            Periodic spline through the points and back to the first one, or an open spline
            with zero third and fourth derivatives at its ends.
        degree : int
            Spline degree, 5 (C4) by default; 4 (C3) is the smallest accepted.
        parametrization : {"centripetal", "chord", "uniform"}
            Knot spacing from the distance between waypoints to the power 0.5, 1 or 0.
        samples : int
            Number of samples of the dense polyline used by global queries.

        Returns
        -------
        Spline
            The curve, with parameter scaled so that its interval has the polygon's length.
        """
        if degree not in (4, 5):
            raise expected("degree", "be 4 or 5", degree)
        pts, sites = _sites(waypoints, closed, parametrization, samples)
        if closed:
            spl = make_interp_spline(sites, pts, k=degree, bc_type="periodic")
        else:
            # Zero third and fourth derivatives at both ends (the two conditions a quintic
            # needs at each end). A quartic would need three in all; with its knots at the
            # midpoints of the sites (one knot fewer) it takes the same four, symmetrically.
            zero = np.zeros(pts.shape[1])
            bc = ([(3, zero), (4, zero)], [(3, zero), (4, zero)])
            knots = None
            if degree == 4:
                knots = np.concatenate([np.full(5, sites[0]), 0.5 * (sites[1:] + sites[:-1]),
                                        np.full(5, sites[-1])])
            spl = make_interp_spline(sites, pts, k=degree, t=knots, bc_type=bc)
        return cls(spl, bool(closed), samples, sites[:-1] if closed else sites)

    @classmethod
    def c1_through(
        cls,
        waypoints: Any,
        closed: bool,
        *,
        parametrization: str = "centripetal",
        samples: int = 2048,
    ) -> Spline:
        """A concatenation of cubic polynomials through waypoints, only C1 where they join.

        Each piece is the cubic Hermite segment between two waypoints with the Catmull-Rom
        tangents ``(p_{i+1} - p_{i-1}) / (s_{i+1} - s_{i-1})``: position and tangent are
        continuous at the waypoints, the second derivative jumps. This is the continuity of
        the thesis' racing path (Section 5.2.5), not enough for the quadcopter controller
        (Section 4.1 asks for C3): its body-rate reference jumps at every waypoint.

        Parameters
        ----------
        waypoints : array_like, shape (N, n)
            Points the curve passes through, in order; ``N >= 3`` when closed, ``N >= 2`` open.
        closed : bool
            Back to the first waypoint, with the tangent continuous there too; open curves
            take one-sided differences at their ends.
        parametrization : {"centripetal", "chord", "uniform"}
            Knot spacing, as :meth:`through`.
        samples : int
            Number of samples of the dense polyline used by global queries.

        Returns
        -------
        Spline
            Piecewise cubic (``degree`` 3), its ``breakpoints`` at the waypoints.
        """
        pts, sites = _sites(waypoints, closed, parametrization, samples)
        if closed:   # neighbours across the seam: p_{-1} = p_{N-1}, p_{N+1} = p_1
            L = sites[-1]
            prev_p = np.vstack([pts[-2:-1], pts[:-1]])
            next_p = np.vstack([pts[1:], pts[1:2]])
            prev_s = np.concatenate([[sites[-2] - L], sites[:-1]])
            next_s = np.concatenate([sites[1:], [sites[1] + L]])
        else:
            prev_p = np.vstack([pts[:1], pts[:-1]])
            next_p = np.vstack([pts[1:], pts[-1:]])
            prev_s = np.concatenate([sites[:1], sites[:-1]])
            next_s = np.concatenate([sites[1:], sites[-1:]])
        m = (next_p - prev_p) / (next_s - prev_s)[:, None]
        return cls(CubicHermiteSpline(sites, pts, m, axis=0), bool(closed), samples,
                   sites[:-1] if closed else sites)

    @property
    def sites(self) -> np.ndarray | None:
        """Parameters at which the spline passes through its waypoints, shape (N,).

        ``point(sites)`` are the waypoints given to :meth:`through` (without repeats; for a
        closed spline the first one again at the interval's end). None for a spline built
        from a B-spline directly.
        """
        return None if self._sites is None else self._sites.copy()

    @property
    def degree(self) -> int:
        """Degree of the spline (it is C^(degree - 1) at its knots)."""
        return self._degree

    @property
    def breakpoints(self) -> np.ndarray:
        """Distinct knots of the spline inside its interval, where the polynomial pieces join.

        The derivative of order ``degree`` may jump there; lower ones are continuous.
        """
        s0, s1 = self.interval
        u = np.unique(self._joins)
        return u[(u > s0) & (u < s1)]

    def _compiled_formula(self) -> tuple[int, np.ndarray] | None:
        """``(FORMULA_SPLINE, prm)`` for the compiled kernels: the spline and its derivative
        splines packed (:func:`vfnav.curves._user_kernels.pack_spline`); None for the
        piecewise polynomial of :meth:`c1_through` (the numpy path serves it)."""
        from ._user_kernels import FORMULA_SPLINE, pack_spline

        if isinstance(self._spl[0], PPoly):
            return None
        if self._packed is None:
            self._packed = pack_spline(self._spl)
        return FORMULA_SPLINE, self._packed

    def derivatives(self, s: np.ndarray, t: float = 0.0, order: int = 2) -> tuple[np.ndarray, ...]:
        """Evaluate the spline and its derivatives.

        Parameters
        ----------
        s : numpy.ndarray, shape (m,)
            Parameters.
        t : float
            Time, s (unused: splines are static).
        order : int
            Highest derivative wanted (0 to 3).

        Returns
        -------
        tuple of numpy.ndarray, each shape (m, n)
            ``(r, dr/ds, ...)``.
        """
        if order not in (0, 1, 2, 3):
            raise expected("order", "be 0, 1, 2 or 3", order)
        s = np.asarray(s, dtype=np.float64)
        return tuple(self._spl[k](s) for k in range(order + 1))
