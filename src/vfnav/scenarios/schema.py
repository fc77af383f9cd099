"""The scenario file format: frozen pydantic models that reject unknown keys.

A scenario file is YAML data (never code): a curve given by a named curve with numeric
parameters, points or waypoints; obstacles; a robot model; a controller and its gains; the
field and its gain function; disturbances; the initial state; duration and rates; the claim of
the thesis section as checks; outputs. :func:`vfnav.scenarios.parse` turns a mapping into a
:class:`Scenario` and reports every mistake as ``key.path: message`` (see
:class:`vfnav.scenarios.ScenarioError`).

Top-level keys
--------------
``name``, ``title``, ``thesis``, ``description``, ``curve``, ``obstacles``, ``sensing``,
``measurement``, ``gates``, ``robot``, ``field``, ``controller``, ``disturbances``, ``failures``,
``saturation``, ``initial``, ``time``, ``convergence``, ``bound``, ``runs``, ``checks``,
``outputs``, ``sweep`` (a campaign, for ``vfnav sweep``). Sections that take a ``type:`` pick
their constructor from :mod:`vfnav.scenarios.registry`.
"""

from __future__ import annotations

import math
from typing import Annotated, Any, Literal

from pydantic import BaseModel, ConfigDict, Field, StrictBool, model_validator

__all__ = [
    "Scenario", "RunCase", "CurveSpec", "GainSpec", "RobotSpec", "ControllerSpec",
    "DisturbanceSpec", "ObstacleSpec", "RotorPyRobot", "SE3Controller", "WindSpec", "FieldSpec",
    "Avoidance",
    "InitialSpec", "TimeSpec", "MeasurementSpec",
    "ConvergenceSpec", "BoundSpec", "CheckSpec", "OutputSpec", "Gate", "ScannerSpec",
    "SECTION_OVERRIDES", "ExpressionCurve", "FormulaMotion",
    "WaypointsMotion", "DEFAULT_FIGURES", "DEFAULT_CHECKS", "SweepSection",
]

_TWO_PI = 2.0 * math.pi


class _Model(BaseModel):
    """Base of every section: frozen, strict types, unknown keys rejected."""

    model_config = ConfigDict(extra="forbid", frozen=True, strict=True)


Real = Annotated[float, Field(allow_inf_nan=False)]
Pos = Annotated[float, Field(gt=0, allow_inf_nan=False)]
NonNeg = Annotated[float, Field(ge=0, allow_inf_nan=False)]
Vector = Annotated[list[Real], Field(min_length=1)]
Vector3 = Annotated[list[Real], Field(min_length=3, max_length=3)]
Interval = Annotated[list[NonNeg], Field(min_length=2, max_length=2)]
Slug = Annotated[str, Field(pattern=r"^[a-z0-9][a-z0-9_-]*$", max_length=60)]


# --------------------------------------------------------------------------- curves
class NamedCurve(_Model):
    """One of the thesis' named curves (``vfnav.curves.names()``) with numeric parameters."""

    type: Literal["named"]
    name: str
    params: dict[str, int | Real] = {}


class PointsCurve(_Model):
    """A polyline through a sequence of points (exact closest points)."""

    type: Literal["points"]
    points: Annotated[list[Vector], Field(min_length=3)]
    closed: bool = True
    densify: Pos | None = None
    smooth: Annotated[int, Field(ge=0)] = 0


class WaypointsCurve(_Model):
    """A C4 quintic (or C3 quartic) spline through waypoints (``Spline.through``), or with
    ``continuity: c1`` the thesis' racing path's kind: cubic pieces joined with continuous
    tangents only (``Spline.c1_through``; ``degree`` is then unused)."""

    type: Literal["waypoints"]
    waypoints: Annotated[list[Vector], Field(min_length=3)]
    closed: bool = True
    degree: Literal[4, 5] = 5
    continuity: Literal["smooth", "c1"] = "smooth"
    parametrization: Literal["centripetal", "chord", "uniform"] = "centripetal"


