"""The compiled quadcopter step against the numpy path (thesis Section 4.2.2, (4.3)-(4.18)).

Oracle: the numpy implementation of :class:`vfnav.control.Quadcopter` (``compiled=False``),
which the rest of the suite checks against the thesis. The compiled step performs the same
operations in the same order, so the two agree to rounding; where the compiled and numpy
curve formulas are compared, the oracle is the numpy formula of :mod:`vfnav.curves._library`.
"""

from __future__ import annotations

import numpy as np
import pytest

from vfnav import VectorField, curves, gains, sim
from vfnav.control import Quadcopter
from vfnav.curves._library import CURVES
from vfnav.rotations import exp_so3

# The knot experiment of 5.2.1 (the benchmark's "quadcopter step"): m = 0.5 kg,
# k_d = 0.05 N s/m, v_r = 4 m/s, k_f = 1, k_v = 2, k_beta = 5.
KNOT = {"mass": 0.5, "drag": 0.05, "speed": 4.0, "k_f": 1.0, "k_v": 2.0, "k_beta": 5.0}

# Tolerances of the agreement, absolute, on quantities of order 1-10 (m, m/s, m/s^2, N, rad).
# Both paths do the same operations in the same order; they may differ in the last bits of
# sin/cos (numba calls the C library, numpy may use its own vector loops) and of the short dot
# products (BLAS / einsum against plain loops). The closest point is a root of f'(s) found by
# the same Newton iterates, so an ulp of difference in r(s) moves s* by about an ulp too, and
# the record, a_d, a_r, R_r and the thrust inherit a few ulps of their size (measured: 0 for the
# record, <= 6e-14 for the rest on 200 random states per curve).
TOL_DIRECT = 1e-12
# omega_r (and the body rates, which contain it) is the central difference (4.15) of R_r with
# step h = 1e-4 s: the rounding differences of R_r (~1e-15) are amplified by 1/(2h) = 5e3 and
# by |R| ~ 1 (measured <= 8e-12 on the same states), hence three orders of magnitude looser.
TOL_RATE = 1e-9

COMMAND_DIRECT = ("thrust", "a_d", "a_r", "R_r", "beta", "heading")
COMMAND_RATE = ("omega_r", "body_rates")
RECORD = ("velocity", "distance", "vector", "s", "point", "tangent", "convergent", "traversal",
          "feedforward", "eta", "G")


def knot_field(**kw):
    return VectorField(curves.named("knot"), speed=KNOT["speed"],
                       gain=gains.atan(k_f=KNOT["k_f"]), **kw)


def pair(field, **kw):
    """The same controller with the compiled step and with the numpy path."""
    args = {"mass": KNOT["mass"], "k_v": KNOT["k_v"], "k_beta": KNOT["k_beta"],
            "drag": KNOT["drag"]} | kw
    return Quadcopter(field, **args), Quadcopter(field, compiled=False, **args)


def assert_same_command(a, b):
    for name in COMMAND_DIRECT:
        np.testing.assert_allclose(getattr(a, name), getattr(b, name), rtol=0, atol=TOL_DIRECT,
                                   err_msg=name)
    for name in COMMAND_RATE:
        np.testing.assert_allclose(getattr(a, name), getattr(b, name), rtol=0, atol=TOL_RATE,
                                   err_msg=name)
    assert type(a.thrust) is type(b.thrust) and type(a.beta) is type(b.beta)
    assert a.memory is None and b.memory is None
    for name in RECORD:
        x, y = getattr(a.field, name), getattr(b.field, name)
        assert np.shape(x) == np.shape(y) and np.asarray(x).dtype == np.asarray(y).dtype, name
        np.testing.assert_allclose(x, y, rtol=0, atol=TOL_DIRECT, err_msg=f"field.{name}")
    for name in ("unique", "choice", "speed_ok"):
        x, y = getattr(a.field, name), getattr(b.field, name)
        assert np.shape(x) == np.shape(y) and np.asarray(x).dtype == np.asarray(y).dtype, name
        assert x == y, name


