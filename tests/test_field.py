"""Tests of the Euclidean distance vector field Phi (3.12)-(3.30) in vfnav.field.

Oracles: closed-form properties of (3.30) (norm, orthogonality, Lemma 8), central finite
differences of the field for its Jacobian and time derivative, RK4 trajectories of
x' = Phi(x, t) (written here) for Propositions 2 and 3, the thesis' own numbers, and the
known singular set of an ellipse. Randomness is seeded.
"""

from __future__ import annotations

import numpy as np
import pytest

from vfnav import SpeedAssumptionError, VectorField, bounds, curves, gains

#: ||Phi|| = v_r: Phi_S is normalized and eta solves (3.28), so the norm is exact to a few
#: roundings of v_r-sized numbers.
NORM_RTOL = 1e-12
#: Convergent . traversal = -eta^2 G H (grad D . T*): zero up to the accuracy of the closest
#: point, whose D . T* is ~1e-12 relative (curves' own tests); a few ulps on top.
ORTHO_ATOL = 1e-10
#: Central-difference step of the test's own Jacobian and time derivative. Truncation
#: h^2 |Phi'''| / 6 ~ 1e-12, rounding eps v_r / h ~ 1e-10, closest-point noise
#: (~1e-13 in the foot) / h ~ 1e-7, all below FD_ATOL.
FD_H = 1e-6
FD_HT = 1e-5
#: Absolute tolerance of analytic against finite-difference derivatives, in units of
#: max(1, |J|) (see FD_H).
FD_ATOL = 2e-6
#: Safety factor on the RK4 local error v_r w^4 dt^5 / 120 (w: turning rate of the field),
#: the largest increase of D per step allowed by "D never increases".
RK4_SAFETY = 10.0

RNG_SEED = 20220318


def _rk4_tol(speed: float, k_f: float, kappa: float, dt: float) -> float:
    """Largest RK4 local error on D along x' = Phi: the field turns at most at
    w = v_r (2 k_f / pi + kappa_max) (the G' term near the curve plus the curvature)."""
    w = speed * (2.0 * k_f / np.pi + kappa)
    return RK4_SAFETY * speed * w**4 * dt**5 / 120.0


def _integrate(field, X0, t0, dt, n_steps, push=None):
    """RK4 on x' = Phi(x, t) + delta(x, t); ``push`` (m,) scales a disturbance along grad D
    (the worst case for D). Returns times, positions (n_steps+1, m, n), distances, records."""

    def rhs(t, x):
        rec = field.evaluate(x, t)
        v = rec.velocity
        if push is not None:
            nhat = rec.vector / np.maximum(rec.distance, 1e-300)[..., None]
            v = v + push[:, None] * nhat
        return v, rec

    x = np.array(X0, dtype=float)
    t = t0
    xs, ds, recs = [x], [], []
    for _ in range(n_steps):
        k1, rec = rhs(t, x)
        ds.append(rec.distance)
        recs.append(rec)
        k2, _ = rhs(t + dt / 2, x + dt / 2 * k1)
        k3, _ = rhs(t + dt / 2, x + dt / 2 * k2)
        k4, _ = rhs(t + dt, x + dt * k3)
        x = x + dt / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
        t += dt
        xs.append(x)
    rec = field.evaluate(x, t)
    ds.append(rec.distance)
    recs.append(rec)
    return t0 + dt * np.arange(n_steps + 1), np.array(xs), np.array(ds), recs


def _points_in_U(curve, m, rng, t=0.0, lo=0.05, hi=1.0):
    """Random points at distance lo..hi (fraction of the curve size) off random curve points,
    along random normal directions, kept where the closest point is unique."""
    s = rng.uniform(*curve.interval, size=m)
    pts = curve.point(s, t)
    T = curve.tangent(s, t)
    off = rng.normal(size=pts.shape)
    off -= np.sum(off * T, axis=-1, keepdims=True) * T
    off /= np.linalg.norm(off, axis=-1, keepdims=True)
    size = float(np.ptp(curve.sample(256, t)[1], axis=0).max())
    P = pts + off * (size * rng.uniform(lo, hi, size=(m, 1)))
    return P[curve.closest(P, t).unique]


def _fd_jacobian(field, P, t):
    n = P.shape[-1]
    J = np.zeros(P.shape + (n,))
    for j in range(n):
        e = np.zeros(n)
        e[j] = FD_H
        J[..., :, j] = (field.velocity(P + e, t) - field.velocity(P - e, t)) / (2 * FD_H)
    return J


def _fd_time(field, P, t):
    return (field.velocity(P, t + FD_HT) - field.velocity(P, t - FD_HT)) / (2 * FD_HT)


STATIC = ["circle", "ellipse", "knot", "eight"]
FAST_SADDLE = {"w1": 0.3, "w2": 0.2}       # a saddle that moves: v_m ~ 1 m/s


# ============================================================================ norm, parts
@pytest.mark.parametrize("name", STATIC)
@pytest.mark.parametrize("gain", ["atan", "rational", "reach_quadratic"])
@pytest.mark.parametrize("reverse", [False, True])
def test_norm_is_speed_static(name, gain, reverse):
    rng = np.random.default_rng(RNG_SEED)
    c = curves.named(name)
    g = {"atan": gains.atan(1.7), "rational": gains.rational(0.4),
         "reach_quadratic": gains.reach_quadratic(0.5)}[gain]
    f = VectorField(c, speed=1.3, gain=g, reverse=reverse)
    P = _points_in_U(c, 200, rng)
    rec = f.evaluate(P)
    assert rec.unique.all()
    np.testing.assert_allclose(np.linalg.norm(rec.velocity, axis=-1), 1.3, rtol=NORM_RTOL)
    np.testing.assert_array_equal(rec.eta, 1.3)         # static: eta = v_r (Phi_T = 0)


