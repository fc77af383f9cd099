"""Compiled named-curve formulas and the exact closest point on them, for one query point.

The formulas are the very functions of :mod:`vfnav.curves._library` (``knot_basis``,
``knot_columns``, ...), written with numpy ufuncs so that they work on arrays and scalars
alike, compiled here with numba for one parameter ``s``, each into a C callback of its own
that the kernels call through its address (:func:`pack_named`), so that a process compiles
only the formulas it uses: :func:`curve_derivatives` evaluates ``r`` and its derivatives in
``s`` for the formula of a code (:attr:`CurveSpec.code`).

A user's formula curve (:class:`vfnav.curves.Expression`) has the code ``FORMULA_TAPE``: its
parameter array is its :class:`~vfnav.curves._expression.Tape` packed into float64
(:func:`pack_tape`), which the one compiled interpreter
:func:`~vfnav.curves._expression.eval_tape` runs; one generic kernel serves every formula and
nothing derived from the user's text is executed. The searches unpack the tape once per query
(:func:`tape_views`, views without copies) and give the interpreter one work array.

:func:`closest_global` and :func:`closest_near` are the algorithm of
:meth:`vfnav.curves.Curve.closest` and :meth:`vfnav.curves.Curve.closest_near` (Section 5.1
made exact: candidate branches of the dense polyline from the compiled bounding-volume search
of :mod:`vfnav.curves._segments`, then the safeguarded Newton iteration on the exact ``r(s)``
of ``_newton_minimize``/``_follow_branch``) for one point of a closed static curve, in the same
order of operations, so the two paths agree to rounding (numba's ``sin`` and ``cos`` are the C
library's, numpy's its own; they differ by an ulp at times).
"""

from __future__ import annotations

import math
import threading
from dataclasses import dataclass
from typing import Any

import numpy as np
from llvmlite import ir
from numba import carray, cfunc, types
from numba.extending import intrinsic

from .._jit import njit
from . import _segments
from ._base import (
    _CANDIDATE_RTOL,
    _DISTANCE_ATOL,
    _KERNEL_CANDIDATES,
    _MAX_EXPANSIONS,
    _NEWTON_MAX_ITER,
    _NEWTON_STEP_TOL,
    _NEWTON_ULPS,
    DEFAULT_UNIQUE_RTOL,
    _candidate_atol,
)
from ._expression import Expression, Tape, eval_tape
from ._library import (
    FORMULA_CIRCLE,
    FORMULA_EIGHT,
    FORMULA_ELLIPSE,
    FORMULA_ESPCOPTER,
    FORMULA_KNOT,
    FORMULA_LEMNISCATE,
    FORMULA_RIPPLE,
    FORMULA_SADDLE,
    FORMULA_TAPE,
    FORMULA_TREFOIL,
    circle_columns,
    cos_sin,
    cos_sin_2,
    eight_columns,
    ellipse_columns,
    esp_columns,
    knot_basis,
    knot_columns,
    lemniscate_basis,
    lemniscate_columns,
    ripple_basis,
    ripple_columns,
    saddle_columns,
    saddle_time_columns,
    trefoil_columns,
)
from ._named import NamedCurve
from ._parametric import Parametric
from ._spline import Spline
from ._user_kernels import FORMULA_CALLABLE, FORMULA_SPLINE, NotCompiledError, user_derivatives

__all__ = ["curve_derivatives", "closest_global", "closest_near", "wrap_closed", "MAX_CURVE_CODE",
           "pack_tape", "pack_named", "formula_address", "no_tape", "tape_views",
           "compiled_formula", "pack_named_tv", "time_derivatives", "tv_index", "covers_tv", "TV_T"]

#: Codes ``0 .. MAX_CURVE_CODE`` have a compiled formula (``FORMULA_TAPE`` any formula
#: curve's tape; after it, :mod:`vfnav.curves._user_kernels`' spline and user callable).
MAX_CURVE_CODE = FORMULA_CALLABLE

#: Floats before the packed tape's arrays: its number of slots and its dimension.
_TAPE_HEADER = 2

