"""The manipulator showcase of Section 5.3.3: a tool circle followed through joint space.

The tool of a 6-DOF arm (the KUKA KR5 arc model of :meth:`vfnav.kinematics.SerialArm.kr5`)
must draw a circle in a plane orthogonal to the ground with its z axis along the plane's
normal ("welding a circular shape in a plane surface or drawing a circle on a whiteboard").
The pipeline of the thesis, with each step a plain function call:

1. :func:`vfnav.kinematics.joint_space_circle` turns the tool circle into samples of a closed
   joint-space curve by seeded inverse kinematics (continuity and closure on the torus
   checked there);
2. :func:`joint_torus_curve` wraps the samples as a closed curve in ``R^6``
   (:meth:`vfnav.curves.Spline.through` by default, or a
   :meth:`vfnav.curves.Polyline.from_points`) inside :class:`vfnav.curves.Torus` with periods
   ``2 pi``, so that distances are those of Appendix B (B.4);
3. a :class:`vfnav.VectorField` on that torus curve (speed in rad/s, ``atan`` gain) is
   followed from the stretched-out, singular pose ``q = 0`` by
   :class:`vfnav.control.JointVelocity` on :class:`vfnav.sim.JointArm` (joint velocities
   integrated exactly; the thesis' CoppeliaSim torque loop is not modelled);
4. forward kinematics of the same arm model gives the tool path, its distance to the circle
   (:func:`circle_position_error`) and the angle of the tool axis to the normal
   (:func:`tool_axis_error`).

:func:`run_arm_showcase` does all four and returns an :class:`ArmShowcaseResult` with the data
of Figures 5.29 (tool path in 3D) and 5.30 (``D`` in joint space over time); figures are drawn
elsewhere from it. No inverse kinematics and no Jacobian inverse is used while moving: the
singular start costs nothing, as the thesis observes.

The joint curve of the KR5 closes after one lap of the circle with zero winding (see
:mod:`vfnav.kinematics.circle`), so joint angles and their copies shifted by ``2 pi`` are the
same configuration only through the torus distance: starting from ``q0 + 2 pi e_i`` gives the
same joint-space distance, the same field, and the same tool path as starting from ``q0``
(the arm converges to the copy of the curve nearest to it), where a Euclidean distance would
send the joint a whole turn back.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from types import MappingProxyType
from typing import Any

import numpy as np

from .._validation import as_nonnegative, as_points, as_positive, expected
from ..control import JointVelocity
from ..curves import Curve, Polyline, Spline, Torus
from ..field import VectorField, gains
from ..kinematics import (
    KR5_CIRCLE_CENTER,
    KR5_CIRCLE_NORMAL,
    KR5_CIRCLE_RADIUS,
    JointCurve,
    SerialArm,
    joint_space_circle,
)
from ..sim import JointArm, SimResult, simulate

__all__ = [
    "DEFAULT_SPEED",
    "DEFAULT_K_F",
    "DEFAULT_Q_DOT_MAX",
    "ArmMetrics",
    "ArmShowcaseResult",
    "circle_position_error",
    "tool_axis_error",
    "joint_torus_curve",
    "run_arm_showcase",
]

#: Field speed ``v_r`` in joint space, rad/s (norm of the joint-velocity vector). The KR5 joint
#: curve of the default circle is about 3.5 rad long, so one lap takes about 7 s and the tool
#: moves at about 0.13 m/s on the 0.15 m circle.
DEFAULT_SPEED = 0.5
#: Gain ``k_f`` of the field's ``atan`` G function, 1/rad: near the curve ``D`` decays at about
#: ``(2/pi) k_f v_r`` = 3.2 /s. With the 100 Hz hold this leaves ``D`` at about 1e-3 rad after
#: convergence (with ``k_f = 5``: about 2e-3 rad).
DEFAULT_K_F = 10.0
#: Joint-velocity limit, rad/s, every joint: a conservative bound for a KR5-sized arm (its
#: axes are rated at 2.7 rad/s and more); the field speed stays below it, so it never binds.
DEFAULT_Q_DOT_MAX = 1.0


def circle_position_error(points: Any, center: Any, radius: float, normal: Any) -> np.ndarray:
    """Exact distance of points to a circle in 3D.

    With ``e = p - c``, ``h = e . n`` (height above the plane) and ``rho = |e - h n|``
    (distance to the axis), the distance is ``sqrt(h^2 + (rho - R)^2)``.

    Parameters
    ----------
    points : array_like, shape (..., 3)
        Points, m.
    center : array_like, shape (3,)
        Circle centre, m.
    radius : float
        Circle radius, m.
    normal : array_like, shape (3,)
        Plane normal (normalized here).

    Returns
    -------
    numpy.ndarray, shape (...)
        Distance to the circle, m.
    """
    p = as_points(points, 3, "points")
    c = as_points(center, 3, "center").reshape(3)
    R = as_positive(radius, "radius")
    n = _unit(normal, "normal")
    e = p - c
    h = e @ n
    rho = np.linalg.norm(e - h[..., None] * n, axis=-1)
    return np.hypot(h, rho - R)


def tool_axis_error(axes: Any, normal: Any) -> np.ndarray:
    """Angle between tool z axes and the target direction.

    Parameters
    ----------
    axes : array_like, shape (..., 3)
        Tool z axes in the world frame (unit vectors; normalized here).
    normal : array_like, shape (3,)
        Target direction (normalized here).

    Returns
    -------
    numpy.ndarray, shape (...)
        Angle in ``[0, pi]``, rad, from ``atan2(|z x n|, z . n)`` (accurate near 0).
    """
    z = as_points(axes, 3, "axes")
    z = z / np.linalg.norm(z, axis=-1, keepdims=True)
    n = _unit(normal, "normal")
    return np.arctan2(np.linalg.norm(np.cross(z, n), axis=-1), z @ n)


def _unit(v: Any, name: str) -> np.ndarray:
    a = as_points(v, 3, name).reshape(-1)
    if a.shape != (3,):
        raise expected(name, "have shape (3,)", a.shape)
    norm = float(np.linalg.norm(a))
    if norm == 0.0:
        raise expected(name, "be a nonzero vector", a)
    return a / norm


def joint_torus_curve(joint_curve: JointCurve, kind: str = "spline") -> Torus:
    """The closed joint-space curve of a :class:`~vfnav.kinematics.JointCurve` on the torus.

    Parameters
    ----------
    joint_curve : JointCurve
        Samples of a closed joint curve (``closed`` must hold), rad.
    kind : {"spline", "polyline"}
        ``"spline"``: :meth:`vfnav.curves.Spline.through` the samples (closed, quintic, C4),
        a smooth curve; ``"polyline"``: :meth:`vfnav.curves.Polyline.from_points` (exact
        segment geometry through the same samples).

    Returns
    -------
    Torus
        ``Torus(base, joint_curve.periods)``, closed.

    Raises
    ------
    ValueError
        When the joint curve does not close on the torus.
    TypeError
        For an unknown ``kind``.
    """
    if not isinstance(joint_curve, JointCurve):
        raise TypeError(f"Expected `joint_curve` to be a vfnav.kinematics.JointCurve, got "
                        f"{type(joint_curve).__name__}")
    if not joint_curve.closed:
        raise expected("joint_curve", "close on the torus",
                       f"a closure error of {joint_curve.closure_error:.3g} rad")
    q = joint_curve.q
    if joint_curve.winding.any():
        # The samples end a whole number of turns away from their start: the curve in R^n is
        # open; its closing point is the start shifted by the winding.
        q = np.vstack([q, q[0] + joint_curve.periods * joint_curve.winding])
        closed_base = False
    else:
        closed_base = True
    if kind == "spline":
        base: Curve = Spline.through(q, closed=closed_base)
    elif kind == "polyline":
        base = Polyline.from_points(q, closed=closed_base)
    else:
        raise TypeError(f"Unknown kind {kind!r}; expected 'spline' or 'polyline'")
    return Torus(base, joint_curve.periods, closed=True)


@dataclass(frozen=True)
class ArmMetrics:
    """Errors of the showcase after convergence (samples with ``t >= t_from``).

    Attributes
    ----------
    t_from : float
        Start of the measured window, s.
    D_max : float
        Largest joint-space distance to the torus curve, rad.
    position_error_max : float
        Largest distance of the tool to the circle, m.
    position_error_rms : float
        RMS distance of the tool to the circle, m.
    orientation_error_max : float
        Largest angle between the tool z axis and the plane normal, rad.
    D0 : float
        Joint-space distance at the start, rad.
    """

    t_from: float
    D_max: float
    position_error_max: float
    position_error_rms: float
    orientation_error_max: float
    D0: float


@dataclass(frozen=True)
class ArmShowcaseResult:
    """Data of the manipulator showcase (Figures 5.29 and 5.30), logged at the control rate.

    Attributes
    ----------
    t : numpy.ndarray, shape (K,)
        Times, s.
    q : numpy.ndarray, shape (K, n_joints)
        Joint angles, rad (not wrapped).
    q_dot : numpy.ndarray, shape (K, n_joints)
        Commanded joint velocities, rad/s.
    D : numpy.ndarray, shape (K,)
        Distance to the joint-space curve on the torus (B.4), rad (Figure 5.30).
    tool_path : numpy.ndarray, shape (K, 3)
        Tool positions, m, world frame (Figure 5.29).
    tool_axis : numpy.ndarray, shape (K, 3)
        Tool z axes, world frame.
    position_error : numpy.ndarray, shape (K,)
        Distance of the tool to the target circle, m.
    orientation_error : numpy.ndarray, shape (K,)
        Angle between the tool z axis and the plane normal, rad.
    circle : numpy.ndarray, shape (M, 3)
        Points of the target circle, m (the IK samples' tool positions), for plots.
    joint_curve : JointCurve
        The IK samples of the joint curve and their diagnostics.
    curve : Torus
        The curve the field follows.
    sim : SimResult
        The raw simulation (states, commands, field signals, stop reason).
    settings : Mapping[str, Any]
        Parameters of the run.
    """

    t: np.ndarray
    q: np.ndarray
    q_dot: np.ndarray
    D: np.ndarray
    tool_path: np.ndarray
    tool_axis: np.ndarray
    position_error: np.ndarray
    orientation_error: np.ndarray
    circle: np.ndarray
    joint_curve: JointCurve
    curve: Torus
    sim: SimResult
    settings: Mapping[str, Any] = field(default_factory=dict)

    def metrics(self, t_from: float) -> ArmMetrics:
        """Errors after ``t_from``.

        Parameters
        ----------
        t_from : float
            Start of the window, s (>= 0).

        Returns
        -------
        ArmMetrics
            Maxima (and RMS of the tool position error) over ``t >= t_from``; NaN when the
            window is empty.
        """
        t0 = as_nonnegative(t_from, "t_from")
        m = self.t >= t0 - 1e-9 * max(1.0, t0)
        nan = float("nan")
        if not np.any(m):
            return ArmMetrics(t0, nan, nan, nan, nan, float(self.D[0]))
        pe = self.position_error[m]
        return ArmMetrics(
            t_from=t0, D_max=float(self.D[m].max()), position_error_max=float(pe.max()),
            position_error_rms=float(np.sqrt(np.mean(pe**2))),
            orientation_error_max=float(self.orientation_error[m].max()),
            D0=float(self.D[0]))


def run_arm_showcase(
    arm: SerialArm | None = None,
    *,
    center: Any = KR5_CIRCLE_CENTER,
    radius: float = KR5_CIRCLE_RADIUS,
    normal: Any = KR5_CIRCLE_NORMAL,
    n_samples: int = 360,
    laps: int = 1,
    roll: float | None = 0.0,
    q0: Any = None,
    speed: float = DEFAULT_SPEED,
    k_f: float = DEFAULT_K_F,
    q_dot_max: Any = DEFAULT_Q_DOT_MAX,
    duration: float = 20.0,
    dt: float = 0.01,
    kind: str = "spline",
    local_search: bool = False,
    joint_curve: JointCurve | None = None,
    progress: Callable[[float], Any] | None = None,
) -> ArmShowcaseResult:
    """Follow a tool circle through joint space with the torus field (Section 5.3.3).

    Parameters
    ----------
    arm : SerialArm, optional
        The arm; default the KUKA KR5 arc (:meth:`SerialArm.kr5`).
    center : array_like, shape (3,), optional
        Circle centre, m.
    radius : float, optional
        Circle radius, m.
    normal : array_like, shape (3,), optional
        Horizontal plane normal, the target tool z axis.
    n_samples : int, optional
        IK samples of the joint curve.
    laps : int, optional
        Turns of the circle per lap of the joint curve (see
        :func:`vfnav.kinematics.joint_space_circle`).
    roll : float or None, optional
        Tool roll about the normal, rad (None: only the tool axis is constrained).
    q0 : array_like, shape (n_joints,), optional
        Initial joint angles, rad; default zeros (the stretched-out, singular pose).
    speed : float, optional
        Field speed ``v_r``, rad/s.
    k_f : float, optional
        Gain of the ``atan`` G function, 1/rad.
    q_dot_max : float or array_like, shape (n_joints,), optional
        Joint-velocity limits, rad/s.
    duration : float, optional
        Simulated time, s.
    dt : float, optional
        Step of the simulation and of the controller, s.
    kind : {"spline", "polyline"}, optional
        How the IK samples become a curve (:func:`joint_torus_curve`).
    local_search : bool, optional
        Warm-started local closest-point search in the controller.
    joint_curve : JointCurve, optional
        Precomputed IK samples (skips step 1; ``center``, ``radius``, ``normal``,
        ``n_samples``, ``laps`` and ``roll`` are then taken from it where it has them).
    progress : callable, optional
        ``progress(fraction)`` of the simulation.

    Returns
    -------
    ArmShowcaseResult
        The run, with tool path, joint-space ``D`` and the tool errors.
    """
    arm = SerialArm.kr5() if arm is None else arm
    if not isinstance(arm, SerialArm):
        raise TypeError(f"Expected `arm` to be a vfnav.kinematics.SerialArm, got "
                        f"{type(arm).__name__}")
    if joint_curve is None:
        jc = joint_space_circle(arm, center=center, radius=radius, normal=normal,
                                n_samples=n_samples, laps=laps, roll=roll)
    elif isinstance(joint_curve, JointCurve):
        jc = joint_curve
    else:
        raise TypeError(f"Expected `joint_curve` to be a JointCurve, got "
                        f"{type(joint_curve).__name__}")
    curve = joint_torus_curve(jc, kind)
    nj = arm.n_joints
    if q0 is None:
        x0 = np.zeros(nj)
    else:
        x0 = as_points(q0, nj, "q0")
        if x0.shape != (nj,):
            raise expected("q0", f"have shape ({nj},)", x0.shape)
    vf = VectorField(curve, speed=speed, gain=gains.atan(k_f=k_f))
    ctrl = JointVelocity(vf, q_dot_max, local_search=local_search)
    model = JointArm(nj, q_dot_max)
    sim = simulate(model, ctrl.policy(), x0, duration, dt=dt, progress=progress)
    q = sim.x
    T = arm.fkine(q)
    tool = T[:, :3, 3]
    axis = T[:, :3, 2]
    settings = MappingProxyType({
        "arm": repr(arm), "center": jc.center.tolist(), "radius": jc.radius,
        "normal": jc.tool_axis.tolist(), "n_samples": int(jc.q.shape[0]), "laps": jc.laps,
        "roll": jc.roll, "q0": x0.tolist(), "speed": float(speed), "k_f": float(k_f),
        "q_dot_max": np.broadcast_to(np.asarray(q_dot_max, dtype=np.float64), (nj,)).tolist(),
        "duration": float(duration), "dt": float(dt), "kind": kind,
        "local_search": bool(local_search)})
    return ArmShowcaseResult(
        t=sim.t, q=q, q_dot=sim.u_command, D=np.asarray(sim.signals["D"], dtype=np.float64),
        tool_path=tool, tool_axis=axis,
        position_error=circle_position_error(tool, jc.center, jc.radius, jc.tool_axis),
        orientation_error=tool_axis_error(axis, jc.tool_axis),
        circle=jc.tool_positions, joint_curve=jc, curve=curve, sim=sim, settings=settings)
