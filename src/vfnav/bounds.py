"""Ultimate bounds of the thesis: how far disturbances can push the robot from the curve.

The chain (4.28)-(4.29): bounded body-rate and thrust disturbances give a bounded
acceleration error (gamma_3, (4.27)), which gives a bounded velocity error (gamma_2, (4.6)),
which gives a bounded distance (gamma_1, (3.38)).
"""

from __future__ import annotations

import numpy as np

from ._validation import as_nonnegative, as_positive, expected
from .field.gains import Gain

__all__ = [
    "distance_bound",
    "atan_distance_bound",
    "velocity_bound",
    "acceleration_bound",
    "attitude_bound",
    "quadcopter_distance_bound",
    "reach_time",
]


def distance_bound(gain: Gain, delta_v: float, speed: float, v_m: float = 0.0) -> float:
    """gamma_1 of (3.38): radius of the tube the robot ends in under a velocity disturbance.

    ``D < G^{-1}(delta_v / (v_r - v_m))`` (Proposition 3). Infinite when the ratio reaches
    ``sup G``: the disturbance is then too large for the theory to bound the distance.

    Parameters
    ----------
    gain : Gain
        The field's G-type function.
    delta_v : float
        Bound ``Delta_v`` on the norm of the velocity disturbance, m/s.
    speed : float
        Field speed ``v_r``, m/s.
    v_m : float
        Largest normal speed of the curve (3.31), m/s; 0 for static curves.

    Returns
    -------
    float
        The bound on ``D``, m (infinite when ``delta_v >= v_r - v_m``: no G-type function
        exceeds 1).
    """
    if not isinstance(gain, Gain):
        raise TypeError("Expected `gain` to be a vfnav G(D) gain with an inverse (vfnav.gains."
                        f"atan, rational, reach_quadratic, custom), got {type(gain).__name__}")
    dv = as_nonnegative(delta_v, "delta_v")
    vr = as_positive(speed, "speed")
    vm = as_nonnegative(v_m, "v_m")
    if vm >= vr:
        raise expected("v_m", f"be < speed = {vr:g} (Assumption 3)", vm)
    ratio = dv / (vr - vm)
    if ratio >= 1.0:
        return float("inf")
    return float(gain.inverse(np.asarray(ratio)))


def atan_distance_bound(k_f: float, delta_v: float, speed: float, v_m: float = 0.0) -> float:
    """The bound (5.4) for ``G = (2/pi) atan(k_f D)``: ``tan(pi/2 delta_v/(v_r - v_m)) / k_f``.

    Parameters
    ----------
    k_f : float
        Convergence gain, 1/m.
    delta_v : float
        Velocity disturbance bound, m/s.
    speed : float
        Field speed ``v_r``, m/s.
    v_m : float
        Largest normal speed of the curve, m/s.

    Returns
    -------
    float
        The bound on ``D``, m (infinite when ``delta_v >= v_r - v_m``).
    """
    kf = as_positive(k_f, "k_f")
    dv = as_nonnegative(delta_v, "delta_v")
    vr = as_positive(speed, "speed")
    vm = as_nonnegative(v_m, "v_m")
    if vm >= vr:
        raise expected("v_m", f"be < speed = {vr:g} (Assumption 3)", vm)
    ratio = dv / (vr - vm)
    return float(np.tan(0.5 * np.pi * ratio) / kf) if ratio < 1.0 else float("inf")


def velocity_bound(delta_a: float, k_v: float) -> float:
    """gamma_2 of (4.6): ``||Phi - v|| < Delta_a / k_v`` for the double integrator (Lemma 10).

    Parameters
    ----------
    delta_a : float
        Bound on the acceleration disturbance, m/s^2.
    k_v : float
        Velocity gain of (4.3), 1/s.

    Returns
    -------
    float
        Bound ``Delta_v`` on the velocity error, m/s.
    """
    return as_nonnegative(delta_a, "delta_a") / as_positive(k_v, "k_v")


