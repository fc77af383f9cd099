"""A small animated GIF of the robots and the curve: matplotlib frames (blitted over a static
background, so a frame costs milliseconds), written with Pillow."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import matplotlib
import numpy as np

from ..plotting.primitives import (
    BASE_COLOR,
    TRAJ_COLOR,
    equal_3d,
    plot_curve,
    plot_gates,
    plot_obstacles,
    xyz_labels,
)
from .figures import TRAIL_S, new_figure

__all__ = ["save_animation"]

#: Frames per second of the GIF.
FPS = 12


def _few_ticks(ax: Any) -> None:
    """Three ticks per axis in small type: text drawing dominates the cost of a frame."""
    from matplotlib.ticker import MaxNLocator

    axes = [ax.xaxis, ax.yaxis] + ([ax.zaxis] if ax.name == "3d" else [])
    for a in axes:
        a.set_major_locator(MaxNLocator(3))
        a.label.set_fontsize(7)
    ax.tick_params(labelsize=6)


def _runs_to_animate(outcome: Any) -> list[str]:
    chosen = outcome.scenario.outputs.animate_runs
    if chosen:
        return list(chosen)
    return [outcome.runs[0].label]


def save_animation(outcome: Any, path: str | Path, frames: int = 100, dpi: int = 96) -> Path:
    """Write the animation of the first run (or ``outputs.animate_runs``).

    Parameters
    ----------
    outcome : Outcome
        The run outcome.
    path : str or Path
        Destination ``.gif``.
    frames : int
        Number of frames.
    dpi : int
        Resolution, dots per inch.

    Returns
    -------
    Path
        The file.
    """
    from PIL import Image

    path = Path(path)
    g = outcome.geometry
    labels = _runs_to_animate(outcome)
    traces = [tr for tr in outcome.traces if tr.run in labels][:8]
    three = g.dim == 3
    tool_mode = g.dim > 3
    fig = new_figure(figsize=(5.5, 4.6), dpi=dpi)
    ax = fig.add_subplot(projection="3d" if three or tool_mode else None)
    lab0 = labels[0]
    if tool_mode:
        paths = [tr.extras.get("tool") for tr in traces]
        paths = [p for p in paths if p is not None]
        c, r, n = g.circle
        u = np.cross([0.0, 0.0, 1.0], n)
        u = u / np.linalg.norm(u)
        a = np.linspace(0, 2 * np.pi, 200)
        curve0 = c + r * (np.cos(a)[:, None] * u + np.sin(a)[:, None] * np.array([0, 0, 1.0]))
    else:
        paths = [tr.position[:, : (3 if three else 2)] for tr in traces]
        curve0 = g.curves[lab0]
    (cline,) = plot_curve(curve0, ax, label="target circle (tool)" if tool_mode else "curve")
    obstacles = g.obstacles.get(lab0, [])
    static_obstacles = all(o.get("appear_at", 0) <= 0 for o in obstacles)
    obs_artists = plot_obstacles(obstacles, ax) if static_obstacles else []
    if g.gates:
        plot_gates(g.gates, ax)
    palette = [TRAJ_COLOR, BASE_COLOR] + [matplotlib.colormaps["tab10"](k) for k in range(2, 10)]
    run_order = list(dict.fromkeys(tr.run for tr in traces))
    titles = {rc.label: rc.title or rc.label for rc in outcome.runs}
    lines, dots = [], []
    for i in range(len(paths)):
        k = run_order.index(traces[i].run) if len(run_order) > 1 else i
        color = palette[k % len(palette)]
        label = titles.get(traces[i].run) if len(run_order) > 1 and traces[i].start == 0 \
            else None
        if ax.name == "3d":
            (ln,) = ax.plot([], [], [], color=color, lw=1.2, label=label)
            (dt,) = ax.plot([], [], [], "o", color=color, ms=5)
        else:
            (ln,) = ax.plot([], [], color=color, lw=1.2, label=label)
            (dt,) = ax.plot([], [], "o", color=color, ms=5)
        lines.append(ln)
        dots.append(dt)
    if len(run_order) > 1:
        ax.legend(fontsize=6, loc="upper right")
    allp = np.vstack([curve0] + [p for p in paths if p is not None]
                     + ([np.array([gt["center"] for gt in g.gates])] if g.gates else []))
    if ax.name == "3d":
        equal_3d(ax, allp)
    else:
        ok = allp[np.all(np.isfinite(allp), axis=-1)]
        lo, hi = ok.min(axis=0), ok.max(axis=0)
        pad = 0.08 * float(np.max(hi - lo))
        ax.set_xlim(lo[0] - pad, hi[0] + pad)
        ax.set_ylim(lo[1] - pad, hi[1] + pad)
    xyz_labels(ax, 3 if ax.name == "3d" else 2)
    if ax.name != "3d":
        ax.set_aspect("equal", adjustable="box")        # the limits stay, the box adapts
    _few_ticks(ax)
    if ax.name == "3d":
        fig.subplots_adjust(left=0.0, right=0.95, bottom=0.03, top=0.95)
    title = ax.set_title("", fontsize=8)
    t = traces[0].t
    times = np.linspace(t[0], t[-1], frames)
    curve_table = g.curve_at.get(lab0) if not tool_mode else None
    keys = np.array(sorted(curve_table)) if curve_table else None

    dynamic = lines + dots + [title]
    if curve_table:
        dynamic.append(cline)
    for art in dynamic:
        art.set_animated(True)
    if not static_obstacles:
        for a in obs_artists:
            a.remove()
        obs_artists = []
    fig.canvas.draw()
    background = fig.canvas.copy_from_bbox(fig.bbox)
    images = []
    for k in range(frames):
        tk = times[k]
        for tr_i, (p, ln, dt) in enumerate(zip(paths, lines, dots, strict=True)):
            tt = traces[tr_i].t
            j = int(np.searchsorted(tt, tk, side="right"))
            j0 = int(np.searchsorted(tt, tk - TRAIL_S)) if curve_table else 0
            q = p[min(j0, max(j, 1) - 1):max(j, 1)]
            q = q[np.all(np.isfinite(q), axis=-1)]
            if not len(q):
                continue
            if ax.name == "3d":
                ln.set_data_3d(q[:, 0], q[:, 1], q[:, 2])
                dt.set_data_3d([q[-1, 0]], [q[-1, 1]], [q[-1, 2]])
            else:
                ln.set_data(q[:, 0], q[:, 1])
                dt.set_data([q[-1, 0]], [q[-1, 1]])
        if curve_table:
            cp = curve_table[float(keys[np.argmin(np.abs(keys - tk))])]
            if ax.name == "3d":
                cline.set_data_3d(cp[:, 0], cp[:, 1], cp[:, 2])
            else:
                cline.set_data(cp[:, 0], cp[:, 1])
        title.set_text(f"{outcome.scenario.title}   t = {tk:5.1f} s")
        fig.canvas.restore_region(background)
        extra = []
        if not static_obstacles:
            extra = plot_obstacles(obstacles, ax, t=tk)
        for art in extra + dynamic:
            if art in (title,):
                fig.draw_artist(art)
            else:
                ax.draw_artist(art)
        for art in extra:
            art.remove()
        buf = np.asarray(fig.canvas.buffer_rgba())
        images.append(Image.fromarray(buf[..., :3].copy()))
    pal = images[-1].quantize(colors=128, method=Image.Quantize.MEDIANCUT)
    frames_p = [im.quantize(palette=pal, dither=Image.Dither.NONE) for im in images]
    frames_p[0].save(path, save_all=True, append_images=frames_p[1:], duration=int(1000 / FPS),
                     loop=0, optimize=False, disposal=1)
    return path