@pytest.mark.parametrize("params", [None, FAST_SADDLE])
def test_norm_is_speed_time_varying_saddle(params):
    rng = np.random.default_rng(RNG_SEED + 1)
    c = curves.named("saddle", **(params or {}))
    f = VectorField(c, speed=2.1, gain=gains.atan(1.8))
    for t in (0.0, 13.7, 80.0):
        P = _points_in_U(c, 150, rng, t=t)
        rec = f.evaluate(P, t)
        assert rec.speed_ok.all()
        np.testing.assert_allclose(np.linalg.norm(rec.velocity, axis=-1), 2.1, rtol=NORM_RTOL)
        assert np.max(np.linalg.norm(rec.feedforward, axis=-1)) > 0.05   # really moving


@pytest.mark.parametrize("name, params, t", [("ellipse", None, 0.0), ("knot", None, 0.0),
                                             ("saddle", FAST_SADDLE, 21.0)])
def test_components_of_3_30(name, params, t):
    rng = np.random.default_rng(RNG_SEED + 2)
    c = curves.named(name, **(params or {}))
    g = gains.atan(1.2)
    f = VectorField(c, speed=2.5, gain=g)
    P = _points_in_U(c, 200, rng, t=t)
    rec = f.evaluate(P, t)
    v2 = 2.5**2
    # Phi_G orthogonal to Phi_H (Lemma 2 / 3.13), Phi_T orthogonal to T* (3.26).
    assert np.max(np.abs(np.sum(rec.convergent * rec.traversal, axis=-1))) <= ORTHO_ATOL * v2
    assert np.max(np.abs(np.sum(rec.feedforward * rec.tangent, axis=-1))) <= ORTHO_ATOL * 2.5
    np.testing.assert_allclose(rec.convergent + rec.traversal + rec.feedforward, rec.velocity,
                               rtol=0, atol=1e-15 * 2.5 * 4)   # three terms of size v_r summed
    # Convergent = -eta G grad D, traversal = eta H T* (3.24)-(3.25), G = G(D).
    grad = rec.vector / rec.distance[:, None]
    np.testing.assert_allclose(rec.G, g(rec.distance), rtol=1e-15)
    np.testing.assert_allclose(rec.convergent, -(rec.eta * rec.G)[:, None] * grad,
                               rtol=0, atol=1e-13)
    np.testing.assert_allclose(rec.traversal, (rec.eta * g.H(rec.distance))[:, None] *
                               c.tangent(rec.s, t), rtol=0, atol=1e-13)
    np.testing.assert_allclose(rec.point, c.point(rec.s, t), rtol=0, atol=1e-14 * 10)


def test_reverse_flips_the_traversal_only():
    c = curves.named("ellipse")
    P = _points_in_U(c, 50, np.random.default_rng(RNG_SEED + 3))
    a = VectorField(c, speed=1.0).evaluate(P)
    b = VectorField(c, speed=1.0, reverse=True).evaluate(P)
    # Equal up to the normalization of Phi_S, whose norm with +-T differs by
    # 2 G H |grad D . T*| <= 2 ORTHO_ATOL.
    np.testing.assert_allclose(b.convergent, a.convergent, rtol=0, atol=2 * ORTHO_ATOL)
    np.testing.assert_allclose(b.traversal, -a.traversal, rtol=0, atol=2 * ORTHO_ATOL)


# ============================================================================ v_m, Lemma 8
def _brute_vm(curve, t0, t1, n_s=1500, n_t=120):
    """Largest ||Pi_T dr/dt|| on a grid, with dr/dt and T by central differences of r(s, t)."""
    s = np.linspace(*curve.interval, n_s, endpoint=False)
    best = 0.0
    for t in np.linspace(t0, t1, n_t):
        drdt = (curve.point(s, t + 1e-6) - curve.point(s, t - 1e-6)) / 2e-6
        T = curve.point(s + 1e-6, t) - curve.point(s - 1e-6, t)
        T /= np.linalg.norm(T, axis=-1, keepdims=True)
        nrm = np.linalg.norm(drdt - np.sum(drdt * T, -1, keepdims=True) * T, axis=-1)
        best = max(best, float(nrm.max()))
    return best


@pytest.mark.parametrize("params, window", [(None, (0.0, 150.0)), (FAST_SADDLE, (5.0, 20.0))])
def test_max_local_speed_against_brute_force_grid(params, window):
    c = curves.named("saddle", **(params or {}))
    f = VectorField(c, speed=2.1)
    vm = f.max_local_speed(*window)
    brute = _brute_vm(c, *window)
    # The library refines its grid maximum, so it is at least the brute-force grid maximum
    # (less the 1e-9 error of the test's differences) and above it by no more than the grid's
    # miss of a smooth maximum (~(step)^2 |f''| / 8 ~ 1e-4 relative here).
    assert brute - 1e-8 <= vm <= brute * (1 + 2e-3)


