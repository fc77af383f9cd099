"""Plot primitives: curves, trajectories, obstacles, tubes, gates, fields and time series.

Each function draws into the axes it is given (``ax=None`` makes a new pyplot figure), returns
the artists it drew and never calls ``show()``. Colours follow the thesis: curve black,
trajectory red, tube blue, singular set green.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np
from matplotlib.patches import Circle, Polygon, Rectangle

__all__ = ["plot_curve", "plot_trajectory", "plot_obstacles", "plot_singular_set",
           "plot_quiver", "plot_tube", "plot_gates", "plot_series", "equal_3d", "xyz_labels"]

CURVE_COLOR = "black"
TRAJ_COLOR = "tab:red"
BASE_COLOR = "tab:blue"
TUBE_COLOR = "tab:blue"
SING_COLOR = "tab:green"
OBST_COLOR = "tab:orange"


# ------------------------------------------------------------------------- basics
def _ax(ax: Any, three_d: bool = False) -> Any:
    if ax is not None:
        return ax
    import matplotlib.pyplot as plt

    fig = plt.figure(figsize=(6, 5))
    return fig.add_subplot(projection="3d" if three_d else None)


def _is3d(ax: Any) -> bool:
    return getattr(ax, "name", "") == "3d"


def plot_curve(points: np.ndarray, ax: Any = None, **kw: Any) -> list[Any]:
    """Draw a curve (black).

    Parameters
    ----------
    points : numpy.ndarray, shape (M, 2) or (M, 3)
        Samples of the curve.
    ax : Axes, optional
        Axes (3D axes for 3D points).
    **kw
        Passed to ``plot``.

    Returns
    -------
    list
        The line.
    """
    ax = _ax(ax, points.shape[1] == 3)
    style = {"color": CURVE_COLOR, "lw": 1.2, "label": "curve"} | kw
    if _is3d(ax):
        return ax.plot(points[:, 0], points[:, 1], points[:, 2], **style)
    return ax.plot(points[:, 0], points[:, 1], **style)


def plot_trajectory(points: np.ndarray, ax: Any = None, *, markers: bool = True,
                    **kw: Any) -> list[Any]:
    """Draw a trajectory (red) with its start (circle) and end (cross).

    Parameters
    ----------
    points : numpy.ndarray, shape (K, 2) or (K, 3)
        Positions.
    ax : Axes, optional
        Axes.
    markers : bool
        Mark start and end.
    **kw
        Passed to ``plot``.

    Returns
    -------
    list
        The artists.
    """
    points = points[np.all(np.isfinite(points), axis=-1)]
    ax = _ax(ax, points.shape[1] == 3)
    style = {"color": TRAJ_COLOR, "lw": 1.0} | kw
    color = style["color"]
    cols = [points[:, i] for i in range(min(points.shape[1], 3 if _is3d(ax) else 2))]
    out = list(ax.plot(*cols, **style))
    if markers and len(points):
        # the legend names the markers once per axes (in grey: every trajectory has them)
        named = {line.get_label() for line in ax.get_lines()}
        out += ax.plot(*[[c[0]] for c in cols], "o", color=color, ms=4)
        out += ax.plot(*[[c[-1]] for c in cols], "x", color=color, ms=5)
        for mark, label in (("o", "start"), ("x", "end")):
            if label not in named:
                out += ax.plot(*[[np.nan] for _ in cols], mark, color="0.35", ms=5,
                               label=label)
    return out


def plot_obstacles(obstacles: Sequence[dict[str, Any]], ax: Any = None, *,
                   t: float | None = None) -> list[Any]:
    """Draw obstacles: spheres (discs in 2D), boxes, polygons.

    Parameters
    ----------
    obstacles : sequence of dict
        Plain descriptions (``kind``, ``center``, ``radius``, ``half_extents``, ``vertices``,
        ``appear_at``; ``path``, shape (k, n), for a moving obstacle: drawn dotted).
    ax : Axes, optional
        Axes.
    t : float, optional
        Draw only the obstacles present at this time.

    Returns
    -------
    list
        The artists.
    """
    ax = _ax(ax, bool(obstacles) and len(obstacles[0].get("center", [0, 0])) == 3)
    out: list[Any] = []
    for i, ob in enumerate(obstacles):
        if t is not None and ob.get("appear_at", 0.0) > t:
            continue
        label = "obstacle" if i == 0 else None
        if ob.get("path") is not None:
            path = np.asarray(ob["path"])
            out += ax.plot(*[path[:, k] for k in range(3 if _is3d(ax) else 2)], ":",
                           color=OBST_COLOR, lw=1.2,
                           label="obstacle's path" if i == 0 else None)
        if _is3d(ax):
            c = np.asarray(ob.get("center", np.mean(ob.get("vertices", [[0, 0, 0]]), axis=0)))
            if ob["kind"] == "sphere":
                u, v = np.mgrid[0:2 * np.pi:18j, 0:np.pi:10j]
                r = ob["radius"]
                out.append(ax.plot_surface(c[0] + r * np.cos(u) * np.sin(v),
                                           c[1] + r * np.sin(u) * np.sin(v),
                                           c[2] + r * np.cos(v), color=OBST_COLOR, alpha=0.55,
                                           linewidth=0))
            elif ob["kind"] == "box":
                h = np.asarray(ob["half_extents"])
                for sx in (-1, 1):
                    for sy in (-1, 1):
                        out += ax.plot(*[[c[k] + s * h[k] for s in (-1, 1)] if k == 2 else
                                         [c[k] + (sx if k == 0 else sy) * h[k]] * 2
                                         for k in range(3)], color=OBST_COLOR)
            continue
        if ob["kind"] == "sphere":
            out.append(ax.add_patch(Circle(ob["center"][:2], ob["radius"], color=OBST_COLOR,
                                           alpha=0.8, label=label)))
        elif ob["kind"] == "box":
            c, h = np.asarray(ob["center"]), np.asarray(ob["half_extents"])
            out.append(ax.add_patch(Rectangle(c[:2] - h[:2], 2 * h[0], 2 * h[1],
                                              color=OBST_COLOR, alpha=0.8, label=label)))
        else:
            out.append(ax.add_patch(Polygon(np.asarray(ob["vertices"]), color=OBST_COLOR,
                                            alpha=0.8, label=label)))
    return out


def plot_singular_set(points: np.ndarray, ax: Any = None) -> list[Any]:
    """Draw the set of points with several closest points (green dots).

    Parameters
    ----------
    points : numpy.ndarray, shape (k, 2)
        Samples of the set.
    ax : Axes, optional
        Axes.

    Returns
    -------
    list
        The artists.
    """
    ax = _ax(ax)
    if points is None or len(points) == 0:
        return []
    return [ax.scatter(points[:, 0], points[:, 1], s=2.5, color=SING_COLOR, lw=0,
                       label="points outside U (several closest points)")]


def plot_quiver(X: np.ndarray, Y: np.ndarray, U: np.ndarray, V: np.ndarray, ax: Any = None,
                **kw: Any) -> list[Any]:
    """Draw unit field arrows on a grid (blue).

    Parameters
    ----------
    X, Y : numpy.ndarray, shape (a, b)
        Grid.
    U, V : numpy.ndarray, shape (a, b)
        Field components (normalized here).
    ax : Axes, optional
        Axes.
    **kw
        Passed to ``quiver``.

    Returns
    -------
    list
        The quiver.
    """
    ax = _ax(ax)
    n = np.hypot(U, V)
    n = np.where(n > 0, n, 1.0)
    style = {"color": "tab:blue", "alpha": 0.55, "angles": "xy", "pivot": "mid",
             "width": 0.003} | kw
    return [ax.quiver(X, Y, U / n, V / n, **style)]


def _frames_along(points: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Two unit normals along a 3D polyline (rotation-minimizing, by projection)."""
    T = np.gradient(points, axis=0)
    T /= np.maximum(np.linalg.norm(T, axis=-1, keepdims=True), 1e-12)
    ref = np.array([0.0, 0.0, 1.0]) if abs(T[0, 2]) < 0.9 else np.array([1.0, 0.0, 0.0])
    N = np.empty_like(points)
    n = ref - (ref @ T[0]) * T[0]
    for i in range(len(points)):
        n = n - (n @ T[i]) * T[i]
        nn = np.linalg.norm(n)
        if nn < 1e-9:
            n = np.cross(T[i], [1.0, 0.0, 0.0])
            nn = np.linalg.norm(n)
        n = n / nn
        N[i] = n
    return N, np.cross(T, N)


