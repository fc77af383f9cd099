"""A ROS 1 node that drives a robot along a scenario's curve with vfnav's field and controllers.

``vfnav ros SCENARIO`` (or :func:`run_node`) builds the curve, field, robot and controller of a
scenario exactly as ``vfnav run`` does (through :mod:`vfnav.scenarios.registry`), then closes the
loop through ROS topics instead of :func:`vfnav.sim.simulate`:

- **state in**: ``nav_msgs/Odometry`` (pose in the world frame, twist in the child (body) frame
  as ROS defines it, rotated here to the world frame), or ``geometry_msgs/PoseStamped`` from
  motion capture, whose velocity the node estimates (:class:`VelocityEstimator`);
- **command out**, at the scenario's ``time.control_rate`` on ROS time (``rospy.Rate``, so
  ``use_sim_time`` works): ``geometry_msgs/Twist`` for the single integrator (linear = the
  field), the unicycle / differential drive and the skid steer (``linear.x = v``,
  ``angular.z = omega`` of the feedback linearization (2.1); the skid steer also gets its wheel
  speeds as the thesis library sends them); for a quadcopter the thesis library's
  ``geometry_msgs/Quaternion`` on ``drone/acrorate`` (``w`` = thrust in N, ``x, y, z`` = body
  rates in rad/s) and ``mavros_msgs/AttitudeTarget`` (body rates, thrust normalized by
  ``thrust_full``);
- **curves replaced at run time** from ``nav_msgs/Path``, the thesis library's
  ``distancefield/Path`` and ``distancefield/PathEq`` (a formula, parsed by vfnav's expression
  grammar, never evaluated as code); a message that does not give a valid curve is refused
  with a logged error and the previous curve is kept;
- **diagnostics** every cycle (distance, closest point, field, mode, latency) as std_msgs,
  geometry_msgs and visualization_msgs markers for RViz;
- **recording** (``record=``, ``--record FILE.mcap``): every cycle's pose, command and signals,
  the curve, the scenario and the summary to an MCAP file, through the writer and with the
  topics of ``vfnav run``'s ``run.mcap`` (:mod:`vfnav.adapters.mcap`);
- **watchdog**: when the last state is older than ``odom_timeout`` or not finite, or before any
  state arrived, the node publishes the stop output (:meth:`Navigator.stop_command`); no
  non-finite number is ever published.

Everything that does not need ROS (state from a message's numbers, commands, curve messages,
modes, the watchdog, latency statistics) is in :class:`Navigator` and the small functions
below, so it can be tested without a master.
"""

from __future__ import annotations

import json
import math
import re
import signal
import sys
import threading
import time
from collections import deque
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from scipy.spatial.transform import Rotation

__all__ = ["SUPPORTED_ROBOTS", "Topics", "default_topics", "CurveMessageError",
           "VelocityEstimator", "LatencyStats", "Navigator", "Output", "curve_from_points",
           "curve_from_path_equation", "split_equation", "run_node", "MODES"]

#: Robot types of a scenario that the node drives, and the namespace of the thesis library's
#: node for each (its topics are ``<namespace>/...``).
SUPPORTED_ROBOTS = {"single_integrator": "integrator", "unicycle": "differential",
                    "skid_steer": "skidsteer", "quadcopter": "drone"}

#: Modes published on ``vfnav/mode``: ``waiting`` (no state yet), ``stale`` (watchdog: state too
#: old or not finite, stop output), ``following`` (converging to / along the curve),
#: ``contouring`` (the navigation field contours an obstacle), ``blocked`` (the navigation
#: field is blocked, see :data:`vfnav.field.navigation.BLOCK_MARGIN`, or the field is nearly
#: zero away from the end of the curve), ``finished`` (at the final end of an open curve,
#: where the field's stop ramp brings the robot to rest: :meth:`vfnav.VectorField.finished`
#: within the scenario's convergence distance; the node publishes the stop output there).
MODES = ("waiting", "stale", "following", "contouring", "blocked", "finished")

#: ``||field|| < SLOW_FRACTION * v_r`` counts as stopped (for ``blocked``).
SLOW_FRACTION = 0.05
#: Settle tolerance (m) of ``finished`` (:meth:`vfnav.VectorField.finished`) when the
#: scenario's ``convergence.distance`` is not a number (``bound``).
FINISH_TOLERANCE = 0.01
#: Largest number of points accepted in a curve message (a guard against huge messages).
MAX_POINTS = 100_000
#: Largest length of a ``PathEq`` formula, characters.
MAX_EQUATION = 2_000
#: Height above the floor (m) above which a quadcopter counts as airborne for the stop output.
AIRBORNE_HEIGHT = 0.05
#: Latency samples kept for the statistics (a sliding window).
LATENCY_WINDOW = 20_000


class CurveMessageError(ValueError):
    """A curve message does not describe a valid curve (the node keeps its previous curve)."""


# ------------------------------------------------------------------------------ topics
@dataclass(frozen=True)
class Topics:
    """Topic names and frames of the node (relative names resolve in the node's namespace).

    Attributes
    ----------
    odom : str
        ``nav_msgs/Odometry`` in (when ``state_input == "odometry"``).
    pose : str
        ``geometry_msgs/PoseStamped`` in (motion capture, when ``state_input == "pose"``).
    cmd_vel : str
        ``geometry_msgs/Twist`` out (ground robots and integrators).
    wheels : str
        ``std_msgs/Float32MultiArray`` out, skid steer only: ``[v_r, v_r, v_l, v_l]``, m/s (the
        thesis library's ``wheels_speeds``).
    acrorate : str
        ``geometry_msgs/Quaternion`` out, quadcopter: ``w`` thrust (N), ``x, y, z`` body rates
        (rad/s, body frame).
    attitude_target : str
        ``mavros_msgs/AttitudeTarget`` out, quadcopter (empty: not published).
    path : str
        ``nav_msgs/Path`` in.
    df_path : str
        ``distancefield/Path`` in.
    df_path_equation : str
        ``distancefield/PathEq`` in.
    diagnostics : str
        Prefix of the diagnostics topics.
    world_frame : str
        ``frame_id`` of the published markers, points and vectors.
    body_frame : str
        ``frame_id`` of the AttitudeTarget header.
    """

    odom: str
    pose: str
    cmd_vel: str
    wheels: str
    acrorate: str
    attitude_target: str
    path: str
    df_path: str
    df_path_equation: str
    diagnostics: str = "vfnav"
    world_frame: str = "world"
    body_frame: str = "base_link"


def default_topics(robot_type: str) -> Topics:
    """The thesis library's topic names for a robot type.

    Parameters
    ----------
    robot_type : str
        A key of :data:`SUPPORTED_ROBOTS`.

    Returns
    -------
    Topics
        ``<ns>/odom``, ``<ns>/pose``, ``<ns>/cmd_vel`` (``integrator/vel`` for the integrator),
        ``skidsteer/wheels_speeds``, ``drone/acrorate``, ``mavros/setpoint_raw/attitude``,
        ``path``, ``example_path``, ``example_path_equation``.
    """
    ns = SUPPORTED_ROBOTS[robot_type]
    return Topics(odom=f"{ns}/odom", pose=f"{ns}/pose",
                  cmd_vel="integrator/vel" if ns == "integrator" else f"{ns}/cmd_vel",
                  wheels=f"{ns}/wheels_speeds", acrorate=f"{ns}/acrorate",
                  attitude_target="mavros/setpoint_raw/attitude", path="path",
                  df_path="example_path", df_path_equation="example_path_equation")


