"""A simulated planar range scanner (2D LiDAR) with exact ray casting.

It stands in for the laser scanner of the thesis' ground-robot experiment, in which the robot sees
cones (circles) and takes the closest obstacle point (3.61) from the scan: ``scan(...)
.as_point_cloud().closest(p)``.
"""

from __future__ import annotations

import operator
from collections.abc import Iterable
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike

from vfnav._validation import as_finite_scalar, as_nonnegative, as_positive, expected

from ._base import Obstacle, as_vector, readonly
from .cloud import PointCloud
from .composite import ObstacleSet

__all__ = ["RangeScanner", "ScanResult", "FULL_CIRCLE_RTOL"]

#: Relative tolerance under which a field of view counts as the full circle 2 pi (so that the
#: beams do not repeat the first one at +pi).
FULL_CIRCLE_RTOL = 1e-12


@dataclass(frozen=True, eq=False)
class ScanResult:
    """One planar scan.

    Parameters
    ----------
    ranges : numpy.ndarray, shape (n_beams,)
        Reading of each beam, m, in [0, max_range]; ``max_range`` for beams that return nothing.
    angles : numpy.ndarray, shape (n_beams,)
        Beam angles in the sensor frame, measured from the heading ``theta``, rad.
    points : numpy.ndarray, shape (k, 2)
        World-frame points of the beams whose reading is below ``max_range``, m, in beam order.
    hit : numpy.ndarray of bool, shape (n_beams,)
        Which beams gave a point (``ranges < max_range``).
    pose : numpy.ndarray, shape (3,)
        Sensor pose ``(x, y, theta)`` in the world frame, m, m, rad: the robot's pose composed
        with the scanner's mount.
    max_range : float
        Largest reading of the scanner, m.
    """

    ranges: np.ndarray
    angles: np.ndarray
    points: np.ndarray
    hit: np.ndarray
    pose: np.ndarray
    max_range: float

    def as_point_cloud(self) -> PointCloud:
        """The hit points as an obstacle.

        Returns
        -------
        PointCloud
            Cloud of `points`, shape (k, 2), world frame.

        Raises
        ------
        ValueError
            If no beam hit anything (a cloud needs at least one point).
        """
        return PointCloud(self.points)


