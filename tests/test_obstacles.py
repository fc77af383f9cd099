"""Tests of vfnav.obstacles: closest points (3.61)-(3.63) against brute force, derivatives against
finite differences, moving obstacles, obstacle sets, the range scanner and input checks."""

from __future__ import annotations

import numpy as np
import pytest

from vfnav.obstacles import (
    FD_STEP,
    Box,
    Capsule,
    Moving,
    Obstacle,
    ObstacleClosest,
    ObstacleSet,
    PointCloud,
    Polygon,
    RangeScanner,
    ScanResult,
    Sphere,
)

# Rounding slack for quantities of order 1-10 m computed in float64 (a few hundred ulps).
ROUND = 1e-12


def rotation_2d(a: float) -> np.ndarray:
    return np.array([[np.cos(a), -np.sin(a)], [np.sin(a), np.cos(a)]])


def rotation_3d(axis: np.ndarray, a: float) -> np.ndarray:
    k = np.asarray(axis, float) / np.linalg.norm(axis)
    K = np.array([[0, -k[2], k[1]], [k[2], 0, -k[0]], [-k[1], k[0], 0]])
    return np.eye(3) + np.sin(a) * K + (1 - np.cos(a)) * K @ K


def min_dist(p: np.ndarray, samples: np.ndarray) -> np.ndarray:
    """Brute-force distance from each query point to a finite set of samples."""
    out = np.empty(p.shape[0])
    for i in range(0, p.shape[0], 8):
        d = np.linalg.norm(p[i : i + 8, None, :] - samples[None], axis=-1)
        out[i : i + 8] = d.min(axis=1)
    return out


# --- dense surface samples with a known covering radius (every surface point is within `cov`
# of a sample, so the sampled distance exceeds the true one by at most `cov`) ------------------


def sphere_samples(c, R, n):
    if n == 2:
        N = 20000
        a = np.linspace(0, 2 * np.pi, N, endpoint=False)
        # neighbours are 2 pi R / N apart along the arc: covering radius half of that.
        return c + R * np.stack([np.cos(a), np.sin(a)], -1), np.pi * R / N
    nt, nf = 250, 500
    th = np.linspace(0, np.pi, nt)
    ph = np.linspace(0, 2 * np.pi, nf, endpoint=False)
    T, F = np.meshgrid(th, ph, indexing="ij")
    s = np.stack([np.sin(T) * np.cos(F), np.sin(T) * np.sin(F), np.cos(T)], -1).reshape(-1, 3)
    # moving half a step in theta (R dth/2) then half a step in phi (<= R dphi/2).
    cov = R * (np.pi / (nt - 1) + 2 * np.pi / nf) / 2
    return c + R * s, cov


def box_samples(c, h, Rm, spacing):
    n = len(h)
    pts = []
    steps = []
    for i in range(n):
        others = [j for j in range(n) if j != i]
        grids = []
        for j in others:
            m = int(np.ceil(2 * h[j] / spacing)) + 1
            grids.append(np.linspace(-h[j], h[j], m))
            steps.append(2 * h[j] / (m - 1))
        mesh = np.meshgrid(*grids, indexing="ij")
        for s in (-1.0, 1.0):
            q = np.zeros((mesh[0].size, n))
            q[:, i] = s * h[i]
            for j, g in zip(others, mesh, strict=True):
                q[:, j] = g.ravel()
            pts.append(q)
    q = np.concatenate(pts)
    # half a grid step along each of the n - 1 face axes.
    cov = 0.5 * max(steps) * np.sqrt(n - 1)
    return c + q @ Rm.T, cov


def segment_samples(a, b, spacing):
    L = np.linalg.norm(b - a)
    m = int(np.ceil(L / spacing)) + 1
    u = np.linspace(0, 1, m)[:, None]
    return a + u * (b - a), 0.5 * L / (m - 1)


def polygon_samples(V, spacing):
    pts, cov = [], 0.0
    for i in range(len(V)):
        s, c = segment_samples(V[i], V[(i + 1) % len(V)], spacing)
        pts.append(s)
        cov = max(cov, c)
    return np.concatenate(pts), cov


def winding_inside(V, p):
    """Inside test by the angle sum (winding number), independent of the crossing test."""
    a = V[None, :, :] - p[:, None, :]
    b = np.roll(V, -1, axis=0)[None] - p[:, None, :]
    ang = np.arctan2(a[..., 0] * b[..., 1] - a[..., 1] * b[..., 0], np.sum(a * b, -1))
    return np.abs(ang.sum(-1)) > np.pi


