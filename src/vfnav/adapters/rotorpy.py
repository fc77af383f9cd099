"""RotorPy's vehicles as a :mod:`vfnav.sim` model (optional extra ``rotorpy==3.0.0``).

RotorPy (https://github.com/spencerfolk/rotorpy) is an independent quadcopter simulator with
motor dynamics, rotor drag, translational lift and wind. This module wraps it into vfnav's
protocols, so that a RotorPy vehicle is flown by the one loop :func:`vfnav.sim.simulate`:

- :class:`RotorPyQuadcopter` is a :class:`vfnav.sim.Model`. Its state starts with the layout
  of :class:`vfnav.sim.Quadcopter` (``[p, v, R row-major]``), so the policy of
  :class:`vfnav.control.Quadcopter` drives it unchanged, followed by RotorPy's body rates and
  rotor speeds. Its input is chosen at construction: ``"ctbr"`` (collective thrust and body
  rates through RotorPy's ``cmd_ctbr`` abstraction, the output of vfnav's controller, thesis
  Section 4.2.2) or ``"motor_speeds"`` (RotorPy's ``cmd_motor_speeds``, what its own
  ``SE3Control`` commands). Each :meth:`~RotorPyQuadcopter.step` sets the wind of the
  vehicle's wind profile and calls ``Multirotor.step(state, control, dt)``;
  :meth:`~RotorPyQuadcopter.diverged` is the hook by which ``simulate`` stops a vehicle that
  spins or speeds away (RotorPy itself ends such a flight with TIMEOUT).
- :class:`SE3Baseline` is RotorPy's ``SE3Control`` (default gains, motor-speed mode) tracking
  :class:`CurveTrajectory`, the curve travelled at constant speed, as a ``simulate`` policy:
  the trajectory-tracking baseline of the RotorPy scenarios.
- :class:`VectorFieldController` is vfnav's controller in RotorPy's own controller interface
  (``update(t, state, flat_output)``), for users of ``rotorpy.environments.Environment``.

RotorPy facts this module relies on (``shared/design/integrations.md``): world z up, thrust
along body +z, quaternions scalar-last ``[x, y, z, w]`` with
``Rotation.from_quat(q).as_matrix()`` body to world, ``state['w']`` in the body frame. Its
``cmd_ctbr`` rate loop is only ``moment = J (-k_w (w - cmd_w))``, evaluated once per step, and
the shipped ``k_w`` values do not suit rate commands (hummingbird ``k_w = 1`` is far too slow,
crazyflie ``k_w = 200`` rings): :func:`vehicle_params` copies the parameter dict (a module
global in RotorPy) and sets ``k_w`` to :data:`DEFAULT_K_W`. The default initial rotor speeds
of ``Multirotor`` are the crazyflie's hover speed, above the hummingbird's maximum, so the
model always builds its ``Multirotor`` from an explicit :func:`hover_state` and steps it from
the state vector it is given.

Drag. RotorPy's vehicles feel rotor drag (``-Omega_i K v_air`` at each hub) and parasitic drag;
vfnav's controller compensates a drag force ``f_d(v)`` in its reference acceleration.
:func:`drag_model` is the still-air drag predicted from the vehicle's own parameters at hover
rotor speeds and level attitude: a model of the vehicle, not a measurement of the wind. Without
it the hummingbird flies about 2-3 cm off the knot at 1.5 m/s instead of a few millimetres.

Example (the scenarios ``rotorpy-knot``, ``rotorpy-knot-wind`` and ``rotorpy-crazyflie`` do
this through the registry)::

    from vfnav import VectorField, control, curves, gains, sim
    from vfnav.adapters import rotorpy as vr

    knot = curves.named("knot", scale=0.5, offset_z=1.5)
    model = vr.RotorPyQuadcopter("hummingbird", wind=None)
    ctl = control.Quadcopter(VectorField(knot, 1.5, gains.atan(3.0)), model.mass, k_v=6.0,
                             k_beta=15.0, drag=vr.drag_model(model.params),
                             thrust_max=model.thrust_max)
    res = sim.simulate(model, ctl.policy(), model.make_state([0.0, 0.0, 1.0]), 10.0,
                       dt=vr.DEFAULT_DT)

Settings tested with RotorPy 3.0.0 (``tests/test_rotorpy.py``; distance to the curve after the
transient, RMS / max):

==============================  ==========  ===========================  ===================
vehicle, curve                  speed       gains k_f, k_v, k_beta, k_w  vector field / SE3
==============================  ==========  ===========================  ===================
hummingbird, knot (scale 0.5,   1.5 m/s     3, 6, 15, 50                 3.3 / 6.6 mm;
offset_z 1.5), start (0, 0, 1)                                           SE3 39 / 50 mm
same, wind (2, 1, 0) m/s        1.5 m/s     3, 6, 15, 50                 66 / 96 mm
hummingbird, eight (5.7) as     1.0 m/s     3, 6, 15, 50, local search   1.6 / 3.0 mm
printed, start (0.9, 0.1, 1)
crazyflie, eight (5.7)          0.5 m/s     3, 4, 6, 30, local search    1.2 / 2.3 mm;
start (0.9, 0.1, 0.8)                                                    SE3 9 / 20 mm
==============================  ==========  ===========================  ===================

Limits seen: the eight's lobe tips have a 0.24 m radius of curvature, so at 1.5 m/s the
hummingbird is asked for about 1 g sideways on top of its transient and flips (RotorPy's rate
loop lags the commanded rates); the crazyflie tumbles with ``k_beta = 8`` and ``k_w = 50``
(72 ms motors). A flight that leaves the curve without exceeding :data:`MAX_SPEED`,
:data:`MAX_BODY_RATE` or the ``divergence_radius`` of ``simulate`` still ends FINISHED: judge
it by its metrics.

``wind`` accepts ``None``, a constant wind vector ``(3,)`` in m/s, a mapping
``{"type": "constant", "vector": [wx, wy, wz]}`` or ``{"type": "sinusoid", "amplitudes":
[...], "frequencies": [...], "phase": [...]}`` (m/s, Hz, s), or any RotorPy wind profile (an
object with ``update(t, position) -> (3,)``); see :func:`make_wind`.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping
from types import MappingProxyType
from typing import Any

import numpy as np

from .._validation import as_finite_scalar, as_points, as_positive, expected
from ..control import Quadcopter, QuadcopterCommand
from ..curves import Curve
from ..rotations import as_quat, from_quat
from ..sim import ModelBase, Step

__all__ = [
    "ROTORPY_VERSION",
    "VEHICLES",
    "DEFAULT_K_W",
    "DEFAULT_DT",
    "MAX_SPEED",
    "MAX_BODY_RATE",
    "INPUTS",
    "RotorPyQuadcopter",
    "SE3Baseline",
    "as_rotorpy_state",
    "VectorFieldController",
    "CurveTrajectory",
    "vehicle_params",
    "hover_state",
    "max_thrust",
    "drag_model",
    "make_wind",
]

#: The RotorPy release this adapter was written and tested against (the ``rotorpy`` extra).
ROTORPY_VERSION = "3.0.0"

#: Vehicles of RotorPy this adapter knows by name, and the module holding their parameters.
VEHICLES: Mapping[str, str] = MappingProxyType({
    "hummingbird": "rotorpy.vehicles.hummingbird_params",
    "crazyflie": "rotorpy.vehicles.crazyflie_params",
})

#: Body-rate gain ``k_w`` (1/s) of RotorPy's ``cmd_ctbr`` rate loop for each vehicle. RotorPy
#: ships 1 (hummingbird, far too slow for rate commands) and 200 (crazyflie, rings); a rate loop
#: a few times faster than the attitude gain ``k_beta`` and well below the 100 Hz step
#: (``k_w dt < 1``) works: 30-100 on the hummingbird, 20-50 on the crazyflie (integrations.md).
DEFAULT_K_W: Mapping[str, float] = MappingProxyType({"hummingbird": 50.0, "crazyflie": 30.0})

#: Default simulation step (s): RotorPy's default rate, 100 Hz. Its ``cmd_ctbr`` rate loop is
#: evaluated once per step, so the step is part of the vehicle's behaviour (``k_w dt < 1``).
DEFAULT_DT = 0.01

#: Speed (m/s) above which :meth:`RotorPyQuadcopter.diverged` reports divergence (RotorPy's
#: own OVER_SPEED threshold).
MAX_SPEED = 100.0
#: Body rate (rad/s) above which :meth:`RotorPyQuadcopter.diverged` reports divergence
#: (RotorPy's own OVER_SPIN threshold).
MAX_BODY_RATE = 100.0

#: Input kinds of :class:`RotorPyQuadcopter` and the RotorPy control abstraction of each.
INPUTS: Mapping[str, str] = MappingProxyType({"ctbr": "cmd_ctbr",
                                              "motor_speeds": "cmd_motor_speeds"})

#: Time step (s) of the central difference of the jerk that gives the snap of
#: :class:`CurveTrajectory` (RotorPy's SE3Control does not use the snap; it is there so that
#: the flat outputs are complete). Truncation error O(h^2 |x^(6)|), far below anything used.
_SNAP_STEP = 1e-3

#: Arc-length samples of the table that inverts ``l(s)`` in :class:`CurveTrajectory`. Between
#: samples ``s(l)`` is a cubic spline: the reference's timing error is ``O(h^4)`` with
#: ``h = length / 4096`` (far below a micrometre on metre-sized curves), while its position,
#: velocity and acceleration at that ``s`` are exact.
_ARC_TABLE_SIZE = 4096


def _require_rotorpy() -> Any:
    """Import RotorPy or raise an ImportError naming the extra."""
    try:
        import rotorpy
    except ImportError as exc:  # pragma: no cover - exercised where the extra is absent
        raise ImportError(
            "vfnav.adapters.rotorpy needs RotorPy: pip install 'vfnav[rotorpy]' "
            f"(rotorpy=={ROTORPY_VERSION})") from exc
    return rotorpy


# ---------------------------------------------------------------------------------- vehicles
def vehicle_params(vehicle: str | Mapping[str, Any] = "hummingbird",
                   k_w: float | None = None) -> dict[str, Any]:
    """A copy of a RotorPy vehicle's parameter dict with the body-rate gain set.

    RotorPy keeps each vehicle's parameters in a module-global dict; this returns a copy, so
    setting ``k_w`` here never changes what other code sees.

    Parameters
    ----------
    vehicle : str or Mapping
        A name of :data:`VEHICLES` (``"hummingbird"``, ``"crazyflie"``) or a RotorPy
        parameter mapping (copied).
    k_w : float, optional
        Body-rate gain of the ``cmd_ctbr`` rate loop, 1/s. Default: :data:`DEFAULT_K_W` for a
        named vehicle, the mapping's own ``k_w`` otherwise.

    Returns
    -------
    dict
        The parameters (a shallow copy, with ``rotor_pos`` copied too).

    Raises
    ------
    TypeError
        For an unknown vehicle name.
    """
    if isinstance(vehicle, str):
        if vehicle not in VEHICLES:
            raise TypeError(f"Unknown vehicle {vehicle!r}; expected one of {sorted(VEHICLES)} "
                            "or a RotorPy parameter mapping")
        _require_rotorpy()
        import importlib

        params = dict(importlib.import_module(VEHICLES[vehicle]).quad_params)
        default_k_w = DEFAULT_K_W[vehicle]
    elif isinstance(vehicle, Mapping):
        params = dict(vehicle)
        default_k_w = params.get("k_w", 1.0)
    else:
        raise TypeError(f"Expected `vehicle` to be a vehicle name or a RotorPy parameter "
                        f"mapping, got {type(vehicle).__name__}")
    if "rotor_pos" in params:
        params["rotor_pos"] = {k: np.array(v, dtype=np.float64)
                               for k, v in params["rotor_pos"].items()}
    params["k_w"] = as_positive(default_k_w if k_w is None else k_w, "k_w")
    return params


def _hover_rotor_speed(params: Mapping[str, Any]) -> float:
    """Rotor speed (rad/s) at which the rotors carry the weight, all equal."""
    return float(np.sqrt(params["mass"] * 9.81 / (params["num_rotors"] * params["k_eta"])))


def max_thrust(params: Mapping[str, Any]) -> float:
    """Largest collective thrust of a RotorPy vehicle, ``n k_eta Omega_max^2``, N.

    Parameters
    ----------
    params : Mapping
        RotorPy vehicle parameters (``num_rotors``, ``k_eta`` in N/(rad/s)^2,
        ``rotor_speed_max`` in rad/s).

    Returns
    -------
    float
        Thrust, N (translational lift ignored).
    """
    return float(params["num_rotors"] * params["k_eta"] * params["rotor_speed_max"] ** 2)


def hover_state(params: Mapping[str, Any], position: Any, yaw: float = 0.0,
                velocity: Any = None) -> dict[str, np.ndarray]:
    """An explicit RotorPy initial state: level, at rest (or moving), rotors at hover speed.

    Parameters
    ----------
    params : Mapping
        RotorPy vehicle parameters (mass, ``k_eta``, ``num_rotors``).
    position : array_like, shape (3,)
        Position in the world frame, m.
    yaw : float, optional
        Heading about world z, rad.
    velocity : array_like, shape (3,), optional
        Velocity in the world frame, m/s (default zero).

    Returns
    -------
    dict
        RotorPy state with keys ``x`` (3,), ``v`` (3,), ``q`` (4, scalar-last), ``w`` (3,),
        ``wind`` (3, zero: the flight sets it) and ``rotor_speeds`` (n_rotors,).
    """
    p = as_points(position, 3, "position").reshape(3)
    v = np.zeros(3) if velocity is None else as_points(velocity, 3, "velocity").reshape(3)
    psi = as_finite_scalar(yaw, "yaw")
    return {
        "x": p.copy(), "v": v.copy(),
        "q": np.array([0.0, 0.0, np.sin(psi / 2), np.cos(psi / 2)]),
        "w": np.zeros(3), "wind": np.zeros(3),
        "rotor_speeds": np.full(int(params["num_rotors"]), _hover_rotor_speed(params)),
    }


def drag_model(params: Mapping[str, Any]) -> Callable[[np.ndarray], np.ndarray]:
    """Still-air drag force ``f_d(v)`` a RotorPy vehicle feels, for the controller's model.

    RotorPy's rotor drag at hub ``i`` is ``-Omega_i diag(k_d, k_d, k_z) v_air`` (body frame)
    and its parasitic drag ``-|v_air| diag(c_Dx, c_Dy, c_Dz) v_air``. With the rotors at hover
    speed, a level attitude (body axes along world axes up to yaw, which ``k_d`` in x and y
    makes irrelevant) and still air (``v_air = v``) the total is

        ``f_d(v) = -n Omega_hover diag(k_d, k_d, k_z) v - |v| diag(c_Dx, c_Dy, c_Dz) v``.

    The wind is unknown to the controller: in wind this model is simply wrong by the wind's
    share, which the feedback absorbs.

    Parameters
    ----------
    params : Mapping
        RotorPy vehicle parameters.

    Returns
    -------
    callable
        ``f_d(v) -> (3,)``: force in N, world frame, from the velocity ``(3,)`` in m/s.
    """
    n_omega = params["num_rotors"] * _hover_rotor_speed(params)
    K = n_omega * np.array([params.get("k_d", 0.0), params.get("k_d", 0.0), params.get("k_z", 0.0)])
    C = np.array([params.get("c_Dx", 0.0), params.get("c_Dy", 0.0), params.get("c_Dz", 0.0)])

    def f_d(v: np.ndarray) -> np.ndarray:
        v = np.asarray(v, dtype=np.float64)
        return -K * v - np.linalg.norm(v) * C * v

    return f_d


# ------------------------------------------------------------------------------------- wind
class _Wind:
    """A wind profile built from data (constant or sinusoid), RotorPy's formulas."""

    def __init__(self, kind: str, a: np.ndarray, f: np.ndarray | None = None,
                 phase: np.ndarray | None = None) -> None:
        self.kind, self.a, self.f, self.phase = kind, a, f, phase

    def __repr__(self) -> str:
        if self.kind == "constant":
            return f"ConstantWind({self.a.tolist()})"
        return (f"SinusoidWind(amplitudes={self.a.tolist()}, frequencies={self.f.tolist()}, "
                f"phase={self.phase.tolist()})")

    def update(self, t: float, position: np.ndarray) -> np.ndarray:
        """Wind velocity at ``t``, m/s, world frame (``position`` unused)."""
        if self.kind == "constant":
            return self.a.copy()
        return self.a * np.sin(2 * np.pi * self.f * (t + self.phase))


