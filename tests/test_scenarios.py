"""Scenarios: every built-in scenario runs end to end and meets its thesis section's claim; bad
scenario files give one clear message with the key path, exit code 2 and no run folder.

Oracles: the claims of the thesis sections, written as each scenario's ``checks`` (evaluated by
the runner into metrics.json); the thesis' own numbers for the catalogue's parameters; the
exact message templates of :mod:`vfnav.scenarios.errors`.
"""

from __future__ import annotations

import json
from pathlib import Path

import pytest
import yaml

from vfnav import scenarios
from vfnav.cli import main

#: Shortened durations (s) for the end-to-end runs: long enough for each scenario to converge
#: and show its claim, so every check is evaluated (``check_shortened``) except those that
#: carry a larger ``min_duration``. The full durations are in the catalogue.
TEST_DURATIONS = {
    "quad-knot": 6.0,
    "quad-obstacles": 32.0,
    "quad-eight": 19.0,
    "quad-saddle": 10.0,
    "quad-espcopter": 5.0,
    "quad-espcopter-rig": 5.0,
    "quad-racing": 25.0,
    "quad-racing-c1": 25.0,          # two runs of quad-racing (slow)
    "integrator-letters": 6.0,
    "ellipse-singular": 4.0,
    "trefoil-augmented": 20.0,
    "diffdrive-ellipse": 25.0,
    "skidsteer-lemniscate": 35.0,
    "skidsteer-cones": 40.0,
    "skidsteer-outdoor": 60.0,
    "manipulator-circle": 15.0,
    "manipulator-winding": 60.0,    # the laps ratio needs the full run (slow: about 90 s)
    "path-vs-trajectory": 10.0,
    "integrator-moving-obstacle": 40.0,
    "integrator-contouring": 45.0,   # the laps of the passing runs need the full run (slow)
    "integrator-open-curve": 60.0,     # it stops at the end of its curve at about 16 s
    "integrator-narrow-gap": 15.0,
}

REQUIRED_KEYS = ("distance_final", "distance_max_after_convergence", "distance_bound",
                 "converged", "time_to_converge", "speed_error_rms", "obstacle_clearance_min",
                 "wall_time", "scenario", "checks")

#: The catalogue rows of shared/design/scenarios.md (every one must be shipped).
#: RotorPy's vehicles (extra ``rotorpy``) are flown in tests/test_rotorpy_scenarios.py.
ROTORPY_SCENARIOS = {"rotorpy-knot", "rotorpy-knot-wind", "rotorpy-crazyflie"}
CATALOGUE = set(TEST_DURATIONS) | ROTORPY_SCENARIOS


def test_catalogue_has_every_row_of_the_design() -> None:
    assert set(scenarios.names()) == CATALOGUE
    assert QUICK_SCENARIOS <= set(TEST_DURATIONS)   # a misspelt quick one would run nowhere


#: Scenarios whose claim the default set checks: one or two per robot kind, each a few seconds
#: once its kernels are compiled. The others are in the ``slow`` set (CI runs them all).
QUICK_SCENARIOS = {"quad-knot", "quad-espcopter", "integrator-open-curve", "diffdrive-ellipse",
                   "skidsteer-lemniscate", "manipulator-circle", "integrator-narrow-gap"}


@pytest.mark.parametrize("name", [n if n in QUICK_SCENARIOS else pytest.param(
    n, marks=pytest.mark.slow) for n in sorted(TEST_DURATIONS)])
def test_builtin_scenario_meets_its_claim(name: str, tmp_path: Path) -> None:
    scn = scenarios.load(name)
    out = tmp_path / name
    outcome = scenarios.run_scenario(scn, out, duration=TEST_DURATIONS[name], animation=False,
                                     check_shortened=True)
    m = json.loads((out / "metrics.json").read_text())
    for key in REQUIRED_KEYS:
        assert key in m, key
    applied = {k: c for k, c in m["checks"].items() if c["passed"] is not None}
    assert applied, "no check applies to the shortened run"
    assert m["status"] == "ok", m["why"]
    assert outcome.passed
    assert m["scenario"] == name
    assert m["obstacle_clearance_min"] is None or scn.obstacles or any(
        r.obstacles for r in scn.runs)
    for fig in scn.outputs.figures:
        assert (out / f"{fig}.png").stat().st_size > 5000, fig
    assert (out / "report.html").is_file()
    assert (out / "timeseries.npz").is_file()
    assert not list(tmp_path.glob(f".{name}.partial-*"))


