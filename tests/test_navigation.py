"""Tests of the contouring field Psi (3.65)-(3.70) and the navigation field F (3.72).

Oracles: closed-form properties of (3.70) and (3.72) (norm v_r, orthogonality of Psi_G and
T_lambda, the cases of (3.72), the normal velocity of a moving obstacle), central finite
differences of F with global queries for its Jacobian and time derivative, a straight path
aimed exactly at an obstacle for the case Pi A = 0, and closed-loop runs modelled on the thesis'
Sections 5.2.2 (quadcopter, spheres) and 5.3.2.3 (skid steer, cones seen by a laser scanner).
Randomness is seeded.
"""

from __future__ import annotations

import numpy as np
import pytest

from vfnav import VectorField, curves, gains, sim
from vfnav.control import DoubleIntegrator, Quadcopter, SingleIntegrator, SkidSteer
from vfnav.control.integrators import field_signals
from vfnav.field import NavigationField, NavigationMode, contouring_field
from vfnav.obstacles import Moving, ObstacleSet, RangeScanner, Sphere

RNG_SEED = 20220318

#: ||F|| = ||Psi|| = v_r: unit components scaled by eta of (3.29), exact to a few roundings.
NORM_RTOL = 1e-12
#: Central-difference step of the test's own (global-query) derivatives. Truncation
#: h^2 |F'''| ~ 1e-10, rounding eps v_r / h ~ 1e-10, closest-point noise ~1e-13 / h ~ 1e-7.
FD_H = 1e-6
FD_HT = 1e-5
#: Analytic-Taylor (library) against global-query (test) differences, in units of max(1, |J|);
#: measured <= 2e-6 (callable auxiliary) away from the switches of (3.72).
FD_ATOL = 1e-5

# Section 5.2.2: lambda = 0.4, D_in = 0.55, D_in0 = 0.7, k_f = 4 (v_r = 1 here, not 0.5, so
# that the runs are half as long).
LAM, D_IN, D_IN0 = 0.4, 0.55, 0.7
DT = 0.01
#: With a single integrator F is followed exactly; the zero-order hold moves the robot
#: v_r DT = 1 cm per period along a held direction, so D_o can fall below lambda by at most
#: about that much once it is below D_in0. Measured minimum: 0.405 (above lambda).
SINGLE_MARGIN = 0.01


def _circle_nav(**kw) -> tuple[NavigationField, ObstacleSet]:
    c = curves.named("circle", radius=2.0)
    phi = VectorField(c, 1.0, gains.atan(4.0))
    obs = ObstacleSet([Sphere([0.0, 2.0], 0.2),      # centred on the path
                       Sphere([-2.3, 0.0], 0.2),     # beside it, outside the circle
                       Sphere([0.0, -1.7], 0.2)])    # beside it, inside the circle
    return NavigationField(phi, obs, LAM, D_IN, D_IN0, **kw), obs


def _rng_points(m: int, seed: int = RNG_SEED) -> np.ndarray:
    rng = np.random.default_rng(seed)
    ang = rng.uniform(0, 2 * np.pi, m)
    rad = rng.uniform(1.3, 2.7, m)
    return np.c_[rad * np.cos(ang), rad * np.sin(ang)]


# ------------------------------------------------------------------ the fields
def test_norm_is_v_r_and_never_nan_in_every_mode():
    nav, _ = _circle_nav()
    P = _rng_points(2000)
    rec = nav.evaluate(P)
    assert np.all(np.isfinite(rec.velocity))
    np.testing.assert_allclose(np.linalg.norm(rec.velocity, axis=-1), 1.0, rtol=NORM_RTOL)
    counts = np.bincount(rec.mode, minlength=3)
    assert np.all(counts > 20)                        # every case of (3.72) is exercised
    # Psi itself, everywhere: ||Psi|| = v_r and Psi_G is orthogonal to T_lambda.
    np.testing.assert_allclose(np.linalg.norm(rec.psi.velocity, axis=-1), 1.0, rtol=NORM_RTOL)
    np.testing.assert_allclose(np.sum(rec.psi.convergent * rec.psi.tangent, axis=-1), 0.0,
                               atol=1e-12)            # exact: T_lambda = Pi A / |Pi A|
    np.testing.assert_allclose(np.sum(rec.psi.tangent * rec.obstacle_vector, axis=-1), 0.0,
                               atol=1e-12)            # T_lambda lies in the level set of D_o


