"""vfnav's quadcopter controller flying RotorPy 3.0.0 (extra ``rotorpy``).

RotorPy is the independent oracle here: its vehicles have motor lag, rotor drag, translational
lift and a rate loop of their own, none of which vfnav's controller models exactly. The metric
of every flight is the global distance to the curve (``curve.closest``) of the logged positions.
The flight tests skip, saying why, when RotorPy is not installed; the adapter's own logic (state
access, flat outputs, wind specifications) is tested without it.

Runtime: each simulated second costs RotorPy ~0.15 s and the vector-field controller ~1 s of
CPU at 100 Hz, so flights are kept short (8-12 s) and shared through module fixtures.
"""

from __future__ import annotations

import os
import tempfile
from collections.abc import Mapping

import numpy as np
import pytest

os.environ.setdefault("MPLCONFIGDIR", tempfile.mkdtemp(prefix="vfnav-mpl-"))

from vfnav import VectorField, curves, gains  # noqa: E402
from vfnav.adapters import rotorpy as vr  # noqa: E402
from vfnav.control import Quadcopter  # noqa: E402
from vfnav.rotations import from_quat  # noqa: E402

SKIP_REASON = ("RotorPy (extra 'rotorpy', rotorpy==3.0.0) is not installed: "
               "pip install 'vfnav[rotorpy]'")

# Curves and settings. The knot (5.2) at scale 0.5 spans about 3 x 3 x 1 m around 1.5 m height:
# a room. The eight is (5.7) as printed (2.4 x 1.5 m at 0.6 m height, the ESPcopter's own size):
# it crosses itself at [-0.3, 0.1, 0.6], so the controller uses the local closest-point search
# (Section 5.1) to keep its branch there. Its lobe tips have a 0.24 m radius of curvature: at
# 1.5 m/s they ask for about 1 g of lateral acceleration on top of the transient, more than the
# hummingbird's 50 Hz rate loop follows (it flips), so it is flown at 1.0 m/s.
KNOT = dict(scale=0.5, offset_z=1.5)
KNOT_START = (0.0, 0.0, 1.0)           # 0.7 m from the knot, at rest, level
EIGHT_START = (0.9, 0.1, 1.0)          # 0.4 m above the eight's right lobe
HB_GAINS = dict(k_f=3.0, k_v=6.0, k_beta=15.0)

# Hummingbird on the knot at 1.5 m/s, 10 s, measured from 4 s on: RMS 3.3 mm, max 6.6 mm, mean
# speed 1.50 m/s (RotorPy 3.0.0, k_w = 50). The residual is the drag and lift the controller's
# still-air model misses and the 10 ms rate loop; 1.5 cm / 2.5 cm leave room for solver and
# platform differences while a broken adapter (frames, quaternion order, units) is off by
# decimetres or diverges.
KNOT_RMS_TOL = 0.015
KNOT_MAX_TOL = 0.025
# The field speed is 1.5 m/s and ||Phi|| = v_r exactly; the vehicle's mean speed follows it to
# within the velocity error left by unmodelled drag (measured 0.2 %): 5 %.
SPEED_RTOL = 0.05
# Eight at 1.0 m/s, 7 s, from 3 s on: RMS 1.6 mm, max 3.0 mm measured (a lap takes ~6.5 s).
EIGHT_RMS_TOL = 0.01
EIGHT_MAX_TOL = 0.02
# SE3 baseline on the same knot: RMS ~3.9 cm (it lags its moving reference with its default
# gains and no drag model). It must track (not diverge): 0.2 m.
SE3_TRACK_TOL = 0.2
# Wind: the controller never sees it, so a steady wind leaves a steady offset (rotor drag of the
# relative air ~0.5 N at 2.2 m/s on a 0.5 kg vehicle). Measured on the knot over 3-6 s with
# (2, 1, 0) m/s: RMS 6.6 cm, max 9.6 cm; with 2 m/s sinusoidal gusts: RMS 5.7 cm, max 9.7 cm.
# Bounded means within 0.25 m: a quarter of the knot's 1 m height.
WIND_MAX_TOL = 0.25
# Crazyflie (30 g, 72 ms motors, thrust/weight ~2) on the eight as printed at 0.5 m/s: the
# harder plant. With k_w = 30 it needs a gentle attitude loop (k_beta = 6; k_beta = 8 with
# k_w = 50 already tumbles). Measured RMS 1.2 mm, max 2.3 mm (RotorPy's SE3Control: 9 mm /
# 2 cm); 1 cm / 2 cm.
CF_GAINS = dict(k_f=3.0, k_v=4.0, k_beta=6.0)
CF_RMS_TOL = 0.01
CF_MAX_TOL = 0.02


