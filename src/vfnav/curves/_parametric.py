"""Curves given by a user's vectorized callable ``r(s)`` or ``r(s, t)``."""

from __future__ import annotations

import inspect
from collections.abc import Callable
from fractions import Fraction
from math import factorial
from typing import Any

import numpy as np

from .._validation import as_finite_scalar, check_interval, expected
from ._base import Curve

__all__ = ["Parametric"]

def _central_weights(order: int, offsets: tuple[int, ...]) -> np.ndarray:
    """Exact weights of the finite difference of ``order`` on integer ``offsets``.

    Solves the moment conditions ``sum_j w_j o_j^k = k! [k == order]`` in rational arithmetic
    (so the weights carry no solver round-off) and returns them as floats.
    """
    n = len(offsets)
    rows = [[Fraction(o) ** k for o in offsets] + [Fraction(factorial(order) if k == order else 0)]
            for k in range(n)]
    for col in range(n):  # Gauss-Jordan elimination, exact
        piv = next(r for r in range(col, n) if rows[r][col] != 0)
        rows[col], rows[piv] = rows[piv], rows[col]
        rows[col] = [v / rows[col][col] for v in rows[col]]
        for r in range(n):
            if r != col and rows[r][col] != 0:
                f = rows[r][col]
                rows[r] = [a - f * b for a, b in zip(rows[r], rows[col], strict=True)]
    return np.array([float(rows[k][n]) for k in range(n)])


def _stencil(order: int, half: int) -> tuple[np.ndarray, np.ndarray]:
    """Central stencil of ``order`` on offsets ``-half..half`` (0 left out for odd orders)."""
    offs = tuple(o for o in range(-half, half + 1) if o != 0 or order % 2 == 0)
    w = _central_weights(order, offs)
    keep = w != 0.0
    return np.array(offs, dtype=np.float64)[keep], w[keep]


# Central finite differences for the derivatives a user does not give, and their steps relative
# to the parameter interval. Each stencil and step was chosen by measuring the error against the
# analytic derivatives of random Fourier curves with up to 16 harmonics over the interval (the
# finest a 2048-sample curve resolves well) and taking the step that minimizes the worst case,
# which balances truncation (h^p) against round-off (eps / h^k):
#   dr/ds:    8th order on +-4 points, h = 6e-4 span: relative error ~1e-13
#   d2r/ds2: 10th order on +-5 points, h = 2e-3 span: ~5e-12
#   d3r/ds3:  6th order on +-4 points, h = 1e-3 span: ~1e-8
# (the fourth-order stencils used before gave 3e-10, 1e-7 and 1e-4 on the same curves).
_FD_STEP = {1: 6e-4, 2: 2e-3, 3: 1e-3}
_STENCILS = {1: _stencil(1, 4), 2: _stencil(2, 5), 3: _stencil(3, 4)}

#: Relative tolerance (to the curve's extent) for ``r(s0) = r(s1)`` on a curve declared closed.
_CLOSURE_RTOL = 1e-6

