"""Tests of the augmented-space field Phi_v (3.53), the s_v law (3.56) and the local search (5.1).

Oracles: closed-form properties of (3.53) (norm v_r, D_v^T T = 0 at s*), finite differences of
the global closest parameter for the feed-forward of (3.56) (Lemma 3), a circle's centre for the
singular case Omega_v = 0 (3.57), brute-force curvature samples for (3.60), and the thesis'
trefoil (5.3.1.2, Figures 5.19-5.22) and lemniscate (5.3.2.2) runs. Randomness is seeded.
"""

from __future__ import annotations

import numpy as np
import pytest

from vfnav import VectorField, curves, gains, sim
from vfnav.control import AugmentedMemory, AugmentedSingleIntegrator, SingleIntegrator
from vfnav.control.integrators import field_signals
from vfnav.field import AugmentedField
from vfnav.field.augmented import OMEGA_FLOOR

RNG_SEED = 20220318

#: ||Phi_v|| = v_r: G^2 + H^2 = 1 and grad, T unit, so the norm is exact to a few roundings.
NORM_RTOL = 1e-12
#: D_v^T T at s_v = s*: the closest point is refined to ~1e-12 relative (curves' own tests).
ORTHO_ATOL = 1e-9
#: Central-difference step on the global closest parameter s*(x): truncation h^2 |s'''| ~ 1e-12,
#: closest-point noise ~1e-13 / h ~ 1e-7 relative; FD_RTOL covers both.
FD_H = 1e-6
FD_RTOL = 1e-5

# The thesis' trefoil run (5.3.1.2): k_f = 0.5, k_s = 1, x(0) = [-3, -1]. It does not give v_r;
# 1 m/s is used.
TREFOIL_X0 = np.array([-3.0, -1.0])
TREFOIL_SPEED = 1.0
DT = 0.01
#: The control period is DT with a zero-order hold, so even the original field cannot reach
#: D = 0: over one period the robot moves along the chord of the curve, ending (v dt)^2 /
#: (2 rho) off it, and the weak gain k_f = 0.5 pulls back only (2/pi) k_f D v dt per period.
#: Balance: D ~ pi v dt / (4 k_f rho). Measured 0.015 mean, 0.021 max after 20 s on the trefoil
#: (0.008 / 0.012 with dt = 0.005: proportional to dt, so a discretization floor). This bound
#: is that floor with room.
TREFOIL_FLOOR = 0.03
#: "D_v meets D" (thesis: after about 2 s): |D_v - D| below this (1 cm) ...
MEET_ATOL = 1e-2
#: ... by this time. Measured: 1.51 s from s_v(0) = 0.5 (1.92 s for 1 mm; the thesis reports
#: about 2 s).
MEET_BY = 5.0


def _trefoil_field() -> AugmentedField:
    return AugmentedField(curves.named("trefoil"), speed=TREFOIL_SPEED, gain=gains.atan(0.5),
                          k_s=1.0)


# ------------------------------------------------------------------ the field (3.53)
def test_norm_and_orthogonality_at_the_closest_parameter():
    f = _trefoil_field()
    rng = np.random.default_rng(RNG_SEED)
    P = rng.uniform(-3.0, 3.0, size=(50, 2))
    s_star = f.initial_parameter(P)                         # (3.54)
    rec = f.evaluate(P, s_star)
    np.testing.assert_allclose(np.linalg.norm(rec.velocity, axis=-1), TREFOIL_SPEED,
                               rtol=NORM_RTOL)
    np.testing.assert_allclose(rec.orthogonality, 0.0, atol=ORTHO_ATOL)
    # s_v = s* makes Phi_v the original field Phi (3.12) for a static curve.
    phi = VectorField(f.curve, TREFOIL_SPEED, gains.atan(0.5)).evaluate(P)
    unique = phi.unique
    # Same formula on the same closest point; the two closest-point records agree to ~1e-12.
    np.testing.assert_allclose(rec.velocity[unique], phi.velocity[unique], atol=1e-9)
    # Any s_v: (3.53) is not normalized, its components are orthogonal only at a local
    # optimum: ||Phi_v||^2 = v_r^2 (1 - 2 G H grad D_v . T) (exact identity, roundings only).
    s_any = rng.uniform(0.0, 2 * np.pi, size=50)
    rec = f.evaluate(P, s_any)
    cos = np.sum(rec.vector / rec.distance[:, None] * rec.tangent, axis=-1)
    H = np.sqrt(1 - rec.G**2)
    np.testing.assert_allclose(np.sum(rec.velocity**2, axis=-1),
                               TREFOIL_SPEED**2 * (1 - 2 * rec.G * H * cos), rtol=1e-12)


