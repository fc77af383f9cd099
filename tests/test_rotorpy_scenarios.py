"""RotorPy scenarios through ``vfnav run`` (extra ``rotorpy``): run folder, checks, report.

A RotorPy vehicle is an ordinary robot: the registry builds its ``vfnav.sim`` model, the
runner simulates both runs (``vector-field``: vfnav's controller in ``cmd_ctbr``; ``se3``:
RotorPy's SE3Control on rotor speeds) with ``sim.simulate`` and measures them with the same
metrics as every scenario. Each catalogue entry is run with a shortened ``--duration`` through
the CLI entry (the transient window is capped at half the run). Measured with RotorPy 3.0.0 at
these durations (distance to the curve after the transient, RMS / max): rotorpy-knot 6 s
3.3 / 6.6 mm (SE3 baseline 39 / 50 mm); rotorpy-knot-wind 6 s about 6 / 10 cm (SE3 about
13 / 20 cm); rotorpy-crazyflie 8 s 2.3 / 5.8 mm (SE3 9 / 21 mm). The limits are the
scenarios' own checks.
"""

from __future__ import annotations

import importlib.util
import json
import os
import tempfile
from pathlib import Path

os.environ.setdefault("MPLCONFIGDIR", tempfile.mkdtemp(prefix="vfnav-mpl-"))
os.environ.setdefault("MPLBACKEND", "Agg")

import numpy as np  # noqa: E402
import pytest  # noqa: E402
import yaml  # noqa: E402

from vfnav import scenarios  # noqa: E402
from vfnav.cli import main  # noqa: E402

SKIP_REASON = ("RotorPy (extra 'rotorpy', rotorpy==3.0.0) is not installed: "
               'pip install "vfnav[rotorpy]"')
HAVE_ROTORPY = importlib.util.find_spec("rotorpy") is not None
if not HAVE_ROTORPY:
    print(f"tests/test_rotorpy_scenarios.py: flights skipped: {SKIP_REASON}")
needs_rotorpy = pytest.mark.skipif(not HAVE_ROTORPY, reason=SKIP_REASON)

#: Shortened durations (s), and whether to write the GIF (once is enough).
#: The wind case runs by default, the others in the ``slow`` set (CI runs them all).
CASES = [pytest.param("rotorpy-knot", 6.0, True, marks=pytest.mark.slow),
         ("rotorpy-knot-wind", 6.0, False),
         pytest.param("rotorpy-crazyflie", 8.0, False, marks=pytest.mark.slow)]
METRIC_KEYS = ("distance_final", "distance_max_after_convergence", "distance_bound",
               "converged", "time_to_converge", "speed_error_rms", "obstacle_clearance_min",
               "wall_time", "scenario", "checks")


def test_rotorpy_scenarios_are_listed(capsys: pytest.CaptureFixture) -> None:
    assert main(["list"]) == 0
    out = capsys.readouterr().out
    for name in ("rotorpy-knot", "rotorpy-knot-wind", "rotorpy-crazyflie"):
        assert name in out


