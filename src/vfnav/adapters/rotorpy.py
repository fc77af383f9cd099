"""vfnav's quadcopter controller flying RotorPy's vehicles (optional extra ``rotorpy==3.0.0``).

RotorPy (https://github.com/spencerfolk/rotorpy) is an independent quadcopter simulator with
motor dynamics, rotor drag, translational lift and wind. This module connects it to vfnav:

- :class:`VectorFieldController` turns a :class:`vfnav.control.Quadcopter` (thrust and body
  rates, thesis Section 4.2.2) into a RotorPy controller in its ``cmd_ctbr`` abstraction:
  ``update(t, state, flat_output)`` returns ``cmd_thrust`` (N) and ``cmd_w`` (rad/s, body
  frame), plus valid ``cmd_q``, ``cmd_motor_speeds`` and ``cmd_moment`` so that RotorPy's
  ``Environment.run`` can log the flight. It reads only ``state['x']``, ``state['v']`` and
  ``state['q']``; never ``state['wind']`` (the true wind) nor anything else.
- :class:`CurveTrajectory` is the same curve travelled at constant speed (arc-length
  parametrized), as RotorPy flat outputs, for RotorPy's own ``SE3Control`` (the baseline, in
  its default motor-speed mode).
- :func:`fly` runs one flight: it drives ``vehicle.step(state, control, dt)`` itself, sets the
  wind from a RotorPy wind profile before every step (as ``rotorpy.simulate`` does), hands the
  controller a copy of the state without the wind, stops on non-finite values or divergence
  (RotorPy itself reports a diverged flight as TIMEOUT), and measures the distance to the curve
  with ``curve.closest`` afterwards. The result is a :class:`FlightResult`.
- :func:`run_scenario` is the one call a scenario or the command line needs: it builds the
  field, the controller and the vehicle, flies it, flies the SE3 baseline on the same vehicle,
  wind and start, and returns a :class:`ScenarioResult` with both flights and their metrics.

RotorPy facts this module relies on (``shared/design/integrations.md``): world z up, thrust
along body +z, quaternions scalar-last ``[x, y, z, w]`` with
``Rotation.from_quat(q).as_matrix()`` body to world, ``state['w']`` in the body frame. Its
``cmd_ctbr`` rate loop is only ``moment = J (-k_w (w - cmd_w))``, evaluated once per step, and
the shipped ``k_w`` values do not suit rate commands (hummingbird ``k_w = 1`` is far too slow,
crazyflie ``k_w = 200`` rings): :func:`vehicle_params` copies the parameter dict (a module
global in RotorPy) and sets ``k_w`` to :data:`DEFAULT_K_W`. The default initial rotor speeds
of ``Multirotor`` are the crazyflie's hover speed, above the hummingbird's maximum, so every
flight starts from an explicit :func:`hover_state`.

Drag. RotorPy's vehicles feel rotor drag (``-Omega_i K v_air`` at each hub) and parasitic drag;
vfnav's controller compensates a drag force ``f_d(v)`` in its reference acceleration. By
default :func:`run_scenario` gives it :func:`drag_model`, the still-air drag predicted from
the vehicle's own parameters at hover rotor speeds and level attitude: a model of the
vehicle, not a measurement of the wind. Without it the hummingbird flies about 2-3 cm off the
knot at 1.5 m/s instead of a few millimetres.

Example (the scenario entries ``rotorpy-knot``, ``rotorpy-knot-wind`` and
``rotorpy-crazyflie`` call this)::

    from vfnav import curves
    from vfnav.adapters import rotorpy as vr

    knot = curves.named("knot", scale=0.5, offset_z=1.5)
    res = vr.run_scenario(knot, speed=1.5, k_f=3.0, k_v=6.0, k_beta=15.0,
                          vehicle="hummingbird", wind=None, duration=10.0,
                          start=(0.0, 0.0, 1.0))
    res.t, res.position, res.D, res.signals      # the vector-field flight, (K,), (K, 3), (K,)
    res.metrics.rms, res.metrics.max             # distance to the curve after the transient, m
    res.baseline.D, res.baseline_metrics.rms     # RotorPy's SE3Control on the same curve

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
(72 ms motors). A flight that leaves the curve without going 20 m away still ends FINISHED:
judge it by its metrics.

``wind`` accepts ``None``, a constant wind vector ``(3,)`` in m/s, a mapping
``{"type": "constant", "vector": [wx, wy, wz]}`` or ``{"type": "sinusoid", "amplitudes":
[...], "frequencies": [...], "phase": [...]}`` (m/s, Hz, s), or any RotorPy wind profile (an
object with ``update(t, position) -> (3,)``); see :func:`make_wind`.
"""

