"""Regression tests of issue 16, obstacles: committed sides, the A = Phi stall, narrow gaps,
the scanner's pose.

Oracles: the side of a contour is the sign of the 2D cross product of the normal and
``T_lambda`` computed here; distances to discs and boxes are computed here in closed form; the
stall and the squeeze through a gap are shown first on the thesis' (3.72) without a pass (what
the library did before), then prevented; the scanner's ranges come from plane geometry.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from vfnav import VectorField, curves, gains, scenarios, sim
from vfnav.control import DoubleIntegrator, SingleIntegrator
from vfnav.field import ContourPass, NavigationField, NavigationMode
from vfnav.field.navigation import BLOCK_MARGIN, MEMBER_HYSTERESIS
from vfnav.obstacles import Box, ObstacleSet, RangeScanner, Sphere

LAM = 0.3
DT = 0.02     # 50 Hz, as the catalogue's integrator scenarios
#: The single integrator moves v_r DT = 1 cm per held step (v_r = 0.5 m/s): below D_in0 the
#: distance to the contoured obstacle can fall below lambda by at most about that much.
STEP_MARGIN = 0.01


def _line() -> curves.Polyline:
    return curves.Polyline.from_points([[-10.0, 0.0], [10.0, 0.0]], closed=False)


def _side(n: np.ndarray, T: np.ndarray) -> float:
    """+1: T_lambda is the normal turned counter-clockwise; -1: clockwise."""
    return float(np.sign(n[0] * T[1] - n[1] * T[0]))


def _disc_distance(P: np.ndarray, c: tuple[float, float], r: float) -> np.ndarray:
    return np.linalg.norm(P - np.asarray(c), axis=-1) - r


def _box_distance(P: np.ndarray, c: tuple[float, float], h: tuple[float, float]) -> np.ndarray:
    q = np.abs(P - np.asarray(c)) - np.asarray(h)
    return np.linalg.norm(np.maximum(q, 0.0), axis=-1) + np.minimum(q.max(axis=-1), 0.0)


# ------------------------------------------------------------------ committed side per pass
def test_committed_side_does_not_flip_across_the_head_on_line():
    """On S_o just either side of the line where Phi points at a disc centred on the path,
    (3.72) without a pass turns the robot to opposite sides; with the pass started on one
    side, the other point keeps it."""
    ob = Sphere([0.0, 0.0], 0.3)
    nav = NavigationField(VectorField(_line(), 1.0, gains.atan(1.0)), ob, 0.4, 0.6, 0.8,
                          auxiliary="field")
    below, above = np.array([-0.69, -0.04]), np.array([-0.69, 0.04])
    r_below, r_above = nav.evaluate(below), nav.evaluate(above)
    assert int(r_below.mode) == int(r_above.mode) == NavigationMode.PSI
    n_b, n_a = ob.closest(below).normal, ob.closest(above).normal
    side_b = _side(n_b, r_below.psi.tangent)
    assert side_b == -_side(n_a, r_above.psi.tangent)       # the thesis' flip
    held = nav.evaluate(above, contour=r_below.contour)
    assert _side(n_a, held.psi.tangent) == side_b and bool(held.psi.held)
    np.testing.assert_allclose(np.linalg.norm(held.velocity), 1.0, rtol=1e-12)  # ||F|| = v_r


def test_pass_starts_when_contouring_and_ends_outside_the_influence():
    ob = Sphere([0.0, 0.0], 0.3)
    nav = NavigationField(VectorField(_line(), 1.0, gains.atan(1.0)), ob, 0.4, 0.6, 0.8)
    assert nav.evaluate([-2.0, 0.0]).contour is None               # far away: no pass
    assert nav.evaluate([1.0, 0.0]).contour is None                # near, leaving, no pass
    started = nav.evaluate([-0.75, -0.05]).contour                 # contouring: a pass
    assert isinstance(started, ContourPass) and started.member == -1
    kept = nav.evaluate([1.0, 0.0], contour=started)               # moving away, inside D_in0
    assert kept.contour is not None
    gone = nav.evaluate([1.5, 0.0], contour=kept.contour)          # D_o = 1.2 > D_in0 = 0.8
    assert gone.contour is None
    with pytest.raises(ValueError, match="contour"):
        nav.evaluate([0.0, 1.0], contour="left")


def test_pass_keeps_its_member_until_another_is_nearer_by_the_hysteresis():
    obs = ObstacleSet([Sphere([-0.5, 0.0], 0.3), Sphere([0.5, 0.0], 0.3)])
    nav = NavigationField(VectorField(_line(), 1.0, gains.atan(1.0)), obs, LAM, 0.45, 0.6)
    pass0 = ContourPass(0, np.array([0.0, 1.0]))
    # x = 0.005: member 1 nearer by 0.01 m < MEMBER_HYSTERESIS lambda = 0.015 m.
    p = np.array([0.005, 0.55])
    d0, d1 = _disc_distance(p, (-0.5, 0.0), 0.3), _disc_distance(p, (0.5, 0.0), 0.3)
    assert 0 < d0 - d1 < MEMBER_HYSTERESIS * LAM
    assert int(nav.evaluate(p).obstacle_index) == 1                  # nearest, without a pass
    assert int(nav.evaluate(p, contour=pass0).obstacle_index) == 0   # kept
    q = np.array([0.05, 0.55])                                       # nearer by 0.1 m
    assert int(nav.evaluate(q, contour=pass0).obstacle_index) == 1


# ------------------------------------------------------------------ the A = Phi stall
@pytest.mark.parametrize("kf_rho", [2.5, 4.0])
def test_head_on_stall_with_A_phi_at_kf_rho_2_5_and_4_is_prevented_by_the_pass(kf_rho):
    R, lam = 0.3, 0.4
    ob = Sphere([0.0, 0.0], R)
    phi = VectorField(_line(), 1.0, gains.atan(kf_rho / (R + lam)))
    nav = NavigationField(phi, ob, lam, 0.6, 0.8, auxiliary="field")
    # The hazard: (3.72) evaluated afresh each step stalls in front of the disc for good.
    res = sim.simulate(sim.SingleIntegrator(2), lambda t, x, m: nav.evaluate(x).velocity,
                       [-2.0, 0.0], 8.0, dt=0.01)
    assert res.x[-1, 0] < -0.6
    # The controller carries the pass: it goes round and back to the path.
    res = sim.simulate(sim.SingleIntegrator(2), SingleIntegrator(nav).policy(), [-2.0, 0.0],
                       8.0, dt=0.01)
    assert res.reason is sim.StopReason.FINISHED
    assert res.x[-1, 0] > 2.0 and abs(res.x[-1, 1]) < 0.05
    assert _disc_distance(res.x, (0.0, 0.0), R).min() > lam - 0.01   # v_r dt = 1 cm


def test_default_auxiliary_is_the_tangent_which_goes_round_without_a_pass():
    R, lam = 0.3, 0.4
    ob = Sphere([0.0, 0.0], R)
    nav = NavigationField(VectorField(_line(), 1.0, gains.atan(4.0 / (R + lam))), ob, lam,
                          0.6, 0.8)
    assert nav.auxiliary == "tangent"
    res = sim.simulate(sim.SingleIntegrator(2), lambda t, x, m: nav.evaluate(x).velocity,
                       [-2.0, 0.0], 8.0, dt=0.01)
    assert res.x[-1, 0] > 2.0


# ------------------------------------------------------------------ narrow gaps
def _gap(gap: float) -> tuple[ObstacleSet, tuple, tuple]:
    disc = ((0.0, 0.3 + gap / 2), 0.3)
    wall = ((0.0, -gap / 2 - 0.5), (1.0, 0.5))
    return ObstacleSet([Sphere(*disc), Box(*wall)]), disc, wall


@pytest.mark.parametrize("gap", [0.3, 0.4, 0.5])
def test_gap_between_disc_and_wall_narrower_than_2_lambda_stops_blocked_above_clearance(gap):
    obs, disc, wall = _gap(gap)
    phi = VectorField(_line(), 0.5, gains.atan(2.0))
    nav = NavigationField(phi, obs, LAM, 0.45, 0.6)
    res = sim.simulate(sim.SingleIntegrator(2), SingleIntegrator(nav).policy(), [-3.0, 0.0],
                       20.0, dt=DT)
    assert res.reason is sim.StopReason.BLOCKED
    clear = np.minimum(_disc_distance(res.x, *disc), _box_distance(res.x, *wall))
    assert clear.min() >= LAM                   # never below the clearance (measured >= 0.308)
    assert res.x[-1, 0] < 0.0                   # stopped before the gap (measured x <= -0.37)
    assert res.signals["blocked"][-1] == 1.0 and not np.any(res.signals["blocked"][:-1])
    rec = nav.evaluate(res.x[-1])
    assert bool(rec.blocked)
    np.testing.assert_array_equal(rec.velocity, 0.0)
    J, dt = nav.derivatives_from(res.x[-1], 0.0, rec)
    np.testing.assert_array_equal(J, 0.0)
    np.testing.assert_array_equal(dt, 0.0)


def test_gap_wider_than_2_lambda_plus_margin_is_passed_at_clearance():
    gap = 2 * (1 + BLOCK_MARGIN) * LAM + 0.05
    obs, disc, wall = _gap(gap)
    nav = NavigationField(VectorField(_line(), 0.5, gains.atan(2.0)), obs, LAM, 0.45, 0.6)
    res = sim.simulate(sim.SingleIntegrator(2), SingleIntegrator(nav).policy(), [-3.0, 0.0],
                       20.0, dt=DT)
    assert res.reason is sim.StopReason.FINISHED and res.x[-1, 0] > 5.0
    clear = np.minimum(_disc_distance(res.x, *disc), _box_distance(res.x, *wall))
    assert clear.min() >= LAM - STEP_MARGIN


def test_overlapping_discs_are_gone_round_not_blocked():
    """Two discs whose clearances overlap leave no gap: the robot slides from one to the
    other round the outside, and the nearest member changes once."""
    centres = [(-0.25, 0.05), (0.25, 0.05)]
    obs = ObstacleSet([Sphere(c, 0.3) for c in centres])
    nav = NavigationField(VectorField(_line(), 0.5, gains.atan(2.0)), obs, LAM, 0.45, 0.6)
    res = sim.simulate(sim.SingleIntegrator(2), SingleIntegrator(nav).policy(), [-3.0, 0.0],
                       25.0, dt=DT)
    assert res.reason is sim.StopReason.FINISHED and res.x[-1, 0] > 5.0
    d = np.stack([_disc_distance(res.x, c, 0.3) for c in centres])
    assert d.min() >= LAM - STEP_MARGIN
    near = d.min(axis=0) < 0.6
    assert np.sum(np.diff(np.argmin(d, axis=0)[near]) != 0) == 1


def test_double_integrator_blocked_before_the_gap():
    """The run ends where the field is blocked (the robot still moving: the field does not
    brake ahead). k_v = 10 1/s: the velocity follows F within 0.1 s, and the clearance keeps
    the single integrator's one-step margin (measured 0.302 m; 0.274 m with k_v = 4)."""
    obs, disc, wall = _gap(0.4)
    nav = NavigationField(VectorField(_line(), 0.5, gains.atan(2.0)), obs, LAM, 0.45, 0.6)
    res = sim.simulate(sim.DoubleIntegrator(2), DoubleIntegrator(nav, 10.0).policy(),
                       [-3.0, 0.0, 0.5, 0.0], 20.0, dt=0.005, control_dt=DT)
    assert res.reason is sim.StopReason.BLOCKED
    clear = np.minimum(_disc_distance(res.x[:, :2], *disc), _box_distance(res.x[:, :2], *wall))
    assert clear.min() >= LAM - STEP_MARGIN and res.x[-1, 0] < 0.0