class JointCircleCurve(_Model):
    """A closed curve in joint space whose tool draws a vertical circle (Section 5.3.3).

    ``laps`` turns of the circle make one lap of the joint curve; with ``roll_turns`` the tool
    also rolls that many whole turns about its axis over the curve (the joint about the tool
    axis then winds round the torus).
    """

    type: Literal["joint_circle"]
    arm: Literal["kr5"] = "kr5"
    center: Vector3 = [0.6, 0.0, 0.5]
    radius: Pos = 0.15
    normal: Vector3 = [1.0, 0.0, 0.0]
    n_samples: Annotated[int, Field(ge=16, le=5000)] = 360
    laps: Annotated[int, Field(ge=1, le=4)] = 1
    roll: Real | None = 0.0
    roll_turns: Annotated[int, Field(ge=-4, le=4)] = 0


class ExpressionCurve(_Model):
    """A curve from one formula per coordinate in ``s`` (and ``t`` for a moving curve).

    The formulas are read by the grammar of :mod:`vfnav.curves._expression` (numbers, ``s``,
    ``t``, ``pi``, ``e``, the names of ``params``, ``+ - * / ^`` and the elementary functions),
    never executed; the interval's ends may be formulas of constants (``2*pi``).
    """

    type: Literal["expression"]
    coords: Annotated[list[str | Real], Field(min_length=2, max_length=16)]
    interval: Annotated[list[str | Real], Field(min_length=2, max_length=2)]
    closed: bool = False
    params: dict[str, Real] = {}


CurveSpec = Annotated[NamedCurve | PointsCurve | WaypointsCurve | JointCircleCurve
                      | ExpressionCurve, Field(discriminator="type")]


# ---------------------------------------------------------------------------- gains
class AtanGain(_Model):
    """``G = (2/pi) atan(k_f D)``."""

    type: Literal["atan"]
    k_f: Pos


class RationalGain(_Model):
    """``G = D / sqrt(D^2 + k_f)``."""

    type: Literal["rational"]
    k_f: Pos


class ReachGain(_Model):
    """(3.47) with ``delta_0`` (``"reach"``: the curve's own reach, computed)."""

    type: Literal["reach_quadratic"]
    delta_0: Pos | Literal["reach"] = "reach"


class SingularGain(_Model):
    """(3.45): ``G-bar(D, E)`` with ``E`` the distance to the singular set."""

    type: Literal["singular_aware"]


GainSpec = Annotated[AtanGain | RationalGain | ReachGain | SingularGain,
                     Field(discriminator="type")]


# ---------------------------------------------------------------------------- field
class Avoidance(_Model):
    """Obstacle contouring of Section 3.4 (the navigation field (3.72)).

    ``auxiliary``: the field ``A`` of (3.67) that picks the direction of contour: ``field``
    (``A = Phi``, as (3.72) prescribes), ``tangent`` (the curve's tangent at the closest point)
    or a constant vector (Fig. 3.5, top). ``commit_side``: keep the side and obstacle of a
    contour for the whole pass (default); false evaluates the thesis' (3.72) afresh at each
    step (where ``A = Phi`` can stall, see :class:`vfnav.field.NavigationField`).
    """

    lam: Pos
    D_in: Pos
    D_in0: Pos
    auxiliary: Literal["field", "tangent"] | Vector = "tangent"   # see NavigationField
    fallback_axis: Vector | None = None
    commit_side: bool = True


class FieldSpec(_Model):
    """The vector field: speed ``v_r``, gain, direction and closest-point search.

    ``stop_at_end`` (m, open curves, ``velocity`` and ``acceleration`` controllers): the run
    ends when the robot is within it of the curve's final end (``VectorField.finished``; the
    double integrator also at a speed of at most that many m/s), with the signal
    ``finished`` = 1; the metrics count such a run as completed."""

    speed: Pos
    gain: GainSpec = AtanGain(type="atan", k_f=1.0)
    reverse: bool = False
    closest: Literal["global", "local"] = "global"
    window: Pos | None = None
    avoidance: Avoidance | None = None
    stop_at_end: Pos | None = None


# ---------------------------------------------------------------------------- robots
class SingleIntegratorRobot(_Model):
    """``x' = u`` (velocity commands)."""

    type: Literal["single_integrator"]
    dim: Annotated[int, Field(ge=2, le=6)] = 2


class DoubleIntegratorRobot(_Model):
    """``x'' = u`` (acceleration commands)."""

    type: Literal["double_integrator"]
    dim: Annotated[int, Field(ge=2, le=6)] = 3


