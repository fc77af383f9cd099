"""The compiled queries of a field on a closed time-varying named curve (the saddle (5.6)).

:class:`TVKernel` serves :meth:`VectorField.velocity`, :meth:`~VectorField.evaluate`,
:meth:`~VectorField.jacobian`, :meth:`~VectorField.time_derivative` and
:meth:`~VectorField.derivatives` without ``previous``: for each point the global closest point
of :meth:`vfnav.curves.Curve.closest` at ``t`` (:func:`vfnav.curves._kernels.closest_global`
on the dense polyline at ``t``, whose index :func:`vfnav.curves._kernels.tv_index` builds in
compiled code) and the field with its feed-forward and derivatives
(:func:`vfnav.field._kernels.tv_field`), the numpy path's operations. The index of the last
time queried is kept, so that the queries of one time (a controller step, a plot) build it
once.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from .._jit import njit
from ..curves._base import (
    _CANDIDATE_RTOL,
    _DISTANCE_ATOL,
    _KERNEL_CANDIDATES,
    _SAGITTA_SAFETY,
    DEFAULT_UNIQUE_RTOL,
)
from ..curves._kernels import (
    _derivatives,
    closest_global,
    covers_tv,
    pack_named_tv,
    tv_index,
    wrap_closed,
)
from ..curves._segments import DEFAULT_LEAF_SIZE
from ._kernels import TV_SIZE, tv_field

__all__ = ["TVKernel", "tv_kernel", "TV_EXTRA"]

_DIM_TAG = (0, 0, 0)

#: Columns of the per-row scalars of :func:`tv_rows`: s*, distance, unique, speed_ok.
TV_EXTRA = 4

# Layout of the float parameters of :func:`tv_rows`.
(_Q_S0, _Q_SPAN, _Q_DS, _Q_RTOL, _Q_URTOL, _Q_DATOL, _Q_SAFETY, _Q_HS, _Q_HT, _Q_SIGN, _Q_GAIN,
 _Q_SPEED, _Q_STRICT, _Q_SIZE) = range(14)


@njit(cache=True)
def tv_rows(P, code, prm, prm_tp, prm_tm, fq, gcode, n_cand, s_grid, index, want_d, search,
            rec, extra, point, J, dphi):
    """The field records (and with ``want_d`` the Jacobians and dPhi/dt) of the rows of ``P``
    (m, 3) at the time packed in ``prm`` (``prm_tp``, ``prm_tm``: at ``t +- ht``, ``ht`` in
    ``fq``), ``index`` the dense polyline's at that time (:func:`tv_index`).

    ``rec`` (m, TV_SIZE) gets the :func:`tv_field` records, ``extra`` (m, TV_EXTRA) s*, the
    distance, unique and speed_ok (1.0 / 0.0), ``point`` (m, 3) r(s*); where the closest point
    is not unique ``J`` and ``dphi`` are 0 (``VectorField._derivs``). Without ``search`` the
    closest parameters and their uniqueness are given in ``extra``'s first and third columns
    (``VectorField.derivatives_from``). Returns 1 (nothing more computed) at a row that is not
    finite, 2 at a row where a strict field (``fq[_Q_STRICT]`` 1) is outrun by its curve,
    else 0.
    """
    seg_data, node_box, node_right, node_segments, node_capsule, depth, sagitta = index
    atol = 2.0 * fq[_Q_SAFETY] * sagitta + fq[_Q_DATOL]      # Curve._candidate_atol at t
    no_grid_f = np.empty(0)
    no_grid_i = np.empty(0, dtype=np.int64)
    buf = np.empty((1, 3))
    for k in range(P.shape[0]):
        q = P[k]
        for i in range(3):
            if not np.isfinite(q[i]):
                return 1
        if search:
            s, unique = closest_global(q, code, prm, fq[_Q_S0], fq[_Q_SPAN], fq[_Q_DS], s_grid,
                                       seg_data, node_box, node_right, node_segments,
                                       node_capsule, depth, no_grid_f, no_grid_i, _DIM_TAG,
                                       fq[_Q_RTOL], atol, fq[_Q_URTOL], fq[_Q_DATOL], n_cand,
                                       None)
        else:
            s = wrap_closed(extra[k, 0], fq[_Q_S0], fq[_Q_SPAN])
            unique = extra[k, 2] != 0.0
        ok = tv_field(q, s, code, prm, prm_tp, prm_tm, fq[_Q_S0], fq[_Q_SPAN], fq[_Q_HS],
                      fq[_Q_HT], fq[_Q_SIGN], gcode, fq[_Q_GAIN], fq[_Q_SPEED], want_d, rec[k],
                      J[k], dphi[k])
        if not ok and fq[_Q_STRICT] != 0.0:
            return 2
        if want_d and not unique:
            for i in range(3):
                dphi[k, i] = 0.0
                for j in range(3):
                    J[k, i, j] = 0.0
        _derivatives(code, s, prm, None, np.int64(0), buf)      # r(s*)
        d2 = 0.0
        for i in range(3):
            point[k, i] = buf[0, i]
            d2 += rec[k, 3 + i] * rec[k, 3 + i]
        extra[k, 0] = s
        extra[k, 1] = math.sqrt(d2)
        extra[k, 2] = 1.0 if unique else 0.0
        extra[k, 3] = 1.0 if ok else 0.0
    return 0


class TVKernel:
    """A :class:`vfnav.VectorField` of a closed time-varying named curve packed for
    :func:`tv_rows`; the index at the last time queried is kept."""

    def __init__(self, field: Any) -> None:
        from ._field import _FD_PARAM, _FD_TIME

        curve = field.curve
        self.code, self._values = curve.formula
        self.s_grid = np.ascontiguousarray(curve.parameter_grid(curve.samples),
                                           dtype=np.float64)
        s0, s1 = curve.interval
        fq = np.empty(_Q_SIZE)
        fq[_Q_S0], fq[_Q_SPAN] = s0, s1 - s0
        fq[_Q_DS] = curve.grid_step(len(self.s_grid))
        fq[_Q_RTOL], fq[_Q_URTOL] = _CANDIDATE_RTOL, DEFAULT_UNIQUE_RTOL
        fq[_Q_DATOL] = _DISTANCE_ATOL * max(1.0, curve.extent)
        fq[_Q_SAFETY] = _SAGITTA_SAFETY
        fq[_Q_HS] = _FD_PARAM * (s1 - s0)
        fq[_Q_HT] = np.nan                      # per time: _FD_TIME max(1, |t|)
        fq[_Q_SIGN] = -1.0 if field.reverse else 1.0
        fq[_Q_GAIN] = field.gain.kernel[1]
        fq[_Q_SPEED] = field.speed
        fq[_Q_STRICT] = 1.0 if field.strict else 0.0
        self._fd_time = _FD_TIME
        self._fq = fq
        self.gcode = np.int64(field.gain.kernel[0])
        self.n_cand = np.int64(_KERNEL_CANDIDATES)
        self._at: tuple | None = None          # (t, prm, prm_tp, prm_tm, fq, index)

    def __getstate__(self) -> dict:
        """Without the kept index: its packed parameters hold this process's callback
        address (:func:`pack_named_tv` packs them again)."""
        state = self.__dict__.copy()
        state["_at"] = None
        return state

    def _time(self, t: float) -> tuple:
        """The packed parameters and the index at ``t`` (built on the first query at ``t``)."""
        at = self._at
        if at is not None and at[0] == t:
            return at
        ht = self._fd_time * max(1.0, abs(t))
        prm = pack_named_tv(self.code, self._values, t)
        prm_tp = pack_named_tv(self.code, self._values, t + ht)
        prm_tm = pack_named_tv(self.code, self._values, t - ht)
        fq = self._fq.copy()
        fq[_Q_HT] = ht
        index = tv_index(self.code, prm, self.s_grid, fq[_Q_SPAN], np.int64(DEFAULT_LEAF_SIZE))
        at = self._at = (t, prm, prm_tp, prm_tm, fq, index)
        return at

    def query(self, P: np.ndarray, t: float, want_d: bool, s: np.ndarray | None = None,
              unique: np.ndarray | None = None) -> tuple | None:
        """``(rec, extra, point, J, dphi)`` for the points ``P`` (m, 3) at ``t`` (on the given
        closest parameters ``s`` and their ``unique`` flags, without a search, when given), or
        None where a point is not finite or (strict field) the curve outruns the field: the
        numpy path then reports it."""
        _, prm, prm_tp, prm_tm, fq, index = self._time(t)
        m = P.shape[0]
        # C-contiguous outputs: the rows tv_field gets are then laid out as in the quadcopter
        # step, which shares its one compiled specialization (J and dphi: with want_d only).
        rec = np.empty((m, TV_SIZE))
        extra = np.empty((m, TV_EXTRA))
        point = np.empty((m, 3))
        J = np.empty((m, 3, 3))
        dphi = np.empty((m, 3))
        if s is not None:
            extra[:, 0] = s
            extra[:, 2] = unique
        if tv_rows(P, self.code, prm, prm_tp, prm_tm, fq, self.gcode, self.n_cand, self.s_grid,
                   index, np.bool_(want_d), np.bool_(s is None), rec, extra, point, J, dphi):
            return None
        return rec, extra, point, J, dphi


def tv_kernel(field: Any) -> TVKernel | None:
    """The compiled queries of ``field`` when they cover it (a :class:`vfnav.VectorField` of a
    closed time-varying named curve of dimension 3 with a compiled formula, a built-in gain,
    no singular set), else None."""
    from .gains import Gain

    curve = field.curve
    if not covers_tv(curve) or curve.dim != 3 or field._singular_tree is not None:
        return None
    if not isinstance(field.gain, Gain) or field.gain.kernel is None:
        return None
    return TVKernel(field)
