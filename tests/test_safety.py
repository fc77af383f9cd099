"""Safety by construction: command limits, finite commands, early refusal of bad input.

Each test guards one case named in its name; the property tests draw bounded random states.
"""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from vfnav import VectorField, control, curves, gains, sim
from vfnav.curves._library import letter
from vfnav.field import AugmentedField
from vfnav.rotations import exp_so3

# ---------------------------------------------------------------------------------------------
# 1. quadcopter thrust and body rates
# ---------------------------------------------------------------------------------------------

UPSIDE_DOWN = np.diag([1.0, -1.0, -1.0])   # body z along world -z


@pytest.fixture(scope="module")
def knot_field():
    return VectorField(curves.named("knot"), speed=4.0, gain=gains.atan(1.0))


def quads(field, **kw):
    args = {"mass": 0.5, "k_v": 2.0, "k_beta": 5.0, "drag": 0.05} | kw
    fast = control.Quadcopter(field, **args)
    slow = control.Quadcopter(field, compiled=False, **args)
    assert fast.compiled and not slow.compiled
    return fast, slow


def test_quadcopter_upside_down_at_rest_commands_zero_thrust_not_negative(knot_field):
    # (4.11) alone gives m z_b . a_r ~ -m g = -4.9 N here; both paths must clip it to 0.
    for ctrl in quads(knot_field):
        cmd = ctrl(0.0, [3.0, 3.0, 1.0], np.zeros(3), UPSIDE_DOWN)
        assert cmd.thrust == 0.0
        assert cmd.thrust_saturated


def test_quadcopter_hover_is_not_reported_saturated(knot_field):
    for ctrl in quads(knot_field, thrust_max=20.0):
        cmd = ctrl(0.0, [3.0, 3.0, 1.0], np.zeros(3), np.eye(3))
        assert 0.0 < cmd.thrust < 20.0
        assert not cmd.thrust_saturated


def test_quadcopter_thrust_min_is_the_floor_of_the_command(knot_field):
    for ctrl in quads(knot_field, thrust_min=1.5):
        assert ctrl(0.0, [3.0, 3.0, 1.0], np.zeros(3), UPSIDE_DOWN).thrust == 1.5


def test_quadcopter_per_axis_rate_limits_saturate_each_component(knot_field):
    limits = np.array([0.2, 0.3, 0.1])
    R = exp_so3([1.2, -0.4, 0.3])          # a large attitude error: rates of order k_beta
    fast, slow = quads(knot_field, rate_max=limits)
    a = fast(0.0, [3.0, 3.0, 1.0], [1.0, -2.0, 0.5], R)
    b = slow(0.0, [3.0, 3.0, 1.0], [1.0, -2.0, 0.5], R)
    for cmd in (a, b):
        assert np.all(np.abs(cmd.body_rates) <= limits)
        assert cmd.rates_saturated
    # Saturation at the limits is exact (clipping), so the two paths agree to the bit there.
    np.testing.assert_array_equal(a.body_rates, b.body_rates)


def test_quadcopter_policy_logs_saturation_signals(knot_field):
    ctrl = control.Quadcopter(knot_field, mass=0.5, k_v=2.0, k_beta=5.0, rate_max=0.5)
    x = sim.Quadcopter(mass=0.5).make_state([3.0, 3.0, 1.0], R=UPSIDE_DOWN)
    step = ctrl.policy()(0.0, x, None)
    assert step.signals["thrust_saturated"] is True
    assert step.u[0] == 0.0


@pytest.mark.parametrize("kw, match", [
    ({"thrust_min": -1.0}, "thrust_min"),
    ({"thrust_min": 5.0, "thrust_max": 4.0}, "thrust_min"),
    ({"rate_max": 0.0}, "rate_max"),
    ({"rate_max": [1.0, 2.0]}, "rate_max"),
])
def test_quadcopter_refuses_bad_limits(knot_field, kw, match):
    with pytest.raises(ValueError, match=match):
        control.Quadcopter(knot_field, mass=0.5, k_v=2.0, k_beta=5.0, **kw)


def test_sim_quadcopter_applies_negative_thrust_as_zero():
    model = sim.Quadcopter(mass=0.5)
    x = model.make_state([0.0, 0.0, 5.0])
    free_fall = model.step(0.0, x, np.array([0.0, 0, 0, 0]), 0.01)
    pulled = model.step(0.0, x, np.array([-10.0, 0, 0, 0]), 0.01)
    np.testing.assert_array_equal(pulled, free_fall)
    np.testing.assert_array_equal(model.derivative(0.0, x, np.array([-10.0, 0, 0, 0])),
                                  model.derivative(0.0, x, np.zeros(4)))


