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
from ..curves._kernels import _derivatives, time_derivatives, wrap_closed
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
           "static_jacobian", "named_field", "FOCAL_RTOL", "tv_field"]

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


#: Layout of the record of :func:`tv_field`: velocity, distance vector, tangent ``T*``,
#: convergent and traversal parts, feed-forward (3 each), then ``eta`` and ``G``.
(TV_VEL, TV_VEC, TV_TAN, TV_CONV, TV_TRAV, TV_FF, TV_ETA, TV_G, TV_SIZE) = (
    0, 3, 6, 9, 12, 15, 18, 19, 20)


@njit(cache=True, error_model="numpy")
def tv_field(q, s, code, prm, prm_tp, prm_tm, s0, span, hs, ht, sign, gcode, gparam, speed,
             want_d, rec, J, dphi):
    """The field (3.30) of a closed time-varying compiled curve at ``q``, with the closest
    parameter ``s`` (wrapped) at the time packed in ``prm`` (:func:`~vfnav.curves._kernels.
    pack_named_tv`), and with ``want_d`` its Jacobian and ``dPhi/dt``.

    The numpy ``VectorField._forward`` and ``VectorField._analytic`` of a closed smooth curve
    with a built-in gain, one point, the same operations: ``Phi = eta Phi_S + Phi_T`` with the
    feed-forward ``Phi_T = Pi_T dr/dt`` (3.26) and ``eta`` from (3.29) (``eta = 0`` and
    ``Phi_T`` scaled to ``v_r`` where ``||Phi_T|| >= v_r``); the derivatives by Lemma 3 in
    ``x`` and ``t`` (``ds*/dt = (d2r/dsdt . D - r' . dr/dt) / (|r'|^2 Omega)``), with
    ``d(dr/dt)/ds`` the central difference of step ``hs`` in ``s`` and ``d(dr/dt)/dt`` that of
    step ``ht`` in time (``prm_tp``, ``prm_tm``: ``prm`` at ``t + ht`` and ``t - ht``), as the
    numpy path takes them.

    Parameters
    ----------
    q : numpy.ndarray, shape (3,)
        Query point.
    s : float
        Closest parameter, wrapped.
    code : int
        Formula code of the curve.
    prm, prm_tp, prm_tm : numpy.ndarray
        The packed parameters at ``t``, ``t + ht`` and ``t - ht``.
    s0, span : float
        Start and length of the parameter interval.
    hs, ht : float
        Steps of the central differences in ``s`` and ``t``.
    sign : float
        ``+1``, or ``-1`` for a reversed field.
    gcode, gparam : int, float
        The built-in gain.
    speed : float
        ``v_r``.
    want_d : bool
        Whether to compute ``J`` and ``dphi``.
    rec : numpy.ndarray, shape (TV_SIZE,)
        The record (layout ``TV_*``).
    J : numpy.ndarray, shape (3, 3)
        ``dPhi/dx`` (with ``want_d``).
    dphi : numpy.ndarray, shape (3,)
        ``dPhi/dt`` (with ``want_d``).

    Returns
    -------
    bool
        ``speed_ok``: ``||Phi_T|| < v_r`` (Assumption 3).
    """
    n = 3
    buf = np.empty((3, n))
    tb = np.empty((2, n))
    _derivatives(code, s, prm, None, np.int64(2), buf)
    d1 = buf[1]
    d2 = buf[2]
    sp2 = 0.0
    for i in range(n):
        sp2 += d1[i] * d1[i]
    sp = math.sqrt(sp2)
    Dv = np.empty(n)
    T0 = np.empty(n)
    T = np.empty(n)
    nhat = np.empty(n)
    for i in range(n):
        Dv[i] = q[i] - buf[0, i]
        T0[i] = d1[i] / sp
        T[i] = sign * T0[i]
    dd2 = 0.0
    for i in range(n):
        dd2 += Dv[i] * Dv[i]
    D = math.sqrt(dd2)
    pos = D > 0.0
    Dsafe = D if pos else 1.0
    for i in range(n):
        nhat[i] = Dv[i] / Dsafe
    G = gain_value(gcode, gparam, D)
    H = math.sqrt(max(1.0 - G * G, 0.0))
    raw = np.empty(n)
    r2 = 0.0
    for i in range(n):
        raw[i] = -G * nhat[i] + H * T[i]
        r2 += raw[i] * raw[i]
    nrm = math.sqrt(r2)
    if not nrm > 0.0:
        nrm = 1.0
    phi_s = np.empty(n)
    for i in range(n):
        phi_s[i] = raw[i] / nrm
    # Feed-forward (3.26) and eta (3.29).
    time_derivatives(code, s, prm, np.int64(0), tb)
    rt = np.empty(n)
    for i in range(n):
        rt[i] = tb[0, i]
    rtT = 0.0
    for i in range(n):
        rtT += rt[i] * T[i]
    phi_t = np.empty(n)
    for i in range(n):
        phi_t[i] = rt[i] - rtT * T[i]
    b = 0.0
    c = 0.0
    for i in range(n):
        b += phi_s[i] * phi_t[i]
        c += phi_t[i] * phi_t[i]
    ft = math.sqrt(c)
    v = speed
    speed_ok = ft < v
    sq = math.sqrt(max(b * b + v * v - c, 0.0))
    eta = (v * v - c) / (b + sq) if b > 0.0 else sq - b      # (3.29) without cancellation
    if not speed_ok:
        eta = 0.0
    ft_safe = ft if ft > 0.0 else 1.0
    for i in range(n):
        ff = phi_t[i] if speed_ok else phi_t[i] * (v / ft_safe)
        conv = -((eta * G) / nrm) * nhat[i]
        trav = ((eta * H) / nrm) * T[i]
        rec[TV_VEC + i] = Dv[i]
        rec[TV_TAN + i] = T[i]
        rec[TV_CONV + i] = conv
        rec[TV_TRAV + i] = trav
        rec[TV_FF + i] = ff
        rec[TV_VEL + i] = (conv + trav) + ff
    rec[TV_ETA] = eta
    rec[TV_G] = G
    if not want_d:
        return speed_ok
    # Lemma 3 along the four variations x_0, x_1, x_2 and t (the last column).
    bend = 0.0
    for i in range(n):
        bend += d2[i] * Dv[i]
    omega = sp * sp - bend                                   # |r'|^2 Omega (3.16)
    focal = abs(omega) <= FOCAL_RTOL * (sp * sp + abs(bend))
    if focal:
        omega = 1.0
    # d(dr/dt)/ds by the central difference of the numpy path.
    m1 = np.empty(n)
    time_derivatives(code, wrap_closed(s + hs, s0, span), prm, np.int64(0), tb)
    for i in range(n):
        m1[i] = tb[0, i]
    time_derivatives(code, wrap_closed(s - hs, s0, span), prm, np.int64(0), tb)
    for i in range(n):
        m1[i] = (m1[i] - tb[0, i]) / (2 * hs)
    k_n = n + 1
    ds = np.empty(k_n)
    dDv = np.zeros((n, k_n))
    dT_extra = np.zeros((n, k_n))
    for j in range(n):
        ds[j] = d1[j] / omega                                # (3.15)
        dDv[j, j] = 1.0
    m1D = 0.0
    d1rt = 0.0
    m1T0 = 0.0
    for i in range(n):
        m1D += m1[i] * Dv[i]
        d1rt += d1[i] * rt[i]
        m1T0 += m1[i] * T0[i]
    ds[n] = (m1D - d1rt) / omega                             # ds*/dt
    for i in range(n):
        dDv[i, n] = -rt[i]
        dT_extra[i, n] = sign * (m1[i] - m1T0 * T0[i]) / sp
    for i in range(n):
        for k in range(k_n):
            dDv[i, k] -= d1[i] * ds[k]                       # (3.18), and -dx*/dt
    d2T0 = 0.0
    for i in range(n):
        d2T0 += d2[i] * T0[i]
    dT = np.empty((n, k_n))
    for i in range(n):
        dT_ds = sign * (d2[i] - d2T0 * T0[i]) / sp
        for k in range(k_n):
            dT[i, k] = dT_ds * ds[k] + dT_extra[i, k]
    dD = np.zeros(k_n)
    for k in range(k_n):
        for i in range(n):
            dD[k] += nhat[i] * dDv[i, k]
    G_D = gain_slope(gcode, gparam, D)
    g_over_d = G / Dsafe if pos else gain_slope(gcode, gparam, 0.0)
    Hsafe = H if H > 0.0 else 1.0
    dphi_s = np.empty((n, k_n))
    for k in range(k_n):
        dG = G_D * dD[k]
        dH = -(G / Hsafe) * dG if H > 0.0 else 0.0
        for i in range(n):
            dC = -(g_over_d * dDv[i, k] + nhat[i] * (dG - g_over_d * dD[k]))
            dTr = T[i] * dH + H * dT[i, k]
            dphi_s[i, k] = (dC + dTr) / nrm
    # d(dr/dt): along s* by m1, and at fixed s in time by the central difference of step ht.
    drt = np.empty((n, k_n))
    for i in range(n):
        for k in range(k_n):
            drt[i, k] = m1[i] * ds[k]
    time_derivatives(code, s, prm_tp, np.int64(0), tb)
    rt_p = np.empty(n)
    for i in range(n):
        rt_p[i] = tb[0, i]
    time_derivatives(code, s, prm_tm, np.int64(0), tb)
    for i in range(n):
        drt[i, n] += (rt_p[i] - tb[0, i]) / (2 * ht)
    dvel = np.empty((n, k_n))
    dphi_t = np.empty((n, k_n))
    for k in range(k_n):
        Tdrt = 0.0
        rtdT = 0.0
        for i in range(n):
            Tdrt += T[i] * drt[i, k]
            rtdT += rt[i] * dT[i, k]
        for i in range(n):
            dphi_t[i, k] = drt[i, k] - T[i] * Tdrt - T[i] * rtdT - rtT * dT[i, k]
        db = 0.0
        dc = 0.0
        for i in range(n):
            db += dphi_s[i, k] * phi_t[i]
        for i in range(n):
            db += phi_s[i] * dphi_t[i, k]
            dc += phi_t[i] * dphi_t[i, k]
        dc = 2.0 * dc
        sqs = sq if sq > 0.0 else 1.0
        deta = -db + (b * db - 0.5 * dc) / sqs
        if speed_ok:
            for i in range(n):
                dvel[i, k] = phi_s[i] * deta + eta * dphi_s[i, k] + dphi_t[i, k]
        else:    # best effort: Phi = v_r Phi_T / ||Phi_T||
            udp = 0.0
            for i in range(n):
                udp += (phi_t[i] / ft_safe) * dphi_t[i, k]
            for i in range(n):
                dvel[i, k] = (v / ft_safe) * (dphi_t[i, k] - (phi_t[i] / ft_safe) * udp)
    for i in range(n):
        for j in range(n):
            J[i, j] = 0.0 if focal else dvel[i, j]
        dphi[i] = 0.0 if focal else dvel[i, n]
    return speed_ok
