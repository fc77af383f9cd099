"""``VectorField.velocity`` on the knot (5.2) given three ways, in one process.

The named knot (``curves.named("knot")``, compiled formulas), the same knot as formulas
(``curves.Expression``, its tape run by the compiled interpreter) and as a Python lambda
(``curves.Parametric``, the numpy path). Prints the median time of a one-point call and of a
batch call per point (the fields timed in turn, repeat after repeat), with the backend each
field reports, the first calls' time (warm numba cache) and the ratios to the named knot.
Not a test: no timed assertions.

Run: ``PYTHONPATH=src python benchmarks/bench_expression_field.py [--batch M] [--repeats R]``
"""

from __future__ import annotations

import argparse
import statistics
import time

import numpy as np

from vfnav import VectorField, curves

KNOT = ["sin(s) + 2*sin(2*s)", "cos(s) - 2*cos(2*s)", "-sin(3*s)"]


def _knot_lambda(s: np.ndarray) -> np.ndarray:
    return np.stack([np.sin(s) + 2 * np.sin(2 * s), np.cos(s) - 2 * np.cos(2 * s),
                     -np.sin(3 * s)], axis=-1)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--batch", type=int, default=2000, help="points of the batch call")
    ap.add_argument("--repeats", type=int, default=15, help="timed repeats (median)")
    args = ap.parse_args()
    rng = np.random.default_rng(0)
    pts = np.ascontiguousarray(rng.uniform(-3.0, 3.0, size=(args.batch, 3)))
    single = pts[:200]
    fields = {
        "named knot": VectorField(curves.named("knot"), speed=1.0),
        "Expression knot": VectorField(curves.Expression(KNOT, (0, "2*pi"), closed=True),
                                       speed=1.0),
        "Parametric lambda knot": VectorField(
            curves.Parametric(_knot_lambda, (0.0, 2 * np.pi), closed=True), speed=1.0),
    }
    # Warm up (compiles or loads the kernels), then time the fields in turn, repeat after
    # repeat, so that a slow spell of the shared machine slows all of them alike.
    first = {}
    for name, field in fields.items():
        t0 = time.perf_counter()
        field.velocity(pts[0])
        field.velocity(pts[:40])
        field.velocity(pts)
        first[name] = time.perf_counter() - t0
    times: dict[str, tuple[list[float], list[float]]] = {name: ([], []) for name in fields}
    for rep in range(args.repeats):
        for name, field in fields.items():
            if field.backend == "numpy" and rep >= 3:  # 1000x slower: three repeats tell
                continue
            one_pts = single[:10] if field.backend == "numpy" else single
            t0 = time.perf_counter()
            for x in one_pts:
                field.velocity(x)
            t1 = time.perf_counter()
            field.velocity(pts)
            t2 = time.perf_counter()
            times[name][0].append((t1 - t0) / len(one_pts))
            times[name][1].append((t2 - t1) / len(pts))
    rows = {name: (field.backend, first[name], statistics.median(times[name][0]),
                   statistics.median(times[name][1])) for name, field in fields.items()}
    base = rows["named knot"]
    print(f"{'field':24s} {'backend':9s} {'first s':>8s} {'one us':>9s} {'batch us/pt':>12s} "
          f"{'one x':>7s} {'batch x':>8s}")
    for name, (backend, first, one, batch) in rows.items():
        print(f"{name:24s} {backend:9s} {first:8.2f} {one * 1e6:9.2f} {batch * 1e6:12.3f} "
              f"{one / base[2]:7.2f} {batch / base[3]:8.2f}")


if __name__ == "__main__":
    main()
