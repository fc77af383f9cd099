"""The figures of the thesis' experiments, drawn from a run outcome (results only).

Colours follow the thesis: curve black, trajectory red, tube blue, singular set green, D blue,
||Phi - v|| green, beta red, bounds red, references red against executed blue.
"""

from __future__ import annotations

import os
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any

import matplotlib

if not os.environ.get("DISPLAY") and not os.environ.get("MPLBACKEND"):
    matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
from matplotlib.patches import Circle, Polygon, Rectangle  # noqa: E402

__all__ = ["BUILDERS", "save_all", "plot_curve", "plot_trajectory", "plot_obstacles",
           "plot_singular_set", "plot_quiver", "plot_tube", "plot_gates", "plot_series",
           "field_plot"]

CURVE_COLOR = "black"
TRAJ_COLOR = "tab:red"
BASE_COLOR = "tab:blue"
TUBE_COLOR = "tab:blue"
SING_COLOR = "tab:green"
OBST_COLOR = "tab:orange"
REF_COLOR = "tab:red"
EXEC_COLOR = "tab:blue"
#: Traces drawn in one panel at most (the rest are left out of the figure, not of the data).
MAX_TRACES = 12
#: Past trajectory shown in the snapshots of a moving curve, s.
TRAIL_S = 25.0


# ------------------------------------------------------------------------- basics
def _ax(ax: Any, three_d: bool = False) -> Any:
    if ax is not None:
        return ax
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
        out += ax.plot(*[[c[0]] for c in cols], "o", color=color, ms=4)
        out += ax.plot(*[[c[-1]] for c in cols], "x", color=color, ms=5)
    return out


