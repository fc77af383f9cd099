"""A trajectory-tracking baseline, for the comparison of Section 2.1.1 (Figure 2.2)."""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import numpy as np

from .._validation import as_finite_scalar, as_positive, expected
from ..curves import Curve
from ..sim.models import control_point, skid_steer_wheel_speeds
from ._guidance import state_vector
from .ground import feedback_linearization

__all__ = ["TrajectoryTracker"]



class TrajectoryTracker:
    """``u = r'(t) + k (r(t) - x)``, saturated: a time-parametrized reference on the curve.

    The reference moves along the curve at constant speed (arc length ``speed * t``), so it
    keeps going whatever the robot does: after a stop the robot must rush to catch up, and
    with saturation it cuts corners. This is the behaviour the path-following field avoids.

    Parameters
    ----------
    curve : Curve
        Static curve; the reference starts at ``s0`` (or ``start`` arc length).
    speed : float
        Reference speed along the curve, units/s.
    k : float
        Position gain, 1/s.
    saturation : float, optional
        Largest command norm, units/s.
    start : float
        Arc length of the reference at ``t = 0``.
    """

    def __init__(self, curve: Curve, speed: float, k: float, saturation: float | None = None,
                 start: float = 0.0) -> None:
        if not isinstance(curve, Curve):
            raise TypeError(f"Expected `curve` to be a vfnav Curve, got {type(curve).__name__}")
        if curve.time_varying:
            raise expected("curve", "be static (the reference's arc-length table is built at "
                           "t = 0)", "a time-varying curve")
        self.curve = curve
        self.speed = as_positive(speed, "speed")
        self.k = as_positive(k, "k")
        self.saturation = None if saturation is None else as_positive(saturation, "saturation")
        self.start = as_finite_scalar(start, "start")
        self._length = curve.length()

    def reference(self, t: float) -> tuple[np.ndarray, np.ndarray]:
        """Reference position and velocity at time ``t``.

        Parameters
        ----------
        t : float
            Time, s.

        Returns
        -------
        r : numpy.ndarray, shape (n,)
            Reference position.
        r_dot : numpy.ndarray, shape (n,)
            Reference velocity (norm ``speed``).
        """
        ell = self.start + self.speed * t
        ell = ell % self._length if self.curve.closed else min(ell, self._length)
        s = float(self.curve.parameter_at_length(ell))
        r = self.curve.point(np.array([s]))[0]
        T = self.curve.tangent(np.array([s]))[0]
        moving = self.curve.closed or ell < self._length
        return r, (self.speed * T if moving else np.zeros_like(T))

    def velocity(self, t: float, p: Any) -> np.ndarray:
        """Velocity command for a robot at ``p``.

        Parameters
        ----------
        t : float
            Time, s.
        p : array_like, shape (n,)
            Robot position.

        Returns
        -------
        numpy.ndarray, shape (n,)
            Command, saturated to ``saturation``.
        """
        t = as_finite_scalar(t, "t")
        p = state_vector(p, "p", self.curve.dim)
        r, r_dot = self.reference(t)
        u = r_dot + self.k * (r - p)
        if self.saturation is not None:
            n = np.linalg.norm(u)
            if n > self.saturation:
                u = u * (self.saturation / n)
        return u

    def _signals(self, t: float, p: np.ndarray) -> dict[str, Any]:
        cp = self.curve.closest(p)
        r, _ = self.reference(t)
        return {"D": cp.distance, "s": cp.s, "tracking_error": float(np.linalg.norm(r - p)),
                "reference": r}

    def policy(self) -> Callable[[float, np.ndarray, Any], Any]:
        """Policy for :func:`vfnav.sim.simulate` with a single integrator.

        Returns
        -------
        callable
            ``policy(t, x, memory) -> Step``; logs ``D`` (distance to the curve), the
            tracking error and the reference.
        """
        from ..sim import Step

        def policy(t: float, x: np.ndarray, memory: Any) -> Step:
            return Step(u=self.velocity(t, x), signals=self._signals(t, x))

        return policy

    def ground_policy(self, d: float, a: float | None = None, b: float | None = None
                      ) -> Callable[[float, np.ndarray, Any], Any]:
        """Policy for a unicycle (``a``, ``b`` None) or skid-steer robot, through (2.1)/(5.9).

        Parameters
        ----------
        d : float
            Control-point distance, m.
        a : float, optional
            Skid-steer wheel base, m.
        b : float, optional
            Skid-steer track, m.

        Returns
        -------
        callable
            ``policy(t, x, memory) -> Step``.
        """
        from ..sim import Step

        d = as_positive(d, "d")
        skid = a is not None and b is not None

        def policy(t: float, x: np.ndarray, memory: Any) -> Step:
            p = control_point(x, d)
            v, w = feedback_linearization(self.velocity(t, p), x[2], d)
            body = np.array([v, w])
            u = skid_steer_wheel_speeds(body, a, b) if skid else body
            return Step(u=u, signals=self._signals(t, p))

        return policy