def test_narrow_gap_scenario_ends_blocked_and_counts_as_ok(tmp_path: Path):
    out = tmp_path / "gap"
    outcome = scenarios.run_scenario(scenarios.load("integrator-narrow-gap"), out,
                                     animation=False)
    m = json.loads((out / "metrics.json").read_text())
    assert m["status"] == "ok", m["why"]
    assert outcome.passed and m["blocked"] is True and m["finished"] is False
    assert m["obstacle_clearance_min"] >= 0.3
    assert all(r["stop_reasons"] == ["blocked"] for r in m["runs"].values())


# ------------------------------------------------------------------ the scanner's pose
def test_scanner_with_a_narrow_fov_looks_where_the_robot_looks_from_its_mount():
    disc = Sphere([0.0, 2.0], 0.25)                     # straight up from the origin
    sc = RangeScanner(n_beams=9, max_range=5.0, fov=np.pi / 2, mount=(0.5, 0.0, 0.0))
    facing = sc.scan([0.0, 0.0, np.pi / 2], [disc])     # heading +y: the scanner at (0, 0.5)
    np.testing.assert_allclose(facing.pose, [0.0, 0.5, np.pi / 2], atol=1e-15)
    mid = np.argmin(np.abs(facing.angles))
    # Plane geometry: from (0, 0.5) along +y the circle is met at y = 2 - 0.25.
    np.testing.assert_allclose(facing.ranges[mid], 2.0 - 0.25 - 0.5, rtol=1e-12)
    away = sc.scan([0.0, 0.0, 0.0], [disc])             # heading +x: the disc is 90 deg left,
    assert not away.hit.any()                           # outside the +-45 deg field of view
    turned = RangeScanner(n_beams=9, max_range=5.0, fov=np.pi / 2, mount=(0.0, 0.0, np.pi / 2))
    assert turned.scan([0.0, 0.0, 0.0], [disc]).hit.any()   # mounted looking left
    with pytest.raises(ValueError, match="mount"):
        RangeScanner(mount=(0.0, 0.0))


