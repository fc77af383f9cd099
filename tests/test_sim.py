"""Tests of vfnav.sim: models against closed forms, the simulator's ZOH, stops, inputs, logs."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.linalg import expm

from vfnav import sim
from vfnav.rotations import exp_so3, rotx
from vfnav.sim import (
    Constant,
    DoubleIntegrator,
    JointArm,
    PerChannel,
    Quadcopter,
    RandomBounded,
    SingleIntegrator,
    SkidSteer,
    Step,
    StopReason,
    Unicycle,
    WorstCase,
    simulate,
)

# Steps that are exact in exact arithmetic (held inputs on integrators, unicycle arcs, the
# exponential of a constant body rate) accumulate only rounding: ~1e-16 per step over at most a
# few thousand steps on O(1) to O(10) numbers. This leaves a margin of 100 over that.
EXACT_STEPS = 1e-11


def constant(u):
    u = np.asarray(u, dtype=float)
    return lambda t, x, memory: Step(u=u)


# ---------------------------------------------------------------------------------------------
# quadcopter (4.1)
# ---------------------------------------------------------------------------------------------


def test_quadcopter_hover_stays_put():
    quad = Quadcopter(mass=0.5, drag=0.05)
    x0 = quad.make_state([1.0, -2.0, 3.0], R=rotx(0.0))
    res = simulate(quad, constant([quad.hover_thrust, 0, 0, 0]), x0, 5.0, dt=0.01)
    assert res.reason is StopReason.FINISHED
    # tau/m - g cancels to rounding, so the state is constant to rounding
    np.testing.assert_allclose(res.x, np.broadcast_to(x0, res.x.shape), atol=EXACT_STEPS)


def test_quadcopter_constant_body_rate_gives_the_exponential():
    rng = np.random.default_rng(0)
    R0 = exp_so3(rng.normal(size=3))
    omega = np.array([0.7, -1.3, 2.1])
    quad = Quadcopter(mass=1.0)
    x0 = quad.make_state([0, 0, 10.0], R=R0)
    res = simulate(quad, constant([quad.hover_thrust, *omega]), x0, 2.0, dt=0.001)
    _, _, R = Quadcopter.unpack(res.x)
    expected = R0 @ exp_so3(res.t[:, None] * omega)  # R(t) = R0 exp(hat(omega) t)
    # exact attitude integration: only rounding over 2000 steps (see EXACT_STEPS); the brief
    # asks for 1e-12, met here
    np.testing.assert_allclose(R, expected, atol=1e-12)


def test_quadcopter_attitude_stays_orthonormal_over_a_long_run():
    rng = np.random.default_rng(1)
    omegas = rng.normal(scale=3.0, size=(2001, 3))
    quad = Quadcopter(mass=1.0)

    def policy(t, x, memory):
        return Step(u=np.r_[0.0, omegas[memory]], memory=memory + 1)  # free fall, tumbling

    res = simulate(quad, policy, quad.make_state([0, 0, 0]), 200.0, dt=0.05, control_dt=0.1,
                   memory0=0, divergence_radius=np.inf)
    assert res.reason is StopReason.FINISHED and res.t[-1] == pytest.approx(200.0)
    _, _, R = Quadcopter.unpack(res.x)
    err = np.abs(np.swapaxes(R, -1, -2) @ R - np.eye(3)).max()
    # the Newton re-orthonormalization keeps rounding from drifting over 4000 steps
    assert err < 1e-12
    np.testing.assert_allclose(np.linalg.det(R), 1.0, atol=1e-12)  # same reason


def test_quadcopter_free_fall_reaches_terminal_velocity():
    m, k_d, g = 0.5, 5.0, 9.81  # time constant m / k_d = 0.1 s
    quad = Quadcopter(mass=m, g=g, drag=k_d)
    res = simulate(quad, constant([0, 0, 0, 0]), quad.make_state([0, 0, 100.0]), 3.0, dt=0.001)
    v_z = res.x[:, 5]
    v_term = -m * g / k_d
    closed_form = v_term * (1.0 - np.exp(-k_d / m * res.t))
    # RK4 global error ~ (k_d/m dt)^4 / 120 * |v_term| ~ 1e-11; 1e-9 leaves margin
    np.testing.assert_allclose(v_z, closed_form, atol=1e-9)
    # after 30 time constants the distance to v_term is |v_term| e^-30 ~ 1e-13
    assert v_z[-1] == pytest.approx(v_term, abs=1e-9)
    # a callable drag f_d(v) = -k_d v gives the same run (to rounding)
    quad2 = Quadcopter(mass=m, g=g, drag=lambda v: -k_d * v)
    res2 = simulate(quad2, constant([0, 0, 0, 0]), quad2.make_state([0, 0, 100.0]), 0.5)
    np.testing.assert_allclose(res2.x, res.x[: res2.t.size], atol=EXACT_STEPS)


def test_quadcopter_force_disturbance_is_a_world_force():
    m = 2.0
    quad = Quadcopter(mass=m, force_disturbance=Constant([1.0, 0.0, 0.0]))
    res = simulate(quad, constant([quad.hover_thrust, 0, 0, 0]), quad.make_state([0, 0, 1.0]),
                   1.0, dt=0.01)
    # constant acceleration 1/m along x: RK4 integrates it exactly
    np.testing.assert_allclose(res.x[:, 0], res.t**2 / (2 * m), atol=EXACT_STEPS)


def test_quadcopter_floor_contact_rest_and_take_off():
    m, g = 0.0395, 9.81  # the ESPcopter
    quad = Quadcopter(mass=m, g=g, floor=True)
    t_lift = 1.0

    def policy(t, x, memory):
        # below hover thrust and tilted while on the floor, then twice hover thrust, level
        if t < t_lift:
            return Step(u=np.array([0.5 * m * g, 0.0, 0.0, 0.0]))
        return Step(u=np.array([2.0 * m * g, 0.0, 0.0, 0.0]))

    x0 = quad.make_state([-0.45, 0.78, 0.02], R=rotx(0.2))  # 2 cm above the floor
    res = simulate(quad, policy, x0, 1.5, dt=0.001)
    p, v, _ = Quadcopter.unpack(res.x)
    on_floor = (res.t > 0.2) & (res.t <= t_lift)  # it has dropped 2 cm well before 0.2 s
    np.testing.assert_array_equal(p[on_floor, 2], 0.0)
    np.testing.assert_array_equal(v[on_floor], 0.0)
    # static friction: the tilted thrust does not make it creep along the floor (it drifted a
    # little while dropping the 2 cm)
    np.testing.assert_array_equal(p[on_floor, :2], np.broadcast_to(p[on_floor][0, :2],
                                                                   (on_floor.sum(), 2)))
    # take-off: the thrust is tilted by 0.2 rad, the net vertical acceleration is
    # 2 g cos(0.2) - g, from rest at z = 0 (exact for RK4 with a constant acceleration)
    after = res.t >= t_lift
    a_z = 2 * g * np.cos(0.2) - g
    np.testing.assert_allclose(p[after, 2], 0.5 * a_z * (res.t[after] - t_lift) ** 2,
                               atol=EXACT_STEPS)
    assert np.all(p[:, 2] >= 0.0)


def test_quadcopter_touchdown_is_inelastic():
    quad = Quadcopter(mass=1.0, floor=True, floor_height=0.5)
    res = simulate(quad, constant([0, 0, 0, 0]), quad.make_state([0, 0, 1.0], v=[1, 0, 0]), 1.0)
    p, v, _ = Quadcopter.unpack(res.x)
    assert np.all(p[:, 2] >= 0.5)
    landed = p[:, 2] == 0.5
    assert landed[-1] and np.all(v[landed] == 0.0)


# ---------------------------------------------------------------------------------------------
# integrators and the zero-order hold
# ---------------------------------------------------------------------------------------------


class LinearModel(sim.ModelBase):
    """x' = A x + B u, a user model that relies on the default RK4 step."""

    def __init__(self, A, B):
        self.A, self.B = np.asarray(A, float), np.asarray(B, float)
        self.state_dim, self.input_dim = self.B.shape

    def derivative(self, t, x, u):
        return self.A @ x + self.B @ u

    def position(self, x):
        return np.asarray(x)[..., :1]


