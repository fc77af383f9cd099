"""Rotations in 3D: skew matrices, exp and log of SO(3), quaternions, Euler angles.

Pure functions on arrays that broadcast over leading axes: a rotation vector is ``(..., 3)``,
a rotation matrix ``(..., 3, 3)``, a quaternion ``(..., 4)``. Conventions (docs/conventions.md):
rotation matrices map body vectors to the world (``v_world = R @ v_body``), quaternions are
scalar-last ``[x, y, z, w]`` like scipy's, angles are in radians.

The quadcopter controller of Rezende (2022), Chapter 4, needs the axis-angle map (4.16) of the
error matrix ``R_e`` for angles ``beta`` near 0 and near pi: :func:`log_so3` is accurate to
rounding in both regions (the symmetric part of ``R`` gives the axis near pi, where the
skew part vanishes).

The public functions validate their inputs; the private ``_``-prefixed kernels trust them and
are the ones the simulator calls in its inner loop.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from vfnav._validation import as_finite_array, as_points, expected

__all__ = [
    "hat",
    "vee",
    "exp_so3",
    "log_so3",
    "axis_angle",
    "orthonormalize",
    "from_quat",
    "as_quat",
    "as_roll_pitch_yaw",
    "from_roll_pitch_yaw",
    "rotx",
    "roty",
    "rotz",
]

#: Below this angle (rad) the Rodrigues coefficients use their Taylor series; the series up to
#: theta**4 has a relative error below theta**6 / 5040 ~ 2e-22 there, far below rounding.
SMALL_ANGLE = 1e-3

#: Cosine of the angle above which :func:`log_so3` takes the axis from the symmetric part of R
#: (cos(theta) < 0, i.e. theta > pi/2), where sin(theta) is no longer a reliable divisor.
_LOG_SWITCH_COS = 0.0

#: Below this |cos(pitch)| (at pitch ~ +-pi/2), roll and yaw are not separable from rounded
#: entries of R: :func:`as_roll_pitch_yaw` then sets roll = 0.
GIMBAL_LOCK_COS = 1e-12

_E_Z = np.array([0.0, 0.0, 1.0])
_I3 = np.eye(3)
_I3_1p5 = 1.5 * np.eye(3)


# ---------------------------------------------------------------------------------------------
# validation helpers
# ---------------------------------------------------------------------------------------------


def _as_matrices(R: Any, name: str = "R") -> np.ndarray:
    """Check an array of 3x3 matrices, shape ``(..., 3, 3)``."""
    a = as_finite_array(R, name)
    if a.ndim < 2 or a.shape[-2:] != (3, 3):
        raise expected(name, "have shape (..., 3, 3)", a.shape)
    return a


# ---------------------------------------------------------------------------------------------
# kernels (no checks)
# ---------------------------------------------------------------------------------------------


def _hat(w: np.ndarray) -> np.ndarray:
    K = np.zeros(w.shape[:-1] + (3, 3))
    x, y, z = w[..., 0], w[..., 1], w[..., 2]
    K[..., 0, 1], K[..., 0, 2] = -z, y
    K[..., 1, 0], K[..., 1, 2] = z, -x
    K[..., 2, 0], K[..., 2, 1] = -y, x
    return K


def _vee(W: np.ndarray) -> np.ndarray:
    # skew part of W, so that vee(hat(w)) == w and vee(W) is defined for any square W
    return 0.5 * np.stack(
        [W[..., 2, 1] - W[..., 1, 2], W[..., 0, 2] - W[..., 2, 0], W[..., 1, 0] - W[..., 0, 1]],
        axis=-1,
    )


def _rodrigues_coefficients(theta2: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """A = sin(t)/t and B = (1 - cos(t))/t**2 for t = sqrt(theta2), stable at t -> 0."""
    if theta2.ndim == 0:  # one rotation (the simulator's inner loop): same formulas, scalar math
        t2 = float(theta2)
        t = math.sqrt(t2)
        if t < SMALL_ANGLE:
            return (
                np.float64(1.0 - t2 / 6.0 + t2 * t2 / 120.0),
                np.float64(0.5 - t2 / 24.0 + t2 * t2 / 720.0),
            )
        half = math.sin(0.5 * t) / t
        return np.float64(math.sin(t) / t), np.float64(2.0 * half * half)
    theta = np.sqrt(theta2)
    small = theta < SMALL_ANGLE
    safe = np.where(small, 1.0, theta)
    A = np.where(small, 1.0 - theta2 / 6.0 + theta2 * theta2 / 120.0, np.sin(safe) / safe)
    half = np.sin(0.5 * safe) / safe  # (1 - cos t)/t^2 = 2 sin^2(t/2)/t^2, no cancellation
    B = np.where(small, 0.5 - theta2 / 24.0 + theta2 * theta2 / 720.0, 2.0 * half * half)
    return A, B


def _exp_so3(w: np.ndarray) -> np.ndarray:
    K = _hat(w)
    A, B = _rodrigues_coefficients(np.sum(w * w, axis=-1))
    return _I3 + A[..., None, None] * K + B[..., None, None] * (K @ K)


def _log_so3(R: np.ndarray) -> np.ndarray:
    a = 2.0 * _vee(R)  # = 2 sin(theta) n
    s = 0.5 * np.linalg.norm(a, axis=-1)  # sin(theta) >= 0
    c = np.clip(0.5 * (np.trace(R, axis1=-2, axis2=-1) - 1.0), -1.0, 1.0)
    theta = np.arctan2(s, c)

    # Branch 1 (theta <= pi/2): w = theta / sin(theta) * (a / 2), theta/sin -> 1 + theta^2/6.
    small = theta < SMALL_ANGLE
    safe_s = np.where(small, 1.0, s)
    factor = np.where(small, 1.0 + theta * theta / 6.0, theta / safe_s)
    w_skew = 0.5 * factor[..., None] * a

    # Branch 2 (theta > pi/2): (R + R^T)/2 - cos(theta) I = (1 - cos(theta)) n n^T.
    Bm = 0.5 * (R + np.swapaxes(R, -1, -2)) - c[..., None, None] * np.eye(3)
    diag = np.diagonal(Bm, axis1=-2, axis2=-1)
    i = np.argmax(diag, axis=-1)
    col = np.take_along_axis(Bm, i[..., None, None], axis=-1)[..., 0]  # column i of Bm
    norm = np.linalg.norm(col, axis=-1, keepdims=True)
    n = col / np.where(norm == 0.0, 1.0, norm)  # zero only at theta = 0, where branch 1 is used
    sign = np.where(np.sum(n * a, axis=-1) < 0.0, -1.0, 1.0)
    w_sym = (sign * theta)[..., None] * n

    return np.where((c < _LOG_SWITCH_COS)[..., None], w_sym, w_skew)


def _orthonormalize_newton(R: np.ndarray) -> np.ndarray:
    """One Newton step towards the polar factor: cheap, for matrices already near SO(3)."""
    return R @ (_I3_1p5 - 0.5 * (np.swapaxes(R, -1, -2) @ R))


def _rot_axis(angle: np.ndarray, axis: int) -> np.ndarray:
    c, s = np.cos(angle), np.sin(angle)
    o, one = np.zeros_like(c), np.ones_like(c)
    if axis == 0:
        rows = [[one, o, o], [o, c, -s], [o, s, c]]
    elif axis == 1:
        rows = [[c, o, s], [o, one, o], [-s, o, c]]
    else:
        rows = [[c, -s, o], [s, c, o], [o, o, one]]
    return np.stack([np.stack(r, axis=-1) for r in rows], axis=-2)


# ---------------------------------------------------------------------------------------------
# public API
# ---------------------------------------------------------------------------------------------


def hat(w: Any) -> np.ndarray:
    """Skew-symmetric matrix of a vector, ``hat(w) @ v == cross(w, v)`` (the thesis' ``S(w)``).

    Parameters
    ----------
    w : array_like, shape (..., 3)
        Vectors, e.g. body rates in rad/s.

    Returns
    -------
    numpy.ndarray, shape (..., 3, 3)
        ``[[0, -w_z, w_y], [w_z, 0, -w_x], [-w_y, w_x, 0]]``.
    """
    return _hat(as_points(w, 3, "w"))


def vee(W: Any) -> np.ndarray:
    """Inverse of :func:`hat`: the vector of the skew-symmetric part of ``W``.

    Parameters
    ----------
    W : array_like, shape (..., 3, 3)
        Matrices; only their skew part ``(W - W^T) / 2`` is used.

    Returns
    -------
    numpy.ndarray, shape (..., 3)
        ``w`` with ``hat(w) == (W - W^T) / 2``.
    """
    return _vee(_as_matrices(W, "W"))


def exp_so3(w: Any) -> np.ndarray:
    """Rotation matrix of a rotation vector (Rodrigues' formula), ``expm(hat(w))``.

    Parameters
    ----------
    w : array_like, shape (..., 3)
        Rotation vectors ``angle * axis``, rad. Any norm is accepted.

    Returns
    -------
    numpy.ndarray, shape (..., 3, 3)
        ``I + sin(t)/t hat(w) + (1 - cos(t))/t^2 hat(w)^2`` with ``t = |w|``, evaluated with
        Taylor series below :data:`SMALL_ANGLE` so that it is accurate to rounding at ``t -> 0``.
    """
    return _exp_so3(as_points(w, 3, "w"))


def log_so3(R: Any) -> np.ndarray:
    """Rotation vector of a rotation matrix, the inverse of :func:`exp_so3` on angles in [0, pi].

    Accurate to rounding for every angle: near 0 through a Taylor series of ``theta/sin(theta)``,
    near pi from the symmetric part of ``R`` (the skew part vanishes there). At exactly pi both
    ``w`` and ``-w`` are valid answers; one of them is returned.

    Parameters
    ----------
    R : array_like, shape (..., 3, 3)
        Rotation matrices (orthonormal, det +1; not checked).

    Returns
    -------
    numpy.ndarray, shape (..., 3)
        Rotation vectors ``theta * n`` with ``theta`` in [0, pi], rad.
    """
    return _log_so3(_as_matrices(R))


def axis_angle(R: Any) -> tuple[np.ndarray, np.ndarray]:
    """Axis and angle of a rotation matrix, the map ``R -> (n, beta)`` of (4.16).

    Parameters
    ----------
    R : array_like, shape (..., 3, 3)
        Rotation matrices (orthonormal, det +1; not checked).

    Returns
    -------
    axis : numpy.ndarray, shape (..., 3)
        Unit rotation axis. The axis of the identity is undefined; ``[0, 0, 1]`` is returned
        there (the quadcopter law (4.18) multiplies it by ``sin(beta) = 0``).
    angle : numpy.ndarray, shape (...)
        Rotation angle ``beta`` in [0, pi], rad.
    """
    w = _log_so3(_as_matrices(R))
    angle = np.linalg.norm(w, axis=-1)
    zero = angle == 0.0
    axis = np.where(zero[..., None], _E_Z, w / np.where(zero, 1.0, angle)[..., None])
    return axis, angle


def orthonormalize(R: Any) -> np.ndarray:
    """Nearest rotation matrix in the Frobenius norm (the polar factor, through an SVD).

    Parameters
    ----------
    R : array_like, shape (..., 3, 3)
        Matrices close to rotations, e.g. after accumulated rounding.

    Returns
    -------
    numpy.ndarray, shape (..., 3, 3)
        ``U diag(1, 1, det(U V^T)) V^T`` from ``R = U S V^T``: orthonormal with det +1.
    """
    a = _as_matrices(R)
    U, _, Vt = np.linalg.svd(a)
    d = np.sign(np.linalg.det(U @ Vt))
    d = np.where(d == 0.0, 1.0, d)
    U = U * np.stack([np.ones_like(d), np.ones_like(d), d], axis=-1)[..., None, :]
    return U @ Vt


def from_quat(q: Any) -> np.ndarray:
    """Rotation matrix of a scalar-last quaternion ``[x, y, z, w]`` (scipy's order).

    Parameters
    ----------
    q : array_like, shape (..., 4)
        Quaternions ``[x, y, z, w]``; they are normalized first, so any non-zero norm works.

    Returns
    -------
    numpy.ndarray, shape (..., 3, 3)
        Rotation matrices, body to world.
    """
    a = as_points(q, 4, "q")
    norm = np.linalg.norm(a, axis=-1)
    if np.any(norm == 0.0):
        raise expected("q", "have non-zero norm", "a zero quaternion")
    a = a / norm[..., None]
    x, y, z, w = a[..., 0], a[..., 1], a[..., 2], a[..., 3]
    rows = [
        [1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
        [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
        [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)],
    ]
    return np.stack([np.stack(r, axis=-1) for r in rows], axis=-2)


def as_quat(R: Any) -> np.ndarray:
    """Scalar-last unit quaternion ``[x, y, z, w]`` of a rotation matrix, with ``w >= 0``.

    Parameters
    ----------
    R : array_like, shape (..., 3, 3)
        Rotation matrices (orthonormal, det +1; not checked).

    Returns
    -------
    numpy.ndarray, shape (..., 4)
        Unit quaternions, sign chosen so that ``w >= 0`` (``q`` and ``-q`` are the same rotation).
        Computed with Shepperd's method (the largest of ``w, x, y, z`` first), stable everywhere.
    """
    a = _as_matrices(R)
    r00, r01, r02 = a[..., 0, 0], a[..., 0, 1], a[..., 0, 2]
    r10, r11, r12 = a[..., 1, 0], a[..., 1, 1], a[..., 1, 2]
    r20, r21, r22 = a[..., 2, 0], a[..., 2, 1], a[..., 2, 2]
    tr = r00 + r11 + r22
    # candidates proportional to [x, y, z, w], each well conditioned when its pivot is largest
    cands = np.stack(
        [
            np.stack([1 + 2 * r00 - tr, r10 + r01, r20 + r02, r21 - r12], -1),
            np.stack([r10 + r01, 1 + 2 * r11 - tr, r21 + r12, r02 - r20], -1),
            np.stack([r20 + r02, r21 + r12, 1 + 2 * r22 - tr, r10 - r01], -1),
            np.stack([r21 - r12, r02 - r20, r10 - r01, 1 + tr], -1),
        ],
        axis=-2,
    )
    choice = np.argmax(np.stack([r00, r11, r22, tr], -1), axis=-1)
    q = np.take_along_axis(cands, choice[..., None, None], axis=-2)[..., 0, :]
    q = q / np.linalg.norm(q, axis=-1, keepdims=True)
    return np.where(q[..., 3:4] < 0.0, -q, q)


def as_roll_pitch_yaw(R: Any) -> np.ndarray:
    """Roll, pitch and yaw (intrinsic ZYX Euler angles) of a rotation matrix, for plots.

    ``R = rotz(yaw) @ roty(pitch) @ rotx(roll)``; scipy's ``as_euler("ZYX")`` gives the same
    angles in the order ``[yaw, pitch, roll]``.

    Parameters
    ----------
    R : array_like, shape (..., 3, 3)
        Rotation matrices (orthonormal, det +1; not checked).

    Returns
    -------
    numpy.ndarray, shape (..., 3)
        ``[roll, pitch, yaw]`` in rad; roll and yaw in (-pi, pi], pitch in [-pi/2, pi/2]. At the
        gimbal lock (pitch = +-pi/2) roll is set to 0 and yaw carries the whole rotation about z.
    """
    a = _as_matrices(R)
    pitch = np.arctan2(-a[..., 2, 0], np.hypot(a[..., 0, 0], a[..., 1, 0]))
    lock = np.hypot(a[..., 2, 1], a[..., 2, 2]) < GIMBAL_LOCK_COS
    roll = np.where(lock, 0.0, np.arctan2(a[..., 2, 1], a[..., 2, 2]))
    yaw = np.where(
        lock,
        np.arctan2(-a[..., 0, 1], a[..., 1, 1]),
        np.arctan2(a[..., 1, 0], a[..., 0, 0]),
    )
    return np.stack([roll, pitch, yaw], axis=-1)


def from_roll_pitch_yaw(rpy: Any) -> np.ndarray:
    """Rotation ``rotz(yaw) @ roty(pitch) @ rotx(roll)``, the inverse of :func:`as_roll_pitch_yaw`.

    Parameters
    ----------
    rpy : array_like, shape (..., 3)
        ``[roll, pitch, yaw]``, rad.

    Returns
    -------
    numpy.ndarray, shape (..., 3, 3)
        Rotation matrices, body to world.
    """
    a = as_points(rpy, 3, "rpy")
    return _rot_axis(a[..., 2], 2) @ _rot_axis(a[..., 1], 1) @ _rot_axis(a[..., 0], 0)


def rotx(angle: Any) -> np.ndarray:
    """Rotation about the x axis.

    Parameters
    ----------
    angle : array_like, shape (...)
        Angles, rad.

    Returns
    -------
    numpy.ndarray, shape (..., 3, 3)
        ``[[1, 0, 0], [0, c, -s], [0, s, c]]``.
    """
    return _rot_axis(as_finite_array(angle, "angle"), 0)


def roty(angle: Any) -> np.ndarray:
    """Rotation about the y axis.

    Parameters
    ----------
    angle : array_like, shape (...)
        Angles, rad.

    Returns
    -------
    numpy.ndarray, shape (..., 3, 3)
        ``[[c, 0, s], [0, 1, 0], [-s, 0, c]]``.
    """
    return _rot_axis(as_finite_array(angle, "angle"), 1)


def rotz(angle: Any) -> np.ndarray:
    """Rotation about the z axis (a yaw), as in the time-varying saddle (5.6).

    Parameters
    ----------
    angle : array_like, shape (...)
        Angles, rad.

    Returns
    -------
    numpy.ndarray, shape (..., 3, 3)
        ``[[c, -s, 0], [s, c, 0], [0, 0, 1]]``.
    """
    return _rot_axis(as_finite_array(angle, "angle"), 2)
