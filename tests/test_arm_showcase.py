"""The manipulator showcase (Section 5.3.3): a KR5 tool circle followed through joint space.

Oracles: the exact circle geometry (point-circle distance and axis angle checked against dense
sampling), the torus identity ``q ~ q + 2 pi e_i`` (a shifted start must give the same run up to
rounding), and roboticstoolbox's own KR5 model for the tool poses (skipped without the ``arm``
extra).
"""

from __future__ import annotations

import numpy as np
import pytest

from vfnav.adapters.arm import (
    circle_position_error,
    joint_torus_curve,
    run_arm_showcase,
    tool_axis_error,
)
from vfnav.curves import Polyline, Spline, Torus
from vfnav.kinematics import TWO_PI, SerialArm, joint_space_circle

# Run settings shared by the tests: 100 Hz control, field speed 0.5 rad/s, k_f = 10 1/rad. The
# joint curve is ~3.5 rad long (a lap in ~7 s); from q = 0 (D ~ 2.37 rad) the arm converges in
# ~7 s, so 8 s is the end of the transient and 15 s leaves a full lap after it.
SPEED = 0.5
K_F = 10.0
DT = 0.01
DURATION = 15.0
T_CONVERGED = 8.0

# After convergence: measured D <= 1.3e-3 rad. D does not go to exactly 0 because the command
# is held over each 10 ms step (zero-order hold): each step leaves the curve by about
# (v dt)^2 kappa / 2 and the field brings it back at a rate (2/pi) k_f v, a bias of
# ~1e-3 rad for this curve's curvature. 5e-3 rad (0.3 degrees of joint angle) bounds it with margin
# and is still 500 times below the start.
D_CONVERGED = 5e-3
# Tool position after convergence: measured <= 0.3 mm; the brief asks for a few millimetres.
POSITION_TOL = 2e-3
# Tool axis after convergence: measured <= 0.01 degrees; the brief asks for within a degree.
ORIENTATION_TOL = np.deg2rad(1.0)
# The same run from a start shifted by 2 pi in some joints: the field is 2 pi periodic, so the
# runs differ only by rounding of angles of size ~2 pi over 1500 steps (measured ~1e-13).
WRAP_TOL = 1e-9
# Agreement of our FK with roboticstoolbox's KR5 (both float64 DH products).
RTB_TOL = 1e-9


@pytest.fixture(scope="module")
def joint_curve():
    return joint_space_circle(SerialArm.kr5())


@pytest.fixture(scope="module")
def run(joint_curve):
    return run_arm_showcase(joint_curve=joint_curve, speed=SPEED, k_f=K_F, dt=DT,
                            duration=DURATION)


def test_circle_error_functions_match_dense_sampling():
    rng = np.random.default_rng(7)
    c = np.array([0.6, 0.0, 0.5])
    n = np.array([1.0, 0.0, 0.0])
    R = 0.15
    th = np.linspace(0.0, TWO_PI, 50_001)
    circle = c + R * np.stack([np.zeros_like(th), np.cos(th), np.sin(th)], axis=-1)
    p = c + rng.normal(scale=0.2, size=(20, 3))
    brute = np.min(np.linalg.norm(p[:, None, :] - circle[None, :, :], axis=-1), axis=1)
    # Sampling step h = R 2 pi / 5e4 = 1.9e-5 m: the brute-force minimum overestimates by at
    # most (h/2)^2 / (2 d), below 1e-8 m for points at d > 5 mm from the circle.
    assert brute.min() > 5e-3
    np.testing.assert_allclose(circle_position_error(p, c, R, n), brute, atol=1e-8)
    z = rng.normal(size=(20, 3))
    z /= np.linalg.norm(z, axis=-1, keepdims=True)
    # arccos of the dot product is accurate away from 0 and pi, which random axes are.
    np.testing.assert_allclose(tool_axis_error(z, n), np.arccos(z @ n), atol=1e-12)
    assert tool_axis_error(n, 2.0 * n) == 0.0