class QuadcopterRobot(_Model):
    """The quadcopter model (4.1) with thrust and body-rate inputs."""

    type: Literal["quadcopter"]
    mass: Pos
    g: NonNeg = 9.81
    drag: NonNeg = 0.0
    floor: bool = False
    floor_height: Real = 0.0


class UnicycleRobot(_Model):
    """Differential drive with a control point ``d`` ahead of the axle (2.1)."""

    type: Literal["unicycle"]
    d: Pos


class SkidSteerRobot(_Model):
    """Skid steer with the wheel map (5.9), optional slip intervals."""

    type: Literal["skid_steer"]
    d: Pos
    a: NonNeg = 0.43
    b: Pos = 0.36
    slip: list[Interval] = []


class JointArmRobot(_Model):
    """A 6-DOF arm commanded by joint velocities."""

    type: Literal["joint_arm"]
    arm: Literal["kr5"] = "kr5"
    q_dot_max: Pos | Annotated[list[Pos], Field(min_length=1)] = 2.0


class ConstantWind(_Model):
    """A steady wind, m/s, world frame (RotorPy's ``ConstantWind``)."""

    type: Literal["constant"]
    vector: Vector3


class SinusoidWind(_Model):
    """Gusts ``amplitudes sin(2 pi frequencies (t + phase))`` per axis (``SinusoidWind``)."""

    type: Literal["sinusoid"]
    amplitudes: Vector3
    frequencies: Annotated[list[Pos], Field(min_length=3, max_length=3)]
    phase: Vector3 = [0.0, 0.0, 0.0]


WindSpec = Annotated[ConstantWind | SinusoidWind, Field(discriminator="type")]


class RotorPyRobot(_Model):
    """A vehicle of the RotorPy simulator (optional extra ``rotorpy``) as a ``vfnav.sim``
    model (:class:`vfnav.adapters.rotorpy.RotorPyQuadcopter`).

    ``k_w``: body-rate gain of RotorPy's rate loop, 1/s (null: the adapter's default for the
    vehicle). ``drag``: the drag the ``quadcopter`` controller compensates (``model``: the
    still-air model of the vehicle; a number ``k_d`` in N s/m; 0 for none). ``wind``: the wind
    RotorPy blows (the controller never reads it). ``input``: ``ctbr`` (thrust and body rates,
    RotorPy's ``cmd_ctbr``: the ``quadcopter`` controller) or ``motor_speeds`` (RotorPy's
    ``cmd_motor_speeds``: the ``se3`` controller). RotorPy's rate loop runs once per
    integration step, so RotorPy scenarios set ``time.substeps: 1`` (a 10 ms step at 100 Hz).
    """

    type: Literal["rotorpy"]
    vehicle: Literal["hummingbird", "crazyflie"] = "hummingbird"
    k_w: Pos | None = None
    drag: Literal["model"] | NonNeg = "model"
    wind: WindSpec | None = None
    input: Literal["ctbr", "motor_speeds"] = "ctbr"


RobotSpec = Annotated[SingleIntegratorRobot | DoubleIntegratorRobot | QuadcopterRobot
                      | UnicycleRobot | SkidSteerRobot | JointArmRobot | RotorPyRobot,
                      Field(discriminator="type")]


# ------------------------------------------------------------------------ controllers
class VelocityController(_Model):
    """Single integrator: ``u = Phi``."""

    type: Literal["velocity"]


class AccelerationController(_Model):
    """Double integrator (4.3)."""

    type: Literal["acceleration"]
    k_v: Pos


class QuadcopterController(_Model):
    """Thrust and body rates (4.9)-(4.18)."""

    type: Literal["quadcopter"]
    k_v: Pos
    k_beta: Pos
    heading: Real | Literal["field"] = 0.0
    thrust_max: Pos | None = None
    thrust_min: NonNeg = 0.0
    rate_max: Pos | Annotated[list[Pos], Field(min_length=3, max_length=3)] | None = None


class FeedbackLinearizationController(_Model):
    """Ground robots: (2.1), and the wheel map (5.9) for a skid steer; optional limits on
    ``|v|`` (m/s), ``|omega|`` (rad/s), their accelerations (m/s^2, rad/s^2) and reversing."""

    type: Literal["feedback_linearization"]
    v_max: Pos | None = None
    omega_max: Pos | None = None
    accel_max: Pos | None = None
    alpha_max: Pos | None = None
    reverse: StrictBool = True


