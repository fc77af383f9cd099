"""The quadcopter controller step on every kind of curve, compiled and numpy paths, in one process.

The knot (5.2) given five ways: the named curve, the same formulas as a ``curves.Expression``,
a ``Parametric`` numpy callable that numba compiles, a closed ``Spline.through`` 40 of its
points, and a closed ``Polyline`` of 1000 of its points; and the racing scenario's spline
(quad-racing.yaml, its controller and speed). Each controller (the knot experiment's: m = 0.5 kg,
k_d = 0.05, v_r = 4, k_f = 1, k_v = 2, k_beta = 5) is called on the states of the first 3 s of a
knot run, as ``benchmarks/run.py``'s "quadcopter step" (one call of ``Quadcopter``, from
Python); the median over rounds that time every case once each (the numpy path on a tenth
of the states). Issue 18's target: at most 25 us per step for every curve kind. Not a test:
no timed assertions.

Run: ``PYTHONPATH=src python benchmarks/bench_quad_curves.py [--repeats N] [--json PATH]``
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import time
import warnings

import numpy as np

from vfnav import VectorField, curves, gains, sim
from vfnav.control import Quadcopter
from vfnav.scenarios import load

QUAD = {"mass": 0.5, "k_v": 2.0, "k_beta": 5.0, "drag": 0.05}
KNOT = ["sin(s) + 2*sin(2*s)", "cos(s) - 2*cos(2*s)", "-sin(3*s)"]


def _knot_stack(s: np.ndarray) -> np.ndarray:
    return np.stack((np.sin(s) + 2 * np.sin(2 * s), np.cos(s) - 2 * np.cos(2 * s),
                     -np.sin(3 * s)), axis=-1)


def knot_curves() -> dict[str, curves.Curve]:
    knot = curves.named("knot")
    return {
        "named knot": knot,
        "Expression knot": curves.Expression(KNOT, interval=(0, "2*pi"), closed=True),
        "Parametric knot (numba compiles it)": curves.Parametric(_knot_stack, (0.0, 2 * np.pi),
                                                                 closed=True),
        "Spline.through 40 knot points": curves.Spline.through(knot.sample(40)[1],
                                                               closed=True),
        "Polyline of 1000 knot points": curves.Polyline.from_points(knot.sample(1000)[1],
                                                                    closed=True),
    }


def run_states() -> list[tuple]:
    """The states of the first 3 s of the knot run (compiled controller, 100 Hz)."""
    field = VectorField(curves.named("knot"), speed=4.0, gain=gains.atan(k_f=1.0))
    ctrl = Quadcopter(field, **QUAD)
    model = sim.Quadcopter(mass=QUAD["mass"], drag=QUAD["drag"])
    res = sim.simulate(model, ctrl.policy(), model.make_state([3.0, 3.0, 1.0]), 3.0, dt=0.005,
                       control_dt=0.01)
    P, V, R = sim.Quadcopter.unpack(res.x)
    return [(float(res.t[i]), P[i].copy(), V[i].copy(), R[i].copy()) for i in range(len(res.t))]


def time_rounds(cases: list[tuple], repeats: int) -> list[list[float]]:
    """Per case, the mean time of one call on its states (us) in each of ``repeats`` rounds;
    a round times every case once, so that a slow spell of the machine falls on all cases
    alike. ``cases`` holds ``(controller, states)`` pairs."""
    for ctrl, rows in cases:
        ctrl(*rows[0])              # compiles or loads the kernels
    times: list[list[float]] = [[] for _ in cases]
    for _ in range(repeats):
        for k, (ctrl, rows) in enumerate(cases):
            t0 = time.perf_counter()
            for row in rows:
                ctrl(*row)
            times[k].append((time.perf_counter() - t0) / len(rows) * 1e6)
    return times


def racing() -> tuple[Quadcopter, Quadcopter, list[tuple]]:
    """The racing scenario's controller (quad-racing.yaml: m = 1.5 kg, k_d = 0.1, v_r = 7,
    k_f = 1, k_v = 1, k_beta = 2.5, heading along the field) on its spline, and states within
    about 0.3 m of it."""
    scn = load("quad-racing")
    from vfnav.scenarios.build import build_run
    from vfnav.scenarios.loader import expand_runs

    curve = build_run(expand_runs(scn)[0], scn, {}).curve
    field = VectorField(curve, speed=7.0, gain=gains.atan(k_f=1.0))
    kw = {"mass": 1.5, "k_v": 1.0, "k_beta": 2.5, "drag": 0.1, "heading": "field"}
    rng = np.random.default_rng(0)
    pts = curve.point(curve.parameter_grid(300))
    rows = [(0.01 * i, pts[i] + rng.normal(scale=0.3, size=3), rng.normal(scale=3.0, size=3),
             np.eye(3)) for i in range(len(pts))]
    return Quadcopter(field, **kw), Quadcopter(field, compiled=False, **kw), rows


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeats", type=int, default=7, help="rounds (numpy path: half)")
    ap.add_argument("--json", help="write the results here")
    args = ap.parse_args()
    print(f"load average {os.getloadavg()}")
    rows = run_states()
    results = []
    cases = []
    for label, curve in knot_curves().items():
        field = VectorField(curve, speed=4.0, gain=gains.atan(k_f=1.0))
        with warnings.catch_warnings():
            warnings.simplefilter("error", curves.NotCompiledWarning)
            fast = Quadcopter(field, **QUAD)
        cases.append((label, fast, Quadcopter(field, compiled=False, **QUAD), rows))
    cases.append(("quad-racing's spline (its controller)", *racing()))
    fast = time_rounds([(f, st) for _, f, _, st in cases], args.repeats)
    slow = time_rounds([(s, st[::10]) for _, _, s, st in cases], max(1, args.repeats // 2))
    print(f"{'curve':42s} {'path':9s} {'us/step':>9s}  {'numpy':>9s}  {'ratio':>6s}")
    for (label, ctrl, _, _), tf, ts in zip(cases, fast, slow, strict=True):
        t_fast, t_slow = statistics.median(tf), statistics.median(ts)
        path = "compiled" if ctrl.compiled else "numpy"
        print(f"{label:42s} {path:9s} {t_fast:9.1f}  {t_slow:9.1f}  {t_slow / t_fast:6.1f}")
        results.append({"curve": label, "path": path, "us_per_step": t_fast,
                        "numpy_us_per_step": t_slow, "rounds": tf, "numpy_rounds": ts})
    if args.json:
        with open(args.json, "w") as f:
            json.dump({"load_average": os.getloadavg(), "results": results}, f, indent=1)


if __name__ == "__main__":
    main()