def random_states(curve, n, seed):
    """States near the curve (every other one, within ~0.1 m) and anywhere in a box around it,
    with random velocities and attitudes (tilts beyond pi/2 included)."""
    rng = np.random.default_rng(seed)
    pts = curve.point(curve.parameter_grid(64))
    lo, hi = pts.min(axis=0) - 3.0, pts.max(axis=0) + 3.0
    out = []
    for i in range(n):
        if i % 2:
            p = pts[rng.integers(64)] + rng.normal(scale=0.05, size=3)
        else:
            p = rng.uniform(lo, hi)
        out.append((float(rng.uniform(0.0, 20.0)), p, rng.normal(scale=3.0, size=3),
                    exp_so3(rng.normal(scale=1.5, size=3))))
    return out


@pytest.fixture(scope="module")
def knot_states():
    """The 301 states of the first 3 s of the benchmark's knot run (numpy controller)."""
    field = knot_field()
    ctrl = Quadcopter(field, mass=KNOT["mass"], k_v=KNOT["k_v"], k_beta=KNOT["k_beta"],
                      drag=KNOT["drag"], compiled=False)
    model = sim.Quadcopter(mass=KNOT["mass"], drag=KNOT["drag"])
    res = sim.simulate(model, ctrl.policy(), model.make_state([3.0, 3.0, 1.0]), 3.0, dt=0.005,
                       control_dt=0.01)
    P, V, R = sim.Quadcopter.unpack(res.x)
    return [(float(res.t[i]), P[i], V[i], R[i]) for i in range(len(res.t))]


# ---------------------------------------------------------------------------------------------
# the compiled curve formulas
# ---------------------------------------------------------------------------------------------


@pytest.mark.parametrize("name", [n for n in sorted(CURVES)
                                  if CURVES[n].code is not None and not CURVES[n].time_varying])
def test_compiled_formulas_equal_numpy(name):
    from vfnav.curves._kernels import curve_derivatives, pack_named

    spec = CURVES[name]
    rng = np.random.default_rng(7)
    # Some parameters changed from their defaults, so a wrong parameter order shows.
    params = {k: v * 1.3 + 0.2 for k, v in spec.defaults.items() if k not in spec.integer}
    values = spec.values(params)
    s = np.concatenate([rng.uniform(-1.0, 7.5, 40), [0.0, np.pi / 2, np.pi]])
    ref = spec.kernels["derivatives"](s, 0.0, values, 3)
    out = np.empty((4, spec.dim))
    for i, si in enumerate(s):
        curve_derivatives(spec.code, si, pack_named(spec.code, values), 3, out)
        for k in range(4):
            # The same expressions on the same terms: only the last bits of sin/cos may differ
            # (the C library against numpy's loops), a few ulps of the terms' size after the
            # sums with coefficients up to 27 (the knot's third derivative).
            scale = max(1.0, float(np.abs(ref[k]).max()))
            np.testing.assert_allclose(out[k], ref[k][i], rtol=0, atol=1e-13 * scale,
                                       err_msg=f"{name} order {k} at s = {si}")


def test_compiled_formula_into_strided_arrays_goes_through_a_copy():
    # The callback writes rows of `dim` contiguous values and reads contiguous parameters;
    # arrays laid out otherwise go through a contiguous copy, with the same bits as a direct
    # call (the same callback on the same values).
    from vfnav.curves._kernels import _named_derivatives, pack_named

    spec = CURVES["knot"]
    prm = pack_named(spec.code, spec.values({"scale": 1.3}))
    direct = np.empty((4, 3))
    wide = np.full((4, 6), -7.0)
    strided = wide[:, ::2]                       # row stride 48 bytes, column stride 16
    prm_strided = np.repeat(prm, 2)[::2]         # stride 16
    for si in (0.0, 1.1, 4.2):
        _named_derivatives(spec.code, si, prm, np.int64(3), direct)
        _named_derivatives(spec.code, si, prm_strided, np.int64(3), strided)
        np.testing.assert_array_equal(strided, direct)
        assert np.all(wide[:, 1::2] == -7.0)     # nothing written between the columns


