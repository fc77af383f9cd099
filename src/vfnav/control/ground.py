"""Ground robots: differential drive by feedback linearization (2.1), skid steer by (5.9)."""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numpy as np

from .._validation import (
    as_bool,
    as_finite_array,
    as_finite_scalar,
    as_nonnegative,
    as_positive,
    expected,
)
from ..field import VectorField
from ..sim.models import control_point, skid_steer_wheel_speeds
from ._guidance import Guidance, check_field
from .integrators import field_policy

__all__ = ["DifferentialDrive", "SkidSteer", "feedback_linearization", "limit_body_command",
           "GroundMemory"]


def feedback_linearization(F: np.ndarray, heading: float, d: float) -> np.ndarray:
    """Forward and yaw rate that give a point ``d`` ahead of the robot the velocity ``F`` (2.1).

    ``[v, omega] = [[cos psi, sin psi], [-sin psi / d, cos psi / d]] F``.

    Parameters
    ----------
    F : numpy.ndarray, shape (..., 2)
        Wanted velocity of the control point, m/s, world frame.
    heading : float or numpy.ndarray, shape (...)
        Robot yaw ``psi``, rad.
    d : float
        Distance of the control point ahead of the wheel axis, m (> 0).

    Returns
    -------
    numpy.ndarray, shape (..., 2)
        ``[v (m/s), omega (rad/s)]``.
    """
    c, s = np.cos(heading), np.sin(heading)
    f0, f1 = F[..., 0], F[..., 1]
    return np.stack([c * f0 + s * f1, (-s * f0 + c * f1) / d], axis=-1)


def limit_body_command(u: np.ndarray, F: np.ndarray, heading: Any, d: float,
                       v_max: float | None = None, omega_max: float | None = None,
                       reverse: bool = True) -> np.ndarray:
    """Speed limits and no-reverse on ``[v, omega]`` of (2.1), vectorized.

    Without ``reverse``, where (2.1) asks ``v < 0`` (the field points behind the robot) the
    robot turns in place towards the field: ``v = 0``, ``omega = sign(e) ||F|| / d`` with ``e``
    in ``(-pi, pi]`` the angle from the heading to ``F`` (``+`` at ``e = pi``); this equals (2.1)
    where ``F`` is perpendicular to the heading, so the command is continuous there. Then
    ``|v| <= v_max`` and ``|omega| <= omega_max`` by clipping each (the direction of travel of
    the control point then departs from ``F``; the thesis' law has no limits).

    Parameters
    ----------
    u : numpy.ndarray, shape (..., 2)
        ``[v (m/s), omega (rad/s)]`` from :func:`feedback_linearization`.
    F : numpy.ndarray, shape (..., 2)
        The field at the control point, m/s, world frame.
    heading : float or numpy.ndarray, shape (...)
        Robot yaw, rad.
    d : float
        Control-point distance, m.
    v_max, omega_max : float, optional
        Largest ``|v|`` (m/s) and ``|omega|`` (rad/s).
    reverse : bool
        Whether ``v < 0`` is allowed.

    Returns
    -------
    numpy.ndarray, shape (..., 2)
        The limited command.
    """
    v, w = u[..., 0], u[..., 1]
    if not reverse:
        e = np.arctan2(F[..., 1], F[..., 0]) - heading
        e = np.angle(np.exp(1j * e))                  # wrapped to (-pi, pi]
        turn = np.where(e < 0.0, -1.0, 1.0) * np.hypot(F[..., 0], F[..., 1]) / d
        back = v < 0.0
        v = np.where(back, 0.0, v)
        w = np.where(back, turn, w)
    if v_max is not None:
        v = np.clip(v, -v_max, v_max)
    if omega_max is not None:
        w = np.clip(w, -omega_max, omega_max)
    return np.stack([v, w], axis=-1)


