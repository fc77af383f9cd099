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


@pytest.mark.parametrize("name", [n for n in sorted(CURVES) if CURVES[n].code is not None])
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
    yield "time-varying curve", VectorField(curves.named("saddle"), speed=4.0), {}
    yield "user curve", VectorField(curves.Parametric(
        lambda s: np.c_[2 * np.cos(s), 2 * np.sin(s), 0.3 * np.sin(2 * s)], (0.0, 2 * np.pi),
        closed=True), speed=4.0), {}
    yield "polyline", VectorField(curves.Polyline.from_points(
        curves.named("knot").sample(200)[1], closed=True), speed=4.0), {}


@pytest.mark.parametrize("label, field, kw", list(_fallbacks()), ids=lambda x: x
                         if isinstance(x, str) else "")
def test_uncovered_configurations_take_the_numpy_path(label, field, kw):
    args = {"mass": 0.5, "k_v": 2.0, "k_beta": 5.0, "drag": 0.05} | kw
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
# closed loop
# ---------------------------------------------------------------------------------------------


def test_closed_loop_knot_run_matches_numpy_and_converges():
    """The knot run of test_quadcopter.knot_run (7 s at 200 Hz) with both steps."""
    model = sim.Quadcopter(mass=KNOT["mass"], drag=KNOT["drag"])
    x0 = model.make_state([2.0, 2.0, 1.5])
    runs = []
    for ctrl in pair(knot_field()):
        res = sim.simulate(model, ctrl.policy(), x0, 7.0, dt=0.001, control_dt=0.005)
        assert res.finished, res.message
        runs.append(res)
    fast, slow = runs
    # The loop is contracting: per-step differences of ~1e-12 in the body rates do not grow
    # (measured 3e-12 on the state after 7 s); 1e-8 leaves room for other C libraries.
    np.testing.assert_allclose(fast.x, slow.x, rtol=0, atol=1e-8)
    D = np.asarray(fast.signals["D"])
    # Converged as the thesis' Figure 5.2 run: D below 1 cm over the last 2 s (the residual is
    # the zero-order hold of the 200 Hz controller, see test_quadcopter.knot_run).
    assert D[fast.t > 5.0].max() < 0.01
    assert D[0] > 0.5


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
