"""Figures and animations (matplotlib is imported here only, and only when drawing).

Plot functions take ``ax=None`` (a new figure when None), return the artists they drew and
never call ``show()``. The figure kinds of a scenario (``outputs.figures``) are listed in
:data:`FIGURE_KINDS`; :func:`scenario_figure` draws one from a run outcome and
:func:`save_scenario_figures` writes them all as PNG.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

__all__ = ["FIGURE_KINDS", "scenario_figure", "save_scenario_figures", "save_animation",
           "field_figure"]

#: Figure kinds a scenario may ask for, and what each shows (thesis figures in brackets).
FIGURE_KINDS: dict[str, str] = {
    "path": "curve, obstacles, gates and the trajectories (2D or 3D)",
    "snapshots": "the trajectory at several instants, the curve as it was then [5.1, 5.8, 5.19]",
    "quad_errors": "D, ||Phi - v|| and beta; thrust tau and body rates omega [5.2]",
    "distance": "D over time with its ultimate bound [5.6, 5.13, 5.24, 5.30]",
    "distance_comparison": "D over time of every run on the same axes (follower solid, "
                           "baseline dashed), linear and log",
    "obstacle_distance": "D and D_o with D_in0 and lambda [5.4]",
    "velocity": "field Phi (red) against executed velocity v (blue), per component "
                "[5.7, 5.10, 5.15]",
    "feedforward": "D with its bound; ||Phi_T|| under v_m [5.9]",
    "attitude": "roll, pitch, yaw: reference from R_r (red) and executed (blue) [5.16]",
    "controls": "omega and tau: commanded (red) and applied (blue) [5.17]",
    "augmented": "D (global) and D_v (the field's own distance) over time [5.20, 5.22]",
    "comparison": "path follower against trajectory tracker, per case [2.2]",
    "tool_path": "path of the arm's tool and its target circle [5.29]",
    "field_grid": "field arrows, singular set (green) and trajectories per curve; distances "
                  "[3.2, 5.18]",
}


def scenario_figure(kind: str, outcome: Any) -> Any:
    """Draw one figure kind of a run outcome.

    Parameters
    ----------
    kind : str
        A key of :data:`FIGURE_KINDS`.
    outcome : vfnav.scenarios.Outcome
        The outcome of a run.

    Returns
    -------
    matplotlib.figure.Figure
        The figure (not shown, not saved).
    """
    from . import figures

    if kind not in FIGURE_KINDS:
        raise TypeError(f"Unknown figure kind {kind!r}; expected one of {list(FIGURE_KINDS)}")
    return figures.BUILDERS[kind](outcome)


def save_scenario_figures(outcome: Any, folder: str | Path, dpi: int = 100) -> list[Path]:
    """Write every figure of ``outcome.scenario.outputs.figures`` as ``<kind>.png``.

    Parameters
    ----------
    outcome : vfnav.scenarios.Outcome
        The outcome of a run.
    folder : str or Path
        Destination folder.
    dpi : int
        Resolution.

    Returns
    -------
    list of Path
        The files written, in order.
    """
    from . import figures

    return figures.save_all(outcome, Path(folder), dpi)


def save_animation(outcome: Any, path: str | Path, frames: int = 100, dpi: int = 60) -> Path:
    """Write an animated GIF of the robot(s) and the curve.

    Parameters
    ----------
    outcome : vfnav.scenarios.Outcome
        The outcome of a run.
    path : str or Path
        The ``.gif`` file.
    frames : int
        Number of frames.
    dpi : int
        Resolution (small keeps the file small).

    Returns
    -------
    Path
        The file.
    """
    from . import animation

    return animation.save_gif(outcome, Path(path), frames, dpi)


def field_figure(data: dict[str, Any], ax: Any = None) -> Any:
    """The field of a curve: arrows and singular set (2D) or sampled arrows (3D).

    Parameters
    ----------
    data : dict
        From :func:`vfnav.scenarios.field_data`.
    ax : matplotlib.axes.Axes, optional
        Axes to draw in (3D axes for a 3D curve); a new figure when None.

    Returns
    -------
    list
        The artists drawn.
    """
    from . import figures

    return figures.field_plot(data, ax)
