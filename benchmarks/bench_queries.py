"""Every field query of issue 18's table, compiled path and numpy path side by side, in one
process.

Curves: a closed 3D polyline through N = 1000 points of the knot (5.2), the named knot, the
same knot as formulas (``curves.Expression``), as a Python lambda (``curves.Parametric``) and
as a closed quintic ``Spline.through`` 40 of its points, and the time-varying saddle (5.6) at
t = 3 (and at a new time per call, 1 ms apart).
Field ``VectorField(curve, speed=4)`` (atan gain).
Queries: ``velocity``, ``evaluate`` (the full record), ``jacobian``, ``time_derivative``, one
point per call (us per call, Python included) and in one batch call (us per point; a batch
``evaluate`` is the numpy path on every curve). Each
compiled row has its numpy twin: the same field with its compiled ``velocity`` / ``jacobian``
switched off (``field._fast = None``), and for the polyline's
Jacobian also the branch-keeping central difference that served it before (``old FD``).
The cases are timed in turn, repeat after repeat, so that a slow spell of the shared machine
slows all of them alike; medians over the repeats, ratios to ``velocity`` on the same curve.
Not a test: no timed assertions.

Run: ``PYTHONPATH=src python benchmarks/bench_queries.py [--repeats R] [--batch M]``
"""

from __future__ import annotations

import argparse
import os
import statistics
import time
from collections.abc import Callable

import numpy as np
from bench_expression_field import KNOT, _knot_lambda  # the knot as formulas and a lambda

from vfnav import VectorField, curves


def _at(fn: Callable, t: float) -> Callable[[np.ndarray], np.ndarray]:
    """``fn`` at time ``t``."""
    return lambda x: fn(x, t)


def _new_time(fn: Callable, t: float) -> Callable[[np.ndarray], np.ndarray]:
    """``fn`` at a time 1 ms after that of its previous call."""
    clock = [t]

    def call(x: np.ndarray) -> np.ndarray:
        clock[0] += 1e-3
        return fn(x, clock[0])
    return call


def _numpy_twin(curve: curves.Curve) -> VectorField:
    f = VectorField(curve, speed=4.0)
    f._fast = None          # velocity() and jacobian() take the numpy path
    f._fast_jac = False
    f._tv = None            # and every query of a time-varying curve
    return f


