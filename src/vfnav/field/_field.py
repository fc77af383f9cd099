"""The Euclidean distance vector field Phi of (3.30), its Jacobian and its time derivative.

Everything is computed on flat ``(m, n)`` batches and reshaped to the caller's leading shape
at the end, so one point is the batch of one. The closest point comes from the curve; given
it, the field and its derivatives are closed-form (Lemma 3, generalized to any regular
parameter and to time-varying curves; for polylines on the branch of the segment or vertex of
s*), except at the ends of open curves and at a polyline's hairpin vertices, where a central
difference that keeps the closest point on its branch is used. For static closed polylines,
named and formula curves, splines and a user's callables numba compiles, one-point
``evaluate`` and every ``jacobian`` call run compiled kernels (:mod:`vfnav.field._fast`) that
compute the same numbers.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numpy as np

from .._frozen import new_frozen
from .._validation import as_bool, as_finite_scalar, as_points, as_positive, expected
from ..curves import ClosestPoint, Curve, Polyline
from ..curves._base import _row_norm
from ..curves._user_kernels import NotCompiledError
from ._fast import fast_kernel, jacobian_kernels, record_kernel, record_size
from ._kernels import FOCAL_RTOL, TV_CONV, TV_ETA, TV_FF, TV_G, TV_TAN, TV_TRAV, TV_VEC, TV_VEL
from ._tv import tv_kernel
from .gains import Gain, SingularAwareGain, atan

__all__ = ["VectorField", "FieldRecord", "SpeedAssumptionError"]

#: Spatial step of the branch-keeping central differences, relative to max(1, curve size).
_FD_SPACE = 1e-6
#: Time step of the central differences in time (relative to max(1, |t|)), s.
_FD_TIME = 1e-5
#: Parameter step of the central difference giving d(dr/dt)/ds, relative to the interval.
_FD_PARAM = 1e-5
#: Parameter and time samples used to bound v_m over a window (then refined).
_VM_SAMPLES_S = 512
_VM_SAMPLES_T = 200
#: An open curve's closest parameter within this fraction of the interval of an end is at
#: that end (the foot is the end point, not an interior foot of a perpendicular).
_END_RTOL = 1e-12
#: Gauss-Legendre nodes per panel and panels for the remaining arc length of the stop ramp.
_RAMP_NODES = 8
_RAMP_PANELS = 4
#: Distinct minimizers of the tie-break: refined distance within this relative tolerance (plus
#: the absolute one, relative to the curve size) of the smallest distance.
_TIE_RTOL = 1e-6
_TIE_ATOL = 1e-9
#: ... and a foot of a perpendicular: |D . T*| below this fraction of D (the closest point is
#: accurate to ~1e-12 there; a refinement stopped at its window's end is off by ~1e-3).
_TIE_FOOT_RTOL = 1e-7
#: Two minimizers whose points are closer than this (relative to the curve size) are one.
_TIE_DISTINCT_RTOL = 1e-6
#: Bisection steps of the singular-set sampler (to a grid step / 2**32 ~ 2e-10 of it), and
#: subdivisions of a cell around an isolated singular point (a grid step / 2**24).
_SINGULAR_BISECTIONS = 32
_SINGULAR_SUBDIVISIONS = 24
#: A bisected grid edge is kept when the closest point still jumps by more than this
#: (relative to the curve size) across it: a discontinuity, not a steep continuous change.
_SINGULAR_JUMP_RTOL = 1e-6

#: The local search (5.1) falls back to the global closest point where its distance exceeds
#: the global one by more than this fraction of max(1, curve size): the hysteresis that keeps
#: a branch at a crossing of a self-intersecting curve (both branches about as close) but
#: leaves one that a jump or a stale parameter put the robot far from.
_LOCAL_FALLBACK_RTOL = 0.1


#: Radius, relative to max(1, curve size), under which the Jacobian at a polyline's vertex
#: takes the turning of the rounded corner's tangent at that distance instead of at |D|
#: (about 1/|D|, unbounded at the vertex): the Jacobian stays below about
#: v_r (3 G'(0) + 2 / r_c) (:meth:`VectorField._polyline_branch`).
_CORNER_RADIUS_RTOL = 1e-3
#: Consecutive polyline directions whose sum is shorter than this double back (wider than
#: the corner tangent's own test, so the compiled path is never used where that test fires).
_HAIRPIN_RTOL = 1e-6

_GL_X, _GL_W = np.polynomial.legendre.leggauss(_RAMP_NODES)


def _as_float_array(p: Any) -> np.ndarray | None:
    """``p`` as a ``float64`` array, or None when it is not numeric (the checks report it)."""
    try:
        return np.asarray(p, dtype=np.float64)
    except (TypeError, ValueError):
        return None


class SpeedAssumptionError(ValueError):
    """The curve moves faster than the field speed: ``||Pi_T dr/dt|| >= v_r`` (Assumption 3)."""


@dataclass(frozen=True)
class FieldRecord:
    """Everything the field computes at query points; leading shape ``...`` of ``p``.

    Attributes
    ----------
    velocity : numpy.ndarray, shape (..., n)
        The field ``Phi`` (3.30), units/s; ``||Phi|| = v_r`` except near the final end of an
        open curve, where the stop ramp slows it down (see :class:`VectorField`).
    distance : numpy.ndarray, shape (...)
        ``D`` (3.4).
    vector : numpy.ndarray, shape (..., n)
        Distance vector ``D = x - x*`` (3.3).
    s : numpy.ndarray, shape (...)
        Closest parameter ``s*`` used (the chosen minimizer where the tie-break chose).
    point : numpy.ndarray, shape (..., n)
        Closest point ``x*``.
    tangent : numpy.ndarray, shape (..., n)
        Unit tangent in the direction of travel (``-T*`` when reversed).
    convergent : numpy.ndarray, shape (..., n)
        ``-eta G grad D`` ((3.24) scaled by eta).
    traversal : numpy.ndarray, shape (..., n)
        ``eta H T*`` ((3.25) scaled by eta; times the stop ramp of an open curve).
    feedforward : numpy.ndarray, shape (..., n)
        ``Phi_T = -Pi_T dD/dt = Pi_T dr/dt`` (3.26).
    eta : numpy.ndarray, shape (...)
        Normalization factor (3.29).
    G : numpy.ndarray, shape (...)
        Gain value at ``D``.
    unique : numpy.ndarray of bool, shape (...)
        Whether the closest point was unique (the point is in U).
    choice : numpy.ndarray of int, shape (...)
        0 where the closest point of the query made is used (global, or local for
        :meth:`VectorField.evaluate_local`); 1 where the point has several closest points and
        the tie-break on the previous velocity chose another minimizer (Section 3.3.1), whose
        parameter is then in ``s``; 2 where the local search had lost its branch and the
        global closest point replaced it (:meth:`VectorField.evaluate_local`).
    speed_ok : numpy.ndarray of bool, shape (...)
        False where ``||Phi_T|| >= v_r`` and the best-effort mode produced the value.
    """

    velocity: np.ndarray
    distance: np.ndarray
    vector: np.ndarray
    s: np.ndarray
    point: np.ndarray
    tangent: np.ndarray
    convergent: np.ndarray
    traversal: np.ndarray
    feedforward: np.ndarray
    eta: np.ndarray
    G: np.ndarray
    unique: np.ndarray
    choice: np.ndarray
    speed_ok: np.ndarray


_FIELDS = tuple(FieldRecord.__dataclass_fields__)


def _new_record(*values: np.ndarray) -> FieldRecord:
    """A :class:`FieldRecord` of its fields in their order (:func:`vfnav._frozen.new_frozen`:
    its ``__init__`` would be about 1.5 us of a compiled one-point ``evaluate`` of 5 us)."""
    return new_frozen(FieldRecord, _FIELDS, values)


@dataclass(frozen=True, slots=True)
class _Forward:
    """Intermediate results of the field (3.24)-(3.30) on a flat batch of ``m`` points, which
    the record, the tie-break and the derivatives share. Vectors have shape ``(m, n)``,
    scalars ``(m,)``; a field is None where it does not apply (an open curve's ends for a
    closed curve, the feed-forward terms of a static curve, the stop ramp without a ramp)."""

    D: np.ndarray            # distance ||D||
    Dsafe: np.ndarray        # D, 1 where D = 0
    pos: np.ndarray          # D > 0
    nhat: np.ndarray         # grad D (3.19), 0 at D = 0
    T: np.ndarray            # unit tangent in the direction of travel
    s: np.ndarray            # closest parameter
    G: np.ndarray            # G(D) (or G(D, E) of the singular-aware gain)
    H: np.ndarray            # sqrt(1 - G^2)
    nrm: np.ndarray          # norm of Phi_S before normalization
    phi_s: np.ndarray        # Phi_S normalized
    eta: np.ndarray          # eta (3.29)
    speed_ok: np.ndarray     # Assumption 3 holds
    phi_t_used: np.ndarray   # feed-forward in the field (scaled down where speed_ok fails)
    conv: np.ndarray         # convergent part
    trav: np.ndarray         # traversal part
    vel: np.ndarray          # Phi (3.30)
    E: np.ndarray | None = None         # distance to the singular set
    E_idx: np.ndarray | None = None     # nearest singular point
    at_final: np.ndarray | None = None  # closest point at the final end (open curves)
    at_first: np.ndarray | None = None  # closest point at the first end (open curves)
    w: np.ndarray | None = None         # stop-ramp weight x (2 - x)
    ramp_x: np.ndarray | None = None    # remaining arc length / stop_distance, in [0, 1]
    ramp_idx: np.ndarray | None = None  # rows near the final end
    rt: np.ndarray | None = None        # dr/dt at the closest point
    phi_t: np.ndarray | None = None     # Pi_T dr/dt (3.26)
    b: np.ndarray | None = None         # Phi_S . Phi_T
    sq: np.ndarray | None = None        # sqrt(b^2 + v^2 - ||Phi_T||^2)
    ft: np.ndarray | None = None        # ||Phi_T||


class VectorField:
    """The Euclidean distance vector field ``Phi(x, t)`` of (3.30) for a curve.

    ``Phi = -eta G(D) grad D + eta H(D) T* + Phi_T``, with ``Phi_T = Pi_T dr/dt`` at the closest
    point (3.26) and ``eta`` from (3.29), so that ``||Phi|| = v_r`` for static and time-varying
    curves alike. The part ``Phi_S = -G grad D + H T*`` is normalized to unit length, which it
    is in exact arithmetic (Lemma 7), so the norm holds to rounding whatever the accuracy of
    the closest point.

    Open curves. Before the first end (the closest point is the start point, so ``grad D`` is
    not orthogonal to ``T*``), ``Phi_S`` is normalized, and the field keeps the norm ``v_r``.
    Over the last ``stop_distance`` of arc length the traversal is multiplied by the ramp
    ``w = x (2 - x)``, ``x`` the remaining arc length over ``stop_distance`` (C1 where the ramp
    begins, linear at the end), and past the final end the field is ``-v_r G grad D``: a robot
    moving with the field slows down, reaches the end point and stops there, where
    ``Phi = 0``: on the curve the remaining arc length decays like
    ``exp(-2 v_r t / stop_distance)``, and the distance to the curve (or past the end, to the
    end point) like ``exp(-v_r G'(0) t)``. With
    ``stop_distance=0`` the field is the plain formula (3.30) everywhere; past the final end
    its norm is then below ``v_r`` and it vanishes on the curve's extension where ``G = H``.
    (For a time-varying open curve, ``eta`` stays (3.29) in the ramp, so the norm there is
    only approximately ``v_r`` times the ramp.)

    The norm. ``||Phi|| = v_r`` wherever no stop ramp acts (closed curves, open ones away
    from the final end, before the first end); in the ramp and past the final end of a
    static curve, ``||Phi|| = v_r sqrt(G^2 + (w H)^2)`` (``w = 0`` past the final end, so
    ``v_r G`` there, and 0 at the end point): ``Phi_S`` is scaled to that norm also where
    ``T*`` is not orthogonal to ``grad D`` (a ramp that reaches the first end). At a vertex
    where a polyline doubles back, ``T*`` is the tangent of the half circle that rounds it,
    orthogonal to ``D`` (:meth:`vfnav.curves.Polyline.closest`), so the field turns the
    robot round the tip.

    The two ends. At the first end the field has the norm ``v_r`` and carries a robot onto
    the curve and along it. At the final end it stops: :meth:`finished` says when a robot
    is there within a settle tolerance, and the integrator policies
    (:meth:`vfnav.control.SingleIntegrator.policy` with ``settle``) end the simulation
    there. Where the final end ties with the first end as the closest point (an open curve
    whose ends coincide, such as an out-and-back path), the first end is used: a robot at
    the shared point starts the traversal. (Where the two legs of an out-and-back path
    overlap, every point of them has two closest points: follow it with ``local_search`` to
    keep the robot on its leg.)

    Parameters
    ----------
    curve : Curve
        The curve to converge to and circulate.
    speed : float
        ``v_r``, the field's constant speed, units/s.
    gain : Gain or SingularAwareGain, optional
        G-type function; ``gains.atan(k_f=1)`` by default. The gain (3.45),
        :func:`vfnav.gains.singular_aware`, needs a static curve.
    reverse : bool
        Travel towards decreasing ``s``.
    strict : bool
        Raise :class:`SpeedAssumptionError` where ``||Phi_T|| >= v_r`` (Assumption 3). With
        ``strict=False`` (best effort) the field there is ``Phi_T`` scaled to the norm ``v_r``
        and the record's ``speed_ok`` is False.
    stop_distance : float, optional
        Open curves only: arc length of the stop ramp before the final end. Defaults to
        ``min(length / 10, speed * 1 s)``; 0 gives the plain formula.
    singular_set : numpy.ndarray, shape (k, n), optional
        Samples of the set of points with several closest points, needed by the gain (3.45);
        computed with :meth:`singular_set` when that gain is used and none is given.

    Examples
    --------
    >>> import numpy as np
    >>> from vfnav import VectorField, curves, gains
    >>> c = curves.named("circle", radius=1.0)
    >>> f = VectorField(c, speed=2.0, gain=gains.atan(k_f=1.0))
    >>> v = f.velocity([2.0, 0.0])
    >>> round(float(np.linalg.norm(v)), 12)
    2.0
    """

    def __init__(
        self,
        curve: Curve,
        speed: float,
        gain: Gain | SingularAwareGain | None = None,
        reverse: bool = False,
        *,
        strict: bool = True,
        stop_distance: float | None = None,
        singular_set: Any = None,
    ) -> None:
        if not isinstance(curve, Curve):
            raise TypeError(f"Expected `curve` to be a vfnav Curve, got {type(curve).__name__}")
        self.curve = curve
        self.speed = as_positive(speed, "speed")
        gain = atan(1.0) if gain is None else gain
        if not isinstance(gain, Gain | SingularAwareGain):
            raise TypeError("Expected `gain` to be a vfnav gain (vfnav.gains.atan, rational, "
                            f"reach_quadratic, custom, singular_aware), got {type(gain).__name__}")
        self.gain = gain
        self.reverse = as_bool(reverse, "reverse")
        self.strict = as_bool(strict, "strict")
        self._sign = -1.0 if self.reverse else 1.0
        s0, s1 = curve.interval
        self._span = s1 - s0
        self._s_final = s0 if self.reverse else s1
        self._s_first = s1 if self.reverse else s0
        if curve.closed:
            self.stop_distance = 0.0
        elif stop_distance is None:
            self.stop_distance = min(curve.length() / 10.0, self.speed * 1.0)
        else:
            self.stop_distance = float(stop_distance)
            if not np.isfinite(self.stop_distance) or self.stop_distance < 0:
                raise expected("stop_distance", "be >= 0", stop_distance)
        self._ramp = (not curve.closed) and self.stop_distance > 0
        self._s_ramp = None
        if self._ramp and not curve.time_varying:
            # Parameter where the ramp begins (remaining arc length = stop_distance).
            L = curve.length()
            ell = max(L - self.stop_distance, 0.0) if not self.reverse else min(
                self.stop_distance, L)
            self._s_ramp = float(curve.parameter_at_length(np.array(ell)))
        self._singular_tree = None
        if isinstance(gain, SingularAwareGain):
            if curve.time_varying:
                raise expected("gain", "be a G(D) gain for a time-varying curve (the singular "
                               "set of (3.45) is computed once, for a static curve)", gain.name)
            pts = self.singular_set() if singular_set is None else as_points(
                singular_set, curve.dim, "singular_set")
            pts = pts.reshape(-1, curve.dim)
            if len(pts) == 0:
                raise expected("singular_set", "contain at least one point", "none")
            from scipy.spatial import cKDTree

            self._singular_tree = cKDTree(pts)
        # The compiled path of ``velocity`` (static polylines, closed named and formula curves,
        # with a built-in gain). It does not round a doubling-back vertex nor ramp the first end of
        # a curve shorter than the ramp: those fields take the numpy path.
        self._fast = None if (self._singular_tree is not None or _doubles_back(curve) or (
            self._ramp and self.stop_distance >= self._length_or_inf())
            or self._ends_coincide()) else fast_kernel(self, _END_RTOL * self._span)
        # Its one-point call as a tuple (kernel, point shape, dimension, handle, kernel data),
        # made by the first velocity() call (which compiles the kernels): one attribute lookup
        # instead of several on a path of about a microsecond.
        self._fast_one: tuple | None = None
        self._shift = curve.geometry.origin if isinstance(curve, Polyline) else None
        # The compiled Jacobian's call (kernel, batch kernel, handle, kernel data), made by
        # the first jacobian() call; False where the compiled kernel has none.
        self._fast_jac: tuple | bool | None = None
        # The compiled one-point record's call (kernel, handle, kernel data, buffer size),
        # made by the first evaluate() call; False where there is none.
        self._fast_rec: tuple | bool | None = None
        self._r_c: float | None = None
        # The compiled queries of a closed time-varying named curve (the saddle), for this
        # class itself (subclasses override the queries).
        self._tv = tv_kernel(self) if (curve.time_varying and type(self) is VectorField) \
            else None

    def __getstate__(self) -> dict[str, Any]:
        """The state to copy or pickle, without the one-point call: its handle holds the
        addresses of this object's arrays, not of the copy's (rebuilt on first use)."""
        state = self.__dict__.copy()
        state["_fast_one"] = None
        state["_fast_jac"] = None
        state["_fast_rec"] = None
        return state

    @property
    def _corner_radius(self) -> float:
        """``r_c`` of a polyline's vertex Jacobian (:meth:`_polyline_branch`), computed once."""
        if self._r_c is None:
            self._r_c = _CORNER_RADIUS_RTOL * max(1.0, self.curve.extent)
        return self._r_c

    def _ends_coincide(self) -> bool:
        """Whether a static open curve ends where it starts (then a robot can start at a tie
        of the two ends; :meth:`_prefer_first_end`)."""
        if self.curve.closed or self.curve.time_varying:
            return False
        ends = self.curve.evaluate(np.array([self._s_first, self._s_final]), 0.0, 0)[0]
        gap = float(np.linalg.norm(self.curve.difference(ends[0], ends[1])))
        return gap <= _TIE_DISTINCT_RTOL * max(1.0, self.curve.extent)

    def _length_or_inf(self) -> float:
        """The length of a static curve; infinite for a time-varying one (not compiled)."""
        return np.inf if self.curve.time_varying else self.curve.length()

    @property
    def dim(self) -> int:
        """Dimension of the space."""
        return self.curve.dim

    @property
    def backend(self) -> str:
        """The path :meth:`velocity` takes without ``previous``, chosen once when the field is
        built: ``"compiled"`` (one compiled kernel, closest point included, see its Notes) or
        ``"numpy"`` (:meth:`evaluate`). A :class:`~vfnav.curves.Parametric` curve's callables
        are compiled on the first :meth:`velocity` call; when numba cannot compile them the
        backend becomes ``"numpy"`` then (with a
        :class:`~vfnav.curves.NotCompiledWarning`)."""
        return "numpy" if self._fast is None and self._tv is None else "compiled"

    # ------------------------------------------------------------------ evaluation
    def evaluate(self, p: Any, t: float = 0.0, previous: Any = None) -> FieldRecord:
        """The field and all its parts at query points.

        Parameters
        ----------
        p : array_like, shape (..., n)
            Query points.
        t : float
            Time, s.
        previous : array_like, shape (..., n), optional
            A previous velocity; where the closest point is not unique, the minimizer whose
            field is closest to it is used (Section 3.3.1), otherwise the global query's one.

        Returns
        -------
        FieldRecord
            Record with the leading shape of ``p``.

        Notes
        -----
        One point (a float64 array of shape ``(n,)``) of a static closed polyline, named or
        formula curve, spline or compiled :class:`~vfnav.curves.Parametric` with a built-in
        gain, without ``previous``, takes one compiled kernel (made on the first such call)
        whose buffer the record's arrays view.
        """
        if self._tv is not None and previous is None:
            got = self._tv_query(p, t, False)
            if got is not None:
                return got
        rec = self._fast_rec
        if rec is None and self._fast is not None and previous is None and (
                p.__class__ is np.ndarray and p.shape == self._fast.shape):
            # The first one-point query: compile (or load) the record kernel now.
            kernel = self._derivative_kernel(lambda: record_kernel(self._fast))
            rec = self._fast_rec = False if kernel is None else (
                kernel, self._fast.handle, self._fast, record_size(self.dim))
        if rec and previous is None and p.__class__ is np.ndarray and p.shape == rec[2].shape \
                and ((t.__class__ is float and t - t == 0.0) or t.__class__ is int):
            # One point of a static closed polyline or formula curve: one compiled
            # kernel fills a buffer that the record's arrays view (float64 C-contiguous
            # points only: TypeError otherwise; finiteness checked in the kernel).
            try:
                buf = np.empty(rec[3])
                if rec[0](p, rec[1], buf) == 0:
                    return self._record_from_buffer(buf)
            except TypeError:
                pass
        p = as_points(p, self.dim, "p")
        t = as_finite_scalar(t, "t")
        prev = None
        if previous is not None:
            prev = as_points(previous, self.dim, "previous")
            try:
                prev = np.broadcast_to(prev, p.shape)
            except ValueError as exc:
                raise expected("previous", f"broadcast to the shape of `p` {p.shape}",
                               prev.shape) from exc
        return self._evaluate(p, t, prev)

    def _tv_query(self, p: Any, t: Any, want_d: bool, part: str = "record",
                  record: FieldRecord | None = None) -> Any:
        """A query of the compiled path of a time-varying named curve
        (:mod:`vfnav.field._tv`): ``part`` ``"record"`` (the record, with ``want_d`` also J
        and dPhi/dt), ``"velocity"``, ``"jacobian"`` or ``"time_derivative"``. None where it
        refuses the input (a point not finite, a strict field outrun by its curve): the numpy
        path then reports it. With ``record``, on its closest parameters (no search)."""
        if not (p.__class__ is np.ndarray and p.dtype == np.float64 and p.ndim >= 1
                and p.shape[-1] == 3 and ((t.__class__ is float and t - t == 0.0)
                                          or t.__class__ is int)):
            # (a float64 array of points needs no conversion: the kernel checks finiteness)
            p = as_points(p, self.dim, "p")
            t = as_finite_scalar(t, "t")
        lead = p.shape[:-1]
        s = unique = None
        if record is not None:
            s = np.reshape(record.s, -1).astype(np.float64)
            unique = np.reshape(record.unique, -1)
            if not (np.all(np.isfinite(s)) and s.shape[0] == math.prod(lead)):
                return None
        got = self._tv.query(np.ascontiguousarray(p.reshape(-1, 3)), float(t), want_d, s,
                             unique)
        if got is None:
            return None
        rec, extra, point, J, dphi = got
        v3 = lead + (3,)
        if part == "velocity":
            return rec[:, TV_VEL:TV_VEL + 3].reshape(v3)
        if part == "jacobian":
            return J.reshape(lead + (3, 3))
        if part == "time_derivative":
            return dphi.reshape(v3)
        if part == "derivatives":
            return J.reshape(lead + (3, 3)), dphi.reshape(v3)
        record = FieldRecord(
            velocity=rec[:, TV_VEL:TV_VEL + 3].reshape(v3),
            distance=extra[:, 1].reshape(lead), vector=rec[:, TV_VEC:TV_VEC + 3].reshape(v3),
            s=extra[:, 0].reshape(lead), point=point.reshape(v3),
            tangent=rec[:, TV_TAN:TV_TAN + 3].reshape(v3),
            convergent=rec[:, TV_CONV:TV_CONV + 3].reshape(v3),
            traversal=rec[:, TV_TRAV:TV_TRAV + 3].reshape(v3),
            feedforward=rec[:, TV_FF:TV_FF + 3].reshape(v3), eta=rec[:, TV_ETA].reshape(lead),
            G=rec[:, TV_G].reshape(lead), unique=(extra[:, 2] != 0.0).reshape(lead),
            choice=np.zeros(lead, dtype=np.int64), speed_ok=(extra[:, 3] != 0.0).reshape(lead))
        if not want_d:
            return record
        return record, J.reshape(lead + (3, 3)), dphi.reshape(v3)

    def _record_from_buffer(self, buf: np.ndarray) -> FieldRecord:
        """The record of one point from a compiled record buffer (layout in
        :mod:`vfnav.field._fast`): views of it, and the constant parts of a static curve."""
        n = self.dim
        o = 6 * n
        return _new_record(
            buf[:n], buf[o, ...], buf[n:2 * n], buf[o + 1, ...], buf[2 * n:3 * n],
            buf[3 * n:4 * n], buf[4 * n:5 * n], buf[5 * n:6 * n], np.zeros(n), buf[o + 4, ...],
            buf[o + 2, ...], np.array(buf[o + 3] != 0.0), np.array(0), np.array(True))

    def _evaluate(self, p: np.ndarray, t: float, prev: np.ndarray | None) -> FieldRecord:
        """:meth:`evaluate` on checked input (``prev`` broadcast to ``p``'s shape, or None)."""
        cp = self.curve.closest_unchecked(p, t)
        if not self.curve.closed:
            cp = self._prefer_first_end(p, t, cp)
        rec = self.from_closest(p, t, cp)
        if prev is None or np.all(cp.unique):
            return rec
        return self._tie_break(p, t, rec, prev)

    def _prefer_first_end(self, p: np.ndarray, t: float, cp: ClosestPoint) -> ClosestPoint:
        """Where the closest point is the final end of an open curve and the first end is as
        close (the ends coincide, or ``p`` is as far from both), the first end: a robot there
        starts the traversal instead of standing still at the end."""
        n = self.dim
        s = np.reshape(cp.s, -1)
        rows = np.nonzero(np.abs(s - self._s_final) <= _END_RTOL * self._span)[0]
        if len(rows) == 0:
            return cp
        q = np.reshape(p, (-1, n))[rows]
        s1 = np.full(len(rows), self._s_first)
        x1 = self.curve.evaluate(s1, t, 0)[0]
        vec = self.curve.difference(q, x1)
        dist = _row_norm(vec)
        D0 = np.reshape(cp.distance, -1)[rows]
        # (the slack is relative to the extent alone: a curve far smaller than 1 has its ends
        # apart by far less than _TIE_ATOL)
        take = dist <= D0 + _TIE_RTOL * D0 + _TIE_ATOL * self.curve.extent
        if not np.any(take):
            return cp
        r = rows[take]
        alt = {"s": s1, "point": x1, "vector": vec, "distance": dist,
               "tangent": self.curve.tangent(s1, t)}
        out = {}
        for name, val in alt.items():
            a = np.array(getattr(cp, name), dtype=np.float64, copy=True)
            flat = a.reshape((-1,) + a.shape[np.ndim(cp.distance):])
            flat[r] = val[take]
            out[name] = a
        return ClosestPoint(unique=cp.unique, candidates=cp.candidates, **out)

    def finished(self, record: FieldRecord, tolerance: float, t: float = 0.0) -> np.ndarray:
        """Whether a robot has reached the final end of an open curve, within ``tolerance``.

        True where the distance to the curve plus the arc length from the closest point to the
        final end is at most ``tolerance`` (so the robot is within ``tolerance`` of the end
        point, and its closest point is near the end along the curve, not only in space: at
        the shared point of an out-and-back curve the robot is at the start). Always False for
        a closed curve. The stop ramp brings a robot there: the remaining arc length decays
        like ``exp(-2 v_r t / stop_distance)``.

        Parameters
        ----------
        record : FieldRecord
            The field at the robot's position (:meth:`evaluate`, :meth:`evaluate_local`).
        tolerance : float
            Settle tolerance, in the units of the curve (> 0).
        t : float
            Time of ``record``, s.

        Returns
        -------
        numpy.ndarray of bool, shape (...)
            With the leading shape of the record.
        """
        if not isinstance(record, FieldRecord):
            raise expected("record", "be a FieldRecord", type(record).__name__)
        tolerance = as_positive(tolerance, "tolerance")
        t = as_finite_scalar(t, "t")
        lead = np.shape(record.distance)
        if self.curve.closed:
            return np.zeros(lead, dtype=bool)
        s = np.reshape(np.asarray(record.s, dtype=np.float64), -1)
        rem = self._remaining(s, t) if len(s) else s
        return (np.reshape(record.distance, -1) + rem <= tolerance).reshape(lead)

    def evaluate_local(self, p: Any, s_previous: Any, t: float = 0.0,
                       window: float | None = None, *, fallback: bool = True) -> FieldRecord:
        """The field with the closest point searched near a previous parameter (5.1).

        For self-intersecting curves: the warm start keeps the robot on its branch at a
        crossing. Feed the returned ``s`` back as the next ``s_previous``.

        The thesis' search (5.1) never leaves its window, so a robot that jumps (or a stale
        ``s_previous``, from another curve) stays on a wrong branch for good. With
        ``fallback`` (the default) the global query is made too, and:

        - where the local minimizer sits at its window's edge (the distance still decreases
          beyond it), the window is moved once onto it, following the branch;
        - where the local distance then exceeds the global one by more than
          ``_LOCAL_FALLBACK_RTOL`` (a tenth) of the curve's size, the global closest point is
          used, and the record's ``choice`` is 2 there.

        The margin is the hysteresis: at a crossing of a self-intersecting curve both branches
        are about as close, so the robot keeps its branch; only a branch farther than the
        margin from the robot is left.

        Parameters
        ----------
        p : array_like, shape (..., n)
            Query points.
        s_previous : array_like, shape (...)
            Previous closest parameter.
        t : float
            Time, s.
        window : float, optional
            Half width of the search window in the curve's parameter.
        fallback : bool
            Recover from a lost branch as above; False gives the plain search (5.1).

        Returns
        -------
        FieldRecord
            Record with the leading shape of ``p``.
        """
        # The curve's query checks p, s_previous, t and window (its public boundary).
        cp = self.curve.closest_local(p, s_previous, t, window=window)
        p = np.asarray(p, dtype=np.float64)
        t = float(t)
        used_global = None
        if as_bool(fallback, "fallback"):
            cp, used_global = self._local_fallback(p, t, cp, window)
        rec = self.from_closest(p, t, cp)
        if used_global is not None and np.any(used_global):
            rec.choice[used_global.reshape(rec.choice.shape)] = 2
        return rec

    def _local_fallback(self, p: np.ndarray, t: float, cp: ClosestPoint, window: float | None
                        ) -> tuple[ClosestPoint, np.ndarray]:
        """The local result ``cp`` with its window moved where it ended at its edge and the
        global query's result where the local one is farther by the margin (flat mask)."""
        n = self.dim
        g = self.curve.closest_unchecked(p, t)
        if not self.curve.closed:
            g = self._prefer_first_end(p, t, g)
        size = max(1.0, self.curve.extent)
        lead = np.shape(cp.distance)
        flat = _flat_closest(cp)
        D_l = flat["distance"]
        D_g = np.reshape(g.distance, -1)
        tol = _TIE_RTOL * D_g + _TIE_ATOL * size
        # Closer elsewhere: is the local minimizer at its window's edge? A search about it
        # finds a closer point of its branch if so (at a minimizer it finds the same point).
        rows = np.nonzero(D_l > D_g + tol)[0]
        if len(rows):
            q = np.reshape(p, (-1, n))[rows]
            moved = _flat_closest(self.curve.closest_local(q, flat["s"][rows], t,
                                                           window=window))
            better = moved["distance"] < D_l[rows] - tol[rows]
            _replace_rows(flat, rows[better], moved, better)
        take = D_l > D_g + _LOCAL_FALLBACK_RTOL * size
        if np.any(take):
            _replace_rows(flat, np.nonzero(take)[0], _flat_closest(g), take)
        return ClosestPoint(**{name: a.reshape(lead + a.shape[1:]) for name, a in flat.items()}
                            ), take

    def velocity(self, p: Any, t: float = 0.0, previous: Any = None) -> np.ndarray:
        """The field ``Phi(x, t)`` (3.30).

        Parameters
        ----------
        p : array_like, shape (..., n)
            Query points.
        t : float
            Time, s.
        previous : array_like, shape (..., n), optional
            Previous velocity for the tie-break at points with several closest points.

        Returns
        -------
        numpy.ndarray, shape (..., n)
            Velocity, units/s.

        Notes
        -----
        For a static polyline, a static closed named curve (:func:`vfnav.curves.named`), a
        static closed formula curve (:class:`vfnav.curves.Expression`), closed spline
        (:meth:`vfnav.curves.Spline.through`) or static closed
        :class:`vfnav.curves.Parametric` whose callables numba compiles, with a built-in gain
        and no ``previous``, the whole computation,
        closest point included, runs in one compiled kernel (:mod:`vfnav.field._fast`): about
        a microsecond per call for one point of a polyline, a few for a named curve, batches
        in parallel. It gives what :meth:`evaluate` gives, to rounding. The time-varying
        saddle (5.6) takes a compiled path too (:mod:`vfnav.field._tv`, for every query),
        whose dense polyline is indexed once per time (about 0.4 ms at a new ``t``).
        """
        if self._tv is not None and previous is None:
            got = self._tv_query(p, t, False, "velocity")
            if got is not None:
                return got
        one = self._fast_one
        if one is None and self._fast is not None:
            fast = self._fast
            # The one-point kernel is compiled on the first one-point call (a field queried
            # in batches only never compiles it): :meth:`_first_one` stands in until then.
            one = self._fast_one = (self._first_one, fast.shape, fast.dim, None, fast)
        if one is not None and previous is None and (
                (t.__class__ is float and t - t == 0.0) or t.__class__ is int):
            # The compiled path. Its kernels accept float64 C-contiguous arrays only (numba
            # raises TypeError for others: they take the numpy path, which converts them);
            # the shape is checked here, finiteness in the kernel. A polyline far from the
            # origin is searched about its local origin (``geometry.origin``): the points are
            # shifted first (the field itself is invariant under the shift).
            try:
                if p.__class__ is np.ndarray and p.shape == one[1]:
                    out = np.empty(one[2])
                    if one[0](p if self._shift is None else p - self._shift, one[3], out) == 0:
                        return out
                else:
                    q = p if p.__class__ is np.ndarray else _as_float_array(p)
                    if q is not None and q.ndim > 1 and q.shape[-1] == one[2]:
                        q = q if self._shift is None else q - self._shift
                        out = one[4].velocity_batch(np.ascontiguousarray(
                            q.reshape(-1, one[2]), dtype=np.float64))
                        if out is not None:
                            return out.reshape(q.shape)
            except TypeError:
                pass
            except NotCompiledError:   # a user's callable numba cannot compile (warned once)
                self._fast = self._fast_one = None
        return self.evaluate(p, t, previous).velocity

    def _first_one(self, x: np.ndarray, handle: None, out: np.ndarray) -> int:
        """The first one-point call: compile (or load) the one-point kernel, keep it as the
        one-point call and run it."""
        fast = self._fast
        try:
            kernel = fast.one_point()
        except NotCompiledError:   # a user's callable numba cannot compile (warned once)
            self._fast = self._fast_one = None
            return -1              # not done: the caller takes the numpy path
        # The handle holds the addresses of the kernel's arrays: ``fast`` keeps them alive.
        self._fast_one = (kernel, fast.shape, fast.dim, fast.handle, fast)
        return kernel(x, fast.handle, out)

    def from_closest(self, p: np.ndarray, t: float, cp: ClosestPoint) -> FieldRecord:
        """Build the field record from a closest-point record (shared by all queries).

        Parameters
        ----------
        p : numpy.ndarray, shape (..., n)
            Checked query points.
        t : float
            Time, s.
        cp : ClosestPoint
            Closest points of ``p`` at time ``t``.

        Returns
        -------
        FieldRecord
            Record with the leading shape of ``p``.
        """
        n = self.dim
        lead = np.shape(cp.distance)
        f = self._forward(np.reshape(p, (-1, n)), t, np.reshape(cp.s, -1),
                          np.reshape(cp.vector, (-1, n)), np.reshape(cp.tangent, (-1, n)))
        return FieldRecord(
            velocity=f.vel.reshape(lead + (n,)), distance=np.asarray(cp.distance),
            vector=np.asarray(cp.vector), s=np.asarray(cp.s), point=np.asarray(cp.point),
            tangent=f.T.reshape(lead + (n,)), convergent=f.conv.reshape(lead + (n,)),
            traversal=f.trav.reshape(lead + (n,)),
            feedforward=f.phi_t_used.reshape(lead + (n,)), eta=f.eta.reshape(lead),
            G=f.G.reshape(lead), unique=np.asarray(cp.unique),
            choice=np.zeros(lead, dtype=np.int64), speed_ok=f.speed_ok.reshape(lead))

    # ------------------------------------------------------------------ the formula
    def _forward(self, q: np.ndarray, t: float, s: np.ndarray, Dv: np.ndarray,
                 T0: np.ndarray) -> _Forward:
        """Field (3.24)-(3.30) on a flat batch; returns the intermediates the derivatives use."""
        D = _row_norm(Dv)
        pos = D > 0
        Dsafe = np.where(pos, D, 1.0)
        nhat = Dv / Dsafe[:, None]                      # grad D = D / ||D|| (3.19); 0 at D = 0
        T = self._sign * T0
        E = E_idx = None
        if self._singular_tree is not None:
            E, E_idx = self._singular_tree.query(q)
            G = self.gain(D, E)
        else:
            G = self.gain(D)
        H = np.sqrt(np.maximum(1.0 - G * G, 0.0))
        at_final = at_first = None
        if not self.curve.closed:
            tol = _END_RTOL * self._span
            at_final = np.abs(s - self._s_final) <= tol
            at_first = np.abs(s - self._s_first) <= tol
        w = ramp_x = ramp_idx = None
        if self._ramp:
            w, ramp_x, ramp_idx = self._ramp_weight(t, s, at_final)
        # Phi_S normalized (Lemma 7 makes it unit in exact arithmetic); past the final end it
        # is left as it is (the stop, or the plain formula with stop_distance = 0).
        # With the stop ramp, Phi_S = -G grad D + w H T* is scaled to the norm
        # sqrt(G^2 + (w H)^2) that it has where T* is orthogonal to grad D (Lemma 7), also
        # where it is not (before the first end), so that ||Phi|| = v_r sqrt(G^2 + (w H)^2).
        Hw = H if w is None else H * w
        raw = -G[:, None] * nhat + Hw[:, None] * T
        nrm = _row_norm(raw)
        if w is not None:
            target = np.sqrt(G * G + Hw * Hw)
            nrm = np.where(target > 0, nrm / np.where(target > 0, target, 1.0), 1.0)
        if at_final is not None:
            nrm = np.where(at_final, 1.0, nrm)
        nrm = np.where(nrm > 0, nrm, 1.0)
        phi_s = raw / nrm[:, None]
        v = self.speed
        rt = phi_t = b = sq = ft = None
        if self.curve.time_varying:
            rt = self.curve.dr_dt(self.curve.wrap(s), t)
            phi_t = rt - np.sum(rt * T, axis=-1, keepdims=True) * T     # Pi_T dr/dt (3.26)
            b = np.sum(phi_s * phi_t, axis=-1)
            c = np.sum(phi_t * phi_t, axis=-1)
            ft = np.sqrt(c)
            speed_ok = ft < v
            if self.strict and not np.all(speed_ok):
                raise SpeedAssumptionError(
                    f"The curve moves faster than the field speed: ||Pi_T dr/dt|| = "
                    f"{ft.max():.4g} >= speed = {v:g} at t = {t:g} (Assumption 3). Raise "
                    "`speed`, slow the curve, or pass strict=False for a best-effort field "
                    "flagged in `speed_ok`.")
            sq = np.sqrt(np.maximum(b * b + v * v - c, 0.0))
            # (3.29), in the form without cancellation when b > 0.
            eta = np.where(b > 0, (v * v - c) / np.where(b > 0, b + sq, 1.0), sq - b)
            eta = np.where(speed_ok, eta, 0.0)
            ft_safe = np.where(ft > 0, ft, 1.0)
            phi_t_used = np.where(speed_ok[:, None], phi_t, phi_t * (v / ft_safe)[:, None])
        else:
            eta = np.full(D.shape, v)
            speed_ok = np.ones(D.shape, dtype=bool)
            phi_t_used = np.zeros_like(Dv)
        conv = -((eta * G) / nrm)[:, None] * nhat
        trav = ((eta * Hw) / nrm)[:, None] * T
        return _Forward(D=D, Dsafe=Dsafe, pos=pos, nhat=nhat, T=T, s=s, G=G, H=H, nrm=nrm,
                        phi_s=phi_s, eta=eta, speed_ok=speed_ok, phi_t_used=phi_t_used,
                        conv=conv, trav=trav, vel=conv + trav + phi_t_used, E=E, E_idx=E_idx,
                        at_final=at_final, at_first=at_first, w=w, ramp_x=ramp_x,
                        ramp_idx=ramp_idx, rt=rt, phi_t=phi_t, b=b, sq=sq, ft=ft)

    def _remaining(self, s: np.ndarray, t: float) -> np.ndarray:
        """Arc length from ``s`` to the final end, composite Gauss-Legendre (flat ``s``)."""
        a = s[:, None, None]
        b = self._s_final
        k = np.arange(_RAMP_PANELS)[None, :, None]
        u = a + (b - a) * (k + 0.5 * (1.0 + _GL_X[None, None, :])) / _RAMP_PANELS
        d1 = self.curve.evaluate(u.reshape(-1), t, 1)[1]
        sp = np.linalg.norm(d1, axis=-1).reshape(u.shape)
        return np.abs(b - s) / (2 * _RAMP_PANELS) * np.sum(sp * _GL_W, axis=(1, 2))

    def _ramp_weight(self, t: float, s: np.ndarray, at_final: np.ndarray
                     ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Stop ramp ``w = x (2 - x)`` of an open curve, ``x = remaining / stop_distance``:
        returns ``w``, ``x`` and the rows near the final end."""
        m = len(s)
        x = np.ones(m)
        if self._s_ramp is not None:
            near = (s >= self._s_ramp) if not self.reverse else (s <= self._s_ramp)
        else:
            # Time-varying: the arc is at least the chord, so only short chords can be near.
            end = self.curve.evaluate(np.array([self._s_final]), t, 0)[0][0]
            pts = self.curve.evaluate(s, t, 0)[0]
            near = np.linalg.norm(self.curve.difference(pts, end), axis=-1) < self.stop_distance
        idx = np.nonzero(near)[0]
        if len(idx):
            x[idx] = np.clip(self._remaining(s[idx], t) / self.stop_distance, 0.0, 1.0)
        x = np.where(at_final, 0.0, x)
        return x * (2.0 - x), x, idx

    # ------------------------------------------------------------------ tie-break
    def _tie_break(self, p: np.ndarray, t: float, rec: FieldRecord,
                   prev: np.ndarray) -> FieldRecord:
        """Section 3.3.1: at points with several closest points, the minimizer whose field is
        closest to ``prev``. All minimizers are searched: every sample of the curve within a
        chord of the smallest distance is refined on its branch."""
        n = self.dim
        lead = rec.distance.shape
        flat = {f: np.array(getattr(rec, f), copy=True).reshape((-1,) + np.shape(getattr(
            rec, f))[len(lead):]) for f in _FIELDS}
        q = p.reshape(-1, n)
        pv = prev.reshape(-1, n)
        rows = np.nonzero(~flat["unique"])[0]
        s_grid = self.curve.parameter_grid(max(self.curve.samples, 512))
        pts = self.curve.evaluate(s_grid, t, 0)[0]
        steps = np.linalg.norm(np.diff(np.vstack([pts, pts[:1]]) if self.curve.closed else pts,
                                       axis=0), axis=-1)
        band = float(steps.max())
        d = np.linalg.norm(self.curve.difference(q[rows, None, :], pts[None, :, :]), axis=-1)
        D0 = flat["distance"][rows]
        ri, ki = np.nonzero(d <= D0[:, None] + band)
        alt_cp = self.curve.closest_near(q[rows[ri]], s_grid[ki], t)
        alt = self._forward(q[rows[ri]], t, alt_cp.s, alt_cp.vector, alt_cp.tangent)
        tol = _TIE_RTOL * D0[ri] + _TIE_ATOL * max(1.0, self.curve.extent)
        # A minimizer: as close as the best, and a foot of a perpendicular (D . T* = 0, (3.13))
        # or an end of an open curve (a refinement stopped short of its minimizer is neither).
        foot = np.abs(np.sum(alt_cp.vector * alt_cp.tangent, axis=-1)) <= _TIE_FOOT_RTOL * (
            alt_cp.distance + _TIE_ATOL * max(1.0, self.curve.extent))
        if not self.curve.closed:
            foot |= (np.abs(alt_cp.s - self._s_final) <= _END_RTOL * self._span) | (
                np.abs(alt_cp.s - self._s_first) <= _END_RTOL * self._span)
        is_min = (alt_cp.distance <= D0[ri] + tol) & foot
        err = np.linalg.norm(alt.vel - pv[rows[ri]], axis=-1)
        err = np.where(is_min, err, np.inf)
        table = np.full(d.shape, np.inf)
        table[ri, ki] = err
        pick = np.full(d.shape, -1)
        pick[ri, ki] = np.arange(len(ri))
        k_best = np.argmin(table, axis=1)
        e_best = table[np.arange(len(rows)), k_best]
        e_default = np.linalg.norm(flat["velocity"][rows] - pv[rows], axis=-1)
        j_all = pick[np.arange(len(rows)), k_best]
        # Another minimizer only: a refinement of the default's own branch is no choice.
        gap = np.linalg.norm(alt_cp.point[np.maximum(j_all, 0)] - flat["point"][rows], axis=-1)
        better = (e_best < e_default) & (gap > _TIE_DISTINCT_RTOL * max(1.0, self.curve.extent))
        j = j_all[better]
        r = rows[better]
        vals = {"velocity": alt.vel, "distance": alt_cp.distance, "vector": alt_cp.vector,
                "s": alt_cp.s, "point": alt_cp.point, "tangent": alt.T,
                "convergent": alt.conv, "traversal": alt.trav,
                "feedforward": alt.phi_t_used, "eta": alt.eta, "G": alt.G,
                "speed_ok": alt.speed_ok}
        for key, val in vals.items():
            flat[key][r] = val[j]
        flat["choice"][r] = 1
        return FieldRecord(**{f: flat[f].reshape(np.shape(getattr(rec, f))) for f in _FIELDS})

    # ------------------------------------------------------------------ derivatives
    def jacobian(self, p: Any, t: float = 0.0) -> np.ndarray:
        """Jacobian ``J_Phi = dPhi/dx``.

        Closed-form for smooth curves, static or time-varying: Lemma 3 generalized to any
        regular parameter, ``ds*/dx = r' / (|r'|^2 - r''.D)`` (the thesis' ``T*/Omega`` in arc
        length), through every term of (3.30) including ``eta`` and ``Phi_T`` (whose
        derivative in ``s`` is a central difference of ``dr/dt``). For polylines, closed-form on
        the branch of the segment or vertex of ``s*`` and bounded over vertices
        (:meth:`_polyline_branch`); where the closest point is an end of an open curve or a
        hairpin vertex, a central difference in which every perturbed point keeps the closest
        point on the branch of ``s*``. A static closed polyline, named or formula curve,
        spline or compiled :class:`~vfnav.curves.Parametric` with a built-in gain takes one
        compiled kernel (search and Jacobian), made on the first call.

        Where the field has no derivative, ``J`` is 0: where the closest point is not unique
        (the record's ``unique`` is False; ``Phi`` jumps between the minimizers' fields, and
        at a circle's centre ``ds*/dx`` is unbounded), and where the point is a centre of
        curvature of its closest point (``Omega = 0`` in (3.16), the end of a singular
        branch such as the ellipse's ``(a - b^2/a, 0)``). A controller that feeds ``J``
        forward ((4.3), (4.9)) gets no feed-forward term there and follows ``Phi`` alone for
        that step; ``time_derivative`` is 0 there too.

        Parameters
        ----------
        p : array_like, shape (..., n)
            Query points.
        t : float
            Time, s.

        Returns
        -------
        numpy.ndarray, shape (..., n, n)
            ``J[..., i, j] = dPhi_i / dx_j``, 1/s.
        """
        if self._tv is not None:
            got = self._tv_query(p, t, True, "jacobian")
            if got is not None:
                return got
        jac = self._fast_jac
        if jac and p.__class__ is np.ndarray and p.shape == jac[3].shape and (
                (t.__class__ is float and t - t == 0.0) or t.__class__ is int):
            # One point on the compiled path, as in velocity(): the kernel accepts a float64
            # C-contiguous point only (TypeError otherwise) and checks finiteness.
            try:
                J = np.empty(jac[4])
                if jac[0](p, jac[2], J) == 0:
                    return J
            except TypeError:
                pass
        p = as_points(p, self.dim, "p")
        t = as_finite_scalar(t, "t")
        if self._fast is not None:
            J = self._compiled_jacobian(p)
            if J is not None:
                return J
        rec = self._evaluate(p, t, None)
        return self._derivs(p, t, rec, want_t=False)[0]

    def _derivative_kernel(self, make: Callable[[], Any]) -> Any:
        """``make()``, a compiled record or Jacobian kernel of a field with compiled velocity
        kernels, or None where they do not serve it: a polyline far from the origin
        (``geometry.origin`` set: the kernels return points in the search's frame), or a
        user's callable that numba cannot compile (warned once; the field then takes the numpy
        path for every query)."""
        if isinstance(self.curve, Polyline) and self._shift is not None:
            return None
        try:
            return make()
        except NotCompiledError:
            self._fast = self._fast_one = None
            return None

    def _compiled_jacobian(self, p: np.ndarray) -> np.ndarray | None:
        """The Jacobian from the compiled kernels (static closed polylines and formula
        curves), or None where they do not apply or a point is not finite."""
        jac = self._fast_jac
        if jac is None:
            kernels = self._derivative_kernel(
                lambda: jacobian_kernels(self._fast, self._corner_radius))
            jac = self._fast_jac = False if kernels is None else (
                *kernels, self._fast.handle, self._fast, (self.dim, self.dim))
        if jac is False:
            return None
        n = self.dim
        if p.ndim == 1:
            J = np.empty((n, n))
            status = jac[0](np.ascontiguousarray(p), jac[2], J)
        else:
            q = np.ascontiguousarray(p.reshape(-1, n))
            J = np.empty((len(q), n, n))
            status = jac[1](q, jac[2], J)
            J = J.reshape(p.shape + (n,))
        return J if status == 0 else None

    def time_derivative(self, p: Any, t: float = 0.0) -> np.ndarray:
        """Partial time derivative ``dPhi/dt`` at fixed ``x`` (zero for static curves).

        Closed-form for smooth curves (with ``ds*/dt`` from the optimality condition (3.14)
        and central differences of ``dr/dt`` in ``s`` and ``t``), otherwise a central
        difference in time in which the closest point stays on the branch of ``s*``.

        Parameters
        ----------
        p : array_like, shape (..., n)
            Query points.
        t : float
            Time, s.

        Returns
        -------
        numpy.ndarray, shape (..., n)
            ``dPhi/dt``, units/s^2.
        """
        if (not self.curve.time_varying and p.__class__ is np.ndarray
                and p.shape == (self.dim,) and p.dtype == np.float64
                and (t.__class__ is float or t.__class__ is int)
                and math.isfinite(t) and all(map(math.isfinite, p.tolist()))):
            return np.zeros(self.dim)    # a static curve: one checked point, no other work
        if self._tv is not None:
            got = self._tv_query(p, t, True, "time_derivative")
            if got is not None:
                return got
        p = as_points(p, self.dim, "p")
        t = as_finite_scalar(t, "t")
        if not self.curve.time_varying:
            return np.zeros_like(p)
        rec = self._evaluate(p, t, None)
        return self._derivs(p, t, rec, want_x=False)[1]

    def derivatives(self, p: Any, t: float = 0.0) -> tuple[FieldRecord, np.ndarray, np.ndarray]:
        """The record, the Jacobian and ``dPhi/dt`` at once, sharing one closest-point query.

        This is what a controller calls every step ((4.3) needs all three).

        Parameters
        ----------
        p : array_like, shape (..., n)
            Query points.
        t : float
            Time, s.

        Returns
        -------
        record : FieldRecord
            As :meth:`evaluate`.
        J : numpy.ndarray, shape (..., n, n)
            As :meth:`jacobian`.
        dphi_dt : numpy.ndarray, shape (..., n)
            As :meth:`time_derivative`.
        """
        if self._tv is not None:
            got = self._tv_query(p, t, True)
            if got is not None:
                return got
        p = as_points(p, self.dim, "p")
        t = as_finite_scalar(t, "t")
        rec = self._evaluate(p, t, None)
        J, dt = self._derivs(p, t, rec)
        return rec, J, dt

    def derivatives_from(self, p: Any, t: float, record: FieldRecord
                         ) -> tuple[np.ndarray, np.ndarray]:
        """Jacobian and ``dPhi/dt`` on the branch of an existing record (no new global query).

        Use it with a record from :meth:`evaluate`, :meth:`evaluate_local` or the tie-break:
        the derivatives are those of the field built on the record's closest parameter ``s``.

        Parameters
        ----------
        p : array_like, shape (..., n)
            The query points of ``record``.
        t : float
            Time of ``record``, s.
        record : FieldRecord
            The field at ``p``.

        Returns
        -------
        J : numpy.ndarray, shape (..., n, n)
            ``dPhi/dx``, 1/s.
        dphi_dt : numpy.ndarray, shape (..., n)
            ``dPhi/dt``, units/s^2.
        """
        p = as_points(p, self.dim, "p")
        t = as_finite_scalar(t, "t")
        if not isinstance(record, FieldRecord) or np.shape(record.s) != p.shape[:-1]:
            raise expected("record", f"be the FieldRecord of `p` (leading shape {p.shape[:-1]})",
                           type(record).__name__ if not isinstance(record, FieldRecord)
                           else f"leading shape {np.shape(record.s)}")
        if self._tv is not None:
            got = self._tv_query(p, t, True, "derivatives", record)
            if got is not None:
                return got
        return self._derivs(p, t, record)

    def _derivs(self, p: np.ndarray, t: float, rec: FieldRecord, want_x: bool = True,
                want_t: bool = True) -> tuple[np.ndarray | None, np.ndarray | None]:
        n = self.dim
        lead = p.shape[:-1]
        q = p.reshape(-1, n)
        s = np.reshape(rec.s, -1)
        m = len(s)
        want_t = want_t and self.curve.time_varying
        J = np.zeros((m, n, n)) if want_x else None
        dt = np.zeros((m, n)) if want_t else None
        if m and (want_x or want_t):
            polyline = isinstance(self.curve, Polyline)
            if self.curve.smooth or polyline:
                fd_rows = np.zeros(m, dtype=bool)
                if not self.curve.closed:
                    tol = _END_RTOL * self._span
                    fd_rows = (np.abs(s - self._s_final) <= tol) | (np.abs(s - self._s_first)
                                                                     <= tol)
                Dv = np.reshape(rec.vector, (-1, n))
                branch = None
                if polyline:
                    T0 = self._sign * np.reshape(rec.tangent, (-1, n))
                    branch = self._polyline_branch(s, Dv, T0)
                    fd_rows |= branch[3]
                Ja, dta = self._analytic(q, t, s, Dv, want_x, want_t, branch)
                if want_x:
                    J[:] = Ja
                if want_t:
                    dt[:] = dta
            else:
                fd_rows = np.ones(m, dtype=bool)
            rows = np.nonzero(fd_rows)[0]
            if len(rows):
                Jf, dtf = self._finite_differences(q[rows], t, s[rows], want_x, want_t)
                if want_x:
                    J[rows] = Jf
                if want_t:
                    dt[rows] = dtf
            # No derivative where the closest point is not unique (Phi jumps there).
            several = ~np.reshape(rec.unique, -1)
            if want_x:
                J[several] = 0.0
            if want_t:
                dt[several] = 0.0
        if not self.curve.time_varying:
            dt = np.zeros((m, n))
        return (None if J is None else J.reshape(lead + (n, n)),
                None if dt is None else dt.reshape(lead + (n,)))

    def _finite_differences(self, q: np.ndarray, t: float, s: np.ndarray, want_x: bool,
                            want_t: bool) -> tuple[np.ndarray | None, np.ndarray | None]:
        """Central differences with the closest point kept on the branch of ``s`` (flat)."""
        m, n = q.shape
        J = dt = None
        if want_x:
            h = _FD_SPACE * max(1.0, self.curve.extent)
            E = h * np.eye(n)
            pts = np.concatenate([q[None, :, :] + E[:, None, :],
                                  q[None, :, :] - E[:, None, :]]).reshape(-1, n)
            vel = self._branch_velocity(pts, t, np.tile(s, 2 * n)).reshape(2, n, m, n)
            J = np.moveaxis((vel[0] - vel[1]) / (2 * h), 0, -1)
        if want_t:
            h = _FD_TIME * max(1.0, abs(t))
            dt = (self._branch_velocity(q, t + h, s) - self._branch_velocity(q, t - h, s)) / (2 * h)
        return J, dt

    def _branch_velocity(self, q: np.ndarray, t: float, s_star: np.ndarray) -> np.ndarray:
        cp = self.curve.closest_near(q, s_star, t)
        return self._forward(q, t, cp.s, cp.vector, cp.tangent).vel

    def _polyline_branch(self, s: np.ndarray, Dv: np.ndarray, T0: np.ndarray
                         ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """The closest point's derivatives on the branch of ``s*`` of a polyline (flat batch).

        Inside segment ``k`` the closest point is the foot on that segment's line, so
        ``ds*/dx = d_k`` (unit direction: Lemma 3 with ``r'' = 0``, ``Omega = 1``) and the
        tangent is constant. At a vertex joining two segments the closest point is the vertex
        (``ds*/dx = 0``, ``dD/dx = I``) and the tangent is the rounded corner's (3.13),
        ``T* = P/|P|`` with ``P = a - (a.n) n``, ``a`` the sum of the two directions and
        ``n = D/|D|``, whose derivative is ``(I - T* T*^T)/|P| dP/dx``, ``dn/dx =
        (I - n n^T)/|D|``. That derivative is that of a tangent turning round the vertex,
        about ``1/|D|``; it is taken at the distance ``max(|D|, r_c)``, ``r_c =``
        :data:`_CORNER_RADIUS_RTOL` ``* max(1, extent)``, so that the Jacobian stays bounded
        (by about ``v_r (3 G'(0) + 2 / r_c)``) as a robot passes over a vertex: it is exact
        wherever ``|D| >= r_c``.

        ``T0`` is the record's unit tangent in the curve's direction (before ``reverse``).

        Returns
        -------
        T0 : numpy.ndarray, shape (m, n)
            ``T0`` itself.
        ds_dx : numpy.ndarray, shape (m, n)
            ``ds*/dx`` (zero at a vertex).
        dT0 : numpy.ndarray, shape (m, n, n)
            ``dT0/dx`` (zero inside a segment).
        fd : numpy.ndarray of bool, shape (m,)
            Rows left to the branch-keeping central difference: vertices where the polyline
            doubles back (the half-circle tangent of :meth:`Polyline._corner_tangent`).
        """
        curve = self.curve
        geometry = curve.geometry
        dirs = geometry.directions
        m, n = Dv.shape
        nseg = len(geometry.lengths)
        # The segment holding s (Polyline.derivatives' rule) and the arc length into it.
        k = np.clip(np.searchsorted(geometry.cumulative, s, side="right") - 1, 0, nseg - 1)
        local = s - geometry.cumulative[k]
        length = geometry.lengths[k]
        tol = _END_RTOL * self._span
        at_start = local <= tol
        at_end = local >= length - tol
        D = _row_norm(Dv)
        if curve.closed:
            vertex = at_start | at_end
        else:
            vertex = (at_start & (k > 0)) | (at_end & (k < nseg - 1))
        ds_dx = np.where(vertex[:, None], 0.0, dirs[k])
        dT0 = np.zeros((m, n, n))
        fd = np.zeros(m, dtype=bool)
        idx = np.flatnonzero(vertex & (D > 0))
        if idx.size:
            kc = k[idx]
            other = np.where(at_start[idx], kc - 1, kc + 1) % nseg
            avg = dirs[kc] + dirs[other]
            nh = Dv[idx] / D[idx, None]
            an = np.sum(avg * nh, axis=-1)
            proj = avg - an[:, None] * nh
            pn = _row_norm(proj)
            fd[idx] = pn <= _HAIRPIN_RTOL * np.maximum(_row_norm(avg), 1.0)
            r_c = self._corner_radius
            eye = np.eye(n)[None]
            dn = (eye - nh[:, :, None] * nh[:, None, :]) / np.maximum(D[idx], r_c)[:, None, None]
            dproj = -(nh[:, :, None] * np.einsum("mi,mij->mj", avg, dn)[:, None, :]
                      + an[:, None, None] * dn)
            Tc = T0[idx]
            pns = np.where(fd[idx], 1.0, pn)
            dT0[idx] = np.einsum("mij,mjk->mik", eye - Tc[:, :, None] * Tc[:, None, :],
                                 dproj) / pns[:, None, None]
        return T0, ds_dx, dT0, fd

    def _analytic(self, q: np.ndarray, t: float, s: np.ndarray, Dv: np.ndarray, want_x: bool,
                  want_t: bool, branch: tuple | None = None) -> tuple[np.ndarray, np.ndarray]:
        """Closed-form dPhi/dx and dPhi/dt of (3.30) on a flat batch (interior closest points).

        Every quantity is differentiated along ``k`` variations at once (the ``n`` coordinates
        and, when wanted, time), carried on a trailing axis. ``branch`` is a static polyline's
        closest-point derivatives (:meth:`_polyline_branch`); without it the curve's
        ``r'`` and ``r''`` give them (Lemma 3).
        """
        m, n = q.shape
        curve = self.curve
        tv = curve.time_varying
        if branch is None:
            _, d1, d2 = curve.evaluate(s, t, 2)
            sp = _row_norm(d1)
            T0 = d1 / sp[:, None]
        else:
            # Arc length along a straight segment: |r'| = 1, r'' = 0.
            T0, d1, dT0, _ = branch
            d2 = np.zeros_like(d1)
            sp = np.ones(m)
        f = self._forward(q, t, s, Dv, T0)
        D, nhat, T, G, H = f.D, f.nhat, f.T, f.G, f.H
        bend = np.sum(d2 * Dv, axis=-1)
        omega = sp**2 - bend                                   # |r'|^2 Omega (3.16)
        # x at a centre of curvature of x* (Omega = 0 to rounding): ds*/dx is unbounded, the
        # field has no derivative there; those rows get 0 (see jacobian).
        focal = np.abs(omega) <= FOCAL_RTOL * (sp**2 + np.abs(bend))
        omega = np.where(focal, 1.0, omega)
        ds_dx = d1 / omega[:, None]                            # (3.15) in any parameter
        k = (n if want_x else 0) + (1 if want_t else 0)
        ds = np.zeros((m, k))
        dDv = np.zeros((m, n, k))
        dT_extra = np.zeros((m, n, k))
        if want_x:
            ds[:, :n] = ds_dx
            dDv[:, :, :n] = np.eye(n)[None]
        if tv:
            rt = f.rt
            hs = _FD_PARAM * self._span
            both = curve.dr_dt(curve.wrap(np.concatenate([s + hs, s - hs])), t)
            m1 = (both[:m] - both[m:]) / (2 * hs)              # d(dr/dt)/ds
        if want_t:
            ds[:, -1] = (np.sum(m1 * Dv, axis=-1) - np.sum(d1 * rt, axis=-1)) / omega
            dDv[:, :, -1] = -rt
            # dT/dt at fixed s
            dT_extra[:, :, -1] = self._sign * (m1 - np.sum(m1 * T0, -1, keepdims=True) * T0) \
                / sp[:, None]
        dDv -= d1[:, :, None] * ds[:, None, :]                 # I - dx*/dx (3.18), -dx*/dt
        dD = np.einsum("mi,mik->mk", nhat, dDv)
        dT_ds = self._sign * (d2 - np.sum(d2 * T0, -1, keepdims=True) * T0) / sp[:, None]
        dT = dT_ds[:, :, None] * ds[:, None, :] + dT_extra
        if branch is not None and want_x:
            dT[:, :, :n] += self._sign * dT0
        # Gain and its variation.
        if self._singular_tree is not None:
            E, idx = f.E, f.E_idx
            G_D, G_E = self.gain.partials(D, E)
            dG = G_D[:, None] * dD
            if want_x:
                Esafe = np.where(E > 0, E, 1.0)
                grad_E = (q - self._singular_tree.data[idx]) / Esafe[:, None]
                dG[:, :n] += G_E[:, None] * grad_E
            g_over_d = np.where(f.pos, G / f.Dsafe, G_D)
        else:
            G_D = self.gain.dG(D)
            dG = G_D[:, None] * dD
            g_over_d = np.where(f.pos, G / f.Dsafe, self.gain.dG(np.zeros_like(D)))
        Hsafe = np.where(H > 0, H, 1.0)
        dH = np.where((H > 0)[:, None], -(G / Hsafe)[:, None] * dG, 0.0)
        # Convergent part -G nhat = -(G/D) D, finite at D = 0.
        dC = -(g_over_d[:, None, None] * dDv
               + nhat[:, :, None] * (dG - g_over_d[:, None] * dD)[:, None, :])
        # Traversal part w H T.
        w = f.w
        if w is None:
            dHw = dH
            Hw = H
        else:
            x = f.ramp_x
            inside = (x > 0) & (x < 1)
            dw_dx = np.where(inside, 2.0 - 2.0 * x, 0.0)
            drem = np.zeros((m, k))
            drem[:] = (-self._sign * sp)[:, None] * ds
            if want_t and len(f.ramp_idx):
                idx = f.ramp_idx
                h = _FD_TIME * max(1.0, abs(t))
                drem[idx, -1] += (self._remaining(s[idx], t + h)
                                  - self._remaining(s[idx], t - h)) / (2 * h)
            dw = (dw_dx / self.stop_distance)[:, None] * drem
            Hw = H * w
            dHw = dH * w[:, None] + H[:, None] * dw
        dTr = T[:, :, None] * dHw[:, None, :] + Hw[:, None, None] * dT
        nrm = f.nrm
        dphi_s = (dC + dTr) / nrm[:, None, None]
        phi_s = f.phi_s
        eta = f.eta
        if tv:
            drt = m1[:, :, None] * ds[:, None, :]
            if want_t:
                h = _FD_TIME * max(1.0, abs(t))
                sw = curve.wrap(s)
                drt[:, :, -1] += (curve.dr_dt(sw, t + h) - curve.dr_dt(sw, t - h)) / (2 * h)
            rtT = np.sum(rt * T, axis=-1)
            dphi_t = (drt - T[:, :, None] * np.einsum("mi,mik->mk", T, drt)[:, None, :]
                      - T[:, :, None] * np.einsum("mi,mik->mk", rt, dT)[:, None, :]
                      - rtT[:, None, None] * dT)
            phi_t = f.phi_t
            b, sq = f.b, f.sq
            db = (np.einsum("mik,mi->mk", dphi_s, phi_t) + np.einsum("mi,mik->mk", phi_s,
                                                                    dphi_t))
            dc = 2.0 * np.einsum("mi,mik->mk", phi_t, dphi_t)
            sqs = np.where(sq > 0, sq, 1.0)
            deta = -db + (b[:, None] * db - 0.5 * dc) / sqs[:, None]
            dvel = (phi_s[:, :, None] * deta[:, None, :] + eta[:, None, None] * dphi_s + dphi_t)
            bad = ~f.speed_ok
            if np.any(bad):
                # Best effort: Phi = v_r Phi_T / ||Phi_T||.
                ft = np.where(f.ft > 0, f.ft, 1.0)
                u = phi_t / ft[:, None]
                proj = dphi_t - u[:, :, None] * np.einsum("mi,mik->mk", u, dphi_t)[:, None, :]
                dvel = np.where(bad[:, None, None], (self.speed / ft)[:, None, None] * proj,
                                dvel)
        else:
            dvel = eta[:, None, None] * dphi_s
        dvel[focal] = 0.0
        J = dvel[:, :, :n] if want_x else None
        dt = dvel[:, :, -1] if want_t else None
        return J, dt

    # ------------------------------------------------------------------ curve motion
    def max_local_speed(self, t0: float = 0.0, t1: float | None = None) -> float:
        """``v_m`` of (3.10)/(3.31): the largest ``||Pi_T dr/dt||`` over the curve and a window.

        Evaluated on the curve itself (``Pi_T dD/dt = -Pi_T dr/dt`` at the closest point), on a
        grid of parameters and times, then refined around the largest sample.

        Parameters
        ----------
        t0 : float
            Start of the window, s.
        t1 : float, optional
            End of the window, s; defaults to ``t0``.

        Returns
        -------
        float
            ``v_m``, units/s (0 for static curves).
        """
        t0 = as_finite_scalar(t0, "t0")
        t1 = t0 if t1 is None else as_finite_scalar(t1, "t1")
        if t1 < t0:
            raise expected("t1", f"be >= t0 = {t0:g}", t1)
        if not self.curve.time_varying:
            return 0.0
        curve = self.curve
        s = curve.parameter_grid(_VM_SAMPLES_S)
        times = np.linspace(t0, t1, _VM_SAMPLES_T if t1 > t0 else 1)

        def normal_speed(ss: np.ndarray, tt: float) -> np.ndarray:
            ss = curve.wrap(ss)
            v = curve.dr_dt(ss, tt)
            T = curve.tangent(ss, tt)
            return np.linalg.norm(v - np.sum(v * T, axis=-1, keepdims=True) * T, axis=-1)

        best, arg = -1.0, (s[0], t0)
        for tt in times:
            vals = normal_speed(s, tt)
            i = int(np.argmax(vals))
            if vals[i] > best:
                best, arg = float(vals[i]), (s[i], tt)
        from scipy.optimize import minimize

        ds = s[1] - s[0]
        dt = (times[1] - times[0]) if len(times) > 1 else 0.0

        def neg(x: np.ndarray) -> float:
            tt = float(np.clip(x[1], t0, t1))
            return -float(normal_speed(np.array([x[0]]), tt)[0])

        sol = minimize(neg, np.array(arg), method="Nelder-Mead",
                       options={"initial_simplex": np.array(
                           [arg, (arg[0] + ds, arg[1]), (arg[0], arg[1] + dt if dt else 1e-3)]),
                           "xatol": 1e-10, "fatol": 1e-14})
        return float(max(best, -sol.fun))

    # ------------------------------------------------------------------ singular set
    def singular_set(self, resolution: int = 400, margin: float = 0.5) -> np.ndarray:
        """Sample the set of points with several closest points (the complement of U).

        On a grid over the curve's bounding box (grown by ``margin`` times its size), every
        pair of neighbours whose closest points are far apart is bisected onto the jump, and
        kept when the closest point still jumps there (a steep but continuous change, near a
        centre of curvature, is dropped). For closed curves, every grid cell around which the
        closest parameter winds once (an isolated singular point, such as a circle's centre) is
        refined by subdivision. 2D curves only.

        Parameters
        ----------
        resolution : int
            Grid points along the longer side.
        margin : float
            Growth of the bounding box, as a fraction of its size.

        Returns
        -------
        numpy.ndarray, shape (k, 2)
            Points of the singular set (about one per grid step along it).
        """
        if self.dim != 2:
            raise expected("curve", "be planar (dim 2) to sample its singular set", self.dim)
        if int(resolution) != resolution or resolution < 8:
            raise expected("resolution", "be an integer >= 8", resolution)
        margin = float(margin)
        if not np.isfinite(margin) or margin < 0:
            raise expected("margin", "be >= 0", margin)
        return _singular_set_2d(self.curve, int(resolution), margin)


def _flat_closest(cp: ClosestPoint) -> dict[str, np.ndarray]:
    """The fields of a closest-point record as copies with one leading axis."""
    m = int(np.size(cp.distance))
    nd = np.ndim(cp.distance)
    return {name: np.array(getattr(cp, name), copy=True).reshape(
        (m,) + np.shape(getattr(cp, name))[nd:]) for name in ClosestPoint.__dataclass_fields__}


def _replace_rows(flat: dict[str, np.ndarray], rows: np.ndarray, src: dict[str, np.ndarray],
                  pick: np.ndarray) -> None:
    """``flat[name][rows] = src[name][pick]`` for every field (candidate lists NaN-padded)."""
    for name, a in flat.items():
        val = src[name][pick]
        if name == "candidates" and val.shape[-1] != a.shape[-1]:
            k = max(val.shape[-1], a.shape[-1])
            a = flat[name] = np.concatenate([a, np.full((len(a), k - a.shape[-1]), np.nan)],
                                            axis=-1)
            val = np.concatenate([val, np.full((len(val), k - val.shape[-1]), np.nan)], axis=-1)
        a[rows] = val


def _doubles_back(curve: Curve) -> bool:
    """Whether ``curve`` is a polyline with a vertex where it doubles back (consecutive
    directions opposite, to a tolerance wide enough to include every vertex whose tangent
    :meth:`Polyline._corner_tangent` rounds as a half circle)."""
    if not isinstance(curve, Polyline):
        return False
    d = curve.geometry.directions
    if len(d) < 2:
        return False
    pairs = np.vstack([d, d[:1]]) if curve.closed else d
    return bool(np.any(_row_norm(pairs[1:] + pairs[:-1]) <= _HAIRPIN_RTOL))


def _singular_set_2d(curve: Curve, resolution: int, margin: float) -> np.ndarray:
    pts = curve.sample(1024)[1]
    lo, hi = pts.min(axis=0), pts.max(axis=0)
    size = hi - lo
    lo, hi = lo - margin * size, hi + margin * size
    h = float(np.max(hi - lo)) / resolution
    xs = np.arange(lo[0], hi[0] + h, h)
    ys = np.arange(lo[1], hi[1] + h, h)
    grid = np.stack(np.meshgrid(xs, ys), axis=-1)
    cp = curve.closest(grid)
    pt = cp.point
    jump_tol = _SINGULAR_JUMP_RTOL * max(1.0, curve.extent)
    out = [grid[~cp.unique]]
    # Edges: bisect onto the largest jump of the closest point, keep real discontinuities.
    for axis in (0, 1):
        a = [slice(None), slice(None)]
        b = [slice(None), slice(None)]
        a[axis], b[axis] = slice(None, -1), slice(1, None)
        mask = np.linalg.norm(pt[tuple(a)] - pt[tuple(b)], axis=-1) > 4.0 * h
        pa, pb = grid[tuple(a)][mask], grid[tuple(b)][mask]
        xa, xb = pt[tuple(a)][mask], pt[tuple(b)][mask]
        for _ in range(_SINGULAR_BISECTIONS):
            if len(pa) == 0:
                break
            mid = 0.5 * (pa + pb)
            xm = curve.closest(mid).point
            left = (np.linalg.norm(xm - xa, axis=-1) >= np.linalg.norm(xm - xb, axis=-1))[:, None]
            pb, xb = np.where(left, mid, pb), np.where(left, xm, xb)
            pa, xa = np.where(left, pa, mid), np.where(left, xa, xm)
        keep = np.linalg.norm(xa - xb, axis=-1) > jump_tol
        out.append(0.5 * (pa + pb)[keep])
    if curve.closed:
        out.append(_winding_points(curve, grid, cp.s, h))
    return np.concatenate(out)


def _winding(curve: Curve, s_corners: np.ndarray) -> np.ndarray:
    """Winding number of the closest parameter around cells, corners ``(..., 4)`` in order."""
    s0, s1 = curve.interval
    span = s1 - s0
    ang = 2.0 * np.pi * (s_corners - s0) / span
    d = np.diff(np.concatenate([ang, ang[..., :1]], axis=-1), axis=-1)
    d = (d + np.pi) % (2.0 * np.pi) - np.pi
    return np.rint(d.sum(axis=-1) / (2.0 * np.pi)).astype(int)


def _winding_points(curve: Curve, grid: np.ndarray, s: np.ndarray, h: float) -> np.ndarray:
    """Cells around which ``s*`` winds, refined by subdivision onto a singular point."""
    corners = np.stack([s[:-1, :-1], s[:-1, 1:], s[1:, 1:], s[1:, :-1]], axis=-1)
    wind = _winding(curve, corners) != 0
    lo = grid[:-1, :-1][wind]                       # lower-left corner of each cell
    if len(lo) == 0:
        return np.empty((0, 2))
    size = h
    offs = np.array([[0.0, 0.0], [1.0, 0.0], [1.0, 1.0], [0.0, 1.0]])
    sub = np.array([[0.0, 0.0], [0.5, 0.0], [0.5, 0.5], [0.0, 0.5]])
    for _ in range(_SINGULAR_SUBDIVISIONS):
        size *= 0.5
        # Corners of the 4 subcells (a 3 x 3 lattice), then the first subcell that winds.
        cand = lo[:, None, :] + 2.0 * size * sub[None, :, :]           # (c, 4, 2)
        cpts = cand[:, :, None, :] + size * offs[None, None, :, :]     # (c, 4, 4, 2)
        sc = curve.closest(cpts.reshape(-1, 2)).s.reshape(cpts.shape[:-1])
        w = _winding(curve, sc) != 0
        has = w.any(axis=1)
        first = np.argmax(w, axis=1)
        lo = np.where(has[:, None], cand[np.arange(len(lo)), first], lo)
    return lo + 0.5 * size
