"""Scenario templates for ``vfnav new``: a commented YAML file that runs as written.

Each template is the text of a scenario for one robot type and one way of giving the curve,
with a comment on every section saying what it does and what to change. The text is parsed
by :func:`vfnav.scenarios.loads` before it is returned, so a template never fails to load.
"""

from __future__ import annotations

from .errors import ScenarioError

__all__ = ["ROBOTS", "CURVES", "template"]

_HEAD = """\
# A vfnav scenario: edit it and run it with `vfnav run {file}`.
# Every key is described by `vfnav show quad-knot` (a commented example) and the README.
name: {name}
title: {title}
description: >
  Written by `vfnav new`: a {robot} following {curve_words}.
"""

#: The curve sections, by ``--curve``. Each fits the robots' start below.
_CURVES = {
    "expression": ("a curve given by formulas", {2: """\
curve:                   # one formula per coordinate in s (and t, for a moving curve)
  type: expression
  coords: ["2*cos(s)", "1.2*sin(s) + a*sin(3*s)"]
  interval: [0, 2*pi]    # the range of s; the ends may be formulas of constants
  closed: true           # r(0) = r(2 pi), with its derivatives
  params: {a: 0.1}       # named constants the formulas use
""", 3: """\
curve:                   # one formula per coordinate in s (and t, for a moving curve)
  type: expression
  coords: ["2*cos(s)", "1.2*sin(s)", "0.5 + 0.3*sin(2*s + w*t)"]
  interval: [0, 2*pi]    # the range of s; the ends may be formulas of constants
  closed: true           # r(0) = r(2 pi), with its derivatives
  params: {w: 0.2}       # named constants the formulas use (w: rad/s of the wave in z)
"""}),
    "points": ("a sequence of points", {2: """\
curve:                   # a polyline through the points (exact closest points)
  type: points
  points: [[-2, -1], [2, -1], [2.5, 0], [2, 1], [-2, 1], [-2.5, 0]]
  closed: true
  densify: 0.05          # extra points every 5 cm (m), or remove the line
""", 3: """\
curve:                   # a C4 spline through the points: a drone needs a smooth curve
  type: waypoints        # (`type: points` makes a polyline, with corners)
  waypoints: [[2.5, 0, 1], [1.25, 1.3, 1.26], [-1.25, 1.3, 0.74], [-2.5, 0, 1],
              [-1.25, -1.3, 1.26], [1.25, -1.3, 0.74]]
  closed: true
"""}),
    "named": ("a curve of the thesis", {2: """\
curve:                   # one of `python -c "from vfnav import curves; print(curves.names())"`
  type: named
  name: ellipse
  params: {a: 2.0, b: 1.2}
""", 3: """\
curve:                   # one of `python -c "from vfnav import curves; print(curves.names())"`
  type: named
  name: knot             # (5.2)
"""}),
}

#: The robot, field and controller sections, by ``--robot``: (dimension, text).
_ROBOTS = {
    "single_integrator": (2, """\
robot:
  type: single_integrator  # x_dot = u: the field is the velocity command
  dim: 2
field:
  speed: 1.0             # v_r, m/s: the speed along the curve
  gain: {type: atan, k_f: 2.0}   # G(D) = (2/pi) atan(k_f D) (3.30)
controller:
  type: velocity
initial:
  position: [3.0, 0.5]   # m
"""),
    "unicycle": (2, """\
robot:
  type: unicycle         # a differential-drive robot; its point d ahead follows the field
  d: 0.2                 # m
field:
  speed: 0.5             # v_r, m/s
  gain: {type: atan, k_f: 2.0}
controller:
  type: feedback_linearization   # (2.1)
initial:
  position: [3.0, 0.5]   # m
  heading: 0.0           # rad
"""),
    "skid_steer": (2, """\
robot:
  type: skid_steer       # wheels map (5.9); its point d ahead follows the field
  d: 0.3                 # m
  a: 0.43                # m, wheel base
  b: 0.36                # m, half track
field:
  speed: 0.3             # v_r, m/s
  gain: {type: atan, k_f: 3.0}
controller:
  type: feedback_linearization   # (2.1)
initial:
  position: [3.0, 0.5]   # m
  heading: 0.0           # rad
"""),
    "quadcopter": (3, """\
robot:
  type: quadcopter       # model (4.1)
  mass: 0.5              # kg
  drag: 0.05             # N s/m, linear drag
field:
  speed: 1.5             # v_r, m/s
  gain: {type: atan, k_f: 1.0}
controller:
  type: quadcopter       # thrust + body rates (Chapter 4)
  k_v: 2.0
  k_beta: 5.0
  heading: field         # yaw along the field (or a fixed angle, rad)
initial:
  position: [3.0, 0.5, 1.0]   # m
  velocity: [0.0, 0.0, 0.0]   # m/s
"""),
}

_TAIL = """\
time:
  duration: {duration}         # s
  control_rate: {rate}         # Hz
convergence:
  distance: 0.05         # D below 5 cm counts as converged (m)
checks:                  # the claims the run must meet (exit 1 when one fails)
  - metric: converged
    equals: true
  - metric: distance_max_after_convergence
    max: 0.1
outputs:                 # leave out to get the default figures of the robot type
  figures: {figures}
"""

#: The robot types ``vfnav new`` writes templates for.
ROBOTS = tuple(_ROBOTS)
#: The ways of giving the curve it writes templates for.
CURVES = tuple(_CURVES)


def template(name: str, robot: str = "single_integrator", curve: str = "expression",
             file: str | None = None) -> str:
    """The text of a scenario template that runs as written.

    Parameters
    ----------
    name : str
        The scenario's ``name`` (lower case letters, digits, ``-`` and ``_``).
    robot : str
        One of :data:`ROBOTS`.
    curve : str
        One of :data:`CURVES`.
    file : str, optional
        The file it will be saved as (named in its first comment).

    Returns
    -------
    str
        YAML text, checked by :func:`vfnav.scenarios.loads`.

    Raises
    ------
    TypeError
        For an unknown ``robot`` or ``curve``.
    ScenarioError
        For a ``name`` the schema refuses.
    """
    from .loader import loads

    if robot not in _ROBOTS:
        raise TypeError(f"Unknown robot {robot!r}; expected one of {', '.join(ROBOTS)}")
    if curve not in _CURVES:
        raise TypeError(f"Unknown curve {curve!r}; expected one of {', '.join(CURVES)}")
    dim, robot_text = _ROBOTS[robot]
    words, by_dim = _CURVES[curve]
    figures = ("[path, quad_errors, distance, velocity]" if robot == "quadcopter"
               else "[path, distance]")
    text = (_HEAD.format(file=file or f"{name}.yaml", name=name,
                         title=f"{robot.replace('_', ' ')} on {words}", robot=robot,
                         curve_words=words)
            + by_dim[dim] + robot_text
            + _TAIL.format(duration=30.0 if robot == "skid_steer" else 20.0,
                           rate=100 if robot == "quadcopter" else 50, figures=figures))
    try:
        loads(text, name)
    except ScenarioError as exc:
        if any(path == "name" for path, _ in exc.problems):
            raise
        raise AssertionError(f"the {robot}/{curve} template does not load: {exc}") from None
    return text