def test_cases_of_3_72():
    nav, obs = _circle_nav()
    P = _rng_points(2000, RNG_SEED + 1)
    rec = nav.evaluate(P)
    Do = rec.obstacle_distance
    inside = rec.obstacle_closest.inside
    assert 5 < inside.sum() < 100        # some samples fall inside the obstacles (27 here)
    # Outside the obstacles, the cases exactly as printed in (3.72).
    approach = np.sum(rec.obstacle_vector * rec.phi.velocity, axis=-1) < 0
    phi_mode = ~approach | (Do > D_IN0)
    out = ~inside
    np.testing.assert_array_equal((rec.mode == NavigationMode.PHI)[out], phi_mode[out])
    np.testing.assert_array_equal((rec.mode == NavigationMode.PSI)[out],
                                  (approach & (Do < D_IN))[out])
    # Inside (D_o = 0, so D_o^T Phi = 0) the outward normal decides: Psi, pushing out, unless
    # Phi already leaves the obstacle.
    leaving = np.sum(rec.obstacle_closest.normal * rec.phi.velocity, axis=-1) >= 0
    np.testing.assert_array_equal((rec.mode == NavigationMode.PSI)[inside], ~leaving[inside])
    assert np.all(np.sum(rec.velocity * rec.obstacle_closest.normal, axis=-1)[inside] > 0)
    phi_rows = rec.mode == NavigationMode.PHI
    # Exact: F is Phi (resp. Psi) itself in these cases.
    np.testing.assert_allclose(rec.velocity[phi_rows], rec.phi.velocity[phi_rows], atol=0)
    psi = rec.mode == NavigationMode.PSI
    np.testing.assert_allclose(rec.velocity[psi], rec.psi.velocity[psi], atol=0)
    blend = rec.mode == NavigationMode.BLEND
    th = (Do[blend] - D_IN) / (D_IN0 - D_IN)                               # (3.71)
    np.testing.assert_allclose(rec.theta[blend], th, rtol=1e-12)          # same formula
    mix = th[:, None] * rec.phi.velocity[blend] + (1 - th)[:, None] * rec.psi.velocity[blend]
    np.testing.assert_allclose(rec.velocity[blend],
                               mix / np.linalg.norm(mix, axis=-1, keepdims=True),
                               atol=1e-12)          # v_r = 1; a few roundings
    assert np.all(rec.obstacle_index[Do < D_IN0] >= 0)
    # D_in0 = D_in suppresses the blend (Section 5.3.2.3).
    narrow = NavigationField(nav.field, obs, LAM, D_IN, D_IN)
    assert not np.any(narrow.evaluate(P).mode == NavigationMode.BLEND)


def test_contouring_field_on_S_o_and_off_it():
    """On S_o (D_o = lambda) Psi is v_r T_lambda; outside it pulls in, inside it pushes out."""
    ob = Sphere([0.0, 0.0], 0.5)
    A = np.array([1.0, 0.3])
    for r, sign in ((0.5 + LAM, 0), (0.5 + 2 * LAM, -1), (0.5 + 0.5 * LAM, 1), (0.2, 1)):
        p = np.array([0.0, -r])
        psi = contouring_field(ob.closest(p), A, LAM, 1.0, gains.atan(2.0))
        nhat = np.array([0.0, -1.0])
        radial = float(psi.velocity @ nhat)
        assert np.sign(round(radial, 12)) == sign
        assert float(psi.tangent @ np.array([1.0, 0.0])) == pytest.approx(1.0)  # along Pi A
    # Inside the obstacle (D_o = 0) the field is defined and points out.
    inside = contouring_field(ob.closest([0.1, -0.1]), A, LAM, 1.0, gains.atan(2.0))
    assert np.all(np.isfinite(inside.velocity))
    assert float(inside.velocity @ np.array([0.1, -0.1])) > 0


def test_feedforward_of_a_moving_obstacle_keeps_the_distance():
    """(3.69): on S_o the normal velocity of Psi equals that of the obstacle, so dD_o/dt = 0."""
    w = np.array([0.3, 0.4])                       # the obstacle's velocity, m/s
    ob = Moving(Sphere(np.zeros(2), 0.5), lambda t: w * t, lambda t: w)
    rng = np.random.default_rng(RNG_SEED + 2)
    ang = rng.uniform(0, 2 * np.pi, 50)
    P = (0.5 + LAM) * np.c_[np.cos(ang), np.sin(ang)]
    oc = ob.closest(P, 0.0)
    psi = contouring_field(oc, rng.normal(size=(50, 2)), LAM, 1.0, gains.atan(2.0))
    nhat = oc.normal
    # dD_o/dt along the robot's motion = n . (Psi - w): zero up to roundings.
    np.testing.assert_allclose(np.sum(nhat * (psi.velocity - w), axis=-1), 0.0,
                               atol=1e-12)          # roundings of unit-sized terms
    np.testing.assert_allclose(np.linalg.norm(psi.velocity, axis=-1), 1.0, rtol=NORM_RTOL)