def test_max_local_speed_closed_forms():
    u = 0.7
    moving = curves.Parametric(lambda s, t: np.c_[np.cos(s) + u * t, np.sin(s)],
                               (0.0, 2 * np.pi), closed=True)
    spinning = curves.Parametric(lambda s, t: np.c_[np.cos(s + 0.9 * t), np.sin(s + 0.9 * t)],
                                 (0.0, 2 * np.pi), closed=True)
    # A translating circle's normal speed peaks at u (where T is orthogonal to the motion);
    # a spinning circle moves along itself only. Tolerance: the curve's finite-difference
    # dr/dt (step 1e-5) is accurate to ~1e-10.
    assert VectorField(moving, speed=1.0).max_local_speed(0.0, 3.0) == pytest.approx(u, abs=1e-8)
    assert VectorField(spinning, speed=1.0).max_local_speed(0.0, 3.0) == pytest.approx(0, abs=1e-8)
    assert VectorField(curves.named("knot"), speed=1.0).max_local_speed(0.0, 9.0) == 0.0


@pytest.mark.parametrize("params", [None, FAST_SADDLE])
def test_eta_within_lemma_8(params):
    rng = np.random.default_rng(RNG_SEED + 4)
    c = curves.named("saddle", **(params or {}))
    f = VectorField(c, speed=2.1, gain=gains.atan(1.8))
    t0, t1 = 2.0, 30.0
    vm = f.max_local_speed(t0, t1)
    assert 0 < vm < 2.1
    eta = []
    for t in rng.uniform(t0, t1, 6):
        rec = f.evaluate(_points_in_U(c, 200, rng, t=t), t)
        assert np.all(np.linalg.norm(rec.feedforward, axis=-1) <= vm * (1 + 1e-9))
        eta.append(rec.eta)
    eta = np.concatenate(eta)
    # (3.32); the rounding of (3.29) is ~1e-15 v_r.
    assert np.all(eta >= 2.1 - vm - 1e-12) and np.all(eta <= 2.1 + vm + 1e-12)
    assert eta.max() - eta.min() > 0.5 * vm        # the bounds are nearly reached


# ============================================================================ Proposition 2
TRAJ = {   # name: (speed, k_f, dt, steps)
    "circle": (1.0, 3.0, 0.1, 50),
    "ellipse": (1.0, 3.0, 0.1, 70),
    "knot": (1.5, 2.0, 0.1, 60),
}


@pytest.mark.parametrize("name", sorted(TRAJ))
def test_trajectories_converge_static(name):
    speed, k_f, dt, steps = TRAJ[name]
    c = curves.named(name)
    f = VectorField(c, speed=speed, gain=gains.atan(k_f))
    rng = np.random.default_rng(RNG_SEED + 5)
    X0 = np.concatenate([_points_in_U(c, 4, rng, lo=0.2, hi=0.8),
                         _points_in_U(c, 4, rng, lo=0.01, hi=0.05)])
    _, _, D, recs = _integrate(f, X0, 0.0, dt, steps)
    tol = _rk4_tol(speed, k_f, c.max_curvature(), dt)
    assert np.max(np.diff(D, axis=0)) <= tol               # D never increases (Prop. 2)
    assert np.all(D[-1] <= 1e-3)                           # and goes to 0
    assert all(r.unique.all() for r in recs)               # never left U


@pytest.fixture(scope="module")
def eight_runs():
    """The eight (5.5) with the thesis' k_f = 2, v_r = 1.2: undisturbed starts (one of them
    the thesis' x(0)), worst-case disturbed starts (pushed along grad D with Delta_v = 0.81)
    and starts outside the tube pushed with half of Delta_v, all in one batch."""
    c = curves.named("eight")
    f = VectorField(c, speed=1.2, gain=gains.atan(2.0))
    rng = np.random.default_rng(RNG_SEED + 6)
    free = _points_in_U(c, 4, rng, lo=0.05, hi=0.15)                     # D0 up to 2 m
    near = _points_in_U(c, 3, rng, lo=0.03, hi=0.035)                    # D0 ~ 0.5 m
    far = _points_in_U(c, 3, rng, lo=0.12, hi=0.15)                      # D0 ~ 2 m
    X0 = np.vstack([free, near, far])
    dv = 0.81
    push = np.r_[np.zeros(len(free)), np.full(len(near), dv), np.full(len(far), 0.5 * dv)]
    dt, steps = 0.1, 80
    t, _, D, recs = _integrate(f, X0, 0.0, dt, steps, push=push)
    groups = {"free": slice(0, 4), "near": slice(4, 7), "far": slice(7, 10)}
    return {"t": t, "D": D, "recs": recs, "groups": groups, "dt": dt, "curve": c, "dv": dv}


def test_eight_undisturbed_converges(eight_runs):
    r = eight_runs
    D = r["D"][:, r["groups"]["free"]]
    assert np.max(np.diff(D, axis=0)) <= _rk4_tol(1.2, 2.0, r["curve"].max_curvature(), r["dt"])
    assert np.all(D[-1] < 1e-3)


def test_eight_worst_case_disturbance_stays_in_tube_3_38(eight_runs):
    r = eight_runs
    bound = bounds.distance_bound(gains.atan(2.0), r["dv"], 1.2, 0.0)      # 0.893 m (5.4)
    D = r["D"][:, r["groups"]["near"]]
    assert np.all(D[0] < 0.7 * bound)
    # Pushed along grad D with ||delta|| = Delta_v, D rises towards G^-1(Delta_v / v_r) = the
    # bound and never above it (beyond the RK4 error); the bound is tight for this push.
    assert np.max(D) <= bound + 1e-6
    assert np.all(D[-1] >= 0.95 * bound)


