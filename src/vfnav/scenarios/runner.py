"""Running a scenario: build every run, simulate it, compute metrics and checks, write the folder.

One road: each start of each run is one :func:`vfnav.sim.simulate` call. The pieces live
beside this module: :mod:`.build` (the runs' library objects), :mod:`.metrics` (metrics and
checks), :mod:`.geometry` (what the figures draw), :mod:`.run_folder` (writing the folder),
:mod:`.records` (the frozen results).

The run folder (written to a temporary sibling and renamed at the end, so a run that fails
with an error leaves no folder that looks complete)::

    metrics.json       metrics, checks, status ("ok", "failed_checks", "diverged")
    timeseries.npz     the time series (layout below)
    scenario.yaml      the scenario as run (after --duration)
    *.png              the figures of the thesis section
    animation.gif      robot and curve over time
    run.mcap           the run as an MCAP log (vfnav.adapters.mcap), unless skipped
    report.html        figures, metrics, checks and an interactive 3D view (works offline)

Layout of ``timeseries.npz`` (``numpy.load``); one group of arrays per trace ``<trace>``
(``<run>`` or ``<run>#<k>`` for the k-th start of a run), names joined with ``/``:

- ``<trace>/t`` (K,): times, s, at the controller rate;
- ``<trace>/x`` (K, state_dim): states (quadcopter ``[p, v, R row-major]``; ground robots
  ``[x, y, yaw]``; arm: joint angles);
- ``<trace>/position`` (K, n): the guided point (control point of ground robots);
- ``<trace>/u`` and ``<trace>/u_command`` (K, m): applied and commanded inputs;
- ``<trace>/D`` (K,): distance to the curve (global closest point);
- ``<trace>/D_o`` (K,): distance to the obstacles (when there are obstacles);
- ``<trace>/signals/<name>`` (K, ...): the controller's signals (``D`` as the field saw it,
  ``s``, ``Phi``, ``speed_error``, ``beta``, ``thrust``, ``body_rates``, ``R_r`` ...);
- ``<trace>/extras/<name>``: ``tool`` (arm tool positions), ``x_v`` (point of the virtual
  parameter), ``reference`` (tracker reference);
- ``traces`` (T,): the trace names.
"""

from __future__ import annotations

import time
from pathlib import Path
from typing import Any

import numpy as np

from .. import sim
from . import schema as S
from .build import BuiltRun, build_run, make_policy
from .errors import ScenarioError
from .geometry import field_data, sample_curve, scenario_geometry
from .loader import expand_runs
from .metrics import contour_directions, global_distance, obstacle_distance, scenario_metrics
from .progress import CompileWatch, Progress
from .records import Outcome, Trace
from .run_folder import RunFolder, write_run_folder

__all__ = ["Outcome", "simulate_scenario", "run_scenario", "write_run_folder", "field_data"]

#: A run has diverged when its guided point is farther than this from the centre of its
#: curve's bounding box, m.
DIVERGENCE_RADIUS = 1e4


