"""The records of a scenario run: a simulated trace, the figure geometry, the outcome.

They are frozen and built with keywords; their arrays are the run's results, read by the
metrics, the figures, the report and the run folder.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np

from . import schema as S
from .loader import RunConfig

__all__ = ["Trace", "Geometry", "Outcome"]


@dataclass(frozen=True, kw_only=True)
class Trace:
    """One simulated trajectory and what the metrics and figures need of it.

    Attributes
    ----------
    run, label, role : str
        Its run, a label (``run`` or ``run#k`` for several starts) and the run's role.
    start : int
        Index of its start position.
    t : numpy.ndarray, shape (K,)
        Times, s.
    x : numpy.ndarray, shape (K, state_dim)
        States.
    position : numpy.ndarray, shape (K, n)
        Guided point (the control point of ground robots, joint angles for the arm).
    u, u_command : numpy.ndarray, shape (K, m)
        Applied and commanded inputs.
    signals : dict
        The policy's signals.
    D : numpy.ndarray, shape (K,)
        Distance to the curve (global closest point), recomputed from the positions.
    reason, message : str
        Stop reason and its detail.
    D_o : numpy.ndarray or None
        Distance to the obstacles present at each time.
    extras : dict
        Anything else (tool positions, reference positions, ...).
    """

    run: str
    label: str
    role: str
    start: int
    t: np.ndarray
    x: np.ndarray
    position: np.ndarray
    u: np.ndarray
    u_command: np.ndarray
    signals: dict[str, np.ndarray]
    D: np.ndarray
    reason: str
    message: str
    D_o: np.ndarray | None = None
    extras: dict[str, Any] = field(default_factory=dict)


@dataclass(frozen=True, kw_only=True)
class Geometry:
    """What the figures draw besides the traces (plain arrays, no library objects).

    Attributes
    ----------
    dim : int
        Dimension of the curve's space.
    curves : dict
        Per run label: ``(M, n)`` samples of its curve (at t = 0).
    curve_at : dict
        Per run label: ``{time: (M, n)}`` samples of a time-varying curve at chosen times.
    time_varying : bool
        Whether the curve moves.
    obstacles : dict
        Per run label: list of plain obstacle descriptions.
    gates : list of dict
        Racing gates.
    singular : dict
        Per run label: ``(k, 2)`` samples of the singular set, or absent.
    quiver : dict
        Per run label: ``(X, Y, U, V)`` of a 2D arrow grid.
    tube : float or None
        Radius of the tube to draw (the bound).
    speed : float
        Field speed ``v_r`` of the first follower run.
    snapshots : list of float
        Times of the snapshot panels, s.
    circle : tuple or None
        Tool circle ``(center, radius, normal)`` of the arm.
    avoidance : dict or None
        ``lam``, ``D_in``, ``D_in0``.
    v_m : float or None
        Largest normal speed of the curve.
    regions : dict
        Per run label with obstacles to contour in 2D: ``(X, Y, mode)``, the case of (3.72)
        (:class:`vfnav.field.NavigationMode`: 0 ``Phi``, 1 the blend, 2 ``Psi``) on a grid.
    """

    dim: int
    curves: dict[str, np.ndarray]
    curve_at: dict[str, dict[float, np.ndarray]]
    time_varying: bool
    obstacles: dict[str, list[dict[str, Any]]]
    gates: list[dict[str, Any]]
    singular: dict[str, np.ndarray]
    quiver: dict[str, tuple[np.ndarray, ...]]
    tube: float | None
    circle: tuple[np.ndarray, float, np.ndarray] | None
    avoidance: dict[str, float] | None
    v_m: float | None
    speed: float
    snapshots: list[float] = field(default_factory=list)
    regions: dict[str, tuple[np.ndarray, ...]] = field(default_factory=dict)


@dataclass(frozen=True, kw_only=True)
class Outcome:
    """Everything a run produced.

    Attributes
    ----------
    scenario : Scenario
        The scenario as run.
    runs : list of RunConfig
        Its runs.
    traces : list of Trace
        One per simulated start.
    metrics : dict
        The content of ``metrics.json``.
    geometry : Geometry
        Curves, obstacles and the rest for the figures.
    """

    scenario: S.Scenario
    runs: list[RunConfig]
    traces: list[Trace]
    metrics: dict[str, Any]
    geometry: Geometry

    @property
    def passed(self) -> bool:
        """Whether every applicable check passed and no run diverged."""
        return self.metrics["status"] == "ok"
