"""Joint-space target curve of the manipulator experiment (Rezende 2022, Section 5.3.3).

The tool of the arm draws a circle in a vertical plane (normal horizontal) with its z axis along
the plane's normal, "welding a circular shape in a plane surface or drawing a circle on a
whiteboard".  The curve ``C`` the vector field follows lives in joint space; it is computed here by
seeded inverse kinematics along the circle (continuation), each sample seeded with the previous
solution, and returned unwrapped so that consecutive samples differ by less than pi.  On the
joint torus the curve is closed when, after ``laps`` turns of the circle, every joint comes back
to its start modulo ``2 pi`` (Appendix B: ``|r_i(s_end) - r_i(0)| = 2 pi k_i``).

What this implementation observes for the KR5 with the default circle
--------------------------------------------------------------------
* ``roll`` fixed (full 6-D pose constrained, the default): continuation stays on one IK branch
  (elbow up, wrist ``q5`` between -90 and -39 degrees, far from the wrist singularity
  ``q5 = 0``), and on a fixed branch the joints are a function of the pose, so the joint curve
  closes after **one** lap of the circle (closure error about 1e-12 rad), with winding
  ``k_i = 0`` for every joint: no joint turns all the way round, each only oscillates.
* ``roll=None`` (only the tool axis constrained): for the KR5 the redundant direction is exactly
  joint 6, whose axis is the tool axis (the flange offset ``d6`` lies along it), so its column of
  the reduced Jacobian vanishes, ``q6`` stays at its seed value and the other five joints are
  again a function of the pose: the curve also closes after one lap with zero winding.

So the thesis's remark that its robot "completes 2 laps on the circle while completing only one
lap on the curve C" is not reproduced by the kinematics of this task; presumably it comes from
how the original curve was built (the thesis does not say; an IK branch change, such as a wrist
flip through ``q5 = 0``, is one way, and the continuity check here refuses it).  ``laps=2``
reproduces the remark literally: the samples then traverse the same closed joint curve twice and
``closed`` still holds, but every point is visited twice, so the closest parameter of (B.4) is
never unique along such a curve.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import ArrayLike

from vfnav._validation import as_finite_scalar, as_points, as_positive, expected
from vfnav.kinematics.serial_arm import SerialArm
from vfnav.kinematics.torus import TWO_PI, wrap_to_pi

__all__ = [
    "JointCurve",
    "joint_space_circle",
    "circle_pose",
    "circle_position_error",
    "tool_axis_error",
    "joint_torus_curve",
    "KR5_CIRCLE_CENTER",
    "KR5_CIRCLE_RADIUS",
    "KR5_CIRCLE_NORMAL",
    "DEFAULT_N_SAMPLES",
    "DEFAULT_MAX_JOINT_STEP",
    "CLOSURE_TOL",
    "HORIZONTAL_TOL",
]

#: Default circle for the KR5 (m): 0.6 m in front of the base axis, 0.5 m above the floor.
KR5_CIRCLE_CENTER: tuple[float, float, float] = (0.6, 0.0, 0.5)
#: Default circle radius (m).
KR5_CIRCLE_RADIUS: float = 0.15
#: Default plane normal (and tool z axis): horizontal, pointing away from the robot (+x).
KR5_CIRCLE_NORMAL: tuple[float, float, float] = (1.0, 0.0, 0.0)
#: Default number of samples of the joint curve.
DEFAULT_N_SAMPLES: int = 360
#: Default largest joint change allowed between consecutive samples (rad): a branch switch of
#: the inverse kinematics shows up as a jump of order 1 rad, far above this.
DEFAULT_MAX_JOINT_STEP: float = 0.25
#: A joint curve is "closed" when its end matches its start modulo 2 pi to within this (rad).
CLOSURE_TOL: float = 1e-6
#: Largest |n_z| of the unit normal still accepted as horizontal (plane orthogonal to the ground).
HORIZONTAL_TOL: float = 1e-9
#: Restarts from random configurations allowed for the first sample when no seed is given.
_FIRST_SAMPLE_RESTARTS: int = 50


@dataclass(frozen=True)
class JointCurve:
    """Samples of a joint-space curve whose tool projection is a circle.

    Attributes
    ----------
    q : numpy.ndarray, shape (n_samples, n_joints)
        Joint angles (rad) at ``s``, unwrapped: consecutive rows differ by less than pi, and
        each joint is shifted as a whole by a multiple of ``2 pi`` so that, where possible, the
        curve lies in the joint limits.  The closing sample (``s = 2 pi laps``) is not repeated.
    s : numpy.ndarray, shape (n_samples,)
        Circle angle of each sample (rad), ``2 pi laps k / n_samples``.
    tool_positions : numpy.ndarray, shape (n_samples, 3)
        Tool positions ``FK(q)`` (m), on the circle to within the IK tolerance.
    tool_axis : numpy.ndarray, shape (3,)
        Target direction of the tool z axis: the unit plane normal.
    center : numpy.ndarray, shape (3,)
        Circle centre (m).
    radius : float
        Circle radius (m).
    roll : float or None
        Tool roll about its axis (rad) used for the target orientation, ``None`` when only the
        axis was constrained.
    laps : int
        Turns of the circle covered by the samples.
    periods : numpy.ndarray, shape (n_joints,)
        Period of each joint coordinate (rad), ``2 pi`` each (revolute joints), for
        :func:`vfnav.kinematics.torus_difference`.
    winding : numpy.ndarray of int, shape (n_joints,)
        ``k_i = round((q_end_i - q_0_i) / 2 pi)``, with ``q_end`` the IK solution continued to
        ``s = 2 pi laps``: how many times joint ``i`` turns round per lap of the curve.
    closure_error : float
        ``max_i |q_end_i - q_0_i - 2 pi k_i|`` (rad).
    closed : bool
        ``closure_error <= CLOSURE_TOL``: the samples describe a closed curve on the torus.
    max_joint_step : float
        Largest ``|q_{k+1} - q_k|`` over joints and consecutive samples, the closing step
        included (rad).
    within_limits : bool
        Whether every sample lies in the arm's joint limits (True without limits).
    roll_turns : int
        Whole turns of the tool roll about its axis over the curve (0: constant roll).
    """

    q: np.ndarray
    s: np.ndarray
    tool_positions: np.ndarray
    tool_axis: np.ndarray
    center: np.ndarray
    radius: float
    roll: float | None
    laps: int
    periods: np.ndarray
    winding: np.ndarray
    closure_error: float
    closed: bool
    max_joint_step: float
    within_limits: bool
    roll_turns: int = 0


def _plane_basis(normal: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """In-plane unit vectors ``(u, w)`` with ``w = e_z`` and ``u x w = normal``."""
    w = np.array([0.0, 0.0, 1.0])
    u = np.cross(w, normal)
    return u / np.linalg.norm(u), w


def circle_pose(
    center: ArrayLike, radius: float, normal: ArrayLike, s: ArrayLike, roll: float = 0.0
) -> np.ndarray:
    """Target tool poses on a vertical circle, tool z axis along the plane normal.

    The circle is ``p(s) = center + radius (cos s u + sin s e_z)`` with ``u = e_z x n``, so it
    turns counter-clockwise about ``n`` and starts at the side ``u`` of the centre.  The tool
    rotation has columns ``x = cos(roll) e_z + sin(roll) (n x e_z)``, ``y = n x x``, ``z = n``:
    with ``roll = 0`` the tool x axis points up.

    Parameters
    ----------
    center : array_like, shape (3,)
        Circle centre (m).
    radius : float
        Circle radius (m), ``> 0``.
    normal : array_like, shape (3,)
        Plane normal, horizontal (``|n_z| <= HORIZONTAL_TOL`` once normalised), any length.
    s : array_like, shape (m,)
        Circle angles (rad).
    roll : float, optional
        Tool roll about the normal (rad).

    Returns
    -------
    numpy.ndarray, shape (m, 4, 4)
        Target tool poses in the world frame.
    """
    c, r, n = _check_circle(center, radius, normal)
    ss = _as_1d(s, "s")
    rl = as_finite_scalar(roll, "roll")
    return _circle_pose(c, r, n, ss, rl)


def _as_1d(x: ArrayLike, name: str) -> np.ndarray:
    """Check a one-dimensional finite array (internal helper, not exported)."""
    a = as_points(x, None, name)
    if a.ndim != 1:
        raise expected(name, "have shape (m,)", a.shape)
    return a


def _check_circle(
    center: ArrayLike, radius: float, normal: ArrayLike
) -> tuple[np.ndarray, float, np.ndarray]:
    c = as_points(center, 3, "center")
    if c.ndim != 1:
        raise expected("center", "have shape (3,)", c.shape)
    r = as_positive(radius, "radius")
    n = as_points(normal, 3, "normal")
    if n.ndim != 1:
        raise expected("normal", "have shape (3,)", n.shape)
    norm = float(np.linalg.norm(n))
    if norm == 0.0:
        raise expected("normal", "be a nonzero vector", n)
    n = n / norm
    if abs(n[2]) > HORIZONTAL_TOL:
        raise expected("normal", "be horizontal (plane orthogonal to the ground)", n)
    n = np.array([n[0], n[1], 0.0]) / np.hypot(n[0], n[1])
    return c, r, n


def _circle_pose(c: np.ndarray, r: float, n: np.ndarray, s: np.ndarray,
                 roll: float | np.ndarray) -> np.ndarray:
    """Poses at the angles ``s`` with the roll ``roll`` (one number, or one per angle)."""
    u, w = _plane_basis(n)
    rl = np.broadcast_to(np.asarray(roll, dtype=np.float64), s.shape)[:, None]
    x_tool = np.cos(rl) * w + np.sin(rl) * np.cross(n, w)
    y_tool = np.cross(n, x_tool)
    T = np.zeros((s.shape[0], 4, 4))
    T[:, :3, 0] = x_tool
    T[:, :3, 1] = y_tool
    T[:, :3, 2] = n
    T[:, :3, 3] = c + r * (np.cos(s)[:, None] * u + np.sin(s)[:, None] * w)
    T[:, 3, 3] = 1.0
    return T


def _check_int(x: object, name: str, minimum: int) -> int:
    if isinstance(x, bool) or not isinstance(x, (int, np.integer)) or x < minimum:
        raise expected(name, f"be an integer >= {minimum}", repr(x))
    return int(x)


def joint_space_circle(
    arm: SerialArm,
    center: ArrayLike = KR5_CIRCLE_CENTER,
    radius: float = KR5_CIRCLE_RADIUS,
    normal: ArrayLike = KR5_CIRCLE_NORMAL,
    n_samples: int = DEFAULT_N_SAMPLES,
    q_seed: ArrayLike | None = None,
    laps: int = 1,
    roll: float | None = 0.0,
    max_joint_step: float = DEFAULT_MAX_JOINT_STEP,
    roll_turns: int = 0,
) -> JointCurve:
    """Joint-space curve whose tool draws a vertical circle (Section 5.3.3).

    The circle is that of :func:`circle_pose`.  Sample ``k`` is the IK solution for the pose at
    ``s_k = 2 pi laps k / n_samples``, seeded with sample ``k - 1`` (sample 0 with ``q_seed``);
    one more solve at ``s = 2 pi laps`` measures whether the curve closes on the torus.  The
    defaults are a circle that the KR5 arc (:meth:`SerialArm.kr5`) follows well inside its
    joint limits and away from its singularities: centre 0.6 m in front of the base axis at
    0.5 m height, radius 0.15 m, tool pointing away from the robot (+x).

    Parameters
    ----------
    arm : SerialArm
        The manipulator.
    center : array_like, shape (3,), optional
        Circle centre in the world (m).
    radius : float, optional
        Circle radius (m), ``> 0``.
    normal : array_like, shape (3,), optional
        Horizontal plane normal, the target tool z axis (normalised here).
    n_samples : int, optional
        Number of samples over all ``laps``, ``>= 3``.
    q_seed : array_like, shape (n_joints,), optional
        Seed of the first IK solve (rad); it selects the IK branch.  When ``None`` the solve
        starts at ``q = 0`` with up to 50 deterministic random restarts.
    laps : int, optional
        Turns of the circle covered by the curve, ``>= 1`` (the thesis's example: 2).
    roll : float or None, optional
        Tool roll about the normal (rad), see :func:`circle_pose`; ``None`` constrains only the
        tool axis and leaves the redundant roll to the damped least-squares step.
    max_joint_step : float, optional
        Largest joint change allowed between consecutive samples (rad), ``> 0``.
    roll_turns : int, optional
        Whole turns of the tool roll over the curve (default 0): the roll at circle angle ``s``
        is ``roll + roll_turns s / laps``, so the pose comes back only after all ``laps`` and
        the joint about the tool axis winds (``winding != 0``). Needs a number ``roll``.

    Returns
    -------
    JointCurve
        The samples with their tool positions and closure diagnostics (``closed``,
        ``winding``, ``closure_error``, ``within_limits``).

    Raises
    ------
    ValueError
        For invalid arguments; when IK fails at some sample (unreachable circle); when two
        consecutive solutions differ by more than ``max_joint_step`` in some joint (a branch
        switch or a singularity: use more samples or another circle).
    """
    if not isinstance(arm, SerialArm):
        raise expected("arm", "be a SerialArm", type(arm).__name__)
    c, r, n = _check_circle(center, radius, normal)
    m = _check_int(n_samples, "n_samples", 3)
    n_laps = _check_int(laps, "laps", 1)
    step_max = as_positive(max_joint_step, "max_joint_step")
    rl = None if roll is None else as_finite_scalar(roll, "roll")
    if isinstance(roll_turns, bool) or not isinstance(roll_turns, (int, np.integer)):
        raise expected("roll_turns", "be an integer", repr(roll_turns))
    turns = int(roll_turns)
    if turns and rl is None:
        raise expected("roll", "be a number when roll_turns != 0 (the roll is constrained)",
                       None)
    nj = arm.n_joints
    if q_seed is None:
        q_prev = np.zeros(nj)
        restarts = _FIRST_SAMPLE_RESTARTS
    else:
        q_prev = as_points(q_seed, nj, "q_seed")
        if q_prev.ndim != 1:
            raise expected("q_seed", f"have shape ({nj},)", q_prev.shape)
        restarts = 0

    s = TWO_PI * n_laps * np.arange(m + 1) / m  # the last one closes the curve
    poses = _circle_pose(c, r, n, s, 0.0 if rl is None else rl + turns * s / n_laps)
    mode = "full" if rl is not None else "axis"
    q = np.empty((m + 1, nj))
    for k in range(m + 1):
        res = arm.ik(
            poses[k],
            q_prev,
            orientation=mode,
            restarts=restarts if k == 0 else 0,
            rng=0,
            respect_limits=k == 0,
        )
        if not res.success:
            raise expected(
                "center, radius and normal",
                "give a circle the arm can reach continuously",
                f"IK failure at sample {k} (s = {s[k]:.6g} rad, position error "
                f"{res.position_error:.3g} m, orientation error {res.orientation_error:.3g} rad, "
                f"{res.status.value})",
            )
        qk = res.q if k == 0 else q_prev + wrap_to_pi(res.q - q_prev)
        if k > 0:
            jump = float(np.max(np.abs(qk - q_prev)))
            if jump > step_max:
                j = int(np.argmax(np.abs(qk - q_prev)))
                raise expected(
                    "the joint curve",
                    f"be continuous (consecutive joint steps <= max_joint_step = {step_max} rad)",
                    f"a jump of {jump:.3g} rad in joint {j} between samples {k - 1} and {k} "
                    "(IK branch switch or singularity: raise n_samples or change the circle)",
                )
        q[k] = qk
        q_prev = qk

    q_end = q[m]
    q = q[:m]
    offset = q_end - q[0]
    winding = np.rint(offset / TWO_PI).astype(int)
    closure_error = float(np.max(np.abs(offset - TWO_PI * winding)))
    steps = np.abs(np.diff(np.vstack([q, q_end]), axis=0))
    q, inside = _shift_into_limits(arm, q)
    return JointCurve(
        q=q,
        s=s[:m],
        tool_positions=arm.position(q),
        tool_axis=n,
        center=c,
        radius=r,
        roll=rl,
        laps=n_laps,
        periods=np.full(nj, TWO_PI),
        winding=winding,
        closure_error=closure_error,
        closed=closure_error <= CLOSURE_TOL,
        max_joint_step=float(np.max(steps)),
        within_limits=inside,
        roll_turns=turns,
    )


def _shift_into_limits(arm: SerialArm, q: np.ndarray) -> tuple[np.ndarray, bool]:
    """Shift each joint column by the multiple of 2 pi (closest to zero) that fits the limits."""
    if arm.qlim is None:
        return q, True
    lo, hi = arm.qlim
    k_lo = np.ceil((lo - q.min(axis=0)) / TWO_PI)
    k_hi = np.floor((hi - q.max(axis=0)) / TWO_PI)
    fits = k_lo <= k_hi
    k = np.where(fits, np.clip(0.0, k_lo, k_hi), 0.0)
    return q + TWO_PI * k, bool(np.all(fits))


def _unit(v: ArrayLike, name: str) -> np.ndarray:
    a = as_points(v, 3, name).reshape(-1)
    if a.shape != (3,):
        raise expected(name, "have shape (3,)", a.shape)
    norm = float(np.linalg.norm(a))
    if norm == 0.0:
        raise expected(name, "be a nonzero vector", a)
    return a / norm


def circle_position_error(points: ArrayLike, center: ArrayLike, radius: float,
                          normal: ArrayLike) -> np.ndarray:
    """Exact distance of points to a circle in 3D (the tool error of Section 5.3.3).

    With ``e = p - c``, ``h = e . n`` (height above the circle's plane) and
    ``rho = |e - h n|`` (distance to its axis), the distance is ``sqrt(h^2 + (rho - R)^2)``.
    The plane may have any orientation.

    Parameters
    ----------
    points : array_like, shape (..., 3)
        Points, m, world frame.
    center : array_like, shape (3,)
        Circle centre, m.
    radius : float
        Circle radius, m (> 0).
    normal : array_like, shape (3,)
        Plane normal, any nonzero length (normalized here).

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


def tool_axis_error(axes: ArrayLike, normal: ArrayLike) -> np.ndarray:
    """Angle between tool z axes and the target direction (the plane normal).

    Parameters
    ----------
    axes : array_like, shape (..., 3)
        Tool z axes in the world frame (normalized here).
    normal : array_like, shape (3,)
        Target direction (normalized here).

    Returns
    -------
    numpy.ndarray, shape (...)
        Angle in ``[0, pi]``, rad, from ``atan2(|z x n|, z . n)`` (accurate near 0, where
        ``arccos`` of the dot product is not).
    """
    z = as_points(axes, 3, "axes")
    z = z / np.linalg.norm(z, axis=-1, keepdims=True)
    n = _unit(normal, "normal")
    return np.arctan2(np.linalg.norm(np.cross(z, n), axis=-1), z @ n)


def joint_torus_curve(joint_curve: JointCurve, kind: str = "polyline") -> Any:
    """The closed joint-space curve of a :class:`JointCurve` on the torus (Appendix B).

    The samples become a curve in ``R^n`` through all of them; wrapped in
    :class:`vfnav.curves.Torus` with the joint periods, its distance is the torus distance
    (B.4). When the samples wind (``winding != 0``: some joint turns ``k_i`` times per lap),
    the curve in ``R^n`` is open, from ``q_0`` to ``q_0 + 2 pi k``, and closes only on the
    torus; with zero winding it is closed already in ``R^n``.

    Parameters
    ----------
    joint_curve : JointCurve
        Samples of a closed joint curve (``closed`` must hold), rad.
    kind : {"polyline", "spline"}, optional
        ``"polyline"`` (default): :meth:`vfnav.curves.Polyline.from_points`, exact segment
        geometry through the samples; ``"spline"``: :meth:`vfnav.curves.Spline.through` the
        samples (quintic, C4), a smooth curve.

    Returns
    -------
    vfnav.curves.Torus
        ``Torus(base, joint_curve.periods)``, closed.

    Raises
    ------
    ValueError
        When the joint curve does not close on the torus.
    TypeError
        For an unknown ``kind`` or a ``joint_curve`` of another type.
    """
    # vfnav.curves imports vfnav.kinematics.torus: import it here, not at module level.
    from vfnav.curves import Polyline, Spline, Torus

    if not isinstance(joint_curve, JointCurve):
        raise TypeError(f"Expected `joint_curve` to be a vfnav.kinematics.JointCurve, got "
                        f"{type(joint_curve).__name__}")
    if not joint_curve.closed:
        raise expected("joint_curve", "close on the torus",
                       f"a closure error of {joint_curve.closure_error:.3g} rad")
    q = joint_curve.q
    winds = bool(joint_curve.winding.any())
    if winds:
        q = np.vstack([q, q[0] + joint_curve.periods * joint_curve.winding])
    if kind == "polyline":
        base = Polyline.from_points(q, closed=not winds)
    elif kind == "spline":
        base = Spline.through(q, closed=not winds)
    else:
        raise TypeError(f"Unknown kind {kind!r}; expected 'polyline' or 'spline'")
    return Torus(base, joint_curve.periods, closed=True)
