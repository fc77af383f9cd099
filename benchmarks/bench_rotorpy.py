"""Benchmark of RotorPy flights: vfnav's controller (cmd_ctbr) against RotorPy's SE3Control.

Run ``python benchmarks/bench_rotorpy.py`` (``--quick`` for 2 s flights). For the hummingbird on
the knot (scale 0.5, offset 1.5 m, 1.5 m/s) it prints, for each controller, the CPU time per
simulated second and per 100 Hz step, split into the controller's ``update`` and RotorPy's
``vehicle.step``, and the distance to the curve after the transient. Needs the ``rotorpy``
extra. Not a timed assertion: numbers depend on the machine and its load.
"""

from __future__ import annotations

import argparse
import os
import sys
import tempfile
import time

os.environ.setdefault("MPLCONFIGDIR", tempfile.mkdtemp(prefix="vfnav-mpl-"))
sys.path.insert(0, os.path.join(os.path.dirname(__file__), "..", "src"))

from vfnav import VectorField, curves, gains  # noqa: E402
from vfnav.adapters import rotorpy as vr  # noqa: E402
from vfnav.control import Quadcopter  # noqa: E402


class _Timed:
    """Wraps a controller and accumulates the CPU time of its ``update`` calls."""

    def __init__(self, inner):
        self.inner = inner
        self.cpu = 0.0
        self.calls = 0
        self.control_abstraction = getattr(inner, "control_abstraction", "cmd_motor_speeds")

    def update(self, t, state, flat_output):
        c0 = time.process_time()
        out = self.inner.update(t, state, flat_output)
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
    params = vr.vehicle_params("hummingbird")
    quad = Quadcopter(VectorField(knot, 1.5, gains.atan(3.0)), params["mass"], k_v=6.0,
                      k_beta=15.0, drag=vr.drag_model(params), thrust_max=vr.max_thrust(params))
    from rotorpy.controllers.quadrotor_control import SE3Control

    runs = {
        "vector field": (_Timed(vr.VectorFieldController(quad, params)), None),
        "SE3Control": (_Timed(SE3Control(params)), vr.CurveTrajectory(knot, 1.5, start=start)),
    }
    print(f"hummingbird, knot, 1.5 m/s, {duration:g} s at 100 Hz (RotorPy {vr.ROTORPY_VERSION})")
    for name, (ctrl, traj) in runs.items():
        c0 = time.process_time()
        res = vr.fly(knot, ctrl, duration=duration, start=start, trajectory=traj)
        total = time.process_time() - c0
        steps = len(res.t)
        m = res.metrics(transient)
        print(f"  {name:13s} CPU {total / duration:.3f} s per simulated s "
              f"({1e3 * total / steps:.2f} ms/step: controller {1e3 * ctrl.cpu / ctrl.calls:.2f}"
              f" ms, the rest RotorPy and logging); D after {transient:g} s: "
              f"RMS {1e3 * m.rms:.1f} mm, max {1e3 * m.max:.1f} mm")


if __name__ == "__main__":
    main()
