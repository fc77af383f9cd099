"""Metrics of a run and the checks of a scenario (the claim of its thesis section).

Every metric is computed per simulated trace, then per run (worst over its starts), then for
the whole scenario (worst over the runs whose role is ``follower``: the path followers; the
baselines are only compared). "Worst" is the maximum for distances, errors and times, the
minimum for clearances, ``all`` for booleans and the union for lists.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np

__all__ = ["METRICS", "Trace", "trace_metrics", "aggregate", "evaluate_checks"]

#: Metric names, the direction in which they get worse, and what they mean.
METRICS: dict[str, tuple[str, str]] = {
    "distance_final": ("max", "distance D to the curve at the end, m (rad for the arm; D_v, "
                              "the distance to the virtual point, for the augmented field)"),
    "distance_max": ("max", "largest D over the run"),
    "distance_max_after_convergence": ("max", "largest D after first reaching the convergence "
                                              "distance (plus `convergence.settle`)"),
    "distance_bound": ("const", "ultimate bound of the thesis for D (null where none)"),
    "distance_rms_after_transient": ("max", "RMS of D from `convergence.transient` on, m "
                                            "(null without a transient)"),
    "distance_max_after_transient": ("max", "largest D from `convergence.transient` on, m"),
    "finite": ("all", "every logged position, distance, input and signal is finite"),
    "converged": ("all", "D reached the convergence distance and ends within it"),
    "finished": ("all", "the simulation reached its duration (no divergence)"),
    "time_to_converge": ("max", "first time D reached the convergence distance, s"),
    "speed_error_rms": ("max", "RMS of ||Phi - v|| over the run, m/s (null without a field)"),
    "speed_error_max_after_convergence": ("max", "largest ||Phi - v|| after convergence"),
    "speed_max": ("max", "largest speed of the guided point, m/s"),
    "obstacle_clearance_min": ("min", "smallest distance D_o to the obstacles, m (null "
                                      "without obstacles)"),
    "contour_directions": ("union", "how obstacles were contoured: cw/ccw (2D), above/below "
                                    "(3D)"),
    "feedforward_max": ("max", "largest ||Phi_T||, m/s"),
    "v_m": ("const", "largest normal speed of the curve over the run (3.31), m/s"),
    "singular_clearance_min": ("min", "smallest distance to the set of points with several "
                                      "closest points, m"),
    "branch_switches": ("max", "jumps of the closest parameter s* by more than a quarter of "
                               "the curve between control steps"),
    "laps": ("min", "laps of the curve travelled (from s*)"),
    "dv_meets_d_time": ("max", "first time the field's own distance D_v agrees with D "
                               "within 2 cm, s"),
    "gate_miss_max": ("max", "largest distance from a gate centre to the flown path, m"),
    "thrust_max_used": ("max", "largest thrust after convergence, N"),
    "tool_error_max_after_convergence": ("max", "largest distance of the tool from its circle "
                                                "after convergence, m"),
    "wall_time": ("const", "seconds the simulations took"),
}

#: |D_v - D| under which the field's own distance agrees with the true distance, m.
DV_AGREEMENT = 0.02
#: A jump of s* by more than this fraction of the parameter interval is a branch switch.
BRANCH_JUMP_FRACTION = 0.25


@dataclass
class Trace:
    """One simulated trajectory and what the metrics and figures need of it.

    Attributes
    ----------
    run, label, role : str
        Its run, a label (``run`` or ``run#k`` for several starts) and the run's role.
    start : int
        Index of its start position.
    t : numpy.ndarray, shape (K,)
        Times, s.
    x : numpy.ndarray, shape (K, state_dim)
        States.
    position : numpy.ndarray, shape (K, n)
        Guided point (the control point of ground robots, joint angles for the arm).
    u, u_command : numpy.ndarray, shape (K, m)
        Applied and commanded inputs.
    signals : dict
        The policy's signals.
    D : numpy.ndarray, shape (K,)
        Distance to the curve (global closest point), recomputed from the positions.
    reason, message : str
        Stop reason and its detail.
    D_o : numpy.ndarray or None
        Distance to the obstacles present at each time.
    extras : dict
        Anything else (tool positions, reference positions, ...).
    """

    run: str
    label: str
    role: str
    start: int
    t: np.ndarray
    x: np.ndarray
    position: np.ndarray
    u: np.ndarray
    u_command: np.ndarray
    signals: dict[str, np.ndarray]
    D: np.ndarray
    reason: str
    message: str
    D_o: np.ndarray | None = None
    extras: dict[str, Any] = field(default_factory=dict)


def _f(x: Any) -> float | None:
    if x is None:
        return None
    v = float(x)
    return v if math.isfinite(v) else None


def _velocity_fd(t: np.ndarray, p: np.ndarray) -> np.ndarray:
    """Velocity of the guided point over each logging interval (held at its start)."""
    if len(t) < 2:
        return np.zeros_like(p)
    v = np.diff(p, axis=0) / np.diff(t)[:, None]
    return np.vstack([v, v[-1:]])


def _all_finite(tr: Trace) -> bool:
    """Whether the positions, inputs and numeric signals of a trace are all finite."""
    arrays = [tr.position, tr.u, tr.u_command] + list(tr.signals.values())
    for a in arrays:
        a = np.asarray(a)
        if a.dtype.kind in "fc" and not bool(np.all(np.isfinite(a))):
            return False
    return True


def trace_metrics(tr: Trace, ctx: Mapping[str, Any]) -> dict[str, Any]:
    """The metrics of one trace.

    Parameters
    ----------
    tr : Trace
        The trace.
    ctx : mapping
        ``threshold`` (convergence distance), ``settle``, ``interval`` (parameter interval of
        the curve), ``gates`` (centres, (G, 3)), ``circle`` (tool circle: centre, radius,
        normal), ``singular`` (a cKDTree of the singular set or None), ``dim``, ``transient``
        (start of the ``*_after_transient`` window, s, or None).

    Returns
    -------
    dict
        Metric name to value (None where it does not apply).
    """
    # The augmented field follows the branch of its virtual parameter: its claim is on D_v (the
    # global D drops to zero wherever the robot crosses another branch of the curve).
    t, D = tr.t, np.asarray(tr.extras.get("D_v", tr.D), dtype=np.float64)
    ok = np.isfinite(D)
    t, D = t[ok], D[ok]
    pos = tr.position[ok]
    thr = float(ctx["threshold"])
    out: dict[str, Any] = {}
    out["finished"] = tr.reason == "finished"
    out["distance_final"] = _f(D[-1]) if len(D) else None
    out["distance_max"] = _f(D.max()) if len(D) else None
    below = np.nonzero(D <= thr)[0]
    if len(below):
        t_conv = float(t[below[0]])
        after = t >= t_conv + float(ctx.get("settle", 0.0))
        out["time_to_converge"] = t_conv
        out["distance_max_after_convergence"] = _f(D[after].max()) if np.any(after) else None
    else:
        t_conv = None
        after = np.zeros(len(t), bool)
        out["time_to_converge"] = None
        out["distance_max_after_convergence"] = None
    t_tr = ctx.get("transient")
    if t_tr is not None:
        win = D[t >= float(t_tr) - 1e-9 * max(1.0, float(t_tr))]
        out["distance_rms_after_transient"] = _f(np.sqrt(np.mean(win**2))) if len(win) else None
        out["distance_max_after_transient"] = _f(win.max()) if len(win) else None
    else:
        out["distance_rms_after_transient"] = None
        out["distance_max_after_transient"] = None
    out["finite"] = bool(out["finished"] and np.all(ok) and _all_finite(tr))
    out["converged"] = bool(t_conv is not None and D[-1] <= thr and out["finished"])
    vel = _velocity_fd(t, pos)
    speed = np.linalg.norm(vel, axis=-1)
    out["speed_max"] = _f(speed[1:].max()) if len(speed) > 1 else None
    if "speed_error" in tr.signals:
        se = np.asarray(tr.signals["speed_error"], dtype=np.float64)[ok]
    elif "Phi" in tr.signals and tr.role != "baseline":
        phi = np.asarray(tr.signals["Phi"], dtype=np.float64)[ok]
        # the last row's velocity is a repeat of the one before: leave it out
        se = np.linalg.norm(phi - vel, axis=-1)[:-1] if len(t) > 1 else np.zeros(0)
    else:
        se = None
    if se is not None and len(se):
        se_f = se[np.isfinite(se)]
        out["speed_error_rms"] = _f(np.sqrt(np.mean(se_f**2))) if len(se_f) else None
        sa = se[after[: len(se)]] if np.any(after[: len(se)]) else np.zeros(0)
        sa = sa[np.isfinite(sa)]
        out["speed_error_max_after_convergence"] = _f(sa.max()) if len(sa) else None
    else:
        out["speed_error_rms"] = None
        out["speed_error_max_after_convergence"] = None
    if tr.D_o is not None:
        do = tr.D_o[ok]
        do = do[np.isfinite(do)]
        out["obstacle_clearance_min"] = _f(do.min()) if len(do) else None
        out["contour_directions"] = sorted(set(tr.extras.get("contour_directions", [])))
    else:
        out["obstacle_clearance_min"] = None
        out["contour_directions"] = None
    if "Phi_T_norm" in tr.signals:
        out["feedforward_max"] = _f(np.nanmax(tr.signals["Phi_T_norm"]))
    else:
        out["feedforward_max"] = None
    tree = ctx.get("singular")
    if tree is not None:
        dist, _ = tree.query(pos)
        out["singular_clearance_min"] = _f(dist.min())
    else:
        out["singular_clearance_min"] = None
    s0, s1 = ctx["interval"]
    L = s1 - s0
    s_key = "s_v" if "s_v" in tr.signals else "s"
    if s_key in tr.signals and tr.role != "baseline":
        s = np.asarray(tr.signals[s_key], dtype=np.float64)[ok]
        ds = np.diff(s)
        if ctx.get("closed", True):
            ds = (ds + 0.5 * L) % L - 0.5 * L
        out["branch_switches"] = int(np.sum(np.abs(ds) > BRANCH_JUMP_FRACTION * L))
        small = ds[np.abs(ds) <= BRANCH_JUMP_FRACTION * L]
        out["laps"] = _f(abs(small.sum()) / L)
        if "D_v" in tr.signals:
            dv = np.asarray(tr.signals["D_v"], dtype=np.float64)[ok]
            agree = np.nonzero(np.abs(dv - np.asarray(tr.D)[ok]) <= DV_AGREEMENT)[0]
            out["dv_meets_d_time"] = _f(t[agree[0]]) if len(agree) else None
        else:
            out["dv_meets_d_time"] = None
    else:
        out["branch_switches"] = None
        out["laps"] = None
        out["dv_meets_d_time"] = None
    gates = ctx.get("gates")
    if gates is not None and len(gates):
        g = np.asarray(gates)
        dmin = np.min(np.linalg.norm(pos[None, :, :] - g[:, None, :], axis=-1), axis=1)
        out["gate_miss_max"] = _f(dmin.max())
    else:
        out["gate_miss_max"] = None
    if "thrust" in tr.signals:
        th = np.asarray(tr.signals["thrust"], dtype=np.float64)[ok]
        sel = th[after] if np.any(after) else th
        out["thrust_max_used"] = _f(np.nanmax(sel)) if len(sel) else None
    else:
        out["thrust_max_used"] = None
    circle = ctx.get("circle")
    if circle is not None and "tool" in tr.extras:
        from ..kinematics import circle_position_error

        c, r, n = circle
        err = circle_position_error(np.asarray(tr.extras["tool"])[ok], c, r, n)
        sel = err[after] if np.any(after) else err
        out["tool_error_max_after_convergence"] = _f(sel.max()) if len(sel) else None
    else:
        out["tool_error_max_after_convergence"] = None
    return out


def aggregate(items: Sequence[Mapping[str, Any]]) -> dict[str, Any]:
    """The worst value of each metric over several traces or runs.

    Parameters
    ----------
    items : sequence of mapping
        Metric dictionaries.

    Returns
    -------
    dict
        Aggregated metrics (None where every item has None).
    """
    out: dict[str, Any] = {}
    keys: list[str] = []
    for it in items:
        keys += [k for k in it if k not in keys]
    for k in keys:
        vals = [it.get(k) for it in items]
        how = METRICS.get(k, ("const", ""))[0]
        if how == "all":
            known = [v for v in vals if v is not None]
            out[k] = all(known) if known else None
            continue
        if how == "union":
            lists = [v for v in vals if v is not None]
            out[k] = sorted(set().union(*lists)) if lists else None
            continue
        nums = [v for v in vals if v is not None]
        if k == "time_to_converge" or k == "distance_max_after_convergence":
            # a trace that never converged makes the whole group "never"
            if any(v is None for v in vals):
                out[k] = None
                continue
        if not nums:
            out[k] = None
        elif how == "max":
            out[k] = max(nums)
        elif how == "min":
            out[k] = min(nums)
        else:
            out[k] = nums[0]
    return out


def _resolve(limit: Any, top: Mapping[str, Any], runs: Mapping[str, Mapping[str, Any]]
             ) -> Any:
    if not isinstance(limit, str):
        return limit
    run, _, metric = limit.rpartition("/")
    src = runs.get(run, {}) if run else top
    return src.get(metric)


def evaluate_checks(checks: Sequence[Any], top: Mapping[str, Any],
                    runs: Mapping[str, Mapping[str, Any]], duration: float
                    ) -> dict[str, dict[str, Any]]:
    """Evaluate the scenario's checks against the metrics.

    Parameters
    ----------
    checks : sequence of CheckSpec
        The ``checks:`` list.
    top : mapping
        Scenario-level metrics.
    runs : mapping
        Per-run metrics, by label.
    duration : float
        Duration of the runs, s (checks with a larger ``min_duration`` are skipped).

    Returns
    -------
    dict
        ``{name: {"passed", "value", "limit", "op", "run", "note", "skipped"?}}``; ``passed``
        is None for a skipped check.
    """
    out: dict[str, dict[str, Any]] = {}
    for ck in checks:
        src = runs.get(ck.run, {}) if ck.run else top
        value = src.get(ck.metric)
        if ck.max is not None:
            op, limit = "<=", _resolve(ck.max, top, runs)
        elif ck.min is not None:
            op, limit = ">=", _resolve(ck.min, top, runs)
        else:
            op, limit = "==", ck.equals
        name = ck.name or (f"{ck.run}/{ck.metric}" if ck.run else ck.metric)
        base = name
        k = 2
        while name in out:
            name = f"{base}_{k}"
            k += 1
        entry: dict[str, Any] = {"value": value, "limit": limit, "op": op, "run": ck.run,
                                 "note": ck.note}
        if ck.min_duration is not None and duration < ck.min_duration:
            entry["passed"] = None
            entry["skipped"] = (f"applies to runs of at least {ck.min_duration:g} s; this one "
                                f"lasted {duration:g} s")
        elif value is None or limit is None:
            entry["passed"] = False
            entry["reason"] = "the metric has no value (e.g. the run never converged)" \
                if value is None else "the limit has no value"
        elif op == "<=":
            entry["passed"] = bool(value <= limit)
        elif op == ">=":
            entry["passed"] = bool(value >= limit)
        else:
            entry["passed"] = bool(value == limit)
        out[name] = entry
    return out
