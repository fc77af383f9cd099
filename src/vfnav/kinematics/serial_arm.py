"""A small numpy model of a serial arm with revolute joints and standard DH parameters.

Only forward kinematics, the geometric Jacobian and a damped-least-squares inverse kinematics
are provided: that is all the joint-space vector field of Rezende (2022), Section 5.3.3, needs at
run time.  The model is checked against roboticstoolbox-python in ``tests/test_kinematics.py``;
the library itself never imports roboticstoolbox.

Standard (distal) Denavit-Hartenberg convention, with ``theta_i = q_i + offset_i``::

    A_i = Rz(theta_i) Tz(d_i) Tx(a_i) Rx(alpha_i)
    T(q) = base @ A_1 @ ... @ A_n @ tool

Lengths in metres, angles in radians.  The Jacobian is the geometric one in the world frame,
linear-velocity rows first: ``[v; omega] = J(q) qdot`` with ``v`` the velocity of the tool point.
"""

from __future__ import annotations

import enum
from collections.abc import Iterator
from dataclasses import dataclass
from typing import Any, Literal

import numpy as np
from numpy.typing import ArrayLike
from scipy.spatial.transform import Rotation

from vfnav._validation import (
    as_finite_array,
    as_nonnegative,
    as_points,
    as_positive,
    expected,
)

__all__ = [
    "SerialArm",
    "IKResult",
    "IKStatus",
    "KR5_DH",
    "KR5_QLIM",
    "IK_POSITION_TOL",
    "IK_ORIENTATION_TOL",
]

#: Default IK convergence threshold on the tool position error (m).
IK_POSITION_TOL: float = 1e-10
#: Default IK convergence threshold on the tool orientation error (rad).
IK_ORIENTATION_TOL: float = 1e-10
#: Tolerance for accepting a 4x4 matrix as a rigid transform (orthonormality and last row).
RIGID_TRANSFORM_TOL: float = 1e-9
#: Smallest and largest Levenberg-Marquardt damping (units of J^T J); beyond the largest the
#: solver stops as stalled.
LM_LAMBDA_MIN: float = 1e-12
LM_LAMBDA_MAX: float = 1e8
#: Damping is multiplied by these factors after a rejected / accepted step.
LM_LAMBDA_UP: float = 5.0
LM_LAMBDA_DOWN: float = 0.3
#: Below this ``sin(angle)`` a rotation is treated as the identity in the log map.
_SMALL_SIN: float = 1e-12
#: Within this angle (rad) of pi the log map falls back to scipy's quaternion route.
_NEAR_PI: float = 1e-3

#: Standard DH table of the KUKA KR5 arc, columns ``(d, a, alpha, offset)`` in m and rad: the
#: numbers of roboticstoolbox-python 1.5.0 ``models.DH.KR5`` (no base or tool transform there).
KR5_DH: np.ndarray = np.array(
    [
        [0.400, 0.180, -np.pi / 2, 0.0],
        [0.000, 0.600, 0.0, 0.0],
        [0.000, 0.120, np.pi / 2, 0.0],
        [-0.620, 0.000, -np.pi / 2, 0.0],
        [0.000, 0.000, np.pi / 2, 0.0],
        [-0.115, 0.000, np.pi, 0.0],
    ]
)
KR5_DH.setflags(write=False)
#: Joint limits of the KR5 arc, shape (2, 6): row 0 lower, row 1 upper (rad); in degrees
#: (+-155, -180/+65, -15/+158, +-350, +-130, +-350), as in roboticstoolbox-python 1.5.0.
KR5_QLIM: np.ndarray = np.deg2rad(
    np.array(
        [
            [-155.0, -180.0, -15.0, -350.0, -130.0, -350.0],
            [155.0, 65.0, 158.0, 350.0, 130.0, 350.0],
        ]
    )
)
KR5_QLIM.setflags(write=False)


class IKStatus(enum.Enum):
    """Why :meth:`SerialArm.ik` stopped."""

    #: Position and orientation errors below their tolerances (and within limits if asked).
    CONVERGED = "converged"
    #: The iteration budget ran out first.
    MAX_ITERATIONS = "max_iterations"
    #: No step reduced the error even with the largest damping (a local minimum, e.g. an
    #: unreachable target).
    STALLED = "stalled"
    #: Converged, but outside the joint limits even after shifting joints by multiples of 2 pi.
    JOINT_LIMITS = "joint_limits"