# --- the shapes under test, each with its surface samples and an independent membership test ---

STAR = np.array(
    [[np.cos(a) * r, np.sin(a) * r] for a, r in zip(np.linspace(0, 2 * np.pi, 10, endpoint=False),
                                                    [2.0, 0.8] * 5, strict=True)]
) + [0.3, -0.2]
L_SHAPE = np.array([[0, 0], [3, 0], [3, 1], [1, 1], [1, 2.5], [0, 2.5]], float)


def cases():
    out = []
    c2, c3 = np.array([0.5, -0.3]), np.array([0.2, -0.1, 0.4])
    out.append(("sphere2", Sphere(c2, 1.3), *sphere_samples(c2, 1.3, 2),
                lambda p: np.linalg.norm(p - c2, axis=-1) <= 1.3))
    out.append(("sphere3", Sphere(c3, 0.9), *sphere_samples(c3, 0.9, 3),
                lambda p: np.linalg.norm(p - c3, axis=-1) <= 0.9))
    for name, c, h, Rm in [
        ("box2", c2, np.array([1.2, 0.5]), np.eye(2)),
        ("box2rot", c2, np.array([1.2, 0.5]), rotation_2d(0.7)),
        ("box3rot", c3, np.array([0.8, 0.5, 1.1]), rotation_3d([1, 2, -0.5], 0.9)),
    ]:
        def member(p, c=c, h=h, Rm=Rm):
            return np.all(np.abs((p - c) @ Rm) <= h, axis=-1)

        out.append((name, Box(c, h, None if name == "box2" else Rm),
                    *box_samples(c, h, Rm, 0.004 if len(h) == 2 else 0.02), member))
    for name, a, b, R in [
        ("capsule2", np.array([-1.0, 0.2]), np.array([1.0, 0.8]), 0.6),
        ("capsule3", np.array([-0.5, 0.0, 0.3]), np.array([0.7, 0.4, -0.6]), 0.5),
    ]:
        seg, cov_s = segment_samples(a, b, 1e-3)
        out.append((name, Capsule(a, b, R), seg, cov_s, R))
    for name, V in [("star", STAR), ("lshape", L_SHAPE)]:
        out.append((name, Polygon(V), *polygon_samples(V, 2e-3),
                    lambda p, V=V: winding_inside(V, p)))
    return out


CASES = cases()
IDS = [c[0] for c in CASES]


def queries(ob: Obstacle, seed: int, m: int = 300) -> np.ndarray:
    rng = np.random.default_rng(seed)
    return rng.uniform(-3.0, 3.0, size=(m, ob.dim))


@pytest.mark.parametrize("case", CASES, ids=IDS)
def test_closest_matches_brute_force(case):
    name, ob, samples, cov, member = case
    p = queries(ob, seed=len(name), m=300 if ob.dim == 2 else 150)
    rec = ob.closest(p)
    if name.startswith("capsule"):
        # Capsule oracle: signed distance = (distance to the axis segment) - radius, with the
        # segment sampled (covering radius `cov`); membership from the same quantity.
        R = member
        d_axis = min_dist(p, samples)
        sd_brute = d_axis - R
        inside_brute = d_axis <= R
        # the exact signed distance is at most the sampled one and at least it minus cov.
        assert np.all(rec.signed_distance <= sd_brute + ROUND)
        assert np.all(rec.signed_distance >= sd_brute - cov - ROUND)
        surf_dist = np.abs(min_dist(rec.surface_point, samples) - R)
    else:
        d_surf = min_dist(p, samples)
        inside_brute = member(p)
        # |signed distance| is the exact distance to the surface: never above the distance to
        # any surface sample (up to rounding), and at most `cov` (the covering radius) below.
        assert np.all(np.abs(rec.signed_distance) <= d_surf + ROUND)
        assert np.all(np.abs(rec.signed_distance) >= d_surf - cov - ROUND)
        sd_brute = np.where(inside_brute, -d_surf, d_surf)
        surf_dist = min_dist(rec.surface_point, samples)
    # The nearest surface point lies on the surface: within the covering radius of a sample.
    assert np.all(surf_dist <= cov + ROUND)
    # Points closer to the surface than the sampling error are left out of the inside check.
    clear = np.abs(sd_brute) > 2 * cov
    assert clear.sum() > 0.9 * len(p)
    np.testing.assert_array_equal(rec.inside[clear], inside_brute[clear])
    assert rec.inside.any() and (~rec.inside).any(), "queries should be on both sides"
    # Record invariants (3.62)-(3.63): exact identities up to rounding.
    np.testing.assert_allclose(rec.vector, p - rec.point, rtol=0, atol=ROUND)
    out = ~rec.inside
    np.testing.assert_allclose(rec.distance[out], np.linalg.norm(rec.vector[out], axis=-1),
                               rtol=0, atol=ROUND)
    assert np.all(rec.distance[rec.inside] == 0.0)
    np.testing.assert_array_equal(rec.point[rec.inside], p[rec.inside])
    np.testing.assert_allclose(rec.signed_distance[out], rec.distance[out], rtol=0, atol=0)
    assert np.all(rec.signed_distance[rec.inside] <= 0.0)
    # Unit normal, equal to vector / distance outside (rounding of a division).
    np.testing.assert_allclose(np.linalg.norm(rec.normal, axis=-1), 1.0, rtol=0, atol=ROUND)
    np.testing.assert_allclose(rec.normal[out], rec.vector[out] / rec.distance[out, None],
                               rtol=0, atol=ROUND)
    # |p - surface point| = |signed distance| (rounding).
    np.testing.assert_allclose(np.linalg.norm(p - rec.surface_point, axis=-1),
                               np.abs(rec.signed_distance), rtol=0, atol=ROUND)
    assert np.all(rec.velocity == 0.0) and np.all(rec.index == -1)