# ----------------------------------------------------------- the thesis' parameters
def _scn(name: str) -> scenarios.Scenario:
    return scenarios.load(name)


def test_catalogue_uses_the_thesis_parameters() -> None:
    k = _scn("quad-knot")
    assert (k.robot.mass, k.robot.drag, k.field.speed, k.field.gain.k_f, k.controller.k_v,
            k.controller.k_beta) == (0.5, 0.05, 4.0, 1.0, 2.0, 5.0)
    o = _scn("quad-obstacles")
    assert (o.robot.mass, o.field.speed, o.field.gain.k_f, o.controller.k_v,
            o.controller.k_beta) == (1.0, 0.5, 4.0, 4.0, 8.0)
    assert (o.field.avoidance.lam, o.field.avoidance.D_in, o.field.avoidance.D_in0) == (
        0.4, 0.55, 0.7)
    e = _scn("quad-eight")
    assert (e.robot.mass, e.field.speed, e.field.gain.k_f, e.controller.k_v) == (
        2.88, 1.2, 2.0, 1.0)
    assert e.initial.position == [-8.2, -16.1, 4.7] and e.time.duration == 95.0
    assert e.bound.delta_v == 0.81
    s = _scn("quad-saddle")
    assert (s.field.speed, s.field.gain.k_f, s.controller.k_v, s.time.duration) == (
        2.1, 1.8, 1.0, 150.0)
    assert s.initial.position == [-4.8, -4.9, 4.3]
    p = _scn("quad-espcopter")
    assert (p.robot.mass, p.field.speed, p.field.gain.k_f, p.controller.k_v,
            p.controller.k_beta, p.time.duration) == (0.0395, 0.8, 2.5, 8.0, 4.0, 57.0)
    assert p.robot.floor and p.initial.position == [-0.45, 0.78, 0.02]
    assert p.field.closest == "local"   # (5.7) as printed crosses itself
    assert (p.bound.delta_omega, p.bound.delta_tau) == (0.65, 0.008)
    r = _scn("quad-racing")
    assert (r.robot.mass, r.robot.drag, r.field.speed, r.field.gain.k_f, r.controller.k_v,
            r.controller.k_beta, r.time.control_rate) == (1.5, 0.1, 7.0, 1.0, 1.0, 2.5, 120.0)
    assert r.controller.heading == "field" and len(r.gates) == 8 and r.curve.degree == 5
    d = _scn("diffdrive-ellipse")
    assert (d.robot.a, d.robot.b, d.robot.d, d.field.speed, d.field.gain.k_f) == (
        0.43, 0.36, 0.3, 0.3, 3.0)
    c = _scn("skidsteer-cones")
    assert (c.field.avoidance.lam, c.field.avoidance.D_in, c.field.avoidance.D_in0) == (
        0.7, 1.2, 1.2)
    assert c.curve.params == {"a": 4.0, "b": 0.8} and c.sensing is not None
    t = _scn("trefoil-augmented")
    assert t.controller.k_s == 1.0 and t.field.gain.k_f == 0.5
    assert t.initial.position == [-3.0, -1.0]


def test_quad_eight_bound_is_the_thesis_number() -> None:
    outcome_bound = scenarios.simulate_scenario(_scn("quad-eight"), duration=0.05).metrics
    # (5.4) with k_f = 2, Delta_v = 0.81, v_r = 1.2, v_m = 0: 0.893 m (the thesis rounds to 0.89)
    assert outcome_bound["distance_bound"] == pytest.approx(0.893, abs=5e-4)


def test_ellipse_reach_is_b2_over_a() -> None:
    from vfnav import curves

    c = curves.named("ellipse", a=2.0, b=1.2)
    assert c.reach() == pytest.approx(0.72, rel=1e-6)  # delta_0 = b^2/a (Figure 3.2)


