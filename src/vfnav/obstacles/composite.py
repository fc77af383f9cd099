"""Obstacles built from others: `Moving` (a translating shape) and `ObstacleSet` (a union)."""

from __future__ import annotations

from collections.abc import Callable, Iterable, Iterator
from dataclasses import fields

import numpy as np
from numpy.typing import ArrayLike

from vfnav._validation import as_finite_array, as_finite_scalar, as_positive, expected

from ._base import Obstacle, ObstacleClosest

__all__ = ["Moving", "ObstacleSet", "FD_STEP"]

#: Default time step, s, of the central difference (c(t + h) - c(t - h)) / 2h that gives the
#: centre velocity of a `Moving` obstacle without an explicit velocity: truncation error
#: O(h^2 |c'''|) ~ 1e-10 m/s and rounding error ~ eps |c| / h ~ 1e-11 |c| m/s for paths that vary
#: on a time scale of about 1 s.
FD_STEP = 1e-5


class Moving(Obstacle):
    """A static shape translated along a path: O(t) = { x + center(t) : x in obstacle }.

    The shape is given in its own frame, whose origin moves along ``center(t)``; define it about
    the origin (``Sphere(np.zeros(2), 0.5)``) so that ``center(t)`` is its centre. The closest
    point (3.61) is that of the shape at ``p - center(t)``, shifted by ``center(t)``, and its
    velocity at fixed ``p`` is ``(I - jacobian) center_velocity(t)`` plus any motion of the
    shape itself (so ``Moving`` may be nested).

    Parameters
    ----------
    obstacle : Obstacle
        The shape, in its own frame.
    center : callable
        ``center(t) -> array_like, shape (n,)``: position at time ``t`` (s) of the origin of the
        shape's frame in the world frame, m.
    velocity : callable or None, optional
        ``velocity(t) -> array_like, shape (n,)``: derivative of ``center``, m/s. ``None`` uses the
        central difference ``(center(t + h) - center(t - h)) / (2 h)`` with ``h = fd_step``; then
        ``center`` must accept times down to ``t - h`` (slightly negative at t = 0).
    fd_step : float, optional
        Step h of that central difference, s, > 0 (default `FD_STEP` = 1e-5 s).
    """

    def __init__(
        self,
        obstacle: Obstacle,
        center: Callable[[float], ArrayLike],
        velocity: Callable[[float], ArrayLike] | None = None,
        fd_step: float = FD_STEP,
    ) -> None:
        if not isinstance(obstacle, Obstacle):
            raise TypeError(f"Expected `obstacle` to be an Obstacle, got {type(obstacle).__name__}")
        if not callable(center):
            raise TypeError(
                f"Expected `center` to be callable t -> (n,), got {type(center).__name__}"
            )
        if velocity is not None and not callable(velocity):
            raise TypeError(
                "Expected `velocity` to be callable t -> (n,) or None, "
                f"got {type(velocity).__name__}"
            )
        self._obstacle = obstacle
        self._center = center
        self._velocity = velocity
        self._h = as_positive(fd_step, "fd_step")

    @property
    def dim(self) -> int:
        """Dimension n of the space."""
        return self._obstacle.dim

    @property
    def obstacle(self) -> Obstacle:
        """The shape in its own frame."""
        return self._obstacle

    def __repr__(self) -> str:
        return f"Moving({self._obstacle!r}, center={self._center!r})"

    def _call(self, fun: Callable[[float], ArrayLike], t: float, name: str) -> np.ndarray:
        v = as_finite_array(fun(t), name)
        if v.shape != (self.dim,):
            raise expected(name, f"have shape ({self.dim},)", v.shape)
        return v

    def _offset(self, t: float) -> np.ndarray:
        return self._call(self._center, t, "center(t)")

    def _center_velocity(self, t: float) -> np.ndarray:
        if self._velocity is not None:
            return self._call(self._velocity, t, "velocity(t)")
        h = self._h
        return (
            self._call(self._center, t + h, "center(t)")
            - self._call(self._center, t - h, "center(t)")
        ) / (2.0 * h)

    def center_position(self, t: float = 0.0) -> np.ndarray:
        """Position of the shape's frame origin at time ``t``.

        Parameters
        ----------
        t : float, optional
            Time, s.

        Returns
        -------
        numpy.ndarray, shape (n,)
            ``center(t)`` in the world frame, m.
        """
        return self._offset(as_finite_scalar(t, "t"))

    def center_velocity(self, t: float = 0.0) -> np.ndarray:
        """Velocity of the shape's frame origin (the material velocity of every obstacle point).

        Parameters
        ----------
        t : float, optional
            Time, s.

        Returns
        -------
        numpy.ndarray, shape (n,)
            ``velocity(t)``, or its central difference when no velocity was given, m/s.
        """
        return self._center_velocity(as_finite_scalar(t, "t"))

    def _closest_flat(self, P: np.ndarray, t: float) -> ObstacleClosest:
        c = self._offset(t)
        v = self._center_velocity(t)
        rec = self._obstacle._closest_flat(P - c, t)
        # x_o*(p, t) = c(t) + s(p - c(t), t)  =>  d x_o*/dt = (I - ds/dp) c' + ds/dt.
        vel = rec.velocity + v - rec.jacobian @ v
        return ObstacleClosest(
            point=rec.point + c,
            vector=rec.vector,
            distance=rec.distance,
            signed_distance=rec.signed_distance,
            inside=rec.inside,
            normal=rec.normal,
            velocity=vel,
            jacobian=rec.jacobian,
            index=rec.index,
        )

    def _ray_cast_flat(self, origin: np.ndarray, D: np.ndarray, t: float) -> np.ndarray:
        return self._obstacle._ray_cast_flat(origin - self._offset(t), D, t)


