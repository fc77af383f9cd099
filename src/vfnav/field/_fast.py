"""The field (3.30) of a polyline from query point to velocity in one compiled kernel.

:meth:`vfnav.VectorField.velocity` uses this path for a static polyline with a built-in gain:
the exact global closest point (the nearest-only search over the grid of
:mod:`vfnav.curves._segments`, its bounding-volume tree outside the grid), the tangent of
the rounded corner at a vertex (3.13), and the field (3.30) with the stop ramp of an open
polyline, all in compiled code, for one point or a batch (in parallel from
:data:`_PARALLEL_MIN_QUERIES` points). It computes what the numpy path
(:meth:`vfnav.VectorField.evaluate`) computes, in the same order of operations; the tests
compare the two. The numpy path stays the reference and serves everything else: tie-breaks
with a previous velocity, time-varying and parametric curves, a user's gain, the full record.

A static closed named curve with a compiled formula (:func:`vfnav.curves.named`), a static
closed formula curve (:class:`vfnav.curves.Expression`, its tape run by the one compiled
interpreter), a closed spline and a user's :class:`vfnav.curves.Parametric` that numba
compiles (:mod:`vfnav.curves._user_kernels`) get the same treatment (:class:`NamedKernel`):
the exact closest parameter of
:func:`vfnav.curves._kernels.closest_global` (the algorithm of ``Curve.closest``), then
(3.30) with the unit tangent ``r'/|r'|``.

The same packed data serve two more one-point queries, each compiled on its first call:
the Jacobian (``VectorField.jacobian``; :func:`jacobian_kernels`, Lemma 3 on the branch of
``s*``, one point or a serial batch) and the full record (``VectorField.evaluate`` of one
point; :func:`record_kernel`), for closed curves (an open polyline's ends and stop ramp stay
on the numpy path).

The polyline's arrays are packed into four arrays (see :class:`PolylineKernel`) so that a
call passes few arguments and the kernel reshapes nothing: both cost a large share of a
microsecond query. The one-point kernel takes only the point, a handle of the four arrays'
addresses (:class:`_Compiled`) and the output.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np
from numba import carray, types
from numba.extending import intrinsic

from .._jit import njit, run_rows
from .._validation import MAX_COORDINATE
from ..curves import _segments
from ..curves._base import DEFAULT_UNIQUE_RTOL
from ..curves._kernels import (
    _derivatives,
    closest_global,
    covers,
    no_tape,
    search_setup,
    tape_views,
    wrap_closed,
)
from ..curves._polyline import _TANGENT_EPS, Polyline
from ..curves._segments import _CHUNK, _PARALLEL_MIN_QUERIES
from ._kernels import (
    gain_slope,
    gain_value,
    named_field,
    static_jacobian,
    static_parts,
    static_phi,
)

# Batches run in parallel, over chunks of _CHUNK points, from _PARALLEL_MIN_QUERIES points
# (the closest-point search's own thresholds).

__all__ = ["PolylineKernel", "NamedKernel", "fast_kernel", "jacobian_kernels",
           "record_kernel", "record_size"]


#: Columns of the packed float table (at least 2 n + 3 for the segment rows, and the
#: parameters' row).
_WIDTH = 10

# Layout of the int64 header: the table sizes and the offsets of the packed blocks.
(_H_DIM, _H_NSEG, _H_NNODE, _H_DEPTH, _H_CLOSED, _H_CODE, _H_RAMP,
 _R_SEG, _R_BOX, _R_CAPSULE, _R_DIRS, _R_PARAMS, _R_POINT, _R_VEL, _R_CU,
 _I_RIGHT, _I_GRID, _I_GRID_LEN, _I_WORK, _I_WORK_LEN, _I_OUT,
 _F_GRID, _F_GRID_LEN, _F_WORK, _F_WORK_LEN, _F_OUT,
 _S_SEGS, _S_WORK, _S_WORK_LEN, _S_OUT, _F_LANES, _F_LANES_LEN, _H_SIZE) = range(33)
# Layout of the parameters' row.
(_P_GAIN, _P_SPEED, _P_SIGN, _P_RTOL, _P_ATOL, _P_STOP, _P_S_FINAL, _P_S_RAMP,
 _P_END_TOL) = range(9)

#: Columns of the packed int table: a leaf's segment run uses two, the search's scratch
#: table ``_segments._WORK_COLUMNS``.
_PAIRS = 3

#: Status codes of the kernels.
_OK, _NOT_FINITE = 0, 1
#: Status of a query of an open polyline as close to its first end as to its final end (to
#: the slack below): the numpy path decides it (it prefers the first end,
#: ``VectorField._prefer_first_end``), so both paths give the same field at such ties.
_END_TIE = 2
#: Relative and (times the arc length) absolute slack of that test: wider than the numpy
#: path's own (1e-6 and 1e-9 times the extent), so every tie it resolves is sent to it.
_TIE_RSLACK, _TIE_ASLACK = 1e-5, 1e-9

# Layout of a kernel's handle: the address and shape of each of its four packed arrays.
(_A_TABLE, _A_TABLE_ROWS, _A_TABLE_COLS, _A_FLOATS, _A_FLOATS_LEN, _A_INTS, _A_INTS_LEN,
 _A_PAIRS, _A_PAIRS_ROWS, _A_PAIRS_COLS) = range(10)


def _pointer_to(dtype: Any) -> Any:
    """An intrinsic that reads an int64 address as a pointer to ``dtype``."""
    pointer = types.CPointer(dtype)

    @intrinsic
    def as_pointer(typingctx: Any, address: Any) -> Any:
        def codegen(context: Any, builder: Any, signature: Any, args: Any) -> Any:
            return builder.inttoptr(args[0], context.get_value_type(pointer))

        return pointer(types.int64), codegen

    return as_pointer

_float_pointer = _pointer_to(types.float64)
_int_pointer = _pointer_to(types.int64)

@njit(cache=True, inline="always")
def _arrays(handle):
    """The four packed arrays of a kernel, from the addresses in its handle."""
    table = carray(_float_pointer(handle[_A_TABLE]),
                   (handle[_A_TABLE_ROWS], handle[_A_TABLE_COLS]))
    floats = carray(_float_pointer(handle[_A_FLOATS]), (handle[_A_FLOATS_LEN],))
    ints = carray(_int_pointer(handle[_A_INTS]), (handle[_A_INTS_LEN],))
    pairs = carray(_int_pointer(handle[_A_PAIRS]),
                   (handle[_A_PAIRS_ROWS], handle[_A_PAIRS_COLS]))
    return table, floats, ints, pairs


class _Compiled:
    """What the two packed kernels share: the one-point kernel and its handle, and the batch
    call, each compiled on first use. A subclass names its kernel family in
    ``_KIND`` (a key of :data:`_MAKERS`) and may pack its tables late in :meth:`_prepare`.

    The one-point kernel takes the query, a handle and the output: the handle is an int64
    array of the addresses and shapes of the four packed arrays, which the kernel views in
    place (:func:`_arrays`). numba's dispatch costs about 0.1 us per array argument, so three
    arrays instead of six save about a third of a one-point call. The object owns the four
    arrays and never replaces them, so the addresses stay valid as long as it lives; the
    caller keeps it alive with the handle.
    """

    _KIND = ""
    dim: int
    table: np.ndarray
    floats: np.ndarray
    ints: np.ndarray
    pairs: np.ndarray
    handle: np.ndarray
    _packed = False

    def _prepare(self) -> None:
        """Pack what the kernels read, before their first call (nothing to do by default)."""

    def __getstate__(self) -> dict[str, Any]:
        """The state to copy or pickle, without the handle: it holds this object's addresses
        (made again on first use)."""
        state = self.__dict__.copy()
        state.pop("handle", None)
        state.pop("_packed", None)
        return state

    def _ready(self) -> None:
        """Pack the tables and make the one-point call's handle, once."""
        if self._packed:
            return
        self._prepare()
        arrays = (self.table, self.floats, self.ints, self.pairs)
        for arr in arrays:
            if not arr.flags.c_contiguous:
                raise AssertionError("the packed arrays must be C-contiguous")
        self.handle = np.array([self.table.ctypes.data, *self.table.shape,
                                self.floats.ctypes.data, *self.floats.shape,
                                self.ints.ctypes.data, *self.ints.shape,
                                self.pairs.ctypes.data, *self.pairs.shape], dtype=np.int64)
        self._packed = True

    def one_point(self) -> Any:
        """The one-point kernel, compiled (or loaded from numba's cache) on the first call,
        not when the field is built: a field that never calls :meth:`VectorField.velocity`
        on one point costs no compilation. It is called as ``one(x, self.handle, out)``."""
        self._ready()
        return _kernel(self._KIND, self.dim, "one")

    def velocity_batch(self, points: np.ndarray) -> np.ndarray | None:
        """The field at a batch of points: the serial kernel (compiled on first use) on the
        calling thread, or from ``_PARALLEL_MIN_QUERIES`` points on blocks of at least
        ``_CHUNK`` points on threads (:func:`vfnav._jit.run_rows`).

        Parameters
        ----------
        points : numpy.ndarray, shape (M, n)
            ``float64`` C-contiguous query points.

        Returns
        -------
        numpy.ndarray or None
            Velocities, shape (M, n), or None when a point is not finite.
        """
        self._ready()
        serial = _kernel(self._KIND, self.dim, "serial")
        out = np.empty(points.shape)
        m = points.shape[0]
        if m >= _PARALLEL_MIN_QUERIES:
            table, floats, ints, pairs = self.table, self.floats, self.ints, self.pairs

            def block(r0: int, r1: int) -> int:
                return serial(points[r0:r1], table, floats, ints, pairs, out[r0:r1])

            status = run_rows(block, m, _CHUNK)
        else:
            status = serial(points, self.table, self.floats, self.ints, self.pairs, out)
        return out if status == _OK else None


