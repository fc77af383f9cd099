"""The quadcopter controller step (thesis Section 4.2.2) as one compiled kernel.

:class:`vfnav.control.Quadcopter` uses this path when the configuration is one the kernel
covers (see :func:`quad_kernel`): a :class:`vfnav.VectorField` of a closed curve with a
compiled formula (:mod:`vfnav.curves._kernels`: a named curve, a formula curve, a spline or a
user's callable numba compiles), a built-in gain, linear drag, a fixed or ``"field"`` heading,
and the global closest point. The kernel does what the numpy path does, in the same order of
operations (:func:`quad_step`, :func:`quad_step_tape`; :func:`quad_step_tv` for the time-varying
saddle (5.6): the dense polyline's index built at ``t``, the field with its feed-forward
(3.26)-(3.29), ``dPhi/dt`` in (4.3), the predicted states at ``t +- h``):

1. the global closest point (3.1) on the curve (dense-polyline candidates, safeguarded Newton);
2. the field (3.30) (:func:`vfnav.field._kernels.static_phi`) and its closed-form Jacobian
   (:func:`vfnav.field._kernels.static_jacobian`);
3. the desired acceleration (4.3), the reference acceleration, the heading and the reference
   attitude (4.10), the thrust (4.11);
4. the two predicted states ``p +- h v + h^2/2 a``, ``v +- h a`` evaluated on the branch of
   ``s*`` (Newton from ``s*``, as ``closest_near``), their reference attitudes, the central
   difference ``dR_r/dt`` and ``omega_r`` (4.15);
5. the attitude error (4.16) and the body rates (4.18).

The parameters travel in one ``float64`` and one ``int64`` array and the state in one
``float64`` array (numba's dispatch costs about 0.15 us per argument).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np
from numba import types

from .._jit import njit, run_rows
from ..curves._base import (
    _CANDIDATE_RTOL,
    _DISTANCE_ATOL,
    _KERNEL_CANDIDATES,
    _SAGITTA_SAFETY,
    DEFAULT_UNIQUE_RTOL,
)
from ..curves._kernels import (
    TV_T,
    _derivatives,
    closest_global,
    closest_near,
    covers,
    covers_tv,
    formula_address,
    no_tape,
    pack_named_tv,
    search_setup,
    tape_views,
    tv_index,
)
from ..curves._library import FORMULA_TAPE
from ..curves._segments import DEFAULT_LEAF_SIZE
from ..curves._user_kernels import FORMULA_CALLABLE, NotCompiledError
from ..field._field import _FD_PARAM, _FD_TIME
from ..field._kernels import (
    TV_CONV,
    TV_ETA,
    TV_FF,
    TV_G,
    TV_SIZE,
    TV_TAN,
    TV_TRAV,
    TV_VEC,
    TV_VEL,
    named_field,
    static_jacobian,
    static_parts,
    tv_field,
)

__all__ = ["QuadKernel", "quad_kernel", "HEADING_FIXED", "HEADING_FIELD"]

#: Heading modes of the kernel: a fixed angle, or along the field (:func:`heading_along_field`).
HEADING_FIXED, HEADING_FIELD = 0, 1

# Layout of the float parameters (the curve's own parameter values follow at _F_CURVE);
# _F_RMAX holds the three per-axis body-rate limits (inf when unbounded).
(_F_S0, _F_SPAN, _F_DS, _F_RTOL, _F_ATOL, _F_URTOL, _F_DATOL, _F_WINDOW, _F_SIGN, _F_GAIN,
 _F_SPEED, _F_MASS, _F_KV, _F_KBETA, _F_KD, _F_G, _F_TMAX, _F_PSI, _F_STEP, _F_FREE_FALL,
 _F_DEGENERATE, _F_VERTICAL, _F_TMIN, _F_RMAX) = range(24)
# A time-varying curve's constants: the sagitta safety factor of its candidate tolerance,
# the steps of the field's central differences in s and (relative) in t.
_F_SAFETY, _F_HS, _F_HT = _F_RMAX + 3, _F_RMAX + 4, _F_RMAX + 5
_F_CURVE = _F_RMAX + 6
# Layout of the int parameters.
_I_CURVE, _I_GAIN, _I_HEADING, _I_DEPTH, _I_NCAND, _I_LEAF, _I_STRICT, _I_SIZE = range(8)

# Layout of the output.
(_O_THRUST, _O_RATES, _O_AD, _O_AR, _O_RR, _O_OMEGA, _O_BETA, _O_PSI, _O_VEL, _O_D, _O_VEC,
 _O_S, _O_POINT, _O_TAN, _O_CONV, _O_TRAV, _O_G, _O_UNIQUE, _O_TSAT, _O_RSAT, _O_FF, _O_ETA,
 _O_SOK, _O_SIZE) = (
    0, 1, 4, 7, 10, 19, 22, 23, 24, 27, 28, 31, 32, 35, 38, 41, 44, 45, 46, 47, 48, 51, 52, 53)



@dataclass(frozen=True, slots=True)
class StepLayout:
    """Where each output of :func:`quad_step` lies in its output array: an index for a scalar
    (read it as ``out[..., index]`` for a 0-d view), a slice for a vector or matrix.

    Attributes
    ----------
    thrust : int
        Thrust, N.
    body_rates, a_d, a_r, omega_r : slice
        Body rates (rad/s, body frame), desired and reference accelerations (m/s^2, world
        frame), reference rate (rad/s, body frame), 3 entries each.
    R_r : slice
        Reference attitude, 9 entries in row-major order.
    beta, heading : int
        Attitude error angle and heading, rad.
    velocity, vector, point, tangent, convergent, traversal : slice
        The field record's vectors (3 entries each).
    distance, s, G, unique : int
        The field record's scalars (``unique`` is 1.0 or 0.0).
    thrust_saturated, rates_saturated : int
        1.0 where the thrust or some body rate was clipped to its limits, else 0.0.
    feedforward : slice
        The feed-forward ``Phi_T`` of a time-varying curve (not written for a static one).
    eta, speed_ok : int
        ``eta`` (3.29) and ``speed_ok`` (1.0 or 0.0) of a time-varying curve (not written for
        a static one).
    """

    thrust: int
    body_rates: slice
    a_d: slice
    a_r: slice
    R_r: slice
    omega_r: slice
    beta: int
    heading: int
    velocity: slice
    distance: int
    vector: slice
    s: int
    point: slice
    tangent: slice
    convergent: slice
    traversal: slice
    G: int
    unique: int
    thrust_saturated: int
    rates_saturated: int
    feedforward: slice
    eta: int
    speed_ok: int


def _vec(start: int, size: int = 3) -> slice:
    return slice(start, start + size)


#: The layout of the step's output.
LAYOUT = StepLayout(
    thrust=_O_THRUST, body_rates=_vec(_O_RATES), a_d=_vec(_O_AD), a_r=_vec(_O_AR),
    R_r=_vec(_O_RR, 9), omega_r=_vec(_O_OMEGA), beta=_O_BETA, heading=_O_PSI,
    velocity=_vec(_O_VEL), distance=_O_D, vector=_vec(_O_VEC), s=_O_S, point=_vec(_O_POINT),
    tangent=_vec(_O_TAN), convergent=_vec(_O_CONV), traversal=_vec(_O_TRAV), G=_O_G,
    unique=_O_UNIQUE, thrust_saturated=_O_TSAT, rates_saturated=_O_RSAT,
    feedforward=_vec(_O_FF), eta=_O_ETA, speed_ok=_O_SOK)

_DIM_TAG = (0, 0, 0)

#: Smallest block of states of a batch on a thread (a step costs about 15 us: the hand-off to
#: a thread, tens of us, is then a small share).
_MIN_BLOCK = 16


@njit(cache=True)
def _field_at(q, s, code, prm, s0, span, sign, gcode, gparam, speed, buf, vec, tan, vel, J,
              tape):
    """Field (3.30) and its Jacobian at ``q`` with the closest parameter ``s`` (already wrapped).

    ``buf`` receives ``r, r', r''``; ``vec`` the distance vector, ``tan`` the unit tangent in
    the direction of increasing ``s``; ``tape`` is None for a named curve, the
    :func:`~vfnav.curves._kernels.tape_views` of a formula curve. Returns ``G``.
    """
    G = named_field(q, s, code, prm, s0, span, sign, gcode, gparam, speed, buf, vec, tan, vel,
                    tape)
    static_jacobian(vec, buf[1], buf[2], sign, gcode, gparam, speed, J)
    return G


@njit(cache=True)
def _attitude(v, vel, J, dphi, fpar, ihead, z_b, R_r):
    """a_d (4.3), a_r, the heading and R_r (4.10) into ``R_r``; returns ``(psi, a_d, a_r)``.
    ``dphi`` is dPhi/dt (zeros for a static curve)."""
    k_v = fpar[_F_KV]
    k_d = fpar[_F_KD]
    m = fpar[_F_MASS]
    g = fpar[_F_G]
    a_d = np.empty(3)
    a_r = np.empty(3)
    for i in range(3):
        jv = 0.0
        for j in range(3):
            jv += J[i, j] * v[j]
        a_d[i] = jv + k_v * (vel[i] - v[i]) + dphi[i]                # (4.3)
        a_r[i] = (a_d[i] + g * (1.0 if i == 2 else 0.0)) - (-k_d * v[i]) / m
    if ihead == HEADING_FIELD:
        if math.hypot(vel[0], vel[1]) < fpar[_F_VERTICAL]:
            psi = 0.0
        else:
            psi = math.atan2(vel[1], vel[0])
    else:
        psi = fpar[_F_PSI]
    # (4.10): z_r = a_r / ||a_r|| (the body axis where a_r vanishes), x_r from w_psi.
    na = math.sqrt(a_r[0] * a_r[0] + a_r[1] * a_r[1] + a_r[2] * a_r[2])
    z = np.empty(3)
    for i in range(3):
        z[i] = a_r[i] / na if na >= fpar[_F_FREE_FALL] else z_b[i]
    w0 = math.cos(psi)
    w1 = math.sin(psi)
    wz = w0 * z[0] + w1 * z[1] + 0.0 * z[2]
    x = np.empty(3)
    x[0] = w0 - wz * z[0]
    x[1] = w1 - wz * z[1]
    x[2] = 0.0 - wz * z[2]
    nx = math.sqrt(x[0] * x[0] + x[1] * x[1] + x[2] * x[2])
    if nx < fpar[_F_DEGENERATE]:
        k = 0
        for i in range(1, 3):
            if abs(z[i]) < abs(z[k]):
                k = i
        ez = z[k]
        for i in range(3):
            x[i] = (1.0 if i == k else 0.0) - ez * z[i]
        nx = math.sqrt(x[0] * x[0] + x[1] * x[1] + x[2] * x[2])
    for i in range(3):
        x[i] = x[i] / nx
    R_r[0, 0], R_r[1, 0], R_r[2, 0] = x[0], x[1], x[2]
    R_r[0, 1] = z[1] * x[2] - z[2] * x[1]
    R_r[1, 1] = z[2] * x[0] - z[0] * x[2]
    R_r[2, 1] = z[0] * x[1] - z[1] * x[0]
    R_r[0, 2], R_r[1, 2], R_r[2, 2] = z[0], z[1], z[2]
    return psi, a_d, a_r


#: Below this angle (rad) the log map uses the series theta / sin(theta) = 1 + theta^2 / 6
#: (its next term, 7 theta^4 / 360 ~ 2e-14 there, is below rounding).
_SMALL_ANGLE = 1e-3
#: Above the angle of this cosine (pi/2) the log map takes the axis from the symmetric part of
#: the matrix, where sin(theta) is no longer a reliable divisor.
_LOG_SWITCH_COS = 0.0


@njit(cache=True)
def _log_so3(M, out):
    """Rotation vector of a rotation matrix (:func:`vfnav.rotations.log_so3` of one matrix,
    accurate to rounding near 0 and near pi alike)."""
    a0 = 2.0 * (0.5 * (M[2, 1] - M[1, 2]))
    a1 = 2.0 * (0.5 * (M[0, 2] - M[2, 0]))
    a2 = 2.0 * (0.5 * (M[1, 0] - M[0, 1]))
    s = 0.5 * math.sqrt(a0 * a0 + a1 * a1 + a2 * a2)
    c = min(max(0.5 * ((M[0, 0] + M[1, 1] + M[2, 2]) - 1.0), -1.0), 1.0)
    theta = math.atan2(s, c)
    if c < _LOG_SWITCH_COS:  # beyond pi/2: the axis from the symmetric part
        k = 0
        best = -np.inf
        for i in range(3):
            d = 0.5 * (M[i, i] + M[i, i]) - c
            if d > best:
                best = d
                k = i
        col = np.empty(3)
        for i in range(3):
            col[i] = 0.5 * (M[i, k] + M[k, i]) - (c if i == k else 0.0)
        nrm = math.sqrt(col[0] * col[0] + col[1] * col[1] + col[2] * col[2])
        if nrm == 0.0:
            nrm = 1.0
        n0, n1, n2 = col[0] / nrm, col[1] / nrm, col[2] / nrm
        sgn = -1.0 if n0 * a0 + n1 * a1 + n2 * a2 < 0.0 else 1.0
        out[0] = (sgn * theta) * n0
        out[1] = (sgn * theta) * n1
        out[2] = (sgn * theta) * n2
    else:
        factor = 1.0 + theta * theta / 6.0 if theta < _SMALL_ANGLE else theta / s
        out[0] = 0.5 * factor * a0
        out[1] = 0.5 * factor * a1
        out[2] = 0.5 * factor * a2


@njit(cache=True)
def _thrust(m, g, k_d, z_b, a_r, v, fpar, out):
    """The thrust (4.11), clipped to its limits (flag in ``out``), and the acceleration it
    gives: the motion along which R_r is differentiated. Returns ``(thrust, acc)``."""
    thrust = m * (z_b[0] * a_r[0] + z_b[1] * a_r[1] + z_b[2] * a_r[2])       # (4.11)
    t_min = fpar[_F_TMIN]
    t_max = fpar[_F_TMAX]
    out[_O_TSAT] = 0.0 if (t_min <= thrust and thrust <= t_max) else 1.0
    thrust = min(max(thrust, t_min), t_max)
    acc = np.empty(3)
    for i in range(3):
        acc[i] = ((thrust / m) * z_b[i] - g * (1.0 if i == 2 else 0.0)) + (-k_d * v[i]) / m
    return thrust, acc


@njit(cache=True)
def _predicted(p, v, acc, h, side, Pk, Vk):
    """The predicted state ``p +- h v + h^2/2 a``, ``v +- h a`` (side 0: +, 1: -)."""
    half_h2 = 0.5 * h * h
    for i in range(3):
        if side == 0:
            Pk[i] = (p[i] + h * v[i]) + half_h2 * acc[i]
            Vk[i] = v[i] + h * acc[i]
        else:
            Pk[i] = (p[i] - h * v[i]) + half_h2 * acc[i]
            Vk[i] = v[i] - h * acc[i]


@njit(cache=True)
def _rates(R, R_r, R_pm, h, fpar, thrust, psi, a_d, a_r, out):
    """omega_r (4.15) from the central difference of R_r, the attitude error (4.16) and the
    body rates (4.18); writes the command into ``out``."""
    # (4.15): omega_r = R^T vee(dR_r/dt R_r^T), dR_r/dt the central difference.
    W = np.empty((3, 3))
    for i in range(3):
        for j in range(3):
            acc_ij = 0.0
            for k in range(3):
                acc_ij += ((R_pm[0, i, k] - R_pm[1, i, k]) / (2.0 * h)) * R_r[j, k]
            W[i, j] = acc_ij
    w0 = 0.5 * (W[2, 1] - W[1, 2])
    w1 = 0.5 * (W[0, 2] - W[2, 0])
    w2 = 0.5 * (W[1, 0] - W[0, 1])
    omega_r = np.empty(3)
    for i in range(3):
        omega_r[i] = R[0, i] * w0 + R[1, i] * w1 + R[2, i] * w2
    # 5. (4.16) R_e = R^T R_r and its rotation vector n beta; (4.18).
    Re = np.empty((3, 3))
    for i in range(3):
        for j in range(3):
            Re[i, j] = R[0, i] * R_r[0, j] + R[1, i] * R_r[1, j] + R[2, i] * R_r[2, j]
    rotvec = np.empty(3)
    _log_so3(Re, rotvec)
    beta = math.sqrt(rotvec[0] * rotvec[0] + rotvec[1] * rotvec[1] + rotvec[2] * rotvec[2])
    if beta > 0.0:
        y = math.pi * (beta / math.pi)
        gain = math.sin(y) / y          # sin(beta)/beta, np.sinc(beta / pi)
    else:
        gain = 1.0
    k_beta = fpar[_F_KBETA]
    out[_O_THRUST] = thrust
    out[_O_RSAT] = 0.0
    for i in range(3):
        w = omega_r[i] + (k_beta * gain) * rotvec[i]
        lim = fpar[_F_RMAX + i]
        if abs(w) > lim:
            out[_O_RSAT] = 1.0
        out[_O_RATES + i] = min(max(w, -lim), lim)
        out[_O_AD + i] = a_d[i]
        out[_O_AR + i] = a_r[i]
        out[_O_OMEGA + i] = omega_r[i]
        for j in range(3):
            out[_O_RR + 3 * i + j] = R_r[i, j]
    out[_O_BETA] = beta
    out[_O_PSI] = psi


@njit(cache=True, inline="always")
def _step(state, fpar, ipar, s_grid, seg_data, node_box, node_right, node_segments,
          node_capsule, grid_f, grid_i, out, views):
    """One controller step: thrust (4.11) and body rates (4.18) for ``state``.

    The body of :func:`quad_step` (a named curve) and :func:`quad_step_tape` (a formula curve,
    spline or compiled :class:`~vfnav.curves.Parametric`), inlined into each.

    Parameters
    ----------
    state : numpy.ndarray, shape (16,)
        ``t``, position, velocity and the rotation matrix (row-major).
    fpar, ipar : numpy.ndarray
        Float and int parameters (:class:`QuadKernel`).
    s_grid : numpy.ndarray
        Parameters of the dense polyline's vertices.
    seg_data, node_box, node_right, node_segments, node_capsule, grid_f, grid_i : ndarray
        The dense polyline's segment index (:class:`vfnav.curves._segments.SegmentIndex`).
    out : numpy.ndarray, shape (53,)
        The command and the field record (layout ``_O_*``).
    views : function
        :func:`~vfnav.curves._kernels.no_tape` or :func:`~vfnav.curves._kernels.tape_views`,
        named as a global by each caller (a function passed at run time would keep numba from
        caching them).

    Returns
    -------
    int
        0, or 1 (nothing computed) when the state holds a NaN or an infinity.
    """
    for i in range(state.shape[0]):
        if not np.isfinite(state[i]):
            return 1
    code = ipar[_I_CURVE]
    gcode = ipar[_I_GAIN]
    prm = fpar[_F_CURVE:]
    s0 = fpar[_F_S0]
    span = fpar[_F_SPAN]
    ds = fpar[_F_DS]
    sign = fpar[_F_SIGN]
    gparam = fpar[_F_GAIN]
    speed = fpar[_F_SPEED]
    p = state[1:4]
    v = state[4:7]
    R = state[7:16].reshape((3, 3))
    z_b = np.empty(3)
    for i in range(3):
        z_b[i] = R[i, 2]
    tape = views(code, prm)
    # 1-2. Global closest point, the field and its Jacobian.
    s, unique = closest_global(p, code, prm, s0, span, ds, s_grid, seg_data, node_box,
                               node_right, node_segments, node_capsule, ipar[_I_DEPTH],
                               grid_f, grid_i, _DIM_TAG,
                               fpar[_F_RTOL], fpar[_F_ATOL], fpar[_F_URTOL], fpar[_F_DATOL],
                               ipar[_I_NCAND], tape)
    buf = np.empty((3, 3))
    vec = out[_O_VEC:_O_VEC + 3]
    tan = np.empty(3)
    vel = out[_O_VEL:_O_VEL + 3]
    J = np.empty((3, 3))
    _field_at(p, s, code, prm, s0, span, sign, gcode, gparam, speed, buf, vec, tan, vel, J,
              tape)
    if not unique:       # several closest points: no feed-forward (VectorField.jacobian)
        for i in range(3):
            for j in range(3):
                J[i, j] = 0.0
    out[_O_G] = static_parts(vec, tan, sign, gcode, gparam, speed, out[_O_CONV:_O_CONV + 3],
                             out[_O_TRAV:_O_TRAV + 3])
    d2 = 0.0
    for i in range(3):
        d2 += vec[i] * vec[i]
        out[_O_POINT + i] = buf[0, i]
        out[_O_TAN + i] = sign * tan[i]
    out[_O_D] = math.sqrt(d2)
    out[_O_S] = s
    out[_O_UNIQUE] = 1.0 if unique else 0.0
    # 3. References and thrust.
    zero = np.zeros(3)      # dPhi/dt of a static curve
    R_r = np.empty((3, 3))
    psi, a_d, a_r = _attitude(v, vel, J, zero, fpar, ipar[_I_HEADING], z_b, R_r)
    thrust, acc = _thrust(fpar[_F_MASS], fpar[_F_G], fpar[_F_KD], z_b, a_r, v, fpar, out)
    # 4. dR_r/dt by a central difference along the predicted motion, on the branch of s*.
    h = fpar[_F_STEP]
    R_pm = np.empty((2, 3, 3))
    Pk = np.empty(3)
    Vk = np.empty(3)
    velk = np.empty(3)
    veck = np.empty(3)
    Jk = np.empty((3, 3))
    for side in range(2):
        _predicted(p, v, acc, h, side, Pk, Vk)
        sk = closest_near(Pk, s, code, prm, s0, span, ds, fpar[_F_WINDOW], tape)
        _field_at(Pk, sk, code, prm, s0, span, sign, gcode, gparam, speed, buf, veck, tan, velk,
                  Jk, tape)
        _attitude(Vk, velk, Jk, zero, fpar, ipar[_I_HEADING], z_b, R_pm[side])
    _rates(R, R_r, R_pm, h, fpar, thrust, psi, a_d, a_r, out)
    return 0


@njit(cache=True)
def quad_step(state, fpar, ipar, s_grid, seg_data, node_box, node_right, node_segments,
              node_capsule, grid_f, grid_i, out):
    """One controller step on a static closed named curve (:func:`_step`, whose parameters
    these are; returns 0, or 1 for a state with a NaN or an infinity)."""
    return _step(state, fpar, ipar, s_grid, seg_data, node_box, node_right, node_segments,
                 node_capsule, grid_f, grid_i, out, no_tape)


@njit(cache=True)
def quad_step_tape(state, fpar, ipar, s_grid, seg_data, node_box, node_right, node_segments,
                   node_capsule, grid_f, grid_i, out):
    """:func:`quad_step` on a static closed formula curve (:class:`~vfnav.curves.Expression`),
    closed spline or compiled :class:`~vfnav.curves.Parametric`: the tape interpreter's
    arguments (:func:`~vfnav.curves._kernels.tape_views`) go to every curve evaluation."""
    return _step(state, fpar, ipar, s_grid, seg_data, node_box, node_right, node_segments,
                 node_capsule, grid_f, grid_i, out, tape_views)


@njit(cache=True)
def _at_time(prm, t):
    """A copy of the packed parameters of a time-varying formula at time ``t``."""
    out = prm.copy()
    out[TV_T] = t
    return out


@njit(cache=True)
def _tv_field_at(q, s, t, fpar, ipar, rec, J, dphi):
    """:func:`vfnav.field._kernels.tv_field` at time ``t`` with its Jacobian and dPhi/dt;
    returns ``speed_ok``."""
    prm = fpar[_F_CURVE:]
    ht = fpar[_F_HT] * max(1.0, abs(t))
    return tv_field(q, s, ipar[_I_CURVE], _at_time(prm, t), _at_time(prm, t + ht),
                    _at_time(prm, t - ht), fpar[_F_S0], fpar[_F_SPAN], fpar[_F_HS], ht,
                    fpar[_F_SIGN], ipar[_I_GAIN], fpar[_F_GAIN], fpar[_F_SPEED],
                    np.bool_(True), rec, J, dphi)   # (not a literal: tv_rows' specialization)


@njit(cache=True)
def quad_step_tv(state, fpar, ipar, s_grid, index, out):
    """:func:`quad_step` for a closed time-varying named curve (:func:`tv_index`'s ``index``
    at the state's time): the field with its feed-forward (3.26)-(3.30), dPhi/dt in a_d (4.3),
    the predicted states at ``t +- h`` on their own times.

    Returns
    -------
    int
        0; 1 when the state holds a NaN or an infinity; 2 for a strict field where
        ``||Phi_T|| >= v_r`` (the numpy path raises its error).
    """
    for i in range(state.shape[0]):
        if not np.isfinite(state[i]):
            return 1
    seg_data, node_box, node_right, node_segments, node_capsule, depth, sagitta = index
    code = ipar[_I_CURVE]
    t = state[0]
    prm = _at_time(fpar[_F_CURVE:], t)
    s0 = fpar[_F_S0]
    span = fpar[_F_SPAN]
    ds = fpar[_F_DS]
    strict = ipar[_I_STRICT] != 0
    p = state[1:4]
    v = state[4:7]
    R = state[7:16].reshape((3, 3))
    z_b = np.empty(3)
    for i in range(3):
        z_b[i] = R[i, 2]
    # 1-2. Global closest point at t (Curve._candidate_atol of the chord error at t), the
    # field, its Jacobian and dPhi/dt.
    atol = 2.0 * fpar[_F_SAFETY] * sagitta + fpar[_F_DATOL]
    no_grid_f = np.empty(0)
    no_grid_i = np.empty(0, dtype=np.int64)
    s, unique = closest_global(p, code, prm, s0, span, ds, s_grid, seg_data, node_box,
                               node_right, node_segments, node_capsule, depth,
                               no_grid_f, no_grid_i, _DIM_TAG,
                               fpar[_F_RTOL], atol, fpar[_F_URTOL], fpar[_F_DATOL],
                               ipar[_I_NCAND], None)
    rec = np.empty(TV_SIZE)
    J = np.empty((3, 3))
    dphi = np.empty(3)
    ok = _tv_field_at(p, s, t, fpar, ipar, rec, J, dphi)
    if strict and not ok:
        return 2
    if not unique:       # several closest points: no derivatives (VectorField._derivs)
        for i in range(3):
            dphi[i] = 0.0
            for j in range(3):
                J[i, j] = 0.0
    d2 = 0.0
    for i in range(3):
        vv = rec[TV_VEC + i]
        d2 += vv * vv
        out[_O_VEC + i] = vv
        out[_O_VEL + i] = rec[TV_VEL + i]
        out[_O_TAN + i] = rec[TV_TAN + i]
        out[_O_CONV + i] = rec[TV_CONV + i]
        out[_O_TRAV + i] = rec[TV_TRAV + i]
        out[_O_FF + i] = rec[TV_FF + i]
    buf = np.empty((1, 3))
    _derivatives(code, s, prm, None, np.int64(0), buf)     # the closest point r(s*)
    for i in range(3):
        out[_O_POINT + i] = buf[0, i]
    out[_O_D] = math.sqrt(d2)
    out[_O_S] = s
    out[_O_G] = rec[TV_G]
    out[_O_ETA] = rec[TV_ETA]
    out[_O_SOK] = 1.0 if ok else 0.0
    out[_O_UNIQUE] = 1.0 if unique else 0.0
    vel = out[_O_VEL:_O_VEL + 3]
    # 3. References and thrust.
    R_r = np.empty((3, 3))
    psi, a_d, a_r = _attitude(v, vel, J, dphi, fpar, ipar[_I_HEADING], z_b, R_r)
    thrust, acc = _thrust(fpar[_F_MASS], fpar[_F_G], fpar[_F_KD], z_b, a_r, v, fpar, out)
    # 4. dR_r/dt along the predicted motion, each predicted state at its own time.
    h = fpar[_F_STEP]
    R_pm = np.empty((2, 3, 3))
    Pk = np.empty(3)
    Vk = np.empty(3)
    Jk = np.empty((3, 3))
    dphik = np.empty(3)
    reck = np.empty(TV_SIZE)
    for side in range(2):
        tk = t + h if side == 0 else t - h
        _predicted(p, v, acc, h, side, Pk, Vk)
        sk = closest_near(Pk, s, code, _at_time(fpar[_F_CURVE:], tk), s0, span, ds,
                          fpar[_F_WINDOW], None)
        okk = _tv_field_at(Pk, sk, tk, fpar, ipar, reck, Jk, dphik)
        if strict and not okk:
            return 2
        _attitude(Vk, reck[TV_VEL:TV_VEL + 3], Jk, dphik, fpar, ipar[_I_HEADING], z_b,
                  R_pm[side])
    _rates(R, R_r, R_pm, h, fpar, thrust, psi, a_d, a_r, out)
    return 0


@njit(cache=True)
def quad_steps_tv(states, fpar, ipar, s_grid, out, status):
    """:func:`quad_step_tv` for each row of ``states`` (K, 16), all at the time of the first
    row: the index of the curve at that time is built once."""
    if states.shape[0] == 0:
        return
    prm = _at_time(fpar[_F_CURVE:], states[0, 0])
    index = tv_index(ipar[_I_CURVE], prm, s_grid, fpar[_F_SPAN], ipar[_I_LEAF])
    for k in range(states.shape[0]):
        status[k] = quad_step_tv(states[k], fpar, ipar, s_grid, index, out[k])


@njit(cache=True, nogil=True)
def quad_steps(states, fpar, ipar, s_grid, seg_data, node_box, node_right, node_segments,
               node_capsule, grid_f, grid_i, out, status):
    """:func:`quad_step` for each row of ``states`` (K, 16) into ``out`` (K, 48); ``status``
    (K,) gets each row's return value. Rows are independent: :meth:`QuadKernel.step_batch`
    runs blocks of them on threads (the kernel releases the GIL)."""
    for k in range(states.shape[0]):
        status[k] = quad_step(states[k], fpar, ipar, s_grid, seg_data, node_box, node_right,
                              node_segments, node_capsule, grid_f, grid_i, out[k])


@njit(cache=True, nogil=True)
def quad_steps_tape(states, fpar, ipar, s_grid, seg_data, node_box, node_right, node_segments,
                    node_capsule, grid_f, grid_i, out, status):
    """:func:`quad_steps` with :func:`quad_step_tape` (a formula curve)."""
    for k in range(states.shape[0]):
        status[k] = quad_step_tape(states[k], fpar, ipar, s_grid, seg_data, node_box,
                                   node_right, node_segments, node_capsule, grid_f, grid_i,
                                   out[k])


class QuadKernel:
    """A :class:`vfnav.control.Quadcopter` packed for :func:`quad_step`.

    Parameters
    ----------
    ctrl : Quadcopter
        A controller in a configuration the kernel covers (see :func:`quad_kernel`).
    heading_mode : int
        :data:`HEADING_FIXED` or :data:`HEADING_FIELD`.
    psi : float
        The fixed heading, rad (ignored for :data:`HEADING_FIELD`).
    constants : dict
        The controller's numerical constants: ``step`` (of the central difference, s),
        ``free_fall``, ``degenerate`` and ``vertical`` (see
        :mod:`vfnav.control.quadcopter`).
    """

    def __init__(self, ctrl: Any, heading_mode: int, psi: float, constants: dict) -> None:
        field = ctrl.field
        curve = field.curve
        #: Whether the curve is time-varying (:func:`quad_step_tv`, its index built per time).
        self.time_varying = covers_tv(curve)
        if self.time_varying:
            code, values = curve.formula
            values = pack_named_tv(code, values)
            s_grid = np.ascontiguousarray(curve.parameter_grid(curve.samples), dtype=np.float64)
            s0, s1 = curve.interval
            # Curve.closest's constants (the candidate atol follows the chord error at t).
            floats = np.array([s0, s1 - s0, curve.grid_step(len(s_grid)), _CANDIDATE_RTOL,
                               np.nan, DEFAULT_UNIQUE_RTOL,
                               _DISTANCE_ATOL * max(1.0, curve.extent)])
            n_candidates, depth = _KERNEL_CANDIDATES, 0
        else:
            setup = search_setup(curve)   # NotCompiledError for a callable numba cannot compile
            values, index = setup.values, setup.index
            floats, code, n_candidates, depth = (setup.floats(), setup.code,
                                                 setup.n_candidates, index.depth)
        #: Whether the curve is a formula curve, spline or user's callable
        #: (:func:`quad_step_tape`) rather than a named curve.
        self.formula = not self.time_varying and not covers(curve)
        # A user's callable is compiled in each process: an unpickled kernel packs its own.
        self._callable = curve if code == FORMULA_CALLABLE else None
        fpar = np.zeros(_F_CURVE + len(values))
        fpar[_F_S0:_F_DATOL + 1] = floats
        fpar[_F_WINDOW] = 2.0 * curve.grid_step(curve.samples)   # closest_near's default
        fpar[_F_SIGN] = -1.0 if field.reverse else 1.0
        fpar[_F_GAIN] = field.gain.kernel[1]
        fpar[_F_SPEED] = field.speed
        fpar[_F_MASS] = ctrl.mass
        fpar[_F_KV] = ctrl.k_v
        fpar[_F_KBETA] = ctrl.k_beta
        fpar[_F_KD] = ctrl._k_d
        fpar[_F_G] = ctrl.g
        fpar[_F_TMAX] = np.inf if ctrl.thrust_max is None else ctrl.thrust_max
        fpar[_F_TMIN] = ctrl.thrust_min
        fpar[_F_RMAX:_F_RMAX + 3] = np.inf if ctrl.rate_max is None else ctrl.rate_max
        fpar[_F_PSI] = psi
        fpar[_F_STEP] = constants["step"]
        fpar[_F_FREE_FALL] = constants["free_fall"]
        fpar[_F_DEGENERATE] = constants["degenerate"]
        fpar[_F_VERTICAL] = constants["vertical"]
        fpar[_F_SAFETY] = _SAGITTA_SAFETY
        fpar[_F_HS] = _FD_PARAM * float(curve.interval[1] - curve.interval[0])
        fpar[_F_HT] = _FD_TIME
        fpar[_F_CURVE:] = values
        ipar = np.zeros(_I_SIZE, dtype=np.int64)
        ipar[_I_CURVE] = code
        ipar[_I_GAIN] = field.gain.kernel[0]
        ipar[_I_HEADING] = heading_mode
        ipar[_I_DEPTH] = depth
        ipar[_I_NCAND] = n_candidates
        ipar[_I_LEAF] = DEFAULT_LEAF_SIZE
        ipar[_I_STRICT] = 1 if field.strict else 0
        self.fpar, self.ipar = fpar, ipar
        #: Read-only constant parts of the field record of a static curve.
        self.constants = {"feedforward": np.zeros(3), "eta": np.array(field.speed),
                          "choice": np.array(0), "true": np.array(True),
                          "false": np.array(False)}
        for a in self.constants.values():
            a.flags.writeable = False
        if self.time_varying:
            self.arrays = (s_grid,)
        else:
            self.arrays = (setup.s_grid, index.seg_data, index.node_box, index.node_right,
                           index.node_segments, index.node_capsule, index.grid_f, index.grid_i)

    #: Where each output lies in the array that :meth:`step` returns.
    layout = LAYOUT

    def __setstate__(self, state: dict) -> None:
        """A copy or unpickled kernel: a named formula's callback address is this process's
        (:func:`vfnav.curves._kernels.pack_named`), not the one it was packed in."""
        self.__dict__.update(state)
        code = int(self.ipar[_I_CURVE])
        if 0 <= code < FORMULA_TAPE or self.time_varying:
            self.fpar = self.fpar.copy()
            self.fpar[_F_CURVE] = float(formula_address(code))
        elif self._callable is not None:     # the callback compiled again, in this process
            self.fpar = self.fpar.copy()
            self.fpar[_F_CURVE:] = search_setup(self._callable).values

    def step(self, t: float, p: np.ndarray, v: np.ndarray, R: np.ndarray) -> np.ndarray:
        """Run :func:`quad_step` on one checked state.

        Parameters
        ----------
        t : float
            Time, s.
        p, v : numpy.ndarray, shape (3,)
            Position (m) and velocity (m/s), world frame.
        R : numpy.ndarray, shape (3, 3)
            Attitude, body to world.

        Returns
        -------
        numpy.ndarray, shape (48,) or None
            The command and the field record (layout :data:`LAYOUT`); None when the state is
            not finite.
        """
        state = np.empty(16)
        state[0] = t
        state[1:4] = p
        state[4:7] = v
        state[7:16] = R.reshape(9)
        out = np.empty(_O_SIZE)
        if self.time_varying:
            status = np.empty(1, dtype=np.int64)
            quad_steps_tv(state[None], self.fpar, self.ipar, self.arrays[0], out[None], status)
            return None if status[0] else out
        step = quad_step_tape if self.formula else quad_step
        if step(state, self.fpar, self.ipar, *self.arrays, out):
            return None
        return out


    def step_batch(self, t: float, X: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Run :func:`quad_step` on K checked states at one time.

        Parameters
        ----------
        t : float
            Time, s.
        X : numpy.ndarray, shape (K, 15)
            Quadcopter states ``[p, v, R row-major]``.

        Returns
        -------
        out : numpy.ndarray, shape (K, 48)
            Command and field record per state (layout ``_O_*``).
        bad : numpy.ndarray of bool, shape (K,)
            Rows the kernel refused (a NaN or an infinity in the state).
        """
        K = X.shape[0]
        states = np.empty((K, 16))
        states[:, 0] = t
        states[:, 1:] = X
        out = np.empty((K, _O_SIZE))
        status = np.empty(K, dtype=np.int64)
        fpar, ipar, arrays = self.fpar, self.ipar, self.arrays
        if self.time_varying:    # one index at t for every row, on this thread
            quad_steps_tv(states, fpar, ipar, arrays[0], out, status)
            return out, status != 0

        steps = quad_steps_tape if self.formula else quad_steps

        def block(r0: int, r1: int) -> int:
            steps(states[r0:r1], fpar, ipar, *arrays, out[r0:r1], status[r0:r1])
            return 0

        run_rows(block, K, _MIN_BLOCK)
        return out, status != 0


def field_kind(field: Any) -> str | None:
    """``"static"`` or ``"tv"`` when the kernel covers ``field`` (:func:`quad_step` or
    :func:`quad_step_tv`), None when the controller takes the numpy path on it: the field part
    of :func:`quad_kernel`'s conditions."""
    from ..field import VectorField
    from ..field.gains import Gain

    if type(field) is not VectorField:
        return None
    curve = field.curve
    if not (covers(curve, tape=True) or covers_tv(curve)) or curve.dim != 3:
        return None
    if curve.time_varying and field.backend != "compiled":
        return None      # the field's own compiled queries do not cover it (a singular set)
    if not isinstance(field.gain, Gain) or field.gain.kernel is None:
        return None
    return "tv" if curve.time_varying else "static"


def quad_kernel(ctrl: Any, heading: Any, constants: dict) -> QuadKernel | None:
    """The compiled step of ``ctrl`` when the kernel covers its configuration, else None.

    Covered: ``ctrl.field`` a :class:`vfnav.VectorField` (not a subclass) of a
    closed curve of dimension 3 with a compiled formula: a named curve
    (:func:`vfnav.curves.named`: the static ones, :func:`quad_step`, and the time-varying
    saddle (5.6), :func:`quad_step_tv`), or a static formula curve
    (:class:`vfnav.curves.Expression`), spline or :class:`vfnav.curves.Parametric` whose
    callables numba compiles (:func:`quad_step_tape`); a built-in gain
    (:attr:`vfnav.gains.Gain.kernel`); linear drag ``k_d``; a fixed heading or ``"field"``;
    the global closest point (no ``local_search``). Anything else (a polyline, an open or
    time-varying user's curve, a user's gain, drag or heading callable, the navigation field,
    local search) takes the numpy path.

    Parameters
    ----------
    ctrl : Quadcopter
        The controller.
    heading : float, str or callable
        The heading argument it was built with.
    constants : dict
        See :class:`QuadKernel`.

    Returns
    -------
    QuadKernel or None
        The packed kernel, or None for the numpy path.
    """
    if field_kind(ctrl.field) is None or ctrl.guidance.local_search or ctrl._k_d is None:
        return None
    if isinstance(heading, str):
        mode, psi = HEADING_FIELD, 0.0
    elif callable(heading):
        return None
    else:
        mode, psi = HEADING_FIXED, float(heading)
    try:
        return QuadKernel(ctrl, mode, psi, constants)
    except NotCompiledError:   # a user's callable numba cannot compile (it has warned once)
        return None


# ------------------------------------------------------------- compiling ahead (cold cache)
# On a cold cache a run of quad_step on a named static curve compiles in two processes
# (vfnav._ahead): a child compiles the closest-point search and the named curves' batch field
# kernel (the field arrows of the figures and the log) while this process builds the curve's
# index and compiles the step's other parts; quad_step itself then compiles last, linking what
# the cache holds. The argument types are those quad_step passes (test_compile_ahead checks
# them against a real cold compile).

_F1, _F2, _F3 = types.float64[::1], types.float64[:, ::1], types.float64[:, :, ::1]
_I1, _I2 = types.int64[::1], types.int64[:, ::1]
_f, _i = types.float64, types.int64

#: :func:`closest_global` as :func:`quad_step` calls it (the dimension tag a literal tuple).
SEARCH_SIG = (_F1, _i, _F1, _f, _f, _f, _F1, _F2, _F2, _I1, _I2, _F2, _i, _F1, _I1,
              types.UniTuple(types.IntegerLiteral(0), 3), _f, _f, _f, _f, _i, types.none)

#: The other functions :func:`quad_step` calls, with the argument types it passes.
STEP_PARTS = (
    (_field_at, (_F1, _f, _i, _F1, _f, _f, _f, _i, _f, _f, _F2, _F1, _F1, _F1, _F2, types.none)),
    (static_parts, (_F1, _F1, _f, _i, _f, _f, _F1, _F1)),
    (_attitude, (_F1, _F1, _F2, _F1, _F1, _i, _F1, _F2)),
    (_thrust, (_f, _f, _f, _F1, _F1, _F1, _F1, _F1)),
    (_predicted, (_F1, _F1, _F1, _f, _i, _F1, _F1)),
    (closest_near, (_F1, _f, _i, _F1, _f, _f, _f, _f, types.none)),
    (_rates, (_F2, _F2, _F3, _f, _F1, _f, _f, _F1, _F1, _F1)),
)


def search_compiled() -> bool:
    """Whether numba's cache already holds the search of :func:`quad_step` (then nothing is
    compiled ahead)."""
    from .._ahead import is_cached

    return is_cached(closest_global, SEARCH_SIG)


def search_share() -> list[tuple[str, Any]]:
    """The child's share (``vfnav._ahead`` ``quad-named-search``): the search (label
    ``"search"``, which :func:`quad_step` needs), then the named curves' batch field kernel of
    dimension 3 (``"field-batch"``, the figures' and the log's field arrows after the run; it
    calls the same search)."""
    from ..field._fast import _kernel

    return [("search", lambda: closest_global.compile(SEARCH_SIG)),
            ("field-batch", lambda: _kernel("named", 3, "serial"))]


def compile_step_share(fields: list[Any]) -> None:
    """This process's share: the closest-point indexes of the curves of ``fields`` (built on a
    step's first search otherwise; building compiles the index kernels), then
    :data:`STEP_PARTS`."""
    for field in fields:
        search_setup(field.curve)
    for fn, sig in STEP_PARTS:
        fn.compile(sig)