@pytest.mark.parametrize("case", CASES, ids=IDS)
def test_outward_normal_inside(case):
    """Inside, moving a little along the normal from the surface point leaves the solid."""
    name, ob, *_ = case
    p = queries(ob, seed=7)
    rec = ob.closest(p)
    ins = rec.inside & (rec.signed_distance < -1e-3)
    out_pt = rec.surface_point[ins] + 1e-6 * rec.normal[ins]
    d = ob.closest(out_pt).distance
    # The step leaves the solid, and the distance cannot exceed the step (rounding: 1e-9).
    assert np.all(d > 0.0) and np.all(d <= 1e-6 + 1e-9)
    if not isinstance(ob, Polygon):
        # Convex shapes: the distance is the step itself, up to rounding (far below 1e-9).
        # (At a reflex polygon vertex the outward wedge is narrower and d < step is right.)
        np.testing.assert_allclose(d, 1e-6, rtol=0, atol=1e-9)
    else:
        # Away from the vertices the step is along an edge normal: the distance is the step
        # (rounding far below 1e-9).
        sp = rec.surface_point[ins]
        far = np.linalg.norm(sp[:, None] - ob.vertices[None], axis=-1).min(axis=1) > 1e-3
        assert far.sum() > 0.5 * len(far)
        np.testing.assert_allclose(d[far], 1e-6, rtol=0, atol=1e-9)


@pytest.mark.parametrize("case", CASES, ids=IDS)
def test_jacobian_matches_finite_differences(case):
    name, ob, *_ = case
    p = queries(ob, seed=11, m=60)
    rec = ob.closest(p)
    h = 1e-6
    fd = np.empty_like(rec.jacobian)
    for j in range(ob.dim):
        e = np.zeros(ob.dim)
        e[j] = h
        fd[..., j] = (ob.closest(p + e).point - ob.closest(p - e).point) / (2 * h)
    # Central difference with h = 1e-6: truncation O(h^2 / r^2) ~ 1e-12, rounding eps |x| / h
    # ~ 1e-9; 1e-6 leaves room, while a wrong Jacobian is off by O(1).
    np.testing.assert_allclose(rec.jacobian, fd, rtol=0, atol=1e-6)


def test_batch_rule_single_point_gives_scalars():
    ob = Box([0, 0, 0], [1, 2, 3])
    one = ob.closest([3.0, 0.5, 0.0])
    assert isinstance(one, ObstacleClosest)
    assert one.point.shape == (3,) and one.jacobian.shape == (3, 3)
    assert np.ndim(one.distance) == 0 and np.ndim(one.inside) == 0 and np.ndim(one.index) == 0
    assert float(one.distance) == pytest.approx(2.0, abs=ROUND)  # rounding only
    p = np.random.default_rng(0).normal(size=(4, 5, 3)) * 3
    many = ob.closest(p)
    assert many.point.shape == (4, 5, 3) and many.distance.shape == (4, 5)
    assert many.jacobian.shape == (4, 5, 3, 3)
    single = ob.closest(p[2, 3])
    np.testing.assert_array_equal(many.point[2, 3], single.point)
    assert ob.closest(np.zeros((0, 3))).point.shape == (0, 3)