def test_scenario_scanner_casts_from_the_robot_pose():
    from vfnav.scenarios.build import _PoseScan

    disc = Sphere([0.0, 2.0], 0.25)
    sensor = _PoseScan(RangeScanner(n_beams=31, max_range=5.0, fov=np.pi / 3), [(0.0, disc)])
    sensor.look(0.0, np.array([0.0, 0.0, np.pi / 2]))
    seen = sensor(0.0, np.array([0.3, 0.0]))
    assert seen is not None
    np.testing.assert_allclose(np.abs(_disc_distance(seen.points, (0.0, 2.0), 0.25)), 0.0,
                               atol=1e-9)            # hit points lie on the circle
    sensor.look(0.0, np.array([0.0, 0.0, -np.pi / 2]))   # facing away
    assert sensor(0.0, np.array([0.3, 0.0])) is None


def test_ros_navigator_publishes_blocked_before_the_narrow_gap():
    from vfnav.adapters import ros as vros

    nav = vros.Navigator(scenarios.load("integrator-narrow-gap"))
    x, modes = np.array([-3.0, 0.0]), []
    for k in range(400):                              # 8 s at 50 Hz: the stop comes at 5.2 s
        out = nav.command(k * DT, x)
        modes.append(out.mode)
        if out.mode == "blocked":
            break
        x = x + DT * np.asarray(out.u)                # the single integrator, exactly
    assert modes[-1] == "blocked" and "contouring" in modes
    np.testing.assert_array_equal(out.u, 0.0)
    assert x[0] < 0.0