_cos_sin = njit(cache=True)(cos_sin)
_cos_sin_2 = njit(cache=True)(cos_sin_2)
_knot_basis = njit(cache=True)(knot_basis)
_ripple_basis = njit(cache=True)(ripple_basis)
_lemniscate_basis = njit(cache=True)(lemniscate_basis)
_circle_columns = njit(cache=True)(circle_columns)
_ellipse_columns = njit(cache=True)(ellipse_columns)
_knot_columns = njit(cache=True)(knot_columns)
_ripple_columns = njit(cache=True)(ripple_columns)
_eight_columns = njit(cache=True)(eight_columns)
_esp_columns = njit(cache=True)(esp_columns)
_trefoil_columns = njit(cache=True)(trefoil_columns)
_lemniscate_columns = njit(cache=True)(lemniscate_columns)
_saddle_columns = njit(cache=True)(saddle_columns)
_saddle_time_columns = njit(cache=True)(saddle_time_columns)


@njit(cache=True)
def _fill(columns, basis, order, t, prm, out):
    """Rows ``0 .. order`` of ``out`` from a formula's ``columns`` and its ``basis`` values."""
    for k in range(order + 1):
        col = columns(k, basis, t, prm)
        for i in range(len(col)):
            out[k, i] = col[i]


def pack_tape(tape: Tape) -> np.ndarray:
    """A tape as the float64 parameter array of the code ``FORMULA_TAPE``.

    Layout: ``[n_slots, dim]`` (exact small integers), then the int64 arrays ``ops``,
    ``need``, ``args`` (row-major) and ``outputs`` (row-major) stored bit for bit
    (``ndarray.view``, so :func:`tape_views` reads them back without a copy), then ``consts``.

    Parameters
    ----------
    tape : Tape
        The program of a formula curve.

    Returns
    -------
    numpy.ndarray of float64, shape (2 + 6 n_slots + 6 dim + n_consts,)
        The packed tape.
    """
    ints = np.concatenate([tape.ops, tape.need, tape.args.ravel(), tape.outputs.ravel()])
    head = np.array([tape.n_slots, tape.dim], dtype=np.float64)
    return np.concatenate([head, np.ascontiguousarray(ints, dtype=np.int64).view(np.float64),
                           np.asarray(tape.consts, dtype=np.float64)])


@njit(cache=True, inline="always")
def no_tape(code, prm):
    """The tape argument of a named curve's kernels: None (no interpreter compiled in), where
    a formula curve's pass :func:`tape_views`."""
    return None


@njit(cache=True)
def tape_views(code, prm):
    """The tape arrays of a ``FORMULA_TAPE`` parameter array, views into it, and a work array.

    Parameters
    ----------
    code : int
        Formula code; any other than ``FORMULA_TAPE`` gives empty arrays (the named formulas
        need none).
    prm : numpy.ndarray
        The parameter array (:func:`pack_tape` for a tape).

    Returns
    -------
    tuple
        ``(ops, args, need, consts, outputs, work)``, the arguments of :func:`eval_tape` and
        its scratch of ``n_slots`` floats.
    """
    n = 0
    dim = 0
    if code == FORMULA_TAPE:
        n = int(prm[0])
        dim = int(prm[1])
    o = _TAPE_HEADER if code == FORMULA_TAPE else 0
    n_int = 6 * n + 6 * dim
    ints = prm[o:o + n_int].view(np.int64)
    ops = ints[:n]
    need = ints[n:2 * n]
    args = ints[2 * n:6 * n].reshape((n, 4))
    outputs = ints[6 * n:n_int].reshape((6, dim))
    consts = prm[o + n_int:] if code == FORMULA_TAPE else prm[:0]
    return ops, args, need, consts, outputs, np.empty(n)


# Each named formula is its own C callback, compiled (and cached) only when a curve of that
# formula first takes a compiled path: compiled into every kernel, the eight formulas were
# about 5 s of each cold start. The kernels call it through its address, the first value
# of the packed parameters (:func:`pack_named`), so one compiled kernel serves every formula.
# The callbacks are eight module-level functions, not closures of one factory: numba keys a
# cached closure by the pickled values it closes over, and a compiled function pickles with a
# random id, so such a closure would compile again in every process.

#: The callbacks' signature: ``void(s, prm, n_prm, order, out, dim)``, ``prm`` the packed
#: parameters (address first), ``out`` the C-contiguous rows ``0 .. order`` of ``dim`` values.
_NAMED_SIG = types.void(types.float64, types.CPointer(types.float64), types.int64, types.int64,
                        types.CPointer(types.float64), types.int64)


def _knot_formula(s, prm, n_prm, order, out, dim):
    p = carray(prm, (n_prm,))[1:]
    _fill(_knot_columns, _knot_basis(s, 0.0, p), order, 0.0, p, carray(out, (order + 1, dim)))


