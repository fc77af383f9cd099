"""RotorPy 3.0.0's vehicles as a ``vfnav.sim`` model, flown by ``sim.simulate`` (extra ``rotorpy``).

RotorPy is the independent oracle here: its vehicles have motor lag, rotor drag, translational
lift and a rate loop of their own, none of which vfnav's controller models exactly. Every flight
is ``sim.simulate`` on :class:`RotorPyQuadcopter` (the one loop), and its metric is the global
distance to the curve (``curve.closest``) of the logged positions. The flight tests skip, saying
why, when RotorPy is not installed; the adapter's own logic (state access, flat outputs, wind
specifications) is tested without it.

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

from vfnav import VectorField, curves, gains, sim  # noqa: E402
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
# RotorPy against vfnav's own sim.Quadcopter (4.1) under the same controller, from a start
# clear of the knot's singular set (on the knot's axis, at (0, 0, 1), the two models take
# different branches of the closest point after the first step): measured over 4 s, positions
# within 5.6 cm and D within 2.5 cm. They differ by what (4.1) leaves out: RotorPy's motor lag,
# its first-order rate loop (k_w = 50: 20 ms) instead of ideal body rates, drag at non-hover
# rotor speeds and translational lift. 10 cm / 5 cm; a frame, sign or quaternion-order error
# sends the two apart by decimetres within the first second.
AGREE_START = (0.0, 0.2, 1.2)
AGREE_POS_TOL = 0.1
AGREE_D_TOL = 0.05
DT = vr.DEFAULT_DT


def _hummingbird(curve, speed, model, k_f, k_v, k_beta, **kw):
    """vfnav's controller for a RotorPy vehicle (its mass, thrust limit and drag model)."""
    field = VectorField(curve, speed, gains.atan(k_f))
    return Quadcopter(field, model.mass, k_v=k_v, k_beta=k_beta, drag=vr.drag_model(model.params),
                      thrust_max=model.thrust_max, **kw)


def _fly(model, controller, start, duration):
    """One flight through the one loop, at RotorPy's 100 Hz step (controller every step)."""
    return sim.simulate(model, controller.policy(), model.make_state(start), duration, dt=DT)


def _after(res, curve, t_from):
    """Global distance to the curve over t >= t_from: (rms, max, mean speed)."""
    w = res.t >= t_from - 1e-9
    D = curve.closest(res.position()[w]).distance
    speed = np.linalg.norm(res.x[w, 3:6], axis=1)
    return float(np.sqrt(np.mean(D**2))), float(D.max()), float(speed.mean())


def _all_finite(res: sim.SimResult) -> bool:
    arrays = [res.t, res.x, res.u, res.u_command, *res.signals.values()]
    return all(bool(np.all(np.isfinite(a))) for a in arrays)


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
def hummingbird(rotorpy):
    return vr.RotorPyQuadcopter("hummingbird")


@pytest.fixture(scope="module")
def knot_run(hummingbird, knot):
    return _fly(hummingbird, _hummingbird(knot, 1.5, hummingbird, **HB_GAINS), KNOT_START, 10.0)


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


def test_rotorpy_state_round_trip():
    # The state vector's R goes to RotorPy as a scalar-last quaternion and back; a rotation
    # about a tilted axis checks the order (a scalar-first reading would give another R).
    ax = np.array([0.3, -0.5, 0.8]) / np.linalg.norm([0.3, -0.5, 0.8])
    a = 0.7
    K = np.array([[0, -ax[2], ax[1]], [ax[2], 0, -ax[0]], [-ax[1], ax[0], 0]])
    R = np.eye(3) + np.sin(a) * K + (1 - np.cos(a)) * K @ K
    x = np.concatenate([[1, 2, 3], [4, 5, 6], R.ravel(), [7, 8, 9], [10, 11, 12, 13]])
    st = vr.as_rotorpy_state(x)
    np.testing.assert_array_equal(st["x"], [1, 2, 3])
    np.testing.assert_array_equal(st["w"], [7, 8, 9])
    np.testing.assert_array_equal(st["rotor_speeds"], [10, 11, 12, 13])
    # Quaternion of the axis-angle rotation: [sin(a/2) ax, cos(a/2)]; float64 rounding.
    np.testing.assert_allclose(st["q"], np.r_[np.sin(a / 2) * ax, np.cos(a / 2)], atol=1e-14)
    assert "wind" not in st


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