#: Number of parameters on which the callables are checked at construction.
_PROBE_POINTS = 7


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
        probe_s = np.linspace(interval[0], interval[1], _PROBE_POINTS)
        out = self._probe(r, "r", probe_s, tv, None)
        if out.shape[1] < 2:
            raise expected("r", "return points of dimension n >= 2", f"shape {out.shape}")
        super().__init__(out.shape[1], interval, closed, tv, samples)
        for name, k in (("dr", 1), ("d2r", 2), ("d3r", 3)):
            if self._fns[k] is not None:
                self._probe(self._fns[k], name, probe_s, tv, out.shape[1])
        if dr_dt is not None and tv:
            self._probe(dr_dt, "dr_dt", probe_s, True, out.shape[1])
        self._check_closure()

    # ------------------------------------------------------------------ evaluation
    @staticmethod
    def _call(fn: Callable[..., Any], s: np.ndarray, t: float, tv: bool) -> np.ndarray:
        val = fn(s, t) if tv else fn(s)
        return np.asarray(val, dtype=np.float64)

    @classmethod
    def _probe(cls, fn: Callable[..., Any], name: str, s: np.ndarray, tv: bool,
               dim: int | None) -> np.ndarray:
        """Call ``fn`` once on ``s`` at t = 0 and check its shape and values."""
        try:
            out = cls._call(fn, s, 0.0, tv)
        except (TypeError, ValueError) as exc:
            raise expected(name, "map s of shape (m,) to an array of shape (m, n)",
                           f"an error for m = {s.shape[0]}: {exc}") from exc
        want = f"(m, {dim})" if dim is not None else "(m, n)"
        if out.ndim != 2 or out.shape[0] != s.shape[0] or (dim is not None and out.shape[1] != dim):
            raise expected(name, f"map s of shape (m,) to an array of shape {want}",
                           f"shape {out.shape} for m = {s.shape[0]}")
        if not np.all(np.isfinite(out)):
            raise expected(name, "return finite values on the interval", "NaN or infinite values")
        return out

    def _check_closure(self) -> None:
        _, pts = self.sample(max(64, min(self.samples, 512)))
        extent = float(np.linalg.norm(pts.max(axis=0) - pts.min(axis=0)))
        if extent == 0.0:
            raise expected("r", "describe a curve of non-zero length", "a single point")
        if self.closed:
            ends = self._call(self._fns[0], np.array(self.interval), 0.0, self.time_varying)
            gap = float(np.linalg.norm(ends[0] - ends[1]))
            if gap > _CLOSURE_RTOL * extent:
                raise expected("r", "satisfy r(s0) = r(s1) for a closed curve",
                               f"|r(s1) - r(s0)| = {gap:.3g}")

    def _fd_points(self, s: np.ndarray, k: int) -> np.ndarray:
        """Parameters of the stencil of derivative ``k`` around each ``s``, shape (stencil, m)."""
        h = _FD_STEP[k] * (self.interval[1] - self.interval[0])
        return s[None, :] + _STENCILS[k][0][:, None] * h

    def derivatives(self, s: np.ndarray, t: float = 0.0, order: int = 2) -> tuple[np.ndarray, ...]:
        """Evaluate ``r`` and its derivatives in ``s``, analytic where given.

        Derivatives without a callable come from the central differences of ``_STENCILS``
        (one call of ``r`` on all their points). On an open curve the stencils reach up to
        ``0.01`` of the interval past its ends, so ``r`` must be defined there (formula curves
        are); give analytic derivatives otherwise.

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
        tv = self.time_varying
        missing = [k for k in range(1, order + 1) if self._fns[k] is None]
        if not missing:  # all analytic: one call each
            return tuple(self._call(self._fns[k], s, t, tv) for k in range(order + 1))
        grids = [self._fd_points(s, k) for k in missing]
        flat = np.concatenate([s] + [g.reshape(-1) for g in grids])
        vals = self._call(self._fns[0], flat, t, tv)
        m = s.shape[0]
        out: list[np.ndarray] = [vals[:m]]
        fd: dict[int, np.ndarray] = {}
        pos = m
        span = self.interval[1] - self.interval[0]
        for k, g in zip(missing, grids, strict=True):
            block = vals[pos:pos + g.size].reshape(g.shape + (-1,))
            pos += g.size
            h = _FD_STEP[k] * span
            # Term by term (not a BLAS product): each value then depends on its own stencil
            # only, so a batch gives the same bits as its points one by one.
            acc = np.zeros_like(block[0])
            for w_j, v_j in zip(_STENCILS[k][1], block, strict=True):
                acc += w_j * v_j
            fd[k] = acc / h**k
        for k in range(1, order + 1):
            out.append(fd[k] if k in fd else self._call(self._fns[k], s, t, tv))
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