def test_no_obstacle_gives_the_original_field():
    c = curves.named("circle", radius=2.0)
    phi = VectorField(c, 1.0, gains.atan(4.0))
    P = _rng_points(20)
    for obstacles in (None, [], lambda t, p: None):
        nav = NavigationField(phi, obstacles, LAM, D_IN, D_IN0)
        rec = nav.evaluate(P)
        np.testing.assert_array_equal(rec.velocity, phi.evaluate(P).velocity)
        assert np.all(rec.mode == 0) and np.all(np.isinf(rec.obstacle_distance))
        J, dt = nav.derivatives_from(P, 0.0, rec)
        np.testing.assert_allclose(J, phi.jacobian(P), atol=0)   # it is J_Phi itself


def test_record_carries_the_signals_controllers_log():
    nav, _ = _circle_nav()
    rec = nav.evaluate([0.3, 2.5])
    sig = field_signals(rec)
    assert sig["D"] == rec.phi.distance and sig["s"] == rec.phi.s
    assert sig["eta"] == 1.0 and sig["unique"] == 1.0
    assert rec.obstacle_distance == pytest.approx(np.hypot(0.3, 0.5) - 0.2)   # a sphere: exact


def test_validation():
    c = curves.named("circle", radius=2.0)
    phi = VectorField(c, 1.0, gains.atan(4.0))
    ob = Sphere([0.0, 2.0], 0.2)
    with pytest.raises(ValueError, match="D_in"):
        NavigationField(phi, ob, 0.6, 0.5, 0.7)          # lambda < D_in (Section 3.4.2)
    with pytest.raises(ValueError, match="D_in0"):
        NavigationField(phi, ob, 0.4, 0.6, 0.5)
    with pytest.raises(TypeError, match="auxiliary"):
        NavigationField(phi, ob, 0.4, 0.6, 0.7, auxiliary="best")
    with pytest.raises(ValueError, match="dim"):
        NavigationField(phi, Sphere([0.0, 0.0, 0.0], 1.0), 0.4, 0.6, 0.7)
    with pytest.raises(TypeError, match="Obstacle"):
        NavigationField(phi, lambda t, p: "rock", 0.4, 0.6, 0.7).evaluate([0.0, 0.0])


# ------------------------------------------------------------------ derivatives
@pytest.mark.parametrize("auxiliary", ["field", "tangent", "callable"])
def test_jacobian_and_time_derivative_against_finite_differences(auxiliary):
    c = curves.named("ripple_circle")
    phi = VectorField(c, 0.5, gains.atan(4.0))
    x1 = c.point(np.array(0.8))
    mv = Moving(Sphere(np.zeros(3), 0.2), lambda t: x1 + [0.1 * np.sin(t), 0.0, 0.1],
                lambda t: np.array([0.1 * np.cos(t), 0.0, 0.0]))
    aux = (lambda p, t: np.broadcast_to([0.0, 0.3, 1.0], np.shape(p))) \
        if auxiliary == "callable" else auxiliary
    nav = NavigationField(phi, mv, LAM, D_IN, D_IN0, auxiliary=aux)
    rng = np.random.default_rng(RNG_SEED + 3)
    P = x1 + 0.4 * rng.normal(size=(40, 3))
    t = 0.3
    rec = nav.evaluate(P, t)
    assert np.all(np.bincount(rec.mode, minlength=3) > 3)      # every case is exercised
    J, dt = nav.derivatives_from(P, t, rec)
    Jb = np.stack([(nav.velocity(P + FD_H * e, t) - nav.velocity(P - FD_H * e, t)) / (2 * FD_H)
                   for e in np.eye(3)], axis=-1)
    dtb = (nav.velocity(P, t + FD_HT) - nav.velocity(P, t - FD_HT)) / (2 * FD_HT)
    # Points within a step of a switch of (3.72) have no derivative: leave them out.
    F0 = rec.velocity
    smooth = np.ones(len(P), bool)
    for e in np.eye(3):
        smooth &= nav.evaluate(P + 1e-4 * e, t).mode == rec.mode
        smooth &= nav.evaluate(P - 1e-4 * e, t).mode == rec.mode
    assert smooth.sum() > 30              # most points are away from a switch (37 of 40)
    scale = np.maximum(1.0, np.abs(Jb).max(axis=(1, 2)))
    err = np.abs(J - Jb).max(axis=(1, 2)) / scale
    assert err[smooth].max() < FD_ATOL
    assert np.abs(dt - dtb)[smooth].max() < FD_ATOL * max(1.0, np.abs(dtb).max())
    assert np.abs(dtb[smooth & (rec.mode == 2)]).max() > 1e-3   # the motion is felt
    assert np.all(np.isfinite(F0))