def test_scenario_quadcopter_controller_takes_thrust_min_and_rate_max():
    from vfnav.scenarios import schema as S

    c = S.QuadcopterController(type="quadcopter", k_v=2.0, k_beta=5.0, thrust_min=0.5,
                               rate_max=[1.0, 1.0, 0.5])
    assert c.thrust_min == 0.5 and c.rate_max == [1.0, 1.0, 0.5]
    with pytest.raises(ValueError):
        S.QuadcopterController(type="quadcopter", k_v=2.0, k_beta=5.0, rate_max=-1.0)


@settings(max_examples=60, deadline=None)
@given(p=st.lists(st.floats(-6, 6), min_size=3, max_size=3),
       v=st.lists(st.floats(-8, 8), min_size=3, max_size=3),
       w=st.lists(st.floats(-3.1, 3.1), min_size=3, max_size=3))
def test_property_quadcopter_thrust_nonnegative_and_rates_within_limits(knot_field, p, v, w):
    limits = np.array([2.0, 2.0, 1.0])
    ctrl = control.Quadcopter(knot_field, mass=0.5, k_v=2.0, k_beta=5.0, drag=0.05,
                              rate_max=limits)
    cmd = ctrl(0.0, p, v, exp_so3(w))
    assert cmd.thrust >= 0.0
    assert np.all(np.abs(cmd.body_rates) <= limits)


# ---------------------------------------------------------------------------------------------
# 2. ground controllers' limits
# ---------------------------------------------------------------------------------------------


@pytest.fixture(scope="module")
def circle_field():
    return VectorField(curves.named("circle", radius=2.0), speed=1.0, gain=gains.atan(2.0))


# Near the circle (radius 2, travelled counter-clockwise: the field at (2, 0.5) is about +y).
BEHIND = np.array([2.0, 0.5, -np.pi / 2])   # facing -y: the field points behind the robot
SIDE = np.array([2.0, 0.5, 0.0])            # facing +x: the field is to the robot's left


def test_diffdrive_without_limits_is_the_thesis_law(circle_field):
    ctl = control.DifferentialDrive(circle_field, d=0.2)
    u, rec, _ = ctl(0.0, BEHIND)
    np.testing.assert_array_equal(
        u, control.feedback_linearization(rec.velocity, BEHIND[2], 0.2))


def test_diffdrive_speed_limits_bound_v_and_omega(circle_field):
    free = control.DifferentialDrive(circle_field, d=0.05)
    u0, _, _ = free(0.0, SIDE)
    assert abs(u0[1]) > 1.0    # the unlimited law turns faster than the limit below
    ctl = control.DifferentialDrive(circle_field, d=0.05, v_max=0.3, omega_max=1.0)
    u, _, _ = ctl(0.0, SIDE)
    assert abs(u[0]) <= 0.3 and abs(u[1]) <= 1.0


def test_diffdrive_no_reverse_turns_in_place_when_field_points_behind(circle_field):
    free = control.DifferentialDrive(circle_field, d=0.2)
    u0, rec, _ = free(0.0, BEHIND)
    assert u0[0] < 0.0       # the thesis law drives backwards here
    ctl = control.DifferentialDrive(circle_field, d=0.2, reverse=False)
    u, _, _ = ctl(0.0, BEHIND)
    assert u[0] == 0.0
    assert abs(u[1]) == pytest.approx(np.linalg.norm(rec.velocity) / 0.2, rel=1e-12)  # rounding


def test_diffdrive_acceleration_limits_ramp_from_rest(circle_field):
    ctl = control.DifferentialDrive(circle_field, d=0.2, accel_max=0.5, alpha_max=2.0)
    pose = np.array([2.5, 0.0, np.pi / 2])
    u, _, mem = ctl(0.0, pose)
    np.testing.assert_array_equal(u, [0.0, 0.0])     # at rest on the first call
    u1, _, mem = ctl(0.1, pose, mem)
    assert abs(u1[0]) <= 0.5 * 0.1 + 1e-15 and abs(u1[1]) <= 2.0 * 0.1 + 1e-15  # rounding
    u2, _, _ = ctl(0.2, pose, mem)
    assert abs(u2[0] - u1[0]) <= 0.5 * 0.1 + 1e-15                             # rounding