def test_jacobian_next_to_an_approach_switch_stays_that_of_its_piece():
    # (3.72) jumps where D_o^T Phi changes sign inside D_in0 (from the blend to Phi). A central
    # difference across that line is O(v_r / h), about 1e5 1/s here; the Jacobian must stay
    # that of the piece of F at the point.
    phi = VectorField(curves.named("circle", radius=2.0), speed=1.0, gain=gains.atan(1.0))
    nav = NavigationField(phi, Sphere([2.0, 0.0], 0.3), lam=0.4, D_in=0.6, D_in0=0.8)
    c, rho = np.array([2.0, 0.0]), 0.3 + 0.7          # signed distance 0.7: inside the blend

    def point(a):
        return c + rho * np.array([np.cos(a), np.sin(a)])

    def approach(a):
        p = point(a)
        return float(np.dot(p - c, phi.velocity(p))) < 0.0

    # bracket a switch of the approach test on the circle of radius rho round the disc
    grid = np.linspace(0.0, 2 * np.pi, 73)
    flags = [approach(a) for a in grid]
    k = next(i for i in range(72) if flags[i] != flags[i + 1])
    lo, hi = grid[k], grid[k + 1]
    for _ in range(60):
        mid = 0.5 * (lo + hi)
        lo, hi = (mid, hi) if approach(mid) == flags[k] else (lo, mid)
    a_star = 0.5 * (lo + hi)
    for sgn in (1.0, -1.0):
        near = nav.jacobian(point(a_star + sgn * 1e-7 / rho))       # 1e-7 m from the line
        ref = nav.jacobian(point(a_star + sgn * 1e-3 / rho))        # 1 mm away, same piece
        # the piece's Jacobian changes by O(1 mm) between the two points: a 10 % + 0.5 1/s
        # allowance is far below the O(1e5) of a difference across the jump
        assert np.all(np.isfinite(near))
        np.testing.assert_allclose(near, ref, rtol=0.1, atol=0.5)
