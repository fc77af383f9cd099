"""The one simulation loop with a pose stream, an estimated velocity and delayed commands.

Oracles: closed forms of the single and double integrator under known inputs (the sampled
state a policy must see, the position a delayed constant command gives), and the lag formula
of the pose-stream filter's docstring for a motion of constant acceleration, derived by hand:
the backward difference lags by ``h / 2`` and the first-order filter, in steady state on a
ramp, by ``h e / (1 - e)`` with ``e = exp(-h / tc)``.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from vfnav import sim

#: Float sums of a few hundred steps of 1e-3 s: positions are exact to ~1e-13 m.
EXACT = 1e-12


def _recording_policy(u: np.ndarray):
    """A constant command that logs the state it was given."""

    def policy(t, x, memory):
        return sim.Step(u=u, signals={"seen": x.copy()})

    return policy


def test_policy_sees_the_state_at_the_last_measurement() -> None:
    dt, control_dt, rate = 0.001, 0.004, 125.0      # a measurement every 8 steps
    pol = _recording_policy(np.array([1.0, 0.0]))
    res = sim.simulate(sim.SingleIntegrator(2), pol, [0.0, 0.0], 0.2, dt=dt,
                       control_dt=control_dt, measurement=sim.Measurement(rate))
    seen = res.signals["seen"][:, 0]
    t_meas = np.floor(res.t * rate + 1e-9) / rate        # last measurement instant
    np.testing.assert_allclose(seen, t_meas, atol=EXACT)  # x(t) = t under u = 1
    np.testing.assert_allclose(res.x[:, 0], res.t, atol=EXACT)   # the log keeps the truth
    assert np.any(np.abs(seen - res.x[:, 0]) > 1e-3)     # and they differ


@pytest.mark.parametrize("delay", [0.0, 0.003, 0.0025, 0.0105])
def test_delayed_command_arrives_at_the_first_step_after_the_delay(delay: float) -> None:
    dt = 0.001
    res = sim.simulate(sim.SingleIntegrator(1), lambda t, x, m: np.array([1.0]), [0.0], 0.05,
                       dt=dt, control_dt=0.005, delay=delay)
    steps = math.ceil(delay / dt - 1e-9)
    expected = np.maximum(res.t - steps * dt, 0.0)        # zero until the first one arrives
    np.testing.assert_allclose(res.x[:, 0], expected, atol=EXACT)
    np.testing.assert_array_equal(res.u_command[:, 0], 1.0)


def test_no_measurement_and_no_delay_is_the_plain_loop() -> None:
    model = sim.DoubleIntegrator(2)

    def pol(t, x, m):
        return -2.0 * x[:2] - 3.0 * x[2:]

    a = sim.simulate(model, pol, [1.0, -1.0, 0.0, 0.5], 3.0, dt=0.001, control_dt=0.01)
    b = sim.simulate(model, pol, [1.0, -1.0, 0.0, 0.5], 3.0, dt=0.001, control_dt=0.01,
                     measurement=sim.Measurement(1000.0), delay=0.0)
    np.testing.assert_array_equal(a.x, b.x)   # exact measurement at every step: same floats


def test_estimated_velocity_lags_by_the_filters_formula() -> None:
    acc, rate, tc = 2.0, 200.0, 0.02
    h = 1.0 / rate
    e = math.exp(-h / tc)
    lag = h / 2 + h * e / (1 - e)
    pol = _recording_policy(np.array([acc, 0.0, 0.0]))
    res = sim.simulate(sim.DoubleIntegrator(3), pol, np.zeros(6), 1.0, dt=0.001,
                       control_dt=0.005, measurement=sim.Measurement(rate, "estimated", tc))
    seen = res.signals["seen"]
    late = res.t > 0.5                                   # 25 time constants: transient gone
    np.testing.assert_allclose(seen[late, 3], acc * (res.t[late] - lag), atol=1e-9)
    np.testing.assert_allclose(seen[late, 0], res.x[late, 0], atol=EXACT)  # position exact
    np.testing.assert_array_equal(seen[:, 4:6], 0.0)


def test_estimated_velocity_needs_a_velocity_in_the_state() -> None:
    with pytest.raises(ValueError, match="measurement.velocity"):
        sim.simulate(sim.SingleIntegrator(2), lambda t, x, m: np.zeros(2), [0.0, 0.0], 0.1,
                     measurement=sim.Measurement(100.0, "estimated"))


@pytest.mark.parametrize(("kwargs", "name"), [
    ({"measurement": sim.Measurement(300.0)}, "measurement.rate"),   # 3.33 steps of 1 ms
    ({"measurement": "180 Hz"}, "measurement"),
    ({"delay": -0.01}, "delay"),
    ({"delay": float("nan")}, "delay"),
])
def test_bad_sensing_arguments_are_named(kwargs: dict, name: str) -> None:
    with pytest.raises(ValueError, match=name):
        sim.simulate(sim.SingleIntegrator(2), lambda t, x, m: np.zeros(2), [0.0, 0.0], 0.1,
                     dt=0.001, **kwargs)


@pytest.mark.parametrize(("kwargs", "name"), [
    ({"rate": 0.0}, "measurement.rate"),
    ({"rate": 100.0, "velocity": "guessed"}, "measurement.velocity"),
    ({"rate": 100.0, "time_constant": -1.0}, "measurement.time_constant"),
])
def test_bad_measurement_is_named(kwargs: dict, name: str) -> None:
    with pytest.raises(ValueError, match=name):
        sim.Measurement(**kwargs)


def test_net_speed_of_a_straight_run_and_of_a_chatter() -> None:
    from vfnav.scenarios.metrics import net_speed

    t = np.arange(0.0, 3.0 + 1e-9, 0.02)
    straight = np.stack([0.7 * t, 0.0 * t], axis=-1)          # 0.7 m/s along x
    ns = net_speed(t, straight, 1.0)
    assert np.all(np.isnan(ns[t < 1.0 - 1e-9]))
    np.testing.assert_allclose(ns[t >= 1.0], 0.7, rtol=1e-9)  # a few roundings of t
    chatter = np.stack([0.02 * (np.arange(len(t)) % 2), 0.0 * t], axis=-1)   # +-1 m/s
    assert np.nanmax(net_speed(t, chatter, 1.0)) <= 0.02 + 1e-12   # at most one step apart


def test_the_rig_scenario_feeds_the_measurement_to_the_loop() -> None:
    from vfnav import scenarios

    rig = scenarios.load("quad-espcopter-rig").with_duration(1.5)
    exact = rig.model_copy(update={"measurement": None})
    a = scenarios.simulate_scenario(rig).traces[0]
    b = scenarios.simulate_scenario(exact).traces[0]
    # the same drone, disturbances and commands rate: only what the controller sees and when
    # its commands arrive differ, and with them the flight
    assert a.x.shape == b.x.shape
    assert np.max(np.abs(a.position - b.position)) > 1e-3
    # the delayed command: no thrust reaches the drone at t = 0 (the first command arrives
    # 4 steps of 1/720 s later; the body rates logged there are the disturbance alone)
    assert a.u[0, 0] == 0.0 and b.u[0, 0] > 0.0
