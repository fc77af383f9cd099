"""Manipulators in joint space: joint velocities from the torus field (Section 5.3.3)."""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import numpy as np

from .._validation import as_finite_array, as_finite_scalar, expected
from ..field import VectorField
from ._guidance import Guidance, check_field, state_vector
from .integrators import field_policy

__all__ = ["JointVelocity"]


class JointVelocity:
    """Joint-velocity commands ``q_dot = Phi(q)`` for a field in joint space, with limits.

    When the field asks for more than a joint's limit, the whole vector is scaled down by the
    same factor, so the direction (and the convergence of Proposition 2) is kept and only the
    speed drops.

    Parameters
    ----------
    field : VectorField
        Field over the joint space (usually on a :class:`vfnav.curves.Torus`).
    q_dot_max : float or array_like, shape (n,)
        Joint-velocity limits, rad/s.
    local_search : bool
        Warm-started local closest-point search.
    window : float, optional
        Half window of the local search.
    """

    def __init__(self, field: VectorField, q_dot_max: Any, *, local_search: bool = False,
                 window: float | None = None) -> None:
        check_field(field)
        self.guidance = Guidance(field, local_search, window)
        lim = as_finite_array(q_dot_max, "q_dot_max")
        if lim.ndim == 0:
            lim = np.full(field.dim, float(lim))
        if lim.shape != (field.dim,):
            raise expected("q_dot_max", f"be a scalar or have shape ({field.dim},)", lim.shape)
        if np.any(lim <= 0):
            raise expected("q_dot_max", "be > 0 for every joint", lim)
        self.q_dot_max = lim

    def __call__(self, t: float, q: Any, memory: Any = None) -> tuple[np.ndarray, Any, Any]:
        """Joint-velocity command.

        Parameters
        ----------
        t : float
            Time, s.
        q : array_like, shape (n,)
            Joint angles, rad.
        memory : Any
            Previous ``s*`` with local search.

        Returns
        -------
        q_dot : numpy.ndarray, shape (n,)
            Joint velocities, rad/s, within the limits.
        record : FieldRecord
            The field.
        memory : Any
            Memory for the next call.
        """
        t = as_finite_scalar(t, "t")
        q = state_vector(q, "q", self.guidance.field.dim)
        rec, memory = self.guidance.evaluate(q, t, memory)
        u = rec.velocity
        scale = float(np.max(np.abs(u) / self.q_dot_max))
        if scale > 1.0:
            # the clip only removes the rounding of the division (|u_i| could exceed its limit
            # by an ulp, and the robot's own clipping would then bend the direction)
            u = np.clip(u / scale, -self.q_dot_max, self.q_dot_max)
        return u, rec, memory

    def policy(self) -> Callable[[float, np.ndarray, Any], Any]:
        """Policy for :func:`vfnav.sim.simulate` with :class:`vfnav.sim.JointArm`.

        Returns
        -------
        callable
            ``policy(t, x, memory) -> Step``.
        """
        return field_policy(self)
