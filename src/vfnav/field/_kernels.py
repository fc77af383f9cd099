"""Compiled pieces of the field (3.30) for one point, shared by the compiled fast paths.

The numpy implementation in :mod:`vfnav.field._field` works on batches and keeps every
intermediate for the record and the derivatives. The kernels here compute the same quantities
for one point with scalars only, in the same order of operations, so that the compiled paths
(the polyline and named-curve fields of :mod:`vfnav.field._fast`, the quadcopter step) agree
with it to a few ulps. The gain formulas are the very functions of :mod:`vfnav.field.gains`,
compiled.
"""

from __future__ import annotations

import math

import numpy as np

from .._jit import njit
from ..curves._kernels import _derivatives, wrap_closed
from .gains import (
    GAIN_ATAN,
    GAIN_RATIONAL,
    atan_dG,
    atan_G,
    rational_dG,
    rational_G,
    reach_dG,
    reach_G,
)

__all__ = ["gain_value", "gain_slope", "static_coefficients", "static_phi", "static_parts",
           "static_jacobian", "named_field", "FOCAL_RTOL"]

#: ``|r'|^2 Omega`` (3.16) within this fraction of ``|r'|^2 + |r''.D|`` of zero is zero to
#: rounding: the point is a centre of curvature of its closest point (ds*/dx unbounded), where
#: the Jacobian is 0 (compiled and numpy paths alike).
FOCAL_RTOL = 1e-12

_atan_G = njit(cache=True)(atan_G)
_atan_dG = njit(cache=True)(atan_dG)
_rational_G = njit(cache=True)(rational_G)
_rational_dG = njit(cache=True)(rational_dG)
_reach_G = njit(cache=True)(reach_G)
_reach_dG = njit(cache=True)(reach_dG)


@njit(cache=True)
def gain_value(code, param, D):
    """``G(D)`` of the built-in gain ``(code, param)`` (:attr:`vfnav.gains.Gain.kernel`)."""
    if code == GAIN_ATAN:
        return _atan_G(D, param)
    if code == GAIN_RATIONAL:
        return _rational_G(D, param)
    return _reach_G(D, param)


@njit(cache=True)
def gain_slope(code, param, D):
    """``dG/dD`` of the built-in gain ``(code, param)``."""
    if code == GAIN_ATAN:
        return _atan_dG(D, param)
    if code == GAIN_RATIONAL:
        return _rational_dG(D, param)
    return _reach_dG(D, param)


@njit(cache=True, error_model="numpy", inline="always")
def static_coefficients(vec, tangent, sign, code, param, speed, weight, at_final, nhat):
    """The scalars of the field (3.30) of a static curve at one point.

    ``Phi = -c_conv grad D + c_trav T*`` with ``grad D = D / ||D||`` (3.19, zero on the
    curve), ``T* = sign * tangent``, ``c_conv = v_r G / ||Phi_S||`` and
    ``c_trav = v_r w H / ||Phi_S||``, ``Phi_S = -G grad D + H T*`` ((3.24), (3.25), and
    ``eta = v_r`` from (3.29) with ``Phi_T = 0``). ``weight`` is the stop ramp ``w`` of an open
    curve (1 elsewhere); at the final end of an open curve (``at_final``) ``Phi_S`` is not
    normalized.

    Parameters
    ----------
    vec : numpy.ndarray, shape (n,)
        Distance vector ``D = x - r(s*)``.
    tangent : numpy.ndarray, shape (n,)
        Unit tangent at the closest point, in the direction of increasing ``s``.
    sign : float
        ``+1``, or ``-1`` for a field that travels towards decreasing ``s``.
    code, param : int, float
        The gain (:attr:`vfnav.gains.Gain.kernel`).
    speed : float
        ``v_r``.
    weight : float
        Stop-ramp weight ``w`` of the traversal part.
    at_final : bool
        Whether the closest point is the final end of an open curve.
    nhat : numpy.ndarray, shape (n,)
        Receives ``grad D``.

    Returns
    -------
    tuple of float
        ``(D, G, c_conv, c_trav)``.
    """
    n = vec.shape[0]
    d2 = 0.0
    for a in range(n):
        d2 += vec[a] * vec[a]
    D = math.sqrt(d2)
    G = gain_value(code, param, D)
    H = math.sqrt(max(1.0 - G * G, 0.0))
    r2 = 0.0
    for a in range(n):
        nh = vec[a] / D if D > 0.0 else 0.0
        nhat[a] = nh
        r = -G * nh + H * (sign * tangent[a])
        r2 += r * r
    nrm = 1.0 if at_final else math.sqrt(r2)
    if not nrm > 0.0:
        nrm = 1.0
    return D, G, (speed * G) / nrm, (speed * (H * weight)) / nrm


@njit(cache=True, error_model="numpy", inline="always")
def static_phi(vec, tangent, sign, code, param, speed, weight, at_final, out):
    """The field (3.30) of a static curve at one point into ``out``
    (:func:`static_coefficients`); returns ``G``.

    Parameters
    ----------
    vec, tangent, sign, code, param, speed, weight, at_final
        As :func:`static_coefficients`.
    out : numpy.ndarray, shape (n,)
        The velocity.
    """
    D, G, c_conv, c_trav = static_coefficients(vec, tangent, sign, code, param, speed, weight,
                                               at_final, out)
    for a in range(vec.shape[0]):
        out[a] = -c_conv * out[a] + c_trav * (sign * tangent[a])
    return G