# ---------------------------------------------------------------------- state estimation
class VelocityEstimator:
    """Velocity from motion-capture positions: a backward difference, low-pass filtered.

    ``v_k = v_{k-1} + a (d_k - v_{k-1})``, ``d_k = (p_k - p_{k-1}) / (t_k - t_{k-1})``,
    ``a = 1 - exp(-(t_k - t_{k-1}) / time_constant)``. For a motion of constant acceleration
    the estimate lags the true velocity by ``dt / 2 + dt e / (1 - e)``, ``e = exp(-dt /
    time_constant)``, ``dt`` the sample period (half a period from the backward difference, the
    rest from the filter), which is about ``time_constant``: 20.1 ms with the default at 180 Hz.
    Samples whose time does not advance are ignored; a gap longer than ``reset_after``
    restarts the filter.

    Parameters
    ----------
    time_constant : float
        Filter time constant, s (>= 0; 0 keeps the raw difference). Default 0.02.
    reset_after : float
        Gap between samples, s, after which the filter restarts. Default 0.5.
    """

    def __init__(self, time_constant: float = 0.02, reset_after: float = 0.5) -> None:
        if not time_constant >= 0.0:
            raise ValueError(f"Expected `time_constant` to be >= 0, got {time_constant!r}")
        self.time_constant = float(time_constant)
        self.reset_after = float(reset_after)
        self._t: float | None = None
        self._p: np.ndarray | None = None
        self._v: np.ndarray | None = None

    def update(self, t: float, p: np.ndarray) -> np.ndarray:
        """Add a sample and return the velocity estimate.

        Parameters
        ----------
        t : float
            Sample time, s.
        p : numpy.ndarray, shape (3,)
            Position, m, world frame.

        Returns
        -------
        numpy.ndarray, shape (3,)
            Velocity estimate, m/s, world frame (zero until two samples arrived).
        """
        p = np.asarray(p, dtype=np.float64)
        if self._t is None or t - self._t > self.reset_after or self._p is None:
            self._t, self._p, self._v = t, p.copy(), np.zeros(3)
            return self._v.copy()
        dt = t - self._t
        if dt <= 0.0:
            return self._v.copy()
        d = (p - self._p) / dt
        a = 1.0 if self.time_constant == 0.0 else 1.0 - math.exp(-dt / self.time_constant)
        self._v = self._v + a * (d - self._v)
        self._t, self._p = t, p.copy()
        return self._v.copy()


class LatencyStats:
    """Latency samples (s) from a state's receipt to the publication of the command it gave.

    Parameters
    ----------
    window : int
        Samples kept (the most recent).
    """

    def __init__(self, window: int = LATENCY_WINDOW) -> None:
        self._samples: deque[float] = deque(maxlen=window)
        self.count = 0

    def add(self, seconds: float) -> None:
        """Record one latency.

        Parameters
        ----------
        seconds : float
            Latency, s.
        """
        self._samples.append(float(seconds))
        self.count += 1

    def summary(self) -> dict[str, float | int | None]:
        """Median, 95th percentile and maximum of the kept samples.

        Returns
        -------
        dict
            ``median_ms``, ``p95_ms``, ``max_ms`` (None without samples) and ``count``.
        """
        if not self._samples:
            return {"median_ms": None, "p95_ms": None, "max_ms": None, "count": 0}
        a = np.array(self._samples) * 1e3
        return {"median_ms": float(np.median(a)), "p95_ms": float(np.percentile(a, 95)),
                "max_ms": float(a.max()), "count": self.count}


# ------------------------------------------------------------------------ curve messages
def curve_from_points(points: Any, dim: int, closed: bool | None, *, densify: float | None = None,
                      smooth: int = 0) -> Any:
    """A polyline curve from the points of a path message.

    Parameters
    ----------
    points : array_like, shape (N, 3)
        Points, m, world frame (``z`` is dropped for a planar robot).
    dim : int
        Dimension of the robot's space (2 or 3).
    closed : bool or None
        Whether the path is closed; None: closed when the first and last points coincide (the
        repeated point is dropped), as a ``nav_msgs/Path`` of a loop is usually sent.
    densify : float, optional
        Largest spacing of the points, m (``Polyline.from_points``).
    smooth : int
        Moving-average window (``Polyline.from_points``).

    Returns
    -------
    vfnav.curves.Polyline
        The curve.

    Raises
    ------
    CurveMessageError
        Too few or too many points, non-finite coordinates, or a polyline the library refuses.
    """
    from .. import curves

    P = np.asarray(points, dtype=np.float64)
    if P.ndim != 2 or P.shape[1] != 3:
        raise CurveMessageError(f"Expected the path to have shape (N, 3), got {P.shape}")
    if len(P) > MAX_POINTS:
        raise CurveMessageError(f"the path has {len(P)} points, more than {MAX_POINTS}")
    if not np.all(np.isfinite(P)):
        raise CurveMessageError("the path has non-finite coordinates")
    P = P[:, :dim]
    if closed is None:
        closed = len(P) > 2 and bool(np.allclose(P[0], P[-1], rtol=0.0, atol=1e-9))
        if closed:
            P = P[:-1]
    if len(P) < (3 if closed else 2):
        raise CurveMessageError(f"the path needs at least {3 if closed else 2} points, "
                                f"got {len(P)}")
    try:
        return curves.Polyline.from_points(P, closed=bool(closed), densify=densify,
                                           smooth=smooth)
    except (TypeError, ValueError) as exc:
        raise CurveMessageError(f"the path is not a valid polyline: {exc}") from exc


def split_equation(equation: str) -> list[str]:
    """The coordinate formulas of a thesis-library ``PathEq`` equation ``"[f1, f2, f3]"``.

    The text is only split at the commas outside parentheses and brackets; nothing is
    evaluated.

    Parameters
    ----------
    equation : str
        The equation, a bracketed list of three formulas in ``u``.

    Returns
    -------
    list of str
        The three formulas, stripped.

    Raises
    ------
    CurveMessageError
        Not a bracketed list of three formulas, or longer than :data:`MAX_EQUATION`.
    """
    if not isinstance(equation, str):
        raise CurveMessageError(f"Expected `equation` to be a string, got {type(equation)}")
    if len(equation) > MAX_EQUATION:
        raise CurveMessageError(f"the equation has {len(equation)} characters, more than "
                                f"{MAX_EQUATION}")
    text = equation.strip()
    if not (text.startswith("[") and text.endswith("]")):
        raise CurveMessageError(f"Expected the equation to be a list '[x(u), y(u), z(u)]', "
                                f"got {equation[:80]!r}")
    parts, depth, cur = [], 0, []
    for ch in text[1:-1]:
        if ch in "([":
            depth += 1
        elif ch in ")]":
            depth -= 1
            if depth < 0:
                raise CurveMessageError("unbalanced brackets in the equation")
        if ch == "," and depth == 0:
            parts.append("".join(cur).strip())
            cur = []
        else:
            cur.append(ch)
    parts.append("".join(cur).strip())
    if depth != 0:
        raise CurveMessageError("unbalanced brackets in the equation")
    if len(parts) != 3 or not all(parts):
        raise CurveMessageError(f"Expected the equation to list 3 coordinates, got "
                                f"{len(parts)}")
    return parts


_U = re.compile(r"(?<![A-Za-z0-9_.])u(?![A-Za-z0-9_])")


