"""Building a scenario's runs: each run's curve, field, model, disturbance, starts and bound."""

from __future__ import annotations

import json
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numpy as np

from .. import obstacles as _obstacles
from . import registry as R
from . import schema as S
from .loader import RunConfig

__all__ = ["BuiltRun", "build_run", "make_policy", "singular_set"]


@dataclass(frozen=True, kw_only=True)
class BuiltRun:
    """The library objects of one run of a scenario.

    Attributes
    ----------
    config : RunConfig
        The run's resolved sections.
    curve : vfnav.curves.Curve
        Its curve.
    built_curve : vfnav.scenarios.registry.BuiltCurve
        The curve with what the figures need beside it (the arm of a joint curve).
    model : vfnav.sim model
        The robot's model, with the run's disturbance force.
    base_field : vfnav.VectorField
        The field to the curve alone.
    field : Any
        The field the controller follows (the navigation field with obstacles).
    disturbance : Any
        The input disturbance for :func:`vfnav.sim.simulate`.
    states : list of numpy.ndarray
        One initial state per start.
    obstacle_specs : list
        The run's obstacle sections.
    singular : numpy.ndarray or None
        Samples of the singular set, shape (k, 2), for planar curves that need it.
    v_m : float
        Largest normal speed of the curve over the run (3.31), m/s.
    bound : float or None
        The thesis' ultimate bound of D for the run, m.
    gain : vfnav.gains.Gain
        The field's gain.
    """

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


def singular_set(curve: Any, speed: float) -> np.ndarray:
    """Samples of the set of points with several closest points of a planar curve.

    Parameters
    ----------
    curve : vfnav.curves.Curve
        A curve in 2D.
    speed : float
        Field speed, m/s (the set does not depend on it).

    Returns
    -------
    numpy.ndarray, shape (k, 2)
        Points of the set, m.
    """
    from ..field import VectorField

    return VectorField(curve, speed=speed).singular_set()


def build_run(rc: RunConfig, scn: S.Scenario, cache: dict[str, Any]) -> BuiltRun:
    """Build the library objects of one run.

    Parameters
    ----------
    rc : RunConfig
        The run.
    scn : Scenario
        Its scenario (time, bound, sensing, outputs).
    cache : dict
        Singular sets already computed, by curve section (shared by the runs of a scenario).

    Returns
    -------
    BuiltRun
        The run's objects.
    """
    from ..field import VectorField

    bc = R.build_curve(rc.curve)
    curve = bc.curve
    key = json.dumps(rc.curve.model_dump(mode="json"), sort_keys=True)
    singular = None
    need_singular = (rc.field.gain.type == "singular_aware"
                     or "field_grid" in scn.outputs.figures) and curve.dim == 2
    if need_singular:
        if key not in cache:
            cache[key] = singular_set(curve, rc.field.speed)
        singular = cache[key]
    fs = rc.field
    obstacle_specs = list(rc.obstacles)
    present = [R.build_obstacle(o) for o in obstacle_specs if o.appear_at <= 0.0]
    obs_set = _obstacles.ObstacleSet(present) if present and scn.sensing is None else None
    fld, base = R.build_field(fs, curve, obs_set,
                              singular if fs.gain.type == "singular_aware" else None)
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
    return BuiltRun(config=rc, curve=curve, built_curve=bc, model=model, base_field=base,
                    field=fld, disturbance=dist, states=states, obstacle_specs=obstacle_specs,
                    singular=singular, v_m=v_m, bound=bound, gain=gain)


class _PoseScan:
    """The obstacles a ground robot sees through its range scanner.

    The policy calls :meth:`look` with the robot's pose once per control step (the scanner
    casts from the pose and its mount, looking where the robot looks); the navigation field's
    queries of that step get the scan's points as obstacles.
    """

    def __init__(self, scanner: Any, built: list[tuple[float, Any]]) -> None:
        self.scanner, self.built = scanner, built
        self.cloud: Any = None

    def look(self, t: float, pose: np.ndarray) -> None:
        world = [ob for t0, ob in self.built if t0 <= t]
        if not world:
            self.cloud = None
            return
        scan = self.scanner.scan(pose, world, t)
        self.cloud = scan.as_point_cloud() if len(scan.points) else None

    def __call__(self, t: float, p: np.ndarray) -> Any:
        return self.cloud


def _obstacle_argument(b: BuiltRun, scn: S.Scenario) -> Any:
    """What the navigation field gets as obstacles: a set, or a callable ``(t, p)`` when
    obstacles appear during the run or are seen through the range scanner (a
    :class:`_PoseScan`)."""
    specs = b.obstacle_specs
    if not specs:
        return None
    built = [(float(o.appear_at), R.build_obstacle(o)) for o in specs]
    if scn.sensing is not None:
        sc = scn.sensing
        scanner = _obstacles.RangeScanner(n_beams=sc.n_beams, max_range=sc.max_range,
                                          fov=sc.fov, noise_std=sc.noise_std, seed=sc.seed,
                                          mount=sc.mount)
        return _PoseScan(scanner, built)
    times = sorted({t0 for t0, _ in built})
    if times == [0.0]:
        return _obstacles.ObstacleSet([ob for _, ob in built])
    sets = {t0: _obstacles.ObstacleSet([ob for t1, ob in built if t1 <= t0]) for t0 in times}
    tarr = np.array(times)

    def appearing(t: float, p: np.ndarray) -> Any:
        i = int(np.searchsorted(tarr, t, side="right")) - 1
        return sets[float(tarr[i])] if i >= 0 else None

    return appearing


def make_policy(b: BuiltRun, scn: S.Scenario, x0: np.ndarray) -> tuple[Callable[..., Any], Any]:
    """The policy of a run for one start (with the navigation field when it avoids obstacles).

    Parameters
    ----------
    b : BuiltRun
        The run.
    scn : Scenario
        Its scenario (the range scanner, when obstacles are sensed).
    x0 : numpy.ndarray
        The initial state.

    Returns
    -------
    tuple
        ``(policy, memory0)`` for :func:`vfnav.sim.simulate`.
    """
    rc = b.config
    p0 = np.asarray(b.model.position(x0), dtype=np.float64)
    fld = b.field
    sensor = None
    if rc.field.avoidance is not None and b.obstacle_specs:
        obstacles = _obstacle_argument(b, scn)
        sensor = obstacles if isinstance(obstacles, _PoseScan) else None
        fld, _ = R.build_field(rc.field, b.curve, obstacles)
    pol = R.build_policy(rc.controller, rc.robot, fld, rc.field, b.curve, p0)
    if sensor is None:
        return pol.policy, pol.memory0
    inner = pol.policy

    def scanning(t: float, x: np.ndarray, memory: Any) -> Any:
        sensor.look(t, x[:3])            # a ground robot's state is its pose (x, y, psi)
        return inner(t, x, memory)

    return scanning, pol.memory0
