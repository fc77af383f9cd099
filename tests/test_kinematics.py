"""Tests of vfnav.kinematics: DH arm model, IK, joint-space circle, torus helpers."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from vfnav.kinematics import (
    KR5_CIRCLE_CENTER,
    KR5_CIRCLE_NORMAL,
    KR5_CIRCLE_RADIUS,
    TWO_PI,
    IKStatus,
    SerialArm,
    circle_pose,
    joint_space_circle,
    torus_difference,
    wrap_to_pi,
)
from vfnav.kinematics.circle import DEFAULT_MAX_JOINT_STEP

# Agreement with roboticstoolbox: both evaluate the same product of six DH matrices in float64,
# so they differ only by rounding (~1e-15 here); 1e-10 leaves a wide margin while any wrong DH
# number (given to 1 mm / 1e-3 rad) would show up at the 1e-4 level.
RTB_TOL = 1e-10
# Central differences with step 1e-6 rad: truncation ~ h^2 * |q'''| ~ 1e-12 and rounding
# ~ eps / h ~ 1e-10 for quantities of order 1, so 1e-8 separates "correct" from "wrong column".
FD_STEP = 1e-6
FD_TOL = 1e-8
# Required IK accuracy (the brief's figure); the solver's own tolerance is 1e-10 m.
IK_POSITION_REQUIRED = 1e-9
IK_ORIENTATION_REQUIRED = 1e-9
# Circle checks: the IK tolerance is 1e-10 m / 1e-10 rad, 1e-6 is the brief's bound.
CIRCLE_RADIUS_TOL = 1e-6
CIRCLE_AXIS_TOL = 1e-6
# Exact arithmetic identities (floor/round of the same float64 numbers): a few ulps of 4 pi * 20.
TORUS_TOL = 1e-12


@pytest.fixture(scope="module")
def rtb():
    """roboticstoolbox-python, or a skip with the reason when it is not installed."""
    try:
        import roboticstoolbox
    except ImportError:
        pytest.skip(
            "roboticstoolbox-python is not installed (pip install 'vfnav[arm]'): cannot compare "
            "the numpy DH model against it"
        )
    return roboticstoolbox


@pytest.fixture(scope="module")
def kr5() -> SerialArm:
    return SerialArm.kr5()


def _random_transform(rng: np.random.Generator) -> np.ndarray:
    T = np.eye(4)
    T[:3, :3] = Rotation.random(random_state=int(rng.integers(2**31))).as_matrix()
    T[:3, 3] = rng.normal(0.0, 0.3, 3)
    return T


def _random_arm(rng: np.random.Generator, n: int = 7) -> SerialArm:
    dh = np.column_stack(
        [
            rng.uniform(-0.5, 0.5, n),  # d
            rng.uniform(-0.5, 0.5, n),  # a
            rng.uniform(-np.pi, np.pi, n),  # alpha
            rng.uniform(-np.pi, np.pi, n),  # offset
        ]
    )
    return SerialArm(dh, tool=_random_transform(rng), base=_random_transform(rng))


def _random_q(arm: SerialArm, rng: np.random.Generator, size: int | None = None) -> np.ndarray:
    lo, hi = arm.qlim
    shape = (arm.n_joints,) if size is None else (size, arm.n_joints)
    return rng.uniform(lo, hi, shape)


def _rotation_angle(R: np.ndarray) -> float:
    return float(np.linalg.norm(Rotation.from_matrix(R).as_rotvec()))


# ---------------------------------------------------------------- against roboticstoolbox


def test_kr5_dh_and_limits_match_rtb(rtb, kr5):
    robot = rtb.models.DH.KR5()
    table = np.array([[L.d, L.a, L.alpha, L.offset] for L in robot.links])
    assert np.array_equal(table, kr5.dh)
    assert all(L.isrevolute and not L.mdh and not L.isflip for L in robot.links)
    # qlim: rtb stores the degree values converted with its own deg->rad, same float64 result
    assert np.allclose(robot.qlim, kr5.qlim, rtol=0.0, atol=RTB_TOL)


def test_kr5_fkine_matches_rtb(rtb, kr5):
    robot = rtb.models.DH.KR5()
    rng = np.random.default_rng(0)
    Q = np.vstack([_random_q(kr5, rng, 40), rng.uniform(-TWO_PI, TWO_PI, (10, 6))])
    T = kr5.fkine(Q)
    assert T.shape == (50, 4, 4)
    for q, Tq in zip(Q, T, strict=True):
        assert np.max(np.abs(Tq - robot.fkine(q).A)) < RTB_TOL


def test_kr5_jacobian_matches_rtb(rtb, kr5):
    robot = rtb.models.DH.KR5()
    rng = np.random.default_rng(1)
    Q = np.vstack([_random_q(kr5, rng, 40), rng.uniform(-TWO_PI, TWO_PI, (10, 6))])
    J = kr5.jacobian(Q)
    assert J.shape == (50, 6, 6)
    for q, Jq in zip(Q, J, strict=True):
        assert np.max(np.abs(Jq - robot.jacob0(q))) < RTB_TOL


def test_kr5_with_tool_and_base_matches_rtb(rtb):
    from spatialmath import SE3

    rng = np.random.default_rng(2)
    base, tool = _random_transform(rng), _random_transform(rng)
    robot = rtb.models.DH.KR5()
    robot.base = SE3(base, check=False)
    robot.tool = SE3(tool, check=False)
    arm = SerialArm.kr5(tool=tool, base=base)
    for q in _random_q(arm, rng, 20):
        assert np.max(np.abs(arm.fkine(q) - robot.fkine(q).A)) < RTB_TOL
        assert np.max(np.abs(arm.jacobian(q) - robot.jacob0(q))) < RTB_TOL


# ---------------------------------------------------------------- model on its own


def test_shapes_follow_batching_rule(kr5):
    rng = np.random.default_rng(3)
    Q = _random_q(kr5, rng, 6).reshape(2, 3, 6)
    assert kr5.fkine(Q).shape == (2, 3, 4, 4)
    assert kr5.position(Q).shape == (2, 3, 3)
    assert kr5.jacobian(Q).shape == (2, 3, 6, 6)
    assert kr5.fkine(Q[0, 0]).shape == (4, 4)
    assert kr5.jacobian(Q[0, 0]).shape == (6, 6)
    # batched = one by one, bit for bit (same operations in the same order)
    assert np.array_equal(kr5.fkine(Q)[1, 2], kr5.fkine(Q[1, 2]))
    assert np.array_equal(kr5.position(Q), kr5.fkine(Q)[..., :3, 3])


@pytest.mark.parametrize("which", ["kr5", "random7"])
def test_jacobian_matches_central_differences(kr5, which):
    rng = np.random.default_rng(4)
    arm = kr5 if which == "kr5" else _random_arm(rng)
    for _ in range(10):
        q = rng.uniform(-np.pi, np.pi, arm.n_joints)
        J = arm.jacobian(q)
        E = np.eye(arm.n_joints) * FD_STEP
        Tp, Tm = arm.fkine(q + E), arm.fkine(q - E)  # (n, 4, 4): one perturbed joint per row
        dp = (Tp[:, :3, 3] - Tm[:, :3, 3]).T / (2 * FD_STEP)
        # world angular velocity: log(R(q + h e_i) R(q - h e_i)^T) / (2 h)
        Rrel = Tp[:, :3, :3] @ np.swapaxes(Tm[:, :3, :3], -1, -2)
        dw = Rotation.from_matrix(Rrel).as_rotvec().T / (2 * FD_STEP)
        assert np.max(np.abs(J[:3] - dp)) < FD_TOL
        assert np.max(np.abs(J[3:] - dw)) < FD_TOL


def test_validation_messages(kr5):
    with pytest.raises(ValueError, match=r"Expected `q` to have shape \(\.\.\., 6\), got \(5,\)"):
        kr5.fkine(np.zeros(5))
    with pytest.raises(ValueError, match="Expected `dh`"):
        SerialArm(np.zeros((3, 5)))
    with pytest.raises(ValueError, match="Expected `qlim`"):
        SerialArm(np.zeros((2, 3)), qlim=np.zeros((2, 2)))
    with pytest.raises(ValueError, match="Expected `tool` to be a rigid transform"):
        SerialArm(np.zeros((2, 3)), tool=2.0 * np.eye(4))
    with pytest.raises(ValueError, match="Expected `orientation`"):
        kr5.ik(np.eye(4), np.zeros(6), orientation="xyz")


# ---------------------------------------------------------------- inverse kinematics


def test_ik_random_reachable_targets_from_nearby_seeds(kr5):
    rng = np.random.default_rng(5)
    for _ in range(50):
        q_true = _random_q(kr5, rng)
        T = kr5.fkine(q_true)
        q0 = q_true + rng.normal(0.0, 0.3, 6)
        res = kr5.ik(T, q0)
        q, ok, err = res  # unpacks like a tuple
        assert ok and res.status is IKStatus.CONVERGED
        T_got = kr5.fkine(q)  # independent check of the reported errors
        assert np.linalg.norm(T_got[:3, 3] - T[:3, 3]) < IK_POSITION_REQUIRED
        assert _rotation_angle(T_got[:3, :3].T @ T[:3, :3]) < IK_ORIENTATION_REQUIRED
        assert bool(kr5.within_limits(q))
        assert err == pytest.approx(np.hypot(res.position_error, res.orientation_error))


def test_ik_random_targets_from_far_seed_with_restarts(kr5):
    rng = np.random.default_rng(6)
    for i in range(20):
        T = kr5.fkine(_random_q(kr5, rng))
        res = kr5.ik(T, np.zeros(6), restarts=30, rng=i)
        assert res.success
        assert np.linalg.norm(kr5.position(res.q) - T[:3, 3]) < IK_POSITION_REQUIRED


def test_ik_axis_only(kr5):
    rng = np.random.default_rng(7)
    for _ in range(20):
        q_true = _random_q(kr5, rng)
        T = kr5.fkine(q_true)
        T_rolled = T.copy()  # any roll about the tool z axis is an equally good target
        T_rolled[:3, :3] = T[:3, :3] @ Rotation.from_euler("z", 1.0).as_matrix()
        res = kr5.ik(T_rolled, q_true + rng.normal(0.0, 0.2, 6), orientation="axis")
        assert res.success
        Tg = kr5.fkine(res.q)
        assert np.linalg.norm(Tg[:3, 3] - T[:3, 3]) < IK_POSITION_REQUIRED
        assert np.arccos(np.clip(Tg[:3, 2] @ T[:3, 2], -1, 1)) < 1e-6  # arccos: ~sqrt(eps)


def test_ik_unreachable_target_fails(kr5):
    T = np.eye(4)
    T[:3, 3] = [3.0, 0.0, 0.4]  # 3 m away: the KR5 reaches about 1.4 m
    res = kr5.ik(T, np.zeros(6))
    assert not res.success
    assert res.status in (IKStatus.STALLED, IKStatus.MAX_ITERATIONS)
    assert res.position_error > 1.0  # the best it can do is stretch out towards it


def test_ik_shifts_into_limits_or_reports_them():
    rng = np.random.default_rng(8)
    arm = SerialArm.kr5()
    q_true = _random_q(arm, rng)
    q_true[0] = 2.0
    T = arm.fkine(q_true)
    seed = q_true.copy()
    seed[0] += TWO_PI  # same pose, outside joint 1's +-155 degrees
    res = arm.ik(T, seed)
    assert res.success and res.q[0] == pytest.approx(2.0, abs=1e-9)  # shifted by -2 pi
    raw = arm.ik(T, seed, respect_limits=False)
    assert raw.success and raw.q[0] == pytest.approx(2.0 + TWO_PI, abs=1e-9)
    # limits of +-0.1 rad admit no 2 pi shift of this solution (joint 1 at 2 rad)
    tight = SerialArm(arm.dh, qlim=np.array([[-0.1] * 6, [0.1] * 6]))
    res_tight = tight.ik(T, q_true)
    assert not res_tight.success and res_tight.status is IKStatus.JOINT_LIMITS


# ---------------------------------------------------------------- joint-space circle


def _check_circle_samples(arm: SerialArm, curve) -> None:
    c, r, n = curve.center, curve.radius, curve.tool_axis
    T = arm.fkine(curve.q)
    d = T[:, :3, 3] - c
    assert np.max(np.abs(d @ n)) < CIRCLE_RADIUS_TOL  # in the plane
    assert np.max(np.abs(np.linalg.norm(d, axis=1) - r)) < CIRCLE_RADIUS_TOL  # on the circle
    cos_axis = np.clip(T[:, :3, 2] @ n, -1.0, 1.0)
    # angle from the cross product: accurate near 0, where arccos is not
    axis_angle = np.arctan2(np.linalg.norm(np.cross(T[:, :3, 2], n), axis=1), cos_axis)
    assert np.max(axis_angle) < CIRCLE_AXIS_TOL
    assert np.allclose(curve.tool_positions, T[:, :3, 3], rtol=0.0, atol=1e-12)  # same FK
    steps = np.abs(np.diff(curve.q, axis=0))
    assert np.max(steps) < DEFAULT_MAX_JOINT_STEP
    assert np.max(steps) <= curve.max_joint_step
    assert np.max(steps) < np.pi  # unwrapped


def test_joint_space_circle_default_kr5(kr5):
    curve = joint_space_circle(kr5)
    assert curve.q.shape == (360, 6) and curve.tool_positions.shape == (360, 3)
    assert np.allclose(curve.center, KR5_CIRCLE_CENTER)
    assert curve.radius == KR5_CIRCLE_RADIUS
    assert np.allclose(curve.tool_axis, KR5_CIRCLE_NORMAL)
    assert np.array_equal(curve.periods, np.full(6, TWO_PI))
    _check_circle_samples(kr5, curve)
    # with the full pose fixed the curve closes after one lap, no joint winding round
    assert curve.closed and np.array_equal(curve.winding, np.zeros(6, dtype=int))
    assert curve.within_limits and bool(np.all(kr5.within_limits(curve.q)))
    # the closing step from the last sample back to the first is as small as the others
    close_step = np.max(np.abs(torus_difference(curve.q[0], curve.q[-1])))
    assert close_step < DEFAULT_MAX_JOINT_STEP
    # samples follow the target poses in order (tool position at s)
    expected = circle_pose(curve.center, curve.radius, curve.tool_axis, curve.s)[:, :3, 3]
    assert np.max(np.abs(curve.tool_positions - expected)) < CIRCLE_RADIUS_TOL


def test_joint_space_circle_two_laps_repeats_the_joint_curve(kr5):
    one = joint_space_circle(kr5, n_samples=120)
    two = joint_space_circle(kr5, n_samples=240, laps=2)
    assert two.closed and two.laps == 2
    _check_circle_samples(kr5, two)
    # second lap retraces the first (same IK branch): agreement to a few IK tolerances
    assert np.max(np.abs(two.q[120:] - two.q[:120])) < 1e-8
    assert np.max(np.abs(two.q[:120:2] - one.q[::2])) < 1e-8


@pytest.mark.parametrize("laps", [1, 2])
def test_rolling_tool_makes_the_joint_curve_wind(kr5, laps):
    curve = joint_space_circle(kr5, n_samples=180 * laps, laps=laps, roll_turns=1)
    _check_circle_samples(kr5, curve)
    # the tool x axis turns with the roll s / laps about the normal: cos(roll) e_z +
    # sin(roll) (n x e_z), written out here, against the arm's own forward kinematics
    roll = curve.s / laps
    n, ez = curve.tool_axis, np.array([0.0, 0.0, 1.0])
    x_axis = np.cos(roll)[:, None] * ez + np.sin(roll)[:, None] * np.cross(n, ez)
    assert np.max(np.abs(kr5.fkine(curve.q)[:, :3, 0] - x_axis)) < CIRCLE_AXIS_TOL
    # closed on the torus only: joint 6 (about the tool axis) turns once round per lap
    assert curve.closed and curve.roll_turns == 1
    assert np.array_equal(np.abs(curve.winding), [0, 0, 0, 0, 0, 1])
    if laps == 2:   # the 2:1 case: the second circle is the first with joint 6 half a turn on
        half = len(curve.q) // 2
        d = curve.q[half:] - curve.q[:half]
        assert np.max(np.abs(d[:, :5])) < 1e-8           # a few IK tolerances
        assert np.max(np.abs(np.abs(d[:, 5]) - np.pi)) < 1e-8


def test_rolling_tool_needs_a_roll(kr5):
    with pytest.raises(ValueError, match="Expected `roll`"):
        joint_space_circle(kr5, roll=None, roll_turns=1)
    with pytest.raises(ValueError, match="Expected `roll_turns`"):
        joint_space_circle(kr5, roll_turns=0.5)


def test_joint_space_circle_axis_only_and_other_circle(kr5):
    curve = joint_space_circle(
        kr5,
        center=(0.0, 0.55, 0.6),
        radius=0.1,
        normal=(0.0, 2.0, 0.0),
        roll=None,
        n_samples=180,
    )
    _check_circle_samples(kr5, curve)
    assert curve.roll is None and curve.closed


def test_joint_space_circle_errors(kr5):
    with pytest.raises(ValueError, match="IK failure at sample 0"):
        joint_space_circle(kr5, center=(3.0, 0.0, 0.5), q_seed=np.zeros(6))
    with pytest.raises(ValueError, match="Expected `normal` to be horizontal"):
        joint_space_circle(kr5, normal=(1.0, 0.0, 0.1))
    with pytest.raises(ValueError, match="jump of"):
        joint_space_circle(kr5, n_samples=20, max_joint_step=1e-3)
    with pytest.raises(ValueError, match="Expected `laps`"):
        joint_space_circle(kr5, laps=0)


# ---------------------------------------------------------------- torus helpers


def test_torus_difference_against_brute_force():
    rng = np.random.default_rng(9)
    periods = np.array([TWO_PI, 2 * TWO_PI, 1.5])
    a = rng.uniform(-40.0, 40.0, (2000, 3))
    b = rng.uniform(-40.0, 40.0, (2000, 3))
    got = torus_difference(a, b, periods)
    ks = np.arange(-60, 61)  # |a - b| < 80 < 60 * 1.5: enough replicas for every period
    cand = (a - b)[..., None] - ks * periods[:, None]  # (2000, 3, 121): every replica's offset
    best = np.take_along_axis(cand, np.argmin(np.abs(cand), axis=-1)[..., None], -1)[..., 0]
    assert np.max(np.abs(got - best)) < TORUS_TOL
    assert np.all(got >= -periods / 2) and np.all(got < periods / 2)
    # broadcasting and the scalar default period
    assert torus_difference(a[:5], b[0]).shape == (5, 3)
    assert np.allclose(torus_difference(3 * np.pi / 2, 0.0), -np.pi / 2, atol=TORUS_TOL)


def test_wrap_to_pi():
    rng = np.random.default_rng(10)
    q = rng.uniform(-50.0, 50.0, (100, 6))
    w = wrap_to_pi(q)
    assert np.all(w >= -np.pi) and np.all(w < np.pi)
    k = (q - w) / TWO_PI
    assert np.max(np.abs(k - np.rint(k))) < TORUS_TOL  # differs by whole turns
    assert np.allclose(w, torus_difference(q, 0.0), atol=TORUS_TOL)
    with pytest.raises(ValueError, match="Expected `periods` to be > 0"):
        torus_difference(q, q, np.zeros(6))
