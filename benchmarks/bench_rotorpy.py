"""Benchmark of RotorPy flights: vfnav's controller (cmd_ctbr) against RotorPy's SE3Control.

Run ``python benchmarks/bench_rotorpy.py`` (``--quick`` for 2 s flights). For the hummingbird on
the knot (scale 0.5, offset 1.5 m, 1.5 m/s) it prints, for each controller, the CPU time per
simulated second and per 100 Hz step of ``sim.simulate`` on ``RotorPyQuadcopter``, split into
the policy's calls and the rest (RotorPy's ``vehicle.step`` and the loop), and the distance to
the curve after the transient. Needs the ``rotorpy`` extra. Not a timed assertion: numbers
depend on the machine and its load.
"""

from __future__ import annotations

import argparse
import os
import sys
import tempfile
import time

os.environ.setdefault("MPLCONFIGDIR", tempfile.mkdtemp(prefix="vfnav-mpl-"))
sys.path.insert(0, os.path.join(os.path.dirname(__file__), "..", "src"))

import numpy as np  # noqa: E402

from vfnav import VectorField, curves, gains, sim  # noqa: E402
from vfnav.adapters import rotorpy as vr  # noqa: E402
from vfnav.control import Quadcopter  # noqa: E402


class _Timed:
    """Wraps a policy and accumulates the CPU time of its calls."""

    def __init__(self, inner):
        self.inner = inner
        self.cpu = 0.0
        self.calls = 0

    def __call__(self, t, x, memory):
        c0 = time.process_time()
        out = self.inner(t, x, memory)
        self.cpu += time.process_time() - c0
        self.calls += 1
        return out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="2 s flights")
    args = ap.parse_args()
    duration = 2.0 if args.quick else 10.0
    transient = min(4.0, duration / 2)
    knot = curves.named("knot", scale=0.5, offset_z=1.5)
    start = (0.0, 0.0, 1.0)
    ctbr = vr.RotorPyQuadcopter("hummingbird")
    rotors = vr.RotorPyQuadcopter("hummingbird", input="motor_speeds")
    quad = Quadcopter(VectorField(knot, 1.5, gains.atan(3.0)), ctbr.mass, k_v=6.0,
                      k_beta=15.0, drag=vr.drag_model(ctbr.params), thrust_max=ctbr.thrust_max)
    se3 = vr.SE3Baseline("hummingbird", vr.CurveTrajectory(knot, 1.5, start=start))
    runs = {"vector field": (ctbr, _Timed(quad.policy())),
            "SE3Control": (rotors, _Timed(se3.policy()))}
    print(f"hummingbird, knot, 1.5 m/s, {duration:g} s at 100 Hz (RotorPy {vr.ROTORPY_VERSION})")
    for name, (model, policy) in runs.items():
        c0 = time.process_time()
        res = sim.simulate(model, policy, model.make_state(start), duration, dt=vr.DEFAULT_DT)
        total = time.process_time() - c0
        steps = len(res.t)
        w = res.t >= transient - 1e-9
        D = knot.closest(res.position()[w]).distance
        print(f"  {name:13s} CPU {total / duration:.3f} s per simulated s "
              f"({1e3 * total / steps:.2f} ms/step: controller "
              f"{1e3 * policy.cpu / policy.calls:.2f} ms, the rest RotorPy and sim.simulate); "
              f"D after {transient:g} s: RMS {1e3 * np.sqrt(np.mean(D**2)):.1f} mm, "
              f"max {1e3 * D.max():.1f} mm")


if __name__ == "__main__":
    main()