def _old_fd_jacobian(f: VectorField) -> Callable[[np.ndarray], np.ndarray]:
    """The polyline Jacobian before this change: the global record, then the branch-keeping
    central difference (``VectorField._finite_differences``, still the path of hairpins)."""
    def jac(x: np.ndarray) -> np.ndarray:
        p = x.reshape(-1, f.dim)
        rec = f._evaluate(p, 0.0, None)
        return f._finite_differences(p, 0.0, np.reshape(rec.s, -1), True, False)[0]
    return jac


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeats", type=int, default=7, help="timed repeats (median)")
    ap.add_argument("--batch", type=int, default=2000, help="points of a batch call")
    args = ap.parse_args()
    rng = np.random.default_rng(0)
    knot = curves.named("knot")
    s = np.linspace(0.0, 2 * np.pi, 1000, endpoint=False)
    poly = curves.Polyline.from_points(knot.point(s), closed=True)
    expr = curves.Expression(KNOT, (0, "2*pi"), closed=True)
    lam = curves.Parametric(_knot_lambda, (0.0, 2 * np.pi), closed=True)
    spline = curves.Spline.through(knot.point(s[::25]), closed=True)
    saddle = curves.named("saddle")
    # Points within about 0.3 of the knot (the trajectory-like queries of a controller).
    pts = np.ascontiguousarray(knot.point(rng.uniform(0, 2 * np.pi, args.batch))
                               + rng.normal(scale=0.3, size=(args.batch, 3)))
    t_saddle = 3.0
    sad_pts = np.ascontiguousarray(saddle.point(rng.uniform(0, 2 * np.pi, args.batch), t_saddle)
                                   + rng.normal(scale=0.3, size=(args.batch, 3)))
    fields = {"polyline N=1000": VectorField(poly, speed=4.0),
              "named knot": VectorField(knot, speed=4.0),
              "Expression knot": VectorField(expr, speed=4.0),
              "Parametric lambda knot": VectorField(lam, speed=4.0),
              "Spline.through 40 knot points": VectorField(spline, speed=4.0),
              "saddle (5.6), t=3": VectorField(saddle, speed=4.0)}
    twins = {name: _numpy_twin(f.curve) for name, f in fields.items()
             if f.backend == "compiled"}
    cases: dict[str, tuple[Callable, np.ndarray, str]] = {}
    for name, f in fields.items():
        P = sad_pts if f.curve.time_varying else pts
        t = t_saddle if f.curve.time_varying else 0.0
        tv = f._tv is not None       # every query of a time-varying curve is compiled
        for query in ("velocity", "evaluate", "jacobian", "time_derivative"):
            path = f.backend if (tv or query in ("velocity", "evaluate", "jacobian")) \
                else "numpy"
            cases[f"{name} | {query}"] = (_at(getattr(f, query), t), P, path)
            if name in twins and (tv or query in ("velocity", "evaluate", "jacobian")):
                cases[f"{name} | {query} (numpy path, forced)"] = (
                    _at(getattr(twins[name], query), t), P, "numpy")
        if tv:   # a new time at every call: the dense polyline's index is built each time
            cases[f"{name} | velocity, a new t per call"] = (_new_time(f.velocity, t), P,
                                                             "compiled")
        if name == "polyline N=1000":
            cases[f"{name} | jacobian (old FD)"] = (_old_fd_jacobian(f), P, "numpy")
    # Warm up: compiles or loads every kernel (numba's cache), builds the dense indexes.
    for call, P, _ in cases.values():
        call(P[0])
        call(P[:40])
    # The backends after the warm-up (a jacobian's compiled kernel is made on first use).
    # A callable numba cannot compile falls back to the numpy path on its first query.
    for name, f in fields.items():
        if f._tv is not None:
            continue
        fell_back = f.backend == "numpy"
        for key, served in ((f"{name} | velocity", not fell_back),
                            (f"{name} | jacobian", f._fast_jac and not fell_back),
                            (f"{name} | evaluate", f._fast_rec and not fell_back)):
            if cases[key][2] == "compiled" and not served:
                cases[key] = (cases[key][0], cases[key][1], "numpy")
    one_t: dict[str, list[float]] = {k: [] for k in cases}
    batch_t: dict[str, list[float]] = {k: [] for k in cases}
    load0 = os.getloadavg()
    for rep in range(args.repeats):
        for key, (call, P, path) in cases.items():
            slow = path == "numpy"
            if slow and rep >= 3:      # 100-1000x slower: three repeats tell
                continue
            m = 10 if slow else 500
            t0 = time.perf_counter()
            for i in range(m):
                call(P[i])
            t1 = time.perf_counter()
            nb = 200 if slow else len(P)
            call(P[:nb])
            t2 = time.perf_counter()
            one_t[key].append((t1 - t0) / m)
            batch_t[key].append((t2 - t1) / nb)
    load1 = os.getloadavg()
    print(f"load average {load0} at the start, {load1} at the end; {args.repeats} repeats "
          "(3 for numpy paths)")
    print("| curve | query | path | single call (us) | x velocity | batch (us/query) "
          "| batch (M q/s) |")
    print("|---|---|---|---:|---:|---:|---:|")
    base: dict[str, float] = {}
    for key, (_, _, path) in cases.items():
        name = key.split(" | ")[0]
        one = statistics.median(one_t[key]) * 1e6
        bat = statistics.median(batch_t[key]) * 1e6
        if key.endswith("| velocity"):
            base[name] = one
        ratio = one / base[name]
        print(f"| {key} | {path} | {one:.3g} | {ratio:.3g} | {bat:.3g} | {1 / bat:.3g} |")


if __name__ == "__main__":
    main()