# ------------------------------------------------------------------ bad scenario files
_BASE = {
    "name": "bad-one",
    "title": "a scenario with a mistake",
    "curve": {"type": "named", "name": "circle", "params": {"radius": 1.0}},
    "robot": {"type": "single_integrator", "dim": 2},
    "field": {"speed": 1.0, "gain": {"type": "atan", "k_f": 1.0}},
    "controller": {"type": "velocity"},
    "initial": {"position": [2.0, 0.0]},
    "time": {"duration": 1.0, "control_rate": 20},
    "outputs": {"figures": ["path"], "animation": False},
}


def _with(**changes: object) -> dict:
    data = json.loads(json.dumps(_BASE))
    for path, value in changes.items():
        node = data
        keys = path.split("__")
        for k in keys[:-1]:
            node = node[k]
        if value is _DELETE:
            del node[keys[-1]]
        else:
            node[keys[-1]] = value
    return data


_DELETE = object()

_QUAD = {"type": "quadcopter", "mass": 1.0}
_QUAD_CTRL = {"type": "quadcopter", "k_v": 1.0, "k_beta": 0.5}

BAD_FILES = {
    "unknown key": (_with(robot={"type": "single_integrator", "dim": 2, "mass": 1.0}),
                    "robot.mass: unknown key; expected one of: dim, type"),
    "unknown top-level key": (_with(colour="red"), "colour: unknown key"),
    "wrong type": (_with(field__speed="fast"), "field.speed: must be a number, got 'fast'"),
    "wrong type in a list": (_with(initial={"position": [2.0, "zero"]}),
                             "initial.position[1]: must be a number, got 'zero'"),
    "missing value": (_with(field__speed=_DELETE), "field.speed: missing (required)"),
    "missing section": (_with(robot=_DELETE), "robot: missing (required)"),
    "negative mass": (_with(robot=_QUAD, controller={"type": "quadcopter", "k_v": 1.0,
                                                     "k_beta": 2.0},
                            curve={"type": "named", "name": "knot"},
                            initial={"position": [3.0, 0.0, 0.0]}) | {
        "robot": {"type": "quadcopter", "mass": -1}},
        "robot.mass: must be > 0, got -1"),
    "negative gain": (_with(field__gain={"type": "atan", "k_f": -2.0}),
                      "field.gain.k_f: must be > 0, got -2"),
    "k_beta below Delta_omega": (
        _with(robot=_QUAD, controller=_QUAD_CTRL, curve={"type": "named", "name": "knot"},
              initial={"position": [3.0, 0.0, 0.0]},
              disturbances=[{"type": "random_bounded", "input": "body_rates", "bound": 0.65}]),
        "controller.k_beta: must be > Delta_omega = 0.65 rad/s"),
    "v_m above v_r": (
        _with(robot={"type": "single_integrator", "dim": 3},
              curve={"type": "named", "name": "saddle"}, field__speed=0.1,
              initial={"position": [0.0, 0.0, 7.0]}),
        "field.speed: must be > v_m = 0.1442 m/s"),
    "unknown curve": (_with(curve={"type": "named", "name": "kont"}),
                      "curve.name: unknown curve 'kont'"),
    "unknown type": (_with(robot={"type": "hovercraft"}), "robot: unknown type 'hovercraft'"),
    "bad curve parameter": (_with(curve={"type": "named", "name": "circle",
                                         "params": {"radius": -1.0}}),
                            "curve.params.radius: cannot build the curve"),
    "wrong dimension": (_with(initial={"position": [1.0, 2.0, 3.0]}),
                        "initial.position: must have 2 coordinates"),
    "robot and curve dimensions": (_with(curve={"type": "named", "name": "knot"}),
                                   "robot.type: robot 'single_integrator' moves in 2D but the "
                                   "curve is in 3D"),
    "controller for another robot": (_with(controller={"type": "acceleration", "k_v": 1.0}),
                                     "controller.type: controller 'acceleration' does not "
                                     "drive robot 'single_integrator'"),
    "list item path": (_with(obstacles=[{"type": "sphere", "center": [0, 3], "radius": 0.2},
                                        {"type": "sphere", "center": [0, -3], "radius": 0}]),
                       "obstacles[1].radius: must be > 0, got 0"),
    "disturbance on a missing input": (
        _with(disturbances=[{"type": "constant", "input": "thrust", "vector": [1.0]}]),
        "disturbances[0].input: robot 'single_integrator' has inputs velocity"),
    "unknown metric in a check": (_with(checks=[{"metric": "distanse_final", "max": 1.0}]),
                                  "checks[0].metric: unknown metric 'distanse_final'"),
    "unknown figure": (_with(outputs={"figures": ["pth"]}),
                       "outputs.figures[0]: unknown figure 'pth'"),
    "constant auxiliary field of another dimension": (
        _with(field={"speed": 1.0, "avoidance": {"lam": 0.3, "D_in": 0.5, "D_in0": 0.6,
                                                 "auxiliary": [1.0, 0.0, 0.0]}},
              obstacles=[{"type": "sphere", "center": [1.0, 0.0], "radius": 0.2}]),
        "field.avoidance.auxiliary: must have 2 coordinates"),
    "stop at the end of a closed curve": (_with(field__stop_at_end=0.02),
                                          "field.stop_at_end: needs an open curve"),
    "stop at the end with another controller": (
        _with(curve={"type": "points", "points": [[0, 0], [1, 0], [2, 1]], "closed": False},
              controller={"type": "trajectory_tracker"}, field__stop_at_end=0.02),
        "field.stop_at_end: is for the velocity and acceleration controllers"),
    "measurement between the steps": (
        _with(measurement={"rate": 180.0}, time={"duration": 1.0, "control_rate": 100}),
        "measurement.rate: 180 Hz: its period must be a whole number of integration steps"),
    "estimated velocity of a pose-only robot": (
        _with(measurement={"rate": 100.0, "velocity": "estimated"}),
        "measurement.velocity: `estimated` needs a robot with a velocity in its state"),
}