def test_field_signals_accept_the_augmented_record():
    f = _trefoil_field()
    rec = f.evaluate(TREFOIL_X0, 1.0)
    sig = field_signals(rec)
    assert sig["s"] == 1.0 and sig["eta"] == TREFOIL_SPEED and sig["Phi_T_norm"] == 0.0


def test_reverse_flips_the_traversal_only():
    c = curves.named("trefoil")
    fwd = AugmentedField(c, 1.0, gains.atan(0.5), 1.0)
    rev = AugmentedField(c, 1.0, gains.atan(0.5), 1.0, reverse=True)
    a, b = fwd.evaluate(TREFOIL_X0, 2.0), rev.evaluate(TREFOIL_X0, 2.0)
    # Exact: the same arithmetic, with the sign of T flipped.
    np.testing.assert_allclose(a.convergent, b.convergent, atol=0)
    np.testing.assert_allclose(a.traversal, -b.traversal, atol=0)
    # (3.56) follows the local closest point whatever the direction of travel.
    xd = np.array([0.3, -0.2])
    assert fwd.s_v_rate(TREFOIL_X0, 2.0, xd) == rev.s_v_rate(TREFOIL_X0, 2.0, xd)


# ------------------------------------------------------------------ the law (3.56)
def test_feedforward_of_3_56_is_the_rate_of_the_closest_parameter():
    """At s_v = s*, (3.56) reduces to (3.55) = ds*/dt (Lemma 3), in any parameter."""
    rng = np.random.default_rng(RNG_SEED + 1)
    for c in (curves.named("trefoil"), curves.named("ellipse"), curves.named("knot")):
        f = AugmentedField(c, 1.0, gains.atan(1.0), k_s=5.0)
        P = c.point(rng.uniform(0, 2 * np.pi, 20)) + 0.05 * rng.normal(size=(20, c.dim))
        V = rng.normal(size=(20, c.dim))
        s_star = f.initial_parameter(P)
        rate = f.s_v_rate(P, s_star, V)
        sp = f.initial_parameter(P + FD_H * V)
        sm = f.initial_parameter(P - FD_H * V)
        fd = (sp - sm) / (2 * FD_H)
        np.testing.assert_allclose(rate, fd, rtol=FD_RTOL, atol=FD_RTOL)


def test_corrective_term_sign_pulls_s_v_to_the_local_optimum():
    """Figure 3.3: x_v ahead of x* slows s_v down, behind speeds it up (robot at rest)."""
    c = curves.named("circle", radius=1.0)
    f = AugmentedField(c, 1.0, gains.atan(1.0), k_s=2.0)
    p = np.array([1.2, 0.0])                        # s* = 0
    zero = np.zeros(2)
    assert f.s_v_rate(p, 0.3, zero) < 0 < f.s_v_rate(p, -0.3, zero)   # signs only
    assert f.s_v_rate(p, 0.0, zero) == pytest.approx(0.0, abs=1e-15)   # D_v . T = 0 exactly


