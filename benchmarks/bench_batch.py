"""Benchmark of the batched simulation (``vfnav.sim.batch.simulate_batch``).

Run ``PYTHONPATH=src python benchmarks/bench_batch.py`` (``--quick`` for fewer repeats). Two
cases, each against the single-run loop (:func:`vfnav.sim.simulate`, one robot) in the same
process, medians of the repeats, compiled kernels warmed up first:

* single integrators on a closed polyline of 1000 vertices (a 2D ellipse with ripples),
  ``dt = control_dt = 0.01 s``;
* quadcopters on the knot (5.2) with the quad-knot gains, at its rates (controller at 100 Hz,
  two integration steps per control step, ``dt = 5 ms``).

A robot-step is one integration step of one robot (with the controller run at its rate).
Targets of issue 22 on a 2-core machine: 1e6 robot-steps/s for the integrators, 2e5 for the
quadcopters. The load average is printed: the machine is shared, so wall times are inflated;
the robot-steps per CPU-second (process CPU time, both threads) depend less on other jobs.
"""

from __future__ import annotations

import argparse
import os
import sys
import time

import numba
import numpy as np

sys.path.insert(0, os.path.join(os.path.dirname(__file__), "..", "src"))

from vfnav import VectorField, control, curves, gains, sim  # noqa: E402
from vfnav.sim.batch import simulate_batch  # noqa: E402


def _median_time(fn, repeats: int) -> tuple[float, float]:
    """Medians of the wall time and of the process CPU time (all threads) of ``fn``, s."""
    wall, cpu = [], []
    for _ in range(repeats):
        t0, c0 = time.perf_counter(), time.process_time()
        fn()
        wall.append(time.perf_counter() - t0)
        cpu.append(time.process_time() - c0)
    return float(np.median(wall)), float(np.median(cpu))


def integrators(K: int, steps: int, repeats: int) -> dict:
    s = np.linspace(0, 2 * np.pi, 1000, endpoint=False)
    poly = curves.Polyline.from_points(np.c_[2 * np.cos(s), np.sin(s) + 0.2 * np.sin(5 * s)],
                                       closed=True)
    fld = VectorField(poly, speed=1.0, gain=gains.atan(k_f=2.0))
    ctl = control.SingleIntegrator(fld)
    model = sim.SingleIntegrator(2)
    X0 = np.random.default_rng(0).uniform(-3, 3, (K, 2))
    dt = 0.01
    simulate_batch(model, ctl, X0[:8], 5 * dt, dt=dt)            # warm-up
    sim.simulate(model, ctl.policy(), X0[0], 5 * dt, dt=dt)
    tb, cb = _median_time(lambda: simulate_batch(model, ctl, X0, steps * dt, dt=dt), repeats)
    ts, _ = _median_time(lambda: sim.simulate(model, ctl.policy(), X0[0], steps * dt, dt=dt),
                         repeats)
    return {"case": f"single integrator, polyline N=1000, K={K}", "batch": K * steps / tb,
            "batch_cpu": K * steps / cb, "single": steps / ts}


def quadcopters(K: int, steps: int, repeats: int) -> dict:
    fld = VectorField(curves.named("knot"), speed=4.0, gain=gains.atan(k_f=1.0))
    ctl = control.Quadcopter(fld, mass=0.5, k_v=2.0, k_beta=5.0, drag=0.05)
    model = sim.Quadcopter(0.5, drag=0.05)
    rng = np.random.default_rng(0)
    X0 = np.stack([model.make_state(rng.uniform(-3, 3, 3)) for _ in range(K)])
    dt, cdt = 0.005, 0.01
    simulate_batch(model, ctl, X0[:8], 2 * cdt, dt=dt, control_dt=cdt)   # warm-up
    sim.simulate(model, ctl.policy(), X0[0], 2 * cdt, dt=dt, control_dt=cdt)
    tb, cb = _median_time(lambda: simulate_batch(model, ctl, X0, steps * dt, dt=dt,
                                                 control_dt=cdt), repeats)
    ts, _ = _median_time(lambda: sim.simulate(model, ctl.policy(), X0[0], steps * dt, dt=dt,
                                              control_dt=cdt), repeats)
    return {"case": f"quadcopter, knot (compiled controller), K={K}",
            "batch": K * steps / tb, "batch_cpu": K * steps / cb, "single": steps / ts}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="one repeat, smaller batches")
    a = ap.parse_args()
    reps = 1 if a.quick else 5
    print(f"load average {os.getloadavg()[0]:.2f} on {os.cpu_count()} CPUs")
    cases = (lambda: integrators(2000 if a.quick else 10000, 100, reps),
             lambda: quadcopters(200 if a.quick else 2000, 100, reps))
    for case in cases:
        load = os.getloadavg()[0]
        r = case()
        print(f"{r['case']}: batch {r['batch']:.3g} robot-steps/s ({r['batch_cpu']:.3g} per "
              f"CPU-second of the {numba.get_num_threads()} threads), single run "
              f"{r['single']:.3g} steps/s, ratio {r['batch'] / r['single']:.1f}x "
              f"(load average {load:.2f} at the start)")


if __name__ == "__main__":
    main()