def test_rk4_on_a_linear_system_matches_the_exact_solution():
    w = 2.0
    model = LinearModel([[0, 1], [-w * w, -0.1]], [[0], [1]])
    x0 = np.array([1.0, 0.0])
    errors = []
    for dt in (0.02, 0.01):
        res = simulate(model, constant([0.0]), x0, 10.0, dt=dt, control_dt=10 * dt)
        flow = expm(model.A * 10 * dt)  # exact flow over one logged interval
        exact = [x0]
        for _ in res.t[1:]:
            exact.append(flow @ exact[-1])
        errors.append(np.abs(res.x - np.array(exact)).max())
    # RK4 global error ~ C (w dt)^4 over 10 s: measured 5e-7 at dt = 0.02
    assert errors[0] < 1e-6
    # fourth order: halving dt divides the error by 2^4 = 16 (12..20 allows the O(dt^5) rest)
    assert 12.0 < errors[0] / errors[1] < 20.0


def test_zoh_calls_the_policy_at_the_control_rate_only():
    calls = []

    def policy(t, x, memory):
        calls.append(t)
        return Step(u=np.array([t]))  # x' = t_k held over each control period

    dt, control_dt = 0.001, 0.01
    res = simulate(SingleIntegrator(1), policy, [0.0], 1.0, dt=dt, control_dt=control_dt)
    # 100 control periods plus the call at the final time that fills the last log row
    assert len(calls) == 101 and res.t.shape == (101,)
    np.testing.assert_allclose(calls, np.arange(101) * control_dt, atol=1e-12)  # k * 0.01
    # held input: x(1) = sum_k t_k control_dt (a Riemann sum, not the integral 0.5)
    expected = np.sum(np.arange(100) * control_dt) * control_dt
    assert res.x[-1, 0] == pytest.approx(expected, abs=EXACT_STEPS)
    np.testing.assert_allclose(res.t, calls, atol=0)


