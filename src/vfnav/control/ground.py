"""Ground robots: differential drive by feedback linearization (2.1), skid steer by (5.9)."""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import numpy as np

from .._validation import as_finite_array, as_nonnegative, as_positive, expected
from ..field import VectorField
from ..sim.models import control_point, skid_steer_wheel_speeds
from ._guidance import Guidance, check_field
from .integrators import field_policy

__all__ = ["DifferentialDrive", "SkidSteer", "feedback_linearization"]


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


class DifferentialDrive:
    """Differential-drive (unicycle) robot following a planar field through (2.1).

    The field is evaluated at the control point ``d`` ahead of the robot, whose velocity the
    feedback linearization imposes exactly.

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
    """

    def __init__(self, field: VectorField, d: float, *, local_search: bool = False,
                 window: float | None = None) -> None:
        check_field(field)
        if field.dim != 2:
            raise expected("field", "be planar (dim 2)", field.dim)
        self.guidance = Guidance(field, local_search, window)
        self.d = as_positive(d, "d")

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
            Previous ``s*`` with local search.

        Returns
        -------
        u : numpy.ndarray, shape (2,)
            ``[v (m/s), omega (rad/s)]``.
        record : FieldRecord
            Field at the control point.
        memory : Any
            Memory for the next call.
        """
        pose = as_finite_array(pose, "pose")
        if pose.shape != (3,):
            raise expected("pose", "have shape (3,) ([x, y, psi])", pose.shape)
        rec, memory = self.guidance.evaluate(self.control_point(pose), t, memory)
        return feedback_linearization(rec.velocity, pose[2], self.d), rec, memory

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
    """

    def __init__(self, field: VectorField, d: float, a: float = 0.43, b: float = 0.36, *,
                 local_search: bool = False, window: float | None = None) -> None:
        super().__init__(field, d, local_search=local_search, window=window)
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
