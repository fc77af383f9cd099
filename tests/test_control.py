"""Tests of the controllers of vfnav.control other than the quadcopter (tests/test_quadcopter.py).

Oracles: Lemma 10 (``Phi - v = e0 exp(-k_v t)`` for the double integrator), the kinematics of
the control point of (2.1) and the wheel map (5.9), the thesis' numbers of 5.3.2.1 (skid steer
on an ellipse, D below 2 cm), the comparison of Figure 2.2 (path following against trajectory
tracking), and the direction-keeping scaling of the joint-velocity limits.
"""

from __future__ import annotations

import numpy as np
import pytest

from vfnav import VectorField, curves, gains, sim
from vfnav.control import (
    DifferentialDrive,
    DoubleIntegrator,
    JointVelocity,
    SingleIntegrator,
    SkidSteer,
    TrajectoryTracker,
    feedback_linearization,
)

# ---------------------------------------------------------------------------------------------
# double integrator (4.3), Lemma 10
# ---------------------------------------------------------------------------------------------


def test_double_integrator_speed_error_decays_as_exp_minus_k_v_t():
    curve = curves.named("ellipse", a=2.0, b=1.2)
    field = VectorField(curve, speed=1.0, gain=gains.atan(k_f=1.0))
    k_v, dt = 2.0, 2e-3
    ctrl = DoubleIntegrator(field, k_v=k_v)
    x0 = np.array([2.6, 0.8, 0.0, 0.0])     # 0.82 m off the curve, at rest: e0 = Phi(p0)
    res = sim.simulate(sim.DoubleIntegrator(dim=2), ctrl.policy(), x0, 2.0, dt=dt)
    e = res.signals["Phi"] - res.x[:, 2:]
    np.testing.assert_allclose(res.signals["speed_error"], np.linalg.norm(e, axis=1),
                               atol=1e-15)   # the logged signal is ||Phi - v||
    e0 = e[0]
    assert np.linalg.norm(e0) == pytest.approx(1.0)   # ||Phi|| = v_r and v(0) = 0
    # Lemma 10: d(Phi - v)/dt = -k_v (Phi - v), so the vector keeps its direction.
    pred = e0 * np.exp(-k_v * res.t)[:, None]
    dev = np.linalg.norm(e - pred, axis=1)
    # Tolerance from the zero-order hold (the RK4 step of a held acceleration is exact): over a
    # hold, e_{k+1} = (1 - k_v dt) e_k + r_k with |r_k| <= M dt^2 / 2, M = max |d2Phi/dt2|.
    # (1 - k_v dt)^k differs from exp(-k_v t) by k_v^2 dt t / 2 exp(-k_v t) to first order, and
    # the r_k add at most M dt / (2 k_v). M is read from the logged field (0.65 m/s^3 here).
    phi = res.signals["Phi"]
    M = np.linalg.norm(np.diff(phi, 2, axis=0), axis=1).max() / dt**2
    bound = (np.linalg.norm(e0) * k_v**2 * dt * res.t / 2 * np.exp(-k_v * res.t)
             + M * dt / (2 * k_v))
    assert np.all(dev <= 1.1 * bound), (dev / bound).max()   # 1.1: second-order terms
    # the prediction itself has fallen by e^-4 = 0.018 and is still matched to 1 %
    assert dev[-1] < 0.01 * np.linalg.norm(pred[-1])


# ---------------------------------------------------------------------------------------------
# ground robots: feedback linearization (2.1) and the wheel map (5.9)
# ---------------------------------------------------------------------------------------------


def test_feedback_linearization_gives_the_control_point_the_wanted_velocity():
    rng = np.random.default_rng(0)
    for _ in range(20):
        F, psi, d = rng.normal(size=2), rng.uniform(-np.pi, np.pi), rng.uniform(0.05, 1.0)
        v, w = feedback_linearization(F, psi, d)
        # the point d ahead moves at v [cos psi, sin psi] + d w [-sin psi, cos psi] (Fig. 2.5)
        moved = v * np.array([np.cos(psi), np.sin(psi)]) + d * w * np.array(
            [-np.sin(psi), np.cos(psi)])
        np.testing.assert_allclose(moved, F, atol=1e-14)   # rounding of a 2x2 inverse


def test_skid_steer_wheel_speeds_invert_to_the_body_command():
    field = VectorField(curves.named("ellipse", a=1.7, b=1.0), speed=0.3,
                        gain=gains.atan(k_f=3.0))
    ctrl = SkidSteer(field, d=0.3, a=0.43, b=0.36)
    for pose in ([0.5, -1.8, np.pi / 2], [2.0, 0.3, -1.0], [-1.0, 0.2, 3.0]):
        wheels, rec, _ = ctrl(0.0, pose)
        body, _, _ = ctrl.body_command(0.0, pose)
        # the simulator's inverse wheel map (5.9) gives back (v, omega), to rounding
        np.testing.assert_allclose(sim.skid_steer_body_velocity(wheels, 0.43, 0.36), body,
                                   atol=1e-15)
        assert np.linalg.norm(rec.velocity) == pytest.approx(0.3)


