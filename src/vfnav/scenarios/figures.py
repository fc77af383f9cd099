"""The figures of the thesis' experiments, drawn from a scenario outcome, and their kinds.

Figures are built on :class:`matplotlib.figure.Figure` with an Agg canvas, never through
pyplot, so drawing them neither needs a display nor touches the user's pyplot state. Colours
follow the thesis: curve black, trajectory red, tube blue, singular set green, D blue,
||Phi - v|| green, beta red, bounds red, references red against executed blue.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any

import matplotlib
import numpy as np
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure
from scipy.spatial.transform import Rotation

from ..plotting.primitives import (
    BASE_COLOR,
    TRAJ_COLOR,
    equal_3d,
    plot_curve,
    plot_gates,
    plot_obstacles,
    plot_quiver,
    plot_singular_set,
    plot_trajectory,
    plot_tube,
    xyz_labels,
)
from .metrics import NET_SPEED_WINDOW, net_speed
from .schema import FIGURE_KINDS

__all__ = ["FIGURE_KINDS", "BUILDERS", "scenario_figure", "save_scenario_figures",
           "field_figure", "new_figure"]

REF_COLOR = "tab:red"
EXEC_COLOR = "tab:blue"
#: Traces drawn in one panel at most (the rest are left out of the figure, not of the data).
MAX_TRACES = 12
#: Past trajectory shown in the snapshots of a moving curve, s.
TRAIL_S = 25.0

def new_figure(**kw: Any) -> Figure:
    """A figure with its own Agg canvas (no pyplot, no display).

    Parameters
    ----------
    **kw
        Passed to :class:`matplotlib.figure.Figure` (``figsize``, ``dpi``).

    Returns
    -------
    matplotlib.figure.Figure
        The empty figure.
    """
    fig = Figure(**kw)
    FigureCanvasAgg(fig)
    return fig


def _subplots(nrows: int = 1, ncols: int = 1, *, figsize: tuple[float, float],
              **kw: Any) -> tuple[Figure, Any]:
    fig = new_figure(figsize=figsize)
    return fig, fig.subplots(nrows, ncols, **kw)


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
    fig = new_figure(figsize=(7, 6) if three else (7, 5.5))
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
    palette = matplotlib.colormaps["tab10"]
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
        equal_3d(ax, np.vstack(pts))
    xyz_labels(ax, g.dim)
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
        fig = new_figure(figsize=(10, 9))
    else:
        nrow, ncol = len(follower_runs), len(times)
        fig = new_figure(figsize=(3.6 * ncol, 3.6 * nrow + 0.4))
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
            xyz_labels(ax, g.dim)
            if r == 0 and c == 0:
                ax.legend(fontsize=7, loc="upper left")
    if three:
        pts = np.vstack(all_pts)
        for ax in axes:
            equal_3d(ax, pts)
            ax.tick_params(labelsize=7)
    else:
        pts = np.vstack(all_pts)
        lo, hi = np.nanmin(pts, axis=0), np.nanmax(pts, axis=0)
        pad = 0.06 * np.max(hi - lo)
        for ax in axes:
            ax.set_xlim(lo[0] - pad, hi[0] + pad)
            ax.set_ylim(lo[1] - pad, hi[1] + pad)
            ax.set_aspect("equal", adjustable="box")    # the limits stay, the box adapts
    fig.suptitle(outcome.scenario.title, fontsize=10)
    # tight_layout does not see a 3D axes' z label, drawn right of its box: keep room for it
    # between the columns and after the last one
    if three:
        fig.tight_layout(rect=(0.0, 0.0, 0.96, 1.0), w_pad=4.0)
    else:
        fig.tight_layout()
    return fig


def fig_quad_errors(outcome: Any) -> Any:
    """D (blue), ||Phi - v|| (green), beta (red); thrust; body rates (Figure 5.2)."""
    tr = _followers(outcome)[0]
    fig, axs = _subplots(3, 1, figsize=(8, 7.5), sharex=True)
    t = tr.t
    axs[0].plot(t, tr.D, color="tab:blue", label="D (m)")
    if "speed_error" in tr.signals:
        axs[0].plot(t, tr.signals["speed_error"], color="tab:green", label="||Phi - v|| (m/s)")
    if "beta" in tr.signals:
        axs[0].plot(t, tr.signals["beta"], color="tab:red", label="beta (rad)")
    axs[0].legend(fontsize=8)
    axs[0].set_title("errors", fontsize=9)
    axs[0].set_ylabel("D (m), ||Phi - v|| (m/s),\nbeta (rad)", fontsize=9)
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
    palette = matplotlib.colormaps["tab10"]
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
    # (rows after a divergence are NaN: a tail of NaN alone has no maximum, and no zoom)
    tail_max = max((float(np.nanmax(d)) for d in tail if np.any(np.isfinite(d))),
                   default=np.inf)
    top = max((float(np.nanmax(tr.D)) for tr in trs if np.any(np.isfinite(tr.D))), default=0.0)
    zoom = tail_max < 0.1 * top
    fig, axs = _subplots(2 if zoom else 1, 1, figsize=(8, 6 if zoom else 3.8),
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
        ymax = max((float(np.nanmax(d)) for d in after if np.any(np.isfinite(d))), default=top)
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
    fig, ax = _subplots(figsize=(8, 4))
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
    fig, axs = _subplots(n, 1, figsize=(8, 2.2 * n + 0.5), sharex=True)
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
    fig, axs = _subplots(2, 1, figsize=(8, 6), sharex=True)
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


def _roll_pitch_yaw(R: np.ndarray) -> np.ndarray:
    """Roll, pitch, yaw (intrinsic z-y'-x'' angles) of rotation matrices (K, 3, 3), rad."""
    return Rotation.from_matrix(R).as_euler("ZYX")[:, ::-1]


def fig_attitude(outcome: Any) -> Any:
    """Roll, pitch and yaw: reference from R_r (red) and executed (blue), Figure 5.16."""
    tr = _followers(outcome)[0]
    ref = _roll_pitch_yaw(np.asarray(tr.signals["R_r"]).reshape(-1, 3, 3))
    exe = _roll_pitch_yaw(tr.x[:, 6:15].reshape(-1, 3, 3))
    fig, axs = _subplots(3, 1, figsize=(8, 6.5), sharex=True)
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
    fig, axs = _subplots(4, 1, figsize=(8, 8), sharex=True)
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


def fig_controls_comparison(outcome: Any) -> Any:
    """Body rates and thrust as commanded, every follower run on the same axes: where one
    path is less smooth its commands jump [5.17]."""
    trs = [tr for tr in _followers(outcome) if tr.start == 0]
    fig, axs = _subplots(4, 1, figsize=(8, 8), sharex=True)
    names = ["omega_x (rad/s)", "omega_y (rad/s)", "omega_z (rad/s)", "tau (N)"]
    cols = [1, 2, 3, 0]
    palette = matplotlib.colormaps["tab10"]
    for ax, n, c in zip(axs, names, cols, strict=True):
        for i, tr in enumerate(trs):
            ax.plot(tr.t, tr.u_command[:, c], color=palette(i % 10), lw=0.9,
                    label=_run_title(outcome, tr.run))
        ax.set_ylabel(n)
        ax.grid(alpha=0.3)
    axs[0].legend(fontsize=8)
    axs[-1].set_xlabel("time (s)")
    fig.suptitle(f"{outcome.scenario.title}: commands", fontsize=10)
    fig.tight_layout()
    return fig


def fig_augmented(outcome: Any) -> Any:
    """D (global, blue) and D_v (the field's own distance, red) for each run."""
    runs = [rc.label for rc in outcome.runs if rc.role == "follower"]
    fig, axs = _subplots(len(runs), 1, figsize=(8, 3 * len(runs)), squeeze=False)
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
    fig, axs = _subplots(2, ncol, figsize=(4.4 * ncol, 7.5), squeeze=False,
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
        xyz_labels(ax, 2)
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
    fig = new_figure(figsize=(6.5, 6))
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
    equal_3d(ax, np.vstack(pts))
    xyz_labels(ax, 3)
    ax.legend(fontsize=8)
    ax.set_title(f"{outcome.scenario.title}: tool path", fontsize=10)
    return fig


def fig_field_grid(outcome: Any) -> Any:
    """Per run: field arrows, singular set, curve and trajectories; distances below."""
    runs = [rc.label for rc in outcome.runs]
    g = outcome.geometry
    ncol = len(runs)
    fig, axs = _subplots(2, ncol, figsize=(max(3.8 * ncol, 10.0), 6.6), squeeze=False,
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


#: Colours of the cases of (3.72) in Fig. 3.6: Phi blue, the blend green, Psi yellow.
REGION_COLORS = ("#c6dbef", "#c7e9c0", "#fff3b0")
def fig_field_regions(outcome: Any) -> Any:
    """Per run: the regions of (3.72) under the field's arrows, with the obstacles, the curve
    and the trajectory [Fig. 3.5, 3.6]; below, the robot's speed and net speed over time."""
    from matplotlib.colors import ListedColormap
    from matplotlib.patches import Patch

    runs = [rc.label for rc in outcome.runs]
    g = outcome.geometry
    ncol = len(runs)
    fig, axs = _subplots(2, ncol, figsize=(max(3.6 * ncol, 8.0), 5.2), squeeze=False,
                         gridspec_kw={"height_ratios": [2.2, 1.2]})
    cmap = ListedColormap(REGION_COLORS)
    for j, lab in enumerate(runs):
        ax = axs[0, j]
        reg = g.regions.get(lab)
        if reg is not None:
            ax.pcolormesh(reg[0], reg[1], reg[2], cmap=cmap, vmin=-0.5, vmax=2.5,
                          shading="auto", rasterized=True)
        q = g.quiver.get(lab)
        if q is not None:
            plot_quiver(*q, ax=ax)
        plot_curve(g.curves[lab], ax)
        plot_obstacles(g.obstacles.get(lab, []), ax)
        for tr in [tr for tr in outcome.traces if tr.run == lab][:MAX_TRACES]:
            plot_trajectory(tr.position[:, :2], ax, label="trajectory" if tr.start == 0 else None)
            # over each logging interval: a robot that chatters shows its full speed here
            speed = np.linalg.norm(np.diff(tr.position, axis=0), axis=-1) / np.diff(tr.t)
            axs[1, j].plot(tr.t[:-1], speed, color=TRAJ_COLOR, lw=0.7, alpha=0.6,
                           label="speed" if tr.start == 0 else None)
            axs[1, j].plot(tr.t, net_speed(tr.t, tr.position), color="k", lw=1.0,
                           label=f"net speed ({NET_SPEED_WINDOW:g} s)" if tr.start == 0 else None)
        ax.set_aspect("equal", adjustable="box")
        if q is not None:
            ax.set_xlim(q[0].min(), q[0].max())
            ax.set_ylim(q[1].min(), q[1].max())
        ax.set_title(_run_title(outcome, lab), fontsize=8)
        ax.set_xlabel("x (m)")
        axs[1, j].set_xlabel("time (s)")
        axs[1, j].grid(alpha=0.3)
        if j == 0:
            ax.set_ylabel("y (m)")
            handles, _ = ax.get_legend_handles_labels()
            handles += [Patch(color=c, label=n) for c, n in
                        zip(REGION_COLORS, ("Phi", "blend", "Psi"), strict=True)]
            ax.legend(handles=handles, fontsize=7, loc="upper left")
            axs[1, j].set_ylabel("m/s")
            axs[1, j].legend(fontsize=7)
    fig.suptitle(outcome.scenario.title, fontsize=10)
    fig.tight_layout()
    return fig


def fig_distance_comparison(outcome: Any) -> Any:
    """D over time of every run on the same axes: path followers solid, baselines dashed;
    the lower panel on a log scale with the start of the transient window."""
    trs = _traces(outcome)
    fig, axs = _subplots(2, 1, figsize=(8, 6.5), sharex=True)
    colors = {"follower": TRAJ_COLOR, "baseline": BASE_COLOR}
    runs = list(dict.fromkeys(tr.run for tr in trs))
    palette = matplotlib.colormaps["tab10"]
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
    "controls_comparison": fig_controls_comparison,
    "augmented": fig_augmented,
    "comparison": fig_comparison,
    "field_regions": fig_field_regions,
    "tool_path": fig_tool_path,
    "field_grid": fig_field_grid,
}


def scenario_figure(kind: str, outcome: Any) -> Figure:
    """Draw one figure kind of a run outcome.

    Parameters
    ----------
    kind : str
        A key of :data:`vfnav.scenarios.schema.FIGURE_KINDS`.
    outcome : vfnav.scenarios.Outcome
        The outcome of a run.

    Returns
    -------
    matplotlib.figure.Figure
        The figure (not shown, not saved).
    """
    if kind not in FIGURE_KINDS:
        raise TypeError(f"Unknown figure kind {kind!r}; expected one of {list(FIGURE_KINDS)}")
    return BUILDERS[kind](outcome)


def save_scenario_figures(outcome: Any, folder: str | Path, dpi: int = 100) -> list[Path]:
    """Write every figure of ``outcome.scenario.outputs.figures`` as ``<kind>.png``.

    Parameters
    ----------
    outcome : vfnav.scenarios.Outcome
        The outcome of a run.
    folder : str or Path
        Destination folder.
    dpi : int
        Resolution, dots per inch.

    Returns
    -------
    list of Path
        The files written, in order.
    """
    out = []
    for kind in outcome.scenario.outputs.figures:
        path = Path(folder) / f"{kind}.png"
        scenario_figure(kind, outcome).savefig(path, dpi=dpi)
        out.append(path)
    return out


def field_figure(data: dict[str, Any]) -> Figure:
    """The field of a scenario's curve (``vfnav field``) in a new figure.

    Parameters
    ----------
    data : dict
        From :func:`vfnav.scenarios.field_data`.

    Returns
    -------
    matplotlib.figure.Figure
        The figure: arrows and singular set in 2D, sampled arrows in 3D.
    """
    fig = new_figure(figsize=(7, 6))
    ax = fig.add_subplot(projection="3d" if data["dim"] == 3 else None)
    _field_plot(data, ax)
    return fig


def _field_plot(data: dict[str, Any], ax: Any) -> list[Any]:
    three = data["dim"] == 3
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
        equal_3d(ax, np.vstack([P, data["curve"]]))
    if three:
        xyz_labels(ax, 3)
    else:
        ax.set_xlabel("x (m)")
        ax.set_ylabel("y (m)")
    ax.set_title(data.get("title", data.get("name", "")), fontsize=9)
    ax.legend(fontsize=8, loc="upper right", markerscale=4)
    return out
