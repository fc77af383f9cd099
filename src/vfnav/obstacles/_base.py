"""The obstacle record, the `Obstacle` base class and shared helpers.

The closest point of an obstacle set O(t) to a robot position x (Rezende 2022, (3.61)),

    x_o*(x, t) = argmin_{x_o in O(t)} ||x - x_o||^2,

gives the distance vector D_o = x - x_o* (3.62) and the distance D_o = ||D_o|| (3.63). Every
obstacle kind answers this query through one kernel, ``_closest_flat``, on checked ``(m, n)``
arrays; the public ``closest`` validates, flattens the leading axes and reshapes the answer.
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from dataclasses import dataclass, fields
from typing import Any

import numpy as np
from numpy.typing import ArrayLike

from vfnav._validation import as_finite_array, as_finite_scalar, as_points, expected

__all__ = ["ObstacleClosest", "Obstacle"]

#: Number of array elements a kernel handles at once (queries x edges), to bound memory.
CHUNK_ELEMENTS = 1 << 20


@dataclass(frozen=True, eq=False)
class ObstacleClosest:
    """Closest point of an obstacle to query points, (3.61)-(3.63).

    Leading axes ``(...)`` are those of the query points ``p``; one point of shape ``(n,)`` gives
    fields without leading axes (numpy scalars for the scalar fields).

    Parameters
    ----------
    point : numpy.ndarray, shape (..., n)
        Closest point x_o* of the solid obstacle to ``p`` in the world frame, m (3.61). It is ``p``
        itself when ``p`` is inside or on the obstacle.
    vector : numpy.ndarray, shape (..., n)
        Distance vector D_o = p - x_o*, m (3.62). Zero inside the obstacle.
    distance : numpy.ndarray, shape (...)
        Distance D_o = ||D_o|| >= 0 to the solid, m (3.63). Zero inside or on the surface.
    signed_distance : numpy.ndarray, shape (...)
        Signed distance to the surface, m: equals ``distance`` outside, minus the distance to the
        nearest surface point inside. Point clouds have no inside and give ``distance``.
    inside : numpy.ndarray of bool, shape (...)
        True where ``p`` lies in the closed solid (``distance == 0``). Always False for a point
        cloud.
    normal : numpy.ndarray, shape (..., n)
        Unit outward normal at the nearest surface point, dimensionless. Equals
        ``vector / distance`` outside; inside and on the surface it is the outward normal of the
        nearest surface point. Where that point is not unique (the centre of a sphere, a point of a
        cloud) a fixed unit vector is returned (the first basis vector, or for a capsule a fixed
        direction orthogonal to its axis).
    velocity : numpy.ndarray, shape (..., n)
        Rate of change of the closest point at fixed ``p``, ``d x_o*/dt``, in the world frame, m/s,
        so that the partial time derivative of the distance vector (3.62) is
        ``dD_o/dt = -velocity``. Zeros for static obstacles. For an obstacle translating with
        velocity ``v`` it is ``(I - jacobian) v``: the normal part of ``v`` plus the sliding of the
        closest point along the surface; the material velocity of the obstacle is ``v`` itself
        (`Moving.center_velocity`). Zero inside (``x_o* = p`` there).
    jacobian : numpy.ndarray, shape (..., n, n)
        Derivative ``d x_o* / d p`` of the closest point with respect to the query point,
        dimensionless, so that ``dD_o/dp = I - jacobian``. The identity inside the obstacle.
        Undefined where the closest point jumps (points with several closest points); there a
        one-sided value is returned.
    index : numpy.ndarray of int, shape (...)
        Which member of an `ObstacleSet` is the nearest; -1 for a single obstacle.
    """

    point: np.ndarray
    vector: np.ndarray
    distance: np.ndarray
    signed_distance: np.ndarray
    inside: np.ndarray
    normal: np.ndarray
    velocity: np.ndarray
    jacobian: np.ndarray
    index: np.ndarray

    @property
    def surface_point(self) -> np.ndarray:
        """Nearest point of the obstacle's surface, shape (..., n), m.

        Equals `point` outside; inside it is ``p - signed_distance * normal``.
        """
        p = self.point + self.vector
        return p - np.asarray(self.signed_distance)[..., None] * self.normal


def finish(
    P: np.ndarray,
    point: np.ndarray,
    signed: np.ndarray,
    inside: np.ndarray,
    normal: np.ndarray,
    jacobian: np.ndarray,
    velocity: np.ndarray | None = None,
    index: np.ndarray | None = None,
) -> ObstacleClosest:
    """Assemble a flat record: vector and distance come from ``P - point`` (kernels use this)."""
    vector = P - point
    distance = np.where(inside, 0.0, np.linalg.norm(vector, axis=-1))
    signed = np.where(inside, signed, distance)
    if velocity is None:
        velocity = np.zeros_like(P)
    if index is None:
        index = np.full(P.shape[0], -1, dtype=np.intp)
    return ObstacleClosest(
        point=point,
        vector=vector,
        distance=distance,
        signed_distance=signed,
        inside=np.asarray(inside, dtype=bool),
        normal=normal,
        velocity=velocity,
        jacobian=jacobian,
        index=index,
    )


def shaped(rec: ObstacleClosest, lead: tuple[int, ...]) -> ObstacleClosest:
    """Give every field of a flat record the leading axes ``lead``; 0-d fields become scalars."""
    out: dict[str, Any] = {}
    for f in fields(rec):
        a = getattr(rec, f.name)
        a = a.reshape(lead + a.shape[1:])
        out[f.name] = a[()] if a.ndim == 0 else a
    return ObstacleClosest(**out)


def as_vector(x: Any, name: str, dim: int | None = None, min_dim: int = 1) -> np.ndarray:
    """Check a finite vector of shape ``(dim,)`` (any size >= ``min_dim`` when ``dim`` is None)."""
    a = as_finite_array(x, name)
    if dim is not None:
        if a.shape != (dim,):
            raise expected(name, f"have shape ({dim},)", a.shape)
    elif a.ndim != 1 or a.shape[0] < min_dim:
        want = "have shape (n,)" if min_dim <= 1 else f"have shape (n,) with n >= {min_dim}"
        raise expected(name, want, a.shape)
    return a


def readonly(a: np.ndarray) -> np.ndarray:
    """Return a read-only copy of ``a``."""
    a = np.array(a, dtype=np.float64)
    a.flags.writeable = False
    return a


def unit_rows(v: np.ndarray, norm: np.ndarray, fallback: np.ndarray) -> np.ndarray:
    """Rows of ``v`` divided by ``norm``; rows with ``norm == 0`` get ``fallback``."""
    ok = norm > 0.0
    safe = np.where(ok, norm, 1.0)
    return np.where(ok[:, None], v / safe[:, None], fallback)


def chunks(m: int, per_row: int) -> list[slice]:
    """Slices of ``range(m)`` so that each chunk holds about `CHUNK_ELEMENTS` elements."""
    step = max(1, CHUNK_ELEMENTS // max(1, per_row))
    return [slice(i, min(i + step, m)) for i in range(0, max(m, 1), step)]


class Obstacle(ABC):
    """An obstacle: a closed set O(t) in R^n with a closest-point query (3.61)-(3.63).

    Subclasses implement the property `dim` and the kernel ``_closest_flat(P, t)``, which takes
    checked points of shape ``(m, n)`` and a float time and returns an `ObstacleClosest` whose
    fields have a leading axis of length ``m`` (build it with ``vfnav.obstacles._base.finish``).
    Shapes that support ray casting also implement ``_ray_cast_flat(origin, D, t)``.
    """

    @property
    @abstractmethod
    def dim(self) -> int:
        """Dimension n of the space the obstacle lives in."""

    @abstractmethod
    def _closest_flat(self, P: np.ndarray, t: float) -> ObstacleClosest:
        """Kernel of `closest` on checked points ``P`` of shape (m, n)."""

    def closest(self, p: ArrayLike, t: float = 0.0) -> ObstacleClosest:
        """Closest obstacle point x_o* to ``p`` at time ``t``, (3.61)-(3.63).

        Parameters
        ----------
        p : array_like, shape (..., n)
            Query points (robot positions) in the world frame, m.
        t : float, optional
            Time, s. Static obstacles ignore it.

        Returns
        -------
        ObstacleClosest
            Closest point, distance vector D_o = p - x_o* (3.62), distance D_o (3.63), signed
            distance, inside flag, normal, velocity, Jacobian and member index, with the leading
            axes of ``p``.
        """
        pts = as_points(p, self.dim, "p")
        tt = as_finite_scalar(t, "t")
        lead = pts.shape[:-1]
        return shaped(self._closest_flat(pts.reshape(-1, self.dim), tt), lead)

    def ray_cast(self, origin: ArrayLike, directions: ArrayLike, t: float = 0.0) -> np.ndarray:
        """Distance along rays to the first point of the solid obstacle.

        Parameters
        ----------
        origin : array_like, shape (n,)
            Common start point of the rays in the world frame, m.
        directions : array_like, shape (..., n)
            Ray directions in the world frame; normalised here, so any non-zero length works.
        t : float, optional
            Time, s.

        Returns
        -------
        numpy.ndarray, shape (...)
            Range along each ray to the first obstacle point, m: 0 when ``origin`` is inside the
            obstacle, ``inf`` for rays that miss.

        Raises
        ------
        TypeError
            If this kind of obstacle cannot be ray cast (a point cloud has no extent).
        """
        o = as_vector(origin, "origin", self.dim)
        d = as_points(directions, self.dim, "directions")
        tt = as_finite_scalar(t, "t")
        lead = d.shape[:-1]
        D = d.reshape(-1, self.dim)
        norm = np.linalg.norm(D, axis=-1)
        if np.any(norm <= 0.0):
            raise expected(
                "directions", "have non-zero rows", f"{int(np.sum(norm <= 0))} zero rows"
            )
        r = self._ray_cast_flat(o, D / norm[:, None], tt).reshape(lead)
        return r[()] if r.ndim == 0 else r

    def _ray_cast_flat(self, origin: np.ndarray, D: np.ndarray, t: float) -> np.ndarray:
        """Kernel of `ray_cast`: unit directions ``D`` of shape (m, n) -> ranges (m,)."""
        raise TypeError(f"{type(self).__name__} obstacles cannot be ray cast")
