"""Curves given by a user's vectorized callable ``r(s)`` or ``r(s, t)``."""

from __future__ import annotations

import inspect
import os
import sys
import warnings
from collections.abc import Callable
from fractions import Fraction
from math import factorial
from typing import Any

import numpy as np

from .._validation import as_bool, as_finite_scalar, check_interval, expected
from ._base import Curve

__all__ = ["Parametric", "CurveEvaluationError", "NotCompiledWarning"]


def _user_level() -> int:
    """``stacklevel`` for a warning of the calling function that points at the user's code:
    the first frame outside the vfnav package (the ``velocity`` call that compiled)."""
    root = os.path.dirname(os.path.dirname(os.path.abspath(__file__))) + os.sep
    frame, level = sys._getframe(1), 1
    while frame is not None and os.path.abspath(frame.f_code.co_filename).startswith(root):
        frame, level = frame.f_back, level + 1
    return level


class NotCompiledWarning(UserWarning):
    """A user's callable could not be compiled by numba: the curve's queries take the numpy
    path (slower, same results). Emitted once per curve, naming the callable and the cause."""


class CurveEvaluationError(ValueError):
    """A user's callable raised while the library evaluated it; the message names the
    callable and the parameter ``s`` where it failed, and the original error is chained.

    Attributes
    ----------
    where : str
        Where the callable failed, e.g. ``"s = 0.5"``.
    """

    def __init__(self, message: str, where: str = "") -> None:
        super().__init__(message)
        self.where = where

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

#: The callables' names, by derivative order, for messages.
_NAMES = {0: "r", 1: "dr", 2: "d2r", 3: "d3r"}

#: Number of parameters on which the callables are checked at construction.
_PROBE_POINTS = 7


#: Relative tolerance of the check of analytic derivatives against the finite differences of
#: ``r``, on the largest norm of the derivative over the dense samples. The differences are
#: accurate to 1e-13, 5e-12 and 1e-8 on smooth curves (see _STENCILS) and stay within 1e-4 up
#: to about 60 harmonics over the interval; a wrong derivative (a missing factor, a sign, a
#: zero) is off by order 1.
_DERIVATIVE_RTOL = 1e-3

#: Largest number of single-point calls made to find where a vectorized call failed.
_LOCATE_CALLS = 4096

#: Relative tolerance, by derivative order, of the compiled callables against the numpy path
#: (to each derivative's largest norm on the check's samples), checked once after compiling.
#: The two differ by the rounding of numba's and numpy's transcendental functions (an ulp of
#: ``r``), which a difference of order k amplifies by ``sum|w_j| / (h / span)^k``: about
#: 1e3, 1e5 and 1e10 for k = 1, 2, 3 (so 1e-13, 1e-11 and 1e-6 of the derivative's scale on
#: a curve whose derivatives grow like its harmonics). A callable that computes something else
#: once compiled (an integer overflow, a global that numba froze) is off by far more.
_COMPILED_RTOL = {0: 1e-9, 1: 1e-9, 2: 1e-8, 3: 1e-4}

#: Parameters on which the compiled callables are checked against the numpy path.
_COMPILED_CHECKS = 33


def _fd_grid(s: np.ndarray, offsets: np.ndarray, h: float) -> np.ndarray:
    """Parameters of a stencil with ``offsets`` and step ``h`` around each ``s``, shape
    (stencil, m). Plain numpy: the compiled path of a curve compiles this function."""
    return s.reshape((1, -1)) + offsets.reshape((-1, 1)) * h


def _fd_combine(block: np.ndarray, weights: np.ndarray, h: float, k: int) -> np.ndarray:
    """The central difference of order ``k`` from ``r`` on a stencil, ``block`` of shape
    (stencil, m, n), with ``weights`` and step ``h``. Term by term (not a BLAS product): each
    value then depends on its own stencil only, so a batch gives the same bits as its points
    one by one. Plain numpy: the compiled path of a curve compiles this function."""
    acc = np.zeros_like(block[0])
    for j in range(weights.shape[0]):
        acc += weights[j] * block[j]
    return acc / h**k


