"""Controllers for integrator robots: velocity commands (single) and acceleration (double)."""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import numpy as np

from .._validation import as_finite_scalar, as_positive, expected
from ..field import VectorField
from ._guidance import (
    Guidance,
    acceleration_reference,
    check_field,
    is_blocked,
    state_vector,
)

__all__ = ["SingleIntegrator", "DoubleIntegrator", "field_signals", "field_policy"]


def field_signals(rec: Any, v: np.ndarray | None = None) -> dict[str, Any]:
    """The field quantities every policy logs.

    Parameters
    ----------
    rec : FieldRecord
        The field at the robot's control point.
    v : numpy.ndarray, optional
        The control point's velocity, for ``speed_error = ||Phi - v||``.

    Returns
    -------
    dict
        ``D``, ``s``, ``eta``, ``Phi``, ``unique``, ``Phi_T_norm``, maybe ``speed_error``, and
        for a navigation field ``blocked`` (1 where it is blocked, see :func:`is_blocked`).
    """
    out = {"D": rec.distance, "s": rec.s, "eta": rec.eta, "Phi": rec.velocity,
           "unique": float(rec.unique), "Phi_T_norm": float(np.linalg.norm(rec.feedforward))}
    if hasattr(rec, "blocked"):
        out["blocked"] = float(is_blocked(rec))
    if v is not None:
        out["speed_error"] = float(np.linalg.norm(rec.velocity - v))
    return out


def _finished_check(controller: Any, settle: float | None
                    ) -> Callable[[Any, float], bool] | None:
    """``finished(record, t)`` of the controller's field with tolerance ``settle``, or None."""
    if settle is None:
        return None
    settle = as_positive(settle, "settle")
    field = controller.guidance.field
    if not isinstance(field, VectorField):
        raise expected("settle", "be used with a vfnav VectorField (it has the curve's end)",
                       type(field).__name__)

    def finished(rec: Any, t: float) -> bool:
        return bool(field.finished(rec, settle, t))

    return finished


def field_policy(controller: Callable[..., Any], log_command: bool = False,
                 settle: float | None = None) -> Callable[[float, np.ndarray, Any], Any]:
    """A :func:`vfnav.sim.simulate` policy from a controller ``(t, x, memory) -> (u, rec,
    memory)`` whose state is its control input's point: it applies ``u`` and logs
    :func:`field_signals` (and ``u`` as ``command`` with ``log_command``).

    Parameters
    ----------
    controller : callable
        ``controller(t, x, memory) -> (u, record, memory)``; with ``settle``, one with a
        ``guidance.field`` that is a :class:`vfnav.VectorField`
        (:class:`SingleIntegrator`).
    log_command : bool
        Also log ``u`` as the signal ``command``.
    settle : float, optional
        End of an open curve: where :meth:`vfnav.VectorField.finished` holds with this
        tolerance (units of the curve), the step has ``stop=True`` (the simulation ends with
        :attr:`vfnav.sim.StopReason.STOPPED_BY_POLICY`) and the signal ``finished`` is 1 (0
        before), so a result tells a finished traversal from another policy stop.

    Returns
    -------
    callable
        ``policy(t, x, memory) -> Step``.
    """
    from ..sim import Step

    finished = _finished_check(controller, settle)

    def policy(t: float, x: np.ndarray, memory: Any) -> Step:
        u, rec, memory = controller(t, x, memory)
        sig = field_signals(rec)
        if log_command:
            sig["command"] = u
        stop = False
        if finished is not None:
            stop = finished(rec, t)
            sig["finished"] = float(stop)
        return Step(u=u, memory=memory, signals=sig, stop=stop, blocked=is_blocked(rec))

    return policy