def test_eight_disturbed_enters_tube_by_reach_time_3_43(eight_runs):
    r = eight_runs
    bound = bounds.distance_bound(gains.atan(2.0), r["dv"], 1.2, 0.0)
    D = r["D"][:, r["groups"]["far"]]
    for j in range(D.shape[1]):
        assert D[0, j] > bound
        T = bounds.reach_time(D[0, j], r["dv"], 0.5 * r["dv"])
        assert T < r["t"][-1]
        after = r["t"] > T
        assert np.all(D[after, j] < bound)                  # inside I(t) after T (3.44)
    outside = D[:-1] > bound
    assert np.max(np.diff(D, axis=0)[outside]) < 0.0        # outside the tube D decreases


@pytest.fixture(scope="module")
def saddle_runs():
    """The rotating saddle (5.6) with the thesis' v_r = 2.1, k_f = 1.8 from its x(0), other
    starts, and starts on the curve pushed along grad D with Delta_v = (v_r - v_m) / 2."""
    c = curves.named("saddle")
    f = VectorField(c, speed=2.1, gain=gains.atan(1.8))
    t0, dt, steps = 0.0, 0.1, 70
    vm = f.max_local_speed(t0, t0 + dt * steps)
    rng = np.random.default_rng(RNG_SEED + 7)
    free = np.vstack([[-4.8, -4.9, 4.3], _points_in_U(c, 3, rng, lo=0.05, hi=0.3)])
    near = c.point(np.array([0.5, 2.5, 4.5]), t0) + [[0.0, 0.0, 1e-3]]
    dv = 0.5 * (2.1 - vm)
    push = np.r_[np.zeros(len(free)), np.full(len(near), dv)]
    t, _, D, recs = _integrate(f, np.vstack([free, near]), t0, dt, steps, push=push)
    return {"t": t, "D": D, "recs": recs, "vm": vm, "dv": dv, "dt": dt, "curve": c}


def test_saddle_undisturbed_converges(saddle_runs):
    r = saddle_runs
    D = r["D"][:, :4]
    assert np.max(np.diff(D, axis=0)) <= _rk4_tol(2.1, 1.8, 0.3, r["dt"])  # kappa_max <= 0.3
    assert np.all(D[-1] < 1e-3)
    eta = np.concatenate([rec.eta[:4] for rec in r["recs"]])
    assert np.all((eta >= 2.1 - r["vm"] - 1e-12) & (eta <= 2.1 + r["vm"] + 1e-12))  # (3.32)


def test_saddle_worst_case_disturbance_stays_in_tube_3_38(saddle_runs):
    r = saddle_runs
    bound = bounds.distance_bound(gains.atan(1.8), r["dv"], 2.1, r["vm"])
    D = r["D"][:, 4:]
    # D' <= -(v_r - v_m) G(D) + Delta_v: D stays below the bound computed with v_m.
    assert np.max(D) <= bound + 1e-6
    assert np.max(D) > 0.5 * bound                         # and the push is felt


# ============================================================================ derivatives
DERIV_CASES = {
    "knot analytic": (lambda: VectorField(curves.named("knot"), 1.5, gains.atan(2.0)), 0.0),
    "ellipse reach_quadratic": (lambda: VectorField(curves.named("ellipse"), 1.0,
                                                    gains.reach_quadratic(0.72)), 0.0),
    "eight reversed rational": (lambda: VectorField(curves.named("eight"), 1.2,
                                                    gains.rational(0.5), reverse=True), 0.0),
    "saddle time-varying": (lambda: VectorField(curves.named("saddle", **FAST_SADDLE), 2.1,
                                                gains.atan(1.8)), 7.0),
    "polyline": (lambda: VectorField(curves.Polyline.from_points(
        curves.named("ellipse").sample(300)[1], closed=True), 1.0, gains.atan(1.5)), 0.0),
    "spline": (lambda: VectorField(curves.Spline.through(
        [[0, 0], [2, 0.5], [3, 2], [1, 3], [-1, 2]], closed=True), 1.0, gains.atan(1.0)), 0.0),
}


@pytest.mark.parametrize("case", sorted(DERIV_CASES))
def test_jacobian_and_time_derivative_match_central_differences(case):
    make, t = DERIV_CASES[case]
    f = make()
    P = _points_in_U(f.curve, 25, np.random.default_rng(RNG_SEED + 8), t=t, lo=0.02, hi=0.3)
    rec, J, dt = f.derivatives(P, t)
    scale = max(1.0, float(np.abs(J).max()))
    np.testing.assert_allclose(J, _fd_jacobian(f, P, t), rtol=0, atol=FD_ATOL * scale)
    if f.curve.time_varying:
        np.testing.assert_allclose(dt, _fd_time(f, P, t), rtol=0, atol=FD_ATOL * scale)
        assert np.abs(dt).max() > 0.01                     # the curve really moves
    else:
        assert np.all(dt == 0.0)
    # The same computation by each entry point (summed in another order: rounding only).
    np.testing.assert_allclose(f.jacobian(P, t), J, rtol=0, atol=1e-14 * scale)
    np.testing.assert_allclose(f.time_derivative(P, t), dt, rtol=0, atol=1e-14 * scale)
    J2, dt2 = f.derivatives_from(P, t, rec)
    np.testing.assert_array_equal(J2, J)
    np.testing.assert_array_equal(dt2, dt)


