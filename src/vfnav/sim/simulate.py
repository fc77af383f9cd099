"""Fixed-step simulation of a model under a policy running at its own rate (zero-order hold)."""

from __future__ import annotations

import math
from collections import deque
from collections.abc import Callable, Sequence
from types import MappingProxyType
from typing import Any

import numpy as np

from vfnav._validation import as_finite_array, as_positive, check_interval, expected
from vfnav.sim._types import Model, ModelBase, Policy, SimResult, Step, StopReason
from vfnav.sim.sensing import Measurement

__all__ = ["simulate"]

#: Relative slack when checking that ``control_dt`` is an integer multiple of ``dt`` and when
#: counting the steps of ``duration`` (absorbs the rounding of decimal step sizes like 0.001).
STEP_RATIO_TOLERANCE = 1e-9
#: Most integration steps one call may take (about an hour of a light model at 1 us a step);
#: more is refused before any work, with the count.
MAX_STEPS = 4_000_000_000
#: Most memory the logged rows may take, bytes (a third of the 24 GiB machines vfnav is tested
#: on); more is refused before any work, with the estimate.
MAX_LOG_BYTES = 8 * 2**30


def _as_radius(x: Any) -> float:
    try:
        v = float(x)
    except (TypeError, ValueError) as exc:
        raise expected("divergence_radius", "be a real number", repr(x)) from exc
    if math.isnan(v) or v <= 0.0:
        raise expected("divergence_radius", "be > 0 (inf disables the check)", v)
    return v


def _make_saturation(
    saturation: Any, m: int
) -> Callable[[np.ndarray], np.ndarray] | None:
    """Turn the ``saturation`` argument into a function ``u -> u_saturated``."""
    if saturation is None:
        return None
    if callable(saturation):

        def custom(u: np.ndarray) -> np.ndarray:
            out = np.asarray(saturation(u), dtype=np.float64)
            if out.shape != (m,):
                raise expected("saturation", f"return shape ({m},)", out.shape)
            return out

        return custom
    try:
        a = np.asarray(saturation, dtype=np.float64)
    except (TypeError, ValueError) as exc:
        raise expected(
            "saturation", "be a number, an array or a callable", repr(saturation)
        ) from exc
    if np.any(np.isnan(a)):
        raise expected("saturation", "contain no NaN", a)
    if a.ndim == 0:
        bound = float(a)
        if bound < 0.0:
            raise expected("saturation", "be >= 0", bound)

        def norm_clip(u: np.ndarray) -> np.ndarray:
            n = float(np.linalg.norm(u))
            return u * (bound / n) if n > bound else u

        return norm_clip
    if a.shape == (m,):
        if np.any(a < 0.0):
            raise expected("saturation", "have bounds >= 0", a)
        lo, hi = -a, a
    elif a.shape == (2, m):
        lo, hi = a[0], a[1]
        if np.any(lo > hi):
            raise expected("saturation", "have lower <= upper bounds", a)
    else:
        raise expected("saturation", f"be a number or have shape ({m},) or (2, {m})", a.shape)

    def box_clip(u: np.ndarray) -> np.ndarray:
        return np.clip(u, lo, hi)

    return box_clip


def _step_ratio(period: float, dt: float, name: str) -> int:
    """``period / dt`` as an integer >= 1, or the error naming ``name``."""
    r = period / dt
    ratio = round(r)
    if ratio < 1 or abs(r - ratio) > STEP_RATIO_TOLERANCE * ratio:
        raise expected(name, f"be an integer multiple of dt = {dt:g}", period)
    return ratio


def _check_model(model: Any) -> None:
    if not isinstance(model, Model):
        raise expected(
            "model",
            "have state_dim, input_dim, derivative, step and position",
            type(model).__name__,
        )
    for attr in ("state_dim", "input_dim"):
        v = getattr(model, attr)
        if isinstance(v, bool) or not isinstance(v, (int, np.integer)) or v < 1:
            raise expected(f"model.{attr}", "be an integer >= 1", repr(v))


class _SignalLog:
    """Collects the policy's signals, checking the keys and shapes stay the same."""

    def __init__(self) -> None:
        self.rows: list[dict[str, np.ndarray]] = []
        self.shapes: dict[str, tuple[int, ...]] | None = None

    def add(self, signals: Any, t: float) -> None:
        try:
            row = {str(k): np.asarray(v) for k, v in dict(signals).items()}
        except (TypeError, ValueError) as exc:
            raise expected(
                "policy", "return signals as a mapping of arrays", repr(signals)
            ) from exc
        shapes = {k: v.shape for k, v in row.items()}
        if self.shapes is None:
            self.shapes = shapes
        elif shapes != self.shapes:
            raise expected(
                "policy",
                f"return the same signal keys and shapes every call ({self.shapes})",
                f"{shapes} at t = {t:g}",
            )
        self.rows.append(row)

    def add_nan(self) -> None:
        assert self.shapes is not None
        self.rows.append({k: np.full(s, np.nan) for k, s in self.shapes.items()})

    def stacked(self) -> MappingProxyType[str, np.ndarray]:
        keys = self.shapes or {}
        return MappingProxyType({k: np.stack([r[k] for r in self.rows]) for k in keys})