def test_skidsteer_takes_the_same_limits(circle_field):
    ctl = control.SkidSteer(circle_field, d=0.2, v_max=0.1, omega_max=0.2, reverse=False)
    wheels, _, _ = ctl(0.0, SIDE)
    # (5.9): |v_{l,r}| <= v_max + (a^2 + b^2) / (2 b) omega_max.
    assert np.all(np.abs(wheels) <= 0.1 + (0.43**2 + 0.36**2) / (2 * 0.36) * 0.2 + 1e-12)


def test_diffdrive_closed_loop_respects_limits(circle_field):
    ctl = control.DifferentialDrive(circle_field, d=0.2, v_max=0.8, omega_max=1.5,
                                    accel_max=1.0, alpha_max=4.0, reverse=False)
    res = sim.simulate(sim.Unicycle(d=0.2), ctl.policy(), BEHIND, 3.0, dt=0.01)
    u = res.u
    assert np.all(u[:, 0] >= 0.0) and np.all(np.abs(u[:, 0]) <= 0.8)
    assert np.all(np.abs(u[:, 1]) <= 1.5)
    # Rate limits between commands 0.01 s apart (+1e-12 for rounding of the clip bounds).
    assert np.all(np.abs(np.diff(u[:, 0])) <= 1.0 * 0.01 + 1e-12)
    assert np.all(np.abs(np.diff(u[:, 1])) <= 4.0 * 0.01 + 1e-12)


def test_scenario_feedback_linearization_takes_limits_and_a_strict_reverse():
    from vfnav.scenarios import schema as S

    c = S.FeedbackLinearizationController(type="feedback_linearization", v_max=1.0,
                                          reverse=False)
    assert c.v_max == 1.0 and c.reverse is False
    with pytest.raises(ValueError):
        S.FeedbackLinearizationController(type="feedback_linearization", reverse="no")


def test_diffdrive_refuses_a_non_bool_reverse(circle_field):
    with pytest.raises(ValueError, match="reverse"):
        control.DifferentialDrive(circle_field, d=0.2, reverse="no")


@settings(max_examples=60, deadline=None)
@given(x=st.floats(-4, 4), y=st.floats(-4, 4), psi=st.floats(-np.pi, np.pi))
def test_property_diffdrive_command_within_limits_and_never_backwards(circle_field, x, y, psi):
    ctl = control.DifferentialDrive(circle_field, d=0.1, v_max=0.7, omega_max=1.2,
                                    reverse=False)
    u, _, _ = ctl(0.0, [x, y, psi])
    assert 0.0 <= u[0] <= 0.7 and abs(u[1]) <= 1.2


# ---------------------------------------------------------------------------------------------
# 3. no non-finite command: every controller refuses a NaN or an infinity in its state
# ---------------------------------------------------------------------------------------------


def _controllers():
    """(label, call(bad) -> command, argument name) for every controller, the bad value put
    into one state argument."""
    plane = VectorField(curves.named("circle", radius=2.0), speed=1.0, gain=gains.atan(2.0))
    space = VectorField(curves.named("knot"), speed=1.0, gain=gains.atan(1.0))
    si = control.SingleIntegrator(plane)
    di = control.DoubleIntegrator(plane, k_v=1.0)
    quad_c = control.Quadcopter(space, mass=0.5, k_v=2.0, k_beta=5.0)
    quad_n = control.Quadcopter(space, mass=0.5, k_v=2.0, k_beta=5.0, compiled=False)
    dd = control.DifferentialDrive(plane, d=0.2)
    sk = control.SkidSteer(plane, d=0.2)
    jv = control.JointVelocity(plane, q_dot_max=[1.0, 1.0])
    aug = control.AugmentedSingleIntegrator(
        AugmentedField(curves.named("circle", radius=2.0), speed=1.0))
    tr = control.TrajectoryTracker(curves.named("circle", radius=2.0), speed=1.0, k=1.0)

    def put(x, bad):
        x = np.array(x, dtype=float)
        x[0] = bad
        return x

    out = [
        ("SingleIntegrator", lambda b: si(0.0, put([1.0, 0.0], b)), "position"),
        ("DoubleIntegrator.position", lambda b: di(0.0, put([1.0, 0.0], b), [0, 0]), "position"),
        ("DoubleIntegrator.velocity", lambda b: di(0.0, [1.0, 0.0], put([0, 0], b)), "velocity"),
        ("Quadcopter.compiled", lambda b: quad_c(0.0, put([1.0, 0, 0], b), np.zeros(3),
                                                  np.eye(3)), "position"),
        ("Quadcopter.numpy", lambda b: quad_n(0.0, [1.0, 0, 0], np.zeros(3),
                                               put(np.eye(3), b)), "rotation"),
        ("Quadcopter.t", lambda b: quad_c(b, [1.0, 0, 0], np.zeros(3), np.eye(3)), "t"),
        ("DifferentialDrive", lambda b: dd(0.0, put([1.0, 0.0, 0.0], b)), "pose"),
        ("SkidSteer", lambda b: sk(0.0, put([1.0, 0.0, 0.0], b)), "pose"),
        ("JointVelocity", lambda b: jv(0.0, put([1.0, 0.0], b)), "q"),
        ("TrajectoryTracker", lambda b: tr.velocity(0.0, put([1.0, 0.0], b)), "p"),
    ]
    out.append(("AugmentedSingleIntegrator", lambda b: aug(0.0, put([1.0, 0.0], b)),
                "position"))
    return out