def make_wind(spec: Any) -> Any:
    """A wind profile from a specification.

    Parameters
    ----------
    spec : None, array_like of shape (3,), Mapping, or wind profile
        ``None``: no wind. A vector: constant wind, m/s, world frame. A mapping with ``type``
        ``"constant"`` (key ``vector``, m/s) or ``"sinusoid"`` (keys ``amplitudes`` m/s,
        ``frequencies`` Hz, optional ``phase`` s, each shape (3,): wind
        ``A sin(2 pi f (t + phase))`` per axis, RotorPy's ``SinusoidWind``). Anything with
        ``update(t, position) -> (3,)`` (a RotorPy wind profile) is returned as is.

    Returns
    -------
    object or None
        A wind profile with ``update(t, position)``, or None for no wind.

    Raises
    ------
    TypeError
        For an unknown ``type`` or unknown keys (named).
    ValueError
        For vectors of the wrong shape or non-finite values.
    """
    if spec is None:
        return None
    if not isinstance(spec, Mapping) and callable(getattr(spec, "update", None)):
        return spec
    if isinstance(spec, Mapping):
        kind = spec.get("type")
        keys = {"constant": {"type", "vector"},
                "sinusoid": {"type", "amplitudes", "frequencies", "phase"}}
        if kind not in keys:
            raise TypeError(f"Unknown wind type {kind!r}; expected 'constant' or 'sinusoid'")
        unknown = set(spec) - keys[kind]
        if unknown:
            raise TypeError(f"Unknown key(s) {sorted(unknown)} for wind type {kind!r}; "
                            f"expected {sorted(keys[kind] - {'type'})}")
        if kind == "constant":
            return _Wind("constant", _vec3(spec.get("vector", (0.0, 0.0, 0.0)), "wind.vector"))
        return _Wind("sinusoid", _vec3(spec["amplitudes"], "wind.amplitudes"),
                     _vec3(spec["frequencies"], "wind.frequencies"),
                     _vec3(spec.get("phase", (0.0, 0.0, 0.0)), "wind.phase"))
    return _Wind("constant", _vec3(spec, "wind"))