def _circle_formula(s, prm, n_prm, order, out, dim):
    p = carray(prm, (n_prm,))[1:]
    _fill(_circle_columns, _cos_sin(s, 0.0, p), order, 0.0, p, carray(out, (order + 1, dim)))


def _ellipse_formula(s, prm, n_prm, order, out, dim):
    p = carray(prm, (n_prm,))[1:]
    _fill(_ellipse_columns, _cos_sin(s, 0.0, p), order, 0.0, p, carray(out, (order + 1, dim)))


def _ripple_formula(s, prm, n_prm, order, out, dim):
    p = carray(prm, (n_prm,))[1:]
    _fill(_ripple_columns, _ripple_basis(s, 0.0, p), order, 0.0, p,
          carray(out, (order + 1, dim)))


def _eight_formula(s, prm, n_prm, order, out, dim):
    p = carray(prm, (n_prm,))[1:]
    _fill(_eight_columns, _cos_sin_2(s, 0.0, p), order, 0.0, p, carray(out, (order + 1, dim)))


def _esp_formula(s, prm, n_prm, order, out, dim):
    p = carray(prm, (n_prm,))[1:]
    _fill(_esp_columns, _cos_sin_2(s, 0.0, p), order, 0.0, p, carray(out, (order + 1, dim)))


def _trefoil_formula(s, prm, n_prm, order, out, dim):
    p = carray(prm, (n_prm,))[1:]
    _fill(_trefoil_columns, _cos_sin_2(s, 0.0, p), order, 0.0, p,
          carray(out, (order + 1, dim)))


def _lemniscate_formula(s, prm, n_prm, order, out, dim):
    p = carray(prm, (n_prm,))[1:]
    _fill(_lemniscate_columns, _lemniscate_basis(s, 0.0, p), order, 0.0, p,
          carray(out, (order + 1, dim)))


# A time-varying formula reads t from its packed parameters (:func:`pack_named_tv`): the
# callback signature and every kernel that passes ``prm`` through stay those of the static
# formulas, and a caller evaluates at another time by packing another t.
#: Slots of :func:`pack_named_tv`: the time and the first parameter value (slot 0 is the
#: formula's address, as in :func:`pack_named`).
TV_T, TV_VALUES = 1, 2


def _saddle_formula(s, prm, n_prm, order, out, dim):
    a = carray(prm, (n_prm,))
    t = a[TV_T]
    p = a[TV_VALUES:]
    _fill(_saddle_columns, _cos_sin_2(s, t, p), order, t, p, carray(out, (order + 1, dim)))


_FORMULAS = {FORMULA_KNOT: _knot_formula, FORMULA_CIRCLE: _circle_formula,
             FORMULA_ELLIPSE: _ellipse_formula, FORMULA_RIPPLE: _ripple_formula,
             FORMULA_EIGHT: _eight_formula, FORMULA_ESPCOPTER: _esp_formula,
             FORMULA_TREFOIL: _trefoil_formula, FORMULA_LEMNISCATE: _lemniscate_formula,
             FORMULA_SADDLE: _saddle_formula}
#: The time-varying formulas (parameters :func:`pack_named_tv`; :func:`time_derivatives`).
_TV_FORMULAS = frozenset({FORMULA_SADDLE})
_CALLBACKS: dict[int, Any] = {}
_CALLBACKS_LOCK = threading.Lock()


def formula_address(code: int) -> int:
    """The address of the C callback of a named formula, compiled (or loaded from numba's
    cache) on the first call for its code. Valid in this process only: whatever holds it is
    packed again in another one (the kernels' ``__getstate__``)."""
    with _CALLBACKS_LOCK:
        if code not in _CALLBACKS:
            _CALLBACKS[code] = cfunc(_NAMED_SIG, cache=True)(_FORMULAS[code])
        return int(_CALLBACKS[code].address)


def pack_named(code: int, values: Any) -> np.ndarray:
    """The parameter array of a named formula for the kernels: its callback's address
    (:func:`formula_address`, an integer below 2^53, exact in a float64), then its values."""
    return np.concatenate([[float(formula_address(code))],
                           np.asarray(values, dtype=np.float64)])


def pack_named_tv(code: int, values: Any, t: float = 0.0) -> np.ndarray:
    """The parameter array of a time-varying named formula: its callback's address, the time
    ``t`` (slot :data:`TV_T`; a kernel evaluates at another time on a copy with another
    ``t``), then its values."""
    return np.concatenate([[float(formula_address(code)), float(t)],
                           np.asarray(values, dtype=np.float64)])