def test_derivatives_on_the_origin_of_the_curve():
    # On the curve (D = 0) the convergent term's derivative is -G'(0) (I - dx*/dx).
    c = curves.named("knot")
    f = VectorField(c, 1.5, gains.atan(2.0))
    P = c.point(np.array([0.3, 1.1, 4.0]))
    J = f.jacobian(P)
    np.testing.assert_allclose(J, _fd_jacobian(f, P, 0.0), rtol=0, atol=FD_ATOL * 5)


def test_derivatives_open_curve_with_stop_ramp():
    c = curves.Parametric(lambda s: np.c_[s, 0.3 * np.sin(2 * s)], (0.0, 3.0), closed=False)
    f = VectorField(c, speed=1.0, gain=gains.atan(2.0))          # stop_distance 0.3
    assert f.stop_distance == pytest.approx(min(c.length() / 10, 1.0))
    s_ramp = np.array([2.8, 2.9, 2.95, 0.5])                   # in the ramp, and before it
    T = c.tangent(s_ramp)
    N = np.c_[-T[:, 1], T[:, 0]]
    P = np.vstack([c.point(s_ramp) + 0.1 * N,
                   [[3.3, 0.2], [-0.4, 0.3], [-0.2, -0.1]]])   # past the end, before start
    rec, J, _ = f.derivatives(P)
    w = np.linalg.norm(rec.traversal, axis=-1) / (1.0 * np.sqrt(1 - rec.G**2))
    assert np.all(w[:3] < 1.0) and w[3] == pytest.approx(1.0)  # the ramp is on
    scale = max(1.0, float(np.abs(J).max()))
    np.testing.assert_allclose(J, _fd_jacobian(f, P, 0.0), rtol=0, atol=FD_ATOL * scale)


def test_derivatives_singular_aware_gain(singular_field):
    f = singular_field
    P = _points_in_U(f.curve, 25, np.random.default_rng(RNG_SEED + 9), lo=0.05, hi=0.3)
    J = f.jacobian(P)
    # E is the distance to the nearest sample of the singular set: piecewise smooth, so a
    # point whose nearest sample changes within FD_H (probability ~1e-5 here) would differ.
    scale = max(1.0, float(np.abs(J).max()))
    np.testing.assert_allclose(J, _fd_jacobian(f, P, 0.0), rtol=0, atol=FD_ATOL * scale)


def test_derivatives_follow_the_record_branch():
    # From a local-search record the derivatives are those of that branch (no new global
    # query): the lemniscate near its crossing, on the branch of the warm start.
    c = curves.named("lemniscate")
    f = VectorField(c, speed=0.5, gain=gains.atan(3.0))
    p = np.array([0.05, 0.02])
    s_prev = np.pi / 2 + 0.01
    rec = f.evaluate_local(p, s_prev)
    J, _ = f.derivatives_from(p, 0.0, rec)
    h = FD_H
    fd = np.stack([(f.evaluate_local(p + e, rec.s).velocity - f.evaluate_local(
        p - e, rec.s).velocity) / (2 * h) for e in h * np.eye(2)], axis=-1)
    np.testing.assert_allclose(J, fd, rtol=0, atol=FD_ATOL * max(1, np.abs(J).max()))


# ============================================================================ singular set
ELLIPSE_END = 2.0 - 1.2**2 / 2.0          # a - b^2/a = 1.28: the centres of curvature
SINGULAR_RESOLUTION = 200


@pytest.fixture(scope="module")
def singular_samples():
    c = curves.named("ellipse", a=2.0, b=1.2)
    return VectorField(c, speed=1.0).singular_set(resolution=SINGULAR_RESOLUTION)


@pytest.fixture(scope="module")
def singular_field(singular_samples):
    return VectorField(curves.named("ellipse", a=2.0, b=1.2), speed=1.0,
                       gain=gains.singular_aware(), singular_set=singular_samples)


def _distance_to_segment(X):
    return np.hypot(np.maximum(np.abs(X[..., 0]) - ELLIPSE_END, 0.0), X[..., 1])


def test_singular_set_of_the_ellipse(singular_field, singular_samples):
    S = singular_samples
    h = 8.0 / SINGULAR_RESOLUTION          # grid step: the box (2a wide) grown by half each side
    # The set of points with two closest points is the major-axis segment between the
    # centres of curvature; the samples are refined onto it to a grid step / 2**24 or better.
    on = h / 2**23
    assert len(S) > 50
    assert np.max(np.abs(S[:, 1])) < on
    assert np.max(np.abs(S[:, 0])) <= ELLIPSE_END + on
    xs = np.sort(S[:, 0])
    assert xs[0] < -ELLIPSE_END + 2 * h and xs[-1] > ELLIPSE_END - 2 * h
    assert np.max(np.diff(xs)) <= 1.5 * h                   # it covers the whole segment
    cp = singular_field.curve.closest(S[np.abs(S[:, 0]) < ELLIPSE_END - 0.05])
    assert not cp.unique.any()                              # each has two closest points
    assert singular_field.curve.reach() == pytest.approx(0.72, rel=1e-9)   # b^2 / a