def _vec3(x: Any, name: str) -> np.ndarray:
    a = as_points(x, 3, name)
    if a.shape != (3,):
        raise expected(name, "have shape (3,)", a.shape)
    return a.astype(np.float64)


# ------------------------------------------------------------------------------ controllers
class VectorFieldController:
    """vfnav's quadcopter controller as a RotorPy controller (``cmd_ctbr`` abstraction).

    Each :meth:`update` reads the position ``state['x']``, velocity ``state['v']`` and
    attitude ``state['q']`` (scalar-last; ``R = from_quat(q)`` body to world) and nothing else,
    calls the :class:`vfnav.control.Quadcopter`, and returns its thrust and body rates.
    RotorPy's controller interface has no place for controller memory, so the guidance memory
    (the previous ``s*`` of a local closest-point search) is kept here between calls, and the
    last command is kept for logging; :meth:`reset` clears both. Use one instance per flight.

    Parameters
    ----------
    controller : vfnav.control.Quadcopter
        The vector-field controller (its mass should be the vehicle's).
    params : Mapping, optional
        RotorPy vehicle parameters, used only to fill ``cmd_motor_speeds`` with the rotor
        speeds of the commanded thrust (equal rotors); zeros without them. ``cmd_moment`` is
        zero: the moment is computed by RotorPy's rate loop from ``cmd_w``.

    Attributes
    ----------
    control_abstraction : str
        ``"cmd_ctbr"``: build the ``Multirotor`` with this abstraction.
    memory : Any
        Guidance memory carried to the next call.
    last_command : QuadcopterCommand or None
        The command of the last call.
    """

    control_abstraction = "cmd_ctbr"

    def __init__(self, controller: Quadcopter, params: Mapping[str, Any] | None = None) -> None:
        if not isinstance(controller, Quadcopter):
            raise TypeError(f"Expected `controller` to be a vfnav.control.Quadcopter, got "
                            f"{type(controller).__name__}")
        self.controller = controller
        self._n_rotors = 4 if params is None else int(params["num_rotors"])
        self._k_eta = None if params is None else float(params["k_eta"])
        self.memory: Any = None
        self.last_command: QuadcopterCommand | None = None

    def reset(self) -> None:
        """Forget the guidance memory and the last command (start of a new flight)."""
        self.memory = None
        self.last_command = None

    def update(self, t: float, state: Mapping[str, Any], flat_output: Any = None
               ) -> dict[str, Any]:
        """RotorPy control input for the current state.

        Parameters
        ----------
        t : float
            Time, s.
        state : Mapping
            RotorPy state; only ``x`` (3,) m, ``v`` (3,) m/s (world frame) and ``q`` (4,)
            scalar-last are read.
        flat_output : Any, optional
            RotorPy's trajectory flat outputs; ignored (the field is the reference).

        Returns
        -------
        dict
            ``cmd_thrust`` (float, N), ``cmd_w`` (3,) rad/s body frame, ``cmd_q`` (4,) the
            reference attitude ``R_r`` of (4.10) as a scalar-last quaternion, ``cmd_moment``
            (3,) zeros (N m), ``cmd_motor_speeds`` (n_rotors,) rad/s, ``cmd_motor_thrusts``
            (n_rotors,) N, ``cmd_v`` (3,) the field ``Phi`` (m/s) and ``cmd_acc`` (3,) the
            reference acceleration ``a_r`` (m/s^2), world frame.
        """
        x = np.asarray(state["x"], dtype=np.float64)
        v = np.asarray(state["v"], dtype=np.float64)
        R = from_quat(state["q"])
        cmd = self.controller(t, x, v, R, self.memory)
        self.memory = cmd.memory
        self.last_command = cmd
        per_rotor = max(cmd.thrust, 0.0) / self._n_rotors
        speeds = (np.zeros(self._n_rotors) if self._k_eta is None
                  else np.full(self._n_rotors, np.sqrt(per_rotor / self._k_eta)))
        return {
            "cmd_thrust": float(cmd.thrust),
            "cmd_w": np.array(cmd.body_rates, dtype=np.float64),
            "cmd_q": as_quat(cmd.R_r),
            "cmd_moment": np.zeros(3),
            "cmd_motor_speeds": speeds,
            "cmd_motor_thrusts": np.full(self._n_rotors, per_rotor),
            "cmd_v": np.array(cmd.field.velocity, dtype=np.float64),
            "cmd_acc": np.array(cmd.a_r, dtype=np.float64),
        }


