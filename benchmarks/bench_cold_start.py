"""Cold start of ``vfnav run``: what numba compiles for a run from an empty cache, and how long.

Run ``PYTHONPATH=src python benchmarks/bench_cold_start.py`` (``--runs 3`` by default;
``--scenario NAME`` for another one than the default quad-knot; ``--json PATH`` to write the
results; ``--src DIR`` to run another revision's sources, for an old/new comparison;
``--no-ahead`` to compile in one process, without :mod:`vfnav._ahead`'s second one). Each
cold run is a fresh subprocess running the command-line interface's ``run``
(``vfnav run SCENARIO --quiet --out TMP``) with ``NUMBA_CACHE_DIR`` set to an empty temporary
folder; a last run reuses the last cold run's cache folder (warm: it must compile nothing,
which checks that every kernel the run calls is cached and that the cache is hit).

Reported per run: the compile time vfnav itself reports (``compile_time`` of metrics.json,
measured by :class:`vfnav.scenarios.progress.CompileWatch`), the simulation's wall time and
the process's total wall time (interpreter start to exit: imports, compile, simulation,
figures, report). Per kernel, from numba's compile events in the child: each top-level
compilation of a vfnav function with its wall time (the functions it compiles on the way
included) and the number of signatures compiled; with compiling ahead on, the kernels the
second process compiles show only as loads from the cache. Medians over the cold runs; the machine's
load average is printed because the machine may be shared (then wall times are inflated).

Issue 18's target: at most 15 s of compile time for the default scenario on an idle 2-core
machine.
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import subprocess
import sys
import tempfile
import time

_SRC = os.path.join(os.path.dirname(os.path.abspath(__file__)), "..", "src")

# The child: numba's compile events recorded around the CLI's `run`, written as JSON.
_CHILD = r"""
import json, sys, time
t_start = time.perf_counter()
from numba.core import event

records = []   # (name, seconds, signature) of each outermost compilation
stack = []

def _name(ev):
    fn = getattr(ev.data.get("dispatcher"), "py_func", None)
    mod = getattr(fn, "__module__", "") or ""
    return f"{mod}.{fn.__qualname__}" if fn is not None else "?"

class L(event.Listener):
    def on_start(self, ev):
        stack.append((_name(ev), time.perf_counter()))
    def on_end(self, ev):
        name, t0 = stack.pop()
        if not stack:
            records.append((name, time.perf_counter() - t0, str(ev.data.get("args"))))

event.register("numba:compile", L())
from vfnav.cli import main
rc = main(sys.argv[2:])
out = sys.argv[1]
with open(out, "w") as f:
    json.dump({"rc": rc, "records": records, "child_seconds": time.perf_counter() - t_start}, f)
"""


def _one(scenario: str, cache: str, extra: list[str], src: str, ahead: bool = True) -> dict:
    with tempfile.TemporaryDirectory(prefix="vfnav-cold-") as tmp:
        out_json = os.path.join(tmp, "events.json")
        run_dir = os.path.join(tmp, "run")
        env = dict(os.environ, NUMBA_CACHE_DIR=cache, PYTHONPATH=src,
                   VFNAV_COMPILE_AHEAD="1" if ahead else "0")
        cmd = [sys.executable, "-c", _CHILD, out_json, "run", scenario, "--quiet",
               "--out", run_dir, *extra]
        t0 = time.perf_counter()
        proc = subprocess.run(cmd, env=env, capture_output=True, text=True)
        total = time.perf_counter() - t0
        if proc.returncode != 0 or not os.path.exists(out_json):
            raise SystemExit(f"the run failed ({proc.returncode}):\n{proc.stderr[-3000:]}")
        with open(out_json) as f:
            ev = json.load(f)
        with open(os.path.join(run_dir, "metrics.json")) as f:
            metrics = json.load(f)
    return {"total": total, "compile_time": metrics.get("compile_time"),
            "wall_time": metrics.get("wall_time"), "records": ev["records"],
            "events_compile": sum(r[1] for r in ev["records"])}


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--runs", type=int, default=3, help="cold runs (default 3)")
    ap.add_argument("--scenario", default="quad-knot")
    ap.add_argument("--no-animation", action="store_true", help="pass --no-animation")
    ap.add_argument("--no-ahead", action="store_true",
                    help="compile in one process (VFNAV_COMPILE_AHEAD=0)")
    ap.add_argument("--json", help="write the results to this file")
    ap.add_argument("--src", default=_SRC,
                    help="the vfnav sources to run (default: this checkout's src/; another "
                         "revision's for an old/new comparison)")
    args = ap.parse_args(argv)
    extra = ["--no-animation"] if args.no_animation else []
    load0 = os.getloadavg()
    cold = []
    caches = []
    for i in range(args.runs):
        cache = tempfile.mkdtemp(prefix="vfnav-numba-cache-")
        caches.append(cache)
        r = _one(args.scenario, cache, extra, args.src, not args.no_ahead)
        cold.append(r)
        print(f"cold run {i + 1}: compile_time {r['compile_time']:.1f} s, simulation "
              f"{r['wall_time']:.1f} s, total {r['total']:.1f} s, "
              f"{len(r['records'])} kernels (load {os.getloadavg()[0]:.2f})", flush=True)
    warm = _one(args.scenario, caches[-1], extra, args.src, not args.no_ahead)
    print(f"warm run (same cache): compile_time {warm['compile_time']:.2f} s, total "
          f"{warm['total']:.1f} s, {len(warm['records'])} compilations"
          + (": " + ", ".join(r[0] for r in warm["records"]) if warm["records"] else ""))
    for c in caches:
        import shutil

        shutil.rmtree(c, ignore_errors=True)
    # Per kernel: median over the runs of its summed compile seconds.
    names = sorted({r[0] for run in cold for r in run["records"]})
    rows = []
    for name in names:
        secs = [sum(r[1] for r in run["records"] if r[0] == name) for run in cold]
        n_sig = statistics.median(sum(1 for r in run["records"] if r[0] == name) for run in cold)
        rows.append((statistics.median(secs), n_sig, name))
    rows.sort(reverse=True)
    print(f"\n{'median s':>9} {'sigs':>4}  kernel (outermost compilations)")
    for s, n, name in rows:
        print(f"{s:9.2f} {n:4g}  {name}")
    med = {k: statistics.median(r[k] for r in cold)
           for k in ("compile_time", "wall_time", "total", "events_compile")}
    print(f"\nmedian of {args.runs} cold runs: compile_time {med['compile_time']:.1f} s "
          f"(events {med['events_compile']:.1f} s), simulation {med['wall_time']:.1f} s, "
          f"total {med['total']:.1f} s; load average {load0[0]:.2f} at the start, "
          f"{os.getloadavg()[0]:.2f} at the end; {os.cpu_count()} logical cores")
    if args.json:
        with open(args.json, "w") as f:
            json.dump({"scenario": args.scenario, "ahead": not args.no_ahead, "median": med,
                       "cold": cold, "warm": warm,
                       "kernels": rows, "load_start": load0, "load_end": os.getloadavg(),
                       "cpus": os.cpu_count()}, f, indent=1)
    return 1 if warm["records"] else 0


if __name__ == "__main__":
    raise SystemExit(main())