@intrinsic
def _call_formula(typingctx: Any, address: Any, s: Any, prm: Any, order: Any, out: Any) -> Any:
    """Call the callback at ``address`` with ``s``, the data of ``prm`` and of ``out`` (both
    with unit strides: :func:`_named_derivatives` checks)."""
    sig = types.void(types.int64, types.float64, prm, types.int64, out)

    def codegen(context: Any, builder: Any, signature: Any, args: Any) -> Any:
        addr, s_v, prm_v, order_v, out_v = args
        p = context.make_array(signature.args[2])(context, builder, value=prm_v)
        o = context.make_array(signature.args[4])(context, builder, value=out_v)
        i64 = ir.IntType(64)
        dbl = ir.DoubleType().as_pointer()
        fnty = ir.FunctionType(ir.VoidType(), [ir.DoubleType(), dbl, i64, i64, dbl, i64])
        fn = builder.inttoptr(addr, fnty.as_pointer())
        n_prm = builder.extract_value(p.shape, 0)
        dim = builder.extract_value(o.shape, 1)
        builder.call(fn, [s_v, p.data, n_prm, order_v, o.data, dim])
        return context.get_dummy_value()

    return sig, codegen


@njit(cache=True)
def _named_derivatives(code, s, prm, order, out):
    """:func:`curve_derivatives` of the named formulas (every code but ``FORMULA_TAPE``),
    through the callback whose address :func:`pack_named` put first in ``prm``."""
    if not (0 <= code < FORMULA_TAPE or code == FORMULA_SADDLE) or prm.shape[0] == 0:
        out[:order + 1] = math.nan  # a tape without its views: NaN, never another formula
        return
    dim = out.shape[1]
    if prm.strides[0] == 8 and out.strides[1] == 8 and out.strides[0] == 8 * dim:
        _call_formula(np.int64(prm[0]), s, prm, order, out)
        return
    rows = np.empty((order + 1, dim))  # not laid out as the callback writes: through a copy
    _call_formula(np.int64(prm[0]), s, np.ascontiguousarray(prm), order, rows)
    for k in range(order + 1):
        for a in range(dim):
            out[k, a] = rows[k, a]


@njit(cache=True)
def time_derivatives(code, s, prm, order, out):
    """``dr/dt`` (row 0) and, for ``order`` 1, ``d2r/dsdt`` (row 1) at ``s`` of a time-varying
    named formula packed by :func:`pack_named_tv`, at its packed time.

    Called directly, not through a callback: only the time-varying kernels compile it (passed
    to ``_fill``, as the callbacks do, numba refused to cache the function).
    """
    t = prm[TV_T]
    p = prm[TV_VALUES:]
    if code == FORMULA_SADDLE:
        b = _cos_sin_2(s, t, p)
        for k in range(order + 1):
            col = _saddle_time_columns(k, b, t, p)
            for i in range(3):
                out[k, i] = col[i]
    else:
        out[:order + 1] = math.nan


@njit(cache=True)
def tv_index(code, prm, s_grid, span, leaf_size):
    """The dense polyline of a closed time-varying named curve at its packed time and its
    segment index: ``Curve._build_index`` (samples at ``s_grid``, the chord error from the
    chord midpoints, the tree of :func:`vfnav.curves._segments._build_kernel`, no grid).

    Returns
    -------
    tuple
        ``(seg_data, node_box, node_right, node_segments, node_capsule, depth, sagitta)``.
    """
    n = s_grid.shape[0]
    buf = np.empty((1, 3))
    pts = np.empty((n, 3))
    for i in range(n):
        _named_derivatives(code, s_grid[i], prm, np.int64(0), buf)
        for a in range(3):
            pts[i, a] = buf[0, a]
    s0 = s_grid[0]
    sagitta = 0.0
    for i in range(n):
        j = i + 1 if i + 1 < n else 0
        s_next = s_grid[i + 1] if i + 1 < n else s_grid[0] + span
        _named_derivatives(code, wrap_closed(0.5 * (s_grid[i] + s_next), s0, span), prm,
                           np.int64(0), buf)
        e2 = 0.0
        for a in range(3):
            e = buf[0, a] - 0.5 * (pts[i, a] + pts[j, a])
            e2 += e * e
        sagitta = max(sagitta, math.sqrt(e2))
    node_box, node_right, node_segments, depth, seg_data, node_capsule = \
        _segments._build_kernel(pts, True, leaf_size)
    return seg_data, node_box, node_right, node_segments, node_capsule, depth, sagitta