from __future__ import annotations

import enum
import time
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from types import MappingProxyType
from typing import Any

import numpy as np

from .._validation import as_finite_scalar, as_nonnegative, as_points, as_positive, expected
from ..control import Quadcopter, QuadcopterCommand
from ..curves import Curve
from ..field import VectorField, gains
from ..rotations import as_quat, from_quat

__all__ = [
    "ROTORPY_VERSION",
    "VEHICLES",
    "DEFAULT_K_W",
    "DEFAULT_DT",
    "DIVERGENCE_DISTANCE",
    "MAX_SPEED",
    "MAX_BODY_RATE",
    "FlightStatus",
    "FlightMetrics",
    "FlightResult",
    "ScenarioResult",
    "VectorFieldController",
    "CurveTrajectory",
    "vehicle_params",
    "hover_state",
    "max_thrust",
    "drag_model",
    "make_wind",
    "fly",
    "flight_metrics",
    "run_scenario",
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

#: Default simulation step (s): RotorPy's default rate, 100 Hz; the controller runs every step.
DEFAULT_DT = 0.01

#: A flight counts as diverged when the vehicle is this far (m) beyond the curve's bounding
#: sphere (RotorPy's own FLY_AWAY threshold is a 20 m position error).
DIVERGENCE_DISTANCE = 20.0
#: Speed (m/s) above which a flight counts as diverged (RotorPy's OVER_SPEED threshold).
MAX_SPEED = 100.0
#: Body rate (rad/s) above which a flight counts as diverged (RotorPy's OVER_SPIN threshold).
MAX_BODY_RATE = 100.0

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


class _HoldTrajectory:
    """Flat outputs that hold a point (for controllers that ignore them)."""

    def __init__(self, point: np.ndarray) -> None:
        self.point = point

    def update(self, t: float) -> dict[str, Any]:
        z = np.zeros(3)
        return {"x": self.point.copy(), "x_dot": z, "x_ddot": z, "x_dddot": z, "x_ddddot": z,
                "yaw": 0.0, "yaw_dot": 0.0, "yaw_ddot": 0.0}


# ---------------------------------------------------------------------------------- results
class FlightStatus(enum.Enum):
    """How a RotorPy flight ended (RotorPy itself says TIMEOUT even for a diverged one)."""

    #: The requested duration was flown with every value finite.
    FINISHED = "finished"
    #: The state or the command became NaN or infinite (the last finite row is kept).
    NON_FINITE = "non_finite"
    #: The vehicle left the neighbourhood of the curve (see :data:`DIVERGENCE_DISTANCE`),
    #: or exceeded :data:`MAX_SPEED` or :data:`MAX_BODY_RATE`.
    DIVERGED = "diverged"


@dataclass(frozen=True)
class FlightMetrics:
    """Distance to the curve over a flight after its transient.

    Attributes
    ----------
    rms : float
        Root mean square of ``D`` for ``t >= t_from``, m.
    max : float
        Largest ``D`` for ``t >= t_from``, m.
    mean : float
        Mean ``D`` for ``t >= t_from``, m.
    final : float
        ``D`` at the last sample, m.
    t_from : float
        Start of the measured window (end of the transient), s.
    samples : int
        Number of samples in the window.
    mean_speed : float
        Mean speed ``|v|`` in the window, m/s.
    finite : bool
        Whether every logged value of the flight is finite.
    status : FlightStatus
        How the flight ended.
    """

    rms: float
    max: float
    mean: float
    final: float
    t_from: float
    samples: int
    mean_speed: float
    finite: bool
    status: FlightStatus


@dataclass(frozen=True)
class FlightResult:
    """A RotorPy flight, logged at every step (row ``k`` is the state at ``t[k]``).

    Attributes
    ----------
    t : numpy.ndarray, shape (K,)
        Times, s.
    position : numpy.ndarray, shape (K, 3)
        Position, m, world frame.
    velocity : numpy.ndarray, shape (K, 3)
        Velocity, m/s, world frame.
    quaternion : numpy.ndarray, shape (K, 4)
        Attitude, scalar-last ``[x, y, z, w]``, body to world.
    body_rates : numpy.ndarray, shape (K, 3)
        Measured body rates, rad/s, body frame.
    D : numpy.ndarray, shape (K,)
        Distance to the curve (``curve.closest``, global), m: the metric of both controllers.
    thrust : numpy.ndarray, shape (K,)
        Commanded collective thrust, N (RotorPy's ``cmd_thrust``).
    cmd_body_rates : numpy.ndarray, shape (K, 3)
        Commanded body rates, rad/s, body frame (``cmd_w``; SE3Control's own value in
        motor-speed mode, where RotorPy does not use it).
    rotor_speeds : numpy.ndarray, shape (K, n_rotors)
        Rotor speeds, rad/s.
    wind : numpy.ndarray, shape (K, 3)
        True wind, m/s, world frame: logged for reports, never shown to the controller.
    signals : Mapping[str, numpy.ndarray]
        Controller-specific signals, each ``(K, ...)``: for the vector field ``D_field``,
        ``s``, ``beta``, ``speed_error`` (``|Phi - v|``), ``Phi``, ``a_r``; for the SE3
        baseline ``x_ref`` and ``tracking_error`` (``|x - x_ref|``).
    status : FlightStatus
        How the flight ended.
    message : str
        Detail of the status.
    vehicle : str
        Vehicle name (or ``"custom"``).
    controller : str
        ``"vector_field"`` or ``"se3"`` (or the controller's class name).
    k_w : float
        Body-rate gain of RotorPy's rate loop used, 1/s.
    dt : float
        Step, s.
    wall_time : float
        Wall-clock time of the flight loop, s.
    """

    t: np.ndarray
    position: np.ndarray
    velocity: np.ndarray
    quaternion: np.ndarray
    body_rates: np.ndarray
    D: np.ndarray
    thrust: np.ndarray
    cmd_body_rates: np.ndarray
    rotor_speeds: np.ndarray
    wind: np.ndarray
    signals: Mapping[str, np.ndarray]
    status: FlightStatus
    message: str
    vehicle: str
    controller: str
    k_w: float
    dt: float
    wall_time: float

    @property
    def finite(self) -> bool:
        """Whether the flight ended normally with every logged value finite."""
        arrays = [self.position, self.velocity, self.quaternion, self.body_rates, self.D,
                  self.thrust, self.cmd_body_rates, self.rotor_speeds]
        arrays += [np.asarray(v, dtype=np.float64) for v in self.signals.values()]
        return self.status is not FlightStatus.NON_FINITE and all(
            bool(np.all(np.isfinite(a))) for a in arrays)

    def metrics(self, transient: float) -> FlightMetrics:
        """Distance metrics after the transient; see :func:`flight_metrics`.

        Parameters
        ----------
        transient : float
            Length of the transient, s.

        Returns
        -------
        FlightMetrics
            The metrics.
        """
        return flight_metrics(self, transient)


def flight_metrics(result: FlightResult, transient: float) -> FlightMetrics:
    """RMS, maximum and mean distance to the curve from ``t = transient`` on.

    Parameters
    ----------
    result : FlightResult
        A flight.
    transient : float
        Length of the transient, s (>= 0). A flight that ended before it gives NaN metrics.

    Returns
    -------
    FlightMetrics
        The metrics.
    """
    t0 = as_nonnegative(transient, "transient")
    m = result.t >= t0 - 1e-9 * max(1.0, t0)   # keep the sample at exactly t0
    D = result.D[m]
    speed = np.linalg.norm(result.velocity[m], axis=-1)
    nan = float("nan")
    return FlightMetrics(
        rms=float(np.sqrt(np.mean(D**2))) if D.size else nan,
        max=float(D.max()) if D.size else nan,
        mean=float(D.mean()) if D.size else nan,
        final=float(result.D[-1]) if result.D.size else nan,
        t_from=t0, samples=int(D.size),
        mean_speed=float(speed.mean()) if speed.size else nan,
        finite=result.finite, status=result.status)


@dataclass(frozen=True)
class ScenarioResult:
    """The vector-field flight of :func:`run_scenario` and its SE3 baseline.

    ``t``, ``position``, ``velocity``, ``D`` and ``signals`` are those of the vector-field
    flight (``flight``).

    Attributes
    ----------
    flight : FlightResult
        vfnav's controller on RotorPy.
    baseline : FlightResult or None
        RotorPy's SE3Control on the time-parametrized curve (None when not asked for).
    metrics : FlightMetrics
        Distance metrics of ``flight`` after ``transient``.
    baseline_metrics : FlightMetrics or None
        The same metrics of ``baseline``.
    transient : float
        Start of the measured window, s.
    settings : Mapping[str, Any]
        Everything the run used (vehicle, k_w, gains, speed, wind, start, dt, duration).
    """

    flight: FlightResult
    baseline: FlightResult | None
    metrics: FlightMetrics
    baseline_metrics: FlightMetrics | None
    transient: float
    settings: Mapping[str, Any] = field(default_factory=dict)

    @property
    def t(self) -> np.ndarray:
        """Times of the vector-field flight, s, shape (K,)."""
        return self.flight.t

    @property
    def position(self) -> np.ndarray:
        """Positions of the vector-field flight, m, shape (K, 3)."""
        return self.flight.position

    @property
    def velocity(self) -> np.ndarray:
        """Velocities of the vector-field flight, m/s, shape (K, 3)."""
        return self.flight.velocity

    @property
    def D(self) -> np.ndarray:
        """Distance to the curve of the vector-field flight, m, shape (K,)."""
        return self.flight.D

    @property
    def signals(self) -> Mapping[str, np.ndarray]:
        """Signals of the vector-field flight (see :class:`FlightResult`)."""
        return self.flight.signals


# ----------------------------------------------------------------------------------- flying
def _bounding_sphere(curve: Curve) -> tuple[np.ndarray, float]:
    _, pts = curve.sample()
    c = 0.5 * (pts.min(axis=0) + pts.max(axis=0))
    return c, float(np.max(np.linalg.norm(pts - c, axis=-1)))


def fly(
    curve: Curve,
    controller: Any,
    *,
    vehicle: str | Mapping[str, Any] = "hummingbird",
    duration: float,
    dt: float = DEFAULT_DT,
    start: Any = None,
    initial_state: Mapping[str, Any] | None = None,
    wind: Any = None,
    trajectory: Any = None,
    k_w: float | None = None,
    control_abstraction: str | None = None,
    aero: bool = True,
    divergence_distance: float = DIVERGENCE_DISTANCE,
    progress: Callable[[float], Any] | None = None,
) -> FlightResult:
    """Fly a RotorPy vehicle under a RotorPy-style controller and measure it against a curve.

    Each step of ``dt``: the wind profile sets ``state['wind']`` (as ``rotorpy.simulate``
    does), the controller gets ``update(t, state_without_wind, trajectory.update(t))``, and
    ``vehicle.step(state, control, dt)`` advances RotorPy's dynamics. The flight stops early
    when a value becomes non-finite or the vehicle diverges (``|x - c| > rho +
    divergence_distance`` for the curve's bounding sphere ``(c, rho)``, ``|v| > MAX_SPEED``
    or ``|w| > MAX_BODY_RATE``). Afterwards ``D`` is the global distance to the curve of every
    logged position.

    Parameters
    ----------
    curve : Curve
        Curve in 3D to measure against (static).
    controller : object
        ``update(t, state, flat_output) -> dict``: a :class:`VectorFieldController` or
        RotorPy's ``SE3Control``.
    vehicle : str or Mapping, optional
        Vehicle name of :data:`VEHICLES` or RotorPy parameters (see :func:`vehicle_params`).
    duration : float
        Flight time, s (> 0).
    dt : float, optional
        Step, s (default 0.01, RotorPy's 100 Hz); the controller runs every step.
    start : array_like, shape (3,), optional
        Start position, m: a level hover state there (:func:`hover_state`). Ignored when
        ``initial_state`` is given; one of the two is required.
    initial_state : Mapping, optional
        A full RotorPy state (``x``, ``v``, ``q``, ``w``, ``rotor_speeds``; ``wind`` is
        overwritten by the wind profile).
    wind : optional
        Wind specification, see :func:`make_wind`.
    trajectory : object, optional
        ``update(t) -> flat outputs`` for the controller (RotorPy's trajectory interface);
        default a hold at the start (the vector-field controller ignores it).
    k_w : float, optional
        Body-rate gain of RotorPy's ``cmd_ctbr`` rate loop, 1/s (default
        :data:`DEFAULT_K_W`).
    control_abstraction : str, optional
        RotorPy control abstraction; default the controller's ``control_abstraction``
        attribute, else ``"cmd_motor_speeds"`` (SE3Control's default mode).
    aero : bool, optional
        RotorPy's aerodynamic forces (drag, translational lift), default on.
    divergence_distance : float, optional
        Distance beyond the curve's bounding sphere that counts as divergence, m.
    progress : callable, optional
        ``progress(fraction)`` about once per percent of the flight.

    Returns
    -------
    FlightResult
        The logged flight with ``D`` and the status.
    """
    _require_rotorpy()
    from rotorpy.vehicles.multirotor import Multirotor

    if not isinstance(curve, Curve) or curve.dim != 3:
        raise TypeError("Expected `curve` to be a vfnav Curve in 3D, got "
                        f"{type(curve).__name__}")
    if not hasattr(controller, "update"):
        raise TypeError(f"Expected `controller` to have update(t, state, flat_output), got "
                        f"{type(controller).__name__}")
    params = vehicle_params(vehicle, k_w)
    name = vehicle if isinstance(vehicle, str) else "custom"
    duration = as_positive(duration, "duration")
    dt = as_positive(dt, "dt")
    margin = as_positive(divergence_distance, "divergence_distance")
    if initial_state is not None:
        state = {k: np.array(v, dtype=np.float64) for k, v in initial_state.items()}
        missing = {"x", "v", "q", "w", "rotor_speeds"} - set(state)
        if missing:
            raise expected("initial_state", "have keys x, v, q, w, rotor_speeds",
                           f"missing {sorted(missing)}")
        state.setdefault("wind", np.zeros(3))
    elif start is not None:
        state = hover_state(params, start)
    else:
        raise expected("start or initial_state", "be given", "neither")
    wind_profile = make_wind(wind)
    abstraction = control_abstraction or getattr(controller, "control_abstraction",
                                                 "cmd_motor_speeds")
    vehicle_model = Multirotor(params, initial_state=state, control_abstraction=abstraction,
                               aero=bool(aero))
    traj = trajectory if trajectory is not None else _HoldTrajectory(state["x"].copy())
    if hasattr(controller, "reset"):
        controller.reset()
    is_vf = isinstance(controller, VectorFieldController)
    center, rho = _bounding_sphere(curve)

    n_steps = max(1, int(np.ceil(duration / dt - 1e-9)))
    nr = len(state["rotor_speeds"])
    T = np.empty(n_steps + 1)
    X, V, W, WIND = (np.empty((n_steps + 1, 3)) for _ in range(4))
    Q = np.empty((n_steps + 1, 4))
    OM = np.empty((n_steps + 1, nr))
    THR = np.empty(n_steps + 1)
    CW = np.empty((n_steps + 1, 3))
    sig: dict[str, list[Any]] = {}
    status, message = FlightStatus.FINISHED, f"flew {duration:g} s"
    every = max(1, n_steps // 100)
    t_wall = time.perf_counter()
    K = 0   # rows logged so far
    for k in range(n_steps + 1):
        t = k * dt
        state["wind"] = (np.zeros(3) if wind_profile is None
                         else np.asarray(wind_profile.update(t, state["x"]), dtype=np.float64))
        seen = {key: state[key].copy() for key in ("x", "v", "q", "w")}  # no wind
        flat = traj.update(t)
        u = controller.update(t, seen, flat)
        T[k], X[k], V[k], Q[k], W[k], WIND[k] = (t, state["x"], state["v"], state["q"],
                                                 state["w"], state["wind"])
        OM[k] = state["rotor_speeds"]
        THR[k] = float(u.get("cmd_thrust", np.nan))
        CW[k] = np.asarray(u.get("cmd_w", np.full(3, np.nan)), dtype=np.float64)
        if is_vf:
            cmd = controller.last_command
            rec = cmd.field
            row = {"D_field": float(rec.distance), "s": float(rec.s), "beta": cmd.beta,
                   "speed_error": float(np.linalg.norm(rec.velocity - state["v"])),
                   "Phi": np.array(rec.velocity), "a_r": np.array(cmd.a_r)}
        else:
            row = {"x_ref": np.asarray(flat["x"], dtype=np.float64),
                   "tracking_error": float(np.linalg.norm(state["x"] - flat["x"]))}
        if not (np.isfinite(THR[k]) and np.all(np.isfinite(CW[k]))
                and all(np.all(np.isfinite(np.asarray(val, dtype=np.float64)))
                        for val in row.values())):
            status, message = FlightStatus.NON_FINITE, f"non-finite command at t = {t:.3f} s"
            break   # row k is not kept
        for key, val in row.items():
            sig.setdefault(key, []).append(val)
        K = k + 1
        if k == n_steps:
            break
        if progress is not None and k % every == 0:
            progress(k / n_steps)
        new = vehicle_model.step(state, u, dt)
        if not all(np.all(np.isfinite(new[key]))
                   for key in ("x", "v", "q", "w", "rotor_speeds")):
            status = FlightStatus.NON_FINITE
            message = f"non-finite state after t = {t:.3f} s"
            break
        if (np.linalg.norm(new["x"] - center) > rho + margin
                or np.linalg.norm(new["v"]) > MAX_SPEED
                or np.linalg.norm(new["w"]) > MAX_BODY_RATE):
            status = FlightStatus.DIVERGED
            message = (f"diverged after t = {t:.3f} s: x = {np.round(new['x'], 3).tolist()}, "
                       f"|v| = {np.linalg.norm(new['v']):.3g} m/s, "
                       f"|w| = {np.linalg.norm(new['w']):.3g} rad/s")
            break   # the offending state is not logged
        state = new
    wall = time.perf_counter() - t_wall
    if progress is not None:
        progress(1.0)
    pos = X[:K]
    D = curve.closest(pos).distance if K else np.empty(0)
    signals = MappingProxyType({key: np.asarray(v, dtype=np.float64) for key, v in sig.items()})
    ctrl_name = "vector_field" if is_vf else (
        "se3" if type(controller).__name__ == "SE3Control" else type(controller).__name__)
    return FlightResult(
        t=T[:K], position=pos, velocity=V[:K], quaternion=Q[:K], body_rates=W[:K],
        D=np.asarray(D, dtype=np.float64), thrust=THR[:K], cmd_body_rates=CW[:K],
        rotor_speeds=OM[:K], wind=WIND[:K], signals=signals, status=status, message=message,
        vehicle=name, controller=ctrl_name, k_w=float(params["k_w"]), dt=dt, wall_time=wall)


def run_scenario(
    curve: Curve,
    speed: float,
    k_f: float,
    k_v: float,
    k_beta: float,
    vehicle: str | Mapping[str, Any] = "hummingbird",
    wind: Any = None,
    duration: float = 20.0,
    *,
    start: Any = None,
    k_w: float | None = None,
    dt: float = DEFAULT_DT,
    drag: Any = "model",
    heading: Any = 0.0,
    local_search: bool = False,
    window: float | None = None,
    baseline: bool = True,
    transient: float | None = None,
    progress: Callable[[float], Any] | None = None,
) -> ScenarioResult:
    """Fly vfnav's controller on a RotorPy vehicle along a curve, and the SE3 baseline.

    The field is ``VectorField(curve, speed, gains.atan(k_f))``; the controller
    ``control.Quadcopter(field, mass, k_v, k_beta, drag, heading, thrust_max,
    local_search)`` with the vehicle's mass and largest thrust, wrapped in a
    :class:`VectorFieldController` (``cmd_ctbr``). The baseline is RotorPy's ``SE3Control``
    (default gains, motor-speed mode) tracking :class:`CurveTrajectory` at the same speed,
    starting at the closest point to the start, on the same vehicle, wind and start. Both are
    measured by the distance to the curve.

    Parameters
    ----------
    curve : Curve
        Static curve in 3D, m.
    speed : float
        Field speed ``v_r`` (and the baseline's speed along the curve), m/s.
    k_f : float
        Gain of the field's ``atan`` G function, 1/m.
    k_v : float
        Velocity gain of (4.3), 1/s.
    k_beta : float
        Attitude gain of (4.18), rad/s.
    vehicle : str or Mapping, optional
        ``"hummingbird"`` (0.5 kg), ``"crazyflie"`` (30 g, slow motors, thrust/weight about 2:
        the harder plant) or RotorPy parameters.
    wind : optional
        Wind specification (:func:`make_wind`): None, a vector (3,) m/s, a mapping, or a
        RotorPy wind profile.
    duration : float, optional
        Flight time, s.
    start : array_like, shape (3,), optional
        Start position, m (level hover). Default: the curve's first point
        ``r(s0) + (0.3, 0.3, -0.3)`` m.
    k_w : float, optional
        Body-rate gain of RotorPy's rate loop, 1/s (default :data:`DEFAULT_K_W`).
    dt : float, optional
        Step, s.
    drag : "model", float, callable or None, optional
        Drag the controller compensates: ``"model"`` (default) :func:`drag_model` of the
        vehicle; a number ``k_d`` (N s/m) or a callable ``f_d(v)`` as in
        :class:`vfnav.control.Quadcopter`; None or 0 for none.
    heading : float, "field" or callable, optional
        Heading reference of the controller (rad); the baseline's yaw is 0.
    local_search : bool, optional
        Local closest-point search (needed on self-intersecting curves such as the eight of
        (5.7)).
    window : float, optional
        Half window of the local search, in the curve's parameter.
    baseline : bool, optional
        Also fly the SE3 baseline (default True).
    transient : float, optional
        Start of the measured window, s; default ``min(5, duration / 2)``.
    progress : callable, optional
        ``progress(fraction)`` over both flights.

    Returns
    -------
    ScenarioResult
        Both flights, their metrics and the settings.
    """
    _require_rotorpy()
    from rotorpy.controllers.quadrotor_control import SE3Control

    if not isinstance(curve, Curve) or curve.dim != 3:
        raise TypeError("Expected `curve` to be a vfnav Curve in 3D, got "
                        f"{type(curve).__name__}")
    params = vehicle_params(vehicle, k_w)
    duration = as_positive(duration, "duration")
    t_tr = min(5.0, duration / 2) if transient is None else as_nonnegative(transient, "transient")
    if start is None:
        s0 = curve.interval[0]
        p0 = np.asarray(curve.point(s0), dtype=np.float64).reshape(3) + np.array([0.3, 0.3, -0.3])
    else:
        p0 = as_points(start, 3, "start").reshape(3)
    if isinstance(drag, str):
        if drag != "model":
            raise TypeError(f"Unknown drag {drag!r}; expected 'model', a number, a callable "
                            "or None")
        drag_fn: Any = drag_model(params)
    else:
        drag_fn = 0.0 if drag is None else drag
    field_ = VectorField(curve, speed=speed, gain=gains.atan(k_f=k_f))
    quad = Quadcopter(field_, params["mass"], k_v=k_v, k_beta=k_beta, drag=drag_fn,
                      heading=heading, thrust_max=max_thrust(params),
                      local_search=local_search, window=window)

    def part(lo: float, hi: float) -> Callable[[float], Any] | None:
        if progress is None:
            return None
        return lambda f: progress(lo + (hi - lo) * f)

    vf = fly(curve, VectorFieldController(quad, params), vehicle=params, duration=duration,
             dt=dt, start=p0, wind=wind, progress=part(0.0, 0.5 if baseline else 1.0))
    vf = _renamed(vf, vehicle)
    base = None
    if baseline:
        traj = CurveTrajectory(curve, speed, start=p0)
        base = fly(curve, SE3Control(params), vehicle=params, duration=duration, dt=dt,
                   start=p0, wind=wind, trajectory=traj, progress=part(0.5, 1.0))
        base = _renamed(base, vehicle)
    wind_desc = None if wind is None else repr(make_wind(wind))
    settings = MappingProxyType({
        "vehicle": vehicle if isinstance(vehicle, str) else "custom", "k_w": params["k_w"],
        "speed": float(speed), "k_f": float(k_f), "k_v": float(k_v), "k_beta": float(k_beta),
        "drag": "model" if isinstance(drag, str) else drag, "heading": heading,
        "local_search": bool(local_search), "wind": wind_desc, "start": p0.tolist(),
        "dt": dt, "duration": duration, "rotorpy": ROTORPY_VERSION})
    return ScenarioResult(
        flight=vf, baseline=base, metrics=vf.metrics(t_tr),
        baseline_metrics=None if base is None else base.metrics(t_tr), transient=t_tr,
        settings=settings)


def _renamed(res: FlightResult, vehicle: Any) -> FlightResult:
    """The same flight with the vehicle's name (fly() saw only the parameter copy)."""
    import dataclasses

    return dataclasses.replace(res, vehicle=vehicle if isinstance(vehicle, str) else "custom")