@dataclass(frozen=True)
class GroundMemory:
    """Memory of a ground controller with acceleration limits.

    Attributes
    ----------
    guidance : Any
        The guidance memory (the previous ``s*`` with local search).
    t : float
        Time of the previous command, s.
    command : numpy.ndarray, shape (2,)
        The previous ``[v (m/s), omega (rad/s)]``.
    """

    guidance: Any
    t: float
    command: np.ndarray


def _optional_positive(x: Any, name: str) -> float | None:
    return None if x is None else as_positive(x, name)


class DifferentialDrive:
    """Differential-drive (unicycle) robot following a planar field through (2.1).

    The field is evaluated at the control point ``d`` ahead of the robot, whose velocity the
    feedback linearization imposes exactly while no limit is active.

    Optional limits (none in the thesis) bound the command: ``reverse=False`` and the speed
    limits as :func:`limit_body_command`, then the accelerations: ``|v - v_prev| <= accel_max
    dt`` and ``|omega - omega_prev| <= alpha_max dt`` with ``dt = t - t_prev`` since the
    previous command, held in the memory (:class:`GroundMemory`). On the first call (no memory)
    the robot is taken to be at rest at ``t`` (previous command zero, ``dt = 0``), so its first
    command is zero.

    Parameters
    ----------
    field : VectorField
        Planar field.
    d : float
        Control-point distance, m (> 0).
    local_search : bool
        Search the closest point near the previous one (Section 5.1), e.g. at the crossing of a
        lemniscate; the previous ``s*`` is the explicit memory.
    window : float, optional
        Half window of the local search, in the curve's parameter.
    v_max : float, optional
        Largest forward speed magnitude ``|v|``, m/s (> 0).
    omega_max : float, optional
        Largest yaw rate magnitude ``|omega|``, rad/s (> 0).
    accel_max : float, optional
        Largest linear acceleration ``|dv/dt|``, m/s^2 (> 0).
    alpha_max : float, optional
        Largest angular acceleration ``|domega/dt|``, rad/s^2 (> 0).
    reverse : bool
        Allow driving backwards (default True, as (2.1)); False turns in place instead.
    """

    def __init__(self, field: VectorField, d: float, *, local_search: bool = False,
                 window: float | None = None, v_max: float | None = None,
                 omega_max: float | None = None, accel_max: float | None = None,
                 alpha_max: float | None = None, reverse: bool = True) -> None:
        check_field(field)
        if field.dim != 2:
            raise expected("field", "be planar (dim 2)", field.dim)
        self.guidance = Guidance(field, local_search, window)
        self.d = as_positive(d, "d")
        self.v_max = _optional_positive(v_max, "v_max")
        self.omega_max = _optional_positive(omega_max, "omega_max")
        self.accel_max = _optional_positive(accel_max, "accel_max")
        self.alpha_max = _optional_positive(alpha_max, "alpha_max")
        self.reverse = as_bool(reverse, "reverse")

    @property
    def rate_limited(self) -> bool:
        """Whether an acceleration limit is set (the memory is then a :class:`GroundMemory`)."""
        return self.accel_max is not None or self.alpha_max is not None

    def control_point(self, pose: np.ndarray) -> np.ndarray:
        """The point ``d`` ahead of the robot.

        Parameters
        ----------
        pose : numpy.ndarray, shape (3,)
            ``[x, y, psi]``, m and rad.

        Returns
        -------
        numpy.ndarray, shape (2,)
            Control point, m.
        """
        return control_point(pose, self.d)

    def body_command(self, t: float, pose: Any, memory: Any = None) -> tuple[np.ndarray, Any, Any]:
        """``[v, omega]`` for the robot's pose.

        Parameters
        ----------
        t : float
            Time, s.
        pose : array_like, shape (3,)
            ``[x, y, psi]``.
        memory : Any
            Previous ``s*`` with local search; a :class:`GroundMemory` with acceleration
            limits.

        Returns
        -------
        u : numpy.ndarray, shape (2,)
            ``[v (m/s), omega (rad/s)]``.
        record : FieldRecord
            Field at the control point.
        memory : Any
            Memory for the next call.
        """
        t = as_finite_scalar(t, "t")
        pose = as_finite_array(pose, "pose")
        if pose.shape != (3,):
            raise expected("pose", "have shape (3,) ([x, y, psi])", pose.shape)
        if not self.rate_limited:
            rec, memory = self.guidance.evaluate(self.control_point(pose), t, memory)
            return self._limited(rec.velocity, pose[2]), rec, memory
        if memory is None:
            memory = GroundMemory(None, t, np.zeros(2))
        elif not isinstance(memory, GroundMemory):
            raise expected("memory", "be the GroundMemory of the previous command",
                           type(memory).__name__)
        rec, guidance = self.guidance.evaluate(self.control_point(pose), t, memory.guidance)
        u = self._limited(rec.velocity, pose[2])
        dt = max(t - memory.t, 0.0)
        for i, lim in enumerate((self.accel_max, self.alpha_max)):
            if lim is not None:
                u[i] = min(max(u[i], memory.command[i] - lim * dt), memory.command[i] + lim * dt)
        return u, rec, GroundMemory(guidance, t, u.copy())

    def _limited(self, F: np.ndarray, heading: float) -> np.ndarray:
        """(2.1) then :func:`limit_body_command` with this controller's limits."""
        u = feedback_linearization(F, heading, self.d)
        return limit_body_command(u, F, heading, self.d, self.v_max, self.omega_max,
                                  self.reverse)

    def __call__(self, t: float, pose: Any, memory: Any = None) -> tuple[np.ndarray, Any, Any]:
        """The robot's command; see :meth:`body_command`.

        Parameters
        ----------
        t : float
            Time, s.
        pose : array_like, shape (3,)
            ``[x, y, psi]``.
        memory : Any
            Previous ``s*`` with local search.

        Returns
        -------
        tuple
            ``(command, record, memory)``.
        """
        return self.body_command(t, pose, memory)

    def policy(self) -> Callable[[float, np.ndarray, Any], Any]:
        """Policy for :func:`vfnav.sim.simulate` with the matching model.

        Returns
        -------
        callable
            ``policy(t, x, memory) -> Step``.
        """
        return field_policy(self, log_command=True)