def test_static_scene_has_no_time_derivative():
    nav, _ = _circle_nav()
    P = _rng_points(30)
    rec = nav.evaluate(P)
    _, dt = nav.derivatives_from(P, 0.0, rec)
    assert np.all(dt == 0.0)


# ------------------------------------------------------------------ Pi A = 0
def test_head_on_approach_where_pi_a_vanishes():
    """An obstacle centred on a straight path, the robot on the path: Phi points exactly at
    the obstacle, Pi A = 0 (left open by the thesis). The fallback turns the robot by +90
    degrees (counter-clockwise around the obstacle), flagged, never NaN."""
    line = curves.Polyline.from_points([[-10.0, 0.0], [10.0, 0.0]], closed=False)
    ob = Sphere([0.0, 0.0], 0.3)
    phi = VectorField(line, 1.0, gains.atan(1.0))
    nav = NavigationField(phi, ob, LAM, 0.6, 0.8)
    rec = nav.evaluate([-0.7, 0.0])                       # on S_o, head-on
    assert bool(rec.fallback) and int(rec.mode) == NavigationMode.PSI
    np.testing.assert_allclose(rec.velocity, [0.0, -1.0], atol=1e-15)   # rot90 of n = (-1, 0)
    # 3D: the default fallback axis is +z, over the obstacle.
    line3 = curves.Polyline.from_points([[-10.0, 0.0, 1.0], [10.0, 0.0, 1.0]], closed=False)
    nav3 = NavigationField(VectorField(line3, 1.0, gains.atan(1.0)), Sphere([0.0, 0.0, 1.0],
                                                                             0.3), LAM, 0.6, 0.8)
    rec3 = nav3.evaluate([-0.7, 0.0, 1.0])
    assert bool(rec3.fallback)
    np.testing.assert_allclose(rec3.velocity, [0.0, 0.0, 1.0], atol=1e-15)
    # Closed loop, from exactly head-on: finite all the way, past the obstacle and back on the
    # path, having gone round it below (counter-clockwise).
    res = sim.simulate(sim.SingleIntegrator(2), SingleIntegrator(nav).policy(), [-2.0, 0.0],
                       6.0, dt=DT)
    assert res.reason == sim.StopReason.FINISHED and np.all(np.isfinite(res.u))
    x = res.x
    Do = ob.closest(x).distance
    assert Do.min() > LAM - SINGLE_MARGIN
    passing = np.abs(x[:, 0]) < 0.05                      # abreast of the centre
    assert passing.any() and np.all(x[passing, 1] < -0.5)   # below: counter-clockwise
    assert x[-1, 0] > 2.0 and abs(x[-1, 1]) < 0.1         # past it, back within 10 cm (0.09)


def test_head_on_with_a_strong_gain_goes_round_with_A_phi_and_with_the_tangent():
    """The open issue of Section 3.4.2. With A = Phi, near the point of S_o where Phi points
    at the obstacle, T_lambda turns back towards it when (2/pi) k_f rho > 1 (here (2/pi) 4 0.7
    = 1.8): evaluated afresh each step the robot stops there (tests/test_obstacle_safety.py
    shows it). The controller carries the obstacle pass, whose side does not turn back: with
    A = Phi and with A = T* (the default) the robot goes round."""
    line = curves.Polyline.from_points([[-10.0, 0.0], [10.0, 0.0]], closed=False)
    ob = Sphere([0.0, 0.0], 0.3)
    phi = VectorField(line, 1.0, gains.atan(4.0))
    for aux in ("field", "tangent"):
        nav = NavigationField(phi, ob, LAM, 0.6, 0.8, auxiliary=aux)
        res = sim.simulate(sim.SingleIntegrator(2), SingleIntegrator(nav).policy(),
                           [-2.0, 0.0], 6.0, dt=DT)
        assert np.all(np.isfinite(res.u))
        assert ob.closest(res.x).distance.min() > LAM - SINGLE_MARGIN
        assert res.x[-1][0] > 2.0, aux                  # went round


