"""Plot primitives: 3D axes whose labels stay readable."""
import numpy as np
import pytest
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure

from vfnav.plotting import equal_3d, xyz_labels


def _boxes_overlap(a, b) -> bool:
    return a.x0 < b.x1 and b.x0 < a.x1 and a.y0 < b.y1 and b.y0 < a.y1


@pytest.mark.parametrize("span", [
    (6.0, 6.0, 1.6),    # the knot: a flat z axis drawn a quarter as tall as the widest
    (5.0, 8.0, 1.5),    # quad-obstacles: long in y, where the y label met the tick labels
    (4.0, 4.0, 4.0),    # a cube
    (10.0, 0.5, 0.2),   # long and thin
])
def test_3d_axis_labels_clear_of_tick_labels(span):
    t = np.linspace(0, 2 * np.pi, 200)
    pts = np.c_[np.cos(t), np.sin(2 * t), np.sin(3 * t)] * np.asarray(span) / 2
    fig = Figure(figsize=(6, 5))
    FigureCanvasAgg(fig)
    ax = fig.add_subplot(projection="3d")
    ax.plot(*pts.T)
    equal_3d(ax, pts)
    xyz_labels(ax, 3)
    fig.canvas.draw()
    r = fig.canvas.get_renderer()
    for axis in (ax.xaxis, ax.yaxis, ax.zaxis):
        label = axis.label.get_window_extent(r)
        ticks = [tl.get_window_extent(r) for tl in axis.get_ticklabels()
                 if tl.get_visible() and tl.get_text()]
        assert len(ticks) >= 2, f"{axis.axis_name}: fewer than two tick labels"
        for box in ticks:
            assert not _boxes_overlap(label, box), f"{axis.axis_name} label overlaps a tick label"
        # neighbouring tick labels of one axis do not run into each other
        for a, b in zip(ticks, ticks[1:], strict=False):
            assert not _boxes_overlap(a, b), f"{axis.axis_name} tick labels overlap"