def _distance(diff: np.ndarray) -> float:
    """``||diff||`` without overflow: a diverging state's squares overflow long before it does
    (and ``pos - center`` that overflows is infinite, beyond every radius, without a warning)."""
    big = float(np.max(np.abs(diff))) if diff.size else 0.0
    if not 0.0 < big < np.inf:
        return big
    return big * float(np.linalg.norm(diff / big))


def simulate(
    model: Model,
    policy: Policy,
    x0: Any,
    duration: float,
    *,
    dt: float = 0.001,
    control_dt: float | None = None,
    memory0: Any = None,
    disturbance: Callable[[float, np.ndarray], Any] | None = None,
    failures: Sequence[tuple[float, float]] = (),
    saturation: Any = None,
    divergence_radius: float = 1e6,
    divergence_center: Any = None,
    progress: Callable[[float], Any] | None = None,
    measurement: Measurement | None = None,
    delay: float = 0.0,
) -> SimResult:
    """Simulate ``model`` under ``policy`` with fixed steps and a zero-order-hold controller.

    The policy runs at ``t = 0, control_dt, 2 control_dt, ...``; its command is held until the
    next call. The dynamics advance in steps of ``dt`` with ``model.step`` (RK4 with the input
    held, or the model's exact step). At every step the applied input is

        ``u = limit(fail(saturate(u_command + disturbance(t, x))))``

    where ``fail`` zeroes the input inside a failure interval and ``limit`` is the model's own
    :meth:`~vfnav.sim.ModelBase.limit_input`. The run stops early when the state or a command is
    not finite (``NON_FINITE``), when ``|model.position(x) - divergence_center|`` exceeds
    ``divergence_radius`` or
    the model's own ``diverged(x)`` hook (if it has one, see
    :meth:`~vfnav.sim.ModelBase.diverged`) returns a message (``DIVERGED``), or when the policy
    asks to (``STOPPED_BY_POLICY``, or ``BLOCKED`` when its field is blocked). Logging is at
    the control
    rate; see :class:`SimResult` for the rows. Everything is deterministic.

    With ``measurement``, the policy does not see the true state: it gets the state sampled at
    the last measurement instant (``0, 1/rate, 2/rate, ...``), its velocity estimated from the
    sampled positions if asked (:class:`~vfnav.sim.Measurement`). With ``delay``, a command
    computed at ``t`` reaches the robot at the first integration step at or after
    ``t + delay``; before the first one arrives the command is zero. The log keeps the true
    state, the command as computed and the input as applied.

    Parameters
    ----------
    model : Model
        The robot model (:class:`~vfnav.sim.Quadcopter`, :class:`~vfnav.sim.Unicycle` ...).
    policy : callable
        ``policy(t, x, memory) -> Step`` (or a plain command array, read as ``Step(u)``), with
        ``t`` in s, ``x`` of shape ``(state_dim,)`` (a copy) and the memory the previous call
        returned (``memory0`` at the first call).
    x0 : array_like, shape (state_dim,)
        Initial state.
    duration : float
        Length of the run, s (> 0). The run ends at ``ceil(duration / dt) dt``.
    dt : float, optional
        Integration step, s (> 0, default 0.001).
    control_dt : float, optional
        Controller period, s: an integer multiple of ``dt`` (default ``dt``).
    memory0 : Any, optional
        Memory given to the first policy call (default ``None``).
    disturbance : callable, optional
        ``d(t, x) -> (input_dim,)`` added to the command at each integration step; see
        :mod:`vfnav.sim.disturbances`.
    failures : sequence of (float, float), optional
        Intervals ``[t_start, t_end)``, s, during which the applied input is zero (a motion
        failure: the robot is stopped whatever the controller asks).
    saturation : float, array_like or callable, optional
        Limit on the applied input (after the disturbance): a number is a bound on its norm,
        an array of shape ``(input_dim,)`` bounds each channel by ``|u_i| <= b_i``, an array of
        shape ``(2, input_dim)`` gives lower and upper bounds per channel (``inf`` allowed), a
        callable ``u -> u`` does anything else. Default ``None``: no saturation.
    divergence_radius : float, optional
        Stop with ``DIVERGED`` when the position is farther than this from
        ``divergence_center``, m (default 1e6; ``inf`` disables the check).
    divergence_center : array_like, shape (n,), optional
        Centre of the divergence ball in the space of ``model.position``, m (default: the
        origin). Put it on the curve for a curve far from the origin.
    progress : callable, optional
        ``progress(fraction)`` with ``fraction`` in [0, 1], called about once per thousandth
        of the run (e.g. to drive a progress bar).
    measurement : Measurement, optional
        Pose stream the policy sees (rate and velocity estimate); default ``None``: the policy
        gets the true state at each of its calls.
    delay : float, optional
        Transport delay of the commands, s (>= 0, default 0), rounded up to whole steps ``dt``.

    Returns
    -------
    SimResult
        Times ``(K,)``, states ``(K, state_dim)``, applied and commanded inputs
        ``(K, input_dim)``, stacked signals ``(K, ...)``, the stop reason and its message.

    Raises
    ------
    ValueError
        For a bad argument (named in the message), or a policy, disturbance or model returning
        arrays of the wrong shape; for a run of more than :data:`MAX_STEPS` steps or whose log
        would take more than :data:`MAX_LOG_BYTES` (before any step).
    """
    _check_model(model)
    n, m = int(model.state_dim), int(model.input_dim)
    if not callable(policy):
        raise expected("policy", "be callable (t, x, memory) -> Step", repr(policy))
    check_state = getattr(model, "check_state", None)
    if check_state is not None:
        x = np.asarray(check_state(x0, "x0"), dtype=np.float64)
    else:
        x = ModelBase.check_state(model, x0, "x0")  # type: ignore[arg-type]
    duration = as_positive(duration, "duration")
    dt = as_positive(dt, "dt")
    if control_dt is None:
        ratio = 1
    else:
        control_dt = as_positive(control_dt, "control_dt")
        ratio = _step_ratio(control_dt, dt, "control_dt")
    observe = None
    m_ratio = 1
    if measurement is not None:
        if not isinstance(measurement, Measurement):
            raise expected("measurement", "be a vfnav.sim.Measurement",
                           type(measurement).__name__)
        m_ratio = _step_ratio(measurement.period, dt, "measurement.rate (its period)")
        observe = measurement.observer(model)
    try:
        delay = float(delay)
    except (TypeError, ValueError) as exc:
        raise expected("delay", "be a number of seconds", repr(delay)) from exc
    if not (math.isfinite(delay) and delay >= 0.0):
        raise expected("delay", "be finite and >= 0 s", delay)
    delay_steps = max(0, math.ceil(delay / dt * (1.0 - STEP_RATIO_TOLERANCE)))
    if disturbance is not None and not callable(disturbance):
        raise expected("disturbance", "be callable (t, x) -> (input_dim,)", repr(disturbance))
    try:
        fail_list = list(failures)
    except TypeError as exc:
        raise expected("failures", "be a sequence of (start, end) pairs", repr(failures)) from exc
    fails = tuple(check_interval(f, f"failures[{i}]") for i, f in enumerate(fail_list))
    saturate = _make_saturation(saturation, m)
    radius = _as_radius(divergence_radius)
    if progress is not None and not callable(progress):
        raise expected("progress", "be callable (fraction)", repr(progress))
    limit = getattr(model, "limit_input", None)
    diverged = getattr(model, "diverged", None)

    center = None
    if divergence_center is not None:
        p0 = np.asarray(model.position(x), dtype=np.float64)
        center = as_finite_array(divergence_center, "divergence_center")
        if center.shape != p0.shape:
            raise expected("divergence_center", f"have shape {p0.shape}", center.shape)
    steps = duration / dt * (1.0 - STEP_RATIO_TOLERANCE)
    if not steps <= MAX_STEPS:
        raise expected("duration", f"be at most {MAX_STEPS:.2g} steps of dt = {dt:g} s "
                                   f"(duration / dt = {steps:.3g})", duration)
    n_steps = max(1, math.ceil(steps))
    k_max = -(-n_steps // ratio) + 1
    log_bytes = 8 * k_max * (1 + n + 2 * m)
    if log_bytes > MAX_LOG_BYTES:
        raise expected("duration", f"log at most {MAX_LOG_BYTES / 2**30:g} GiB of rows at "
                                   f"control_dt = {dt * ratio:g} s (this run: "
                                   f"{log_bytes / 2**30:.3g} GiB before the signals)", duration)
    T = np.empty(k_max)
    X = np.empty((k_max, n))
    U = np.empty((k_max, m))
    UC = np.empty((k_max, m))
    log = _SignalLog()
    k = 0
    zeros = np.zeros(m)

    def applied(t: float, x: np.ndarray, u_cmd: np.ndarray) -> np.ndarray:
        u = u_cmd
        if disturbance is not None:
            w = np.asarray(disturbance(t, x), dtype=np.float64)
            if w.shape != (m,):
                raise expected("disturbance", f"return shape ({m},)", w.shape)
            u = u + w
        if saturate is not None:
            u = saturate(u)
        if fails:
            for t0, t1 in fails:
                if t0 <= t < t1:
                    u = zeros
                    break
        if limit is not None:
            u = np.asarray(limit(u), dtype=np.float64)
        return u

    def call_policy(t: float, x: np.ndarray, memory: Any) -> Step:
        out = policy(t, x.copy(), memory)
        step = out if isinstance(out, Step) else Step(u=out)
        try:
            u = np.asarray(step.u, dtype=np.float64)
        except (TypeError, ValueError) as exc:
            raise expected("policy", "return a numeric command u", repr(step.u)) from exc
        if u.shape != (m,):
            raise expected("policy", f"return a command u of shape ({m},)", u.shape)
        return Step(u=u, memory=step.memory, signals=step.signals, stop=bool(step.stop),
                    blocked=bool(step.blocked))

    def nan_row(t: float, x: np.ndarray) -> None:
        nonlocal k
        T[k], X[k], U[k], UC[k] = t, x, np.nan, np.nan
        log.add_nan()
        k += 1

    memory = memory0
    u_cmd = zeros              # the command the robot executes (the last one that arrived)
    in_transit: deque[tuple[int, np.ndarray]] = deque()   # (arrival step, command)
    x_seen = x
    reason, message = StopReason.FINISHED, ""
    last_pct = -1
    i = 0
    while True:
        t = i * dt
        if observe is None:
            x_seen = x
        elif i % m_ratio == 0:
            x_seen = observe(t, x)
        if i % ratio == 0 or i == n_steps:
            step = call_policy(t, x_seen, memory)
            memory, u_new = step.memory, step.u
            in_transit.append((i + delay_steps, u_new))
            while in_transit and in_transit[0][0] <= i:
                u_cmd = in_transit.popleft()[1]
            log.add(step.signals, t)
            u_app = applied(t, x, u_cmd)
            T[k], X[k], U[k], UC[k] = t, x, u_app, u_new
            k += 1
            if not np.all(np.isfinite(u_new)):
                reason = StopReason.NON_FINITE
                message = f"policy returned a non-finite command {u_new.tolist()} at t = {t:g} s"
                break
            if step.blocked:
                reason, message = StopReason.BLOCKED, f"blocked at t = {t:g} s"
                break
            if step.stop:
                reason, message = StopReason.STOPPED_BY_POLICY, f"policy stopped at t = {t:g} s"
                break
            if i == n_steps:
                message = f"reached t = {t:g} s"
                break
        else:
            while in_transit and in_transit[0][0] <= i:
                u_cmd = in_transit.popleft()[1]
            u_app = applied(t, x, u_cmd)

        x_new = np.asarray(model.step(t, x, u_app, dt), dtype=np.float64)
        if x_new.shape != (n,):
            raise expected("model.step", f"return shape ({n},)", x_new.shape)
        i += 1
        if not np.all(np.isfinite(x_new)):
            reason = StopReason.NON_FINITE
            message = f"state became non-finite at t = {i * dt:g} s"
            nan_row(i * dt, x_new)
            break
        with np.errstate(over="ignore"):
            pos = np.asarray(model.position(x_new), dtype=np.float64)
            dist = _distance(pos if center is None else pos - center)
        if dist > radius:
            reason = StopReason.DIVERGED
            where = "|position|" if center is None else "|position - divergence_center|"
            message = (
                f"{where} = {dist:.3g} m exceeded divergence_radius = {radius:g} m "
                f"at t = {i * dt:g} s"
            )
            nan_row(i * dt, x_new)
            break
        why = diverged(x_new) if diverged is not None else None
        if why:
            reason = StopReason.DIVERGED
            message = f"{why} at t = {i * dt:g} s"
            nan_row(i * dt, x_new)
            break
        x = x_new
        if progress is not None:
            pct = (1000 * i) // n_steps
            if pct != last_pct:
                last_pct = pct
                progress(i / n_steps)

    return SimResult(
        t=T[:k].copy(),
        x=X[:k].copy(),
        u=U[:k].copy(),
        u_command=UC[:k].copy(),
        signals=log.stacked(),
        reason=reason,
        message=message,
        model=model,
    )