def _simulate_run(b: BuiltRun, scn: S.Scenario, duration: float, bar: Progress
                  ) -> list[Trace]:
    rc = b.config
    control_dt = 1.0 / scn.time.control_rate
    dt = control_dt / scn.time.substeps
    pts = sample_curve(b.curve, 0.0, 200)
    center = 0.5 * (pts.min(axis=0) + pts.max(axis=0))   # divergence is measured from here
    traces = []
    for k, x0 in enumerate(b.states):
        policy, memory0 = make_policy(b, scn, x0)
        sat = rc.saturation
        ms = scn.measurement
        seen = None if ms is None else sim.Measurement(ms.rate, ms.velocity, ms.time_constant)
        res = sim.simulate(b.model, policy, x0, duration, dt=dt, control_dt=control_dt,
                           memory0=memory0, disturbance=b.disturbance,
                           failures=list(rc.failures), saturation=sat,
                           divergence_radius=DIVERGENCE_RADIUS, divergence_center=center,
                           progress=bar.callback(duration), measurement=seen,
                           delay=0.0 if ms is None else ms.delay)
        pos = np.asarray(res.position(), dtype=np.float64)
        # the logged D is the field's, at the measured state when the policy sees a pose stream
        pure = (rc.field.closest == "global" and not (rc.field.avoidance and b.obstacle_specs)
                and ms is None
                and rc.controller.type not in ("trajectory_tracker",) and "D" in res.signals)
        if pure:   # the field's own closest point is the global one: D is already logged
            D = np.asarray(res.signals["D"], dtype=np.float64).copy()
        else:
            D = global_distance(b.curve, res.t, pos)
        D_o = obstacle_distance(b.obstacle_specs, res.t, pos)
        extras: dict[str, Any] = {}
        if D_o is not None:
            zone = rc.field.avoidance.D_in0 if rc.field.avoidance is not None else 1.0
            extras["contour_directions"] = contour_directions(b.obstacle_specs, res.t, pos,
                                                               zone)
        if b.built_curve.arm is not None:
            extras["tool"] = b.built_curve.arm.position(pos)
        if rc.controller.type == "augmented":
            if "D_v" in res.signals:
                extras["D_v"] = np.asarray(res.signals["D_v"], dtype=np.float64)
            if "x_v" in res.signals:
                extras["x_v"] = np.asarray(res.signals["x_v"], dtype=np.float64)
            elif "s" in res.signals:
                s = np.asarray(res.signals["s"], dtype=np.float64)
                good = np.isfinite(s)
                xv = np.full((len(s), b.curve.dim), np.nan)
                xv[good] = b.curve.point(s[good])
                extras["x_v"] = xv
        if "reference" in res.signals:
            extras["reference"] = np.asarray(res.signals["reference"])
        label = rc.label if len(b.states) == 1 else f"{rc.label}#{k}"
        traces.append(Trace(run=rc.label, label=label, role=rc.role, start=k, t=res.t,
                            x=res.x, position=pos, u=res.u, u_command=res.u_command,
                            signals={kk: np.asarray(v) for kk, v in res.signals.items()},
                            D=D, reason=res.reason.value, message=res.message, D_o=D_o,
                            extras=extras))
    return traces


#: Values per logged row beyond the state and inputs, for the size estimate (the signals: the
#: quadcopter's R_r, Phi, body rates, D, s ... are about 30).
_SIGNAL_VALUES = 32


def _check_log_size(scn: S.Scenario, built: list[BuiltRun]) -> None:
    """Refuse, before any work, a scenario whose time series would not fit in memory."""
    rows = scn.time.duration * scn.time.control_rate + 1
    per_row = [len(b.states) * (1 + b.model.state_dim + 2 * b.model.input_dim + _SIGNAL_VALUES)
               for b in built]
    size = 8.0 * rows * sum(per_row)
    if not size <= sim.MAX_LOG_BYTES:
        raise ScenarioError([("time.duration", f"{scn.time.duration:g} s at "
                              f"{scn.time.control_rate:g} Hz would log about "
                              f"{size / 2**30:.3g} GiB of time series (the limit is "
                              f"{sim.MAX_LOG_BYTES / 2**30:g} GiB): shorten the run")],
                            scn.name)


def _start_ahead(runs: list[Any]) -> Any:
    """A child compiling ahead (:mod:`vfnav._ahead`) when some run steps a quadcopter on a
    named static 3D curve and numba's cache lacks its search; else None."""
    from .. import _ahead
    from ..curves._library import CURVES

    def named_quad(rc: Any) -> bool:   # obstacles make a navigation field: the numpy path
        spec = CURVES.get(rc.curve.name) if rc.curve.type == "named" else None
        return (rc.controller.type == "quadcopter" and not rc.obstacles and spec is not None
                and not spec.time_varying and spec.dim == 3)

    if not _ahead.enabled() or not any(named_quad(rc) for rc in runs):
        return None
    from ..control import _quad_fast

    if _quad_fast.search_compiled():
        return None
    return _ahead.Ahead("quad-named-search")


def _finish_ahead(ahead: Any, built: list[BuiltRun], compiling: CompileWatch) -> None:
    """Compile this process's share while the child compiles its own, then wait for it (the
    wait counts as compile time). When no built run takes the compiled step after all (a
    navigation field, a gain without a kernel), the child is stopped instead."""
    from ..control import _quad_fast

    fields = [b.field for b in built if _quad_fast.field_kind(b.field) == "static"]
    if not fields:
        ahead.stop()
        return
    _quad_fast.compile_step_share(fields)
    with compiling.waiting("the closest-point search, in a second process"):
        ahead.wait_for("search")


