"""Many robots of one kind stepped together: K copies of one closed loop in one array loop.

:func:`simulate` runs one robot; a campaign of K robots of the same scenario (a Monte Carlo of
initial states, a figure of many trajectories) spends most of its time in per-step Python
overhead that a batch shares. :func:`simulate_batch` steps K robots at once with the same
maths as :func:`simulate`, the same zero-order hold and the same model steps, and agrees with
K single runs to rounding (the tests ask 1e-9):

- the controller's law is the one of the single run, on arrays: the field is queried for the
  K positions in one call (``field.velocity`` or ``field.evaluate`` on ``(K, n)``), the
  ground robots' feedback linearization (2.1) and wheel map (5.9) take ``(K, 2)`` arrays,
  the quadcopter's thrust and body rates come from :meth:`vfnav.control.Quadcopter.commands`
  (its compiled step for the K vehicles in one compiled loop, rows shared between threads);
- the model's step is the single run's, on arrays (RK4 for the integrators, exact arcs for
  ground robots, :func:`vfnav.sim.models.quadcopter_step` for the quadcopter).

Covered: :class:`vfnav.control.SingleIntegrator` on :class:`SingleIntegrator`,
:class:`vfnav.control.DifferentialDrive` on :class:`Unicycle`, :class:`vfnav.control.SkidSteer`
on :class:`SkidSteer`, :class:`vfnav.control.Quadcopter` on :class:`Quadcopter`, with the
global closest point (the local search keeps a memory per robot: use :func:`simulate`), an
input disturbance and (quadcopter) a force disturbance per robot. No saturation, failure
intervals or divergence stop: a robot whose state stops being finite stays NaN.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from vfnav._validation import as_finite_array, as_positive, expected
from vfnav.sim.models import Quadcopter, SingleIntegrator, SkidSteer, Unicycle, quadcopter_step
from vfnav.sim.simulate import MAX_LOG_BYTES, STEP_RATIO_TOLERANCE

__all__ = ["BatchResult", "simulate_batch"]


@dataclass(frozen=True, kw_only=True)
class BatchResult:
    """K trajectories logged at the controller rate.

    Attributes
    ----------
    t : numpy.ndarray, shape (N,)
        Times, s.
    x : numpy.ndarray, shape (N, K, state_dim)
        States.
    u : numpy.ndarray, shape (N, K, input_dim)
        Applied inputs (command plus disturbance).
    u_command : numpy.ndarray, shape (N, K, input_dim)
        Commands.
    """

    t: np.ndarray
    x: np.ndarray
    u: np.ndarray
    u_command: np.ndarray


def _command_fn(model: Any, controller: Any) -> Callable[[float, np.ndarray], np.ndarray]:
    """The controller's law on K states, ``(t, X (K, state_dim)) -> U (K, input_dim)``."""
    from vfnav import control
    from vfnav.control.ground import feedback_linearization, limit_body_command
    from vfnav.sim.models import control_point, skid_steer_wheel_speeds

    guidance = getattr(controller, "guidance", None)
    if guidance is not None and guidance.local_search:
        raise expected("controller", "use the global closest point (local search keeps a "
                                     "memory per robot: use vfnav.sim.simulate)", "local_search")
    pairs = ((control.SkidSteer, SkidSteer), (control.DifferentialDrive, Unicycle),
             (control.SingleIntegrator, SingleIntegrator), (control.Quadcopter, Quadcopter))
    for ctl_type, model_type in pairs:
        if isinstance(controller, ctl_type):
            if type(model) is not model_type:
                raise expected("model", f"be a vfnav.sim.{model_type.__name__} for "
                                        f"{ctl_type.__name__}", type(model).__name__)
            break
    else:
        raise expected("controller", "be vfnav.control.SingleIntegrator, DifferentialDrive, "
                                     "SkidSteer or Quadcopter", type(controller).__name__)
    field = getattr(controller, "field", None) or guidance.field
    if isinstance(controller, control.Quadcopter):
        def quad(t: float, X: np.ndarray) -> np.ndarray:
            return controller.commands(t, X)[0]

        return quad
    if isinstance(controller, control.SingleIntegrator):
        def velocity(t: float, X: np.ndarray) -> np.ndarray:
            return np.asarray(field.velocity(X, t), dtype=np.float64)

        return velocity
    d = controller.d
    skid = isinstance(controller, control.SkidSteer)
    if controller.rate_limited:
        raise expected("controller", "have no acceleration limits (they keep the previous "
                                     "command per robot: use vfnav.sim.simulate)",
                       "accel_max or alpha_max")

    def ground(t: float, X: np.ndarray) -> np.ndarray:
        rec = field.evaluate(control_point(X, d), t)
        F = np.asarray(rec.velocity)
        body = limit_body_command(feedback_linearization(F, X[:, 2], d), F, X[:, 2], d,   # (2.1)
                                  controller.v_max, controller.omega_max, controller.reverse)
        return skid_steer_wheel_speeds(body, controller.a, controller.b) if skid else body

    return ground


def _per_robot(fns: Sequence[Any] | None, K: int, name: str) -> list[Any] | None:
    if fns is None:
        return None
    fns = list(fns)
    if len(fns) != K or not all(f is None or callable(f) for f in fns):
        raise expected(name, f"be a sequence of {K} callables (t, x) or None", len(fns))
    return fns if any(f is not None for f in fns) else None


