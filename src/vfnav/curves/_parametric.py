"""Curves given by a user's vectorized callable ``r(s)`` or ``r(s, t)``."""

from __future__ import annotations

import inspect
from collections.abc import Callable
from typing import Any

import numpy as np

from .._validation import as_finite_scalar, check_interval, expected
from ._base import Curve

__all__ = ["Parametric"]

# Central finite-difference stencils (fourth order) and their steps relative to the
# parameter interval: each step balances truncation (h^4) against round-off (eps / h^k).
_FD_STEP = {1: 2e-4, 2: 1e-3, 3: 4e-3}
_STENCIL_1 = (np.array([-2, -1, 1, 2]), np.array([1, -8, 8, -1]) / 12.0)
_STENCIL_2 = (np.array([-2, -1, 0, 1, 2]), np.array([-1, 16, -30, 16, -1]) / 12.0)
_STENCIL_3 = (np.array([-3, -2, -1, 1, 2, 3]), np.array([1, -8, 13, -13, 8, -1]) / 8.0)
_STENCILS = {1: _STENCIL_1, 2: _STENCIL_2, 3: _STENCIL_3}

#: Relative tolerance for ``r(s0) = r(s1)`` on a curve declared closed.
_CLOSURE_RTOL = 1e-6


def _accepts_time(fn: Callable[..., Any]) -> bool:
    try:
        params = [p for p in inspect.signature(fn).parameters.values()
                  if p.kind in (p.POSITIONAL_ONLY, p.POSITIONAL_OR_KEYWORD)]
    except (TypeError, ValueError):
        return False
    return len(params) >= 2


class Parametric(Curve):
    """A curve ``r(s)`` or ``r(s, t)`` from a vectorized callable, in any dimension ``n >= 2``.

    Parameters
    ----------
    r : callable
        ``r(s)`` (static) or ``r(s, t)`` (time-varying): maps ``s`` of shape ``(m,)`` (and a
        float time in s) to points of shape ``(m, n)``.
    interval : tuple of float
        Parameter interval ``(s0, s1)``, ``s0 < s1``.
    closed : bool
        Whether the curve is closed; then ``r`` must be periodic with period ``s1 - s0``.
    dr, d2r, d3r : callable, optional
        Analytic derivatives in ``s`` with the signature of ``r``. Missing ones are computed
        with fourth-order central finite differences.
    dr_dt : callable, optional
        Analytic partial derivative in time, signature ``dr_dt(s, t)``; a central finite
        difference is used when it is missing.
    time_varying : bool, optional
        Whether ``r`` takes time; inferred from the number of positional parameters of ``r``
        when not given.
    samples : int
        Number of samples of the dense polyline used for global closest-point queries.

    Examples
    --------
    >>> import numpy as np
    >>> from vfnav import curves
    >>> c = curves.Parametric(lambda s: np.c_[np.cos(s), np.sin(s)], interval=(0, 2 * np.pi),
    ...                       closed=True)
    >>> float(c.closest([2.0, 0.0]).distance)
    1.0
    """

    def __init__(
        self,
        r: Callable[..., Any],
        interval: tuple[float, float],
        closed: bool,
        *,
        dr: Callable[..., Any] | None = None,
        d2r: Callable[..., Any] | None = None,
        d3r: Callable[..., Any] | None = None,
        dr_dt: Callable[..., Any] | None = None,
        time_varying: bool | None = None,
        samples: int = 2048,
    ) -> None:
        if not callable(r):
            raise expected("r", "be a callable r(s) or r(s, t)", type(r).__name__)
        for name, fn in (("dr", dr), ("d2r", d2r), ("d3r", d3r), ("dr_dt", dr_dt)):
            if fn is not None and not callable(fn):
                raise expected(name, "be callable or None", type(fn).__name__)
        interval = check_interval(interval)
        tv = _accepts_time(r) if time_varying is None else bool(time_varying)
        self._fns = {0: r, 1: dr, 2: d2r, 3: d3r}
        self._dr_dt_fn = dr_dt
        probe_s = np.linspace(interval[0], interval[1], 7)
        out = self._call(r, probe_s, 0.0, tv)
        if out.ndim != 2 or out.shape[0] != probe_s.shape[0]:
            raise expected("r", "map s of shape (m,) to points of shape (m, n)",
                           f"shape {out.shape} for m = {probe_s.shape[0]}")
        super().__init__(out.shape[1], interval, closed, tv, samples)
        if not np.all(np.isfinite(out)):
            raise expected("r", "return finite points on the interval", "NaN or infinite values")
        self._check_shape(out)

    # ------------------------------------------------------------------ evaluation
    @staticmethod
    def _call(fn: Callable[..., Any], s: np.ndarray, t: float, tv: bool) -> np.ndarray:
        val = fn(s, t) if tv else fn(s)
        return np.asarray(val, dtype=np.float64)

    def _check_shape(self, out: np.ndarray) -> None:
        s, pts = self.sample(max(64, min(self.samples, 512)))
        extent = float(np.linalg.norm(pts.max(axis=0) - pts.min(axis=0)))
        if extent == 0.0:
            raise expected("r", "describe a curve of non-zero length", "a single point")
        if self.closed:
            ends = self._call(self._fns[0], np.array(self.interval), 0.0, self.time_varying)
            gap = float(np.linalg.norm(ends[0] - ends[1]))
            if gap > _CLOSURE_RTOL * extent:
                raise expected("r", "satisfy r(s0) = r(s1) for a closed curve",
                               f"a gap of {gap:.3g}")

    def _fd(self, s: np.ndarray, t: float, k: int) -> np.ndarray:
        h = _FD_STEP[k] * (self.interval[1] - self.interval[0])
        offs, w = _STENCILS[k]
        # Open curves: the stencil may reach slightly past the ends, so r must be defined
        # there (formula curves are); give analytic derivatives otherwise.
        ss = (s[None, :] + offs[:, None] * h).reshape(-1)
        vals = self._call(self._fns[0], ss, t, self.time_varying).reshape(len(offs), len(s), -1)
        return np.tensordot(w, vals, axes=(0, 0)) / h**k

    def derivatives(self, s: np.ndarray, t: float = 0.0, order: int = 2) -> tuple[np.ndarray, ...]:
        """Evaluate ``r`` and its derivatives in ``s``, analytic where given.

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
            ``(r, dr/ds, ...)`` up to ``order``.
        """
        if order not in (0, 1, 2, 3):
            raise expected("order", "be 0, 1, 2 or 3", order)
        s = np.asarray(s, dtype=np.float64)
        out = [self._call(self._fns[0], s, t, self.time_varying)]
        for k in range(1, order + 1):
            fn = self._fns[k]
            out.append(self._call(fn, s, t, self.time_varying) if fn is not None
                       else self._fd(s, t, k))
        return tuple(out)

    def dr_dt(self, s: np.ndarray, t: float = 0.0) -> np.ndarray:
        """Partial time derivative ``dr/dt`` at fixed ``s``, analytic when given.

        Parameters
        ----------
        s : numpy.ndarray, shape (m,)
            Parameters.
        t : float
            Time, s.

        Returns
        -------
        numpy.ndarray, shape (m, n)
            Velocity of the curve's points, units per second.
        """
        if self._dr_dt_fn is not None and self.time_varying:
            t = as_finite_scalar(t, "t")
            return np.asarray(self._dr_dt_fn(np.asarray(s, dtype=np.float64), t), dtype=np.float64)
        return super().dr_dt(s, t)
