"""Solid obstacle shapes with exact closest points (3.61)-(3.63) and ray casting.

`Sphere` (a circle in 2D, any n), `Box` (axis-aligned or rotated, any n), `Capsule` (the set of
points within a radius of a segment, n >= 2) and `Polygon` (a simple polygon in the plane).
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike

from vfnav._validation import as_finite_array, as_positive, expected

from ._base import Obstacle, ObstacleClosest, as_vector, chunks, finish, readonly, unit_rows

__all__ = ["Sphere", "Box", "Capsule", "Polygon", "ORTHONORMAL_ATOL"]

#: Largest entry of ``|R^T R - I|`` accepted for a rotation matrix (rounding of a computed matrix).
ORTHONORMAL_ATOL = 1e-9

#: Polygons with more vertices than this skip the O(k^2) self-intersection check.
SELF_INTERSECTION_MAX_VERTICES = 4096


def _basis(n: int, i: int = 0) -> np.ndarray:
    e = np.zeros(n)
    e[i] = 1.0
    return e


def _ray_sphere(o: np.ndarray, D: np.ndarray, c: np.ndarray, r: float) -> np.ndarray:
    """First hit of unit rays ``o + s D`` (s >= 0) with the solid ball |x - c| <= r."""
    f = o - c
    cq = float(f @ f) - r * r
    if cq <= 0.0:
        return np.zeros(D.shape[0])
    bq = D @ f
    disc = bq * bq - cq
    s = -bq - np.sqrt(np.maximum(disc, 0.0))
    return np.where((disc >= 0.0) & (bq < 0.0), s, np.inf)


class Sphere(Obstacle):
    """Solid ball ``{x : ||x - center|| <= radius}``: a circle in 2D, a sphere in 3D, any n.

    Parameters
    ----------
    center : array_like, shape (n,)
        Centre in the world frame, m.
    radius : float
        Radius, m, > 0.
    """

    def __init__(self, center: ArrayLike, radius: float) -> None:
        self._center = readonly(as_vector(center, "center"))
        self._radius = as_positive(radius, "radius")
        self._fallback = _basis(self.dim)

    @property
    def dim(self) -> int:
        """Dimension n of the space."""
        return self._center.shape[0]

    @property
    def center(self) -> np.ndarray:
        """Centre, shape (n,), m."""
        return self._center

    @property
    def radius(self) -> float:
        """Radius, m."""
        return self._radius

    def __repr__(self) -> str:
        return f"Sphere(center={self._center.tolist()}, radius={self._radius})"

    def _closest_flat(self, P: np.ndarray, t: float) -> ObstacleClosest:
        c, R, n = self._center, self._radius, self.dim
        d = P - c
        r = np.linalg.norm(d, axis=-1)
        u = unit_rows(d, r, self._fallback)
        inside = r <= R
        point = np.where(inside[:, None], P, c + R * u)
        I = np.eye(n)
        # x_o* = c + R u, u = (p - c)/|p - c|  =>  d x_o*/dp = (R/r)(I - u u^T) outside.
        scale = np.where(inside, 0.0, R / np.where(r > 0.0, r, 1.0))
        jac = scale[:, None, None] * (I - u[:, :, None] * u[:, None, :])
        jac = np.where(inside[:, None, None], I, jac)
        return finish(P, point, r - R, inside, u, jac)

    def _ray_cast_flat(self, origin: np.ndarray, D: np.ndarray, t: float) -> np.ndarray:
        return _ray_sphere(origin, D, self._center, self._radius)


class Box(Obstacle):
    """Solid box ``{center + R q : |q_i| <= half_extents_i}``, axis-aligned or rotated, any n.

    Parameters
    ----------
    center : array_like, shape (n,)
        Centre in the world frame, m.
    half_extents : array_like, shape (n,)
        Half side lengths along the box's own axes, m, each > 0.
    rotation : array_like, shape (n, n), optional
        Rotation matrix ``R_world_box`` (maps box-frame vectors to the world, det +1, orthonormal
        to `ORTHONORMAL_ATOL`). ``None`` gives an axis-aligned box.
    """

    def __init__(
        self, center: ArrayLike, half_extents: ArrayLike, rotation: ArrayLike | None = None
    ) -> None:
        c = as_vector(center, "center")
        n = c.shape[0]
        h = as_vector(half_extents, "half_extents", n)
        if np.any(h <= 0.0):
            raise expected("half_extents", "have entries > 0", h.tolist())
        if rotation is None:
            Rm = np.eye(n)
        else:
            Rm = as_finite_array(rotation, "rotation")
            if Rm.shape != (n, n):
                raise expected("rotation", f"have shape ({n}, {n})", Rm.shape)
            err = float(np.max(np.abs(Rm.T @ Rm - np.eye(n))))
            if err > ORTHONORMAL_ATOL:
                raise expected(
                    "rotation", "be orthonormal (R^T R = I)", f"max |R^T R - I| = {err:.3g}"
                )
            if np.linalg.det(Rm) < 0.0:
                raise expected("rotation", "have determinant +1 (a rotation)", "a reflection")
        self._center = readonly(c)
        self._half = readonly(h)
        self._R = readonly(Rm)

    @property
    def dim(self) -> int:
        """Dimension n of the space."""
        return self._center.shape[0]

    @property
    def center(self) -> np.ndarray:
        """Centre, shape (n,), m."""
        return self._center

    @property
    def half_extents(self) -> np.ndarray:
        """Half side lengths, shape (n,), m."""
        return self._half

    @property
    def rotation(self) -> np.ndarray:
        """Rotation ``R_world_box``, shape (n, n)."""
        return self._R

    def __repr__(self) -> str:
        return (
            f"Box(center={self._center.tolist()}, half_extents={self._half.tolist()}, "
            f"rotation={self._R.tolist()})"
        )

    def _closest_flat(self, P: np.ndarray, t: float) -> ObstacleClosest:
        c, h, Rm, n = self._center, self._half, self._R, self.dim
        m = P.shape[0]
        q = (P - c) @ Rm  # box-frame coordinates, R^T (p - c)
        qc = np.clip(q, -h, h)
        dl = q - qc
        dist = np.linalg.norm(dl, axis=-1)
        inside = dist <= 0.0
        # Inside: the nearest face is the one with the smallest margin h_i - |q_i|.
        margin = h - np.abs(q)
        face = np.argmin(margin, axis=-1)
        rows = np.arange(m)
        sgn = np.where(q[rows, face] < 0.0, -1.0, 1.0)
        n_in = np.zeros((m, n))
        n_in[rows, face] = sgn
        n_out = dl / np.where(inside, 1.0, dist)[:, None]
        normal_l = np.where(inside[:, None], n_in, n_out)
        signed = np.where(inside, -margin[rows, face], dist)
        point = np.where(inside[:, None], P, c + qc @ Rm.T)
        # d x_o*/dp = R diag(free) R^T with free_i = coordinate i not clamped; I inside.
        free = (np.abs(q) < h).astype(np.float64)
        jac = np.einsum("ij,mj,kj->mik", Rm, free, Rm)
        jac = np.where(inside[:, None, None], np.eye(n), jac)
        return finish(P, point, signed, inside, normal_l @ Rm.T, jac)

    def _ray_cast_flat(self, origin: np.ndarray, D: np.ndarray, t: float) -> np.ndarray:
        h = self._half
        o = (origin - self._center) @ self._R
        d = D @ self._R
        par = d == 0.0
        inslab = np.abs(o) <= h
        safe = np.where(par, 1.0, d)
        t1 = (-h - o) / safe
        t2 = (h - o) / safe
        lo = np.where(par, np.where(inslab, -np.inf, np.inf), np.minimum(t1, t2))
        hi = np.where(par, np.where(inslab, np.inf, -np.inf), np.maximum(t1, t2))
        t_in = np.max(lo, axis=-1)
        t_out = np.min(hi, axis=-1)
        s = np.maximum(t_in, 0.0)
        return np.where(t_out >= s, s, np.inf)


class Capsule(Obstacle):
    """Solid capsule: points within ``radius`` of the segment from ``a`` to ``b``, n >= 2.

    Parameters
    ----------
    a : array_like, shape (n,)
        First end of the axis segment in the world frame, m.
    b : array_like, shape (n,)
        Second end of the axis segment, m, distinct from ``a`` (use `Sphere` otherwise).
    radius : float
        Radius, m, > 0.
    """

    def __init__(self, a: ArrayLike, b: ArrayLike, radius: float) -> None:
        av = as_vector(a, "a", min_dim=2)
        bv = as_vector(b, "b", av.shape[0])
        if np.array_equal(av, bv):
            raise expected("b", "differ from `a` (use Sphere for a ball)", bv.tolist())
        self._a = readonly(av)
        self._b = readonly(bv)
        self._radius = as_positive(radius, "radius")
        e = bv - av
        self._length = float(np.linalg.norm(e))
        self._axis = e / self._length
        j = int(np.argmin(np.abs(self._axis)))
        v = _basis(av.shape[0], j) - self._axis[j] * self._axis
        self._fallback = v / np.linalg.norm(v)

    @property
    def dim(self) -> int:
        """Dimension n of the space."""
        return self._a.shape[0]

    @property
    def a(self) -> np.ndarray:
        """First end of the axis, shape (n,), m."""
        return self._a

    @property
    def b(self) -> np.ndarray:
        """Second end of the axis, shape (n,), m."""
        return self._b

    @property
    def radius(self) -> float:
        """Radius, m."""
        return self._radius

    def __repr__(self) -> str:
        return f"Capsule(a={self._a.tolist()}, b={self._b.tolist()}, radius={self._radius})"

    def _axis_closest(self, P: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        s = np.clip((P - self._a) @ self._axis, 0.0, self._length)
        return self._a + s[:, None] * self._axis, s

    def _closest_flat(self, P: np.ndarray, t: float) -> ObstacleClosest:
        R, n, e = self._radius, self.dim, self._axis
        q, s = self._axis_closest(P)
        w = P - q
        r = np.linalg.norm(w, axis=-1)
        u = unit_rows(w, r, self._fallback)
        inside = r <= R
        point = np.where(inside[:, None], P, q + R * u)
        I = np.eye(n)
        # x_o* = q + R w/|w|: d/dp = J_q + (R/r)(I - u u^T) J_w, with J_q = e e^T, J_w = I - e e^T
        # on the side (0 < s < L) and J_q = 0, J_w = I on the end caps.
        side = (s > 0.0) & (s < self._length)
        ee = np.outer(e, e)
        Jq = np.where(side[:, None, None], ee, 0.0)
        scale = np.where(inside, 0.0, R / np.where(r > 0.0, r, 1.0))
        proj = I - u[:, :, None] * u[:, None, :]
        jac = Jq + scale[:, None, None] * (proj @ (I - Jq))
        jac = np.where(inside[:, None, None], I, jac)
        return finish(P, point, r - R, inside, u, jac)

    def _ray_cast_flat(self, origin: np.ndarray, D: np.ndarray, t: float) -> np.ndarray:
        R, e, L = self._radius, self._axis, self._length
        q, _ = self._axis_closest(origin[None, :])
        if np.linalg.norm(origin - q[0]) <= R:
            return np.zeros(D.shape[0])
        hits = np.minimum(_ray_sphere(origin, D, self._a, R), _ray_sphere(origin, D, self._b, R))
        f = origin - self._a
        fp = f - (f @ e) * e
        Dp = D - (D @ e)[:, None] * e
        A = np.sum(Dp * Dp, axis=-1)
        B = Dp @ fp
        C = float(fp @ fp) - R * R
        disc = B * B - A * C
        ok = (A > 0.0) & (disc >= 0.0)
        s = (-B - np.sqrt(np.maximum(disc, 0.0))) / np.where(A > 0.0, A, 1.0)
        along = f @ e + s * (D @ e)
        ok &= (s >= 0.0) & (along >= 0.0) & (along <= L)
        return np.minimum(hits, np.where(ok, s, np.inf))


def _cross(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    return a[..., 0] * b[..., 1] - a[..., 1] * b[..., 0]


def _on_segment(a: np.ndarray, b: np.ndarray, c: np.ndarray) -> np.ndarray:
    """Whether ``c`` (known collinear with a, b) lies in the bounding box of segment a-b."""
    lo = np.minimum(a, b)
    hi = np.maximum(a, b)
    return np.all((c >= lo) & (c <= hi), axis=-1)


def _find_self_intersection(V: np.ndarray) -> tuple[int, int] | None:
    """First pair of edges (i, j) of the closed polygon ``V`` that meet other than at a shared
    vertex of neighbours, or None for a simple polygon."""
    k = V.shape[0]
    A = V
    B = np.roll(V, -1, axis=0)
    E = B - A
    # Neighbouring edges overlap only when the polygon folds back on itself.
    En = np.roll(E, -1, axis=0)
    fold = (_cross(E, En) == 0.0) & (np.sum(E * En, axis=-1) < 0.0)
    if np.any(fold):
        i = int(np.argmax(fold))
        return i, (i + 1) % k
    idx = np.arange(k)
    for sl in chunks(k, k):
        i = idx[sl][:, None]
        j = idx[None, :]
        nonadj = (j > i + 1) & ~((i == 0) & (j == k - 1))
        if not np.any(nonadj):
            continue
        Ai, Bi = A[sl][:, None, :], B[sl][:, None, :]
        Aj, Bj = A[None, :, :], B[None, :, :]
        d1 = _cross(Bj - Aj, Ai - Aj)
        d2 = _cross(Bj - Aj, Bi - Aj)
        d3 = _cross(Bi - Ai, Aj - Ai)
        d4 = _cross(Bi - Ai, Bj - Ai)
        hit = (d1 * d2 < 0.0) & (d3 * d4 < 0.0)
        hit |= (d1 == 0.0) & _on_segment(Aj, Bj, Ai)
        hit |= (d2 == 0.0) & _on_segment(Aj, Bj, Bi)
        hit |= (d3 == 0.0) & _on_segment(Ai, Bi, Aj)
        hit |= (d4 == 0.0) & _on_segment(Ai, Bi, Bj)
        hit &= nonadj
        if np.any(hit):
            ii, jj = np.argwhere(hit)[0]
            return int(idx[sl][ii]), int(jj)
    return None


class Polygon(Obstacle):
    """Solid simple polygon in the plane (n = 2), convex or not, with its interior.

    Parameters
    ----------
    vertices : array_like, shape (k, 2)
        Vertices in order (either orientation) in the world frame, m; the polygon closes itself,
        so do not repeat the first vertex (a repeated closing vertex and consecutive duplicates
        are dropped). At least 3 distinct vertices enclosing a non-zero area, with no two
        non-neighbouring edges meeting (checked for up to 4096 vertices).
    """

    def __init__(self, vertices: ArrayLike) -> None:
        V = as_finite_array(vertices, "vertices")
        if V.ndim != 2 or V.shape[1] != 2:
            raise expected("vertices", "have shape (k, 2)", V.shape)
        if V.shape[0] > 0:
            V = V[np.any(V != np.roll(V, 1, axis=0), axis=1)]
        if V.shape[0] < 3:
            n_distinct = len(np.unique(np.asarray(vertices, dtype=float).reshape(-1, 2), axis=0))
            raise expected("vertices", "have at least 3 distinct vertices", f"{n_distinct}")
        area2 = float(np.sum(_cross(V, np.roll(V, -1, axis=0))))
        scale = float(np.max(np.abs(V - V.mean(axis=0))))
        if abs(area2) <= 1e-12 * scale * scale:
            raise expected("vertices", "enclose a non-zero area", "collinear vertices")
        if area2 < 0.0:
            V = V[::-1].copy()  # store counter-clockwise
        if V.shape[0] <= SELF_INTERSECTION_MAX_VERTICES:
            bad = _find_self_intersection(V)
            if bad is not None:
                raise expected(
                    "vertices",
                    "describe a simple (non-self-intersecting) polygon",
                    f"edges {bad[0]} and {bad[1]} (counter-clockwise order) meet",
                )
        self._V = readonly(V)
        E = np.roll(V, -1, axis=0) - V
        self._E = E
        self._L2 = np.sum(E * E, axis=-1)
        self._T = E / np.sqrt(self._L2)[:, None]
        self._N = np.stack([self._T[:, 1], -self._T[:, 0]], axis=-1)  # outward for CCW
        self._area = 0.5 * abs(area2)

    @property
    def dim(self) -> int:
        """Dimension of the space, 2."""
        return 2

    @property
    def vertices(self) -> np.ndarray:
        """Vertices in counter-clockwise order, shape (k, 2), m."""
        return self._V

    @property
    def area(self) -> float:
        """Enclosed area, m^2."""
        return self._area

    def __repr__(self) -> str:
        return f"Polygon(vertices={self._V.tolist()})"

    def _contains(self, P: np.ndarray) -> np.ndarray:
        """Even-odd crossing test, shape (m,); points on the boundary may fall either way."""
        A = self._V
        B = np.roll(A, -1, axis=0)
        out = np.zeros(P.shape[0], dtype=bool)
        for sl in chunks(P.shape[0], A.shape[0]):
            x = P[sl, 0:1]
            y = P[sl, 1:2]
            straddle = (A[:, 1] > y) != (B[:, 1] > y)
            dy = np.where(B[:, 1] == A[:, 1], 1.0, B[:, 1] - A[:, 1])
            xi = A[:, 0] + (y - A[:, 1]) * (B[:, 0] - A[:, 0]) / dy
            out[sl] = (np.count_nonzero(straddle & (x < xi), axis=-1) % 2) == 1
        return out

    def _closest_flat(self, P: np.ndarray, t: float) -> ObstacleClosest:
        A, E, L2 = self._V, self._E, self._L2
        m, k = P.shape[0], A.shape[0]
        q = np.empty_like(P)
        d2 = np.empty(m)
        edge = np.empty(m, dtype=np.intp)
        u_e = np.empty(m)
        for sl in chunks(m, k):
            w = P[sl, None, :] - A[None, :, :]
            u = np.clip(np.sum(w * E, axis=-1) / L2, 0.0, 1.0)
            Q = A + u[..., None] * E
            dd = np.sum((P[sl, None, :] - Q) ** 2, axis=-1)
            j = np.argmin(dd, axis=-1)
            r = np.arange(j.shape[0])
            q[sl], d2[sl], edge[sl], u_e[sl] = Q[r, j], dd[r, j], j, u[r, j]
        db = np.sqrt(d2)
        inside = self._contains(P) | (db <= 0.0)
        # Outward normal: (p - q)/|p - q| outside, (q - p)/|q - p| inside, the edge's on the edge.
        sgn = np.where(inside, -1.0, 1.0)
        normal = unit_rows(sgn[:, None] * (P - q), db, self._N[edge])
        point = np.where(inside[:, None], P, q)
        # d x_o*/dp = t t^T on an edge's interior, 0 at a vertex, I inside.
        T = self._T[edge]
        on_edge = (u_e > 0.0) & (u_e < 1.0)
        jac = np.where(on_edge[:, None, None], T[:, :, None] * T[:, None, :], 0.0)
        jac = np.where(inside[:, None, None], np.eye(2), jac)
        return finish(P, point, np.where(inside, -db, db), inside, normal, jac)

    def _ray_cast_flat(self, origin: np.ndarray, D: np.ndarray, t: float) -> np.ndarray:
        if self._contains(origin[None, :])[0]:
            return np.zeros(D.shape[0])
        A, E = self._V, self._E
        w = A - origin  # (k, 2)
        out = np.empty(D.shape[0])
        for sl in chunks(D.shape[0], A.shape[0]):
            d = D[sl, None, :]
            den = _cross(d, E[None])
            ok = den != 0.0
            safe = np.where(ok, den, 1.0)
            s = _cross(w[None], E[None]) / safe
            u = _cross(w[None], d) / safe
            ok &= (s >= 0.0) & (u >= 0.0) & (u <= 1.0)
            out[sl] = np.min(np.where(ok, s, np.inf), axis=-1, initial=np.inf)
        return out