def test_double_integrator_constant_acceleration():
    res = simulate(DoubleIntegrator(2), constant([1.0, -2.0]), np.zeros(4), 2.0, dt=0.01)
    t = res.t[:, None]
    np.testing.assert_allclose(res.position(), 0.5 * t**2 * [1.0, -2.0], atol=EXACT_STEPS)
    np.testing.assert_allclose(res.x[:, 2:], t * [1.0, -2.0], atol=EXACT_STEPS)


# ---------------------------------------------------------------------------------------------
# ground robots
# ---------------------------------------------------------------------------------------------


def test_unicycle_straight_line_and_circle():
    th0 = 0.3
    res = simulate(Unicycle(), constant([0.5, 0.0]), [1.0, 2.0, th0], 4.0, dt=0.01)
    t = res.t
    np.testing.assert_allclose(res.x[:, 0], 1.0 + 0.5 * t * np.cos(th0), atol=EXACT_STEPS)
    np.testing.assert_allclose(res.x[:, 1], 2.0 + 0.5 * t * np.sin(th0), atol=EXACT_STEPS)

    v, w, d = 0.8, 0.4, 0.3
    uni = Unicycle(d=d)
    res = simulate(uni, constant([v, w]), [0.0, 0.0, th0], 20.0, dt=0.01, control_dt=0.1)
    t = res.t
    th = th0 + w * t
    np.testing.assert_allclose(res.x[:, 0], v / w * (np.sin(th) - np.sin(th0)), atol=EXACT_STEPS)
    np.testing.assert_allclose(res.x[:, 1], -v / w * (np.cos(th) - np.cos(th0)), atol=EXACT_STEPS)
    np.testing.assert_allclose(res.x[:, 2], th, atol=EXACT_STEPS)
    # control point of (2.1): d ahead of the centre
    P = res.position()
    assert P.shape == (t.size, 2)
    np.testing.assert_allclose(P, res.x[:, :2] + d * np.stack([np.cos(th), np.sin(th)], -1),
                               atol=EXACT_STEPS)