class ObstacleSet(Obstacle):
    """Union of obstacles: the closest point (3.61) over all members, the nearest one winning.

    The member with the smallest signed distance wins (the nearest one outside, the deepest one
    inside; the first on ties) and its index is reported in `ObstacleClosest.index`. The index is
    that of the direct member, also when members are themselves sets.

    Parameters
    ----------
    obstacles : iterable of Obstacle
        Members, at least one, all of the same dimension.
    """

    def __init__(self, obstacles: Iterable[Obstacle]) -> None:
        if isinstance(obstacles, Obstacle):
            raise TypeError("Expected `obstacles` to be an iterable of Obstacle, got one Obstacle")
        try:
            members = tuple(obstacles)
        except TypeError as exc:
            raise TypeError(
                "Expected `obstacles` to be an iterable of Obstacle, "
                f"got {type(obstacles).__name__}"
            ) from exc
        if not members:
            raise expected("obstacles", "hold at least one obstacle", "an empty collection")
        for i, ob in enumerate(members):
            if not isinstance(ob, Obstacle):
                raise TypeError(
                    f"Expected `obstacles[{i}]` to be an Obstacle, got {type(ob).__name__}"
                )
            if ob.dim != members[0].dim:
                raise expected(f"obstacles[{i}]", f"have dim {members[0].dim}", ob.dim)
        self._members = members

    @property
    def dim(self) -> int:
        """Dimension n of the space."""
        return self._members[0].dim

    @property
    def members(self) -> tuple[Obstacle, ...]:
        """The member obstacles."""
        return self._members

    def __len__(self) -> int:
        return len(self._members)

    def __iter__(self) -> Iterator[Obstacle]:
        return iter(self._members)

    def __getitem__(self, i: int) -> Obstacle:
        return self._members[i]

    def __repr__(self) -> str:
        return f"ObstacleSet({list(self._members)!r})"

    def _closest_flat(self, P: np.ndarray, t: float) -> ObstacleClosest:
        recs = [ob._closest_flat(P, t) for ob in self._members]
        if len(recs) == 1:
            best = np.zeros(P.shape[0], dtype=np.intp)
        else:
            best = np.argmin(np.stack([r.signed_distance for r in recs]), axis=0)
        rows = np.arange(P.shape[0])
        out = {}
        for f in fields(ObstacleClosest):
            if f.name == "index":
                continue
            out[f.name] = np.stack([getattr(r, f.name) for r in recs])[best, rows]
        return ObstacleClosest(index=best.astype(np.intp), **out)

    def _ray_cast_flat(self, origin: np.ndarray, D: np.ndarray, t: float) -> np.ndarray:
        return np.min(np.stack([ob._ray_cast_flat(origin, D, t) for ob in self._members]), axis=0)
