"""Tests of the quadcopter controller (thesis Section 4.2.2, (4.9)-(4.29)) and its closed loop.

Oracles: the thesis' own claims (the ordering of Figure 5.2, the invariant sets of Lemma 14,
Lemma 10 and Proposition 5 computed by :mod:`vfnav.bounds`), an independent derivative of the
reference attitude along an integrated trajectory, and the algebra of (4.10)-(4.18).
"""

from __future__ import annotations

import numpy as np
import pytest

from vfnav import VectorField, bounds, curves, gains, sim
from vfnav.control import Quadcopter, heading_along_field, reference_attitude
from vfnav.rotations import exp_so3, vee
from vfnav.sim import PerChannel, RandomBounded

G = 9.81
E_Z = np.array([0.0, 0.0, 1.0])

# The knot experiment of 5.2.1: m = 0.5 kg, k_d = 0.05 N s/m, v_r = 4, k_f = 1, k_v = 2,
# k_beta = 5, no disturbance.
KNOT = {"mass": 0.5, "drag": 0.05, "speed": 4.0, "k_f": 1.0, "k_v": 2.0, "k_beta": 5.0}
# The ESPcopter experiment of 5.2.4: m = 0.0395 kg, v_r = 0.8, k_f = 2.5, k_v = 8, k_beta = 4,
# Delta_omega = 0.65 rad/s, Delta_tau = 0.008 N, start resting on the floor.
ESP = {"mass": 0.0395, "speed": 0.8, "k_f": 2.5, "k_v": 8.0, "k_beta": 4.0,
       "delta_omega": 0.65, "delta_tau": 0.008, "x0": [-0.45, 0.78, 0.02]}


def orthonormality_error(R: np.ndarray) -> float:
    return float(np.abs(np.swapaxes(R, -1, -2) @ R - np.eye(3)).max())


def first_below(t: np.ndarray, y: np.ndarray, level: float) -> float:
    idx = np.nonzero(y < level)[0]
    return float(t[idx[0]]) if idx.size else np.inf


# ---------------------------------------------------------------------------------------------
# closed-loop runs (module scope: each is simulated once)
# ---------------------------------------------------------------------------------------------


@pytest.fixture(scope="module")
def knot_run():
    """The knot (5.2) with the thesis' parameters, from hover at rest at [2, 2, 1.5].

    The start is 0.715 m from the curve with a unique closest point (the z axis, the knot's
    axis of three-fold symmetry, has three, so it is avoided), and at rest: the speed error
    starts at v_r = 4 m/s and the attitude error at the tilt a_r asks for (0.68 rad), so the
    three errors of Figure 5.2 all start far from 0. The controller runs at 200 Hz: its
    zero-order hold leaves a residual speed error proportional to the period (about 0.03 m/s
    at 100 Hz, 0.007 m/s at 500 Hz on this agile curve, hence D of a few mm), and 200 Hz
    keeps the final D well below 1 cm.
    """
    k = KNOT
    field = VectorField(curves.named("knot"), speed=k["speed"], gain=gains.atan(k_f=k["k_f"]))
    ctrl = Quadcopter(field, mass=k["mass"], k_v=k["k_v"], k_beta=k["k_beta"], drag=k["drag"])
    model = sim.Quadcopter(mass=k["mass"], drag=k["drag"])
    x0 = model.make_state([2.0, 2.0, 1.5])
    res = sim.simulate(model, ctrl.policy(), x0, 7.0, dt=0.001, control_dt=0.005)
    assert res.finished, res.message
    return res


@pytest.fixture(scope="module")
def esp_run():
    """The ESPcopter experiment (5.2.4) with bounded disturbances on thrust and body rates.

    ``delta_tau`` is the world-frame force of (4.1b) (``force_disturbance``), ``delta_omega``
    acts on the body-rate channels; both are drawn on the spheres of radius Delta_tau and
    Delta_omega (the largest norms allowed) and held 0.1 s. The curve (5.7) crosses itself, so
    the closest point is searched near the previous one (Section 5.1).
    """
    e = ESP
    field = VectorField(curves.named("espcopter"), speed=e["speed"],
                        gain=gains.atan(k_f=e["k_f"]))
    ctrl = Quadcopter(field, mass=e["mass"], k_v=e["k_v"], k_beta=e["k_beta"],
                      local_search=True)
    model = sim.Quadcopter(mass=e["mass"], floor=True, force_disturbance=RandomBounded(
        e["delta_tau"], dim=3, seed=2, on_sphere=True))
    omega_dist = PerChannel(4, [(slice(1, 4), RandomBounded(e["delta_omega"], dim=3, seed=1,
                                                            on_sphere=True))])
    res = sim.simulate(model, ctrl.policy(), model.make_state(e["x0"]), 12.0, dt=0.002,
                       control_dt=0.01, disturbance=omega_dist)
    assert res.finished, res.message
    return res