def test_wheel_map_5_9():
    a, b = 0.43, 0.36
    c = (a * a + b * b) / (2 * b)  # the entry of (5.9)
    body = np.array([0.3, 0.5])
    wheels = sim.skid_steer_wheel_speeds(body, a, b)
    # (5.9): v_right = v + c omega, v_left = v - c omega; returned as [v_left, v_right]
    np.testing.assert_allclose(wheels, [0.3 - c * 0.5, 0.3 + c * 0.5], atol=1e-15)
    np.testing.assert_allclose(sim.skid_steer_body_velocity(wheels, a, b), body, atol=1e-15)
    rng = np.random.default_rng(2)
    many = rng.normal(size=(10, 2))
    np.testing.assert_allclose(
        sim.skid_steer_wheel_speeds(sim.skid_steer_body_velocity(many, a, b), a, b), many,
        atol=1e-15,  # a 2x2 linear map and its inverse: rounding only
    )


def test_skid_steer_moves_like_a_unicycle_with_the_mapped_velocity():
    a, b, d = 0.43, 0.36, 0.3
    v, w = 0.3, 0.5
    wheels = sim.skid_steer_wheel_speeds([v, w], a, b)
    x0 = [0.5, -0.2, 1.0]
    res = simulate(SkidSteer(a, b, d), constant(wheels), x0, 10.0, dt=0.01)
    ref = simulate(Unicycle(d), constant([v, w]), x0, 10.0, dt=0.01)
    # same exact arcs; the wheel map round trip adds rounding only
    np.testing.assert_allclose(res.x, ref.x, atol=EXACT_STEPS)
    np.testing.assert_allclose(res.position(), ref.position(), atol=EXACT_STEPS)
    # equal wheel speeds: straight line; opposite: turn in place at omega = b dv / (a^2 + b^2)
    straight = simulate(SkidSteer(a, b), constant([0.4, 0.4]), [0, 0, 0], 1.0)
    np.testing.assert_allclose(straight.x[-1], [0.4, 0, 0], atol=EXACT_STEPS)
    spin = simulate(SkidSteer(a, b), constant([-0.1, 0.1]), [0, 0, 0], 1.0)
    np.testing.assert_allclose(spin.x[-1], [0, 0, b * 0.2 / (a * a + b * b)], atol=EXACT_STEPS)


def test_skid_steer_slip_freezes_the_robot():
    robot = SkidSteer(slip=[(1.0, 2.0), (3.0, 3.5)])
    res = simulate(robot, constant([0.5, 0.5]), [0.0, 0.0, 0.0], 4.0, dt=0.01)
    x = res.x[:, 0]
    for t0, t1 in robot.slip:
        inside = (res.t >= t0) & (res.t <= t1)
        np.testing.assert_array_equal(x[inside], x[inside][0])
    # it moved only outside the 1.5 s of slip
    assert x[-1] == pytest.approx(0.5 * (4.0 - 1.5), abs=EXACT_STEPS)
    assert robot.slipping(1.5) and not robot.slipping(2.0)


def test_joint_arm_clips_joint_velocities():
    arm = JointArm(3, q_dot_max=[1.0, 2.0, 0.5])
    res = simulate(arm, constant([10.0, -10.0, 0.1]), np.zeros(3), 1.0, dt=0.01)
    np.testing.assert_allclose(res.u[0], [1.0, -2.0, 0.1])  # logged applied input is clipped
    np.testing.assert_allclose(res.u_command[0], [10.0, -10.0, 0.1])
    np.testing.assert_allclose(res.x[-1], [1.0, -2.0, 0.1], atol=EXACT_STEPS)


# ---------------------------------------------------------------------------------------------
# the simulator: stops, applied input, logs, memory
# ---------------------------------------------------------------------------------------------


def test_non_finite_command_stops_the_run():
    def policy(t, x, memory):
        return Step(u=np.array([np.nan if t >= 0.5 else 1.0]))

    res = simulate(SingleIntegrator(1), policy, [0.0], 2.0, dt=0.01)
    assert res.reason is StopReason.NON_FINITE and "policy" in res.message
    assert res.t[-1] == pytest.approx(0.5)
    assert np.isnan(res.u_command[-1, 0]) and np.all(np.isfinite(res.x))