def simulate_batch(
    model: Any,
    controller: Any,
    X0: Any,
    duration: float,
    *,
    dt: float = 0.001,
    control_dt: float | None = None,
    disturbances: Sequence[Callable[[float, np.ndarray], Any] | None] | None = None,
    force_disturbances: Sequence[Callable[[float, np.ndarray], Any] | None] | None = None,
) -> BatchResult:
    """Simulate K robots of one kind under one controller, stepped together.

    The same loop as :func:`vfnav.sim.simulate` (controller at ``t = 0, control_dt, ...`` and
    at the end, its command held; the model stepped by ``dt``), for the K rows of ``X0`` at
    once. Row ``k`` equals ``simulate(model_k, controller.policy(), X0[k], ...)`` to rounding,
    where ``model_k`` is ``model`` with ``force_disturbances[k]``.

    Parameters
    ----------
    model : SingleIntegrator, Unicycle, SkidSteer or Quadcopter
        The robots' model (without a ``force_disturbance`` of its own: give one per robot).
    controller : vfnav.control.SingleIntegrator, DifferentialDrive, SkidSteer or Quadcopter
        The controller of every robot.
    X0 : array_like, shape (K, state_dim)
        Initial states.
    duration : float
        Length of the run, s (> 0); it ends at ``ceil(duration / dt) dt``.
    dt : float, optional
        Integration step, s (default 0.001).
    control_dt : float, optional
        Controller period, s: an integer multiple of ``dt`` (default ``dt``).
    disturbances : sequence of callable, optional
        Per robot ``d_k(t, x) -> (input_dim,)`` added to its command at every step, or None.
    force_disturbances : sequence of callable, optional
        Per robot (quadcopter) ``delta_tau_k(t, x) -> (3,)``, N, world frame, or None.

    Returns
    -------
    BatchResult
        Times ``(N,)``, states ``(N, K, state_dim)``, inputs ``(N, K, input_dim)``.
    """
    command = _command_fn(model, controller)
    n, m = int(model.state_dim), int(model.input_dim)
    X = as_finite_array(X0, "X0")
    if X.ndim != 2 or X.shape[1] != n:
        raise expected("X0", f"have shape (K, {n})", X.shape)
    K = X.shape[0]
    duration = as_positive(duration, "duration")
    dt = as_positive(dt, "dt")
    ratio = 1
    if control_dt is not None:
        r = as_positive(control_dt, "control_dt") / dt
        ratio = round(r)
        if ratio < 1 or abs(r - ratio) > STEP_RATIO_TOLERANCE * ratio:
            raise expected("control_dt", f"be an integer multiple of dt = {dt:g}", control_dt)
    dist = _per_robot(disturbances, K, "disturbances")
    force = _per_robot(force_disturbances, K, "force_disturbances")
    is_quad = isinstance(model, Quadcopter)
    if is_quad and model.force_disturbance is not None:
        raise expected("model", "have no force_disturbance (give force_disturbances, one per "
                                "robot)", repr(model.force_disturbance))
    if force is not None and not is_quad:
        raise expected("force_disturbances", "be given for a Quadcopter only", type(model).__name__)
    if is_quad and model.k_d is None:
        raise expected("model", "have a linear drag k_d for a batch", repr(model.drag))
    n_steps = max(1, math.ceil(duration / dt * (1.0 - STEP_RATIO_TOLERANCE)))
    N = -(-n_steps // ratio) + 1
    if 8 * N * K * (n + 2 * m) > MAX_LOG_BYTES:
        raise expected("duration", f"log at most {MAX_LOG_BYTES / 2**30:g} GiB for {K} robots",
                       duration)
    T = np.empty(N)
    XS = np.empty((N, K, n))
    US = np.empty((N, K, m))
    UC = np.empty((N, K, m))
    zeros3 = np.zeros((K, 3))

    def applied(t: float, X: np.ndarray, U: np.ndarray) -> np.ndarray:
        if dist is None:
            return U
        W = np.zeros((K, m))
        for k, f in enumerate(dist):
            if f is not None:
                W[k] = np.asarray(f(t, X[k]), dtype=np.float64)
        return U + W

    def step(t: float, X: np.ndarray, U: np.ndarray) -> np.ndarray:
        if not is_quad:
            return model.step(t, X, U, dt)
        F = zeros3
        if force is not None:
            F = np.zeros((K, 3))
            for k, f in enumerate(force):
                if f is not None:
                    F[k] = np.asarray(f(t, X[k]), dtype=np.float64)
        return quadcopter_step(X, U, dt, F, model)

    k = 0
    i = 0
    U_cmd = np.zeros((K, m))
    while True:
        t = i * dt
        if i % ratio == 0 or i == n_steps:
            U_cmd = np.asarray(command(t, X), dtype=np.float64)
            U_app = applied(t, X, U_cmd)
            T[k], XS[k], US[k], UC[k] = t, X, U_app, U_cmd
            k += 1
            if i == n_steps:
                break
        else:
            U_app = applied(t, X, U_cmd)
        X = step(t, X, U_app)
        i += 1
    return BatchResult(t=T[:k], x=XS[:k], u=US[:k], u_command=UC[:k])