class PolylineKernel(_Compiled):
    """A static polyline's field packed for the compiled kernels.

    Four arrays hold everything, so that a call passes few arguments (numba's dispatch costs
    about 0.1 us per argument) and the kernel slices its tables out of them without reshaping
    (a reshape costs about 60 ns in compiled code, a row slice nothing):

    - ``table``, float64 ``(rows, _WIDTH)``: the segment rows (start ``a``, direction ``d``,
      ``|d|^2``, length, arc length at the start: ``S + 1`` rows), the node boxes, the leaf
      capsules, the unit directions, the parameters, and three scratch rows of the one-point
      kernel (its query point, its velocity, its candidate's position);
    - ``floats``, float64: the grid's float part, the segments in lanes
      (:attr:`vfnav.curves._segments.SegmentIndex.lanes`), the searches' scratch and two
      outputs;
    - ``ints``, int64: the header (sizes and offsets), the right children, the grid's int
      part, the search's scratch and two outputs;
    - ``pairs``, int64 ``(rows, 3)``: the leaves' segment runs, the search's scratch table and
      the candidate's segment.

    The one-point kernel writes into the scratch; it holds the GIL, so calls never overlap.

    Parameters
    ----------
    curve : Polyline
        The polyline.
    gain : tuple of (int, float)
        The built-in gain, :attr:`vfnav.gains.Gain.kernel`.
    speed : float
        ``v_r``.
    reverse : bool
        Travel towards decreasing arc length.
    stop_distance : float
        Stop ramp of an open polyline (0: none).
    s_final : float
        Arc length of the final end of an open polyline.
    s_ramp : float
        Arc length where the stop ramp begins.
    end_tol : float
        A closest point within this arc length of ``s_final`` is the final end.
    """

    _KIND = "polyline"

    def __init__(self, curve: Polyline, gain: tuple[int, float], speed: float, reverse: bool,
                 stop_distance: float, s_final: float, s_ramp: float, end_tol: float) -> None:
        geometry = curve.geometry
        index = geometry.index
        n = curve.dim
        nseg = index.n_segments
        n_node = index.node_right.shape[0]
        header = np.zeros(_H_SIZE, dtype=np.int64)
        header[_H_DIM] = n
        header[_H_NSEG] = nseg
        header[_H_NNODE] = n_node
        header[_H_DEPTH] = index.depth
        header[_H_CLOSED] = int(curve.closed)
        header[_H_CODE] = gain[0]
        header[_H_RAMP] = int((not curve.closed) and stop_distance > 0)
        # The field needs the global minimizer only (the numpy path's first, whatever the
        # number kept). The one-point search keeps _PAIRS candidates: its candidate output is
        # a row of ``pairs`` (a column slice would be another array type, another compiled
        # specialization of the search).
        nf, ni, n_rows = _segments._work_sizes(index.depth, _PAIRS, n)
        seg = np.zeros((nseg + 1, _WIDTH))
        seg[:, :2 * n + 1] = index.seg_data
        seg[:nseg, 2 * n + 1] = geometry.lengths
        seg[:, 2 * n + 2] = geometry.cumulative
        box = np.zeros((n_node, _WIDTH))
        box[:, :2 * n] = index.node_box
        capsule = np.zeros((n_node, _WIDTH))
        capsule[:, :2 * n + 2] = index.node_capsule
        dirs = np.zeros((nseg, _WIDTH))
        dirs[:, :n] = geometry.directions
        params = np.zeros((1, _WIDTH))
        params[0, :_P_END_TOL + 1] = [gain[1], speed, -1.0 if reverse else 1.0,
                                      DEFAULT_UNIQUE_RTOL, geometry.atol, stop_distance, s_final,
                                      s_ramp, end_tol]
        self.table = self._pack(header, [(_R_SEG, seg), (_R_BOX, box), (_R_CAPSULE, capsule),
                                         (_R_DIRS, dirs), (_R_PARAMS, params),
                                         (_R_POINT, np.zeros((1, _WIDTH))),
                                         (_R_VEL, np.zeros((1, _WIDTH))),
                                         (_R_CU, np.zeros((1, _WIDTH)))])
        # The tree search's scratch, then the nearest-only search's (n + 2 LANES), whose
        # first 2 n also serve as the field's distance vector and tangent.
        n_work = nf + 2 * n + 2 * _segments.LANES
        self.floats = self._pack(header, [(_F_GRID, index.grid_f),
                                          (_F_LANES, index.lanes),
                                          (_F_WORK, np.zeros(n_work)),
                                          (_F_OUT, np.zeros(2))])
        self.pairs = self._pack(header, [(_S_SEGS, np.c_[index.node_segments,
                                                           np.zeros(n_node, np.int64)]),
                                         (_S_WORK, np.zeros((n_rows, _PAIRS), np.int64)),
                                         (_S_OUT, np.zeros((1, _PAIRS), np.int64))])
        ints = [(_I_RIGHT, index.node_right), (_I_GRID, index.grid_i),
                (_I_WORK, np.zeros(ni, np.int64)), (_I_OUT, np.zeros(2, np.int64))]
        offset = _H_SIZE
        for key, arr in ints:
            header[key] = offset
            offset += len(arr)
        header[_I_GRID_LEN] = len(index.grid_i)
        header[_I_WORK_LEN] = ni
        header[_F_GRID_LEN] = len(index.grid_f)
        header[_F_LANES_LEN] = len(index.lanes)
        header[_F_WORK_LEN] = n_work
        header[_S_WORK_LEN] = n_rows
        self.ints = np.concatenate([header] + [arr for _, arr in ints])
        self.dim = n
        self.shape = (n,)
        self.closed = bool(curve.closed)

    @staticmethod
    def _pack(header: np.ndarray, blocks: list[tuple[int, np.ndarray]]) -> np.ndarray:
        """Stack blocks along their first axis, writing each one's offset into ``header``."""
        offset = 0
        for key, arr in blocks:
            header[key] = offset
            offset += len(arr)
        return np.ascontiguousarray(np.concatenate([arr for _, arr in blocks]))