def plot_obstacles(obstacles: Sequence[dict[str, Any]], ax: Any = None, *,
                   t: float | None = None) -> list[Any]:
    """Draw obstacles: spheres (discs in 2D), boxes, polygons.

    Parameters
    ----------
    obstacles : sequence of dict
        Plain descriptions (``kind``, ``center``, ``radius``, ``half_extents``, ``vertices``,
        ``appear_at``).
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


def _equal3d(ax: Any, pts: np.ndarray) -> None:
    pts = pts[np.all(np.isfinite(pts), axis=-1)]
    lo, hi = pts.min(axis=0), pts.max(axis=0)
    span = np.maximum(hi - lo, 1e-6)
    pad = 0.05 * span
    ax.set_xlim(lo[0] - pad[0], hi[0] + pad[0])
    ax.set_ylim(lo[1] - pad[1], hi[1] + pad[1])
    ax.set_zlim(lo[2] - pad[2], hi[2] + pad[2])
    # equal scales, except that a flat axis is drawn at least a quarter as tall as the widest
    ax.set_box_aspect(tuple(np.maximum(span + 2 * pad, 0.25 * np.max(span))))
    from matplotlib.ticker import MaxNLocator

    ax.zaxis.set_major_locator(MaxNLocator(4))


def _labels(ax: Any, dim: int) -> None:
    ax.set_xlabel("x (m)")
    ax.set_ylabel("y (m)")
    if dim == 3 and _is3d(ax):
        ax.set_zlabel("z (m)")
    if not _is3d(ax):
        ax.set_aspect("equal", adjustable="datalim")


# -------------------------------------------------------------------- data helpers
def _traces(outcome: Any, runs: Sequence[str] | None = None, role: str | None = None
            ) -> list[Any]:
    out = [tr for tr in outcome.traces if (runs is None or tr.run in runs)
           and (role is None or tr.role == role)]
    return out[:MAX_TRACES]


def _followers(outcome: Any) -> list[Any]:
    tr = _traces(outcome, role="follower")
    return tr or _traces(outcome)


def _run_title(outcome: Any, label: str) -> str:
    for rc in outcome.runs:
        if rc.label == label:
            return rc.title or label
    return label


def _velocity(tr: Any) -> np.ndarray:
    if tr.x.shape[1] == 15:
        return tr.x[:, 3:6]
    if tr.x.shape[1] == 2 * tr.position.shape[1]:
        return tr.x[:, tr.position.shape[1]:]
    p = tr.position
    v = np.gradient(p, tr.t, axis=0) if len(tr.t) > 2 else np.zeros_like(p)
    return v


def _bound_line(ax: Any, t: np.ndarray, bound: float | None, label: str = "ultimate bound"
                ) -> None:
    if bound is not None and np.isfinite(bound):
        ax.axhline(bound, color="tab:red", lw=1.2, label=f"{label} ({bound:.3g} m)")


def _curve_points(outcome: Any, label: str | None = None) -> np.ndarray:
    g = outcome.geometry
    if label is None or label not in g.curves:
        label = next(iter(g.curves))
    return g.curves[label]


def _curve_at(outcome: Any, label: str, t: float) -> np.ndarray:
    g = outcome.geometry
    table = g.curve_at.get(label)
    if not table:
        return g.curves[label]
    keys = np.array(sorted(table))
    return table[float(keys[np.argmin(np.abs(keys - t))])]


def _distance_bound(outcome: Any) -> float | None:
    return outcome.metrics.get("distance_bound")


# ----------------------------------------------------------------------- figures
def fig_path(outcome: Any) -> Any:
    """Curve, obstacles, gates, tube and the trajectories in one axes."""
    g = outcome.geometry
    three = g.dim == 3
    fig = plt.figure(figsize=(7, 6) if three else (7, 5.5))
    ax = fig.add_subplot(projection="3d" if three else None)
    first = outcome.runs[0].label
    pts = [_curve_points(outcome, first)]
    plot_curve(pts[0], ax)
    if g.tube:
        plot_tube(pts[0], g.tube, ax)
    obs = max(g.obstacles.values(), key=len) if g.obstacles else []
    plot_obstacles(obs, ax)
    if g.gates:
        plot_gates(g.gates, ax)
        pts.append(np.array([gt["center"] for gt in g.gates]))
    if g.singular.get(first) is not None and not three:
        plot_singular_set(g.singular[first], ax)
    trs = _traces(outcome)
    runs = list(dict.fromkeys(tr.run for tr in trs))
    palette = plt.get_cmap("tab10")
    for tr in trs:
        if len(runs) == 1:
            color = TRAJ_COLOR
        else:
            color = palette(runs.index(tr.run) % 10)
        label = _run_title(outcome, tr.run) if tr.start == 0 else None
        if len(runs) == 1:
            label = "trajectory" if tr.start == 0 else None
        plot_trajectory(tr.position[:, :3], ax, color=color, label=label,
                        ls="--" if tr.role == "baseline" else "-")
        pts.append(tr.position[:, :3])
    if three:
        _equal3d(ax, np.vstack(pts))
    _labels(ax, g.dim)
    ax.legend(loc="upper right", fontsize=8)
    ax.set_title(outcome.scenario.title, fontsize=10)
    return fig


def fig_snapshots(outcome: Any) -> Any:
    """The trajectory at several instants, the (moving) curve as it was at each."""
    g = outcome.geometry
    times = g.snapshots
    follower_runs = [rc.label for rc in outcome.runs if rc.role == "follower"][:3]
    three = g.dim == 3
    if three and len(follower_runs) == 1 and len(times) == 4:
        nrow, ncol = 2, 2          # four instants in a square, as Figures 5.1 and 5.8
        fig = plt.figure(figsize=(10, 9))
    else:
        nrow, ncol = len(follower_runs), len(times)
        fig = plt.figure(figsize=(3.6 * ncol, 3.6 * nrow + 0.4))
    all_pts = []
    axes = []
    for r, lab in enumerate(follower_runs):
        trs = [tr for tr in outcome.traces if tr.run == lab][:MAX_TRACES]
        for c, tsnap in enumerate(times):
            k_panel = r * len(times) + c
            ax = fig.add_subplot(nrow, ncol, k_panel + 1, projection="3d" if three else None)
            axes.append(ax)
            cpts = _curve_at(outcome, lab, tsnap)
            plot_curve(cpts, ax, label="curve C(t)" if g.time_varying else "curve")
            all_pts.append(cpts)
            if g.tube:
                plot_tube(cpts, g.tube, ax)
            plot_obstacles(g.obstacles.get(lab, []), ax, t=tsnap)
            if g.gates:
                plot_gates(g.gates, ax)
            for tr in trs:
                sel = tr.t <= tsnap + 1e-9
                if g.time_varying:   # the curve moved: only the recent past is comparable
                    sel &= tr.t >= tsnap - TRAIL_S
                p = tr.position[sel, :3]
                if not len(p):
                    continue
                label = (f"trajectory, last {TRAIL_S:g} s" if g.time_varying
                         else "past trajectory")
                plot_trajectory(p, ax, markers=False, label=label if tr.start == 0 else None)
                cur = p[-1]
                ax.plot(*[[v] for v in cur[: 3 if three else 2]], "o", color=TRAJ_COLOR,
                        ms=5)
                all_pts.append(tr.position[:, :3])
                xv = tr.extras.get("x_v")
                if xv is not None:
                    k = int(np.sum(sel)) - 1
                    ax.plot([xv[k, 0]], [xv[k, 1]], "x", color="tab:blue", ms=8, mew=2,
                            label="x_v" if tr.start == 0 else None)
            ax.set_title(f"t = {tsnap:.1f} s" + (f"  ({_run_title(outcome, lab)})"
                                                  if len(follower_runs) > 1 and c == 0
                                                  else ""), fontsize=9)
            _labels(ax, g.dim)
            if r == 0 and c == 0:
                ax.legend(fontsize=7, loc="upper left")
    if three:
        pts = np.vstack(all_pts)
        for ax in axes:
            _equal3d(ax, pts)
            ax.tick_params(labelsize=7)
    else:
        pts = np.vstack(all_pts)
        lo, hi = np.nanmin(pts, axis=0), np.nanmax(pts, axis=0)
        pad = 0.06 * np.max(hi - lo)
        for ax in axes:
            ax.set_xlim(lo[0] - pad, hi[0] + pad)
            ax.set_ylim(lo[1] - pad, hi[1] + pad)
    fig.suptitle(outcome.scenario.title, fontsize=10)
    fig.tight_layout()
    return fig


def fig_quad_errors(outcome: Any) -> Any:
    """D (blue), ||Phi - v|| (green), beta (red); thrust; body rates (Figure 5.2)."""
    tr = _followers(outcome)[0]
    fig, axs = plt.subplots(3, 1, figsize=(8, 7.5), sharex=True)
    t = tr.t
    axs[0].plot(t, tr.D, color="tab:blue", label="D (m)")
    if "speed_error" in tr.signals:
        axs[0].plot(t, tr.signals["speed_error"], color="tab:green", label="||Phi - v|| (m/s)")
    if "beta" in tr.signals:
        axs[0].plot(t, tr.signals["beta"], color="tab:red", label="beta (rad)")
    axs[0].legend(fontsize=8)
    axs[0].set_title("errors", fontsize=9)
    axs[0].grid(alpha=0.3)
    axs[1].plot(t, tr.u_command[:, 0], color="black", label="tau (N)")
    axs[1].set_ylabel("tau (N)")
    axs[1].legend(fontsize=8)
    axs[1].grid(alpha=0.3)
    for i, (c, n) in enumerate(zip(("tab:red", "tab:green", "tab:blue"), "xyz", strict=True)):
        axs[2].plot(t, tr.u_command[:, 1 + i], color=c, label=f"omega_{n}")
    axs[2].set_ylabel("omega (rad/s)")
    axs[2].set_xlabel("time (s)")
    axs[2].legend(fontsize=8, ncol=3)
    axs[2].grid(alpha=0.3)
    fig.suptitle(f"{outcome.scenario.title}: errors and control signals", fontsize=10)
    fig.tight_layout()
    return fig


def _distance_axes(ax: Any, outcome: Any, traces: Sequence[Any], *, legend: bool = True
                   ) -> None:
    palette = plt.get_cmap("tab10")
    single = len(traces) == 1
    for i, tr in enumerate(traces):
        color = "tab:blue" if single else palette(i % 10)
        ax.plot(tr.t, tr.D, color=color, lw=1.0, label="D" if single else tr.label)
    _bound_line(ax, traces[0].t if traces else np.zeros(1), _distance_bound(outcome))
    thr = outcome.scenario.convergence.distance
    if isinstance(thr, float):
        ax.axhline(thr, color="gray", ls=":", lw=0.8, label=f"convergence ({thr:g})")
    ax.set_ylabel("D")
    ax.grid(alpha=0.3)
    if legend:
        ax.legend(fontsize=7, ncol=2 if len(traces) > 4 else 1)


def fig_distance(outcome: Any) -> Any:
    """D over time with its bound; a zoom after convergence when D becomes small."""
    trs = _followers(outcome)
    unit = "rad (joint space)" if outcome.geometry.dim == 6 else "m"
    tail = [tr.D[tr.t >= 0.5 * tr.t[-1]] for tr in trs]
    tail_max = max((float(np.nanmax(d)) for d in tail if len(d)), default=0.0)
    top = max(float(np.nanmax(tr.D)) for tr in trs)
    zoom = tail_max < 0.1 * top
    fig, axs = plt.subplots(2 if zoom else 1, 1, figsize=(8, 6 if zoom else 3.8),
                            squeeze=False)
    _distance_axes(axs[0, 0], outcome, trs)
    axs[0, 0].set_ylabel(f"D ({unit})")
    axs[0, 0].set_title(f"{outcome.scenario.title}: distance to the curve", fontsize=10)
    if zoom:
        ax = axs[1, 0]
        _distance_axes(ax, outcome, trs, legend=False)
        tc = outcome.metrics.get("time_to_converge") or 0.5 * trs[0].t[-1]
        ax.set_xlim(tc, trs[0].t[-1])
        after = [tr.D[tr.t >= tc] for tr in trs]
        ymax = max(float(np.nanmax(d)) for d in after if len(d))
        b = _distance_bound(outcome)
        if b is not None and b < 3 * ymax:
            ymax = max(ymax, b)
        ax.set_ylim(0, 1.25 * ymax)
        ax.set_ylabel(f"D ({unit}), zoom")
    axs[-1, 0].set_xlabel("time (s)")
    fig.tight_layout()
    return fig


def fig_obstacle_distance(outcome: Any) -> Any:
    """D (blue) and D_o (red) with the lines D_in0 (yellow) and lambda (green)."""
    trs = [tr for tr in _followers(outcome) if tr.D_o is not None] or _followers(outcome)
    tr = trs[0]
    fig, ax = plt.subplots(figsize=(8, 4))
    ax.plot(tr.t, tr.D, color="tab:blue", label="D (distance to the curve)")
    if tr.D_o is not None:
        ax.plot(tr.t, tr.D_o, color="tab:red", label="D_o (distance to the obstacles)")
    av = outcome.geometry.avoidance
    if av:
        ax.axhline(av["D_in0"], color="gold", lw=1.5, label=f"D_in0 = {av['D_in0']:g} m")
        ax.axhline(av["lam"], color="tab:green", lw=1.5, label=f"lambda = {av['lam']:g} m")
    ax.set_ylim(0, max(float(np.nanmax(tr.D)), (av or {}).get("D_in0", 1.0)) * 1.15)
    ax.set_xlabel("time (s)")
    ax.set_ylabel("distance (m)")
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8)
    ax.set_title(f"{outcome.scenario.title}: distances", fontsize=10)
    fig.tight_layout()
    return fig


def fig_velocity(outcome: Any) -> Any:
    """Field Phi (red) against executed velocity v (blue), per component."""
    tr = _followers(outcome)[0]
    phi = np.asarray(tr.signals.get("Phi"))
    v = _velocity(tr)
    n = phi.shape[1]
    fig, axs = plt.subplots(n, 1, figsize=(8, 2.2 * n + 0.5), sharex=True)
    for i in range(n):
        axs[i].plot(tr.t, phi[:, i], color=REF_COLOR, lw=1.0, label="Phi (reference)")
        axs[i].plot(tr.t, v[:, i], color=EXEC_COLOR, lw=1.0, label="v (executed)")
        axs[i].set_ylabel(f"v_{'xyz'[i] if n <= 3 else i} (m/s)")
        axs[i].grid(alpha=0.3)
    axs[0].legend(fontsize=8, loc="upper right")
    axs[-1].set_xlabel("time (s)")
    fig.suptitle(f"{outcome.scenario.title}: reference and executed velocity", fontsize=10)
    fig.tight_layout()
    return fig


def fig_feedforward(outcome: Any) -> Any:
    """D with its bound (top); ||Phi_T|| under v_m (bottom), Figure 5.9."""
    tr = _followers(outcome)[0]
    fig, axs = plt.subplots(2, 1, figsize=(8, 6), sharex=True)
    _distance_axes(axs[0], outcome, [tr])
    axs[0].set_ylabel("D (m)")
    if "Phi_T_norm" in tr.signals:
        axs[1].plot(tr.t, tr.signals["Phi_T_norm"], color="tab:blue", label="||Phi_T||")
    vm = outcome.geometry.v_m
    if vm:
        axs[1].axhline(vm, color="tab:red", label=f"v_m = {vm:.3f} m/s")
    axs[1].set_ylim(bottom=0)
    axs[1].set_ylabel("||Phi_T|| (m/s)")
    axs[1].set_xlabel("time (s)")
    axs[1].grid(alpha=0.3)
    axs[1].legend(fontsize=8)
    fig.suptitle(f"{outcome.scenario.title}: distance and feed-forward", fontsize=10)
    fig.tight_layout()
    return fig


def _euler(R: np.ndarray) -> np.ndarray:
    """Roll, pitch, yaw (ZYX) of rotation matrices (..., 3, 3), for the plot only."""
    roll = np.arctan2(R[..., 2, 1], R[..., 2, 2])
    pitch = -np.arcsin(np.clip(R[..., 2, 0], -1.0, 1.0))
    yaw = np.arctan2(R[..., 1, 0], R[..., 0, 0])
    return np.stack([roll, pitch, yaw], axis=-1)


def fig_attitude(outcome: Any) -> Any:
    """Roll, pitch and yaw: reference from R_r (red) and executed (blue), Figure 5.16."""
    tr = _followers(outcome)[0]
    ref = _euler(np.asarray(tr.signals["R_r"]).reshape(-1, 3, 3))
    exe = _euler(tr.x[:, 6:15].reshape(-1, 3, 3))
    fig, axs = plt.subplots(3, 1, figsize=(8, 6.5), sharex=True)
    for i, name in enumerate(("roll", "pitch", "yaw")):
        r, e = ref[:, i], exe[:, i]
        if name == "yaw":
            r, e = np.unwrap(r), np.unwrap(e)
        axs[i].plot(tr.t, r, color=REF_COLOR, lw=1.0, label="reference (from R_r)")
        axs[i].plot(tr.t, e, color=EXEC_COLOR, lw=1.0, label="executed")
        axs[i].set_ylabel(f"{name} (rad)")
        axs[i].grid(alpha=0.3)
    axs[0].legend(fontsize=8)
    axs[-1].set_xlabel("time (s)")
    fig.suptitle(f"{outcome.scenario.title}: attitude", fontsize=10)
    fig.tight_layout()
    return fig


def fig_controls(outcome: Any) -> Any:
    """Body rates and thrust: commanded (red) and applied (blue), Figure 5.17."""
    tr = _followers(outcome)[0]
    fig, axs = plt.subplots(4, 1, figsize=(8, 8), sharex=True)
    names = ["omega_x (rad/s)", "omega_y (rad/s)", "omega_z (rad/s)", "tau (N)"]
    cols = [1, 2, 3, 0]
    for ax, n, c in zip(axs, names, cols, strict=True):
        ax.plot(tr.t, tr.u_command[:, c], color=REF_COLOR, lw=1.0, label="commanded")
        ax.plot(tr.t, tr.u[:, c], color=EXEC_COLOR, lw=0.8, alpha=0.8, label="applied")
        ax.set_ylabel(n)
        ax.grid(alpha=0.3)
    axs[0].legend(fontsize=8)
    axs[-1].set_xlabel("time (s)")
    same = bool(np.nanmax(np.abs(tr.u - tr.u_command)) < 1e-12)
    fig.suptitle(f"{outcome.scenario.title}: control signals"
                 + (" (no disturbance: applied = commanded)" if same else ""), fontsize=10)
    fig.tight_layout()
    return fig


def fig_augmented(outcome: Any) -> Any:
    """D (global, blue) and D_v (the field's own distance, red) for each run."""
    runs = [rc.label for rc in outcome.runs if rc.role == "follower"]
    fig, axs = plt.subplots(len(runs), 1, figsize=(8, 3 * len(runs)), squeeze=False)
    for ax, lab in zip(axs[:, 0], runs, strict=True):
        for tr in [tr for tr in outcome.traces if tr.run == lab][:1]:
            ax.plot(tr.t, tr.D, color="tab:blue", label="D (closest point, global)")
            dv = tr.signals.get("D_v", tr.signals.get("D"))
            if dv is not None:
                ax.plot(tr.t, dv, color="tab:red", label="D_v (from the virtual parameter s_v)")
            tm = outcome.metrics["runs"][lab].get("dv_meets_d_time")
            if tm is not None:
                ax.axvline(tm, color="gray", ls=":", lw=0.8, label=f"D_v meets D ({tm:.2f} s)")
        ax.set_title(_run_title(outcome, lab), fontsize=9)
        ax.set_ylabel("distance (m)")
        ax.grid(alpha=0.3)
        ax.legend(fontsize=8)
    axs[-1, 0].set_xlabel("time (s)")
    fig.tight_layout()
    return fig


def fig_comparison(outcome: Any) -> Any:
    """Per case: the path follower (red) and the trajectory tracker (blue, dashed)."""
    groups: dict[str, list[Any]] = {}
    for rc in outcome.runs:
        groups.setdefault(rc.group or rc.label, []).append(rc)
    ncol = len(groups)
    fig, axs = plt.subplots(2, ncol, figsize=(4.4 * ncol, 7.5), squeeze=False,
                            gridspec_kw={"height_ratios": [3, 1.4]})
    for j, (gname, rcs) in enumerate(groups.items()):
        ax = axs[0, j]
        plot_curve(_curve_points(outcome, rcs[0].label), ax)
        plot_obstacles(outcome.geometry.obstacles.get(rcs[0].label, []), ax)
        for rc in rcs:
            for tr in [tr for tr in outcome.traces if tr.run == rc.label][:1]:
                color = TRAJ_COLOR if rc.role == "follower" else BASE_COLOR
                plot_trajectory(tr.position, ax, color=color,
                                ls="-" if rc.role == "follower" else "--",
                                label=rc.title or rc.label)
                axs[1, j].plot(tr.t, tr.D, color=color,
                               ls="-" if rc.role == "follower" else "--",
                               label="path follower" if rc.role == "follower"
                               else "trajectory tracker")
                for a, b in (rc.failures or ()):
                    axs[1, j].axvspan(a, b, color="gray", alpha=0.2)
                slip = getattr(rc.robot, "slip", ())
                for a, b in slip:
                    axs[1, j].axvspan(a, b, color="gray", alpha=0.15)
        ax.set_title(gname, fontsize=10)
        _labels(ax, 2)
        ax.legend(fontsize=7, loc="upper right")
        axs[1, j].set_xlabel("time (s)")
        axs[1, j].set_ylabel("D (m)")
        axs[1, j].grid(alpha=0.3)
        axs[1, j].legend(fontsize=7)
    fig.suptitle(outcome.scenario.title, fontsize=10)
    fig.tight_layout()
    return fig


def fig_tool_path(outcome: Any) -> Any:
    """The tool's path (blue) and its target circle (black, dashed)."""
    fig = plt.figure(figsize=(6.5, 6))
    ax = fig.add_subplot(projection="3d")
    pts = []
    for tr in _followers(outcome)[:1]:
        tool = tr.extras.get("tool")
        if tool is None:
            continue
        ax.plot(tool[:, 0], tool[:, 1], tool[:, 2], color="tab:cyan", lw=1.0,
                label="tool path (from q = 0)")
        ax.plot([tool[0, 0]], [tool[0, 1]], [tool[0, 2]], "o", color="tab:cyan")
        pts.append(tool)
    circ = outcome.geometry.circle
    if circ is not None:
        c, r, n = circ
        w = np.array([0.0, 0.0, 1.0])
        u = np.cross(w, n)
        u = u / np.linalg.norm(u)
        a = np.linspace(0, 2 * np.pi, 200)
        ring = c + r * (np.cos(a)[:, None] * u + np.sin(a)[:, None] * w)
        ax.plot(ring[:, 0], ring[:, 1], ring[:, 2], "k--", lw=1.6, label="target circle")
        pts.append(ring)
    ax.plot([0], [0], [0], "ks", label="arm base")
    pts.append(np.zeros((1, 3)))
    _equal3d(ax, np.vstack(pts))
    _labels(ax, 3)
    ax.legend(fontsize=8)
    ax.set_title(f"{outcome.scenario.title}: tool path", fontsize=10)
    return fig


def fig_field_grid(outcome: Any) -> Any:
    """Per run: field arrows, singular set, curve and trajectories; distances below."""
    runs = [rc.label for rc in outcome.runs]
    g = outcome.geometry
    ncol = len(runs)
    fig, axs = plt.subplots(2, ncol, figsize=(max(3.8 * ncol, 10.0), 6.6), squeeze=False,
                            gridspec_kw={"height_ratios": [3, 1.3]})
    for j, lab in enumerate(runs):
        ax = axs[0, j]
        q = g.quiver.get(lab)
        if q is not None:
            plot_quiver(*q, ax=ax)
        plot_singular_set(g.singular.get(lab), ax)
        plot_curve(g.curves[lab], ax)
        plot_obstacles(g.obstacles.get(lab, []), ax)
        trs = [tr for tr in outcome.traces if tr.run == lab][:MAX_TRACES]
        for tr in trs:
            plot_trajectory(tr.position, ax, label="trajectories" if tr.start == 0 else None)
            axs[1, j].plot(tr.t, tr.D, color=TRAJ_COLOR, lw=0.9)
        ax.set_aspect("equal", adjustable="box")
        if q is not None:
            ax.set_xlim(q[0].min(), q[0].max())
            ax.set_ylim(q[1].min(), q[1].max())
        ax.set_title(_run_title(outcome, lab), fontsize=9)
        ax.set_xlabel("x (m)")
        if j == 0:
            ax.set_ylabel("y (m)")
            ax.legend(fontsize=7, loc="lower left")
        axs[1, j].set_xlabel("time (s)")
        axs[1, j].grid(alpha=0.3)
        if j == 0:
            axs[1, j].set_ylabel("D (m)")
    fig.suptitle(outcome.scenario.title, fontsize=10)
    fig.tight_layout()
    return fig


def fig_distance_comparison(outcome: Any) -> Any:
    """D over time of every run on the same axes: path followers solid, baselines dashed;
    the lower panel on a log scale with the start of the transient window."""
    trs = _traces(outcome)
    fig, axs = plt.subplots(2, 1, figsize=(8, 6.5), sharex=True)
    colors = {"follower": TRAJ_COLOR, "baseline": BASE_COLOR}
    runs = list(dict.fromkeys(tr.run for tr in trs))
    palette = plt.get_cmap("tab10")
    for tr in trs:
        color = colors.get(tr.role, "gray") if len(runs) <= 2 else palette(
            runs.index(tr.run) % 10)
        ls = "--" if tr.role == "baseline" else "-"
        label = _run_title(outcome, tr.run) if tr.start == 0 else None
        m = outcome.metrics.get("runs", {}).get(tr.run, {})
        rms = m.get("distance_rms_after_transient")
        if label is not None and rms is not None:
            label += f" (RMS after transient {rms * 1e3:.1f} mm)"
        axs[0].plot(tr.t, tr.D, color=color, ls=ls, lw=1.0, label=label)
        D = np.where(np.asarray(tr.D) > 0, tr.D, np.nan)
        axs[1].semilogy(tr.t, D, color=color, ls=ls, lw=1.0)
    t_tr = getattr(outcome.scenario.convergence, "transient", None)
    t_tr = outcome.metrics.get("rotorpy", {}).get("transient", t_tr)
    for i, ax in enumerate(axs):
        if t_tr is not None:
            ax.axvline(t_tr, color="gray", ls=":", lw=0.8,
                       label=f"end of transient ({t_tr:g} s)" if i == 0 else None)
        ax.grid(alpha=0.3, which="both")
    axs[0].set_ylabel("D (m)")
    axs[1].set_ylabel("D (m), log scale")
    axs[1].set_xlabel("time (s)")
    axs[0].legend(fontsize=8)
    axs[0].set_title(f"{outcome.scenario.title}: distance to the curve", fontsize=10)
    fig.tight_layout()
    return fig


BUILDERS: dict[str, Callable[[Any], Any]] = {
    "distance_comparison": fig_distance_comparison,
    "path": fig_path,
    "snapshots": fig_snapshots,
    "quad_errors": fig_quad_errors,
    "distance": fig_distance,
    "obstacle_distance": fig_obstacle_distance,
    "velocity": fig_velocity,
    "feedforward": fig_feedforward,
    "attitude": fig_attitude,
    "controls": fig_controls,
    "augmented": fig_augmented,
    "comparison": fig_comparison,
    "tool_path": fig_tool_path,
    "field_grid": fig_field_grid,
}


def save_all(outcome: Any, folder: Path, dpi: int) -> list[Path]:
    """Write every figure the scenario asks for as ``<kind>.png``.

    Parameters
    ----------
    outcome : Outcome
        The run outcome.
    folder : Path
        Destination.
    dpi : int
        Resolution.

    Returns
    -------
    list of Path
        Files written.
    """
    out = []
    for kind in outcome.scenario.outputs.figures:
        fig = BUILDERS[kind](outcome)
        path = folder / f"{kind}.png"
        fig.savefig(path, dpi=dpi)
        plt.close(fig)
        out.append(path)
    return out


def field_plot(data: dict[str, Any], ax: Any = None) -> list[Any]:
    """The field of a curve (``vfnav field``): arrows + singular set in 2D, arrows in 3D.

    Parameters
    ----------
    data : dict
        From :func:`vfnav.scenarios.field_data`.
    ax : Axes, optional
        Axes.

    Returns
    -------
    list
        The artists.
    """
    three = data["dim"] == 3
    ax = _ax(ax, three)
    out: list[Any] = []
    if not three:
        X, Y, U, V = data["X"], data["Y"], data["U"], data["V"]
        speed = np.hypot(U, V)
        out.append(ax.streamplot(X, Y, U, V, color="lightsteelblue", density=1.1,
                                 linewidth=0.6, arrowsize=0.6))
        out += plot_quiver(X, Y, U, V, ax=ax, alpha=0.8)
        del speed
        out += plot_singular_set(data.get("singular"), ax)
        out += plot_curve(data["curve"], ax, lw=1.6)
        ax.set_aspect("equal", adjustable="box")
        ax.set_xlim(X.min(), X.max())
        ax.set_ylim(Y.min(), Y.max())
    else:
        P, Vv = data["P"], data["V"]
        n = np.linalg.norm(Vv, axis=-1, keepdims=True)
        Vn = Vv / np.where(n > 0, n, 1.0)
        span = float(np.max(P.max(axis=0) - P.min(axis=0)))
        k = round(len(P) ** (1 / 3))
        length = 0.6 * span / max(k, 1)
        out.append(ax.quiver(P[:, 0], P[:, 1], P[:, 2], Vn[:, 0], Vn[:, 1], Vn[:, 2],
                             length=length, normalize=True, color="tab:blue", alpha=0.6,
                             linewidth=0.7))
        out += plot_curve(data["curve"], ax, lw=2)
        _equal3d(ax, np.vstack([P, data["curve"]]))
    if three:
        _labels(ax, 3)
    else:
        ax.set_xlabel("x (m)")
        ax.set_ylabel("y (m)")
    ax.set_title(data.get("title", data.get("name", "")), fontsize=9)
    ax.legend(fontsize=8, loc="upper right", markerscale=4)
    return out
