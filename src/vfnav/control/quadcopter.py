"""Quadcopter guidance with collective thrust and body rates (thesis Section 4.2.2)."""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numpy as np

from .._frozen import new_frozen
from .._validation import (
    as_finite_array,
    as_finite_scalar,
    as_nonnegative,
    as_positive,
    expected,
)
from ..field import FieldRecord, VectorField
from ..field._field import _new_record
from ..rotations import _log_so3, _vee
from ._guidance import Guidance, acceleration_reference, check_field, is_blocked

__all__ = ["Quadcopter", "QuadcopterCommand", "heading_along_field", "reference_attitude"]

#: Step of the central difference of R_r along the predicted motion for omega_r (4.15), s.
#: The truncation error is h^2/6 |d3R_r/dt3|: measured to scale as h^2 down to h = 3e-5 s on
#: the knot, eight and saddle curves (analytic and finite-difference field derivatives alike),
#: 3e-6 rad/s at h = 1e-4 for the most agile state met (|omega_r| = 10 rad/s on the knot at
#: 4 m/s), where rounding, O(eps |R_r| / h), is still far below.
_RR_STEP = 1e-4
#: Norm of ``a_r`` (m/s^2) under which the thrust axis is undefined (free fall is asked for):
#: the reference keeps the body's current z axis there.
_FREE_FALL_ACCEL = 1e-9
#: Norm of ``w_psi - (w_psi . z_r) z_r`` under which (4.10) is undefined (the thrust axis is
#: horizontal along the heading): x_r is then built from the world axis least aligned with z_r.
_DEGENERATE_HEADING = 1e-9
#: Horizontal speed of the field (m/s) under which its heading is undefined (field vertical).
_VERTICAL_FIELD_SPEED = 1e-9
_E3 = np.array([0.0, 0.0, 1.0])
_EYE3 = np.eye(3)


@dataclass(frozen=True)
class QuadcopterCommand:
    """Output of :class:`Quadcopter` at one instant.

    Attributes
    ----------
    thrust : float
        Collective thrust ``tau`` (4.11), N, along the body ``+z`` axis.
    body_rates : numpy.ndarray, shape (3,)
        Body-rate command ``omega`` (4.18), rad/s, body frame.
    a_d : numpy.ndarray, shape (3,)
        Desired acceleration (4.3), m/s^2, world frame.
    a_r : numpy.ndarray, shape (3,)
        Reference acceleration ``a_d + g e_z - f_d / m``, m/s^2, world frame.
    R_r : numpy.ndarray, shape (3, 3)
        Reference attitude (4.10), body-to-world.
    omega_r : numpy.ndarray, shape (3,)
        Feed-forward body rate of the reference attitude (4.15), rad/s, body frame.
    beta : float
        Attitude error angle of ``R_e = R^T R_r`` (4.16), rad, in ``[0, pi]``.
    heading : float
        Heading reference ``psi_r``, rad.
    field : FieldRecord
        The field at the vehicle's position (``D``, ``s*``, ``Phi`` ...).
    memory : Any
        Guidance memory to pass to the next call (the previous ``s*`` for local search).
    thrust_saturated : bool
        Whether the thrust (4.11) fell outside ``[thrust_min, thrust_max]`` and was clipped.
    rates_saturated : bool
        Whether some body rate of (4.18) exceeded ``rate_max`` and was clipped.
    """

    thrust: float
    body_rates: np.ndarray
    a_d: np.ndarray
    a_r: np.ndarray
    R_r: np.ndarray
    omega_r: np.ndarray
    beta: float
    heading: float
    field: FieldRecord
    memory: Any = None
    thrust_saturated: bool = False
    rates_saturated: bool = False


_COMMAND_FIELDS = tuple(QuadcopterCommand.__dataclass_fields__)