# Layout of the named-curve kernel's int header and of its float parameters.
(_N_CODE, _N_GAIN, _N_DEPTH, _N_NCAND, _N_NSEG, _N_NNODE, _N_SEG, _N_BOX, _N_CAPSULE, _N_RIGHT,
 _N_GRID_I, _N_GRID_I_LEN, _N_PRM, _N_PRM_LEN, _N_SGRID, _N_SGRID_LEN, _N_GRID_F,
 _N_GRID_F_LEN, _N_SIZE) = range(19)
(_Q_S0, _Q_SPAN, _Q_DS, _Q_RTOL, _Q_ATOL, _Q_URTOL, _Q_DATOL, _Q_SIGN, _Q_GAIN, _Q_SPEED,
 _Q_SIZE) = range(11)


class NamedKernel(_Compiled):
    """A static closed named curve's field packed for the compiled kernels.

    The same four arrays as :class:`PolylineKernel`: ``table`` (the dense polyline's segment,
    box and capsule rows), ``floats`` (the search's parameters, the field's, the curve's
    parameter values, the vertices' parameters and the grid's float part), ``ints`` (a header
    of sizes and offsets, the right children and the grid's int part) and ``pairs`` (the
    leaves' segment runs).

    The tables are packed before the first call (:meth:`_prepare`), which builds the curve's
    dense index: building a field costs nothing.

    Parameters
    ----------
    curve : Curve
        A static closed named curve with a compiled formula, or a static closed formula curve.
    gain : tuple of (int, float)
        The built-in gain, :attr:`vfnav.gains.Gain.kernel`.
    sign : float
        ``+1``, or ``-1`` for a field that travels towards decreasing ``s``.
    speed : float
        ``v_r``.
    """

    _KIND = "named"

    def __init__(self, curve: Any, gain: tuple[int, float], sign: float, speed: float) -> None:
        if covers(curve, tape=True) and not covers(curve):
            self._KIND = "tape"  # its own kernels: the named ones compile without the tape
        self._curve = curve
        self._gain = gain
        self._sign = sign
        self._speed = speed
        self.dim = curve.dim
        self.shape = (self.dim,)

    def _prepare(self) -> None:
        """Pack the dense polyline's index and the parameters into the four arrays."""
        setup = search_setup(self._curve)
        index = setup.index
        header = np.zeros(_N_SIZE, dtype=np.int64)
        header[_N_CODE] = setup.code
        header[_N_GAIN] = self._gain[0]
        header[_N_DEPTH] = index.depth
        header[_N_NCAND] = setup.n_candidates
        header[_N_NSEG] = index.seg_data.shape[0] - 1
        header[_N_NNODE] = index.node_right.shape[0]
        width = max(index.seg_data.shape[1], index.node_box.shape[1],
                    index.node_capsule.shape[1])
        blocks = []
        for key, arr in ((_N_SEG, index.seg_data), (_N_BOX, index.node_box),
                         (_N_CAPSULE, index.node_capsule)):
            rows = np.zeros((arr.shape[0], width))
            rows[:, :arr.shape[1]] = arr
            blocks.append((key, rows))
        self.table = PolylineKernel._pack(header, blocks)
        params = np.zeros(_Q_SIZE)
        params[_Q_S0:_Q_DATOL + 1] = setup.floats()
        params[_Q_SIGN:] = [self._sign, self._gain[1], self._speed]
        floats = [params]
        offset = _Q_SIZE
        for key, length, arr in ((_N_PRM, _N_PRM_LEN, setup.values),
                                 (_N_SGRID, _N_SGRID_LEN, setup.s_grid),
                                 (_N_GRID_F, _N_GRID_F_LEN, index.grid_f)):
            header[key] = offset
            header[length] = len(arr)
            offset += len(arr)
            floats.append(arr)
        self.floats = np.ascontiguousarray(np.concatenate(floats))
        ints = [header]
        offset = _N_SIZE
        for key, arr in ((_N_RIGHT, index.node_right), (_N_GRID_I, index.grid_i)):
            header[key] = offset
            offset += len(arr)
            ints.append(arr)
        header[_N_GRID_I_LEN] = len(index.grid_i)
        self.ints = np.ascontiguousarray(np.concatenate(ints))
        self.pairs = np.ascontiguousarray(index.node_segments)


def fast_kernel(field: Any, end_tol: float) -> PolylineKernel | NamedKernel | None:
    """The compiled kernel of a field, or None when the field is not one they cover.

    Covered: a built-in gain of the form ``G(D)`` (atan, rational,
    reach_quadratic), a curve in 2 or 3 dimensions that is a static
    :class:`~vfnav.curves.Polyline` (:class:`PolylineKernel`), a static closed named curve
    with a compiled formula, a static closed :class:`~vfnav.curves.Expression`, a closed
    :class:`~vfnav.curves.Spline` or a static closed :class:`~vfnav.curves.Parametric`
    (:class:`NamedKernel`; the last two through :mod:`vfnav.curves._user_kernels`, a
    Parametric's callables compiled on the first call, which raises
    ``NotCompiledError`` when numba cannot compile them).

    Parameters
    ----------
    field : VectorField
        The field.
    end_tol : float
        A closest point within this arc length of the final end of an open polyline is that
        end (the numpy path's tolerance).

    Returns
    -------
    PolylineKernel, NamedKernel or None
        The packed kernel data.
    """
    curve = field.curve
    gain = getattr(field.gain, "kernel", None)
    if gain is None or curve.dim not in _DIMS:
        return None
    if type(curve) is Polyline:
        s_ramp = field._s_ramp if field._s_ramp is not None else 0.0
        return PolylineKernel(curve, gain, field.speed, field.reverse, field.stop_distance,
                              field._s_final, s_ramp, end_tol)
    if covers(curve, tape=True):
        return NamedKernel(curve, gain, field._sign, field.speed)
    return None


# --------------------------------------------------------------------------------- kernels


@njit(cache=True)
def _finite_rows(points):
    """Whether every coordinate is finite and at most ``MAX_COORDINATE`` in magnitude (the
    numpy path then refuses the others with its error)."""
    for i in range(points.shape[0]):
        for a in range(points.shape[1]):
            if not abs(points[i, a]) <= MAX_COORDINATE:
                return False
    return True


@njit(cache=True, error_model="numpy", inline="always")
def _tangent(seg, u, vec, dist, nseg, closed, seg_data, dirs, out):
    """Unit tangent at the closest point ``(seg, u)``: the segment's direction inside it, the
    rounded corner's tangent (the mean of the two directions made orthogonal to ``D``, Lemma 2,
    (3.13)) at a vertex joining two segments; as :meth:`Polyline._corner_tangent`."""
    n = vec.shape[0]
    at_start = u <= 0.0
    at_end = u >= 1.0
    if closed:
        corner = at_start or at_end
    else:
        corner = (at_start and seg > 0) or (at_end and seg < nseg - 1)
    for a in range(n):
        out[a] = dirs[seg, a]
    if not corner:
        return
    if closed:
        other = (seg - 1) % nseg if at_start else (seg + 1) % nseg
    else:
        other = min(max(seg - 1 if at_start else seg + 1, 0), nseg - 1)
    scale = dist if dist > 0.0 else 1.0
    dot = 0.0
    for a in range(n):
        dot += (out[a] + dirs[other, a]) * (vec[a] / scale)
    p2 = 0.0
    a2 = 0.0
    for a in range(n):
        avg = out[a] + dirs[other, a]
        pr = avg - dot * (vec[a] / scale)
        p2 += pr * pr
        a2 += avg * avg
    pn = math.sqrt(p2)
    an = math.sqrt(a2)
    if dist > 0.0 and pn > _TANGENT_EPS * max(an, 1.0):
        for a in range(n):
            out[a] = ((out[a] + dirs[other, a]) - dot * (vec[a] / scale)) / pn
    elif dist == 0.0 and an > _TANGENT_EPS:
        for a in range(n):
            out[a] = (out[a] + dirs[other, a]) / an