def test_skid_steer_follows_the_ellipse_of_5_3_2_1_within_2_cm():
    # 5.3.2.1: ellipse of semi-axes 1.7 and 1.0 m, d = 0.3 m, v_r = 0.3 m/s, k_f = 3,
    # EspeleoRobo a = 0.43 m, b = 0.36 m, exact pose (the thesis' motion capture)
    field = VectorField(curves.named("ellipse", a=1.7, b=1.0), speed=0.3,
                        gain=gains.atan(k_f=3.0))
    ctrl = SkidSteer(field, d=0.3, a=0.43, b=0.36)
    model = sim.SkidSteer(a=0.43, b=0.36, d=0.3)
    x0 = np.array([0.5, -1.8, np.pi / 2])    # 0.55 m outside, facing across the curve
    res = sim.simulate(model, ctrl.policy(), x0, 20.0, dt=0.02)   # 50 Hz
    D = res.signals["D"]
    assert D[0] > 0.5
    after = res.t >= 10.0      # D falls below 2 cm at about 7 s
    assert D[after].max() < 0.02      # the thesis' figure; measured 0.5 mm
    # feedback linearization imposes the field's speed on the control point; the hold of
    # (v, omega) over 20 ms turns the straight step into an arc: chord/arc = 1 - O((w dt)^2)
    speed = np.linalg.norm(np.diff(res.position(), axis=0), axis=1) / 0.02
    np.testing.assert_allclose(speed[after[1:]], 0.3, rtol=1e-4)


def test_ground_controllers_reject_bad_input():
    planar = VectorField(curves.named("circle"), speed=1.0)
    spatial = VectorField(curves.named("knot"), speed=1.0)
    with pytest.raises(ValueError, match="`field` to be planar"):
        DifferentialDrive(spatial, d=0.2)
    with pytest.raises(ValueError, match="`d`"):
        DifferentialDrive(planar, d=0.0)
    with pytest.raises(ValueError, match="`b`"):
        SkidSteer(planar, d=0.2, b=0.0)
    with pytest.raises(ValueError, match=r"`pose` to have shape \(3,\)"):
        DifferentialDrive(planar, d=0.2)(0.0, [1.0, 2.0])
    with pytest.raises(TypeError, match="`field`"):
        SingleIntegrator("circle")
    with pytest.raises(ValueError, match="`k_v`"):
        DoubleIntegrator(planar, k_v=-1.0)


# ---------------------------------------------------------------------------------------------
# path following against trajectory tracking (Section 2.1.1, Figure 2.2)
# ---------------------------------------------------------------------------------------------

PVT_CURVE = curves.named("ellipse", a=2.0, b=1.2)
PVT_DT = 0.02      # 50 Hz
#: The path follower's zero-order-hold floor: each held step goes straight while the curve
#: turns (outward drift kappa v^2 dt^2 / 2), and the field pulls back at v_r (2/pi) k_f D:
#: D settles near kappa_max v_r dt / (2 (2/pi) k_f) = 0.011 m (kappa_max = a / b^2 = 1.39).
PF_FLOOR = 0.015


def path_vs_trajectory(x0, duration, saturation=None, **sim_kwargs):
    """Single integrator, speed 1, the same start for both controllers: (path, tracker) runs."""
    field = VectorField(PVT_CURVE, speed=1.0, gain=gains.atan(k_f=2.0))
    tracker = TrajectoryTracker(PVT_CURVE, speed=1.0, k=2.0, saturation=saturation)
    model = sim.SingleIntegrator(2)
    x0 = np.asarray(x0, dtype=float)
    kw = dict(dt=PVT_DT, saturation=saturation, **sim_kwargs)
    return (sim.simulate(model, SingleIntegrator(field).policy(), x0, duration, **kw),
            sim.simulate(model, tracker.policy(), x0, duration, **kw))


def test_start_far_from_the_reference():
    # the robot starts by the curve at s = 2.9, the tracker's reference at s = 0 (the far side)
    path, track = path_vs_trajectory([-2.3, 0.4], 8.0)
    D_path, D_track = path.signals["D"], track.signals["D"]
    assert D_path[0] == D_track[0] == pytest.approx(0.375, abs=1e-3)
    # the path follower only approaches the curve (D non-increasing, up to the hold's floor)
    assert np.diff(D_path).max() < 1e-3 and D_path.max() == D_path[0]
    # the tracker rushes across to its reference, leaving the curve on the way
    assert D_track.max() > 1.5 * D_track[0]
    assert np.linalg.norm(track.u, axis=1).max() > 4.0    # its speed is 8.6 at the start
    np.testing.assert_allclose(np.linalg.norm(path.u, axis=1), 1.0)   # always v_r


