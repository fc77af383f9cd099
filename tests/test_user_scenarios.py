"""What a user writes: templates from ``vfnav new`` run as written, a bare scenario gets the
default figures and checks of its robot type (through the real command)."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import pytest

from vfnav.scenarios import template as T
from vfnav.scenarios.schema import DEFAULT_CHECKS, DEFAULT_FIGURES


def _vfnav(*args: str, cwd: Path) -> subprocess.CompletedProcess[str]:
    return subprocess.run([sys.executable, "-m", "vfnav.cli", *args], capture_output=True,
                          text=True, cwd=cwd, timeout=600)


#: One template runs by default; the others are in the ``slow`` set (CI runs them all).
_QUICK = {("single_integrator", "expression")}


@pytest.mark.parametrize("robot, curve", [
    pytest.param(r, c, marks=() if (r, c) in _QUICK else pytest.mark.slow)
    for r in T.ROBOTS for c in T.CURVES])
def test_template_runs_as_written_and_passes_its_checks(tmp_path: Path, robot: str,
                                                        curve: str) -> None:
    r = _vfnav("new", "mine", "--robot", robot, "--curve", curve, cwd=tmp_path)
    assert r.returncode == 0, r.stderr
    text = (tmp_path / "mine.yaml").read_text()
    assert text.count("#") >= 8                      # commented for the user
    r = _vfnav("run", "mine.yaml", "--out", "run", "--quiet", "--no-animation", "--no-mcap",
               cwd=tmp_path)
    m = json.loads((tmp_path / "run" / "metrics.json").read_text())
    assert r.returncode == 0, m["why"]
    assert all(c["passed"] for c in m["checks"].values())


def test_new_refuses_to_replace_a_file(tmp_path: Path) -> None:
    (tmp_path / "mine.yaml").write_text("my notes")
    r = _vfnav("new", "mine", cwd=tmp_path)
    assert r.returncode == 2 and "--force" in r.stderr
    assert (tmp_path / "mine.yaml").read_text() == "my notes"
    r = _vfnav("new", "mine", "--robot", "hovercraft", cwd=tmp_path)
    assert r.returncode == 2 and "--robot" in r.stderr and "Traceback" not in r.stderr


_BARE = """name: bare
curve: {type: named, name: ellipse}
robot: {type: unicycle, d: 0.2}
field: {speed: 0.5}
controller: {type: feedback_linearization}
initial: {position: [0.0, 0.0]}
time: {duration: 5.0}
"""


def test_a_bare_scenario_gets_default_figures_and_checks(tmp_path: Path) -> None:
    (tmp_path / "bare.yaml").write_text(_BARE)
    r = _vfnav("run", "bare.yaml", "--out", "run", "--quiet", "--no-mcap", cwd=tmp_path)
    assert r.returncode == 0, r.stderr
    for fig in DEFAULT_FIGURES["unicycle"]:
        assert (tmp_path / "run" / f"{fig}.png").stat().st_size > 5000, fig
    m = json.loads((tmp_path / "run" / "metrics.json").read_text())
    assert set(m["checks"]) == {c["metric"] for c in DEFAULT_CHECKS}
    report = (tmp_path / "run" / "report.html").read_text()
    assert "default check" in report and "path.png" in report
