"""Bad input through the real ``vfnav`` command (a subprocess): one line, the right exit code,
no traceback, nothing written; an internal error exits 3 and names its details file."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import pytest

from vfnav import scenarios

EXIT_BAD_INPUT = 2
EXIT_INTERNAL = 3


def _vfnav(*args: str, cwd: Path) -> subprocess.CompletedProcess[str]:
    return subprocess.run([sys.executable, "-m", "vfnav.cli", *args], capture_output=True,
                          text=True, cwd=cwd, timeout=300)


def _one_line_error(r: subprocess.CompletedProcess[str], code: int, *needles: str) -> None:
    assert r.returncode == code, r.stderr
    assert "Traceback" not in r.stderr
    for needle in needles:
        assert needle in r.stderr, r.stderr


def _letters_with(tmp_path: Path, old: str, new: str) -> Path:
    text = scenarios.catalogue_text("integrator-letters")
    assert old in text
    f = tmp_path / "s.yaml"
    f.write_text(text.replace(old, new, 1))
    return f


@pytest.mark.parametrize("depth", [1_000, 100_000])
def test_deeply_nested_yaml_is_bad_input(tmp_path: Path, depth: int) -> None:
    f = tmp_path / "deep.yaml"
    f.write_text("name: deep\nextra: " + "[" * depth + "]" * depth + "\n")
    _one_line_error(_vfnav("run", str(f), cwd=tmp_path), EXIT_BAD_INPUT, "nested more than")
    assert not (tmp_path / "runs").exists()


def test_number_with_400_digits_is_bad_input(tmp_path: Path) -> None:
    f = _letters_with(tmp_path, "speed: 0.5", "speed: 1" + "0" * 400)
    _one_line_error(_vfnav("run", str(f), cwd=tmp_path), EXIT_BAD_INPUT,
                    "field.speed", "too large")


def test_yaml_1_2_floats_are_numbers(tmp_path: Path) -> None:
    # 5e-1 is 0.5 in YAML 1.2 and JSON; YAML 1.1 would make it the string '5e-1'
    f = _letters_with(tmp_path, "speed: 0.5", "speed: 5e-1")
    assert scenarios.load(f) == scenarios.load("integrator-letters")


@pytest.mark.parametrize("args, needle", [
    (["--dpi", "-5"], "--dpi: must be from"),
    (["--dpi", "20000"], "--dpi: must be from"),
    (["--out", "/sys/x.png"], "--out: cannot write in /sys"),
    (["--out", "/nonexistent/deep/x.png"], "--out: no such folder"),
    (["--out", "notes.txt"], "--out: expected a .png file or an existing folder"),
])
def test_field_options_are_checked_before_work(tmp_path: Path, args: list[str],
                                               needle: str) -> None:
    _one_line_error(_vfnav("field", "ellipse-singular", *args, cwd=tmp_path), EXIT_BAD_INPUT,
                    needle)
    assert list(tmp_path.iterdir()) == []


def test_field_into_an_existing_folder_writes_inside_it(tmp_path: Path) -> None:
    (tmp_path / "mydata").mkdir()
    r = _vfnav("field", "ellipse-singular", "--out", "mydata", cwd=tmp_path)
    assert r.returncode == 0, r.stderr
    assert (tmp_path / "mydata" / "ellipse-singular-field.png").is_file()
    assert not (tmp_path / "mydata.png").exists()
    assert [p.name for p in (tmp_path / "mydata").iterdir()] == ["ellipse-singular-field.png"]


def test_internal_error_exits_3_and_names_the_details_file(tmp_path: Path) -> None:
    # an internal failure forced from inside: the command must not report it as bad input
    # (2) or as a failed run (1), and must not print the traceback on the terminal
    script = ("import sys, vfnav.scenarios as s, vfnav.cli as c\n"
              "def boom(*a, **k):\n    raise ZeroDivisionError('forced')\n"
              "s.load = boom\nsys.exit(c.main(['list']))\n")
    r = subprocess.run([sys.executable, "-c", script], capture_output=True, text=True,
                       cwd=tmp_path, timeout=120)
    assert r.returncode == EXIT_INTERNAL
    assert "Traceback" not in r.stderr and len(r.stderr.strip().splitlines()) == 1
    assert "internal error (ZeroDivisionError: forced)" in r.stderr
    details = Path(r.stderr.strip().rsplit("details in ", 1)[1])
    try:
        assert "Traceback" in details.read_text() and "ZeroDivisionError" in details.read_text()
    finally:
        details.unlink()


_POINTS = """name: pts
title: points
thesis: "none"
curve:
  type: {kind}
  {kind}: [[0, 0], [1, 0], [1, "a"], [0, 1]]
  closed: true
{extra}robot: {{type: single_integrator, dim: 2}}
field: {{speed: 1.0}}
controller: {{type: velocity}}
initial: {{position: [2, 2]}}
time: {{duration: 1.0}}
"""


@pytest.mark.parametrize("kind, extra, key", [
    ("points", "", "curve.points[2][1]: must be a number, got 'a'"),
    ("waypoints", "", "curve.waypoints[2][1]: must be a number, got 'a'"),
    ("waypoints", "  degree: 9\n", "curve.degree: must be one of 4 or 5, got 9"),
])
def test_errors_name_the_key_as_the_user_wrote_it(tmp_path: Path, kind: str, extra: str,
                                                  key: str) -> None:
    f = tmp_path / "pts.yaml"
    f.write_text(_POINTS.format(kind=kind, extra=extra))
    r = _vfnav("run", str(f), cwd=tmp_path)
    _one_line_error(r, EXIT_BAD_INPUT, key)
    assert f"curve.{kind}.{kind}" not in r.stderr and "curve.waypoints.degree" not in r.stderr


def test_a_scenario_far_from_the_origin_is_not_diverged(tmp_path: Path) -> None:
    # the same ellipse 50 km from the origin, the robot started on it: divergence is
    # measured from the curve, not from the origin
    text = scenarios.catalogue_text("diffdrive-ellipse")
    text = text.replace("params: {a: 1.7, b: 1.0}", "params: {a: 1.7, b: 1.0, center_x: 50000}")
    text = text.replace("position: [0.3, -0.4]", "position: [50000.3, -0.4]")
    f = tmp_path / "far.yaml"
    f.write_text(text)
    r = _vfnav("run", str(f), "--duration", "5", "--quiet", "--no-animation", "--out", "far",
               cwd=tmp_path)
    m = json.loads((tmp_path / "far" / "metrics.json").read_text())
    assert m["status"] != "diverged", m["why"]
    assert m["finished"] is True, r.stderr