def test_singular_set_of_a_circle_is_its_centre():
    f = VectorField(curves.named("circle", radius=1.5, center_x=0.3, center_y=-0.2), 1.0)
    S = f.singular_set(resolution=40)
    assert len(S) >= 1
    np.testing.assert_allclose(S, np.broadcast_to([0.3, -0.2], S.shape), atol=1e-8)


@pytest.mark.parametrize("gain", ["singular_aware", "reach_quadratic"])
def test_trajectories_near_singular_set_never_reach_it(gain, singular_field):
    # Figure 3.2: starts in U very close to the segment never reach it.
    if gain == "singular_aware":
        f = singular_field
    else:
        c = singular_field.curve
        f = VectorField(c, speed=1.0, gain=gains.reach_quadratic(c.reach()))
    x = np.linspace(-1.2, 1.2, 7)
    X0 = np.vstack([np.c_[x, np.full(7, 1e-3)], np.c_[x, np.full(7, -1e-3)],
                    [[ELLIPSE_END + 0.01, 1e-3], [-ELLIPSE_END - 0.01, -1e-3]]])
    assert f.curve.closest(X0).unique.all()
    _, X, D, _ = _integrate(f, X0, 0.0, 0.1, 40)
    d_seg = _distance_to_segment(X)
    # The field pushes away from the set: the distance to it never drops below its start.
    assert np.all(d_seg.min(axis=0) >= 0.99 * d_seg[0])
    assert np.max(np.diff(D, axis=0)) <= 1e-9             # D decreases (G ~ 1 here: a line)
    assert np.all(D[-1] < 0.5 * D[0])


# ============================================================================ tie-break
def _circle_centre_field(s, G, H, speed):
    """Field at the centre of the unit circle for the minimizer s: v_r (G r_hat + H T)."""
    return speed * np.stack([G * np.cos(s) - H * np.sin(s), G * np.sin(s) + H * np.cos(s)], -1)


def test_tie_break_at_the_centre_of_a_circle():
    c = curves.named("circle")
    g = gains.atan(1.0)
    f = VectorField(c, speed=1.0, gain=g)
    centre = np.zeros(2)
    default = f.evaluate(centre)
    assert not default.unique and default.choice == 0
    s_dense = np.linspace(0, 2 * np.pi, 20000, endpoint=False)
    all_fields = _circle_centre_field(s_dense, g(1.0), g.H(1.0), 1.0)   # brute force
    for ang in np.linspace(0.1, 6.2, 7):
        v = np.array([np.cos(ang), np.sin(ang)])
        rec = f.evaluate(centre, previous=v)
        best = np.min(np.linalg.norm(all_fields - v, axis=-1))
        # The minimizers are searched on the curve's samples (2048), so the choice is the best
        # to within one sample step of arc, 2 pi / 2048 rad of field direction.
        assert np.linalg.norm(rec.velocity - v) <= best + 2 * np.pi / 2048
        assert rec.choice == 1 and not rec.unique
        np.testing.assert_allclose(rec.velocity, _circle_centre_field(rec.s, g(1.0), g.H(1.0),
                                                                      1.0), atol=1e-12)
        np.testing.assert_allclose(f.velocity(centre, previous=v), rec.velocity)
    # A previous velocity equal to the default keeps the default.
    again = f.evaluate(centre, previous=default.velocity)
    assert again.choice == 0
    np.testing.assert_array_equal(again.velocity, default.velocity)


def test_tie_break_on_the_ellipse_medial_axis_batch():
    c = curves.named("ellipse", a=2.0, b=1.2)
    f = VectorField(c, speed=1.0, gain=gains.atan(1.0))
    xs = np.array([-0.9, 0.0, 0.6])
    P = np.vstack([np.c_[xs, np.zeros(3)], [[0.3, 0.5]]])        # 3 on the axis, 1 in U
    s_up = np.arccos(xs * 2.0 / (2.0**2 - 1.2**2))             # the two feet: +-s_up
    cp_up = c.closest_near(P[:3], s_up)
    cp_lo = c.closest_near(P[:3], 2 * np.pi - s_up)
    np.testing.assert_allclose(cp_up.distance, cp_lo.distance, rtol=1e-12)  # truly two
    up = f.from_closest(P[:3], 0.0, cp_up).velocity
    lo = f.from_closest(P[:3], 0.0, cp_lo).velocity
    for field_want, s_want in [(up, s_up), (lo, 2 * np.pi - s_up)]:
        prev = np.vstack([field_want + 0.05, [0.0, 1.0]])
        rec = f.evaluate(P, previous=prev)
        np.testing.assert_allclose(rec.velocity[:3], field_want, atol=1e-9)
        np.testing.assert_allclose(np.mod(rec.s[:3], 2 * np.pi), s_want, atol=1e-9)
        assert not rec.unique[:3].any() and rec.unique[3] and rec.choice[3] == 0
        # choice says where the tie-break overrode the global query's minimizer.
        default = f.evaluate(P[:3])
        overrode = np.abs(np.mod(default.s - rec.s[:3] + np.pi, 2 * np.pi) - np.pi) > 1e-6
        np.testing.assert_array_equal(rec.choice[:3], overrode.astype(int))
    np.testing.assert_array_equal(f.evaluate(P).choice, 0)