@njit(cache=True, inline="always")
def _tables(table, floats, ints, pairs):
    """The polyline's tables, views into the packed arrays (row slices: no copy, no reshape)."""
    nseg = ints[_H_NSEG]
    n_node = ints[_H_NNODE]
    seg_data = table[ints[_R_SEG]:ints[_R_SEG] + nseg + 1]
    node_box = table[ints[_R_BOX]:ints[_R_BOX] + n_node]
    node_capsule = table[ints[_R_CAPSULE]:ints[_R_CAPSULE] + n_node]
    dirs = table[ints[_R_DIRS]:ints[_R_DIRS] + nseg]
    node_right = ints[ints[_I_RIGHT]:ints[_I_RIGHT] + n_node]
    node_segments = pairs[ints[_S_SEGS]:ints[_S_SEGS] + n_node]
    grid_f = floats[ints[_F_GRID]:ints[_F_GRID] + ints[_F_GRID_LEN]]
    grid_i = ints[ints[_I_GRID]:ints[_I_GRID] + ints[_I_GRID_LEN]]
    lanes = floats[ints[_F_LANES]:ints[_F_LANES] + ints[_F_LANES_LEN]]
    return (seg_data, node_box, node_capsule, dirs, node_right, node_segments, grid_f, grid_i,
            lanes)


@njit(cache=True, error_model="numpy")
def _fields(r0, r1, points, table, ints, seg_data, dirs, out_seg, out_u, vel, vec, tan,
            dim_tag):
    """The field (3.30) of the queries ``[r0, r1)`` from their closest points into ``vel``;
    returns the number of end ties of an open polyline (:data:`_END_TIE`).

    ``vec`` and ``tan`` are ``n``-float scratch; ``points`` and ``vel`` may have more columns
    than they use; ``dim_tag`` holds ``n`` zeros (the dimension as a compile-time constant).
    """
    n = len(dim_tag)
    nseg = ints[_H_NSEG]
    closed = ints[_H_CLOSED] != 0
    prm = table[ints[_R_PARAMS]]
    code = ints[_H_CODE]
    ramp = ints[_H_RAMP] != 0
    sign = prm[_P_SIGN]
    len_col = 2 * n + 1
    ties = 0
    for q in range(r0, r1):
        seg = out_seg[q]
        u = out_u[q]
        # The point as the numpy record builds it: vertex + (u * length) * direction.
        ell = u * seg_data[seg, len_col]
        d2 = 0.0
        for a in range(n):
            v = points[q, a] - (seg_data[seg, a] + ell * dirs[seg, a])
            vec[a] = v
            d2 += v * v
        dist = math.sqrt(d2)
        _tangent(seg, u, vec, dist, nseg, closed, seg_data, dirs, tan)
        weight = 1.0
        at_final = False
        if not closed:
            s = seg_data[seg, len_col + 1] + ell
            at_final = abs(s - prm[_P_S_FINAL]) <= prm[_P_END_TOL]
            if at_final:
                first = 0 if sign > 0.0 else nseg     # the vertex row of the first end
                d2f = 0.0
                for a in range(n):
                    w = points[q, a] - seg_data[first, a]
                    d2f += w * w
                if math.sqrt(d2f) <= dist * (1.0 + _TIE_RSLACK) + _TIE_ASLACK * abs(
                        seg_data[nseg, len_col + 1]):
                    ties += 1
            if ramp:
                x = 1.0
                near = s > prm[_P_S_RAMP] if sign > 0.0 else s < prm[_P_S_RAMP]
                if near:
                    x = min(max(abs(prm[_P_S_FINAL] - s) / prm[_P_STOP], 0.0), 1.0)
                if at_final:
                    x = 0.0
                weight = x * (2.0 - x)
        static_phi(vec, tan, sign, code, prm[_P_GAIN], prm[_P_SPEED], weight, at_final, vel[q])
    return ties


@njit(cache=True, error_model="numpy")
def _tree_rows(points, seg_data, closed, node_box, node_right, node_segments, node_capsule,
               depth, dim_tag, rtol, atol, grid_f, grid_i, seg, u):
    """The tree search for the queries of a block that the grid left to it (``seg < 0``):
    all of them in one pass when none was served (no grid: each query warm-started from the
    previous one), one by one through one-row outputs otherwise (outside the grid: rare).

    A function of its own, called only when needed: inlined into :func:`_block`, the mere
    presence of this code slowed the grid path by 5-15 %.
    """
    m = points.shape[0]
    no_window = node_right[:0]
    n_left = 0
    for q in range(m):
        n_left += seg[q] < 0
    if n_left == m:
        _, _, o_dist, o_nmin, o_cseg, o_cu = _segments.outputs(m, 1)
        _segments.search(0, m, points, seg_data, closed, node_box, node_right, node_segments,
                         node_capsule, depth, dim_tag, False, no_window, no_window, rtol, atol,
                         seg, u, o_dist, o_nmin, o_cseg, o_cu, grid_f, grid_i)
        return
    o_seg, o_u, o_dist, o_nmin, o_cseg, o_cu = _segments.outputs(1, 1)
    for q in range(m):
        if seg[q] < 0:
            _segments.search(0, 1, points[q:q + 1], seg_data, closed, node_box, node_right,
                             node_segments, node_capsule, depth, dim_tag, False, no_window,
                             no_window, rtol, atol, o_seg, o_u, o_dist, o_nmin, o_cseg, o_cu,
                             grid_f, grid_i)
            seg[q] = o_seg[0]
            u[q] = o_u[0]


@njit(cache=True, error_model="numpy")
def _block(r0, r1, points, table, floats, ints, pairs, dim_tag, out):
    """The closest points and the field of the queries ``[r0, r1)`` of a batch; returns the
    number of end ties (:func:`_fields`).

    The block's closest points live in arrays of its own size (small: a batch allocates
    nothing of its size but the velocities). The grid's nearest-only search serves what it
    can; the tree the rest (:func:`_tree_rows`).
    """
    (seg_data, node_box, node_capsule, dirs, node_right, node_segments, grid_f, grid_i,
     lanes) = _tables(table, floats, ints, pairs)
    prm = table[ints[_R_PARAMS]]
    closed = ints[_H_CLOSED] != 0
    n = len(dim_tag)
    pts = points[r0:r1]
    m = r1 - r0
    rtol = prm[_P_RTOL]
    atol = prm[_P_ATOL]
    # The nearest-only search's scratch, then the field's.
    scratch = np.empty(2 * n + 2 * _segments.LANES)
    seg = np.empty(m, dtype=np.int64)
    u = np.empty(m)
    # Plain arguments (not literals) so that every caller shares one specialization.
    _segments.nearest_rows(np.int64(0), m, pts, seg_data, closed, node_capsule, node_segments,
                           lanes, dim_tag, rtol, atol, grid_f, grid_i, scratch, seg, u)
    for q in range(m):
        if seg[q] < 0:
            _tree_rows(pts, seg_data, closed, node_box, node_right, node_segments, node_capsule,
                       ints[_H_DEPTH], dim_tag, rtol, atol, grid_f, grid_i, seg, u)
            break
    return _fields(np.int64(0), m, pts, table, ints, seg_data, dirs, seg, u, out[r0:r1],
                   scratch[:n], scratch[n:2 * n], dim_tag)


@njit(cache=True, inline="always")
def _one_scratch(table, floats, ints, pairs):
    """The one-point kernel's scratch, views into the packed arrays: the query point, the
    velocity, the segment and position of the closest point, the nearest-only search's float
    work (``n + 2 LANES``; its first ``2 n`` also the field's), then what only the tree search
    uses (distance, number of minimizers, candidates, float and int work)."""
    o = ints[_R_POINT]
    points = table[o:o + 1]
    o = ints[_R_VEL]
    vel = table[o:o + 1]
    o = ints[_I_OUT]
    seg = ints[o:o + 1]
    nmin = ints[o + 1:o + 2]
    o = ints[_F_OUT]
    u = floats[o:o + 1]
    dist = floats[o + 1:o + 2]
    o = ints[_F_WORK]
    n_tree = ints[_F_WORK_LEN] - 2 * ints[_H_DIM] - 2 * _segments.LANES
    work_tree = floats[o:o + n_tree]
    work_near = floats[o + n_tree:o + ints[_F_WORK_LEN]]
    o = ints[_R_CU]
    cu = table[o:o + 1]
    o = ints[_S_OUT]
    cseg = pairs[o:o + 1]
    o = ints[_I_WORK]
    work_i = ints[o:o + ints[_I_WORK_LEN]]
    o = ints[_S_WORK]
    work_rows = pairs[o:o + ints[_S_WORK_LEN]]
    return points, vel, seg, u, work_near, dist, nmin, cseg, cu, work_tree, work_i, work_rows