def test_model_protocol_and_input_kinds(rotorpy):
    m = vr.RotorPyQuadcopter("crazyflie", k_w=40.0)
    assert isinstance(m, sim.Model)
    assert (m.state_dim, m.input_dim, m.input) == (22, 4, "ctbr")
    assert m.params["k_w"] == 40.0 and m.vehicle_name == "crazyflie"
    ms = vr.RotorPyQuadcopter("hummingbird", input="motor_speeds")
    assert (ms.state_dim, ms.input_dim) == (22, 4)
    x0 = ms.make_state([0.0, 0.0, 1.0])
    # make_state: [p, v, R, w, Omega] with the rotors at the speed that carries the weight.
    np.testing.assert_array_equal(x0[6:15], np.eye(3).ravel())
    assert 4 * ms.params["k_eta"] * x0[18] ** 2 == pytest.approx(ms.mass * 9.81)
    with pytest.raises(TypeError, match="input"):
        vr.RotorPyQuadcopter("hummingbird", input="cmd_vel")


def test_hover_agrees_with_the_thesis_model(hummingbird):
    # Thrust m g and zero rates from a level hover at hover rotor speeds: RotorPy's vehicle and
    # vfnav's (4.1) both stay put. RotorPy's RK45 over 200 steps leaves rounding only
    # (measured 1e-15 m/s); 1e-9 m separates that from any force left unbalanced (a 1e-6 N
    # imbalance already moves the 0.5 kg vehicle by 4e-6 m in 2 s).
    x0 = hummingbird.make_state([0.0, 0.0, 1.0])
    u = np.array([hummingbird.mass * 9.81, 0.0, 0.0, 0.0])
    res = sim.simulate(hummingbird, lambda t, x, mem: u, x0, 2.0, dt=DT)
    ref = sim.simulate(sim.Quadcopter(hummingbird.mass), lambda t, x, mem: u, x0[:15], 2.0,
                       dt=DT)
    assert res.finished and len(res.t) == len(ref.t)
    np.testing.assert_allclose(res.x[:, :15], ref.x, atol=1e-9)
    # The instantaneous derivative at hover is zero too (rounding of m g - 4 k_eta Omega^2
    # terms of size ~5 N: 1e-9).
    assert np.abs(hummingbird.derivative(0.0, x0, u)).max() < 1e-9


def test_following_agrees_with_the_thesis_model(hummingbird, knot):
    ctl = _hummingbird(knot, 1.5, hummingbird, **HB_GAINS)
    x0 = hummingbird.make_state(AGREE_START)
    res = sim.simulate(hummingbird, ctl.policy(), x0, 4.0, dt=DT)
    ref = sim.simulate(sim.Quadcopter(hummingbird.mass, drag=vr.drag_model(hummingbird.params)),
                       ctl.policy(), x0[:15], 4.0, dt=DT)
    dp = np.linalg.norm(res.x[:, :3] - ref.x[:, :3], axis=1)
    dD = np.abs(res.signals["D"] - ref.signals["D"])
    print(f"RotorPy vs sim.Quadcopter on the knot, 4 s: position {dp.max() * 1e3:.1f} mm, "
          f"D {dD.max() * 1e3:.1f} mm (D(0) = {res.signals['D'][0]:.2f} m)")
    assert res.finished and ref.finished
    assert res.signals["D"][0] > 0.4               # it started well off the curve
    assert dp.max() < AGREE_POS_TOL and dD.max() < AGREE_D_TOL