@njit(cache=True)
def _derivatives(code, s, prm, tape, order, out):
    """:func:`curve_derivatives` with the tape already unpacked (:func:`tape_views`).

    ``tape`` None (a named curve's kernels) leaves the interpreter out of the compiled code:
    numba prunes the branch when it compiles for a None argument, so the named curves' kernels
    compile as fast as they would without it. Callers pass ``order`` as ``np.int64``, not as
    a constant: a literal order would compile every formula once per order (:mod:`vfnav._jit`).
    """
    if tape is None:
        _named_derivatives(code, s, prm, order, out)
    else:
        if code == FORMULA_TAPE:
            eval_tape(tape[0], tape[1], tape[2], tape[3], tape[4], s, 0.0,
                      (1 << (order + 1)) - 1, tape[5], out)
        elif code == FORMULA_SPLINE or code == FORMULA_CALLABLE:
            user_derivatives(code, s, prm, order, out)
        else:
            _named_derivatives(code, s, prm, order, out)


@njit(cache=True)
def curve_derivatives(code, s, prm, order, out):
    """``r(s)`` and its derivatives in ``s`` up to ``order`` of a compiled formula curve.

    For a named curve the trigonometric terms are computed once (``basis``) and every
    derivative from them (``columns``), as the numpy path of :func:`vfnav.curves.named` does;
    a formula curve's tape runs in :func:`eval_tape` (its rows are the exact derivatives the
    numpy path evaluates).

    Parameters
    ----------
    code : int
        Formula code (:attr:`vfnav.curves._library.CurveSpec.code`, or ``FORMULA_TAPE``).
    s : float
        Parameter (already wrapped into the interval).
    prm : numpy.ndarray
        For a named curve :func:`pack_named` (its callback's address, then its parameter
        values in the order of the curve's defaults, :meth:`CurveSpec.values`), else the
        packed tape (:func:`pack_tape`) or spline, or a callable's callback.
    order : int
        Highest derivative, 0 to 3.
    out : numpy.ndarray, shape (>= order + 1, dim)
        Row ``k`` receives ``d^k r / ds^k``.
    """
    _derivatives(code, s, prm, tape_views(code, prm), order, out)


@njit(cache=True)
def wrap_closed(s, s0, span):
    """:meth:`vfnav.curves.Curve.wrap` of a closed curve: ``s0 + mod(s - s0, span)``.

    Parameters
    ----------
    s : float
        Parameter.
    s0 : float
        Start of the interval.
    span : float
        Length of the interval.

    Returns
    -------
    float
        The parameter in ``[s0, s0 + span)``.
    """
    return s0 + np.mod(s - s0, span)


@njit(cache=True)
def _slope(code, prm, tape, s0, span, q, x, buf):
    """``f = |q - r|^2 / 2``, ``f'`` and ``f''`` at ``x`` (``_base._slope``)."""
    _derivatives(code, wrap_closed(x, s0, span), prm, tape, np.int64(2), buf)
    f = 0.0
    g = 0.0
    a1 = 0.0
    a2 = 0.0
    for i in range(q.shape[0]):
        e = q[i] - buf[0, i]
        f += e * e
        g += buf[1, i] * e
        a1 += buf[1, i] * buf[1, i]
        a2 += buf[2, i] * e
    return 0.5 * f, -g, a1 - a2


@njit(cache=True)
def _half_square(code, prm, tape, s0, span, q, x, buf):
    """``|q - r(x)|^2 / 2``."""
    _derivatives(code, wrap_closed(x, s0, span), prm, tape, np.int64(0), buf)
    f = 0.0
    for i in range(q.shape[0]):
        e = q[i] - buf[0, i]
        f += e * e
    return 0.5 * f