@pytest.mark.parametrize("t", [0.0, 3.0, 41.7, -12.5])
def test_compiled_time_varying_formula_equals_numpy(t):
    """The saddle (5.6): r and its s-derivatives at the packed time, dr/dt and d2r/dsdt."""
    from vfnav.curves._kernels import curve_derivatives, pack_named_tv, time_derivatives

    spec = CURVES["saddle"]
    rng = np.random.default_rng(8)
    # Parameters off their defaults (a fast rotation and deformation), so that a wrong order
    # of the values or a t read from the wrong slot shows.
    values = spec.values({"c1": 4.0, "c2": 6.5, "c3": 2.0, "w1": 0.7, "w2": 1.3, "h0": 3.0})
    s = np.concatenate([rng.uniform(-1.0, 7.5, 30), [0.0, np.pi / 2, np.pi]])
    ref = spec.kernels["derivatives"](s, t, values, 3)
    ref_t = spec.kernels["dr_dt"](s, t, values), spec.kernels["d2r_dsdt"](s, t, values)
    prm = pack_named_tv(spec.code, values, t)
    out = np.empty((4, 3))
    out_t = np.empty((2, 3))
    for i, si in enumerate(s):
        curve_derivatives(spec.code, si, prm, 3, out)
        time_derivatives(spec.code, si, prm, 1, out_t)
        # The same expressions on the same terms: the last bits of sin/cos at most, on terms
        # of size <= 27 (c2 w2 ... products stay below 10 here).
        for k in range(4):
            np.testing.assert_allclose(out[k], ref[k][i], rtol=0, atol=1e-13 * 30,
                                       err_msg=f"order {k} at s = {si}")
        for k in range(2):
            np.testing.assert_allclose(out_t[k], ref_t[k][i], rtol=0, atol=1e-13 * 30,
                                       err_msg=f"time row {k} at s = {si}")


def test_formula_values_follow_the_defaults_order():
    spec = CURVES["knot"]
    assert spec.values() == (1.0, 0.0)
    assert spec.values({"offset_z": 2.0}) == (1.0, 2.0)
    with pytest.raises(TypeError, match="unknown key"):
        spec.values({"radius": 1.0})
    # The public formulas take the mapping, the raw ones the tuple: the same numbers.
    s = np.linspace(0.0, 6.0, 7)
    np.testing.assert_array_equal(spec.r(s, 0.0, {"scale": 2.0}),
                                  spec.kernels["r"](s, 0.0, spec.values({"scale": 2.0})))


# ---------------------------------------------------------------------------------------------
# the step against the numpy path
# ---------------------------------------------------------------------------------------------


def test_knot_benchmark_configuration_is_compiled():
    fast, slow = pair(knot_field())
    assert fast.compiled
    assert not slow.compiled


def test_step_equals_numpy_on_a_knot_run(knot_states):
    fast, slow = pair(knot_field())
    assert fast.compiled
    for state in knot_states:
        assert_same_command(fast(*state), slow(*state))


@pytest.mark.parametrize("name", ["knot", "eight", "ripple_circle", "espcopter"])
def test_step_equals_numpy_on_random_states(name):
    curve = curves.named(name)
    fast, slow = pair(VectorField(curve, speed=KNOT["speed"], gain=gains.atan(1.0)))
    assert fast.compiled
    for state in random_states(curve, 60, seed=3):
        assert_same_command(fast(*state), slow(*state))


@pytest.mark.parametrize("fkw, ckw", [
    ({"reverse": True, "gain": gains.rational(0.5)}, {"heading": "field", "thrust_max": 8.0}),
    ({"gain": gains.reach_quadratic(0.3)}, {"heading": 0.7}),
    ({}, {"thrust_max": 4.0, "g": 3.0, "drag": 0.0}),
    ({}, {"thrust_min": 1.0, "thrust_max": 9.0, "rate_max": [0.8, 1.5, 0.3]}),
    ({}, {"rate_max": 0.5}),
])
def test_step_equals_numpy_in_other_covered_configurations(fkw, ckw):
    curve = curves.named("knot", scale=1.5, offset_z=2.0)
    fast, slow = pair(VectorField(curve, speed=3.0, **({"gain": gains.atan(1.0)} | fkw)), **ckw)
    assert fast.compiled
    for state in random_states(curve, 40, seed=5):
        assert_same_command(fast(*state), slow(*state))