class RangeScanner:
    """Simulated planar range scanner: exact ray casting with optional seeded Gaussian noise.

    The scanner is mounted on the robot at ``mount = (x, y, yaw)`` in the body frame (x ahead,
    y to the left): a scan from the robot's pose ``(x_r, y_r, theta_r)`` casts from
    ``(x_r, y_r) + R(theta_r) (x, y)`` with heading ``theta_r + yaw``, so a field of view under
    360 degrees looks where the robot looks. Beams are spread over the field of view about the
    sensor's heading: for the full circle, ``n_beams``
    angles ``-pi + 2 pi i / n_beams``; otherwise ``n_beams`` evenly spaced angles from ``-fov/2``
    to ``fov/2`` inclusive (a single beam looks straight ahead). The noise of a scan is a pure
    function of ``(seed, t)``: the same seed and time give the same noise, different times give
    independent noise, and no state is kept between scans.

    Parameters
    ----------
    n_beams : int, optional
        Number of beams, >= 1.
    max_range : float, optional
        Largest reading, m, > 0; beams that meet nothing closer read ``max_range``.
    fov : float, optional
        Field of view, rad, in (0, 2 pi].
    noise_std : float, optional
        Standard deviation of the Gaussian noise added to the ranges of beams that hit, m, >= 0;
        noisy ranges are clipped to [0, max_range].
    seed : int or None, optional
        Seed (>= 0) of the noise; ``None`` draws fresh entropy for every scan.
    mount : array_like, shape (3,), optional
        Pose ``(x, y, yaw)`` of the scanner in the robot's body frame, m, m, rad (default at
        the robot's origin, looking ahead).
    """

    def __init__(
        self,
        n_beams: int = 360,
        max_range: float = 10.0,
        fov: float = 2.0 * np.pi,
        noise_std: float = 0.0,
        seed: int | None = None,
        mount: ArrayLike = (0.0, 0.0, 0.0),
    ) -> None:
        try:
            nb = operator.index(n_beams)
        except TypeError as exc:
            raise expected("n_beams", "be an integer", repr(n_beams)) from exc
        if nb < 1:
            raise expected("n_beams", "be >= 1", nb)
        self._n = nb
        self._max = as_positive(max_range, "max_range")
        self._fov = as_positive(fov, "fov")
        if self._fov > 2.0 * np.pi * (1.0 + FULL_CIRCLE_RTOL):
            raise expected("fov", "be <= 2 pi", self._fov)
        self._noise = as_nonnegative(noise_std, "noise_std")
        if seed is not None:
            try:
                seed = operator.index(seed)
            except TypeError as exc:
                raise expected("seed", "be a non-negative integer or None", repr(seed)) from exc
            if seed < 0:
                raise expected("seed", "be a non-negative integer or None", seed)
        self._seed = seed
        self._mount = readonly(as_vector(mount, "mount", 3))
        if abs(self._fov - 2.0 * np.pi) <= FULL_CIRCLE_RTOL * 2.0 * np.pi:
            a = -np.pi + 2.0 * np.pi * np.arange(nb) / nb
        elif nb == 1:
            a = np.zeros(1)
        else:
            a = np.linspace(-0.5 * self._fov, 0.5 * self._fov, nb)
        a.flags.writeable = False
        self._angles = a

    @property
    def n_beams(self) -> int:
        """Number of beams."""
        return self._n

    @property
    def max_range(self) -> float:
        """Largest reading, m."""
        return self._max

    @property
    def fov(self) -> float:
        """Field of view, rad."""
        return self._fov

    @property
    def noise_std(self) -> float:
        """Standard deviation of the range noise, m."""
        return self._noise

    @property
    def seed(self) -> int | None:
        """Seed of the noise."""
        return self._seed

    @property
    def mount(self) -> np.ndarray:
        """Pose ``(x, y, yaw)`` of the scanner in the body frame, m, m, rad."""
        return self._mount

    def sensor_pose(self, pose: ArrayLike) -> np.ndarray:
        """The scanner's pose in the world frame for a robot pose.

        Parameters
        ----------
        pose : array_like, shape (3,)
            Robot pose ``(x, y, theta)`` in the world frame, m, m, rad.

        Returns
        -------
        numpy.ndarray, shape (3,)
            ``(x, y, theta)`` of the scanner: the pose composed with :attr:`mount`.
        """
        ps = as_vector(pose, "pose", 3)
        c, s = np.cos(ps[2]), np.sin(ps[2])
        mx, my, myaw = self._mount
        return np.array([ps[0] + c * mx - s * my, ps[1] + s * mx + c * my, ps[2] + myaw])

    @property
    def angles(self) -> np.ndarray:
        """Beam angles in the sensor frame, shape (n_beams,), rad."""
        return self._angles

    def __repr__(self) -> str:
        return (
            f"RangeScanner(n_beams={self._n}, max_range={self._max}, fov={self._fov}, "
            f"noise_std={self._noise}, seed={self._seed}, mount={self._mount.tolist()})"
        )

    def _generator(self, t: float) -> np.random.Generator:
        if self._seed is None:
            return np.random.default_rng()
        bits = int(np.float64(t + 0.0).view(np.uint64))
        return np.random.default_rng([self._seed, bits & 0xFFFFFFFF, bits >> 32])

    def scan(
        self,
        pose: ArrayLike,
        obstacles: Obstacle | Iterable[Obstacle],
        t: float = 0.0,
        rng: np.random.Generator | None = None,
    ) -> ScanResult:
        """Cast every beam from the scanner on a robot at ``pose`` against the obstacles.

        Parameters
        ----------
        pose : array_like, shape (3,)
            Robot pose ``(x, y, theta)`` in the world frame: position, m, and heading, rad
            (the scanner sits at :attr:`mount` on it; see :meth:`sensor_pose`).
        obstacles : Obstacle or iterable of Obstacle
            Planar obstacles (dim 2) that can be ray cast: `Sphere` (circle), `Box`, `Capsule`,
            `Polygon`, and `Moving` / `ObstacleSet` of these. An empty iterable is an empty
            world (every beam reads ``max_range``).
        t : float, optional
            Time, s; it places moving obstacles and selects the noise.
        rng : numpy.random.Generator or None, optional
            Noise source to use instead of the one derived from ``(seed, t)``.

        Returns
        -------
        ScanResult
            Ranges, beam angles, world-frame hit points and hit mask.

        Raises
        ------
        TypeError
            If an obstacle cannot be ray cast (a `PointCloud`).
        """
        ps = self.sensor_pose(pose)
        tt = as_finite_scalar(t, "t")
        if isinstance(obstacles, Obstacle):
            ob: Obstacle | None = obstacles
        else:
            members = list(obstacles)
            ob = ObstacleSet(members) if members else None
        if ob is not None and ob.dim != 2:
            raise expected("obstacles", "be planar (dim 2)", f"dim {ob.dim}")
        if rng is not None and not isinstance(rng, np.random.Generator):
            raise TypeError(
                f"Expected `rng` to be a numpy Generator or None, got {type(rng).__name__}"
            )
        xy = ps[:2]
        ang = ps[2] + self._angles
        D = np.stack([np.cos(ang), np.sin(ang)], axis=-1)
        r = ob._ray_cast_flat(xy, D, tt) if ob is not None else np.full(self._n, np.inf)
        met = r <= self._max
        ranges = np.where(met, r, self._max)
        if self._noise > 0.0:
            gen = rng if rng is not None else self._generator(tt)
            noise = gen.normal(0.0, self._noise, self._n)  # drawn for every beam: reproducible
            ranges = np.where(met, np.clip(ranges + noise, 0.0, self._max), self._max)
        hit = ranges < self._max
        points = xy + ranges[hit, None] * D[hit]
        return ScanResult(
            ranges=ranges, angles=self._angles, points=points, hit=hit, pose=ps, max_range=self._max
        )
