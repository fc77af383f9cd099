"""sim.simulate_batch: K robots stepped together agree with K single runs of sim.simulate."""

from __future__ import annotations

import numpy as np
import pytest

from vfnav import VectorField, control, curves, gains, sim
from vfnav.sim.batch import simulate_batch

#: Agreement asked of the batch with K single runs, in the state's units (m, m/s, rad): the
#: same operations on arrays instead of vectors, so only rounding may differ.
AGREE = 1e-9


def _compare(model, ctl, X0, duration, dt, control_dt, *, dists=None, fdists=None,
             model_k=None) -> None:
    b = simulate_batch(model, ctl, X0, duration, dt=dt, control_dt=control_dt,
                       disturbances=dists, force_disturbances=fdists)
    assert b.x.shape[1] == len(X0)
    for k in range(len(X0)):
        r = sim.simulate(model_k(k) if model_k else model, ctl.policy(), X0[k], duration,
                         dt=dt, control_dt=control_dt,
                         disturbance=None if dists is None else dists[k],
                         divergence_radius=np.inf)
        assert r.finished
        np.testing.assert_array_equal(r.t, b.t)
        np.testing.assert_allclose(b.x[:, k], r.x, rtol=0, atol=AGREE)
        np.testing.assert_allclose(b.u[:, k], r.u, rtol=0, atol=AGREE)


@pytest.fixture(scope="module")
def ellipse_field() -> VectorField:
    return VectorField(curves.named("ellipse", a=2.0, b=1.2), speed=1.0,
                       gain=gains.atan(k_f=1.0))


def test_single_integrators_on_a_polyline_with_disturbances() -> None:
    s = np.linspace(0, 2 * np.pi, 200, endpoint=False)
    poly = curves.Polyline.from_points(np.c_[2 * np.cos(s), np.sin(s) + 0.3 * np.sin(3 * s)],
                                       closed=True)
    fld = VectorField(poly, speed=1.0, gain=gains.atan(k_f=2.0))
    X0 = np.random.default_rng(1).uniform(-3, 3, (5, 2))
    dists = [sim.RandomBounded(0.3, 2, seed=k, hold=0.05) for k in range(5)]
    _compare(sim.SingleIntegrator(2), control.SingleIntegrator(fld), X0, 2.0, 0.01, 0.02,
             dists=dists)


@pytest.mark.parametrize("kind", ["unicycle", "skid_steer"])
def test_ground_robots(ellipse_field: VectorField, kind: str) -> None:
    rng = np.random.default_rng(2)
    X0 = np.c_[rng.uniform(-3, 3, (4, 2)), rng.uniform(-3, 3, 4)]
    if kind == "unicycle":
        model, ctl = sim.Unicycle(0.3), control.DifferentialDrive(ellipse_field, 0.3)
    else:
        model = sim.SkidSteer(d=0.3, slip=[(0.5, 0.8)])
        ctl = control.SkidSteer(ellipse_field, 0.3)
    _compare(model, ctl, X0, 2.0, 0.01, 0.02)


def test_quadcopters_on_the_knot_with_force_disturbances() -> None:
    fld = VectorField(curves.named("knot"), speed=4.0, gain=gains.atan(k_f=1.0))
    ctl = control.Quadcopter(fld, mass=0.5, k_v=2.0, k_beta=5.0, drag=0.05)
    assert ctl.compiled            # the batch runs the compiled step in one compiled loop
    model = sim.Quadcopter(0.5, drag=0.05)
    rng = np.random.default_rng(3)
    X0 = np.stack([model.make_state(rng.uniform(-3, 3, 3)) for _ in range(3)])
    fd = [sim.RandomBounded(0.2, 3, seed=k) for k in range(3)]
    _compare(model, ctl, X0, 1.0, 0.002, 0.01, fdists=fd,
             model_k=lambda k: sim.Quadcopter(0.5, drag=0.05, force_disturbance=fd[k]))


def test_quadcopters_on_the_floor_numpy_path() -> None:
    # The ESPcopter's floor and the numpy controller path, on a user's curve that numba cannot
    # compile (np.stack of a list): the field's queries take the numpy path too, and say so.
    c = curves.Parametric(lambda s: np.stack([np.cos(s), np.sin(s), 0.6 + 0 * s], axis=-1),
                          interval=(0, 2 * np.pi), closed=True)
    fld = VectorField(c, speed=0.8, gain=gains.atan(k_f=2.5))
    with pytest.warns(curves.NotCompiledWarning, match="numpy path"):
        ctl = control.Quadcopter(fld, mass=0.0395, k_v=8.0, k_beta=4.0)
    assert not ctl.compiled
    model = sim.Quadcopter(0.0395, floor=True, floor_height=0.02)
    X0 = np.stack([model.make_state([0.5, 0.5, 0.02]), model.make_state([-0.9, 0.1, 0.02])])
    _compare(model, ctl, X0, 0.5, 1 / 360, 1 / 90)


def test_refusals_name_the_argument(ellipse_field: VectorField) -> None:
    local = control.SingleIntegrator(ellipse_field, local_search=True)
    with pytest.raises(ValueError, match="controller"):
        simulate_batch(sim.SingleIntegrator(2), local, np.zeros((2, 2)), 1.0)
    with pytest.raises(ValueError, match="model"):
        simulate_batch(sim.Unicycle(0.3), control.SingleIntegrator(ellipse_field),
                       np.zeros((2, 2)), 1.0)
    with pytest.raises(ValueError, match="X0"):
        simulate_batch(sim.SingleIntegrator(2), control.SingleIntegrator(ellipse_field),
                       np.zeros((2, 3)), 1.0)
