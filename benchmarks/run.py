"""vfnav benchmark suite: field queries, closest points, the quadcopter controller and a scenario.

Run from the repository root::

    .venv/bin/python benchmarks/run.py                  # full run, about 1.5 minutes
    .venv/bin/python benchmarks/run.py --quick          # smaller batches and fewer repeats
    .venv/bin/python benchmarks/run.py --out benchmarks/results.json
    .venv/bin/python benchmarks/run.py --baseline old.json  # plus the speed-up over old.json
    .venv/bin/python benchmarks/run.py --render benchmarks/results.json  # markdown table only

It prints a table and writes machine-readable JSON (default ``benchmarks/results.json``) with
the machine (CPU model, cores, numba threads, Python / numpy / numba / scipy versions, load
average at the start and end), every case (median, quartiles, min and max over repeats, and
the CPU time), the ratios, the targets of issue 8 and the exactness checks.

Cases (see ``benchmarks/README.md``):

* ``polyline`` N = 1000 and N = 100000: a closed 3D polyline sampling the knot (5.2) at N
  equally spaced parameters; ``closest`` is :meth:`Polyline.closest` (the exact global closest
  point), ``evaluate`` is :meth:`VectorField.evaluate` with it (v_r = 4, G = (2/pi) atan(D)),
  the field with its whole record; ``velocity`` is :meth:`VectorField.velocity`, the field
  alone (for a polyline one compiled kernel from the query point to the velocity).
* ``kernel`` (polylines only): the compiled search ``vfnav.curves._segments.closest`` alone,
  the floor under ``closest``.
* ``knot``: the parametric knot ``vfnav.curves.named("knot")`` (dense polyline candidate,
  then Newton on the exact r(s)), the same calls.
* Each of them with ``single`` calls (one point per call, latency in us per call, Python
  overhead included) and ``batch`` calls (one call with many points, throughput in queries
  per second), for points along a ``trajectory`` (a smooth path winding within about 0.3 of
  the curve, consecutive points close as in a control loop) and ``uniform`` random points in
  the curve's bounding box (most far from the curve, many inside its loops).
* ``quadcopter step``: one call of :class:`vfnav.control.Quadcopter` (global field query,
  analytic Jacobian, the branch-keeping batched query for dR_r/dt, the laws), on the states of
  a simulated run of the knot experiment.
* ``scenario``: the knot quadcopter (m = 0.5 kg, k_d = 0.05, v_r = 4, k_v = 2, k_beta = 5, start
  [3, 3, 1] at rest), 20 simulated seconds, ``dt = 0.005``, ``control_dt = 0.01``: wall seconds.

Every time is taken after a warm-up call of the same path (numba compiled or loaded from its
cache). Single-call cases time a loop over the points; each repeat gives one per-call time.
Batch cases time one call; each repeat gives one throughput. The machine is shared: wall
times include other jobs' load, CPU times (``cpu``, of the whole process, so summed over
numba's threads in batches) less so (a busy sibling hyperthread still slows them).

Exactness: on the benchmark inputs every fast path (single and batch closest points and field
values of both curves) is compared with brute force (all segments of the polyline; a dense grid
of the knot refined by bisection on the exact r'(s).(p - r(s)) = 0), to 1e-9; so is the
controller's branch-keeping ``closest_near``, and the column sums of the batch paths are checked
bitwise against numpy's. A failure is printed, recorded in the JSON and makes the command exit
with status 1. See ``benchmarks/README.md``.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import subprocess
import sys
import time
from collections.abc import Callable
from typing import Any

import numpy as np

ROOT = os.path.abspath(os.path.join(os.path.dirname(__file__), ".."))
sys.path.insert(0, os.path.join(ROOT, "src"))

from vfnav import VectorField, curves, gains, sim  # noqa: E402
from vfnav.control import Quadcopter  # noqa: E402
from vfnav.curves import _segments  # noqa: E402
from vfnav.curves._library import CURVES  # noqa: E402

#: The thesis' MATLAB time per field evaluation ("arrow") of a 1000-point curve, us.
THESIS_US_PER_ARROW = 45.0
#: Agreement with brute force required of every fast path (distances, points, field values).
EXACT_TOL = 1e-9
#: Field and controller parameters: the knot experiment of Section 5.2.1.
SPEED, K_F = 4.0, 1.0
QUAD = {"mass": 0.5, "drag": 0.05, "k_v": 2.0, "k_beta": 5.0}
QUAD_X0 = [3.0, 3.0, 1.0]

#: The targets of issue 8, checked against the medians (reported, never asserted).
TARGETS = [
    {"case": "polyline N=1000 velocity single", "metric": "us_per_call", "op": "<=",
     "value": 2.0, "text": "N=1000 single call <= 2 us from Python"},
    {"case": "polyline N=1000 velocity batch", "metric": "queries_per_s", "op": ">=",
     "value": 5e6, "text": "N=1000 batch >= 5e6 queries/s"},
    {"case": "polyline N=100000 velocity batch", "metric": "us_per_query", "op": "<=",
     "value": 10.0, "text": "N=1e5 batch <= 10 us/query (uniform: inside the loops too)"},
    {"case": "quadcopter step", "metric": "us_per_call", "op": "<=", "value": 50.0,
     "text": "quadcopter controller step <= 50 us"},
]


# ------------------------------------------------------------------------------- machine
def _cpu_model() -> str:
    try:
        with open("/proc/cpuinfo") as fh:
            for line in fh:
                if line.startswith("model name"):
                    return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return platform.processor() or "unknown"


def _git_revision() -> str:
    try:
        rev = subprocess.run(["git", "-C", ROOT, "rev-parse", "--short", "HEAD"],
                             capture_output=True, text=True, timeout=10).stdout.strip()
        dirty = subprocess.run(["git", "-C", ROOT, "status", "--porcelain", "--untracked-files=no"],
                               capture_output=True, text=True, timeout=10).stdout.strip()
        return rev + ("+dirty" if dirty else "") if rev else "unknown"
    except (OSError, subprocess.SubprocessError):
        return "unknown"


def _load() -> list[float]:
    return [round(x, 2) for x in os.getloadavg()] if hasattr(os, "getloadavg") else []


def speed_probe() -> float:
    """The machine's speed now: median ms of a fixed numpy workload (sorting 2**20 doubles).

    The VM's speed changes from minute to minute for all code alike; the probe at the start
    and the end of a run shows how fast the machine was while the cases ran, so runs can be
    compared (a run with a 1.5x slower probe ran on a 1.5x slower machine)."""
    x = np.random.default_rng(0).random(2 ** 20)
    y = x.copy()
    times = []
    for _ in range(7):
        y[:] = x  # in place: no allocation, so no page faults in the timing
        t0 = time.perf_counter()
        y.sort(kind="quicksort")
        times.append(time.perf_counter() - t0)
    return round(float(np.median(times)) * 1e3, 2)


def machine_info() -> dict[str, Any]:
    """CPU, cores, versions, the load average (1, 5, 15 min) and the speed probe now."""
    import scipy

    try:
        import numba

        nb = {"numba": numba.__version__, "numba_threads": numba.get_num_threads()}
    except ImportError:  # pragma: no cover - numba is the "fast" extra
        nb = {"numba": None, "numba_threads": 1}
    return {"cpu_model": _cpu_model(), "logical_cores": os.cpu_count(),
            "platform": platform.platform(), "python": platform.python_version(),
            "numpy": np.__version__, "scipy": scipy.__version__, **nb,
            "git": _git_revision(), "load_average_start": _load(),
            "speed_probe_ms_start": speed_probe(),
            "date": time.strftime("%Y-%m-%d %H:%M:%S %z")}


# ------------------------------------------------------------------------------- inputs
def knot_polyline(n_vert: int) -> curves.Polyline:
    """The knot (5.2) sampled at ``n_vert`` equally spaced parameters, closed."""
    s = 2.0 * np.pi * np.arange(n_vert) / n_vert
    return curves.Polyline.from_points(CURVES["knot"].r(s), closed=True)


def trajectory_queries(m: int, laps: float = 1.5) -> np.ndarray:
    """``m`` points along a smooth path winding within about 0.3 of the knot."""
    tau = np.linspace(0.0, 1.0, m, endpoint=False)
    s = 2.0 * np.pi * laps * tau + 0.3
    w = 2.0 * np.pi * tau
    off = 0.18 * np.c_[np.sin(7 * w + 0.5), np.cos(5 * w), np.sin(3 * w + 1.0)]
    return np.ascontiguousarray(CURVES["knot"].r(s) + off)


def uniform_queries(curve: curves.Curve, m: int, rng: np.random.Generator) -> np.ndarray:
    """``m`` points uniform in the bounding box of the curve."""
    pts = curve.sample(4096)[1]
    lo, hi = pts.min(axis=0), pts.max(axis=0)
    return np.ascontiguousarray(lo + rng.random((m, 3)) * (hi - lo))


# ------------------------------------------------------------------------------- timing
def _stats(values: list[float]) -> dict[str, float]:
    a = np.asarray(values, dtype=np.float64)
    q25, med, q75 = np.percentile(a, [25, 50, 75])
    return {"median": float(med), "q25": float(q25), "q75": float(q75), "min": float(a.min()),
            "max": float(a.max()), "repeats": len(a)}


def time_single(fn: Callable[[np.ndarray], Any], pts: np.ndarray, repeats: int,
                rows_2d: bool = False) -> dict[str, Any]:
    """Per-call wall and CPU time of ``fn(p)`` over the points, one value per repeat (us).

    Each point is passed as its own array of shape (n,) (or (1, n) with ``rows_2d``)."""
    rows = [np.array(p[None] if rows_2d else p) for p in pts]
    fn(rows[0])
    wall, cpu = [], []
    for _ in range(repeats):
        c0, t0 = time.process_time(), time.perf_counter()
        for p in rows:
            fn(p)
        wall.append((time.perf_counter() - t0) / len(rows) * 1e6)
        cpu.append((time.process_time() - c0) / len(rows) * 1e6)
    out = {"unit": "us/call", **_stats(wall), "cpu_median": float(np.median(cpu)),
           "calls_per_repeat": len(rows)}
    out["us_per_call"] = out["median"]
    return out


def time_batch(fn: Callable[[np.ndarray], Any], pts: np.ndarray, repeats: int
               ) -> dict[str, Any]:
    """Throughput of one call ``fn(pts)``, one value per repeat (queries/s)."""
    fn(pts[:300])
    fn(pts[:10])
    m = len(pts)
    qps, cpu = [], []
    for _ in range(repeats):
        c0, t0 = time.process_time(), time.perf_counter()
        fn(pts)
        qps.append(m / (time.perf_counter() - t0))
        cpu.append((time.process_time() - c0) / m * 1e6)
    out = {"unit": "queries/s", **_stats(qps), "cpu_us_per_query_median": float(np.median(cpu)),
           "batch_size": m}
    out["queries_per_s"] = out["median"]
    out["us_per_query"] = 1e6 / out["median"]
    return out


# ------------------------------------------------------------------------------- brute force
def brute_polyline(poly: curves.Polyline, q: np.ndarray, chunk_elems: int = 1_000_000
                   ) -> dict[str, np.ndarray]:
    """Closest points by testing every segment: distance, point, tangent (rounded corners)."""
    v = poly.vertices
    a = v
    b = np.roll(v, -1, axis=0)
    d = b - a
    l2 = np.sum(d * d, axis=-1)
    nseg = len(a)
    m = len(q)
    dist = np.empty(m)
    seg = np.empty(m, dtype=np.int64)
    u = np.empty(m)
    step = max(1, chunk_elems // nseg)
    for i in range(0, m, step):
        x = q[i:i + step]
        t = np.einsum("qsk,sk->qs", x[:, None, :] - a[None], d) / l2
        t = np.clip(t, 0.0, 1.0)
        foot = a[None] + t[..., None] * d[None]
        d2 = np.sum((x[:, None, :] - foot) ** 2, axis=-1)
        k = np.argmin(d2, axis=1)
        seg[i:i + step] = k
        u[i:i + step] = t[np.arange(len(x)), k]
        dist[i:i + step] = np.sqrt(d2[np.arange(len(x)), k])
    point = a[seg] + u[:, None] * d[seg]
    vec = q - point
    lengths = np.sqrt(l2)
    s_arc = np.concatenate([[0.0], np.cumsum(lengths)])[seg] + u * lengths[seg]
    direc = d / lengths[:, None]
    tan = direc[seg].copy()
    # A vertex foot: the tangent of the rounded corner, the mean of the two directions made
    # orthogonal to D (Lemma 2, (3.13)); a foot at u = 1 is the next segment's start vertex.
    at0, at1 = u <= 0.0, u >= 1.0
    other = np.where(at0, (seg - 1) % nseg, (seg + 1) % nseg)
    corner = at0 | at1
    avg = tan + direc[other]
    dh = vec / np.maximum(dist, 1e-300)[:, None]
    proj = avg - np.sum(avg * dh, axis=-1, keepdims=True) * dh
    proj /= np.linalg.norm(proj, axis=-1, keepdims=True)
    tan[corner] = proj[corner]
    return {"distance": dist, "point": point, "vector": vec, "tangent": tan, "s": s_arc,
            "near_offset": 0.3 * float(np.mean(lengths))}


def brute_knot(q: np.ndarray, grid: int = 20000, band: float = 1e-3) -> dict[str, np.ndarray]:
    """Closest points on the knot: every local minimum of a dense grid within ``band`` of the
    best, refined by bisection on ``f'(s) = -r'(s).(p - r(s))`` with the formulas of (5.2)."""
    spec = CURVES["knot"]
    s = 2.0 * np.pi * np.arange(grid) / grid
    ds = 2.0 * np.pi / grid
    pts = spec.r(s)
    pairs_q, pairs_s = [], []
    for i in range(0, len(q), 200):
        x = q[i:i + 200]
        d = np.linalg.norm(x[:, None, :] - pts[None], axis=-1)
        is_min = (d <= np.roll(d, 1, axis=1)) & (d <= np.roll(d, -1, axis=1))
        is_min &= d <= d.min(axis=1, keepdims=True) + band
        qi, si = np.nonzero(is_min)
        pairs_q.append(qi + i)
        pairs_s.append(s[si])
    qi = np.concatenate(pairs_q)
    lo = np.concatenate(pairs_s) - ds
    hi = lo + 2.0 * ds

    def slope(ss: np.ndarray) -> np.ndarray:
        return -np.sum(spec.dr(ss) * (q[qi] - spec.r(ss)), axis=-1)

    g_lo, g_hi = slope(lo), slope(hi)
    ok = (g_lo < 0) & (g_hi > 0)
    for _ in range(80):
        mid = 0.5 * (lo + hi)
        g = slope(mid)
        lo = np.where(g < 0, mid, lo)
        hi = np.where(g < 0, hi, mid)
    sm = np.where(ok, 0.5 * (lo + hi), lo + ds)
    dm = np.linalg.norm(q[qi] - spec.r(sm), axis=-1)
    best = np.full(len(q), np.inf)
    np.minimum.at(best, qi, dm)
    pick = np.nonzero(dm == best[qi])[0]
    s_best = np.empty(len(q))
    s_best[qi[pick]] = sm[pick]
    point = spec.r(s_best)
    d1 = spec.dr(s_best)
    return {"distance": best, "point": point, "vector": q - point,
            "tangent": d1 / np.linalg.norm(d1, axis=-1, keepdims=True), "s": s_best,
            "near_offset": 1e-3}


def reference_field(field: VectorField, ref: dict[str, np.ndarray]) -> np.ndarray:
    """(3.30) for a static closed curve from a brute-force closest point: v_r (-G n + H T)."""
    D = ref["distance"]
    n = ref["vector"] / np.maximum(D, 1e-300)[:, None]
    G = field.gain(D)
    H = np.sqrt(np.maximum(1.0 - G * G, 0.0))
    raw = -G[:, None] * n + H[:, None] * ref["tangent"]
    return field.speed * raw / np.linalg.norm(raw, axis=-1, keepdims=True)


def check_exact(label: str, curve: curves.Curve, field: VectorField, q: np.ndarray,
                ref: dict[str, np.ndarray], single_idx: np.ndarray) -> dict[str, Any]:
    """Compare batch and single-call closest points and field values with brute force."""
    cp = curve.closest(q)
    rec = field.evaluate(q)
    phi_ref = reference_field(field, ref)
    uniq = np.asarray(cp.unique)
    # The branch-keeping query of the controller's dR_r/dt, started off the closest parameter.
    near = curve.closest_near(q, ref["s"] + ref["near_offset"])
    errs = {
        "closest_distance": float(np.max(np.abs(cp.distance - ref["distance"]))),
        "closest_near_distance_unique": float(np.max(
            np.abs(near.distance - ref["distance"])[uniq], initial=0.0)),
        "closest_point_unique": float(np.max(np.linalg.norm(cp.point - ref["point"], axis=-1)[uniq],
                                             initial=0.0)),
        "evaluate_distance": float(np.max(np.abs(rec.distance - ref["distance"]))),
        "evaluate_velocity_unique": float(np.max(
            np.linalg.norm(rec.velocity - phi_ref, axis=-1)[uniq], initial=0.0)),
    }
    # velocity: the compiled path for polylines; everywhere the field of evaluate (the same
    # minimizer where it is not unique).
    vel = field.velocity(q)
    errs["velocity_unique"] = float(np.max(np.linalg.norm(vel - phi_ref, axis=-1)[uniq],
                                           initial=0.0))
    errs["velocity_vs_evaluate"] = float(np.max(np.linalg.norm(vel - rec.velocity, axis=-1)))
    # The single-call path: the same points one per call must give the same results.
    one_cp = [curve.closest(q[i]) for i in single_idx]
    one_rec = [field.evaluate(q[i]) for i in single_idx]
    errs["single_velocity_vs_batch"] = float(max(
        np.linalg.norm(field.velocity(q[i]) - vel[i]) for i in single_idx))
    errs["single_closest_distance"] = float(max(
        abs(float(c.distance) - ref["distance"][i]) for c, i in zip(one_cp, single_idx,
                                                                   strict=True)))
    errs["single_vs_batch_velocity"] = float(max(
        np.linalg.norm(r.velocity - rec.velocity[i]) for r, i in zip(one_rec, single_idx,
                                                                     strict=True)))
    worst = max(errs.values())
    return {"check": label, "points": len(q), "unique": int(uniq.sum()),
            "single_calls": len(single_idx), "max_errors": errs, "max_error": worst,
            "tolerance": EXACT_TOL, "ok": bool(worst <= EXACT_TOL)}


def check_row_sum() -> dict[str, Any]:
    """The column-by-column sums of the fast paths give numpy's bits (signed zeros included)."""
    from vfnav.curves._base import _row_sum

    rng = np.random.default_rng(5)
    bad = 0
    for n in range(1, 8):
        x = rng.normal(size=(4096, n)) * 10.0 ** rng.integers(-30, 30, (4096, n))
        x[rng.random(x.shape) < 0.3] = -0.0
        ref = np.add.reduce(x, axis=-1)
        got = _row_sum(x)
        bad += int(np.sum((ref != got) | (np.signbit(ref) != np.signbit(got))))
    return {"check": "row sums bitwise (n = 1..7)", "points": 7 * 4096, "unique": 0,
            "single_calls": 0, "max_errors": {"mismatches": float(bad)}, "max_error": float(bad),
            "tolerance": 0.0, "ok": bad == 0}


