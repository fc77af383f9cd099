"""Metrics of a run and the checks of a scenario (the claim of its thesis section).

Every metric is computed per simulated trace, then per run (worst over its starts), then for
the whole scenario (worst over the runs whose role is ``follower``: the path followers; the
baselines are only compared). "Worst" is the maximum for distances, errors and times, the
minimum for clearances, ``all`` for booleans and the union for lists.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from . import registry as R
from . import schema as S
from .build import BuiltRun
from .records import Trace

__all__ = ["METRICS", "MetricDef", "NET_SPEED_WINDOW", "net_speed", "reached_end", "completed",
           "trace_metrics", "aggregate", "evaluate_checks", "scenario_metrics",
           "global_distance", "obstacle_distance", "contour_directions"]

@dataclass(frozen=True)
class MetricDef:
    """What a metric of ``metrics.json`` is: its unit, formula and meaning.

    Attributes
    ----------
    worse : str
        How the values of several traces combine into the run's (and the runs' into the
        scenario's): ``max`` or ``min`` (the worst), ``all`` (booleans), ``union`` (lists),
        ``const`` (one value for the run).
    unit : str
        SI unit (``""`` for counts and booleans).
    formula : str
        How it is computed, in the notation of the thesis.
    meaning : str
        What it says, in one line.
    full_run : bool
        Whether its value depends on the run lasting long enough (to converge, to reach the
        obstacles or gates); a check on it is skipped, not failed, in a run shortened below
        the scenario's own duration (``--duration``), unless the check sets ``min_duration``.
    """

    worse: str
    unit: str
    formula: str
    meaning: str
    full_run: bool = False


_M = MetricDef
#: Every metric of a run, by name (the keys of ``metrics.json``, its ``runs`` and checks).
#: D is the distance to the curve's global closest point (rad on the torus for the arm; for
#: the augmented field, D_v to the virtual point s_v); t_c is ``time_to_converge``; K the
#: control steps; ``threshold`` the scenario's convergence distance.
#: Stop reasons that are no divergence: the full duration, and a safe stop before obstacles
#: that leave no way on (whether a scenario expects it is for its checks: ``finished`` or
#: ``blocked``).

METRICS: dict[str, MetricDef] = {
    "distance_final": _M("max", "m", "D(t_K)", "distance to the curve at the end", full_run=True),
    "distance_max": _M("max", "m", "max_k D(t_k)", "largest distance over the run"),
    "distance_max_after_convergence": _M(
        "max", "m", "max D(t_k) for t_k >= t_c + settle",
        "largest distance once converged (plus `convergence.settle`)", full_run=True),
    "distance_bound": _M("const", "m", "the thesis' ultimate bound ((3.38), (4.29), (5.4))",
                         "what D must stay under after the transient; null where none"),
    "distance_rms_after_transient": _M(
        "max", "m", "sqrt(mean D(t_k)^2) for t_k >= transient",
        "RMS distance from `convergence.transient` on; null without a transient", full_run=True),
    "distance_max_after_transient": _M("max", "m", "max D(t_k) for t_k >= transient",
                                       "largest distance from `convergence.transient` on",
                                       full_run=True),
    "finite": _M("all", "", "every logged value is finite",
                 "no NaN or infinity in positions, distances, inputs and signals"),
    "converged": _M("all", "", "D(t_k) <= threshold for some k and at the end",
                    "reached the curve and is still there at the end", full_run=True),
    "finished": _M("all", "", "stop reason == finished, or reached_end",
                   "the run completed: it reached its duration or stopped at the end of its "
                   "open curve (it did not diverge)"),
    "time_end": _M("max", "s", "t_K", "time of the last logged row: the duration, or earlier "
                   "where the run stopped (at the end of an open curve)", full_run=True),
    "reached_end": _M("all", "", "stopped by the policy with the signal finished = 1",
                      "stopped at the final end of an open curve (`field.stop_at_end`)"),
    "blocked": _M("all", "", "stop reason == blocked",
                  "the navigation field found no way on that keeps the clearance lambda and the "
                  "robot stopped before the obstacles (the expected end before a too-narrow "
                  "gap)"),
    "time_to_converge": _M("max", "s", "t_c = min t_k with D(t_k) <= threshold",
                           "first time the robot came within the convergence distance",
                           full_run=True),
    "speed_error_rms": _M("max", "m/s", "sqrt(mean ||Phi(p_k, t_k) - v_k||^2)",
                          "velocity-tracking error: how far the executed velocity is from the "
                          "field's; null without a field"),
    "speed_error_max_after_convergence": _M(
        "max", "m/s", "max ||Phi - v|| for t_k >= t_c", "largest velocity-tracking error once "
        "converged", full_run=True),
    "speed_max": _M("max", "m/s", "max ||v_k||", "largest speed of the guided point"),
    "command_step_max": _M("max", "", "max ||u_c(t_k) - u_c(t_k-1)|| for t_k >= t_c",
                           "largest change of the command between two control steps once "
                           "converged (in the command's units: N and rad/s for a "
                           "quadcopter): the spikes of a path that is not smooth enough",
                           full_run=True),
    "net_speed_final": _M("max", "m/s", "|p(t_K) - p(t_K - 1 s)| / 1 s",
                          "how fast the robot got anywhere in its last second: near 0 for a "
                          "stalled robot, even one that chatters", full_run=True),
    "obstacle_clearance_min": _M("min", "m", "min D_o(t_k)",
                                 "closest approach to an obstacle; null without obstacles"),
    "contour_directions": _M("union", "", "sign of (p - c) x v near each obstacle",
                             "how obstacles were passed: cw/ccw (2D), above/below (3D)",
                             full_run=True),
    "feedforward_max": _M("max", "m/s", "max ||Phi_T|| (3.30)",
                          "largest feed-forward term of a moving curve"),
    "v_m": _M("const", "m/s", "max over the curve and the run of the normal speed (3.31)",
              "how fast the curve moves; 0 for a static curve"),
    "singular_clearance_min": _M("min", "m", "min distance from p_k to the singular set",
                                 "closest approach to the points with several closest points"),
    "branch_switches": _M("max", "", "count of |s*(t_k) - s*(t_k-1)| > interval / 4",
                          "jumps of the closest parameter between control steps"),
    "laps": _M("min", "", "travelled s* / length of the interval",
               "laps of the curve travelled", full_run=True),
    "dv_meets_d_time": _M("max", "s", "min t_k with |D_v - D| <= 0.02 m",
                          "when the augmented field's own distance agrees with D", full_run=True),
    "gate_miss_max": _M("max", "m", "max over gates of the distance from its centre to the "
                                    "path", "how far the drone passed from a gate centre",
                                    full_run=True),
    "thrust_max_used": _M("max", "N", "max tau(t_k) for t_k >= t_c",
                          "largest thrust once converged", full_run=True),
    "tool_laps_per_lap": _M(
        "min", "", "turns of the tool about its circle's centre / laps of s*, for t_k >= t_c",
        "how many times the tool draws its circle per lap of the joint curve (the thesis: 2)",
        full_run=True),
    "winding_max": _M("const", "", "max_i |k_i|, k_i the turns of joint i per lap (App. B)",
                      "how many times the joint curve winds round the torus; null without "
                      "one"),
    "tool_error_max_after_convergence": _M(
        "max", "m", "max distance of the tool point from its target circle for t_k >= t_c",
        "how far the arm's tool drew from the circle", full_run=True),
    "wall_time": _M("const", "s", "wall-clock time of the simulations, less compile_time",
                    "how long simulating took on this machine (not the figures)"),
    "compile_time": _M("const", "s", "wall-clock time numba spent compiling during the run",
                       "vfnav's kernels compiled on a first run (0 when loaded from the "
                       "cache)"),
}

#: |D_v - D| under which the field's own distance agrees with the true distance, m.
DV_AGREEMENT = 0.02
#: A jump of s* by more than this fraction of the parameter interval is a branch switch.
BRANCH_JUMP_FRACTION = 0.25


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


#: Window of the net speed ``|p(t) - p(t - w)| / w`` (the metric ``net_speed_final`` and
#: the field-regions figure), s.
NET_SPEED_WINDOW = 1.0


def net_speed(t: np.ndarray, p: np.ndarray, window: float = NET_SPEED_WINDOW) -> np.ndarray:
    """``|p(t_k) - p(t_k - window)| / window`` (NaN for the first ``window`` s): how fast the
    robot gets anywhere, near zero for a robot that stalls even while it chatters.

    Parameters
    ----------
    t : numpy.ndarray, shape (K,)
        Times, s (increasing).
    p : numpy.ndarray, shape (K, n)
        Positions.
    window : float
        Window, s.

    Returns
    -------
    numpy.ndarray, shape (K,)
        The net speed, units/s.
    """
    t = np.asarray(t, dtype=np.float64)
    p = np.asarray(p, dtype=np.float64)
    j = np.searchsorted(t, t - window * (1.0 + 1e-9))   # the row ``window`` s earlier
    out = np.linalg.norm(p - p[j], axis=-1) / window
    out[t < t[0] + window * (1.0 - 1e-9)] = np.nan
    return out


def reached_end(tr: Trace) -> bool:
    """Whether the run stopped at the final end of its open curve (the policy's ``finished``
    signal, see ``field.stop_at_end``).

    Parameters
    ----------
    tr : Trace
        One simulated start.

    Returns
    -------
    bool
        True for a stop by the policy whose last ``finished`` signal is 1.
    """
    f = tr.signals.get("finished")
    return (tr.reason == "stopped_by_policy" and f is not None and len(f) > 0
            and bool(np.asarray(f)[-1] == 1.0))


def completed(tr: Trace) -> bool:
    """Whether a run ended as planned: at its duration, or at the end of its open curve.

    Parameters
    ----------
    tr : Trace
        One simulated start.

    Returns
    -------
    bool
        False for a diverged, non-finite or otherwise stopped run.
    """
    return tr.reason == "finished" or reached_end(tr)


def _safe_end(tr: Trace) -> bool:
    """Completed, or stopped blocked before obstacles (safe, though not ``finished``)."""
    return completed(tr) or tr.reason == "blocked"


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
    out["reached_end"] = reached_end(tr)
    out["time_end"] = _f(tr.t[-1]) if len(tr.t) else None
    out["finished"] = tr.reason == "finished" or out["reached_end"]
    out["blocked"] = tr.reason == "blocked"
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
    out["finite"] = bool((out["finished"] or out["blocked"]) and np.all(ok)
                         and _all_finite(tr))
    out["converged"] = bool(t_conv is not None and D[-1] <= thr and out["finished"])
    vel = _velocity_fd(t, pos)
    speed = np.linalg.norm(vel, axis=-1)
    out["speed_max"] = _f(speed[1:].max()) if len(speed) > 1 else None
    uc = np.asarray(tr.u_command, dtype=np.float64)[ok]
    steps = np.linalg.norm(np.diff(uc, axis=0), axis=-1) if len(uc) > 1 else np.array([])
    steps = steps[after[1:]] if len(steps) else steps
    out["command_step_max"] = _f(steps.max()) if len(steps) else None
    ns = net_speed(t, pos) if len(t) else np.array([])
    out["net_speed_final"] = _f(ns[-1]) if len(ns) and np.isfinite(ns[-1]) else None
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
        out["tool_laps_per_lap"] = _tool_laps_per_lap(tr, ok, after, circle, L)
    else:
        out["tool_error_max_after_convergence"] = None
        out["tool_laps_per_lap"] = None
    return out


#: Fewest laps of the joint curve over which ``tool_laps_per_lap`` is measured.
_MIN_JOINT_LAPS = 0.25


def _tool_laps_per_lap(tr: Trace, ok: np.ndarray, after: np.ndarray, circle: Any,
                       period: float) -> float | None:
    """Turns of the tool about the circle's centre (unwrapped angle in the circle's plane) over
    laps of the closest parameter, both counted from convergence on."""
    if "s" not in tr.signals or not np.any(after):
        return None
    c, _, n = circle
    w = np.array([0.0, 0.0, 1.0])
    u = np.cross(w, n)
    u = u / np.linalg.norm(u)
    rel = np.asarray(tr.extras["tool"])[ok][after] - c
    ang = np.unwrap(np.arctan2(rel @ w, rel @ u))
    s = np.asarray(tr.signals["s"], dtype=np.float64)[ok][after]
    ds = (np.diff(s) + 0.5 * period) % period - 0.5 * period
    joint_laps = abs(float(ds.sum())) / period
    if joint_laps < _MIN_JOINT_LAPS:
        return None
    return _f(abs(float(ang[-1] - ang[0])) / (2.0 * np.pi) / joint_laps)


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
        how = METRICS[k].worse if k in METRICS else "const"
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
                    runs: Mapping[str, Mapping[str, Any]], duration: float,
                    full_duration: float | None = None) -> dict[str, dict[str, Any]]:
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
    full_duration : float, optional
        The scenario's own duration, s, when the runs were shortened: checks on a metric
        marked :attr:`MetricDef.full_run` without a ``min_duration`` are skipped.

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
        elif (ck.min_duration is None and full_duration is not None
              and duration < full_duration and METRICS[ck.metric].full_run):
            entry["passed"] = None
            entry["skipped"] = (f"needs the scenario's full {full_duration:g} s (to converge); "
                                f"this run was shortened to {duration:g} s")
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


# ------------------------------------------------------------------ a whole scenario
def global_distance(curve: Any, t: np.ndarray, pos: np.ndarray) -> np.ndarray:
    """Distance D from each position to the curve (its global closest point) at its time.

    Parameters
    ----------
    curve : vfnav.curves.Curve
        The curve.
    t : numpy.ndarray, shape (K,)
        Times, s.
    pos : numpy.ndarray, shape (K, n)
        Positions of the guided point.

    Returns
    -------
    numpy.ndarray, shape (K,)
        D, NaN where the position is not finite.
    """
    ok = np.all(np.isfinite(pos), axis=-1)
    out = np.full(len(t), np.nan)
    if not curve.time_varying:
        out[ok] = curve.closest(pos[ok]).distance
        return out
    for k in np.nonzero(ok)[0]:
        out[k] = float(curve.closest(pos[k], float(t[k])).distance)
    return out


def obstacle_distance(specs: list[Any], t: np.ndarray, pos: np.ndarray
                      ) -> np.ndarray | None:
    """Distance D_o from each position to the obstacles present at its time.

    Parameters
    ----------
    specs : list
        Obstacle sections of the run.
    t : numpy.ndarray, shape (K,)
        Times, s.
    pos : numpy.ndarray, shape (K, n)
        Positions of the guided point.

    Returns
    -------
    numpy.ndarray, shape (K,), or None
        D_o (NaN where no obstacle is present yet); None without obstacles.
    """
    if not specs:
        return None
    out = np.full(len(t), np.inf)
    ok = np.all(np.isfinite(pos), axis=-1)
    for spec in specs:
        sel = ok & (t >= spec.appear_at)
        if np.any(sel):
            out[sel] = np.minimum(out[sel], _distances(spec, t, pos, sel))
    out[~np.isfinite(out)] = np.nan
    return out


def _distances(spec: Any, t: np.ndarray, pos: np.ndarray, sel: np.ndarray) -> np.ndarray:
    """Distance from ``pos[sel]`` to one obstacle at the times ``t[sel]``."""
    ob = R.build_obstacle(spec)
    if spec.motion is None:
        return ob.closest(pos[sel]).distance
    return np.array([float(ob.closest(p, float(tk)).distance)
                     for p, tk in zip(pos[sel], t[sel], strict=True)])


def _center(spec: Any, t: np.ndarray) -> np.ndarray:
    """The obstacle's centre at the times ``t``, shape (len(t), n)."""
    c = np.mean(np.array(spec.vertices), axis=0) if spec.type == "polygon" \
        else np.array(spec.center, dtype=np.float64)
    if spec.motion is None:
        return np.broadcast_to(c, (len(t), len(c)))
    moving = R.build_obstacle(spec)
    return np.array([c + moving.center_position(float(tk)) for tk in t])


