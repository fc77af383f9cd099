"""sim.simulate refuses runs that cannot fit before any work, and measures divergence from a
centre of the caller's choice (a curve far from the origin is not a divergence)."""

from __future__ import annotations

import numpy as np
import pytest

from vfnav import sim


def _hold(t: float, x: np.ndarray, memory: object) -> sim.Step:
    return sim.Step(u=np.zeros(2))


def _never(t: float, x: np.ndarray, memory: object) -> sim.Step:
    raise AssertionError("the policy must not run: the call is refused before any work")


@pytest.mark.parametrize("duration, dt", [(1e15, 1e-3), (1.0, 1e-300), (1e308, 1.0)])
def test_too_many_steps_is_refused_naming_duration(duration: float, dt: float) -> None:
    with pytest.raises(ValueError, match="duration"):
        sim.simulate(sim.SingleIntegrator(2), _never, [0.0, 0.0], duration, dt=dt)


def test_a_log_that_would_not_fit_is_refused_with_its_size() -> None:
    # 3e9 steps are allowed, but logging each of them (1 + 2 + 2 * 2 values) is 168 GB
    with pytest.raises(ValueError, match=r"GiB"):
        sim.simulate(sim.SingleIntegrator(2), _never, [0.0, 0.0], 3e6, dt=1e-3)


def test_divergence_is_measured_from_the_given_centre() -> None:
    far = np.array([5e4, 0.0])
    res = sim.simulate(sim.SingleIntegrator(2), _hold, far, 0.1, dt=0.01,
                       divergence_radius=1e4, divergence_center=far)
    assert res.reason == sim.StopReason.FINISHED
    res = sim.simulate(sim.SingleIntegrator(2), _hold, far, 0.1, dt=0.01,
                       divergence_radius=1e4)
    assert res.reason == sim.StopReason.DIVERGED     # from the origin, it is 5e4 m away


def test_divergence_center_shape_is_checked() -> None:
    with pytest.raises(ValueError, match="divergence_center"):
        sim.simulate(sim.SingleIntegrator(2), _never, [0.0, 0.0], 1.0, dt=0.1,
                     divergence_center=[0.0, 0.0, 0.0])