def test_motion_failure():
    start = PVT_CURVE.point(np.array([0.0]))[0]     # both on the curve, at the reference
    path, track = path_vs_trajectory(start, 12.0, failures=[(3.0, 6.0)])
    for res in (path, track):   # stopped during the failure
        inside = (res.t > 3.0 + PVT_DT) & (res.t < 6.0)
        assert np.ptp(res.x[inside], axis=0).max() == 0.0
    after = path.t >= 6.0
    D_path, D_track = path.signals["D"][after].max(), track.signals["D"][after].max()
    # the path follower resumes on the curve; the tracker, 3 m behind, cuts across to it
    assert D_path < PF_FLOOR
    assert D_track > 0.5          # measured 1.02 m
    assert D_path < 0.05 * D_track


def test_saturation_at_0_9_v_r():
    start = PVT_CURVE.point(np.array([0.0]))[0]
    path, track = path_vs_trajectory(start, 14.0, saturation=0.9)
    # saturation keeps the field's direction: the path follower goes round at 0.9
    np.testing.assert_allclose(np.linalg.norm(path.u, axis=1), 0.9)
    D_path, D_track = path.signals["D"].max(), track.signals["D"].max()
    assert D_path < PF_FLOOR
    # the tracker's reference runs away at 1 > 0.9 and the robot, chasing it, cuts the corners
    # (which shortens its way enough that it settles at a bounded lag behind it)
    assert D_track > 0.15         # measured 0.25 m, at each end of the major axis
    assert D_path < 0.1 * D_track
    lag = track.signals["tracking_error"]
    assert lag[track.t >= 4.0].min() > 0.1    # it never catches up: measured 0.27 to 0.45 m


# ---------------------------------------------------------------------------------------------
# joint velocities with limits (Section 5.3.3)
# ---------------------------------------------------------------------------------------------


def test_joint_velocity_limits_keep_the_field_direction():
    circle = curves.Parametric(lambda s: np.c_[0.3 + 0.5 * np.cos(s), -0.2 + 0.5 * np.sin(s)],
                               interval=(0.0, 2.0 * np.pi), closed=True)
    field = VectorField(circle, speed=0.6, gain=gains.atan(k_f=2.0))
    limits = np.array([0.2, 0.5])          # below the field's 0.6 rad/s on joint 0 at least
    ctrl = JointVelocity(field, q_dot_max=limits)
    arm = sim.JointArm(2, q_dot_max=limits)
    res = sim.simulate(arm, ctrl.policy(), np.array([1.4, 0.6]), 12.0, dt=0.02)
    u, phi = res.u_command, res.signals["Phi"]
    # within the limits, to rounding of the scaling
    assert np.all(np.abs(u) <= limits * (1 + 1e-12))
    # the same direction as the field: u = Phi / max_i(|Phi_i| / limit_i) when that exceeds 1
    cos = np.sum(u * phi, axis=1) / (np.linalg.norm(u, axis=1) * np.linalg.norm(phi, axis=1))
    np.testing.assert_allclose(cos, 1.0, atol=1e-12)
    scale = np.max(np.abs(phi) / limits, axis=1)
    assert np.all(scale > 1.0)             # the limits bind along the whole run here
    np.testing.assert_allclose(np.max(np.abs(u) / limits, axis=1), 1.0, atol=1e-12)
    np.testing.assert_array_equal(res.u, u)   # so the arm's own clipping never acts
    # slower, but D still falls at every step (dD/dt = -v_r G(D) / scale < 0: Proposition 2
    # holds for any positive scaling), from 0.86 to 0.029 rad in 12 s
    D = res.signals["D"]
    assert D[0] > 0.5 and np.all(np.diff(D) < 0) and D[-1] < 0.05 * D[0]
    with pytest.raises(ValueError, match="`q_dot_max`"):
        JointVelocity(field, q_dot_max=[0.2, 0.5, 0.1])
    with pytest.raises(ValueError, match="`q_dot_max`"):
        JointVelocity(field, q_dot_max=[0.2, 0.0])


def test_tracker_reference_moves_at_constant_speed_on_a_static_curve():
    tracker = TrajectoryTracker(PVT_CURVE, speed=1.0, k=2.0)
    length = PVT_CURVE.length()
    for t in (0.0, 1.3, 7.7, 20.0):
        r, r_dot = tracker.reference(t)
        s = float(PVT_CURVE.closest(r).s)
        # arc length speed * t (mod the length) to the accuracy of the 4096-sample table
        ell = float(PVT_CURVE.arc_length(np.array([s]))[0])
        assert abs((ell - t) % length) < 1e-3 or abs((ell - t) % length - length) < 1e-3
        assert np.linalg.norm(r_dot) == pytest.approx(1.0)
    with pytest.raises(ValueError, match="`curve` to be static"):
        TrajectoryTracker(curves.named("saddle"), speed=1.0, k=1.0)