class SkidSteer(DifferentialDrive):
    """Skid-steer robot: (2.1) then the wheel map (5.9) ``v_{r,l} = v +- (a^2 + b^2)/(2b) omega``.

    Parameters
    ----------
    field : VectorField
        Planar field.
    d : float
        Control-point distance, m.
    a : float
        Distance between front and back wheels, m.
    b : float
        Distance between right and left wheels, m.
    local_search : bool
        Warm-started local closest-point search.
    window : float, optional
        Half window of the local search.
    **limits
        ``v_max``, ``omega_max``, ``accel_max``, ``alpha_max`` and ``reverse`` of
        :class:`DifferentialDrive`, on the body command before the wheel map.
    """

    def __init__(self, field: VectorField, d: float, a: float = 0.43, b: float = 0.36, *,
                 local_search: bool = False, window: float | None = None,
                 **limits: Any) -> None:
        super().__init__(field, d, local_search=local_search, window=window, **limits)
        self.a = as_nonnegative(a, "a")
        self.b = as_positive(b, "b")

    def __call__(self, t: float, pose: Any, memory: Any = None) -> tuple[np.ndarray, Any, Any]:
        """Wheel speeds ``[v_left, v_right]`` (m/s) for the robot's pose.

        Parameters
        ----------
        t : float
            Time, s.
        pose : array_like, shape (3,)
            ``[x, y, psi]``.
        memory : Any
            Previous ``s*`` with local search.

        Returns
        -------
        tuple
            ``(wheel speeds (2,), record, memory)``.
        """
        (v, w), rec, memory = self.body_command(t, pose, memory)
        return skid_steer_wheel_speeds(np.array([v, w]), self.a, self.b), rec, memory