@njit(cache=True)
def _newton(code, prm, tape, s0, span, q, s, lo, hi, ds, buf):
    """``_base._newton_minimize`` for one query: the minimizer on ``[lo, hi]`` and its side."""
    x0 = min(max(s, lo), hi)
    if not (x0 > lo and x0 < hi):
        x0 = 0.5 * (lo + hi)
    f_lo, g_lo, _ = _slope(code, prm, tape, s0, span, q, lo, buf)
    f_hi, g_hi, _ = _slope(code, prm, tape, s0, span, q, hi, buf)
    _, g, h = _slope(code, prm, tape, s0, span, q, x0, buf)
    ends = not (g_lo < 0.0 and g_hi > 0.0)
    use_lo = g_lo >= 0.0 and (g_hi > 0.0 or f_lo <= f_hi)
    if ends:
        if use_lo:
            return lo, (-1 if g_lo > 0.0 else 0)
        return hi, (1 if g_hi < 0.0 else 0)
    x = x0
    a = lo
    b = hi
    tol = _NEWTON_STEP_TOL * ds
    for it in range(_NEWTON_MAX_ITER):
        if it:
            _, g, h = _slope(code, prm, tape, s0, span, q, x, buf)
        if g > 0.0:
            b = x
        if g < 0.0:
            a = x
        newton = x - g / (h if h > 0.0 else 1.0)
        ok = h > 0.0 and ((newton > a and newton < b) or newton == x)
        if g == 0.0:
            x_new = x
        elif ok:
            x_new = newton
        else:
            x_new = 0.5 * (a + b)
        step = abs(x_new - x)
        x = x_new
        if step <= tol + _NEWTON_ULPS * np.spacing(abs(x)) or b - a <= tol:
            break
    return x, 0


@njit(cache=True)
def _follow(code, prm, tape, s0, span, q, s, lo, hi, ds, buf):
    """``_base._follow_branch`` on a closed curve (no limits) for one candidate."""
    s, side = _newton(code, prm, tape, s0, span, q, s, lo, hi, ds, buf)
    if side == 0:
        return s
    f_best = _half_square(code, prm, tape, s0, span, q, s, buf)
    width = hi - lo
    for _ in range(_MAX_EXPANSIONS):
        if side == 0:
            break
        left = side < 0
        width *= 2.0
        if left:
            new_lo, new_hi = lo - width, lo
        else:
            new_lo, new_hi = hi, hi + width
        lo, hi = new_lo, new_hi
        s_m, side_m = _newton(code, prm, tape, s0, span, q, 0.5 * (new_lo + new_hi), new_lo,
                              new_hi, ds, buf)
        f_m = _half_square(code, prm, tape, s0, span, q, s_m, buf)
        better = f_m < f_best
        if better:
            s = s_m
            f_best = f_m
        side = side_m if (better and width <= 2.0 * span) else 0
    return s


