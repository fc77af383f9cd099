"""Running a scenario: build every run, simulate, compute metrics and checks, write the folder.

The run folder (written to a temporary sibling and renamed at the end, so a run that fails
with an error leaves no folder that looks complete)::

    metrics.json       metrics, checks, status ("ok", "failed_checks", "diverged"), notes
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

import json
import math
import os
import shutil
import sys
import tempfile
import threading
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from .. import obstacles as _obstacles
from .. import sim
from . import registry as R
from . import schema as S
from .errors import ScenarioError
from .loader import RunConfig, expand_runs
from .metrics import Trace, aggregate, evaluate_checks, trace_metrics

__all__ = ["Outcome", "simulate_scenario", "run_scenario", "write_run_folder", "field_data",
           "RunFolderError"]

#: Samples of a curve drawn in figures.
CURVE_SAMPLES = 800
#: Arrows per side of the 2D quiver grid.
QUIVER_SIDE = 21


class RunFolderError(OSError):
    """The output folder cannot be used (exists and is not a vfnav run folder)."""


@dataclass
class Geometry:
    """What the figures draw besides the traces (plain arrays, no library objects).

    Attributes
    ----------
    dim : int
        Dimension of the curve's space.
    curves : dict
        Per run label: ``(M, n)`` samples of its curve (at t = 0).
    curve_at : dict
        Per run label: ``{time: (M, n)}`` samples of a time-varying curve at chosen times.
    time_varying : bool
        Whether the curve moves.
    obstacles : dict
        Per run label: list of plain obstacle descriptions.
    gates : list of dict
        Racing gates.
    singular : dict
        Per run label: ``(k, 2)`` samples of the singular set, or absent.
    quiver : dict
        Per run label: ``(X, Y, U, V)`` of a 2D arrow grid.
    tube : float or None
        Radius of the tube to draw (the bound).
    speed : float
        Field speed ``v_r`` of the first follower run.
    snapshots : list of float
        Times of the snapshot panels, s.
    circle : tuple or None
        Tool circle ``(center, radius, normal)`` of the arm.
    avoidance : dict or None
        ``lam``, ``D_in``, ``D_in0``.
    v_m : float or None
        Largest normal speed of the curve.
    """

    dim: int
    curves: dict[str, np.ndarray]
    curve_at: dict[str, dict[float, np.ndarray]]
    time_varying: bool
    obstacles: dict[str, list[dict[str, Any]]]
    gates: list[dict[str, Any]]
    singular: dict[str, np.ndarray]
    quiver: dict[str, tuple[np.ndarray, ...]]
    tube: float | None
    circle: tuple[np.ndarray, float, np.ndarray] | None
    avoidance: dict[str, float] | None
    v_m: float | None
    speed: float
    snapshots: list[float] = field(default_factory=list)


@dataclass
class Outcome:
    """Everything a run produced.

    Attributes
    ----------
    scenario : Scenario
        The scenario as run.
    runs : list of RunConfig
        Its runs.
    traces : list of Trace
        One per simulated start.
    metrics : dict
        The content of ``metrics.json``.
    geometry : Geometry
        Curves, obstacles and the rest for the figures.
    notes : list of str
        Fallbacks taken (a library part that was missing), also in ``metrics["notes"]``.
    """

    scenario: S.Scenario
    runs: list[RunConfig]
    traces: list[Trace]
    metrics: dict[str, Any]
    geometry: Geometry
    notes: list[str] = field(default_factory=list)

    @property
    def passed(self) -> bool:
        """Whether every applicable check passed and no run diverged."""
        return self.metrics["status"] == "ok"


# --------------------------------------------------------------------------- building
@dataclass
class _Built:
    """The library objects of one run."""

    config: RunConfig
    curve: Any
    built_curve: R.BuiltCurve
    model: Any
    base_field: Any
    field: Any
    disturbance: Any
    states: list[np.ndarray]
    obstacle_specs: list[Any]
    singular: np.ndarray | None
    v_m: float
    bound: float | None
    gain: Any
    notes: list[str]


def _singular_set(curve: Any, speed: float) -> np.ndarray:
    from ..field import VectorField

    return VectorField(curve, speed=speed).singular_set()


def _build_run(rc: RunConfig, scn: S.Scenario, cache: dict[str, Any]) -> _Built:
    from ..field import VectorField

    bc = R.build_curve(rc.curve)
    curve = bc.curve
    notes = list(bc.notes)
    key = json.dumps(rc.curve.model_dump(mode="json"), sort_keys=True)
    singular = None
    need_singular = (rc.field.gain.type == "singular_aware"
                     or "field_grid" in scn.outputs.figures) and curve.dim == 2
    if need_singular:
        if key not in cache:
            cache[key] = _singular_set(curve, rc.field.speed)
        singular = cache[key]
    fs = rc.field
    obstacle_specs = list(rc.obstacles)
    present = [R.build_obstacle(o) for o in obstacle_specs if o.appear_at <= 0.0]
    obs_set = _obstacles.ObstacleSet(present) if present and scn.sensing is None else None
    fld, base = R.build_field(fs, curve, obs_set,
                              singular if fs.gain.type == "singular_aware" else None)
    if fs.avoidance is not None and obstacle_specs and R._optional(
            "vfnav.field.navigation", "NavigationField") is None:
        notes.append("vfnav.field.navigation.NavigationField is missing: obstacles are not "
                     "avoided (the field ignores them); clearance is still measured")
    gain = base.gain
    v_m = VectorField(curve, speed=fs.speed, strict=False).max_local_speed(
        0.0, scn.time.duration) if curve.time_varying else 0.0
    probe = R.build_model(rc.robot, None)
    dist, force = R.combine_disturbances(list(rc.disturbances), rc.robot, probe.input_dim,
                                         curve, probe.position)
    model = R.build_model(rc.robot, force)
    states = R.initial_states(rc.initial, rc.robot, model)
    bound = None
    if scn.bound is not None and rc.role == "follower":
        ctx = {"v_m": v_m, "gain": gain, "speed": fs.speed, "controller": rc.controller,
               "mass": getattr(rc.robot, "mass", None)}
        bound = float(R.BOUNDS[scn.bound.type](scn.bound, ctx))
    return _Built(rc, curve, bc, model, base, fld, dist, states, obstacle_specs, singular,
                  v_m, bound, gain, notes)


def _obstacle_argument(b: _Built, scn: S.Scenario) -> Any:
    """What the navigation field gets as obstacles: a set, or a callable ``(t, p)`` when
    obstacles appear during the run or are seen through the range scanner."""
    specs = b.obstacle_specs
    if not specs:
        return None
    built = [(float(o.appear_at), R.build_obstacle(o)) for o in specs]
    if scn.sensing is not None:
        sc = scn.sensing
        scanner = _obstacles.RangeScanner(n_beams=sc.n_beams, max_range=sc.max_range,
                                          fov=sc.fov, noise_std=sc.noise_std, seed=sc.seed)

        def scanned(t: float, p: np.ndarray) -> Any:
            world = [ob for t0, ob in built if t0 <= t]
            if not world:
                return None
            scan = scanner.scan([float(p[0]), float(p[1]), 0.0], world, t)
            return scan.as_point_cloud() if len(scan.points) else None

        return scanned
    times = sorted({t0 for t0, _ in built})
    if times == [0.0]:
        return _obstacles.ObstacleSet([ob for _, ob in built])
    sets = {t0: _obstacles.ObstacleSet([ob for t1, ob in built if t1 <= t0]) for t0 in times}
    tarr = np.array(times)

    def appearing(t: float, p: np.ndarray) -> Any:
        i = int(np.searchsorted(tarr, t, side="right")) - 1
        return sets[float(tarr[i])] if i >= 0 else None

    return appearing


def _make_policy(b: _Built, scn: S.Scenario, x0: np.ndarray) -> tuple[Callable[..., Any], Any,
                                                                     list[str]]:
    """The policy of a run (with the navigation field when it avoids obstacles)."""
    rc = b.config
    p0 = np.asarray(b.model.position(x0), dtype=np.float64)
    fld = b.field
    if rc.field.avoidance is not None and b.obstacle_specs:
        fld, _ = R.build_field(rc.field, b.curve, _obstacle_argument(b, scn))
    pol = R.build_policy(rc.controller, rc.robot, fld, rc.field, b.curve, p0)
    return pol.policy, pol.memory0, pol.notes


# ------------------------------------------------------------------------- simulating
class _Progress:
    """A tqdm bar over simulated seconds, shared by every simulation of a scenario.

    The bar appears with the first progress report: the first control step of a run on a new
    machine compiles vfnav's numba kernels (tens of seconds, cached afterwards), and a bar
    started before it would show a meaningless rate. When that report is slow to come, a line
    says why.
    """

    #: After this long (s) without a first report, say that the kernels are being compiled.
    SLOW_START = 5.0

    def __init__(self, total: float, enabled: bool, desc: str) -> None:
        self.bar = None
        self.enabled = enabled
        self.total = round(total, 3)
        self.desc = desc
        self.done = 0.0
        self._notice = None
        if enabled:
            self._notice = threading.Timer(self.SLOW_START, self._say_compiling)
            self._notice.daemon = True
            self._notice.start()

    def _say_compiling(self) -> None:
        print(f"{self.desc}: compiling vfnav's numba kernels (first run on this machine; "
              "later runs load them from the cache) ...", file=sys.stderr, flush=True)

    def _open(self) -> None:
        from tqdm import tqdm

        if self._notice is not None:
            self._notice.cancel()
        self.bar = tqdm(total=self.total, unit="sim s", file=sys.stderr, desc=self.desc,
                        dynamic_ncols=True, leave=True,
                        bar_format="{l_bar}{bar}| {n:.1f}/{total:.1f} sim s "
                                   "[{elapsed}<{remaining}]")

    def callback(self, duration: float) -> Callable[[float], None]:
        base = self.done
        self.done += duration

        def cb(frac: float) -> None:
            if self.enabled and self.bar is None:
                self._open()
            if self.bar is not None:
                self.bar.update(max(0.0, base + frac * duration - self.bar.n))

        return cb

    def close(self) -> None:
        if self.enabled and self.bar is None:
            self._open()
        if self.bar is not None:
            self.bar.n = self.bar.total
            self.bar.refresh()
            self.bar.close()


def _global_distance(curve: Any, t: np.ndarray, pos: np.ndarray) -> np.ndarray:
    ok = np.all(np.isfinite(pos), axis=-1)
    out = np.full(len(t), np.nan)
    if not curve.time_varying:
        out[ok] = curve.closest(pos[ok]).distance
        return out
    for k in np.nonzero(ok)[0]:
        out[k] = float(curve.closest(pos[k], float(t[k])).distance)
    return out


def _obstacle_distance(specs: list[Any], t: np.ndarray, pos: np.ndarray
                       ) -> np.ndarray | None:
    if not specs:
        return None
    out = np.full(len(t), np.inf)
    ok = np.all(np.isfinite(pos), axis=-1)
    for spec in specs:
        ob = R.build_obstacle(spec)
        sel = ok & (t >= spec.appear_at)
        if np.any(sel):
            out[sel] = np.minimum(out[sel], ob.closest(pos[sel]).distance)
    out[~np.isfinite(out)] = np.nan
    return out


def _center(spec: Any) -> np.ndarray:
    if spec.type == "polygon":
        return np.mean(np.array(spec.vertices), axis=0)
    return np.array(spec.center, dtype=np.float64)


def _contour_directions(specs: list[Any], t: np.ndarray, pos: np.ndarray, zone: float
                        ) -> list[str]:
    """How each obstacle that came within ``zone`` of the robot was passed."""
    out = []
    ok = np.all(np.isfinite(pos), axis=-1)
    vel = np.gradient(pos, t, axis=0) if len(t) > 2 else np.zeros_like(pos)
    for spec in specs:
        ob = R.build_obstacle(spec)
        sel = ok & (t >= spec.appear_at)
        if not np.any(sel):
            continue
        d = np.full(len(t), np.inf)
        d[sel] = ob.closest(pos[sel]).distance
        near = d < zone
        if not np.any(near):
            continue
        rel = pos[near] - _center(spec)
        if pos.shape[1] == 2:
            cross = rel[:, 0] * vel[near, 1] - rel[:, 1] * vel[near, 0]
            out.append("ccw" if float(np.sum(cross)) > 0 else "cw")
        else:
            out.append("above" if float(np.mean(rel[:, 2])) > 0 else "below")
    return out


def _simulate_run(b: _Built, scn: S.Scenario, duration: float, bar: _Progress
                  ) -> tuple[list[Trace], list[str]]:
    rc = b.config
    control_dt = 1.0 / scn.time.control_rate
    dt = control_dt / scn.time.substeps
    traces = []
    notes: list[str] = []
    for k, x0 in enumerate(b.states):
        policy, memory0, pnotes = _make_policy(b, scn, x0)
        notes += pnotes
        sat = rc.saturation
        res = sim.simulate(b.model, policy, x0, duration, dt=dt, control_dt=control_dt,
                           memory0=memory0, disturbance=b.disturbance,
                           failures=list(rc.failures), saturation=sat,
                           divergence_radius=1e4, progress=bar.callback(duration))
        pos = np.asarray(res.position(), dtype=np.float64)
        pure = (rc.field.closest == "global" and not (rc.field.avoidance and b.obstacle_specs)
                and rc.controller.type not in ("trajectory_tracker",) and "D" in res.signals)
        if pure:   # the field's own closest point is the global one: D is already logged
            D = np.asarray(res.signals["D"], dtype=np.float64).copy()
        else:
            D = _global_distance(b.curve, res.t, pos)
        D_o = _obstacle_distance(b.obstacle_specs, res.t, pos)
        extras: dict[str, Any] = {}
        if D_o is not None:
            zone = rc.field.avoidance.D_in0 if rc.field.avoidance is not None else 1.0
            extras["contour_directions"] = _contour_directions(b.obstacle_specs, res.t, pos,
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
    return traces, notes


def _threshold(scn: S.Scenario, bound: float | None) -> float:
    if scn.convergence.distance == "bound":
        return float(bound) if bound is not None and math.isfinite(bound) else 0.1
    return float(scn.convergence.distance)


def simulate_scenario(scn: S.Scenario, *, duration: float | None = None,
                      progress: bool = False) -> Outcome:
    """Build and simulate every run of a scenario and compute its metrics and checks.

    Parameters
    ----------
    scn : Scenario
        A checked scenario (:func:`vfnav.scenarios.load`).
    duration : float, optional
        Override ``time.duration``, s.
    progress : bool
        Show a progress bar on stderr.

    Returns
    -------
    Outcome
        Traces, metrics (with ``checks`` and ``status``) and figure geometry.
    """
    if duration is not None:
        scn = scn.with_duration(duration)
    T = scn.time.duration
    runs = expand_runs(scn)
    if scn.robot.type == "rotorpy":
        return _simulate_rotorpy(scn, runs, progress)
    cache: dict[str, Any] = {}
    try:
        built = [_build_run(rc, scn, cache) for rc in runs]
    except (TypeError, ValueError) as exc:
        if isinstance(exc, ScenarioError):
            raise
        raise ScenarioError([("", f"cannot build the scenario: {exc}")], scn.name) from exc
    total = sum(T * len(b.states) for b in built)
    bar = _Progress(total, progress, scn.name)
    traces: list[Trace] = []
    notes: list[str] = []
    t0 = time.perf_counter()
    try:
        for b in built:
            tr, n = _simulate_run(b, scn, T, bar)
            traces += tr
            notes += b.notes + n
    finally:
        bar.close()
    wall = time.perf_counter() - t0
    notes = list(dict.fromkeys(notes))
    metrics = _metrics(scn, built, traces, wall, notes)
    geometry = _geometry(scn, built, traces)
    return Outcome(scn, runs, traces, metrics, geometry, notes)


# --------------------------------------------------------------------------- RotorPy
#: What to install when a RotorPy scenario runs without RotorPy.
ROTORPY_EXTRA = 'pip install "vfnav[rotorpy]"'


def _transient(scn: S.Scenario) -> float | None:
    """Start of the ``*_after_transient`` window, s (at most half the run)."""
    T = scn.time.duration
    tr = scn.convergence.transient
    if tr is None:
        return min(5.0, T / 2) if scn.robot.type == "rotorpy" else None
    return min(float(tr), T / 2)


def _require_rotorpy(scn: S.Scenario) -> Any:
    import importlib.util

    if importlib.util.find_spec("rotorpy") is None:
        raise ScenarioError([("robot.type", f"scenario {scn.name!r} flies RotorPy's vehicles, "
                                            f"and RotorPy is not installed: {ROTORPY_EXTRA} "
                                            "(rotorpy==3.0.0)")], scn.name)
    from ..adapters import rotorpy as vr

    return vr


def _flight_trace(f: Any, rc: RunConfig, k: int, n_starts: int, k_eta: float) -> Trace:
    """A RotorPy flight as a trace (states ``[p, v, R row-major]``, inputs ``[tau, omega]``).

    Commanded inputs are RotorPy's ``cmd_thrust`` and ``cmd_w``; applied ones the thrust of
    the rotors (``k_eta sum Omega_i^2``) and the measured body rates."""
    from ..rotations import from_quat

    K = len(f.t)
    R_ = np.full((K, 3, 3), np.nan)
    good = np.all(np.isfinite(f.quaternion), axis=-1) & (np.linalg.norm(
        np.nan_to_num(f.quaternion), axis=-1) > 0)
    if np.any(good):
        R_[good] = from_quat(f.quaternion[good])
    x = np.column_stack([f.position, f.velocity, R_.reshape(K, 9)])
    u_cmd = np.column_stack([f.thrust, f.cmd_body_rates])
    thrust = k_eta * np.sum(np.asarray(f.rotor_speeds, dtype=np.float64) ** 2, axis=-1)
    u = np.column_stack([thrust, f.body_rates])
    signals = {kk: np.asarray(v) for kk, v in f.signals.items()}
    signals.update(thrust=np.asarray(f.thrust), body_rates=np.asarray(f.cmd_body_rates),
                   wind=np.asarray(f.wind), rotor_speeds=np.asarray(f.rotor_speeds))
    extras: dict[str, Any] = {}
    if "x_ref" in signals:
        extras["reference"] = signals["x_ref"]
    label = rc.label if n_starts == 1 else f"{rc.label}#{k}"
    return Trace(run=rc.label, label=label, role=rc.role, start=k, t=np.asarray(f.t),
                 x=x, position=np.asarray(f.position), u=u, u_command=u_cmd, signals=signals,
                 D=np.asarray(f.D, dtype=np.float64), reason=f.status.value,
                 message=f.message, extras=extras)


def _simulate_rotorpy(scn: S.Scenario, runs: list[RunConfig], progress: bool) -> Outcome:
    """Fly a RotorPy scenario with :func:`vfnav.adapters.rotorpy.run_scenario`: vfnav's
    controller (run ``vector-field``) and, with ``baseline: se3``, RotorPy's SE3Control
    (run ``se3``) from each start."""
    vr = _require_rotorpy(scn)
    robot, fs, c = scn.robot, scn.field, scn.controller
    T = scn.time.duration
    bc = R.build_curve(scn.curve)
    curve = bc.curve
    starts = scn.initial.positions if scn.initial.positions is not None \
        else [scn.initial.position]
    transient = _transient(scn)
    wind = robot.wind.model_dump(mode="json") if robot.wind is not None else None
    k_eta = float(vr.vehicle_params(robot.vehicle)["k_eta"])
    bar = _Progress(T * len(starts) * len(runs), progress, scn.name)
    by_run: dict[str, list[Trace]] = {rc.label: [] for rc in runs}
    settings: dict[str, Any] = {}
    t0 = time.perf_counter()
    try:
        for k, p0 in enumerate(starts):
            try:
                res = vr.run_scenario(
                    curve, fs.speed, fs.gain.k_f, c.k_v, c.k_beta, vehicle=robot.vehicle,
                    wind=wind, duration=T, start=p0, k_w=robot.k_w,
                    dt=1.0 / scn.time.control_rate, drag=robot.drag, heading=c.heading,
                    local_search=fs.closest == "local", window=fs.window,
                    baseline=robot.baseline == "se3", transient=transient,
                    progress=bar.callback(T * len(runs)))
            except (TypeError, ValueError) as exc:
                raise ScenarioError([("", f"cannot fly the scenario on RotorPy: {exc}")],
                                    scn.name) from exc
            settings = dict(res.settings)
            flights = [res.flight] + ([res.baseline] if res.baseline is not None else [])
            for rc, f in zip(runs, flights, strict=True):
                by_run[rc.label].append(_flight_trace(f, rc, k, len(starts), k_eta))
    finally:
        bar.close()
    wall = time.perf_counter() - t0
    traces = [tr for rc in runs for tr in by_run[rc.label]]
    built = [_Built(rc, curve, bc, None, None, None, None, [], [], None, 0.0, None, None,
                    list(bc.notes)) for rc in runs]
    notes = list(dict.fromkeys(bc.notes))
    metrics = _metrics(scn, built, traces, wall, notes)
    settings.pop("start", None)
    settings.update(starts=[list(map(float, p)) for p in starts], transient=transient,
                    baseline=robot.baseline)
    metrics["rotorpy"] = _jsonable(settings)
    geometry = _geometry(scn, built, traces)
    return Outcome(scn, runs, traces, metrics, geometry, notes)


def _metrics(scn: S.Scenario, built: list[_Built], traces: list[Trace], wall: float,
             notes: list[str]) -> dict[str, Any]:
    from scipy.spatial import cKDTree

    per_run: dict[str, dict[str, Any]] = {}
    primary = next((b for b in built if b.config.role == "follower"), built[0])
    for b in built:
        rc = b.config
        tree = cKDTree(b.singular) if b.singular is not None and len(b.singular) else None
        ctx = {"threshold": _threshold(scn, b.bound if b.bound is not None else primary.bound),
               "settle": scn.convergence.settle, "interval": b.curve.interval,
               "closed": b.curve.closed,
               "gates": [g.center for g in scn.gates] if scn.gates else None,
               "singular": tree, "dim": b.curve.dim, "transient": _transient(scn)}
        jc = b.built_curve.joint_curve
        if jc is not None:
            ctx["circle"] = (np.asarray(jc.center), float(jc.radius), np.asarray(jc.tool_axis))
        mine = [trace_metrics(tr, ctx) for tr in traces if tr.run == rc.label]
        m = aggregate(mine)
        m["distance_bound"] = b.bound
        m["v_m"] = b.v_m
        m["stop_reasons"] = sorted({tr.reason for tr in traces if tr.run == rc.label})
        m["starts"] = len(mine)
        m["role"] = rc.role
        m["title"] = rc.title
        per_run[rc.label] = m
    followers = [per_run[b.config.label] for b in built if b.config.role == "follower"]
    top = aggregate(followers or list(per_run.values()))
    top["distance_bound"] = primary.bound
    top["v_m"] = primary.v_m
    top["wall_time"] = round(wall, 3)
    for k in ("stop_reasons", "starts", "role", "title"):
        top.pop(k, None)
    checks = evaluate_checks(scn.checks, top, per_run, scn.time.duration)
    diverged = [tr.label for tr in traces if tr.reason != "finished"]
    failed = [k for k, v in checks.items() if v["passed"] is False]
    if diverged:
        status = "diverged"
    elif failed:
        status = "failed_checks"
    else:
        status = "ok"
    why = []
    if diverged:
        why += [f"{tr.label}: {tr.reason} ({tr.message})" for tr in traces
                if tr.reason != "finished"]
    why += [f"check {k} failed: {v['value']} {v['op']} {v['limit']} is false"
            for k, v in checks.items() if v["passed"] is False]
    out: dict[str, Any] = {
        "scenario": scn.name,
        "title": scn.title,
        "thesis": scn.thesis,
        "duration": scn.time.duration,
        "status": status,
        "why": why,
    }
    out.update(top)
    out["runs"] = per_run
    out["checks"] = checks
    out["notes"] = notes
    out["missing_features"] = R.missing_features()
    out["timeseries"] = {"file": "timeseries.npz", "traces": [tr.label for tr in traces]}
    return _jsonable(out)


def _jsonable(x: Any) -> Any:
    if isinstance(x, dict):
        return {str(k): _jsonable(v) for k, v in x.items()}
    if isinstance(x, list | tuple):
        return [_jsonable(v) for v in x]
    if isinstance(x, np.generic):
        return x.item()
    if isinstance(x, float) and not math.isfinite(x):
        return None
    return x


def _snapshot_times(scn: S.Scenario) -> list[float]:
    T = scn.time.duration
    if scn.outputs.snapshots and max(scn.outputs.snapshots) <= T + 1e-9:
        return [float(s) for s in scn.outputs.snapshots]
    n = len(scn.outputs.snapshots) if scn.outputs.snapshots else 4
    return [round(T * f, 2) for f in ((0.15, 0.5, 1.0) if n == 3 else (0.08, 0.2, 0.5, 1.0))]


def _geometry(scn: S.Scenario, built: list[_Built], traces: list[Trace]) -> Geometry:
    curves_: dict[str, np.ndarray] = {}
    curve_at: dict[str, dict[float, np.ndarray]] = {}
    obst: dict[str, list[dict[str, Any]]] = {}
    sing: dict[str, np.ndarray] = {}
    quiv: dict[str, tuple[np.ndarray, ...]] = {}
    T = scn.time.duration
    tv = any(b.curve.time_varying for b in built)
    frame_times = list(np.linspace(0.0, T, scn.outputs.frames))
    for b in built:
        lab = b.config.label
        c = b.curve
        curves_[lab] = _sample_curve(c, 0.0)
        if c.time_varying:
            times = sorted(set(_snapshot_times(scn)) | set(frame_times))
            curve_at[lab] = {float(t): _sample_curve(c, float(t), 400) for t in times}
        obst[lab] = [R.obstacle_geometry(o) for o in b.obstacle_specs]
        if b.singular is not None:
            sing[lab] = b.singular
        if c.dim == 2:
            quiv[lab] = _quiver(b.field if b.field is not b.base_field else b.base_field,
                                c, [tr.position for tr in traces if tr.run == lab])
    primary = next((b for b in built if b.config.role == "follower"), built[0])
    jc = primary.built_curve.joint_curve
    circle = (np.asarray(jc.center), float(jc.radius), np.asarray(jc.tool_axis)) \
        if jc is not None else None
    av = primary.config.field.avoidance
    return Geometry(
        dim=primary.curve.dim, curves=curves_, curve_at=curve_at, time_varying=tv,
        obstacles=obst, gates=[g.model_dump(mode="json") for g in scn.gates], singular=sing,
        quiver=quiv, tube=primary.bound if scn.outputs.tube else None, circle=circle,
        avoidance=av.model_dump(mode="json") if av is not None else None,
        v_m=primary.v_m, speed=primary.config.field.speed, snapshots=_snapshot_times(scn))


def _sample_curve(curve: Any, t: float, m: int = CURVE_SAMPLES) -> np.ndarray:
    s0, s1 = curve.interval
    s = np.linspace(s0, s1, m)
    return curve.point(s, t)


def _bbox(points: list[np.ndarray], margin: float = 0.25) -> tuple[np.ndarray, np.ndarray]:
    pts = np.vstack([p[np.all(np.isfinite(p), axis=-1)] for p in points if len(p)])
    lo, hi = pts.min(axis=0), pts.max(axis=0)
    size = float(np.max(hi - lo))
    return lo - margin * size, hi + margin * size


def _quiver(fld: Any, curve: Any, paths: list[np.ndarray]) -> tuple[np.ndarray, ...]:
    lo, hi = _bbox([_sample_curve(curve, 0.0, 400)] + [p[:, :2] for p in paths], 0.12)
    xs = np.linspace(lo[0], hi[0], QUIVER_SIDE)
    ys = np.linspace(lo[1], hi[1], QUIVER_SIDE)
    X, Y = np.meshgrid(xs, ys)
    P = np.stack([X, Y], axis=-1)
    try:
        V = fld.velocity(P.reshape(-1, 2), 0.0).reshape(P.shape)
    except Exception:  # noqa: BLE001 - a field that cannot batch (e.g. inside an obstacle)
        V = np.array([[_safe_velocity(fld, p) for p in row] for row in P])
    n = np.linalg.norm(V, axis=-1, keepdims=True)
    V = V / np.where(n > 0, n, 1.0)
    return X, Y, V[..., 0], V[..., 1]


def _safe_velocity(fld: Any, p: np.ndarray) -> np.ndarray:
    try:
        return np.asarray(fld.velocity(p, 0.0), dtype=np.float64)
    except Exception:  # noqa: BLE001
        return np.zeros(2)


# ------------------------------------------------------------------------ run folder
def _save_timeseries(path: Path, traces: list[Trace]) -> None:
    arrays: dict[str, np.ndarray] = {"traces": np.array([tr.label for tr in traces])}
    for tr in traces:
        p = tr.label
        arrays[f"{p}/t"] = tr.t
        arrays[f"{p}/x"] = tr.x
        arrays[f"{p}/position"] = tr.position
        arrays[f"{p}/u"] = tr.u
        arrays[f"{p}/u_command"] = tr.u_command
        arrays[f"{p}/D"] = tr.D
        if tr.D_o is not None:
            arrays[f"{p}/D_o"] = tr.D_o
        for k, v in tr.signals.items():
            arrays[f"{p}/signals/{k}"] = np.asarray(v)
        for k, v in tr.extras.items():
            if isinstance(v, np.ndarray):
                arrays[f"{p}/extras/{k}"] = v
    np.savez_compressed(path, **arrays)


def _check_out_dir(out: Path) -> None:
    if out.exists():
        if not out.is_dir():
            raise RunFolderError(f"--out {out} exists and is not a folder")
        entries = list(out.iterdir())
        if entries and not (out / "metrics.json").is_file():
            raise RunFolderError(f"--out {out} exists, is not empty and is not a vfnav run "
                                 "folder (no metrics.json): choose another folder")


def write_run_folder(outcome: Outcome, out: str | Path, *, animation: bool | None = None,
                     mcap: bool = True) -> Path:
    """Write the run folder of an outcome, atomically (temporary folder, then rename).

    Parameters
    ----------
    outcome : Outcome
        From :func:`simulate_scenario`.
    out : str or Path
        The folder. An existing run folder (with ``metrics.json``) is replaced; another
        non-empty folder is refused.
    animation : bool, optional
        Override ``outputs.animation``.
    mcap : bool
        Write ``run.mcap`` (:mod:`vfnav.adapters.mcap`).

    Returns
    -------
    Path
        The folder.
    """
    import yaml

    from .. import plotting, report

    out = Path(out)
    _check_out_dir(out)
    out.parent.mkdir(parents=True, exist_ok=True)
    tmp = Path(tempfile.mkdtemp(prefix=f".{out.name}.partial-", dir=out.parent))
    try:
        scn = outcome.scenario
        _save_timeseries(tmp / "timeseries.npz", outcome.traces)
        (tmp / "scenario.yaml").write_text(
            yaml.safe_dump(scn.model_dump(mode="json", exclude_none=True), sort_keys=False),
            "utf-8")
        figures = plotting.save_scenario_figures(outcome, tmp, dpi=scn.outputs.dpi)
        anim = scn.outputs.animation if animation is None else animation
        gif = None
        if anim:
            gif = plotting.save_animation(outcome, tmp / "animation.gif",
                                          frames=scn.outputs.frames)
        report.write_report(outcome, tmp, figures=figures, animation=gif)
        if mcap:
            from ..adapters.mcap import log_run_folder

            log_run_folder(tmp, outcome.metrics)
        # metrics.json last: its presence marks a complete folder
        (tmp / "metrics.json").write_text(json.dumps(outcome.metrics, indent=2), "utf-8")
        if out.exists():
            old = out.with_name(f".{out.name}.old-{os.getpid()}")
            out.rename(old)
            tmp.rename(out)
            shutil.rmtree(old, ignore_errors=True)
        else:
            tmp.rename(out)
    except BaseException:
        shutil.rmtree(tmp, ignore_errors=True)
        raise
    return out


def run_scenario(scn: S.Scenario, out: str | Path, *, duration: float | None = None,
                 progress: bool = False, animation: bool | None = None,
                 mcap: bool = True) -> Outcome:
    """Simulate a scenario and write its run folder.

    Parameters
    ----------
    scn : Scenario
        A checked scenario.
    out : str or Path
        Run folder.
    duration : float, optional
        Override ``time.duration``, s.
    progress : bool
        Show a progress bar on stderr.
    animation : bool, optional
        Override ``outputs.animation``.
    mcap : bool
        Write ``run.mcap``.

    Returns
    -------
    Outcome
        The outcome (``outcome.passed`` says whether every check passed).
    """
    outcome = simulate_scenario(scn, duration=duration, progress=progress)
    write_run_folder(outcome, out, animation=animation, mcap=mcap)
    return outcome


# ----------------------------------------------------------------------------- field
def field_data(scn: S.Scenario, run: str | None = None, side: int = 25) -> dict[str, Any]:
    """Samples of the field of a scenario's curve, for ``vfnav field``.

    Parameters
    ----------
    scn : Scenario
        The scenario.
    run : str, optional
        Label of the run whose curve and field to use (default: the first).
    side : int
        Arrows per side in 2D (3D uses about ``side / 3`` per side).

    Returns
    -------
    dict
        ``dim``, ``curve`` (M, n), ``name``, and in 2D ``X, Y, U, V`` (the unit field on a grid)
        and ``singular`` (k, 2); in 3D ``P`` (k, 3) and ``V`` (k, 3).
    """
    from ..field import VectorField

    runs = expand_runs(scn)
    rc = next((r for r in runs if r.label == run), None) if run else runs[0]
    if rc is None:
        raise ScenarioError([("", f"unknown run {run!r}; runs: "
                                  f"{', '.join(r.label for r in runs)}")])
    curve = R.build_curve(rc.curve).curve
    pts = _sample_curve(curve, 0.0)
    sing = None
    if curve.dim == 2:
        sing = _singular_set(curve, rc.field.speed)
    fld, _ = R.build_field(rc.field, curve, None,
                           sing if rc.field.gain.type == "singular_aware" else None)
    title = f"{scn.title}\nv_r = {rc.field.speed:g}, G = {fld.gain.name}"
    if rc.field.closest == "local":
        title += "; global closest point (the robot searches locally, (5.1))"
    out: dict[str, Any] = {"dim": curve.dim, "curve": pts, "name": scn.name, "title": title}
    if curve.dim == 2:
        lo, hi = _bbox([pts], 0.25)
        xs = np.linspace(lo[0], hi[0], side)
        ys = np.linspace(lo[1], hi[1], side)
        X, Y = np.meshgrid(xs, ys)
        P = np.stack([X, Y], axis=-1).reshape(-1, 2)
        V = fld.velocity(P, 0.0).reshape(X.shape + (2,))
        out.update(X=X, Y=Y, U=V[..., 0], V=V[..., 1], singular=sing)
    else:
        if curve.dim > 3:
            raise ScenarioError([("curve", f"the field can be drawn in 2D and 3D, this curve "
                                           f"lives in {curve.dim}D")])
        lo, hi = _bbox([pts], 0.2)
        k = max(4, side // 3)
        grids = np.meshgrid(*[np.linspace(lo[i], hi[i], k) for i in range(3)], indexing="ij")
        P = np.stack(grids, axis=-1).reshape(-1, 3)
        V = VectorField(curve, speed=rc.field.speed, gain=fld.gain, strict=False).velocity(P)
        out.update(P=P, V=V)
    return out