def test_non_finite_state_stops_the_run():
    res = simulate(SingleIntegrator(1), constant([1.0]), [0.0], 1.0, dt=0.01,
                   disturbance=lambda t, x: np.array([np.inf if t > 0.3 else 0.0]))
    assert res.reason is StopReason.NON_FINITE and "state" in res.message
    assert not np.isfinite(res.x[-1, 0]) and np.all(np.isnan(res.u[-1]))


def test_divergence_stops_the_run():
    def policy(t, x, memory):
        return Step(u=10.0 * x, signals={"D": float(np.linalg.norm(x))})  # x grows like e^10t

    res = simulate(SingleIntegrator(2), policy, [1.0, 0.0], 5.0, dt=0.001, divergence_radius=100)
    assert res.reason is StopReason.DIVERGED
    norms = np.linalg.norm(res.position(), axis=-1)
    assert norms[-1] > 100 and np.all(norms[:-1] <= 100)
    assert res.t[-1] == pytest.approx(np.log(100) / 10, abs=0.01)  # ~0.46 s, to a few steps
    assert np.isnan(res.signals["D"][-1])  # no policy call at the stopping state


def test_model_divergence_hook_stops_the_run():
    # A model's own limits (ModelBase.diverged): a single integrator at 2 m/s that counts as
    # diverged beyond |x| > 1.001 m (not 1 m: 2 t on the 1 ms grid reaches 1 m at t = 0.5 s up
    # to rounding). |x| = 2 t passes it first at t = 0.501 s, far inside the generic
    # divergence_radius.
    class Limited(SingleIntegrator):
        def diverged(self, x):
            n = float(np.linalg.norm(x))
            return f"|x| = {n:.4f} m > 1.001 m" if n > 1.001 else None

    assert SingleIntegrator(1).diverged(np.array([1e9])) is None   # default: no limits
    res = simulate(Limited(1), lambda t, x, m: np.array([2.0]), [0.0], 5.0, dt=0.001)
    assert res.reason is sim.StopReason.DIVERGED
    assert res.message == "|x| = 1.0020 m > 1.001 m at t = 0.501 s"
    assert res.t[-1] == pytest.approx(0.501) and np.isnan(res.u[-1]).all()
    assert abs(res.x[-2, 0]) <= 1.001 < abs(res.x[-1, 0])


def test_failures_zero_the_applied_input():
    res = simulate(SingleIntegrator(1), constant([1.0]), [0.0], 1.0, dt=0.01,
                   failures=[(0.2, 0.5)])
    inside = (res.t >= 0.2 - 1e-9) & (res.t < 0.5 - 1e-9)  # 1e-9: times are k * 0.01
    np.testing.assert_array_equal(res.u[inside], 0.0)
    np.testing.assert_array_equal(res.u_command, 1.0)
    np.testing.assert_array_equal(res.u[~inside], 1.0)
    assert res.x[-1, 0] == pytest.approx(0.7, abs=EXACT_STEPS)


def test_saturation_clips_the_applied_input():
    model = SingleIntegrator(2)
    by_norm = simulate(model, constant([3.0, 4.0]), [0, 0], 0.1, saturation=0.5)
    np.testing.assert_allclose(by_norm.u[0], [0.3, 0.4], atol=1e-15)  # rounding of a rescale
    per_channel = simulate(model, constant([3.0, -4.0]), [0, 0], 0.1, saturation=[1.0, 2.0])
    np.testing.assert_array_equal(per_channel.u[0], [1.0, -2.0])
    box = simulate(model, constant([3.0, -4.0]), [0, 0], 0.1, saturation=[[0, -1], [2, np.inf]])
    np.testing.assert_array_equal(box.u[0], [2.0, -1.0])
    # disturbance first, then saturation
    dist = simulate(model, constant([0.4, 0.0]), [0, 0], 0.1, saturation=0.5,
                    disturbance=Constant([0.4, 0.0]))
    np.testing.assert_allclose(dist.u[0], [0.5, 0.0], atol=1e-15)