def test_knot_errors_converge_in_the_thesis_order(knot_run):
    res = knot_run
    S = res.signals
    # Figure 5.2: "the error with the fastest dynamics is the angle beta. After beta goes to 0
    # the velocity v starts to follow Phi. Only then, we observe that D goes to 0."
    # Measured: below 10 % at 0.47, 1.38, 2.15 s; below 1 % at 0.96, 2.58, 3.19 s.
    for fraction in (0.1, 0.01):
        t_beta = first_below(res.t, S["beta"], fraction * S["beta"][0])
        t_vel = first_below(res.t, S["speed_error"], fraction * S["speed_error"][0])
        t_D = first_below(res.t, S["D"], fraction * S["D"][0])
        assert t_beta < t_vel < t_D < res.t[-1], (fraction, t_beta, t_vel, t_D)
    assert S["speed_error"][0] == pytest.approx(KNOT["speed"])  # starts at rest


def test_knot_distance_ends_below_one_centimetre(knot_run):
    res = knot_run
    last = res.t >= res.t[-1] - 2.0   # the last 2 s, over a quarter of a lap at 4 m/s
    # the thesis' asymptotic convergence, up to the zero-order hold (see the fixture): measured
    # 0.5 to 4.5 mm along the lap
    assert res.signals["D"][last].max() < 0.01


def test_closed_loop_attitude_stays_orthonormal(knot_run, esp_run):
    # 7000 and 6000 steps of R exp(hat(omega) dt) with the Newton re-orthonormalization, under
    # a closed-loop command and a disturbed one: rounding stays at 1e-15, far below 1e-9
    for res in (knot_run, esp_run):
        _, _, R = sim.Quadcopter.unpack(res.x)
        assert orthonormality_error(R) < 1e-9
        np.testing.assert_allclose(np.linalg.det(R), 1.0, atol=1e-9)   # same reason


def test_disturbed_espcopter_stays_in_the_bounds_of_proposition_5(esp_run):
    res, e = esp_run, ESP
    S = res.signals
    m = e["mass"]
    # tau_max: the proof of (4.26) needs ||a_r|| <= tau_max / m; the largest m ||a_r|| met in
    # the run (0.57 N) is a little above the largest commanded thrust (0.53 N), tau = m z_b.a_r
    tau_max = m * float(np.linalg.norm(S["a_r"], axis=1).max())
    assert tau_max >= S["thrust"].max()
    d_beta = bounds.attitude_bound(e["delta_omega"], e["k_beta"])                 # (4.22)
    d_a = bounds.acceleration_bound(e["delta_tau"], e["delta_omega"], m, tau_max,
                                    e["k_beta"])                                    # (4.27)
    d_v = bounds.velocity_bound(d_a, e["k_v"])                                      # (4.6)
    d_D = bounds.quadcopter_distance_bound(gains.atan(k_f=e["k_f"]), e["speed"], e["k_v"],
                                           e["k_beta"], m, tau_max, e["delta_tau"],
                                           e["delta_omega"])                        # (4.29)
    # the thesis' tube for these numbers is 0.21 m (with its own tau_max)
    assert 0.15 < d_D < 0.35
    # Each error enters its set, beta (Lemma 14) and ||Phi - v|| (Lemma 10) during the take-off,
    # D (Proposition 5) next, and once all three are inside none of them leaves again
    # (positive invariance; the thesis: "once D is below the red line it does not go back").
    t_beta = first_below(res.t, S["beta"], d_beta)
    t_vel = first_below(res.t, S["speed_error"], d_v)
    t_D = first_below(res.t, S["D"], d_D)
    assert max(t_beta, t_vel) < t_D < 3.0, (t_beta, t_vel, t_D)
    inside = res.t >= t_D
    assert S["beta"][inside].max() < d_beta            # measured 0.13 < 0.16 rad
    assert S["speed_error"][inside].max() < d_v        # measured 0.14 < 0.32 m/s
    assert S["D"][inside].max() < d_D
    # and after the transient D is far inside the tube: measured 0.045 m against 0.29 m
    assert S["D"][res.t >= 5.0].max() < 0.5 * d_D
    # it takes off from the floor by itself and hovers at the curve's height, 0.6 m
    assert res.x[0, 2] == pytest.approx(0.02) and abs(res.x[-1, 2] - 0.6) < d_D