class CurveTrajectory:
    """A curve travelled at constant speed, as RotorPy flat outputs (for ``SE3Control``).

    The reference moves along the arc length ``l(t) = l_0 + v_r t`` (modulo the length on a
    closed curve; it stops at the end of an open one), ``x(t) = r(s(l(t)))`` with ``s(l)``
    from :meth:`vfnav.curves.Curve.parameter_at_length`. Velocity, acceleration and jerk come
    from the curve's analytic derivatives in ``s`` by the chain rule with ``s' = 1/|r'|``; the
    snap is a central difference of the jerk. Yaw is constant.

    Parameters
    ----------
    curve : Curve
        A static curve in 3D.
    speed : float
        Speed along the curve, m/s (> 0).
    start : array_like, shape (3,), optional
        The reference starts at the closest point of the curve to this point, m; default the
        curve's first point (``s = s0``).
    yaw : float, optional
        Constant yaw reference, rad.
    table_size : int, optional
        Number of arc-length intervals of the table that inverts ``l(s)`` (default 4096).

    Attributes
    ----------
    length : float
        Length of the curve, m.
    l0 : float
        Arc length of the starting point, m.
    """

    def __init__(self, curve: Curve, speed: float, start: Any = None, yaw: float = 0.0,
                 table_size: int = _ARC_TABLE_SIZE) -> None:
        if not isinstance(curve, Curve):
            raise TypeError(f"Expected `curve` to be a vfnav Curve, got {type(curve).__name__}")
        if curve.dim != 3:
            raise expected("curve", "be a curve in 3D", f"dimension {curve.dim}")
        if curve.time_varying:
            raise expected("curve", "be static (a time-varying curve has no fixed timing)",
                           "a time-varying curve")
        if int(table_size) != table_size or table_size < 16:
            raise expected("table_size", "be an integer >= 16", table_size)
        self.curve = curve
        self.speed = as_positive(speed, "speed")
        self.yaw = as_finite_scalar(yaw, "yaw")
        self.length = float(curve.length())
        # s at equally spaced arc lengths, once: each update then interpolates (the exact
        # inverse costs a Newton solve on the arc-length integral per call).
        self._ell_grid = np.linspace(0.0, self.length, int(table_size) + 1)
        from scipy.interpolate import CubicSpline

        self._s_of_ell = CubicSpline(
            self._ell_grid, np.asarray(curve.parameter_at_length(self._ell_grid), np.float64))
        if start is None:
            self.l0 = 0.0
        else:
            p = as_points(start, 3, "start").reshape(3)
            s0 = float(curve.closest(p).s)
            self.l0 = float(curve.arc_length(s0))

    def _ell(self, t: float) -> tuple[float, bool]:
        ell = self.l0 + self.speed * t
        if self.curve.closed:
            return float(np.mod(ell, self.length)), True
        return float(min(max(ell, 0.0), self.length)), ell < self.length

    def _kinematics(self, t: float) -> tuple[np.ndarray, ...]:
        """Position, velocity, acceleration and jerk of the reference at ``t``."""
        ell, moving = self._ell(t)
        s = np.array([float(self._s_of_ell(ell))])
        r, d1, d2, d3 = (a[0] for a in self.curve.derivatives(self.curve.wrap(s), 0.0, 3))
        if not moving:
            z = np.zeros(3)
            return r, z, z, z
        a, b, c = d1 @ d1, d1 @ d2, d2 @ d2 + d1 @ d3
        n1 = float(np.sqrt(a))
        s1 = 1.0 / n1                                       # ds/dl
        s2 = -b / a**2                                      # d2s/dl2
        s3 = -(c / a**2 - 4.0 * b * b / a**3) * s1          # d3s/dl3
        v = self.speed
        x1 = d1 * s1
        x2 = d2 * s1**2 + d1 * s2
        x3 = d3 * s1**3 + 3.0 * d2 * s1 * s2 + d1 * s3
        return r, v * x1, v**2 * x2, v**3 * x3

    def update(self, t: float) -> dict[str, Any]:
        """Flat outputs at time ``t``.

        Parameters
        ----------
        t : float
            Time, s.

        Returns
        -------
        dict
            ``x`` (3,) m, ``x_dot`` (3,) m/s, ``x_ddot`` (3,) m/s^2, ``x_dddot`` (3,) m/s^3,
            ``x_ddddot`` (3,) m/s^4, ``yaw`` rad, ``yaw_dot`` rad/s, ``yaw_ddot`` rad/s^2.
        """
        x, xd, xdd, xddd = self._kinematics(float(t))
        h = _SNAP_STEP
        snap = (self._kinematics(float(t) + h)[3] - self._kinematics(float(t) - h)[3]) / (2 * h)
        return {"x": x, "x_dot": xd, "x_ddot": xdd, "x_dddot": xddd, "x_ddddot": snap,
                "yaw": self.yaw, "yaw_dot": 0.0, "yaw_ddot": 0.0}




