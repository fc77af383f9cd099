"""The augmented-space field ``Phi_v(s_v, x)`` (3.53) and the propagation law of ``s_v`` (3.56).

Instead of the closest parameter ``s*`` (an optimization at every query), the field is computed
from a virtual parameter ``s_v`` that is a state of the closed loop (Section 3.3.3): the
reference point ``x_v = r(s_v)`` (3.50), the virtual distance vector ``D_v = x - x_v`` (3.51) and
distance ``D_v = ||D_v||`` (3.52) give

    Phi_v = -v_r G(D_v) D_v / D_v + v_r H(D_v) T(s_v)                                   (3.53)

and ``s_v`` evolves by

    ds_v/dt = T(s_v)^T x_dot / Omega_v + k_s D_v^T T(s_v),  Omega_v = 1 - kappa N^T D_v   (3.56)

which keeps ``D_v^T T(s_v) = 0`` (a local closest point) and pulls ``s_v`` back to one when it
is not. Where the curve crosses itself the global closest point jumps from branch to branch,
while ``s_v`` moves continuously along its own branch, so the robot keeps its branch.

``s_v`` is the caller's state: every method takes it as an input and nothing is stored.
Static curves only, as in the thesis.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from .._validation import as_bool, as_finite_array, as_points, as_positive, expected
from ..curves import Curve
from .gains import Gain, atan

__all__ = ["AugmentedField", "AugmentedRecord", "OMEGA_FLOOR", "DEFAULT_SUBSTEPS"]

#: Smallest ``Omega_v`` used in (3.56). ``Omega_v = 0`` on the focal set (3.57) (``N^T D_v =
#: 1/kappa``, the centres of curvature), where (3.56) would divide by zero; below this floor
#: the floor is used instead and the record's ``omega_clamped`` is True. Inside the safe set
#: (3.60), ``D < 1/kappa_max``, ``Omega_v > 0`` and the clamp never acts once ``s_v`` is a local
#: closest point. The floor bounds the feed-forward part of ``ds_v/dt`` by
#: ``|x_dot| / OMEGA_FLOOR`` per unit of arc length.
OMEGA_FLOOR = 1e-2

#: Default number of RK4 substeps of :meth:`AugmentedField.propagate` over one interval.
DEFAULT_SUBSTEPS = 4

_XDOT_MODES = ("field",)

#: Relative size of the normal part of r'' under which the curve counts as flat (kappa = 0),
#: the same test as :meth:`vfnav.curves.Curve.frenet`.
_FLAT_RTOL = 1e-14


@dataclass(frozen=True)
class AugmentedRecord:
    """The augmented field and the rate of ``s_v`` at query points; leading shape ``...``.

    Attributes
    ----------
    velocity : numpy.ndarray, shape (..., n)
        ``Phi_v`` (3.53), units/s. ``||Phi_v|| = v_r`` where ``D_v^T T = 0`` (a local closest
        point); elsewhere the two components are not orthogonal and
        ``||Phi_v||^2 = v_r^2 (1 - 2 G H D_v^T T / D_v)`` (the thesis does not normalize).
    distance : numpy.ndarray, shape (...)
        Virtual distance ``D_v`` (3.52), units.
    vector : numpy.ndarray, shape (..., n)
        Virtual distance vector ``D_v = x - x_v`` (3.51), units.
    s_v : numpy.ndarray, shape (...)
        The virtual parameter, as given (not wrapped into the interval of a closed curve, so it
        counts laps), in the curve's own parameter.
    point : numpy.ndarray, shape (..., n)
        Reference point ``x_v = r(s_v)`` (3.50).
    tangent : numpy.ndarray, shape (..., n)
        Unit tangent ``T(s_v)`` in the direction of travel (``-T`` when reversed).
    normal : numpy.ndarray, shape (..., n)
        Unit normal ``N(s_v)`` (zeros where ``kappa = 0``, Remark 6).
    kappa : numpy.ndarray, shape (...)
        Curvature ``kappa(s_v)``, 1/units.
    omega : numpy.ndarray, shape (...)
        ``Omega_v = 1 - kappa N^T D_v`` as computed (may be <= 0 on or beyond the focal set).
    omega_clamped : numpy.ndarray of bool, shape (...)
        True where ``omega < OMEGA_FLOOR`` (the field's ``omega_floor``) and the floor was used in
        (3.56) (the singular case (3.57)).
    s_v_dot : numpy.ndarray, shape (...)
        ``ds_v/dt`` of (3.56) in the curve's parameter per second, with the ``x_dot`` given to
        :meth:`AugmentedField.evaluate` (``Phi_v`` when none was given).
    orthogonality : numpy.ndarray, shape (...)
        ``D_v^T T(s_v)`` (curve direction), units: zero at a local closest point.
    G : numpy.ndarray, shape (...)
        Gain value ``G(D_v)``.
    convergent : numpy.ndarray, shape (..., n)
        ``-v_r G D_v / D_v``, units/s.
    traversal : numpy.ndarray, shape (..., n)
        ``v_r H T(s_v)``, units/s.
    eta : numpy.ndarray, shape (...)
        ``v_r`` everywhere: for a static curve (3.53) has ``eta = v_r`` and no feed-forward.
    """

    velocity: np.ndarray
    distance: np.ndarray
    vector: np.ndarray
    s_v: np.ndarray
    point: np.ndarray
    tangent: np.ndarray
    normal: np.ndarray
    kappa: np.ndarray
    omega: np.ndarray
    omega_clamped: np.ndarray
    s_v_dot: np.ndarray
    orthogonality: np.ndarray
    G: np.ndarray
    convergent: np.ndarray
    traversal: np.ndarray
    eta: np.ndarray

    # Aliases with the names of FieldRecord, so code that logs a field record
    # (vfnav.control.integrators.field_signals) accepts this one too.
    @property
    def s(self) -> np.ndarray:
        """``s_v``, under the name of :attr:`vfnav.FieldRecord.s`."""
        return self.s_v

    @property
    def unique(self) -> np.ndarray:
        """Always True: ``s_v`` is one parameter, there is no tie to break."""
        return np.ones(np.shape(self.distance), dtype=bool)

    @property
    def feedforward(self) -> np.ndarray:
        """Zeros: static curves only, so (3.53) has no feed-forward term."""
        return np.zeros_like(self.velocity)


class AugmentedField:
    """The augmented-space field ``Phi_v(s_v, x)`` (3.53) with the ``s_v`` law (3.56).

    Parameters
    ----------
    curve : Curve
        A static curve (self-intersecting curves are the point of this field).
    speed : float
        ``v_r``, units/s.
    gain : Gain, optional
        G-type function of ``D_v``; ``gains.atan(k_f=1)`` by default.
    k_s : float
        Gain of the corrective term ``k_s D_v^T T(s_v)`` of (3.56), 1/s (in arc length per
        second per unit of ``D_v^T T``; the thesis writes its unit as m^-2). Since ``s_v`` is
        virtual it can be large without any physical cost.
    reverse : bool
        Travel towards decreasing ``s``. The law (3.56) does not depend on it.
    omega_floor : float
        Smallest ``Omega_v`` used in (3.56), see :data:`OMEGA_FLOOR`.

    Notes
    -----
    The thesis writes (3.56) for the arc length. For a curve in any regular parameter ``s`` the
    reference point moves along the curve at arc-length rate ``sigma_dot`` given by (3.56) with
    the geometric ``T``, ``N``, ``kappa``; the parameter rate is ``sigma_dot / ||r'(s_v)||``.
    This makes the motion of ``x_v`` independent of the parametrization. In arc length, the
    feed-forward term is the exact rate ``ds*/dt`` of Lemma 3 at a local closest point, so
    ``d/dt (D_v^T T) = -k_s Omega_v (D_v^T T)`` for a static curve: the orthogonality error
    decays where ``Omega_v > 0``.

    Two sources of ``x_dot`` are discussed in the thesis (end of Section 3.3.3): the measured
    velocity, so that ``s_v`` stops when the robot stops (a wheel slip, a motion failure); or,
    when no measurement is available, the field itself, ``x_dot = Phi_v``, with which ``s_v``
    keeps moving while the robot stands and the corrective term holds ``x_v`` at a distance set
    by ``k_s`` ahead of it. :meth:`evaluate` and :meth:`s_v_rate` take ``x_dot`` explicitly and
    use ``Phi_v`` when it is omitted.

    Examples
    --------
    >>> import numpy as np
    >>> from vfnav import curves, gains
    >>> from vfnav.field import AugmentedField
    >>> f = AugmentedField(curves.named("trefoil"), speed=1.0, gain=gains.atan(0.5), k_s=1.0)
    >>> s_v = f.initial_parameter([-3.0, -1.0])
    >>> rec = f.evaluate([-3.0, -1.0], s_v)
    >>> round(float(np.linalg.norm(rec.velocity)), 12), bool(abs(rec.orthogonality) < 1e-9)
    (1.0, True)
    """

    def __init__(
        self,
        curve: Curve,
        speed: float,
        gain: Gain | None = None,
        k_s: float = 1.0,
        reverse: bool = False,
        *,
        omega_floor: float = OMEGA_FLOOR,
    ) -> None:
        if not isinstance(curve, Curve):
            raise TypeError(f"Expected `curve` to be a vfnav Curve, got {type(curve).__name__}")
        if curve.time_varying:
            raise expected("curve", "be static (the augmented field of Section 3.3.3 assumes "
                           "a time-invariant curve)", "a time-varying curve")
        self.curve = curve
        self.speed = as_positive(speed, "speed")
        gain = atan(1.0) if gain is None else gain
        if not isinstance(gain, Gain):
            raise TypeError("Expected `gain` to be a vfnav Gain of D_v only (vfnav.gains.atan, "
                            f"rational, reach_quadratic, custom), got {type(gain).__name__}")
        self.gain = gain
        self.k_s = as_positive(k_s, "k_s")
        self.reverse = as_bool(reverse, "reverse")
        self.omega_floor = as_positive(omega_floor, "omega_floor")
        self._sign = -1.0 if self.reverse else 1.0

    @property
    def dim(self) -> int:
        """Dimension of the space."""
        return self.curve.dim

    # ------------------------------------------------------------------ checks
    def _check(self, s_v: Any, p: Any) -> tuple[np.ndarray, np.ndarray]:
        p = as_points(p, self.dim, "p")
        s_v = as_finite_array(s_v, "s_v")
        try:
            lead = np.broadcast_shapes(s_v.shape, p.shape[:-1])
        except ValueError as exc:
            raise expected("s_v", f"broadcast with the leading shape {p.shape[:-1]} of `p`",
                           s_v.shape) from exc
        return (np.broadcast_to(s_v, lead).astype(np.float64),
                np.broadcast_to(p, lead + (self.dim,)).astype(np.float64))

    def _check_xdot(self, x_dot: Any, shape: tuple[int, ...]) -> np.ndarray | None:
        if x_dot is None:
            return None
        x_dot = as_points(x_dot, self.dim, "x_dot")
        try:
            return np.broadcast_to(x_dot, shape)
        except ValueError as exc:
            raise expected("x_dot", f"broadcast with shape {shape}", x_dot.shape) from exc

    # ------------------------------------------------------------------ evaluation
    def evaluate(self, p: Any, s_v: Any, x_dot: Any = None) -> AugmentedRecord:
        """The field (3.53), ``Omega_v`` and ``ds_v/dt`` (3.56) at ``(p, s_v)``.

        The point comes first, as in every query on space (``curve.closest_local(p,
        s_previous)``); the field is static (the curve may not move), so there is no time.

        Parameters
        ----------
        p : array_like, shape (..., n)
            Positions, units; broadcast with ``s_v``.
        s_v : array_like, shape (...)
            Virtual parameters, in the curve's parameter (any real value for a closed curve;
            clipped to the interval of an open one).
        x_dot : array_like, shape (..., n), optional
            Velocity of the robot used in (3.56), units/s: the measured one; ``Phi_v`` when
            omitted (the thesis' option when no measurement is available).

        Returns
        -------
        AugmentedRecord
            Record with the broadcast leading shape of ``s_v`` and ``p``.
        """
        s_v, p = self._check(s_v, p)
        return self._evaluate(s_v, p, self._check_xdot(x_dot, p.shape))

    def _evaluate(self, s_v: np.ndarray, p: np.ndarray, x_dot: np.ndarray | None
                  ) -> AugmentedRecord:
        c = self.curve
        s_q = c.wrap(s_v) if not c.closed else s_v
        # One evaluation of r, r', r'' gives everything; T, N, kappa as in Curve.frenet
        # ((3.5)-(3.8) for any regular parameter), N = 0 where kappa = 0 (Remark 6).
        r, d1, d2 = c.evaluate(s_q, 0.0, 2)
        speed1 = np.linalg.norm(d1, axis=-1)                        # ||r'(s_v)||
        T = d1 / speed1[..., None]
        perp = d2 - np.sum(d2 * T, axis=-1, keepdims=True) * T
        pn = np.linalg.norm(perp, axis=-1)
        flat = pn <= _FLAT_RTOL * np.maximum(np.linalg.norm(d2, axis=-1), 1e-300)
        N = np.where(flat[..., None], 0.0, perp / np.where(flat, 1.0, pn)[..., None])
        kappa = np.where(flat, 0.0, pn / speed1**2)
        Dv = c.difference(p, r)                                     # (3.51)
        D = np.linalg.norm(Dv, axis=-1)                             # (3.52)
        grad = Dv / np.where(D > 0, D, 1.0)[..., None]
        G = self.gain(D)
        H = np.sqrt(np.maximum(1.0 - G * G, 0.0))
        T_travel = self._sign * T
        conv = -(self.speed * G)[..., None] * grad
        trav = (self.speed * H)[..., None] * T_travel
        vel = conv + trav                                           # (3.53)
        omega = 1.0 - kappa * np.sum(N * Dv, axis=-1)               # Omega_v
        clamped = omega < self.omega_floor
        omega_used = np.where(clamped, self.omega_floor, omega)
        xd = vel if x_dot is None else x_dot
        ortho = np.sum(Dv * T, axis=-1)
        sigma_dot = np.sum(T * xd, axis=-1) / omega_used + self.k_s * ortho   # (3.56)
        return AugmentedRecord(
            velocity=vel, distance=D, vector=Dv, s_v=s_v, point=r, tangent=T_travel, normal=N,
            kappa=kappa, omega=omega, omega_clamped=clamped, s_v_dot=sigma_dot / speed1,
            orthogonality=ortho, G=G, convergent=conv, traversal=trav,
            eta=np.full(D.shape, self.speed))

    def velocity(self, p: Any, s_v: Any) -> np.ndarray:
        """The field ``Phi_v(s_v, x)`` (3.53).

        Parameters
        ----------
        p : array_like, shape (..., n)
            Positions, units.
        s_v : array_like, shape (...)
            Virtual parameters.

        Returns
        -------
        numpy.ndarray, shape (..., n)
            ``Phi_v``, units/s.
        """
        return self.evaluate(p, s_v).velocity

    def s_v_rate(self, p: Any, s_v: Any, x_dot: Any = None) -> np.ndarray:
        """The propagation law (3.56) ``ds_v/dt``.

        Parameters
        ----------
        p : array_like, shape (..., n)
            Positions, units.
        s_v : array_like, shape (...)
            Virtual parameters.
        x_dot : array_like, shape (..., n), optional
            Measured velocity of the robot, units/s. When omitted, ``x_dot = Phi_v(s_v, p)``:
            then ``s_v`` advances even if the robot is stopped, and ``x_v`` settles ahead of it
            at a distance set by ``k_s`` (end of Section 3.3.3).

        Returns
        -------
        numpy.ndarray, shape (...)
            ``ds_v/dt`` in the curve's parameter per second.
        """
        return self.evaluate(p, s_v, x_dot).s_v_dot

    def initial_parameter(self, p: Any) -> np.ndarray:
        """The initial condition (3.54): ``s_v(0) = argmin_s ||x(0) - r(s)||^2``.

        Parameters
        ----------
        p : array_like, shape (..., n)
            Initial positions, units.

        Returns
        -------
        numpy.ndarray, shape (...)
            The global closest parameter ``s*`` (the best one where several tie).
        """
        return np.asarray(self.curve.closest(p).s, dtype=np.float64)

    def max_safe_distance(self) -> float:
        """``1 / kappa_max``, the radius of the initial set ``X_v`` (3.60).

        Returns
        -------
        float
            ``1 / kappa_max``, units (``inf`` for a curve without curvature).
        """
        kmax = self.curve.max_curvature()
        return float(np.inf) if kmax <= 0 else 1.0 / kmax

    def safe_initial_set(self, p: Any) -> np.ndarray:
        """Whether points lie in ``X_v = {x : D(x) < 1/kappa_max}`` (3.60).

        Starting there with ``s_v(0) = s*`` (3.54), ``D_v < 1/kappa(s_v)`` so ``Omega_v != 0``
        (3.59): (3.56) is never singular.

        Parameters
        ----------
        p : array_like, shape (..., n)
            Points, units.

        Returns
        -------
        numpy.ndarray of bool, shape (...)
            Membership in ``X_v``.
        """
        return np.asarray(self.curve.closest(p).distance < self.max_safe_distance())

    # ------------------------------------------------------------------ propagation
    def propagate(self, s_v: Any, p0: Any, p1: Any, duration: float, x_dot: Any = None,
                  substeps: int = DEFAULT_SUBSTEPS) -> np.ndarray:
        """Integrate (3.56) while the robot moves from ``p0`` to ``p1`` in ``duration``.

        Classical RK4 with ``substeps`` equal steps, the position taken on the straight segment
        ``p(tau) = p0 + (tau / duration) (p1 - p0)`` (exact for a single integrator with a
        command held over the interval).

        Parameters
        ----------
        s_v : array_like, shape (...)
            ``s_v`` at the start.
        p0 : array_like, shape (..., n)
            Position at the start, units.
        p1 : array_like, shape (..., n)
            Position at the end, units.
        duration : float
            Length of the interval, s (>= 0; 0 returns ``s_v``).
        x_dot : array_like of shape (..., n), "field" or None, optional
            Velocity used in (3.56): ``None`` for the measured one, ``(p1 - p0) / duration``;
            an array for a given constant velocity (e.g. the command held over the interval),
            units/s; ``"field"`` for ``Phi_v`` at every RK4 stage (no measurement).
        substeps : int
            Number of RK4 steps (>= 1).

        Returns
        -------
        numpy.ndarray, shape (...)
            ``s_v`` at the end (not wrapped).
        """
        s_v, p0 = self._check(s_v, p0)
        p1 = np.broadcast_to(as_points(p1, self.dim, "p1"), p0.shape)
        duration = float(duration)
        if not np.isfinite(duration) or duration < 0:
            raise expected("duration", "be a finite number >= 0", duration)
        if int(substeps) != substeps or substeps < 1:
            raise expected("substeps", "be an integer >= 1", substeps)
        if duration == 0.0:
            return s_v.copy()
        chord = (p1 - p0) / duration
        if isinstance(x_dot, str):
            if x_dot not in _XDOT_MODES:
                raise TypeError(f"Unknown x_dot {x_dot!r}; expected an array, None or 'field'")
            xd = None
        else:
            xd = chord if x_dot is None else self._check_xdot(x_dot, p0.shape)

        def rate(tau: float, s: np.ndarray) -> np.ndarray:
            return self._evaluate(s, p0 + tau * chord, xd).s_v_dot

        h = duration / int(substeps)
        s = s_v.copy()
        for k in range(int(substeps)):
            tau = k * h
            k1 = rate(tau, s)
            k2 = rate(tau + 0.5 * h, s + 0.5 * h * k1)
            k3 = rate(tau + 0.5 * h, s + 0.5 * h * k2)
            k4 = rate(tau + h, s + h * k3)
            s = s + (h / 6.0) * (k1 + 2 * k2 + 2 * k3 + k4)
        if not self.curve.closed:
            s = self.curve.wrap(s)
        return s
