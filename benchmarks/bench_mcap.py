"""Cost of run.mcap: a scenario's ``run_scenario`` with and without the MCAP log.

Prints the median wall time of each (a few repeats, alternated so that machine load hits both
alike), their ratio, and the median time of ``write_run_log`` alone on the finished folder.
The figures are written in both (animation off, so the log's share is the largest it gets).

    PYTHONPATH=src python benchmarks/bench_mcap.py --scenario quad-knot --repeats 3
"""

from __future__ import annotations

import argparse
import statistics
import tempfile
import time
from pathlib import Path


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--scenario", default="quad-knot")
    ap.add_argument("--duration", type=float, default=None, help="override, s")
    ap.add_argument("--repeats", type=int, default=3)
    args = ap.parse_args()

    from vfnav import scenarios
    from vfnav.adapters.mcap import write_run_log

    scn = scenarios.load(args.scenario)
    with tempfile.TemporaryDirectory() as tmp:
        # warm-up: numba kernels compiled or loaded from the cache, imports done
        scenarios.run_scenario(scn, Path(tmp) / "warm", duration=args.duration,
                               animation=False)
        times: dict[bool, list[float]] = {False: [], True: []}
        log_only: list[float] = []
        for i in range(args.repeats):
            for mcap in (False, True):
                out = Path(tmp) / f"r{i}-{int(mcap)}"
                t0 = time.perf_counter()
                scenarios.run_scenario(scn, out, duration=args.duration, animation=False,
                                       mcap=mcap)
                times[mcap].append(time.perf_counter() - t0)
            t0 = time.perf_counter()
            write_run_log(out, Path(tmp) / "again.mcap")
            log_only.append(time.perf_counter() - t0)
        size = (out / "run.mcap").stat().st_size
    base, with_log = statistics.median(times[False]), statistics.median(times[True])
    T = scn.time.duration if args.duration is None else args.duration
    print(f"scenario {args.scenario} (duration {T:g} s), {args.repeats} repeats")
    print(f"  run without MCAP  median {base:7.2f} s  {[round(t, 2) for t in times[False]]}")
    print(f"  run with MCAP     median {with_log:7.2f} s  {[round(t, 2) for t in times[True]]}")
    print(f"  ratio with/without {with_log / base:.3f}")
    print(f"  write_run_log alone median {statistics.median(log_only):.3f} s "
          f"({statistics.median(log_only) / base:.1%} of a run without it), "
          f"run.mcap {size / 1e6:.2f} MB")


if __name__ == "__main__":
    main()