@njit(cache=True, error_model="numpy")
def named_field(q, s, code, prm, s0, span, sign, gcode, gparam, speed, buf, vec, tan, vel,
                tape=None):
    """The field (3.30) of a static compiled curve at ``q`` with its closest parameter ``s``.

    The curve is a formula code and its parameters
    (:func:`vfnav.curves._kernels.curve_derivatives`): a named curve, or a formula curve's
    packed tape with its views ``tape`` (:func:`vfnav.curves._kernels.tape_views`; None
    compiles the named formulas only).

    ``buf`` (3 rows) receives ``r, r', r''`` at ``s``; ``vec`` the distance vector ``D``,
    ``tan`` the unit tangent ``r' / |r'|`` in the direction of increasing ``s``, ``vel`` the
    velocity (:func:`static_phi`: gain ``(gcode, gparam)``, ``v_r = speed``). The operations
    are those of the numpy path. Returns ``G``.
    """
    _derivatives(code, wrap_closed(s, s0, span), prm, tape, np.int64(2), buf)
    sp2 = 0.0
    for i in range(q.shape[0]):
        vec[i] = q[i] - buf[0, i]
        sp2 += buf[1, i] * buf[1, i]
    sp = math.sqrt(sp2)
    for i in range(q.shape[0]):
        tan[i] = buf[1, i] / sp
    return static_phi(vec, tan, sign, gcode, gparam, speed, 1.0, False, vel)


@njit(cache=True)
def static_parts(vec, tangent, sign, code, param, speed, conv, trav):
    """The convergent and traversal parts of (3.30) of a static closed curve at one point.

    ``conv = -c_conv grad D`` ((3.24) scaled) and ``trav = c_trav T*`` ((3.25) scaled) of
    :func:`static_coefficients`, the record's ``convergent`` and ``traversal``; their sum is
    the velocity of :func:`static_phi`. Returns ``G``.

    Parameters
    ----------
    vec, tangent, sign, code, param, speed
        As :func:`static_coefficients`.
    conv, trav : numpy.ndarray, shape (n,)
        The two parts.
    """
    D, G, c_conv, c_trav = static_coefficients(vec, tangent, sign, code, param, speed, 1.0,
                                               False, conv)
    for a in range(vec.shape[0]):
        conv[a] = -c_conv * conv[a]
        trav[a] = c_trav * (sign * tangent[a])
    return G


@njit(cache=True)
def static_jacobian(vec, d1, d2, sign, code, param, speed, J):
    """Closed-form Jacobian ``dPhi/dx`` of (3.30) for a static closed curve, at one point.

    Lemma 3 in any regular parameter: ``ds*/dx = r' / (|r'|^2 - r''.D)`` ((3.15)-(3.16)),
    ``dD/dx = I - r' ds*/dx`` (3.18), ``dT*/dx`` from ``r''``, and the product rule through
    ``-G grad D + H T*`` normalized (the numpy ``VectorField._analytic``, same operations).

    Parameters
    ----------
    vec : numpy.ndarray, shape (n,)
        Distance vector ``D = x - r(s*)``.
    d1, d2 : numpy.ndarray, shape (n,)
        ``r'(s*)`` and ``r''(s*)``.
    sign : float
        ``+1``, or ``-1`` for a field that travels towards decreasing ``s``.
    code, param : int, float
        The gain (:attr:`vfnav.gains.Gain.kernel`).
    speed : float
        ``v_r`` (``eta`` of a static curve).
    J : numpy.ndarray, shape (n, n)
        ``J[i, j] = dPhi_i / dx_j``, 1/s.
    """
    n = vec.shape[0]
    sp2 = 0.0
    dd2 = 0.0
    d2v = 0.0
    for a in range(n):
        sp2 += d1[a] * d1[a]
        dd2 += vec[a] * vec[a]
        d2v += d2[a] * vec[a]
    sp = math.sqrt(sp2)
    D = math.sqrt(dd2)
    pos = D > 0.0
    Dsafe = D if pos else 1.0
    G = gain_value(code, param, D)
    H = math.sqrt(max(1.0 - G * G, 0.0))
    r2 = 0.0
    d2T = 0.0
    for a in range(n):
        r = -G * (vec[a] / Dsafe) + H * (sign * (d1[a] / sp))
        r2 += r * r
        d2T += d2[a] * (d1[a] / sp)
    nrm = math.sqrt(r2)
    if not nrm > 0.0:
        nrm = 1.0
    omega = sp * sp - d2v                                   # |r'|^2 Omega (3.16)
    if abs(omega) <= FOCAL_RTOL * (sp * sp + abs(d2v)):
        # a centre of curvature of the closest point: ds*/dx is unbounded, no derivative
        # (VectorField.jacobian gives 0 there too)
        for i in range(n):
            for j in range(n):
                J[i, j] = 0.0
        return
    G_D = gain_slope(code, param, D)
    g_over_d = G / Dsafe if pos else gain_slope(code, param, 0.0)
    for j in range(n):
        ds_j = d1[j] / omega                                # (3.15) in any parameter
        dD = 0.0
        for i in range(n):
            dD += (vec[i] / Dsafe) * ((1.0 if i == j else 0.0) - d1[i] * ds_j)   # (3.18)
        dG = G_D * dD
        dH = -(G / H) * dG if H > 0.0 else 0.0
        for i in range(n):
            T0_i = d1[i] / sp
            dDv = (1.0 if i == j else 0.0) - d1[i] * ds_j
            dC = -(g_over_d * dDv + (vec[i] / Dsafe) * (dG - g_over_d * dD))
            dT = (sign * (d2[i] - d2T * T0_i) / sp) * ds_j
            dTr = (sign * T0_i) * dH + H * dT
            J[i, j] = speed * ((dC + dTr) / nrm)