@pytest.mark.parametrize("z", [0.0, 0.5, 1.5])
def test_step_on_the_knot_axis_with_three_closest_points(z):
    """On the z axis the knot's three-fold symmetry gives three closest points (outside U).

    Which of the equally close branches is best is decided by rounding; the compiled step must
    flag the point as non-unique, pick one of the minimizers the numpy query reports, at the
    same distance, and give the numpy command wherever it picks the same branch.
    """
    fast, slow = pair(knot_field())
    p = np.array([0.0, 0.0, z])
    state = (0.0, p, np.array([0.5, -0.2, 0.1]), np.eye(3))
    a, b = fast(*state), slow(*state)
    assert not bool(a.field.unique) and not bool(b.field.unique)
    cand = fast.field.curve.closest(p).candidates
    cand = cand[np.isfinite(cand)]
    assert len(cand) == 3
    # s* is a Newton root: the same to rounding as the numpy refinement of its branch.
    assert np.min(np.abs(cand - float(a.field.s))) < 1e-9
    np.testing.assert_allclose(a.field.distance, b.field.distance, rtol=0, atol=TOL_DIRECT)
    if abs(float(a.field.s) - float(b.field.s)) < 1e-9:
        assert_same_command(a, b)


# ---------------------------------------------------------------------------------------------
# configurations that take the numpy path
# ---------------------------------------------------------------------------------------------


def _fallbacks():
    knot = knot_field()
    yield "drag callable", knot, {"drag": lambda v: -0.05 * v * np.linalg.norm(v)}
    yield "heading callable", knot, {"heading": lambda t, p, v, phi: 0.1 * t}
    yield "local search", knot, {"local_search": True}
    yield "user gain", VectorField(curves.named("knot"), speed=4.0,
                                   gain=gains.custom(lambda D: np.tanh(D))), {}
    yield "time-varying curve, local search", VectorField(curves.named("saddle"), speed=4.0), {
        "local_search": True}
    yield "user curve numba cannot compile", VectorField(curves.Parametric(
        lambda s: np.c_[2 * np.cos(s), 2 * np.sin(s), 0.3 * np.sin(2 * s)], (0.0, 2 * np.pi),
        closed=True), speed=4.0), {}
    yield "open formula curve", VectorField(curves.Expression(
        ["cos(s)", "sin(s)", "0.2*s"], interval=(0, 6), closed=False), speed=4.0), {}
    yield "polyline", VectorField(curves.Polyline.from_points(
        curves.named("knot").sample(200)[1], closed=True), speed=4.0), {}


@pytest.mark.parametrize("label, field, kw", list(_fallbacks()), ids=lambda x: x
                         if isinstance(x, str) else "")
def test_uncovered_configurations_take_the_numpy_path(label, field, kw):
    args = {"mass": 0.5, "k_v": 2.0, "k_beta": 5.0, "drag": 0.05} | kw
    if label.startswith("user curve"):     # the step tried to compile it, and says so once
        with pytest.warns(curves.NotCompiledWarning, match="numpy path"):
            ctrl = Quadcopter(field, **args)
    else:
        ctrl = Quadcopter(field, **args)
    assert not ctrl.compiled, label
    ref = Quadcopter(field, compiled=False, **args)
    state = (0.3, np.array([2.0, 1.0, 1.2]), np.array([0.5, 0.2, -0.1]), exp_so3([0.1, -0.2, 0.3]))
    a, b = ctrl(*state), ref(*state)
    # The same numpy code on the same input: the same bits.
    assert a.thrust == b.thrust
    np.testing.assert_array_equal(a.body_rates, b.body_rates)
    assert np.all(np.isfinite(a.body_rates)) and np.isfinite(a.thrust)



# ---------------------------------------------------------------------------------------------
# formula curves, splines and a user's compiled callables (quad_step_tape)
# ---------------------------------------------------------------------------------------------


def _knot_stack(s):
    """The knot (5.2) as a user's numpy callable that numba compiles."""
    return np.stack((np.sin(s) + 2 * np.sin(2 * s), np.cos(s) - 2 * np.cos(2 * s),
                     -np.sin(3 * s)), axis=-1)


def _formula_curves():
    yield "expression", curves.Expression(
        ["sin(s) + 2*sin(2*s)", "cos(s) - 2*cos(2*s)", "-sin(3*s)"], interval=(0, "2*pi"),
        closed=True)
    yield "spline", curves.Spline.through(curves.named("knot").sample(40)[1], closed=True)
    yield "parametric", curves.Parametric(_knot_stack, (0.0, 2 * np.pi), closed=True)


FORMULA_CURVES = dict(_formula_curves())


