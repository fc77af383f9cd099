"""The manipulator experiment (Section 5.3.3) as the scenario ``manipulator-circle``.

A KR5 tool circle becomes a closed joint-space curve on the torus
(:func:`vfnav.kinematics.joint_torus_curve`), followed through joint space by the runner like
every scenario. Oracles: the exact circle geometry (point-circle distance and axis angle
checked against dense sampling), the torus identity ``q ~ q + 2 pi e_i`` (a shifted start must
give the same run up to rounding), and roboticstoolbox's own KR5 model for the tool poses
(skipped without the ``arm`` extra).
"""

from __future__ import annotations

import numpy as np
import pytest

from vfnav import scenarios
from vfnav.curves import Polyline, Spline, Torus
from vfnav.kinematics import (
    TWO_PI,
    SerialArm,
    circle_position_error,
    joint_space_circle,
    joint_torus_curve,
    tool_axis_error,
)
from vfnav.scenarios import simulate_scenario

# The scenario: 100 Hz control, field speed 0.5 rad/s, k_f = 2 1/rad, 30 s from q = 0 (D about
# 2.37 rad). Measured: D first within 1 cm at 11.4 s; the joint curve is about 3.5 rad long, a
# lap in about 7 s, so the 16 s after convergence (plus the scenario's 2 s settle) hold more
# than two laps.
SETTLE = 2.0
# After convergence (plus settle): measured D <= 4.4e-3 rad. D does not go to exactly 0
# because the command is held over each 10 ms step (zero-order hold) and the atan gain near
# the curve is only (2/pi) k_f = 1.3 /s: each step leaves the curve by about (v dt)^2 kappa / 2
# and the field brings it back slowly. 5e-3 rad (0.3 degrees of joint angle) bounds it and is
# still 470 times below the start.
D_CONVERGED = 5e-3
# Tool position after convergence: measured <= 1.44 mm; the thesis' whiteboard circle asks for
# a few millimetres.
POSITION_TOL = 2e-3
# Tool axis after convergence: measured well below 0.1 degree; within a degree is asked.
ORIENTATION_TOL = np.deg2rad(1.0)
# The same run from a start shifted by 2 pi in some joints: the field is 2 pi periodic, so the
# runs differ only by rounding of angles of size ~2 pi over 3000 steps (measured ~1e-13).
WRAP_TOL = 1e-9
# Agreement of our FK with roboticstoolbox's KR5 (both float64 DH products).
RTB_TOL = 1e-9


@pytest.fixture(scope="module")
def joint_curve():
    return joint_space_circle(SerialArm.kr5())


@pytest.fixture(scope="module")
def scenario():
    return scenarios.load("manipulator-circle")


@pytest.fixture(scope="module")
def run(scenario):
    return simulate_scenario(scenario)


def _trace(outcome):
    (tr,) = outcome.traces
    return tr


def _after_convergence(tr, threshold):
    t_conv = tr.t[np.argmax(tr.D <= threshold)]
    return tr.t >= t_conv + SETTLE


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
    with pytest.raises(TypeError, match="kind"):
        joint_torus_curve(joint_curve, "bezier")


def test_scenario_converges_from_the_stretched_out_pose(run, scenario, joint_curve):
    tr = _trace(run)
    m = run.metrics["runs"]["main"]
    # The start is q = 0, the singular stretched-out pose, far from the curve.
    np.testing.assert_array_equal(tr.x[0], np.zeros(6))
    assert tr.D[0] > 2.0
    assert run.passed and m["finished"] and m["finite"]
    for a in (tr.x, tr.D, tr.extras["tool"]):
        assert np.all(np.isfinite(a))
    after = _after_convergence(tr, scenario.convergence.distance)
    assert m["distance_max_after_convergence"] < D_CONVERGED
    assert float(tr.D[after].max()) < D_CONVERGED
    # The tool error the scenario reports is the distance of the FK tool point to the circle.
    arm = SerialArm.kr5()
    T = arm.fkine(tr.x)
    np.testing.assert_array_equal(tr.extras["tool"], T[:, :3, 3])
    jc = joint_curve
    pos_err = circle_position_error(T[:, :3, 3], jc.center, jc.radius, jc.tool_axis)
    assert m["tool_error_max_after_convergence"] == pytest.approx(float(pos_err[after].max()),
                                                                  rel=1e-12)
    assert m["tool_error_max_after_convergence"] < POSITION_TOL
    assert float(tool_axis_error(T[after, :3, 2], jc.tool_axis).max()) < ORIENTATION_TOL
    # The field never increases D for a single integrator in continuous time (Prop. 2); the
    # 10 ms steps may break that only at the level of the hold bias (D_CONVERGED).
    assert np.all(np.diff(tr.D) < D_CONVERGED)
    # Joint continuity: per 10 ms step no joint moves more than q_dot_max dt (1.5 rad/s), so
    # the run never jumps between IK branches or copies of the curve.
    assert np.abs(np.diff(tr.x, axis=0)).max() <= scenario.robot.q_dot_max * 0.01 + 1e-12
    # The tool goes round the circle: the angle about the normal advances by more than a full
    # turn after convergence (one lap of the joint curve is ~7 s).
    u = np.cross([0.0, 0.0, 1.0], jc.tool_axis)
    e = T[after, :3, 3] - jc.center
    angle = np.unwrap(np.arctan2(e[:, 2], e @ u))
    assert abs(angle[-1] - angle[0]) > TWO_PI


def test_scenario_torus_wrap_gives_the_same_run(run, scenario, joint_curve):
    shift = TWO_PI * np.array([1.0, 0.0, 0.0, -1.0, 0.0, 2.0])
    shifted = scenario.model_copy(update={"initial": scenario.initial.model_copy(
        update={"position": shift.tolist()})})
    wrapped, tr = _trace(simulate_scenario(shifted)), _trace(run)
    np.testing.assert_allclose(wrapped.D, tr.D, atol=WRAP_TOL)
    np.testing.assert_allclose(wrapped.x - shift, tr.x, atol=WRAP_TOL)
    np.testing.assert_allclose(wrapped.extras["tool"], tr.extras["tool"], atol=WRAP_TOL)
    # Without the torus the shifted start would be a whole turn away from the curve.
    euclid = Polyline.from_points(joint_curve.q, closed=True)
    assert float(euclid.closest(shift).distance) > TWO_PI


def test_tool_poses_agree_with_roboticstoolbox(run):
    rtb = pytest.importorskip(
        "roboticstoolbox",
        reason="roboticstoolbox-python (extra 'arm') is not installed: pip install 'vfnav[arm]'")
    kr5 = rtb.models.DH.KR5()
    tr = _trace(run)
    axes = SerialArm.kr5().fkine(tr.x)[:, :3, 2]
    for k in np.linspace(0, len(tr.t) - 1, 7).astype(int):
        T = np.asarray(kr5.fkine(tr.x[k]).A)
        np.testing.assert_allclose(T[:3, 3], tr.extras["tool"][k], atol=RTB_TOL)
        np.testing.assert_allclose(T[:3, 2], axes[k], atol=RTB_TOL)