class JointVelocityController(_Model):
    """Arm: joint velocities ``q_dot = Phi(q)``, scaled into the limits."""

    type: Literal["joint_velocity"]


class TrajectoryTrackerController(_Model):
    """Baseline: ``u = r'(t) + k (r(t) - x)`` with a reference moving at ``speed``."""

    type: Literal["trajectory_tracker"]
    k: Pos = 1.0
    speed: Pos | None = None
    start: NonNeg = 0.0


class AugmentedController(_Model):
    """Augmented field (3.53) with the virtual parameter law (3.56)."""

    type: Literal["augmented"]
    k_s: Pos = 1.0
    s_v0: Real | Literal["closest"] = "closest"
    velocity: Literal["command", "measured", "field"] = "command"


class SE3Controller(_Model):
    """Baseline on RotorPy: RotorPy's own ``SE3Control`` (default gains) tracking the curve
    travelled at ``speed`` (default the field speed) from its point closest to the start,
    with constant ``yaw`` (rad); needs a ``rotorpy`` robot with ``input: motor_speeds``."""

    type: Literal["se3"]
    speed: Pos | None = None
    yaw: Real = 0.0


ControllerSpec = Annotated[
    VelocityController | AccelerationController | QuadcopterController
    | FeedbackLinearizationController | JointVelocityController | TrajectoryTrackerController
    | AugmentedController | SE3Controller, Field(discriminator="type")]


# ---------------------------------------------------------------------- disturbances
class RandomDisturbance(_Model):
    """Piecewise-constant random vector with norm ``<= bound``, new value every ``hold`` s."""

    type: Literal["random_bounded"]
    input: str
    bound: NonNeg
    hold: Pos = 0.1
    seed: Annotated[int, Field(ge=0)] = 0
    on_sphere: bool = False
    start: NonNeg = 0.0


class ConstantDisturbance(_Model):
    """A constant vector."""

    type: Literal["constant"]
    input: str
    vector: Vector
    start: NonNeg = 0.0


class SinusoidDisturbance(_Model):
    """``amplitude * sin(2 pi frequency t + phase)``, per component."""

    type: Literal["sinusoid"]
    input: str
    amplitude: Vector
    frequency: Pos
    phase: Real = 0.0
    start: NonNeg = 0.0


class AwayDisturbance(_Model):
    """Norm ``bound`` along ``grad D`` (pushes away from the curve): the worst case of (3.38)."""

    type: Literal["away_from_curve"]
    input: str
    bound: NonNeg
    start: NonNeg = 0.0


DisturbanceSpec = Annotated[RandomDisturbance | ConstantDisturbance | SinusoidDisturbance
                            | AwayDisturbance, Field(discriminator="type")]


# ------------------------------------------------------------------------- obstacles
class FormulaMotion(_Model):
    """An obstacle's translation over time: one formula in ``t`` (s) per coordinate, m.

    Read by the grammar of the formula curves (never executed); its exact derivative is the
    obstacle's velocity, which the field feeds forward (3.72).
    """

    type: Literal["formula"]
    coords: Annotated[list[str | Real], Field(min_length=2, max_length=3)]
    params: dict[str, Real] = {}


class WaypointsMotion(_Model):
    """An obstacle's translation through ``points`` (m) at ``times`` (s): linear in between,
    held before the first time and after the last."""

    type: Literal["waypoints"]
    times: Annotated[list[NonNeg], Field(min_length=2)]
    points: Annotated[list[Vector], Field(min_length=2)]


Motion = Annotated[FormulaMotion | WaypointsMotion, Field(discriminator="type")]


class SphereObstacle(_Model):
    """A ball (a disc in 2D: a cone seen from above); ``motion`` translates it over time."""

    type: Literal["sphere"]
    center: Vector
    radius: Pos
    appear_at: NonNeg = 0.0
    motion: Motion | None = None


class BoxObstacle(_Model):
    """An axis-aligned box; ``motion`` translates it over time."""

    type: Literal["box"]
    center: Vector
    half_extents: Vector
    appear_at: NonNeg = 0.0
    motion: Motion | None = None