def heading_along_field(t: float, p: np.ndarray, v: np.ndarray, phi: np.ndarray) -> float:
    """Heading that points the vehicle's x axis (a forward camera) along the field.

    With (4.10) the reference x axis is then the unit vector orthogonal to the thrust axis
    closest to the field's horizontal direction (exactly that direction when the thrust axis
    is vertical), and the reference y axis is horizontal and orthogonal to it.

    Parameters
    ----------
    t : float
        Time, s.
    p : numpy.ndarray, shape (3,)
        Position, m.
    v : numpy.ndarray, shape (3,)
        Velocity, m/s.
    phi : numpy.ndarray, shape (3,)
        Field at ``p``, m/s.

    Returns
    -------
    float
        ``atan2(Phi_y, Phi_x)``, rad (0 when the field is vertical).
    """
    if np.hypot(phi[0], phi[1]) < _VERTICAL_FIELD_SPEED:
        return 0.0
    return float(np.arctan2(phi[1], phi[0]))


def reference_attitude(a_r: Any, psi: Any, z_fallback: Any = None) -> np.ndarray:
    """Reference attitude ``R_r = [x_r, y_r, z_r]`` of (4.10), vectorized.

    ``z_r = a_r / ||a_r||``; ``x_r`` is ``w_psi = [cos psi, sin psi, 0]`` with its component
    along ``z_r`` removed, normalized (the thesis writes ``z_b`` in (4.10); ``z_r`` is what makes
    ``R_r`` a rotation, and both agree once ``R = R_r``); ``y_r = z_r x x_r``.

    Where ``||a_r|| < 1e-9`` m/s^2 the thrust axis is undefined and ``z_fallback`` (default
    ``e_z``) is used; where ``z_r`` is horizontal along ``w_psi``, ``x_r`` comes from the world
    axis least aligned with ``z_r``.

    Parameters
    ----------
    a_r : array_like, shape (..., 3)
        Reference acceleration ``a_d + g e_z - f_d / m``, m/s^2, world frame.
    psi : array_like, shape (...)
        Heading reference, rad.
    z_fallback : array_like, shape (..., 3), optional
        Unit thrust axis to use where ``a_r`` vanishes (the body's current z axis).

    Returns
    -------
    numpy.ndarray, shape (..., 3, 3)
        ``R_r``, body-to-world, orthonormal with determinant +1.
    """
    a_r = np.asarray(a_r, dtype=np.float64)
    psi = np.asarray(psi, dtype=np.float64)
    na = np.linalg.norm(a_r, axis=-1, keepdims=True)
    fallback = _E3 if z_fallback is None else np.asarray(z_fallback, dtype=np.float64)
    z_r = np.where(na >= _FREE_FALL_ACCEL, a_r / np.where(na > 0, na, 1.0), fallback)
    w = np.stack([np.cos(psi), np.sin(psi), np.zeros_like(psi)], axis=-1)
    x_r = w - np.sum(w * z_r, axis=-1, keepdims=True) * z_r                      # (4.10)
    nx = np.linalg.norm(x_r, axis=-1, keepdims=True)
    if np.any(nx < _DEGENERATE_HEADING):
        e = _EYE3[np.argmin(np.abs(z_r), axis=-1)]
        alt = e - np.sum(e * z_r, axis=-1, keepdims=True) * z_r
        x_r = np.where(nx < _DEGENERATE_HEADING, alt, x_r)
        nx = np.linalg.norm(x_r, axis=-1, keepdims=True)
    x_r = x_r / nx
    return np.stack([x_r, np.cross(z_r, x_r), z_r], axis=-1)


def _rate_limits(rate_max: Any) -> np.ndarray:
    """``rate_max`` as three positive per-axis limits, rad/s (a scalar applies to each axis)."""
    r = as_finite_array(rate_max, "rate_max")
    if r.ndim == 0:
        r = np.full(3, float(r))
    if r.shape != (3,):
        raise expected("rate_max", "be a scalar or have shape (3,)", r.shape)
    if np.any(r <= 0.0):
        raise expected("rate_max", "be > 0", r.tolist())
    r.flags.writeable = False
    return r