CONTROLLERS = _controllers()


@pytest.mark.parametrize("bad", [np.nan, np.inf, -np.inf])
@pytest.mark.parametrize("label, call, name", CONTROLLERS, ids=[c[0] for c in CONTROLLERS])
def test_every_controller_refuses_a_non_finite_state_naming_it(label, call, name, bad):
    with pytest.raises(ValueError, match=f"`{name}`"):
        call(bad)


def test_every_controller_is_covered_by_the_non_finite_test():
    labels = {c[0].split(".")[0] for c in CONTROLLERS}
    assert labels == {"SingleIntegrator", "DoubleIntegrator", "Quadcopter", "DifferentialDrive",
                      "SkidSteer", "JointVelocity", "AugmentedSingleIntegrator",
                      "TrajectoryTracker"}


# ---------------------------------------------------------------------------------------------
# 4. bad inputs refused with the library's message, before any work
# ---------------------------------------------------------------------------------------------

TRIANGLE = [[0.0, 0.0], [1.0, 0.0], [1.0, 1.0]]
HUGE = 10**400          # a Python int no float holds: float() raises OverflowError


def _circle_fn(s):
    return np.stack([np.cos(s), np.sin(s)], axis=-1)


def test_polyline_from_an_empty_array_is_refused_by_shape():
    with pytest.raises(ValueError, match=r"Expected `points` to have shape \(N, n\)"):
        curves.Polyline.from_points(np.empty((0, 2)), closed=False)


def test_polyline_densify_beyond_the_point_limit_is_refused_not_hung():
    with pytest.raises(ValueError, match=r"Expected `densify` to give at most 10000000 points"):
        curves.Polyline.from_points(TRIANGLE, closed=False, densify=1e-9)


def test_polyline_densify_at_a_sane_step_still_works():
    c = curves.Polyline.from_points(TRIANGLE, closed=False, densify=0.1)
    assert c.length() == pytest.approx(2.0, rel=1e-12)   # rounding of the segment sums
    assert len(c.vertices) == 21                       # 10 pieces per unit segment, + 1


@pytest.mark.parametrize("samples", [10**12, True, 8.5])
def test_parametric_samples_beyond_the_limit_or_not_an_integer_is_refused(samples):
    with pytest.raises(ValueError, match="`samples`"):
        curves.Parametric(_circle_fn, interval=(0.0, 2 * np.pi), closed=True, samples=samples)


def test_letter_n_points_beyond_the_limit_is_refused():
    with pytest.raises(ValueError, match="`n_points`"):
        letter("U", n_points=10**12)


@pytest.mark.parametrize("label, build, name", [
    ("speed", lambda: VectorField(curves.named("circle"), speed=HUGE), "speed"),
    ("radius", lambda: curves.named("circle", radius=HUGE), "radius"),
    ("k_f", lambda: gains.atan(HUGE), "k_f"),
])
def test_huge_integer_parameters_give_the_library_error_not_overflow(label, build, name):
    with pytest.raises(ValueError, match=f"{name}.*finite"):
        build()


def test_bool_as_a_number_is_refused():
    with pytest.raises(ValueError, match="Expected `speed` to be a real number, got True"):
        VectorField(curves.named("circle"), speed=True)


@pytest.mark.parametrize("flag", ["reverse", "strict"])
def test_non_bool_flags_are_refused(flag):
    with pytest.raises(ValueError, match=f"Expected `{flag}` to be True or False"):
        VectorField(curves.named("circle"), speed=1.0, **{flag: "no"})


def test_non_bool_closed_is_refused():
    with pytest.raises(ValueError, match="`closed`"):
        curves.Polyline.from_points(TRIANGLE, closed="yes")