@njit(cache=True, error_model="numpy")
def _one_tree(handle, dim_tag):
    """The tree search of the one-point kernel's query, from its scratch into its scratch.

    Out of line, like :func:`_tree_rows`: it serves only queries outside the grid and
    polylines without one, and inlined it slowed the grid path.
    """
    table, floats, ints, pairs = _arrays(handle)
    points, vel, seg, u, _, dist, nmin, cseg, cu, work_tree, work_i, work_rows = _one_scratch(
        table, floats, ints, pairs)
    (seg_data, node_box, node_capsule, dirs, node_right, node_segments, grid_f, grid_i,
     lanes) = _tables(table, floats, ints, pairs)
    prm = table[ints[_R_PARAMS]]
    # The batches' search (the same compiled specialization as theirs, with scratch of its
    # own: a few allocations on this rare path rather than a second compilation).
    _segments.search(0, 1, points, seg_data, ints[_H_CLOSED] != 0, node_box, node_right,
                     node_segments, node_capsule, ints[_H_DEPTH], dim_tag, False, work_i[:0],
                     work_i[:0], prm[_P_RTOL], prm[_P_ATOL], seg, u, dist, nmin, cseg, cu,
                     grid_f, grid_i)


@njit(cache=True, error_model="numpy", inline="always")
def _one_closest(x, handle, dim_tag):
    """The closest point of ``x`` with its count of minimizers (:func:`_one_tree`, as
    ``Polyline.closest``), for the one-point record and Jacobian: ``(seg_data, dirs, segment,
    u, minimizers, work)``, ``work`` the one-point float scratch (``2 n`` values free)."""
    table, floats, ints, pairs = _arrays(handle)
    points, _, seg, u, work, _, nmin = _one_scratch(table, floats, ints, pairs)[:7]
    for a in range(len(dim_tag)):
        points[0, a] = x[a]
    tables = _tables(table, floats, ints, pairs)
    seg_data, dirs = tables[0], tables[3]
    _one_tree(handle, dim_tag)
    return seg_data, dirs, seg[0], u[0], nmin[0], work


#: Signatures of the kernels: the only argument types they accept (any other raises
#: TypeError instead of compiling a new specialization), checked by numba's dispatch.
_SIG_ONE = "int64(float64[::1], int64[::1], float64[::1])"
_SIG_BATCH = ("int64(float64[:, ::1], float64[:, ::1], float64[::1], int64[::1], "
              "int64[:, ::1], float64[:, ::1])")


def _make_kernels(dim_tag: tuple[int, ...]) -> dict[str, Any]:
    """The one-point and serial kernels of polylines for the dimension ``len(dim_tag)``, as
    Python functions (:func:`_kernel` compiles them)."""

    def one(x, handle, out):
        """The field at one point ``x`` into ``out``; returns a status code."""
        n = x.shape[0]
        for a in range(n):
            if not abs(x[a]) <= MAX_COORDINATE:
                return _NOT_FINITE
        table, floats, ints, pairs = _arrays(handle)
        points, vel, seg, u, work = _one_scratch(table, floats, ints, pairs)[:5]
        for a in range(n):
            points[0, a] = x[a]
        (seg_data, node_box, node_capsule, dirs, node_right, node_segments, grid_f, grid_i,
         lanes) = _tables(table, floats, ints, pairs)
        prm = table[ints[_R_PARAMS]]
        closed = ints[_H_CLOSED] != 0
        _segments.nearest_rows(np.int64(0), np.int64(1), points, seg_data, closed,
                               node_capsule, node_segments, lanes, dim_tag, prm[_P_RTOL],
                               prm[_P_ATOL], grid_f, grid_i, work, seg, u)
        if seg[0] < 0:  # outside the grid (or none): the tree
            _one_tree(handle, dim_tag)
        if _fields(np.int64(0), np.int64(1), points, table, ints, seg_data, dirs, seg, u, vel,
                   work[:n], work[n:2 * n], dim_tag) > 0:
            return _END_TIE
        for a in range(n):
            out[a] = vel[0, a]
        return _OK

    def serial(points, table, floats, ints, pairs, out):
        """The field at a batch of points, on the calling thread; returns a status code."""
        m = points.shape[0]
        if not _finite_rows(points):
            return _NOT_FINITE
        if _block(0, m, points, table, floats, ints, pairs, dim_tag, out) > 0:
            return _END_TIE
        return _OK

    return {"one": one, "serial": serial}


#: Dimensions with compiled kernels; each kernel is compiled (or loaded from numba's cache)
#: when a field of that dimension first calls it, not at import.
_DIMS = (2, 3)
_KERNELS: dict[tuple[str, int, str], Any] = {}

#: Signature and options of each kernel of a family. The serial kernel releases the GIL: a
#: large batch runs it on blocks on threads (:meth:`_Compiled.velocity_batch`).
_KERNEL_SIGS = {"one": (_SIG_ONE, {}), "serial": (_SIG_BATCH, {"nogil": True})}


def _kernel(kind: str, dim: int, which: str) -> Any:
    """The kernel ``which`` (``"one"`` or ``"serial"``) of a family (a key of
    :data:`_MAKERS`) for dimension ``dim``, compiled on first use: with its explicit signature
    numba compiles it when decorated, so only what a process calls is decorated."""
    key = (kind, dim, which)
    if key not in _KERNELS:
        sig, options = _KERNEL_SIGS[which]
        fn = _MAKERS[kind]((0,) * dim)[which]
        _KERNELS[key] = njit(sig, cache=True, error_model="numpy", **options)(fn)
    return _KERNELS[key]


@njit(cache=True, error_model="numpy", inline="always")
def _named_closest(x, table, floats, ints, pairs, dim_tag, code, prm, tape):
    """``(s*, unique)`` of :func:`closest_global` at ``x`` from the packed tables of a static
    closed named or formula curve (shared by its velocity, Jacobian and record kernels)."""
    nseg = ints[_N_NSEG]
    n_node = ints[_N_NNODE]
    seg_data = table[ints[_N_SEG]:ints[_N_SEG] + nseg + 1]
    node_box = table[ints[_N_BOX]:ints[_N_BOX] + n_node]
    node_capsule = table[ints[_N_CAPSULE]:ints[_N_CAPSULE] + n_node]
    node_right = ints[ints[_N_RIGHT]:ints[_N_RIGHT] + n_node]
    grid_i = ints[ints[_N_GRID_I]:ints[_N_GRID_I] + ints[_N_GRID_I_LEN]]
    s_grid = floats[ints[_N_SGRID]:ints[_N_SGRID] + ints[_N_SGRID_LEN]]
    grid_f = floats[ints[_N_GRID_F]:ints[_N_GRID_F] + ints[_N_GRID_F_LEN]]
    return closest_global(x, code, prm, floats[_Q_S0], floats[_Q_SPAN], floats[_Q_DS], s_grid,
                          seg_data, node_box, node_right, pairs, node_capsule, ints[_N_DEPTH],
                          grid_f, grid_i, dim_tag, floats[_Q_RTOL], floats[_Q_ATOL],
                          floats[_Q_URTOL], floats[_Q_DATOL], ints[_N_NCAND], tape)


@njit(cache=True, error_model="numpy", inline="always")
def _named_velocity(x, table, floats, ints, pairs, dim_tag, buf, vec, tan, out, views):
    """The field of a named curve at one point ``x`` into ``out`` (:func:`named_field` with
    the parameter of :func:`closest_global`); ``views`` gives the tape argument
    (:func:`vfnav.curves._kernels.no_tape` or :func:`~vfnav.curves._kernels.tape_views`)."""
    code = ints[_N_CODE]
    prm = floats[ints[_N_PRM]:ints[_N_PRM] + ints[_N_PRM_LEN]]
    s0 = floats[_Q_S0]
    span = floats[_Q_SPAN]
    tape = views(code, prm)
    s, unique = _named_closest(x, table, floats, ints, pairs, dim_tag, code, prm, tape)
    named_field(x, s, code, prm, s0, span, floats[_Q_SIGN], ints[_N_GAIN], floats[_Q_GAIN],
                floats[_Q_SPEED], buf, vec, tan, out, tape)