@dataclass(frozen=True)
class IKResult:
    """Result of :meth:`SerialArm.ik`; unpacks as ``q, success, error = result``.

    Attributes
    ----------
    q : numpy.ndarray, shape (n,)
        Joint angles (rad) of the best configuration found.
    success : bool
        True when the tolerances were met (and the joint limits, when requested).
    error : float
        ``sqrt(position_error**2 + orientation_error**2)``, metres and radians mixed.
    position_error : float
        Distance between the tool position and the target position (m).
    orientation_error : float
        Rotation angle between tool and target orientation (rad); with ``orientation="axis"``
        the angle between the tool z axis and the target z axis.
    iterations : int
        Total number of Levenberg-Marquardt steps tried, over all restarts.
    status : IKStatus
        Why the solver stopped (for the returned attempt).
    """

    q: np.ndarray
    success: bool
    error: float
    position_error: float
    orientation_error: float
    iterations: int
    status: IKStatus

    def __iter__(self) -> Iterator[Any]:
        """Iterate ``(q, success, error)`` so the result unpacks like a tuple.

        Returns
        -------
        Iterator
            Over ``q``, ``success`` and ``error``.
        """
        return iter((self.q, self.success, self.error))


def _check_transform(T: Any, name: str) -> np.ndarray:
    """Check a single 4x4 rigid homogeneous transform."""
    a = as_finite_array(T, name)
    if a.shape != (4, 4):
        raise expected(name, "have shape (4, 4)", a.shape)
    R = a[:3, :3]
    if (
        np.max(np.abs(R.T @ R - np.eye(3))) > RIGID_TRANSFORM_TOL
        or abs(np.linalg.det(R) - 1.0) > RIGID_TRANSFORM_TOL
        or np.max(np.abs(a[3] - [0.0, 0.0, 0.0, 1.0])) > RIGID_TRANSFORM_TOL
    ):
        raise expected(name, "be a rigid transform (R in SO(3), last row [0, 0, 0, 1])", a)
    return a


def _rotvec(R: np.ndarray) -> np.ndarray:
    """Log map of SO(3) for one matrix: the rotation vector (axis * angle, rad)."""
    v = np.array([R[2, 1] - R[1, 2], R[0, 2] - R[2, 0], R[1, 0] - R[0, 1]])
    s = 0.5 * np.linalg.norm(v)  # sin(angle)
    c = 0.5 * (R[0, 0] + R[1, 1] + R[2, 2] - 1.0)  # cos(angle)
    angle = np.arctan2(s, c)
    if s < _SMALL_SIN and c > 0.0:
        return 0.5 * v
    if angle < np.pi - _NEAR_PI:
        return (angle / (2.0 * s)) * v
    return Rotation.from_matrix(R).as_rotvec()