@pytest.mark.parametrize("build", [
    lambda: curves.Polyline.from_points(np.array(TRIANGLE) + 1j, closed=False),
    lambda: VectorField(curves.named("circle"), speed=1.0).velocity(np.array([1.0 + 0j, 1j])),
    lambda: VectorField(curves.named("circle"), speed=1.0 + 1j),
])
def test_complex_coordinates_and_parameters_are_refused(build):
    with pytest.raises(ValueError, match="real"):
        build()


# ---------------------------------------------------------------------------------------------
# 5. parametric curves
# ---------------------------------------------------------------------------------------------

TWO_PI = (0.0, 2 * np.pi)


def test_parametric_parameter_with_a_default_is_not_time():
    c = curves.Parametric(lambda s, a=2.0: np.stack([a * np.cos(s), np.sin(s)], axis=-1),
                          TWO_PI, closed=True)
    assert not c.time_varying
    # The default stays in force: the ellipse's semi-axis along x is 2 (exact samples).
    assert float(c.point(np.array([0.0]))[0, 0]) == 2.0


def test_parametric_second_parameter_without_default_is_time():
    c = curves.Parametric(lambda s, t: np.stack([np.cos(s) + t, np.sin(s)], axis=-1),
                          TWO_PI, closed=True)
    assert c.time_varying


def test_parametric_time_varying_flag_must_be_a_bool():
    with pytest.raises(ValueError, match="`time_varying`"):
        curves.Parametric(_circle_fn, TWO_PI, closed=True, time_varying="yes")


def test_parametric_cusp_with_vanishing_derivative_is_refused_naming_s():
    with pytest.raises(ValueError, match=r"r'\(s\) != 0.*at s = -?0\.000"):
        curves.Parametric(lambda s: np.stack([s**2, s**3], axis=-1), (-1.0, 1.0), closed=False)


def test_parametric_zero_division_inside_the_callable_is_wrapped_with_s():
    def r(s):
        if np.any(s > 0.5):   # the first probe past 0.5 is s = 4/6
            raise ZeroDivisionError("division by zero")
        return np.stack([s, s], axis=-1)

    with pytest.raises(curves.CurveEvaluationError, match=r"ZeroDivisionError.* at s = 0\.666667"):
        curves.Parametric(r, (0.0, 1.0), closed=False)


def test_parametric_index_error_inside_the_callable_is_wrapped_and_chained():
    table = np.array([0.0, 1.0])

    def r(s):
        return np.stack([s, table[(s * 3).astype(int)]], axis=-1)

    with pytest.raises(curves.CurveEvaluationError, match="IndexError") as info:
        curves.Parametric(r, (0.0, 1.0), closed=False)
    assert isinstance(info.value, ValueError)
    assert isinstance(info.value.__cause__, IndexError)


def test_parametric_nan_on_a_window_between_the_probes_is_refused():
    def r(s):   # NaN on (1, 1.001): none of the 7 probes, but dense samples fall there
        y = np.where((s > 1.0) & (s < 1.001), np.nan, np.sin(s))
        return np.stack([np.cos(s), y], axis=-1)

    with pytest.raises(ValueError, match=r"finite values.*at s = 1\.00"):
        curves.Parametric(r, TWO_PI, closed=True)


def test_parametric_analytic_dr_returning_zero_is_refused():
    with pytest.raises(ValueError, match="Expected `dr` to agree with the finite differences"):
        curves.Parametric(_circle_fn, TWO_PI, closed=True, dr=lambda s: np.zeros((len(s), 2)))


def test_parametric_analytic_d2r_with_a_wrong_sign_is_refused():
    with pytest.raises(ValueError, match="Expected `d2r` to agree"):
        curves.Parametric(_circle_fn, TWO_PI, closed=True, d2r=lambda s: _circle_fn(s))


def test_parametric_correct_analytic_derivatives_are_accepted():
    c = curves.Parametric(_circle_fn, TWO_PI, closed=True,
                          dr=lambda s: np.stack([-np.sin(s), np.cos(s)], axis=-1),
                          d2r=lambda s: -_circle_fn(s))
    assert float(c.closest([2.0, 0.0]).distance) == pytest.approx(1.0, abs=1e-12)  # Newton


def test_parametric_error_in_a_later_query_is_wrapped_too():
    calls = {"n": 0}

    def r(s):
        calls["n"] += 1
        if calls["n"] > 50:
            raise IndexError("late failure")
        return _circle_fn(s)

    c = curves.Parametric(r, TWO_PI, closed=True)
    calls["n"] = 10**6
    with pytest.raises(curves.CurveEvaluationError, match="late failure"):
        c.closest([2.0, 0.0])