class PolygonObstacle(_Model):
    """A simple planar polygon; ``motion`` translates it over time."""

    type: Literal["polygon"]
    vertices: Annotated[list[Vector], Field(min_length=3)]
    appear_at: NonNeg = 0.0
    motion: Motion | None = None


ObstacleSpec = Annotated[SphereObstacle | BoxObstacle | PolygonObstacle,
                         Field(discriminator="type")]


class ScannerSpec(_Model):
    """Obstacles seen through a simulated planar range scanner (2D only)."""

    type: Literal["range_scanner"]
    n_beams: Annotated[int, Field(ge=4, le=4096)] = 360
    max_range: Pos = 4.0
    fov: Annotated[float, Field(gt=0, le=_TWO_PI)] = _TWO_PI
    noise_std: NonNeg = 0.0
    seed: Annotated[int, Field(ge=0)] = 0
    #: Pose (x, y, yaw) of the scanner in the robot's body frame, m, m, rad.
    mount: Vector3 = [0.0, 0.0, 0.0]


class MeasurementSpec(_Model):
    """What the controller sees and when its commands arrive (the rig of Fig. 5.11).

    ``rate``: pose measurements per second (``1 / rate`` a multiple of the integration step);
    ``velocity``: ``exact``, or ``estimated`` from the pose stream by the ROS node's filter
    with ``time_constant`` s; ``delay``: transport delay of each command, s (rounded up to
    whole integration steps). The command rate is ``time.control_rate``.
    """

    rate: Annotated[float, Field(gt=0, le=100000, allow_inf_nan=False)]
    velocity: Literal["exact", "estimated"] = "exact"
    time_constant: NonNeg = 0.02
    delay: NonNeg = 0.0


class Gate(_Model):
    """A racing gate: a rectangle centred on the path (for the figures and the pass check)."""

    center: Vector3
    yaw: Real = 0.0
    width: Pos = 1.5
    height: Pos = 1.5


# --------------------------------------------------------------------- initial, time
class InitialSpec(_Model):
    """Initial state. ``position`` (or several ``positions``: one run from each)."""

    position: Vector | None = None
    positions: Annotated[list[Vector], Field(min_length=1)] | None = None
    velocity: Vector | None = None
    heading: Real = 0.0


class TimeSpec(_Model):
    """Duration, controller rate and integration substeps (``dt = 1/(rate substeps)``)."""

    duration: Pos
    control_rate: Annotated[float, Field(gt=0, le=10000, allow_inf_nan=False)] = 100.0
    substeps: Annotated[int, Field(ge=1, le=100)] = 5


class ConvergenceSpec(_Model):
    """``D`` at or below ``distance`` counts as converged (first entry, then ``settle`` s).

    ``transient``: the metrics ``*_after_transient`` are measured from this time on (never
    later than half the run; null: no such metrics).
    """

    distance: Pos | Literal["bound"] = 0.1
    settle: NonNeg = 0.0
    transient: NonNeg | None = None


class VelocityTubeBound(_Model):
    """Proposition 3 / (5.4): the tube ``G^-1(Delta_v / (v_r - v_m))``."""

    type: Literal["velocity_tube"]
    delta_v: NonNeg
    v_m: NonNeg | Literal["field"] = "field"


class QuadcopterBound(_Model):
    """Proposition 5 (4.29) from ``Delta_tau`` and ``Delta_omega``."""

    type: Literal["quadcopter"]
    delta_tau: NonNeg
    delta_omega: NonNeg
    thrust_max: Pos


BoundSpec = Annotated[VelocityTubeBound | QuadcopterBound, Field(discriminator="type")]


# ---------------------------------------------------------------------- checks, outputs
Limit = Real | str


class CheckSpec(_Model):
    """One claim: ``metric`` compared with ``max``, ``min`` or ``equals``.

    A limit that is a string names another metric (``distance_bound``) or ``RUN/metric``.
    ``min_duration``: the check applies only to runs at least that long (others skip it).
    """

    metric: str
    name: Slug | None = None
    run: str | None = None
    max: Limit | None = None
    min: Limit | None = None
    equals: bool | int | str | list[str] | None = None
    min_duration: NonNeg | None = None
    note: str = ""


