"""The registry: each ``type:`` name of a scenario file maps to one constructor.

Sections and their types:

- ``curve``: ``named``, ``points``, ``waypoints``, ``joint_circle``, ``expression``
- ``field.gain``: ``atan``, ``rational``, ``reach_quadratic``, ``singular_aware``
- ``robot``: ``single_integrator``, ``double_integrator``, ``quadcopter``, ``unicycle``,
  ``skid_steer``, ``joint_arm``, ``rotorpy``
- ``controller``: ``velocity``, ``acceleration``, ``quadcopter``, ``feedback_linearization``,
  ``joint_velocity``, ``trajectory_tracker``, ``augmented``, ``se3``
- ``disturbances[]``: ``random_bounded``, ``constant``, ``sinusoid``, ``away_from_curve``
- ``obstacles[]``: ``sphere``, ``box``, ``polygon``
- ``bound``: ``velocity_tube``, ``quadcopter``

Every constructor takes the parsed section (a frozen model) and returns library objects;
nothing from the file is ever executed.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numpy as np
from scipy.spatial.transform import Rotation

from .. import bounds as _bounds
from .. import control, curves, sim
from .. import obstacles as _obstacles
from ..field import AugmentedField, NavigationField, VectorField, gains
from . import schema as S

__all__ = [
    "CURVES", "GAINS", "ROBOTS", "CONTROLLERS", "DISTURBANCES", "OBSTACLES", "BOUNDS",
    "ROBOT_INPUTS", "CONTROLLERS_FOR", "BuiltCurve", "build_curve", "build_gain",
    "build_field", "build_model", "build_disturbance", "build_obstacle", "build_policy",
    "initial_states",
]


# ----------------------------------------------------------------------------- curves
@dataclass(frozen=True)
class BuiltCurve:
    """A curve and what the figures need beside it.

    Attributes
    ----------
    curve : vfnav.curves.Curve
        The curve the field follows.
    joint_curve : Any
        For ``joint_circle``: the :class:`vfnav.kinematics.JointCurve` (tool path).
    arm : Any
        For ``joint_circle``: the :class:`vfnav.kinematics.SerialArm`.
    """

    curve: Any
    joint_curve: Any = None
    arm: Any = None


def _named_curve(spec: S.NamedCurve) -> BuiltCurve:
    return BuiltCurve(curves.named(spec.name, **spec.params))


def _points_curve(spec: S.PointsCurve) -> BuiltCurve:
    return BuiltCurve(curves.Polyline.from_points(np.array(spec.points), closed=spec.closed,
                                                  densify=spec.densify, smooth=spec.smooth))


def _waypoints_curve(spec: S.WaypointsCurve) -> BuiltCurve:
    if spec.continuity == "c1":
        return BuiltCurve(curves.Spline.c1_through(np.array(spec.waypoints), closed=spec.closed,
                                                   parametrization=spec.parametrization))
    return BuiltCurve(curves.Spline.through(np.array(spec.waypoints), closed=spec.closed,
                                            degree=spec.degree,
                                            parametrization=spec.parametrization))


def _joint_circle_curve(spec: S.JointCircleCurve) -> BuiltCurve:
    from ..kinematics import SerialArm, joint_space_circle, joint_torus_curve

    arm = SerialArm.kr5()
    jc = joint_space_circle(arm, center=spec.center, radius=spec.radius, normal=spec.normal,
                            n_samples=spec.n_samples, laps=spec.laps, roll=spec.roll,
                            roll_turns=spec.roll_turns)
    return BuiltCurve(joint_torus_curve(jc, "polyline"), joint_curve=jc, arm=arm)


def _expression_curve(spec: S.ExpressionCurve) -> BuiltCurve:
    return BuiltCurve(curves.Expression(spec.coords, interval=tuple(spec.interval),
                                        closed=spec.closed, params=spec.params))


CURVES: dict[str, Callable[[Any], BuiltCurve]] = {
    "named": _named_curve,
    "points": _points_curve,
    "expression": _expression_curve,
    "waypoints": _waypoints_curve,
    "joint_circle": _joint_circle_curve,
}


def build_curve(spec: Any) -> BuiltCurve:
    """Build the curve of a ``curve:`` section.

    Parameters
    ----------
    spec : CurveSpec
        Parsed section.

    Returns
    -------
    BuiltCurve
        The curve and its extras.
    """
    import json

    key = json.dumps(spec.model_dump(mode="json"), sort_keys=True)
    if key not in _CURVE_CACHE:
        if len(_CURVE_CACHE) >= _CURVE_CACHE_SIZE:
            _CURVE_CACHE.pop(next(iter(_CURVE_CACHE)))
        _CURVE_CACHE[key] = CURVES[spec.type](spec)
    return _CURVE_CACHE[key]


#: Curves built from identical sections are shared (building a joint-space curve solves IK).
_CURVE_CACHE: dict[str, BuiltCurve] = {}
_CURVE_CACHE_SIZE = 16


# ------------------------------------------------------------------------------ gains
GAINS: dict[str, Callable[[Any, Any], Any]] = {
    "atan": lambda spec, curve: gains.atan(spec.k_f),
    "rational": lambda spec, curve: gains.rational(spec.k_f),
    "reach_quadratic": lambda spec, curve: gains.reach_quadratic(
        curve.reach() if spec.delta_0 == "reach" else spec.delta_0),
    "singular_aware": lambda spec, curve: gains.singular_aware(),
}


def build_gain(spec: Any, curve: Any) -> Any:
    """The gain of a ``field.gain`` section.

    Parameters
    ----------
    spec : GainSpec
        Parsed section.
    curve : Curve
        The curve (for ``delta_0: reach``).

    Returns
    -------
    Gain or SingularAwareGain
        The G-type function.
    """
    return GAINS[spec.type](spec, curve)


# ------------------------------------------------------------------------------ field
def build_field(spec: S.FieldSpec, curve: Any, obstacle_set: Any = None,
                singular_set: np.ndarray | None = None) -> tuple[Any, Any]:
    """The field of a ``field:`` section, with the navigation field when it avoids obstacles.

    Parameters
    ----------
    spec : FieldSpec
        Parsed section.
    curve : Curve
        The curve.
    obstacle_set : ObstacleSet, optional
        Obstacles to contour (used when ``spec.avoidance`` is set).
    singular_set : numpy.ndarray, optional
        Samples of the singular set (gain ``singular_aware``).

    Returns
    -------
    field : Any
        ``VectorField`` or ``NavigationField``.
    base : VectorField
        The plain field to the curve.
    """
    gain = build_gain(spec.gain, curve)
    base = VectorField(curve, speed=spec.speed, gain=gain, reverse=spec.reverse,
                       singular_set=singular_set)
    if spec.avoidance is None or obstacle_set is None:
        return base, base
    a = spec.avoidance
    axis = None if a.fallback_axis is None else np.array(a.fallback_axis)
    aux: Any = a.auxiliary
    if not isinstance(aux, str):   # a constant A (Fig. 3.5, top)
        const = np.array(aux, dtype=np.float64)

        def aux(p: np.ndarray, t: float) -> np.ndarray:
            return const

    return NavigationField(base, obstacle_set, lam=a.lam, D_in=a.D_in, D_in0=a.D_in0,
                           auxiliary=aux, fallback_axis=axis, commit_side=a.commit_side), base


# ----------------------------------------------------------------------------- robots
#: For each robot type, the named inputs a disturbance may act on: channel indices of the
#: command vector, or ``"force"`` for the quadcopter's world-frame force (4.1b).
def _inputs(robot: Any) -> dict[str, Any]:
    """The inputs of a robot that a disturbance may name.

    Parameters
    ----------
    robot : RobotSpec
        The ``robot:`` section.

    Returns
    -------
    dict
        Input name to the channels of the command vector it covers (``"force"`` for the
        quadcopter's world-frame force of (4.1b)).
    """
    if robot.type == "single_integrator":
        return {"velocity": list(range(robot.dim))}
    if robot.type == "double_integrator":
        return {"acceleration": list(range(robot.dim))}
    if robot.type == "quadcopter":
        return {"thrust": [0], "body_rates": [1, 2, 3], "force": "force"}
    if robot.type in ("unicycle",):
        return {"body": [0, 1]}
    if robot.type == "skid_steer":
        return {"wheels": [0, 1]}
    if robot.type == "rotorpy":
        return {}
    return {"joints": list(range(6))}


ROBOT_INPUTS = _inputs

#: Which controllers drive which robots.
CONTROLLERS_FOR: dict[str, tuple[str, ...]] = {
    "single_integrator": ("velocity", "trajectory_tracker", "augmented"),
    "double_integrator": ("acceleration",),
    "quadcopter": ("quadcopter",),
    "unicycle": ("feedback_linearization", "trajectory_tracker"),
    "skid_steer": ("feedback_linearization", "trajectory_tracker"),
    "joint_arm": ("joint_velocity",),
    "rotorpy": ("quadcopter", "se3"),
}


def _model_single(spec: S.SingleIntegratorRobot, force: Any) -> Any:
    return sim.SingleIntegrator(spec.dim)


def _model_double(spec: S.DoubleIntegratorRobot, force: Any) -> Any:
    return sim.DoubleIntegrator(spec.dim)


def _model_quad(spec: S.QuadcopterRobot, force: Any) -> Any:
    return sim.Quadcopter(spec.mass, g=spec.g, drag=spec.drag, floor=spec.floor,
                          floor_height=spec.floor_height, force_disturbance=force)


def _model_unicycle(spec: S.UnicycleRobot, force: Any) -> Any:
    return sim.Unicycle(d=spec.d)


def _model_skid(spec: S.SkidSteerRobot, force: Any) -> Any:
    return sim.SkidSteer(a=spec.a, b=spec.b, d=spec.d,
                         slip=[tuple(iv) for iv in spec.slip])


def _model_arm(spec: S.JointArmRobot, force: Any) -> Any:
    return sim.JointArm(6, spec.q_dot_max)


def _model_rotorpy(spec: S.RotorPyRobot, force: Any) -> Any:
    from ..adapters.rotorpy import RotorPyQuadcopter

    wind = spec.wind.model_dump(mode="json") if spec.wind is not None else None
    return RotorPyQuadcopter(spec.vehicle, k_w=spec.k_w, wind=wind, input=spec.input)


ROBOTS: dict[str, Callable[[Any, Any], Any]] = {
    "single_integrator": _model_single,
    "double_integrator": _model_double,
    "quadcopter": _model_quad,
    "unicycle": _model_unicycle,
    "skid_steer": _model_skid,
    "joint_arm": _model_arm,
    "rotorpy": _model_rotorpy,
}


def build_model(spec: Any, force: Any = None) -> Any:
    """The simulation model of a ``robot:`` section.

    Parameters
    ----------
    spec : RobotSpec
        Parsed section.
    force : callable, optional
        World-frame force disturbance of the quadcopter (4.1b).

    Returns
    -------
    vfnav.sim.Model
        The model.
    """
    return ROBOTS[spec.type](spec, force)


def robot_dim(spec: Any) -> int:
    """Dimension of the space the robot's guided point lives in.

    Parameters
    ----------
    spec : RobotSpec
        Parsed section.

    Returns
    -------
    int
        2 for ground robots, 3 for the quadcopters (RotorPy's too), 6 for the arm, ``dim``
        for integrators.
    """
    if spec.type in ("single_integrator", "double_integrator"):
        return spec.dim
    return {"quadcopter": 3, "unicycle": 2, "skid_steer": 2, "joint_arm": 6,
            "rotorpy": 3}[spec.type]


# ----------------------------------------------------------------------- disturbances
def _delayed(fn: Callable[[float, np.ndarray], np.ndarray], start: float, dim: int
             ) -> Callable[[float, np.ndarray], np.ndarray]:
    if start <= 0:
        return fn
    zero = np.zeros(dim)

    def d(t: float, x: np.ndarray) -> np.ndarray:
        return fn(t, x) if t >= start else zero

    return d


class _Sinusoid:
    def __init__(self, amplitude: np.ndarray, frequency: float, phase: float) -> None:
        self.amplitude, self.w, self.phase = amplitude, 2 * math.pi * frequency, phase

    def __call__(self, t: float, x: np.ndarray) -> np.ndarray:
        return self.amplitude * math.sin(self.w * t + self.phase)


def _away(curve: Any, position: Callable[[np.ndarray], np.ndarray], bound: float
          ) -> Callable[[float, np.ndarray], np.ndarray]:
    def direction(t: float, x: np.ndarray) -> np.ndarray:
        p = np.asarray(position(x), dtype=np.float64)
        return curve.closest(p, t).vector

    return sim.WorstCase(direction, bound)


def build_disturbance(spec: Any, dim: int, curve: Any, position: Callable[[np.ndarray], Any]
                      ) -> Callable[[float, np.ndarray], np.ndarray]:
    """One disturbance of a ``disturbances:`` list, as ``d(t, x) -> (dim,)``.

    Parameters
    ----------
    spec : DisturbanceSpec
        Parsed item.
    dim : int
        Number of channels it acts on.
    curve : Curve
        The curve (for ``away_from_curve``).
    position : callable
        ``model.position`` (for ``away_from_curve``).

    Returns
    -------
    callable
        The disturbance.
    """
    if spec.type == "random_bounded":
        fn: Any = sim.RandomBounded(spec.bound, dim, seed=spec.seed, hold=spec.hold,
                                    on_sphere=spec.on_sphere)
    elif spec.type == "constant":
        fn = sim.Constant(np.array(spec.vector))
    elif spec.type == "sinusoid":
        fn = _Sinusoid(np.array(spec.amplitude), spec.frequency, spec.phase)
    else:
        fn = _away(curve, position, spec.bound)
    return _delayed(fn, spec.start, dim)


DISTURBANCES = ("random_bounded", "constant", "sinusoid", "away_from_curve")


def combine_disturbances(specs: list[Any], robot: Any, input_dim: int, curve: Any,
                         position: Callable[[np.ndarray], Any]) -> tuple[Any, Any]:
    """Input disturbance for :func:`vfnav.sim.simulate` and the quadcopter's force.

    Parameters
    ----------
    specs : list of DisturbanceSpec
        The ``disturbances:`` list (checked).
    robot : RobotSpec
        The robot (names its inputs).
    input_dim : int
        Size of the model's input.
    curve : Curve
        The curve.
    position : callable
        ``model.position``.

    Returns
    -------
    input_disturbance : callable or None
        Sum over the items acting on the command.
    force : callable or None
        Sum over the items acting on the quadcopter's force.
    """
    names = _inputs(robot)
    on_input: list[tuple[list[int], Any]] = []
    on_force: list[Any] = []
    for spec in specs:
        target = names[spec.input]
        if target == "force":
            on_force.append(build_disturbance(spec, 3, curve, lambda x: np.asarray(x)[:3]))
        else:
            on_input.append((target, build_disturbance(spec, len(target), curve, position)))

    def total_input(t: float, x: np.ndarray) -> np.ndarray:
        out = np.zeros(input_dim)
        for idx, fn in on_input:
            out[idx] += np.asarray(fn(t, x), dtype=np.float64)
        return out

    def total_force(t: float, x: np.ndarray) -> np.ndarray:
        out = np.zeros(3)
        for fn in on_force:
            out += np.asarray(fn(t, x), dtype=np.float64)
        return out

    return (total_input if on_input else None), (total_force if on_force else None)


# -------------------------------------------------------------------------- obstacles
def _sphere(spec: S.SphereObstacle) -> Any:
    return _obstacles.Sphere(np.array(spec.center), spec.radius)


def _box(spec: S.BoxObstacle) -> Any:
    return _obstacles.Box(np.array(spec.center), np.array(spec.half_extents))


def _polygon(spec: S.PolygonObstacle) -> Any:
    return _obstacles.Polygon(np.array(spec.vertices))


OBSTACLES: dict[str, Callable[[Any], Any]] = {"sphere": _sphere, "box": _box,
                                              "polygon": _polygon}


def _formula_motion(spec: S.FormulaMotion, dim: int) -> tuple[Callable, Callable]:
    from ..curves._expression import CurveFormulas

    if len(spec.coords) != dim:
        raise ValueError(f"Expected `motion.coords` to have {dim} formulas like the obstacle's "
                         f"coordinates, got {len(spec.coords)}")
    f = CurveFormulas(spec.coords, spec.params, label="coords")
    probe = f.evaluate(np.array([0.0, 1.0]), 0.5, kinds=(1,))[0]
    if np.any(probe != 0.0):
        raise ValueError("Expected `motion.coords` to be formulas in t only, got one in s")
    zero = np.zeros(1)

    def center(t: float) -> np.ndarray:
        return f.evaluate(zero, float(t), kinds=(0,))[0][0]

    def velocity(t: float) -> np.ndarray:
        return f.evaluate(zero, float(t), kinds=(4,))[0][0]

    return center, velocity


def _waypoints_motion(spec: S.WaypointsMotion, dim: int) -> tuple[Callable, Callable]:
    times = np.asarray(spec.times, dtype=np.float64)
    points = np.asarray(spec.points, dtype=np.float64)
    if points.shape != (len(times), dim):
        raise ValueError(f"Expected `motion.points` to be {len(times)} points (one per time) "
                         f"of {dim} coordinates, got shape {points.shape}")
    if np.any(np.diff(times) <= 0):
        raise ValueError(f"Expected `motion.times` to increase, got {spec.times}")
    slopes = np.diff(points, axis=0) / np.diff(times)[:, None]

    def center(t: float) -> np.ndarray:
        return np.array([np.interp(t, times, points[:, i]) for i in range(dim)])

    def velocity(t: float) -> np.ndarray:
        k = int(np.searchsorted(times, t, side="right")) - 1
        return slopes[k].copy() if 0 <= k < len(slopes) else np.zeros(dim)

    return center, velocity


def build_obstacle(spec: Any) -> Any:
    """The obstacle of one ``obstacles:`` item (a :class:`vfnav.obstacles.Moving` one when
    the item has a ``motion``: the shape as written, translated by the motion at time t).

    Parameters
    ----------
    spec : ObstacleSpec
        Parsed item.

    Returns
    -------
    vfnav.obstacles.Obstacle
        The obstacle.

    Raises
    ------
    ValueError
        For a motion that does not fit the obstacle (its message names the key).
    """
    shape = OBSTACLES[spec.type](spec)
    if spec.motion is None:
        return shape
    make = _formula_motion if spec.motion.type == "formula" else _waypoints_motion
    center, velocity = make(spec.motion, shape.dim)
    return _obstacles.Moving(shape, center, velocity)


def obstacle_geometry(spec: Any, times: Any = None) -> dict[str, Any]:
    """Plain description of an obstacle for the figures and the report.

    Parameters
    ----------
    spec : ObstacleSpec
        Parsed item.
    times : array_like, optional
        Times of the run, s: a moving obstacle is described where it is at the first, with
        the ``path`` of its centre over all of them.

    Returns
    -------
    dict
        ``kind`` and its numbers (``center``, ``radius``, ``half_extents``, ``vertices``),
        ``appear_at``; ``path`` (k, n) for a moving obstacle.
    """
    out = spec.model_dump(mode="json", exclude={"motion"})
    out["kind"] = out.pop("type")
    if spec.motion is not None:
        moving = build_obstacle(spec)
        times = np.asarray([0.0] if times is None else times, dtype=np.float64)
        shift = np.array([moving.center_position(float(t)) for t in times])
        out["path"] = (np.asarray(spec.center if spec.type != "polygon" else
                                  np.mean(spec.vertices, axis=0)) + shift).tolist()
        if spec.type == "polygon":
            out["vertices"] = (np.asarray(spec.vertices) + shift[0]).tolist()
        else:
            out["center"] = (np.asarray(spec.center) + shift[0]).tolist()
    return out


# ----------------------------------------------------------------------------- bounds
def _tube_bound(spec: S.VelocityTubeBound, ctx: dict[str, Any]) -> float:
    v_m = ctx["v_m"] if spec.v_m == "field" else spec.v_m
    gain = ctx["gain"]
    if getattr(gain, "params", {}).get("k_f") is not None and gain.name.startswith("atan"):
        return _bounds.atan_distance_bound(gain.params["k_f"], spec.delta_v, ctx["speed"], v_m)
    return _bounds.distance_bound(gain, spec.delta_v, ctx["speed"], v_m)


def _quad_bound(spec: S.QuadcopterBound, ctx: dict[str, Any]) -> float:
    c = ctx["controller"]
    return _bounds.quadcopter_distance_bound(
        ctx["gain"], ctx["speed"], c.k_v, c.k_beta, ctx["mass"], spec.thrust_max,
        spec.delta_tau, spec.delta_omega, ctx["v_m"])


BOUNDS: dict[str, Callable[[Any, dict[str, Any]], float]] = {
    "velocity_tube": _tube_bound,
    "quadcopter": _quad_bound,
}


# ------------------------------------------------------------------------ controllers
@dataclass(frozen=True)
class Policy:
    """A built controller: the policy for :func:`vfnav.sim.simulate` and its first memory.

    Attributes
    ----------
    policy : callable
        ``policy(t, x, memory) -> Step``.
    memory0 : Any
        Memory of the first call.
    """

    policy: Callable[..., Any]
    memory0: Any = None


def _search(fs: S.FieldSpec) -> dict[str, Any]:
    return {"local_search": fs.closest == "local", "window": fs.window}


def _velocity(c: Any, robot: Any, fld: Any, fs: S.FieldSpec, curve: Any, x0: Any) -> Policy:
    return Policy(control.SingleIntegrator(fld, **_search(fs)).policy(settle=fs.stop_at_end))


def _acceleration(c: Any, robot: Any, fld: Any, fs: S.FieldSpec, curve: Any, x0: Any
                  ) -> Policy:
    return Policy(control.DoubleIntegrator(fld, c.k_v, **_search(fs)).policy(
        settle=fs.stop_at_end))


def _quadcopter(c: S.QuadcopterController, robot: Any, fld: Any, fs: S.FieldSpec,
                curve: Any, x0: Any) -> Policy:
    if robot.type == "rotorpy":
        # RotorPy's vehicle: its own mass, largest thrust and (``drag: model``) the still-air
        # drag predicted from its parameters; RotorPy's gravity is 9.81 m/s^2.
        from ..adapters import rotorpy as vr

        params = vr.vehicle_params(robot.vehicle, robot.k_w)
        drag = vr.drag_model(params) if robot.drag == "model" else robot.drag
        mass, g, thrust_max = params["mass"], 9.81, vr.max_thrust(params)
    else:
        mass, g, drag, thrust_max = robot.mass, robot.g, robot.drag, c.thrust_max
    ctl = control.Quadcopter(fld, mass=mass, k_v=c.k_v, k_beta=c.k_beta, drag=drag,
                             heading=c.heading, g=g, thrust_max=thrust_max,
                             thrust_min=c.thrust_min, rate_max=c.rate_max, **_search(fs))
    return Policy(ctl.policy())


def _se3(c: S.SE3Controller, robot: S.RotorPyRobot, fld: Any, fs: S.FieldSpec, curve: Any,
         x0: Any) -> Policy:
    from ..adapters import rotorpy as vr

    traj = vr.CurveTrajectory(curve, c.speed or fs.speed, start=x0, yaw=c.yaw)
    return Policy(vr.SE3Baseline(vr.vehicle_params(robot.vehicle, robot.k_w), traj).policy())


def _feedback(c: Any, robot: Any, fld: Any, fs: S.FieldSpec, curve: Any, x0: Any) -> Policy:
    limits = {"v_max": c.v_max, "omega_max": c.omega_max, "accel_max": c.accel_max,
              "alpha_max": c.alpha_max, "reverse": c.reverse}
    if robot.type == "skid_steer":
        ctl: Any = control.SkidSteer(fld, robot.d, robot.a, robot.b, **_search(fs), **limits)
    else:
        ctl = control.DifferentialDrive(fld, robot.d, **_search(fs), **limits)
    return Policy(ctl.policy())


def _joint(c: Any, robot: S.JointArmRobot, fld: Any, fs: S.FieldSpec, curve: Any, x0: Any
           ) -> Policy:
    return Policy(control.JointVelocity(fld, robot.q_dot_max, **_search(fs)).policy())


def _tracker(c: S.TrajectoryTrackerController, robot: Any, fld: Any, fs: S.FieldSpec,
             curve: Any, x0: Any) -> Policy:
    tr = control.TrajectoryTracker(curve, speed=c.speed or fs.speed, k=c.k, start=c.start)
    if robot.type == "single_integrator":
        return Policy(tr.policy())
    if robot.type == "skid_steer":
        return Policy(tr.ground_policy(robot.d, robot.a, robot.b))
    return Policy(tr.ground_policy(robot.d))


def _augmented(c: S.AugmentedController, robot: Any, fld: Any, fs: S.FieldSpec, curve: Any,
               x0: Any) -> Policy:
    memory0 = None if c.s_v0 == "closest" else float(c.s_v0)
    af = AugmentedField(curve, fs.speed, gain=build_gain(fs.gain, curve), k_s=c.k_s,
                        reverse=fs.reverse)
    ctl = control.AugmentedSingleIntegrator(af, velocity=c.velocity)
    return Policy(ctl.policy(), memory0=memory0)


CONTROLLERS: dict[str, Callable[..., Policy]] = {
    "velocity": _velocity,
    "acceleration": _acceleration,
    "quadcopter": _quadcopter,
    "feedback_linearization": _feedback,
    "joint_velocity": _joint,
    "trajectory_tracker": _tracker,
    "augmented": _augmented,
    "se3": _se3,
}


def build_policy(controller: Any, robot: Any, fld: Any, fs: S.FieldSpec, curve: Any,
                 x0: Any) -> Policy:
    """The policy of a ``controller:`` section for a robot.

    Parameters
    ----------
    controller : ControllerSpec
        Parsed section.
    robot : RobotSpec
        Parsed section.
    fld : Any
        The field (``VectorField`` or navigation field).
    fs : FieldSpec
        The field section (closest-point search, speed).
    curve : Curve
        The curve (for the trajectory tracker).
    x0 : numpy.ndarray
        The guided point's initial position (for ``s_v(0)``).

    Returns
    -------
    Policy
        The policy and its first memory.
    """
    return CONTROLLERS[controller.type](controller, robot, fld, fs, curve, x0)


# --------------------------------------------------------------------- initial states
def initial_states(spec: S.InitialSpec, robot: Any, model: Any) -> list[np.ndarray]:
    """The initial state vectors of a run (one per start position).

    Parameters
    ----------
    spec : InitialSpec
        Parsed section (checked: dimensions match the robot).
    robot : RobotSpec
        The robot.
    model : vfnav.sim.Model
        Its model.

    Returns
    -------
    list of numpy.ndarray
        One state per start.
    """
    starts = spec.positions if spec.positions is not None else [spec.position]
    out = []
    for p in starts:
        p = np.array(p, dtype=np.float64)
        if robot.type in ("quadcopter", "rotorpy"):
            v = np.zeros(3) if spec.velocity is None else np.array(spec.velocity)
            out.append(model.make_state(p, v, Rotation.from_euler("z", spec.heading).as_matrix()))
        elif robot.type == "double_integrator":
            v = np.zeros(robot.dim) if spec.velocity is None else np.array(spec.velocity)
            out.append(np.concatenate([p, v]))
        elif robot.type in ("unicycle", "skid_steer"):
            out.append(np.array([p[0], p[1], spec.heading]))
        else:
            out.append(p)
    return out
