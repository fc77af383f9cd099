"""The Euclidean distance vector field Phi of (3.30), its Jacobian and its time derivative."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from .._validation import as_finite_scalar, as_points, as_positive, expected
from ..curves import ClosestPoint, Curve
from .gains import Gain, SingularAwareGain, atan

__all__ = ["VectorField", "FieldRecord", "SpeedAssumptionError"]

#: Spatial step of the branch-keeping central differences, relative to the curve's size.
_FD_SPACE = 1e-6
#: Time step of the branch-keeping central differences, s.
_FD_TIME = 1e-5
#: Time samples per second (and parameter samples) used to bound v_m over a window.
_VM_SAMPLES_S = 512
_VM_SAMPLES_T = 200


class SpeedAssumptionError(ValueError):
    """The curve moves faster than the field speed: ``||Pi_T dr/dt|| >= v_r`` (Assumption 3)."""


@dataclass(frozen=True)
class FieldRecord:
    """Everything the field computes at query points; leading shape ``...`` of ``p``.

    Attributes
    ----------
    velocity : numpy.ndarray, shape (..., n)
        The field ``Phi`` (3.30), units/s; ``||Phi|| = v_r`` (except near an open curve's stop).
    distance : numpy.ndarray, shape (...)
        ``D`` (3.4).
    vector : numpy.ndarray, shape (..., n)
        Distance vector ``D = x - x*`` (3.3).
    s : numpy.ndarray, shape (...)
        Closest parameter ``s*`` used.
    point : numpy.ndarray, shape (..., n)
        Closest point ``x*``.
    tangent : numpy.ndarray, shape (..., n)
        Unit tangent in the direction of travel (``-T*`` when reversed).
    convergent : numpy.ndarray, shape (..., n)
        ``-eta G grad D`` (3.24) scaled by eta.
    traversal : numpy.ndarray, shape (..., n)
        ``eta H T*`` (3.25) scaled by eta.
    feedforward : numpy.ndarray, shape (..., n)
        ``Phi_T = -Pi_T dD/dt = Pi_T dr/dt`` (3.26).
    eta : numpy.ndarray, shape (...)
        Normalization factor (3.29).
    G : numpy.ndarray, shape (...)
        Gain value at ``D``.
    unique : numpy.ndarray of bool, shape (...)
        Whether the closest point was unique (the point is in U).
    choice : numpy.ndarray of int, shape (...)
        Which minimizer was used (0: the best; >0: another one chosen by the tie-break on the
        previous velocity, Section 3.3.1).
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


class VectorField:
    """The Euclidean distance vector field ``Phi(x, t)`` of (3.30) for a curve.

    ``Phi = -eta G(D) grad D + eta H(D) T* + Phi_T``, with ``Phi_T = Pi_T dr/dt`` at the closest
    point and ``eta`` from (3.29), so that ``||Phi|| = v_r`` exactly, for static and
    time-varying curves alike.

    Parameters
    ----------
    curve : Curve
        The curve to converge to and circulate.
    speed : float
        ``v_r``, the field's constant speed, units/s.
    gain : Gain or SingularAwareGain, optional
        G-type function; ``gains.atan(k_f=1)`` by default.
    reverse : bool
        Travel towards decreasing ``s``.
    strict : bool
        Raise :class:`SpeedAssumptionError` where ``||Phi_T|| >= v_r`` (Assumption 3). With
        ``strict=False`` (best effort) the field there is ``Phi_T`` clipped to ``v_r`` and the
        record's ``speed_ok`` is False.
    stop_distance : float, optional
        Open curves only: over this arc length before the final end the traversal component
        fades out, so the robot converges to the end point and stops there. Defaults to
        ``min(length / 10, speed * 1 s)``. Use ``stop_distance=0`` for the plain formula (the
        robot then overshoots the end and circles back to it).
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
        self.reverse = bool(reverse)
        self.strict = bool(strict)
        self._sign = -1.0 if self.reverse else 1.0
        if curve.closed:
            self.stop_distance = 0.0
        elif stop_distance is None:
            self.stop_distance = min(curve.length() / 10.0, self.speed * 1.0)
        else:
            self.stop_distance = float(stop_distance)
            if not np.isfinite(self.stop_distance) or self.stop_distance < 0:
                raise expected("stop_distance", "be >= 0", stop_distance)
        self._singular_tree = None
        if isinstance(gain, SingularAwareGain):
            pts = self.singular_set() if singular_set is None else as_points(
                singular_set, curve.dim, "singular_set")
            from scipy.spatial import cKDTree

            self._singular_tree = cKDTree(pts.reshape(-1, curve.dim))

    @property
    def dim(self) -> int:
        """Dimension of the space."""
        return self.curve.dim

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
            field is closest to it is used (Section 3.3.1), otherwise the best one.

        Returns
        -------
        FieldRecord
            Record with the leading shape of ``p``.
        """
        p = as_points(p, self.dim, "p")
        t = as_finite_scalar(t, "t")
        cp = self.curve.closest(p, t)
        return self._tie_break(p, t, cp, previous)

    def evaluate_local(self, p: Any, s_previous: Any, t: float = 0.0,
                       window: float | None = None) -> FieldRecord:
        """The field with the closest point searched near a previous parameter (5.1).

        For self-intersecting curves: the warm start keeps the robot on its branch at a
        crossing. Feed the returned ``s`` back as the next ``s_previous``.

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

        Returns
        -------
        FieldRecord
            Record with the leading shape of ``p``.
        """
        p = as_points(p, self.dim, "p")
        t = as_finite_scalar(t, "t")
        return self.from_closest(p, t, self.curve.closest_local(p, s_previous, t, window=window))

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
        """
        return self.evaluate(p, t, previous).velocity

    def _tie_break(self, p: np.ndarray, t: float, cp: ClosestPoint, previous: Any) -> FieldRecord:
        rec = self.from_closest(p, t, cp)
        if previous is None or np.all(cp.unique):
            return rec
        prev = np.broadcast_to(as_points(previous, self.dim, "previous"), p.shape)
        best_err = np.linalg.norm(rec.velocity - prev, axis=-1)
        out = {f: np.array(getattr(rec, f), copy=True) for f in rec.__dataclass_fields__}
        for k in range(1, cp.candidates.shape[-1]):
            s_k = cp.candidates[..., k]
            use = ~cp.unique & np.isfinite(s_k)
            if not np.any(use):
                continue
            q = p[use]
            alt_cp = self.curve.closest_near(q, s_k[use], t)
            alt = self.from_closest(q, t, alt_cp)
            err = np.linalg.norm(alt.velocity - prev[use], axis=-1)
            better = err < best_err[use]
            idx = tuple(ix[better] for ix in np.nonzero(use))
            for f in out:
                if f == "choice":
                    continue
                val = getattr(alt, f)
                out[f][idx] = val[better]
            out["choice"][idx] = k
            out["unique"][idx] = False
            best_err[idx] = err[better]
        return FieldRecord(**out)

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
        D = cp.distance
        Dv = cp.vector
        T = self._sign * cp.tangent
        safe = np.where(D > 0, D, 1.0)
        grad = Dv / safe[..., None]                      # grad D = D / ||D|| (3.19)
        G = self._G(p, D)
        H = np.sqrt(np.maximum(1.0 - G * G, 0.0))
        H = H * self._end_weight(cp.s)
        phi_s = -G[..., None] * grad + H[..., None] * T    # (3.24) + (3.25)
        if self.curve.time_varying:
            drdt = self.curve.dr_dt(cp.s.reshape(-1), t).reshape(Dv.shape)
            phi_t = drdt - np.sum(drdt * T, axis=-1, keepdims=True) * T   # Pi_T dr/dt (3.26)
        else:
            phi_t = np.zeros_like(Dv)
        b = np.sum(phi_s * phi_t, axis=-1)
        disc = b * b + self.speed**2 - np.sum(phi_t * phi_t, axis=-1)
        ft = np.linalg.norm(phi_t, axis=-1)
        speed_ok = ft < self.speed
        if self.strict and not np.all(speed_ok):
            raise SpeedAssumptionError(
                f"The curve moves faster than the field speed: ||Pi_T dr/dt|| = {ft.max():.4g} "
                f">= speed = {self.speed:g} at t = {t:g} (Assumption 3). Raise `speed`, slow the "
                "curve, or pass strict=False for a best-effort field flagged in `speed_ok`.")
        eta = -b + np.sqrt(np.maximum(disc, 0.0))           # (3.29)
        eta = np.where(speed_ok, eta, 0.0)
        phi_t_used = np.where(speed_ok[..., None], phi_t,
                              phi_t * (self.speed / np.where(ft > 0, ft, 1.0))[..., None])
        conv = -(eta * G)[..., None] * grad
        trav = (eta * H)[..., None] * T
        vel = conv + trav + phi_t_used                    # (3.30)
        return FieldRecord(
            velocity=vel, distance=D, vector=Dv, s=cp.s, point=cp.point, tangent=T,
            convergent=conv, traversal=trav, feedforward=phi_t_used, eta=eta, G=G,
            unique=cp.unique, choice=np.zeros(D.shape, dtype=np.int64), speed_ok=speed_ok)

    def _G(self, p: np.ndarray, D: np.ndarray) -> np.ndarray:
        if self._singular_tree is not None:
            E, _ = self._singular_tree.query(p.reshape(-1, self.dim))
            return self.gain(D, E.reshape(D.shape))
        return self.gain(D)

    def _end_weight(self, s: np.ndarray) -> np.ndarray:
        """Traversal weight of an open curve: 1 away from the final end, fading to 0 there."""
        if self.curve.closed or self.stop_distance <= 0:
            return np.ones(np.shape(s))
        s0, s1 = self.curve.interval
        end = s0 if self.reverse else s1
        remaining = np.abs(self.curve.arc_length(np.full(np.shape(s), end))
                           - self.curve.arc_length(s))
        x = np.clip(remaining / self.stop_distance, 0.0, 1.0)
        return x * x * (3.0 - 2.0 * x)   # smoothstep: C1 at both ends of the ramp

    # ------------------------------------------------------------------ derivatives
    def jacobian(self, p: Any, t: float = 0.0) -> np.ndarray:
        """Jacobian ``J_Phi = dPhi/dx``.

        Analytic for static smooth curves, from Lemma 3 generalized to any regular parameter:
        ``ds*/dx = r' / (|r'|^2 - r''.D)`` (the thesis' ``T*/Omega`` in arc length). Otherwise
        (time-varying curves, polylines, open-curve stops, the gain (3.45)) a central finite
        difference in which every perturbed point keeps the closest point on the branch of
        ``s*`` (a warm-started local search), so the derivative is the one of the smooth branch.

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
        p = as_points(p, self.dim, "p")
        t = as_finite_scalar(t, "t")
        rec = self.evaluate(p, t)
        return self._jacobian_from(p, t, rec)

    def _analytic(self) -> bool:
        return (self.curve.smooth and not self.curve.time_varying
                and self._singular_tree is None
                and (self.curve.closed or self.stop_distance <= 0))

    def _jacobian_from(self, p: np.ndarray, t: float, rec: FieldRecord) -> np.ndarray:
        if self._analytic():
            return self._jacobian_static(rec, t)
        n = self.dim
        h = _FD_SPACE * max(1.0, self.curve._scale)
        J = np.empty(p.shape + (n,))
        for j in range(n):
            e = np.zeros(n)
            e[j] = h
            plus = self._branch_velocity(p + e, t, rec.s)
            minus = self._branch_velocity(p - e, t, rec.s)
            J[..., :, j] = (plus - minus) / (2 * h)
        return J

    def _branch_velocity(self, p: np.ndarray, t: float, s_star: np.ndarray) -> np.ndarray:
        cp = self.curve.closest_near(p, s_star, t)
        return self.from_closest(p, t, cp).velocity

    def _jacobian_static(self, rec: FieldRecord, t: float) -> np.ndarray:
        """Analytic ``J_Phi`` for a static smooth curve (``eta = v_r``, ``Phi_T = 0``)."""
        n = self.dim
        _, d1, d2 = self.curve._eval(rec.s, t, 2)
        Dv, D = rec.vector, rec.distance
        speed1 = np.linalg.norm(d1, axis=-1)
        T0 = d1 / speed1[..., None]
        omega = speed1**2 - np.sum(d2 * Dv, axis=-1)          # |r'|^2 Omega (3.16)
        ds_dx = d1 / omega[..., None]                           # (3.15) in any parameter
        eye = np.eye(n)
        dD_dx = eye - d1[..., :, None] * ds_dx[..., None, :]    # I - dx*/dx (3.18)
        dT_ds = (d2 - np.sum(d2 * T0, axis=-1, keepdims=True) * T0) / speed1[..., None]
        dT_dx = self._sign * dT_ds[..., :, None] * ds_dx[..., None, :]
        G = rec.G
        dG = self.gain.dG(D)
        H = np.sqrt(np.maximum(1.0 - G * G, 0.0))
        dH = np.where(H > 0, -G * dG / np.where(H > 0, H, 1.0), 0.0)
        safe = np.where(D > 0, D, 1.0)
        g_over_d = np.where(D > 0, G / safe, self.gain.dG(np.zeros_like(D)))
        nhat = Dv / safe[..., None]
        # -G nhat = -(G/D) D: derivative -(G/D) dD/dx - (G' - G/D) nhat nhat^T (finite at D = 0)
        conv = -(g_over_d[..., None, None] * dD_dx
                 + (dG - g_over_d)[..., None, None] * nhat[..., :, None] * nhat[..., None, :])
        trav = (dH[..., None, None] * rec.tangent[..., :, None] * nhat[..., None, :]
                + H[..., None, None] * dT_dx)
        return self.speed * (conv + trav)

    def time_derivative(self, p: Any, t: float = 0.0) -> np.ndarray:
        """Partial time derivative ``dPhi/dt`` at fixed ``x`` (zero for static curves).

        A central difference in time in which the closest point stays on the branch of ``s*``.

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
        p = as_points(p, self.dim, "p")
        t = as_finite_scalar(t, "t")
        if not self.curve.time_varying:
            return np.zeros_like(p)
        rec = self.evaluate(p, t)
        return self._time_derivative_from(p, t, rec)

    def _time_derivative_from(self, p: np.ndarray, t: float, rec: FieldRecord) -> np.ndarray:
        if not self.curve.time_varying:
            return np.zeros_like(p)
        h = _FD_TIME
        plus = self._branch_velocity(p, t + h, rec.s)
        minus = self._branch_velocity(p, t - h, rec.s)
        return (plus - minus) / (2 * h)

    def derivatives(self, p: Any, t: float = 0.0) -> tuple[FieldRecord, np.ndarray, np.ndarray]:
        """The record, the Jacobian and ``dPhi/dt`` at once, sharing one closest-point query.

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
        p = as_points(p, self.dim, "p")
        t = as_finite_scalar(t, "t")
        rec = self.evaluate(p, t)
        return rec, self._jacobian_from(p, t, rec), self._time_derivative_from(p, t, rec)

    # ------------------------------------------------------------------ curve motion
    def max_local_speed(self, t0: float = 0.0, t1: float | None = None) -> float:
        """``v_m`` of (3.10)/(3.31): the largest ``||Pi_T dr/dt||`` over the curve and a time window.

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
        s = self.curve.parameter_grid(_VM_SAMPLES_S)
        times = np.linspace(t0, t1, _VM_SAMPLES_T if t1 > t0 else 1)

        def normal_speed(ss: np.ndarray, tt: float) -> np.ndarray:
            v = self.curve.dr_dt(ss, tt)
            T = self.curve.tangent(ss, tt)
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

        Points of a grid over the curve's bounding box (grown by ``margin`` times its size)
        whose closest point is not unique, refined onto the set by bisection between grid
        neighbours whose closest parameters lie on different branches. 2D curves only.

        Parameters
        ----------
        resolution : int
            Grid points along the longer side.
        margin : float
            Growth of the bounding box, as a fraction of its size.

        Returns
        -------
        numpy.ndarray, shape (k, 2)
            Points of the singular set.
        """
        if self.dim != 2:
            raise expected("curve", "be planar (dim 2) to sample its singular set", self.dim)
        return _singular_set_2d(self.curve, int(resolution), float(margin))


def _singular_set_2d(curve: Curve, resolution: int, margin: float) -> np.ndarray:
    pts = curve.sample(1024)[1]
    lo, hi = pts.min(axis=0), pts.max(axis=0)
    size = hi - lo
    lo, hi = lo - margin * size, hi + margin * size
    h = float(np.max(hi - lo)) / resolution
    xs = np.arange(lo[0], hi[0] + h, h)
    ys = np.arange(lo[1], hi[1] + h, h)
    X, Y = np.meshgrid(xs, ys)
    grid = np.stack([X, Y], axis=-1)
    cp = curve.closest(grid)
    pt = cp.point
    # Neighbours whose closest points are far apart compared with the grid step straddle the
    # singular set (the closest point jumps there); bisect each such edge onto it.
    out = []
    for axis in (0, 1):
        a = [slice(None), slice(None)]
        b = [slice(None), slice(None)]
        a[axis], b[axis] = slice(None, -1), slice(1, None)
        jump = np.linalg.norm(pt[tuple(a)] - pt[tuple(b)], axis=-1)
        mask = jump > 4.0 * h
        pa, pb = grid[tuple(a)][mask], grid[tuple(b)][mask]
        xa = cp.point[tuple(a)][mask]
        for _ in range(30):
            mid = 0.5 * (pa + pb)
            pm = curve.closest(mid).point
            same = np.linalg.norm(pm - xa, axis=-1) < 4.0 * h
            pa = np.where(same[:, None], mid, pa)
            xa = np.where(same[:, None], pm, xa)
            pb = np.where(same[:, None], pb, mid)
        out.append(0.5 * (pa + pb))
    found = np.concatenate(out) if out else np.empty((0, 2))
    non_unique = grid[~cp.unique]
    return np.concatenate([found, non_unique])