def contour_directions(specs: list[Any], t: np.ndarray, pos: np.ndarray, zone: float
                       ) -> list[str]:
    """How each obstacle that came within ``zone`` of the robot was passed.

    Parameters
    ----------
    specs : list
        Obstacle sections of the run.
    t : numpy.ndarray, shape (K,)
        Times, s.
    pos : numpy.ndarray, shape (K, n)
        Positions of the guided point.
    zone : float
        Distance to an obstacle within which the robot is contouring it, m.

    Returns
    -------
    list of str
        ``cw``/``ccw`` in 2D, ``above``/``below`` in 3D, one per obstacle passed.
    """
    out = []
    ok = np.all(np.isfinite(pos), axis=-1)
    vel = np.gradient(pos, t, axis=0) if len(t) > 2 else np.zeros_like(pos)
    for spec in specs:
        sel = ok & (t >= spec.appear_at)
        if not np.any(sel):
            continue
        d = np.full(len(t), np.inf)
        d[sel] = _distances(spec, t, pos, sel)
        near = d < zone
        if not np.any(near):
            continue
        rel = pos[near] - _center(spec, t[near])
        if pos.shape[1] == 2:
            cross = rel[:, 0] * vel[near, 1] - rel[:, 1] * vel[near, 0]
            out.append("ccw" if float(np.sum(cross)) > 0 else "cw")
        else:
            out.append("above" if float(np.mean(rel[:, 2])) > 0 else "below")
    return out