def test_signals_are_stacked_and_memory_is_threaded():
    def policy(t, x, memory):
        return Step(
            u=np.zeros(2),
            memory=memory + 1,
            signals={"count": memory, "Phi": np.ones(2), "J": np.eye(2), "D": 0.5},
        )

    res = simulate(SingleIntegrator(2), policy, [0, 0], 1.0, dt=0.01, control_dt=0.05,
                   memory0=10)
    K = res.t.size
    assert K == 21
    assert res.signals["count"].shape == (K,) and res.signals["D"].shape == (K,)
    assert res.signals["Phi"].shape == (K, 2) and res.signals["J"].shape == (K, 2, 2)
    np.testing.assert_array_equal(res.signals["count"], 10 + np.arange(K))
    assert res.x.shape == (K, 2) and res.u.shape == (K, 2) and res.u_command.shape == (K, 2)


def test_changing_signal_keys_is_an_error():
    def policy(t, x, memory):
        return Step(u=np.zeros(1), signals={"a": 1.0} if t == 0 else {"b": 1.0})

    with pytest.raises(ValueError, match="`policy`"):
        simulate(SingleIntegrator(1), policy, [0.0], 0.1, dt=0.01)


def test_policy_can_stop_and_may_return_a_plain_array():
    def policy(t, x, memory):
        return Step(u=np.ones(1), stop=t >= 0.3 - 1e-9)

    res = simulate(SingleIntegrator(1), policy, [0.0], 1.0, dt=0.01, control_dt=0.1)
    assert res.reason is StopReason.STOPPED_BY_POLICY and res.t[-1] == pytest.approx(0.3)
    plain = simulate(SingleIntegrator(1), lambda t, x, m: [2.0], [0.0], 1.0, dt=0.1)
    assert plain.finished and plain.x[-1, 0] == pytest.approx(2.0, abs=EXACT_STEPS)


def test_progress_reports_fractions():
    seen = []
    simulate(SingleIntegrator(1), constant([0.0]), [0.0], 1.0, dt=1e-4, progress=seen.append)
    # about once per thousandth of the 10 000 steps, not once per step
    assert seen == sorted(seen) and seen[-1] == 1.0 and 900 <= len(seen) <= 1001


# ---------------------------------------------------------------------------------------------
# disturbances
# ---------------------------------------------------------------------------------------------


def test_random_bounded_is_bounded_held_and_deterministic():
    d = RandomBounded(0.65, dim=3, seed=4, hold=0.1)
    ts = np.arange(0, 10, 0.01)
    vals = np.array([d(t, None) for t in ts])
    assert np.all(np.linalg.norm(vals, axis=-1) <= 0.65)
    blocks = vals.reshape(100, 10, 3)  # 10 samples per hold interval
    np.testing.assert_array_equal(blocks, np.broadcast_to(blocks[:, :1], blocks.shape))
    assert len({tuple(b[0]) for b in blocks}) == 100
    # a pure function of t: another instance, queried backwards, gives the same values
    d2 = RandomBounded(0.65, dim=3, seed=4, hold=0.1)
    np.testing.assert_array_equal([d2(t, None) for t in ts[::-1]], vals[::-1])
    assert not np.allclose(RandomBounded(0.65, dim=3, seed=5)(0.0, None), vals[0])
    sphere = RandomBounded(2.0, dim=2, on_sphere=True)
    assert np.linalg.norm(sphere(1.234, None)) == pytest.approx(2.0, abs=1e-15)


def test_worst_case_and_per_channel():
    wc = WorstCase(lambda t, x: -np.asarray(x), bound=0.3)
    np.testing.assert_allclose(wc(0.0, np.array([3.0, 4.0])), [-0.18, -0.24], atol=1e-15)
    np.testing.assert_array_equal(wc(0.0, np.zeros(2)), 0.0)
    pc = PerChannel(4, [(0, Constant([0.008])), (slice(1, 4), Constant([0.1, 0.2, 0.3]))])
    np.testing.assert_array_equal(pc(0.0, None), [0.008, 0.1, 0.2, 0.3])
    only_rates = PerChannel(4, [((1, 3), Constant([1.0, 2.0]))])
    np.testing.assert_array_equal(only_rates(0.0, None), [0.0, 1.0, 0.0, 2.0])
    with pytest.raises(ValueError, match="parts"):
        PerChannel(4, [(0, Constant([1.0])), ((0, 1), Constant([1.0, 2.0]))])


