"""Moving obstacles in scenario files: formulas in t (exact velocity) or waypoints with times;
refused motions name their key; the catalogue scenario keeps its clearance."""

from __future__ import annotations

import numpy as np
import pytest

from vfnav import scenarios
from vfnav.scenarios import registry as R
from vfnav.scenarios import schema as S


def _sphere(motion: dict) -> S.SphereObstacle:
    return S.SphereObstacle(type="sphere", center=[1.0, 2.0], radius=0.5, motion=motion)


def test_formula_motion_translates_the_shape_with_its_exact_velocity() -> None:
    ob = R.build_obstacle(_sphere({"type": "formula", "coords": ["a*cos(w*t)", "a*sin(w*t)"],
                                   "params": {"a": 2.0, "w": 0.5}}))
    for t in (0.0, 1.3, 7.0):
        shift = np.array([2 * np.cos(0.5 * t), 2 * np.sin(0.5 * t)])
        # the surface point straight below the moved centre: rounding only
        q = ob.closest(np.array([1.0, 2.0]) + shift + [0.0, -3.0], t)
        np.testing.assert_allclose(q.distance, 2.5, atol=1e-12)
        np.testing.assert_allclose(ob.center_velocity(t),
                                   [-np.sin(0.5 * t), np.cos(0.5 * t)], atol=1e-12)


def test_waypoint_motion_is_linear_between_times_and_held_outside() -> None:
    ob = R.build_obstacle(_sphere({"type": "waypoints", "times": [1.0, 3.0],
                                   "points": [[0.0, 0.0], [4.0, -2.0]]}))
    np.testing.assert_array_equal(ob.center_position(0.0), [0.0, 0.0])
    np.testing.assert_allclose(ob.center_position(2.0), [2.0, -1.0], atol=1e-15)
    np.testing.assert_array_equal(ob.center_position(9.0), [4.0, -2.0])
    np.testing.assert_allclose(ob.center_velocity(2.0), [2.0, -1.0], atol=1e-15)
    np.testing.assert_array_equal(ob.center_velocity(5.0), [0.0, 0.0])


@pytest.mark.parametrize("motion, key, words", [
    ({"type": "formula", "coords": ["t", "os.system(1)"]}, "motion.coords[1]", "unknown name"),
    ({"type": "formula", "coords": ["s", "0"]}, "motion", "in t only"),
    ({"type": "formula", "coords": ["t", "0", "0"]}, "motion", "2 formulas"),
    ({"type": "waypoints", "times": [0, 0], "points": [[0, 0], [1, 1]]}, "motion", "increase"),
    ({"type": "waypoints", "times": [0, 1], "points": [[0, 0, 0], [1, 1, 1]]}, "motion",
     "one per time"),
])
def test_bad_motion_is_bad_input_naming_the_key(motion: dict, key: str, words: str) -> None:
    text = scenarios.catalogue_text("integrator-moving-obstacle")
    data = __import__("yaml").safe_load(text)
    data["obstacles"][0]["motion"] = motion
    with pytest.raises(scenarios.ScenarioError) as info:
        scenarios.parse(data)
    assert f"obstacles[0].{key}" in str(info.value) and words in str(info.value)


def test_moving_obstacle_scenario_keeps_lambda_and_returns_to_the_curve() -> None:
    out = scenarios.simulate_scenario(scenarios.load("integrator-moving-obstacle"))
    m = out.metrics
    lam = out.scenario.field.avoidance.lam
    assert m["status"] == "ok", m["why"]
    # the disc was really met (the field contoured it), and never closer than lambda
    assert lam <= m["obstacle_clearance_min"] < out.scenario.field.avoidance.D_in0
    assert m["contour_directions"]