def _threshold(scn: S.Scenario, bound: float | None) -> float:
    if scn.convergence.distance == "bound":
        return float(bound) if bound is not None and math.isfinite(bound) else 0.1
    return float(scn.convergence.distance)


def _transient(scn: S.Scenario) -> float | None:
    """Start of the ``*_after_transient`` window, s (at most half the run)."""
    tr = scn.convergence.transient
    return None if tr is None else min(float(tr), scn.time.duration / 2)


def _rotorpy_settings(scn: S.Scenario, built: list[BuiltRun]) -> dict[str, Any] | None:
    """What the report says about the RotorPy vehicles of a scenario (None without any)."""
    from ..adapters.rotorpy import ROTORPY_VERSION, RotorPyQuadcopter

    models = {b.config.label: b.model for b in built if isinstance(b.model, RotorPyQuadcopter)}
    if not models:
        return None
    first = next(iter(models.values()))
    return {"rotorpy": ROTORPY_VERSION, "vehicle": first.vehicle_name,
            "k_w": float(first.params["k_w"]), "wind": repr(first.wind),
            "dt": 1.0 / (scn.time.control_rate * scn.time.substeps),
            "transient": _transient(scn),
            "inputs": {lab: m.input for lab, m in models.items()}}


def scenario_metrics(scn: S.Scenario, built: list[BuiltRun], traces: list[Trace],
                     wall: float, full_duration: float | None = None, *,
                     compile_time: float = 0.0) -> dict[str, Any]:
    """The content of ``metrics.json``: metrics per run and overall, the checks, the status.

    Parameters
    ----------
    scn : Scenario
        The scenario as run.
    built : list of BuiltRun
        Its runs.
    traces : list of Trace
        Every simulated start.
    wall : float
        Seconds the simulations took, compilation excluded.
    full_duration : float, optional
        The scenario's own duration, s, when the run was shortened (see
        :func:`evaluate_checks`).
    compile_time : float
        Seconds numba spent compiling during the simulations.

    Returns
    -------
    dict
        Plain JSON data: ``scenario``, ``title``, ``thesis``, ``duration``, ``status``
        (``ok``, ``failed_checks`` or ``diverged``), ``why``, the metrics of :data:`METRICS`
        over the followers, ``runs`` (the metrics of each run), ``checks`` and
        ``timeseries``; ``rotorpy`` for RotorPy vehicles. Non-finite numbers become null.
    """
    from scipy.spatial import cKDTree

    per_run: dict[str, dict[str, Any]] = {}
    primary = next((b for b in built if b.config.role == "follower"), built[0])
    for b in built:
        rc = b.config
        tree = cKDTree(b.singular) if b.singular is not None and len(b.singular) else None
        ctx = {"threshold": _threshold(scn, b.bound if b.bound is not None else primary.bound),
               "settle": scn.convergence.settle, "interval": b.curve.interval,
               "closed": b.curve.closed,
               "gates": [g.center for g in scn.gates] if scn.gates else None,
               "singular": tree, "dim": b.curve.dim, "transient": _transient(scn)}
        jc = b.built_curve.joint_curve
        if jc is not None:
            ctx["circle"] = (np.asarray(jc.center), float(jc.radius), np.asarray(jc.tool_axis))
        mine = [trace_metrics(tr, ctx) for tr in traces if tr.run == rc.label]
        m = aggregate(mine)
        m["winding_max"] = int(np.max(np.abs(jc.winding))) if jc is not None else None
        m["distance_bound"] = b.bound
        m["v_m"] = b.v_m
        m["stop_reasons"] = sorted({tr.reason for tr in traces if tr.run == rc.label})
        m["starts"] = len(mine)
        m["role"] = rc.role
        m["title"] = rc.title
        per_run[rc.label] = m
    followers = [per_run[b.config.label] for b in built if b.config.role == "follower"]
    top = aggregate(followers or list(per_run.values()))
    top["distance_bound"] = primary.bound
    top["v_m"] = primary.v_m
    top["wall_time"] = round(wall, 3)
    top["compile_time"] = round(compile_time, 3)
    for k in ("stop_reasons", "starts", "role", "title"):
        top.pop(k, None)
    checks = evaluate_checks(scn.checks, top, per_run, scn.time.duration, full_duration)
    diverged = [tr.label for tr in traces if not _safe_end(tr)]
    failed = [k for k, v in checks.items() if v["passed"] is False]
    if diverged:
        status = "diverged"
    elif failed:
        status = "failed_checks"
    else:
        status = "ok"
    why = []
    if diverged:
        why += [f"{tr.label}: {tr.reason} ({tr.message})" for tr in traces
                if not _safe_end(tr)]
    why += [f"check {k} failed: {v['value']} {v['op']} {v['limit']} is false"
            for k, v in checks.items() if v["passed"] is False]
    out: dict[str, Any] = {
        "scenario": scn.name,
        "title": scn.title,
        "thesis": scn.thesis,
        "duration": scn.time.duration,
        "status": status,
        "why": why,
    }
    out.update(top)
    out["runs"] = per_run
    out["checks"] = checks
    out["timeseries"] = {"file": "timeseries.npz", "traces": [tr.label for tr in traces]}
    rotorpy = _rotorpy_settings(scn, built)
    if rotorpy is not None:
        out["rotorpy"] = rotorpy
    return _jsonable(out)


def _jsonable(x: Any) -> Any:
    if isinstance(x, dict):
        return {str(k): _jsonable(v) for k, v in x.items()}
    if isinstance(x, list | tuple):
        return [_jsonable(v) for v in x]
    if isinstance(x, np.generic):
        return x.item()
    if isinstance(x, float) and not math.isfinite(x):
        return None
    return x