def test_hummingbird_follows_the_knot(knot_run, knot):
    res = knot_run
    rms, mx, speed = _after(res, knot, 4.0)
    print(f"hummingbird knot 1.5 m/s: RMS {rms * 1e3:.1f} mm, max {mx * 1e3:.1f} mm, "
          f"mean speed {speed:.3f} m/s")
    assert res.reason is sim.StopReason.FINISHED and _all_finite(res)
    assert res.t[-1] == pytest.approx(10.0)
    assert res.signals["D"][0] > 0.5          # it started well off the curve
    assert rms < KNOT_RMS_TOL and mx < KNOT_MAX_TOL
    assert speed == pytest.approx(1.5, rel=SPEED_RTOL)
    # The field's own D (global closest point) is the metric's D: same curve, same query.
    np.testing.assert_allclose(res.signals["D"], knot.closest(res.position()).distance,
                               atol=1e-9)


def test_se3_baseline_measured_the_same_way(rotorpy, knot_run, knot):
    model = vr.RotorPyQuadcopter("hummingbird", input="motor_speeds")
    traj = vr.CurveTrajectory(knot, 1.5, start=KNOT_START)
    base = sim.simulate(model, vr.SE3Baseline("hummingbird", traj).policy(),
                        model.make_state(KNOT_START), 10.0, dt=DT)
    rms, mx, speed = _after(base, knot, 4.0)
    vf_rms = _after(knot_run, knot, 4.0)[0]
    print(f"SE3Control knot 1.5 m/s: RMS {rms * 1e3:.1f} mm, max {mx * 1e3:.1f} mm "
          f"(vector field: RMS {vf_rms * 1e3:.1f} mm)")
    assert base.reason is sim.StopReason.FINISHED and _all_finite(base)
    np.testing.assert_array_equal(base.t, knot_run.t)          # same clock, same metric
    assert rms < SE3_TRACK_TOL
    # It tracked its reference (it moves along the curve at the same speed).
    assert speed == pytest.approx(1.5, rel=0.1)       # lag shortcuts the path: 10 %
    # The logged reference is the trajectory's, and the tracking error is measured to it.
    np.testing.assert_allclose(base.signals["reference"][50], traj.update(base.t[50])["x"])
    np.testing.assert_allclose(
        base.signals["tracking_error"],
        np.linalg.norm(base.x[:, :3] - base.signals["reference"], axis=1), atol=1e-12)


@pytest.mark.slow
def test_hummingbird_follows_the_eight_with_local_search(hummingbird, eight):
    ctl = _hummingbird(eight, 1.0, hummingbird, **HB_GAINS, local_search=True)
    res = _fly(hummingbird, ctl, EIGHT_START, 7.0)
    rms, mx, _ = _after(res, eight, 3.0)
    print(f"hummingbird eight 1.0 m/s: RMS {rms * 1e3:.1f} mm, max {mx * 1e3:.1f} mm")
    assert res.finished and _all_finite(res)
    assert rms < EIGHT_RMS_TOL and mx < EIGHT_MAX_TOL
    # It went through the crossing at [-0.3, 0.1, 0.6] after the transient, and the closest
    # parameter kept advancing on its branch (no jump to the other one): per 10 ms step s moves
    # by v dt / |r'| <= 0.012 rad, a branch switch would jump by about pi.
    after = res.t >= 3.0
    assert np.min(np.linalg.norm(res.position()[after] - [-0.3, 0.1, 0.6], axis=1)) < 0.02
    ds = np.diff(np.unwrap(res.signals["s"][after], period=2 * np.pi))
    assert np.all(ds > 0.0) and np.all(ds < 0.05)


