"""``VectorField.velocity`` on splines and on a user's Parametric callables, old path vs new.

Issue 18's user-curve rows, in one process: for each field, the numpy path (what
``velocity`` ran before: ``VectorField.evaluate(p).velocity`` of a twin field whose compiled
kernels are switched off) and the compiled path
(``velocity``, with the backend it reports), one-point calls and a batch, and the ratios to
the reference of each target:

- the racing scenario's closed quintic spline (``Spline.through``, 8 gates) against a
  polyline of similar size (the spline's own dense polyline: 2048 vertices);
- the knot (5.2) as a ``Parametric`` callable that numba compiles (``np.stack`` of a tuple)
  and as one it cannot (``np.c_``: the numpy path, with its warning), against the named knot.

Also the first velocity call of each field (numba's cache warm: for a Parametric this is the
compile of its callable, which numba cannot cache). Medians over repeats, the fields timed in
turn, repeat after repeat, so a slow spell of a shared machine slows all alike. Not a test.

Run: ``PYTHONPATH=src python benchmarks/bench_user_curves.py [--batch M] [--repeats R]
[--json PATH]``
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import time
import warnings
from collections.abc import Callable
from typing import Any

import numpy as np

from vfnav import VectorField, curves

GATES = [[0.0, 0.0, 2.0], [20.0, -5.0, 3.0], [38.0, 5.0, 4.0], [40.0, 22.0, 5.0],
         [22.0, 30.0, 4.0], [2.0, 26.0, 3.0], [-14.0, 18.0, 3.5], [-14.0, 4.0, 2.5]]


def knot_tuple(s: np.ndarray) -> np.ndarray:
    """The knot in plain numpy that numba compiles."""
    return np.stack((np.sin(s) + 2 * np.sin(2 * s), np.cos(s) - 2 * np.cos(2 * s),
                     -np.sin(3 * s)), axis=-1)


def knot_c(s: np.ndarray) -> np.ndarray:
    """The knot with ``np.c_``, which numba does not support."""
    return np.c_[np.sin(s) + 2 * np.sin(2 * s), np.cos(s) - 2 * np.cos(2 * s), -np.sin(3 * s)]


def _queries(curve: curves.Curve, m: int, rng: np.random.Generator) -> np.ndarray:
    pts = curve.sample(512)[1]
    lo, hi = pts.min(axis=0), pts.max(axis=0)
    pad = 0.2 * (hi - lo)
    return np.ascontiguousarray(lo - pad + rng.random((m, curve.dim)) * (hi - lo + 2 * pad))


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--batch", type=int, default=2000, help="points of the batch call")
    ap.add_argument("--repeats", type=int, default=9, help="timed repeats (median)")
    ap.add_argument("--json", help="write the rows to this JSON file")
    args = ap.parse_args()
    rng = np.random.default_rng(0)
    spline = curves.Spline.through(GATES, closed=True)
    poly = curves.Polyline(spline.sample(spline.samples)[1], closed=True)
    fields = {
        "spline (racing)": VectorField(spline, speed=7.0),
        "polyline of the spline N=2048": VectorField(poly, speed=7.0),
        "named knot": VectorField(curves.named("knot"), speed=1.0),
        "Parametric knot (compiles)": VectorField(
            curves.Parametric(knot_tuple, (0.0, 2 * np.pi), closed=True), speed=1.0),
        "Parametric knot np.c_ (numpy)": VectorField(
            curves.Parametric(knot_c, (0.0, 2 * np.pi), closed=True), speed=1.0),
    }
    pts = {name: _queries(f.curve, args.batch, rng) for name, f in fields.items()}
    first = {}
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", curves.NotCompiledWarning)
        for name, field in fields.items():
            t0 = time.perf_counter()
            field.velocity(pts[name][0])
            first[name] = time.perf_counter() - t0
            field.velocity(pts[name])
    # The numpy path: a twin of each field with its compiled kernels switched off (a
    # one-point evaluate, too, is compiled on every curve that compiles its velocity).
    twins = {}
    for field in fields.values():
        twin = VectorField(field.curve, speed=field.speed)
        twin._fast = None
        twin._fast_rec = False
        twins[id(field)] = twin
    paths: dict[str, Callable[[VectorField, np.ndarray], Any]] = {
        "numpy": lambda f, p: twins[id(f)].evaluate(p).velocity,
        "velocity": lambda f, p: f.velocity(p),
    }
    times: dict[tuple[str, str], tuple[list[float], list[float]]] = {
        (n, p): ([], []) for n in fields for p in paths}
    for rep in range(args.repeats):
        for name, field in fields.items():
            for path, call in paths.items():
                slow = path == "numpy" or field.backend == "numpy"
                if slow and rep >= 3:   # 10-1000x slower: three repeats tell
                    continue
                one_pts = pts[name][:10] if slow else pts[name][:200]
                batch = pts[name][:500] if slow else pts[name]
                t0 = time.perf_counter()
                for x in one_pts:
                    call(field, x)
                t1 = time.perf_counter()
                call(field, batch)
                t2 = time.perf_counter()
                times[name, path][0].append((t1 - t0) / len(one_pts))
                times[name, path][1].append((t2 - t1) / len(batch))
    rows = []
    for (name, path), (one, batch) in times.items():
        rows.append({"field": name, "path": path if path == "numpy" else fields[name].backend,
                     "first_s": first[name] if path == "velocity" else None,
                     "one_us": statistics.median(one) * 1e6,
                     "batch_us_per_query": statistics.median(batch) * 1e6})
    ref = {"spline (racing)": "polyline of the spline N=2048",
           "Parametric knot (compiles)": "named knot",
           "Parametric knot np.c_ (numpy)": "named knot"}
    by = {(r["field"], r["path"] != "numpy"): r for r in rows}
    print(f"load average {os.getloadavg()[0]:.2f} on {os.cpu_count()} CPUs")
    print(f"{'field':31s} {'path':9s} {'first s':>8s} {'one us':>9s} {'batch us/q':>11s} "
          f"{'one x ref':>10s} {'batch x ref':>12s}")
    for r in rows:
        base = by.get((ref.get(r["field"], r["field"]), True))
        one_x = r["one_us"] / base["one_us"]
        batch_x = r["batch_us_per_query"] / base["batch_us_per_query"]
        r["ref"] = base["field"]
        r["one_x_ref"], r["batch_x_ref"] = one_x, batch_x
        first_s = "" if r["first_s"] is None else f"{r['first_s']:.2f}"
        print(f"{r['field']:31s} {r['path']:9s} {first_s:>8s} {r['one_us']:9.2f} "
              f"{r['batch_us_per_query']:11.3f} {one_x:10.2f} {batch_x:12.2f}")
    if args.json:
        with open(args.json, "w") as fh:
            json.dump({"load": os.getloadavg(), "cpus": os.cpu_count(), "rows": rows}, fh,
                      indent=1)


if __name__ == "__main__":
    main()
