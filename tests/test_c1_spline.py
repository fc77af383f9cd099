"""The C1 concatenation of cubic pieces (the thesis' racing path's continuity).

Oracles: the waypoints themselves, the Catmull-Rom tangents computed here from the waypoints
and sites, and one-sided limits of the derivatives at the joins (evaluated just left and right
of each site): r and r' continuous, r'' jumping.
"""

from __future__ import annotations

import numpy as np
import pytest

from vfnav.curves import Spline

WAYPOINTS = np.array([[0.0, 0.0, 2.0], [20.0, -5.0, 3.0], [38.0, 5.0, 4.0], [40.0, 22.0, 5.0],
                      [22.0, 30.0, 4.0], [2.0, 26.0, 3.0]])
#: Offset of the one-sided evaluations from a join, in the parameter (m of polygon length):
#: the derivatives change by about |r'''| EPS there, far below the checked tolerances.
EPS = 1e-7


@pytest.mark.parametrize("closed", [True, False])
def test_c1_spline_interpolates_with_catmull_rom_tangents(closed: bool) -> None:
    c = Spline.c1_through(WAYPOINTS, closed)
    s = c.sites
    r, dr = c.derivatives(s, order=1)
    np.testing.assert_allclose(r, WAYPOINTS, atol=1e-12)     # float roundings of ~40 m
    pts = np.vstack([WAYPOINTS, WAYPOINTS[:1]]) if closed else WAYPOINTS
    ss = np.concatenate([s, [c.interval[1]]]) if closed else s
    for i in range(1, len(pts) - 1):                           # interior sites
        m = (pts[i + 1] - pts[i - 1]) / (ss[i + 1] - ss[i - 1])
        np.testing.assert_allclose(dr[i], m, rtol=1e-10, atol=1e-12)


def test_c1_spline_is_c1_but_not_c2_at_the_joins() -> None:
    c = Spline.c1_through(WAYPOINTS, True)
    joins = c.sites[1:]
    left = c.derivatives(joins - EPS, order=2)
    right = c.derivatives(joins + EPS, order=2)
    scale = np.abs(left[2]).max()
    np.testing.assert_allclose(left[0], right[0], atol=1e-5)   # |r'| 2 EPS ~ 1e-6 m
    np.testing.assert_allclose(left[1], right[1], atol=1e-4)   # |r''| 2 EPS
    jumps = np.linalg.norm(left[2] - right[2], axis=-1)
    assert np.all(jumps > 1e-3 * scale)                        # r'' jumps at every join
    smooth = Spline.through(WAYPOINTS, True)                   # the quintic does not
    a = smooth.derivatives(smooth.sites[1:] - EPS, order=2)[2]
    b = smooth.derivatives(smooth.sites[1:] + EPS, order=2)[2]
    assert np.max(np.linalg.norm(a - b, axis=-1)) < 1e-4 * scale


def test_c1_spline_closes_with_a_continuous_tangent() -> None:
    c = Spline.c1_through(WAYPOINTS, True)
    s0, s1 = c.interval
    a = c.derivatives(np.array([s0 + EPS]), order=1)
    b = c.derivatives(np.array([s1 - EPS]), order=1)
    np.testing.assert_allclose(a[0], b[0], atol=1e-5)
    np.testing.assert_allclose(a[1], b[1], atol=1e-4)
