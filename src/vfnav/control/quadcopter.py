"""Quadcopter guidance with collective thrust and body rates (thesis Section 4.2.2)."""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numpy as np

from .._validation import as_finite_scalar, as_nonnegative, as_points, as_positive, expected
from ..field import FieldRecord, VectorField
from ..rotations import log_so3
from ._guidance import Guidance, acceleration_reference

__all__ = ["Quadcopter", "QuadcopterCommand", "heading_along_field"]

#: Step of the central difference of R_r along the predicted motion for omega_r (4.15), s.
#: R_r is smooth (C1 in time for a C3 curve); the truncation error is O(h^2 |R_r'''|).
_RR_STEP = 1e-3
_E3 = np.array([0.0, 0.0, 1.0])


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


def heading_along_field(t: float, p: np.ndarray, v: np.ndarray, phi: np.ndarray) -> float:
    """Heading that points the vehicle's x axis (a forward camera) along the field.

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
    if np.hypot(phi[0], phi[1]) < 1e-9:
        return 0.0
    return float(np.arctan2(phi[1], phi[0]))


class Quadcopter:
    """Thrust and body-rate controller that makes a quadcopter follow a vector field.

    The double-integrator law (4.3) gives a desired acceleration
    ``a_d = J_Phi v + k_v (Phi - v) + dPhi/dt``; the reference acceleration
    ``a_r = a_d + g e_z - f_d(v) / m`` fixes the reference thrust axis, and with a heading
    reference the reference attitude ``R_r`` (4.10). The thrust is the projection (4.11)
    ``tau = m e_z_b . a_r`` and the body rates (4.18) ``omega = omega_r + k_beta sin(beta) n``,
    with ``(n, beta)`` the axis-angle of ``R_e = R^T R_r`` and ``omega_r`` from (4.15). The
    derivative of ``R_r`` in (4.15) is a central difference of ``R_r`` along the vehicle's
    predicted motion (position, velocity and time advanced with the current acceleration), so
    nothing stored is ever perturbed.

    Parameters
    ----------
    field : VectorField
        Field in 3D to follow.
    mass : float
        Vehicle mass, kg.
    k_v : float
        Velocity gain of (4.3), 1/s.
    k_beta : float
        Attitude gain of (4.18), rad/s.
    drag : float or callable, optional
        Linear drag coefficient ``k_d`` (N s/m, ``f_d = -k_d v``) or a callable ``f_d(v)`` in N.
    heading : float, "field" or callable, optional
        Heading reference ``psi_r``: a fixed angle (rad, default 0), ``"field"`` to point along
        the field (racing camera), or ``heading(t, p, v, phi) -> psi`` in rad.
    g : float
        Gravity, m/s^2.
    thrust_max : float, optional
        Largest thrust, N; commands are clipped to ``[0, thrust_max]``.
    local_search : bool
        Find the closest point near the previous one (Section 5.1), for self-intersecting
        curves; the previous ``s*`` is the explicit memory.
    window : float, optional
        Half window of the local search, in the curve's parameter.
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
        local_search: bool = False,
        window: float | None = None,
    ) -> None:
        if not isinstance(field, VectorField):
            raise TypeError(f"Expected `field` to be a VectorField, got {type(field).__name__}")
        if field.dim != 3:
            raise expected("field", "be a field in 3D", f"dimension {field.dim}")
        self.guidance = Guidance(field, local_search=local_search, window=window)
        self.field = field
        self.mass = as_positive(mass, "mass")
        self.k_v = as_positive(k_v, "k_v")
        self.k_beta = as_positive(k_beta, "k_beta")
        self.g = as_nonnegative(g, "g")
        if callable(drag):
            self._drag = drag
        else:
            k_d = as_nonnegative(drag, "drag")
            self._drag = lambda v: -k_d * v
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

    # ------------------------------------------------------------------ references
    def _reference(self, t: float, p: np.ndarray, v: np.ndarray, memory: Any
                   ) -> tuple[np.ndarray, np.ndarray, np.ndarray, float, FieldRecord, Any]:
        """a_d, a_r and R_r (4.10) at a state."""
        rec, J, dphi, memory = self.guidance.derivatives(p, t, memory)
        a_d = acceleration_reference(rec.velocity, J, dphi, v, self.k_v)   # (4.3)
        a_r = a_d + self.g * _E3 - self._drag(v) / self.mass
        psi = float(self._heading(t, p, v, rec.velocity))
        z_r = a_r / np.linalg.norm(a_r)
        w_psi = np.array([np.cos(psi), np.sin(psi), 0.0])
        x_r = w_psi - (w_psi @ z_r) * z_r                                    # (4.10)
        nx = np.linalg.norm(x_r)
        if nx < 1e-9:   # thrust axis horizontal along the heading: any orthogonal x axis
            x_r = np.cross(np.array([0.0, 1.0, 0.0]), z_r)
            nx = np.linalg.norm(x_r)
        x_r = x_r / nx
        R_r = np.column_stack([x_r, np.cross(z_r, x_r), z_r])
        return a_d, a_r, R_r, psi, rec, memory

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
            Attitude ``R_world_body`` (body to world).
        memory : Any, optional
            Guidance memory from the previous command (``command.memory``); only used with
            ``local_search``.

        Returns
        -------
        QuadcopterCommand
            Thrust (N), body rates (rad/s, body frame) and the intermediate references.
        """
        t = as_finite_scalar(t, "t")
        p = as_points(position, 3, "position").reshape(3)
        v = as_points(velocity, 3, "velocity").reshape(3)
        R = as_points(rotation, 3, "rotation")
        if R.shape != (3, 3):
            raise expected("rotation", "have shape (3, 3)", R.shape)
        a_d, a_r, R_r, psi, rec, new_memory = self._reference(t, p, v, memory)
        z_b = R[:, 2]
        thrust = self.mass * float(z_b @ a_r)                                  # (4.11)
        if self.thrust_max is not None:
            thrust = float(np.clip(thrust, 0.0, self.thrust_max))
        # Predicted acceleration with this thrust, for the motion along which R_r is differentiated.
        acc = thrust / self.mass * z_b - self.g * _E3 + self._drag(v) / self.mass
        h = _RR_STEP
        _, _, R_plus, _, _, _ = self._reference(t + h, p + h * v + 0.5 * h * h * acc,
                                                v + h * acc, new_memory)
        _, _, R_minus, _, _, _ = self._reference(t - h, p - h * v + 0.5 * h * h * acc,
                                                 v - h * acc, new_memory)
        R_r_dot = (R_plus - R_minus) / (2 * h)
        W = R_r_dot @ R_r.T                                   # S(omega_r in the world frame)
        omega_r = R.T @ (0.5 * np.array([W[2, 1] - W[1, 2], W[0, 2] - W[2, 0],
                                         W[1, 0] - W[0, 1]]))   # (4.15), body frame
        R_e = R.T @ R_r
        rotvec = log_so3(R_e)                                   # (4.16): n beta
        beta = float(np.linalg.norm(rotvec))
        # k_beta sin(beta) n, written with the rotation vector so it is exact near beta = 0
        # (sin(beta)/beta -> 1) and vanishes at beta = pi whatever the axis (4.18).
        gain = np.sinc(beta / np.pi) if beta > 0 else 1.0
        body_rates = omega_r + self.k_beta * gain * rotvec
        return QuadcopterCommand(
            thrust=thrust, body_rates=body_rates, a_d=a_d, a_r=a_r, R_r=R_r, omega_r=omega_r,
            beta=beta, heading=psi, field=rec, memory=new_memory)

    # ------------------------------------------------------------------ simulation
    def policy(self) -> Callable[[float, np.ndarray, Any], Any]:
        """A policy for :func:`vfnav.sim.simulate` with the :class:`vfnav.sim.Quadcopter` model.

        The state is ``[p, v, R (row-major)]``, the command ``[tau, omega]``; the logged signals
        are ``D``, ``s``, ``eta``, ``Phi``, ``speed_error`` (``||Phi - v||``), ``beta``,
        ``thrust``, ``body_rates``, ``R_r``, ``a_d``, ``omega_r``.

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
                    "R_r": cmd.R_r, "a_d": cmd.a_d, "omega_r": cmd.omega_r,
                    "heading": cmd.heading, "Phi_T_norm": float(np.linalg.norm(rec.feedforward)),
                },
            )

        return policy
