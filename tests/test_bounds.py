"""Tests of the ultimate bounds (3.38), (3.43), (4.6), (4.22), (4.27), (4.29) in vfnav.bounds."""

from __future__ import annotations

import math

import pytest

from vfnav import bounds, gains

#: Closed-form bounds against their formulas written out by hand: a few roundings apart.
EXACT_RTOL = 1e-12


def test_thesis_eight_tube_5_4():
    # Section 5.2.3.1: k_f = 2, Delta_v = 0.81, v_r = 1.2, v_m = 0 gives 0.89 m (0.893).
    b = bounds.atan_distance_bound(k_f=2.0, delta_v=0.81, speed=1.2, v_m=0.0)
    assert round(b, 2) == 0.89
    assert abs(b - 0.893) < 5e-4          # 0.893 is the thesis' value rounded to 3 digits
    assert b == pytest.approx(math.tan(math.pi / 2 * 0.81 / 1.2) / 2.0, rel=EXACT_RTOL)


def test_distance_bound_with_atan_gain_is_5_4():
    for dv, vr, vm in [(0.81, 1.2, 0.0), (1.1, 2.1, 0.265), (0.1, 1.0, 0.5)]:
        assert bounds.distance_bound(gains.atan(2.0), dv, vr, vm) == pytest.approx(
            bounds.atan_distance_bound(2.0, dv, vr, vm), rel=EXACT_RTOL)


def test_distance_bound_other_gains_by_hand():
    y = 0.3 / (1.0 - 0.4)
    assert bounds.distance_bound(gains.rational(2.0), 0.3, 1.0, 0.4) == pytest.approx(
        math.sqrt(2.0 * y**2 / (1 - y**2)), rel=EXACT_RTOL)
    assert bounds.distance_bound(gains.reach_quadratic(0.72), 0.3, 1.0, 0.4) == pytest.approx(
        0.72 * (1 - math.sqrt(1 - y)), rel=EXACT_RTOL)
    # G(D) = y solved by the user's-gain bisection.
    assert bounds.distance_bound(gains.custom(lambda d: 1 - 1 / (1 + d)), 0.3, 1.0, 0.4) == \
        pytest.approx(y / (1 - y), rel=1e-9)   # bisection to ~1e-16 relative in G


def test_distance_bound_infinite_when_disturbance_too_large():
    # Delta_v >= v_r - v_m: no G-type function reaches the ratio, the tube is unbounded.
    assert math.isinf(bounds.distance_bound(gains.atan(1.0), 0.6, 1.0, 0.4))
    assert math.isinf(bounds.atan_distance_bound(1.0, 1.0, 1.0))
    assert bounds.distance_bound(gains.atan(1.0), 0.0, 1.0) == 0.0


def test_distance_bound_rejects_bad_input():
    with pytest.raises(ValueError, match="`v_m`"):
        bounds.distance_bound(gains.atan(1.0), 0.1, 1.0, 1.0)
    with pytest.raises(ValueError, match="`delta_v`"):
        bounds.distance_bound(gains.atan(1.0), -0.1, 1.0)
    with pytest.raises(ValueError, match="`speed`"):
        bounds.distance_bound(gains.atan(1.0), 0.1, 0.0)
    with pytest.raises(TypeError, match="`gain`"):
        bounds.distance_bound(gains.singular_aware(), 0.1, 1.0)
    with pytest.raises(ValueError, match="`k_f`"):
        bounds.atan_distance_bound(0.0, 0.1, 1.0)


def test_velocity_bound_4_6():
    assert bounds.velocity_bound(delta_a=0.9, k_v=2.0) == 0.45
    with pytest.raises(ValueError, match="`k_v`"):
        bounds.velocity_bound(0.9, 0.0)


def test_attitude_bound_4_22():
    assert bounds.attitude_bound(0.65, 4.0) == pytest.approx(math.asin(0.65 / 4.0),
                                                             rel=EXACT_RTOL)
    with pytest.raises(ValueError, match="`k_beta`"):
        bounds.attitude_bound(0.65, 0.5)         # Lemma 14 needs k_beta > Delta_omega


def test_acceleration_and_quadcopter_bounds_4_27_4_29():
    # ESPcopter numbers (Section 5.2.4): m = 0.0395 kg, Delta_tau = 0.008 N,
    # Delta_omega = 0.65 rad/s, k_beta = 4, k_v = 8, v_r = 0.8, k_f = 2.5; tau_max = 0.6 N.
    m, dtau, dw, kb, tmax, kv, vr, kf = 0.0395, 0.008, 0.65, 4.0, 0.6, 8.0, 0.8, 2.5
    da = tmax / m * math.asin(dw / kb) + dtau / m                       # (4.27)
    assert bounds.acceleration_bound(dtau, dw, m, tmax, kb) == pytest.approx(da, rel=EXACT_RTOL)
    dv = da / kv                                                        # (4.6)
    want = math.tan(math.pi / 2 * dv / vr) / kf                         # (3.38) with atan
    got = bounds.quadcopter_distance_bound(gains.atan(kf), vr, kv, kb, m, tmax, dtau, dw)
    assert got == pytest.approx(want, rel=EXACT_RTOL)
    # With a moving curve the ratio uses v_r - v_m.
    got_m = bounds.quadcopter_distance_bound(gains.atan(kf), vr, kv, kb, m, tmax, dtau, dw,
                                             v_m=0.1)
    assert got_m == pytest.approx(math.tan(math.pi / 2 * dv / (vr - 0.1)) / kf, rel=EXACT_RTOL)


def test_reach_time_3_43():
    assert bounds.reach_time(D0=3.0, delta_v=0.81, disturbance_max=0.5, t0=2.0) == \
        pytest.approx(2.0 + 3.0 / (0.81 - 0.5), rel=EXACT_RTOL)
    with pytest.raises(ValueError, match="`disturbance_max`"):
        bounds.reach_time(3.0, 0.5, 0.5)
    with pytest.raises(ValueError, match="`D0`"):
        bounds.reach_time(-1.0, 0.5, 0.1)