# ------------------------------------------------------------------ closed loop
def test_single_integrator_contours_obstacles_on_and_beside_a_circle():
    nav, obs = _circle_nav()
    res = sim.simulate(sim.SingleIntegrator(2), SingleIntegrator(nav).policy(), [3.0, -0.5],
                       15.0, dt=DT)
    assert res.reason == sim.StopReason.FINISHED
    x = res.x
    rec = nav.evaluate(x)                 # the same global queries as the run, in one batch
    Do, D = rec.obstacle_distance, rec.distance
    first = int(np.argmax(Do < D_IN0))
    assert Do[first:].min() > LAM - SINGLE_MARGIN
    for i in range(3):                    # each obstacle was contoured by Psi
        mine = rec.obstacle_index == i
        assert np.sum(mine & (rec.mode == NavigationMode.PSI)) > 30    # >= 0.3 s (86 to 172)
        assert Do[mine].min() < LAM + 0.05            # it came round at about lambda
    assert D[Do < D_IN].max() > 0.3                   # it left the curve to do so
    lap = np.unwrap(np.arctan2(x[:, 1], x[:, 0]))
    assert lap[-1] - lap[0] > 2 * np.pi               # and went on round
    assert D[-1] < 0.01                               # back on the curve (measured 0.001)
    assert not np.any(rec.fallback)


def test_double_integrator_in_3d_contours_from_below_and_from_above():
    """Section 5.2.2 with the rippled circle (5.3): a sphere just above the curve is
    contoured from below, one just below it from above."""
    c = curves.named("ripple_circle")
    phi = VectorField(c, 0.5, gains.atan(4.0))        # v_r = 0.5, k_f = 4 (the thesis')
    x1, x2 = c.point(np.array(0.8)), c.point(np.array(1.9))
    obs = ObstacleSet([Sphere(x1 + [0.0, 0.0, 0.15], 0.2), Sphere(x2 - [0.0, 0.0, 0.15], 0.2)])
    # A = Phi, as (3.72): Phi points back to the curve, so the side is the curve's (with the
    # default A = T*, horizontal here, the second sphere is passed sideways: n_z = -0.23).
    nav = NavigationField(phi, obs, LAM, D_IN, D_IN0, auxiliary="field")
    x0 = np.r_[c.point(np.array(0.0)), phi.velocity(c.point(np.array(0.0)))]
    # Guidance at 20 Hz (the double integrator's state is integrated at 100 Hz): the
    # trajectory differs from the one at 100 Hz by under 2 mm in D_o (measured).
    res = sim.simulate(sim.DoubleIntegrator(3), DoubleIntegrator(nav, 4.0).policy(), x0, 16.0,
                       dt=DT, control_dt=0.05)
    assert res.reason == sim.StopReason.FINISHED
    x = res.x[:, :3]
    oc = obs.closest(x)
    first = int(np.argmax(oc.distance < D_IN0))
    # The double integrator lags F by |F - v| / k_v: D_o may dip below lambda by about a
    # centimetre (measured minimum 0.4025, above lambda).
    assert oc.distance[first:].min() > LAM - 0.02
    z_at_closest = []
    for i in range(2):
        mine = np.nonzero(oc.index == i)[0]
        k = mine[np.argmin(oc.distance[mine])]
        assert oc.distance[k] < LAM + 0.05           # it came round at about lambda
        z_at_closest.append(oc.normal[k, 2])
    assert z_at_closest[0] < -0.5                     # below the first sphere (n_z = -0.6)
    assert z_at_closest[1] > 0.5                      # above the second one (n_z = +0.8)
    D = c.closest(x).distance
    assert D.max() > 0.3 and D[-1] < 0.05             # left the curve and came back to it
    assert np.unwrap(res.signals["s"])[-1] > 2.3      # past both obstacles