def test_sphere_centre_and_known_values():
    s = Sphere([1.0, 2.0], 0.5)
    rec = s.closest([1.0, 2.0])
    assert rec.inside and rec.signed_distance == -0.5
    np.testing.assert_array_equal(rec.normal, [1.0, 0.0])  # documented fallback e_0
    rec = s.closest([4.0, 6.0])
    assert rec.distance == pytest.approx(4.5, abs=ROUND)  # 5 - 0.5, rounding only
    np.testing.assert_allclose(rec.point, [1.3, 2.4], atol=ROUND)  # rounding only


def test_polygon_orientation_and_cleanup():
    sq = [[0, 0], [0, 1], [1, 1], [1, 0], [0, 0]]  # clockwise, closing vertex repeated
    P = Polygon(sq)
    assert P.vertices.shape == (4, 2) and P.area == pytest.approx(1.0, abs=ROUND)
    rec = P.closest([[0.5, 1.5], [0.5, 0.9], [0.5, 1.0]])
    np.testing.assert_allclose(rec.normal, [[0, 1], [0, 1], [0, 1]], atol=ROUND)  # rounding
    np.testing.assert_array_equal(rec.inside, [False, True, True])
    assert rec.distance[0] == pytest.approx(0.5, abs=ROUND)  # rounding only


def test_point_cloud_matches_brute_force():
    rng = np.random.default_rng(3)
    for n in (2, 3):
        pts = rng.normal(size=(500, n))
        cloud = PointCloud(pts)
        p = rng.normal(size=(200, n)) * 2
        rec = cloud.closest(p)
        d = np.linalg.norm(p[:, None] - pts[None], axis=-1)
        # exact nearest neighbour: same distance to rounding.
        np.testing.assert_allclose(rec.distance, d.min(axis=1), rtol=0, atol=ROUND)
        np.testing.assert_allclose(rec.point, pts[d.argmin(axis=1)], rtol=0, atol=0)
        assert not rec.inside.any()
        np.testing.assert_array_equal(rec.signed_distance, rec.distance)
        np.testing.assert_allclose(np.linalg.norm(rec.normal, axis=-1), 1.0, atol=ROUND)
        assert np.all(rec.jacobian == 0.0)
    on = cloud.closest(pts[4])
    assert on.distance == 0.0 and np.linalg.norm(on.normal) == pytest.approx(1.0)


def test_obstacle_set_picks_nearest_member():
    members = [
        Sphere([2.0, 0.0], 0.5),
        Box([-2.0, 1.0], [0.5, 0.3], rotation_2d(0.4)),
        Polygon(L_SHAPE - [0.0, 4.0]),
        Capsule([0.0, 3.0], [1.0, 3.5], 0.2),
    ]
    obs = ObstacleSet(members)
    assert len(obs) == 4 and obs.dim == 2
    p = np.random.default_rng(5).uniform(-5, 5, size=(400, 2))
    rec = obs.closest(p)
    each = [m.closest(p) for m in members]
    sd = np.stack([e.signed_distance for e in each])
    np.testing.assert_array_equal(rec.index, sd.argmin(axis=0))
    np.testing.assert_array_equal(rec.signed_distance, sd.min(axis=0))
    np.testing.assert_array_equal(rec.distance, np.stack([e.distance for e in each]).min(0))
    for k in range(4):
        sel = rec.index == k
        assert sel.any()
        np.testing.assert_array_equal(rec.point[sel], each[k].point[sel])
        np.testing.assert_array_equal(rec.jacobian[sel], each[k].jacobian[sel])
    nested = ObstacleSet([ObstacleSet(members[:2]), ObstacleSet(members[2:])])
    np.testing.assert_array_equal(nested.closest(p).distance, rec.distance)
    np.testing.assert_array_equal(nested.closest(p).index, (rec.index >= 2).astype(int))


def _path(t):
    return np.array([1.5 * np.cos(0.7 * t), np.sin(1.3 * t) + 0.2 * t])


def _path_dot(t):
    return np.array([-1.05 * np.sin(0.7 * t), 1.3 * np.cos(1.3 * t) + 0.2])