@njit(cache=True)
def closest_global(q, code, prm, s0, span, ds, s_grid, seg_data, node_box, node_right,
                   node_segments, node_capsule, depth, grid_f, grid_i, dim_tag, rtol, atol,
                   unique_rtol, distance_atol, n_candidates, tape):
    """Global closest parameter (3.1) on a closed compiled curve: :meth:`Curve.closest` for one
    point.

    Parameters
    ----------
    q : numpy.ndarray, shape (n,)
        Query point.
    code : int
        Formula code (``FORMULA_TAPE`` for a formula curve's packed tape).
    prm : numpy.ndarray
        The curve's packed parameters (:func:`compiled_formula`).
    s0, span : float
        Start and length of the parameter interval.
    ds : float
        Parameter step of the dense polyline.
    s_grid : numpy.ndarray
        Parameters of the dense polyline's vertices.
    seg_data, node_box, node_right, node_segments, node_capsule, depth, grid_f, grid_i
        The polyline's :class:`vfnav.curves._segments.SegmentIndex` (empty ``grid_f`` and
        ``grid_i`` without its grid of leaf lists).
    dim_tag : tuple
        ``n`` zeros (the dimension as a compile-time constant).
    rtol, atol : float
        Candidate tolerances of the polyline search.
    unique_rtol : float
        Relative distance under which a second minimizer makes the point non-unique.
    distance_atol : float
        Absolute distance slack (``_DISTANCE_ATOL`` times the curve's size, at least 1).
    n_candidates : int
        Candidate branches asked of the polyline search.
    tape : tuple or None
        :func:`tape_views` of ``(code, prm)``, for a formula curve; None for a named curve
        (the compiled code then has no interpreter).

    Returns
    -------
    s : float
        ``s*``, wrapped into the interval.
    unique : bool
        Whether no other minimizer lies within the tolerance.
    """
    dim = len(dim_tag)
    buf = np.empty((3, dim))
    pts = np.empty((1, dim))
    for i in range(dim):
        pts[0, i] = q[i]
    no_window = np.zeros(0, dtype=np.int64)
    o_seg = np.empty(1, dtype=np.int64)
    o_u = np.empty(1)
    o_dist = np.empty(1)
    o_nmin = np.empty(1, dtype=np.int64)
    o_cseg = np.empty((1, n_candidates), dtype=np.int64)
    o_cu = np.empty((1, n_candidates))
    _segments.search(0, 1, pts, seg_data, True, node_box, node_right, node_segments,
                     node_capsule, depth, dim_tag, False, no_window, no_window, rtol, atol,
                     o_seg, o_u, o_dist, o_nmin, o_cseg, o_cu, grid_f, grid_i)
    n_grid = s_grid.shape[0]
    s_end = s0 + span
    # Candidates in the frame of the first one's segment (``Curve._refine``, closed, global).
    ref = s_grid[o_cseg[0, 0]]
    s_ref = np.full(n_candidates, np.nan)
    d_ref = np.full(n_candidates, np.inf)
    for k in range(n_candidates):
        seg = o_cseg[0, k]
        if seg < 0:
            continue
        base = s_grid[seg]
        nxt = s_grid[seg + 1] if seg + 1 < n_grid else s_end
        s_c = base + o_cu[0, k] * (nxt - base)
        shift = span * math.floor((base - ref) / span)
        base -= shift
        s_c -= shift
        lo = base - ds
        hi = base + 2.0 * ds
        s_c = min(max(s_c, lo), hi)
        s_one = _follow(code, prm, tape, s0, span, pts[0], s_c, lo, hi, ds, buf)
        s_w = wrap_closed(s_one, s0, span)
        s_ref[k] = s_w
        _derivatives(code, s_w, prm, tape, np.int64(0), buf)
        d2 = 0.0
        for i in range(dim):
            e = q[i] - buf[0, i]
            d2 += e * e
        d_ref[k] = math.sqrt(d2)
    # Stable sort by distance (insertion sort of at most a few candidates).
    order = np.arange(n_candidates)
    for k in range(1, n_candidates):
        j = k
        while j > 0 and d_ref[order[j - 1]] > d_ref[order[j]]:
            order[j - 1], order[j] = order[j], order[j - 1]
            j -= 1
    best = order[0]
    best_d = d_ref[best]
    tol = unique_rtol * best_d + distance_atol
    keep = np.zeros(n_candidates, dtype=np.bool_)
    keep[0] = True
    unique = True
    for k in range(1, n_candidates):
        dk = d_ref[order[k]]
        if not (np.isfinite(dk) and dk - best_d <= tol):
            continue
        apart = True
        for j in range(k):
            if keep[j]:
                gap = abs(s_ref[order[j]] - s_ref[order[k]])
                gap = min(gap, span - gap)
                if not gap > 0.5 * ds:
                    apart = False
                    break
        if apart:
            keep[k] = True
            unique = False
    return s_ref[best], unique


@njit(cache=True)
def closest_near(q, s_guess, code, prm, s0, span, ds, window, tape=None):
    """Closest parameter on the branch of ``s_guess``: :meth:`Curve.closest_near` for one point.

    Parameters
    ----------
    q : numpy.ndarray, shape (n,)
        Query point.
    s_guess : float
        Parameter on the wanted branch.
    code : int
        Formula code (``FORMULA_TAPE`` for a formula curve's packed tape).
    prm : numpy.ndarray
        The curve's packed parameters (:func:`compiled_formula`).
    s0, span : float
        Start and length of the parameter interval.
    ds : float
        Parameter step of the dense polyline (the Newton tolerances are relative to it).
    window : float
        Half width of the Newton bracket around the guess.
    tape : tuple, optional
        As in :func:`closest_global`.

    Returns
    -------
    float
        The minimizer, wrapped into the interval.
    """
    buf = np.empty((3, q.shape[0]))
    if tape is None:
        s, _ = _newton(code, prm, None, s0, span, q, s_guess, s_guess - window,
                       s_guess + window, ds, buf)
        return wrap_closed(s, s0, span)
    s, _ = _newton(code, prm, tape, s0, span, q, s_guess, s_guess - window, s_guess + window,
                   ds, buf)
    return wrap_closed(s, s0, span)