# ============================================================================ Assumption 3
def test_speed_assumption_error_and_best_effort():
    u = 1.5
    c = curves.Parametric(lambda s, t: np.c_[np.cos(s) + u * t, np.sin(s)], (0.0, 2 * np.pi),
                          closed=True, dr_dt=lambda s, t: np.c_[np.full(len(s), u),
                                                                np.zeros(len(s))])
    P = np.array([[2.0, 0.0], [0.0, 2.0]])   # foot moving across itself / along itself
    f = VectorField(c, speed=1.0)
    with pytest.raises(SpeedAssumptionError, match=r"Assumption 3.*strict=False") as err:
        f.evaluate(P)
    assert "1.5" in str(err.value)
    assert isinstance(err.value, ValueError)
    fb = VectorField(c, speed=1.0, strict=False)
    rec = fb.evaluate(P)
    np.testing.assert_array_equal(rec.speed_ok, [False, True])
    assert all(np.all(np.isfinite(getattr(rec, k))) for k in ("velocity", "eta", "feedforward"))
    np.testing.assert_allclose(np.linalg.norm(rec.velocity, axis=-1), 1.0, rtol=NORM_RTOL)
    np.testing.assert_allclose(rec.velocity[0], [1.0, 0.0], atol=1e-12)   # along the motion
    J, dt = fb.derivatives_from(P, 0.0, rec)
    assert np.all(np.isfinite(J)) and np.all(np.isfinite(dt))
    assert fb.max_local_speed(0.0, 1.0) == pytest.approx(u, rel=1e-9)
    # A slow translation is fine.
    slow = curves.Parametric(lambda s, t: np.c_[np.cos(s) + 0.5 * t, np.sin(s)],
                             (0.0, 2 * np.pi), closed=True)
    assert VectorField(slow, speed=1.0).evaluate(P).speed_ok.all()


# ============================================================================ open curves
def _open_run(f, X0, dt=0.1, steps=110):
    _, X, D, recs = _integrate(f, X0, 0.0, dt, steps)
    return X, D, recs


@pytest.mark.parametrize("reverse", [False, True])
def test_open_curve_robot_reaches_the_end_and_stops(reverse):
    c = curves.Parametric(lambda s: np.c_[s, 0.3 * np.sin(2 * s)], (0.0, 3.0), closed=False)
    f = VectorField(c, speed=1.0, gain=gains.atan(4.0), reverse=reverse)
    end = c.point(np.array([0.0 if reverse else 3.0]))[0]
    X0 = np.array([[1.0, 0.8], [2.0, -0.5], [-0.5, 0.4], [3.4, 0.5]])
    X, D, recs = _open_run(f, X0)
    # Arrived: along the curve the remaining arc decays like exp(-2 v_r t / stop_distance),
    # across it D like exp(-v_r G'(0) t) = exp(-2.5 t), so after the ~4 s of the approach the
    # last ~7 s bring the robot to ~1e-7 of the end point, where the field is zero.
    np.testing.assert_allclose(X[-1], np.broadcast_to(end, X[-1].shape), atol=1e-6)
    assert np.all(np.linalg.norm(recs[-1].velocity, axis=-1) < 1e-5)
    # Once there, it stays.
    X2, _, _ = _open_run(f, X[-1], steps=10)
    np.testing.assert_allclose(X2[-1], X[-1], atol=1e-7)
    # Away from the final end the field keeps its norm v_r, even before the first end.
    far = np.array([np.abs(r.s - (0.0 if reverse else 3.0)) > 0.4 for r in recs[:40]])
    speeds = np.array([np.linalg.norm(r.velocity, axis=-1) for r in recs[:40]])
    np.testing.assert_allclose(speeds[far], 1.0, rtol=NORM_RTOL)
    assert np.all(np.array([np.linalg.norm(r.velocity, axis=-1) for r in recs]) <= 1 + 1e-12)


def test_open_polyline_robot_reaches_the_end():
    pts = np.c_[np.linspace(0, 4, 41), 0.5 * np.sin(np.linspace(0, 4, 41))]
    c = curves.Polyline.from_points(pts, closed=False)
    f = VectorField(c, speed=1.0, gain=gains.atan(4.0))
    X, _, recs = _open_run(f, np.array([[0.5, 1.0], [2.0, -0.3]]), steps=120)
    np.testing.assert_allclose(X[-1], np.broadcast_to(pts[-1], X[-1].shape), atol=1e-6)


def test_open_curve_plain_formula_without_stop():
    # stop_distance=0: (3.30) as printed, past the end too: v_r (-G grad D + H T(end)).
    c = curves.Parametric(lambda s: np.c_[s, 0.3 * np.sin(2 * s)], (0.0, 3.0), closed=False)
    g = gains.atan(2.0)
    f = VectorField(c, speed=1.0, gain=g, stop_distance=0.0)
    p = np.array([3.5, 0.6])
    rec = f.evaluate(p)
    end = c.point(np.array([3.0]))[0]
    d = np.linalg.norm(p - end)
    want = -g(d) * (p - end) / d + g.H(d) * c.tangent(np.array([3.0]))[0]
    np.testing.assert_allclose(rec.velocity, want, atol=1e-12)
    assert np.linalg.norm(rec.velocity) < 1.0                 # below v_r past the end
    with pytest.raises(ValueError, match="`stop_distance`"):
        VectorField(c, speed=1.0, stop_distance=-1.0)