def test_omega_zero_at_the_centre_of_curvature_is_clamped_and_finite():
    """(3.57): at the centre of a circle N^T D_v = 1/kappa for every s_v, so Omega_v = 0."""
    c = curves.named("circle", radius=1.0)
    f = AugmentedField(c, 1.0, gains.atan(1.0), k_s=1.0)
    s_v = np.linspace(0.0, 2 * np.pi, 7)
    rec = f.evaluate(np.zeros(2), s_v, x_dot=[1.0, 0.5])
    np.testing.assert_allclose(rec.omega, 0.0, atol=1e-12)   # 1 - 1 * 1, roundings only
    assert np.all(rec.omega_clamped)
    assert np.all(np.isfinite(rec.s_v_dot))
    # The floor bounds the feed-forward: |T . x_dot| / OMEGA_FLOOR (+ k_s D_v . T = 0 here).
    assert np.all(np.abs(rec.s_v_dot) <= np.hypot(1.0, 0.5) / OMEGA_FLOOR * (1 + 1e-12))
    # Beyond the centre Omega_v < 0 is clamped too, and inside the safe set it is not.
    assert f.evaluate([-0.5, 0.0], 0.0).omega_clamped
    assert not f.evaluate([0.5, 0.0], 0.0).omega_clamped


def test_safe_initial_set_3_60():
    c = curves.named("trefoil")
    f = AugmentedField(c, 1.0, gains.atan(0.5), 1.0)
    s = np.linspace(0, 2 * np.pi, 20001)
    kmax = c.curvature(s).max()                   # brute-force samples, step 3e-4 rad
    assert f.max_safe_distance() == pytest.approx(1.0 / kmax, rel=1e-6)  # sampling error
    assert AugmentedField(curves.named("circle", radius=2.5), 1.0).max_safe_distance() \
        == pytest.approx(2.5, rel=1e-9)           # 1 / kappa of a circle, refinement tolerance
    r = f.max_safe_distance()
    x_on = c.point(np.array([0.3]))
    n = c.normal(np.array([0.3]))
    assert f.safe_initial_set(x_on)[0]
    assert not f.safe_initial_set(c.point(np.array([0.0])) + 2.0 * np.array([1.0, 0.0]))
    assert f.safe_initial_set(x_on + 0.5 * r * n)[0]


def test_propagate_tracks_the_closest_point_along_a_motion():
    """Integrating (3.56) from s* along a straight motion stays on the local closest point."""
    c = curves.named("ellipse")
    f = AugmentedField(c, 1.0, gains.atan(1.0), k_s=1.0)
    p0, p1 = np.array([2.3, 0.1]), np.array([1.6, 1.3])
    s0 = f.initial_parameter(p0)
    s1 = f.propagate(s0, p0, p1, 1.0, substeps=20)
    # RK4 over 20 steps of a smooth rate: error ~ (0.05)^4 |s^(5)| ~ 1e-6.
    assert float(s1) == pytest.approx(float(f.initial_parameter(p1)), abs=1e-5)


def test_measured_velocity_stops_s_v_with_the_robot_and_the_field_option_does_not():
    """End of Section 3.3.3: x_dot measured (s_v stops) or assumed Phi_v (s_v runs ahead)."""
    c = curves.named("circle", radius=1.0)
    f = AugmentedField(c, 1.0, gains.atan(1.0), k_s=1.0)
    p = np.array([1.1, 0.0])
    s0 = f.initial_parameter(p)
    # No motion and D_v . T = 0 at s*: the rate is the closest point's rounding, ~1e-15/s.
    assert float(f.propagate(s0, p, p, 1.0)) == pytest.approx(float(s0), abs=1e-12)
    ahead = float(f.propagate(s0, p, p, 1.0, x_dot="field"))
    assert ahead > float(s0) + 0.1
    # Held still with a large k_s (end of Section 3.3.3), the corrective term balances the
    # feed-forward: x_v settles a little ahead of x. (With k_s = 1 it does not: the
    # feed-forward T^T Phi_v / Omega_v grows without bound as x_v nears the focal point.)
    stiff = AugmentedField(c, 1.0, gains.atan(1.0), k_s=20.0)
    far = float(stiff.propagate(s0, p, p, 5.0, x_dot="field", substeps=400))
    settled = stiff.evaluate(p, far)
    assert abs(float(settled.s_v_dot)) < 1e-6       # at rest (decay exp(-20 t) over 5 s)
    assert 0.0 < far - float(s0) < 0.1              # ahead, by about 0.04 rad