@pytest.mark.parametrize("name", list(FORMULA_CURVES))
def test_formula_curve_step_equals_numpy_on_random_states(name):
    """The formula, spline and compiled-callable curves take the compiled step, with the numpy
    path's command. Both paths evaluate the same formula (the tape, the spline's
    polynomials, the compiled callable and its finite differences, which agree with the
    Python ones to rounding: test_user_kernels), so the named curves' tolerances hold."""
    curve = FORMULA_CURVES[name]
    fast, slow = pair(VectorField(curve, speed=KNOT["speed"], gain=gains.atan(1.0)),
                      heading="field")
    assert fast.compiled and fast._kernel.formula
    for state in random_states(curve, 40, seed=11):
        assert_same_command(fast(*state), slow(*state))


def test_formula_curve_batch_commands_equal_single_steps():
    fast, _ = pair(VectorField(FORMULA_CURVES["expression"], speed=3.0, gain=gains.atan(1.0)))
    states = random_states(FORMULA_CURVES["expression"], 40, seed=2)
    t = 4.0
    X = np.stack([np.concatenate([p, v, R.ravel()]) for _, p, v, R in states])
    X[5, 0] = np.inf
    U, _ = fast.commands(t, X)
    assert np.all(np.isnan(U[5]))
    for k, (_, p, v, R) in enumerate(states):
        if k == 5:
            continue
        c = fast(t, p, v, R)
        # The same kernel on the same state, on a thread or not: the same bits.
        np.testing.assert_array_equal(U[k], np.r_[c.thrust, c.body_rates])


def test_copied_callable_step_packs_its_own_callback():
    """A copy (or an unpickled controller) of a user's compiled callable gets the callback
    compiled in its own process, not the original's address."""
    import copy

    from vfnav.control import _quad_fast

    fast, _ = pair(VectorField(FORMULA_CURVES["parametric"], speed=3.0, gain=gains.atan(1.0)))
    clone = copy.deepcopy(fast)
    assert clone.compiled
    curve = clone.field.curve
    assert curve._callback is not fast.field.curve._callback
    assert clone._kernel.fpar[_quad_fast._F_CURVE] == float(curve._callback.address)
    for state in random_states(curve, 6, seed=8):
        a, b = clone(*state), fast(*state)
        assert a.thrust == b.thrust
        np.testing.assert_array_equal(a.body_rates, b.body_rates)


# ---------------------------------------------------------------------------------------------
# closed loop
# ---------------------------------------------------------------------------------------------


def closed_loop_pair(field, duration, dt, control_dt):
    """The knot experiment's vehicle from [2, 2, 1.5] at rest, run with the compiled step and
    with the numpy path; both runs must finish. The loop is contracting: per-step differences
    of ~1e-12 in the body rates do not grow (measured 3e-12 on the knot's state after 7 s,
    1.1e-13 on the spline's after 2 s), and 1e-8 leaves room for other C libraries."""
    model = sim.Quadcopter(mass=KNOT["mass"], drag=KNOT["drag"])
    x0 = model.make_state([2.0, 2.0, 1.5])
    runs = []
    for ctrl in pair(field):
        res = sim.simulate(model, ctrl.policy(), x0, duration, dt=dt, control_dt=control_dt)
        assert res.finished, res.message
        runs.append(res)
    fast, slow = runs
    np.testing.assert_allclose(fast.x, slow.x, rtol=0, atol=1e-8)
    return fast, np.asarray(fast.signals["D"])


def test_closed_loop_knot_run_matches_numpy_and_converges():
    """The knot run of test_quadcopter.knot_run (7 s at 200 Hz) with both steps."""
    fast, D = closed_loop_pair(knot_field(), 7.0, 0.001, 0.005)
    # Converged as the thesis' Figure 5.2 run: D below 1 cm over the last 2 s (the residual is
    # the zero-order hold of the 200 Hz controller, see test_quadcopter.knot_run).
    assert D[fast.t > 5.0].max() < 0.01
    assert D[0] > 0.5


def test_closed_loop_spline_run_matches_numpy():
    """The compiled formula step (quad_step_tape) in closed loop on the spline, 2 s at 100 Hz."""
    _, D = closed_loop_pair(VectorField(FORMULA_CURVES["spline"], speed=3.0,
                                        gain=gains.atan(1.0)), 2.0, 0.002, 0.01)
    assert D[-1] < 0.5 * D[0]          # it is being driven to the curve (0.71 -> 0.09 m)