@pytest.mark.parametrize(
    "shape",
    [Sphere([0.0, 0.0], 0.7), Box([0.0, 0.0], [0.6, 0.3], rotation_2d(0.3)),
     Polygon(STAR * 0.5), Capsule([-0.4, 0.0], [0.4, 0.2], 0.3)],
    ids=["sphere", "box", "polygon", "capsule"],
)
@pytest.mark.parametrize("given_velocity", [True, False], ids=["velocity", "fd"])
def test_moving_velocity_matches_finite_differences(shape, given_velocity):
    mov = Moving(shape, center=_path, velocity=_path_dot if given_velocity else None)
    p = np.random.default_rng(9).uniform(-3, 3, size=(200, 2))
    for t in (0.0, 1.7):
        rec = mov.closest(p, t=t)
        static = shape.closest(p - _path(t))
        np.testing.assert_allclose(rec.point, static.point + _path(t), rtol=0, atol=ROUND)
        np.testing.assert_allclose(rec.distance, static.distance, rtol=0, atol=0)
        h = 1e-6
        fd = (mov.closest(p, t=t + h).point - mov.closest(p, t=t - h).point) / (2 * h)
        # d x_o*/dt at fixed p by central differences, h = 1e-6 s: truncation ~ h^2 ~ 1e-12,
        # rounding ~ eps / h ~ 1e-10, plus the FD_STEP error of the default velocity (~1e-10).
        np.testing.assert_allclose(rec.velocity, fd, rtol=0, atol=1e-6)
        # The distance changes only through the normal part of the obstacle velocity:
        # dD_o/dt = -normal . c'(t) outside (same finite-difference budget).
        out = ~rec.inside
        dd = (mov.closest(p, t=t + h).distance - mov.closest(p, t=t - h).distance) / (2 * h)
        np.testing.assert_allclose(dd[out], -(rec.normal[out] @ _path_dot(t)), atol=1e-6)
        assert np.all(rec.velocity[rec.inside] == 0.0)
    # central difference with FD_STEP against the analytic velocity: O(FD_STEP^2) ~ 1e-10.
    np.testing.assert_allclose(
        Moving(shape, _path).center_velocity(0.4), _path_dot(0.4), rtol=0, atol=1e-8
    )
    assert FD_STEP == 1e-5


def test_moving_3d_and_nested():
    def c1(t):
        return np.array([t, 0.5 * t, 0.0])

    def c2(t):
        return np.array([0.0, 0.0, np.sin(t)])

    mov = Moving(Moving(Sphere(np.zeros(3), 0.5), c1), c2)
    p = np.random.default_rng(2).uniform(-2, 2, size=(50, 3))
    t, h = 0.8, 1e-6
    rec = mov.closest(p, t=t)
    np.testing.assert_allclose(rec.point, Sphere(c1(t) + c2(t), 0.5).closest(p).point, atol=ROUND)
    fd = (mov.closest(p, t=t + h).point - mov.closest(p, t=t - h).point) / (2 * h)
    np.testing.assert_allclose(rec.velocity, fd, rtol=0, atol=1e-6)  # as in the 2D test


# --- range scanner -------------------------------------------------------------------------

ROOM = [
    Box([0.0, 4.0], [4.2, 0.2]),
    Box([0.0, -4.0], [4.2, 0.2]),
    Box([4.0, 0.0], [0.2, 4.2]),
    Box([-4.0, 0.0], [0.2, 4.2]),
]
SCENE = [
    Sphere([2.0, 0.5], 0.4),
    Box([-1.5, 1.5], [0.5, 0.25], rotation_2d(0.5)),
    Polygon(STAR * 0.4 + [0.5, -2.0]),
    Capsule([-2.0, -1.0], [-1.0, -2.0], 0.2),
]
# Hit points come from range * unit direction: ~1e-15 m of rounding on ranges of a few m;
# 1e-9 m leaves a wide margin.
ON_SURFACE = 1e-9