#: Figure kinds a scenario may ask for, and what each shows (thesis figures in brackets).
FIGURE_KINDS: dict[str, str] = {
    "path": "curve, obstacles, gates and the trajectories (2D or 3D)",
    "snapshots": "the trajectory at several instants, the curve as it was then [5.1, 5.8, 5.19]",
    "quad_errors": "D, ||Phi - v|| and beta; thrust tau and body rates omega [5.2]",
    "distance": "D over time with its ultimate bound [5.6, 5.13, 5.24, 5.30]",
    "distance_comparison": "D over time of every run on the same axes (follower solid, "
                           "baseline dashed), linear and log",
    "obstacle_distance": "D and D_o with D_in0 and lambda [5.4]",
    "velocity": "field Phi (red) against executed velocity v (blue), per component "
                "[5.7, 5.10, 5.15]",
    "feedforward": "D with its bound; ||Phi_T|| under v_m [5.9]",
    "attitude": "roll, pitch, yaw: reference from R_r (red) and executed (blue) [5.16]",
    "controls": "omega and tau: commanded (red) and applied (blue) [5.17]",
    "controls_comparison": "omega and tau as commanded, every run on the same axes [5.17]",
    "augmented": "D (global) and D_v (the field's own distance) over time [5.20, 5.22]",
    "comparison": "path follower against trajectory tracker, per case [2.2]",
    "field_regions": "per run, the navigation field's arrows over the regions of (3.72): "
                     "Phi (blue), the blend (green), Psi (yellow); speed over time [3.5, 3.6]",
    "tool_path": "path of the arm's tool and its target circle [5.29]",
    "field_grid": "field arrows, singular set (green) and trajectories per curve; distances "
                  "[3.2, 5.18]",
}


#: Figures of a scenario that lists none, by robot type.
DEFAULT_FIGURES: dict[str, tuple[str, ...]] = {
    "single_integrator": ("path", "distance"),
    "double_integrator": ("path", "distance", "velocity"),
    "quadcopter": ("path", "quad_errors", "distance", "velocity"),
    "rotorpy": ("path", "distance_comparison", "quad_errors"),
    "unicycle": ("path", "distance"),
    "skid_steer": ("path", "distance"),
    "joint_arm": ("tool_path", "distance"),
}
#: Checks of a scenario that lists none: the run stays finite and reaches its end.
DEFAULT_CHECKS: tuple[dict[str, Any], ...] = (
    {"metric": "finite", "equals": True, "note": "default check: no NaN or infinity"},
    {"metric": "finished", "equals": True, "note": "default check: the run did not diverge"},
)


class OutputSpec(_Model):
    """What the run folder gets besides metrics and time series."""

    figures: list[str] = []
    animation: bool = True
    frames: Annotated[int, Field(ge=10, le=400)] = 100
    dpi: Annotated[int, Field(ge=30, le=300)] = 100
    snapshots: list[NonNeg] | None = None
    tube: bool = False
    animate_runs: list[str] | None = None


# -------------------------------------------------------------------------- sweep
class SweepSection(_Model):
    """A campaign over this scenario (``vfnav sweep``; :mod:`vfnav.scenarios.sweep`).

    ``set``: key path to its values (``"lo:hi:n"``, ``"a,b,c"`` or a list); ``draw``: key path
    to a distribution (``"box(-1,1)"``, ``"normal(0,0.1)"``, ``"choice(a,b)"``,
    ``"randint(0,9)"``); ``seeds``: runs per grid point, with seeds ``seed``, ``seed + 1``, ...;
    ``shapes``: disturbance shapes to draw. A plain ``vfnav run`` ignores this section.
    """

    set: dict[str, str | int | float | list[Any]] = {}
    draw: dict[str, str] = {}
    seeds: Annotated[int, Field(ge=1, le=1_000_000)] = 1
    seed: Annotated[int, Field(ge=0)] = 0
    shapes: list[Literal["random", "sphere", "away", "constant", "sinusoid"]] = []


# --------------------------------------------------------------------------- runs
class RunCase(_Model):
    """One case of a scenario: a label and the sections it replaces (whole sections)."""

    label: Slug
    title: str = ""
    role: Literal["follower", "baseline"] = "follower"
    group: str | None = None
    curve: CurveSpec | None = None
    field: FieldSpec | None = None
    robot: RobotSpec | None = None
    controller: ControllerSpec | None = None
    disturbances: list[DisturbanceSpec] | None = None
    failures: list[Interval] | None = None
    saturation: Pos | None = None
    initial: InitialSpec | None = None
    obstacles: list[ObstacleSpec] | None = None