# ------------------------------------------------------------------------------------ model
def _hat(w: np.ndarray) -> np.ndarray:
    """Skew matrix of ``w`` (3,): ``hat(w) a = w x a``."""
    return np.array([[0.0, -w[2], w[1]], [w[2], 0.0, -w[0]], [-w[1], w[0], 0.0]])


def as_rotorpy_state(x: Any) -> dict[str, np.ndarray]:
    """RotorPy's state dict of a :class:`RotorPyQuadcopter` state vector, without the wind.

    Parameters
    ----------
    x : array_like, shape (18 + n_rotors,)
        State ``[p, v, R row-major, w, rotor speeds]``.

    Returns
    -------
    dict
        ``x`` (3,) m, ``v`` (3,) m/s (world frame), ``q`` (4,) scalar-last quaternion of
        ``R``, ``w`` (3,) rad/s (body frame), ``rotor_speeds`` (n_rotors,) rad/s; all copies.
    """
    x = np.asarray(x, dtype=np.float64)
    return {"x": x[0:3].copy(), "v": x[3:6].copy(), "q": as_quat(x[6:15].reshape(3, 3)),
            "w": x[15:18].copy(), "rotor_speeds": x[18:].copy()}


class RotorPyQuadcopter(ModelBase):
    """A RotorPy multirotor as a :mod:`vfnav.sim` model.

    The dynamics are RotorPy's ``Multirotor`` (motor lag ``tau_m``, rotor drag, parasitic drag,
    translational lift, its own rate loop in ``cmd_ctbr``); this class only translates between
    vfnav's state and input vectors and RotorPy's dicts, and blows the wind.

    State (``15 + 3 + n_rotors``, 22 for a quadrotor): ``[p (3, m, world), v (3, m/s, world),
    R (9, row-major R_world_body), w (3, rad/s, body frame), Omega (n_rotors, rad/s, rotor
    speeds)]``. The first 15 entries are the layout of :class:`vfnav.sim.Quadcopter`, so its
    policies read this state unchanged. ``R`` goes to RotorPy as the scalar-last quaternion
    ``as_quat(R)`` and comes back as ``from_quat(q)``, an orthonormal matrix every step.

    Input, chosen at construction by ``input``:

    - ``"ctbr"`` (4): ``[tau (N, collective thrust along body +z), omega_cmd (3, rad/s, body
      frame)]``, RotorPy's ``cmd_ctbr``: what :class:`vfnav.control.Quadcopter` commands
      (thesis (4.9)-(4.18)); RotorPy's rate loop turns it into rotor speeds;
    - ``"motor_speeds"`` (n_rotors): commanded rotor speeds, rad/s, RotorPy's
      ``cmd_motor_speeds``: what RotorPy's ``SE3Control`` commands (:class:`SE3Baseline`).

    Position: ``p``.

    Stepping. :meth:`step` sets RotorPy's ``state['wind']`` from the wind profile at the
    start of the step (as ``rotorpy.simulate`` does) and calls ``Multirotor.step(state,
    control, dt)``, which holds the rotor-speed command computed at the start of the step and
    integrates with scipy's RK45. Use the step the vehicle is tuned for (:data:`DEFAULT_DT`):
    the ``cmd_ctbr`` rate loop runs once per step. :meth:`derivative` is the instantaneous
    right-hand side of the same dynamics (RotorPy's ``statedot`` for ``v'`` and ``w'``), for
    analysis; ``simulate`` uses :meth:`step`.

    Divergence. :meth:`diverged` reports a speed above ``max_speed`` or a body rate above
    ``max_body_rate`` (RotorPy's own OVER_SPEED and OVER_SPIN limits by default);
    :func:`vfnav.sim.simulate` stops the run there with ``DIVERGED``.

    Parameters
    ----------
    vehicle : str or Mapping, optional
        A name of :data:`VEHICLES` (``"hummingbird"``, 0.5 kg; ``"crazyflie"``, 30 g with
        72 ms motors and thrust/weight about 2) or RotorPy parameters (see
        :func:`vehicle_params`).
    k_w : float, optional
        Body-rate gain of RotorPy's ``cmd_ctbr`` rate loop, 1/s (default :data:`DEFAULT_K_W`).
    wind : optional
        Wind specification (:func:`make_wind`). The policy never sees it: it is not part of
        the state.
    input : {"ctbr", "motor_speeds"}, optional
        Input kind (default ``"ctbr"``), see above.
    aero : bool, optional
        RotorPy's aerodynamic forces (drag, translational lift), default on.
    max_speed : float, optional
        Speed above which the vehicle counts as diverged, m/s.
    max_body_rate : float, optional
        Body rate (norm) above which the vehicle counts as diverged, rad/s.

    Attributes
    ----------
    params : dict
        The vehicle's RotorPy parameters (a copy, with ``k_w`` set).
    vehicle_name : str
        The vehicle's name, or ``"custom"``.
    n_rotors : int
        Number of rotors.
    mass : float
        Mass, kg.
    thrust_max : float
        Largest collective thrust, N (:func:`max_thrust`).
    wind : object or None
        The wind profile (``update(t, position) -> (3,)``).
    """

    def __init__(self, vehicle: str | Mapping[str, Any] = "hummingbird", *,
                 k_w: float | None = None, wind: Any = None, input: str = "ctbr",
                 aero: bool = True, max_speed: float = MAX_SPEED,
                 max_body_rate: float = MAX_BODY_RATE) -> None:
        _require_rotorpy()
        from rotorpy.vehicles.multirotor import Multirotor

        if input not in INPUTS:
            raise TypeError(f"Unknown input {input!r}; expected one of {sorted(INPUTS)}")
        self.params = vehicle_params(vehicle, k_w)
        self.vehicle_name = vehicle if isinstance(vehicle, str) else "custom"
        self.n_rotors = int(self.params["num_rotors"])
        self.mass = float(self.params["mass"])
        self.thrust_max = max_thrust(self.params)
        self.input = input
        self.wind = make_wind(wind)
        self.max_speed = as_positive(max_speed, "max_speed")
        self.max_body_rate = as_positive(max_body_rate, "max_body_rate")
        self.state_dim = 18 + self.n_rotors
        self.input_dim = 4 if input == "ctbr" else self.n_rotors
        self.vehicle = Multirotor(self.params, initial_state=hover_state(self.params, np.zeros(3)),
                                  control_abstraction=INPUTS[input], aero=bool(aero))

    def __repr__(self) -> str:
        return (f"RotorPyQuadcopter({self.vehicle_name!r}, k_w={self.params['k_w']:g}, "
                f"wind={self.wind!r}, input={self.input!r})")

    # --- state packing ---------------------------------------------------------------------
    def make_state(self, p: Any, v: Any = None, R: Any = None, w: Any = None,
                   rotor_speeds: Any = None) -> np.ndarray:
        """Pack a state vector; by default a level hover at rest with rotors at hover speed.

        Parameters
        ----------
        p : array_like, shape (3,)
            Position in the world frame, m.
        v : array_like, shape (3,), optional
            Velocity in the world frame, m/s (default zero).
        R : array_like, shape (3, 3), optional
            Attitude ``R_world_body`` (default identity).
        w : array_like, shape (3,), optional
            Body rates, rad/s, body frame (default zero).
        rotor_speeds : array_like, shape (n_rotors,), optional
            Rotor speeds, rad/s (default: all at the speed that carries the weight).

        Returns
        -------
        numpy.ndarray, shape (state_dim,)
            ``[p, v, R.ravel(), w, rotor_speeds]``.
        """
        p = as_points(p, 3, "p").reshape(3)
        v = np.zeros(3) if v is None else as_points(v, 3, "v").reshape(3)
        R = np.eye(3) if R is None else np.asarray(R, dtype=np.float64)
        if R.shape != (3, 3):
            raise expected("R", "have shape (3, 3)", R.shape)
        w = np.zeros(3) if w is None else as_points(w, 3, "w").reshape(3)
        om = (np.full(self.n_rotors, _hover_rotor_speed(self.params)) if rotor_speeds is None
              else np.asarray(rotor_speeds, dtype=np.float64))
        if om.shape != (self.n_rotors,):
            raise expected("rotor_speeds", f"have shape ({self.n_rotors},)", om.shape)
        return self.check_state(np.concatenate([p, v, R.ravel(), w, om]), "x")

    def _state_vector(self, state: Mapping[str, np.ndarray]) -> np.ndarray:
        return np.concatenate([state["x"], state["v"], from_quat(state["q"]).ravel(),
                               state["w"], state["rotor_speeds"]])

    def _control(self, u: np.ndarray) -> dict[str, Any]:
        if self.input == "ctbr":
            return {"cmd_thrust": float(u[0]), "cmd_w": np.asarray(u[1:4], dtype=np.float64)}
        return {"cmd_motor_speeds": np.asarray(u, dtype=np.float64)}

    def _with_wind(self, t: float, x: np.ndarray) -> dict[str, np.ndarray]:
        state = as_rotorpy_state(x)
        state["wind"] = (np.zeros(3) if self.wind is None
                         else np.asarray(self.wind.update(t, state["x"]), dtype=np.float64))
        return state

    # --- the model protocol ----------------------------------------------------------------
    def derivative(self, t: float, x: np.ndarray, u: np.ndarray) -> np.ndarray:
        """Instantaneous right-hand side of RotorPy's dynamics; see :meth:`Model.derivative`.

        ``p' = v``; ``v'`` and ``w'`` from RotorPy's ``statedot`` (in the wind at ``(t, p)``);
        ``R' = R hat(w)``; ``Omega' = (Omega_cmd - Omega) / tau_m`` with ``Omega_cmd`` the
        rotor-speed command of ``u`` clipped to the rotors' range.

        Parameters
        ----------
        t : float
            Time, s.
        x : numpy.ndarray, shape (state_dim,)
            State.
        u : numpy.ndarray, shape (input_dim,)
            Applied input.

        Returns
        -------
        numpy.ndarray, shape (state_dim,)
            ``dx/dt``.
        """
        state = self._with_wind(t, x)
        control = self._control(u)
        d = self.vehicle.statedot(state, control, 0.0)
        cmd = np.clip(self.vehicle.get_cmd_motor_speeds(state, control),
                      self.vehicle.rotor_speed_min, self.vehicle.rotor_speed_max)
        R = x[6:15].reshape(3, 3)
        return np.concatenate([x[3:6], d["vdot"], (R @ _hat(x[15:18])).ravel(), d["wdot"],
                               (cmd - x[18:]) / self.vehicle.tau_m])

    def step(self, t: float, x: np.ndarray, u: np.ndarray, dt: float) -> np.ndarray:
        """Advance by ``dt`` with RotorPy's own ``Multirotor.step``; see :meth:`Model.step`.

        Parameters
        ----------
        t : float
            Time at the start of the step, s (the wind is evaluated there).
        x : numpy.ndarray, shape (state_dim,)
            State at ``t``.
        u : numpy.ndarray, shape (input_dim,)
            Applied input, held over the step.
        dt : float
            Step length, s.

        Returns
        -------
        numpy.ndarray, shape (state_dim,)
            State at ``t + dt``.
        """
        return self._state_vector(self.vehicle.step(self._with_wind(t, x), self._control(u), dt))

    def limit_input(self, u: np.ndarray) -> np.ndarray:
        """The rotors' range on a rotor-speed input; see :meth:`vfnav.sim.ModelBase.limit_input`.

        With ``input="motor_speeds"`` the commanded speeds are clipped to
        ``[rotor_speed_min, rotor_speed_max]``, as RotorPy does inside its step, so that the
        logged applied input is what the rotors are asked for. A ``"ctbr"`` input passes
        unchanged (RotorPy clips the rotor speeds it derives from it).

        Parameters
        ----------
        u : numpy.ndarray, shape (input_dim,)
            Input after disturbance, saturation and failures.

        Returns
        -------
        numpy.ndarray, shape (input_dim,)
            The input the vehicle receives.
        """
        if self.input == "motor_speeds":
            return np.clip(u, self.vehicle.rotor_speed_min, self.vehicle.rotor_speed_max)
        return u

    def position(self, x: np.ndarray) -> np.ndarray:
        """The vehicle's position ``p``, m, world frame; see :meth:`Model.position`.

        Parameters
        ----------
        x : numpy.ndarray, shape (..., state_dim)
            States.

        Returns
        -------
        numpy.ndarray, shape (..., 3)
            Positions.
        """
        return np.asarray(x)[..., 0:3]

    def diverged(self, x: np.ndarray) -> str | None:
        """Why the vehicle counts as diverged, or None; see :meth:`vfnav.sim.ModelBase.diverged`.

        Parameters
        ----------
        x : numpy.ndarray, shape (state_dim,)
            A finite state.

        Returns
        -------
        str or None
            A message naming the exceeded limit, or None within ``max_speed`` and
            ``max_body_rate``.
        """
        speed, rate = float(np.linalg.norm(x[3:6])), float(np.linalg.norm(x[15:18]))
        if speed > self.max_speed:
            return f"speed {speed:.3g} m/s exceeded max_speed = {self.max_speed:g} m/s"
        if rate > self.max_body_rate:
            return (f"body rate {rate:.3g} rad/s exceeded max_body_rate = "
                    f"{self.max_body_rate:g} rad/s")
        return None