class SingleIntegrator:
    """``u = Phi(x, t)``: a robot that takes velocity commands (3.30).

    Parameters
    ----------
    field : VectorField
        Field to follow.
    local_search : bool
        Search the closest point near the previous one (Section 5.1); memory is ``s*``.
    window : float, optional
        Half window of the local search, in the curve's parameter.
    """

    def __init__(self, field: VectorField, *, local_search: bool = False,
                 window: float | None = None) -> None:
        check_field(field)
        self.guidance = Guidance(field, local_search, window)

    def __call__(self, t: float, position: Any, memory: Any = None) -> tuple[np.ndarray, Any, Any]:
        """Velocity command.

        Parameters
        ----------
        t : float
            Time, s.
        position : array_like, shape (n,)
            Position.
        memory : Any
            Previous ``s*`` with local search.

        Returns
        -------
        u : numpy.ndarray, shape (n,)
            Velocity command.
        record : FieldRecord
            The field.
        memory : Any
            Memory for the next call.
        """
        t = as_finite_scalar(t, "t")
        p = state_vector(position, "position", self.guidance.field.dim)
        rec, memory = self.guidance.evaluate(p, t, memory)
        return rec.velocity, rec, memory

    def policy(self, settle: float | None = None) -> Callable[[float, np.ndarray, Any], Any]:
        """Policy for :func:`vfnav.sim.simulate` with :class:`vfnav.sim.SingleIntegrator`.

        Parameters
        ----------
        settle : float, optional
            Stop at the end of an open curve, within this distance (units of the curve);
            see :func:`field_policy`.

        Returns
        -------
        callable
            ``policy(t, x, memory) -> Step``.
        """
        return field_policy(self, settle=settle)


class DoubleIntegrator:
    """Acceleration commands (4.3): ``a_d = J_Phi v + k_v (Phi - v) + dPhi/dt``.

    Parameters
    ----------
    field : VectorField
        Field to follow.
    k_v : float
        Velocity gain, 1/s.
    local_search : bool
        Search the closest point near the previous one; memory is ``s*``.
    window : float, optional
        Half window of the local search.
    """

    def __init__(self, field: VectorField, k_v: float, *, local_search: bool = False,
                 window: float | None = None) -> None:
        check_field(field)
        self.guidance = Guidance(field, local_search, window)
        self.k_v = as_positive(k_v, "k_v")

    def __call__(self, t: float, position: Any, velocity: Any, memory: Any = None
                 ) -> tuple[np.ndarray, Any, Any]:
        """Acceleration command.

        Parameters
        ----------
        t : float
            Time, s.
        position : array_like, shape (n,)
            Position.
        velocity : array_like, shape (n,)
            Velocity.
        memory : Any
            Previous ``s*`` with local search.

        Returns
        -------
        a_d : numpy.ndarray, shape (n,)
            Acceleration command.
        record : FieldRecord
            The field.
        memory : Any
            Memory for the next call.
        """
        t = as_finite_scalar(t, "t")
        p = state_vector(position, "position", self.guidance.field.dim)
        v = state_vector(velocity, "velocity", self.guidance.field.dim)
        rec, J, dphi, memory = self.guidance.derivatives(p, t, memory)
        return acceleration_reference(rec.velocity, J, dphi, v, self.k_v), rec, memory

    def policy(self, settle: float | None = None) -> Callable[[float, np.ndarray, Any], Any]:
        """Policy for :func:`vfnav.sim.simulate` with :class:`vfnav.sim.DoubleIntegrator`.

        Parameters
        ----------
        settle : float, optional
            Stop at the end of an open curve: where :meth:`vfnav.VectorField.finished` holds
            with this tolerance and the speed is at most ``settle`` per second, the step has
            ``stop=True`` and the signal ``finished`` is 1 (see :func:`field_policy`).

        Returns
        -------
        callable
            ``policy(t, x, memory) -> Step``.
        """
        from ..sim import Step

        finished = _finished_check(self, settle)

        def policy(t: float, x: np.ndarray, memory: Any) -> Step:
            n = len(x) // 2
            a, rec, memory = self(t, x[:n], x[n:], memory)
            sig = field_signals(rec, x[n:])
            stop = False
            if finished is not None:
                stop = finished(rec, t) and float(np.linalg.norm(x[n:])) <= settle
                sig["finished"] = float(stop)
            return Step(u=a, memory=memory, signals=sig, stop=stop, blocked=is_blocked(rec))

        return policy