# ============================================================================ API
def test_shapes_broadcast():
    c = curves.named("knot")
    f = VectorField(c, speed=1.0)
    P = np.random.default_rng(RNG_SEED + 10).normal(size=(2, 5, 3))
    rec, J, dt = f.derivatives(P)
    assert rec.velocity.shape == (2, 5, 3) and rec.distance.shape == (2, 5)
    assert rec.choice.shape == (2, 5) and J.shape == (2, 5, 3, 3) and dt.shape == (2, 5, 3)
    one = f.evaluate(P[1, 3])
    assert one.velocity.shape == (3,) and one.distance.shape == ()
    np.testing.assert_allclose(one.velocity, rec.velocity[1, 3], atol=1e-14)
    np.testing.assert_allclose(f.jacobian(P[1, 3]), J[1, 3], atol=1e-12)
    assert f.velocity([[0.1, 0.2, 0.3]]).shape == (1, 3)


def test_bad_input():
    c = curves.named("circle")
    for bad in (0.0, -1.0, float("nan"), "fast"):
        with pytest.raises(ValueError, match="`speed`"):
            VectorField(c, speed=bad)
    f = VectorField(c, speed=1.0)
    with pytest.raises(ValueError, match=r"Expected `p` to contain only finite"):
        f.velocity([np.nan, 0.0])
    with pytest.raises(ValueError, match=r"Expected `p` to have shape \(\.\.\., 2\), got \(3,\)"):
        f.velocity([1.0, 2.0, 3.0])
    with pytest.raises(ValueError, match="`p`"):
        f.jacobian(np.zeros((4, 3)))
    with pytest.raises(ValueError, match="`t`"):
        f.velocity([1.0, 2.0], t=float("inf"))
    with pytest.raises(ValueError, match="`previous`"):
        f.evaluate([0.0, 0.0], previous=[1.0, 2.0, 3.0])
    with pytest.raises(ValueError, match="`previous`"):
        f.evaluate([[0.0, 0.0]] * 3, previous=[[1.0, 0.0]] * 2)
    with pytest.raises(ValueError, match="`t1`"):
        f.max_local_speed(2.0, 1.0)
    with pytest.raises(ValueError, match="`record`"):
        f.derivatives_from([1.0, 2.0], 0.0, "record")
    with pytest.raises(TypeError, match="`curve`"):
        VectorField("circle", speed=1.0)
    with pytest.raises(TypeError, match="`gain`"):
        VectorField(c, speed=1.0, gain="atan")
    with pytest.raises(TypeError, match="`gain`"):
        VectorField(c, speed=1.0, gain=np.arctan)
    with pytest.raises(ValueError, match="`curve`"):
        VectorField(curves.named("knot"), speed=1.0).singular_set()
    with pytest.raises(ValueError, match="`gain`"):
        VectorField(curves.named("saddle"), speed=2.1, gain=gains.singular_aware())


# ============================================================================ torus
def _joint_curve():
    """A joint-space curve (Appendix B): x1 turns once, so it is closed on the 3-torus."""
    base = curves.Parametric(lambda s: np.c_[s, 0.8 * np.sin(2 * s), 0.3 + 0.5 * np.cos(s)],
                             (0.0, 2 * np.pi), closed=False)
    return curves.Torus(base, 2 * np.pi)


def test_torus_field_norm_periodicity_and_derivatives():
    c = _joint_curve()
    assert c.closed
    f = VectorField(c, speed=1.0, gain=gains.atan(2.0))
    rng = np.random.default_rng(RNG_SEED + 11)
    P = rng.uniform(-np.pi, np.pi, size=(300, 3))
    rec = f.evaluate(P)
    P, rec = P[rec.unique], f.evaluate(P[rec.unique])
    np.testing.assert_allclose(np.linalg.norm(rec.velocity, axis=-1), 1.0, rtol=NORM_RTOL)
    # D is the wrapped distance vector (B.4), so the field is periodic: Phi(x + 2 pi k) =
    # Phi(x) (up to the rounding of the shifted coordinates, ~1e-15 * 4 pi, times |J| ~ 1).
    shift = 2 * np.pi * rng.integers(-2, 3, size=P.shape)
    np.testing.assert_allclose(f.velocity(P + shift), rec.velocity, rtol=0, atol=1e-12)
    assert np.all(np.abs(rec.vector) <= np.pi)               # each coordinate wrapped
    J = f.jacobian(P[:25])
    scale = max(1.0, float(np.abs(J).max()))
    np.testing.assert_allclose(J, _fd_jacobian(f, P[:25], 0.0), rtol=0, atol=FD_ATOL * scale)


def test_torus_trajectories_converge():
    c = _joint_curve()
    f = VectorField(c, speed=1.0, gain=gains.atan(3.0))
    rng = np.random.default_rng(RNG_SEED + 12)
    X0 = rng.uniform(-np.pi, np.pi, size=(30, 3))
    X0 = X0[f.evaluate(X0).unique][:8]
    _, X, D, recs = _integrate(f, X0, 0.0, 0.1, 90)
    assert np.max(D[0]) > 1.0                                # some start far from the curve
    assert np.max(np.diff(D, axis=0)) <= _rk4_tol(1.0, 3.0, c.max_curvature(), 0.1)
    assert np.all(D[-1] < 1e-3)
    # The robot moves on the torus: after converging, x1 keeps increasing past its period.
    assert np.all(X[-1, :, 0] - X[-20, :, 0] > 1.0)