def plot_tube(points: np.ndarray, radius: float, ax: Any = None, **kw: Any) -> list[Any]:
    """Draw the tube ``D <= radius`` around a curve (blue, translucent; two lines in 2D).

    Parameters
    ----------
    points : numpy.ndarray, shape (M, 2) or (M, 3)
        Samples of the curve.
    radius : float
        Tube radius.
    ax : Axes, optional
        Axes.
    **kw
        Passed to the drawing call.

    Returns
    -------
    list
        The artists.
    """
    if radius is None or not np.isfinite(radius) or radius <= 0:
        return []
    ax = _ax(ax, points.shape[1] == 3)
    if not _is3d(ax):
        T = np.gradient(points, axis=0)
        T /= np.maximum(np.linalg.norm(T, axis=-1, keepdims=True), 1e-12)
        Nrm = np.stack([-T[:, 1], T[:, 0]], axis=-1)
        out = []
        for sgn in (1, -1):
            q = points + sgn * radius * Nrm
            out += ax.plot(q[:, 0], q[:, 1], color=TUBE_COLOR, lw=0.8, alpha=0.6)
        return out
    step = max(1, len(points) // 160)
    P = points[::step]
    N, B = _frames_along(P)
    a = np.linspace(0, 2 * np.pi, 14)
    S = (P[:, None, :] + radius * (np.cos(a)[None, :, None] * N[:, None, :]
                                   + np.sin(a)[None, :, None] * B[:, None, :]))
    style = {"color": TUBE_COLOR, "alpha": 0.13, "linewidth": 0} | kw
    return [ax.plot_surface(S[..., 0], S[..., 1], S[..., 2], **style)]


def plot_gates(gates: Sequence[dict[str, Any]], ax: Any = None) -> list[Any]:
    """Draw racing gates as black rectangles facing along their yaw.

    Parameters
    ----------
    gates : sequence of dict
        ``center``, ``yaw``, ``width``, ``height``.
    ax : Axes, optional
        Axes (3D).

    Returns
    -------
    list
        The artists.
    """
    ax = _ax(ax, True)
    out = []
    for i, g in enumerate(gates):
        c = np.asarray(g["center"])
        yaw = g.get("yaw", 0.0)
        side = np.array([-np.sin(yaw), np.cos(yaw), 0.0]) * g.get("width", 1.5) / 2
        up = np.array([0.0, 0.0, 1.0]) * g.get("height", 1.5) / 2
        corners = np.array([c - side - up, c + side - up, c + side + up, c - side + up,
                            c - side - up])
        out += ax.plot(corners[:, 0], corners[:, 1], corners[:, 2], color="k", lw=2)
        out.append(ax.text(c[0], c[1], c[2] + 1.2 * up[2] + 0.3, str(i + 1), fontsize=7))
    return out


def plot_series(t: np.ndarray, y: np.ndarray, ax: Any = None, **kw: Any) -> list[Any]:
    """Draw a time series.

    Parameters
    ----------
    t : numpy.ndarray, shape (K,)
        Times, s.
    y : numpy.ndarray, shape (K,) or (K, c)
        Values.
    ax : Axes, optional
        Axes.
    **kw
        Passed to ``plot``.

    Returns
    -------
    list
        The lines.
    """
    ax = _ax(ax)
    return ax.plot(t, y, **kw)


def equal_3d(ax: Any, pts: np.ndarray) -> None:
    """Give 3D axes the limits of ``pts`` (finite rows) and equal scales.

    Parameters
    ----------
    ax : Axes3D
        The axes.
    pts : numpy.ndarray, shape (M, 3)
        Points that must be in view, m.
    """
    pts = pts[np.all(np.isfinite(pts), axis=-1)]
    lo, hi = pts.min(axis=0), pts.max(axis=0)
    span = np.maximum(hi - lo, 1e-6)
    pad = 0.05 * span
    ax.set_xlim(lo[0] - pad[0], hi[0] + pad[0])
    ax.set_ylim(lo[1] - pad[1], hi[1] + pad[1])
    ax.set_zlim(lo[2] - pad[2], hi[2] + pad[2])
    # equal scales, except that a flat axis is drawn at least a quarter as tall as the widest
    box = np.maximum(span + 2 * pad, 0.25 * np.max(span))
    ax.set_box_aspect(tuple(box))
    from matplotlib.ticker import MaxNLocator

    # tick count in proportion to the axis' drawn length, so that short axes do not crowd
    for axis, length in zip((ax.xaxis, ax.yaxis, ax.zaxis), box / np.max(box), strict=True):
        n_ticks = max(2, int(round(6 * length)))
        axis.set_major_locator(MaxNLocator(n_ticks, steps=[1, 2, 2.5, 5, 10]))


def xyz_labels(ax: Any, dim: int) -> None:
    """Label the axes in metres (z too for 3D axes); 2D axes get equal scales.

    Parameters
    ----------
    ax : Axes
        The axes.
    dim : int
        2 or 3.
    """
    # 3D axes: pad the labels away from the tick labels, which sit at an angle there
    pad = {"labelpad": 12} if _is3d(ax) else {}
    ax.set_xlabel("x (m)", **pad)
    ax.set_ylabel("y (m)", **pad)
    if dim == 3 and _is3d(ax):
        ax.set_zlabel("z (m)", **pad)
    if not _is3d(ax):
        ax.set_aspect("equal", adjustable="datalim")