@njit(cache=True, error_model="numpy", inline="always")
def _named_block(r0, r1, points, table, floats, ints, pairs, dim_tag, out, views):
    """The field of a named curve at the points ``[r0, r1)`` of a batch, with one scratch."""
    n = len(dim_tag)
    buf = np.empty((3, n))
    vec = np.empty(n)
    tan = np.empty(n)
    for q in range(r0, r1):
        _named_velocity(points[q], table, floats, ints, pairs, dim_tag, buf, vec, tan, out[q],
                        views)


def _make_named_kernels(dim_tag: tuple[int, ...]) -> dict[str, Any]:
    """The one-point and serial kernels of named curves for ``len(dim_tag)``.

    They name their tape argument (:func:`vfnav.curves._kernels.no_tape`) as a global: a
    function held in a closure variable would make numba's cache key differ in every process
    (a recompile per process), so :func:`_make_tape_kernels` is the same wrapper text with
    ``tape_views``.
    """
    n = len(dim_tag)

    def one(x, handle, out):
        """The field at one point ``x`` into ``out``; returns a status code."""
        for a in range(n):
            if not abs(x[a]) <= MAX_COORDINATE:
                return _NOT_FINITE
        table, floats, ints, pairs = _arrays(handle)
        buf = np.empty((3, n))
        vec = np.empty(n)
        tan = np.empty(n)
        _named_velocity(x, table, floats, ints, pairs, dim_tag, buf, vec, tan, out, no_tape)
        return _OK

    def serial(points, table, floats, ints, pairs, out):
        """The field at a batch of points, on the calling thread; returns a status code."""
        if not _finite_rows(points):
            return _NOT_FINITE
        _named_block(0, points.shape[0], points, table, floats, ints, pairs, dim_tag, out,
                     no_tape)
        return _OK

    return {"one": one, "serial": serial}


def _make_tape_kernels(dim_tag: tuple[int, ...]) -> dict[str, Any]:
    """The kernels of static closed formula curves: :func:`_make_named_kernels` with the tape
    interpreter (:func:`vfnav.curves._kernels.tape_views` as the tape argument)."""
    n = len(dim_tag)

    def one(x, handle, out):
        """The field at one point ``x`` into ``out``; returns a status code."""
        for a in range(n):
            if not abs(x[a]) <= MAX_COORDINATE:
                return _NOT_FINITE
        table, floats, ints, pairs = _arrays(handle)
        buf = np.empty((3, n))
        vec = np.empty(n)
        tan = np.empty(n)
        _named_velocity(x, table, floats, ints, pairs, dim_tag, buf, vec, tan, out, tape_views)
        return _OK

    def serial(points, table, floats, ints, pairs, out):
        """The field at a batch of points, on the calling thread; returns a status code."""
        if not _finite_rows(points):
            return _NOT_FINITE
        _named_block(0, points.shape[0], points, table, floats, ints, pairs, dim_tag, out,
                     tape_views)
        return _OK

    return {"one": one, "serial": serial}


#: The kernel families, by :attr:`_Compiled._KIND`.
_MAKERS = {"polyline": _make_kernels, "named": _make_named_kernels,
           "tape": _make_tape_kernels}


# ------------------------------------------------------------------------ compiled Jacobians
# dPhi/dx of the static fields above, for one point or a batch (serially), compiled on the
# first ``jacobian`` call of a field (not with the velocity kernels). They use the one-point
# scratch of the velocity kernels, so they run on the calling thread, holding the GIL.

#: Column of the polyline parameters' row holding the corner radius r_c of the vertex
#: branch's Jacobian (:meth:`vfnav.VectorField._polyline_branch`).
_P_CORNER = 9

_SIG_JAC_ONE = "int64(float64[::1], int64[::1], float64[:, ::1])"
_SIG_JAC_BATCH = "int64(float64[:, ::1], int64[::1], float64[:, :, ::1])"


@njit(cache=True, error_model="numpy", inline="always")
def _polyline_jacobian(x, seg, u, table, ints, seg_data, dirs, vec, tan, dim_tag, J):
    """``dPhi/dx`` of a static closed polyline's field at ``x`` on the branch of its closest
    point ``(seg, u)``: the numpy ``VectorField._polyline_branch`` and ``_analytic`` (Lemma 3
    with ``r'' = 0`` inside a segment; at a vertex ``dD/dx = I`` and the rounded corner's
    tangent (3.13) turning at ``1 / max(|D|, r_c)``), through (3.30) with ``eta = v_r``."""
    n = len(dim_tag)
    nseg = ints[_H_NSEG]
    prm = table[ints[_R_PARAMS]]
    code = ints[_H_CODE]
    gparam = prm[_P_GAIN]
    speed = prm[_P_SPEED]
    sign = prm[_P_SIGN]
    len_col = 2 * n + 1
    length = seg_data[seg, len_col]
    ell = u * length
    d2 = 0.0
    for a in range(n):
        v = x[a] - (seg_data[seg, a] + ell * dirs[seg, a])
        vec[a] = v
        d2 += v * v
    D = math.sqrt(d2)
    # A closest point within the numpy path's end tolerance of a vertex is that vertex.
    tol = prm[_P_END_TOL]
    at_start = ell <= tol
    at_end = ell >= length - tol
    vertex = at_start or at_end
    _tangent(seg, u, vec, D, nseg, True, seg_data, dirs, tan)   # the record's tangent
    pos = D > 0.0
    Dsafe = D if pos else 1.0
    G = gain_value(code, gparam, D)
    H = math.sqrt(max(1.0 - G * G, 0.0))
    r2 = 0.0
    for a in range(n):
        r = -G * (vec[a] / Dsafe) + H * (sign * tan[a])
        r2 += r * r
    nrm = math.sqrt(r2)
    if not nrm > 0.0:
        nrm = 1.0
    G_D = gain_slope(code, gparam, D)
    g_over_d = G / Dsafe if pos else gain_slope(code, gparam, 0.0)
    # J first holds dD/dx (the distance vector's Jacobian): I - d d^T in a segment, I at a
    # vertex; each column is replaced by dPhi/dx_j once used.
    for i in range(n):
        for j in range(n):
            J[i, j] = (1.0 if i == j else 0.0) - (0.0 if vertex else dirs[seg, i] * dirs[seg, j])
    turning = vertex and pos
    if turning:
        other = (seg - 1) % nseg if at_start else (seg + 1) % nseg
        r_c = max(D, prm[_P_CORNER])
        an = 0.0
        for a in range(n):
            an += (dirs[seg, a] + dirs[other, a]) * (vec[a] / D)
        p2 = 0.0
        for a in range(n):
            pr = (dirs[seg, a] + dirs[other, a]) - an * (vec[a] / D)
            p2 += pr * pr
        pn = math.sqrt(p2)
    for j in range(n):
        dD = 0.0
        for i in range(n):
            dD += (vec[i] / Dsafe) * J[i, j]
        dG = G_D * dD
        dH = -(G / H) * dG if H > 0.0 else 0.0
        # The column j of dT0/dx at a vertex: (I - T T^T) dP/dx_j / |P|, with
        # dP/dx_j = -(n (a . dn_j) + (a . n) dn_j) and dn_j = (e_j - n n_j) / r_c.
        adn = 0.0
        tdp = 0.0
        if turning:
            for a in range(n):
                dn = ((1.0 if a == j else 0.0) - (vec[a] / D) * (vec[j] / D)) / r_c
                adn += (dirs[seg, a] + dirs[other, a]) * dn
            for a in range(n):
                dn = ((1.0 if a == j else 0.0) - (vec[a] / D) * (vec[j] / D)) / r_c
                tdp += tan[a] * (-((vec[a] / D) * adn + an * dn))
        for i in range(n):
            dT = 0.0
            if turning:
                dn = ((1.0 if i == j else 0.0) - (vec[i] / D) * (vec[j] / D)) / r_c
                dP = -((vec[i] / D) * adn + an * dn)
                dT = sign * (dP - tan[i] * tdp) / pn
            dDv = J[i, j]
            dC = -(g_over_d * dDv + (vec[i] / Dsafe) * (dG - g_over_d * dD))
            dTr = (sign * tan[i]) * dH + H * dT
            # Column j of dD/dx is read above before it is overwritten; the later columns
            # still hold theirs.
            J[i, j] = speed * ((dC + dTr) / nrm)
    return _OK