# ---------------------------------------------------------------------------------------------
# the control law at one instant
# ---------------------------------------------------------------------------------------------


def knot_controller(**kw):
    field = VectorField(curves.named("knot"), speed=KNOT["speed"], gain=gains.atan(k_f=1.0))
    return field, Quadcopter(field, mass=KNOT["mass"], k_v=KNOT["k_v"], k_beta=KNOT["k_beta"],
                             drag=KNOT["drag"], **kw)


def random_states(curve, n, seed, t=0.0, spread=0.3):
    rng = np.random.default_rng(seed)
    s = rng.uniform(*curve.interval, size=n)
    p = curve.point(s, t) + spread * rng.normal(size=(n, 3))
    v = rng.normal(size=(n, 3))
    R = exp_so3(0.4 * rng.normal(size=(n, 3)))
    return p, v, R


def test_thrust_is_the_projection_4_11_of_an_independent_a_r():
    field, ctrl = knot_controller()
    m, k_d, k_v = KNOT["mass"], KNOT["drag"], KNOT["k_v"]
    for p, v, R in zip(*random_states(field.curve, 5, seed=0), strict=True):
        cmd = ctrl(0.0, p, v, R)
        # a_r from the field's public queries: J v + k_v (Phi - v) + dPhi/dt + g e_z + k_d v / m
        phi = field.velocity(p)
        a_r = field.jacobian(p) @ v + k_v * (phi - v) + field.time_derivative(p) + G * E_Z \
            + k_d * v / m
        np.testing.assert_allclose(cmd.a_r, a_r, rtol=1e-12, atol=1e-12)   # same arithmetic
        np.testing.assert_allclose(cmd.thrust, m * R[:, 2] @ a_r, rtol=1e-12)  # (4.11)
        # and it is the least-squares thrust: the residual a_r - tau/m z_b is orthogonal to z_b
        assert abs((a_r - cmd.thrust / m * R[:, 2]) @ R[:, 2]) < 1e-12 * np.linalg.norm(a_r)


def test_reference_attitude_is_4_10():
    rng = np.random.default_rng(1)
    a_r = rng.normal(size=(50, 3)) * 5 + [0, 0, G]
    psi = rng.uniform(-np.pi, np.pi, size=50)
    R_r = reference_attitude(a_r, psi)
    w = np.stack([np.cos(psi), np.sin(psi), np.zeros(50)], axis=-1)
    # rounding only: orthonormal, det +1, z_r along a_r, x_r in span(w, z_r) with x_r.w > 0
    assert orthonormality_error(R_r) < 1e-14
    np.testing.assert_allclose(np.linalg.det(R_r), 1.0, atol=1e-14)
    np.testing.assert_allclose(R_r[..., 2], a_r / np.linalg.norm(a_r, axis=-1, keepdims=True),
                               atol=1e-15)
    np.testing.assert_allclose(np.sum(R_r[..., 1] * w, axis=-1), 0.0, atol=1e-15)
    assert np.all(np.sum(R_r[..., 0] * w, axis=-1) > 0)
    # hover: R_r is the yaw rotation by psi
    R_hover = reference_attitude([0.0, 0.0, G], 0.3)
    c, s = np.cos(0.3), np.sin(0.3)
    np.testing.assert_allclose(R_hover, [[c, -s, 0], [s, c, 0], [0, 0, 1]], atol=1e-15)