@needs_rotorpy
@pytest.mark.parametrize(("name", "duration", "gif"), CASES)
def test_rotorpy_scenario_runs_through_the_cli(name: str, duration: float, gif: bool,
                                               tmp_path: Path,
                                               capsys: pytest.CaptureFixture) -> None:
    out = tmp_path / name
    # the durations are long enough to converge: every check is evaluated
    argv = ["run", name, "--duration", str(duration), "--out", str(out), "--quiet",
            "--check-shortened"]
    code = main(argv + ([] if gif else ["--no-animation"]))
    m = json.loads((out / "metrics.json").read_text())
    print(f"{name} ({duration:g} s): RMS {m['distance_rms_after_transient'] * 1e3:.1f} mm, "
          f"max {m['distance_max_after_transient'] * 1e3:.1f} mm; SE3 RMS "
          f"{m['runs']['se3']['distance_rms_after_transient'] * 1e3:.1f} mm")
    assert code == 0, m["why"]
    assert m["status"] == "ok"
    for key in METRIC_KEYS:
        assert key in m
    assert m["distance_bound"] is None and m["obstacle_clearance_min"] is None
    assert m["scenario"] == name
    assert all(c["passed"] for c in m["checks"].values()), m["checks"]
    # the checks the scenario states: RMS / max after the transient, finite, baseline reported
    scn = scenarios.load(name)
    metrics = {ck.metric for ck in scn.checks}
    assert {"distance_rms_after_transient", "distance_max_after_transient",
            "finite"} <= metrics
    assert any(ck.run == "se3" for ck in scn.checks)
    assert m["finite"] is True
    assert m["runs"]["se3"]["role"] == "baseline"
    assert m["runs"]["se3"]["distance_rms_after_transient"] is not None
    # time series of both flights, all finite
    ts = np.load(out / "timeseries.npz")
    assert sorted(ts["traces"].tolist()) == ["se3", "vector-field"]
    for tr in ("vector-field", "se3"):
        assert np.all(np.isfinite(ts[f"{tr}/D"])) and np.all(np.isfinite(ts[f"{tr}/position"]))
        # the RotorPy model's state: [p, v, R, body rates, 4 rotor speeds]
        assert ts[f"{tr}/x"].shape[1] == 22
        np.testing.assert_array_equal(ts[f"{tr}/position"], ts[f"{tr}/x"][:, :3])
    # inputs: thrust and body rates (cmd_ctbr) for vfnav's controller, rotor speeds for SE3
    assert ts["vector-field/u"].shape[1] == 4 and ts["se3/u"].shape[1] == 4
    # rad/s: rotor speeds (SE3Control asks for negative ones at times; the model applies
    # them clipped to the rotors' range, as RotorPy does), hover speed about 450 rad/s
    u_se3 = ts["se3/u"]
    from vfnav.adapters.rotorpy import vehicle_params

    vp = vehicle_params(scn.robot.vehicle)
    np.testing.assert_array_equal(u_se3, np.clip(ts["se3/u_command"], vp["rotor_speed_min"],
                                                 vp["rotor_speed_max"]))
    assert np.median(u_se3) > 100.0
    assert "reference" in {k.split("/")[-1] for k in ts.files if k.startswith("se3/extras/")}
    assert m["rotorpy"]["inputs"] == {"vector-field": "ctbr", "se3": "motor_speeds"}
    assert m["rotorpy"]["dt"] == pytest.approx(0.01)
    # figures, report with both trajectories in its 3D view
    for fig in ("path", "distance_comparison", "velocity", "controls"):
        assert (out / f"{fig}.png").is_file()
    assert (out / "animation.gif").is_file() == gif
    html = (out / "report.html").read_text()
    start = html.index("id='viewer-data'>") + len("id='viewer-data'>")
    data = json.loads(html[start:html.index("</script>", start)])
    labels = {t["label"]: t for t in data["traces"]}
    assert set(labels) == {"vector-field", "se3"}
    assert labels["se3"]["dash"] and not labels["vector-field"]["dash"]
    assert all(len(t["points"]) > 10 for t in labels.values())


def _bad(tmp_path: Path, edit: dict) -> Path:
    data = yaml.safe_load(scenarios.catalogue_text("rotorpy-knot"))
    for path, value in edit.items():
        node = data
        keys = path.split(".")
        for k in keys[:-1]:
            node = node[k]
        node[keys[-1]] = value
    f = tmp_path / "bad.yaml"
    f.write_text(yaml.safe_dump(data))
    return f


@pytest.mark.parametrize(("edit", "where"), [
    ({"robot.k_wind": 3.0}, "robot.k_wind"),
    ({"robot.vehicle": "blimp"}, "robot.vehicle"),
    ({"robot.wind": {"type": "constant", "vector": [1.0, 0.0]}}, "robot.wind.vector"),
    ({"robot.wind": {"type": "gust", "vector": [1.0, 0.0, 0.0]}}, "robot.wind"),
    ({"robot.input": "motor_speeds"}, "robot.input"),
    ({"controller.thrust_max": 5.0}, "controller.thrust_max"),
    ({"disturbances": [{"type": "constant", "input": "force", "vector": [1, 0, 0]}]},
     "disturbances"),
])
def test_bad_rotorpy_scenario_exits_2_with_the_key_path(edit: dict, where: str,
                                                        tmp_path: Path,
                                                        capsys: pytest.CaptureFixture) -> None:
    f = _bad(tmp_path, edit)
    assert main(["run", str(f), "--out", str(tmp_path / "out"), "--quiet"]) == 2
    err = capsys.readouterr().err
    assert f"{where}" in err, err
    assert not (tmp_path / "out").exists()


def test_missing_rotorpy_exits_2_naming_the_extra(monkeypatch: pytest.MonkeyPatch,
                                                  tmp_path: Path,
                                                  capsys: pytest.CaptureFixture) -> None:
    real = importlib.util.find_spec
    monkeypatch.setattr(importlib.util, "find_spec",
                        lambda name, *a: None if name == "rotorpy" else real(name, *a))
    out = tmp_path / "out"
    assert main(["run", "rotorpy-knot", "--out", str(out), "--quiet"]) == 2
    err = capsys.readouterr().err
    assert 'pip install "vfnav[rotorpy]"' in err
    assert not out.exists()