@pytest.fixture(scope="module")
def rotorpy():
    return pytest.importorskip("rotorpy", reason=SKIP_REASON)


@pytest.fixture(scope="module")
def knot():
    return curves.named("knot", **KNOT)


@pytest.fixture(scope="module")
def eight():
    return curves.named("espcopter")


@pytest.fixture(scope="module")
def knot_run(rotorpy, knot):
    return vr.run_scenario(knot, speed=1.5, **HB_GAINS, vehicle="hummingbird", duration=10.0,
                           start=KNOT_START, transient=4.0)


def _all_finite(res: vr.FlightResult) -> bool:
    arrays = [res.t, res.position, res.velocity, res.quaternion, res.body_rates, res.D,
              res.thrust, res.cmd_body_rates, res.rotor_speeds, *res.signals.values()]
    return all(bool(np.all(np.isfinite(a))) for a in arrays)


# ------------------------------------------------------------------ adapter logic (no RotorPy)
class _OnlyPose(Mapping):
    """A RotorPy-like state that refuses every key but x, v and q."""

    def __init__(self, **items):
        self._items = items

    def __getitem__(self, key):
        if key not in ("x", "v", "q"):
            raise AssertionError(f"the controller read state[{key!r}]")
        return self._items[key]

    def __iter__(self):
        return iter(("x", "v", "q"))

    def __len__(self):
        return 3


def test_controller_reads_only_position_velocity_attitude(knot):
    quad = Quadcopter(VectorField(knot, 1.5, gains.atan(3.0)), 0.5, k_v=6.0, k_beta=15.0)
    ctrl = vr.VectorFieldController(quad, {"num_rotors": 4, "k_eta": 5.57e-6})
    q = np.array([0.1, -0.2, 0.3, 0.9])
    q /= np.linalg.norm(q)
    state = _OnlyPose(x=np.array([0.1, 0.2, 1.2]), v=np.array([0.3, 0.0, -0.1]), q=q,
                      wind=np.array([5.0, 0.0, 0.0]), w=np.zeros(3))
    out = ctrl.update(0.3, state, None)
    direct = quad(0.3, state["x"], state["v"], from_quat(q))
    # Same inputs, same arithmetic: identical up to rounding.
    assert out["cmd_thrust"] == pytest.approx(direct.thrust, abs=1e-12)
    np.testing.assert_allclose(out["cmd_w"], direct.body_rates, atol=1e-12)
    for key in ("cmd_q", "cmd_moment", "cmd_motor_speeds", "cmd_motor_thrusts", "cmd_v",
                "cmd_acc"):
        assert np.all(np.isfinite(out[key])), key
    # cmd_q is R_r as a unit quaternion, scalar last.
    assert np.linalg.norm(out["cmd_q"]) == pytest.approx(1.0, abs=1e-12)
    np.testing.assert_allclose(from_quat(out["cmd_q"]), direct.R_r, atol=1e-12)
    # Equal rotors carrying the thrust: 4 k_eta Omega^2 = tau.
    assert 4 * 5.57e-6 * out["cmd_motor_speeds"][0] ** 2 == pytest.approx(direct.thrust)
    assert ctrl.last_command is not None
    ctrl.reset()
    assert ctrl.memory is None and ctrl.last_command is None


def test_curve_trajectory_flat_outputs_are_consistent(knot):
    traj = vr.CurveTrajectory(knot, 1.5, start=KNOT_START)
    assert traj.length == pytest.approx(knot.length())
    h = 1e-4
    for t in (0.0, 1.7, 9.3):
        f, fp, fm = traj.update(t), traj.update(t + h), traj.update(t - h)
        assert np.linalg.norm(f["x_dot"]) == pytest.approx(1.5, rel=1e-9)
        # Central differences of the analytic chain rule, step 1e-4 s: truncation
        # h^2 |x^(k+2)| / 6 ~ 1e-7 and the spline's timing error well below; 1e-5 (1e-3 for
        # the snap, itself a difference) separates a right derivative from a wrong one.
        for lo, hi, tol in (("x", "x_dot", 1e-5), ("x_dot", "x_ddot", 1e-5),
                            ("x_ddot", "x_dddot", 1e-4), ("x_dddot", "x_ddddot", 1e-2)):
            np.testing.assert_allclose((fp[lo] - fm[lo]) / (2 * h), f[hi], atol=tol)
    # It starts at the closest point to the start position.
    x0 = traj.update(0.0)["x"]
    assert np.linalg.norm(x0 - KNOT_START) == pytest.approx(
        float(knot.closest(KNOT_START).distance), abs=1e-6)