# ------------------------------------------------------------------------------- cases
def query_cases(label: str, curve: curves.Curve, field: VectorField, sets: dict[str, np.ndarray],
                n_single: int, repeats: int, results: list[dict[str, Any]]) -> None:
    """closest / evaluate x single / batch x query sets for one curve (and, for a polyline,
    the bare compiled kernel, the floor of ``closest``)."""
    ops: list[tuple[str, Callable[[np.ndarray], Any]]] = [("closest", curve.closest),
                                                          ("evaluate", field.evaluate),
                                                          ("velocity", field.velocity)]
    if isinstance(curve, curves.Polyline):
        index, atol = curve.geometry.index, curve.geometry.atol

        def kernel(x: np.ndarray) -> Any:
            return _segments.closest(index, x, rtol=1e-6, atol=atol, max_candidates=4)

        ops.insert(0, ("kernel", kernel))
    for op, fn in ops:
        for qname, pts in sets.items():
            for mode in ("single", "batch"):
                load = _load()
                if mode == "single":
                    r = time_single(fn, pts[:n_single], repeats, rows_2d=op == "kernel")
                else:
                    r = time_batch(fn, pts, repeats)
                r.update(case=f"{label} {op} {mode}", curve=label, op=op, mode=mode,
                         queries=qname, load_average=load)
                results.append(r)
                _print_row(r)