def test_scan_points_lie_on_surfaces_and_first_hit():
    obs = ObstacleSet(SCENE)
    sc = RangeScanner(n_beams=720, max_range=3.0)
    for pose in ([0.0, 0.0, 0.3], [0.5, 1.0, -2.0]):
        res = sc.scan(pose, SCENE)
        assert isinstance(res, ScanResult)
        assert res.ranges.shape == (720,) and res.angles.shape == (720,)
        assert res.points.shape == (res.hit.sum(), 2) and res.hit.any() and (~res.hit).any()
        np.testing.assert_allclose(obs.closest(res.points).distance, 0.0, atol=ON_SURFACE)
        np.testing.assert_array_equal(res.ranges[~res.hit], 3.0)
        xy = np.asarray(pose[:2])
        np.testing.assert_allclose(np.linalg.norm(res.points - xy, axis=-1), res.ranges[res.hit],
                                   atol=ON_SURFACE)
        # Every sample of every beam before its reading is outside all obstacles (first hit),
        # and misses stay outside up to max_range.
        ang = pose[2] + res.angles
        D = np.stack([np.cos(ang), np.sin(ang)], -1)
        f = np.linspace(0, 1 - 1e-6, 400)[:, None, None]
        along = xy + f * res.ranges[None, :, None] * D[None]
        assert not obs.closest(along).inside.any()


def test_scan_circle_hits_match_geometry():
    c, R = np.array([3.0, 1.0]), 0.8
    sc = RangeScanner(n_beams=3600, max_range=10.0)
    res = sc.scan([0.0, 0.0, 0.0], [Sphere(c, R)])
    ang = res.angles
    D = np.stack([np.cos(ang), np.sin(ang)], -1)
    along = D @ c
    perp = np.abs(D[:, 0] * c[1] - D[:, 1] * c[0])
    expect_hit = (along > 0) & (perp <= R)
    clear = np.abs(perp - R) > 1e-9  # beams this close to tangent may go either way
    np.testing.assert_array_equal(res.hit[clear], expect_hit[clear])
    r_exact = along - np.sqrt(np.maximum(R**2 - perp**2, 0))
    # analytic first root of the ray-circle quadratic vs the library: rounding only (grazing
    # beams lose half the digits through the square root, hence 1e-7 rather than 1e-12).
    np.testing.assert_allclose(res.ranges[res.hit & clear], r_exact[res.hit & clear], atol=1e-7)
    cloud = res.as_point_cloud()
    assert isinstance(cloud, PointCloud) and len(cloud) == res.hit.sum()
    q = cloud.closest([0.0, 0.0])
    # The nearest scan point approximates the nearest circle point, |c| - R, to within the
    # beam spacing times the range (2 pi / 3600 rad * ~2.4 m ~ 4 mm).
    assert q.distance == pytest.approx(np.linalg.norm(c) - R, abs=5e-3)


def test_scan_moving_obstacle_and_fov():
    mov = Moving(Sphere([0.0, 0.0], 0.5), center=lambda t: np.array([2.0 + t, 0.0]))
    sc = RangeScanner(n_beams=91, max_range=8.0, fov=np.pi / 2)
    np.testing.assert_allclose(sc.angles[[0, 45, 90]], [-np.pi / 4, 0.0, np.pi / 4], atol=ROUND)
    res = sc.scan([0.0, 0.0, 0.0], mov, t=1.5)
    assert res.ranges[45] == pytest.approx(3.0, abs=ON_SURFACE)  # centre 3.5 - radius 0.5
    np.testing.assert_allclose(mov.closest(res.points, t=1.5).distance, 0.0, atol=ON_SURFACE)
    behind = sc.scan([0.0, 0.0, np.pi], mov, t=1.5)
    assert not behind.hit.any() and behind.points.shape == (0, 2)
    np.testing.assert_array_equal(behind.ranges, 8.0)
    with pytest.raises(ValueError, match="`points`"):
        behind.as_point_cloud()
    empty = sc.scan([0.0, 0.0, 0.0], [])
    assert not empty.hit.any() and np.all(empty.ranges == 8.0)
    assert RangeScanner(n_beams=1, fov=1.0).angles.tolist() == [0.0]
    full = RangeScanner(n_beams=4).angles
    np.testing.assert_allclose(full, [-np.pi, -np.pi / 2, 0, np.pi / 2], atol=ROUND)