def curve_from_path_equation(equation: str, u_i: float, u_f: float, closed: bool, dim: int
                             ) -> Any:
    """A curve from a thesis-library ``PathEq``, through vfnav's expression grammar.

    The equation ``"[x(u), y(u), z(u)]"`` is split into its coordinates, the parameter ``u`` is
    renamed ``s`` (vfnav's parameter name) and the formulas go to
    ``vfnav.curves.Expression``, which parses them with its own grammar (never ``eval``) and
    refuses anything outside it (names, attributes, calls other than its functions).

    Parameters
    ----------
    equation : str
        The equation of the message.
    u_i, u_f : float
        The parameter interval (``u_i < u_f``, finite).
    closed : bool
        ``closed_path_flag``.
    dim : int
        Dimension of the robot's space (2: the third coordinate is dropped).

    Returns
    -------
    vfnav.curves.Curve
        The curve.

    Raises
    ------
    CurveMessageError
        Malformed equation or interval, a formula the grammar refuses, or no expression
        parser in this vfnav.
    """
    coords = [_U.sub("s", c) for c in split_equation(equation)]
    a, b = float(u_i), float(u_f)
    if not (math.isfinite(a) and math.isfinite(b) and a < b):
        raise CurveMessageError(f"Expected u_i < u_f, both finite, got u_i = {u_i}, u_f = {u_f}")
    try:
        from ..curves import Expression
    except ImportError as exc:
        raise CurveMessageError("this vfnav has no expression curves (vfnav.curves.Expression)"
                                "; PathEq messages cannot be used") from exc
    try:
        return Expression(coords[:dim], interval=(a, b), closed=bool(closed))
    except (TypeError, ValueError) as exc:  # FormulaError is a ValueError
        raise CurveMessageError(f"the equation was refused: {exc}") from exc


# ---------------------------------------------------------------------------- navigator
@dataclass(frozen=True)
class Output:
    """One cycle's output (what the node publishes).

    Attributes
    ----------
    u : numpy.ndarray
        The command in the robot model's input layout (:mod:`vfnav.sim.models`).
    twist : tuple of (3,) arrays or None
        ``(linear, angular)`` of the Twist, m/s and rad/s (ground robots, integrator).
    wheels : numpy.ndarray or None
        ``[v_left, v_right]``, m/s (skid steer).
    thrust : float or None
        Thrust, N (quadcopter).
    body_rates : numpy.ndarray or None
        Body rates, rad/s, body frame (quadcopter).
    mode : str
        One of :data:`MODES`.
    distance : float
        ``D`` to the curve (NaN when unknown).
    closest : numpy.ndarray
        Closest point, m, shape (3,) (NaN when unknown).
    field : numpy.ndarray
        Field vector at the robot, m/s, shape (3,) (zero when unknown).
    """

    u: np.ndarray
    twist: tuple[np.ndarray, np.ndarray] | None
    wheels: np.ndarray | None
    thrust: float | None
    body_rates: np.ndarray | None
    mode: str
    distance: float = math.nan
    closest: np.ndarray = field(default_factory=lambda: np.full(3, np.nan))
    field: np.ndarray = field(default_factory=lambda: np.zeros(3))


def _pad3(v: np.ndarray) -> np.ndarray:
    out = np.zeros(3)
    out[: len(v)] = v[:3]
    return out


