"""Obstacle geometry for collision-free navigation (Rezende 2022, Section 3.4).

For a robot position x and time t every obstacle gives the closest point of the obstacle set
x_o*(x, t) (3.61), the distance vector D_o = x - x_o* (3.62) and the distance D_o = ||D_o|| (3.63),
plus the velocity of the closest point for the feed-forward of moving obstacles; see
`ObstacleClosest`.

Kinds: `Sphere`, `Box`, `Capsule`, `Polygon`, `PointCloud`; `Moving` translates any of them along a
path, `ObstacleSet` is their union; `RangeScanner` simulates a planar laser scanner.
"""

from ._base import Obstacle, ObstacleClosest
from .cloud import PointCloud
from .composite import FD_STEP, Moving, ObstacleSet
from .scanner import RangeScanner, ScanResult
from .shapes import ORTHONORMAL_ATOL, Box, Capsule, Polygon, Sphere

__all__ = [
    "Obstacle",
    "ObstacleClosest",
    "Sphere",
    "Box",
    "Capsule",
    "Polygon",
    "PointCloud",
    "Moving",
    "ObstacleSet",
    "RangeScanner",
    "ScanResult",
    "FD_STEP",
    "ORTHONORMAL_ATOL",
]
