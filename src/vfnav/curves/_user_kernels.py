"""Compiled evaluation of splines and of a user's callables, for the compiled field kernels.

Two more formula codes for :func:`vfnav.curves._kernels.curve_derivatives` (the kernels of
formula curves, ``vfnav.field._fast``'s ``"tape"`` family, dispatch to them):

- ``FORMULA_SPLINE``: a :class:`~vfnav.curves.Spline`, its B-spline and the three derivative
  splines packed into the parameter array (:func:`pack_spline`), evaluated by the
  Cox-de Boor recursion (:func:`_spline_value`), the same piecewise polynomials scipy
  evaluates on the numpy path.
- ``FORMULA_CALLABLE``: a :class:`~vfnav.curves.Parametric` whose callables numba compiles
  (:func:`compile_parametric`). The parameter array holds the address of a C callback
  ``void(double s, double t, int64 order, double *out)`` made for that curve; the cached
  kernels call it through the address (:func:`_call_address`), so they are compiled once for
  every such curve, and only the callback (the user's function and the finite differences
  around it) is compiled per curve. numba cannot cache it (it closes over the user's
  function), so it is compiled in each process, on the curve's first compiled query.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from typing import Any

import numpy as np
from llvmlite import ir
from numba import carray, cfunc, types
from numba.core.errors import NumbaError
from numba.extending import intrinsic

from .._jit import njit

__all__ = ["FORMULA_SPLINE", "FORMULA_CALLABLE", "NotCompiledError", "pack_spline",
           "user_derivatives", "packed_derivatives", "compile_parametric"]

class NotCompiledError(RuntimeError):
    """A curve that the compiled kernels were to serve has no compiled formula after all (a
    user's callable numba could not compile): its field takes the numpy path."""


#: Codes after the library's (``FORMULA_TAPE`` is 8): a spline, a compiled user callable.
FORMULA_SPLINE, FORMULA_CALLABLE = 9, 10

#: Floats per spline in the packed header: degree, number of knots, number of coefficients.
_SPLINE_HEADER = 3


def pack_spline(splines: list[Any]) -> np.ndarray:
    """The float64 parameter array of ``FORMULA_SPLINE``: ``[dim, (k, n_t, n_c) x 4]``, then
    each spline's knots and its ``n_c x dim`` coefficients (row-major).

    Parameters
    ----------
    splines : list of scipy.interpolate.BSpline
        The spline and its first three derivatives (:attr:`Spline._spl`).

    Returns
    -------
    numpy.ndarray of float64
        The packed splines.
    """
    dim = splines[0].c.shape[1]
    head = [float(dim)]
    body = []
    for spl in splines:
        n_c = len(spl.t) - spl.k - 1
        head += [float(spl.k), float(len(spl.t)), float(n_c)]
        body += [np.asarray(spl.t, dtype=np.float64),
                 np.asarray(spl.c[:n_c], dtype=np.float64).reshape(-1)]
    return np.ascontiguousarray(np.concatenate([np.array(head)] + body))


@njit(cache=True, error_model="numpy")
def _spline_value(x, knots, coef, k, dim, basis, left, right, out, row):
    """The B-spline of degree ``k`` (``knots``, coefficients ``coef`` of shape ``(n_c, dim)``
    flattened) at ``x`` into ``out[row]``: the knot span by bisection, its ``k + 1`` non-zero
    basis functions by the Cox-de Boor recursion, their combination of the coefficients."""
    n_c = knots.shape[0] - k - 1
    # The span i with knots[i] <= x < knots[i + 1], k <= i < n_c (the last one at the end).
    lo = k
    hi = n_c
    if x >= knots[n_c]:
        lo = n_c - 1
    else:
        while hi - lo > 1:
            mid = (lo + hi) // 2
            if knots[mid] <= x:
                lo = mid
            else:
                hi = mid
    i = lo
    basis[0] = 1.0
    for j in range(1, k + 1):
        left[j] = x - knots[i + 1 - j]
        right[j] = knots[i + j] - x
        saved = 0.0
        for r in range(j):
            temp = basis[r] / (right[r + 1] + left[j - r])
            basis[r] = saved + right[r + 1] * temp
            saved = left[j - r] * temp
        basis[j] = saved
    for a in range(dim):
        acc = 0.0
        for r in range(k + 1):
            acc += coef[(i - k + r) * dim + a] * basis[r]
        out[row, a] = acc


@njit(cache=True, error_model="numpy")
def _spline_derivatives(s, prm, order, out):
    """Rows ``0 .. order`` of ``out``: the packed splines of :func:`pack_spline` at ``s``."""
    dim = int(prm[0])
    o = 1 + 4 * _SPLINE_HEADER
    work = np.empty(3 * 8)   # basis, left, right: degree <= 7
    for d in range(4):
        h = 1 + d * _SPLINE_HEADER
        k = int(prm[h])
        n_t = int(prm[h + 1])
        n_c = int(prm[h + 2])
        if d <= order:
            _spline_value(s, prm[o:o + n_t], prm[o + n_t:o + n_t + n_c * dim], k, dim,
                          work[:8], work[8:16], work[16:], out, d)
        o += n_t + n_c * dim


@intrinsic
def _call_address(typingctx: Any, address: Any, s: Any, t: Any, order: Any, out: Any) -> Any:
    """Call the C callback at ``address`` as ``void(double, double, int64, double *)`` with
    ``s``, ``t``, ``order`` and the data of the C-contiguous array ``out``."""
    sig = types.void(types.int64, types.float64, types.float64, types.int64, out)

    def codegen(context: Any, builder: Any, signature: Any, args: Any) -> Any:
        addr, s_v, t_v, order_v, out_v = args
        array = context.make_array(signature.args[4])(context, builder, value=out_v)
        fnty = ir.FunctionType(ir.VoidType(), [ir.DoubleType(), ir.DoubleType(),
                                               ir.IntType(64), ir.DoubleType().as_pointer()])
        fn = builder.inttoptr(addr, fnty.as_pointer())
        builder.call(fn, [s_v, t_v, order_v, array.data])
        return context.get_dummy_value()

    return sig, codegen


@njit(cache=True, error_model="numpy")
def _callable_derivatives(s, prm, order, out):
    """Rows ``0 .. order`` of ``out`` from the callback whose address is ``prm[0]`` (an
    integer below 2^53, exact in a float64) for a curve of dimension ``prm[1]``."""
    dim = int(prm[1])
    tmp = np.empty((order + 1) * dim)
    _call_address(np.int64(prm[0]), s, 0.0, order, tmp)
    for k in range(order + 1):
        for a in range(dim):
            out[k, a] = tmp[k * dim + a]


@njit(cache=True, error_model="numpy")
def user_derivatives(code, s, prm, order, out):
    """:func:`vfnav.curves._kernels.curve_derivatives` of ``FORMULA_SPLINE`` and
    ``FORMULA_CALLABLE`` (NaN for any other code)."""
    if code == FORMULA_SPLINE:
        _spline_derivatives(s, prm, order, out)
    elif code == FORMULA_CALLABLE:
        _callable_derivatives(s, prm, order, out)
    else:
        out[:order + 1] = math.nan


@njit(cache=True, error_model="numpy")
def packed_derivatives(code, s, prm, order):
    """:func:`user_derivatives` at each of the parameters ``s``: shape ``(order + 1, m, dim)``
    (the compiled evaluation, for the checks of a compiled callable and for tests)."""
    dim = int(prm[0]) if code == FORMULA_SPLINE else int(prm[1])
    out = np.empty((order + 1, s.shape[0], dim))
    buf = np.empty((order + 1, dim))
    for i in range(s.shape[0]):
        user_derivatives(code, s[i], prm, order, buf)
        for k in range(order + 1):
            for a in range(dim):
                out[k, i, a] = buf[k, a]
    return out


# ------------------------------------------------------------------ a user's callables

#: The callback's signature: ``void(s, t, order, out)``, ``out`` of ``(order + 1) * dim``.
_CALLBACK = types.void(types.float64, types.float64, types.int64, types.CPointer(types.float64))


@njit(cache=True)
def _no_function(s, t):
    """Placeholder for a derivative the user did not give (never called)."""
    return np.empty((0, 0))


#: What numba raises for code it cannot compile (typing and lowering errors, unsupported
#: features); anything else is a bug and propagates.
_COMPILE_ERRORS = (NumbaError, NotImplementedError, TypeError, ValueError, AttributeError,
                   KeyError, IndexError)


def _reason(exc: BaseException) -> str:
    """numba's error in one line: its first line that says what failed (not which pass)."""
    lines = [ln.strip() for ln in str(exc).splitlines()]
    useful = [ln for ln in lines if ln and not ln.startswith(("Failed in ", "During:", ">>>"))]
    text = useful[0] if useful else ""
    return f"{type(exc).__name__}: {text[:200]}"


def _compile_one(fn: Callable[..., Any], tv: bool) -> Any:
    """``fn`` compiled by numba as ``g(s, t)`` (``t`` dropped for a static ``fn``), and
    compiled now on a float64 array (a typing error raises here, not in a query)."""
    jit_fn = njit(error_model="numpy")(fn)
    if tv:
        def call(s: np.ndarray, t: float) -> np.ndarray:
            return jit_fn(s, t)
    else:
        def call(s: np.ndarray, t: float) -> np.ndarray:
            return jit_fn(s)
    g = njit(error_model="numpy")(call)
    g.compile((types.float64[::1], types.float64))
    return g


#: The numpy path's finite-difference functions compiled, once per process (and cached by
#: numba on disk): every curve's callback calls the same dispatchers.
_JITTED: dict[Callable[..., Any], Any] = {}


def _jitted(fn: Callable[..., Any]) -> Any:
    """``fn`` (a module-level function of plain numpy) compiled, made on first use."""
    if fn not in _JITTED:
        _JITTED[fn] = njit(cache=True, error_model="numpy")(fn)
    return _JITTED[fn]


def compile_parametric(fns: dict[int, Callable[..., Any] | None], tv: bool, dim: int,
                       offsets: dict[int, np.ndarray], weights: dict[int, np.ndarray],
                       steps: dict[int, float], fd_grid: Callable[..., Any],
                       fd_combine: Callable[..., Any]) -> tuple[Any, str]:
    """The C callback of a :class:`~vfnav.curves.Parametric`'s callables, or why not.

    The callback evaluates ``r`` and its derivatives up to ``order`` at one ``s`` as
    :meth:`Parametric.derivatives` does: the analytic ones given, the others the central
    differences of ``r`` on the stencils ``offsets``/``weights`` with the steps ``steps``, by
    the very functions ``fd_grid`` and ``fd_combine`` of the numpy path (compiled here), with
    one call of ``r`` on all the stencils' points.

    Parameters
    ----------
    fns : dict
        ``{0: r, 1: dr, 2: d2r, 3: d3r}``, the missing derivatives None.
    tv : bool
        Whether the callables take the time.
    dim : int
        Dimension of the curve's points.
    offsets, weights, steps : dict
        By derivative order 1 to 3: the stencil's offsets and weights and its step.
    fd_grid, fd_combine : callable
        The numpy path's stencil points and combination (plain numpy, compiled here).

    Returns
    -------
    tuple
        ``(callback, "")`` with the numba ``cfunc`` (keep it alive while its ``address`` is
        used), or ``(None, reason)`` naming what could not be compiled.
    """
    compiled = {}
    for k, fn in fns.items():
        if fn is None:
            compiled[k] = _no_function
            continue
        name = ("r", "dr", "d2r", "d3r")[k]
        try:
            compiled[k] = _compile_one(fn, tv)
        except _COMPILE_ERRORS as exc:
            return None, f"`{name}` ({_reason(exc)})"
    r, d1, d2, d3 = compiled[0], compiled[1], compiled[2], compiled[3]
    given = tuple(fns[k] is not None for k in (1, 2, 3))
    offs = (offsets[1], offsets[2], offsets[3])
    wts = (weights[1], weights[2], weights[3])
    hs = (steps[1], steps[2], steps[3])
    grid = _jitted(fd_grid)
    combine = _jitted(fd_combine)
    g1, g2, g3 = given

    def _analytic(k: int, one: np.ndarray, t: float) -> np.ndarray:
        if k == 1:
            return d1(one, t)
        if k == 2:
            return d2(one, t)
        return d3(one, t)

    analytic = njit(error_model="numpy")(_analytic)

    def callback(s: float, t: float, order: int, out_ptr: Any) -> None:
        out = carray(out_ptr, ((order + 1) * dim,))
        one = np.empty(1)
        one[0] = s
        flags = (g1, g2, g3)
        n_pts = 1
        for k in range(1, order + 1):
            if not flags[k - 1]:
                n_pts += offs[k - 1].shape[0]
        flat = np.empty(n_pts)
        flat[0] = s
        pos = 1
        for k in range(1, order + 1):
            if not flags[k - 1]:
                pts = grid(one, offs[k - 1], hs[k - 1]).ravel()
                flat[pos:pos + pts.shape[0]] = pts
                pos += pts.shape[0]
        vals = r(flat, t)
        if vals.ndim != 2 or vals.shape[0] != n_pts or vals.shape[1] != dim:
            out[:] = math.nan   # a wrong shape: NaN, which the kernels report as such
            return
        for a in range(dim):
            out[a] = vals[0, a]
        pos = 1
        for k in range(1, order + 1):
            if flags[k - 1]:
                row = analytic(k, one, t)
            else:
                m = offs[k - 1].shape[0]
                block = np.ascontiguousarray(vals[pos:pos + m]).reshape((m, 1, dim))
                row = combine(block, wts[k - 1], hs[k - 1], k)
                pos += m
            if row.shape[0] < 1 or row.shape[1] != dim:
                out[:] = math.nan
                return
            for a in range(dim):
                out[k * dim + a] = row[0, a]

    try:
        return cfunc(_CALLBACK, error_model="numpy")(callback), ""
    except _COMPILE_ERRORS as exc:
        return None, f"`r` with its finite differences ({_reason(exc)})"