def _static_field(field: Any) -> bool:
    """Whether ``field`` is known not to depend on time (then t +- h need not be queried)."""
    declared = getattr(field, "time_varying", None)
    if declared is not None:
        return not bool(declared)
    if isinstance(field, VectorField):
        return not field.curve.time_varying
    return False


class Quadcopter:
    """Thrust and body-rate controller that makes a quadcopter follow a vector field.

    The double-integrator law (4.3) gives a desired acceleration
    ``a_d = J_Phi v + k_v (Phi - v) + dPhi/dt``; the reference acceleration
    ``a_r = a_d + g e_z - f_d(v) / m`` fixes the reference thrust axis, and with a heading
    reference the reference attitude ``R_r`` (4.10), see :func:`reference_attitude`. The thrust
    is the projection (4.11) ``tau = m z_b . a_r`` and the body rates (4.18)
    ``omega = omega_r + k_beta sin(beta) n``, with ``(n, beta)`` the axis-angle of
    ``R_e = R^T R_r`` (4.16) and ``omega_r`` from (4.15), ``S(omega_r) = R^T dR_r/dt R_e^T``.

    ``dR_r/dt`` is a central difference (step 1e-4 s) of ``R_r`` along the vehicle's motion
    predicted with this command (``p +- h v + h^2/2 a``, ``v +- h a``, ``t +- h``, with ``a`` the
    acceleration the thrust gives), an O(h^2) approximation of the derivative along the real
    trajectory. The two predicted states are evaluated on the branch of the current closest
    point (a warm-started search from ``s*``), so the derivative is the one of the smooth field
    even next to points with several closest points, and, for a static field, in one batched
    query. Nothing stored is ever perturbed.

    Parameters
    ----------
    field : VectorField
        Field in 3D to follow (or any field with the interface of
        :func:`vfnav.control._guidance.check_field`).
    mass : float
        Vehicle mass, kg (> 0).
    k_v : float
        Velocity gain of (4.3), 1/s (> 0).
    k_beta : float
        Attitude gain of (4.18), rad/s (> 0).
    drag : float or callable, optional
        Linear drag coefficient ``k_d`` (N s/m, ``f_d = -k_d v``) or a callable ``f_d(v)`` in N,
        ``v`` of shape (3,) in m/s.
    heading : float, "field" or callable, optional
        Heading reference ``psi_r``: a fixed angle (rad, default 0), ``"field"`` to point along
        the field (racing camera, :func:`heading_along_field`), or ``heading(t, p, v, phi) ->
        psi`` in rad.
    g : float
        Gravity, m/s^2.
    thrust_max : float, optional
        Largest thrust, N (default: unbounded above).
    thrust_min : float
        Smallest thrust, N (default 0, >= 0 and < ``thrust_max``). The thrust (4.11) is
        clipped to ``[thrust_min, thrust_max]``. The thesis' projection gives a negative thrust
        whenever ``z_b . a_r < 0`` (e.g. a vehicle upside down at rest, about ``-m g``); rotors
        cannot push that way, so the command is never below ``thrust_min``.
    rate_max : float or array_like, shape (3,), optional
        Largest body rate magnitude per body axis, rad/s (> 0; a scalar applies to all three).
        Each component of (4.18) is clipped to ``[-rate_max, rate_max]``, as the vehicle's rate
        loop saturates; the thesis leaves the rates unbounded. Default: unbounded.
    local_search : bool
        Find the closest point near the previous one (Section 5.1), for self-intersecting
        curves; the previous ``s*`` is the explicit memory.
    window : float, optional
        Half window of the local search, in the curve's parameter.
    compiled : bool
        Use the compiled step (:mod:`vfnav.control._quad_fast`, numba) when it covers the
        configuration: a :class:`vfnav.VectorField` of a closed curve in 3D with a compiled
        formula (a named curve such as the knot (5.2) or the time-varying saddle (5.6), a
        static :class:`vfnav.curves.Expression`, a closed :class:`vfnav.curves.Spline`, or a
        static :class:`vfnav.curves.Parametric` whose callables numba compiles) with a
        built-in gain, linear drag, a fixed or ``"field"`` heading and the global closest
        point. It returns the same command as the numpy path to rounding, tens of times
        faster. ``False`` forces the numpy path; every other configuration (a polyline, an
        open curve) takes it anyway. :attr:`compiled` says which is in use.
    """

    def __init__(
        self,
        field: VectorField,
        mass: float,
        k_v: float,
        k_beta: float,
        drag: float | Callable[[np.ndarray], np.ndarray] = 0.0,
        heading: float | str | Callable[..., float] = 0.0,
        *,
        g: float = 9.81,
        thrust_max: float | None = None,
        thrust_min: float = 0.0,
        rate_max: float | Any | None = None,
        local_search: bool = False,
        window: float | None = None,
        compiled: bool = True,
    ) -> None:
        check_field(field)
        if field.dim != 3:
            raise expected("field", "be a field in 3D", f"dimension {field.dim}")
        self.guidance = Guidance(field, local_search=local_search, window=window)
        self.field = field
        self.mass = as_positive(mass, "mass")
        self.k_v = as_positive(k_v, "k_v")
        self.k_beta = as_positive(k_beta, "k_beta")
        self.g = as_nonnegative(g, "g")
        if callable(drag):
            shape = np.shape(drag(np.zeros(3)))
            if shape != (3,):
                raise expected("drag", "be a k_d >= 0 or a callable f_d(v) -> (3,)",
                               f"shape {shape}")
            self._k_d: float | None = None
            self._drag_fn: Callable[[np.ndarray], np.ndarray] = drag
        else:
            k_d = as_nonnegative(drag, "drag")
            self._k_d = k_d
            self._drag_fn = lambda v: -k_d * v
        if isinstance(heading, str):
            if heading != "field":
                raise TypeError(f"Unknown heading {heading!r}; expected a number, 'field' or a "
                                "callable")
            self._heading = heading_along_field
        elif callable(heading):
            self._heading = heading
        else:
            psi = as_finite_scalar(heading, "heading")
            self._heading = lambda t, p, v, phi: psi
        self.thrust_max = None if thrust_max is None else as_positive(thrust_max, "thrust_max")
        self.thrust_min = as_nonnegative(thrust_min, "thrust_min")
        if self.thrust_max is not None and not self.thrust_min < self.thrust_max:
            raise expected("thrust_min", f"be < thrust_max = {self.thrust_max}", self.thrust_min)
        self.rate_max = None if rate_max is None else _rate_limits(rate_max)
        self._static = _static_field(field)
        self._kernel = None
        if compiled:
            from ._quad_fast import quad_kernel

            self._kernel = quad_kernel(self, heading, {
                "step": _RR_STEP, "free_fall": _FREE_FALL_ACCEL,
                "degenerate": _DEGENERATE_HEADING, "vertical": _VERTICAL_FIELD_SPEED})

    @property
    def compiled(self) -> bool:
        """Whether calls run the compiled step (numba) rather than the numpy path."""
        return self._kernel is not None

    # ------------------------------------------------------------------ references
    def _drag_force(self, V: np.ndarray) -> np.ndarray:
        """``f_d`` for velocities of shape (k, 3) (a user's callable is called row by row)."""
        if self._k_d is not None:
            return -self._k_d * V
        return np.stack([np.asarray(self._drag_fn(v), dtype=np.float64) for v in V])

    def _references(self, ts: np.ndarray, P: np.ndarray, V: np.ndarray, phi: np.ndarray,
                    J: np.ndarray, dphi: np.ndarray, z_b: np.ndarray
                    ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """a_d (4.3), a_r, psi and R_r (4.10) for k states: ts (k,), P, V and phi (k, 3)."""
        a_d = acceleration_reference(phi, J, dphi, V, self.k_v)          # (4.3)
        a_r = a_d + self.g * _E3 - self._drag_force(V) / self.mass
        psi = np.array([float(self._heading(float(ts[i]), P[i], V[i], phi[i]))
                        for i in range(len(ts))])
        return a_d, a_r, psi, reference_attitude(a_r, psi, z_b)

    def _near(self, P: np.ndarray, t: float, s: np.ndarray, rec: FieldRecord) -> FieldRecord:
        """The field at P on the branch of the closest parameters s (no global search), and
        in the obstacle pass of ``rec`` for a navigation field."""
        field = self.field
        if isinstance(field, VectorField):
            return field.from_closest(P, t, field.curve.closest_near(P, s, t))
        contour = getattr(rec, "contour", None)
        if contour is None:
            return field.evaluate_local(P, s, t, window=self.guidance.window)
        return field.evaluate_local(P, s, t, window=self.guidance.window, contour=contour)

    def _reference_rate(self, t: float, p: np.ndarray, v: np.ndarray, acc: np.ndarray,
                        rec: FieldRecord, z_b: np.ndarray) -> np.ndarray:
        """dR_r/dt by a central difference along the predicted motion (see the class notes)."""
        h = _RR_STEP
        ts = np.array([t + h, t - h])
        P = np.stack([p + h * v + 0.5 * h * h * acc, p - h * v + 0.5 * h * h * acc])
        V = np.stack([v + h * acc, v - h * acc])
        s = np.full(2, float(rec.s))
        if self._static:   # one batched query; the time of a static field is irrelevant
            rec2 = self._near(P, t, s, rec)
            J2, dphi2 = self.field.derivatives_from(P, t, rec2)
            _, _, _, R2 = self._references(ts, P, V, rec2.velocity, J2, dphi2, z_b)
        else:
            R2 = np.empty((2, 3, 3))
            for i in range(2):
                rec_i = self._near(P[i:i + 1], float(ts[i]), s[i:i + 1], rec)
                J_i, dphi_i = self.field.derivatives_from(P[i:i + 1], float(ts[i]), rec_i)
                R2[i] = self._references(ts[i:i + 1], P[i:i + 1], V[i:i + 1], rec_i.velocity,
                                         J_i, dphi_i, z_b)[3][0]
        return (R2[0] - R2[1]) / (2.0 * h)

    @staticmethod
    def _vector(x: Any, name: str) -> np.ndarray:
        a = as_finite_array(x, name)
        if a.shape != (3,):
            raise expected(name, "have shape (3,)", a.shape)
        return a

    def __call__(self, t: float, position: Any, velocity: Any, rotation: Any,
                 memory: Any = None) -> QuadcopterCommand:
        """Thrust and body rates for the current state.

        Parameters
        ----------
        t : float
            Time, s.
        position : array_like, shape (3,)
            Position in the world frame, m.
        velocity : array_like, shape (3,)
            Velocity in the world frame, m/s.
        rotation : array_like, shape (3, 3)
            Attitude ``R_world_body`` (body to world), a rotation matrix (not re-checked for
            orthonormality; the simulator keeps it orthonormal).
        memory : Any, optional
            Guidance memory from the previous command (``command.memory``); only used with
            ``local_search``.

        Returns
        -------
        QuadcopterCommand
            Thrust (N), body rates (rad/s, body frame) and the intermediate references.
        """
        t = as_finite_scalar(t, "t")
        if self._kernel is not None:
            cmd = self._compiled_call(t, position, velocity, rotation)
            if cmd is not None:
                return cmd
            # Input the compiled step refused: the checks below say what is wrong with it.
        p = self._vector(position, "position")
        v = self._vector(velocity, "velocity")
        R = as_finite_array(rotation, "rotation")
        if R.shape != (3, 3):
            raise expected("rotation", "have shape (3, 3)", R.shape)
        z_b = R[:, 2]
        rec, J, dphi, new_memory = self.guidance.derivatives(p, t, memory)
        a_d, a_r, psi, R_r = self._references(
            np.array([t]), p[None], v[None], rec.velocity[None], J[None], dphi[None], z_b)
        a_d, a_r, psi, R_r = a_d[0], a_r[0], float(psi[0]), R_r[0]
        thrust = self.mass * float(z_b @ a_r)                                  # (4.11)
        t_max = np.inf if self.thrust_max is None else self.thrust_max
        thrust_saturated = not self.thrust_min <= thrust <= t_max
        thrust = float(min(max(thrust, self.thrust_min), t_max))
        # Acceleration this thrust gives: the motion along which R_r is differentiated.
        acc = thrust / self.mass * z_b - self.g * _E3 + self._drag_force(v[None])[0] / self.mass
        R_r_dot = self._reference_rate(t, p, v, acc, rec, z_b)
        # (4.15): S(omega_r) = R^T dR_r/dt R_e^T = R^T (dR_r/dt R_r^T) R, i.e. the world-frame
        # rate of R_r, vee(dR_r/dt R_r^T), seen in the body frame.
        omega_r = R.T @ _vee(R_r_dot @ R_r.T)
        rotvec = _log_so3(R.T @ R_r)          # (4.16): n beta (log_so3 without its checks)
        beta = float(np.linalg.norm(rotvec))
        # k_beta sin(beta) n, written with the rotation vector so it is exact near beta = 0
        # (sin(beta)/beta -> 1) and vanishes at beta = pi whatever the axis (4.18).
        gain = np.sinc(beta / np.pi) if beta > 0 else 1.0
        body_rates = omega_r + self.k_beta * gain * rotvec
        rates_saturated = False
        if self.rate_max is not None:
            rates_saturated = bool(np.any(np.abs(body_rates) > self.rate_max))
            body_rates = np.minimum(np.maximum(body_rates, -self.rate_max), self.rate_max)
        return QuadcopterCommand(
            thrust=thrust, body_rates=body_rates, a_d=a_d, a_r=a_r, R_r=R_r, omega_r=omega_r,
            beta=beta, heading=psi, field=rec, memory=new_memory,
            thrust_saturated=thrust_saturated, rates_saturated=rates_saturated)

    def _compiled_call(self, t: float, position: Any, velocity: Any, rotation: Any
                       ) -> QuadcopterCommand | None:
        """The command from the compiled step (the same quantities as the numpy path).

        None for input it refuses (not numeric, wrong shape, NaN or infinite), which the
        numpy path's checks then report.
        """
        try:
            p = np.asarray(position, dtype=np.float64)
            v = np.asarray(velocity, dtype=np.float64)
            R = np.asarray(rotation, dtype=np.float64)
        except (TypeError, ValueError):
            return None
        if p.shape != (3,) or v.shape != (3,) or R.shape != (3, 3):
            return None
        o = self._kernel.step(t, p, v, R)
        if o is None:
            return None
        # The record's constant parts (a static curve: no feed-forward, eta = v_r, the global
        # query's minimizer) are shared read-only arrays; the rest are views of the output.
        c = self._kernel.constants
        L = self._kernel.layout
        if self._kernel.time_varying:
            ff, eta = o[L.feedforward], o[..., L.eta]
            speed_ok = c["true"] if o[L.speed_ok] != 0.0 else c["false"]
        else:
            ff, eta, speed_ok = c["feedforward"], c["eta"], c["true"]
        # Both made without their dataclass __init__ (vfnav._frozen: 0.8 us each of a 20 us call).
        rec = _new_record(
            o[L.velocity], o[..., L.distance], o[L.vector], o[..., L.s], o[L.point],
            o[L.tangent], o[L.convergent], o[L.traversal], ff, eta, o[..., L.G],
            c["true"] if o[L.unique] != 0.0 else c["false"], c["choice"], speed_ok)
        return new_frozen(QuadcopterCommand, _COMMAND_FIELDS, (
            float(o[L.thrust]), o[L.body_rates], o[L.a_d], o[L.a_r], o[L.R_r].reshape(3, 3),
            o[L.omega_r], float(o[L.beta]), float(o[L.heading]), rec, None,
            bool(o[L.thrust_saturated] != 0.0), bool(o[L.rates_saturated] != 0.0)))

    def commands(self, t: float, X: Any, memory: list[Any] | None = None
                 ) -> tuple[np.ndarray, list[Any]]:
        """Commands ``[tau, omega]`` for K vehicles at one time (:mod:`vfnav.sim.batch`).

        The same law as :meth:`__call__`, row by row: the compiled step runs the K states in
        one compiled loop; other configurations call :meth:`__call__` per vehicle.

        Parameters
        ----------
        t : float
            Time, s.
        X : array_like, shape (K, 15)
            States ``[p (m), v (m/s), R_world_body row-major]``.
        memory : list, optional
            Guidance memory per vehicle (local search), from the previous call.

        Returns
        -------
        u : numpy.ndarray, shape (K, 4)
            ``[tau (N), omega (rad/s, body frame)]`` per vehicle (NaN for a state that is not
            finite).
        memory : list
            Memory per vehicle for the next call.
        """
        X = np.asarray(X, dtype=np.float64)
        if X.ndim != 2 or X.shape[1] != 15:
            raise expected("X", "have shape (K, 15)", X.shape)
        K = X.shape[0]
        mem = [None] * K if memory is None else list(memory)
        U = np.full((K, 4), np.nan)
        if self._kernel is not None:
            out, bad = self._kernel.step_batch(float(t), X)
            U[:, 0] = out[:, 0]
            U[:, 1:4] = out[:, 1:4]
            U[bad] = np.nan
            return U, mem
        for k in range(K):
            if not np.all(np.isfinite(X[k])):
                continue
            cmd = self(t, X[k, 0:3], X[k, 3:6], X[k, 6:15].reshape(3, 3), mem[k])
            U[k, 0] = cmd.thrust
            U[k, 1:4] = cmd.body_rates
            mem[k] = cmd.memory
        return U, mem

    # ------------------------------------------------------------------ simulation
    def policy(self) -> Callable[[float, np.ndarray, Any], Any]:
        """A policy for :func:`vfnav.sim.simulate` with the :class:`vfnav.sim.Quadcopter` model.

        The state is ``[p, v, R (row-major)]``, the command ``[tau, omega]``; the logged signals
        are ``D``, ``s``, ``eta``, ``Phi``, ``speed_error`` (``||Phi - v||``), ``beta``,
        ``thrust``, ``body_rates``, ``R_r``, ``a_d``, ``a_r``, ``omega_r``, ``heading``,
        ``Phi_T_norm``, ``thrust_saturated`` and ``rates_saturated`` (booleans).

        Returns
        -------
        callable
            ``policy(t, x, memory) -> vfnav.sim.Step``.
        """
        from ..sim import Step

        def policy(t: float, x: np.ndarray, memory: Any) -> Step:
            p, v, R = x[:3], x[3:6], x[6:15].reshape(3, 3)
            cmd = self(t, p, v, R, memory)
            rec = cmd.field
            return Step(
                u=np.concatenate([[cmd.thrust], cmd.body_rates]),
                memory=cmd.memory,
                signals={
                    "D": rec.distance, "s": rec.s, "eta": rec.eta, "Phi": rec.velocity,
                    "speed_error": float(np.linalg.norm(rec.velocity - v)),
                    "beta": cmd.beta, "thrust": cmd.thrust, "body_rates": cmd.body_rates,
                    "R_r": cmd.R_r, "a_d": cmd.a_d, "a_r": cmd.a_r, "omega_r": cmd.omega_r,
                    "heading": cmd.heading, "Phi_T_norm": float(np.linalg.norm(rec.feedforward)),
                    "thrust_saturated": cmd.thrust_saturated,
                    "rates_saturated": cmd.rates_saturated,
                },
                blocked=is_blocked(rec),
            )

        return policy