class SerialArm:
    """Serial arm with revolute joints described by standard DH parameters.

    Parameters
    ----------
    dh : array_like, shape (n, 3) or (n, 4)
        One row per joint, columns ``(d, a, alpha)`` or ``(d, a, alpha, offset)``: link offset
        ``d`` (m), link length ``a`` (m), link twist ``alpha`` (rad) and joint-angle offset
        (rad, ``theta_i = q_i + offset_i``; zero when the column is absent).
    qlim : array_like, shape (2, n), optional
        Joint limits (rad), row 0 lower and row 1 upper (the layout of roboticstoolbox).
        ``None`` means unlimited joints.
    tool : array_like, shape (4, 4), optional
        Rigid transform from the last DH frame to the tool frame; identity when ``None``.
    base : array_like, shape (4, 4), optional
        Rigid transform from the world frame to the DH base frame; identity when ``None``.

    Notes
    -----
    All joints are revolute.  Instances are immutable: the stored arrays are read-only.
    """

    __slots__ = ("_dh", "_qlim", "_tool", "_base", "_ca", "_sa")

    def __init__(
        self,
        dh: ArrayLike,
        qlim: ArrayLike | None = None,
        tool: ArrayLike | None = None,
        base: ArrayLike | None = None,
    ) -> None:
        table = as_finite_array(dh, "dh")
        if table.ndim != 2 or table.shape[0] < 1 or table.shape[1] not in (3, 4):
            raise expected("dh", "have shape (n, 3) or (n, 4) with n >= 1", table.shape)
        if table.shape[1] == 3:
            table = np.column_stack([table, np.zeros(table.shape[0])])
        n = table.shape[0]
        if qlim is None:
            lim = None
        else:
            lim = as_finite_array(qlim, "qlim")
            if lim.shape != (2, n):
                raise expected("qlim", f"have shape (2, {n})", lim.shape)
            if np.any(lim[0] >= lim[1]):
                raise expected("qlim", "have lower < upper for every joint", lim)
            lim = lim.copy()
            lim.setflags(write=False)
        tool_T = np.eye(4) if tool is None else _check_transform(tool, "tool").copy()
        base_T = np.eye(4) if base is None else _check_transform(base, "base").copy()
        table = table.copy()
        for arr in (table, tool_T, base_T):
            arr.setflags(write=False)
        self._dh = table
        self._qlim = lim
        self._tool = tool_T
        self._base = base_T
        self._ca = np.cos(table[:, 2])
        self._sa = np.sin(table[:, 2])

    # ------------------------------------------------------------------ construction
    @classmethod
    def kr5(cls, tool: ArrayLike | None = None, base: ArrayLike | None = None) -> SerialArm:
        """KUKA KR5 arc with the DH table and joint limits of roboticstoolbox's ``DH.KR5``.

        Parameters
        ----------
        tool : array_like, shape (4, 4), optional
            Tool transform from the flange (last DH frame); identity when ``None``.
        base : array_like, shape (4, 4), optional
            Base transform from the world; identity when ``None`` (robot base at the origin,
            shoulder 0.4 m above it).

        Returns
        -------
        SerialArm
            Six-joint arm with :data:`KR5_DH` and :data:`KR5_QLIM`.
        """
        return cls(KR5_DH, qlim=KR5_QLIM, tool=tool, base=base)

    # ------------------------------------------------------------------ properties
    @property
    def n_joints(self) -> int:
        """Number of joints ``n``."""
        return int(self._dh.shape[0])

    @property
    def dh(self) -> np.ndarray:
        """DH table, shape (n, 4), columns ``(d, a, alpha, offset)`` (m, m, rad, rad)."""
        return self._dh

    @property
    def qlim(self) -> np.ndarray | None:
        """Joint limits, shape (2, n) (rad), or ``None`` when unlimited."""
        return self._qlim

    @property
    def tool(self) -> np.ndarray:
        """Tool transform, shape (4, 4)."""
        return self._tool

    @property
    def base(self) -> np.ndarray:
        """Base transform, shape (4, 4)."""
        return self._base

    def __repr__(self) -> str:
        """Short description with the number of joints."""
        return f"SerialArm(n_joints={self.n_joints})"

    # ------------------------------------------------------------------ kernels (trusted input)
    def _frames(self, q: np.ndarray) -> list[np.ndarray]:
        """World poses of DH frames 0..n, each of shape (..., 4, 4); frame 0 is the base."""
        d, a, _, offset = self._dh.T
        th = q + offset
        ct, st = np.cos(th), np.sin(th)
        ca, sa = self._ca, self._sa
        A = np.zeros(q.shape + (4, 4))
        A[..., 0, 0] = ct
        A[..., 0, 1] = -st * ca
        A[..., 0, 2] = st * sa
        A[..., 0, 3] = a * ct
        A[..., 1, 0] = st
        A[..., 1, 1] = ct * ca
        A[..., 1, 2] = -ct * sa
        A[..., 1, 3] = a * st
        A[..., 2, 1] = sa
        A[..., 2, 2] = ca
        A[..., 2, 3] = d
        A[..., 3, 3] = 1.0
        T = np.broadcast_to(self._base, q.shape[:-1] + (4, 4))
        frames = [T]
        for i in range(self.n_joints):
            T = T @ A[..., i, :, :]
            frames.append(T)
        return frames

    def _fk_jac(self, q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Tool pose (..., 4, 4) and world geometric Jacobian (..., 6, n) for checked ``q``."""
        frames = self._frames(q)
        Te = frames[-1] @ self._tool
        pe = Te[..., :3, 3]
        Z = np.stack([F[..., :3, 2] for F in frames[:-1]], axis=-1)  # (..., 3, n)
        P = np.stack([F[..., :3, 3] for F in frames[:-1]], axis=-1)  # (..., 3, n)
        Jv = np.cross(Z, pe[..., :, None] - P, axis=-2)
        return Te, np.concatenate([Jv, Z], axis=-2)

    def _check_q(self, q: Any, name: str = "q") -> np.ndarray:
        return as_points(q, self.n_joints, name)

    # ------------------------------------------------------------------ public kinematics
    def fkine(self, q: ArrayLike) -> np.ndarray:
        """Forward kinematics: the world pose of the tool frame.

        Parameters
        ----------
        q : array_like, shape (..., n)
            Joint angles (rad).

        Returns
        -------
        numpy.ndarray, shape (..., 4, 4)
            Homogeneous transforms ``base @ A_1(q_1) @ ... @ A_n(q_n) @ tool``; the rotation block
            maps tool-frame vectors to the world, the last column is the tool position (m).
        """
        qq = self._check_q(q)
        return self._frames(qq)[-1] @ self._tool

    def position(self, q: ArrayLike) -> np.ndarray:
        """World position of the tool point.

        Parameters
        ----------
        q : array_like, shape (..., n)
            Joint angles (rad).

        Returns
        -------
        numpy.ndarray, shape (..., 3)
            Tool position (m).
        """
        return self.fkine(q)[..., :3, 3]

    def jacobian(self, q: ArrayLike) -> np.ndarray:
        """Geometric Jacobian of the tool in the world frame, linear rows first.

        Column ``i`` is ``[z_{i-1} x (p_tool - p_{i-1}); z_{i-1}]`` with ``z_{i-1}``, ``p_{i-1}``
        the axis and origin of DH frame ``i-1`` in the world, so that ``[v; omega] = J qdot``
        (``v`` in m/s of the tool point, ``omega`` in rad/s, both world frame).

        Parameters
        ----------
        q : array_like, shape (..., n)
            Joint angles (rad).

        Returns
        -------
        numpy.ndarray, shape (..., 6, n)
            Rows 0-2: linear velocity per unit joint rate (m/rad); rows 3-5: angular velocity
            (rad/rad).
        """
        qq = self._check_q(q)
        return self._fk_jac(qq)[1]

    def within_limits(self, q: ArrayLike) -> np.ndarray:
        """Whether configurations lie inside the joint limits (closed interval).

        Parameters
        ----------
        q : array_like, shape (..., n)
            Joint angles (rad), not wrapped.

        Returns
        -------
        numpy.ndarray of bool, shape (...)
            True where every joint is within ``qlim``; all True when ``qlim`` is ``None``.
        """
        qq = self._check_q(q)
        if self._qlim is None:
            return np.ones(qq.shape[:-1], dtype=bool)
        return np.all((qq >= self._qlim[0]) & (qq <= self._qlim[1]), axis=-1)

    # ------------------------------------------------------------------ inverse kinematics
    def ik(
        self,
        T_target: ArrayLike,
        q0: ArrayLike,
        *,
        orientation: Literal["full", "axis"] = "full",
        tol_position: float = IK_POSITION_TOL,
        tol_orientation: float = IK_ORIENTATION_TOL,
        max_iter: int = 200,
        lambda0: float = 1e-3,
        orientation_weight: float = 1.0,
        restarts: int = 0,
        rng: np.random.Generator | int | None = None,
        respect_limits: bool = True,
    ) -> IKResult:
        """Inverse kinematics by damped least squares (Levenberg-Marquardt), seeded from ``q0``.

        Each step solves ``(J^T W J + lambda I) dq = J^T W e`` with the world Jacobian ``J`` and
        the pose error ``e = [p_target - p; log(R_target R^T)]`` (world frame), ``W`` weighting
        the rotational rows by ``orientation_weight**2``.  A step is accepted only when it lowers
        ``|W^(1/2) e|``; the damping then shrinks (towards Gauss-Newton, quadratic convergence),
        otherwise it grows and the step is retried.  From a seed near a solution the result is
        the solution of the seed's branch, which is what continuation along a path needs.

        Parameters
        ----------
        T_target : array_like, shape (4, 4)
            Target tool pose in the world (rigid transform, metres).
        q0 : array_like, shape (n,)
            Seed joint angles (rad).
        orientation : {"full", "axis"}, optional
            ``"full"`` matches the whole rotation (6 constraints).  ``"axis"`` only aligns the
            tool z axis with the target's z axis (5 constraints; the roll about it is left to
            the minimum-norm damped step, so it stays close to the seed's).
        tol_position : float, optional
            Convergence threshold on the position error (m), ``> 0``.
        tol_orientation : float, optional
            Convergence threshold on the orientation error (rad), ``> 0``.
        max_iter : int, optional
            Maximum number of steps tried per attempt (accepted or rejected), ``>= 1``.
        lambda0 : float, optional
            Initial damping ``lambda`` (units of ``J^T J``, i.e. m^2), ``> 0``.
        orientation_weight : float, optional
            Weight of the rotational error (m/rad) against the position error, ``> 0``.
        restarts : int, optional
            Extra attempts from random configurations (uniform in ``qlim``, or in
            ``[-pi, pi)`` without limits) when the seeded attempt fails, ``>= 0``.
        rng : numpy.random.Generator or int or None, optional
            Random source (or seed) for the restarts.
        respect_limits : bool, optional
            When True and the arm has ``qlim``, a converged solution is shifted joint by joint
            by multiples of ``2 pi`` into the limits where possible (the shift closest to zero),
            and counts as failed (``IKStatus.JOINT_LIMITS``) when that is impossible.  When
            False the converged angles are returned as found, near the seed.

        Returns
        -------
        IKResult
            ``q`` (n,), ``success``, ``error`` and diagnostics; unpacks as
            ``q, success, error``.  On failure ``q`` is the best configuration found.
        """
        T_t = _check_transform(T_target, "T_target")
        qs = as_points(q0, self.n_joints, "q0")
        if qs.ndim != 1:
            raise expected("q0", f"have shape ({self.n_joints},)", qs.shape)
        if orientation not in ("full", "axis"):
            raise expected("orientation", "be 'full' or 'axis'", repr(orientation))
        tol_p = as_positive(tol_position, "tol_position")
        tol_r = as_positive(tol_orientation, "tol_orientation")
        if isinstance(max_iter, bool) or not isinstance(max_iter, (int, np.integer)):
            raise expected("max_iter", "be an integer >= 1", repr(max_iter))
        if max_iter < 1:
            raise expected("max_iter", "be an integer >= 1", max_iter)
        lam0 = as_positive(lambda0, "lambda0")
        w_rot = as_positive(orientation_weight, "orientation_weight")
        if isinstance(restarts, bool) or not isinstance(restarts, (int, np.integer)):
            raise expected("restarts", "be an integer >= 0", repr(restarts))
        as_nonnegative(restarts, "restarts")

        best = self._lm(T_t, qs, orientation == "axis", tol_p, tol_r, int(max_iter), lam0, w_rot)
        total_iter = best[4]
        gen: np.random.Generator | None = None
        for _ in range(int(restarts)):
            if best[5] is IKStatus.CONVERGED and self._limits_ok(best[0], respect_limits):
                break
            if gen is None:
                gen = np.random.default_rng(rng)
            if self._qlim is None:
                q_try = gen.uniform(-np.pi, np.pi, self.n_joints)
            else:
                q_try = gen.uniform(self._qlim[0], self._qlim[1])
            res = self._lm(
                T_t, q_try, orientation == "axis", tol_p, tol_r, int(max_iter), lam0, w_rot
            )
            total_iter += res[4]
            if self._better(res, best, respect_limits):
                best = res
        q, pos_err, rot_err, _, _, status = best
        if status is IKStatus.CONVERGED and respect_limits and self._qlim is not None:
            q_shift = self._shift_into_limits(q)
            if q_shift is None:
                status = IKStatus.JOINT_LIMITS
            else:
                q = q_shift
        success = status is IKStatus.CONVERGED
        return IKResult(
            q=q,
            success=success,
            error=float(np.hypot(pos_err, rot_err)),
            position_error=float(pos_err),
            orientation_error=float(rot_err),
            iterations=int(total_iter),
            status=status,
        )

    def _limits_ok(self, q: np.ndarray, respect_limits: bool) -> bool:
        return (not respect_limits) or self._qlim is None or self._shift_into_limits(q) is not None

    def _better(self, res: tuple, best: tuple, respect_limits: bool) -> bool:
        def key(r: tuple) -> tuple[int, float]:
            ok = r[5] is IKStatus.CONVERGED and self._limits_ok(r[0], respect_limits)
            return (0 if ok else 1, float(r[3]))

        return key(res) < key(best)

    def _shift_into_limits(self, q: np.ndarray) -> np.ndarray | None:
        """Shift each joint by the multiple of 2 pi closest to zero that enters the limits."""
        assert self._qlim is not None
        lo, hi = self._qlim
        k_lo = np.ceil((lo - q) / (2.0 * np.pi))  # smallest k with q + 2 pi k >= lo
        k_hi = np.floor((hi - q) / (2.0 * np.pi))  # largest k with q + 2 pi k <= hi
        if np.any(k_lo > k_hi):
            return None
        k = np.clip(0.0, k_lo, k_hi)
        return q + 2.0 * np.pi * k

    def _residual(
        self, Te: np.ndarray, T_t: np.ndarray, axis_only: bool, w_rot: float
    ) -> tuple[np.ndarray, float, float, np.ndarray | None]:
        """Weighted 6-vector error, position error, orientation error, projector (axis mode)."""
        dp = T_t[:3, 3] - Te[:3, 3]
        if axis_only:
            z = Te[:3, 2]
            zt = T_t[:3, 2]
            cr = np.cross(z, zt)
            s = np.linalg.norm(cr)
            angle = float(np.arctan2(s, float(z @ zt)))
            if s > _SMALL_SIN:
                er = cr * (angle / s)
            elif angle > 0.5 * np.pi:  # antiparallel: rotate by pi about any axis orthogonal to z
                helper = np.eye(3)[int(np.argmin(np.abs(z)))]
                axis = np.cross(z, helper)
                er = np.pi * axis / np.linalg.norm(axis)
            else:
                er = cr
            proj = np.eye(3) - np.outer(z, z)
        else:
            er = _rotvec(T_t[:3, :3] @ Te[:3, :3].T)
            angle = float(np.linalg.norm(er))
            proj = None
        e = np.concatenate([dp, w_rot * er])
        return e, float(np.linalg.norm(dp)), angle, proj

    def _lm(
        self,
        T_t: np.ndarray,
        q0: np.ndarray,
        axis_only: bool,
        tol_p: float,
        tol_r: float,
        max_iter: int,
        lam0: float,
        w_rot: float,
    ) -> tuple[np.ndarray, float, float, float, int, IKStatus]:
        """One Levenberg-Marquardt attempt: (q, pos_err, rot_err, cost, steps, status)."""
        q = q0.astype(np.float64, copy=True)
        Te, J = self._fk_jac(q)
        e, pe, re, proj = self._residual(Te, T_t, axis_only, w_rot)
        cost = float(e @ e)
        lam = lam0
        eye = np.eye(self.n_joints)
        steps = 0
        status = IKStatus.MAX_ITERATIONS
        while True:
            if pe <= tol_p and re <= tol_r:
                status = IKStatus.CONVERGED
                break
            if steps >= max_iter:
                break
            Jw = J.copy()
            Jw[3:] *= w_rot
            if proj is not None:
                Jw[3:] = proj @ Jw[3:]
            H = Jw.T @ Jw
            g = Jw.T @ e
            dq = np.linalg.solve(H + lam * eye, g)
            steps += 1
            q_new = q + dq
            Te_new, J_new = self._fk_jac(q_new)
            e_new, pe_new, re_new, proj_new = self._residual(Te_new, T_t, axis_only, w_rot)
            cost_new = float(e_new @ e_new)
            if cost_new < cost:
                q, J, e, pe, re, proj = q_new, J_new, e_new, pe_new, re_new, proj_new
                cost = cost_new
                lam = max(lam * LM_LAMBDA_DOWN, LM_LAMBDA_MIN)
            else:
                lam *= LM_LAMBDA_UP
                if lam > LM_LAMBDA_MAX:
                    status = IKStatus.STALLED
                    break
        return q, pe, re, cost, steps, status