def test_quadcopter_body_rate_disturbance_through_per_channel():
    quad = Quadcopter(mass=1.0)
    delta_omega = np.array([0.0, 0.0, 0.65])
    res = simulate(quad, constant([quad.hover_thrust, 0, 0, 0]), quad.make_state([0, 0, 1]),
                   1.0, dt=0.01, disturbance=PerChannel(4, [(slice(1, 4), Constant(delta_omega))]))
    np.testing.assert_allclose(res.u[:, 1:], np.broadcast_to(delta_omega, (res.t.size, 3)))
    _, _, R = Quadcopter.unpack(res.x)
    # yaw at 0.65 rad/s with the thrust vertical: R = exp(hat(delta_omega) t), hover unchanged
    np.testing.assert_allclose(R[-1], exp_so3(delta_omega * res.t[-1]), atol=EXACT_STEPS)
    np.testing.assert_allclose(res.position(), np.broadcast_to([0, 0, 1], (res.t.size, 3)),
                               atol=EXACT_STEPS)


# ---------------------------------------------------------------------------------------------
# bad input
# ---------------------------------------------------------------------------------------------


@pytest.mark.parametrize(
    ("call", "name"),
    [
        (lambda: Quadcopter(mass=-1.0), "mass"),
        (lambda: Quadcopter(mass=1.0, drag=-0.1), "drag"),
        (lambda: Quadcopter(mass=1.0, floor=1), "floor"),
        (lambda: SkidSteer(b=0.0), "b"),
        (lambda: SkidSteer(slip=[(2.0, 1.0)]), "slip[0]"),
        (lambda: Unicycle(d=np.nan), "d"),
        (lambda: JointArm(2, q_dot_max=[1.0, -1.0]), "q_dot_max"),
        (lambda: SingleIntegrator(0), "dim"),
        (lambda: RandomBounded(-1.0), "bound"),
        (lambda: sim.skid_steer_wheel_speeds([1.0, 2.0, 3.0]), "body"),
    ],
)
def test_bad_model_arguments_name_the_argument(call, name):
    with pytest.raises(ValueError, match=f"`{name.replace('[', '.').replace(']', '.')}`"):
        call()


@pytest.mark.parametrize(
    ("kwargs", "name"),
    [
        ({"control_dt": 0.0015}, "control_dt"),
        ({"control_dt": 0.0005}, "control_dt"),
        ({"x0": [0.0, 0.0, 0.0]}, "x0"),
        ({"x0": [np.nan, 0.0]}, "x0"),
        ({"x0": [[0.0, 0.0]]}, "x0"),
        ({"duration": -1.0}, "duration"),
        ({"dt": 0.0}, "dt"),
        ({"failures": [(0.5, 0.2)]}, "failures.0."),
        ({"saturation": [1.0, 2.0, 3.0]}, "saturation"),
        ({"divergence_radius": 0.0}, "divergence_radius"),
        ({"policy": lambda t, x, m: np.zeros(3)}, "policy"),
        ({"disturbance": lambda t, x: np.zeros(3)}, "disturbance"),
    ],
)
def test_bad_simulate_arguments_name_the_argument(kwargs, name):
    args = {"model": SingleIntegrator(2), "policy": constant([0.0, 0.0]), "x0": [0.0, 0.0],
            "duration": 1.0}
    args.update(kwargs)
    with pytest.raises(ValueError, match=f"`{name}`"):
        simulate(**args)


def test_quadcopter_x0_must_hold_a_rotation():
    quad = Quadcopter(mass=1.0)
    x0 = np.zeros(15)  # R = 0
    with pytest.raises(ValueError, match="`x0`"):
        simulate(quad, constant([0, 0, 0, 0]), x0, 1.0)