# ----------------------------------------------------------------------------- SE3 baseline
class SE3Baseline:
    """RotorPy's ``SE3Control`` tracking a curve travelled at constant speed, as a policy.

    The trajectory-tracking baseline of the RotorPy scenarios: RotorPy's geometric controller
    with its default gains, in its motor-speed mode (it diverges in ``cmd_ctbr``, see
    ``integrations.md``), following :class:`CurveTrajectory`. Fly it on a
    :class:`RotorPyQuadcopter` of the same vehicle built with ``input="motor_speeds"``.
    ``SE3Control`` keeps no memory between calls, so the policy's memory is passed through.

    Parameters
    ----------
    vehicle : str or Mapping
        The vehicle (name or RotorPy parameters, :func:`vehicle_params`): the controller's
        model of it.
    trajectory : CurveTrajectory
        The reference (anything with RotorPy's flat outputs ``update(t)``).
    """

    def __init__(self, vehicle: str | Mapping[str, Any], trajectory: Any) -> None:
        _require_rotorpy()
        from rotorpy.controllers.quadrotor_control import SE3Control

        if not callable(getattr(trajectory, "update", None)):
            raise TypeError(f"Expected `trajectory` to have update(t), got "
                            f"{type(trajectory).__name__}")
        self.params = vehicle_params(vehicle)
        self.trajectory = trajectory
        self.controller = SE3Control(self.params)

    def policy(self) -> Callable[[float, np.ndarray, Any], Step]:
        """A policy for :func:`vfnav.sim.simulate` with a :class:`RotorPyQuadcopter`.

        It reads ``p``, ``v``, ``R`` and ``w`` of the state (:func:`as_rotorpy_state`). The
        command is ``cmd_motor_speeds`` (n_rotors,), rad/s. Logged signals: ``reference``
        (3,) the reference position ``x_ref(t)``, m; ``tracking_error`` ``|p - x_ref|``, m;
        ``thrust`` SE3Control's ``cmd_thrust``, N.

        Returns
        -------
        callable
            ``policy(t, x, memory) -> vfnav.sim.Step``.
        """
        traj, ctrl = self.trajectory, self.controller

        def policy(t: float, x: np.ndarray, memory: Any) -> Step:
            flat = traj.update(t)
            out = ctrl.update(t, as_rotorpy_state(x), flat)
            ref = np.asarray(flat["x"], dtype=np.float64)
            return Step(u=np.asarray(out["cmd_motor_speeds"], dtype=np.float64),
                        memory=memory,
                        signals={"reference": ref,
                                 "tracking_error": float(np.linalg.norm(x[0:3] - ref)),
                                 "thrust": float(out["cmd_thrust"])})

        return policy