@njit(cache=True, error_model="numpy")
def _polyline_jacobian_one(x, handle, J, dim_tag):
    """The closest point of ``x`` with its count of minimizers (the record's tree search,
    :func:`_one_tree`, into the one-point scratch) and :func:`_polyline_jacobian` there; zero
    where the closest point is not unique, as ``VectorField.jacobian`` (the field jumps
    between the minimizers' fields there).

    Compiled on its own, not inlined into the one-point and batch kernels that both call it:
    numba's IR inlining would type its body (the search and the Jacobian, about 16 s) once in
    each; the call costs the arrays' reference counts, small beside the search."""
    table, floats, ints, pairs = _arrays(handle)
    seg_data, dirs, k, u_k, nmin, work = _one_closest(x, handle, dim_tag)
    n = len(dim_tag)
    status = _polyline_jacobian(x, k, u_k, table, ints, seg_data, dirs, work[:n],
                                work[n:2 * n], dim_tag, J)
    if nmin > 1:
        for i in range(n):
            for j in range(n):
                J[i, j] = 0.0
    return status


@njit(cache=True, error_model="numpy", inline="always")
def _named_jacobian_one(x, handle, J, dim_tag, views):
    """``dPhi/dx`` of a static closed named or formula curve's field at ``x``: the closest
    parameter of :func:`closest_global` and :func:`static_jacobian` (Lemma 3, (3.15)-(3.18))
    with ``r'`` and ``r''`` there."""
    table, floats, ints, pairs = _arrays(handle)
    n = len(dim_tag)
    code = ints[_N_CODE]
    prm = floats[ints[_N_PRM]:ints[_N_PRM] + ints[_N_PRM_LEN]]
    s0 = floats[_Q_S0]
    span = floats[_Q_SPAN]
    tape = views(code, prm)
    s, unique = _named_closest(x, table, floats, ints, pairs, dim_tag, code, prm, tape)
    buf = np.empty((3, n))
    _derivatives(code, wrap_closed(s, s0, span), prm, tape, np.int64(2), buf)
    vec = np.empty(n)
    for i in range(n):
        vec[i] = x[i] - buf[0, i]
    static_jacobian(vec, buf[1], buf[2], floats[_Q_SIGN], ints[_N_GAIN], floats[_Q_GAIN],
                    floats[_Q_SPEED], J)
    if not unique:       # several closest points: no feed-forward (VectorField.jacobian)
        for i in range(n):
            for j in range(n):
                J[i, j] = 0.0
    return _OK


@njit(cache=True, error_model="numpy")
def _named_jacobian_plain(x, handle, J, dim_tag):
    """:func:`_named_jacobian_one` of a named curve, compiled on its own for the one-point and
    batch kernels (as :func:`_polyline_jacobian_one`). The tape argument is named here, as a
    global: passed to a function compiled apart, a compiled function is a runtime value that
    numba cannot cache."""
    return _named_jacobian_one(x, handle, J, dim_tag, no_tape)


@njit(cache=True, error_model="numpy")
def _tape_jacobian_plain(x, handle, J, dim_tag):
    """:func:`_named_jacobian_plain` of a formula curve (the tape interpreter)."""
    return _named_jacobian_one(x, handle, J, dim_tag, tape_views)


def _make_polyline_jacobians(dim_tag: tuple[int, ...]) -> tuple[Any, Any]:
    """The one-point and (serial) batch Jacobian kernels of closed polylines."""
    n = len(dim_tag)

    @njit(_SIG_JAC_ONE, cache=True, error_model="numpy")
    def one(x, handle, J):
        """``dPhi/dx`` at one point into ``J``; returns a status code."""
        for a in range(n):
            if not abs(x[a]) <= MAX_COORDINATE:
                return _NOT_FINITE
        return _polyline_jacobian_one(x, handle, J, dim_tag)

    @njit(_SIG_JAC_BATCH, cache=True, error_model="numpy")
    def batch(points, handle, J):
        """``dPhi/dx`` at each point into ``J[q]``; returns a status code."""
        if not _finite_rows(points):
            return _NOT_FINITE
        for q in range(points.shape[0]):
            _polyline_jacobian_one(points[q], handle, J[q], dim_tag)
        return _OK

    return one, batch


def _make_named_jacobians(dim_tag: tuple[int, ...]) -> tuple[Any, Any]:
    """The one-point and (serial) batch Jacobian kernels of static closed named curves
    (the tape argument named as a global, as in :func:`_make_named_kernels`).

    The named and tape makers differ only in that global: one maker taking it as a parameter
    would make the kernels closures over a compiled function, which numba's cache keys by a
    random id (they would compile again in every process; ``tests/test_compile_once.py``)."""
    n = len(dim_tag)

    @njit(_SIG_JAC_ONE, cache=True, error_model="numpy")
    def one(x, handle, J):
        """``dPhi/dx`` at one point into ``J``; returns a status code."""
        for a in range(n):
            if not abs(x[a]) <= MAX_COORDINATE:
                return _NOT_FINITE
        return _named_jacobian_plain(x, handle, J, dim_tag)

    @njit(_SIG_JAC_BATCH, cache=True, error_model="numpy")
    def batch(points, handle, J):
        """``dPhi/dx`` at each point into ``J[q]``; returns a status code."""
        if not _finite_rows(points):
            return _NOT_FINITE
        for q in range(points.shape[0]):
            _named_jacobian_plain(points[q], handle, J[q], dim_tag)
        return _OK

    return one, batch


def _make_tape_jacobians(dim_tag: tuple[int, ...]) -> tuple[Any, Any]:
    """:func:`_make_named_jacobians` with the tape interpreter (static closed formula
    curves)."""
    n = len(dim_tag)

    @njit(_SIG_JAC_ONE, cache=True, error_model="numpy")
    def one(x, handle, J):
        """``dPhi/dx`` at one point into ``J``; returns a status code."""
        for a in range(n):
            if not abs(x[a]) <= MAX_COORDINATE:
                return _NOT_FINITE
        return _tape_jacobian_plain(x, handle, J, dim_tag)

    @njit(_SIG_JAC_BATCH, cache=True, error_model="numpy")
    def batch(points, handle, J):
        """``dPhi/dx`` at each point into ``J[q]``; returns a status code."""
        if not _finite_rows(points):
            return _NOT_FINITE
        for q in range(points.shape[0]):
            _tape_jacobian_plain(points[q], handle, J[q], dim_tag)
        return _OK

    return one, batch


_JACOBIAN_MAKERS = {"polyline": _make_polyline_jacobians, "named": _make_named_jacobians,
                    "tape": _make_tape_jacobians}
_JACOBIANS: dict[tuple[str, int], tuple[Any, Any]] = {}


def jacobian_kernels(kernel: _Compiled, corner_radius: float) -> tuple[Any, Any] | None:
    """The one-point and batch Jacobian kernels of a field's compiled kernel, compiled (or
    loaded from numba's cache) on first use; None where they do not apply (an open
    polyline: its stop ramp and ends take the numpy path). Called as ``one(x, handle, J)``
    and ``batch(points, handle, J)`` with the kernel's :attr:`_Compiled.handle`.
    ``corner_radius`` is a polyline's ``r_c`` (:meth:`vfnav.VectorField._polyline_branch`).
    """
    if isinstance(kernel, PolylineKernel):
        if not kernel.closed:
            return None
        kernel.table[kernel.ints[_R_PARAMS], _P_CORNER] = corner_radius
    kernel._ready()
    key = (kernel._KIND, kernel.dim)
    if key not in _JACOBIANS:
        _JACOBIANS[key] = _JACOBIAN_MAKERS[kernel._KIND]((0,) * kernel.dim)
    return _JACOBIANS[key]