@pytest.mark.parametrize(("a_r", "psi"), [
    ([0.0, 3.0, 0.0], np.pi / 2),    # thrust axis horizontal along the heading (4.10 undefined)
    ([2.0, 0.0, 0.0], 0.0),
    ([0.0, 0.0, 0.0], 0.7),          # free fall: no thrust axis
])
def test_reference_attitude_is_a_rotation_where_4_10_is_undefined(a_r, psi):
    R_r = reference_attitude(a_r, psi, z_fallback=[0.0, 0.0, 1.0])
    assert np.all(np.isfinite(R_r))
    assert orthonormality_error(R_r) < 1e-14 and np.linalg.det(R_r) > 0   # rounding only
    if np.linalg.norm(a_r) > 0:
        np.testing.assert_allclose(R_r[:, 2], np.asarray(a_r) / np.linalg.norm(a_r))
    else:
        np.testing.assert_allclose(R_r[:, 2], E_Z)


def test_body_rates_equal_omega_r_on_the_reference_attitude():
    field, ctrl = knot_controller()
    for p, v, R in zip(*random_states(field.curve, 4, seed=2), strict=True):
        R_r = ctrl(0.0, p, v, R).R_r          # R_r depends on (t, p, v) only
        cmd = ctrl(0.0, p, v, R_r)
        assert cmd.beta < 1e-7                # log of a rotation that is I up to rounding
        # (4.18) with beta = 0: omega = omega_r (rounding of k_beta * rotvec ~ 1e-15)
        np.testing.assert_allclose(cmd.body_rates, cmd.omega_r, atol=1e-12)


def omega_r_oracle(ctrl, model, t0, x0, delta=1e-3, substeps=20):
    """omega_r from R_r along the trajectory the command itself produces, integrated finely.

    The command is held from ``x0`` and the model (4.1) integrated forwards and backwards
    (R exactly, p and v by RK4 on 20 substeps); R_r is recomputed at t0 +- delta, +- 2 delta and
    differentiated with the 5-point stencil; omega_r = R^T vee(dR_r/dt R_r^T) as in (4.15).
    """
    R0 = x0[6:15].reshape(3, 3)
    cmd = ctrl(t0, x0[:3], x0[3:6], R0)
    u = np.r_[cmd.thrust, cmd.body_rates]
    R_r = {}
    for k in (-2, -1, 1, 2):
        x = x0.copy()
        for _ in range(substeps):
            x = model.step(t0, x, u, k * delta / substeps)
        R_r[k] = ctrl(t0 + k * delta, x[:3], x[3:6], x[6:15].reshape(3, 3)).R_r
    dR = (-R_r[2] + 8.0 * R_r[1] - 8.0 * R_r[-1] + R_r[-2]) / (12.0 * delta)
    W = dR @ cmd.R_r.T
    return cmd.omega_r, R0.T @ vee(0.5 * (W - W.T))


@pytest.mark.parametrize(("name", "speed", "k_f", "t0", "heading"), [
    ("knot", 4.0, 1.0, 0.0, 0.0),            # static curve, analytic Jacobian, batched query
    ("eight", 1.2, 2.0, 0.0, "field"),       # static, heading along the field
    ("saddle", 2.1, 1.8, 40.0, 0.0),         # time-varying (5.6): queries at t +- h
])
def test_omega_r_matches_the_derivative_of_R_r_along_the_trajectory(name, speed, k_f, t0,
                                                                    heading):
    curve = curves.named(name)
    field = VectorField(curve, speed=speed, gain=gains.atan(k_f=k_f))
    ctrl = Quadcopter(field, mass=0.5, k_v=2.0, k_beta=5.0, drag=0.05, heading=heading)
    model = sim.Quadcopter(mass=0.5, drag=0.05)
    for p, v, R in zip(*random_states(curve, 3, seed=3, t=t0), strict=True):
        omega_r, oracle = omega_r_oracle(ctrl, model, t0, model.make_state(p, v, R))
        assert np.linalg.norm(omega_r) > 0.1    # a real rotation of the reference
        # The controller's central difference (h = 1e-4 s) errs by h^2/6 |d3R_r/dt3| (it
        # scales as h^2), the oracle's 5-point stencil by O(delta^4) ~ 1e-10 and its RK4
        # substeps by rounding: the difference measured at these states is <= 8e-8 rad/s.
        np.testing.assert_allclose(omega_r, oracle, atol=5e-7)