def simulate_scenario(scn: S.Scenario, *, duration: float | None = None,
                      progress: bool = False, check_shortened: bool = False,
                      compile_ahead: bool = False) -> Outcome:
    """Build and simulate every run of a scenario and compute its metrics and checks.

    Parameters
    ----------
    scn : Scenario
        A checked scenario (:func:`vfnav.scenarios.load`).
    duration : float, optional
        Override ``time.duration``, s.
    progress : bool
        Show a progress bar on stderr.
    check_shortened : bool
        In a run shortened by ``duration``, evaluate the checks that need the full run
        (:attr:`~vfnav.scenarios.metrics.MetricDef.full_run`) instead of skipping them: for a
        duration known to be long enough (the test suite's).
    compile_ahead : bool
        On a cold numba cache, compile part of the kernels in a second process at the same
        time (:mod:`vfnav._ahead`; the command line's ``run`` does).

    Returns
    -------
    Outcome
        Traces, metrics (with ``checks`` and ``status``) and figure geometry.
    """
    full = scn.time.duration
    if duration is not None:
        scn = scn.with_duration(duration)
    T = scn.time.duration
    runs = expand_runs(scn)
    cache: dict[str, Any] = {}
    bar = Progress(0.0, progress, scn.name)
    traces: list[Trace] = []
    # numba compiles on first use, while building (curve indexes, singular sets) and at the
    # first control steps: its time is measured apart from the simulation's
    with CompileWatch(bar.compile_changed) as compiling:
        ahead = _start_ahead(runs) if compile_ahead else None
        try:
            try:
                try:
                    built = [build_run(rc, scn, cache) for rc in runs]
                except (TypeError, ValueError) as exc:
                    if isinstance(exc, ScenarioError):
                        raise
                    raise ScenarioError([("", f"cannot build the scenario: {exc}")],
                                        scn.name) from exc
                _check_log_size(scn, built)
                if ahead is not None:
                    _finish_ahead(ahead, built, compiling)
                bar.total = round(sum(T * len(b.states) for b in built), 3)
                t0, c0 = time.perf_counter(), compiling.seconds
                for b in built:
                    traces += _simulate_run(b, scn, T, bar)
                wall = time.perf_counter() - t0 - (compiling.seconds - c0)
            finally:
                bar.close()
            # The metrics and the figures' geometry (closest points, field arrows) compile
            # kernels too: inside the watch, so that compile_time counts them. The child's
            # last kernels are among them: wait for it rather than compile them twice.
            if ahead is not None and ahead.running:
                with compiling.waiting("the field's batch kernel, in a second process"):
                    ahead.wait()
            geometry = scenario_geometry(scn, built, traces)
            metrics = scenario_metrics(
                scn, built, traces, wall,
                full if scn.time.duration < full and not check_shortened else None,
                compile_time=compiling.seconds)
        finally:
            if ahead is not None:
                ahead.stop()
    metrics["compile_time"] = round(compiling.seconds, 3)  # the metrics' own compiling too
    return Outcome(scenario=scn, runs=runs, traces=traces, metrics=metrics, geometry=geometry)


def run_scenario(scn: S.Scenario, out: str | Path | RunFolder, *,
                 duration: float | None = None,
                 progress: bool = False, animation: bool | None = None, mcap: bool = True,
                 force: bool = False, create_parents: bool = False,
                 check_shortened: bool = False, compile_ahead: bool = False) -> Outcome:
    """Check the run folder, simulate a scenario and write its run folder.

    Parameters
    ----------
    scn : Scenario
        A checked scenario.
    out : str, Path or RunFolder
        Run folder (rules in :mod:`vfnav.scenarios.run_folder`), checked before simulating,
        or a destination already checked.
    duration : float, optional
        Override ``time.duration``, s.
    progress : bool
        Show a progress bar on stderr.
    animation : bool, optional
        Override ``outputs.animation``.
    mcap : bool
        Write ``run.mcap``, the run as an MCAP log.
    force : bool
        Write into a non-empty folder that vfnav did not write (when ``out`` is a path).
    create_parents : bool
        Create the folder's missing parents too (when ``out`` is a path).
    check_shortened : bool
        Evaluate the checks that need the full run in a shortened run (see
        :func:`simulate_scenario`).
    compile_ahead : bool
        See :func:`simulate_scenario`.

    Returns
    -------
    Outcome
        The outcome (``outcome.passed`` says whether every check passed).
    """
    folder = out if isinstance(out, RunFolder) else RunFolder(
        out, force=force, create_parents=create_parents)
    try:
        outcome = simulate_scenario(scn, duration=duration, progress=progress,
                                    check_shortened=check_shortened,
                                    compile_ahead=compile_ahead)
    except BaseException:
        folder.discard()
        raise
    write_run_folder(outcome, folder, animation=animation, mcap=mcap)
    return outcome
