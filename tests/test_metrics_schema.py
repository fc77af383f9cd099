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