def attitude_bound(delta_omega: float, k_beta: float) -> float:
    """(4.22): ultimate bound on the attitude error angle, ``asin(Delta_omega / k_beta)``.

    Parameters
    ----------
    delta_omega : float
        Bound on the body-rate disturbance, rad/s.
    k_beta : float
        Attitude gain of (4.18), rad/s; must exceed ``delta_omega``.

    Returns
    -------
    float
        ``Delta_beta``, rad.
    """
    dw = as_nonnegative(delta_omega, "delta_omega")
    kb = as_positive(k_beta, "k_beta")
    if dw >= kb:
        raise expected("k_beta", f"be > delta_omega = {dw:g} (Lemma 14)", kb)
    return float(np.arcsin(dw / kb))


def acceleration_bound(delta_tau: float, delta_omega: float, mass: float, thrust_max: float,
                       k_beta: float) -> float:
    """gamma_3 of (4.27): ``tau_max/m asin(Delta_omega/k_beta) + Delta_tau/m``.

    Parameters
    ----------
    delta_tau : float
        Bound on the thrust disturbance, N.
    delta_omega : float
        Bound on the body-rate disturbance, rad/s.
    mass : float
        Vehicle mass, kg.
    thrust_max : float
        Largest thrust the vehicle uses, N.
    k_beta : float
        Attitude gain, rad/s.

    Returns
    -------
    float
        Bound ``Delta_a`` on the acceleration error, m/s^2.
    """
    m = as_positive(mass, "mass")
    tmax = as_positive(thrust_max, "thrust_max")
    dtau = as_nonnegative(delta_tau, "delta_tau")
    return tmax / m * attitude_bound(delta_omega, k_beta) + dtau / m


def quadcopter_distance_bound(gain: Gain, speed: float, k_v: float, k_beta: float, mass: float,
                              thrust_max: float, delta_tau: float, delta_omega: float,
                              v_m: float = 0.0) -> float:
    """Proposition 5 (4.29): ``gamma_1 o gamma_2 o gamma_3 (Delta_tau, Delta_omega)``.

    Parameters
    ----------
    gain : Gain
        The field's G-type function.
    speed : float
        Field speed ``v_r``, m/s.
    k_v : float
        Velocity gain, 1/s.
    k_beta : float
        Attitude gain, rad/s.
    mass : float
        Vehicle mass, kg.
    thrust_max : float
        Largest thrust, N.
    delta_tau : float
        Thrust disturbance bound, N.
    delta_omega : float
        Body-rate disturbance bound, rad/s.
    v_m : float
        Largest normal speed of the curve, m/s.

    Returns
    -------
    float
        The bound on ``D``, m.
    """
    da = acceleration_bound(delta_tau, delta_omega, mass, thrust_max, k_beta)
    return distance_bound(gain, velocity_bound(da, k_v), speed, v_m)


def reach_time(D0: float, delta_v: float, disturbance_max: float, t0: float = 0.0) -> float:
    """(3.43): a conservative time after which the robot is inside the tube of (3.38).

    ``T = t0 + D0 / (Delta_v - max ||delta_v||)``, where ``Delta_v`` is the bound used to build
    the tube and ``max ||delta_v||`` the largest disturbance actually met (smaller).

    Parameters
    ----------
    D0 : float
        Initial distance, m.
    delta_v : float
        The bound ``Delta_v`` of the tube, m/s.
    disturbance_max : float
        Largest disturbance norm, m/s; must be below ``delta_v``.
    t0 : float
        Initial time, s.

    Returns
    -------
    float
        Time, s.
    """
    d0 = as_nonnegative(D0, "D0")
    dv = as_positive(delta_v, "delta_v")
    m = as_nonnegative(disturbance_max, "disturbance_max")
    if m >= dv:
        raise expected("disturbance_max", f"be < delta_v = {dv:g}", m)
    return float(t0) + d0 / (dv - m)
