"""Plot primitives (matplotlib is imported here only, and only when drawing).

Each function takes ``ax=None`` (a new pyplot figure when None), returns the artists it drew
and never calls ``show()``. The figures of the scenarios are in :mod:`vfnav.scenarios.figures`.
"""

from .primitives import (
    equal_3d,
    plot_curve,
    plot_gates,
    plot_obstacles,
    plot_quiver,
    plot_series,
    plot_singular_set,
    plot_trajectory,
    plot_tube,
    xyz_labels,
)

__all__ = ["plot_curve", "plot_trajectory", "plot_obstacles", "plot_singular_set",
           "plot_quiver", "plot_tube", "plot_gates", "plot_series", "equal_3d", "xyz_labels"]
