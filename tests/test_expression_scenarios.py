"""Formula curves in scenario files: run through the real command, refused formulas are bad
input that points at the column, a moving formula curve is followed."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from vfnav import curves, scenarios

_SCENARIO = """name: formula
title: A formula curve
thesis: "3.2"
curve:
  type: expression
  coords: [{x}, "1.2*sin(s)"]
  interval: [0, 2*pi]
  closed: true
  params: {{a: 0.1, w: 0.3}}
robot: {{type: single_integrator, dim: 2}}
field: {{speed: 1.0, gain: {{type: atan, k_f: 2.0}}}}
controller: {{type: velocity}}
initial: {{position: [3.0, 0.5]}}
time: {{duration: 12.0, control_rate: 50}}
convergence: {{distance: 0.02}}
checks:
  - metric: converged
    equals: true
  - metric: distance_max_after_convergence
    max: 0.02
"""


def _write(tmp_path: Path, x: str) -> Path:
    f = tmp_path / "formula.yaml"
    f.write_text(_SCENARIO.format(x=json.dumps(x)))
    return f


def test_formula_curve_is_the_python_curve() -> None:
    scn = scenarios.parse(__import__("yaml").safe_load(_SCENARIO.format(x='"2*cos(s)"')))
    c = scenarios.registry.build_curve(scn.curve).curve
    ref = curves.Parametric(lambda s: np.c_[2 * np.cos(s), 1.2 * np.sin(s)],
                            interval=(0, 2 * np.pi), closed=True)
    s = np.linspace(0.0, 2 * np.pi, 97)
    # the same formula evaluated two ways in float64: rounding only
    np.testing.assert_allclose(c.point(s), ref.point(s), atol=1e-14)


def test_moving_formula_curve_is_followed(tmp_path: Path) -> None:
    f = _write(tmp_path, "2*cos(s) + 0.5*sin(w*t)")     # translating back and forth
    r = subprocess.run([sys.executable, "-m", "vfnav.cli", "run", str(f), "--out", "run",
                        "--quiet", "--no-animation", "--no-mcap"], capture_output=True,
                       text=True, cwd=tmp_path, timeout=600)
    m = json.loads((tmp_path / "run" / "metrics.json").read_text())
    assert r.returncode == 0, (r.stderr, m["why"])
    assert m["converged"] is True and m["v_m"] > 0          # it really moved
    assert m["distance_max_after_convergence"] <= 0.02


@pytest.mark.parametrize("x, column", [
    ("__import__('os').system('echo pwned')", 1),
    ("2*cos(s) + os.system", 12),
    ("2*cos(s).real", 9),
    ("(" * 100 + "s" + ")" * 100, None),
])
def test_hostile_formula_in_a_file_is_bad_input(tmp_path: Path, x: str,
                                                column: int | None) -> None:
    f = _write(tmp_path, x)
    r = subprocess.run([sys.executable, "-m", "vfnav.cli", "run", str(f), "--out", "run"],
                       capture_output=True, text=True, cwd=tmp_path, timeout=120)
    assert r.returncode == 2, r.stderr
    assert "curve.coords[0]" in r.stderr and "Traceback" not in r.stderr
    if column is not None:
        assert f"at column {column}" in r.stderr
        assert "^" in r.stderr                       # the caret under the column
    assert not (tmp_path / "run").exists() and "pwned" not in r.stdout