def test_controller_measured_velocity_through_a_motion_failure():
    """With the robot stopped by a failure, s_v stops with "measured" but not with "command"."""
    c = curves.named("circle", radius=1.0)
    f = AugmentedField(c, 1.0, gains.atan(1.0), k_s=1.0)
    runs = {}
    for mode in ("measured", "command"):
        ctrl = AugmentedSingleIntegrator(f, velocity=mode, global_signals=False)
        runs[mode] = sim.simulate(sim.SingleIntegrator(2), ctrl.policy(), [1.0, 0.0], 2.0,
                                  dt=DT, failures=[(0.5, 1.5)])
    k0, k1 = int(0.6 / DT), int(1.4 / DT)
    sv_m = runs["measured"].signals["s_v"]
    sv_c = runs["command"].signals["s_v"]
    assert abs(sv_m[k1] - sv_m[k0]) < 1e-9          # frozen: no motion, D_v . T = 0 kept
    assert sv_c[k1] - sv_c[k0] > 0.3                # keeps going (about 0.6 rad over 0.8 s)


def test_controller_memory_is_explicit():
    f = _trefoil_field()
    ctrl = AugmentedSingleIntegrator(f)
    u, rec, mem = ctrl(0.0, TREFOIL_X0)
    assert isinstance(mem, AugmentedMemory) and mem.s_v == pytest.approx(   # same query
        float(f.initial_parameter(TREFOIL_X0)))
    u2, rec2, mem2 = ctrl(0.0, TREFOIL_X0, mem)      # zero elapsed time: same s_v
    assert mem2.s_v == mem.s_v and np.array_equal(u, u2)
    _, rec3, _ = ctrl(0.0, TREFOIL_X0, 1.25)         # a number is s_v(0)
    assert float(rec3.s_v) == 1.25
    with pytest.raises(TypeError, match="velocity"):
        AugmentedSingleIntegrator(f, velocity="guess")
    with pytest.raises(ValueError, match="time-varying|static"):
        AugmentedField(curves.named("saddle"), 1.0)


# ------------------------------------------------------------------ the trefoil (5.3.1.2)
def test_trefoil_from_the_closest_parameter_keeps_its_branch_through_the_crossings():
    """Figures 5.19-5.20: s_v(0) = s* (3.54); the robot converges and laps the trefoil."""
    f = _trefoil_field()
    ctrl = AugmentedSingleIntegrator(f, global_signals=False)
    res = sim.simulate(sim.SingleIntegrator(2), ctrl.policy(), TREFOIL_X0, 32.0, dt=DT)
    assert res.reason == sim.StopReason.FINISHED
    s_v, D_v = res.signals["s_v"], res.signals["D_v"]
    cp = f.curve.closest(res.x)                     # the global closest point, for comparison
    D = cp.distance
    assert s_v[0] == pytest.approx(float(f.initial_parameter(TREFOIL_X0)))   # (3.54), same query
    # s_v increases monotonically, through two full laps, without a jump.
    ds = np.diff(s_v)
    assert np.all(ds > 0) and ds.max() < 0.05       # ~|Phi_v| dt / |r'| <= 0.01 / 1
    assert (s_v[-1] - s_v[0]) / (2 * np.pi) > 2.0   # two laps (2.1 measured)
    late = res.t >= 20.0
    assert D_v[late].max() < TREFOIL_FLOOR
    # Passing the triple point (the origin): the global s* jumps between branches, s_v does
    # not, and D stays small (it can only be below D_v, the local optimum).
    at_x = np.linalg.norm(res.x, axis=-1) < 0.2     # within 20 cm of the triple point
    crossing = late & at_x
    assert crossing.sum() > 10                      # 0.4 m at 1 m/s: ~40 samples a pass
    assert D[crossing].max() < TREFOIL_FLOOR
    assert np.all(D[late] <= D_v[late] + 1e-9)      # a global optimum; closest-point accuracy
    jumps = np.abs(np.diff(np.unwrap(cp.s[late])))
    assert jumps.max() > 1.0                        # the global closest point switched branch
    # Early on, before convergence, crossings make D drop to ~0 while D_v does not (Fig. 5.20).
    early = (res.t < 20.0) & (np.abs(D - D_v) > 0.05)   # 5 cm: well above the floor
    assert early.any() and np.all(D[early] < D_v[early])