@pytest.mark.parametrize("wind", [
    (2.0, 1.0, 0.0),
    {"type": "sinusoid", "amplitudes": [2.0, 2.0, 0.5], "frequencies": [0.2, 0.3, 0.5]},
], ids=["constant", "sinusoid"])
def test_wind_stays_bounded_and_unseen(rotorpy, knot, knot_run, wind):
    model = vr.RotorPyQuadcopter("hummingbird", wind=wind)
    seen: list[int] = []
    inner = _hummingbird(knot, 1.5, model, **HB_GAINS).policy()

    def spy(t, x, memory):
        seen.append(len(x))
        return inner(t, x, memory)

    res = sim.simulate(model, spy, model.make_state(KNOT_START), 6.0, dt=DT)
    rms, mx, _ = _after(res, knot, 3.0)
    print(f"hummingbird knot in wind {wind}: RMS {rms * 1e3:.1f} mm, max {mx * 1e3:.1f} mm")
    # The policy sees the state vector, which holds no wind: the same 22 numbers as without.
    assert set(seen) == {model.state_dim} and model.state_dim == vr.RotorPyQuadcopter(
        "hummingbird").state_dim
    # The wind did blow (over 1 m/s at some time of the flight) and moved the vehicle.
    assert max(np.linalg.norm(model.wind.update(t, np.zeros(3))) for t in res.t) > 1.0
    calm = knot_run.x[: len(res.t), :3]
    assert np.max(np.linalg.norm(res.x[:, :3] - calm, axis=1)) > 0.01
    assert res.reason is sim.StopReason.FINISHED and _all_finite(res)
    assert mx < WIND_MAX_TOL


@pytest.mark.slow
def test_crazyflie_harder_plant(rotorpy, eight):
    model = vr.RotorPyQuadcopter("crazyflie")
    assert model.params["k_w"] == vr.DEFAULT_K_W["crazyflie"]
    ctl = _hummingbird(eight, 0.5, model, **CF_GAINS, local_search=True)
    res = _fly(model, ctl, (0.9, 0.1, 0.8), 10.0)
    rms, mx, _ = _after(res, eight, 5.0)
    print(f"crazyflie eight 0.5 m/s: RMS {rms * 1e3:.1f} mm, max {mx * 1e3:.1f} mm")
    assert res.finished and _all_finite(res)
    assert rms < CF_RMS_TOL and mx < CF_MAX_TOL


def test_divergence_and_non_finite_are_reported(rotorpy, knot):
    def thrust(tau, rates=(0.0, 0.0, 0.0)):
        return lambda t, x, mem: np.r_[tau, rates]

    # No thrust: the vehicle falls freely and passes max_speed = 5 m/s after ~0.5 s; the
    # model's diverged() hook stops the one loop there.
    model = vr.RotorPyQuadcopter("hummingbird", max_speed=5.0)
    fell = sim.simulate(model, thrust(0.0), model.make_state(KNOT_START), 5.0, dt=DT)
    assert fell.reason is sim.StopReason.DIVERGED and fell.t[-1] < 1.0
    assert "max_speed" in fell.message
    assert np.linalg.norm(fell.x[-1, 3:6]) > 5.0 >= np.linalg.norm(fell.x[-2, 3:6])
    assert np.all(np.isfinite(fell.x))
    # Hover thrust and a 20 rad/s roll-rate command: the rate loop spins the vehicle up past
    # max_body_rate = 10 rad/s.
    spin = vr.RotorPyQuadcopter("hummingbird", max_body_rate=10.0)
    spun = sim.simulate(spin, thrust(spin.mass * 9.81, (20.0, 0.0, 0.0)),
                        spin.make_state(KNOT_START), 2.0, dt=DT)
    assert spun.reason is sim.StopReason.DIVERGED and "max_body_rate" in spun.message
    # The generic position check of simulate still applies (20 m, as RotorPy's FLY_AWAY).
    away = sim.simulate(vr.RotorPyQuadcopter("hummingbird"), thrust(0.0),
                        model.make_state(KNOT_START), 5.0, dt=DT, divergence_radius=20.0)
    assert away.reason is sim.StopReason.DIVERGED and "divergence_radius" in away.message
    bad = sim.simulate(model, thrust(float("nan")), model.make_state(KNOT_START), 1.0, dt=DT)
    assert bad.reason is sim.StopReason.NON_FINITE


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