def _write(tmp_path: Path, data: object, text: str | None = None) -> Path:
    f = tmp_path / "bad.yaml"
    f.write_text(text if text is not None else yaml.safe_dump(data))
    return f


@pytest.mark.parametrize("kind", sorted(BAD_FILES))
def test_bad_scenario_file_gives_key_path_message_and_exit_2(kind: str, tmp_path: Path,
                                                             capsys: pytest.CaptureFixture
                                                             ) -> None:
    data, expected = BAD_FILES[kind]
    f = _write(tmp_path, data)
    out = tmp_path / "run"
    code = main(["run", str(f), "--out", str(out), "--quiet"])
    err = capsys.readouterr().err
    assert code == 2
    assert expected in err, err
    assert "Traceback" not in err
    assert not out.exists()
    assert not list(tmp_path.glob(".run.partial-*"))
    with pytest.raises(scenarios.ScenarioError) as info:
        scenarios.load(f)
    assert any(expected in msg for msg in info.value.messages), info.value.messages


def test_each_mistake_gets_its_own_line(tmp_path: Path) -> None:
    data = _with(field__speed=-1.0, robot={"type": "single_integrator", "dim": 2, "x": 1})
    with pytest.raises(scenarios.ScenarioError) as info:
        scenarios.parse(data)
    msgs = info.value.messages
    assert "field.speed: must be > 0, got -1.0" in msgs
    assert any(m.startswith("robot.x: unknown key") for m in msgs)
    assert len(msgs) == 2


def test_not_yaml_and_duplicate_keys(tmp_path: Path, capsys: pytest.CaptureFixture) -> None:
    f = _write(tmp_path, None, "name: x\ncurve: [1, 2\n")
    assert main(["run", str(f), "--quiet"]) == 2
    assert "not valid YAML (line" in capsys.readouterr().err
    f = _write(tmp_path, None, "name: a\nname: b\n")
    assert main(["run", str(f), "--quiet"]) == 2
    assert "written twice" in capsys.readouterr().err


def test_yaml_is_never_executed(tmp_path: Path, capsys: pytest.CaptureFixture) -> None:
    # A python tag would run code with an unsafe loader; the safe loader refuses it.
    text = "name: !!python/object/apply:os.system ['echo pwned']\n"
    f = _write(tmp_path, None, text)
    assert main(["run", str(f), "--quiet"]) == 2
    assert "not valid YAML" in capsys.readouterr().err


def test_unknown_scenario_name(capsys: pytest.CaptureFixture) -> None:
    assert main(["run", "quad-kont", "--quiet"]) == 2
    err = capsys.readouterr().err
    assert "unknown scenario 'quad-kont'" in err and "quad-knot" in err