class Navigator:
    """The node's logic without ROS: scenario objects, state vectors, commands, safety.

    Parameters
    ----------
    scenario : vfnav.scenarios.Scenario
        A checked scenario (``vfnav.scenarios.load``).
    run : str, optional
        Label of the run to use (default: the first run).

    Raises
    ------
    ValueError
        For a robot type the node does not drive (naming the supported ones) or an unknown run.
    """

    def __init__(self, scenario: Any, run: str | None = None) -> None:
        from .. import obstacles as _obstacles
        from ..scenarios import expand_runs
        from ..scenarios import registry as R

        self._R = R
        runs = expand_runs(scenario)
        rc = runs[0] if run is None else next((r for r in runs if r.label == run), None)
        if rc is None:
            raise ValueError(f"Expected `run` to be one of {[r.label for r in runs]}, got "
                             f"{run!r}")
        if rc.robot.type not in SUPPORTED_ROBOTS:
            raise ValueError(f"the ROS node drives robots of type "
                             f"{', '.join(SUPPORTED_ROBOTS)}; robot.type is {rc.robot.type!r}")
        self.scenario = scenario
        self.config = rc
        self.robot = rc.robot
        self.kind = rc.robot.type
        self.control_dt = 1.0 / float(scenario.time.control_rate)
        self.model = R.build_model(rc.robot)
        self.dim = 3 if self.kind == "quadcopter" else (
            rc.robot.dim if self.kind == "single_integrator" else 2)
        specs = [o for o in rc.obstacles if o.appear_at <= 0.0]
        self._obstacles = (_obstacles.ObstacleSet([R.build_obstacle(o) for o in specs])
                           if specs else None)
        self.speed = float(rc.field.speed)
        dist = scenario.convergence.distance
        #: Settle tolerance of the ``finished`` mode, m.
        self.finish_tolerance = float(dist) if not isinstance(dist, str) else FINISH_TOLERANCE
        self.thrust_max = getattr(rc.controller, "thrust_max", None)
        self.curve: Any = None
        self.field: Any = None
        self.policy: Callable[..., Any] | None = None
        self.memory: Any = None
        self._x_start = R.initial_states(rc.initial, rc.robot, self.model)[0]
        self.set_curve(R.build_curve(rc.curve).curve)
        self.airborne = False

    # --- curves ----------------------------------------------------------------------
    def prepare_curve(self, curve: Any, x: np.ndarray | None = None
                      ) -> tuple[Any, Any, Callable[..., Any], Any]:
        """Build the field and policy of a new curve and run the policy once (so that compiled
        kernels are ready before the curve is used).

        Parameters
        ----------
        curve : vfnav.curves.Curve
            The curve (dimension :attr:`dim`).
        x : numpy.ndarray, optional
            A state in the model's layout to try the policy on (default: the scenario's start).

        Returns
        -------
        tuple
            ``(curve, field, policy, memory0)`` for :meth:`install`.

        Raises
        ------
        CurveMessageError
            Wrong dimension, or the field or controller cannot be built on it, or the first
            command is not finite.
        """
        R = self._R
        if getattr(curve, "dim", None) != self.dim:
            raise CurveMessageError(f"Expected a curve in {self.dim}D for this robot, got "
                                    f"{getattr(curve, 'dim', None)}D")
        x = self._x_start if x is None else x
        rc = self.config
        try:
            singular = None
            if rc.field.gain.type == "singular_aware":
                from ..field import VectorField

                singular = VectorField(curve, speed=self.speed).singular_set()
            fld, _ = R.build_field(rc.field, curve, self._obstacles, singular)
            pol = R.build_policy(rc.controller, rc.robot, fld, rc.field, curve,
                                 np.asarray(self.model.position(x), dtype=np.float64))
            step = pol.policy(0.0, x.copy(), pol.memory0)
        except (TypeError, ValueError, ArithmeticError) as exc:
            raise CurveMessageError(f"the field cannot be built on this curve: {exc}") from exc
        if not np.all(np.isfinite(np.asarray(step.u, dtype=np.float64))):
            raise CurveMessageError("the controller gives a non-finite command on this curve")
        return curve, fld, pol.policy, pol.memory0

    def install(self, prepared: tuple[Any, Any, Callable[..., Any], Any]) -> None:
        """Make a prepared curve the one followed (the closest-point memory restarts).

        Parameters
        ----------
        prepared : tuple
            From :meth:`prepare_curve`.
        """
        self.curve, self.field, self.policy, self.memory = prepared

    def set_curve(self, curve: Any) -> None:
        """Prepare and install a curve.

        Parameters
        ----------
        curve : vfnav.curves.Curve
            The curve.
        """
        self.install(self.prepare_curve(curve))

    # --- states ----------------------------------------------------------------------
    def state(self, p: Any, q_xyzw: Any, v_world: Any) -> np.ndarray:
        """The state vector of the robot model from a pose and a velocity.

        Parameters
        ----------
        p : array_like, shape (3,)
            Position, m, world frame (the robot's centre for ground robots).
        q_xyzw : array_like, shape (4,)
            Orientation ``R_world_body`` as a quaternion, scalar last (normalized here).
        v_world : array_like, shape (3,)
            Linear velocity, m/s, world frame.

        Returns
        -------
        numpy.ndarray
            ``p[:dim]`` (integrator), ``[x, y, yaw]`` (ground robots) or ``[p, v, R row-major]``
            (quadcopter), the layouts of :mod:`vfnav.sim.models`.

        Raises
        ------
        ValueError
            Non-finite numbers or a zero quaternion.
        """
        p = np.asarray(p, dtype=np.float64)
        q = np.asarray(q_xyzw, dtype=np.float64)
        v = np.asarray(v_world, dtype=np.float64)
        if not (np.all(np.isfinite(p)) and np.all(np.isfinite(q)) and np.all(np.isfinite(v))):
            raise ValueError("the state has non-finite numbers")
        n = float(np.linalg.norm(q))
        if not n > 1e-9:
            raise ValueError("the orientation quaternion is zero")
        q = q / n
        if self.kind == "single_integrator":
            return p[: self.dim].copy()
        if self.kind in ("unicycle", "skid_steer"):
            yaw = math.atan2(2.0 * (q[3] * q[2] + q[0] * q[1]), 1.0 - 2.0 * (q[1] ** 2 + q[2] ** 2))
            return np.array([p[0], p[1], yaw])
        R = Rotation.from_quat(q).as_matrix()
        floor = float(getattr(self.robot, "floor_height", 0.0)) if getattr(
            self.robot, "floor", False) else 0.0
        if p[2] > floor + AIRBORNE_HEIGHT:
            self.airborne = True
        return np.concatenate([p, v, R.ravel()])

    # --- commands --------------------------------------------------------------------
    def stop_command(self, mode: str) -> Output:
        """The safe output: zero velocity; for a quadcopter zero body rates with the hover
        thrust ``m g`` once it has been airborne, zero thrust before (still on the ground).

        Parameters
        ----------
        mode : str
            ``waiting``, ``stale`` or ``finished``.

        Returns
        -------
        Output
            The stop output.
        """
        z3 = np.zeros(3)
        if self.kind == "quadcopter":
            tau = float(self.model.hover_thrust) if self.airborne else 0.0
            if self.thrust_max is not None:
                tau = min(tau, float(self.thrust_max))
            return Output(u=np.array([tau, 0.0, 0.0, 0.0]), twist=None, wheels=None,
                          thrust=tau, body_rates=z3, mode=mode)
        wheels = np.zeros(2) if self.kind == "skid_steer" else None
        return Output(u=np.zeros(self.model.input_dim), twist=(z3, z3.copy()), wheels=wheels,
                      thrust=None, body_rates=None, mode=mode)

    def command(self, t: float, x: np.ndarray) -> Output:
        """One control cycle: the policy's command for state ``x`` at time ``t``.

        Parameters
        ----------
        t : float
            Time since the node started, s (ROS time).
        x : numpy.ndarray
            State in the model's layout (:meth:`state`).

        Returns
        -------
        Output
            The command and the diagnostics; the stop output (mode ``stale``) when the policy
            gives a non-finite command.
        """
        from ..sim.models import skid_steer_body_velocity

        assert self.policy is not None
        step = self.policy(t, x.copy(), self.memory)
        u = np.asarray(step.u, dtype=np.float64)
        if not np.all(np.isfinite(u)):
            return self.stop_command("stale")
        self.memory = step.memory
        sig = step.signals
        D = float(np.asarray(sig.get("D", math.nan)))
        phi = np.asarray(sig.get("Phi", np.zeros(self.dim)), dtype=np.float64)
        s = sig.get("s")
        closest = np.full(3, np.nan)
        if s is not None and np.isfinite(float(np.asarray(s))):
            closest = _pad3(np.asarray(self.curve.point(float(np.asarray(s))), dtype=np.float64))
        end = self._end_record(t, x)
        if end is not None and bool(np.all(self.field.finished(end, self.finish_tolerance, t))):
            # at the final end of an open curve: the stop output, with the cycle's diagnostics
            stop = self.stop_command("finished")
            return Output(stop.u, stop.twist, stop.wheels, stop.thrust, stop.body_rates,
                          "finished", D, closest, _pad3(phi))
        if float(np.asarray(sig.get("blocked", 0.0))) > 0.0:
            mode = "blocked"                     # the navigation field says so
        else:
            mode = self._mode(t, x, float(np.linalg.norm(phi)), end)
        z3 = np.zeros(3)
        if self.kind == "single_integrator":
            return Output(u, (_pad3(u), z3), None, None, None, mode, D, closest, _pad3(phi))
        if self.kind == "unicycle":
            return Output(u, (np.array([u[0], 0, 0]), np.array([0, 0, u[1]])), None, None, None,
                          mode, D, closest, _pad3(phi))
        if self.kind == "skid_steer":
            v, w = skid_steer_body_velocity(u, self.robot.a, self.robot.b)
            return Output(u, (np.array([v, 0, 0]), np.array([0, 0, w])), u.copy(), None, None,
                          mode, D, closest, _pad3(phi))
        return Output(u, None, None, float(u[0]), u[1:4].copy(), mode, D, closest, _pad3(phi))

    def _end_record(self, t: float, x: np.ndarray) -> Any:
        """The field's record at the robot on an open curve (for
        :meth:`vfnav.VectorField.finished` and the stop ramp), else None."""
        if self.curve.closed or getattr(self.field, "finished", None) is None:
            return None
        return self.field.evaluate(np.asarray(self.model.position(x), dtype=np.float64), t)

    def _mode(self, t: float, x: np.ndarray, phi_norm: float, end: Any) -> str:
        if phi_norm < SLOW_FRACTION * self.speed:
            if end is not None and self.field.stop_distance > 0.0 and bool(np.all(
                    self.field.finished(end, self.field.stop_distance, t))):
                return "following"     # in the stop ramp of an open curve's final end
            return "blocked"
        evaluate = getattr(self.field, "evaluate", None)
        if self._obstacles is not None and evaluate is not None:
            rec = evaluate(np.asarray(self.model.position(x), dtype=np.float64), t)
            if int(np.asarray(getattr(rec, "mode", 0))) != 0:
                return "contouring"
        return "following"

    def curve_samples(self, m: int = 400) -> np.ndarray:
        """Points along the current curve, for the RViz marker.

        Parameters
        ----------
        m : int
            Number of samples.

        Returns
        -------
        numpy.ndarray, shape (m, 3)
            Points, m, world frame.
        """
        a, b = self.curve.interval
        P = np.asarray(self.curve.point(np.linspace(a, b, m)), dtype=np.float64)
        out = np.zeros((m, 3))
        out[:, : P.shape[1]] = P[:, :3]
        return out


# ----------------------------------------------------------------------------- the node
def _finite(*arrays: Any) -> bool:
    return all(np.all(np.isfinite(np.asarray(a, dtype=np.float64))) for a in arrays
               if a is not None)