def _describe(fn: Callable[..., Any]) -> str:
    """A callable's name for messages, with where it is defined when known."""
    name = getattr(fn, "__qualname__", None) or type(fn).__name__
    code = getattr(fn, "__code__", None)
    if code is not None:
        return f"{name} ({code.co_filename}:{code.co_firstlineno})"
    return name


def _accepts_time(fn: Callable[..., Any]) -> bool:
    """Whether ``fn`` takes a time: a second positional parameter without a default (one with
    a default, ``lambda s, a=2.0: ...``, is the user's constant, not the time)."""
    try:
        params = [p for p in inspect.signature(fn).parameters.values()
                  if p.kind in (p.POSITIONAL_ONLY, p.POSITIONAL_OR_KEYWORD)
                  and p.default is p.empty]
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
        Analytic derivatives in ``s`` with the signature of ``r``. Missing ones are central
        finite differences of ``r``: 8th order on 8 points for ``dr``, 10th order on 11 points
        for ``d2r``, 6th order on 8 points for ``d3r``. Given ones are checked against those
        differences on the dense samples at construction (relative tolerance 1e-3).
    dr_dt : callable, optional
        Analytic partial derivative in time, signature ``dr_dt(s, t)``; a second-order central
        difference in time is used when it is missing.
    time_varying : bool, optional
        Whether ``r`` takes time. When not given, ``r`` is time-varying only if it has a second
        positional parameter without a default (``r(s, t)``); ``r(s, a=2.0)`` is static.
    samples : int
        Number of samples of the dense polyline used for global closest-point queries.

    Raises
    ------
    ValueError
        At construction, before any query: when ``r`` (or a given derivative) returns a wrong
        shape or a NaN/infinity on the dense samples (with the finite-difference points around
        them), when ``r'(s) = 0`` (a stationary point, e.g. the cusp of ``(s^2, s^3)`` at
        ``s = 0``, where the field is undefined) near a dense sample, naming ``s``, or when a
        given derivative disagrees with the finite differences of ``r``.
        :class:`CurveEvaluationError` (a ValueError) when a callable raises, at construction
        or in a later query, naming the callable and ``s``.

    Notes
    -----
    The checks run on the curve at ``t = 0``; a time-varying curve is trusted at other times.

    A static closed curve's field (:meth:`vfnav.VectorField.velocity`) compiles the callables
    with numba on its first call and runs the compiled kernels; when numba cannot compile them
    (``np.c_``, ``np.stack`` of a list, Python objects, side effects), a
    :class:`NotCompiledWarning` says so once and the numpy path serves the curve.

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
        if time_varying is not None:
            time_varying = as_bool(time_varying, "time_varying")
        tv = _accepts_time(r) if time_varying is None else time_varying
        self._fns = {0: r, 1: dr, 2: d2r, 3: d3r}
        self._dr_dt_fn = dr_dt
        # The compiled callables (made on the first compiled query), and whether tried.
        self._callback: Any = None
        self._compile_tried = False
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
        self._check_dense()

    def _check_dense(self) -> None:
        """Every value met on the dense samples is finite, ``r'`` vanishes nowhere, and given
        derivatives agree with the finite differences of ``r``."""
        grid = self.parameter_grid()
        vals = self.derivatives(grid, 0.0, order=3)    # what the queries will evaluate
        for k, v in enumerate(vals):
            bad = ~np.all(np.isfinite(v), axis=-1)
            if np.any(bad):
                what = "r" if k == 0 else f"the derivative of order {k} of r"
                raise expected("r", "return finite values on the interval (and, for the finite "
                               "differences, 0.01 of it past the ends of an open curve)",
                               f"NaN or infinite {what} at s = {grid[np.argmax(bad)]:.6g}")
        span = self.interval[1] - self.interval[0]
        pts = vals[0]
        extent = float(np.linalg.norm(pts.max(axis=0) - pts.min(axis=0)))
        given = [k for k in (1, 2, 3) if self._fns[k] is not None]
        if given:
            self._check_given(grid, vals, given, span, extent)
        speed = np.linalg.norm(vals[1], axis=-1)
        # A stationary point: |r'| at rounding level of the curve's scale at a sample, or r'
        # reversing between neighbouring samples (r' through 0 between them, a cusp).
        unit = vals[1] / np.where(speed > 0, speed, 1.0)[:, None]
        turn = np.sum(unit[:-1] * unit[1:], axis=-1)
        if self.closed:
            turn = np.append(turn, float(unit[-1] @ unit[0]))
        flat = speed <= 1e-9 * extent / span
        rev = np.flatnonzero(turn < 0.0)
        if np.any(flat) or len(rev):
            if np.any(flat):
                i = int(np.argmax(flat))
            else:
                j = int(rev[0])
                i = j if speed[j] <= speed[(j + 1) % len(grid)] else (j + 1) % len(grid)
            raise expected("r", "have r'(s) != 0 on the interval (the field is undefined at a "
                           "stationary point)", f"|r'| = {speed[i]:.3g} at s = {grid[i]:.6g}")

    def _check_given(self, grid: np.ndarray, vals: tuple[np.ndarray, ...], given: list[int],
                     span: float, extent: float) -> None:
        """The given derivatives ``given`` (values ``vals`` on ``grid``) against the finite
        differences of ``r``."""
        inside = np.ones(len(grid), dtype=bool)
        if not self.closed:   # compare where the stencils stay on the interval
            reach = max(_FD_STEP[k] * float(np.max(np.abs(_STENCILS[k][0]))) for k in given)
            inside = (grid >= self.interval[0] + reach * span) & (
                grid <= self.interval[1] - reach * span)
        sub = grid[inside]
        fd = self._finite_differences(sub, 0.0, given)
        for k in given:
            name = _NAMES[k]
            ok = np.all(np.isfinite(fd[k]), axis=-1)
            if not np.all(ok):
                raise expected("r", "return finite values on the interval",
                               f"NaN or infinite values near s = {sub[np.argmin(ok)]:.6g}")
            err = np.linalg.norm(vals[k][inside] - fd[k], axis=-1)
            scale = float(np.max(np.linalg.norm(fd[k], axis=-1))) + extent / span**k
            i = int(np.argmax(err))
            if err[i] > _DERIVATIVE_RTOL * scale:
                raise expected(name, f"agree with the finite differences of r (relative "
                               f"tolerance {_DERIVATIVE_RTOL:g})",
                               f"a difference of {err[i]:.3g} (scale {scale:.3g}) at "
                               f"s = {sub[i]:.6g}")

    # ------------------------------------------------------------------ evaluation
    @staticmethod
    def _call(fn: Callable[..., Any], s: np.ndarray, t: float, tv: bool,
              name: str = "r") -> np.ndarray:
        """``fn(s[, t])`` as floats; an error raised inside ``fn`` becomes a
        :class:`CurveEvaluationError` naming ``name`` and the first ``s`` where it fails."""
        try:
            return np.asarray(fn(s, t) if tv else fn(s), dtype=np.float64)
        except Exception as exc:
            where = "s in the batch"
            for x in np.ravel(s)[:_LOCATE_CALLS]:
                try:
                    one = np.array([x])
                    np.asarray(fn(one, t) if tv else fn(one), dtype=np.float64)
                except Exception:
                    where = f"s = {x:.6g}"
                    break
            if tv:
                where += f", t = {t:g}"
            raise CurveEvaluationError(
                f"Expected `{name}` to evaluate at every s it is given, got "
                f"{type(exc).__name__}: {exc} at {where}", where) from exc

    @classmethod
    def _probe(cls, fn: Callable[..., Any], name: str, s: np.ndarray, tv: bool,
               dim: int | None) -> np.ndarray:
        """Call ``fn`` once on ``s`` at t = 0 and check its shape and values."""
        try:
            out = cls._call(fn, s, 0.0, tv, name)
        except CurveEvaluationError as exc:
            cause = exc.__cause__
            raise CurveEvaluationError(str(expected(
                name, "map s of shape (m,) to an array of shape (m, n)",
                f"an error for m = {s.shape[0]}: {type(cause).__name__}: {cause} at "
                f"{exc.where}")), exc.where) from cause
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
        return _fd_grid(s, _STENCILS[k][0], _FD_STEP[k] * (self.interval[1] - self.interval[0]))

    def __getstate__(self) -> dict[str, Any]:
        """The state to copy or pickle, without the compiled callables (a C callback, made
        again on the copy's first compiled query)."""
        state = self.__dict__.copy()
        state["_callback"] = None
        state["_compile_tried"] = False
        return state

    def _compiled_formula(self) -> tuple[int, np.ndarray] | None:
        """``(FORMULA_CALLABLE, prm)`` for the compiled kernels, compiling the callables with
        numba on the first call; None (and a :class:`NotCompiledWarning`, once) when they
        cannot be compiled or the compiled ones disagree with the numpy path.

        Only static curves are compiled (the compiled kernels serve static closed curves).
        ``prm`` holds the address of the callback this curve keeps alive.
        """
        from ._user_kernels import FORMULA_CALLABLE, compile_parametric, packed_derivatives

        if self.time_varying:
            return None
        if not self._compile_tried:
            self._compile_tried = True
            span = self.interval[1] - self.interval[0]
            callback, why = compile_parametric(
                self._fns, False, self.dim, {k: v[0] for k, v in _STENCILS.items()},
                {k: v[1] for k, v in _STENCILS.items()},
                {k: _FD_STEP[k] * span for k in _FD_STEP}, _fd_grid, _fd_combine)
            if callback is not None:
                prm = np.array([float(callback.address), float(self.dim)])
                why = self._compiled_disagrees(packed_derivatives, FORMULA_CALLABLE, prm)
                if not why:
                    self._callback = callback
            if self._callback is None:
                warnings.warn(f"Parametric curve r = {_describe(self._fns[0])}: {why} could not "
                              "be compiled by numba; its queries take the numpy path",
                              NotCompiledWarning, stacklevel=_user_level())
        if self._callback is None:
            return None
        return FORMULA_CALLABLE, np.array([float(self._callback.address), float(self.dim)])

    def _compiled_disagrees(self, packed: Any, code: int, prm: np.ndarray) -> str:
        """Why the compiled callables at ``prm`` are not those of the numpy path ("" when
        they agree to :data:`_COMPILED_RTOL` on :data:`_COMPILED_CHECKS` parameters)."""
        s0, s1 = self.interval
        s = np.linspace(s0, s1, _COMPILED_CHECKS, endpoint=not self.closed)
        want = self.derivatives(s, 0.0, 3)
        got = packed(code, s, prm, 3)
        for k in range(4):
            scale = float(np.max(np.linalg.norm(want[k], axis=-1)))
            err = float(np.max(np.linalg.norm(got[k] - want[k], axis=-1)))
            if not err <= _COMPILED_RTOL[k] * max(scale, 1e-300):
                return (f"`{_NAMES[k]}` compiled (it differs from the Python callable by "
                        f"{err:.3g} at scale {scale:.3g})")
        return ""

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
            return tuple(self._call(self._fns[k], s, t, tv, _NAMES[k]) for k in range(order + 1))
        r0, fd = self._finite_differences(s, t, missing, with_r=True)
        out: list[np.ndarray] = [r0]
        for k in range(1, order + 1):
            out.append(fd[k] if k in fd else self._call(self._fns[k], s, t, tv, _NAMES[k]))
        return tuple(out)

    def _finite_differences(self, s: np.ndarray, t: float, ks: list[int],
                            with_r: bool = False) -> Any:
        """Central differences of ``r`` of the orders ``ks`` at ``s`` (one call of ``r`` on all
        the stencils' points): ``{k: (m, n)}``, and ``r(s)`` first with ``with_r``."""
        grids = [self._fd_points(s, k) for k in ks]
        flat = np.concatenate([s] + [g.reshape(-1) for g in grids])
        vals = self._call(self._fns[0], flat, t, self.time_varying)
        m = s.shape[0]
        fd: dict[int, np.ndarray] = {}
        pos = m
        span = self.interval[1] - self.interval[0]
        for k, g in zip(ks, grids, strict=True):
            block = vals[pos:pos + g.size].reshape(g.shape + (-1,))
            pos += g.size
            fd[k] = _fd_combine(block, _STENCILS[k][1], _FD_STEP[k] * span, k)
        return (vals[:m], fd) if with_r else fd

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