@pytest.mark.parametrize("position, velocity, rotation, match", [
    ([np.nan, 0.0, 1.0], [0.0, 0.0, 0.0], np.eye(3), "position"),
    ([0.0, 0.0, 1.0], [0.0, np.inf, 0.0], np.eye(3), "velocity"),
    ([0.0, 0.0, 1.0], [0.0, 0.0, 0.0], np.full((3, 3), np.nan), "rotation"),
    ([0.0, 1.0], [0.0, 0.0, 0.0], np.eye(3), "position"),
    ([0.0, 0.0, 1.0], [0.0, 0.0, 0.0], np.eye(4), "rotation"),
    (["a", 0.0, 1.0], [0.0, 0.0, 0.0], np.eye(3), "position"),
])
def test_compiled_step_reports_bad_input_as_the_numpy_path(position, velocity, rotation, match):
    fast, slow = pair(knot_field())
    assert fast.compiled
    errors = []
    for ctrl in (fast, slow):
        with pytest.raises(ValueError, match=match) as info:
            ctrl(0.0, position, velocity, rotation)
        errors.append(str(info.value))
    assert errors[0] == errors[1]


# ---------------------------------------------------------------------------------------------
# the time-varying saddle (5.6)
# ---------------------------------------------------------------------------------------------

# The saddle run of quad-saddle.yaml: m = 2.88 kg, v_r = 2.1 m/s, k_f = 1.8, k_v = 1,
# k_beta = 3.
SADDLE = {"mass": 2.88, "speed": 2.1, "k_f": 1.8, "k_v": 1.0, "k_beta": 3.0}


def numpy_field(field):
    """The field with its compiled queries of a time-varying curve switched off: the numpy
    path throughout (the oracle)."""
    field._tv = None
    return field


def saddle_pair(curve=None, field_kw=None, **kw):
    """The compiled step, and the numpy controller on a numpy field."""
    curve = curves.named("saddle") if curve is None else curve
    fkw = {"speed": SADDLE["speed"], "gain": gains.atan(k_f=SADDLE["k_f"])} | (field_kw or {})
    args = {"mass": SADDLE["mass"], "k_v": SADDLE["k_v"], "k_beta": SADDLE["k_beta"]} | kw
    return (Quadcopter(VectorField(curve, **fkw), **args),
            Quadcopter(numpy_field(VectorField(curve, **fkw)), compiled=False, **args))


def saddle_states(curve, n, seed):
    """States at random times in [-20, 200] s, near the curve at that time (every other one,
    within ~0.3 m) or anywhere around it, random velocities and attitudes."""
    rng = np.random.default_rng(seed)
    out = []
    for i in range(n):
        t = float(rng.uniform(-20.0, 200.0))
        p = curve.point(rng.uniform(0.0, 2 * np.pi), t)
        p = p + rng.normal(scale=0.3 if i % 2 else 3.0, size=3)
        out.append((t, p, rng.normal(scale=2.0, size=3), exp_so3(rng.normal(scale=1.5, size=3))))
    return out


def test_saddle_configuration_is_compiled():
    fast, slow = saddle_pair()
    assert fast.compiled and fast._kernel.time_varying
    assert not slow.compiled


@pytest.mark.parametrize("curve_kw, field_kw, ckw", [
    ({}, {}, {}),
    # Faster motion (w1 = 0.4 rad/s, w2 = 0.9 rad/s): a larger feed-forward and dPhi/dt.
    ({"w1": 0.4, "w2": 0.9}, {"speed": 6.0}, {"heading": "field", "drag": 0.05}),
    ({}, {"reverse": True, "gain": gains.rational(0.5)}, {"thrust_max": 40.0,
                                                         "rate_max": 2.0}),
])
def test_saddle_step_equals_numpy_on_random_states(curve_kw, field_kw, ckw):
    """Every output of the compiled step (the command, the record with its feed-forward and
    eta) against the numpy path, at times far apart: the same tolerances as the static
    curves (TOL_DIRECT, TOL_RATE), measured <= 3e-15 and <= 8e-13 on these states."""
    curve = curves.named("saddle", **curve_kw)
    fast, slow = saddle_pair(curve, field_kw, **ckw)
    assert fast.compiled
    for state in saddle_states(curve, 40, seed=11):
        assert_same_command(fast(*state), slow(*state))