class _Node:
    """The rospy side of the node (subscribers, publishers, the loop)."""

    def __init__(self, nav: Navigator, topics: Topics, *, state_input: str, odom_timeout: float,
                 filter_tc: float, thrust_full: float | None, duration: float | None,
                 summary: str | None, record: str | None = None,
                 node_name: str = "vfnav") -> None:
        from .ros_env import import_rospy, messages

        self.rospy = rospy = import_rospy()
        self.msg = messages()
        self.nav = nav
        self.topics = topics
        self.state_input = state_input
        self.timeout = float(odom_timeout)
        self.estimator = VelocityEstimator(filter_tc)
        self.thrust_full = thrust_full
        self.duration = duration
        self.summary_path = summary
        self.latency = LatencyStats()
        self.compute = LatencyStats()
        self.lock = threading.Lock()
        self.latest: tuple[np.ndarray | None, float, float, bool] | None = None
        self.pending: tuple[Any, Any, Callable[..., Any], Any] | None = None
        self.counts = {"commands": 0, "stops": 0, "states": 0, "curves_accepted": 0,
                       "curves_rejected": 0, "nonfinite_states": 0}
        self.mode_counts: dict[str, int] = {}
        self.stop = threading.Event()
        m = self.msg
        q = 1
        self.pub_cmd = self.pub_wheels = self.pub_acro = self.pub_att = None
        if nav.kind == "quadcopter":
            self.pub_acro = rospy.Publisher(topics.acrorate, m.Quaternion, queue_size=q)
            if topics.attitude_target:
                self.pub_att = rospy.Publisher(topics.attitude_target, m.AttitudeTarget,
                                               queue_size=q)
        else:
            self.pub_cmd = rospy.Publisher(topics.cmd_vel, m.Twist, queue_size=q)
            if nav.kind == "skid_steer" and topics.wheels:
                import std_msgs.msg as sm

                self.pub_wheels = rospy.Publisher(topics.wheels, sm.Float32MultiArray,
                                                  queue_size=q)
        d = topics.diagnostics.rstrip("/")
        self.pub_D = rospy.Publisher(f"{d}/distance", m.Float64, queue_size=q)
        self.pub_mode = rospy.Publisher(f"{d}/mode", m.String, queue_size=q)
        self.pub_closest = rospy.Publisher(f"{d}/closest_point", m.PointStamped, queue_size=q)
        self.pub_field = rospy.Publisher(f"{d}/field", m.Vector3Stamped, queue_size=q)
        self.pub_markers = rospy.Publisher(f"{d}/markers", m.MarkerArray, queue_size=q)
        self.pub_latency = rospy.Publisher(f"{d}/latency", m.Float64MultiArray, queue_size=q)
        self.pub_curve = rospy.Publisher(f"{d}/curve", m.Marker, queue_size=1, latch=True)
        self.pub_status = rospy.Publisher(f"{d}/curve_status", m.String, queue_size=10,
                                          latch=True)
        if state_input == "odometry":
            rospy.Subscriber(topics.odom, m.Odometry, self._on_odometry, queue_size=1,
                             tcp_nodelay=True)
        else:
            rospy.Subscriber(topics.pose, m.PoseStamped, self._on_pose, queue_size=1,
                             tcp_nodelay=True)
        rospy.Subscriber(topics.path, m.Path, self._on_nav_path, queue_size=1)
        rospy.Subscriber(topics.df_path, m.DfPath, self._on_df_path, queue_size=1)
        rospy.Subscriber(topics.df_path_equation, m.DfPathEq, self._on_df_path_eq, queue_size=1)
        self.recorder = _Recorder(record, nav, node_name) if record else None

    # --- inputs ---------------------------------------------------------------------
    def _store(self, p: Any, q: Any, v: Any) -> None:
        t_ros = self.rospy.get_rostime().to_sec()
        t_wall = time.perf_counter()
        try:
            x = self.nav.state(p, q, v)
            ok = True
        except ValueError:
            x, ok = None, False
        with self.lock:
            self.latest = (x, t_ros, t_wall, ok)
            self.counts["states"] += 1
            if not ok:
                self.counts["nonfinite_states"] += 1

    def _on_odometry(self, msg: Any) -> None:
        po, tw = msg.pose.pose, msg.twist.twist
        p = [po.position.x, po.position.y, po.position.z]
        q = [po.orientation.x, po.orientation.y, po.orientation.z, po.orientation.w]
        v_body = np.array([tw.linear.x, tw.linear.y, tw.linear.z], dtype=np.float64)
        # the twist is in the child (body) frame: v_world = R_world_body v_body
        if _finite(q) and np.linalg.norm(q) > 1e-9:
            v = Rotation.from_quat(np.asarray(q, dtype=np.float64)).apply(v_body)
        else:
            v = np.full(3, np.nan)
        self._store(p, q, v)

    def _on_pose(self, msg: Any) -> None:
        po = msg.pose
        p = np.array([po.position.x, po.position.y, po.position.z], dtype=np.float64)
        q = [po.orientation.x, po.orientation.y, po.orientation.z, po.orientation.w]
        stamp = msg.header.stamp.to_sec()
        t = stamp if stamp > 0.0 else self.rospy.get_rostime().to_sec()
        v = self.estimator.update(t, p) if _finite(p) else np.full(3, np.nan)
        self._store(p, q, v)

    # --- curves ---------------------------------------------------------------------
    def _offer_curve(self, source: str, build: Callable[[], Any]) -> None:
        rospy = self.rospy
        try:
            with self.lock:
                latest = self.latest
            x = latest[0] if latest is not None and latest[3] else None
            prepared = self.nav.prepare_curve(build(), x)
        except (CurveMessageError, TypeError, ValueError) as exc:
            self.counts["curves_rejected"] += 1
            rospy.logerr("vfnav: %s refused, keeping the previous curve: %s", source, exc)
            self.pub_status.publish(self.msg.String(data=f"rejected {source}: {exc}"))
            return
        with self.lock:
            self.pending = prepared
        self.counts["curves_accepted"] += 1
        rospy.loginfo("vfnav: new curve from %s", source)
        self.pub_status.publish(self.msg.String(data=f"accepted {source}"))

    def _on_nav_path(self, msg: Any) -> None:
        def build() -> Any:
            P = [[ps.pose.position.x, ps.pose.position.y, ps.pose.position.z]
                 for ps in msg.poses[: MAX_POINTS + 1]]
            return curve_from_points(np.array(P, dtype=np.float64).reshape(-1, 3),
                                     self.nav.dim, None)

        self._offer_curve("nav_msgs/Path", build)

    def _on_df_path(self, msg: Any) -> None:
        def build() -> Any:
            P = [[pt.x, pt.y, pt.z] for pt in msg.path.points[: MAX_POINTS + 1]]
            # insert_n_points inserts that many points between each pair; expressed here as a
            # spacing through Polyline.from_points(densify=...); the average filter is smooth.
            P = np.array(P, dtype=np.float64).reshape(-1, 3)
            n_ins = int(msg.insert_n_points)
            if not 0 <= n_ins <= 100:
                raise CurveMessageError(f"insert_n_points must be in [0, 100], got {n_ins}")
            n_avg = int(msg.filter_path_n_average)
            if not 0 <= n_avg <= 1001:
                raise CurveMessageError(f"filter_path_n_average must be in [0, 1001], got "
                                        f"{n_avg}")
            densify = None
            if n_ins > 0 and len(P) > 1 and _finite(P):
                seg = np.linalg.norm(np.diff(P[:, : self.nav.dim], axis=0), axis=1)
                seg = seg[seg > 0]
                if len(seg):
                    densify = float(np.min(seg)) / (n_ins + 1)
            smooth = n_avg if n_avg <= 1 else (n_avg | 1)   # odd, as the thesis library forces
            return curve_from_points(P, self.nav.dim, bool(msg.closed_path_flag),
                                     densify=densify, smooth=0 if smooth <= 1 else smooth)

        self._offer_curve("distancefield/Path", build)

    def _on_df_path_eq(self, msg: Any) -> None:
        self._offer_curve("distancefield/PathEq", lambda: curve_from_path_equation(
            msg.equation, msg.u_i, msg.u_f, bool(msg.closed_path_flag), self.nav.dim))

    # --- outputs --------------------------------------------------------------------
    def _publish(self, out: Output) -> None:
        m = self.msg
        if out.twist is not None:
            lin, ang = out.twist
            tw = m.Twist()
            tw.linear.x, tw.linear.y, tw.linear.z = (float(c) for c in lin)
            tw.angular.x, tw.angular.y, tw.angular.z = (float(c) for c in ang)
            self.pub_cmd.publish(tw)
            if self.pub_wheels is not None and out.wheels is not None:
                import std_msgs.msg as sm

                vl, vr = float(out.wheels[0]), float(out.wheels[1])
                self.pub_wheels.publish(sm.Float32MultiArray(data=[vr, vr, vl, vl]))
        else:
            qm = m.Quaternion(x=float(out.body_rates[0]), y=float(out.body_rates[1]),
                              z=float(out.body_rates[2]), w=float(out.thrust))
            self.pub_acro.publish(qm)
            if self.pub_att is not None:
                at = m.AttitudeTarget()
                at.header.stamp = self.rospy.Time.now()
                at.header.frame_id = self.topics.body_frame
                at.type_mask = m.AttitudeTarget.IGNORE_ATTITUDE
                at.orientation.w = 1.0
                at.body_rate.x, at.body_rate.y, at.body_rate.z = (float(c)
                                                                  for c in out.body_rates)
                full = self.thrust_full
                at.thrust = float(np.clip(out.thrust / full, 0.0, 1.0)) if full else 0.0
                self.pub_att.publish(at)

    def _diagnostics(self, out: Output, p: np.ndarray | None) -> None:
        m = self.msg
        rospy = self.rospy
        now = rospy.Time.now()
        frame = self.topics.world_frame
        D = out.distance if math.isfinite(out.distance) else -1.0
        self.pub_D.publish(m.Float64(data=D))
        self.pub_mode.publish(m.String(data=out.mode))
        if _finite(out.closest):
            ps = m.PointStamped()
            ps.header.stamp, ps.header.frame_id = now, frame
            ps.point.x, ps.point.y, ps.point.z = (float(c) for c in out.closest)
            self.pub_closest.publish(ps)
        vs = m.Vector3Stamped()
        vs.header.stamp, vs.header.frame_id = now, frame
        vs.vector.x, vs.vector.y, vs.vector.z = (float(c) for c in out.field)
        self.pub_field.publish(vs)
        if p is not None and _finite(out.closest, p):
            arr = m.MarkerArray()
            sphere = self._marker(0, m.Marker.SPHERE, now, (0.1, 0.9, 0.2))
            sphere.pose.position.x, sphere.pose.position.y, sphere.pose.position.z = (
                float(c) for c in out.closest)
            sphere.scale.x = sphere.scale.y = sphere.scale.z = 0.08
            arrow = self._marker(1, m.Marker.ARROW, now, (0.9, 0.2, 0.1))
            arrow.points = [m.Point(*map(float, p)), m.Point(*map(float, p + out.field))]
            arrow.scale.x, arrow.scale.y, arrow.scale.z = 0.03, 0.06, 0.08
            arr.markers = [sphere, arrow]
            self.pub_markers.publish(arr)

    def _marker(self, ident: int, kind: int, now: Any, rgb: tuple[float, float, float]) -> Any:
        mk = self.msg.Marker()
        mk.header.stamp, mk.header.frame_id = now, self.topics.world_frame
        mk.ns, mk.id, mk.type, mk.action = "vfnav", ident, kind, 0
        mk.pose.orientation.w = 1.0
        mk.color.r, mk.color.g, mk.color.b, mk.color.a = (*rgb, 1.0)
        return mk

    def _publish_curve(self) -> None:
        m = self.msg
        mk = self._marker(2, m.Marker.LINE_STRIP, self.rospy.Time.now(), (0.2, 0.4, 1.0))
        mk.scale.x = 0.02
        mk.points = [m.Point(*map(float, q)) for q in self.nav.curve_samples()]
        self.pub_curve.publish(mk)

    def _publish_latency(self) -> None:
        m = self.msg
        s, c = self.latency.summary(), self.compute.summary()
        vals = [s["median_ms"], s["p95_ms"], c["median_ms"], c["p95_ms"], float(s["count"])]
        labels = ["latency_median_ms", "latency_p95_ms", "compute_median_ms", "compute_p95_ms",
                  "count"]
        msg = m.Float64MultiArray(data=[-1.0 if v is None else float(v) for v in vals])
        msg.layout.dim = [m.MultiArrayDimension(label=lab, size=1, stride=1) for lab in labels]
        self.pub_latency.publish(msg)

    # --- loop -----------------------------------------------------------------------
    def spin(self) -> dict[str, Any]:
        try:
            summary = self._loop()
        except BaseException:
            if self.recorder is not None:
                self.recorder.abort()
            raise
        if self.recorder is not None:
            summary["record"] = {"path": self.recorder.close(summary),
                                 "cycles": self.recorder.cycles,
                                 "poses": self.recorder.poses}
            self.rospy.loginfo("vfnav: recorded %d cycles to %s", self.recorder.cycles,
                               summary["record"]["path"])
        print(f"vfnav ros: {json.dumps(summary)}", file=sys.stderr, flush=True)
        if self.summary_path:
            with open(self.summary_path, "w", encoding="utf-8") as f:
                json.dump(summary, f, indent=2)
        return summary

    def _loop(self) -> dict[str, Any]:
        rospy = self.rospy
        rec = self.recorder
        nav = self.nav
        rate = rospy.Rate(1.0 / nav.control_dt)
        t0 = rospy.get_rostime().to_sec()
        wall_end = None if self.duration is None else time.monotonic() + self.duration
        self._publish_curve()
        if rec is not None:
            rec.start(rospy.get_rostime().to_sec())
        last_latency_pub = -math.inf
        while not rospy.is_shutdown() and not self.stop.is_set():
            if wall_end is not None and time.monotonic() > wall_end:
                break
            tick = time.perf_counter()
            now = rospy.get_rostime().to_sec()
            with self.lock:
                latest, pending, self.pending = self.latest, self.pending, None
            if pending is not None:
                nav.install(pending)
                self._publish_curve()
                if rec is not None:
                    rec.curve(now)
            p = x = None
            if latest is None:
                out = nav.stop_command("waiting")
            else:
                x, t_ros, t_wall, ok = latest
                if not ok or now - t_ros > self.timeout:
                    out = nav.stop_command("stale")
                else:
                    try:
                        out = nav.command(now - t0, x)
                        p = _pad3(np.asarray(nav.model.position(x), dtype=np.float64))
                    except Exception as exc:  # noqa: BLE001 - a failing cycle stops the robot
                        rospy.logerr_throttle(1.0, f"vfnav: control cycle failed: {exc}")
                        out = nav.stop_command("stale")
            if not _finite(out.u, out.thrust, out.body_rates,
                           *(out.twist or ()), out.wheels):   # never publish NaN
                out = nav.stop_command("stale")
            self._publish(out)
            done = time.perf_counter()
            latency_s = math.nan
            if out.mode in ("waiting", "stale"):
                self.counts["stops"] += 1
            else:
                self.counts["commands"] += 1
                latency_s = done - latest[2]
                self.latency.add(latency_s)
                self.compute.add(done - tick)
            self.mode_counts[out.mode] = self.mode_counts.get(out.mode, 0) + 1
            self._diagnostics(out, p)
            if rec is not None:
                if x is not None and p is None:   # a stale state: still the last pose known
                    p = _pad3(np.asarray(nav.model.position(x), dtype=np.float64))
                rec.cycle(now, now - t0, out, x, p, latency_s)
            if now - last_latency_pub >= 1.0:
                self._publish_latency()
                last_latency_pub = now
            try:
                rate.sleep()
            except rospy.ROSTimeMovedBackwardsException:
                t0 = rospy.get_rostime().to_sec()
            except rospy.ROSInterruptException:
                break
        summary = {"latency": self.latency.summary(), "compute": self.compute.summary(),
                   "counts": dict(self.counts), "modes": dict(self.mode_counts),
                   "rate_hz": 1.0 / nav.control_dt}
        lat = summary["latency"]
        if lat["count"]:
            rospy.loginfo("vfnav: latency odometry -> command: median %.2f ms, p95 %.2f ms "
                          "(%d commands)", lat["median_ms"], lat["p95_ms"], lat["count"])
        return summary


