"""Tests of vfnav.rotations; oracles: scipy.spatial.transform.Rotation and algebraic identities."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.linalg import polar
from scipy.spatial.transform import Rotation

from vfnav import rotations as rot

# Every function here is a few dozen flops on O(1) numbers: results are exact to a few ulps.
# This absolute tolerance leaves two orders of magnitude above double rounding (~2e-16).
ROUNDING = 1e-13


def _random_rotvecs(rng: np.random.Generator, n: int) -> np.ndarray:
    axis = rng.normal(size=(n, 3))
    axis /= np.linalg.norm(axis, axis=-1, keepdims=True)
    return axis * rng.uniform(0.0, np.pi, size=(n, 1))


def test_hat_is_the_cross_product_and_vee_inverts_it():
    rng = np.random.default_rng(0)
    w, v = rng.normal(size=(2, 50, 3))
    W = rot.hat(w)
    assert W.shape == (50, 3, 3)
    np.testing.assert_allclose(W @ v[..., None], np.cross(w, v)[..., None], atol=ROUNDING)
    np.testing.assert_array_equal(W, -np.swapaxes(W, -1, -2))  # exactly skew-symmetric
    np.testing.assert_array_equal(rot.vee(W), w)  # vee(hat(w)) copies the entries back
    assert rot.hat([1.0, 2.0, 3.0]).shape == (3, 3)
    # vee takes the skew part of any matrix
    M = rng.normal(size=(3, 3))
    np.testing.assert_allclose(rot.hat(rot.vee(M)), 0.5 * (M - M.T), atol=ROUNDING)


def test_exp_matches_scipy_for_random_rotation_vectors():
    rng = np.random.default_rng(1)
    w = rng.normal(size=(200, 3)) * 2.0  # includes angles above pi
    np.testing.assert_allclose(rot.exp_so3(w), Rotation.from_rotvec(w).as_matrix(), atol=ROUNDING)


@pytest.mark.parametrize(
    "angle",
    [
        0.0,
        1e-14,
        1e-9,
        1e-4,
        1e-3 * (1 - 1e-9),  # both sides of the compiled log map's series switch
        1e-3 * (1 + 1e-9),
        0.5,
        np.pi / 2 - 1e-9,  # both sides of the branch switch of log_so3 (cos = 0)
        np.pi / 2 + 1e-9,
        2.0,
        3.0,
        np.pi - 1e-3,
        np.pi - 1e-6,
        np.pi - 1e-7,
        np.pi - 1e-9,
        np.pi - 1e-12,
    ],
)
def test_log_inverts_exp_near_zero_and_near_pi(angle):
    rng = np.random.default_rng(2)
    axis = rng.normal(size=(64, 3))
    axis /= np.linalg.norm(axis, axis=-1, keepdims=True)
    w = angle * axis
    w_back = rot.log_so3(rot.exp_so3(w))
    # log is well conditioned at every angle below pi when the symmetric part gives the axis
    # near pi; the result is exact to rounding (tolerance: see ROUNDING).
    np.testing.assert_allclose(w_back, w, atol=ROUNDING)
    ax, ang = rot.axis_angle(rot.exp_so3(w))
    np.testing.assert_allclose(ang, angle, atol=ROUNDING)
    if angle > 0:
        # the entries of R fix the axis of a rotation by `angle` only to rounding / angle
        np.testing.assert_allclose(ax, axis, atol=ROUNDING / angle + ROUNDING)


def test_log_at_exactly_pi_returns_one_of_the_two_vectors():
    rng = np.random.default_rng(3)
    axis = rng.normal(size=(32, 3))
    axis /= np.linalg.norm(axis, axis=-1, keepdims=True)
    R = Rotation.from_rotvec(np.pi * axis).as_matrix()
    w = rot.log_so3(R)
    err = np.minimum(
        np.linalg.norm(w - np.pi * axis, axis=-1), np.linalg.norm(w + np.pi * axis, axis=-1)
    )
    # the rotation matrix of scipy carries its own rounding; the axis is recovered to it
    assert np.all(err < 1e-12)
    np.testing.assert_allclose(rot.exp_so3(w), R, atol=ROUNDING)


def test_log_matches_scipy_and_identity_has_angle_zero():
    rng = np.random.default_rng(4)
    w = _random_rotvecs(rng, 100)
    R = Rotation.from_rotvec(w).as_matrix()
    np.testing.assert_allclose(rot.log_so3(R), Rotation.from_matrix(R).as_rotvec(), atol=1e-12)
    ax, ang = rot.axis_angle(np.eye(3))
    assert ang == 0.0
    np.testing.assert_array_equal(ax, [0.0, 0.0, 1.0])  # documented convention for the identity


def test_axis_angle_is_consistent_with_the_skew_part():
    # (4.18) uses sin(beta) n: it equals vee(R) for every R, including beta near 0 and pi.
    rng = np.random.default_rng(5)
    R = Rotation.from_rotvec(_random_rotvecs(rng, 100)).as_matrix()
    n, beta = rot.axis_angle(R)
    np.testing.assert_allclose(np.linalg.norm(n, axis=-1), 1.0, atol=ROUNDING)
    np.testing.assert_allclose(np.sin(beta)[:, None] * n, rot.vee(R), atol=ROUNDING)


def test_orthonormalize_is_the_polar_factor():
    rng = np.random.default_rng(6)
    R = Rotation.from_rotvec(_random_rotvecs(rng, 20)).as_matrix()
    noisy = R + 1e-3 * rng.normal(size=R.shape)
    Q = rot.orthonormalize(noisy)
    np.testing.assert_allclose(Q @ np.swapaxes(Q, -1, -2), np.broadcast_to(np.eye(3), Q.shape),
                               atol=ROUNDING)
    np.testing.assert_allclose(np.linalg.det(Q), 1.0, atol=ROUNDING)
    for Qi, Mi in zip(Q, noisy, strict=True):
        np.testing.assert_allclose(Qi, polar(Mi)[0], atol=1e-12)  # scipy's polar decomposition


def test_quaternions_are_scalar_last_like_scipy():
    a = 0.7
    q = [np.sin(a / 2), 0.0, 0.0, np.cos(a / 2)]  # [x, y, z, w]: rotation about x by a
    np.testing.assert_allclose(rot.from_quat(q), rot.rotx(a), atol=ROUNDING)

    rng = np.random.default_rng(7)
    qs = rng.normal(size=(100, 4))  # unnormalized on purpose: from_quat normalizes
    R = rot.from_quat(qs)
    np.testing.assert_allclose(R, Rotation.from_quat(qs).as_matrix(), atol=ROUNDING)
    q_back = rot.as_quat(R)
    assert np.all(q_back[:, 3] >= 0.0)
    q_ref = Rotation.from_matrix(R).as_quat()
    # q and -q are the same rotation: compare up to sign
    sign = np.sign(np.sum(q_back * q_ref, axis=-1, keepdims=True))
    np.testing.assert_allclose(q_back, sign * q_ref, atol=ROUNDING)
    np.testing.assert_allclose(rot.from_quat(q_back), R, atol=ROUNDING)


def test_as_quat_near_pi_rotations():
    # w ~ 0 there: Shepperd's method pivots on the largest of x, y, z.
    rng = np.random.default_rng(8)
    axis = rng.normal(size=(50, 3))
    axis /= np.linalg.norm(axis, axis=-1, keepdims=True)
    R = rot.exp_so3((np.pi - 1e-9) * axis)
    np.testing.assert_allclose(rot.from_quat(rot.as_quat(R)), R, atol=ROUNDING)


def test_roll_pitch_yaw_matches_scipy_zyx():
    rng = np.random.default_rng(9)
    R = Rotation.random(100, random_state=rng).as_matrix()
    rpy = rot.as_roll_pitch_yaw(R)
    np.testing.assert_allclose(rpy[:, ::-1], Rotation.from_matrix(R).as_euler("ZYX"), atol=1e-12)
    np.testing.assert_allclose(rot.from_roll_pitch_yaw(rpy), R, atol=ROUNDING)
    # gimbal lock: roll set to 0, the rotation about z goes to yaw
    R_lock = rot.roty(np.pi / 2) @ rot.rotx(0.3)
    rpy_lock = rot.as_roll_pitch_yaw(R_lock)
    assert rpy_lock[0] == 0.0
    np.testing.assert_allclose(rot.from_roll_pitch_yaw(rpy_lock), R_lock, atol=ROUNDING)


def test_elementary_rotations_match_scipy():
    angles = np.linspace(-4.0, 4.0, 9)
    for f, ax in ((rot.rotx, "x"), (rot.roty, "y"), (rot.rotz, "z")):
        np.testing.assert_allclose(
            f(angles), Rotation.from_euler(ax, angles[:, None]).as_matrix(), atol=ROUNDING
        )
    assert rot.rotz(0.1).shape == (3, 3)


@pytest.mark.parametrize(
    ("call", "name"),
    [
        (lambda: rot.hat([1.0, 2.0]), "w"),
        (lambda: rot.exp_so3([np.nan, 0.0, 0.0]), "w"),
        (lambda: rot.log_so3(np.eye(2)), "R"),
        (lambda: rot.vee(np.ones(3)), "W"),
        (lambda: rot.from_quat([0.0, 0.0, 0.0, 0.0]), "q"),
        (lambda: rot.from_quat([0.0, 0.0, 1.0]), "q"),
        (lambda: rot.rotz("a"), "angle"),
    ],
)
def test_bad_input_names_the_argument(call, name):
    with pytest.raises(ValueError, match=f"`{name}`"):
        call()