def test_scan_noise_is_seeded_and_reproducible():
    pose = [0.3, -0.2, 0.1]
    exact = RangeScanner(n_beams=2000, max_range=10.0).scan(pose, ROOM)
    assert exact.hit.all()
    sc = RangeScanner(n_beams=2000, max_range=10.0, noise_std=0.05, seed=42)
    a = sc.scan(pose, ROOM, t=1.0)
    b = RangeScanner(n_beams=2000, max_range=10.0, noise_std=0.05, seed=42).scan(pose, ROOM, 1.0)
    np.testing.assert_array_equal(a.ranges, b.ranges)
    np.testing.assert_array_equal(a.ranges, sc.scan(pose, ROOM, t=1.0).ranges)  # no hidden state
    assert not np.array_equal(a.ranges, sc.scan(pose, ROOM, t=1.1).ranges)
    other = RangeScanner(n_beams=2000, max_range=10.0, noise_std=0.05, seed=43)
    assert not np.array_equal(a.ranges, other.scan(pose, ROOM, t=1.0).ranges)
    err = a.ranges - exact.ranges
    # 2000 draws: the sample mean is within 5 standard errors (5 * 0.05 / sqrt(2000) ~ 5.6 mm)
    # and the sample std within 10 % of 0.05 (its relative standard error is ~1.6 %).
    assert abs(err.mean()) < 5 * 0.05 / np.sqrt(2000)
    assert err.std() == pytest.approx(0.05, rel=0.1)
    g1 = sc.scan(pose, ROOM, rng=np.random.default_rng(1)).ranges
    g2 = sc.scan(pose, ROOM, rng=np.random.default_rng(1)).ranges
    np.testing.assert_array_equal(g1, g2)
    loud = RangeScanner(n_beams=500, max_range=4.0, noise_std=3.0, seed=0).scan(pose, ROOM)
    assert loud.ranges.min() >= 0.0 and loud.ranges.max() <= 4.0
    np.testing.assert_array_equal(loud.hit, loud.ranges < 4.0)


def test_ray_cast_any_dimension():
    s = Sphere([3.0, 0.0, 0.0], 1.0)
    r = s.ray_cast([0.0, 0.0, 0.0], [[1.0, 0.0, 0.0], [-1.0, 0.0, 0.0], [2.0, 0.0, 0.0]])
    np.testing.assert_allclose(r, [2.0, np.inf, 2.0], atol=ROUND)  # rounding only
    assert s.ray_cast([3.0, 0.0, 0.0], [0.0, 1.0, 0.0]) == 0.0  # origin inside
    b = Box([0.0, 0.0, 2.0], [1.0, 1.0, 0.5], rotation_3d([0, 0, 1], 0.3))
    assert b.ray_cast([0.0, 0.0, 0.0], [0.0, 0.0, 1.0]) == pytest.approx(1.5, abs=ROUND)
    d = np.random.default_rng(4).normal(size=(500, 3))
    rr = b.ray_cast([0.0, 0.0, 0.0], d)
    hit = np.isfinite(rr)
    pts = rr[hit, None] * d[hit] / np.linalg.norm(d[hit], axis=-1, keepdims=True)
    np.testing.assert_allclose(b.closest(pts).distance, 0.0, atol=ON_SURFACE)
    with pytest.raises(TypeError, match="PointCloud"):
        PointCloud(np.ones((3, 2))).ray_cast([0.0, 0.0], [1.0, 0.0])


# --- bad input ---------------------------------------------------------------------------

S2 = Sphere([0.0, 0.0], 1.0)

