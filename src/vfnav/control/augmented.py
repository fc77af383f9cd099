"""A single integrator that follows the augmented field ``Phi_v`` (3.53), ``s_v`` in its memory.

The virtual parameter ``s_v`` of Section 3.3.3 is a state of the closed loop. Here it lives in
the controller's explicit memory (:class:`AugmentedMemory`), and each call integrates the law
(3.56) over the time elapsed since the previous call before computing the new command.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numpy as np

from .._validation import as_bool, as_finite_scalar, as_points, as_positive, expected
from ..field.augmented import AugmentedField, AugmentedRecord

__all__ = ["AugmentedSingleIntegrator", "AugmentedMemory", "MAX_STEP"]

#: Longest RK4 substep of (3.56), s. ``s_v`` relaxes at the rate ``k_s Omega_v`` and its
#: feed-forward varies as the robot turns (at about ``v_r kappa``); 10 ms resolves both for
#: rates up to ~100/s (RK4 is stable up to ``h * rate = 2.8``). At 100 Hz it is one substep,
#: whose result differs from 4 substeps by ~1e-10 rad on the trefoil run.
MAX_STEP = 0.01

_VELOCITY_SOURCES = ("command", "measured", "field")


@dataclass(frozen=True)
class AugmentedMemory:
    """What :class:`AugmentedSingleIntegrator` carries from one call to the next.

    Attributes
    ----------
    t : float
        Time of the call that produced it, s.
    s_v : float
        The virtual parameter at ``t`` (not wrapped: it counts laps).
    position : numpy.ndarray, shape (n,)
        Robot position at ``t``, units.
    command : numpy.ndarray, shape (n,)
        Velocity command issued at ``t`` (``Phi_v``), units/s.
    """

    t: float
    s_v: float
    position: np.ndarray
    command: np.ndarray


class AugmentedSingleIntegrator:
    """``u = Phi_v(s_v, x)`` (3.53) with ``s_v`` propagated by (3.56).

    Every call at time ``t`` first advances ``s_v`` from the previous call's time to ``t`` with
    :meth:`vfnav.field.AugmentedField.propagate` (RK4 substeps along the straight segment from
    the previous position to the current one, exact for a single integrator whose command is
    held between calls), then returns ``Phi_v`` at the current ``(s_v, x)``. The memory is an
    :class:`AugmentedMemory`; at the first call it may be

    - ``None``: ``s_v(0) = s*``, the global closest parameter (3.54);
    - a number: ``s_v(0)`` itself (any value, e.g. away from every local optimum).

    Parameters
    ----------
    field : AugmentedField
        The augmented field.
    velocity : {"command", "measured", "field"}
        The ``x_dot`` of (3.56) over each interval. ``"command"``: the command held since the
        previous call, which for a single integrator is its velocity (``x_dot = Phi_v`` at the
        sampling instants, the thesis' choice when no measurement is available; ``s_v`` keeps
        moving if the robot is stopped by a failure). ``"measured"``: the velocity measured from
        the positions, ``(x_k - x_{k-1}) / (t_k - t_{k-1})``, so ``s_v`` stops when the robot
        stops. ``"field"``: ``Phi_v`` re-evaluated at every RK4 stage (the continuous-time
        reading of ``x_dot = Phi_v``).
    max_step : float
        Longest RK4 substep over an interval between calls, s (:data:`MAX_STEP`); an interval
        of length ``dt`` takes ``ceil(dt / max_step)`` equal substeps.
    global_signals : bool
        Also log the global closest point (``D`` and ``s_star``, one global query per call),
        for the comparison of Figures 5.20 and 5.22.

    Examples
    --------
    >>> from vfnav import curves, gains, sim
    >>> from vfnav.field import AugmentedField
    >>> from vfnav.control import AugmentedSingleIntegrator
    >>> f = AugmentedField(curves.named("trefoil"), speed=1.0, gain=gains.atan(0.5), k_s=1.0)
    >>> ctrl = AugmentedSingleIntegrator(f, global_signals=False)
    >>> res = sim.simulate(sim.SingleIntegrator(2), ctrl.policy(), [-3.0, -1.0], 1.0, dt=0.01)
    >>> res.signals["D_v"].shape
    (101,)
    """

    def __init__(self, field: AugmentedField, *, velocity: str = "command",
                 max_step: float = MAX_STEP, global_signals: bool = True) -> None:
        if not isinstance(field, AugmentedField):
            raise TypeError("Expected `field` to be a vfnav.field.AugmentedField, got "
                            f"{type(field).__name__}")
        if velocity not in _VELOCITY_SOURCES:
            raise TypeError(f"Unknown velocity {velocity!r}; expected one of "
                            f"{', '.join(_VELOCITY_SOURCES)}")
        self.field = field
        self.velocity = velocity
        self.max_step = as_positive(max_step, "max_step")
        self.global_signals = as_bool(global_signals, "global_signals")

    def advance(self, t: float, position: Any, memory: Any = None) -> float:
        """``s_v`` at time ``t``: from (3.54), a given start value, or (3.56) since the memory.

        Parameters
        ----------
        t : float
            Time, s.
        position : array_like, shape (n,)
            Robot position at ``t``, units.
        memory : AugmentedMemory, float or None
            The previous call's memory, ``s_v(0)``, or None for (3.54).

        Returns
        -------
        float
            ``s_v(t)``.
        """
        t = as_finite_scalar(t, "t")
        p = as_points(position, self.field.dim, "position").reshape(self.field.dim)
        if memory is None:
            return float(self.field.initial_parameter(p))
        if not isinstance(memory, AugmentedMemory):
            return as_finite_scalar(memory, "memory")
        dt = t - memory.t
        if dt < 0:
            raise expected("t", f"be >= the memory's time {memory.t:g}", t)
        x_dot: Any = {"command": memory.command, "measured": None,
                      "field": "field"}[self.velocity]
        substeps = max(1, int(np.ceil(dt / self.max_step * (1.0 - 1e-9))))
        return float(self.field.propagate(memory.s_v, memory.position, p, dt, x_dot, substeps))

    def __call__(self, t: float, position: Any, memory: Any = None
                 ) -> tuple[np.ndarray, AugmentedRecord, AugmentedMemory]:
        """Velocity command.

        Parameters
        ----------
        t : float
            Time, s.
        position : array_like, shape (n,)
            Robot position, units.
        memory : AugmentedMemory, float or None
            See the class docstring.

        Returns
        -------
        u : numpy.ndarray, shape (n,)
            ``Phi_v(s_v(t), x)``, units/s.
        record : AugmentedRecord
            The augmented field at ``(s_v(t), x)``; its ``s_v_dot`` uses ``x_dot = Phi_v``.
        memory : AugmentedMemory
            Memory for the next call.
        """
        s_v = self.advance(t, position, memory)
        p = np.asarray(position, dtype=np.float64).reshape(self.field.dim)
        rec = self.field.evaluate(p, s_v)
        u = np.array(rec.velocity, dtype=np.float64)
        return u, rec, AugmentedMemory(t=float(t), s_v=s_v, position=p.copy(), command=u)

    def policy(self) -> Callable[[float, np.ndarray, Any], Any]:
        """Policy for :func:`vfnav.sim.simulate` with :class:`vfnav.sim.SingleIntegrator`.

        Pass ``memory0=None`` for ``s_v(0) = s*`` (3.54) or ``memory0=<number>`` for a chosen
        ``s_v(0)``. Logged signals: ``D_v``, ``s_v``, ``s_v_dot``, ``Omega_v``,
        ``omega_clamped``, ``orthogonality`` (``D_v^T T``), ``Phi``, ``x_v`` and, with
        ``global_signals``, ``D`` and ``s_star`` (the global closest point, for comparison).

        Returns
        -------
        callable
            ``policy(t, x, memory) -> Step``.
        """
        from ..sim import Step

        def policy(t: float, x: np.ndarray, memory: Any) -> Step:
            u, rec, memory = self(t, x, memory)
            sig: dict[str, Any] = {
                "D_v": float(rec.distance), "s_v": float(rec.s_v),
                "s_v_dot": float(rec.s_v_dot), "Omega_v": float(rec.omega),
                "omega_clamped": float(rec.omega_clamped),
                "orthogonality": float(rec.orthogonality), "Phi": u, "x_v": rec.point,
            }
            if self.global_signals:
                cp = self.field.curve.closest(x)
                sig["D"] = float(cp.distance)
                sig["s_star"] = float(cp.s)
            return Step(u=u, memory=memory, signals=sig)

        return policy
