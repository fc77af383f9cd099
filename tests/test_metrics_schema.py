"""Every key of metrics.json is defined: a metric of METRICS (unit, formula, meaning) or one of
the structural keys that ``scenario_metrics`` documents."""

from __future__ import annotations

import pytest

from vfnav import scenarios
from vfnav.scenarios.metrics import METRICS

#: The non-metric keys of metrics.json, as the docstring of scenario_metrics lists them.
TOP_STRUCTURE = {"scenario", "title", "thesis", "duration", "status", "why", "runs", "checks",
                 "timeseries", "rotorpy"}
#: The non-metric keys of each entry of ``runs``.
RUN_STRUCTURE = {"stop_reasons", "starts", "role", "title"}


@pytest.mark.parametrize("name", ["integrator-letters", "quad-obstacles", "trefoil-augmented"])
def test_every_metric_key_is_defined(name: str) -> None:
    out = scenarios.simulate_scenario(scenarios.load(name), duration=1.0)
    m = out.metrics
    assert set(m) - TOP_STRUCTURE <= set(METRICS), set(m) - TOP_STRUCTURE - set(METRICS)
    for label, run in m["runs"].items():
        extra = set(run) - RUN_STRUCTURE - set(METRICS)
        assert not extra, (label, extra)


def test_every_definition_has_a_unit_formula_and_meaning() -> None:
    for name, d in METRICS.items():
        assert d.worse in {"max", "min", "all", "union", "const"}, name
        assert d.formula and d.meaning, name
        assert d.unit in {"", "m", "m/s", "s", "N"}, (name, d.unit)


def test_checks_that_need_the_full_run_are_skipped_in_a_shortened_run() -> None:
    from vfnav.scenarios.metrics import evaluate_checks
    from vfnav.scenarios.schema import CheckSpec

    checks = [CheckSpec(metric="converged", equals=True),
              CheckSpec(metric="speed_max", max=1.0),
              CheckSpec(metric="distance_final", max=0.01, min_duration=5.0)]
    top = {"converged": False, "speed_max": 2.0, "distance_final": 0.5}
    short = evaluate_checks(checks, top, {}, 1.0, full_duration=20.0)
    assert short["converged"]["passed"] is None and "full 20 s" in short["converged"]["skipped"]
    assert short["speed_max"]["passed"] is False       # a limit that holds at any length
    assert short["distance_final"]["passed"] is None   # its own min_duration decides
    full = evaluate_checks(checks, top, {}, 20.0)
    assert full["converged"]["passed"] is False and full["distance_final"]["passed"] is False


@pytest.mark.parametrize("name, duration", [("quad-knot", "1"), ("manipulator-circle", "5")])
def test_a_shortened_catalogue_run_skips_instead_of_failing(tmp_path, name: str,
                                                            duration: str) -> None:
    import json
    import subprocess
    import sys

    r = subprocess.run([sys.executable, "-m", "vfnav.cli", "run", name, "--duration", duration,
                        "--out", "run", "--quiet", "--no-animation", "--no-mcap"],
                       capture_output=True, text=True, cwd=tmp_path, timeout=600)
    m = json.loads((tmp_path / "run" / "metrics.json").read_text())
    assert r.returncode == 0, m["why"]
    assert any(c["passed"] is None for c in m["checks"].values())