def test_make_wind_specifications():
    assert vr.make_wind(None) is None
    np.testing.assert_array_equal(vr.make_wind([1.0, 2.0, 0.0]).update(3.0, np.zeros(3)),
                                  [1.0, 2.0, 0.0])
    gust = vr.make_wind({"type": "sinusoid", "amplitudes": [2.0, 0.0, 0.0],
                         "frequencies": [0.25, 1.0, 1.0]})
    assert gust.update(1.0, np.zeros(3))[0] == pytest.approx(2.0)   # sin(pi/2)
    with pytest.raises(TypeError, match="gust"):
        vr.make_wind({"type": "gust"})
    with pytest.raises(TypeError, match="speed"):
        vr.make_wind({"type": "constant", "speed": 3.0})
    with pytest.raises(ValueError, match="wind"):
        vr.make_wind([1.0, 2.0])


# ------------------------------------------------------------------------------ RotorPy flights
def test_vehicle_params_are_a_copy(rotorpy):
    from rotorpy.vehicles.hummingbird_params import quad_params

    p = vr.vehicle_params("hummingbird")
    assert p["k_w"] == vr.DEFAULT_K_W["hummingbird"]
    assert quad_params["k_w"] == 1     # RotorPy's module global is untouched
    assert vr.vehicle_params("crazyflie", k_w=40.0)["k_w"] == 40.0
    s = vr.hover_state(p, (0.0, 0.0, 1.0))
    # Hover rotor speeds carry the weight exactly.
    assert 4 * p["k_eta"] * s["rotor_speeds"][0] ** 2 == pytest.approx(p["mass"] * 9.81)
    with pytest.raises(TypeError, match="vehicle"):
        vr.vehicle_params("blimp")


def test_hummingbird_follows_the_knot(knot_run, knot):
    res, m = knot_run.flight, knot_run.metrics
    print(f"hummingbird knot 1.5 m/s: RMS {m.rms * 1e3:.1f} mm, max {m.max * 1e3:.1f} mm, "
          f"mean speed {m.mean_speed:.3f} m/s, wall time {res.wall_time:.1f} s")
    assert res.status is vr.FlightStatus.FINISHED and res.finite and _all_finite(res)
    assert res.t[-1] == pytest.approx(10.0)
    assert res.D[0] > 0.5          # it started well off the curve
    assert m.rms < KNOT_RMS_TOL and m.max < KNOT_MAX_TOL
    assert m.mean_speed == pytest.approx(1.5, rel=SPEED_RTOL)
    # The field's own D (global closest point) is the metric's D: same curve, same query.
    np.testing.assert_allclose(res.signals["D_field"], res.D, atol=1e-9)


def test_se3_baseline_measured_the_same_way(knot_run):
    base, bm, m = knot_run.baseline, knot_run.baseline_metrics, knot_run.metrics
    print(f"SE3Control knot 1.5 m/s: RMS {bm.rms * 1e3:.1f} mm, max {bm.max * 1e3:.1f} mm "
          f"(vector field: RMS {m.rms * 1e3:.1f} mm)")
    assert base.controller == "se3" and base.status is vr.FlightStatus.FINISHED
    assert _all_finite(base)
    np.testing.assert_array_equal(base.t, knot_run.t)          # same clock, same metric
    assert bm.t_from == m.t_from and bm.samples == m.samples
    assert bm.rms < SE3_TRACK_TOL
    # It tracked its reference (it moves along the curve at the same speed).
    assert bm.mean_speed == pytest.approx(1.5, rel=0.1)       # lag shortcuts the path: 10 %


def test_hummingbird_follows_the_eight_with_local_search(rotorpy, eight):
    sc = vr.run_scenario(eight, speed=1.0, **HB_GAINS, duration=7.0, start=EIGHT_START,
                         local_search=True, baseline=False, transient=3.0)
    m = sc.metrics
    print(f"hummingbird eight 1.0 m/s: RMS {m.rms * 1e3:.1f} mm, max {m.max * 1e3:.1f} mm")
    assert sc.baseline is None and sc.flight.finite and _all_finite(sc.flight)
    assert m.rms < EIGHT_RMS_TOL and m.max < EIGHT_MAX_TOL
    # It went through the crossing at [-0.3, 0.1, 0.6] after the transient, and the closest
    # parameter kept advancing on its branch (no jump to the other one): per 10 ms step s moves
    # by v dt / |r'| <= 0.012 rad, a branch switch would jump by about pi.
    after = sc.t >= 3.0
    assert np.min(np.linalg.norm(sc.position[after] - [-0.3, 0.1, 0.6], axis=1)) < 0.02
    ds = np.diff(np.unwrap(sc.signals["s"][after], period=2 * np.pi))
    assert np.all(ds > 0.0) and np.all(ds < 0.05)