# -------------------------------------------------------------------- compiled records
# The record of :meth:`vfnav.VectorField.evaluate` at one point of a static closed polyline,
# named or formula curve, into one float buffer (layout below), compiled on the first
# ``evaluate`` call of such a field.

#: Layout of a record buffer of dimension n: velocity, distance vector, closest point,
#: tangent (direction of travel), convergent and traversal parts (n each), then the
#: distance, s*, G, uniqueness (1 or 0) and eta.
(_REC_VEL, _REC_VEC, _REC_POINT, _REC_TAN, _REC_CONV, _REC_TRAV) = range(6)
(_REC_D, _REC_S, _REC_G, _REC_UNIQUE, _REC_ETA, _REC_SCALARS) = range(6)


def record_size(dim: int) -> int:
    """Length of a record buffer of dimension ``dim``."""
    return 6 * dim + _REC_SCALARS


_SIG_REC_ONE = "int64(float64[::1], int64[::1], float64[::1])"


@njit(cache=True, error_model="numpy", inline="always")
def _record_parts(x, vec, tan, sign, code, param, speed, out, n):
    """Fill the record's vector parts from the distance vector and unit tangent (the curve's
    direction): :func:`static_parts` ((3.24), (3.25), eta = v_r), the velocity (3.30) as their
    sum, the closest point and the tangent of travel."""
    conv = out[_REC_CONV * n:(_REC_CONV + 1) * n]
    trav = out[_REC_TRAV * n:(_REC_TRAV + 1) * n]
    G = static_parts(vec, tan, sign, code, param, speed, conv, trav)
    d2 = 0.0
    for a in range(n):
        out[_REC_VEL * n + a] = conv[a] + trav[a] + 0.0     # + Phi_T = 0, as numpy adds it
        out[_REC_VEC * n + a] = vec[a]
        out[_REC_POINT * n + a] = x[a] - vec[a]
        out[_REC_TAN * n + a] = sign * tan[a]
        d2 += vec[a] * vec[a]
    o = 6 * n
    out[o + _REC_D] = math.sqrt(d2)
    out[o + _REC_G] = G
    out[o + _REC_ETA] = speed


@njit(cache=True, error_model="numpy", inline="always")
def _polyline_record_one(x, handle, out, dim_tag):
    """The record of a closed polyline's field at ``x``: the tree search with uniqueness
    (as ``Polyline.closest``), the record's point, s and tangent (as ``Polyline._record``)."""
    table, floats, ints, pairs = _arrays(handle)
    seg_data, dirs, k, u_k, nmin, work = _one_closest(x, handle, dim_tag)
    n = len(dim_tag)
    prm = table[ints[_R_PARAMS]]
    len_col = 2 * n + 1
    length = seg_data[k, len_col]
    ell = u_k * length
    vec = work[:n]
    tan = work[n:2 * n]
    d2 = 0.0
    for a in range(n):
        v = x[a] - (seg_data[k, a] + ell * dirs[k, a])
        vec[a] = v
        d2 += v * v
    _tangent(k, u_k, vec, math.sqrt(d2), ints[_H_NSEG], True, seg_data, dirs, tan)
    _record_parts(x, vec, tan, prm[_P_SIGN], ints[_H_CODE], prm[_P_GAIN], prm[_P_SPEED], out,
                  n)
    # The point as the numpy record builds it (vertex + (u length) direction), not x - D.
    for a in range(n):
        out[_REC_POINT * n + a] = seg_data[k, a] + ell * dirs[k, a]
    s = seg_data[k, len_col + 1] + ell
    total = seg_data[ints[_H_NSEG], len_col + 1]
    out[6 * n + _REC_S] = s - total if s >= total else s
    out[6 * n + _REC_UNIQUE] = 1.0 if nmin <= 1 else 0.0
    return _OK


@njit(cache=True, error_model="numpy", inline="always")
def _named_record_one(x, handle, out, dim_tag, views):
    """The record of a static closed named or formula curve's field at ``x``: the closest
    parameter and uniqueness of :func:`closest_global`, the point ``r(s*)``."""
    table, floats, ints, pairs = _arrays(handle)
    n = len(dim_tag)
    code = ints[_N_CODE]
    prm = floats[ints[_N_PRM]:ints[_N_PRM] + ints[_N_PRM_LEN]]
    s0 = floats[_Q_S0]
    span = floats[_Q_SPAN]
    tape = views(code, prm)
    s, unique = _named_closest(x, table, floats, ints, pairs, dim_tag, code, prm, tape)
    buf = np.empty((3, n))
    _derivatives(code, wrap_closed(s, s0, span), prm, tape, np.int64(1), buf)
    vec = np.empty(n)
    tan = np.empty(n)
    sp2 = 0.0
    for i in range(n):
        vec[i] = x[i] - buf[0, i]
        sp2 += buf[1, i] * buf[1, i]
    sp = math.sqrt(sp2)
    for i in range(n):
        tan[i] = buf[1, i] / sp
    _record_parts(x, vec, tan, floats[_Q_SIGN], ints[_N_GAIN], floats[_Q_GAIN],
                  floats[_Q_SPEED], out, n)
    for i in range(n):
        out[_REC_POINT * n + i] = buf[0, i]
    out[6 * n + _REC_S] = s
    out[6 * n + _REC_UNIQUE] = 1.0 if unique else 0.0
    return _OK


def _make_polyline_record(dim_tag: tuple[int, ...]) -> Any:
    """The one-point record kernel of closed polylines."""
    n = len(dim_tag)

    @njit(_SIG_REC_ONE, cache=True, error_model="numpy")
    def one(x, handle, out):
        """The record at one point into ``out``; returns a status code."""
        for a in range(n):
            if not abs(x[a]) <= MAX_COORDINATE:
                return _NOT_FINITE
        return _polyline_record_one(x, handle, out, dim_tag)

    return one


def _make_named_record(dim_tag: tuple[int, ...]) -> Any:
    """The one-point record kernel of static closed named curves."""
    n = len(dim_tag)

    @njit(_SIG_REC_ONE, cache=True, error_model="numpy")
    def one(x, handle, out):
        """The record at one point into ``out``; returns a status code."""
        for a in range(n):
            if not abs(x[a]) <= MAX_COORDINATE:
                return _NOT_FINITE
        return _named_record_one(x, handle, out, dim_tag, no_tape)

    return one


def _make_tape_record(dim_tag: tuple[int, ...]) -> Any:
    """The one-point record kernel of static closed formula curves."""
    n = len(dim_tag)

    @njit(_SIG_REC_ONE, cache=True, error_model="numpy")
    def one(x, handle, out):
        """The record at one point into ``out``; returns a status code."""
        for a in range(n):
            if not abs(x[a]) <= MAX_COORDINATE:
                return _NOT_FINITE
        return _named_record_one(x, handle, out, dim_tag, tape_views)

    return one


_RECORD_MAKERS = {"polyline": _make_polyline_record, "named": _make_named_record,
                  "tape": _make_tape_record}
_RECORDS: dict[tuple[str, int], Any] = {}


def record_kernel(kernel: _Compiled) -> Any:
    """The one-point record kernel of a field's compiled kernel, compiled (or loaded from
    numba's cache) on first use, called as ``one(x, handle, out)`` with an ``out`` of
    :func:`record_size` floats; None for an open polyline (the numpy path)."""
    if isinstance(kernel, PolylineKernel) and not kernel.closed:
        return None
    kernel._ready()
    key = (kernel._KIND, kernel.dim)
    if key not in _RECORDS:
        _RECORDS[key] = _RECORD_MAKERS[kernel._KIND]((0,) * kernel.dim)
    return _RECORDS[key]
