"""How controllers query the field: global closest point, or local search with explicit memory."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from .._validation import as_finite_array, expected
from ..field import FieldRecord

__all__ = ["FieldMemory", "Guidance", "is_blocked", "acceleration_reference", "check_field",
           "state_vector"]


def state_vector(x: Any, name: str, dim: int) -> np.ndarray:
    """A controller's state input checked at its boundary: finite, shape ``(dim,)``.

    Every controller refuses a NaN or an infinity in its state with a ValueError naming the
    argument, before any work: a non-finite state gives no command (never a NaN command).

    Parameters
    ----------
    x : array_like, shape (dim,)
        The state input (a position, velocity, pose or joint vector).
    name : str
        Its argument name, for the message.
    dim : int
        Required length.

    Returns
    -------
    numpy.ndarray, shape (dim,)
        The checked ``float64`` vector.
    """
    a = as_finite_array(x, name)
    if a.shape != (dim,):
        raise expected(name, f"have shape ({dim},)", a.shape)
    return a


def check_field(field: Any) -> Any:
    """Check that ``field`` has the interface controllers use.

    A field is anything with ``dim``, ``evaluate(p, t)``, ``evaluate_local(p, s_previous, t,
    window)`` and ``derivatives_from(p, t, record)``: :class:`vfnav.VectorField`, the navigation
    field with obstacles, or a user's own.

    Parameters
    ----------
    field : Any
        Candidate field.

    Returns
    -------
    Any
        The field.
    """
    missing = [a for a in ("dim", "evaluate", "evaluate_local", "derivatives_from")
               if not hasattr(field, a)]
    if missing:
        raise TypeError(f"Expected `field` to be a vector field (vfnav.VectorField or one with "
                        f"{', '.join(missing)}), got {type(field).__name__}")
    return field


def acceleration_reference(phi: np.ndarray, J: np.ndarray, dphi_dt: np.ndarray, v: np.ndarray,
                           k_v: float) -> np.ndarray:
    """Desired acceleration (4.3): ``a_d = J_Phi v + k_v (Phi - v) + dPhi/dt``.

    It makes ``Phi - v`` decay as ``exp(-k_v t)`` for a double integrator (Lemma 10).

    Parameters
    ----------
    phi : numpy.ndarray, shape (..., n)
        Field at the position, m/s.
    J : numpy.ndarray, shape (..., n, n)
        Field Jacobian, 1/s.
    dphi_dt : numpy.ndarray, shape (..., n)
        Partial time derivative of the field, m/s^2.
    v : numpy.ndarray, shape (..., n)
        Velocity, m/s.
    k_v : float
        Velocity gain, 1/s.

    Returns
    -------
    numpy.ndarray, shape (..., n)
        ``a_d``, m/s^2.
    """
    return np.einsum("...ij,...j->...i", J, v) + k_v * (phi - v) + dphi_dt


def is_blocked(rec: Any) -> bool:
    """Whether the field's record says the robot is blocked (a navigation field's
    ``blocked``; never for a field without obstacles).

    Parameters
    ----------
    rec : FieldRecord or NavigationRecord
        The field at the robot's control point.

    Returns
    -------
    bool
        The record's ``blocked`` flag, False where it has none.
    """
    return bool(np.any(getattr(rec, "blocked", False)))


@dataclass(frozen=True)
class FieldMemory:
    """The guidance memory of a field that keeps an obstacle pass (a navigation field).

    Attributes
    ----------
    s : float or None
        Previous ``s*`` (local search), else None.
    contour : ContourPass or None
        The obstacle pass of the previous step (:class:`vfnav.field.ContourPass`).
    """

    s: float | None
    contour: Any


def _keeps_pass(field: Any) -> bool:
    from ..field import NavigationField

    return isinstance(field, NavigationField)


@dataclass(frozen=True)
class Guidance:
    """A field plus the way its closest point is found.

    With ``local_search`` the closest point is searched near the previous one (Section 5.1),
    so a robot keeps its branch where a curve crosses itself. The previous ``s*`` is the
    memory: it goes in and comes out of every call explicitly; ``None`` starts with a global
    query (3.54). With a navigation field the memory is a :class:`FieldMemory`, which also
    carries the obstacle pass (:class:`vfnav.field.ContourPass`) from step to step.

    Parameters
    ----------
    field : VectorField
        The field.
    local_search : bool
        Use the warm-started local search.
    window : float, optional
        Half window of the local search, in the curve's parameter.
    """

    field: Any
    local_search: bool = False
    window: float | None = None

    def evaluate(self, p: np.ndarray, t: float, memory: Any = None) -> tuple[FieldRecord, Any]:
        """Field record at ``p`` and the memory for the next call.

        Parameters
        ----------
        p : numpy.ndarray, shape (n,)
            Position.
        t : float
            Time, s.
        memory : float, FieldMemory or None
            Previous ``s*`` (local search only); a :class:`FieldMemory` with a navigation
            field.

        Returns
        -------
        record : FieldRecord
            The field.
        memory : float, FieldMemory or None
            ``s*`` to pass next time (local search), else None; a :class:`FieldMemory` with a
            navigation field.
        """
        if _keeps_pass(self.field):
            if memory is not None and not isinstance(memory, FieldMemory):
                memory = FieldMemory(float(memory), None)      # a starting s*
            s, contour = (None, None) if memory is None else (memory.s, memory.contour)
            if self.local_search and s is not None:
                rec = self.field.evaluate_local(p, s, t, window=self.window, contour=contour)
            else:
                rec = self.field.evaluate(p, t, contour=contour)
            return rec, FieldMemory(float(rec.s) if self.local_search else None, rec.contour)
        if self.local_search and memory is not None:
            rec = self.field.evaluate_local(p, memory, t, window=self.window)
        else:
            rec = self.field.evaluate(p, t)
        return rec, (float(rec.s) if self.local_search else None)

    def derivatives(self, p: np.ndarray, t: float, memory: Any = None
                    ) -> tuple[FieldRecord, np.ndarray, np.ndarray, Any]:
        """Record, Jacobian and time derivative of the field, sharing one closest-point query.

        Parameters
        ----------
        p : numpy.ndarray, shape (n,)
            Position.
        t : float
            Time, s.
        memory : float or None
            Previous ``s*`` (local search only).

        Returns
        -------
        record : FieldRecord
            The field.
        J : numpy.ndarray, shape (n, n)
            Jacobian.
        dphi_dt : numpy.ndarray, shape (n,)
            Time derivative.
        memory : float or None
            Memory for the next call.
        """
        rec, memory = self.evaluate(p, t, memory)
        J, dphi = self.field.derivatives_from(p, t, rec)
        return rec, J, dphi, memory