#: Sections a run case may replace.
SECTION_OVERRIDES = ("curve", "field", "robot", "controller", "disturbances", "failures",
                     "saturation", "initial", "obstacles")


class Scenario(_Model):
    """A whole scenario file."""

    name: Slug
    title: str = ""
    thesis: str = ""
    description: str = ""
    curve: CurveSpec
    obstacles: list[ObstacleSpec] = []
    sensing: ScannerSpec | None = None
    measurement: MeasurementSpec | None = None
    gates: list[Gate] = []
    robot: RobotSpec
    field: FieldSpec
    controller: ControllerSpec
    disturbances: list[DisturbanceSpec] = []
    failures: list[Interval] = []
    saturation: Pos | None = None
    initial: InitialSpec
    time: TimeSpec
    convergence: ConvergenceSpec = ConvergenceSpec()
    bound: BoundSpec | None = None
    runs: list[RunCase] = []
    checks: list[CheckSpec] = []
    outputs: OutputSpec = OutputSpec()
    sweep: SweepSection | None = None

    @model_validator(mode="before")
    @classmethod
    def _default_title(cls, data: Any) -> Any:
        """A file without a ``title`` is titled by its ``name``."""
        if isinstance(data, dict) and not data.get("title") and isinstance(data.get("name"), str):
            data = {**data, "title": data["name"]}
        return data

    @model_validator(mode="after")
    def _defaults_for_the_robot(self) -> Scenario:
        """A file without figures gets :data:`DEFAULT_FIGURES` of its robot type (and the
        obstacle distance with obstacles); a file without checks gets :data:`DEFAULT_CHECKS`."""
        update: dict[str, Any] = {}
        if not self.outputs.figures:
            figs = list(DEFAULT_FIGURES[self.robot.type])
            if self.obstacles or any(r.obstacles for r in self.runs):
                figs.append("obstacle_distance")
            update["outputs"] = self.outputs.model_copy(update={"figures": figs})
        if not self.checks:
            update["checks"] = [CheckSpec(**c) for c in DEFAULT_CHECKS]
        # frozen model: set the defaults on this instance once, while it is being validated
        for key, value in update.items():
            object.__setattr__(self, key, value)
        return self

    def with_duration(self, duration: float) -> Scenario:
        """A copy with another ``time.duration`` (the ``--duration`` option).

        Parameters
        ----------
        duration : float
            New duration, s (> 0).

        Returns
        -------
        Scenario
            The same scenario, shortened or lengthened.
        """
        return self.model_copy(update={"time": self.time.model_copy(
            update={"duration": float(duration)})})


def _describe(a: Any) -> str:
    """A short reading of a type annotation, for the generated docstrings."""
    import types
    import typing

    origin, args = typing.get_origin(a), typing.get_args(a)
    if origin is typing.Annotated:
        return _describe(args[0])
    if origin is typing.Literal:
        return " or ".join(repr(x) for x in args)
    if origin in (typing.Union, types.UnionType):
        return " or ".join(_describe(x) for x in args)
    if origin is list:
        return f"list of {_describe(args[0])}"
    if origin is dict:
        return f"mapping of {_describe(args[0])} to {_describe(args[1])}"
    if a is type(None):
        return "null"
    return a.__name__ if isinstance(a, type) else str(a)


def _document(cls: type[_Model]) -> None:
    """Append the keys of a section to its docstring (numpydoc Parameters and Attributes)."""
    lines = ["", "", "    Parameters", "    ----------", "    **data",
             "        The section's keys, as written in the file (listed under Attributes).",
             "", "    Attributes", "    ----------"]
    for name, f in cls.model_fields.items():
        default = "required" if f.is_required() else f"default {f.default!r}"
        lines.append(f"    {name} : {_describe(f.annotation)[:80]}")
        lines.append(f"        Key ``{name}`` ({default}).")
    cls.__doc__ = (cls.__doc__ or "").rstrip() + "\n".join(lines) + "\n"


for _cls in list(globals().values()):
    if isinstance(_cls, type) and issubclass(_cls, _Model) and _cls is not _Model:
        _document(_cls)