@pytest.mark.parametrize("wind", [
    (2.0, 1.0, 0.0),
    {"type": "sinusoid", "amplitudes": [2.0, 2.0, 0.5], "frequencies": [0.2, 0.3, 0.5]},
], ids=["constant", "sinusoid"])
def test_wind_stays_bounded_and_unseen(rotorpy, knot, wind):
    seen_keys: set[str] = set()

    class Spy(vr.VectorFieldController):
        def update(self, t, state, flat_output=None):
            seen_keys.update(state)
            return super().update(t, state, flat_output)

    field = VectorField(knot, 1.5, gains.atan(HB_GAINS["k_f"]))
    params = vr.vehicle_params("hummingbird")
    quad = Quadcopter(field, params["mass"], k_v=HB_GAINS["k_v"], k_beta=HB_GAINS["k_beta"],
                      drag=vr.drag_model(params), thrust_max=vr.max_thrust(params))
    res = vr.fly(knot, Spy(quad, params), vehicle="hummingbird", duration=6.0,
                 start=KNOT_START, wind=wind)
    m = res.metrics(3.0)
    print(f"hummingbird knot in wind {wind}: RMS {m.rms * 1e3:.1f} mm, max {m.max * 1e3:.1f} mm")
    assert "wind" not in seen_keys
    assert np.any(np.linalg.norm(res.wind, axis=1) > 1.0)    # the wind did blow
    assert res.status is vr.FlightStatus.FINISHED and _all_finite(res)
    assert m.max < WIND_MAX_TOL


def test_crazyflie_harder_plant(rotorpy, eight):
    sc = vr.run_scenario(eight, speed=0.5, **CF_GAINS, vehicle="crazyflie",
                         duration=10.0, start=(0.9, 0.1, 0.8), local_search=True,
                         baseline=False, transient=5.0)
    m = sc.metrics
    print(f"crazyflie eight 0.5 m/s: RMS {m.rms * 1e3:.1f} mm, max {m.max * 1e3:.1f} mm")
    assert sc.flight.k_w == vr.DEFAULT_K_W["crazyflie"]
    assert sc.flight.finite and _all_finite(sc.flight)
    assert m.rms < CF_RMS_TOL and m.max < CF_MAX_TOL


def test_divergence_and_non_finite_are_reported(rotorpy, knot):
    class Off:
        control_abstraction = "cmd_ctbr"

        def __init__(self, thrust):
            self.thrust = thrust

        def update(self, t, state, flat_output):
            return {"cmd_thrust": self.thrust, "cmd_w": np.zeros(3)}

    # No thrust: the vehicle falls freely, 20 m beyond the knot's bounding sphere in ~2.5 s.
    fell = vr.fly(knot, Off(0.0), duration=5.0, start=KNOT_START)
    assert fell.status is vr.FlightStatus.DIVERGED and fell.t[-1] < 5.0
    assert np.all(np.isfinite(fell.position))
    bad = vr.fly(knot, Off(float("nan")), duration=1.0, start=KNOT_START)
    assert bad.status is vr.FlightStatus.NON_FINITE and not bad.finite


def test_rotorpy_environment_runs_the_adapter(rotorpy, knot):
    from rotorpy.environments import Environment
    from rotorpy.vehicles.multirotor import Multirotor

    params = vr.vehicle_params("hummingbird")
    quad = Quadcopter(VectorField(knot, 1.5, gains.atan(3.0)), params["mass"], k_v=6.0,
                      k_beta=15.0, drag=vr.drag_model(params))
    vehicle = Multirotor(params, initial_state=vr.hover_state(params, KNOT_START),
                         control_abstraction="cmd_ctbr")
    env = Environment(vehicle=vehicle, controller=vr.VectorFieldController(quad, params),
                      trajectory=vr.CurveTrajectory(knot, 1.5, start=KNOT_START),
                      safety_margin=0.1)
    out = env.run(t_final=1.0, terminate=False)
    assert out["exit"].name == "TIMEOUT"      # RotorPy's only normal end without a terminate
    x = out["state"]["x"]
    assert np.all(np.isfinite(x))
    assert float(knot.closest(x[-1]).distance) < float(knot.closest(x[0]).distance)