def quad_cases(repeats: int, quick: bool, results: list[dict[str, Any]]
               ) -> tuple[dict[str, Any], dict[str, Any]]:
    """The controller step on the states of a run (compiled and numpy paths, and their
    agreement), and the whole 20 s scenario."""
    field = VectorField(curves.named("knot"), speed=SPEED, gain=gains.atan(k_f=K_F))
    ctrl = Quadcopter(field, mass=QUAD["mass"], k_v=QUAD["k_v"], k_beta=QUAD["k_beta"],
                      drag=QUAD["drag"])
    model = sim.Quadcopter(mass=QUAD["mass"], drag=QUAD["drag"])
    x0 = model.make_state(QUAD_X0)
    warm = sim.simulate(model, ctrl.policy(), x0, 3.0, dt=0.005, control_dt=0.01)
    states = warm.x[:: 2 if quick else 1]
    P, V, R = sim.Quadcopter.unpack(states)
    ts = warm.t[:: 2 if quick else 1]
    rows = [(float(ts[i]), P[i].copy(), V[i].copy(), R[i].copy()) for i in range(len(ts))]
    numpy_ctrl = Quadcopter(field, mass=QUAD["mass"], k_v=QUAD["k_v"], k_beta=QUAD["k_beta"],
                            drag=QUAD["drag"], compiled=False)
    cases = [("quadcopter step", ctrl), ("quadcopter step (numpy path)", numpy_ctrl)]
    for case, c in cases:
        c(*rows[0])
        wall, cpu = [], []
        load = _load()
        for _ in range(repeats if c is ctrl else max(1, repeats // 2)):
            c0, t0 = time.process_time(), time.perf_counter()
            for t, p, v, Rm in rows:
                c(t, p, v, Rm)
            wall.append((time.perf_counter() - t0) / len(rows) * 1e6)
            cpu.append((time.process_time() - c0) / len(rows) * 1e6)
        r = {"case": case, "curve": "knot", "op": "controller", "mode": "single",
             "queries": "run states", "unit": "us/call", **_stats(wall),
             "cpu_median": float(np.median(cpu)), "calls_per_repeat": len(rows),
             "compiled": c.compiled, "load_average": load}
        r["us_per_call"] = r["median"]
        results.append(r)
        _print_row(r)
    # The compiled step gives the numpy path's command: thrust and body rates on every state.
    gap = {"thrust": 0.0, "body_rates": 0.0}
    for t, p, v, Rm in rows:
        a, b = ctrl(t, p, v, Rm), numpy_ctrl(t, p, v, Rm)
        gap["thrust"] = max(gap["thrust"], abs(a.thrust - b.thrust))
        gap["body_rates"] = max(gap["body_rates"], float(np.max(np.abs(a.body_rates
                                                                         - b.body_rates))))

    duration = 20.0
    n_rep = 1 if quick else 3
    wall, cpu = [], []
    load = _load()
    res = None
    for _ in range(n_rep):
        c0, t0 = time.process_time(), time.perf_counter()
        res = sim.simulate(model, ctrl.policy(), x0, duration, dt=0.005, control_dt=0.01)
        wall.append(time.perf_counter() - t0)
        cpu.append(time.process_time() - c0)
    steps = len(res.t)
    D = np.asarray(res.signals["D"])
    r = {"case": "scenario knot quadcopter 20 s", "curve": "knot", "op": "simulate",
         "mode": "scenario", "queries": "closed loop", "unit": "s", **_stats(wall),
         "cpu_median": float(np.median(cpu)), "controller_steps": steps,
         "us_per_controller_step": float(np.median(wall)) / steps * 1e6,
         "real_time_factor": duration / float(np.median(wall)), "finished": bool(res.finished),
         "final_distance": float(D[-1]), "load_average": load}
    results.append(r)
    _print_row(r)
    check = {"check": "quadcopter compiled vs numpy", "points": len(rows), "unique": 0,
             "single_calls": len(rows), "max_errors": gap, "max_error": max(gap.values()),
             "tolerance": EXACT_TOL, "ok": bool(max(gap.values()) <= EXACT_TOL)}
    return {"finished": bool(res.finished), "final_distance": float(D[-1])}, check


# ------------------------------------------------------------------------------- report
_HEADER = (f"{'case':40s} {'queries':11s} {'median':>12s} {'IQR':>23s} {'min .. max':>23s} "
           f"{'unit':9s} {'cpu':>9s} {'load':>5s}")


def _fmt(x: float) -> str:
    if x >= 1e5:
        return f"{x:.3g}"
    if x >= 100:
        return f"{x:.0f}"
    if x >= 10:
        return f"{x:.1f}"
    return f"{x:.2f}"


def _print_row(r: dict[str, Any]) -> None:
    cpu = r.get("cpu_median", r.get("cpu_us_per_query_median"))
    cpu_s = "" if cpu is None else (_fmt(cpu) + ("us/q" if r["unit"] == "queries/s" else ""))
    load = r.get("load_average") or [float("nan")]
    print(f"{r['case']:40s} {r['queries']:11s} {_fmt(r['median']):>12s} "
          f"{_fmt(r['q25']) + ' .. ' + _fmt(r['q75']):>23s} "
          f"{_fmt(r['min']) + ' .. ' + _fmt(r['max']):>23s} {r['unit']:9s} {cpu_s:>9s} "
          f"{load[0]:5.2f}", flush=True)


def _find(results: list[dict[str, Any]], case: str, queries: str | None = None
          ) -> dict[str, Any] | None:
    for r in results:
        if r["case"] == case and (queries is None or r["queries"] == queries):
            return r
    return None


def ratios(results: list[dict[str, Any]]) -> list[dict[str, Any]]:
    """Batch vs single, evaluate vs closest, closest vs kernel, evaluate vs velocity, and the
    thesis' 45 us per arrow."""
    out = []
    for r in results:
        if r["mode"] != "batch":
            continue
        single = _find(results, r["case"].replace(" batch", " single"), r["queries"])
        if single:
            out.append({"ratio": f"{r['case'].replace(' batch', '')} ({r['queries']}): "
                        "single-call time / batch time per query",
                        "value": single["median"] / r["us_per_query"]})
    # Time of one operation over another's on the same curve, queries and mode.
    for num, den in (("evaluate", "closest"), ("closest", "kernel"), ("evaluate", "velocity")):
        for r in results:
            other = _find(results, r["case"].replace(num, den), r["queries"]) if (
                r["op"] == num) else None
            if other:
                key = "us_per_query" if r["mode"] == "batch" else "median"
                label = "bare kernel" if den == "kernel" else den
                out.append({"ratio": f"{r['case']} ({r['queries']}): {num} / {label} time",
                            "value": r[key] / other[key]})
    for r in results:
        if r["op"] in ("evaluate", "velocity") and r["curve"] in ("polyline N=1000", "knot"):
            t = r["us_per_query"] if r["mode"] == "batch" else r["median"]
            out.append({"ratio": f"{r['case']} ({r['queries']}): thesis 45 us per arrow / "
                        "this time", "value": THESIS_US_PER_ARROW / t})
    return out


def _time_us(r: dict[str, Any]) -> float:
    """Time per query or call of a case, us (seconds for the scenario)."""
    return r["us_per_query"] if r["unit"] == "queries/s" else r["median"]


def _best_us(r: dict[str, Any]) -> float:
    """Best (least loaded) time per query or call of a case over its repeats."""
    return 1e6 / r["max"] if r["unit"] == "queries/s" else r["min"]


def compare(results: list[dict[str, Any]], baseline: dict[str, Any]) -> list[dict[str, Any]]:
    """Speed-up of each case over the same case of a baseline JSON (its time / this time), of
    the medians and of the best repeats (the latter less sensitive to other jobs' load)."""
    out = []
    for r in results:
        b = _find(baseline["cases"], r["case"], r["queries"])
        if b:
            out.append({"case": r["case"], "queries": r["queries"], "baseline": _time_us(b),
                        "current": _time_us(r), "speedup": _time_us(b) / _time_us(r),
                        "speedup_best": _best_us(b) / _best_us(r),
                        "unit": "s" if r["unit"] == "s" else "us"})
    return out


def markdown(report: dict[str, Any], baseline: dict[str, Any] | None = None) -> str:
    """The README table of a report: per case the median time and spread (and a baseline)."""
    m = report["machine"]
    lines = [f"Machine: {m['cpu_model']}, {m['logical_cores']} logical cores, "
             f"{m['numba_threads']} numba threads; Python {m['python']}, numpy {m['numpy']}, "
             f"numba {m['numba']}; load average {m['load_average_start']} at the start, "
             f"{m.get('load_average_end')} at the end; speed probe (sorting 2^20 doubles) "
             f"{m.get('speed_probe_ms_start')} ms at the start, {m.get('speed_probe_ms_end')} ms "
             f"at the end; {m['date']}"
             f"{' (quick run)' if report.get('quick') else ''}.", ""]
    head = "| case | queries | median | IQR | unit | per query |"
    sep = "|---|---|---:|---:|---|---:|"
    if baseline is not None:
        head += " before | speed-up (median, best) |"
        sep += "---:|---:|"
    lines += [head, sep]
    for r in report["cases"]:
        per = (f"{r['us_per_query']:.3g} us" if r["unit"] == "queries/s" else
               f"{r['us_per_controller_step']:.0f} us/step" if r["unit"] == "s" else "")
        row = (f"| {r['case']} | {r['queries']} | {_fmt(r['median'])} | "
               f"{_fmt(r['q25'])} .. {_fmt(r['q75'])} | {r['unit']} | {per} |")
        if baseline is not None:
            b = _find(baseline["cases"], r["case"], r["queries"])
            if b:
                unit = "s" if r["unit"] == "s" else "us"
                row += (f" {_fmt(_time_us(b))} {unit} | {_time_us(b) / _time_us(r):.2f}x, "
                        f"{_best_us(b) / _best_us(r):.2f}x |")
            else:
                row += " | |"
        lines.append(row)
    lines += ["", "| target (issue 8) | queries | measured | met |", "|---|---|---:|---|"]
    for t in report["targets"]:
        unit = {"us_per_call": "us/call", "queries_per_s": "queries/s",
                "us_per_query": "us/query"}[t["metric"]]
        lines.append(f"| {t['text']} | {t['queries']} | {_fmt(t['measured'])} {unit} | "
                     f"{'yes' if t['met'] else 'no'} |")
    return "\n".join(lines)


def target_report(results: list[dict[str, Any]]) -> list[dict[str, Any]]:
    out = []
    for tg in TARGETS:
        for r in results:
            if r["case"] != tg["case"]:
                continue
            val = r[tg["metric"]]
            met = val <= tg["value"] if tg["op"] == "<=" else val >= tg["value"]
            out.append({**tg, "queries": r["queries"], "measured": val, "met": bool(met)})
    return out


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="smaller batches, fewer repeats")
    parser.add_argument("--out", default=os.path.join(ROOT, "benchmarks", "results.json"),
                        help="JSON output path (default benchmarks/results.json)")
    parser.add_argument("--skip", default="", help="comma-separated groups to skip: "
                        "polyline,knot,quad,exact (for development; the full suite is the default)")
    parser.add_argument("--baseline", help="a previous JSON: add the speed-up of each case")
    parser.add_argument("--render", metavar="JSON", help="print the markdown table of a saved "
                        "JSON (with --baseline, its speed-ups) and exit without running")
    args = parser.parse_args(argv)
    baseline = None
    if args.baseline:
        with open(args.baseline) as fh:
            baseline = json.load(fh)
    if args.render:
        with open(args.render) as fh:
            print(markdown(json.load(fh), baseline))
        return 0
    skip = {s for s in args.skip.split(",") if s}
    quick = args.quick
    repeats = 3 if quick else 7
    info = machine_info()
    print(f"vfnav benchmarks ({'quick' if quick else 'full'}) on {info['cpu_model']}, "
          f"{info['logical_cores']} logical cores, {info['numba_threads']} numba threads, "
          f"load average {info['load_average_start']}, speed probe "
          f"{info['speed_probe_ms_start']} ms")
    print(f"Python {info['python']}, numpy {info['numpy']}, numba {info['numba']}, "
          f"scipy {info['scipy']}, git {info['git']}")
    print("median and IQR over repeats; cpu = process CPU time (summed over threads)\n")
    print(_HEADER)
    rng = np.random.default_rng(2022)
    results: list[dict[str, Any]] = []
    checks: list[dict[str, Any]] = []
    n_check = 300 if quick else 2000
    if "polyline" not in skip:
        for n_vert in (1000, 100_000):
            poly = knot_polyline(n_vert)
            field = VectorField(poly, speed=SPEED, gain=gains.atan(k_f=K_F))
            m = 10_000 if quick else 100_000
            sets = {"trajectory": trajectory_queries(m), "uniform": uniform_queries(poly, m, rng)}
            n_single = 200 if quick else 1000
            query_cases(f"polyline N={n_vert}", poly, field, sets, n_single, repeats, results)
            if "exact" not in skip:
                for qname, pts in sets.items():
                    idx = np.arange(min(n_check, len(pts)))
                    q = pts[idx]
                    checks.append(check_exact(f"polyline N={n_vert} {qname}", poly, field, q,
                                              brute_polyline(poly, q), idx[:min(200, n_single)]))
    if "knot" not in skip:
        knot = curves.named("knot")
        field = VectorField(knot, speed=SPEED, gain=gains.atan(k_f=K_F))
        m = 2_000 if quick else 20_000
        sets = {"trajectory": trajectory_queries(m), "uniform": uniform_queries(knot, m, rng)}
        query_cases("knot", knot, field, sets, 50 if quick else 200, 3 if quick else 5, results)
        if "exact" not in skip:
            for qname, pts in sets.items():
                idx = np.arange(min(n_check // 2, len(pts)))
                q = pts[idx]
                checks.append(check_exact(f"knot {qname}", knot, field, q, brute_knot(q),
                                          idx[:50]))
    if "exact" not in skip:
        checks.append(check_row_sum())
    scenario = None
    if "quad" not in skip:
        scenario, quad_check = quad_cases(3 if quick else 5, quick, results)
        if "exact" not in skip:
            checks.append(quad_check)
    rat = ratios(results)
    tgt = target_report(results)
    print("\nratios")
    for r in rat:
        print(f"  {r['ratio']:95s} {r['value']:8.2f}")
    print("\ntargets (issue 8; medians of this run)")
    for t in tgt:
        unit = {"us_per_call": "us/call", "queries_per_s": "queries/s",
                "us_per_query": "us/query"}[t["metric"]]
        print(f"  {t['text']:62s} {t['queries']:11s} {_fmt(t['measured']):>10s} {unit:10s} "
              f"{'met' if t['met'] else 'NOT met'}")
    print("\nexactness (max abs error vs brute force, tolerance 1e-9; row sums: bitwise)")
    for c in checks:
        worst = max(c["max_errors"], key=c["max_errors"].get)
        print(f"  {c['check']:32s} {c['points']:6d} points ({c['unique']} unique), "
              f"{c['single_calls']} single calls: max {c['max_error']:.2e} ({worst}) "
              f"{'ok' if c['ok'] else 'FAILED'}")
    info["load_average_end"] = _load()
    info["speed_probe_ms_end"] = speed_probe()
    report = {"suite": "vfnav benchmarks/run.py", "quick": quick, "machine": info,
              "parameters": {"speed": SPEED, "gain": f"atan(k_f={K_F})", "quadcopter": QUAD,
                             "thesis_us_per_arrow": THESIS_US_PER_ARROW,
                             "exact_tolerance": EXACT_TOL},
              "cases": results, "ratios": rat, "targets": tgt, "exactness": checks,
              "scenario": scenario}
    if baseline is not None:
        report["baseline"] = {"machine": baseline["machine"],
                              "comparison": compare(results, baseline)}
        print("\nspeed-up over the baseline (its time / this time: medians, best repeats)")
        for c in report["baseline"]["comparison"]:
            print(f"  {c['case']:40s} {c['queries']:11s} {_fmt(c['baseline']):>10s} -> "
                  f"{_fmt(c['current']):>10s} {c['unit']:3s} {c['speedup']:6.2f}x "
                  f"{c['speedup_best']:6.2f}x")
    out = os.path.abspath(args.out)
    os.makedirs(os.path.dirname(out), exist_ok=True)
    with open(out, "w") as fh:
        json.dump(report, fh, indent=1)
    print(f"\nload average at the end {info['load_average_end']}, speed probe "
          f"{info['speed_probe_ms_end']} ms; JSON written to {out}")
    bad = [c["check"] for c in checks if not c["ok"]]
    if bad:
        print(f"EXACTNESS FAILED: {', '.join(bad)}", file=sys.stderr)
        return 1
    return 0


if __name__ == "__main__":
    sys.exit(main())
