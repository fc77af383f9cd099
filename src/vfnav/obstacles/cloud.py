"""Point-cloud obstacles (a LiDAR or range scan): the obstacle set is a finite set of points."""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike
from scipy.spatial import cKDTree

from vfnav._validation import as_finite_array, expected

from ._base import Obstacle, ObstacleClosest, finish, readonly, unit_rows

__all__ = ["PointCloud"]


class PointCloud(Obstacle):
    """Finite set of obstacle points, queried through a k-d tree (`scipy.spatial.cKDTree`).

    The closest point x_o* (3.61) is the nearest cloud point. A cloud has no interior: `inside`
    is always False and `signed_distance` equals `distance`; the Jacobian of the closest point is
    zero (it is piecewise constant).

    Parameters
    ----------
    points : array_like, shape (k, n)
        Obstacle points in the world frame, m; k >= 1.
    """

    def __init__(self, points: ArrayLike) -> None:
        pts = as_finite_array(points, "points")
        if pts.ndim != 2 or pts.shape[1] < 1:
            raise expected("points", "have shape (k, n)", pts.shape)
        if pts.shape[0] < 1:
            raise expected("points", "hold at least one point", "0 points")
        self._points = readonly(pts)
        self._tree = cKDTree(self._points)
        self._fallback = np.eye(pts.shape[1])[0]

    @property
    def dim(self) -> int:
        """Dimension n of the space."""
        return self._points.shape[1]

    @property
    def points(self) -> np.ndarray:
        """The cloud, shape (k, n), m."""
        return self._points

    def __len__(self) -> int:
        return self._points.shape[0]

    def __repr__(self) -> str:
        return f"PointCloud(<{len(self)} points in R^{self.dim}>)"

    def _closest_flat(self, P: np.ndarray, t: float) -> ObstacleClosest:
        m, n = P.shape
        if m == 0:
            idx = np.zeros(0, dtype=np.intp)
        else:
            _, idx = self._tree.query(P, k=1)
        point = self._points[idx]
        v = P - point
        normal = unit_rows(v, np.linalg.norm(v, axis=-1), self._fallback)
        inside = np.zeros(m, dtype=bool)
        return finish(P, point, np.zeros(m), inside, normal, np.zeros((m, n, n)))