def test_failed_checks_exit_1_with_a_complete_folder(tmp_path: Path) -> None:
    data = _with(checks=[{"metric": "distance_final", "max": 1e-12}])
    data["initial"] = {"position": [3.0, 0.0]}
    f = _write(tmp_path, data)
    out = tmp_path / "run"
    assert main(["run", str(f), "--out", str(out), "--quiet"]) == 1
    m = json.loads((out / "metrics.json").read_text())
    assert m["status"] == "failed_checks"
    assert m["checks"]["distance_final"]["passed"] is False
    assert any("distance_final" in w for w in m["why"])


def test_diverged_run_exits_1_and_says_why(tmp_path: Path) -> None:
    data = _with(disturbances=[{"type": "constant", "input": "velocity",
                                "vector": [1.0e6, 0.0]}])
    f = _write(tmp_path, data)
    out = tmp_path / "run"
    assert main(["run", str(f), "--out", str(out), "--quiet"]) == 1
    m = json.loads((out / "metrics.json").read_text())
    assert m["status"] == "diverged"
    assert any("diverged" in w for w in m["why"])


def test_error_while_writing_leaves_no_complete_folder(tmp_path: Path,
                                                       monkeypatch: pytest.MonkeyPatch) -> None:
    from vfnav.scenarios import figures

    def boom(*args: object, **kwargs: object) -> None:
        raise RuntimeError("disk full")

    monkeypatch.setattr(figures, "save_scenario_figures", boom)
    scn = scenarios.parse(_with())
    out = tmp_path / "run"
    with pytest.raises(RuntimeError):
        scenarios.run_scenario(scn, out)
    assert not out.exists()
    assert not [p for p in tmp_path.iterdir()]


def test_out_folder_that_is_not_a_run_folder_is_refused(tmp_path: Path,
                                                        capsys: pytest.CaptureFixture) -> None:
    out = tmp_path / "precious"
    out.mkdir()
    (out / "notes.txt").write_text("keep me")
    f = _write(tmp_path, _with())
    assert main(["run", str(f), "--out", str(out), "--quiet"]) == 2
    assert "vfnav did not write it (notes.txt)" in capsys.readouterr().err
    assert (out / "notes.txt").read_text() == "keep me"


def test_rerun_replaces_a_run_folder_but_not_the_users_files(tmp_path: Path) -> None:
    f = _write(tmp_path, _with())
    out = tmp_path / "run"
    assert main(["run", str(f), "--out", str(out), "--quiet"]) == 0
    (out / "notes.txt").write_text("mine")
    assert main(["run", str(f), "--out", str(out), "--quiet", "--duration", "0.5"]) == 0
    assert (out / "notes.txt").read_text() == "mine"
    assert json.loads((out / "metrics.json").read_text())["duration"] == 0.5


def test_timeseries_layout(tmp_path: Path) -> None:
    import numpy as np

    f = _write(tmp_path, _with())
    out = tmp_path / "run"
    assert main(["run", str(f), "--out", str(out), "--quiet"]) == 0
    z = np.load(out / "timeseries.npz")
    assert list(z["traces"]) == ["main"]
    t, pos, D = z["main/t"], z["main/position"], z["main/D"]
    assert t.shape == D.shape and pos.shape == (len(t), 2)
    assert "main/signals/Phi" in z.files and "main/u_command" in z.files
    # D is the distance to the unit circle
    assert np.allclose(D, np.abs(np.linalg.norm(pos, axis=1) - 1.0), atol=1e-9)


def test_registry_covers_every_type() -> None:
    import typing

    from vfnav.scenarios import registry, schema

    def tags(union: object) -> set[str]:
        members = typing.get_args(typing.get_args(union)[0])
        return {typing.get_args(m.model_fields["type"].annotation)[0] for m in members}

    assert tags(schema.CurveSpec) == set(registry.CURVES)
    assert tags(schema.GainSpec) == set(registry.GAINS)
    assert tags(schema.RobotSpec) == set(registry.ROBOTS)
    assert tags(schema.ControllerSpec) == set(registry.CONTROLLERS)
    assert tags(schema.ObstacleSpec) == set(registry.OBSTACLES)
    assert tags(schema.DisturbanceSpec) == set(registry.DISTURBANCES)
    assert tags(schema.BoundSpec) == set(registry.BOUNDS)