def test_attitude_law_near_beta_pi_is_k_beta_sin_beta_n():
    field, ctrl = knot_controller()
    p, v, _ = random_states(field.curve, 1, seed=4)
    p, v = p[0], v[0]
    R_r = ctrl(0.0, p, v, np.eye(3)).R_r
    n = np.array([1.0, -2.0, 0.5]) / np.linalg.norm([1.0, -2.0, 0.5])
    for beta in (np.pi - 1e-3, np.pi - 1e-8, np.pi):
        R = R_r @ exp_so3(-beta * n)          # R_e = R^T R_r = exp(beta hat(n))
        cmd = ctrl(0.0, p, v, R)
        assert np.all(np.isfinite(cmd.body_rates)) and np.isfinite(cmd.thrust)
        # log_so3 is accurate to rounding near pi (measured 1e-15)
        assert cmd.beta == pytest.approx(beta, abs=1e-12)
        # (4.18): omega - omega_r = k_beta sin(beta) n; at beta = pi the axis is +-n, and
        # sin(beta) n vanishes either way; the residual is rounding of R_e (measured 4e-15)
        np.testing.assert_allclose(cmd.body_rates - cmd.omega_r,
                                   KNOT["k_beta"] * np.sin(beta) * n, atol=1e-12)


def test_heading_field_points_x_r_along_the_horizontal_field():
    field, ctrl = knot_controller(heading="field")
    for p, v, R in zip(*random_states(field.curve, 5, seed=5), strict=True):
        cmd = ctrl(0.0, p, v, R)
        phi = field.velocity(p)
        w = np.array([phi[0], phi[1], 0.0]) / np.hypot(phi[0], phi[1])
        assert cmd.heading == pytest.approx(np.arctan2(phi[1], phi[0]), abs=1e-12)
        # (4.10): x_r is the unit vector orthogonal to the thrust axis closest to w, so the body
        # xz plane holds the field's horizontal direction and y_r is orthogonal to it
        z_r = cmd.R_r[:, 2]
        assert abs(cmd.R_r[:, 1] @ w) < 1e-12                       # rounding
        assert cmd.R_r[:, 0] @ w == pytest.approx(np.sqrt(1.0 - (w @ z_r) ** 2), abs=1e-12)
    assert heading_along_field(0.0, np.zeros(3), np.zeros(3), np.array([0.0, 0.0, 2.0])) == 0.0


def test_thrust_max_clips_the_thrust():
    field, ctrl = knot_controller(thrust_max=2.0)
    p, v, R = random_states(field.curve, 1, seed=6)
    cmd = ctrl(0.0, p[0], v[0], R[0])
    assert cmd.thrust == 2.0 and KNOT["mass"] * R[0][:, 2] @ cmd.a_r > 2.0


def test_bad_inputs_give_clear_errors():
    field, ctrl = knot_controller()
    p, v, R = np.array([1.0, 2.0, 0.5]), np.zeros(3), np.eye(3)
    with pytest.raises(ValueError, match=r"Expected `rotation` to have shape \(3, 3\)"):
        ctrl(0.0, p, v, np.eye(3)[:, :2])
    with pytest.raises(ValueError, match="`rotation`"):
        ctrl(0.0, p, v, np.eye(3).ravel())
    with pytest.raises(ValueError, match=r"`position` to have shape \(3,\)"):
        ctrl(0.0, p[:2], v, R)
    with pytest.raises(ValueError, match="`velocity`"):
        ctrl(0.0, p, [np.nan, 0, 0], R)
    with pytest.raises(ValueError, match="`t`"):
        ctrl(np.inf, p, v, R)
    planar = VectorField(curves.named("ellipse"), speed=1.0)
    with pytest.raises(ValueError, match="`field` to be a field in 3D"):
        Quadcopter(planar, mass=1.0, k_v=1.0, k_beta=1.0)
    for kwargs, name in (({"mass": -0.5}, "mass"), ({"k_v": 0.0}, "k_v"),
                         ({"k_beta": -1.0}, "k_beta"), ({"drag": -0.1}, "drag"),
                         ({"drag": lambda v: 0.0}, "drag"), ({"thrust_max": 0.0}, "thrust_max")):
        args = {"mass": 0.5, "k_v": 1.0, "k_beta": 1.0} | kwargs
        with pytest.raises(ValueError, match=f"`{name}`"):
            Quadcopter(field, **args)
    with pytest.raises(TypeError, match="heading"):
        Quadcopter(field, mass=0.5, k_v=1.0, k_beta=1.0, heading="north")
    with pytest.raises(TypeError, match="`field`"):
        Quadcopter(object(), mass=0.5, k_v=1.0, k_beta=1.0)