# ----------------------------------------------------------------------------- recording
#: Control cycles buffered before the recorder hands them to its writer thread as one batch.
RECORD_CHUNK = 50
#: Python's thread switch interval (s) while the node records: the writer thread's Python
#: (message encoding) holds the GIL, and a control cycle that wakes waits for it up to this
#: long instead of the default 5 ms.
RECORD_SWITCH_INTERVAL = 2e-4


class _Recorder:
    """The node's MCAP log, through :class:`vfnav.adapters.mcap.McapLog` (the writer of
    ``vfnav run``'s ``run.mcap``), with a run log's topics and layouts under ``/<run label>``.

    The control cycle only appends a few arrays to lists and samples the field arrows' vectors
    (one batched field query, at :data:`vfnav.adapters.mcap.FIELD_RATE`); everything that
    encodes or writes messages runs on one writer thread, which owns the
    :class:`~vfnav.adapters.mcap.McapLog` until :meth:`close`: every :data:`RECORD_CHUNK`
    cycles the buffered cycles go to it as arrays (``add_poses``, ``add_signals``), and the
    trail, arrows and curves as they come. ``tf``, ``pose`` and ``state`` get a message for
    each cycle with a known state (all but the ``waiting`` ones), ``signals`` one for every
    cycle; ``trail`` and ``field`` are sampled at the run log's rates, ``curve`` at the start
    and at each curve installed from a message, ``obstacles`` at the start. Times are ROS time.
    """

    def __init__(self, path: str, nav: Navigator, node_name: str) -> None:
        import queue

        from . import mcap as M

        self.M = M
        self.nav = nav
        self.log = M.McapLog(path)
        self.ns = M.topic_namespace(nav.config.label)
        self.node_name = node_name
        self._cycles = self._new_cycles()
        self._states = self._new_states()
        self._trail: list[np.ndarray] = []
        self._trail_step, self._trail_seen = 1, 0
        self._fields: dict[str, dict[str, str]] = {}
        self._next_trail = self._next_field = -math.inf
        self._spacing = 0.1
        self.cycles = self.poses = 0
        self._t_last = 0.0
        self._jobs: queue.SimpleQueue[Any] = queue.SimpleQueue()
        self._error: BaseException | None = None
        self._thread: threading.Thread | None = None
        self._switch: float | None = None

    @staticmethod
    def _new_cycles() -> dict[str, list[Any]]:
        return {k: [] for k in ("t", "D", "closest", "field", "mode", "latency", "u")}

    @staticmethod
    def _new_states() -> dict[str, list[Any]]:
        return {k: [] for k in ("t", "x", "position", "u", "D")}

    # --- the writer thread ----------------------------------------------------------
    def _work(self) -> None:
        while True:
            job = self._jobs.get()
            if job is None:
                return
            if self._error is None:
                try:
                    job()
                except BaseException as exc:  # noqa: BLE001 - reported by close()
                    self._error = exc

    def _submit(self, job: Callable[[], None]) -> None:
        if self._thread is None:
            job()
        else:
            self._jobs.put(job)

    def _join(self) -> None:
        if self._thread is not None:
            self._jobs.put(None)
            self._thread.join()
            self._thread = None
        if self._switch is not None:
            sys.setswitchinterval(self._switch)
            self._switch = None

    # --- what the node calls ----------------------------------------------------------
    def start(self, now: float) -> None:
        """Curve, obstacles and the scenario at the node's start; starts the writer thread."""
        import yaml

        from ..scenarios import registry as R

        nav = self.nav
        self._t_last = now
        self._switch = sys.getswitchinterval()
        sys.setswitchinterval(min(self._switch, RECORD_SWITCH_INTERVAL))
        self._thread = threading.Thread(target=self._work, name="vfnav-record", daemon=True)
        self._thread.start()
        self.curve(now)
        obs = [R.obstacle_geometry(o) for o in nav.config.obstacles if o.appear_at <= 0.0]
        text = yaml.safe_dump(nav.scenario.model_dump(mode="json", exclude_none=True),
                              sort_keys=False)

        def job() -> None:
            self.log.add_obstacles(self.ns, now, obs)   # an empty set too, as a run's log
            self.log.add_attachment("scenario.yaml", text, "application/yaml", t=now)

        self._submit(job)

    def curve(self, now: float) -> None:
        """The curve now followed (at the start, and when a message replaced it)."""
        pts = self.nav.curve_samples(self.M.CURVE_POINTS)
        self._spacing = float(np.max(np.ptp(pts, axis=0))) / 12 or 0.1
        t = max(now, self._t_last)
        pts = pts[:, : max(self.nav.dim, 2)]
        self._submit(lambda: self.log.add_curve(self.ns, t, pts))

    def cycle(self, now: float, t_node: float, out: Output, x: np.ndarray | None,
              p: np.ndarray | None, latency: float) -> None:
        """One control cycle (after its command was published)."""
        self._t_last = now
        c = self._cycles
        c["t"].append(now)
        c["D"].append(out.distance)
        c["closest"].append(out.closest)
        c["field"].append(out.field)
        c["mode"].append(MODES.index(out.mode))
        c["latency"].append(latency)
        c["u"].append(out.u)
        self.cycles += 1
        if x is not None:
            pos = np.asarray(self.nav.model.position(x), dtype=np.float64)
            s = self._states
            s["t"].append(now)
            s["x"].append(x)
            s["position"].append(pos)
            s["u"].append(out.u)
            s["D"].append(out.distance)
            self.poses += 1
            if p is not None:
                # the trail keeps every `_trail_step`-th pose, halved when it grows past twice
                # TRAIL_POINTS: bounded memory and message cost on a run of any length
                if self._trail_seen % self._trail_step == 0:
                    self._trail.append(p)
                    if len(self._trail) > 2 * self.M.TRAIL_POINTS:
                        self._trail = self._trail[::2]
                        self._trail_step *= 2
                self._trail_seen += 1
                if now >= self._next_trail:
                    self._next_trail = now + 1.0 / self.M.TRAIL_RATE
                    sel = np.arange(len(self._trail))
                    if len(sel) > self.M.TRAIL_POINTS:
                        sel = np.linspace(0, len(sel) - 1, self.M.TRAIL_POINTS).round()
                    trail = np.asarray(self._trail)[sel.astype(int)]
                    self._submit(lambda: self.log.add_path(self.ns, now, trail))
                if now >= self._next_field and self.nav.dim in (2, 3):
                    self._next_field = now + 1.0 / self.M.FIELD_RATE
                    self._arrows(now, t_node, pos)
        if self.cycles % RECORD_CHUNK == 0:
            self.flush()

    def _arrows(self, now: float, t_node: float, pos: np.ndarray) -> None:
        # the field is queried here, on the control thread (the field object is the
        # controller's, not shared with the writer); the markers are made on the writer
        dim = self.nav.dim
        side = self.M.FIELD_SIDE[dim]
        offs = (np.arange(side) - (side - 1) / 2) * self._spacing
        grid = np.stack(np.meshgrid(*[offs] * dim, indexing="ij"), axis=-1).reshape(-1, dim)
        P = pos[:dim] + grid
        try:
            V = np.asarray(self.nav.field.velocity(P, t_node), dtype=np.float64)
        except (ValueError, ArithmeticError, TypeError):   # where the field is not defined
            return
        scale = 0.8 * self._spacing

        def job() -> None:
            n = np.linalg.norm(V, axis=-1, keepdims=True)
            self.log.add_field(self.ns, now, P, scale * V / np.where(n > 0, n, 1.0))

        self._submit(job)

    def flush(self) -> None:
        """Hand the buffered cycles to the writer thread, which writes them in time order."""
        c, s = self._cycles, self._states
        self._cycles, self._states = self._new_cycles(), self._new_states()
        kind = self.nav.kind

        def job() -> None:
            if s["t"]:
                t = np.array(s["t"])
                arrays = {"x": np.array(s["x"]), "position": np.array(s["position"])}
                pq, q = self.M._pose(arrays, kind)
                self.log.add_poses(self.ns, t, pq, q)
                self._fields["state"] = self.log.add_signals(
                    self.ns, t, {**arrays, "u": np.array(s["u"]), "D": np.array(s["D"])},
                    topic="state")
            if c["t"]:
                t = np.array(c["t"])
                self._fields["signals"] = self.log.add_signals(
                    self.ns, t, {k: np.array(v, dtype=np.float64) for k, v in c.items()
                                 if k != "t"}, topic="signals")
            self.log.flush()

        self._submit(job)

    def close(self, summary: dict[str, Any]) -> str:
        """Write what is buffered, the summary and the metadata, and give the file its name."""
        from .. import __version__

        self.flush()
        self._join()               # the writer has written everything handed to it
        if self._error is not None:
            self.log.abort()
            raise RuntimeError(f"recording failed: {self._error}") from self._error
        self.log.add_attachment("summary.json", json.dumps(summary, indent=2),
                                "application/json", t=self._t_last)
        sc = self.nav.scenario
        self.log.add_metadata("vfnav", {
            "library": f"vfnav {__version__}", "source": f"ros node {self.node_name}",
            "traces": {self.nav.config.label: self.ns}, "scenario": sc.name,
            "title": getattr(sc, "title", "") or "", "robot": self.nav.kind,
            "modes": list(MODES), "fields": {f"{self.nav.config.label}/{k}": v
                                             for k, v in self._fields.items()},
            "cycles": self.cycles, "poses": self.poses})
        return str(self.log.close())

    def abort(self) -> None:
        """Discard the log (the node failed): no half-written file is left."""
        self._join()
        self.log.abort()