def test_trefoil_from_elsewhere_meets_the_closest_point():
    """Figures 5.21-5.22: s_v(0) not a local optimum; D_v meets D within seconds."""
    f = _trefoil_field()
    s0 = 0.5
    rec0 = f.evaluate(TREFOIL_X0, s0)
    assert abs(float(rec0.orthogonality)) > 1.0     # far from D_v^T T = 0
    ctrl = AugmentedSingleIntegrator(f)  # logs the global D and s* as signals
    res = sim.simulate(sim.SingleIntegrator(2), ctrl.policy(), TREFOIL_X0, 6.0, dt=DT,
                       memory0=s0)
    D_v, D = res.signals["D_v"], res.signals["D"]
    assert D_v[0] - D[0] > 0.5                      # "initially D_v is significantly larger"
    met = np.nonzero(np.abs(D_v - D) < MEET_ATOL)[0]
    assert met.size and res.t[met[0]] <= MEET_BY
    k = met[0]
    # The local optimum reached is the global one: s_v = s* (mod 2 pi) there.
    gap = (res.signals["s_v"][k] - res.signals["s_star"][k] + np.pi) % (2 * np.pi) - np.pi
    assert abs(gap) < 0.05      # D_v within 1 cm of D at a distance ~1 m: |s_v - s*| ~ 1e-2
    # ... and they stay together for the rest of the run (no crossing before t = 6 s).
    assert np.all(np.abs(D_v[k:] - D[k:]) < MEET_ATOL)


# ------------------------------------------------------------------ the lemniscate (5.1)
def test_lemniscate_local_search_does_not_switch_lobes_at_the_crossing():
    """Section 5.3.2.2: with the windowed search (5.1) the robot passes the self-intersection;
    the global search switches branch there and turns back into the same lobe."""
    c = curves.named("lemniscate")                    # a = 4, b = 1.5
    field = VectorField(c, 0.5, gains.atan(3.0))     # v_r = 0.5, k_f = 3 as in the thesis
    s0 = np.pi / 2 - 0.15                             # the crossing is at s = pi/2
    T = c.tangent(np.array(s0))
    p0 = c.point(np.array(s0)) + 0.1 * np.array([-T[1], T[0]])   # still converging
    runs = {}
    for local in (True, False):
        pol = SingleIntegrator(field, local_search=local).policy()
        runs[local] = sim.simulate(sim.SingleIntegrator(2), pol, p0, 2.5, dt=DT)
    loc, glob = runs[True], runs[False]
    s_loc = loc.signals["s"]
    assert np.all(np.diff(s_loc) > 0)                # keeps increasing through the crossing
    assert s_loc[-1] > np.pi / 2 + 0.2               # well past the crossing (0.28 measured)
    assert loc.x[-1, 0] < -0.4                       # went on into the left lobe
    jumps = np.abs(np.diff(np.unwrap(glob.signals["s"])))
    assert jumps.max() > 2.0                         # the global s* jumped to the other branch
    assert glob.x[-1, 0] > 0.5                       # and the robot turned back to the right
