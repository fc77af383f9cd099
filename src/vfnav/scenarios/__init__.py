"""Scenarios: the thesis' experiments as YAML files, their schema, runner and metrics.

>>> from vfnav import scenarios
>>> "quad-knot" in scenarios.names()
True

``load(name_or_path)`` parses and checks a scenario (raising :class:`ScenarioError` with one
``key.path: message`` line per mistake); ``simulate_scenario`` runs it and computes metrics and
checks; ``run_scenario`` also writes the run folder (metrics.json, timeseries.npz, figures,
animation, report.html). The built-in catalogue (``names()``, ``catalogue_text(name)``)
reproduces every experiment of Chapter 5 and Figures 2.2 and 3.2.
"""

from .errors import ScenarioError
from .loader import RunConfig, catalogue_text, expand_runs, load, loads, names, parse, validate
from .metrics import METRICS
from .records import Geometry, Outcome, Trace
from .run_folder import MARKER, RunFolder, RunFolderError
from .runner import (
    field_data,
    run_scenario,
    simulate_scenario,
    write_run_folder,
)
from .schema import Scenario

#: The scenario ``vfnav run`` runs when none is named (quick and pretty: about 15 s on 2 cores).
DEFAULT_SCENARIO = "quad-knot"

__all__ = [
    "ScenarioError", "Scenario", "RunConfig", "Outcome", "Trace", "Geometry", "METRICS",
    "RunFolderError", "RunFolder", "MARKER",
    "load", "loads", "parse", "validate", "names", "catalogue_text", "expand_runs",
    "simulate_scenario", "run_scenario", "write_run_folder", "field_data", "DEFAULT_SCENARIO",
]