def run_node(scenario: Any, *, run: str | None = None, topics: dict[str, str] | None = None,
             state_input: str | None = None, odom_timeout: float | None = None,
             filter_time_constant: float | None = None, thrust_full: float | None = None,
             duration: float | None = None, summary: str | None = None,
             record: str | None = None, node_name: str = "vfnav",
             argv: Sequence[str] | None = None) -> dict[str, Any]:
    """Run the node until ROS shuts down, SIGTERM/SIGINT arrives or ``duration`` passes.

    Every option left ``None`` is read from the node's private ROS parameter of the same name
    (``~odom_timeout``, ``~topics/odom`` ...), else takes its default.

    Parameters
    ----------
    scenario : vfnav.scenarios.Scenario
        The scenario (curve, field, robot, controller, control rate).
    run : str, optional
        Run label (default: the first run).
    topics : dict of str to str, optional
        Overrides of :class:`Topics` fields (``odom``, ``cmd_vel``, ``world_frame`` ...).
    state_input : {"odometry", "pose"}, optional
        Odometry (default) or motion-capture poses with the velocity estimated.
    odom_timeout : float, optional
        Age of the last state, s, after which the stop output is published (default: 5 control
        periods, at least 0.1 s).
    filter_time_constant : float, optional
        Time constant of the velocity estimate from poses, s (default 0.02).
    thrust_full : float, optional
        Thrust (N) that ``AttitudeTarget.thrust = 1`` stands for (default: the controller's
        ``thrust_max``, else twice the hover thrust).
    duration : float, optional
        Stop after this many seconds of wall time (default: run until shut down).
    summary : str, optional
        File to write the summary (latency, counts) as JSON at exit.
    record : str, optional
        MCAP file to record the run to (``vfnav[mcap]``): every control cycle's pose, command
        and signals (D, closest point, field, mode as its index in :data:`MODES`, latency),
        the curve (again when a message replaces it), the scenario and the summary as
        attachments, with the topics and layouts of ``vfnav run``'s ``run.mcap``
        (:mod:`vfnav.adapters.mcap`). Written under a temporary name and renamed when the node
        stops; discarded if the node fails.
    node_name : str
        ROS node name.
    argv : sequence of str, optional
        ROS remapping arguments (``name:=value``).

    Returns
    -------
    dict
        The summary: ``latency`` and ``compute`` (median/p95/max ms), ``counts``, ``modes``.
    """
    from .ros_env import import_rospy

    rospy = import_rospy()
    nav = Navigator(scenario, run)
    rospy.init_node(node_name, argv=list(argv or []), anonymous=False, disable_signals=True)

    def param(name: str, value: Any, default: Any) -> Any:
        return value if value is not None else rospy.get_param(f"~{name}", default)

    base = default_topics(nav.kind)
    fields = {k: param(f"topics/{k}", (topics or {}).get(k), getattr(base, k))
              for k in Topics.__dataclass_fields__}
    tp = Topics(**fields)
    state_input = param("state_input", state_input, "odometry")
    if state_input not in ("odometry", "pose"):
        raise ValueError(f"Expected `state_input` to be 'odometry' or 'pose', got "
                         f"{state_input!r}")
    timeout = float(param("odom_timeout", odom_timeout, max(0.1, 5 * nav.control_dt)))
    tc = float(param("filter_time_constant", filter_time_constant, 0.02))
    full_default = nav.thrust_max if nav.thrust_max else (
        2.0 * nav.model.hover_thrust if nav.kind == "quadcopter" else None)
    full = param("thrust_full", thrust_full, full_default)
    node = _Node(nav, tp, state_input=state_input, odom_timeout=timeout, filter_tc=tc,
                 thrust_full=None if full is None else float(full), duration=duration,
                 summary=summary, record=record, node_name=node_name)

    def on_signal(signum: int, frame: Any) -> None:
        node.stop.set()

    old = {s: signal.signal(s, on_signal) for s in (signal.SIGTERM, signal.SIGINT)}
    rospy.loginfo("vfnav: %s on %s at %.1f Hz (%s in on %s)", nav.kind, scenario.name,
                  1.0 / nav.control_dt, state_input,
                  tp.odom if state_input == "odometry" else tp.pose)
    try:
        return node.spin()
    finally:
        for s, h in old.items():
            signal.signal(s, h)
        rospy.signal_shutdown("vfnav node done")
