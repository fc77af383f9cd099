"""Robot models: integrators, the quadcopter (4.1), unicycle, skid steer (5.9), joint-velocity arm.

Every model documents its state and input layouts; all quantities are SI (m, s, rad, N, kg).
``step`` advances one integration step with the input held (zero-order hold): RK4 by default,
exact where the model allows it (unicycle arcs, the quadcopter attitude).
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from typing import Any

import numpy as np

from vfnav._validation import (
    as_finite_array,
    as_finite_scalar,
    as_nonnegative,
    as_points,
    as_positive,
    check_interval,
    expected,
)
from vfnav.rotations import _exp_so3, _hat, _orthonormalize_newton
from vfnav.sim._types import ModelBase

__all__ = [
    "SingleIntegrator",
    "DoubleIntegrator",
    "Quadcopter",
    "Unicycle",
    "SkidSteer",
    "JointArm",
    "skid_steer_wheel_speeds",
    "skid_steer_body_velocity",
    "control_point",
]

#: Largest deviation from orthonormality, ``max |R^T R - I|``, accepted for the attitude part of
#: a quadcopter state given by a user (a rotation written with ~7 significant digits passes).
ROTATION_TOLERANCE = 1e-6

_E_Z = np.array([0.0, 0.0, 1.0])


def _as_height(x: Any, name: str) -> float:
    # a finite scalar that is not a bool (a bool height is almost surely a mistake)
    if isinstance(x, (bool, np.bool_)):
        raise expected(name, "be a real number", repr(x))
    return as_finite_scalar(x, name)


def _as_dim(dim: Any, name: str) -> int:
    if isinstance(dim, bool) or not isinstance(dim, (int, np.integer)) or dim < 1:
        raise expected(name, "be an integer >= 1", repr(dim))
    return int(dim)


def _as_intervals(intervals: Any, name: str) -> tuple[tuple[float, float], ...]:
    try:
        items = list(intervals)
    except TypeError as exc:
        raise expected(name, "be a sequence of (start, end) pairs", repr(intervals)) from exc
    return tuple(check_interval(iv, f"{name}[{i}]") for i, iv in enumerate(items))


def _in_intervals(t: float, intervals: tuple[tuple[float, float], ...]) -> bool:
    for t0, t1 in intervals:
        if t0 <= t < t1:
            return True
    return False


# ---------------------------------------------------------------------------------------------
# integrators
# ---------------------------------------------------------------------------------------------


class SingleIntegrator(ModelBase):
    """Single integrator ``x' = u`` in ``dim`` dimensions (the holonomic robot of Chapter 3).

    State ``x = p`` (``dim``, m); input ``u = p'`` (``dim``, m/s); position ``p``.

    Parameters
    ----------
    dim : int
        Dimension ``n >= 1`` of the space.
    """

    def __init__(self, dim: int = 2) -> None:
        self.dim = _as_dim(dim, "dim")
        self.state_dim = self.dim
        self.input_dim = self.dim

    def __repr__(self) -> str:
        return f"SingleIntegrator(dim={self.dim})"

    def derivative(self, t: float, x: np.ndarray, u: np.ndarray) -> np.ndarray:
        """``x' = u``.

        Parameters
        ----------
        t : float
            Time, s (unused).
        x : numpy.ndarray, shape (dim,)
            Position, m.
        u : numpy.ndarray, shape (dim,)
            Velocity, m/s.

        Returns
        -------
        numpy.ndarray, shape (dim,)
            ``u``.
        """
        return np.array(u, dtype=np.float64)

    def position(self, x: np.ndarray) -> np.ndarray:
        """The state itself.

        Parameters
        ----------
        x : numpy.ndarray, shape (..., dim)
            States.

        Returns
        -------
        numpy.ndarray, shape (..., dim)
            Positions, m.
        """
        return np.asarray(x)[..., : self.dim]


class DoubleIntegrator(ModelBase):
    """Double integrator ``p'' = u`` in ``dim`` dimensions (model (4.2)).

    State ``x = [p (dim, m), v (dim, m/s)]``; input ``u = a`` (``dim``, m/s^2); position ``p``.

    Parameters
    ----------
    dim : int
        Dimension ``n >= 1`` of the space.
    """

    def __init__(self, dim: int = 3) -> None:
        self.dim = _as_dim(dim, "dim")
        self.state_dim = 2 * self.dim
        self.input_dim = self.dim
        #: The state entries that are the velocity (for an estimated velocity, see
        #: :class:`vfnav.sim.Measurement`).
        self.velocity_slice = slice(self.dim, 2 * self.dim)

    def __repr__(self) -> str:
        return f"DoubleIntegrator(dim={self.dim})"

    def derivative(self, t: float, x: np.ndarray, u: np.ndarray) -> np.ndarray:
        """``[p', v'] = [v, u]``.

        Parameters
        ----------
        t : float
            Time, s (unused).
        x : numpy.ndarray, shape (2 dim,)
            ``[p, v]``, m and m/s.
        u : numpy.ndarray, shape (dim,)
            Acceleration, m/s^2.

        Returns
        -------
        numpy.ndarray, shape (2 dim,)
            ``[v, u]``.
        """
        return np.concatenate([x[self.dim :], u])

    def position(self, x: np.ndarray) -> np.ndarray:
        """The position part ``p`` of the state.

        Parameters
        ----------
        x : numpy.ndarray, shape (..., 2 dim)
            States.

        Returns
        -------
        numpy.ndarray, shape (..., dim)
            Positions, m.
        """
        return np.asarray(x)[..., : self.dim]


# ---------------------------------------------------------------------------------------------
# quadcopter
# ---------------------------------------------------------------------------------------------


class Quadcopter(ModelBase):
    """Quadcopter with thrust and body-rate inputs, model (4.1) of Rezende (2022).

    ``p' = v``, ``m v' = tau R e_z - m g e_z + f_d(v) + delta_tau(t, x)``, ``R' = R hat(omega)``,
    with ``R = R_world_body`` and ``omega`` in the body frame. The body rates are a kinematic
    input (as in the thesis, where low-level controllers track them).

    State (15): ``[p (3, m, world), v (3, m/s, world), R (9, row-major R_world_body)]``.
    Input (4): ``[tau (N, total thrust along body +z), omega (3, rad/s, body frame)]``.
    Position: ``p``.

    The applied thrust is ``max(tau, 0)``: rotors only push along body ``+z``, so a negative
    thrust command (a disturbed one, or from a controller without limits) acts as zero thrust.

    A disturbance added by :func:`vfnav.sim.simulate` acts on this input: on the thrust
    magnitude and on ``omega`` (``delta_omega`` of (4.1c)). The thesis' ``delta_tau`` of (4.1b)
    is a force vector in the world frame; pass it as ``force_disturbance``.

    Parameters
    ----------
    mass : float
        Mass ``m`` > 0, kg.
    g : float, optional
        Gravity acceleration >= 0, m/s^2 (default 9.81).
    drag : float or callable, optional
        Either a linear drag coefficient ``k_d >= 0`` (N s/m), giving ``f_d(v) = -k_d v``
        (the thesis' choice in 5.2.1), or a callable ``f_d(v) -> (3,)`` force in N from the
        velocity ``(3,)`` in m/s. Default 0 (no drag).
    floor : bool, optional
        Add a ground plane at ``z = floor_height`` (default ``False``). In contact
        (``z <= floor_height``, not moving up) with a net vertical force that points down, the
        drone rests: position fixed and velocity zero (static friction holds it horizontally),
        while its attitude still follows ``omega``. Touch-down is inelastic: a step that would go
        below the floor ends on it with zero velocity. The ESPcopter experiment (5.2.4) starts
        resting on the floor this way.
    floor_height : float, optional
        Height of the floor, m (default 0).
    force_disturbance : callable, optional
        ``delta_tau(t, x) -> (3,)``, an external force in the world frame, N, added in (4.1b);
        evaluated at the start of each integration step and held over it. E.g.
        ``RandomBounded(bound=Delta_tau, dim=3)`` from :mod:`vfnav.sim.disturbances`.
    """

    state_dim = 15
    input_dim = 4
    #: The state entries that are the velocity (for an estimated velocity, see
    #: :class:`vfnav.sim.Measurement`).
    velocity_slice = slice(3, 6)

    def __init__(
        self,
        mass: float,
        g: float = 9.81,
        drag: float | Callable[[np.ndarray], np.ndarray] = 0.0,
        *,
        floor: bool = False,
        floor_height: float = 0.0,
        force_disturbance: Callable[[float, np.ndarray], np.ndarray] | None = None,
    ) -> None:
        self.mass = as_positive(mass, "mass")
        self.g = as_nonnegative(g, "g")
        if callable(drag):
            f0 = np.shape(drag(np.zeros(3)))
            if f0 != (3,):
                raise expected("drag", "be a k_d >= 0 or a callable f_d(v) -> (3,)", f"shape {f0}")
            self.k_d: float | None = None
            self._drag: Callable[[np.ndarray], np.ndarray] = drag
        else:
            self.k_d = as_nonnegative(drag, "drag")
            k_d = self.k_d
            self._drag = lambda v: -k_d * v
        self.drag = drag
        if not isinstance(floor, (bool, np.bool_)):
            raise expected("floor", "be a bool", repr(floor))
        self.floor = bool(floor)
        self.floor_height = _as_height(floor_height, "floor_height")
        if force_disturbance is not None and not callable(force_disturbance):
            raise expected(
                "force_disturbance", "be callable (t, x) -> (3,)", repr(force_disturbance)
            )
        self.force_disturbance = force_disturbance

    def __repr__(self) -> str:
        drag = self.k_d if self.k_d is not None else self.drag
        return f"Quadcopter(mass={self.mass}, g={self.g}, drag={drag!r}, floor={self.floor})"

    @property
    def hover_thrust(self) -> float:
        """Thrust that balances gravity, ``m g``, N.

        Returns
        -------
        float
            ``mass * g``.
        """
        return self.mass * self.g

    # --- state packing ---------------------------------------------------------------------

    def make_state(self, p: Any, v: Any = None, R: Any = None) -> np.ndarray:
        """Pack a state vector from its parts.

        Parameters
        ----------
        p : array_like, shape (3,)
            Position in the world frame, m.
        v : array_like, shape (3,), optional
            Velocity in the world frame, m/s (default zero).
        R : array_like, shape (3, 3), optional
            Attitude ``R_world_body`` (default identity: level, body x along world x).

        Returns
        -------
        numpy.ndarray, shape (15,)
            ``[p, v, R.ravel()]``.
        """
        p = as_points(p, 3, "p")
        v = np.zeros(3) if v is None else as_points(v, 3, "v")
        R = np.eye(3) if R is None else as_finite_array(R, "R")
        if p.shape != (3,):
            raise expected("p", "have shape (3,)", p.shape)
        if v.shape != (3,):
            raise expected("v", "have shape (3,)", v.shape)
        if R.shape != (3, 3):
            raise expected("R", "have shape (3, 3)", R.shape)
        return self.check_state(np.concatenate([p, v, R.ravel()]), "x")

    @staticmethod
    def unpack(x: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Split states into position, velocity and attitude.

        Parameters
        ----------
        x : numpy.ndarray, shape (..., 15)
            States.

        Returns
        -------
        p : numpy.ndarray, shape (..., 3)
            Positions, m.
        v : numpy.ndarray, shape (..., 3)
            Velocities, m/s.
        R : numpy.ndarray, shape (..., 3, 3)
            Attitudes ``R_world_body``.
        """
        x = np.asarray(x)
        return x[..., 0:3], x[..., 3:6], x[..., 6:15].reshape(x.shape[:-1] + (3, 3))

    def check_state(self, x: Any, name: str = "x0") -> np.ndarray:
        """Validate a state: shape (15,), finite, attitude orthonormal with det +1.

        Parameters
        ----------
        x : array_like, shape (15,)
            Candidate state.
        name : str
            Argument name used in the error message.

        Returns
        -------
        numpy.ndarray, shape (15,)
            A float64 copy.
        """
        a = super().check_state(x, name)
        R = a[6:15].reshape(3, 3)
        err = float(np.max(np.abs(R.T @ R - np.eye(3))))
        if err > ROTATION_TOLERANCE or np.linalg.det(R) <= 0.0:
            raise expected(
                name, "hold a rotation matrix in x[6:15]", f"max|R^T R - I| = {err:.3g}, "
                f"det = {np.linalg.det(R):.3g}"
            )
        return a

    def position(self, x: np.ndarray) -> np.ndarray:
        """The position ``p`` of the vehicle.

        Parameters
        ----------
        x : numpy.ndarray, shape (..., 15)
            States.

        Returns
        -------
        numpy.ndarray, shape (..., 3)
            Positions in the world frame, m.
        """
        return np.asarray(x)[..., 0:3]

    # --- dynamics ----------------------------------------------------------------------------

    def _force(self, t: float, x: np.ndarray) -> np.ndarray:
        if self.force_disturbance is None:
            return np.zeros(3)
        f = np.asarray(self.force_disturbance(t, x), dtype=np.float64)
        if f.shape != (3,):
            raise expected("force_disturbance", "return shape (3,)", f.shape)
        return f

    def derivative(self, t: float, x: np.ndarray, u: np.ndarray) -> np.ndarray:
        """Right-hand side of (4.1), without the floor contact (``step`` handles that).

        Parameters
        ----------
        t : float
            Time, s.
        x : numpy.ndarray, shape (15,)
            ``[p, v, R.ravel()]``.
        u : numpy.ndarray, shape (4,)
            ``[tau, omega]``, N and rad/s (body frame).

        Returns
        -------
        numpy.ndarray, shape (15,)
            ``[v, v', (R hat(omega)).ravel()]``.
        """
        v = x[3:6]
        R = x[6:15].reshape(3, 3)
        acc = (max(float(u[0]), 0.0) / self.mass) * R[:, 2] - self.g * _E_Z   # tau >= 0
        acc = acc + (self._drag(v) + self._force(t, x)) / self.mass
        Rdot = R @ _hat(u[1:4])
        return np.concatenate([v, acc, Rdot.ravel()])

    def step(self, t: float, x: np.ndarray, u: np.ndarray, dt: float) -> np.ndarray:
        """Advance by ``dt`` with ``[tau, omega]`` held.

        The attitude is integrated exactly, ``R(t + s) = R(t) exp(hat(omega) s)``, then given one
        Newton step towards the nearest rotation (keeping ``R^T R = I`` to rounding over long
        runs); ``p`` and ``v`` use RK4 with the exact ``R`` at the substeps ``s = 0, dt/2, dt``.
        The external force ``force_disturbance`` is evaluated once, at ``(t, x)``.

        Parameters
        ----------
        t : float
            Time at the start of the step, s.
        x : numpy.ndarray, shape (15,)
            State at ``t``.
        u : numpy.ndarray, shape (4,)
            ``[tau, omega]``, held over the step.
        dt : float
            Step length, s.

        Returns
        -------
        numpy.ndarray, shape (15,)
            State at ``t + dt``.
        """
        return quadcopter_step(x, u, dt, self._force(t, x), self)


def quadcopter_step(x: np.ndarray, u: np.ndarray, dt: float, f_ext: np.ndarray,
                    model: Quadcopter) -> np.ndarray:
    """:meth:`Quadcopter.step` for one state or a batch of them (the one implementation).

    Parameters
    ----------
    x : numpy.ndarray, shape (..., 15)
        States at the start of the step.
    u : numpy.ndarray, shape (..., 4)
        ``[tau, omega]``, held over the step.
    dt : float
        Step length, s.
    f_ext : numpy.ndarray, shape (..., 3)
        External force ``delta_tau`` (world frame, N), held over the step.
    model : Quadcopter
        Mass, gravity, drag (a callable drag must accept ``(..., 3)`` velocities for a batch)
        and floor.

    Returns
    -------
    numpy.ndarray, shape (..., 15)
        States at the end of the step.
    """
    m = model.mass
    p0 = x[..., 0:3]
    v0 = x[..., 3:6]
    R0 = x[..., 6:15].reshape(x.shape[:-1] + (3, 3))
    tau = np.maximum(u[..., 0:1], 0.0)      # rotors only push along body +z
    omega = u[..., 1:4]
    E_half = _exp_so3(omega * (0.5 * dt))
    R_half = R0 @ E_half
    R1 = _orthonormalize_newton(R_half @ E_half)
    drag = model._drag
    out = np.empty(x.shape)
    out[..., 6:15] = R1.reshape(x.shape[:-1] + (9,))

    # v' = (tau/m) R e_z - g e_z + (f_d(v) + delta_tau)/m, with R exact at each substep
    c = tau / m
    g_vec = np.array([0.0, 0.0, model.g])
    inv_m = 1.0 / m
    h = 0.5 * dt
    k1v = c * R0[..., :, 2] - g_vec + (drag(v0) + f_ext) * inv_m
    v2 = v0 + h * k1v
    k2v = c * R_half[..., :, 2] - g_vec + (drag(v2) + f_ext) * inv_m
    v3 = v0 + h * k2v
    k3v = c * R_half[..., :, 2] - g_vec + (drag(v3) + f_ext) * inv_m
    v4 = v0 + dt * k3v
    k4v = c * R1[..., :, 2] - g_vec + (drag(v4) + f_ext) * inv_m
    out[..., 0:3] = p0 + (dt / 6.0) * (v0 + 2.0 * v2 + 2.0 * v3 + v4)
    out[..., 3:6] = v0 + (dt / 6.0) * (k1v + 2.0 * k2v + 2.0 * k3v + k4v)

    if model.floor:
        fh = model.floor_height
        # resting on the floor: the floor's reaction cancels a net force that points down
        f_z = tau[..., 0] * R0[..., 2, 2] - m * model.g + drag(v0)[..., 2] + f_ext[..., 2]
        rest = (p0[..., 2] <= fh) & (v0[..., 2] <= 0.0) & (f_z <= 0.0)
        on_floor = np.concatenate([p0[..., 0:2], np.full(p0.shape[:-1] + (1,), fh)], axis=-1)
        out[..., 0:3] = np.where(rest[..., None], on_floor, out[..., 0:3])
        out[..., 3:6] = np.where(rest[..., None], 0.0, out[..., 3:6])
        below = out[..., 2] < fh                       # inelastic touch-down
        out[..., 2] = np.where(below, fh, out[..., 2])
        out[..., 3:6] = np.where(below[..., None], 0.0, out[..., 3:6])
    return out


# ---------------------------------------------------------------------------------------------
# ground robots
# ---------------------------------------------------------------------------------------------


def _arc_step(x: np.ndarray, v: Any, w: Any, dt: float) -> np.ndarray:
    """Exact unicycle motion over ``dt`` with constant ``(v, w)``: a chord of the arc.

    ``x`` has shape (..., 3), ``v`` and ``w`` shape (...) (one robot or a batch).
    """
    th = x[..., 2]
    half = 0.5 * w * dt
    chord = v * dt * np.sinc(half / np.pi)  # np.sinc(z) = sin(pi z) / (pi z)
    th_mid = th + half
    return np.stack([x[..., 0] + chord * np.cos(th_mid), x[..., 1] + chord * np.sin(th_mid),
                     th + w * dt], axis=-1)


def _unicycle_rate(x: np.ndarray, v: float, w: float) -> np.ndarray:
    """Unicycle kinematics ``[v cos(theta), v sin(theta), w]``."""
    return np.array([v * np.cos(x[2]), v * np.sin(x[2]), w])


def control_point(x: Any, d: float) -> np.ndarray:
    """The point ``d`` ahead of a planar robot, whose velocity (2.1) imposes (Figure 2.5).

    Parameters
    ----------
    x : array_like, shape (..., 3)
        Poses ``[x, y, theta]``, m and rad.
    d : float
        Distance ahead of the wheel axis, m.

    Returns
    -------
    numpy.ndarray, shape (..., 2)
        ``[x + d cos(theta), y + d sin(theta)]``, m.
    """
    x = np.asarray(x, dtype=np.float64)
    th = x[..., 2]
    return np.stack([x[..., 0] + d * np.cos(th), x[..., 1] + d * np.sin(th)], axis=-1)


class Unicycle(ModelBase):
    """Unicycle / differential-drive robot with a control point ahead of its centre, as in (2.1).

    ``x' = v cos(theta)``, ``y' = v sin(theta)``, ``theta' = omega``.

    State (3): ``[x (m), y (m), theta (rad, yaw, not wrapped)]``.
    Input (2): ``[v (m/s, forward speed), omega (rad/s, yaw rate)]``.
    Position: the control point ``[x + d cos(theta), y + d sin(theta)]`` (Figure 2.5), whose
    velocity the feedback linearization (2.1) imposes.

    ``step`` is exact for inputs held over the step (motion along a circular arc).

    Parameters
    ----------
    d : float, optional
        Distance of the control point ahead of the centre, m (>= 0, default 0).
    """

    state_dim = 3
    input_dim = 2

    def __init__(self, d: float = 0.0) -> None:
        self.d = as_nonnegative(d, "d")

    def __repr__(self) -> str:
        return f"Unicycle(d={self.d})"

    def derivative(self, t: float, x: np.ndarray, u: np.ndarray) -> np.ndarray:
        """Unicycle kinematics.

        Parameters
        ----------
        t : float
            Time, s (unused).
        x : numpy.ndarray, shape (3,)
            ``[x, y, theta]``.
        u : numpy.ndarray, shape (2,)
            ``[v, omega]``, m/s and rad/s.

        Returns
        -------
        numpy.ndarray, shape (3,)
            ``[v cos(theta), v sin(theta), omega]``.
        """
        return _unicycle_rate(x, u[0], u[1])

    def step(self, t: float, x: np.ndarray, u: np.ndarray, dt: float) -> np.ndarray:
        """Exact motion over ``dt`` with ``[v, omega]`` held.

        Parameters
        ----------
        t : float
            Time at the start of the step, s.
        x : numpy.ndarray, shape (3,)
            State at ``t``.
        u : numpy.ndarray, shape (2,)
            ``[v, omega]``, held over the step.
        dt : float
            Step length, s.

        Returns
        -------
        numpy.ndarray, shape (3,)
            State at ``t + dt``.
        """
        return _arc_step(x, u[..., 0], u[..., 1], dt)

    def position(self, x: np.ndarray) -> np.ndarray:
        """Control point at distance ``d`` ahead of the centre.

        Parameters
        ----------
        x : numpy.ndarray, shape (..., 3)
            States.

        Returns
        -------
        numpy.ndarray, shape (..., 2)
            ``[x + d cos(theta), y + d sin(theta)]``, m.
        """
        return control_point(x, self.d)


def _wheel_gain(a: float, b: float) -> float:
    # c = (a^2 + b^2) / (2 b), the entry of the wheel map (5.9)
    return (a * a + b * b) / (2.0 * b)


def skid_steer_wheel_speeds(body: Any, a: float = 0.43, b: float = 0.36) -> np.ndarray:
    """Wheel speeds of a skid-steer robot from its body velocity, the wheel map (5.9).

    ``v_right = v + c omega``, ``v_left = v - c omega`` with ``c = (a^2 + b^2) / (2 b)``
    (after Dogru and Marques (2021), ref. [20] of the thesis).

    Parameters
    ----------
    body : array_like, shape (..., 2)
        ``[v, omega]``: forward speed (m/s) and yaw rate (rad/s).
    a : float, optional
        Distance between the front and back wheels, m (default 0.43, the EspeleoRobô).
    b : float, optional
        Distance between the right and left wheels, m (default 0.36, the EspeleoRobô).

    Returns
    -------
    numpy.ndarray, shape (..., 2)
        ``[v_left, v_right]``, m/s (note: left first, the order of :class:`SkidSteer`'s input;
        (5.9) writes ``[v_right, v_left]``).
    """
    q = as_points(body, 2, "body")
    c = _wheel_gain(as_nonnegative(a, "a"), as_positive(b, "b"))
    v, w = q[..., 0], q[..., 1]
    return np.stack([v - c * w, v + c * w], axis=-1)


def skid_steer_body_velocity(wheels: Any, a: float = 0.43, b: float = 0.36) -> np.ndarray:
    """Body velocity of a skid-steer robot from its wheel speeds, the inverse of (5.9).

    ``v = (v_right + v_left) / 2``, ``omega = (v_right - v_left) / (2 c)``
    ``= b (v_right - v_left) / (a^2 + b^2)``.

    Parameters
    ----------
    wheels : array_like, shape (..., 2)
        ``[v_left, v_right]``, m/s.
    a : float, optional
        Distance between the front and back wheels, m (default 0.43).
    b : float, optional
        Distance between the right and left wheels, m (default 0.36).

    Returns
    -------
    numpy.ndarray, shape (..., 2)
        ``[v, omega]``, m/s and rad/s.
    """
    q = as_points(wheels, 2, "wheels")
    c = _wheel_gain(as_nonnegative(a, "a"), as_positive(b, "b"))
    vl, vr = q[..., 0], q[..., 1]
    return np.stack([0.5 * (vr + vl), (vr - vl) / (2.0 * c)], axis=-1)


class SkidSteer(ModelBase):
    """Skid-steer robot driven by its wheel speeds through the wheel map (5.9), with wheel slip.

    The wheel speeds give the body velocity ``v = (v_r + v_l) / 2``,
    ``omega = b (v_r - v_l) / (a^2 + b^2)`` (inverse of (5.9)), then unicycle kinematics. During
    a slip interval the robot stands still although its wheels turn (the outdoor experiment of
    5.3.2.4). With ``a = 0`` this is a differential drive of track ``b``.

    State (3): ``[x (m), y (m), theta (rad, not wrapped)]``.
    Input (2): ``[v_left, v_right]``, wheel (track) speeds, m/s.
    Position: the control point ``[x + d cos(theta), y + d sin(theta)]`` of (2.1).

    ``step`` is exact for inputs held over the step; a step whose midpoint lies in a slip
    interval leaves the state unchanged.

    Parameters
    ----------
    a : float, optional
        Distance between the front and back wheels, m (>= 0, default 0.43, the EspeleoRobô).
    b : float, optional
        Distance between the right and left wheels, m (> 0, default 0.36, the EspeleoRobô).
    d : float, optional
        Distance of the control point ahead of the centre, m (>= 0, default 0).
    slip : sequence of (float, float), optional
        Time intervals ``[t_start, t_end)``, s, during which the robot does not move.
    """

    state_dim = 3
    input_dim = 2

    def __init__(
        self,
        a: float = 0.43,
        b: float = 0.36,
        d: float = 0.0,
        *,
        slip: Sequence[tuple[float, float]] = (),
    ) -> None:
        self.a = as_nonnegative(a, "a")
        self.b = as_positive(b, "b")
        self.d = as_nonnegative(d, "d")
        self.slip = _as_intervals(slip, "slip")
        self._c = _wheel_gain(self.a, self.b)

    def __repr__(self) -> str:
        return f"SkidSteer(a={self.a}, b={self.b}, d={self.d}, slip={self.slip})"

    def slipping(self, t: float) -> bool:
        """Whether the robot slips (stands still) at time ``t``.

        Parameters
        ----------
        t : float
            Time, s.

        Returns
        -------
        bool
            ``True`` when ``t`` lies in one of the ``slip`` intervals ``[t_start, t_end)``.
        """
        return _in_intervals(t, self.slip)

    def _body(self, u: np.ndarray) -> tuple[Any, Any]:
        vl, vr = u[..., 0], u[..., 1]
        return 0.5 * (vr + vl), (vr - vl) / (2.0 * self._c)

    def derivative(self, t: float, x: np.ndarray, u: np.ndarray) -> np.ndarray:
        """Kinematics through the inverse wheel map; zero while slipping.

        Parameters
        ----------
        t : float
            Time, s.
        x : numpy.ndarray, shape (3,)
            ``[x, y, theta]``.
        u : numpy.ndarray, shape (2,)
            ``[v_left, v_right]``, m/s.

        Returns
        -------
        numpy.ndarray, shape (3,)
            ``[v cos(theta), v sin(theta), omega]``, or zeros in a slip interval.
        """
        if self.slipping(t):
            return np.zeros(3)
        v, w = self._body(u)
        return _unicycle_rate(x, v, w)

    def step(self, t: float, x: np.ndarray, u: np.ndarray, dt: float) -> np.ndarray:
        """Exact motion over ``dt`` with the wheel speeds held (none while slipping).

        Parameters
        ----------
        t : float
            Time at the start of the step, s.
        x : numpy.ndarray, shape (3,)
            State at ``t``.
        u : numpy.ndarray, shape (2,)
            ``[v_left, v_right]``, held over the step.
        dt : float
            Step length, s.

        Returns
        -------
        numpy.ndarray, shape (3,)
            State at ``t + dt``.
        """
        if self.slipping(t + 0.5 * dt):
            return np.array(x, dtype=np.float64)
        v, w = self._body(u)
        return _arc_step(x, v, w, dt)

    def position(self, x: np.ndarray) -> np.ndarray:
        """Control point at distance ``d`` ahead of the centre.

        Parameters
        ----------
        x : numpy.ndarray, shape (..., 3)
            States.

        Returns
        -------
        numpy.ndarray, shape (..., 2)
            ``[x + d cos(theta), y + d sin(theta)]``, m.
        """
        return control_point(x, self.d)


# ---------------------------------------------------------------------------------------------
# manipulator
# ---------------------------------------------------------------------------------------------


class JointArm(ModelBase):
    """Manipulator commanded by joint velocities, ``q' = clip(u, -q_dot_max, q_dot_max)``.

    State (n_joints): joint angles ``q``, rad. Input (n_joints): joint velocities, rad/s,
    clipped per joint to the robot's limits (see :meth:`limit_input`). Position: ``q`` itself,
    since the curve of 5.3.3 / Appendix B lives in joint space.

    Parameters
    ----------
    n_joints : int
        Number of joints >= 1.
    q_dot_max : float or array_like, shape (n_joints,)
        Joint speed limits > 0, rad/s, one for all joints or one per joint.
    """

    def __init__(self, n_joints: int, q_dot_max: float | Any) -> None:
        self.n_joints = _as_dim(n_joints, "n_joints")
        self.state_dim = self.n_joints
        self.input_dim = self.n_joints
        lim = as_finite_array(q_dot_max, "q_dot_max")
        if lim.ndim == 0:
            lim = np.full(self.n_joints, float(lim))
        if lim.shape != (self.n_joints,):
            raise expected("q_dot_max", f"be a scalar or have shape ({self.n_joints},)", lim.shape)
        if np.any(lim <= 0.0):
            raise expected("q_dot_max", "be > 0", lim)
        self.q_dot_max = lim

    def __repr__(self) -> str:
        return f"JointArm(n_joints={self.n_joints}, q_dot_max={self.q_dot_max.tolist()})"

    def limit_input(self, u: np.ndarray) -> np.ndarray:
        """Clip each joint velocity to ``[-q_dot_max, q_dot_max]``.

        Parameters
        ----------
        u : numpy.ndarray, shape (n_joints,)
            Joint velocities, rad/s.

        Returns
        -------
        numpy.ndarray, shape (n_joints,)
            Clipped joint velocities.
        """
        return np.clip(u, -self.q_dot_max, self.q_dot_max)

    def derivative(self, t: float, x: np.ndarray, u: np.ndarray) -> np.ndarray:
        """``q' = clip(u)``.

        Parameters
        ----------
        t : float
            Time, s (unused).
        x : numpy.ndarray, shape (n_joints,)
            Joint angles, rad.
        u : numpy.ndarray, shape (n_joints,)
            Joint velocities, rad/s.

        Returns
        -------
        numpy.ndarray, shape (n_joints,)
            Clipped joint velocities.
        """
        return self.limit_input(np.asarray(u, dtype=np.float64))

    def step(self, t: float, x: np.ndarray, u: np.ndarray, dt: float) -> np.ndarray:
        """Exact step ``q + dt clip(u)``.

        Parameters
        ----------
        t : float
            Time at the start of the step, s.
        x : numpy.ndarray, shape (n_joints,)
            Joint angles at ``t``, rad.
        u : numpy.ndarray, shape (n_joints,)
            Joint velocities, held over the step, rad/s.
        dt : float
            Step length, s.

        Returns
        -------
        numpy.ndarray, shape (n_joints,)
            Joint angles at ``t + dt``.
        """
        return x + dt * self.limit_input(np.asarray(u, dtype=np.float64))

    def position(self, x: np.ndarray) -> np.ndarray:
        """Joint angles (the arm follows a curve in joint space).

        Parameters
        ----------
        x : numpy.ndarray, shape (..., n_joints)
            States.

        Returns
        -------
        numpy.ndarray, shape (..., n_joints)
            ``q``, rad.
        """
        return np.asarray(x)