def test_skid_steer_contours_cones_seen_by_a_range_scanner():
    """Section 5.3.2.3: lemniscate a = 4, b = 0.8, v_r = 0.5, d = 0.3, k_f = 2.5,
    D_in0 = D_in = 1.2, lambda = 0.7; the closest obstacle point comes from a planar scan of
    the cones (radius 0.15 m) taken at the control point. One cone is contoured clockwise,
    the other counter-clockwise."""
    c = curves.named("lemniscate", a=4.0, b=0.8)
    phi = VectorField(c, 0.5, gains.atan(2.5))

    def beside(s: float, offset: float) -> np.ndarray:
        T = c.tangent(np.array(s))
        return c.point(np.array(s)) + offset * np.array([-T[1], T[0]])

    cones = [Sphere(beside(0.35, 0.4), 0.15),        # left of the path: passed on its right
             Sphere(beside(1.05, -0.4), 0.15)]       # right of the path: passed on its left
    world = ObstacleSet(cones)
    scanner = RangeScanner(n_beams=360, max_range=4.0)

    def seen(t: float, p: np.ndarray):
        scan = scanner.scan([p[0], p[1], 0.0], world, t)
        return scan.as_point_cloud() if len(scan.points) else None

    nav = NavigationField(phi, seen, 0.7, 1.2, 1.2)
    ctrl = SkidSteer(nav, d=0.3, local_search=True)
    model = sim.SkidSteer(d=0.3)
    s0 = -0.8
    p0, T0 = c.point(np.array(s0)), c.tangent(np.array(s0))
    th = float(np.arctan2(T0[1], T0[0]))
    x0 = np.r_[p0 - 0.3 * np.array([np.cos(th), np.sin(th)]), th]   # control point on the path
    # Guidance at 20 Hz, as a laser scanner would allow (the thesis' Hokuyo gives 40 Hz).
    res = sim.simulate(model, ctrl.policy(), x0, 20.0, dt=DT, control_dt=0.05)
    assert res.reason == sim.StopReason.FINISHED and np.all(np.isfinite(res.u))
    xp = res.position()
    oc = world.closest(xp)
    first = int(np.argmax(oc.distance < 1.2))
    # The control point follows F exactly between samples; at 20 Hz it moves v_r 0.05 = 2.5 cm
    # per held command (and the cloud's 1 degree beams cost < 1 mm). Measured minimum 0.70.
    assert oc.distance[first:].min() > 0.7 - 0.025
    swept = []
    for cone in cones:
        rel = xp - cone.center
        ang = np.unwrap(np.arctan2(rel[:, 1], rel[:, 0]))
        near = np.linalg.norm(rel, axis=-1) - cone.radius < 1.0   # within ~D_in of the cone
        assert near.any()
        idx = np.nonzero(near)[0]
        swept.append(ang[idx[-1]] - ang[idx[0]])
    assert swept[0] > 1.0                              # counter-clockwise round the first
    assert swept[1] < -1.0                             # clockwise round the second
    D = res.signals["D"]
    assert D.max() > 0.3 and D[-1] < 0.02              # left the path, then back on it
    assert np.all(np.diff(np.unwrap(res.signals["s"])) > 0)   # the local search kept its branch


def test_quadcopter_controller_accepts_the_navigation_field():
    """The thrust and body-rate controller of Chapter 4 (mass 1 kg, k_v = 4, k_beta = 8 as in
    Section 5.2.2) on the quadcopter model (4.1), with F and its finite-difference Jacobian in
    place of Phi: it goes under the first sphere of the 3D run above."""
    c = curves.named("ripple_circle")
    phi = VectorField(c, 0.5, gains.atan(4.0))
    x1 = c.point(np.array(0.8))
    obs = Sphere(x1 + [0.0, 0.0, 0.15], 0.2)
    nav = NavigationField(phi, obs, LAM, D_IN, D_IN0)
    p0 = c.point(np.array(0.0))
    x0 = np.r_[p0, phi.velocity(p0), np.eye(3).ravel()]
    ctrl = Quadcopter(nav, mass=1.0, k_v=4.0, k_beta=8.0)
    # Controller at 50 Hz, dynamics at 200 Hz.
    res = sim.simulate(sim.Quadcopter(1.0), ctrl.policy(), x0, 6.0, dt=0.005, control_dt=0.02)
    assert res.reason == sim.StopReason.FINISHED and np.all(np.isfinite(res.u))
    oc = obs.closest(res.x[:, :3])
    k = int(np.argmin(oc.distance))
    # The attitude loop adds a lag to the double integrator's: D_o may dip below lambda by
    # about a centimetre (measured minimum 0.4065 over this run, 0.399 on a longer one).
    assert oc.distance.min() > LAM - 0.02
    assert oc.distance[k] < LAM + 0.05 and oc.normal[k, 2] < -0.5   # round it, from below
    assert np.unwrap(res.signals["s"])[-1] > 1.2                   # and past it