BAD = [
    (lambda: Sphere([0.0, 0.0], 0.0), "radius"),
    (lambda: Sphere([0.0, 0.0], -1.0), "radius"),
    (lambda: Sphere([0.0, 0.0], np.nan), "radius"),
    (lambda: Sphere([np.nan, 0.0], 1.0), "center"),
    (lambda: Sphere([[0.0, 0.0]], 1.0), "center"),
    (lambda: Box([0.0, 0.0], [1.0, 0.0]), "half_extents"),
    (lambda: Box([0.0, 0.0], [1.0, -2.0]), "half_extents"),
    (lambda: Box([0.0, 0.0], [1.0, 1.0, 1.0]), "half_extents"),
    (lambda: Box([0.0, 0.0], [1.0, 1.0], [[1.0, 0.1], [0.0, 1.0]]), "rotation"),
    (lambda: Box([0.0, 0.0], [1.0, 1.0], [[1.0, 0.0], [0.0, -1.0]]), "rotation"),
    (lambda: Box([0.0, 0.0], [1.0, 1.0], np.eye(3)), "rotation"),
    (lambda: Box([0.0, 0.0], [1.0, 1.0], [[np.nan, 0.0], [0.0, 1.0]]), "rotation"),
    (lambda: Polygon([[0.0, 0.0], [1.0, 0.0]]), "vertices"),
    (lambda: Polygon([[0.0, 0.0], [1.0, 0.0], [1.0, 0.0], [0.0, 0.0]]), "vertices"),
    (lambda: Polygon([[0.0, 0.0], [1.0, 0.0], [2.0, 0.0]]), "vertices"),
    (lambda: Polygon([[0.0, 0.0], [1.0, 1.0], [1.0, 0.0], [0.0, 1.0]]), "vertices"),
    (lambda: Polygon([[0, 0], [2, 0], [2, 2], [1, 0], [0, 2]]), "vertices"),  # touches an edge
    (lambda: Polygon([[0.0, 0.0, 0.0], [1.0, 0.0, 0.0], [0.0, 1.0, 0.0]]), "vertices"),
    (lambda: Polygon([[0.0, 0.0], [1.0, np.nan], [0.0, 1.0]]), "vertices"),
    (lambda: PointCloud(np.zeros((0, 2))), "points"),
    (lambda: PointCloud([1.0, 2.0]), "points"),
    (lambda: PointCloud([[1.0, np.inf]]), "points"),
    (lambda: Capsule([0.0, 0.0], [0.0, 0.0], 1.0), "b"),
    (lambda: Capsule([0.0, 0.0], [1.0, 0.0], 0.0), "radius"),
    (lambda: Capsule([0.0], [1.0], 1.0), "a"),
    (lambda: Capsule([0.0, 0.0], [1.0, 0.0, 0.0], 1.0), "b"),
    (lambda: S2.closest([1.0, 2.0, 3.0]), "p"),
    (lambda: S2.closest([np.nan, 0.0]), "p"),
    (lambda: S2.closest(3.0), "p"),
    (lambda: S2.closest([1.0, 2.0], t=np.nan), "t"),
    (lambda: S2.ray_cast([0.0, 0.0], [0.0, 0.0]), "directions"),
    (lambda: S2.ray_cast([0.0, 0.0, 0.0], [1.0, 0.0]), "origin"),
    (lambda: ObstacleSet([]), "obstacles"),
    (lambda: ObstacleSet([S2, Sphere([0.0, 0.0, 0.0], 1.0)]), r"obstacles\[1\]"),
    (lambda: Moving(S2, lambda t: [t, 0.0], fd_step=0.0), "fd_step"),
    (lambda: Moving(S2, lambda t: [t, 0.0, 0.0]).closest([1.0, 1.0]), r"center\(t\)"),
    (lambda: Moving(S2, lambda t: [t, np.nan]).closest([1.0, 1.0]), r"center\(t\)"),
    (lambda: Moving(S2, lambda t: [t, 0], lambda t: [1.0]).closest([1.0, 1.0]), r"velocity\(t\)"),
    (lambda: RangeScanner(n_beams=0), "n_beams"),
    (lambda: RangeScanner(n_beams=2.5), "n_beams"),
    (lambda: RangeScanner(max_range=0.0), "max_range"),
    (lambda: RangeScanner(fov=7.0), "fov"),
    (lambda: RangeScanner(fov=0.0), "fov"),
    (lambda: RangeScanner(noise_std=-0.1), "noise_std"),
    (lambda: RangeScanner(seed=-1), "seed"),
    (lambda: RangeScanner().scan([0.0, 0.0], [S2]), "pose"),
    (lambda: RangeScanner().scan([0.0, np.nan, 0.0], [S2]), "pose"),
    (lambda: RangeScanner().scan([0.0, 0.0, 0.0], [Sphere([0.0, 0.0, 0.0], 1.0)]), "obstacles"),
]


@pytest.mark.parametrize("make, name", BAD, ids=[f"{i}-{b[1]}" for i, b in enumerate(BAD)])
def test_bad_input_names_the_argument(make, name):
    with pytest.raises(ValueError, match=rf"Expected `{name}`"):
        make()


@pytest.mark.parametrize(
    "make",
    [
        lambda: Moving("sphere", lambda t: [0.0, 0.0]),
        lambda: Moving(S2, "lambda t: [t, 0]"),
        lambda: ObstacleSet([S2, 1.0]),
        lambda: ObstacleSet(S2),
        lambda: RangeScanner().scan([0.0, 0.0, 0.0], [PointCloud(np.ones((2, 2)))]),
        lambda: RangeScanner().scan([0.0, 0.0, 0.0], [S2], rng=3),
    ],
)
def test_wrong_types_raise_type_error(make):
    with pytest.raises(TypeError, match="Expected|cannot be ray cast"):
        make()


def test_shapes_are_read_only():
    s = Sphere([0.0, 0.0], 1.0)
    with pytest.raises(ValueError):
        s.center[0] = 1.0