@pytest.mark.parametrize("kind, base", [("spline", Spline), ("polyline", Polyline)])
def test_joint_torus_curve_passes_through_the_ik_samples(joint_curve, kind, base):
    curve = joint_torus_curve(joint_curve, kind)
    assert isinstance(curve, Torus) and isinstance(curve.base, base)
    assert curve.closed
    np.testing.assert_array_equal(curve.periods, np.full(6, TWO_PI))
    q = joint_curve.q[::30]
    shifted = q + TWO_PI * np.array([1, -1, 0, 2, 0, -3])
    # The curve interpolates the samples: D there is rounding plus the closest-point solver's
    # own tolerance (~1e-12 on a 3.5 rad curve).
    assert np.max(curve.closest(q).distance) < 1e-8
    assert np.max(curve.closest(shifted).distance) < 1e-8


def test_showcase_converges_from_the_stretched_out_pose(run):
    # The start is q = 0, the singular stretched-out pose, far from the curve.
    np.testing.assert_array_equal(run.q[0], np.zeros(6))
    assert run.D[0] > 2.0
    assert run.sim.finished
    for a in (run.q, run.D, run.tool_path, run.position_error, run.orientation_error):
        assert np.all(np.isfinite(a))
    m = run.metrics(T_CONVERGED)
    assert m.D_max < D_CONVERGED
    assert m.position_error_max < POSITION_TOL
    assert m.orientation_error_max < ORIENTATION_TOL
    # The field never increases D for a single integrator in continuous time (Prop. 2); the
    # 10 ms steps may break that only at the level of the hold bias (D_CONVERGED).
    assert np.all(np.diff(run.D) < D_CONVERGED)
    # The tool goes round the circle: the angle about the normal advances by more than a full
    # turn over the 7 s after convergence (one lap of the joint curve is ~7 s).
    jc = run.joint_curve
    u = np.cross([0.0, 0.0, 1.0], jc.tool_axis)
    e = run.tool_path[run.t >= T_CONVERGED] - jc.center
    angle = np.unwrap(np.arctan2(e[:, 2], e @ u))
    assert abs(angle[-1] - angle[0]) > TWO_PI


def test_showcase_torus_wrap_gives_the_same_run(run, joint_curve):
    shift = TWO_PI * np.array([1.0, 0.0, 0.0, -1.0, 0.0, 2.0])
    wrapped = run_arm_showcase(joint_curve=joint_curve, speed=SPEED, k_f=K_F, dt=DT,
                               duration=DURATION, q0=shift)
    np.testing.assert_allclose(wrapped.D, run.D, atol=WRAP_TOL)
    np.testing.assert_allclose(wrapped.q - shift, run.q, atol=WRAP_TOL)
    np.testing.assert_allclose(wrapped.tool_path, run.tool_path, atol=WRAP_TOL)
    m = wrapped.metrics(T_CONVERGED)
    assert m.D_max < D_CONVERGED and m.position_error_max < POSITION_TOL
    # Without the torus the shifted start would be a whole turn away from the curve.
    euclid = Polyline.from_points(joint_curve.q, closed=True)
    assert float(euclid.closest(shift).distance) > TWO_PI


def test_tool_poses_agree_with_roboticstoolbox(run):
    rtb = pytest.importorskip(
        "roboticstoolbox",
        reason="roboticstoolbox-python (extra 'arm') is not installed: pip install 'vfnav[arm]'")
    kr5 = rtb.models.DH.KR5()
    for k in np.linspace(0, len(run.t) - 1, 7).astype(int):
        T = np.asarray(kr5.fkine(run.q[k]).A)
        np.testing.assert_allclose(T[:3, 3], run.tool_path[k], atol=RTB_TOL)
        np.testing.assert_allclose(T[:3, 2], run.tool_axis[k], atol=RTB_TOL)
