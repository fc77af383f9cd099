"""Rotations in 3D: skew matrices, exp and log of SO(3), quaternions, Euler angles.

Pure functions on arrays that broadcast over leading axes: a rotation vector is ``(..., 3)``,
a rotation matrix ``(..., 3, 3)``, a quaternion ``(..., 4)``. Conventions (docs/conventions.md):
rotation matrices map body vectors to the world (``v_world = R @ v_body``), quaternions are
scalar-last ``[x, y, z, w]`` like scipy's, angles are in radians.

The maps between representations are scipy's :class:`scipy.spatial.transform.Rotation`
(accurate to rounding at every angle, including the angles near 0 and near pi that the
quadcopter's attitude error (4.16) reaches); this module gives them the library's array
conventions and checks. ``hat`` and ``vee`` (the thesis' ``S(w)`` and its inverse) are
written here.

The public functions validate their inputs; the private ``_``-prefixed kernels trust them and
are the ones the simulator and the controller call in their inner loops.
"""

from __future__ import annotations

import warnings
from typing import Any

import numpy as np
from scipy.spatial.transform import Rotation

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

_E_Z = np.array([0.0, 0.0, 1.0])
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


def _exp_so3(w: np.ndarray) -> np.ndarray:
    lead = w.shape[:-1]
    return Rotation.from_rotvec(w.reshape(-1, 3)).as_matrix().reshape(lead + (3, 3))


def _log_so3(R: np.ndarray) -> np.ndarray:
    lead = R.shape[:-2]
    return Rotation.from_matrix(R.reshape(-1, 3, 3)).as_rotvec().reshape(lead + (3,))


def _orthonormalize_newton(R: np.ndarray) -> np.ndarray:
    """One Newton step towards the polar factor: cheap, for matrices already near SO(3)."""
    return R @ (_I3_1p5 - 0.5 * (np.swapaxes(R, -1, -2) @ R))


def _rot_axis(angle: np.ndarray, axis: str) -> np.ndarray:
    lead = np.shape(angle)
    return Rotation.from_euler(axis, np.reshape(angle, (-1, 1))).as_matrix().reshape(lead + (3, 3))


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
        ``I + sin(t)/t hat(w) + (1 - cos(t))/t^2 hat(w)^2`` with ``t = |w|``, accurate to
        rounding at ``t -> 0`` (scipy's ``Rotation.from_rotvec(w).as_matrix()``).
    """
    return _exp_so3(as_points(w, 3, "w"))


def log_so3(R: Any) -> np.ndarray:
    """Rotation vector of a rotation matrix, the inverse of :func:`exp_so3` on angles in [0, pi].

    Accurate to rounding for every angle, near 0 and near pi included (scipy's
    ``Rotation.from_matrix(R).as_rotvec()``, through the quaternion). At exactly pi both ``w``
    and ``-w`` are valid answers; one of them is returned.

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
    if np.any(np.linalg.norm(a, axis=-1) == 0.0):
        raise expected("q", "have non-zero norm", "a zero quaternion")
    return Rotation.from_quat(a.reshape(-1, 4)).as_matrix().reshape(a.shape[:-1] + (3, 3))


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
    """
    a = _as_matrices(R)
    q = Rotation.from_matrix(a.reshape(-1, 3, 3)).as_quat(canonical=True)
    return q.reshape(a.shape[:-2] + (4,))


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
    with warnings.catch_warnings():
        # scipy warns at the gimbal lock, where it sets the third angle (roll) to 0.
        warnings.simplefilter("ignore", UserWarning)
        ypr = Rotation.from_matrix(a.reshape(-1, 3, 3)).as_euler("ZYX")
    return ypr[:, ::-1].reshape(a.shape[:-2] + (3,))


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
    return _rot_axis(a[..., 2], "z") @ _rot_axis(a[..., 1], "y") @ _rot_axis(a[..., 0], "x")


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
    return _rot_axis(as_finite_array(angle, "angle"), "x")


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
    return _rot_axis(as_finite_array(angle, "angle"), "y")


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
    return _rot_axis(as_finite_array(angle, "angle"), "z")
