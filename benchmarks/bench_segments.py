"""Benchmark of the exact polyline closest-point kernel (``vfnav.curves._segments``).

Run ``python benchmarks/bench_segments.py`` (``--quick`` for a short run). For closed 3D
polylines of the knot ``r(s) = [sin s + 2 sin 2s, cos s - 2 cos 2s, -sin 3s]`` with N = 1000
and N = 100000 vertices it prints medians of

* the index build time,
* the single-query latency (one point per call of ``closest``, Python overhead included),
* the batch throughput (one call with many points),

for query points near the curve (within about 0.05 of it) and uniform in the bounding box
(most of them well inside the knot's loops, far from every vertex), plus the windowed search
(5.1). The JIT is warmed up before anything is timed.

Each time is given twice: wall clock, and CPU time (of the calling thread for single queries,
of the whole process for batches, so ``cpu`` is the cost per query on one core). On a machine
shared with other work the wall clock is inflated; the CPU times are not, and the load average
is printed for reference. An idle machine with ``c`` cores reaches about ``c / cpu`` queries per
second in batches.
"""

from __future__ import annotations

import argparse
import functools
import os
import sys
import time

import numpy as np

sys.path.insert(0, os.path.join(os.path.dirname(__file__), "..", "src"))

from vfnav.curves import _segments as S  # noqa: E402


def knot(n_vert: int) -> np.ndarray:
    """Closed knot polyline, ``(n_vert, 3)``."""
    s = 2 * np.pi * np.arange(n_vert) / n_vert
    return np.ascontiguousarray(
        np.c_[np.sin(s) + 2 * np.sin(2 * s), np.cos(s) - 2 * np.cos(2 * s), -np.sin(3 * s)])


def queries(v: np.ndarray, m: int, kind: str, rng: np.random.Generator) -> np.ndarray:
    """Query points ``(m, 3)``: ``near`` the curve or ``uniform`` in its bounding box."""
    if kind == "near":
        s = rng.random(m) * 2 * np.pi
        p = np.c_[np.sin(s) + 2 * np.sin(2 * s), np.cos(s) - 2 * np.cos(2 * s), -np.sin(3 * s)]
        return np.ascontiguousarray(p + rng.normal(scale=0.05, size=(m, 3)))
    lo, hi = v.min(axis=0), v.max(axis=0)
    return np.ascontiguousarray(lo + rng.random((m, 3)) * (hi - lo))


def median_time(fn, repeat: int, clock=time.process_time) -> tuple[float, float]:
    """Median wall time and median ``clock`` time of ``fn()`` over ``repeat`` runs, seconds."""
    wall, cpu = [], []
    for _ in range(repeat):
        c0, t0 = clock(), time.perf_counter()
        fn()
        wall.append(time.perf_counter() - t0)
        cpu.append(clock() - c0)
    return float(np.median(wall)), float(np.median(cpu))


def single_latency(index, x: np.ndarray, repeat: int) -> tuple[float, float]:
    """Median wall and thread-CPU time of one ``closest`` call with one point, seconds."""
    rows = [x[i:i + 1] for i in range(len(x))]

    def run():
        for r in rows:
            S.closest(index, r)

    wall, cpu = median_time(run, repeat, time.thread_time)
    return wall / len(rows), cpu / len(rows)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="fewer queries and repeats")
    parser.add_argument("--leaf-size", type=int, default=S.DEFAULT_LEAF_SIZE)
    args = parser.parse_args()
    rng = np.random.default_rng(0)
    repeat = 3 if args.quick else 7
    # Warm the JIT (compiles or loads the cache) on every code path.
    warm = S.build_index(knot(100), True, args.leaf_size)
    S.closest(warm, queries(knot(100), 1000, "near", rng))
    S.closest(warm, queries(knot(100), 1, "near", rng))
    S.closest_window(warm, queries(knot(100), 1000, "near", rng), np.zeros(1000, np.int64), 5)
    S.closest_window(warm, queries(knot(100), 1, "near", rng), np.zeros(1, np.int64), 5)

    try:
        import numba

        threads = numba.get_num_threads()
    except ImportError:  # pragma: no cover
        threads = 1
    load = os.getloadavg()[0] if hasattr(os, "getloadavg") else float("nan")
    print(f"vfnav segment kernel, leaf_size={args.leaf_size}, {threads} thread(s), "
          f"{os.cpu_count()} CPU(s), load average {load:.2f}; medians of {repeat} runs")
    print("times per query: wall clock / CPU time (see the module docstring)")
    for n_vert, m_batch in ((1000, 1_000_000), (100_000, 100_000)):
        if args.quick:
            m_batch //= 10
        v = knot(n_vert)
        t_build = median_time(functools.partial(S.build_index, v, True, args.leaf_size),
                              repeat, time.thread_time)
        index = S.build_index(v, True, args.leaf_size)
        line = f"\nN = {n_vert}: build {t_build[0] * 1e3:.3f} / {t_build[1] * 1e3:.3f} ms"
        if n_vert == 1000:
            v2 = knot(2000)
            t2 = median_time(functools.partial(S.build_index, v2, True, args.leaf_size),
                             repeat, time.thread_time)
            line += f" (N = 2000: {t2[0] * 1e3:.3f} / {t2[1] * 1e3:.3f} ms)"
        print(line)
        for kind in ("near", "uniform"):
            x = queries(v, m_batch, kind, rng)
            wall, cpu = median_time(functools.partial(S.closest, index, x), repeat)
            one_wall, one_cpu = single_latency(index, x[:2000], repeat)
            res = S.closest(index, x)
            print(f"  {kind:8s} batch of {m_batch}: {m_batch / wall / 1e6:6.2f} M queries/s "
                  f"({wall / m_batch * 1e9:6.0f} / {cpu / m_batch * 1e9:6.0f} ns); "
                  f"single {one_wall * 1e6:5.2f} / {one_cpu * 1e6:5.2f} us; "
                  f"mean D {res.distance.mean():.3f}")
        # Local search (5.1): warm start at the true segment, +-5% of the curve.
        x = queries(v, m_batch, "near", rng)
        centre = S.closest(index, x).seg
        half = max(1, n_vert // 20)
        wall, cpu = median_time(functools.partial(S.closest_window, index, x, centre, half),
                                repeat)
        print(f"  window   batch of {m_batch}: {m_batch / wall / 1e6:6.2f} M queries/s "
              f"({wall / m_batch * 1e9:6.0f} / {cpu / m_batch * 1e9:6.0f} ns), half width "
              f"{half} segments")


if __name__ == "__main__":
    main()
