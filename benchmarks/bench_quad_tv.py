"""The quadcopter controller step on the time-varying saddle (5.6) and on the static knot (5.2),
compiled and numpy paths, in one process.

Controller of quad-saddle.yaml (m = 2.88 kg, v_r = 2.1 m/s, k_f = 1.8, k_v = 1, k_beta = 3) on
both curves, one state near the curve, a new time at every call (10 ms apart, as in a 100 Hz
loop: the saddle's dense polyline is indexed at every call). Minimum over 3 repeats of
``--calls`` calls (30 for the numpy paths). Not a test: no timed assertions.

Run: ``PYTHONPATH=src python benchmarks/bench_quad_tv.py [--calls N]``
"""

from __future__ import annotations

import argparse
import os
import time

import numpy as np

from vfnav import VectorField, curves, gains
from vfnav.control import Quadcopter


def _controller(name: str, compiled: bool) -> Quadcopter:
    field = VectorField(curves.named(name), speed=2.1, gain=gains.atan(1.8))
    if not compiled:
        field._tv = None           # the field's queries on the numpy path too
    return Quadcopter(field, mass=2.88, k_v=1.0, k_beta=3.0, compiled=compiled)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--calls", type=int, default=2000, help="calls per repeat (compiled)")
    args = ap.parse_args()
    R = np.eye(3)
    v = np.array([0.5, 1.0, 0.1])
    print(f"load average {os.getloadavg()}")
    for name in ("knot", "saddle"):
        for compiled in (True, False):
            ctrl = _controller(name, compiled)
            p = ctrl.field.curve.point(0.3, 3.0) + np.array([0.2, -0.1, 0.3])
            n = args.calls if compiled else 30
            ctrl(3.0, p, v, R)         # warm-up: compiles or loads the kernels
            times = []
            for _ in range(3):
                t0 = time.perf_counter()
                for i in range(n):
                    ctrl(3.0 + 0.01 * i, p, v, R)
                times.append((time.perf_counter() - t0) / n * 1e6)
            path = "compiled" if ctrl.compiled else "numpy"
            print(f"{name:7s} {path:9s} {min(times):9.1f} us per step")


if __name__ == "__main__":
    main()