def test_saddle_field_kernel_equals_numpy_derivatives():
    """The compiled field of a time-varying curve (record, Jacobian, dPhi/dt) against
    ``VectorField.evaluate`` and ``derivatives_from`` at several times."""
    from vfnav.curves._kernels import pack_named_tv
    from vfnav.field import _kernels as fk
    from vfnav.field._field import _FD_PARAM, _FD_TIME

    curve = curves.named("saddle", w1=0.3, w2=0.6)
    field = numpy_field(VectorField(curve, speed=5.0, gain=gains.atan(1.2)))
    code, values = curve.formula
    rng = np.random.default_rng(5)
    for t in (0.0, 2.5, 33.0, 170.0):
        ht = _FD_TIME * max(1.0, abs(t))
        prms = [pack_named_tv(code, values, x) for x in (t, t + ht, t - ht)]
        for _ in range(15):
            p = curve.point(rng.uniform(0, 2 * np.pi), t) + rng.normal(scale=1.0, size=3)
            rec = field.evaluate(p, t)
            J_ref, dt_ref = field.derivatives_from(p, t, rec)
            out = np.empty(fk.TV_SIZE)
            J = np.empty((3, 3))
            dphi = np.empty(3)
            ok = fk.tv_field(p, float(rec.s), code, *prms, 0.0, 2 * np.pi, _FD_PARAM * 2 * np.pi,
                             ht, 1.0, field.gain.kernel[0], field.gain.kernel[1], 5.0, True,
                             out, J, dphi)
            assert ok == bool(rec.speed_ok)
            # Same operations on the same closest parameter: a few ulps of values of size
            # <= 10 (the record), 1e-9 on the derivatives: both take d(dr/dt)/dt by a central
            # difference of step 1e-5 max(1, |t|), which multiplies the ulps of dr/dt by
            # 1/(2 ht) (up to 5e4).
            for name, sl in (("velocity", slice(fk.TV_VEL, fk.TV_VEL + 3)),
                             ("feedforward", slice(fk.TV_FF, fk.TV_FF + 3)),
                             ("convergent", slice(fk.TV_CONV, fk.TV_CONV + 3)),
                             ("traversal", slice(fk.TV_TRAV, fk.TV_TRAV + 3)),
                             ("tangent", slice(fk.TV_TAN, fk.TV_TAN + 3))):
                np.testing.assert_allclose(out[sl], getattr(rec, name), rtol=0, atol=1e-12,
                                           err_msg=f"{name} at t = {t}")
            np.testing.assert_allclose(out[fk.TV_ETA], rec.eta, rtol=0, atol=1e-12)
            np.testing.assert_allclose(J, J_ref, rtol=0, atol=1e-9, err_msg=f"J at t = {t}")
            np.testing.assert_allclose(dphi, dt_ref, rtol=0, atol=1e-9,
                                       err_msg=f"dPhi/dt at t = {t}")
            assert np.abs(dt_ref).max() > 1e-3      # the time derivative is exercised


def test_saddle_batch_commands_equal_single_steps():
    fast, slow = saddle_pair()
    states = saddle_states(curves.named("saddle"), 12, seed=4)
    t = 37.0
    X = np.stack([np.concatenate([p, v, R.ravel()]) for _, p, v, R in states])
    X[3, 2] = np.nan
    U, _ = fast.commands(t, X)
    U_ref, _ = slow.commands(t, X)
    assert np.all(np.isnan(U[3])) and np.all(np.isnan(U_ref[3]))
    # Same states, same time: the single-state tolerances (TOL_RATE covers the body rates).
    np.testing.assert_allclose(U, U_ref, rtol=0, atol=TOL_RATE)


def test_saddle_too_slow_field_raises_as_the_numpy_path():
    """A strict field whose curve outruns it (Assumption 3): both paths raise; with
    strict=False both give the best-effort field, flagged in speed_ok."""
    from vfnav import SpeedAssumptionError

    curve = curves.named("saddle", w1=2.0)
    state = (1.0, curve.point(0.4, 1.0) + 0.1, np.zeros(3), np.eye(3))
    fast, slow = saddle_pair(curve, {"speed": 0.5})
    assert fast.compiled
    for ctrl in (fast, slow):
        with pytest.raises(SpeedAssumptionError):
            ctrl(*state)
    fast, slow = saddle_pair(curve, {"speed": 0.5, "strict": False})
    a, b = fast(*state), slow(*state)
    assert not bool(a.field.speed_ok) and not bool(b.field.speed_ok)
    assert_same_command(a, b)