@dataclass(frozen=True)
class SearchSetup:
    """What :func:`closest_global` needs of a static closed compiled curve (:func:`search_setup`).

    Attributes
    ----------
    code : int
        Formula code (``FORMULA_TAPE`` for a formula curve's packed tape).
    values : numpy.ndarray
        The curve's parameter values.
    s0, span : float
        Start and length of the parameter interval.
    ds : float
        Parameter step of the dense polyline.
    rtol, atol : float
        Candidate tolerances of the polyline search.
    unique_rtol, distance_atol : float
        Uniqueness tolerance and absolute distance slack.
    n_candidates : int
        Candidate branches asked of the polyline search.
    s_grid : numpy.ndarray
        Parameters of the dense polyline's vertices.
    index : vfnav.curves._segments.SegmentIndex
        The dense polyline's index.
    """

    code: int
    values: np.ndarray
    s0: float
    span: float
    ds: float
    rtol: float
    atol: float
    unique_rtol: float
    distance_atol: float
    n_candidates: int
    s_grid: np.ndarray
    index: _segments.SegmentIndex

    def floats(self) -> np.ndarray:
        """``s0, span, ds, rtol, atol, unique_rtol, distance_atol``: the float arguments of
        :func:`closest_global` in its order, as the compiled callers pack them."""
        return np.array([self.s0, self.span, self.ds, self.rtol, self.atol, self.unique_rtol,
                         self.distance_atol])


def compiled_formula(curve: Any) -> tuple[int, np.ndarray] | None:
    """``(code, prm)`` of a curve's compiled formula (:func:`curve_derivatives`), or None.

    A named curve with a compiled formula gives its code and parameter values, a formula curve
    (:class:`vfnav.curves.Expression`) ``FORMULA_TAPE`` and its packed tape (:func:`pack_tape`).
    """
    if isinstance(curve, NamedCurve):
        formula = curve.formula
        if formula is None or curve.time_varying:   # time-varying: pack_named_tv
            return None
        return int(formula[0]), pack_named(int(formula[0]), formula[1])
    if isinstance(curve, Expression):
        return FORMULA_TAPE, pack_tape(curve.tape)
    if isinstance(curve, Spline) or type(curve) is Parametric:
        return curve._compiled_formula()   # None for a callable numba cannot compile
    return None


def covers(curve: Any, tape: bool = False) -> bool:
    """Whether :func:`closest_global` covers ``curve``: a static closed named curve with a
    compiled formula, and with ``tape`` also a static closed formula curve
    (:class:`vfnav.curves.Expression`, whose kernels must pass :func:`tape_views`), spline
    or :class:`vfnav.curves.Parametric` (whose callables may still fail to compile:
    :func:`search_setup` then raises ``NotCompiledError``)."""
    if tape and isinstance(curve, Spline):
        return curve.closed and compiled_formula(curve) is not None
    if tape and type(curve) is Parametric:
        # Not compiled here (a user's callable compiles on its first query, search_setup).
        return curve.closed and not curve.time_varying
    kinds = (NamedCurve, Expression) if tape else NamedCurve
    if not isinstance(curve, kinds) or curve.time_varying or not curve.closed:
        return False
    formula = compiled_formula(curve)
    return formula is not None and 0 <= formula[0] <= MAX_CURVE_CODE


def covers_tv(curve: Any) -> bool:
    """Whether the time-varying kernels (:func:`tv_index`, :func:`time_derivatives`) cover
    ``curve``: a closed time-varying named curve whose formula is compiled (the saddle)."""
    if not isinstance(curve, NamedCurve) or not curve.time_varying or not curve.closed:
        return False
    formula = curve.formula
    return formula is not None and formula[0] in _TV_FORMULAS


def search_setup(curve: Any) -> SearchSetup:
    """The arguments of :func:`closest_global` for a curve that :func:`covers` covers, as
    :meth:`vfnav.curves.Curve.closest` sets them.

    Raises
    ------
    NotCompiledError
        For a :class:`vfnav.curves.Parametric` whose callables numba cannot compile.
    """
    formula = compiled_formula(curve)
    if formula is None:
        raise NotCompiledError(f"no compiled formula for {type(curve).__name__}")
    code, values = formula
    s_grid, index, sagitta = curve._static_index
    s0, s1 = curve.interval
    return SearchSetup(int(code), values, float(s0),
                       float(s1 - s0), float(curve.grid_step(len(s_grid))), _CANDIDATE_RTOL,
                       float(_candidate_atol(sagitta, curve.extent)), DEFAULT_UNIQUE_RTOL,
                       float(_DISTANCE_ATOL * max(1.0, curve.extent)), _KERNEL_CANDIDATES,
                       np.ascontiguousarray(s_grid, dtype=np.float64), index)
